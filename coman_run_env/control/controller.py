"""The neuromuscular controller: one compiled 1 ms tick composing gait state, delays, CPG, reflexes and muscles.

Per tick (docs/controller.md#tick-order), at sensor time t (first call at t = 1 ms, then every 1 ms):

1. gait state machine on the previous tick's filtered forces and foot pitch (strike/take-off events, n_s, s_R);
2. forward kinematics of the internal model (COM, soles, foot pitch, d̃) and the torso pitch estimate;
3. foot/toe force filtering (clamp 700 N, 50 ms mean);
4. lower body: delayed signals (sensor signals of this tick, muscle states of the previous tick) → reference
   pipeline (control.reference: the speed estimate v̂, then the set's reference stages) → speed laws (v_ref replaced
   by v_c until the 6th strike) → the set's τ stages → CPG → leg stimulations;
5. upper body: arm stimulations; then all 24 stimulations: optional noise S ← clamp(S (1 + n)); muscles; joint
   torque references = muscle torques + low-passed soft-limit torques.

Everything lives in three flat float64 arrays, each described by a layout.Block: ``cp`` (constants,
:data:`CONSTANTS`, then the reference pipeline's stage table: :func:`build_kernel_params`), ``cs`` (state,
:data:`STATE`, then the stages' state: :func:`initial_controller_state`) and ``cout`` (outputs, layout.COUT).
:func:`controller_tick` is callable from other numba functions; :class:`NeuromuscularController` is the Python
wrapper (two instances never share state).
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np

from coman_run_env.compiled import kernel

from .. import layout as L
from ..layout import block
from ..params import SPEED, ControllerParams
from . import cpg as C
from . import delays as D
from . import gait_state as G
from . import muscles as M
from . import reflexes as R
from .reference import (
    CONTEXT,
    PHASE_REFERENCE,
    PHASE_TAU,
    RC_ON_LAWS,
    RC_SIZE,
    RC_TAU,
    RC_TAU_V,
    RC_TICK,
    RC_V,
    RC_V_C,
    RC_V_HAT,
    RC_V_HAT_PREV,
    TAU_FLOOR,
    run_stages,
    stage_table,
)
from .speed_laws import eval_speed_laws

__all__ = ["NeuromuscularController", "controller_tick", "build_kernel_params", "initial_controller_state",
           "stim_noise_nodes", "stim_noise_at", "StimNoise", "STIM_NOISE", "CONSTANTS", "STATE", "CP_SIZE", "CS_SIZE",
           "cs_layout", "cp_layout"]

DT = M.HILL.dt
LAW_OVERRIDE_OFF = 0.0            # the parameter set's speed laws
LAW_OVERRIDE_AFTER_SWITCH = 1.0   # the override block from the strike that switches the laws to v_ref (the 6th)
LAW_OVERRIDE_ALWAYS = 2.0         # the override block from the first tick
N_SUB = M.HILL.n_substeps


class StimNoise(NamedTuple):
    """Optimisation-only stimulation noise (docs/controller.md#stimulation-noise-and-bounds; controller_params.json
    ``muscle_noise...``)."""

    amplitude: float = 0.05       # nodes uniform in [−0.05, 0.05] [-]
    node_period: float = 0.1      # one node every 0.1 s [s]


STIM_NOISE = StimNoise()

# ------------------------------------------------------------------------------------------------- cp layout
CONSTANTS = block("controller_constants", n_laws=L.N_LAWS, n_cpg_constants=len(C.CPG_CONST_NAMES),
                  n_reflex_params=len(R.REFLEX_PARAM_NAMES), tab_size=M.TAB_SIZE,
                  n_joints=L.N_JOINTS, kin_size=G.KIN_SIZE)
"""The fixed part of ``cp``; the reference pipeline's stage table (control.reference) follows it, at CP_STAGES."""
(CP_LAWS, CP_THETA_REF, CP_PHI_H_REF, CP_K_PHI_K, CP_V_C, CP_CPG_HEAD, CP_N_SWITCH, CP_LAW_OVERRIDE, CP_MIN_STANCE,
 CP_V_HAT_ALPHA, CP_LAWS_OVERRIDE, CP_V_RESIDUAL, CP_LAW_RESIDUAL, CP_CPG, CP_REFLEX, CP_MUSCLE_TABLE, CP_SOFT_LIMITS,
 CP_KINEMATIC_MODEL) = CONSTANTS.offsets()
