"""A stress-tracking score for speed-tracking searches (not in the paper).

Why: the tracking experiment's random commands (1.25–1.7 m/s, holds of 2–6 s, ramps of 0.145 m/s²) make a tracking
set fall in only 1–2 % of its runs, too rarely to rank candidates by. Falls follow *stride irregularity*: before a
fall one leg's stride durations alternate long and short after a command change (a period-2 limp), and across sets
the share of strides that change by more than 30 ms ranks the fall rates the same way.
Commands that change faster and run faster (:data:`STRESS_COMMANDS`) give many more falls and irregular strides.

Per run (:func:`run_stress_cost`), in m/s-equivalents (lower is better), with s = t_end / duration the share of the
horizon survived:

    cost = s · (rms + w_irr · irregular) + (1 − s) · c_fall

* rms [m/s]: RMS of (trailing 1 s mean speed − command) from ``t_from`` to the end of the run (:func:`tracking_rms`).
* irregular [-]: share of strides whose duration differs from the same foot's previous stride by more than
  ``irregular_step`` (:func:`step_irregularity`).
* c_fall [m/s]: what each unsurvived part of the horizon costs; a run that falls before any metric can be measured
  costs c_fall for the whole horizon.

The score of several runs (:func:`stress_score`) is ``1 − mean cost`` (maximised; 1 would be perfect tracking without
irregular strides; the optimisers' failure value 0 stays below every real score as long as costs stay below 1).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np


class StressCommands(NamedTuple):
    """``speed_profiles.piecewise_random`` settings of the stress commands (faster changes at faster speeds)."""

    v_min: float = 1.4                                  # [m/s]
    v_max: float = 1.7                                  # [m/s]
    segment_duration: tuple[float, float] = (1.0, 3.0)  # holds [s]
    max_acceleration: float = 0.3                       # ramps [m/s²]


STRESS_COMMANDS = StressCommands()


class StressScoring(NamedTuple):
    """Constants of the stress cost.

    Attributes:
        t_from: metrics use trace samples with t ≥ t_from [s] (as ``eval.track``).
        irregular_step: a stride is irregular when its duration differs from the foot's previous one by more [s].
        w_irregular: cost of a run whose every stride is irregular [m/s per unit share].
        c_fall: cost per unit share of the horizon not survived [m/s].
    """

    t_from: float = 5.0
    irregular_step: float = 0.03
    w_irregular: float = 0.1
    c_fall: float = 0.5


STRESS_SCORING = StressScoring()


def tracking_rms(t: np.ndarray, v_mean: np.ndarray, v_cmd: np.ndarray, t_from: float = STRESS_SCORING.t_from) -> float:
    """RMS [m/s] of ``v_mean − v_cmd`` over the samples with ``t ≥ t_from`` where both are finite; NaN if none."""
    t, vm, vc = (np.asarray(a, dtype=np.float64) for a in (t, v_mean, v_cmd))
    m = (t >= t_from) & np.isfinite(vm) & np.isfinite(vc)
    if not m.any():
        return float("nan")
    return float(np.sqrt(np.mean((vm[m] - vc[m]) ** 2)))


def step_irregularity(t: np.ndarray, strike_r: np.ndarray, strike_l: np.ndarray,
                      t_from: float = STRESS_SCORING.t_from,
                      threshold: float = STRESS_SCORING.irregular_step) -> tuple[float, float]:
    """Stride-to-stride timing changes from the strike flags of a trace (1 where a strike fell in the sample).

    For each foot, strikes are the rising edges of its flag, d_i the durations between successive strikes [s], and
    |d_i − d_(i−1)| is kept for the strides that end at t ≥ ``t_from``. Returns (mean of those changes [s], share
    of them above ``threshold``), both feet pooled; NaN, NaN when there are none.
    """
    t = np.asarray(t, dtype=np.float64)
    changes = []
    for flag in (strike_r, strike_l):
        f = np.asarray(flag) > 0.5
        ts = t[np.flatnonzero(f[1:] & ~f[:-1]) + 1]
        if f.size and f[0]:
            ts = np.concatenate([t[:1], ts])
        ch = np.abs(np.diff(np.diff(ts)))
        changes.append(ch[ts[2:] >= t_from])
    c = np.concatenate(changes)
    if c.size == 0:
        return float("nan"), float("nan")
    return float(c.mean()), float(np.mean(c > threshold))


def run_stress_cost(rms: float, irregular: float, t_end: float, duration: float, fell: bool = True,
                    w: StressScoring = STRESS_SCORING) -> float:
    """Cost of one run [m/s-equivalents] (module docstring); a run that did not fall survived its whole horizon
    (s = 1). ``rms`` or ``irregular`` NaN (nothing measurable before the run ended) makes the survived part cost
    ``c_fall`` as well."""
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be > 0 s, got {duration!r}")
    if not (math.isfinite(t_end) and t_end >= 0):
        raise ValueError(f"t_end must be a finite time >= 0 s, got {t_end!r}")
    s = min(t_end / duration, 1.0) if fell else 1.0
    measured = rms + w.w_irregular * irregular
    if not math.isfinite(measured):
        return float(w.c_fall)
    return float(s * measured + (1.0 - s) * w.c_fall)


def stress_score(runs: Sequence[dict[str, float]], w: StressScoring = STRESS_SCORING) -> dict[str, float]:
    """Score of several runs, each a dict with ``rms``, ``irregular``, ``t_end``, ``duration`` and ``fell``:
    ``score`` = 1 − mean cost, and the components ``cost``, ``rms`` and ``irregular`` (means over the runs where
    they are finite), ``survival`` (share of runs that reached their horizon) and ``horizon`` (mean share of the
    horizon survived)."""
    if not runs:
        raise ValueError("stress_score needs at least one run")
    costs = [run_stress_cost(r["rms"], r["irregular"], r["t_end"], r["duration"], bool(r["fell"]), w) for r in runs]

    def finite_mean(key: str) -> float:
        vals = [r[key] for r in runs if math.isfinite(r[key])]
        return float(np.mean(vals)) if vals else float("nan")

    cost = float(np.mean(costs))
    return {"score": 1.0 - cost, "cost": cost, "rms": finite_mean("rms"), "irregular": finite_mean("irregular"),
            "survival": float(np.mean([not r["fell"] for r in runs])),
            "horizon": float(np.mean([min(r["t_end"] / r["duration"], 1.0) if r["fell"] else 1.0 for r in runs]))}
