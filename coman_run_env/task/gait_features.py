"""Online gait-feature analysis of Fig. 5 (docs/fitness.md#gait-features, fitness_params.json ``evaluation``).

The analysis has its own contact detection, independent of the controller's state machine:

* per leg, F_z = sole + toe vertical force [N] (layout.S_F_SOLE_* + S_F_TOE_*);
* strike (swing → stance): F_z > 5 N, ≥ 0.1 s since that leg's take-off, and the *signed* world pitch of the sole
  < 0.6 rad (pitch = waist pitch + hip + knee + ankle, > 0 = toes down; toes-up landings always pass);
* take-off (stance → swing): F_z ≤ 0 N, ≥ 0.05 s since that leg's strike and ≥ 2.5 ms since F_z was last ≥ 5 N;
* initial state: both legs in stance, last strike and last take-off at t = 0 (interpretation: the pack gives no
  initial times; this only affects the first few tenths of a second, long before any analysis window).

Features (defaults = the paper's 30 s evaluation runs):

* speed [m/s]: waist displacement between the first ticks at which waist x ≥ 10 m and ≥ 30 m divided by the elapsed
  time (a time-based window can be chosen instead, see :class:`FeatureWindows`);
* stride period [s] / length [m]: time / sole-point x displacement between consecutive strikes of the same leg, summed
  over the strikes (either leg) with t0 < t < t1 (default 9 s < t < 29 s); frequency = 1 / mean period;
* flight ratio [-, 0..1]: analysis-flight time (both legs in analysis swing) accumulated between consecutive right
  strikes, divided by that right stride period, averaged over the right strikes with t0 < t < t1; flight time is only
  accumulated while t_acc ≤ t ≤ t1 (default 4 s); the double-support ratio likewise (0 in running);
* energy per distance [J/(kg·m)]: energy of the 16 sagittal leg muscles accumulated for t0 < t ≤ t1 divided by the waist
  displacement between t0 and t1 and by 28.3574 kg.

Everything is accumulated online into a block of the metrics state array (sums and counts, no per-tick lists). Times
are counted in 1 ms ticks (the flight time grows by Δt per tick), since the metrics run once per controller tick. Time
comparisons use a 1e-9 s tolerance so that "≥ 0.1 s since" is not lost to floating-point rounding of tick times.

This module owns the *layout of its block*: indices ``GF_MC_*`` / ``GF_MS_*`` are relative to the block start, and the
compiled functions take the block's base offsets, so :mod:`coman_run_env.task.fitness_accumulators` can place the
block anywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from coman_run_env import layout
from coman_run_env.compiled import kernel
from coman_run_env.layout import block
from coman_run_env.validation import check_choice


class AnalysisContact(NamedTuple):
    """Contact-detection constants of the Fig. 5 analysis (docs/fitness.md#gait-features; fitness_params.json
    analysis_contact)."""

    strike_force_n: float = 5.0                 # strike when F_z > this [N]
    strike_min_after_takeoff_s: float = 0.1     # ≥ this since the leg's take-off [s]
    strike_max_foot_pitch_rad: float = 0.6      # signed sole pitch < this [rad]
    takeoff_force_n: float = 0.0                # take-off when F_z ≤ this [N]
    takeoff_min_after_strike_s: float = 0.05    # ≥ this since the leg's strike [s]
    takeoff_no_force_s: float = 0.0025          # ≥ this since F_z was last ≥ recent_force_n [s]
    recent_force_n: float = 5.0                 # the "F_z was last ≥ 5 N" level [N]


ANALYSIS_CONTACT = AnalysisContact()

# controller's hard-coded robot mass used to normalise energy (docs/fitness.md#metabolic-energy,
# docs/fitness.md#gait-features)
METABOLIC_MASS_KG = 28.3574
TIME_TOL_S = 1e-9               # tolerance of the "≥ Δt since" comparisons [s]


@dataclass(frozen=True)
class FeatureWindows:
    """Analysis windows (docs/fitness.md#gait-features; defaults = the paper's 30 s evaluation runs).

    Attributes:
        stats: (t0, t1) [s]: strides / flight ratios are sampled at strikes with t0 < t < t1; leg energy accumulated
            for t0 < t ≤ t1 (default (9, 29)).
        flight_accumulation_start: analysis-flight time accumulates from this time [s] (default 4) up to t1.
        speed: (a, b): the speed is measured between the first ticks at which the waist x [m] (``speed_by="x"``) or the
            time [s] (``speed_by="t"``) reaches a and b (default x = 10 → 30 m).
        speed_by: ``"x"`` or ``"t"``.
    """

    stats: tuple[float, float] = (9.0, 29.0)
    flight_accumulation_start: float = 4.0
    speed: tuple[float, float] = (10.0, 30.0)
    speed_by: str = "x"

    def __post_init__(self) -> None:
        t0, t1 = self.stats
        a, b = self.speed
        for v in (t0, t1, a, b, self.flight_accumulation_start):
            if not math.isfinite(v):
                raise ValueError(f"FeatureWindows: non-finite value {v!r} in {self!r}")
        if not 0.0 <= t0 < t1:
            raise ValueError(f"FeatureWindows.stats must satisfy 0 <= t0 < t1, got {self.stats!r}")
        if not a < b:
            raise ValueError(f"FeatureWindows.speed must satisfy a < b, got {self.speed!r}")
        check_choice("FeatureWindows.speed_by", self.speed_by, ("x", "t"))
        if not 0.0 <= self.flight_accumulation_start <= t0:
            raise ValueError(
                "FeatureWindows.flight_accumulation_start must lie in [0, t0], "
                f"got {self.flight_accumulation_start} with t0 = {t0}"
            )

    @classmethod
    def for_window(cls, t0: float, t1: float) -> FeatureWindows:
        """Windows for a shorter run: strides/energy over (t0, t1), flight accumulated from max(0, t0 − 5 s) and the
        speed measured over the same time window (t0 → t1) — e.g. ``for_window(4, 19)`` for a 20 s run."""
        return cls(stats=(t0, t1), flight_accumulation_start=max(0.0, t0 - 5.0), speed=(t0, t1), speed_by="t")


DEFAULT_WINDOWS = FeatureWindows()

# --- Constants block (indices relative to the block start) ---------------------------------------------------------
GF_CONSTANTS = block("gait_feature_constants")
(GF_MC_T0, GF_MC_T1, GF_MC_FLIGHT_T0, GF_MC_SPEED_BY_T, GF_MC_SPEED_A, GF_MC_SPEED_B, GF_MC_F_STRIKE,
 GF_MC_MIN_AFTER_TO, GF_MC_MAX_PITCH, GF_MC_F_TAKEOFF, GF_MC_MIN_AFTER_STRIKE, GF_MC_NO_FORCE, GF_MC_F_RECENT,
 GF_MC_MASS, GF_MC_DT) = GF_CONSTANTS.offsets()
N_GF_MC = GF_CONSTANTS.size
GF_CONSTANTS.export(globals(), "GF_MC_", "N_GF_MC")

# --- State block (indices relative to the block start) -------------------------------------------------------------
GF_LEG = block("gait_feature_leg")
(GF_LEG_STANCE, GF_LEG_T_STRIKE, GF_LEG_T_TAKEOFF, GF_LEG_T_FORCE, GF_LEG_HAS_STRIKE, GF_LEG_X_STRIKE,
 GF_LEG_N_STRIKES) = GF_LEG.offsets()
GF_LEG_STRIDE = GF_LEG.size
GF_LEG.export(globals(), "GF_LEG_", "GF_LEG_STRIDE")

GF_STATE = block("gait_feature_state", leg_size=GF_LEG.size)
(GF_MS_LEG, GF_MS_PERIOD_SUM, GF_MS_LENGTH_SUM, GF_MS_STRIDE_N, GF_MS_FLIGHT_ACC, GF_MS_DS_ACC,
 GF_MS_FLIGHT_RATIO_SUM, GF_MS_DS_RATIO_SUM, GF_MS_RATIO_N, GF_MS_SPD_A_SET, GF_MS_SPD_A_X, GF_MS_SPD_A_T,
 GF_MS_SPD_B_SET, GF_MS_SPD_B_X, GF_MS_SPD_B_T, GF_MS_ENERGY, GF_MS_XA, GF_MS_XA_SET, GF_MS_XB, GF_MS_XB_SET,
 GF_MS_T_LAST) = GF_STATE.offsets()
N_GF_MS = GF_STATE.size
GF_STATE.export(globals(), "GF_MS_", "N_GF_MS")


def fill_constants(mc: np.ndarray, base: int, windows: FeatureWindows, dt: float) -> None:
    """Write the analysis constants of ``windows`` into ``mc[base : base + N_GF_MC]``."""
    c = ANALYSIS_CONTACT
    mc[base + GF_MC_T0], mc[base + GF_MC_T1] = windows.stats
    mc[base + GF_MC_FLIGHT_T0] = windows.flight_accumulation_start
    mc[base + GF_MC_SPEED_BY_T] = 1.0 if windows.speed_by == "t" else 0.0
    mc[base + GF_MC_SPEED_A], mc[base + GF_MC_SPEED_B] = windows.speed
    mc[base + GF_MC_F_STRIKE] = c.strike_force_n
    mc[base + GF_MC_MIN_AFTER_TO] = c.strike_min_after_takeoff_s
    mc[base + GF_MC_MAX_PITCH] = c.strike_max_foot_pitch_rad
    mc[base + GF_MC_F_TAKEOFF] = c.takeoff_force_n
    mc[base + GF_MC_MIN_AFTER_STRIKE] = c.takeoff_min_after_strike_s
    mc[base + GF_MC_NO_FORCE] = c.takeoff_no_force_s
    mc[base + GF_MC_F_RECENT] = c.recent_force_n
    mc[base + GF_MC_MASS] = METABOLIC_MASS_KG
    mc[base + GF_MC_DT] = dt


@kernel
def gait_features_reset(mc: np.ndarray, ms: np.ndarray, mc0: int, ms0: int) -> None:
    """Reset the analysis state block ``ms[ms0 : ms0 + N_GF_MS]``: both legs in stance since t = 0."""
    for i in range(N_GF_MS):
        ms[ms0 + i] = 0.0
    for leg in range(2):
        b = ms0 + GF_MS_LEG + leg * GF_LEG_STRIDE
        ms[b + GF_LEG_STANCE] = 1.0
        ms[b + GF_LEG_T_FORCE] = -1e9


@kernel
def foot_pitch(sensors: np.ndarray, leg: int) -> float:
    """Signed world pitch of a sole [rad] = waist pitch + hip + knee + ankle (> 0 = toes down); leg 0 right, 1 left."""
    j = layout.S_Q + 3 * leg
    return sensors[layout.S_WAIST_PITCH] + sensors[j] + sensors[j + 1] + sensors[j + 2]


@kernel
def _leg_update(mc: np.ndarray, ms: np.ndarray, mc0: int, ms0: int, sensors: np.ndarray, leg: int, t: float) -> None:
    b = ms0 + GF_MS_LEG + leg * GF_LEG_STRIDE
    if leg == 0:
        fz = sensors[layout.S_F_SOLE_R] + sensors[layout.S_F_TOE_R]
        x_sole = sensors[layout.S_SOLE_X_R]
    else:
        fz = sensors[layout.S_F_SOLE_L] + sensors[layout.S_F_TOE_L]
        x_sole = sensors[layout.S_SOLE_X_L]
    if fz >= mc[mc0 + GF_MC_F_RECENT]:
        ms[b + GF_LEG_T_FORCE] = t
    t0 = mc[mc0 + GF_MC_T0]
    t1 = mc[mc0 + GF_MC_T1]
    if ms[b + GF_LEG_STANCE] == 0.0:
        if (
            fz > mc[mc0 + GF_MC_F_STRIKE]
            and t - ms[b + GF_LEG_T_TAKEOFF] >= mc[mc0 + GF_MC_MIN_AFTER_TO] - TIME_TOL_S
            and foot_pitch(sensors, leg) < mc[mc0 + GF_MC_MAX_PITCH]
        ):
            in_window = t0 < t < t1
            if ms[b + GF_LEG_HAS_STRIKE] != 0.0:
                period = t - ms[b + GF_LEG_T_STRIKE]
                if in_window:
                    ms[ms0 + GF_MS_PERIOD_SUM] += period
                    ms[ms0 + GF_MS_LENGTH_SUM] += x_sole - ms[b + GF_LEG_X_STRIKE]
                    ms[ms0 + GF_MS_STRIDE_N] += 1.0
                if leg == 0 and in_window and period > 0.0:
                    ms[ms0 + GF_MS_FLIGHT_RATIO_SUM] += ms[ms0 + GF_MS_FLIGHT_ACC] / period
                    ms[ms0 + GF_MS_DS_RATIO_SUM] += ms[ms0 + GF_MS_DS_ACC] / period
                    ms[ms0 + GF_MS_RATIO_N] += 1.0
            if leg == 0:
                ms[ms0 + GF_MS_FLIGHT_ACC] = 0.0
                ms[ms0 + GF_MS_DS_ACC] = 0.0
            ms[b + GF_LEG_STANCE] = 1.0
            ms[b + GF_LEG_T_STRIKE] = t
            ms[b + GF_LEG_X_STRIKE] = x_sole
            ms[b + GF_LEG_HAS_STRIKE] = 1.0
            ms[b + GF_LEG_N_STRIKES] += 1.0
    else:
        if (
            fz <= mc[mc0 + GF_MC_F_TAKEOFF]
            and t - ms[b + GF_LEG_T_STRIKE] >= mc[mc0 + GF_MC_MIN_AFTER_STRIKE] - TIME_TOL_S
            and t - ms[b + GF_LEG_T_FORCE] >= mc[mc0 + GF_MC_NO_FORCE] - TIME_TOL_S
        ):
            ms[b + GF_LEG_STANCE] = 0.0
            ms[b + GF_LEG_T_TAKEOFF] = t


@kernel
def gait_features_update(
    mc: np.ndarray, ms: np.ndarray, mc0: int, ms0: int, sensors: np.ndarray, leg_energy_rate: float
) -> None:
    """Advance the analysis by one tick.

    Args:
        mc, ms: the metrics constants / state arrays; the analysis blocks start at ``mc0`` / ``ms0``.
        sensors: layout.N_SENSORS sensor array of this tick (time, forces, sole x, joint angles, waist pitch and x).
        leg_energy_rate: summed metabolic rate of the 16 sagittal leg muscles at this tick [W].
    """
    t = sensors[layout.S_T]
    dt = mc[mc0 + GF_MC_DT]
    _leg_update(mc, ms, mc0, ms0, sensors, 0, t)
    _leg_update(mc, ms, mc0, ms0, sensors, 1, t)
    t0 = mc[mc0 + GF_MC_T0]
    t1 = mc[mc0 + GF_MC_T1]
    st_r = ms[ms0 + GF_MS_LEG + GF_LEG_STANCE]
    st_l = ms[ms0 + GF_MS_LEG + GF_LEG_STRIDE + GF_LEG_STANCE]
    if mc[mc0 + GF_MC_FLIGHT_T0] <= t <= t1:
        if st_r == 0.0 and st_l == 0.0:
            ms[ms0 + GF_MS_FLIGHT_ACC] += dt
        elif st_r != 0.0 and st_l != 0.0:
            ms[ms0 + GF_MS_DS_ACC] += dt
    x = sensors[layout.S_WAIST_X]
    if t <= t0:
        ms[ms0 + GF_MS_XA] = x
        ms[ms0 + GF_MS_XA_SET] = 1.0
    elif t <= t1:
        ms[ms0 + GF_MS_ENERGY] += leg_energy_rate * dt
        ms[ms0 + GF_MS_XB] = x
        ms[ms0 + GF_MS_XB_SET] = 1.0
    s = t if mc[mc0 + GF_MC_SPEED_BY_T] != 0.0 else x
    if ms[ms0 + GF_MS_SPD_A_SET] == 0.0 and s >= mc[mc0 + GF_MC_SPEED_A]:
        ms[ms0 + GF_MS_SPD_A_SET] = 1.0
        ms[ms0 + GF_MS_SPD_A_X] = x
        ms[ms0 + GF_MS_SPD_A_T] = t
    if ms[ms0 + GF_MS_SPD_B_SET] == 0.0 and ms[ms0 + GF_MS_SPD_A_SET] != 0.0 and s >= mc[mc0 + GF_MC_SPEED_B]:
        ms[ms0 + GF_MS_SPD_B_SET] = 1.0
        ms[ms0 + GF_MS_SPD_B_X] = x
        ms[ms0 + GF_MS_SPD_B_T] = t
    ms[ms0 + GF_MS_T_LAST] = t


def read_features(mc: np.ndarray, ms: np.ndarray, mc0: int, ms0: int) -> dict[str, float]:
    """Gait features from the accumulators (NaN where undefined).

    Keys: ``speed`` [m/s], ``stride_period`` [s], ``stride_frequency`` [Hz] (= 1/mean period), ``stride_length`` [m],
    ``flight_ratio`` [-, 0..1], ``double_support_ratio`` [-], ``energy_per_kg_m`` [J/(kg·m)], and the counts
    ``n_strides``, ``n_flight_samples``, ``n_strikes_r``, ``n_strikes_l``, plus ``window_complete`` (1.0 if the run
    reached the end t1 of the statistics window).
    """
    nan = float("nan")
    n_str = ms[ms0 + GF_MS_STRIDE_N]
    n_rat = ms[ms0 + GF_MS_RATIO_N]
    period = ms[ms0 + GF_MS_PERIOD_SUM] / n_str if n_str > 0 else nan
    out = {
        "speed": nan,
        "stride_period": period,
        "stride_frequency": 1.0 / period if n_str > 0 and period > 0 else nan,
        "stride_length": ms[ms0 + GF_MS_LENGTH_SUM] / n_str if n_str > 0 else nan,
        "flight_ratio": ms[ms0 + GF_MS_FLIGHT_RATIO_SUM] / n_rat if n_rat > 0 else nan,
        "double_support_ratio": ms[ms0 + GF_MS_DS_RATIO_SUM] / n_rat if n_rat > 0 else nan,
        "energy_per_kg_m": nan,
        "n_strides": float(n_str),
        "n_flight_samples": float(n_rat),
        "n_strikes_r": float(ms[ms0 + GF_MS_LEG + GF_LEG_N_STRIKES]),
        "n_strikes_l": float(ms[ms0 + GF_MS_LEG + GF_LEG_STRIDE + GF_LEG_N_STRIKES]),
        "window_complete": 1.0 if ms[ms0 + GF_MS_T_LAST] >= mc[mc0 + GF_MC_T1] - 1e-6 else 0.0,
    }
    if ms[ms0 + GF_MS_SPD_B_SET] != 0.0:
        dt = ms[ms0 + GF_MS_SPD_B_T] - ms[ms0 + GF_MS_SPD_A_T]
        if dt > 0:
            out["speed"] = (ms[ms0 + GF_MS_SPD_B_X] - ms[ms0 + GF_MS_SPD_A_X]) / dt
    if ms[ms0 + GF_MS_XA_SET] != 0.0 and ms[ms0 + GF_MS_XB_SET] != 0.0:
        dist = ms[ms0 + GF_MS_XB] - ms[ms0 + GF_MS_XA]
        if dist > 0:
            out["energy_per_kg_m"] = ms[ms0 + GF_MS_ENERGY] / dist / mc[mc0 + GF_MC_MASS]
    return {k: float(v) for k, v in out.items()}