CP_SIZE = CONSTANTS.size
CONSTANTS.export(globals(), "CP_", "CP_SIZE")
CP_STAGES = CP_SIZE
CP_MUSCLE, CP_SOFT, CP_KIN = CP_MUSCLE_TABLE, CP_SOFT_LIMITS, CP_KINEMATIC_MODEL

# ------------------------------------------------------------------------------------------------- cs layout
DL_N = D.DELAY_L.buffer_len
DM_N = D.DELAY_M.buffer_len
DS_N = D.DELAY_S.buffer_len
STATE = block("controller_state", gs_size=G.GS_SIZE, cpg_size=C.CPG_SIZE, dl_n=DL_N, n_l_signals=len(D.L_SIGNALS),
              dm_n=DM_N, n_m_signals=len(D.M_SIGNALS), ds_n=DS_N, n_s_signals=len(D.S_SIGNALS),
              state_size=M.STATE_SIZE, n_joints=L.N_JOINTS, context_size=CONTEXT.size,
              n_seg=G.N_SEG, mw_size=M.MW_SIZE)
"""The fixed part of ``cs``; the reference stages' state follows it, at CS_STAGES."""
(CS_TICK, CS_GAIT, CS_CPG, CS_DELAY_L, CS_DELAY_M, CS_DELAY_S, CS_MUSCLES, CS_SOFT_LIMITS, CS_V_REF, CS_V_HAT,
 CS_CONTEXT, CS_SCRATCH, CS_MWORK) = STATE.offsets()
CS_SIZE = STATE.size
STATE.export(globals(), "CS_", "CS_SIZE")
CS_STAGES = CS_SIZE
CS_DL, CS_DM, CS_DS, CS_MUS, CS_SOFT = CS_DELAY_L, CS_DELAY_M, CS_DELAY_S, CS_MUSCLES, CS_SOFT_LIMITS

_SOFT_F = DT / M.SOFT_LIMIT_TAU
_INV_LEG = 1.0 / G.GAIT.leg_length
_LOPT_TA = M.LEG_MUSCLE_TABLE[L.TA].l_opt
_INV_F = tuple(1.0 / m.F_max for m in M.LEG_MUSCLE_TABLE)
_INV_F_SOL, _INV_F_TA, _INV_F_GAS, _INV_F_VAS, _INV_F_HAM, _INV_F_GLU, _INV_F_HFL, _INV_F_RF = _INV_F
_NOISE_PERIOD = STIM_NOISE.node_period


def cp_layout() -> dict[str, tuple[int, int]]:
    """Blocks of the fixed part of ``cp``: name → (offset, length)."""
    return CONSTANTS.layout()


def cs_layout() -> dict[str, tuple[int, int]]:
    """Blocks of the fixed part of ``cs``: name → (offset, length)."""
    return STATE.layout()


