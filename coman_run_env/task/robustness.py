"""A survival score for robustness searches (not in the paper).

The paper's fitness (``fitness.py``) gives a run that falls half-way most of its points: time, posture, CPG timing
and flight are all earned before the fall, and its speed term has a flat top 0.025 m/s wide. Where nearly every
candidate falls within a run (above about 1.65 m/s for the sets of this project), it gives an optimiser little to
rank survival by. This score ranks the two things the robustness issue measures instead: how much of the horizon a
run survives, and whether a constant command is run at its speed.

Per run (:func:`run_survival_score`), in per mille of the horizon:

    score = 1000 · t_end / duration − 1000 · w_v · max(0, |v̄ − v_ref| − tol_v)

* t_end [s]: when the run ended (its duration if it did not fall).
* v̄ [m/s]: mean waist forward speed over the run from 5 s (as the robustness issue's speed bar) to its end. It is
  scored only for a constant command (v_ref given) and a run that lasted at least 10 s; a shorter run has already
  lost most of its survival points.
* tol_v = 0.025 m/s (the paper fitness's flat top) and w_v = 20 per m/s: a run 0.05 m/s off its command (the issue's
  bar) loses 500, as much as falling half-way.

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
        speed_weight: fraction of the horizon lost per m/s of speed error beyond the tolerance [1/(m/s)].
        window_start: start of the speed window [s].
        min_run: shortest run whose speed is scored [s].
    """

    speed_tolerance: float = 0.025
    speed_weight: float = 20.0
    window_start: float = 5.0
    min_run: float = 10.0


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
        ``{"score", "survival", "speed_penalty"}``: survival = 1000·t_end/duration; speed_penalty ≥ 0 (0 when the
        speed is not scored); score = survival − speed_penalty.
    """
    if not (duration > 0 and math.isfinite(duration)):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    if not (0.0 <= t_end <= duration * (1 + 1e-9)):
        raise ValueError(f"t_end must lie in [0, duration = {duration}], got {t_end!r}")
    survival = SCALE * min(t_end / duration, 1.0)
    penalty = 0.0
    scored = (v_ref is not None and v_mean is not None and math.isfinite(v_mean)
              and t_end >= min(weights.min_run, duration))
    if scored:
        excess = max(0.0, abs(float(v_mean) - float(v_ref)) - weights.speed_tolerance)
        penalty = SCALE * weights.speed_weight * excess
    return {"score": survival - penalty, "survival": survival, "speed_penalty": penalty}


def mean_speed_from(t: np.ndarray, v: np.ndarray, start: float = SURVIVAL_WEIGHTS.window_start) -> float:
    """Mean of the speed samples ``v`` [m/s] taken at times ``t`` [s] ≥ ``start``; NaN if there are none."""
    t = np.asarray(t, dtype=float)
    v = np.asarray(v, dtype=float)
    sel = t >= start
    return float(np.mean(v[sel])) if np.any(sel) else float("nan")


def survival_score(runs: Sequence[dict[str, float]]) -> dict[str, float]:
    """Mean of per-run scores (:func:`run_survival_score` outputs); ValueError for no runs."""
    if not runs:
        raise ValueError("survival_score needs at least one run")
    keys = ("score", "survival", "speed_penalty")
    return {k: float(np.mean([r[k] for r in runs])) for k in keys}
