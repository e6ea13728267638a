"""The compiled accumulators of the 7-component running fitness of Harding et al., updated once per 1 ms tick.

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

Flat arrays, each generated from a :class:`~coman_run_env.layout.Block`: ``mc`` (:data:`CONSTANTS`, N_MC float64,
built by :func:`coman_run_env.task.fitness.make_constants`) holds t_final, Δt, the command flags, the shape constants
of each term (β, α, flat top, start x) resolved for the variant, the energy set (24 or 16 sagittal muscles, the
held-muscle rate), the 24-muscle table m_mtu / λ / l_opt and the gait-analysis constants (block ``gf``). ``ms``
(:data:`STATE`, N_MS float64, cleared by :func:`metrics_reset`) holds the accumulators of each term, the two
1001-sample ring buffers (waist x, command integral) and the gait-analysis block. Index names are the MC_* / MS_*
module constants (``MC_`` / ``MS_`` + the field name in capitals).

Stop: a non-zero ``status`` passed to :func:`metrics_update` marks the tick at which the run ended: t_end is set to that
tick's time and every accumulator freezes; that tick's sensors are not accumulated (they may be non-finite).
"""

from __future__ import annotations

import math

import numpy as np

from coman_run_env import layout
from coman_run_env.compiled import kernel
from coman_run_env.layout import block
from coman_run_env.task import gait_features as gf
from coman_run_env.task import metabolics as met

COMPONENT_NAMES: tuple[str, ...] = ("speed", "cpg", "posture", "time", "distance", "flight", "energy")
N_COMPONENTS = 7
FC_SPEED, FC_CPG, FC_POSTURE, FC_TIME, FC_DISTANCE, FC_FLIGHT, FC_ENERGY = range(7)

RING_N = 1001           # waist-x / command-integral ring buffer: 1 s span at 1 ms ticks (+1 sample)
CONTROL_DT = 0.001      # metrics update period = controller tick [s] (docs/controller.md#tick-order)

CONSTANTS = block("fitness_constants", n_muscles=layout.N_MUSCLES, n_gf_mc=gf.N_GF_MC)
"""The constants array ``mc`` of :func:`metrics_update`."""
(MC_T_FINAL, MC_DT, MC_CONSTANT_CMD, MC_TRACK_RAW, MC_SPEED_BETA, MC_SPEED_ALPHA, MC_SPEED_FLAT, MC_SPEED_X_START,
 MC_CPG_BETA, MC_CPG_ALPHA, MC_CPG_X_START, MC_POST_BETA, MC_POST_ALPHA, MC_POST_FLAT, MC_POST_SCALE,
 MC_POST_X_START, MC_TIME_GAMMA, MC_DIST_GAMMA, MC_DIST_SLOPE, MC_DIST_MIN_HEIGHT, MC_FL_BETA, MC_FL_ALPHA,
 MC_FL_TARGET, MC_FL_X_START, MC_FL_STALE, MC_E_BETA, MC_E_ALPHA, MC_E_X_START, MC_E_MASS, MC_E_N_MUSCLES,
 MC_E_HELD_RATE, MC_M, MC_LAM, MC_LOPT, MC_GF) = CONSTANTS.offsets()
N_MC = CONSTANTS.size
CONSTANTS.export(globals(), "MC_", "N_MC")

STATE = block("fitness_state", ring_n=RING_N, n_gf_ms=gf.N_GF_MS)
"""The accumulator array ``ms`` of :func:`metrics_update`."""
(MS_FROZEN, MS_STATUS, MS_N_TICKS, MS_T_LAST, MS_T_END, MS_X_LAST, MS_V_FIRST, MS_V_LAST, MS_CMD_CHANGED,
 MS_SPD_STARTED, MS_SPD_X0, MS_SPD_T0, MS_SPD_SQ_SUM, MS_SPD_N, MS_CMD_INT, MS_RING_HEAD, MS_RING_COUNT, MS_RING_X,
 MS_RING_C, MS_CPG_STARTED, MS_CPG_ERR, MS_POST_N, MS_POST_MEAN, MS_DIST_D, MS_FL_STARTED, MS_FL_N_ELAPSED,
 MS_FL_N_FLIGHT, MS_FL_P, MS_E_TOTAL, MS_E_STARTED, MS_E_START, MS_E_LEG, MS_GF) = STATE.offsets()
N_MS = STATE.size
STATE.export(globals(), "MS_", "N_MS")


# --- Compiled kernels -----------------------------------------------------------------------------------------------
@kernel
def metrics_reset(mc: np.ndarray, ms: np.ndarray) -> None:
    """Reset all accumulators of ``ms`` (length N_MS) for a new run."""
    for i in range(ms.shape[0]):
        ms[i] = 0.0
    gf.gait_features_reset(mc, ms, MC_GF, MS_GF)


@kernel
def _trailing_rate(ms: np.ndarray, ring: int, dt: float) -> float:
    """Mean rate of change over the trailing span of the ring buffer at ``ring`` (MS_RING_X: waist x [m] → speed
    [m/s]; MS_RING_C: command integral [m] → mean command [m/s]): (newest − oldest) / ((count − 1)·dt), with the
    tick ``dt`` [s]; NaN before 2 ticks."""
    count = int(ms[MS_RING_COUNT])
    if count < 2:
        return math.nan
    head = int(ms[MS_RING_HEAD])
    old = (head - (count - 1)) % RING_N
    return (ms[ring + head] - ms[ring + old]) / ((count - 1) * dt)


@kernel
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
        v_mean = _trailing_rate(ms, MS_RING_X, dt)
        ref = v_cmd if mc[MC_TRACK_RAW] != 0.0 else _trailing_rate(ms, MS_RING_C, dt)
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