def build_kernel_params(params: ControllerParams) -> np.ndarray:
    """The constant array ``cp`` of :func:`controller_tick` for a parameter set: parameters, fixed tables, then the
    reference pipeline's stage table."""
    cp = np.zeros(CP_SIZE)
    view = functools.partial(CONSTANTS.view, cp)
    view("laws")[:] = params.speed_law_coefficients()
    eff = params.effective_constants()
    cp[CP_THETA_REF] = eff["theta_ref"]
    cp[CP_PHI_H_REF] = eff["phi_h_ref"]
    cp[CP_K_PHI_K] = eff["k_phi_k"]
    cp[CP_V_C] = params.v_c
    cp[CP_CPG_HEAD] = 1.0 if params.cpg_input_variant == "head" else 0.0
    cp[CP_N_SWITCH] = SPEED.switch_after_strikes
    cp[CP_MIN_STANCE] = params.min_stance
    cp[CP_V_HAT_ALPHA] = DT / SPEED.speed_estimate_tau
    view("cpg")[:] = [params[n] for n in C.CPG_CONST_NAMES]
    view("reflex")[:] = [params[n] for n in R.REFLEX_PARAM_NAMES]
    view("muscle_table")[:] = M.build_muscle_table()
    view("soft_limits")[:] = M.build_soft_limit_table()
    view("kinematic_model")[:] = G.build_kinematic_table()
    table, _ = stage_table(params.reference)
    return np.concatenate([cp, table])


def initial_controller_state(params: ControllerParams | None = None) -> np.ndarray:
    """The initial state ``cs``: both legs in swing, CPG at rest, delay buffers zero, l_ce = l_opt, A = 0, and the
    state of ``params``' reference stages (none without ``params``)."""
    n_stages = stage_table(params.reference)[1] if params is not None else 0
    cs = np.zeros(CS_SIZE + n_stages)
    view = functools.partial(STATE.view, cs[:CS_SIZE])
    view("gait")[:] = G.init_gait_state()
    view("cpg")[:] = C.init_cpg_state()
    view("muscles")[:] = M.init_muscle_state()
    return cs


# ------------------------------------------------------------------------------------------------- the kernel
@kernel
def _add_law_residual(cp: np.ndarray, laws: np.ndarray) -> None:
    """laws[i] += r_i for the non-zero residuals r of cp's law_residual block, floored at TAU_FLOOR (τ) or 0 (the
    gains, the laws' own clamp); a zero residual leaves its law untouched (bit for bit)."""
    for i in range(L.N_LAWS):
        r = cp[CP_LAW_RESIDUAL + i]
        if r != 0.0:
            laws[i] = max(laws[i] + r, TAU_FLOOR if i == 0 else 0.0)


def _leg_slot(signals: tuple[str, ...], name: str) -> int:
    """Buffer index of the right leg's signal ``name + "_r"`` in a delay class's signal list (D.L_SIGNALS,
    D.M_SIGNALS or D.S_SIGNALS order); the left leg's buffer is the next one."""
    i = signals.index(name + "_r")
    if signals[i + 1: i + 2] != (name + "_l",):
        raise ValueError(f"delay signal {name}_l must follow {name}_r, got {signals}")
    return i


_L_TA, _L_SOL, _L_GAS = (_leg_slot(D.L_SIGNALS, n) for n in ("lce_TA", "F_SOL", "F_GAS"))
_M_QK, _M_DQK, _M_VAS = (_leg_slot(D.M_SIGNALS, n) for n in ("q_knee", "dq_knee", "F_VAS"))
_S_QH, _S_DQH, _S_HAM, _S_GLU = (_leg_slot(D.S_SIGNALS, n) for n in ("q_hip", "dq_hip", "F_HAM", "F_GLU"))
_S_THETA = D.S_SIGNALS.index("torso_pitch")
_S_OMEGA = D.S_SIGNALS.index("torso_rate")


