"""Fall statistics of groups of runs (``python -m eval.survival``): the constant-hazard fall rate with its exact
Poisson interval, the survival curve, and the variants of a one-at-a-time sensitivity screen."""

from __future__ import annotations

import numpy as np


def hazard_per_100s(runs: list[dict]) -> tuple[float, float, float]:
    """Constant-hazard fall rate of ``runs`` [falls per 100 s]: (estimate, lower, upper) with an exact 95 % Poisson
    interval on the fall count over the total running time. NaN for no running time."""
    from scipy.stats import chi2

    exposure = sum(float(r["t_end"]) for r in runs)
    k = sum(bool(r["fell"]) for r in runs)
    if exposure <= 0:
        return float("nan"), float("nan"), float("nan")
    lo = 0.5 * chi2.ppf(0.025, 2 * k) if k > 0 else 0.0
    hi = 0.5 * chi2.ppf(0.975, 2 * k + 2)
    return 100.0 * k / exposure, 100.0 * lo / exposure, 100.0 * hi / exposure


def screen_variants(params, groups: list[str], rel: float) -> list[tuple[str, float]]:
    """The (name, value) pairs of a one-at-a-time screen of ``params`` over the parameter ``groups``: each parameter
    at x − δ and x + δ, δ = rel·|x| (2 % of the bound range where |x| is below that), clipped to its bounds; values
    that clipping makes equal to x are dropped."""
    out: list[tuple[str, float]] = []
    for name in params.names():
        if params.spec(name).group not in groups:
            continue
        x = params[name]
        lo, hi = params.bounds(name)
        floor = 0.02 * (hi - lo)
        d = rel * abs(x) if abs(x) > floor else floor
        for v in (x - d, x + d):
            v = float(min(max(v, lo), hi))
            if v != x:
                out.append((name, v))
    return out


def survival_curve(runs: list[dict], duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Step curve of the fraction of ``runs`` still running: times [s] (0, each fall, ``duration``) and fractions."""
    falls = sorted(float(r["t_end"]) for r in runs if r["fell"])
    n = len(runs)
    t = np.array([0.0] + falls + [duration])
    frac = np.array([1.0] + [1.0 - (i + 1) / n for i in range(len(falls))] + [1.0 - len(falls) / n])
    return t, frac