@kernel
def _flat_gaussian(beta: float, alpha: float, err: float, flat: float) -> float:
    if abs(err) <= flat:
        return beta
    return beta * math.exp(-alpha * err * err)


@kernel
def uses_time_varying_speed(mc: np.ndarray, ms: np.ndarray) -> bool:
    """True if the speed term uses the time-varying formula (command declared non-constant, or it changed)."""
    return mc[MC_CONSTANT_CMD] == 0.0 or ms[MS_CMD_CHANGED] != 0.0


@kernel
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


@kernel
def cpg_term(mc: np.ndarray, ms: np.ndarray) -> float:
    """CPG prediction-error component so far."""
    if ms[MS_CPG_STARTED] == 0.0:
        return 0.0
    e = ms[MS_CPG_ERR]
    return mc[MC_CPG_BETA] * math.exp(-mc[MC_CPG_ALPHA] * e * e)


@kernel
def posture_term(mc: np.ndarray, ms: np.ndarray) -> float:
    """Torso-posture component so far."""
    if ms[MS_POST_N] == 0.0:
        return 0.0
    return _flat_gaussian(mc[MC_POST_BETA], mc[MC_POST_ALPHA], ms[MS_POST_MEAN] * mc[MC_POST_SCALE], mc[MC_POST_FLAT])


@kernel
def time_term(mc: np.ndarray, ms: np.ndarray) -> float:
    """Time-before-fall component so far."""
    return min(mc[MC_TIME_GAMMA], max(0.0, mc[MC_TIME_GAMMA] * ms[MS_T_END] / mc[MC_T_FINAL]))


@kernel
def distance_term(mc: np.ndarray, ms: np.ndarray) -> float:
    """Distance component so far."""
    return min(mc[MC_DIST_GAMMA], mc[MC_DIST_SLOPE] * ms[MS_DIST_D])


@kernel
def flight_term(mc: np.ndarray, ms: np.ndarray) -> float:
    """Flight-phase component so far (saturated for p_f ≥ 0.1)."""
    p = ms[MS_FL_P]
    if p >= mc[MC_FL_TARGET]:
        return mc[MC_FL_BETA]
    d = mc[MC_FL_TARGET] - p
    return mc[MC_FL_BETA] * math.exp(-mc[MC_FL_ALPHA] * d * d)


@kernel
def energy_term(mc: np.ndarray, ms: np.ndarray) -> float:
    """Metabolic-energy component so far (0 before the start and while waist x ≤ 3 m)."""
    if ms[MS_E_STARTED] == 0.0:
        return 0.0
    dx = ms[MS_X_LAST] - mc[MC_E_X_START]
    if dx <= 0.0:
        return 0.0
    eps = (ms[MS_E_TOTAL] - ms[MS_E_START]) / dx / mc[MC_E_MASS]
    return mc[MC_E_BETA] * math.exp(-mc[MC_E_ALPHA] * eps * eps)


@kernel
def fitness_components(mc: np.ndarray, ms: np.ndarray, out: np.ndarray) -> None:
    """Write the 7 components so far into ``out[0:7]`` (COMPONENT_NAMES order)."""
    out[FC_SPEED] = speed_term(mc, ms)
    out[FC_CPG] = cpg_term(mc, ms)
    out[FC_POSTURE] = posture_term(mc, ms)
    out[FC_TIME] = time_term(mc, ms)
    out[FC_DISTANCE] = distance_term(mc, ms)
    out[FC_FLIGHT] = flight_term(mc, ms)
    out[FC_ENERGY] = energy_term(mc, ms)


@kernel
def fitness_total(mc: np.ndarray, ms: np.ndarray) -> float:
    """Sum of the 7 components so far (no allocation; for dense rewards)."""
    return (
        speed_term(mc, ms) + cpg_term(mc, ms) + posture_term(mc, ms) + time_term(mc, ms)
        + distance_term(mc, ms) + flight_term(mc, ms) + energy_term(mc, ms)
    )


@kernel
def dense_reward_increment(mc: np.ndarray, ms: np.ndarray, previous_total: float) -> tuple[float, float]:
    """Per-step reward shaping: returns ``(fitness_total − previous_total, fitness_total)``.

    Summed over an episode the increments telescope to F(end) − F(reset); F(reset) = 250·exp(−450·0.1²) ≈ 2.78 (the
    flight term before its start), so Σ rewards = final fitness − 2.78 when ``previous_total`` starts at F(reset).
    """
    total = fitness_total(mc, ms)
    return total - previous_total, total


@kernel
def running_mean_speed(mc: np.ndarray, ms: np.ndarray) -> float:
    """1 s trailing running mean of the waist speed [m/s] at the last tick (shorter span early; NaN before 2 ticks)."""
    return _trailing_rate(ms, MS_RING_X, mc[MC_DT])


@kernel
def running_mean_command(mc: np.ndarray, ms: np.ndarray) -> float:
    """1 s trailing mean of the scored command [m/s] at the last tick, over the same span as
    :func:`running_mean_speed` (the time-varying speed term's matched reference); NaN before 2 ticks."""
    return _trailing_rate(ms, MS_RING_C, mc[MC_DT])


def speed_error_sums(ms: np.ndarray) -> tuple[float, int]:
    """(Σ e², number of ticks) of the time-varying speed term so far: e = 1 s mean speed − 1 s mean command [m/s],
    summed over the ticks from the speed start (docs/fitness.md#time-varying-commands)."""
    return float(ms[MS_SPD_SQ_SUM]), int(ms[MS_SPD_N])