@kernel
def _delayed_leg_signals(cs: np.ndarray, ms: np.ndarray, q: np.ndarray, dq: np.ndarray, k: int, side: int,
                         torso: tuple) -> tuple:
    """Push tick ``k``'s samples of one leg's delayed signals (side 0 = right, 1 = left) into their buffers in ``cs``
    and return the delayed values in the order of R.leg_stimulations' ``signals``: F̃ of SOL, GAS, VAS, HAM, GLU
    [-], TA's l̃_ce [-], knee angle [rad] and rate [rad/s], hip angle [rad] and rate [rad/s], then ``torso``
    (the delayed torso pitch [rad] and rate [rad/s], shared by both legs).

    Muscle signals are sampled from the muscle state ``ms`` (the previous tick's), joint signals from this tick's
    ``q`` and ``dq``; F̃ = F_m/F_max and l̃_ce = l_ce/l_opt are normalised after the delay."""
    hl = k % DL_N
    hm = k % DM_N
    hs = k % DS_N
    lce = M.ST_LCE + (L.M_LEG_R if side == 0 else L.M_LEG_L)
    fm = M.ST_FM + (L.M_LEG_R if side == 0 else L.M_LEG_L)
    jk = L.J_KNEE_R if side == 0 else L.J_KNEE_L
    jh = L.J_HIP_R if side == 0 else L.J_HIP_L
    l_ta = D.delay_line(cs, CS_DL + (_L_TA + side) * DL_N, DL_N, hl, ms[lce + L.TA]) / _LOPT_TA
    f_sol = D.delay_line(cs, CS_DL + (_L_SOL + side) * DL_N, DL_N, hl, ms[fm + L.SOL]) * _INV_F_SOL
    f_gas = D.delay_line(cs, CS_DL + (_L_GAS + side) * DL_N, DL_N, hl, ms[fm + L.GAS]) * _INV_F_GAS
    qk = D.delay_line(cs, CS_DM + (_M_QK + side) * DM_N, DM_N, hm, q[jk])
    dqk = D.delay_line(cs, CS_DM + (_M_DQK + side) * DM_N, DM_N, hm, dq[jk])
    f_vas = D.delay_line(cs, CS_DM + (_M_VAS + side) * DM_N, DM_N, hm, ms[fm + L.VAS]) * _INV_F_VAS
    qh = D.delay_line(cs, CS_DS + (_S_QH + side) * DS_N, DS_N, hs, q[jh])
    dqh = D.delay_line(cs, CS_DS + (_S_DQH + side) * DS_N, DS_N, hs, dq[jh])
    f_ham = D.delay_line(cs, CS_DS + (_S_HAM + side) * DS_N, DS_N, hs, ms[fm + L.HAM]) * _INV_F_HAM
    f_glu = D.delay_line(cs, CS_DS + (_S_GLU + side) * DS_N, DS_N, hs, ms[fm + L.GLU]) * _INV_F_GLU
    return (f_sol, f_gas, f_vas, f_ham, f_glu, l_ta, qk, dqk, qh, dqh, torso[0], torso[1])


