"""Controller parameters of the neuromuscular running controller: names, units, bounds, [0, 1] scaling, speed laws.

Every parameter carries its name from the paper (OPTIMIZED_PARAMS.md §3, "paper name" column with "-" removed, e.g.
``K_G_ST`` for K_G,S-T), the original code name, its unit, its bounds and its default (the PAPER set).

Bounds (OPTIMIZED_PARAMS.md §3, optimized_params.json): the paper-era code bounds (``bounds_paper_era_code``, the
optimisation setup that produced the paper set) where they exist, Table II's (README) for the parameters that setup
did not optimise (β_a, β_b, β_c, η_f, η_g); the initial-state fields use Table I's ranges (rates [−5, 5], ż_w
[−0.5, 0.5]); ẋ_w, which Table I does not list, uses [1.0, 2.0] m/s (this project's choice).

One bound is wider than the paper-era code's (:data:`PAPER_ERA_SEARCH_BOUNDS` keeps the original for the searches
that follow the paper): the stance-preparation threshold d_sp admits up to 0.3 instead of 0.1. The PAPER set sits at
that bound (0.0999) and so does every set we optimised from it; beyond it, falls under torque noise at 1.5–1.6 m/s are
several times rarer (README, "Why the stage-2 sets fall, and the fix"). Table II gives [−0.3, 0.2].

Hip reference φ_h,ref (CONTROLLER.md §11) is stored as its *effective* value (negative = hip flexed). The paper-era
code stored P_θhip > 0 and used φ_h,ref = −max(P_θhip, 0.005), so the effective value is clamped at −0.005 when the
paper-era convention is selected (``hip_ref_convention="paper-era"``, the default); HEAD used φ_h,ref = P_θhip without
clamp (``"head"``). The paper-era code bounds P_θhip ∈ [0, 0.3] become φ_h,ref ∈ [−0.3, 0]. Use
:func:`stored_hip_ref_to_effective` / :func:`effective_hip_ref_to_stored` to convert the original files' values.

The three paper-era/HEAD differences (CONTROLLER.md §13 items 1, 3, 4) are options of a parameter set: ``v_c`` (1.5
paper-era, 1.6 HEAD), ``hip_ref_convention`` and ``cpg_input_variant`` ("paper-era" default, "head" named option).

Five more options are ours, not the paper's, and shape the target speed before the speed laws see it:
``v_ref_max``, a speed limit (the reference becomes min(v_ref, v_ref_max)); ``v_ref_rise_rate``, the largest rate
at which that reference may rise [m/s²] (a causal slew limit on increases); ``v_ref_fall_rate``, the same for
decreases [m/s²]; ``v_ref_lead_max``, the most the reference may lead the body's own speed [m/s] (the
reference becomes at most v̂ + v_ref_lead_max, v̂ being the waist's forward speed low-passed with time constant
``speed_estimate_time``, 0.5 s unless set); and ``v_ref_rise_lead_max`` [m/s], a gate on rises only: the reference
may rise while it is below v̂ + v_ref_rise_lead_max and otherwise holds, so it is never pulled down and a constant
command is never changed. All five are off (∞) by default and in every paper-era file. A set carries them in its file,
so every tool that loads the set (``simulate``, the env, the eval scripts) runs the same controller.

Speed laws (CONTROLLER.md §11): the 8 speed-modulated quantities (layout.SPEED_LAW_NAMES) are polynomials of
v* = v_ref − v_c; until the 6th controller-detected strike v_ref is replaced by v_c (constant terms only); every law is
clamped at ≥ 0.
"""

from __future__ import annotations

import functools
import json
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from . import layout as L
from .control.gait_state import GAIT

__all__ = [
    "ParamSpec", "ControllerParams", "SPECS", "GROUPS", "FIDELITIES", "CONVENTIONS", "SPEED", "SPEED_LAWS",
    "REFERENCE_OPTIONS", "MIN_STANCE_RANGE", "TAU_LEAD_GAIN_RANGE", "TAU_LEAD_TIME_RANGE", "TAU_FEEDBACK_GAIN_RANGE",
    "TAU_FEEDBACK_CLIP_RANGE", "TAU_FEEDBACK_BRAKE_CLIP_RANGE", "SPEED_ESTIMATE_TIME_RANGE", "COMMAND_LEAD_TIME_RANGE",
    "COMMAND_LEAD_WINDOW_RANGE", "COMMAND_LEAD_GAP_RANGE", "NUMERIC_OPTIONS",
    "NumericOption",
    "stored_hip_ref_to_effective", "effective_hip_ref_to_stored", "effective_hip_ref", "eval_speed_laws",
    "speed_law_coefficients", "FORMAT", "PAPER_ERA_SEARCH_BOUNDS",
]

FORMAT = "coman-run/controller-params"
FORMAT_VERSION = 1
FIDELITIES: tuple[str, ...] = ("paper", "fast")
CONVENTIONS: tuple[str, ...] = ("paper-era", "head")
GROUPS: tuple[str, ...] = ("cpg", "speed_law", "constant", "reflex", "init", "dead")


