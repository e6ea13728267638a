"""Stimulation rules: leg reflexes by phase, CPG-driven hip muscles, torso PD, arm rules (docs/controller.md#reflexes,
docs/controller.md#arms).

Notation: F̃ = delayed F_m/F_max, l̃ = delayed l_ce/l_opt, [x]⁺ = max(x, 0), [x]⁻ = max(−x, 0); every stimulation is
finally clamped to [0.01, 1]. Joint angles are raw model coordinates (hip + = extension, knee + = flexion, ankle + =
plantar-flexion); torso pitch θ + = forward lean.

Distal muscles and RF/VAS (§9.1) follow the contact-based stance/swing state; HFL, GLU, HAM (§9.2) follow the CPG
with the priority order y_stance > (y_sw1 or y_sw2) > y_sp, where for the right leg (y_stance, y_sw1, y_sw2, y_sp,
y_ham) = (y5, y1, y2, y4, y6) and for the left leg (y2, y4, y5, y1, y3). Paper Eq. 1–2 are the CPG HFL/HAM terms.
Arms (§12, paper Eq. 3–4): shoulder targets from the current hip angles, elbow target −0.25 rad, gain 5.
Stimulation noise (§10): S ← clamp(clamp(S)·(1 + n)) with n supplied by the caller per muscle and tick.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from coman_run_env.compiled import kernel

from .. import layout as L

__all__ = ["StimConstants", "STIM", "ArmConstants", "ARM", "REFLEX_PARAM_NAMES", "clamp_stim", "leg_stimulations",
           "arm_stimulations", "apply_noise"]


class StimConstants(NamedTuple):
    """Stimulation bounds (docs/controller.md#reflexes; controller_params.json ``stimulation_bounds``)."""

    s_min: float = 0.01        # minimal prestimulation [-]
    s_max: float = 1.0


STIM = StimConstants()


class ArmConstants(NamedTuple):
    """Upper-body rule constants (docs/controller.md#arms; controller_params.json ``upper_body``)."""

    k_arm: float = 5.0          # stimulation gain [1/rad]
    k_sh: float = 0.3           # shoulder target gain on the hip-angle difference [-]
    theta_sh: float = 0.3       # shoulder target offset Θ_sh [rad]
    elbow_ref: float = -0.25    # elbow target [rad]


ARM = ArmConstants()

REFLEX_PARAM_NAMES: tuple[str, ...] = (
    "S0_SOL_st", "S0_TA_st", "S0_GAS_st", "S0_VAS_st", "S0_RF_st", "S0_HAM_st", "S0_GLU_st", "S0_HFL_st",
    "S0_SOL_sw", "S0_TA_sw", "S0_GAS_sw", "S0_VAS_sw", "S0_RF_sw", "S0_HAM_sw", "S0_GLU_sw", "S0_HFL_sw",
    "k_p_HAM", "k_d_HAM", "k_p_GLU", "k_d_GLU", "k_p_HFL", "k_d_HFL",
    "k_p_sp_VAS", "k_d_sp_VAS", "k_p_sp_GLU", "k_d_sp_GLU", "k_p_sp_HFL", "k_d_sp_HFL",
    "G_HAM", "G_GLU", "G_TA_sw", "G_TA_st", "l_off_TA_sw", "l_off_TA_st", "d_sp", "d_si", "si_VAS", "si_RF",
    "phi_k_th_sw", "phi_k_th_st",
)
"""ControllerParams names of the reflex constants, in the order of the ``rp`` array of the compiled functions."""
(R_S0_SOL_ST, R_S0_TA_ST, R_S0_GAS_ST, R_S0_VAS_ST, R_S0_RF_ST, R_S0_HAM_ST, R_S0_GLU_ST, R_S0_HFL_ST,
 R_S0_SOL_SW, R_S0_TA_SW, R_S0_GAS_SW, R_S0_VAS_SW, R_S0_RF_SW, R_S0_HAM_SW, R_S0_GLU_SW, R_S0_HFL_SW,
 R_KP_HAM, R_KD_HAM, R_KP_GLU, R_KD_GLU, R_KP_HFL, R_KD_HFL,
 R_KP_SP_VAS, R_KD_SP_VAS, R_KP_SP_GLU, R_KD_SP_GLU, R_KP_SP_HFL, R_KD_SP_HFL,
 R_G_HAM, R_G_GLU, R_G_TA_SW, R_G_TA_ST, R_LOFF_TA_SW, R_LOFF_TA_ST, R_D_SP, R_D_SI, R_SI_VAS, R_SI_RF,
 R_PHI_K_TH_SW, R_PHI_K_TH_ST) = range(len(REFLEX_PARAM_NAMES))

# speed-law slots (layout.SPEED_LAW_NAMES order)
LAW_TAU, LAW_K_HFL1, LAW_K_HFL2, LAW_K_HAM, LAW_G_VAS, LAW_G_GAS, LAW_G_SOL, LAW_G_ST = range(L.N_LAWS)


@kernel
def clamp_stim(s: float) -> float:
    """clamp(S) = min(max(S, 0.01), 1)."""
    if s < STIM.s_min:
        return STIM.s_min
    if s > STIM.s_max:
        return STIM.s_max
    return s


@kernel
def _pos(x: float) -> float:
    return x if x > 0.0 else 0.0


@kernel
def _neg(x: float) -> float:
    return -x if x < 0.0 else 0.0


@kernel
def leg_stimulations(rp: np.ndarray, laws: np.ndarray, refs: tuple, state: tuple, signals: tuple, y: tuple,
                     out: np.ndarray, base: int) -> None:
    """The 8 clamped leg stimulations of one leg, written to out[base + layout.SOL ... base + layout.RF].

    Args:
        rp: reflex constants (:data:`REFLEX_PARAM_NAMES` order); laws: the 8 speed-law values;
        refs: (theta_ref, phi_h_ref, k_phi_k), the effective constants [rad, rad, 1/rad];
        state: (stance, swing_init, stance_prep): contact-based state; the stance leg's swing-initiation condition
            (d̃ > d_si or double support with d̃ > 0); the swing leg's stance-preparation condition (d̃ < d_sp);
        signals: (f_sol, f_gas, f_vas, f_ham, f_glu, l_ta, qk, dqk, qh, dqh, th, om), the delayed signals:
            normalised forces F̃, TA's l̃_ce, knee/hip angle [rad] and rate [rad/s], torso pitch [rad] and rate
            [rad/s];
        y: (y_st, y_sw1, y_sw2, y_sp, y_ham), CPG outputs (right leg y5, y1, y2, y4, y6; left leg y2, y4, y5, y1, y3).
    """
    theta_ref, phi_h_ref, k_phi_k = refs
    stance, swing_init, stance_prep = state
    f_sol, f_gas, f_vas, f_ham, f_glu, l_ta, qk, dqk, qh, dqh, th, om = signals
    y_st, y_sw1, y_sw2, y_sp, y_ham = y
    # --- distal muscles and RF/VAS (§9.1)
    if stance:
        s_sol = rp[R_S0_SOL_ST] + laws[LAW_G_SOL] * f_sol
        s_ta = rp[R_S0_TA_ST] - laws[LAW_G_ST] * f_sol + _pos(rp[R_G_TA_ST] * (l_ta - rp[R_LOFF_TA_ST]))
        s_gas = rp[R_S0_GAS_ST] + laws[LAW_G_GAS] * f_gas
        p = k_phi_k * (qk - rp[R_PHI_K_TH_ST])
        if not (p < 0.0 and dqk < 0.0):
            p = 0.0
        s_vas = rp[R_S0_VAS_ST] + laws[LAW_G_VAS] * f_vas + p
        s_rf = rp[R_S0_RF_ST]
        if swing_init:
            s_vas = clamp_stim(s_vas) - rp[R_SI_VAS]
            s_rf = clamp_stim(s_rf) + rp[R_SI_RF]
    else:
        s_sol = rp[R_S0_SOL_SW]
        s_gas = rp[R_S0_GAS_SW]
        s_rf = rp[R_S0_RF_SW]
        s_ta = rp[R_S0_TA_SW] + _pos(rp[R_G_TA_SW] * (l_ta - rp[R_LOFF_TA_SW]))
        if stance_prep:
            s_vas = rp[R_S0_VAS_SW] + _pos(rp[R_KP_SP_VAS] * (qk - rp[R_PHI_K_TH_SW]) + rp[R_KD_SP_VAS] * dqk)
        else:
            s_vas = rp[R_S0_VAS_SW]
    # --- hip muscles by CPG phase (§9.2)
    if y_st > 0.0:
        pd_t = th - theta_ref
        s_hfl = rp[R_S0_HFL_ST] + _neg(rp[R_KP_HFL] * pd_t + rp[R_KD_HFL] * om)
        s_glu = rp[R_S0_GLU_ST] + _pos(rp[R_KP_GLU] * pd_t + rp[R_KD_GLU] * om)
        s_ham = rp[R_S0_HAM_ST] + _pos(rp[R_KP_HAM] * pd_t + rp[R_KD_HAM] * om)
    elif y_sw1 > 0.0 or y_sw2 > 0.0:
        s_hfl = laws[LAW_K_HFL1] * y_sw1 + laws[LAW_K_HFL2] * y_sw2
        if y_sw1 > 0.0:
            s_glu = STIM.s_min
            s_ham = STIM.s_min
        else:
            s_glu = rp[R_S0_GLU_SW] + rp[R_G_GLU] * f_glu
            s_ham = rp[R_S0_HAM_SW] + rp[R_G_HAM] * f_ham
    elif y_sp > 0.0:
        pd_h = qh - phi_h_ref
        s_hfl = rp[R_S0_HFL_SW] + _pos(rp[R_KP_SP_HFL] * pd_h + rp[R_KD_SP_HFL] * dqh)
        s_glu = rp[R_S0_GLU_SW] + _neg(rp[R_KP_SP_GLU] * pd_h + rp[R_KD_SP_GLU] * dqh)
        s_ham = laws[LAW_K_HAM] * y_ham
    else:
        s_hfl = STIM.s_min
        s_glu = STIM.s_min
        s_ham = STIM.s_min
    out[base + L.SOL] = clamp_stim(s_sol)
    out[base + L.TA] = clamp_stim(s_ta)
    out[base + L.GAS] = clamp_stim(s_gas)
    out[base + L.VAS] = clamp_stim(s_vas)
    out[base + L.HAM] = clamp_stim(s_ham)
    out[base + L.GLU] = clamp_stim(s_glu)
    out[base + L.HFL] = clamp_stim(s_hfl)
    out[base + L.RF] = clamp_stim(s_rf)


@kernel
def arm_stimulations(q_hip_r: float, q_hip_l: float, q_sh_r: float, q_elb_r: float, q_sh_l: float, q_elb_l: float,
                     out: np.ndarray) -> None:
    """Arm stimulations (paper Eq. 3–4), written to out[layout.M_ARM_R ...] in layout.MUSCLE_NAMES order.

    Shoulder targets φ_sh,ref,R = k_sh (q_h,L − q_h,R) − Θ_sh, φ_sh,ref,L = k_sh (q_h,R − q_h,L) − Θ_sh; elbow target
    −0.25 rad; Δ = target − current angle; S_SET = 5 [Δ_sh]⁺, S_SFL = 5 [Δ_sh]⁻, S_EET = 5 [Δ_elb]⁺, S_EFL =
    5 [Δ_elb]⁻; all angles current (not delayed) [rad].
    """
    for side in range(2):
        if side == 0:
            ref_sh = ARM.k_sh * (q_hip_l - q_hip_r) - ARM.theta_sh
            d_sh = ref_sh - q_sh_r
            d_elb = ARM.elbow_ref - q_elb_r
            base = L.M_ARM_R
        else:
            ref_sh = ARM.k_sh * (q_hip_r - q_hip_l) - ARM.theta_sh
            d_sh = ref_sh - q_sh_l
            d_elb = ARM.elbow_ref - q_elb_l
            base = L.M_ARM_L
        out[base + L.SET] = clamp_stim(ARM.k_arm * _pos(d_sh))
        out[base + L.SFL] = clamp_stim(ARM.k_arm * _neg(d_sh))
        out[base + L.EET] = clamp_stim(ARM.k_arm * _pos(d_elb))
        out[base + L.EFL] = clamp_stim(ARM.k_arm * _neg(d_elb))


@kernel
def apply_noise(stim: np.ndarray, noise: np.ndarray) -> None:
    """Multiplicative stimulation noise S ← clamp(S (1 + n)) for the 24 muscles
    (docs/controller.md#stimulation-noise-and-bounds)."""
    for i in range(L.N_MUSCLES):
        stim[i] = clamp_stim(stim[i] * (1.0 + noise[i]))