@kernel
def controller_tick(cp: np.ndarray, cs: np.ndarray, sensors: np.ndarray, v_ref: float, stim_noise: np.ndarray,
                    cout: np.ndarray) -> None:
    """One 1 ms controller tick (see the module docstring for the order).

    Args:
        cp: constants from :func:`build_kernel_params`; cs: state (updated in place).
        sensors: float64[layout.N_SENSORS], true model state at this tick's time t = sensors[S_T].
        v_ref: target speed [m/s] for this tick. The set's reference stages shape it from the first tick (result
            in cs[CS_V_REF], speed estimate in cs[CS_V_HAT]); the laws use v_c instead until the 6th strike.
        stim_noise: float64[24] multiplicative noise n (zeros when off), layout.MUSCLE_NAMES order.
        cout: float64[layout.N_COUT], written fully.
    """
    t = sensors[L.S_T]
    k = int(cs[CS_TICK])
    g = cs[CS_GAIT: CS_GAIT + G.GS_SIZE]
    cg = cs[CS_CPG: CS_CPG + C.CPG_SIZE]
    ms = cs[CS_MUS: CS_MUS + M.STATE_SIZE]
    q = sensors[L.S_Q: L.S_Q + L.N_JOINTS]
    dq = sensors[L.S_DQ: L.S_DQ + L.N_JOINTS]

    # 1. gait state machine (previous tick's forces and foot pitch)
    G.gait_transitions(g, t, cp[CP_MIN_STANCE])
    stance_r = g[G.G_STANCE] > 0.5
    stance_l = g[G.G_STANCE + 1] > 0.5
    flight = (not stance_r) and (not stance_l)
    double = stance_r and stance_l
    n_s = g[G.G_N_STRIKES]
    s_r = g[G.G_SUPPORT_R]
    strike_r = g[G.G_EV_STRIKE] > 0.5
    strike_l = g[G.G_EV_STRIKE + 1] > 0.5

    # 2. internal kinematics
    wp = sensors[L.S_WAIST_PITCH]
    ws = sensors[L.S_WAISTSAG_Q]
    mwork = cs[CS_MWORK: CS_SIZE]
    trig = mwork[M.MW_TRIG: M.MW_SIZE]                   # cos/sin q, shared by the kinematics and the muscles
    M.joint_trig(q, trig)
    x_com, _z_com, x_sole_r, x_sole_l, pitch_r, pitch_l = G.kinematics(
        cp[CP_KIN: CP_SIZE], q, wp, ws, cs[CS_SCRATCH: CS_MWORK], trig)
    g[G.G_PITCH] = pitch_r
    g[G.G_PITCH + 1] = pitch_l
    d_r = (x_com - x_sole_r) * _INV_LEG
    d_l = (x_com - x_sole_l) * _INV_LEG
    theta = wp + ws
    omega = sensors[L.S_WAIST_RATE] + sensors[L.S_WAISTSAG_DQ]

    # 3. foot force filtering (used by the next tick's state machine)
    G.force_filter(g, sensors[L.S_F_SOLE_R], sensors[L.S_F_TOE_R], sensors[L.S_F_SOLE_L], sensors[L.S_F_TOE_L])

    # 4. lower body: delayed signals
    hs = k % DS_N
    torso = (D.delay_line(cs, CS_DS + _S_THETA * DS_N, DS_N, hs, theta),
             D.delay_line(cs, CS_DS + _S_OMEGA * DS_N, DS_N, hs, omega))
    signals_r = _delayed_leg_signals(cs, ms, q, dq, k, 0, torso)
    signals_l = _delayed_leg_signals(cs, ms, q, dq, k, 1, torso)

    # reference pipeline and speed laws (v_c until the 6th strike)
    v_c = cp[CP_V_C]
    switched = n_s >= cp[CP_N_SWITCH] - 0.5
    coef = cp[CP_LAWS: CP_LAWS + 3 * L.N_LAWS]
    stages = cp[CP_STAGES:]
    stage_state = cs[CS_STAGES:]
    vx = sensors[L.S_WAIST_VX]
    if k > 0:
        v_hat = cs[CS_V_HAT] + cp[CP_V_HAT_ALPHA] * (vx - cs[CS_V_HAT])
    else:
        v_hat = vx
    rc = cs[CS_CONTEXT: CS_CONTEXT + RC_SIZE]
    rc[RC_V] = v_ref
    rc[RC_V_HAT] = v_hat
    rc[RC_V_HAT_PREV] = cs[CS_V_HAT] if k > 0 else vx
    rc[RC_TICK] = k
    rc[RC_V_C] = v_c
    cs[CS_V_HAT] = v_hat
    run_stages(PHASE_REFERENCE, stages, stage_state, rc, coef)
    v_in = rc[RC_V] + cp[CP_V_RESIDUAL]                 # residual hook (+ 0.0 changes no bit)
    rc[RC_V] = v_in
    cs[CS_V_REF] = v_in
    v_eff = v_in if switched else v_c
    laws = cout[L.C_LAWS: L.C_LAWS + L.N_LAWS]
    ov = cp[CP_LAW_OVERRIDE]
    blk = CP_LAWS_OVERRIDE if ov > 1.5 or (ov > 0.5 and switched) else CP_LAWS
    eval_speed_laws(cp[blk: blk + 3 * L.N_LAWS], v_eff - v_c, laws)
    rc[RC_TAU] = laws[0]
    rc[RC_TAU_V] = laws[0]                               # τ(v): its law at the reference, before the τ stages
    rc[RC_ON_LAWS] = 1.0 if switched and blk == CP_LAWS else 0.0   # τ stages act on the set's own laws only
    run_stages(PHASE_TAU, stages, stage_state, rc, coef)
    laws[0] = rc[RC_TAU]
    if switched:                                         # residual hook: law outputs, after the τ stages
        _add_law_residual(cp, laws)

    # CPG
    C.cpg_tick(cg, cp[CP_CPG: CP_REFLEX], laws[0], t, DT, strike_r, strike_l, flight, s_r, n_s,
               cp[CP_CPG_HEAD] > 0.5)
    y1 = max(cg[C.C_X], 0.0)
    y2 = max(cg[C.C_X + 1], 0.0)
    y3 = max(cg[C.C_X + 2], 0.0)
    y4 = max(cg[C.C_X + 3], 0.0)
    y5 = max(cg[C.C_X + 4], 0.0)
    y6 = max(cg[C.C_X + 5], 0.0)

    # leg stimulations
    rp = cp[CP_REFLEX: CP_MUSCLE]
    theta_ref = cp[CP_THETA_REF]
    phi_h_ref = cp[CP_PHI_H_REF]
    k_phi_k = cp[CP_K_PHI_K]
    d_sp = rp[R.R_D_SP]
    d_si = rp[R.R_D_SI]
    stim = cout[L.C_STIM: L.C_STIM + L.N_MUSCLES]
    refs = (theta_ref, phi_h_ref, k_phi_k)
    R.leg_stimulations(rp, laws, refs, (stance_r, d_r > d_si or (double and d_r > 0.0), d_r < d_sp),
                       signals_r, (y5, y1, y2, y4, y6), stim, L.M_LEG_R)
    R.leg_stimulations(rp, laws, refs, (stance_l, d_l > d_si or (double and d_l > 0.0), d_l < d_sp),
                       signals_l, (y2, y4, y5, y1, y3), stim, L.M_LEG_L)

    # 5. upper body
    R.arm_stimulations(q[L.J_HIP_R], q[L.J_HIP_L], q[L.J_SH_R], q[L.J_ELB_R], q[L.J_SH_L], q[L.J_ELB_L], stim)

    # noise, muscles, torques
    R.apply_noise(stim, stim_noise)
    tau = cout[L.C_TAU_REF: L.C_TAU_REF + L.N_JOINTS]
    M.muscles_step_trig(cp[CP_MUSCLE: CP_SOFT], ms, stim, q, DT, N_SUB, tau, mwork)
    for j in range(L.N_JOINTS):
        o = CP_SOFT + 3 * j
        raw = M.soft_limit_raw(q[j], dq[j], cp[o], cp[o + 1], cp[o + 2])
        f = (_SOFT_F * raw + cs[CS_SOFT + j]) / (1.0 + _SOFT_F)
        cs[CS_SOFT + j] = f
        tau[j] += f

    # outputs
    for i in range(L.N_MUSCLES):
        cout[L.C_ACT + i] = ms[M.ST_A + i]
        cout[L.C_LCE + i] = ms[M.ST_LCE + i]
        cout[L.C_VCE + i] = ms[M.ST_VCE + i]
        cout[L.C_FM + i] = ms[M.ST_FM + i]
        cout[L.C_FCE + i] = ms[M.ST_FCE + i]
    cout[L.C_STANCE_R] = 1.0 if stance_r else 0.0
    cout[L.C_STANCE_L] = 1.0 if stance_l else 0.0
    cout[L.C_STRIKE_R] = g[G.G_EV_STRIKE]
    cout[L.C_STRIKE_L] = g[G.G_EV_STRIKE + 1]
    cout[L.C_TAKEOFF_R] = g[G.G_EV_TAKEOFF]
    cout[L.C_TAKEOFF_L] = g[G.G_EV_TAKEOFF + 1]
    cout[L.C_N_STRIKES] = n_s
    cout[L.C_FLIGHT] = 1.0 if flight else 0.0
    cout[L.C_SUPPORT_R] = s_r
    for i in range(6):
        cout[L.C_CPG_X + i] = cg[C.C_X + i]
    cout[L.C_PRED_ERR_MEAN] = cg[C.C_ERR_MEAN]
    cout[L.C_PRED_ERR_COUNT] = cg[C.C_ERR_COUNT]
    cout[L.C_TORSO_PITCH_EST] = theta
    cout[L.C_V_REF_EFF] = v_eff
    cout[L.C_D_TILDE_R] = d_r
    cout[L.C_D_TILDE_L] = d_l
    ph_r, ph_l = C.leg_phases(cg)
    cout[L.C_CPG_PHASE_R] = ph_r
    cout[L.C_CPG_PHASE_L] = ph_l
    cs[CS_TICK] = k + 1