# ------------------------------------------------------------------------------------------------- pack constants
class SpeedAdaptation(NamedTuple):
    """Constants of the speed adaptation (CONTROLLER.md §11, controller_params.json ``speed_adaptation``)."""

    v_c_paper_era: float = 1.5          # speed-law centre v_c [m/s], paper-era / README
    v_c_head: float = 1.6               # [m/s], HEAD
    switch_after_strikes: int = 6       # v_ref replaced by v_c while n_s < 6
    theta_ref_min: float = 0.005        # θ_ref ≥ 0.005 rad
    hip_ref_min_stored: float = 0.005   # paper-era: φ_h,ref = −max(P_θhip, 0.005) [rad]
    law_min: float = 0.0                # every speed law and k_φ,k clamped at ≥ 0
    speed_estimate_tau: float = 0.5     # low-pass time constant of the speed estimate v̂ of v_ref_*lead_max [s]
                                        # (ours, not the paper's: about one stride); the default of
                                        # ControllerParams.speed_estimate_time


SPEED = SpeedAdaptation()


class SpeedLaw(NamedTuple):
    """One speed law: value = K + L v* + M v*² (M absent for linear laws), clamped at ≥ ``minimum``."""

    name: str                 # layout.SPEED_LAW_NAMES entry
    K: str                    # parameter names of the coefficients
    L: str
    M: str | None
    unit: str


SPEED_LAWS: tuple[SpeedLaw, ...] = (      # CONTROLLER.md §11 / OPTIMIZED_PARAMS.md §4, layout.SPEED_LAW_NAMES order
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
        name: canonical name (paper name of OPTIMIZED_PARAMS.md §3 with "-" removed; layout.INIT_FIELDS for "init").
        paper_name: the symbol as the pack writes it (e.g. "K_G_S-T").
        code_name: the original C++ name (e.g. "P_G_SOL_TA"); for "init" the original joint-init name.
        unit: physical unit ("-" = dimensionless).
        lower, upper: bounds (see module docstring for their source).
        default: the PAPER set value (OPTIMIZED_PARAMS.md §3 / §5).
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

# Defaults = PAPER set (optimized_params.json candidates["PAPER (most likely)"], OPTIMIZED_PARAMS.md §3 and §5).
# Bounds = optimized_params.json bounds_paper_era_code, else bounds_tableII_paper (β, η_f, η_g), bounds_tableI_paper.
SPECS: tuple[ParamSpec, ...] = (
    # --- CPG (CONTROLLER.md §8.1–8.2)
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
    # --- speed-law coefficients (CONTROLLER.md §11), v* = v_ref - v_c in m/s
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
    # --- speed-independent constants (CONTROLLER.md §11)
    _p("theta_ref", "theta_ref", "P_theta_trunk", "rad", -0.05, 0.15, 0.10156826, "constant",
       "torso pitch reference (+ = forward lean), used as max(theta_ref, 0.005)"),
    _p("phi_h_ref", "phi_h_ref", "P_theta_hip", "rad", -0.3, 0.0, -0.28365856, "constant",
       "EFFECTIVE hip reference of the stance-preparation PD (negative = hip flexed); paper-era use "
       "min(phi_h_ref, -0.005) = -max(P_theta_hip, 0.005); bounds from the code bounds P_theta_hip in [0, 0.3]"),
    _p("k_phi_k", "k_phi_k", "P_k_theta", "1/rad", 0.0, 12.0, 7.9817589, "constant",
       "stance VAS knee-overextension gain (code k_theta), clamped at >= 0"),
    # --- reflex parameters (CONTROLLER.md §9)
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
    # --- dead parameters (CONTROLLER.md §9.3): exist in the paper-era set, have no effect; optional in files
    _p("G_HFL", "G_HFL", "G_hfl", "-", 0.17, 3.0, 1.98667896, "dead", "inert (CPG overrides HFL)"),
    _p("G_HAMHFL", "G_HAM-HFL", "G_ham_hfl", "-", 0.0, 10.0, 5.20267861, "dead", "inert"),
    _p("l_off_HFL", "l_off_HFL", "l_off_hfl", "-", 0.0, 0.85, 0.18255622, "dead", "inert"),
    _p("l_off_HAMHFL", "l_off_HAM-HFL", "l_off_ham_hfl", "-", 0.0, 0.71, 0.23192924, "dead", "inert"),
    _p("si_GLU", "si_GLU", "si_glu", "-", 0.2, 1.0, 0.55566786, "dead", "inert"),
    _p("si_HFL", "si_HFL", "si_hfl", "-", 0.0, 1.0, 0.41336175, "dead", "inert"),
    _p("k_THETA", "k_THETA", "k_THETA", "-", 1.0, 5.7, 1.73604641, "dead", "inert (HFL torso-swing rule)"),
    # --- initial state (OPTIMIZED_PARAMS.md §5, code values; bounds = Table I ranges)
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
    """Effective hip reference [rad] from an original file's stored P_θhip (CONTROLLER.md §11).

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


REFERENCE_OPTIONS: tuple[tuple[str, str], ...] = (     # the reference-shaping options (ours) and their units
    ("v_ref_max", "m/s"), ("v_ref_rise_rate", "m/s²"), ("v_ref_fall_rate", "m/s²"), ("v_ref_lead_max", "m/s"),
    ("v_ref_rise_lead_max", "m/s"))


def _checked_positive_limit(v: Any, name: str, unit: str) -> float:
    """A valid reference option (:data:`REFERENCE_OPTIONS`): a positive number [unit] or ∞ (no limit)."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or math.isnan(v) or v <= 0:
        raise ValueError(f"{name} must be a positive number [{unit}] or math.inf, got {v!r}")
    return float(v)


MIN_STANCE_RANGE = (0.05, 0.5)   # accepted values of ControllerParams.min_stance [s]


def _checked_min_stance(v: Any) -> float:
    """A valid ``min_stance`` [s]: a finite number in :data:`MIN_STANCE_RANGE`."""
    lo, hi = MIN_STANCE_RANGE
    if (isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v)
            or not lo <= v <= hi):
        raise ValueError(f"min_stance must be a number of seconds in [{lo}, {hi}], got {v!r}")
    return float(v)


TAU_LEAD_GAIN_RANGE = (0.0, 5.0)     # accepted values of ControllerParams.tau_lead_gain [-]
TAU_LEAD_TIME_RANGE = (0.05, 10.0)   # accepted values of ControllerParams.tau_lead_time [s]
TAU_FEEDBACK_GAIN_RANGE = (0.0, 5.0)  # accepted values of ControllerParams.tau_feedback_gain [-]
TAU_FEEDBACK_CLIP_RANGE = (0.01, 1.0)  # accepted values of ControllerParams.tau_feedback_clip [m/s]
TAU_FEEDBACK_BRAKE_CLIP_RANGE = (0.0, 1.0)  # accepted values of ControllerParams.tau_feedback_brake_clip [m/s]
SPEED_ESTIMATE_TIME_RANGE = (0.05, 5.0)  # accepted values of ControllerParams.speed_estimate_time [s]
COMMAND_LEAD_TIME_RANGE = (0.0, 5.0)     # accepted values of ControllerParams.command_lead_time [s]
COMMAND_LEAD_WINDOW_RANGE = (0.001, 2.0)  # accepted values of ControllerParams.command_lead_window [s]
COMMAND_LEAD_WINDOW_DEFAULT = 0.25       # default command_lead_window [s] (= shaped_reference's slope window)
COMMAND_LEAD_GAP_RANGE = (0.0, 1.0)      # accepted finite values of ControllerParams.command_lead_gap [m/s]


def _checked_lead_gap(v: Any) -> float:
    """A valid ``command_lead_gap`` [m/s]: ∞ (no bound) or a finite number in :data:`COMMAND_LEAD_GAP_RANGE`."""
    lo, hi = COMMAND_LEAD_GAP_RANGE
    if (isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or math.isnan(v)
            or not (v == math.inf or lo <= v <= hi)):
        raise ValueError(f"command_lead_gap must be math.inf or a number [m/s] in [{lo}, {hi}], got {v!r}")
    return float(v)


def _checked_in_range(v: Any, name: str, unit: str, bounds: tuple[float, float]) -> float:
    """A finite number [unit] within ``bounds`` (inclusive)."""
    lo, hi = bounds
    if (isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v)
            or not lo <= v <= hi):
        raise ValueError(f"{name} must be a number [{unit}] in [{lo}, {hi}], got {v!r}")
    return float(v)


