"""The controller's parameter table: every parameter's name, unit, bounds and default, and the speed laws' form.

Every parameter carries its name from the paper (docs/parameter_sets.md#parameters-and-bounds, "paper name" column with
"-" removed, e.g.
``K_G_ST`` for K_G,S-T), the original code name, its unit, its bounds and its default (the PAPER set).

Bounds (docs/parameter_sets.md#parameters-and-bounds, optimized_params.json): the paper-era code bounds
(``bounds_paper_era_code``, the
optimisation setup that produced the paper set) where they exist, Table II's (README) for the parameters that setup
did not optimise (β_a, β_b, β_c, η_f, η_g); the initial-state fields use Table I's ranges (rates [−5, 5], ż_w
[−0.5, 0.5]); ẋ_w, which Table I does not list, uses [1.0, 2.0] m/s (this project's choice).

One bound is wider than the paper-era code's (:data:`PAPER_ERA_SEARCH_BOUNDS` keeps the original for the searches
that follow the paper): the stance-preparation threshold d_sp admits up to 0.3 instead of 0.1. The PAPER set sits at
that bound (0.0999) and so does every set we optimised from it; beyond it, falls under torque noise at 1.5–1.6 m/s are
several times rarer (README, "Why the stage-2 sets fall, and the fix"). Table II gives [−0.3, 0.2].

Hip reference φ_h,ref (docs/controller.md#speed-laws) is stored as its *effective* value (negative = hip flexed). The
paper-era
code stored P_θhip > 0 and used φ_h,ref = −max(P_θhip, 0.005), so the effective value is clamped at −0.005 when the
paper-era convention is selected (``hip_ref_convention="paper-era"``, the default); HEAD used φ_h,ref = P_θhip without
clamp (``"head"``). The paper-era code bounds P_θhip ∈ [0, 0.3] become φ_h,ref ∈ [−0.3, 0]. Use
:func:`stored_hip_ref_to_effective` / :func:`effective_hip_ref_to_stored` to convert the original files' values.

Speed laws (docs/controller.md#speed-laws): the 8 speed-modulated quantities (layout.SPEED_LAW_NAMES) are polynomials of
v* = v_ref − v_c; until the 6th controller-detected strike v_ref is replaced by v_c (constant terms only); every law is
clamped at ≥ 0 (:func:`speed_law_value`, compiled for the controller by ``control.speed_laws``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .. import layout as L
from ..validation import check_choice

CONVENTIONS: tuple[str, ...] = ("paper-era", "head")
GROUPS: tuple[str, ...] = ("cpg", "speed_law", "constant", "reflex", "init", "dead")



# ------------------------------------------------------------------------------------------------- pack constants
class SpeedAdaptation(NamedTuple):
    """Constants of the speed adaptation (docs/controller.md#speed-laws, controller_params.json
    ``speed_adaptation``)."""

    v_c_paper_era: float = 1.5          # speed-law centre v_c [m/s], paper-era / README
    v_c_head: float = 1.6               # [m/s], HEAD
    switch_after_strikes: int = 6       # v_ref replaced by v_c while n_s < 6
    theta_ref_min: float = 0.005        # θ_ref ≥ 0.005 rad
    hip_ref_min_stored: float = 0.005   # paper-era: φ_h,ref = −max(P_θhip, 0.005) [rad]
    law_min: float = 0.0                # every speed law and k_φ,k clamped at ≥ 0
    speed_estimate_tau: float = 0.5     # low-pass time constant of the controller's speed estimate v̂ [s], read by
                                        # the reference stages (ours, not the paper's: about one stride)


SPEED = SpeedAdaptation()


class SpeedLaw(NamedTuple):
    """One speed law: value = K + L v* + M v*² (M absent for linear laws), clamped at ≥ ``minimum``."""

    name: str                 # layout.SPEED_LAW_NAMES entry
    K: str                    # parameter names of the coefficients
    L: str
    M: str | None
    unit: str


# docs/controller.md#speed-laws / docs/parameter_sets.md#reduced-optimisation-bounds, layout.SPEED_LAW_NAMES order
SPEED_LAWS: tuple[SpeedLaw, ...] = (
    SpeedLaw("tau", "K_tau", "L_tau", "M_tau", "s"),
    SpeedLaw("k_HFL1", "K_HFL1", "L_HFL1", None, "-"),
    SpeedLaw("k_HFL2", "K_HFL2", "L_HFL2", "M_HFL2", "-"),
    SpeedLaw("k_HAM", "K_HAM", "L_HAM", "M_HAM", "-"),
    SpeedLaw("G_VAS", "K_G_VAS", "L_G_VAS", None, "-"),
    SpeedLaw("G_GAS", "K_G_GAS", "L_G_GAS", None, "-"),
    SpeedLaw("G_SOL", "K_G_SOL", "L_G_SOL", "M_G_SOL", "-"),
    SpeedLaw("G_ST", "K_G_ST", "L_G_ST", None, "-"),
)
assert tuple(law.name for law in SPEED_LAWS) == L.SPEED_LAW_NAMES


# ------------------------------------------------------------------------------------------------- the parameter table
@dataclass(frozen=True)
class ParamSpec:
    """One controller parameter.

    Attributes:
        name: canonical name (paper name of docs/parameter_sets.md#parameters-and-bounds with "-" removed;
        layout.INIT_FIELDS for "init").
        paper_name: the symbol as the pack writes it (e.g. "K_G_S-T").
        code_name: the original C++ name (e.g. "P_G_SOL_TA"); for "init" the original joint-init name.
        unit: physical unit ("-" = dimensionless).
        lower, upper: bounds (see module docstring for their source).
        default: the PAPER set value (docs/parameter_sets.md#parameters-and-bounds / §5).
        group: "cpg", "speed_law", "constant", "reflex", "init" or "dead".
        doc: meaning, with its pack citation.
    """

    name: str
    paper_name: str
    code_name: str
    unit: str
    lower: float
    upper: float
    default: float
    group: str
    doc: str


def _p(name: str, paper: str, code: str, unit: str, lo: float, hi: float, default: float, group: str,
       doc: str) -> ParamSpec:
    return ParamSpec(name, paper, code, unit, float(lo), float(hi), float(default), group, doc)


_TII = "fixed code default; Table II bound"
_CODE = "paper-era code bound"
_TI = "Table I range"

# Defaults = PAPER set (optimized_params.json candidates["PAPER (most likely)"],
# docs/parameter_sets.md#parameters-and-bounds and §5).
# Bounds = optimized_params.json bounds_paper_era_code, else bounds_tableII_paper (β, η_f, η_g), bounds_tableI_paper.
SPECS: tuple[ParamSpec, ...] = (
    # --- CPG (docs/controller.md#cpg-dynamics)
    _p("gamma_a", "gamma_a", "gamma_A", "-", 1.28, 1.8, 1.50566969, "cpg", "time-constant ratio of N1, N4"),
    _p("gamma_b", "gamma_b", "gamma_B", "-", 2.35, 2.55, 2.48852412, "cpg", "time-constant ratio of N2, N5"),
    _p("gamma_c", "gamma_c", "gamma_C", "-", 2.55, 3.01, 2.81611728, "cpg", "time-constant ratio of N3, N6"),
    _p("beta_a", "beta_a", "beta_A", "-", 4.5, 6.5, 6.043252, "cpg", f"adaptation gain of N1, N4 ({_TII})"),
    _p("beta_b", "beta_b", "beta_B", "-", 4.0, 6.0, 5.067806, "cpg", f"adaptation gain of N2, N5 ({_TII})"),
    _p("beta_c", "beta_c", "beta_C", "-", 3.0, 6.0, 4.382409, "cpg", f"adaptation gain of N3, N6 ({_TII})"),
    _p("eta_a", "eta_a", "eta_A", "-", 5.45, 5.53, 5.4759825, "cpg", "inhibition N1<->N4"),
    _p("eta_b", "eta_b", "eta_B", "-", 4.8, 4.9, 4.83709023, "cpg", "inhibition N2<->N5"),
    _p("eta_c", "eta_c", "eta_C", "-", 5.62, 6.0, 5.74443359, "cpg", "inhibition N3<->N6"),
    _p("eta_d", "eta_d", "eta_D", "-", 3.73, 3.78, 3.73251892, "cpg", "inhibition N1<->N2, N4<->N5"),
    _p("eta_e", "eta_e", "eta_E", "-", 3.64, 3.72, 3.67559364, "cpg", "inhibition N1<->N5, N2<->N4"),
    _p("eta_f", "eta_f", "eta_F", "-", 3.0, 5.5, 4.47337, "cpg", f"inhibition N2->N3, N5->N6 ({_TII})"),
    _p("eta_g", "eta_g", "eta_G", "-", 3.0, 5.5, 3.50107, "cpg", f"inhibition N5->N3, N2->N6 ({_TII})"),
    # --- speed-law coefficients (docs/controller.md#speed-laws), v* = v_ref - v_c in m/s
    _p("K_tau", "K_tau", "P_tau", "s", 0.01, 0.1, 0.05286006, "speed_law", "CPG time constant, constant term"),
    _p("L_tau", "L_tau", "p_tau", "s/(m/s)", -1.0, 0.5, -0.01738798, "speed_law", "CPG time constant, linear term"),
    _p("M_tau", "M_tau", "p2_tau", "s/(m/s)^2", -1.0, 0.5, -0.0169275, "speed_law", "CPG time constant, quadratic"),
    _p("K_HFL1", "K_HFL1", "P_k_HFLrun1", "-", 0.2, 7.1, 6.63614326, "speed_law", "HFL gain on y1 (Eq. 1), constant"),
    _p("L_HFL1", "L_HFL1", "p_k_HFLrun1", "1/(m/s)", -5.0, 1.0, -3.46380059, "speed_law", "HFL gain on y1, linear"),
    _p("K_HFL2", "K_HFL2", "P_k_HFLrun2", "-", 1.0, 14.0, 9.50334867, "speed_law", "HFL gain on y2 (Eq. 1), constant"),
    _p("L_HFL2", "L_HFL2", "p_k_HFLrun2", "1/(m/s)", 1.0, 40.0, 24.64874783, "speed_law", "HFL gain on y2, linear"),
    _p("M_HFL2", "M_HFL2", "p2_k_HFLrun2", "1/(m/s)^2", 0.0, 110.0, 60.9703192, "speed_law", "HFL gain on y2, quadr."),
    _p("K_HAM", "K_HAM", "P_k_HAMrun", "-", 0.3, 7.0, 5.99355253, "speed_law", "HAM gain on y6/y3 (Eq. 2), constant"),
    _p("L_HAM", "L_HAM", "p_k_HAMrun", "1/(m/s)", 0.2, 10.0, 1.1634114, "speed_law", "HAM CPG gain, linear"),
    _p("M_HAM", "M_HAM", "p2_k_HAMrun", "1/(m/s)^2", 0.3, 45.0, 25.30023408, "speed_law", "HAM CPG gain, quadratic"),
    _p("K_G_VAS", "K_G_VAS", "P_G_VAS", "-", 0.22, 5.0, 2.53682663, "speed_law", "VAS force gain, constant"),
    _p("L_G_VAS", "L_G_VAS", "p_G_VAS", "1/(m/s)", -2.0, 5.0, 4.67265811, "speed_law", "VAS force gain, linear"),
    _p("K_G_GAS", "K_G_GAS", "P_G_GAS", "-", 0.0, 11.0, 10.80375366, "speed_law", "GAS force gain, constant"),
    _p("L_G_GAS", "L_G_GAS", "p_G_GAS", "1/(m/s)", -20.0, 0.0, -6.24075094, "speed_law", "GAS force gain, linear"),
    _p("K_G_SOL", "K_G_SOL", "P_G_SOL", "-", 0.4, 5.0, 4.60461364, "speed_law", "SOL force gain, constant"),
    _p("L_G_SOL", "L_G_SOL", "p_G_SOL", "1/(m/s)", 0.4, 8.0, 4.91556049, "speed_law", "SOL force gain, linear"),
    _p("M_G_SOL", "M_G_SOL", "p2_G_SOL", "1/(m/s)^2", 5.0, 19.0, 5.91220672, "speed_law", "SOL force gain, quadratic"),
    _p("K_G_ST", "K_G_S-T", "P_G_SOL_TA", "-", 0.4, 8.0, 6.91348931, "speed_law", "SOL->TA inhibition gain, constant"),
    _p("L_G_ST", "L_G_S-T", "p_G_SOL_TA", "1/(m/s)", 0.0, 15.0, 7.18550717, "speed_law", "SOL->TA inhibition, linear"),
    # --- speed-independent constants (docs/controller.md#speed-laws)
    _p("theta_ref", "theta_ref", "P_theta_trunk", "rad", -0.05, 0.15, 0.10156826, "constant",
       "torso pitch reference (+ = forward lean), used as max(theta_ref, 0.005)"),
    _p("phi_h_ref", "phi_h_ref", "P_theta_hip", "rad", -0.3, 0.0, -0.28365856, "constant",
       "EFFECTIVE hip reference of the stance-preparation PD (negative = hip flexed); paper-era use "
       "min(phi_h_ref, -0.005) = -max(P_theta_hip, 0.005); bounds from the code bounds P_theta_hip in [0, 0.3]"),
    _p("k_phi_k", "k_phi_k", "P_k_theta", "1/rad", 0.0, 12.0, 7.9817589, "constant",
       "stance VAS knee-overextension gain (code k_theta), clamped at >= 0"),
    # --- reflex parameters (docs/controller.md#reflexes)
    _p("S0_SOL_st", "S0_SOL_st", "S0_sol_st", "-", 0.01, 0.05, 0.01505076, "reflex", "SOL stance prestimulation"),
    _p("S0_TA_st", "S0_TA_st", "S0_ta_st", "-", 0.01, 0.05, 0.02757871, "reflex", "TA stance prestimulation"),
    _p("S0_GAS_st", "S0_GAS_st", "S0_gas_st", "-", 0.01, 0.05, 0.01370363, "reflex", "GAS stance prestimulation"),
    _p("S0_VAS_st", "S0_VAS_st", "S0_vas_st", "-", 0.047, 0.71, 0.67385526, "reflex", "VAS stance prestimulation"),
    _p("S0_RF_st", "S0_RF_st", "S0_rf_st", "-", 0.01, 0.5, 0.07379027, "reflex", "RF stance prestimulation"),
    _p("S0_HAM_st", "S0_HAM_st", "S0_ham_st", "-", 0.01, 0.32, 0.12891059, "reflex", "HAM stance (CPG phase 1)"),
    _p("S0_GLU_st", "S0_GLU_st", "S0_glu_st", "-", 0.01, 0.32, 0.29912969, "reflex", "GLU stance (CPG phase 1)"),
    _p("S0_HFL_st", "S0_HFL_st", "S0_hfl_st", "-", 0.01, 0.32, 0.02124526, "reflex", "HFL stance (CPG phase 1)"),
    _p("S0_SOL_sw", "S0_SOL_sw", "S0_sol_sw", "-", 0.01, 0.05, 0.01554241, "reflex", "SOL swing prestimulation"),
    _p("S0_TA_sw", "S0_TA_sw", "S0_ta_sw", "-", 0.01, 0.05, 0.02663306, "reflex", "TA swing prestimulation"),
    _p("S0_GAS_sw", "S0_GAS_sw", "S0_gas_sw", "-", 0.01, 0.2, 0.13651294, "reflex", "GAS swing prestimulation"),
    _p("S0_VAS_sw", "S0_VAS_sw", "S0_vas_sw", "-", 0.01, 0.1, 0.02688331, "reflex", "VAS swing prestimulation"),
    _p("S0_RF_sw", "S0_RF_sw", "S0_rf_sw", "-", 0.01, 0.5, 0.23686505, "reflex", "RF swing prestimulation"),
    _p("S0_HAM_sw", "S0_HAM_sw", "S0_ham_sw", "-", 0.01, 0.1, 0.08888485, "reflex", "HAM swing (CPG phase 3)"),
    _p("S0_GLU_sw", "S0_GLU_sw", "S0_glu_sw", "-", 0.01, 0.05, 0.01867327, "reflex", "GLU swing (CPG phases 3, 4)"),
    _p("S0_HFL_sw", "S0_HFL_sw", "S0_hfl_sw", "-", 0.01, 0.05, 0.02575706, "reflex", "HFL swing (CPG phase 4)"),
    _p("k_p_HAM", "k_p_HAM", "K_ham", "1/rad", 0.5, 6.0, 5.44161892, "reflex", "HAM torso-PD proportional gain"),
    _p("k_d_HAM", "k_d_HAM", "D_ham", "s/rad", 0.0, 0.5, 0.10817993, "reflex", "HAM torso-PD derivative gain"),
    _p("k_p_GLU", "k_p_GLU", "K_glu", "1/rad", 0.5, 14.0, 10.95547689, "reflex", "GLU torso-PD proportional gain"),
    _p("k_d_GLU", "k_d_GLU", "D_glu", "s/rad", 0.0, 0.5, 0.33313422, "reflex", "GLU torso-PD derivative gain"),
    _p("k_p_HFL", "k_p_HFL", "K_hfl", "1/rad", 1.0, 10.0, 4.94857112, "reflex", "HFL torso-PD proportional gain"),
    _p("k_d_HFL", "k_d_HFL", "D_hfl", "s/rad", 0.0, 0.8, 0.20307032, "reflex", "HFL torso-PD derivative gain"),
    _p("k_p_sp_VAS", "k_p_sp_VAS", "K_sp_vas", "1/rad", 0.0, 5.0, 0.211828, "reflex", "stance-prep VAS knee P gain"),
    _p("k_d_sp_VAS", "k_d_sp_VAS", "D_sp_vas", "s/rad", 0.0, 0.1, 0.04788856, "reflex", "stance-prep VAS knee D gain"),
    _p("k_p_sp_GLU", "k_p_sp_GLU", "K_sp_glu", "1/rad", 0.0, 5.0, 4.13861354, "reflex", "stance-prep GLU hip P gain"),
    _p("k_d_sp_GLU", "k_d_sp_GLU", "D_sp_glu", "s/rad", 0.0, 0.1, 0.02669805, "reflex", "stance-prep GLU hip D gain"),
    _p("k_p_sp_HFL", "k_p_sp_HFL", "K_sp_hfl", "1/rad", 0.0, 5.0, 1.34631739, "reflex", "stance-prep HFL hip P gain"),
    _p("k_d_sp_HFL", "k_d_sp_HFL", "D_sp_hfl", "s/rad", 0.0, 0.1, 0.0827177, "reflex", "stance-prep HFL hip D gain"),
    _p("G_HAM", "G_HAM", "G_ham", "-", 0.0, 3.0, 0.97596149, "reflex", "HAM force feedback gain (CPG phase 3)"),
    _p("G_GLU", "G_GLU", "G_glu", "-", 0.0, 2.0, 0.32903988, "reflex", "GLU force feedback gain (CPG phase 3)"),
    _p("G_TA_sw", "G_TA_sw", "G_ta_sw", "-", 0.55, 5.0, 3.71697456, "reflex", "TA length feedback gain, swing"),
    _p("G_TA_st", "G_TA_st", "G_ta_st", "-", 0.55, 5.0, 1.0222056, "reflex", "TA length feedback gain, stance"),
    _p("l_off_TA_sw", "l_off_TA_sw", "l_off_ta_sw", "-", 0.5, 0.8, 0.54843458, "reflex", "TA l_ce/l_opt offset, swing"),
    _p("l_off_TA_st", "l_off_TA_st", "l_off_ta_st", "-", 0.5, 0.8, 0.60285498, "reflex", "TA length offset, stance"),
    _p("d_sp", "d_sp", "d_sp", "-", -0.3, 0.3, 0.09988371, "reflex",
       "stance-prep threshold on d~ (upper bound widened from the paper-era code's 0.1, see PAPER_ERA_SEARCH_BOUNDS)"),
    _p("d_si", "d_si", "d_si", "-", 0.2, 0.7, 0.35941048, "reflex", "swing-initiation threshold on d~"),
    _p("si_VAS", "si_VAS", "si_vas", "-", 0.3, 1.0, 0.7820567, "reflex", "VAS stimulation removed at swing initiation"),
    _p("si_RF", "si_RF", "si_rf", "-", 0.0, 1.0, 0.49977394, "reflex", "RF stimulation added at swing initiation"),
    _p("phi_k_th_sw", "phi_k_th_sw", "theta_k_ref", "rad", 0.0, 0.3, 0.01609366, "reflex", "stance-prep VAS knee ref"),
    _p("phi_k_th_st", "phi_k_th_st", "phi_off_pk", "rad", 0.05, 0.2, 0.05373537, "reflex", "stance VAS knee threshold"),
    # --- dead parameters (docs/controller.md#inert-parameters): exist in the paper-era set, have no effect; optional in
    # files
    _p("G_HFL", "G_HFL", "G_hfl", "-", 0.17, 3.0, 1.98667896, "dead", "inert (CPG overrides HFL)"),
    _p("G_HAMHFL", "G_HAM-HFL", "G_ham_hfl", "-", 0.0, 10.0, 5.20267861, "dead", "inert"),
    _p("l_off_HFL", "l_off_HFL", "l_off_hfl", "-", 0.0, 0.85, 0.18255622, "dead", "inert"),
    _p("l_off_HAMHFL", "l_off_HAM-HFL", "l_off_ham_hfl", "-", 0.0, 0.71, 0.23192924, "dead", "inert"),
    _p("si_GLU", "si_GLU", "si_glu", "-", 0.2, 1.0, 0.55566786, "dead", "inert"),
    _p("si_HFL", "si_HFL", "si_hfl", "-", 0.0, 1.0, 0.41336175, "dead", "inert"),
    _p("k_THETA", "k_THETA", "k_THETA", "-", 1.0, 5.7, 1.73604641, "dead", "inert (HFL torso-swing rule)"),
    # --- initial state (docs/parameter_sets.md#initial-state, code values; bounds = Table I ranges)
    _p("vx_w", "xdot_w", "T1_p", "m/s", 1.0, 2.0, 1.5, "init",
       "initial forward waist velocity (HEAD: 1.6); bounds: project choice, Table I omits it"),
    _p("z_w", "z_w", "T3", "m", 0.46, 0.58, 0.51223863, "init", f"initial waist height ({_TI})"),
    _p("vz_w", "zdot_w", "T3_p", "m/s", -0.5, 0.5, 0.00185412, "init", f"initial waist vertical velocity ({_TI})"),
    _p("theta_w", "theta_w", "R2", "rad", 0.0, 0.3, 0.06613346, "init", f"initial waist pitch, + forward ({_TI})"),
    _p("dtheta_w", "thetadot_w", "R2_p", "rad/s", -5.0, 5.0, 3.91008657, "init", f"initial waist pitch rate ({_TI})"),
    _p("q_hip_r", "phi_h_R", "r_hip", "rad", -0.87, -0.35, -0.77071918, "init", f"right hip, + extension ({_TI})"),
    _p("dq_hip_r", "phidot_h_R", "r_hip_p", "rad/s", -5.0, 5.0, -3.83071851, "init", f"({_TI})"),
    _p("q_knee_r", "phi_k_R", "r_knee", "rad", 0.0, 0.87, 0.24857749, "init", f"right knee, + flexion ({_TI})"),
    _p("dq_knee_r", "phidot_k_R", "r_knee_p", "rad/s", -5.0, 5.0, -3.64650428, "init", f"({_TI})"),
    _p("q_ankle_r", "phi_a_R", "r_ankle", "rad", -0.09, 0.09, 0.0729733, "init", f"right ankle, + plantar ({_TI})"),
    _p("dq_ankle_r", "phidot_a_R", "r_ankle_p", "rad/s", -5.0, 5.0, -3.85941459, "init", f"({_TI})"),
    _p("q_hip_l", "phi_h_L", "l_hip", "rad", -0.09, 0.35, 0.06109374, "init", f"left hip ({_TI})"),
    _p("dq_hip_l", "phidot_h_L", "l_hip_p", "rad/s", -5.0, 5.0, -1.23523796, "init", f"({_TI})"),
    _p("q_knee_l", "phi_k_L", "l_knee", "rad", 0.35, 1.75, 1.22608835, "init", f"left knee ({_TI})"),
    _p("dq_knee_l", "phidot_k_L", "l_knee_p", "rad/s", -5.0, 5.0, 3.78344275, "init", f"({_TI})"),
    _p("q_ankle_l", "phi_a_L", "l_ankle", "rad", 0.09, 0.45, 0.30323805, "init", f"left ankle ({_TI})"),
    _p("dq_ankle_l", "phidot_a_L", "l_ankle_p", "rad/s", -5.0, 5.0, 4.18894087, "init", f"({_TI})"),
)

_INDEX: dict[str, int] = {s.name: i for i, s in enumerate(SPECS)}
_SPEC: dict[str, ParamSpec] = {s.name: s for s in SPECS}
assert len(_INDEX) == len(SPECS), "duplicate parameter names"
assert tuple(s.name for s in SPECS if s.group == "init") == L.INIT_FIELDS
assert all(s.group in GROUPS and s.lower < s.upper for s in SPECS)


PAPER_ERA_SEARCH_BOUNDS: dict[str, tuple[float, float]] = {"d_sp": (-0.3, 0.1)}
"""The paper-era code's optimiser bounds of the parameters whose ``ParamSpec`` bounds this project widened. The
searches that follow the paper (spaces ``initial``, ``full``) keep these, so their unit coordinates mean what they
meant in the paper-era setup and in this project's earlier runs."""


# ------------------------------------------------------------------------------------------------- hip reference rules
def stored_hip_ref_to_effective(p_stored: float, convention: str = "paper-era") -> float:
    """Effective hip reference [rad] from an original file's stored P_θhip (docs/controller.md#speed-laws).

    paper-era: φ_h,ref = −max(P, 0.005); head: φ_h,ref = P.
    """
    _check_convention(convention, "hip_ref_convention")
    if convention == "paper-era":
        return -max(float(p_stored), SPEED.hip_ref_min_stored)
    return float(p_stored)


def effective_hip_ref_to_stored(phi_eff: float, convention: str = "paper-era") -> float:
    """Inverse of :func:`stored_hip_ref_to_effective` (paper-era: P = −φ; exact for φ ≤ −0.005)."""
    _check_convention(convention, "hip_ref_convention")
    return -float(phi_eff) if convention == "paper-era" else float(phi_eff)


def effective_hip_ref(phi_param: float, convention: str = "paper-era") -> float:
    """Hip reference actually used by the rule from the stored effective parameter: paper-era min(φ, −0.005)."""
    _check_convention(convention, "hip_ref_convention")
    if convention == "paper-era":
        return min(float(phi_param), -SPEED.hip_ref_min_stored)
    return float(phi_param)


def _check_convention(value: str, what: str) -> None:
    check_choice(what, value, CONVENTIONS)


def speed_law_value(coef: np.ndarray, i: int, v_star: float) -> float:
    """Law ``i`` at v* = v_ref − v_c [m/s]: max(K_i + L_i v* + M_i v*², 0), ``coef`` = float64[24] (K, L, M) per law
    in layout.SPEED_LAW_NAMES order (M = 0 for linear laws). Pure: ``control.speed_laws`` compiles this function."""
    v = coef[3 * i] + coef[3 * i + 1] * v_star + coef[3 * i + 2] * v_star * v_star
    return v if v > 0.0 else 0.0


def speed_law_coefficients(values: Mapping[str, float]) -> np.ndarray:
    """float64[24] (K, L, M) coefficients of the 8 laws from a name → value mapping."""
    out = np.zeros(3 * L.N_LAWS)
    for i, law in enumerate(SPEED_LAWS):
        out[3 * i] = values[law.K]
        out[3 * i + 1] = values[law.L]
        out[3 * i + 2] = values[law.M] if law.M is not None else 0.0
    return out



class ReducedBound(NamedTuple):
    """Bound of one coordinate of the paper's reduced 11-parameter optimisations
    (docs/parameter_sets.md#reduced-optimisation-bounds)."""

    name: str           # a layout.SPEED_LAW_NAMES entry, or a constant's parameter name
    lower: float
    upper: float
    unit: str


# docs/parameter_sets.md#reduced-optimisation-bounds, "The reduced optimisations ... bounds"
REDUCED_BOUNDS: tuple[ReducedBound, ...] = (
    ReducedBound("tau", 0.01, 0.15, "s"),
    ReducedBound("theta_ref", 0.0, 0.25, "rad"),
    ReducedBound("phi_h_ref", -0.9, -0.005, "rad"),
    ReducedBound("k_HFL1", 0.3, 8.1, "-"),
    ReducedBound("k_HFL2", 1.0, 12.0, "-"),
    ReducedBound("k_HAM", 0.3, 7.0, "-"),
    ReducedBound("G_SOL", 0.6, 5.0, "-"),
    ReducedBound("G_ST", 0.4, 7.0, "-"),
    ReducedBound("G_GAS", 0.0, 20.0, "-"),
    ReducedBound("G_VAS", 0.82, 5.0, "-"),
    ReducedBound("k_phi_k", 1.0, 15.0, "1/rad"),
)
"""Shared by the ``reduced`` search space (baselines) and the env's ``"params"`` action bounds."""