# ------------------------------------------------------------------------------------------------- stimulation noise
def stim_noise_nodes(rng: np.random.Generator, duration_s: float, n: int = L.N_MUSCLES) -> np.ndarray:
    """Noise nodes for ``duration_s`` seconds: float64[n_nodes, n], uniform in [−0.05, 0.05], one row every 0.1 s
    starting at t = 0 (n_nodes = ⌈duration/0.1⌉ + 2, so that :func:`stim_noise_at` covers the whole duration)."""
    n_nodes = int(math.ceil(max(float(duration_s), 0.0) / _NOISE_PERIOD - 1e-9)) + 2
    a = STIM_NOISE.amplitude
    return rng.uniform(-a, a, size=(n_nodes, n))


@kernel
def stim_noise_at(nodes: np.ndarray, t: float, out: np.ndarray) -> None:
    """Piecewise-linear interpolation of the noise nodes at time t [s] into out[:] (held at the last node after the
    end)."""
    n_nodes = nodes.shape[0]
    x = t / _NOISE_PERIOD
    if x < 0.0:
        x = 0.0
    i = int(math.floor(x))
    if i >= n_nodes - 1:
        for m in range(out.shape[0]):
            out[m] = nodes[n_nodes - 1, m]
        return
    f = x - i
    for m in range(out.shape[0]):
        out[m] = nodes[i, m] * (1.0 - f) + nodes[i + 1, m] * f