class NumericOption(NamedTuple):
    """A numeric option of :class:`ControllerParams` (ours, not in the paper's parameter table)."""

    name: str
    default: float                      # the paper's behaviour; the JSON form writes the option only when it differs
    check: Callable[[Any], float]       # validates a value, raises ValueError naming the option


NUMERIC_OPTIONS: tuple[NumericOption, ...] = (
    *(NumericOption(name, math.inf, functools.partial(_checked_positive_limit, name=name, unit=unit))
      for name, unit in REFERENCE_OPTIONS),
    NumericOption("min_stance", GAIT.min_stance, _checked_min_stance),
    NumericOption("tau_lead_gain", 0.0, functools.partial(_checked_in_range, name="tau_lead_gain", unit="-",
                                                          bounds=TAU_LEAD_GAIN_RANGE)),
    NumericOption("tau_lead_time", 0.8, functools.partial(_checked_in_range, name="tau_lead_time", unit="s",
                                                          bounds=TAU_LEAD_TIME_RANGE)),
    NumericOption("tau_feedback_gain", 0.0, functools.partial(_checked_in_range, name="tau_feedback_gain", unit="-",
                                                              bounds=TAU_FEEDBACK_GAIN_RANGE)),
    NumericOption("tau_feedback_clip", 0.2, functools.partial(_checked_in_range, name="tau_feedback_clip", unit="m/s",
                                                              bounds=TAU_FEEDBACK_CLIP_RANGE)),
    NumericOption("tau_feedback_brake_clip", 0.2,
                  functools.partial(_checked_in_range, name="tau_feedback_brake_clip", unit="m/s",
                                    bounds=TAU_FEEDBACK_BRAKE_CLIP_RANGE)),
    NumericOption("speed_estimate_time", SPEED.speed_estimate_tau,
                  functools.partial(_checked_in_range, name="speed_estimate_time", unit="s",
                                    bounds=SPEED_ESTIMATE_TIME_RANGE)),
    NumericOption("command_lead_time", 0.0, functools.partial(_checked_in_range, name="command_lead_time", unit="s",
                                                              bounds=COMMAND_LEAD_TIME_RANGE)),
    NumericOption("command_lead_window", COMMAND_LEAD_WINDOW_DEFAULT,
                  functools.partial(_checked_in_range, name="command_lead_window", unit="s",
                                    bounds=COMMAND_LEAD_WINDOW_RANGE)),
    NumericOption("command_lead_gap", math.inf, _checked_lead_gap),
)


