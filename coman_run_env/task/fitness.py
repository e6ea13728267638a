"""The 7-component running fitness of Harding et al., accumulated online once per 1 ms controller tick.

References: docs/fitness.md#components (components, [CODE] measurement rules), §4 (stop conditions), §6 (paper vs code),
fitness_params.json; docs/architecture.md#principles (time-varying command scoring).

Components (keys of :attr:`FitnessResult.components`, maximum 2600 in total):

=========  ======  ===================================================================================================
key        max     rule (``variant="code"``, the default = the behaviour that produced the paper's controller)
=========  ======  ===================================================================================================
speed      700     from the first tick with waist x > 3 m, x̄ = (x(t) − x₀)/(t − t₀); 700 if |x̄ − v_ref| ≤ 0.025 m/s,
                   else 700·exp(−85 (x̄ − v_ref)²); 0 before the start (and on the start tick itself, t = t₀);
                   v_ref = the command at the first tick (the original's extra "CPG override active" condition is
                   always true after t > 0 and is omitted)
cpg        500     500·exp(−1100 ē²), ē = controller's running mean strike-prediction error [s]
                   (layout.C_PRED_ERR_MEAN), counted once the waist x > 0.5 m (0 before)
posture    350     θ̄ = incremental mean of the controller's non-delayed torso pitch estimate [rad]
                   (layout.C_TORSO_PITCH_EST) over the ticks with waist x > 2 m; 350 if |θ̄| ≤ 0.1 rad, else
                   350·exp(−20 θ̄²) (θ̄ in rad); 0 before any sample
time       300     300·t_end/t_final (t_end = time of the latest tick, or of the tick the run stopped)
distance   300     min(300, d·300/(0.75 t_final)), d = running max of min(x_waist, x_sole_R, x_sole_L) ≥ 0, updated only
                   while waist z − min(sole z) > 0.45 m
flight     250     p_f = flight ticks / ticks since the first tick with waist x > 3 m (controller flight flag
                   layout.C_FLIGHT); [CODE quirk] p_f is recomputed only on flight ticks; 250 if p_f ≥ 0.1, else
                   250·exp(−450 (0.1 − p_f)²) (2.78 before the start, p_f = 0)
energy     200     ε = (E(t) − E(t₃))/(x_waist(t) − 3 m)/28.3574 kg [J/(m·kg)], E = metabolic energy of all 50 muscles
                   (24 sagittal from the controller outputs + 26 held-joint muscles at a constant rate),
                   200·exp(−0.01 ε²) once started (0 before, and 0 while x_waist ≤ 3 m)
=========  ======  ===================================================================================================

``variant="paper"`` follows the [PAPER] column of docs/fitness.md#paper-and-code-variants: no flat tops (speed,
posture), posture Gaussian in
degrees (α = 20 °⁻²), distance slope 6 m⁻¹ (maximal beyond 50 m, independent of t_final), energy of the 16 sagittal leg
muscles only ("leg muscles"), and the flight ratio recomputed on every tick (the paper's definition; no stale value).
Measurement windows (x > 3 m, x > 2 m, x > 0.5 m, 0.45 m height gate) are the code's in both variants.

Update rate: the original updates every 125 µs integration step; here the metrics run once per 1 ms controller tick
(the controller state, the flight flag and the muscle states only change at ticks), so flight time and all means are
counted in 1 ms increments and the metabolic energy is integrated with explicit Euler at 1 ms (as in the original).

Time-varying commands (docs/architecture.md Principles): for a constant command the speed term is exactly the original.
For a
time-varying command it is computed from the time mean, over the ticks from the speed start (waist x > 3 m) to the end,
of e² with e = (1 s running mean of the waist speed) − (reference); the Gaussian argument is that mean square and the
flat top applies when its square root ≤ 0.025 m/s. The running mean is the trailing mean (x(t) − x(t − 1 s))/1 s from a
1001-sample ring buffer of the waist x (shorter span while less than 1 s of history exists). The reference is, by
default (``tracking_reference="matched"``), the 1 s trailing mean of the command over the same interval, so that a
perfect tracker (waist speed = command at every tick) has e = 0 exactly for any profile; ``"raw"`` uses the command at
the tick itself (lags a ramp by 0.5 s).
Which formula is used: the time-varying one if ``constant_command=False`` was given, or if the command passed to
:func:`metrics_update` ever differed from its value at the first tick (so a run declared constant but fed a changing
command is still scored sensibly; ``EpisodeMetrics.command_changed`` reports it); otherwise the original's.

Flat arrays: ``mc`` (N_MC float64, built by :func:`make_constants`) holds t_final, Δt, the command flags, the shape
constants of each term (β, α, flat top, start x) resolved for the variant, the energy set (24 or 16 sagittal muscles,
the held-muscle rate), the 24-muscle table m_mtu / λ / l_opt (MC_M, MC_LAM, MC_LOPT) and the gait-analysis constants
(block at MC_GF). ``ms`` (N_MS float64, cleared by :func:`metrics_reset`) holds the accumulators of each term, the two
1001-sample ring buffers (waist x, command integral) and the gait-analysis block (MS_GF). Index names are the MC_* /
MS_* module constants.

Stop: a non-zero ``status`` passed to :func:`metrics_update` marks the tick at which the run ended: t_end is set to that
tick's time and every accumulator freezes; that tick's sensors are not accumulated (they may be non-finite).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from coman_run_env import layout
from coman_run_env.task import gait_features as gf
from coman_run_env.task import metabolics as met

COMPONENT_NAMES: tuple[str, ...] = ("speed", "cpg", "posture", "time", "distance", "flight", "energy")
N_COMPONENTS = 7
FC_SPEED, FC_CPG, FC_POSTURE, FC_TIME, FC_DISTANCE, FC_FLIGHT, FC_ENERGY = range(7)

VARIANTS: tuple[str, ...] = ("code", "paper")
TRACKING_REFERENCES: tuple[str, ...] = ("matched", "raw")


@dataclass(frozen=True)
class FitnessConstants:
    """Shapes and measurement thresholds of the 7 components (docs/fitness.md#components,
    docs/fitness.md#paper-and-code-variants; fitness_params.json components).

    Units: speeds m/s, α of the speed term s²/m², posture α per (posture unit)², distances m, ε in J/(m·kg).
    """

    speed_beta: float = 700.0               # §2.1
    speed_alpha: float = 85.0               # §2.1 [s²/m²]
    speed_flat_halfwidth: float = 0.025     # §2.1 [CODE] flat top [m/s]
    speed_start_x: float = 3.0              # §2.1 waist x that starts the mean [m]
    cpg_beta: float = 500.0                 # §2.2
    cpg_alpha: float = 1100.0               # §2.2 [s⁻²]
    cpg_start_x: float = 0.5                # §2.2 [m]
    posture_beta: float = 350.0             # §2.3
    posture_alpha: float = 20.0             # §2.3 [CODE: rad⁻²; PAPER: °⁻²]
    posture_flat_halfwidth: float = 0.1     # §2.3 [CODE] flat top, in the posture unit
    posture_unit_per_rad: float = 1.0       # 1 (code: radians) or 180/π (paper: degrees)
    posture_start_x: float = 2.0            # §2.3 [m]
    time_gamma: float = 300.0               # §2.4
    distance_gamma: float = 300.0           # §2.5
    distance_horizon_fraction: float = 0.75  # §2.5 [CODE] slope = γ/(0.75·t_final) [m⁻¹ per ...]
    distance_slope_fixed: float = 0.0       # §6 [PAPER] 6 m⁻¹ when > 0 (overrides the horizon fraction)
    distance_min_height: float = 0.45       # §2.5 waist-to-lowest-sole height gate [m]
    flight_beta: float = 250.0              # §2.6
    flight_alpha: float = 450.0             # §2.6
    flight_target: float = 0.10             # §2.6 saturation level of p_f [-]
    flight_start_x: float = 3.0             # §2.6 [m]
    flight_stale_quirk: bool = True         # §2.6 [CODE detail] p_f recomputed only on flight ticks
    energy_beta: float = 200.0              # §2.7
    energy_alpha: float = 0.01              # §2.7 [(m·kg)²/J²]
    energy_start_x: float = 3.0             # §2.7 [m] (also the subtracted 3.0 m of the denominator)
    energy_mass_kg: float = gf.METABOLIC_MASS_KG  # §2.7 controller's hard-coded mass [kg]
    energy_all_muscles: bool = True         # §2.7 [CODE] all 50 muscles; False: 16 sagittal leg muscles [PAPER]


CODE_FITNESS = FitnessConstants()
PAPER_FITNESS = FitnessConstants(
    speed_flat_halfwidth=0.0,
    posture_flat_halfwidth=0.0,
    posture_unit_per_rad=180.0 / math.pi,
    distance_slope_fixed=6.0,
    flight_stale_quirk=False,
    energy_all_muscles=False,
)

RING_N = 1001           # waist-x / command-integral ring buffer: 1 s span at 1 ms ticks (+1 sample)
CONTROL_DT = 0.001      # metrics update period = controller tick [s] (docs/controller.md#tick-order)

# --- mc: constants --------------------------------------------------------------------------------------------------
MC_T_FINAL = 0
MC_DT = 1
MC_CONSTANT_CMD = 2         # 1.0: the command is declared constant (original speed formula unless it changes)
MC_TRACK_RAW = 3            # 1.0: time-varying reference = raw command; 0.0: 1 s mean of the command ("matched")
MC_SPEED_BETA = 4
MC_SPEED_ALPHA = 5
MC_SPEED_FLAT = 6
MC_SPEED_X_START = 7
MC_CPG_BETA = 8
MC_CPG_ALPHA = 9
MC_CPG_X_START = 10
MC_POST_BETA = 11
MC_POST_ALPHA = 12
MC_POST_FLAT = 13
MC_POST_SCALE = 14
MC_POST_X_START = 15
MC_TIME_GAMMA = 16
MC_DIST_GAMMA = 17
MC_DIST_SLOPE = 18
MC_DIST_MIN_HEIGHT = 19
MC_FL_BETA = 20
MC_FL_ALPHA = 21
MC_FL_TARGET = 22
MC_FL_X_START = 23
MC_FL_STALE = 24
MC_E_BETA = 25
MC_E_ALPHA = 26
MC_E_X_START = 27
MC_E_MASS = 28
MC_E_N_MUSCLES = 29         # sagittal muscles in the fitness energy: 24 (code) or 16 (paper, legs only)
MC_E_HELD_RATE = 30         # constant rate of the 26 held-joint muscles [W] (0 in the paper variant)
MC_M = 31                   # 24 muscle masses m_mtu [kg], layout.MUSCLE_NAMES order
MC_LAM = MC_M + layout.N_MUSCLES        # 24 slow-twitch fractions λ
MC_LOPT = MC_LAM + layout.N_MUSCLES     # 24 optimal lengths l_opt [m]
MC_GF = MC_LOPT + layout.N_MUSCLES      # gait-feature analysis block (gait_features.N_GF_MC)
N_MC = MC_GF + gf.N_GF_MC

# --- ms: state ------------------------------------------------------------------------------------------------------
MS_FROZEN = 0               # 1.0 once the run ended (status != 0)
MS_STATUS = 1               # the layout.ST_* code that ended it
MS_N_TICKS = 2              # accumulated ticks
MS_T_LAST = 3               # time of the last accumulated tick [s]
MS_T_END = 4                # t_end of the time term [s]
MS_X_LAST = 5               # waist x at the last accumulated tick [m]
MS_V_FIRST = 6              # command at the first tick [m/s] (v_ref of the constant-command formula)
MS_V_LAST = 7               # command at the last tick [m/s]
MS_CMD_CHANGED = 8          # 1.0 if the command ever differed from MS_V_FIRST
MS_SPD_STARTED = 9
MS_SPD_X0 = 10              # waist x at the speed start [m]
MS_SPD_T0 = 11              # time of the speed start [s]
MS_SPD_SQ_SUM = 12          # Σ e² of the time-varying formula [m²/s²]
MS_SPD_N = 13               # ticks in that sum
MS_CMD_INT = 14             # ∫ command dt [m]
MS_RING_HEAD = 15           # index of the newest ring sample
MS_RING_COUNT = 16          # valid ring samples (≤ RING_N)
MS_RING_X = 17              # RING_N waist x samples [m]
MS_RING_C = MS_RING_X + RING_N          # RING_N command-integral samples [m]
MS_CPG_STARTED = MS_RING_C + RING_N
MS_CPG_ERR = MS_CPG_STARTED + 1         # latest ē [s]
MS_POST_N = MS_CPG_ERR + 1              # posture samples
MS_POST_MEAN = MS_POST_N + 1            # θ̄ [rad]
MS_DIST_D = MS_POST_MEAN + 1            # d [m]
MS_FL_STARTED = MS_DIST_D + 1
MS_FL_N_ELAPSED = MS_FL_STARTED + 1     # ticks since the flight start (inclusive)
MS_FL_N_FLIGHT = MS_FL_N_ELAPSED + 1    # flight ticks among them
MS_FL_P = MS_FL_N_FLIGHT + 1            # p_f as scored [-]
MS_E_TOTAL = MS_FL_P + 1                # E: fitness energy [J]
MS_E_STARTED = MS_E_TOTAL + 1
MS_E_START = MS_E_STARTED + 1           # E(t₃) [J]
MS_E_LEG = MS_E_START + 1               # energy of the 16 sagittal leg muscles since t = 0 [J] (diagnostic)
MS_GF = MS_E_LEG + 1                    # gait-feature analysis block (gait_features.N_GF_MS)
N_MS = MS_GF + gf.N_GF_MS


# --- Compiled kernels -----------------------------------------------------------------------------------------------
@njit(cache=True)
def metrics_reset(mc: np.ndarray, ms: np.ndarray) -> None:
    """Reset all accumulators of ``ms`` (length N_MS) for a new run."""
    for i in range(ms.shape[0]):
        ms[i] = 0.0
    gf.gait_features_reset(mc, ms, MC_GF, MS_GF)


@njit(cache=True)
def metrics_update(
    mc: np.ndarray, ms: np.ndarray, sensors: np.ndarray, cout: np.ndarray, v_cmd: float, status: int
) -> None:
    """Accumulate one 1 ms controller tick (call after the controller tick).

    Args:
        mc: constants (N_MC), see :func:`make_constants`.
        ms: accumulators (N_MS), reset with :func:`metrics_reset`.
        sensors: layout.N_SENSORS array of this tick (after the physics tick).
        cout: layout.N_COUT controller outputs of this tick.
        v_cmd: the task's commanded speed at this tick [m/s] (never the agent's action).
        status: layout.ST_* of the physics tick; non-zero = the run ended here (t_end = this tick; everything freezes).
    """
    if ms[MS_FROZEN] != 0.0:
        return
    dt = mc[MC_DT]
    t = sensors[layout.S_T]
    if status != 0:
        if math.isfinite(t):
            ms[MS_T_END] = t
        else:
            ms[MS_T_END] = ms[MS_T_LAST] + dt
        ms[MS_FROZEN] = 1.0
        ms[MS_STATUS] = status
        return
    x = sensors[layout.S_WAIST_X]

    # command bookkeeping
    if ms[MS_N_TICKS] == 0.0:
        ms[MS_V_FIRST] = v_cmd
    elif v_cmd != ms[MS_V_FIRST]:
        ms[MS_CMD_CHANGED] = 1.0
    ms[MS_V_LAST] = v_cmd
    ms[MS_N_TICKS] += 1.0

    # ring buffers of waist x and of the command integral (1 s running means)
    ms[MS_CMD_INT] += v_cmd * dt
    head = (int(ms[MS_RING_HEAD]) + 1) % RING_N
    ms[MS_RING_X + head] = x
    ms[MS_RING_C + head] = ms[MS_CMD_INT]
    ms[MS_RING_HEAD] = head
    count = min(int(ms[MS_RING_COUNT]) + 1, RING_N)
    ms[MS_RING_COUNT] = count

    # speed
    if ms[MS_SPD_STARTED] == 0.0 and x > mc[MC_SPEED_X_START]:
        ms[MS_SPD_STARTED] = 1.0
        ms[MS_SPD_X0] = x
        ms[MS_SPD_T0] = t
    if ms[MS_SPD_STARTED] != 0.0 and count >= 2:
        old = (head - (count - 1)) % RING_N
        span = (count - 1) * dt
        v_mean = (x - ms[MS_RING_X + old]) / span
        if mc[MC_TRACK_RAW] != 0.0:
            ref = v_cmd
        else:
            ref = (ms[MS_CMD_INT] - ms[MS_RING_C + old]) / span
        e = v_mean - ref
        ms[MS_SPD_SQ_SUM] += e * e
        ms[MS_SPD_N] += 1.0

    # CPG prediction error
    if ms[MS_CPG_STARTED] == 0.0 and x > mc[MC_CPG_X_START]:
        ms[MS_CPG_STARTED] = 1.0
    ms[MS_CPG_ERR] = cout[layout.C_PRED_ERR_MEAN]

    # posture
    if x > mc[MC_POST_X_START]:
        ms[MS_POST_N] += 1.0
        ms[MS_POST_MEAN] += (cout[layout.C_TORSO_PITCH_EST] - ms[MS_POST_MEAN]) / ms[MS_POST_N]

    # distance
    z_low = min(sensors[layout.S_SOLE_Z_R], sensors[layout.S_SOLE_Z_L])
    if sensors[layout.S_WAIST_Z] - z_low > mc[MC_DIST_MIN_HEIGHT]:
        reach = min(x, min(sensors[layout.S_SOLE_X_R], sensors[layout.S_SOLE_X_L]))
        if reach > ms[MS_DIST_D]:
            ms[MS_DIST_D] = reach

    # flight
    if ms[MS_FL_STARTED] == 0.0 and x > mc[MC_FL_X_START]:
        ms[MS_FL_STARTED] = 1.0
    if ms[MS_FL_STARTED] != 0.0:
        ms[MS_FL_N_ELAPSED] += 1.0
        in_flight = cout[layout.C_FLIGHT] > 0.5
        if in_flight:
            ms[MS_FL_N_FLIGHT] += 1.0
        if in_flight or mc[MC_FL_STALE] == 0.0:
            ms[MS_FL_P] = ms[MS_FL_N_FLIGHT] / ms[MS_FL_N_ELAPSED]

    # metabolic energy (Bhargava 2004, explicit Euler at the tick)
    n_e = int(mc[MC_E_N_MUSCLES])
    leg_rate = 0.0
    fit_rate = mc[MC_E_HELD_RATE]
    for i in range(layout.N_MUSCLES):
        r = met.muscle_energy_rate(
            mc[MC_M + i], mc[MC_LAM + i], mc[MC_LOPT + i],
            cout[layout.C_STIM + i], cout[layout.C_ACT + i], cout[layout.C_LCE + i],
            cout[layout.C_VCE + i], cout[layout.C_FM + i], cout[layout.C_FCE + i],
        )
        if i < met.N_LEG_SAGITTAL:
            leg_rate += r
        if i < n_e:
            fit_rate += r
    ms[MS_E_TOTAL] += fit_rate * dt
    ms[MS_E_LEG] += leg_rate * dt
    if ms[MS_E_STARTED] == 0.0 and x > mc[MC_E_X_START]:
        ms[MS_E_STARTED] = 1.0
        ms[MS_E_START] = ms[MS_E_TOTAL]

    # gait-feature analysis (Fig. 5)
    gf.gait_features_update(mc, ms, MC_GF, MS_GF, sensors, leg_rate)

    ms[MS_T_LAST] = t
    ms[MS_T_END] = t
    ms[MS_X_LAST] = x


@njit(cache=True)
def _flat_gaussian(beta: float, alpha: float, err: float, flat: float) -> float:
    if abs(err) <= flat:
        return beta
    return beta * math.exp(-alpha * err * err)


@njit(cache=True)
def uses_time_varying_speed(mc: np.ndarray, ms: np.ndarray) -> bool:
    """True if the speed term uses the time-varying formula (command declared non-constant, or it changed)."""
    return mc[MC_CONSTANT_CMD] == 0.0 or ms[MS_CMD_CHANGED] != 0.0


@njit(cache=True)
def speed_term(mc: np.ndarray, ms: np.ndarray) -> float:
    """Speed component so far (constant-command or time-varying formula, see the module docstring)."""
    if ms[MS_SPD_STARTED] == 0.0:
        return 0.0
    if uses_time_varying_speed(mc, ms):
        if ms[MS_SPD_N] == 0.0:
            return 0.0
        msq = ms[MS_SPD_SQ_SUM] / ms[MS_SPD_N]
        if math.sqrt(msq) <= mc[MC_SPEED_FLAT]:
            return mc[MC_SPEED_BETA]
        return mc[MC_SPEED_BETA] * math.exp(-mc[MC_SPEED_ALPHA] * msq)
    elapsed = ms[MS_T_LAST] - ms[MS_SPD_T0]
    if elapsed <= 0.0:
        return 0.0
    v_mean = (ms[MS_X_LAST] - ms[MS_SPD_X0]) / elapsed
    return _flat_gaussian(mc[MC_SPEED_BETA], mc[MC_SPEED_ALPHA], v_mean - ms[MS_V_FIRST], mc[MC_SPEED_FLAT])


@njit(cache=True)
def cpg_term(mc: np.ndarray, ms: np.ndarray) -> float:
    """CPG prediction-error component so far."""
    if ms[MS_CPG_STARTED] == 0.0:
        return 0.0
    e = ms[MS_CPG_ERR]
    return mc[MC_CPG_BETA] * math.exp(-mc[MC_CPG_ALPHA] * e * e)


@njit(cache=True)
def posture_term(mc: np.ndarray, ms: np.ndarray) -> float:
    """Torso-posture component so far."""
    if ms[MS_POST_N] == 0.0:
        return 0.0
    return _flat_gaussian(mc[MC_POST_BETA], mc[MC_POST_ALPHA], ms[MS_POST_MEAN] * mc[MC_POST_SCALE], mc[MC_POST_FLAT])


@njit(cache=True)
def time_term(mc: np.ndarray, ms: np.ndarray) -> float:
    """Time-before-fall component so far."""
    return min(mc[MC_TIME_GAMMA], max(0.0, mc[MC_TIME_GAMMA] * ms[MS_T_END] / mc[MC_T_FINAL]))


@njit(cache=True)
def distance_term(mc: np.ndarray, ms: np.ndarray) -> float:
    """Distance component so far."""
    return min(mc[MC_DIST_GAMMA], mc[MC_DIST_SLOPE] * ms[MS_DIST_D])


@njit(cache=True)
def flight_term(mc: np.ndarray, ms: np.ndarray) -> float:
    """Flight-phase component so far (saturated for p_f ≥ 0.1)."""
    p = ms[MS_FL_P]
    if p >= mc[MC_FL_TARGET]:
        return mc[MC_FL_BETA]
    d = mc[MC_FL_TARGET] - p
    return mc[MC_FL_BETA] * math.exp(-mc[MC_FL_ALPHA] * d * d)


@njit(cache=True)
def energy_term(mc: np.ndarray, ms: np.ndarray) -> float:
    """Metabolic-energy component so far (0 before the start and while waist x ≤ 3 m)."""
    if ms[MS_E_STARTED] == 0.0:
        return 0.0
    dx = ms[MS_X_LAST] - mc[MC_E_X_START]
    if dx <= 0.0:
        return 0.0
    eps = (ms[MS_E_TOTAL] - ms[MS_E_START]) / dx / mc[MC_E_MASS]
    return mc[MC_E_BETA] * math.exp(-mc[MC_E_ALPHA] * eps * eps)


@njit(cache=True)
def fitness_components(mc: np.ndarray, ms: np.ndarray, out: np.ndarray) -> None:
    """Write the 7 components so far into ``out[0:7]`` (COMPONENT_NAMES order)."""
    out[FC_SPEED] = speed_term(mc, ms)
    out[FC_CPG] = cpg_term(mc, ms)
    out[FC_POSTURE] = posture_term(mc, ms)
    out[FC_TIME] = time_term(mc, ms)
    out[FC_DISTANCE] = distance_term(mc, ms)
    out[FC_FLIGHT] = flight_term(mc, ms)
    out[FC_ENERGY] = energy_term(mc, ms)


@njit(cache=True)
def fitness_total(mc: np.ndarray, ms: np.ndarray) -> float:
    """Sum of the 7 components so far (no allocation; for dense rewards)."""
    return (
        speed_term(mc, ms) + cpg_term(mc, ms) + posture_term(mc, ms) + time_term(mc, ms)
        + distance_term(mc, ms) + flight_term(mc, ms) + energy_term(mc, ms)
    )


@njit(cache=True)
def dense_reward_increment(mc: np.ndarray, ms: np.ndarray, previous_total: float) -> tuple[float, float]:
    """Per-step reward shaping: returns ``(fitness_total − previous_total, fitness_total)``.

    Summed over an episode the increments telescope to F(end) − F(reset); F(reset) = 250·exp(−450·0.1²) ≈ 2.78 (the
    flight term before its start), so Σ rewards = final fitness − 2.78 when ``previous_total`` starts at F(reset).
    """
    total = fitness_total(mc, ms)
    return total - previous_total, total


@njit(cache=True)
def running_mean_speed(mc: np.ndarray, ms: np.ndarray) -> float:
    """1 s trailing running mean of the waist speed [m/s] at the last tick (shorter span early; NaN before 2 ticks)."""
    count = int(ms[MS_RING_COUNT])
    if count < 2:
        return math.nan
    head = int(ms[MS_RING_HEAD])
    old = (head - (count - 1)) % RING_N
    return (ms[MS_RING_X + head] - ms[MS_RING_X + old]) / ((count - 1) * mc[MC_DT])


# --- Python side ----------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FitnessResult:
    """Fitness of one run (or a mean over runs): ``total`` = Σ ``components`` (keys: COMPONENT_NAMES)."""

    total: float
    components: dict[str, float]


def _constants_for(variant: str) -> FitnessConstants:
    if variant not in VARIANTS:
        raise ValueError(f"unknown fitness variant {variant!r}; expected one of {VARIANTS}")
    return CODE_FITNESS if variant == "code" else PAPER_FITNESS


def _resolve_windows(feature_window: tuple[float, float] | gf.FeatureWindows | None) -> gf.FeatureWindows:
    if feature_window is None:
        return gf.DEFAULT_WINDOWS
    if isinstance(feature_window, gf.FeatureWindows):
        return feature_window
    try:
        t0, t1 = (float(v) for v in feature_window)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"feature_window must be (t0, t1), a FeatureWindows or None; got {feature_window!r}") from exc
    return gf.FeatureWindows.for_window(t0, t1)


def make_constants(
    t_final: float = 70.0,
    variant: str = "code",
    constant_command: bool = True,
    feature_window: tuple[float, float] | gf.FeatureWindows | None = None,
    tracking_reference: str = "matched",
) -> np.ndarray:
    """Build the constants array ``mc`` (length N_MC) for :func:`metrics_update`. See :class:`EpisodeMetrics`."""
    try:
        t_final_s = float(t_final)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"t_final must be a positive finite number of seconds, got {t_final!r}") from exc
    if not (math.isfinite(t_final_s) and t_final_s > 0):
        raise ValueError(f"t_final must be a positive finite number of seconds, got {t_final!r}")
    if tracking_reference not in TRACKING_REFERENCES:
        raise ValueError(f"tracking_reference must be one of {TRACKING_REFERENCES}, got {tracking_reference!r}")
    fc = _constants_for(variant)
    windows = _resolve_windows(feature_window)
    mc = np.zeros(N_MC)
    mc[MC_T_FINAL] = t_final_s
    mc[MC_DT] = CONTROL_DT
    mc[MC_CONSTANT_CMD] = 1.0 if constant_command else 0.0
    mc[MC_TRACK_RAW] = 1.0 if tracking_reference == "raw" else 0.0
    mc[MC_SPEED_BETA] = fc.speed_beta
    mc[MC_SPEED_ALPHA] = fc.speed_alpha
    mc[MC_SPEED_FLAT] = fc.speed_flat_halfwidth
    mc[MC_SPEED_X_START] = fc.speed_start_x
    mc[MC_CPG_BETA] = fc.cpg_beta
    mc[MC_CPG_ALPHA] = fc.cpg_alpha
    mc[MC_CPG_X_START] = fc.cpg_start_x
    mc[MC_POST_BETA] = fc.posture_beta
    mc[MC_POST_ALPHA] = fc.posture_alpha
    mc[MC_POST_FLAT] = fc.posture_flat_halfwidth
    mc[MC_POST_SCALE] = fc.posture_unit_per_rad
    mc[MC_POST_X_START] = fc.posture_start_x
    mc[MC_TIME_GAMMA] = fc.time_gamma
    mc[MC_DIST_GAMMA] = fc.distance_gamma
    if fc.distance_slope_fixed > 0:
        mc[MC_DIST_SLOPE] = fc.distance_slope_fixed
    else:
        mc[MC_DIST_SLOPE] = fc.distance_gamma / (fc.distance_horizon_fraction * t_final_s)
    mc[MC_DIST_MIN_HEIGHT] = fc.distance_min_height
    mc[MC_FL_BETA] = fc.flight_beta
    mc[MC_FL_ALPHA] = fc.flight_alpha
    mc[MC_FL_TARGET] = fc.flight_target
    mc[MC_FL_X_START] = fc.flight_start_x
    mc[MC_FL_STALE] = 1.0 if fc.flight_stale_quirk else 0.0
    mc[MC_E_BETA] = fc.energy_beta
    mc[MC_E_ALPHA] = fc.energy_alpha
    mc[MC_E_X_START] = fc.energy_start_x
    mc[MC_E_MASS] = fc.energy_mass_kg
    mc[MC_E_N_MUSCLES] = layout.N_MUSCLES if fc.energy_all_muscles else met.N_LEG_SAGITTAL
    mc[MC_E_HELD_RATE] = met.HELD_MUSCLES_RATE_W if fc.energy_all_muscles else 0.0
    mc[MC_M:MC_M + layout.N_MUSCLES] = met.SAGITTAL_M_MTU
    mc[MC_LAM:MC_LAM + layout.N_MUSCLES] = met.SAGITTAL_SLOW_FRACTION
    mc[MC_LOPT:MC_LOPT + layout.N_MUSCLES] = met.SAGITTAL_L_OPT
    gf.fill_constants(mc, MC_GF, windows, CONTROL_DT)
    return mc


class EpisodeMetrics:
    """Online fitness and gait-feature accumulators of one run.

    Args:
        t_final: run horizon [s] (time term 300·t_end/t_final; code distance slope 300/(0.75·t_final)).
        variant: ``"code"`` (default, the original implementation that produced the paper's controller) or
            ``"paper"`` (the paper's text, docs/fitness.md#paper-and-code-variants).
        constant_command: True if the command is constant (original speed formula, as long as the command really
            never changes); False forces the time-varying formula.
        feature_window: gait-analysis windows: None (docs/fitness.md#gait-features defaults for 30 s runs: statistics
        9–29 s, flight
            accumulation from 4 s, speed between waist x = 10 and 30 m), a (t0, t1) pair (statistics over t0–t1,
            flight accumulated from max(0, t0 − 5), speed over the same time window; e.g. (4, 19) for a 20 s run), or a
            :class:`~coman_run_env.task.gait_features.FeatureWindows`.
        tracking_reference: ``"matched"`` (default) or ``"raw"``, the reference of the time-varying speed formula.

    ``mc`` / ``ms`` are the flat arrays the compiled simulation loop passes to :func:`metrics_update`.
    """

    def __init__(
        self,
        t_final: float = 70.0,
        variant: str = "code",
        constant_command: bool = True,
        feature_window: tuple[float, float] | gf.FeatureWindows | None = None,
        tracking_reference: str = "matched",
    ) -> None:
        self.t_final = float(t_final)
        self.variant = variant
        self.constant_command = bool(constant_command)
        self.windows = _resolve_windows(feature_window)
        self.tracking_reference = tracking_reference
        self.mc: np.ndarray = make_constants(t_final, variant, constant_command, self.windows, tracking_reference)
        self.ms: np.ndarray = np.zeros(N_MS)
        self._out = np.zeros(N_COMPONENTS)
        self.reset()

    def __repr__(self) -> str:
        return (
            f"EpisodeMetrics(t_final={self.t_final}, variant={self.variant!r}, "
            f"constant_command={self.constant_command}, feature_window={self.windows!r}, "
            f"tracking_reference={self.tracking_reference!r})"
        )

    def reset(self) -> None:
        """Clear all accumulators (start of a new run)."""
        metrics_reset(self.mc, self.ms)

    def update(self, sensors: np.ndarray, cout: np.ndarray, v_cmd: float, status: int = 0) -> None:
        """Accumulate one 1 ms tick (Python convenience around the compiled :func:`metrics_update`)."""
        metrics_update(self.mc, self.ms, sensors, cout, float(v_cmd), int(status))

    def fitness(self) -> FitnessResult:
        """The fitness so far (exact at any time; the run's fitness once it ended)."""
        fitness_components(self.mc, self.ms, self._out)
        comps = {name: float(self._out[i]) for i, name in enumerate(COMPONENT_NAMES)}
        return FitnessResult(total=float(sum(comps.values())), components=comps)

    def features(self) -> dict[str, float]:
        """Gait features (docs/fitness.md#gait-features) from the accumulators; see
        :func:`gait_features.read_features`."""
        return gf.read_features(self.mc, self.ms, MC_GF, MS_GF)

    def measurements(self) -> dict[str, float]:
        """The raw quantities behind the components (NaN where not started)."""
        ms = self.ms
        nan = float("nan")
        elapsed = ms[MS_T_LAST] - ms[MS_SPD_T0]
        dx = ms[MS_X_LAST] - self.mc[MC_E_X_START]
        out = {
            "mean_speed": (ms[MS_X_LAST] - ms[MS_SPD_X0]) / elapsed if ms[MS_SPD_STARTED] and elapsed > 0 else nan,
            "tracking_rms": math.sqrt(ms[MS_SPD_SQ_SUM] / ms[MS_SPD_N]) if ms[MS_SPD_N] > 0 else nan,
            "v_mean_1s": float(running_mean_speed(self.mc, ms)),
            "prediction_error": float(ms[MS_CPG_ERR]) if ms[MS_CPG_STARTED] else nan,
            "torso_pitch_mean": float(ms[MS_POST_MEAN]) if ms[MS_POST_N] > 0 else nan,
            "distance": float(ms[MS_DIST_D]),
            "flight_ratio": float(ms[MS_FL_P]),
            "energy_per_kg_m": (
                (ms[MS_E_TOTAL] - ms[MS_E_START]) / dx / self.mc[MC_E_MASS] if ms[MS_E_STARTED] and dx > 0 else nan
            ),
            "t_end": ms[MS_T_END],
        }
        return {k: float(v) for k, v in out.items()}

    @property
    def frozen(self) -> bool:
        """True once a non-zero status ended the run."""
        return bool(self.ms[MS_FROZEN])

    @property
    def t_end(self) -> float:
        """Time of the last tick, or of the tick at which the run stopped [s]."""
        return float(self.ms[MS_T_END])

    @property
    def command_changed(self) -> bool:
        """True if the command passed to update() ever differed from its first value."""
        return bool(self.ms[MS_CMD_CHANGED])

    @property
    def time_varying_scoring(self) -> bool:
        """True if the speed term uses the time-varying formula."""
        return bool(uses_time_varying_speed(self.mc, self.ms))


def aggregate(results: Sequence[FitnessResult], how: str = "mean") -> FitnessResult:
    """Combine per-run results: ``"mean"`` (the original's multi-speed fitness, docs/fitness.md#structure) or ``"sum"``
    (paper)."""
    if how not in ("mean", "sum"):
        raise ValueError(f"aggregate: how must be 'mean' or 'sum', got {how!r}")
    results = list(results)
    if not results:
        raise ValueError("aggregate: need at least one FitnessResult")
    scale = 1.0 / len(results) if how == "mean" else 1.0
    comps = {name: scale * sum(r.components[name] for r in results) for name in COMPONENT_NAMES}
    return FitnessResult(total=float(sum(comps.values())), components=comps)
