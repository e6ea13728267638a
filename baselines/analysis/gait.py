"""The original's Fig. 5 gait-feature analysis (``python -m eval.features``): the published table, the run
acceptance rule and the analysis window."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np


class Fig5Row(NamedTuple):
    """One v_ref row of the original's Fig. 5 data: mean and population std over its 10 accepted 30 s runs."""

    v_ref: float                 # commanded speed [m/s]
    speed: float                 # measured speed, x = 10 → 30 m [m/s]
    speed_std: float
    stride_frequency: float      # [Hz]
    stride_frequency_std: float
    stride_length: float         # [m]
    stride_length_std: float
    flight_pct: float            # flight ratio [%]
    flight_pct_std: float
    energy: float                # sagittal leg-muscle energy per kg and metre [J/(kg·m)]
    energy_std: float


# docs/results.md#the-originals-published-results (resultsR/run_features/run_features.py; mean ± population std of 10
# accepted runs)
PAPER_FIG5: tuple[Fig5Row, ...] = (
    Fig5Row(1.25, 1.3119, 0.0049, 1.9305, 0.0028, 0.6797, 0.0019, 29.22, 1.12, 9.0023, 0.0409),
    Fig5Row(1.30, 1.3370, 0.0035, 1.9479, 0.0018, 0.6863, 0.0010, 29.55, 0.75, 8.8625, 0.0139),
    Fig5Row(1.35, 1.3634, 0.0024, 1.9670, 0.0014, 0.6931, 0.0009, 29.69, 0.64, 8.7198, 0.0192),
    Fig5Row(1.40, 1.3954, 0.0029, 1.9905, 0.0009, 0.7013, 0.0007, 30.21, 0.70, 8.5682, 0.0123),
    Fig5Row(1.45, 1.4341, 0.0033, 2.0187, 0.0009, 0.7107, 0.0006, 29.90, 1.03, 8.4311, 0.0108),
    Fig5Row(1.50, 1.4655, 0.0070, 2.0340, 0.0051, 0.7186, 0.0023, 31.14, 0.69, 8.3459, 0.0381),
    Fig5Row(1.55, 1.4831, 0.0089, 2.0740, 0.0036, 0.7178, 0.0039, 31.39, 0.88, 8.2994, 0.0419),
    Fig5Row(1.60, 1.5845, 0.0327, 2.1203, 0.0050, 0.7448, 0.0045, 30.31, 0.92, 7.9374, 0.0550),
)


class AcceptRule(NamedTuple):
    """Which runs the original's Fig. 5 analysis kept (docs/fitness.md#gait-features)."""

    max_speed_error: float = 0.1      # |v̄ − v_ref| ≤ this [m/s]
    end_margin: float = 0.5           # t_end ≥ duration − this [s]


ACCEPT = AcceptRule()


class Feature(NamedTuple):
    """One plotted feature: key in our per-run result, Fig5Row field, axis label, factor from SimResult units."""

    key: str
    paper_field: str
    label: str
    scale: float


FEATURES: tuple[Feature, ...] = (
    Feature("stride_frequency", "stride_frequency", "stride frequency [Hz]", 1.0),
    Feature("stride_length", "stride_length", "stride length [m]", 1.0),
    Feature("flight_pct", "flight_pct", "flight ratio [%]", 100.0),        # SimResult flight_ratio is 0..1
    Feature("energy", "energy", "energy [J/(kg·m)]", 1.0),
)
SIM_KEYS = {"stride_frequency": "stride_frequency", "stride_length": "stride_length", "flight_pct": "flight_ratio",
             "energy": "energy_per_kg_m"}

# Simulation uses FeatureWindows defaults for runs ≥ 30 s and (20 %, 95 %) of the horizon otherwise
# (coman_run_env.simulation.Simulation.__init__); the speed fallback averages the trace over the same time window.
_SHORT_RUN_S = 30.0
_SHORT_WINDOW = (0.2, 0.95)


def analysis_window(duration: float) -> tuple[float, float]:
    """Statistics time window [s] of the gait analysis for a run of ``duration`` s."""
    from coman_run_env.task.gait_features import FeatureWindows

    if duration >= _SHORT_RUN_S:
        return FeatureWindows().stats
    return _SHORT_WINDOW[0] * duration, _SHORT_WINDOW[1] * duration


def measured_speed(feature_speed: float, t: np.ndarray, v: np.ndarray, window: tuple[float, float]) -> tuple[float,
                                                                                                              bool]:
    """(speed [m/s], used fallback): ``feature_speed`` if finite, else the mean of ``v`` over ``window`` (NaN if
    no sample falls in it)."""
    if feature_speed is not None and math.isfinite(feature_speed):
        return float(feature_speed), False
    t, v = np.asarray(t, dtype=np.float64), np.asarray(v, dtype=np.float64)
    m = (t > window[0]) & (t <= window[1]) & np.isfinite(v)
    return (float(np.mean(v[m])) if m.any() else float("nan")), True


def accepted(speed: float, v_ref: float, t_end: float, duration: float, rule: AcceptRule = ACCEPT) -> bool:
    """The original's acceptance rule: |speed − v_ref| ≤ max_speed_error and t_end ≥ duration − end_margin."""
    return bool(math.isfinite(speed) and abs(speed - v_ref) <= rule.max_speed_error + 1e-12
                and t_end >= duration - rule.end_margin - 1e-9)


def paper_row(v_ref: float) -> Fig5Row | None:
    """The PAPER_FIG5 row of ``v_ref`` (to 1e-6 m/s), or None."""
    for row in PAPER_FIG5:
        if abs(row.v_ref - v_ref) < 1e-6:
            return row
    return None