def _check_convention(value: str, what: str) -> None:
    if value not in CONVENTIONS:
        raise ValueError(f"{what} must be one of {CONVENTIONS}, got {value!r}")


# ------------------------------------------------------------------------------------------------- compiled speed laws
@njit(cache=True)
def eval_speed_laws(coef: np.ndarray, v_star: float, out: np.ndarray) -> None:
    """Evaluate the 8 speed laws: out[i] = max(K_i + L_i v* + M_i v*², 0).

    Args:
        coef: float64[24], (K, L, M) per law in layout.SPEED_LAW_NAMES order (M = 0 for linear laws).
        v_star: v_ref − v_c [m/s] (0 before the 6th strike).
        out: float64[8] written.
    """
    for i in range(8):
        out[i] = speed_law_value(coef, i, v_star)


@njit(cache=True)
def speed_law_value(coef: np.ndarray, i: int, v_star: float) -> float:
    """Law ``i`` of :func:`eval_speed_laws` alone: max(K_i + L_i v* + M_i v*², 0)."""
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


# ------------------------------------------------------------------------------------------------- ControllerParams
def _default_paper_file() -> Path:
    from . import assets_dir

    return assets_dir() / "params" / "paper.json"


class ControllerParams:
    """An immutable set of controller parameters (values of every :data:`SPECS` entry) plus its options.

    Attributes:
        fidelity: "paper" or "fast" — the simulator fidelity the set was made for (DESIGN.md, Fidelity profiles).
        v_c: speed-law centre [m/s] (1.5 paper-era, 1.6 HEAD).
        hip_ref_convention: "paper-era" (φ_h,ref clamped at ≤ −0.005) or "head" (no clamp).
        cpg_input_variant: "paper-era" or "head" CPG support attenuation (CONTROLLER.md §8.3).
        v_ref_max: speed limit [m/s]: the speed laws see min(v_ref, v_ref_max) (∞ = no limit, the paper's
            controller). It does not act before the 6th strike, when the laws use v_c.
        v_ref_rise_rate: largest rise rate of that reference [m/s²] (∞ = none). The compiled controller holds the
            limited reference as state from its first tick; a constant command is never affected.
        v_ref_fall_rate: largest fall rate of that reference [m/s²] (∞ = none, decreases pass at once); held as the
            same state. Not in the paper.
        v_ref_lead_max: largest lead of that reference over the body's speed [m/s] (∞ = none): after the rate
            limits, the reference is capped at v̂ + v_ref_lead_max, where v̂ is the waist's forward speed low-passed
            with time constant speed_estimate_time (0.5 s) from the first tick. A rise then goes as fast as the
            body follows; a body that slows under a constant command is given a lower reference too. Not in the
            paper.
        v_ref_rise_lead_max: a gate on rises of that reference [m/s] (∞ = none): from the second tick on, the
            reference becomes min(reference, max(previous reference, v̂ + v_ref_rise_lead_max)). It rises while it
            leads v̂ by less than the gate, otherwise holds; decreases pass. Unlike v_ref_lead_max it never pulls
            the reference down, so a constant command is never changed. Not in the paper.
        min_stance: shortest stance of the gait state machine before a take-off [s] (CONTROLLER.md §2). The paper's
            controller, and the default, is 0.2 s (GAIT.min_stance). At 1.6 m/s and faster the physical stance is
            shorter than 0.2 s, so the minimum binds and delays the distal swing reflexes; a shorter minimum is
            our option, not in the paper. Written to the JSON file only when it differs from 0.2 s.
        tau_lead_gain: k [-] of a transient lead on the CPG time constant alone (0 = none, the paper). From the 6th
            strike on, τ = τ(v) + k·(τ(v) − τ(v_f)), where τ(·) is τ's speed law, v the shaped reference and v_f
            that reference low-passed with time constant ``tau_lead_time``; the other seven laws stay at v. τ alone
            sets the running speed (about 5 % per 1 % of τ) and the body answers a τ change within about 1 s, so
            the lead makes it answer faster (README, session 11). Floored at 0.01 s. Not in the paper; not applied
            while the env's ``action_mode="params"`` overrides the laws.
        tau_lead_time: time constant T_f [s] of v_f (default 0.8 s; used only when tau_lead_gain > 0).
        tau_feedback_gain: k_fb [-] of a feedback from the body's speed on the CPG time constant alone (0 = none,
            the paper). From the 6th strike on, τ gets k_fb·(τ(v) − τ(v − e)) added, e = clip(v − v̂,
            −tau_feedback_brake_clip, tau_feedback_clip), v̂ the waist's forward speed low-passed over
            speed_estimate_time. A body slower than its reference gets a shorter τ (τ falls with speed), a
            faster one a longer τ. Added after the lead on τ and floored with it at 0.01 s. Not in the paper; not
            applied while the env's ``action_mode="params"`` overrides the laws.
        tau_feedback_clip: the largest speed deficit v − v̂ [m/s] the feedback on τ acts on (default 0.2 m/s).
        tau_feedback_brake_clip: the largest speed excess v̂ − v [m/s] it acts on (default 0.2 m/s; 0 = the
            feedback only speeds the body up, never brakes it).
        speed_estimate_time: time constant T_v [s] of the speed estimate v̂ (default SPEED.speed_estimate_tau,
            0.5 s): v̂ is the waist's forward speed low-passed by v̂ += (Δt / T_v)·(v_x − v̂) each 1 ms tick, from
            v̂ = v_x at the first tick. Only the lead bound, the rise gate and the feedback on τ read v̂, so it changes
            nothing unless one of them is on. Not in the paper.
        command_lead_time: T [s] of a lead on the command's slope (0 = none, the paper): from the first tick the
            controller uses c(t) + T·(c(t) − c(t − h))/h in place of the command c it is given, h =
            command_lead_window, with c(t − h) = c(0) for t < h. It is :func:`~coman_run_env.task.speed_profiles.
            shaped_reference` (lead T, slope window h, no bounds) moved into the controller, so it acts on every
            input (``simulate``, the env's "speed" action) and everything downstream of the command sees the led
            value: the speed limit, the lead bound, the speed laws and the feedback on τ. A constant command passes
            unchanged. Not in the paper.
        command_lead_window: h [s] (default 0.25 s, REFERENCE_SHAPING.slope_window), rounded to whole 1 ms ticks;
            used only when command_lead_time > 0.
        command_lead_gap: a bound g [m/s] on that lead by the body's own shortfall (∞ = none, the default): the
            lead term ℓ = T·(c(t) − c(t − h))/h is cut to at most max(c − v̂ + g, 0) when positive and to at least
            min(c − v̂ − g, 0) when negative, v̂ the speed estimate of the previous tick (speed_estimate_time). With
            g = 0 the lead acts only while the body's estimated speed still trails the command, so it fades as the
            body arrives instead of overshooting the command's end for h seconds. Not in the paper.
        provenance: free-form dict describing where the values come from.
    """

    SPECS: tuple[ParamSpec, ...] = SPECS
    __slots__ = ("_values", "fidelity", "v_c", "hip_ref_convention", "cpg_input_variant",
                 *(o.name for o in NUMERIC_OPTIONS), "provenance")

    def __init__(self, values: Mapping[str, float] | None = None, *, fidelity: str = "paper",
                 v_c: float = SPEED.v_c_paper_era, hip_ref_convention: str = "paper-era",
                 cpg_input_variant: str = "paper-era", v_ref_max: float = math.inf,
                 v_ref_rise_rate: float = math.inf, v_ref_fall_rate: float = math.inf,
                 v_ref_lead_max: float = math.inf, v_ref_rise_lead_max: float = math.inf,
                 min_stance: float = GAIT.min_stance, tau_lead_gain: float = 0.0, tau_lead_time: float = 0.8,
                 tau_feedback_gain: float = 0.0, tau_feedback_clip: float = 0.2, tau_feedback_brake_clip: float = 0.2,
                 speed_estimate_time: float = SPEED.speed_estimate_tau, command_lead_time: float = 0.0,
                 command_lead_window: float = COMMAND_LEAD_WINDOW_DEFAULT, command_lead_gap: float = math.inf,
                 provenance: Mapping[str, Any] | None = None) -> None:
        """Build a set from ``values`` (missing names take their default; unknown names are an error)."""
        vals = np.array([s.default for s in SPECS], dtype=np.float64)
        if values:
            unknown = sorted(set(values) - set(_INDEX))
            if unknown:
                raise ValueError(f"unknown controller parameter(s) {unknown}")
            for name, v in values.items():
                vals[_INDEX[name]] = _checked_value(name, v)
        if fidelity not in FIDELITIES:
            raise ValueError(f"fidelity must be one of {FIDELITIES}, got {fidelity!r}")
        _check_convention(hip_ref_convention, "hip_ref_convention")
        _check_convention(cpg_input_variant, "cpg_input_variant")
        v_c = float(v_c)
        if not math.isfinite(v_c) or v_c <= 0.0:
            raise ValueError(f"v_c must be a positive finite speed [m/s], got {v_c!r}")
        given = (v_ref_max, v_ref_rise_rate, v_ref_fall_rate, v_ref_lead_max, v_ref_rise_lead_max, min_stance,
                 tau_lead_gain, tau_lead_time, tau_feedback_gain, tau_feedback_clip,
                 tau_feedback_brake_clip, speed_estimate_time, command_lead_time, command_lead_window,
                 command_lead_gap)
        numeric = {o.name: o.check(v) for o, v in zip(NUMERIC_OPTIONS, given, strict=True)}
        vals.setflags(write=False)
        setter = object.__setattr__
        setter(self, "_values", vals)
        setter(self, "fidelity", fidelity)
        setter(self, "v_c", v_c)
        setter(self, "hip_ref_convention", hip_ref_convention)
        setter(self, "cpg_input_variant", cpg_input_variant)
        for name, v in numeric.items():
            setter(self, name, v)
        setter(self, "provenance", dict(provenance or {}))

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("ControllerParams is immutable; use replace() or with_options()")

    def __reduce__(self):  # pickling (process pools, vector envs) goes through the validated dict form
        return (self.__class__.from_dict, (self.to_dict(),))

    # --- access
    def __getitem__(self, name: str) -> float:
        try:
            return float(self._values[_INDEX[name]])
        except KeyError:
            raise KeyError(f"unknown controller parameter {name!r}") from None

    def __contains__(self, name: object) -> bool:
        return name in _INDEX

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ControllerParams):
            return NotImplemented
        return (np.array_equal(self._values, other._values) and self._options() == other._options())

    def __hash__(self) -> int:
        return hash((self._values.tobytes(), self._options()))

    def __repr__(self) -> str:
        return (f"ControllerParams(fidelity={self.fidelity!r}, v_c={self.v_c}, hip_ref_convention="
                f"{self.hip_ref_convention!r}, cpg_input_variant={self.cpg_input_variant!r}, "
                + "".join(f"{o.name}={getattr(self, o.name)}, " for o in NUMERIC_OPTIONS)
                + f"{len(SPECS)} values)")

    def _options(self) -> tuple:
        return (self.fidelity, self.v_c, self.hip_ref_convention, self.cpg_input_variant,
                *(getattr(self, o.name) for o in NUMERIC_OPTIONS))

    def values(self) -> dict[str, float]:
        """All values, name → value, in declaration order."""
        return {s.name: float(v) for s, v in zip(SPECS, self._values, strict=True)}

    def names(self, group: str | None = None) -> list[str]:
        """Parameter names in declaration order, optionally only those of ``group``."""
        if group is not None and group not in GROUPS:
            raise ValueError(f"unknown group {group!r}; groups are {GROUPS}")
        return [s.name for s in SPECS if group is None or s.group == group]

    @staticmethod
    def spec(name: str) -> ParamSpec:
        """The :class:`ParamSpec` of ``name``."""
        try:
            return _SPEC[name]
        except KeyError:
            raise KeyError(f"unknown controller parameter {name!r}") from None

    def bounds(self, name: str) -> tuple[float, float]:
        """(lower, upper) bounds of ``name``."""
        s = self.spec(name)
        return (s.lower, s.upper)

    # --- derived copies
    def replace(self, **values: float) -> ControllerParams:
        """A copy with some values changed (ValueError naming the field if unknown, non-finite or out of bounds)."""
        new = self.values()
        for name, v in values.items():
            if name not in _INDEX:
                raise ValueError(f"unknown controller parameter {name!r}")
            new[name] = _checked_value(name, v)
        return ControllerParams(new, **self._option_kwargs())

    def with_options(self, *, fidelity: str | None = None, v_c: float | None = None,
                     hip_ref_convention: str | None = None, cpg_input_variant: str | None = None,
                     v_ref_max: float | None = None, v_ref_rise_rate: float | None = None,
                     v_ref_fall_rate: float | None = None, v_ref_lead_max: float | None = None,
                     v_ref_rise_lead_max: float | None = None, min_stance: float | None = None,
                     tau_lead_gain: float | None = None, tau_lead_time: float | None = None,
                     tau_feedback_gain: float | None = None, tau_feedback_clip: float | None = None,
                     tau_feedback_brake_clip: float | None = None, speed_estimate_time: float | None = None,
                     command_lead_time: float | None = None, command_lead_window: float | None = None,
                     command_lead_gap: float | None = None,
                     provenance: Mapping[str, Any] | None = None) -> ControllerParams:
        """A copy with other options (e.g. ``with_options(v_c=1.6, hip_ref_convention="head",
        cpg_input_variant="head")`` for the HEAD behaviour; ``v_ref_max=math.inf`` removes a speed limit,
        ``v_ref_rise_rate=math.inf`` / ``v_ref_fall_rate=math.inf`` a rate limit, ``v_ref_lead_max=math.inf`` the
        lead bound, ``v_ref_rise_lead_max=math.inf`` the rise gate, ``min_stance=0.2`` the paper's minimum stance)."""
        kw = self._option_kwargs()
        for k, v in (("fidelity", fidelity), ("v_c", v_c), ("hip_ref_convention", hip_ref_convention),
                     ("cpg_input_variant", cpg_input_variant), ("v_ref_max", v_ref_max),
                     ("v_ref_rise_rate", v_ref_rise_rate), ("v_ref_fall_rate", v_ref_fall_rate),
                     ("v_ref_lead_max", v_ref_lead_max), ("v_ref_rise_lead_max", v_ref_rise_lead_max),
                     ("min_stance", min_stance), ("tau_lead_gain", tau_lead_gain),
                     ("tau_lead_time", tau_lead_time), ("tau_feedback_gain", tau_feedback_gain),
                     ("tau_feedback_clip", tau_feedback_clip), ("tau_feedback_brake_clip", tau_feedback_brake_clip),
                     ("speed_estimate_time", speed_estimate_time), ("command_lead_time", command_lead_time),
                     ("command_lead_window", command_lead_window), ("command_lead_gap", command_lead_gap),
                     ("provenance", provenance)):
            if v is not None:
                kw[k] = v
        return ControllerParams(self.values(), **kw)

    def _option_kwargs(self) -> dict[str, Any]:
        return {"fidelity": self.fidelity, "v_c": self.v_c, "hip_ref_convention": self.hip_ref_convention,
                "cpg_input_variant": self.cpg_input_variant,
                **{o.name: getattr(self, o.name) for o in NUMERIC_OPTIONS}, "provenance": self.provenance}

    # --- normalised vectors
    def to_unit(self, names: Sequence[str]) -> np.ndarray:
        """Values of ``names`` mapped to [0, 1]: (v − lower)/(upper − lower) (OPTIMIZED_PARAMS.md §2)."""
        out = np.empty(len(names))
        for i, n in enumerate(names):
            s = self.spec(n)
            out[i] = (self[n] - s.lower) / (s.upper - s.lower)
        return out

    def from_unit(self, x: np.ndarray, names: Sequence[str]) -> ControllerParams:
        """A copy whose ``names`` take lower + x (upper − lower); x must be finite and in [0, 1]."""
        x = np.asarray(x, dtype=np.float64).ravel()
        if x.shape[0] != len(names):
            raise ValueError(f"from_unit: {x.shape[0]} values for {len(names)} names")
        new = {}
        for xi, n in zip(x, names, strict=True):
            s = self.spec(n)
            if not math.isfinite(xi) or xi < 0.0 or xi > 1.0:
                raise ValueError(f"normalised value of {n!r} must be finite and in [0, 1], got {xi!r}")
            new[n] = min(max(s.lower + float(xi) * (s.upper - s.lower), s.lower), s.upper)
        return self.replace(**new)

    # --- speed laws and effective constants
    def speed_law_coefficients(self) -> np.ndarray:
        """float64[24]: (K, L, M) of each speed law, layout.SPEED_LAW_NAMES order (M = 0 for linear laws)."""
        return speed_law_coefficients(self.values())

    def speed_laws(self, v_ref: float, n_strikes: int = SPEED.switch_after_strikes) -> np.ndarray:
        """The 8 speed-law values (layout.SPEED_LAW_NAMES order) at target speed ``v_ref`` [m/s], clamps applied.

        Before the 6th strike (``n_strikes < 6``) v_ref is replaced by v_c, i.e. the constant terms are returned;
        from it on, by min(v_ref, v_ref_max). (``v_ref_rise_rate``, ``v_ref_fall_rate`` and the lead options need
        the past of v_ref or the body's speed; they act only in the controller.)
        """
        v_ref = float(v_ref)
        if not math.isfinite(v_ref):
            raise ValueError(f"v_ref must be finite, got {v_ref!r}")
        v_ref = min(v_ref, self.v_ref_max)
        v_eff = v_ref if n_strikes >= SPEED.switch_after_strikes else self.v_c
        out = np.zeros(L.N_LAWS)
        eval_speed_laws(self.speed_law_coefficients(), v_eff - self.v_c, out)
        return out

    def effective_constants(self) -> dict[str, float]:
        """The speed-independent constants as the rules use them: θ_ref ≥ 0.005, φ_h,ref (convention), k_φ,k ≥ 0."""
        return {"theta_ref": max(self["theta_ref"], SPEED.theta_ref_min),
                "phi_h_ref": effective_hip_ref(self["phi_h_ref"], self.hip_ref_convention),
                "k_phi_k": max(self["k_phi_k"], SPEED.law_min)}

    def init_state(self) -> dict[str, float]:
        """Initial state, layout.INIT_FIELDS → value (with the paper set: the values of OPTIMIZED_PARAMS.md §5)."""
        return {n: self[n] for n in L.INIT_FIELDS}

    def as_kernel_array(self) -> np.ndarray:
        """The flat float64 constant array ``cp`` consumed by ``controller_tick`` (parameters + fixed tables)."""
        from .control.controller import build_kernel_params

        return build_kernel_params(self)

    # --- serialisation
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (see :meth:`from_dict` for the format; the :data:`NUMERIC_OPTIONS` only where they differ
        from their default: the reference options when set, ``min_stance`` when not the paper's 0.2 s)."""
        d = {"format": FORMAT, "format_version": FORMAT_VERSION, "fidelity": self.fidelity, "v_c": self.v_c,
             "hip_ref_convention": self.hip_ref_convention, "cpg_input_variant": self.cpg_input_variant}
        d.update({o.name: getattr(self, o.name) for o in NUMERIC_OPTIONS if getattr(self, o.name) != o.default})
        d.update(provenance=dict(self.provenance), values=self.values())
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], fidelity: str | None = None) -> ControllerParams:
        """Build from a dict written by :meth:`to_dict`.

        Keys: "fidelity" (required: "paper" | "fast"), "values" (required: name → value for every non-dead
        parameter; dead ones optional), optional "v_c" (default 1.5), "hip_ref_convention", "cpg_input_variant"
        (default "paper-era"), "v_ref_max" (a speed limit [m/s]; absent = none), "v_ref_rise_rate" and
        "v_ref_fall_rate" (rate limits [m/s²]; absent = none), "v_ref_lead_max" and
        "v_ref_rise_lead_max" (lead bounds [m/s]; absent = none), "min_stance" (the state machine's shortest
        stance [s]; absent = the paper's 0.2 s),
        "provenance", "format", "format_version". Unknown,
        missing, non-finite or out-of-bounds values raise ValueError naming the field. If ``fidelity`` is given and
        differs from the file's, a UserWarning is issued (the set is still loaded, keeping its own fidelity).
        """
        if not isinstance(d, Mapping):
            raise ValueError("controller parameter file must hold a JSON object")
        allowed = {"format", "format_version", "fidelity", "v_c", "hip_ref_convention", "cpg_input_variant",
                   "provenance", "values", *(o.name for o in NUMERIC_OPTIONS)}
        extra = sorted(set(d) - allowed)
        if extra:
            raise ValueError(f"unknown top-level field(s) {extra} in controller parameter file")
        if "format" in d and d["format"] != FORMAT:
            raise ValueError(f"field 'format' must be {FORMAT!r}, got {d['format']!r}")
        if "fidelity" not in d:
            raise ValueError("field 'fidelity' is missing (expected one of ('paper', 'fast'))")
        fid = d["fidelity"]
        if fid not in FIDELITIES:
            raise ValueError(f"field 'fidelity' has unknown value {fid!r} (expected one of {FIDELITIES})")
        if fidelity is not None:
            if fidelity not in FIDELITIES:
                raise ValueError(f"fidelity must be one of {FIDELITIES}, got {fidelity!r}")
            if fidelity != fid:
                warnings.warn(f"parameter set was made for fidelity {fid!r} but is loaded for {fidelity!r}",
                              UserWarning, stacklevel=3)
        values = d.get("values")
        if not isinstance(values, Mapping):
            raise ValueError("field 'values' is missing or not an object")
        unknown = sorted(set(values) - set(_INDEX))
        if unknown:
            raise ValueError(f"unknown controller parameter(s) {unknown} in field 'values'")
        missing = [s.name for s in SPECS if s.group != "dead" and s.name not in values]
        if missing:
            raise ValueError(f"missing controller parameter(s) {missing} in field 'values'")
        v_c = d.get("v_c", SPEED.v_c_paper_era)
        if isinstance(v_c, bool) or not isinstance(v_c, (int, float)) or not math.isfinite(v_c):
            raise ValueError(f"field 'v_c' must be a finite number, got {v_c!r}")
        numeric = {o.name: d.get(o.name, o.default) for o in NUMERIC_OPTIONS}          # checked by __init__
        prov = d.get("provenance", {})
        if not isinstance(prov, Mapping):
            raise ValueError("field 'provenance' must be an object")
        return cls(values, fidelity=fid, v_c=v_c, hip_ref_convention=d.get("hip_ref_convention", "paper-era"),
                   cpg_input_variant=d.get("cpg_input_variant", "paper-era"), **numeric, provenance=prov)

    @classmethod
    def load(cls, path: str | Path, fidelity: str | None = None) -> ControllerParams:
        """Load a JSON parameter file (validated as :meth:`from_dict`); ``fidelity`` = the fidelity it is used for."""
        path = Path(path)
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as e:
            raise ValueError(f"{path}: not valid JSON ({e})") from None
        try:
            return cls.from_dict(d, fidelity=fidelity)
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from None

    def save(self, path: str | Path, provenance: Mapping[str, Any] | None = None) -> None:
        """Write the set as JSON; ``provenance`` (if given) replaces the stored provenance in the file."""
        d = self.to_dict()
        if provenance is not None:
            d["provenance"] = dict(provenance)
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(d, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")

    @classmethod
    def paper(cls) -> ControllerParams:
        """The paper's optimised set (assets/params/paper.json, transcribed from OPTIMIZED_PARAMS.md); loaded once
        per process (the set is immutable, so the instance is shared)."""
        return _paper_cached()


@functools.lru_cache(maxsize=1)
def _paper_cached() -> ControllerParams:
    return ControllerParams.load(_default_paper_file(), fidelity="paper")


def _checked_value(name: str, v: Any) -> float:
    s = _SPEC[name]
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ValueError(f"controller parameter {name!r} must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"controller parameter {name!r} is not finite ({v!r})")
    if v < s.lower or v > s.upper:
        raise ValueError(f"controller parameter {name!r} = {v!r} is outside its bounds [{s.lower}, {s.upper}]")
    return v


class ReducedBound(NamedTuple):
    """Bound of one coordinate of the paper's reduced 11-parameter optimisations (OPTIMIZED_PARAMS.md §4)."""

    name: str           # a layout.SPEED_LAW_NAMES entry, or a constant's parameter name
    lower: float
    upper: float
    unit: str


REDUCED_BOUNDS: tuple[ReducedBound, ...] = (   # OPTIMIZED_PARAMS.md §4, "The reduced optimisations ... bounds"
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