# ------------------------------------------------------------------------------------------------- Python wrapper
class NeuromuscularController:
    """The controller with its own state arrays (no shared state between instances).

    Attributes:
        params: the :class:`~coman_run_env.params.ControllerParams` it was built from.
        cp: constants (float64[CP_SIZE]); cs: state (float64[CS_SIZE]); cout: outputs (float64[layout.N_COUT]).
    """

    def __init__(self, params: ControllerParams) -> None:
        if not isinstance(params, ControllerParams):
            raise TypeError(f"params must be a ControllerParams, got {type(params).__name__}")
        self.params = params
        self.cp = build_kernel_params(params)
        self._cs0 = initial_controller_state(params)
        self.cs = self._cs0.copy()
        self.cout = np.zeros(L.N_COUT)
        self._no_noise = np.zeros(L.N_MUSCLES)

    def reset(self) -> None:
        """Restore the initial state exactly (in place: arrays handed out before stay valid)."""
        self.cs[:] = self._cs0
        self.cout[:] = 0.0
        self._no_noise[:] = 0.0

    def tick(self, sensors: np.ndarray, v_ref: float, stim_noise: np.ndarray | None = None) -> np.ndarray:
        """One tick; returns ``cout`` (a view, overwritten by the next tick)."""
        if sensors.shape != (L.N_SENSORS,) or sensors.dtype != np.float64:
            raise ValueError(f"sensors must be float64[{L.N_SENSORS}], got {sensors.dtype}{sensors.shape}")
        if not math.isfinite(v_ref):
            raise ValueError(f"v_ref must be finite, got {v_ref!r}")
        noise = self._no_noise if stim_noise is None else np.ascontiguousarray(stim_noise, dtype=np.float64)
        if noise.shape != (L.N_MUSCLES,):
            raise ValueError(f"stim_noise must have shape ({L.N_MUSCLES},), got {noise.shape}")
        controller_tick(self.cp, self.cs, sensors, float(v_ref), noise, self.cout)
        return self.cout

    @property
    def shaped_reference(self) -> float:
        """The reference the speed laws were last given [m/s]: the command after the reference stages."""
        return float(self.cs[CS_V_REF])

    @property
    def speed_estimate(self) -> float:
        """The speed estimate v̂ after the last tick [m/s]: the waist's forward speed, low-passed."""
        return float(self.cs[CS_V_HAT])

    def override_speed_laws(self, values: np.ndarray, *, hold_until_switch: bool = True) -> None:
        """Replace the 8 speed laws (SPEED_LAW_NAMES order, physical units) by constants, from the next tick.

        Each law becomes the constant ``value`` (override coefficients K = value, L = M = 0); the §11 clamps (≥ 0)
        still apply, and the τ stages of the reference pipeline do not act on overridden laws.

        Args:
            values: float[8], finite.
            hold_until_switch: True: before the strike that switches the laws to v_ref (the 6th) the controller keeps
                its own laws at v_c (the paper's start-up rule, docs/controller.md#speed-laws) and the override acts
                from that
                strike on. False: from the next tick, start-up included.
        """
        v = np.asarray(values, dtype=np.float64).reshape(-1)
        if v.shape != (L.N_LAWS,):
            raise ValueError(f"expected {L.N_LAWS} speed-law values {L.SPEED_LAW_NAMES}, got shape {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"speed-law values must be finite, got {v}")
        block = CONSTANTS.view(self.cp[:CP_SIZE], "laws_override")
        block[:] = 0.0
        block[0::3] = v
        self.cp[CP_LAW_OVERRIDE] = LAW_OVERRIDE_AFTER_SWITCH if hold_until_switch else LAW_OVERRIDE_ALWAYS

    def set_residuals(self, v_residual: float = 0.0, law_residual: np.ndarray | None = None) -> None:
        """The residual hook, from the next tick: ``v_residual`` [m/s] is added to the shaped reference after the
        reference stages (the reference the speed laws and the τ stages see), ``law_residual`` (float[8],
        SPEED_LAW_NAMES order, physical units) to the 8 law outputs after the τ stages, floored at TAU_FLOOR for τ
        and 0 for the gains. Both act on the laws only from the 6th strike on (before it the laws hold at v_c).
        Zero residuals (the default) leave every bit of the trajectory unchanged."""
        if not math.isfinite(v_residual):
            raise ValueError(f"v_residual must be finite, got {v_residual!r}")
        r = np.zeros(L.N_LAWS) if law_residual is None else np.asarray(law_residual, dtype=np.float64).reshape(-1)
        if r.shape != (L.N_LAWS,) or not np.all(np.isfinite(r)):
            raise ValueError(f"law_residual must be {L.N_LAWS} finite values {L.SPEED_LAW_NAMES}, got {r}")
        self.cp[CP_V_RESIDUAL] = float(v_residual)
        CONSTANTS.view(self.cp[:CP_SIZE], "law_residual")[:] = r

    def restore_speed_laws(self) -> None:
        """Undo :meth:`override_speed_laws`: the parameter set's laws act again from the next tick."""
        self.cp[CP_LAW_OVERRIDE] = LAW_OVERRIDE_OFF
