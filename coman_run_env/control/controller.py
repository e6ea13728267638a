"""The neuromuscular controller: one compiled 1 ms tick composing gait state, delays, CPG, reflexes and muscles.

Per tick (CONTROLLER.md §0), at sensor time t (first call at t = 1 ms, then every 1 ms):

1. gait state machine on the previous tick's filtered forces and foot pitch (strike/take-off events, n_s, s_R);
2. forward kinematics of the internal model (COM, soles, foot pitch, d̃) and the torso pitch estimate;
3. foot/toe force filtering (clamp 700 N, 50 ms mean);
4. lower body: delayed signals (sensor signals of this tick, muscle states of the previous tick) → speed laws
   (v_ref replaced by v_c until the 6th strike) → CPG → leg stimulations;
5. upper body: arm stimulations; then all 24 stimulations: optional noise S ← clamp(S (1 + n)); muscles; joint
   torque references = muscle torques + low-passed soft-limit torques.

Everything lives in three flat float64 arrays: ``cp`` (constants: :func:`build_kernel_params`), ``cs`` (state:
:func:`initial_controller_state`) and ``cout`` (outputs, layout.C_*). :func:`controller_tick` is callable from other
numba functions; :class:`NeuromuscularController` is the Python wrapper (two instances never share state).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from .. import layout as L
from ..params import COMMAND_LEAD_WINDOW_RANGE, SPEED, ControllerParams, eval_speed_laws, speed_law_value
from . import cpg as C
from . import delays as D
from . import gait_state as G
from . import muscles as M
from . import reflexes as R

__all__ = ["NeuromuscularController", "controller_tick", "build_kernel_params", "initial_controller_state",
           "stim_noise_nodes", "stim_noise_at", "StimNoise", "STIM_NOISE", "CP_SIZE", "CS_SIZE", "cs_layout",
           "cp_layout"]

DT = M.HILL.dt
LAW_OVERRIDE_OFF = 0.0            # the parameter set's speed laws
LAW_OVERRIDE_AFTER_SWITCH = 1.0   # the override block from the strike that switches the laws to v_ref (the 6th)
LAW_OVERRIDE_ALWAYS = 2.0         # the override block from the first tick
N_SUB = M.HILL.n_substeps


class StimNoise(NamedTuple):
    """Optimisation-only stimulation noise (CONTROLLER.md §10; controller_params.json ``muscle_noise...``)."""

    amplitude: float = 0.05       # nodes uniform in [−0.05, 0.05] [-]
    node_period: float = 0.1      # one node every 0.1 s [s]


STIM_NOISE = StimNoise()

# ------------------------------------------------------------------------------------------------- cp layout
CP_LAWS = 0                                   # 24 speed-law coefficients (K, L, M per law)
CP_THETA_REF = CP_LAWS + 3 * L.N_LAWS         # effective θ_ref (≥ 0.005) [rad]
CP_PHI_H_REF = CP_THETA_REF + 1               # effective φ_h,ref (convention applied) [rad]
CP_K_PHI_K = CP_PHI_H_REF + 1                 # k_φ,k (≥ 0) [1/rad]
CP_V_C = CP_K_PHI_K + 1                       # speed-law centre [m/s]
CP_CPG_HEAD = CP_V_C + 1                      # 1.0 = HEAD CPG input variant
CP_N_SWITCH = CP_CPG_HEAD + 1                 # strikes before the speed laws use v_ref (6)
CP_LAW_OVERRIDE = CP_N_SWITCH + 1             # law override mode: LAW_OVERRIDE_* (env action_mode="params")
CP_V_REF_MAX = CP_LAW_OVERRIDE + 1            # speed limit on v_ref (ControllerParams.v_ref_max; inf = none) [m/s]
CP_V_REF_RISE = CP_V_REF_MAX + 1              # rise-rate limit on v_ref (ControllerParams.v_ref_rise_rate) [m/s²]
CP_V_REF_FALL = CP_V_REF_RISE + 1             # fall-rate limit on v_ref (ControllerParams.v_ref_fall_rate) [m/s²]
CP_V_REF_LEAD = CP_V_REF_FALL + 1             # lead bound of v_ref over v̂ (ControllerParams.v_ref_lead_max) [m/s]
CP_V_REF_RISE_LEAD = CP_V_REF_LEAD + 1        # rise gate on v_ref (ControllerParams.v_ref_rise_lead_max) [m/s]
CP_MIN_STANCE = CP_V_REF_RISE_LEAD + 1        # shortest stance before a take-off (ControllerParams.min_stance) [s]
CP_TAU_LEAD = CP_MIN_STANCE + 1               # gain k of the lead on τ (ControllerParams.tau_lead_gain) [-]
CP_TAU_LEAD_ALPHA = CP_TAU_LEAD + 1           # 1 − exp(−Δt / tau_lead_time): per-tick update of v_f [-]
CP_TAU_FB = CP_TAU_LEAD_ALPHA + 1             # gain of the speed feedback on τ (ControllerParams.tau_feedback_gain) [-]
CP_TAU_FB_CLIP = CP_TAU_FB + 1                # largest v − v̂ of it (ControllerParams.tau_feedback_clip) [m/s]
CP_TAU_FB_BRAKE = CP_TAU_FB_CLIP + 1          # largest v̂ − v of it (ControllerParams.tau_feedback_brake_clip) [m/s]
CP_VHAT_ALPHA = CP_TAU_FB_BRAKE + 1           # Δt / speed_estimate_time: per-tick update of v̂ [-]
CP_CMD_LEAD = CP_VHAT_ALPHA + 1               # lead T on the command's slope (ControllerParams.command_lead_time) [s]
CP_CMD_LEAD_N = CP_CMD_LEAD + 1               # its slope window in ticks, round(command_lead_window / Δt) [-]
CP_CMD_LEAD_GAP = CP_CMD_LEAD_N + 1           # bound of the lead by the body's shortfall (command_lead_gap) [m/s]
CP_LAWS_OVERRIDE = CP_CMD_LEAD_GAP + 1        # 24 coefficients used instead of CP_LAWS when the override is on
CP_CPG = CP_LAWS_OVERRIDE + 3 * L.N_LAWS      # 13 CPG constants (cpg.CPG_CONST_NAMES)
CP_REFLEX = CP_CPG + len(C.CPG_CONST_NAMES)   # 40 reflex constants (reflexes.REFLEX_PARAM_NAMES)
CP_MUSCLE = CP_REFLEX + len(R.REFLEX_PARAM_NAMES)
CP_SOFT = CP_MUSCLE + M.TAB_SIZE
CP_KIN = CP_SOFT + 3 * L.N_JOINTS
CP_SIZE = CP_KIN + G.KIN_SIZE

# ------------------------------------------------------------------------------------------------- cs layout
DL_N = D.DELAY_L.buffer_len
DM_N = D.DELAY_M.buffer_len
DS_N = D.DELAY_S.buffer_len
CMD_BUF_N = int(round(COMMAND_LEAD_WINDOW_RANGE[1] / DT))  # commands kept for the lead on the command's slope
CS_TICK = 0                                            # ticks done so far
CS_GAIT = 1
CS_CPG = CS_GAIT + G.GS_SIZE
CS_DL = CS_CPG + C.CPG_SIZE                            # L-class buffers, delays.L_SIGNALS order
CS_DM = CS_DL + DL_N * len(D.L_SIGNALS)
CS_DS = CS_DM + DM_N * len(D.M_SIGNALS)
CS_MUS = CS_DS + DS_N * len(D.S_SIGNALS)               # muscle state block (muscles.ST_*)
CS_SOFT = CS_MUS + M.STATE_SIZE                        # 10 low-passed soft-limit torques [N·m]
CS_VREF = CS_SOFT + L.N_JOINTS                         # shaped reference: min(v_ref, limit), rate limited [m/s]
CS_VHAT = CS_VREF + 1                                  # speed estimate v̂: waist forward speed, low-passed [m/s]
CS_VFILT = CS_VHAT + 1                                 # v_f: shaped reference low-passed (tau_lead_time) [m/s]
CS_CMD = CS_VFILT + 1                                  # the last CMD_BUF_N commands v_ref (ring buffer) [m/s]
CS_SCRATCH = CS_CMD + CMD_BUF_N                        # kinematics work space
CS_MWORK = CS_SCRATCH + 5 * G.N_SEG                    # muscle work space
CS_SIZE = CS_MWORK + M.MW_SIZE

_SOFT_F = DT / M.SOFT_LIMIT_TAU
_INV_LEG = 1.0 / G.GAIT.leg_length
_LOPT_TA = M.LEG_MUSCLE_TABLE[L.TA].l_opt
_INV_F = tuple(1.0 / m.F_max for m in M.LEG_MUSCLE_TABLE)
_INV_F_SOL, _INV_F_TA, _INV_F_GAS, _INV_F_VAS, _INV_F_HAM, _INV_F_GLU, _INV_F_HFL, _INV_F_RF = _INV_F
_NOISE_PERIOD = STIM_NOISE.node_period
_TAU_LEAD_FLOOR = 0.01        # smallest τ the lead on τ may give [s] (never reached by the sets of this project)


def cp_layout() -> dict[str, tuple[int, int]]:
    """Blocks of ``cp``: name → (offset, length)."""
    return {"laws": (CP_LAWS, 3 * L.N_LAWS), "theta_ref": (CP_THETA_REF, 1), "phi_h_ref": (CP_PHI_H_REF, 1),
            "k_phi_k": (CP_K_PHI_K, 1), "v_c": (CP_V_C, 1), "cpg_head": (CP_CPG_HEAD, 1),
            "n_switch": (CP_N_SWITCH, 1), "law_override": (CP_LAW_OVERRIDE, 1), "v_ref_max": (CP_V_REF_MAX, 1),
            "v_ref_rise_rate": (CP_V_REF_RISE, 1), "v_ref_fall_rate": (CP_V_REF_FALL, 1),
            "v_ref_lead_max": (CP_V_REF_LEAD, 1), "v_ref_rise_lead_max": (CP_V_REF_RISE_LEAD, 1),
            "min_stance": (CP_MIN_STANCE, 1), "tau_lead_gain": (CP_TAU_LEAD, 1),
            "tau_lead_alpha": (CP_TAU_LEAD_ALPHA, 1), "tau_feedback_gain": (CP_TAU_FB, 1),
            "tau_feedback_clip": (CP_TAU_FB_CLIP, 1), "tau_feedback_brake_clip": (CP_TAU_FB_BRAKE, 1),
            "v_hat_alpha": (CP_VHAT_ALPHA, 1), "command_lead_time": (CP_CMD_LEAD, 1),
            "command_lead_ticks": (CP_CMD_LEAD_N, 1), "command_lead_gap": (CP_CMD_LEAD_GAP, 1),
            "laws_override": (CP_LAWS_OVERRIDE, 3 * L.N_LAWS),
            "cpg": (CP_CPG, len(C.CPG_CONST_NAMES)), "reflex": (CP_REFLEX, len(R.REFLEX_PARAM_NAMES)),
            "muscle_table": (CP_MUSCLE, CP_SOFT - CP_MUSCLE),
            "soft_limits": (CP_SOFT, CP_KIN - CP_SOFT), "kinematic_model": (CP_KIN, G.KIN_SIZE)}


def cs_layout() -> dict[str, tuple[int, int]]:
    """Blocks of ``cs``: name → (offset, length)."""
    return {"tick": (CS_TICK, 1), "gait": (CS_GAIT, G.GS_SIZE), "cpg": (CS_CPG, C.CPG_SIZE),
            "delay_L": (CS_DL, CS_DM - CS_DL), "delay_M": (CS_DM, CS_DS - CS_DM), "delay_S": (CS_DS, CS_MUS - CS_DS),
            "muscles": (CS_MUS, M.STATE_SIZE), "soft_limits": (CS_SOFT, L.N_JOINTS), "v_ref": (CS_VREF, 1),
            "v_hat": (CS_VHAT, 1), "v_f": (CS_VFILT, 1), "commands": (CS_CMD, CMD_BUF_N),
            "scratch": (CS_SCRATCH, CS_SIZE - CS_SCRATCH)}  # kinematics + muscle work space (no state)


def build_kernel_params(params: ControllerParams) -> np.ndarray:
    """The constant array ``cp`` of :func:`controller_tick` for a parameter set (parameters + fixed tables)."""
    cp = np.zeros(CP_SIZE)
    cp[CP_LAWS: CP_LAWS + 3 * L.N_LAWS] = params.speed_law_coefficients()
    eff = params.effective_constants()
    cp[CP_THETA_REF] = eff["theta_ref"]
    cp[CP_PHI_H_REF] = eff["phi_h_ref"]
    cp[CP_K_PHI_K] = eff["k_phi_k"]
    cp[CP_V_C] = params.v_c
    cp[CP_CPG_HEAD] = 1.0 if params.cpg_input_variant == "head" else 0.0
    cp[CP_N_SWITCH] = SPEED.switch_after_strikes
    cp[CP_V_REF_MAX] = params.v_ref_max
    cp[CP_V_REF_RISE] = params.v_ref_rise_rate
    cp[CP_V_REF_FALL] = params.v_ref_fall_rate
    cp[CP_V_REF_LEAD] = params.v_ref_lead_max
    cp[CP_V_REF_RISE_LEAD] = params.v_ref_rise_lead_max
    cp[CP_MIN_STANCE] = params.min_stance
    cp[CP_TAU_LEAD] = params.tau_lead_gain
    cp[CP_TAU_LEAD_ALPHA] = -math.expm1(-DT / params.tau_lead_time)
    cp[CP_TAU_FB] = params.tau_feedback_gain
    cp[CP_TAU_FB_CLIP] = params.tau_feedback_clip
    cp[CP_TAU_FB_BRAKE] = params.tau_feedback_brake_clip
    cp[CP_VHAT_ALPHA] = DT / params.speed_estimate_time
    cp[CP_CMD_LEAD] = params.command_lead_time
    cp[CP_CMD_LEAD_N] = min(max(int(round(params.command_lead_window / DT)), 1), CMD_BUF_N)
    cp[CP_CMD_LEAD_GAP] = params.command_lead_gap
    cp[CP_CPG: CP_CPG + len(C.CPG_CONST_NAMES)] = [params[n] for n in C.CPG_CONST_NAMES]
    cp[CP_REFLEX: CP_REFLEX + len(R.REFLEX_PARAM_NAMES)] = [params[n] for n in R.REFLEX_PARAM_NAMES]
    cp[CP_MUSCLE: CP_SOFT] = M.build_muscle_table()
    cp[CP_SOFT: CP_KIN] = M.build_soft_limit_table()
    cp[CP_KIN: CP_SIZE] = G.build_kinematic_table()
    return cp


def initial_controller_state() -> np.ndarray:
    """The initial state ``cs``: both legs in swing, CPG at rest, delay buffers zero, l_ce = l_opt, A = 0."""
    cs = np.zeros(CS_SIZE)
    cs[CS_GAIT: CS_GAIT + G.GS_SIZE] = G.init_gait_state()
    cs[CS_CPG: CS_CPG + C.CPG_SIZE] = C.init_cpg_state()
    cs[CS_MUS: CS_MUS + M.STATE_SIZE] = M.init_muscle_state()
    return cs


# ------------------------------------------------------------------------------------------------- the kernel
@njit(cache=True)
def controller_tick(cp: np.ndarray, cs: np.ndarray, sensors: np.ndarray, v_ref: float, stim_noise: np.ndarray,
                    cout: np.ndarray) -> None:
    """One 1 ms controller tick (see the module docstring for the order).

    Args:
        cp: constants from :func:`build_kernel_params`; cs: state (updated in place).
        sensors: float64[layout.N_SENSORS], true model state at this tick's time t = sensors[S_T].
        v_ref: target speed [m/s] for this tick. The set's v_ref_max, v_ref_rise_rate, v_ref_fall_rate and
            the lead options shape it (from the first tick, state cs[CS_VREF], speed estimate cs[CS_VHAT]); the laws
            use v_c instead until the 6th strike.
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
    hl = k % DL_N
    hm = k % DM_N
    hs = k % DS_N
    lce = M.ST_LCE
    fm = M.ST_FM
    l_ta_r = D.delay_line(cs, CS_DL + 0 * DL_N, DL_N, hl, ms[lce + L.M_LEG_R + L.TA]) / _LOPT_TA
    l_ta_l = D.delay_line(cs, CS_DL + 1 * DL_N, DL_N, hl, ms[lce + L.M_LEG_L + L.TA]) / _LOPT_TA
    f_sol_r = D.delay_line(cs, CS_DL + 2 * DL_N, DL_N, hl, ms[fm + L.M_LEG_R + L.SOL]) * _INV_F_SOL
    f_sol_l = D.delay_line(cs, CS_DL + 3 * DL_N, DL_N, hl, ms[fm + L.M_LEG_L + L.SOL]) * _INV_F_SOL
    f_gas_r = D.delay_line(cs, CS_DL + 4 * DL_N, DL_N, hl, ms[fm + L.M_LEG_R + L.GAS]) * _INV_F_GAS
    f_gas_l = D.delay_line(cs, CS_DL + 5 * DL_N, DL_N, hl, ms[fm + L.M_LEG_L + L.GAS]) * _INV_F_GAS
    qk_r = D.delay_line(cs, CS_DM + 0 * DM_N, DM_N, hm, q[L.J_KNEE_R])
    qk_l = D.delay_line(cs, CS_DM + 1 * DM_N, DM_N, hm, q[L.J_KNEE_L])
    dqk_r = D.delay_line(cs, CS_DM + 2 * DM_N, DM_N, hm, dq[L.J_KNEE_R])
    dqk_l = D.delay_line(cs, CS_DM + 3 * DM_N, DM_N, hm, dq[L.J_KNEE_L])
    f_vas_r = D.delay_line(cs, CS_DM + 4 * DM_N, DM_N, hm, ms[fm + L.M_LEG_R + L.VAS]) * _INV_F_VAS
    f_vas_l = D.delay_line(cs, CS_DM + 5 * DM_N, DM_N, hm, ms[fm + L.M_LEG_L + L.VAS]) * _INV_F_VAS
    qh_r = D.delay_line(cs, CS_DS + 0 * DS_N, DS_N, hs, q[L.J_HIP_R])
    qh_l = D.delay_line(cs, CS_DS + 1 * DS_N, DS_N, hs, q[L.J_HIP_L])
    dqh_r = D.delay_line(cs, CS_DS + 2 * DS_N, DS_N, hs, dq[L.J_HIP_R])
    dqh_l = D.delay_line(cs, CS_DS + 3 * DS_N, DS_N, hs, dq[L.J_HIP_L])
    th_d = D.delay_line(cs, CS_DS + 4 * DS_N, DS_N, hs, theta)
    om_d = D.delay_line(cs, CS_DS + 5 * DS_N, DS_N, hs, omega)
    f_ham_r = D.delay_line(cs, CS_DS + 6 * DS_N, DS_N, hs, ms[fm + L.M_LEG_R + L.HAM]) * _INV_F_HAM
    f_ham_l = D.delay_line(cs, CS_DS + 7 * DS_N, DS_N, hs, ms[fm + L.M_LEG_L + L.HAM]) * _INV_F_HAM
    f_glu_r = D.delay_line(cs, CS_DS + 8 * DS_N, DS_N, hs, ms[fm + L.M_LEG_R + L.GLU]) * _INV_F_GLU
    f_glu_l = D.delay_line(cs, CS_DS + 9 * DS_N, DS_N, hs, ms[fm + L.M_LEG_L + L.GLU]) * _INV_F_GLU

    # speed laws (v_c until the 6th strike)
    v_c = cp[CP_V_C]
    switched = n_s >= cp[CP_N_SWITCH] - 0.5
    if cp[CP_CMD_LEAD] > 0.0:                            # lead on the command's slope (command_lead_time)
        n_lead = int(cp[CP_CMD_LEAD_N])
        if k == 0:
            cs[CS_CMD: CS_CMD + n_lead] = v_ref          # c(t − h) = c(0) for t < h
        j = CS_CMD + k % n_lead
        c_past = cs[j]                                   # the command n_lead ticks ago
        cs[j] = v_ref
        lead = cp[CP_CMD_LEAD] * (v_ref - c_past) / (n_lead * DT)
        gap = cp[CP_CMD_LEAD_GAP]
        if gap < math.inf and k > 0:                     # fades as the body arrives (command_lead_gap)
            short = v_ref - cs[CS_VHAT]                  # the body's shortfall, previous tick's v̂
            if lead > 0.0:
                lead = min(lead, max(short + gap, 0.0))
            else:
                lead = max(lead, min(short - gap, 0.0))
        v_ref = v_ref + lead
    v_in = min(v_ref, cp[CP_V_REF_MAX])
    vx = sensors[L.S_WAIST_VX]
    if k > 0:                                            # rate limits, lead bound, rise gate (ControllerParams)
        prev = cs[CS_VREF]
        v_hat = cs[CS_VHAT] + cp[CP_VHAT_ALPHA] * (vx - cs[CS_VHAT])
        v_in = max(min(v_in, prev + cp[CP_V_REF_RISE] * DT), prev - cp[CP_V_REF_FALL] * DT)
        v_in = min(v_in, v_hat + cp[CP_V_REF_LEAD], max(prev, v_hat + cp[CP_V_REF_RISE_LEAD]))
    else:
        v_hat = vx
        v_in = min(v_in, v_hat + cp[CP_V_REF_LEAD])
    cs[CS_VHAT] = v_hat
    cs[CS_VREF] = v_in
    v_eff = v_in if switched else v_c
    laws = cout[L.C_LAWS: L.C_LAWS + L.N_LAWS]
    ov = cp[CP_LAW_OVERRIDE]
    blk = CP_LAWS_OVERRIDE if ov > 1.5 or (ov > 0.5 and switched) else CP_LAWS
    eval_speed_laws(cp[blk: blk + 3 * L.N_LAWS], v_eff - v_c, laws)
    tau_v = laws[0]                                      # τ(v): its law at the reference, before the terms below
    on_laws = switched and blk == CP_LAWS                # the lead and the feedback act on the laws only
    k_lead = cp[CP_TAU_LEAD]
    if k_lead > 0.0:                                     # transient lead on τ alone (ControllerParams.tau_lead_gain)
        v_f = v_in if k == 0 else cs[CS_VFILT] + cp[CP_TAU_LEAD_ALPHA] * (v_in - cs[CS_VFILT])
        cs[CS_VFILT] = v_f
        if on_laws:
            tau_f = speed_law_value(cp[CP_LAWS: CP_LAWS + 3 * L.N_LAWS], 0, v_f - v_c)
            laws[0] = max(laws[0] + k_lead * (tau_v - tau_f), _TAU_LEAD_FLOOR)
    k_fb = cp[CP_TAU_FB]
    if k_fb > 0.0 and on_laws:                          # speed feedback on τ alone (ControllerParams.tau_feedback_gain)
        err = min(max(v_in - v_hat, -cp[CP_TAU_FB_BRAKE]), cp[CP_TAU_FB_CLIP])
        tau_e = speed_law_value(cp[CP_LAWS: CP_LAWS + 3 * L.N_LAWS], 0, v_in - err - v_c)
        laws[0] = max(laws[0] + k_fb * (tau_v - tau_e), _TAU_LEAD_FLOOR)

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
    R.leg_stimulations(rp, laws, theta_ref, phi_h_ref, k_phi_k, stance_r, d_r > d_si or (double and d_r > 0.0),
                       d_r < d_sp, f_sol_r, f_gas_r, f_vas_r, f_ham_r, f_glu_r, l_ta_r, qk_r, dqk_r, qh_r, dqh_r,
                       th_d, om_d, y5, y1, y2, y4, y6, stim, L.M_LEG_R)
    R.leg_stimulations(rp, laws, theta_ref, phi_h_ref, k_phi_k, stance_l, d_l > d_si or (double and d_l > 0.0),
                       d_l < d_sp, f_sol_l, f_gas_l, f_vas_l, f_ham_l, f_glu_l, l_ta_l, qk_l, dqk_l, qh_l, dqh_l,
                       th_d, om_d, y2, y4, y5, y1, y3, stim, L.M_LEG_L)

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


@njit(cache=True)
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
        self.cp = params.as_kernel_array()
        self._cs0 = initial_controller_state()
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
