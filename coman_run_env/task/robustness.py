"""A survival score for robustness searches (not in the paper).

The paper's fitness (``fitness.py``) gives a run that falls half-way most of its points: time, posture, CPG timing
and flight are all earned before the fall, and its speed term has a flat top 0.025 m/s wide. Where nearly every
candidate falls within a run (above about 1.65 m/s for the sets of this project), it gives an optimiser little to
rank survival by. This score ranks the two things the robustness issue measures instead: how much of the horizon a
run survives, and whether a constant command is run at its speed.

Per run (:func:`run_survival_score`), in per mille of the horizon:

    score = 1000 · (t_end / duration) · max(0, 1 − w_v · max(0, |v̄ − v_ref| − tol_v))

* t_end [s]: when the run ended (its duration if it did not fall).
* v̄ [m/s]: mean waist forward speed over the run from 5 s (as the robustness issue's speed bar) to its end. It is
  scored for a constant command (v_ref given) on a horizon of at least 6 s. A constant-command run that ends before
  6 s (less than 1 s of speed samples) gets no points: its speed cannot be measured, and it must not score more than
  a run that survives at the wrong speed.
* tol_v = 0.025 m/s (the paper fitness's flat top) and w_v = 20 per m/s: a run 0.05 m/s off its command (the issue's
  bar) keeps half its survival points, one 0.075 m/s off none.

The speed factor multiplies the survival share instead of being subtracted from it, so that falling early can never
pay: a first, additive form (1000·t_end/duration − 1000·w_v·excess, the speed scored from 10 s) let a CMA-ES run
escape the speed penalty by falling before 10 s (its survival share dropped from 0.5 to about 0.25 in 30
generations).

The score of several runs (:func:`survival_score`) is their mean, with the same components as per run. The best
possible score is 1000 (every run survives at its speed).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SurvivalWeights:
    """Constants of the survival score.

    Attributes:
        speed_tolerance: |v̄ − v_ref| that costs nothing [m/s].
        speed_weight: share of the survival points lost per m/s of speed error beyond the tolerance [1/(m/s)].
        window_start: start of the speed window [s].
        min_window: shortest speed window that is scored [s].
    """

    speed_tolerance: float = 0.025
    speed_weight: float = 20.0
    window_start: float = 5.0
    min_window: float = 1.0


SURVIVAL_WEIGHTS = SurvivalWeights()
SCALE = 1000.0
"""Score of a run that survives the whole horizon at its speed (per mille of the horizon)."""


def run_survival_score(t_end: float, duration: float, v_mean: float | None, v_ref: float | None,
                       weights: SurvivalWeights = SURVIVAL_WEIGHTS) -> dict[str, float]:
    """Survival score of one run and its parts.

    Args:
        t_end: time the run ended [s], ``0 ≤ t_end ≤ duration``.
        duration: the run's horizon [s], > 0.
        v_mean: mean forward speed from ``weights.window_start`` [m/s]; ``None`` or NaN if not measured.
        v_ref: the constant command [m/s]; ``None`` for a time-varying command (no speed term).
        weights: the score's constants.

    Returns:
        ``{"score", "survival", "speed_factor"}``: survival = 1000·t_end/duration; speed_factor in [0, 1] (1 for a
        time-varying command or a horizon under 6 s, 0 for a constant-command run that ended before 6 s or without
        a measured speed); score = survival · speed_factor.
    """
    if not (duration > 0 and math.isfinite(duration)):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    if not (0.0 <= t_end <= duration * (1 + 1e-9)):
        raise ValueError(f"t_end must lie in [0, duration = {duration}], got {t_end!r}")
    survival = SCALE * min(t_end / duration, 1.0)
    factor = 1.0
    window_end = weights.window_start + weights.min_window
    if v_ref is not None and duration >= window_end:
        if t_end < window_end or v_mean is None or not math.isfinite(v_mean):
            factor = 0.0                     # ended before its speed could be measured: no survival points
        else:
            excess = max(0.0, abs(float(v_mean) - float(v_ref)) - weights.speed_tolerance)
            factor = max(0.0, 1.0 - weights.speed_weight * excess)
    return {"score": survival * factor, "survival": survival, "speed_factor": factor}


def mean_speed_from(t: np.ndarray, v: np.ndarray, start: float = SURVIVAL_WEIGHTS.window_start) -> float:
    """Mean of the speed samples ``v`` [m/s] taken at times ``t`` [s] > ``start``; NaN if there are none (the speed
    of ``eval.survival``'s tables and of the robustness issue's speed bar)."""
    t = np.asarray(t, dtype=float)
    v = np.asarray(v, dtype=float)
    sel = t > start
    return float(np.mean(v[sel])) if np.any(sel) else float("nan")


def survival_score(runs: Sequence[dict[str, float]]) -> dict[str, float]:
    """Mean of per-run scores (:func:`run_survival_score` outputs); ValueError for no runs."""
    if not runs:
        raise ValueError("survival_score needs at least one run")
    keys = ("score", "survival", "speed_factor")
    return {k: float(np.mean([r[k] for r in runs])) for k in keys}
