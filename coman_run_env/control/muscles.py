"""Hill-type muscle–tendon units (MTU): geometry and one compiled step for all 24 sagittal muscles (their constants:
:mod:`coman_run_env.control.muscle_tables`).

Model (docs/controller.md#muscles, Geyer & Herr 2010): contractile element (CE) with force–length f_l and force–velocity
f_v, parallel element (PE), buffer element (BE, acts in compression below l_min) and series element (SE). Per 1 ms
tick:

1. the stimulation S (already clamped to [0.01, 1] by the caller, after optional noise) drives the activation
   A_k = (f S_k + A_{k−1})/(1 + f), f = Δt/τ_A (backward Euler, τ_A = 10 ms);
2. l_mtu and the moment arms are computed once from the current joint angles (§5);
3. l_ce is integrated with 5 explicit Euler sub-steps of 0.2 ms (l_ce ≥ 0);
4. the output force F_m = F_SE is the one evaluated in the 5th sub-step from l_ce *before* that sub-step's increment,
   and the stored v_ce is that sub-step's velocity (docs/controller.md#where-the-original-is-easy-to-misread).

Initial state: l_ce = l_opt, A = 0, F_m = 0 (this reproduces the original's large first-tick force transient).

Sign conventions (docs/model.md#conventions): joint angles in raw model coordinates (hip + = extension, knee + =
flexion, ankle + = plantar-flexion, shoulder + = arm backward, elbow + = forearm backward); a muscle's torque sign
s = +1 if its torque increases the joint angle. v_ce < 0 = shortening.
"""

from __future__ import annotations

import math

import numpy as np

from coman_run_env.compiled import inline_kernel, kernel, numpy_errors_inline_kernel, numpy_errors_kernel

from .. import layout as L
from .muscle_tables import (  # the tables, re-exported: the muscle step and its callers read them here
    ARM_MUSCLE_TABLE,
    HILL,
    LEG_MUSCLE_TABLE,
    MUSCLES,
    RF_KNEE_K_CODED,
    RF_KNEE_K_INTENDED,
    SOFT_LIMIT_TAU,
    SOFT_LIMIT_V_THRESH,
    SOFT_LIMITS,
    HillConstants,
    JointArm,
    MuscleSpec,
    SoftLimit,
    rf_arm_scale,
)

__all__ = [
    "HillConstants", "HILL", "JointArm", "MuscleSpec", "LEG_MUSCLE_TABLE", "ARM_MUSCLE_TABLE", "SoftLimit",
    "SOFT_LIMITS", "SOFT_LIMIT_V_THRESH", "SOFT_LIMIT_TAU", "RF_KNEE_K_CODED", "RF_KNEE_K_INTENDED", "MUSCLES",
    "build_muscle_table", "build_soft_limit_table", "muscle_constants", "TAB_STRIDE", "TAB_SIZE", "exp_reduced",
    "force_length", "series_force", "buffer_force", "parallel_force", "ce_velocity", "activation_step",
    "moment_arm", "length_change", "mtu_length", "hill_step", "muscles_step", "muscles_step_trig", "joint_trig",
    "MW_TRIG", "MW_SIZE", "joint_torques", "soft_limit_raw",
    "ST_A", "ST_LCE", "ST_VCE", "ST_FM", "ST_FCE", "STATE_SIZE", "init_muscle_state",
]


# --- the flat muscle table in ``cp``: per muscle [F_max, v_max, l_opt, l_slack, n_arms, arm0(9), arm1(9),
#     derived constants(7)], arm = [joint index (layout.JOINT_NAMES), law (0 const, 1 cos, 2 scaled cos), r0, φ_max,
#     φ_ref, ρ, s, k, sin(k (φ_ref − φ_max)), cos φ_max, sin φ_max] (angles in rad); derived = [1/l_slack,
#     F_max/ε_ref², l_min,
#     F_max/(ε_BE l_opt)², F_max/(ε_PE l_opt)², 1/(w l_opt), v_max l_opt]
T_FMAX, T_VMAX, T_LOPT, T_LSLACK, T_NARMS, T_ARM0 = range(6)
ARM_STRIDE = 11
T_DER = T_ARM0 + 2 * ARM_STRIDE
T_INV_LS, T_K_SE, T_LMIN, T_K_BE, T_K_PE, T_INV_WL, T_VL = range(T_DER, T_DER + 7)
TAB_STRIDE = T_DER + 7
# --- then a structure-of-arrays block (24 contiguous values per field) of the constants of the l_ce sub-steps, so
#     that :func:`muscles_step` runs the 24 integrations as SIMD loops: [l_opt, l_slack, 1/l_slack, F_max/ε_ref²,
#     l_min, F_max/(ε_BE l_opt)², F_max/(ε_PE l_opt)², 1/(w l_opt), v_max l_opt, F_max]
T_SOA = L.N_MUSCLES * TAB_STRIDE
SOA_LOPT, SOA_LSLACK, SOA_INV_LS, SOA_K_SE, SOA_LMIN, SOA_K_BE, SOA_K_PE, SOA_INV_WL, SOA_VL, SOA_FMAX = (
    T_SOA + f * L.N_MUSCLES for f in range(10))
TAB_SIZE = T_SOA + 10 * L.N_MUSCLES
LAW_CONST = 0
LAW_COS = 1
LAW_SCALED_COS = 2

# --- muscle state block (in the controller state ``cs``): 5 arrays of 24
ST_A, ST_LCE, ST_VCE, ST_FM, ST_FCE = (i * L.N_MUSCLES for i in range(5))
STATE_SIZE = 5 * L.N_MUSCLES


def _joint_index(muscle_index: int, joint: str) -> int:
    if muscle_index < L.M_ARM_R:
        side = 0 if muscle_index < L.M_LEG_L else 1
        return {"hip": L.J_HIP_R, "knee": L.J_KNEE_R, "ankle": L.J_ANKLE_R}[joint] + 3 * side
    side = 0 if muscle_index < L.M_ARM_L else 1
    return {"shoulder": L.J_SH_R, "elbow": L.J_ELB_R}[joint] + 2 * side


def build_muscle_table() -> np.ndarray:
    """Flat float64[TAB_SIZE] table of the 24 MTUs (layout.MUSCLE_NAMES order) for the compiled step: one row of
    TAB_STRIDE per muscle, then the structure-of-arrays block (the same constants, field-major)."""
    tab = np.zeros(TAB_SIZE)
    for i, m in enumerate(MUSCLES):
        row = i * TAB_STRIDE
        tab[row + T_FMAX: row + T_NARMS + 1] = (m.F_max, m.v_max, m.l_opt, m.l_slack, len(m.arms))
        tab[row + T_DER: row + T_DER + 7] = (1.0 / m.l_slack, m.F_max / HILL.eps_ref ** 2, HILL.l_min_factor * m.l_opt,
                                             m.F_max / (HILL.eps_be * m.l_opt) ** 2,
                                             m.F_max / (HILL.eps_pe * m.l_opt) ** 2, 1.0 / (HILL.w * m.l_opt),
                                             m.v_max * m.l_opt)
        for a_i, a in enumerate(m.arms):
            o = row + T_ARM0 + a_i * ARM_STRIDE
            if a.law == "const":
                law, k = LAW_CONST, 1.0
            elif a.law == "cos":
                law, k = LAW_COS, 1.0
            else:
                law, k = LAW_SCALED_COS, rf_arm_scale(a.r0, a.r_min, a.phi_min_deg, a.phi_max_deg)
            phi_max = math.radians(a.phi_max_deg)
            phi_ref = math.radians(a.phi_ref_deg)
            tab[o: o + ARM_STRIDE] = (_joint_index(i, a.joint), law, a.r0, phi_max, phi_ref, a.rho, a.sign, k,
                                      math.sin(k * (phi_ref - phi_max)), math.cos(phi_max), math.sin(phi_max))
    rows = tab[:T_SOA].reshape(L.N_MUSCLES, TAB_STRIDE)
    for off, col in ((SOA_LOPT, T_LOPT), (SOA_LSLACK, T_LSLACK), (SOA_INV_LS, T_INV_LS), (SOA_K_SE, T_K_SE),
                     (SOA_LMIN, T_LMIN), (SOA_K_BE, T_K_BE), (SOA_K_PE, T_K_PE), (SOA_INV_WL, T_INV_WL),
                     (SOA_VL, T_VL), (SOA_FMAX, T_FMAX)):
        tab[off: off + L.N_MUSCLES] = rows[:, col]
    return tab


def build_soft_limit_table() -> np.ndarray:
    """float64[10 * 3]: (q_min [rad], q_max [rad], k) per joint, layout.JOINT_NAMES order."""
    return np.array([(math.radians(s.q_min_deg), math.radians(s.q_max_deg), s.k) for s in SOFT_LIMITS]).ravel()


def muscle_constants() -> dict[str, np.ndarray]:
    """Per-muscle constants in layout.MUSCLE_NAMES order (F_max, v_max, l_opt, l_slack, m_mtu, lam) — energy use."""
    return {f: np.array([getattr(m, f) for m in MUSCLES]) for f in ("F_max", "v_max", "l_opt", "l_slack",
                                                                       "m_mtu", "lam")}


def init_muscle_state() -> np.ndarray:
    """Initial muscle state block: A = 0, l_ce = l_opt, v_ce = F_m = F_ce = 0 (docs/controller.md#muscles)."""
    st = np.zeros(STATE_SIZE)
    st[ST_LCE: ST_LCE + L.N_MUSCLES] = [m.l_opt for m in MUSCLES]
    return st


# ------------------------------------------------------------------------------------------------- pure maths
@kernel
def force_length(l_ce: float, l_opt: float) -> float:
    """f_l = max(0.001, exp(c |(l_ce − l_opt)/(w l_opt)|³)) [-]."""
    d = abs((l_ce - l_opt) / (HILL.w * l_opt))
    v = math.exp(HILL.c * d * d * d)
    return v if v > HILL.f_l_floor else HILL.f_l_floor


@kernel
def series_force(l_se: float, l_slack: float, F_max: float) -> float:
    """F_se = F_max (ε/ε_ref)² for ε = (l_se − l_slack)/l_slack > 0, else 0 [N]."""
    eps = (l_se - l_slack) / l_slack
    if eps > 0.0:
        r = eps / HILL.eps_ref
        return F_max * r * r
    return 0.0


@kernel
def buffer_force(l_ce: float, l_opt: float, F_max: float) -> float:
    """F_be = F_max ((l_min − l_ce)/(ε_BE l_opt))² for l_ce ≤ l_min = 0.44 l_opt, else 0 [N]."""
    l_min = HILL.l_min_factor * l_opt
    if l_ce <= l_min:
        r = (l_min - l_ce) / (HILL.eps_be * l_opt)
        return F_max * r * r
    return 0.0


@kernel
def parallel_force(l_ce: float, l_opt: float, F_max: float) -> float:
    """F_pe = F_max ((l_ce − l_opt)/(ε_PE l_opt))² for l_ce > l_opt, else 0 [N]."""
    if l_ce > l_opt:
        r = (l_ce - l_opt) / (HILL.eps_pe * l_opt)
        return F_max * r * r
    return 0.0


@kernel
def ce_velocity(f_v: float, v_max: float) -> float:
    """Normalised CE velocity v̂ [l_opt/s] (+ = lengthening) from the force–velocity factor f_v ∈ [0, 1.5]."""
    if f_v < 1.0:
        return -v_max * (1.0 - f_v) / (1.0 + HILL.K * f_v)
    return -v_max * (f_v - 1.0) / (HILL.ecc_factor * HILL.K * (f_v - HILL.N) + 1.0 - HILL.N)


@kernel
def activation_step(a_prev: float, s: float, f: float) -> float:
    """Backward-Euler first-order activation: A = (f S + A_prev)/(1 + f), f = Δt/τ_A."""
    return (f * s + a_prev) / (1.0 + f)


@kernel
def moment_arm(law: float, r0: float, phi_max: float, k: float, q: float) -> float:
    """Moment arm [m] at joint angle q [rad]: r0 (const) or r0 cos(k (q − φ_max)) (cos / RF)."""
    if law == LAW_CONST:
        return r0
    return r0 * math.cos(k * (q - phi_max))


@kernel
def length_change(law: float, r0: float, phi_max: float, phi_ref: float, rho: float, sign: float, k: float,
                  q: float) -> float:
    """MTU length change Δl [m] relative to q = φ_ref (docs/controller.md#muscle-geometry)."""
    if law == LAW_CONST:
        return -sign * rho * r0 * (q - phi_ref)
    return -sign * rho * r0 * (math.sin(k * (q - phi_max)) - math.sin(k * (phi_ref - phi_max))) / k


@kernel
def mtu_length(tab: np.ndarray, i: int, q: np.ndarray) -> float:
    """l_mtu [m] of muscle i = l_opt + l_slack + Σ Δl over its joints; ``q`` = 10 joint angles (JOINT_NAMES)."""
    row = i * TAB_STRIDE
    l = tab[row + T_LOPT] + tab[row + T_LSLACK]
    for a in range(int(tab[row + T_NARMS])):
        o = row + T_ARM0 + a * ARM_STRIDE
        l += length_change(tab[o + 1], tab[o + 2], tab[o + 3], tab[o + 4], tab[o + 5], tab[o + 6], tab[o + 7],
                           q[int(tab[o])])
    return l


_LN_FL_FLOOR = math.log(HILL.f_l_floor)
_SE_K = 1.0 / (HILL.eps_ref * HILL.eps_ref)
_BE_K = 1.0 / (HILL.eps_be * HILL.eps_be)
_PE_K = 1.0 / (HILL.eps_pe * HILL.eps_pe)


@kernel
def hill_step(a_prev: float, l_ce: float, s: float, l_mtu: float, F_max: float, v_max: float, l_opt: float,
              l_slack: float, dt: float, n_sub: int):
    """One controller tick of one MTU.

    Same maths as :func:`series_force`, :func:`buffer_force`, :func:`parallel_force`, :func:`force_length` and
    :func:`ce_velocity`, with the loop-invariant factors hoisted (results equal to rounding).

    Args:
        a_prev, l_ce: activation [-] and CE length [m] after the previous tick.
        s: stimulation (clamped) [-]; l_mtu: MTU length this tick [m]; F_max [N], v_max [l_opt/s], l_opt, l_slack [m].
        dt: tick [s]; n_sub: Euler sub-steps.

    Returns:
        (A, l_ce, v_ce [m/s], F_m = F_se [N], F_ce [N]) with F_m, v_ce, F_ce from the last sub-step, taken before its
        l_ce increment.
    """
    a = activation_step(a_prev, s, dt / HILL.tau_act)
    h = dt / n_sub
    inv_ls = 1.0 / l_slack
    k_se = F_max * _SE_K
    l_min = HILL.l_min_factor * l_opt
    k_be = F_max * _BE_K / (l_opt * l_opt)
    k_pe = F_max * _PE_K / (l_opt * l_opt)
    inv_wl = 1.0 / (HILL.w * l_opt)
    a_f = a * F_max
    vl = v_max * l_opt
    f_se = 0.0
    f_be = 0.0
    f_pe = 0.0
    f_v = 0.0
    v_ce = 0.0
    for _ in range(n_sub):
        eps = (l_mtu - l_ce - l_slack) * inv_ls
        f_se = k_se * eps * eps if eps > 0.0 else 0.0
        if l_ce <= l_min:
            f_be = k_be * (l_min - l_ce) * (l_min - l_ce)
        else:
            f_be = 0.0
        if l_ce > l_opt:
            f_pe = k_pe * (l_ce - l_opt) * (l_ce - l_opt)
        else:
            f_pe = 0.0
        d = abs(l_ce - l_opt) * inv_wl
        x = HILL.c * d * d * d
        f_l = math.exp(x) if x > _LN_FL_FLOOR else HILL.f_l_floor
        f_v = (f_se + f_be) / (a_f * f_l + f_pe)
        if f_v > HILL.f_v_max:
            f_v = HILL.f_v_max
        elif f_v < 0.0:
            f_v = 0.0
        if f_v < 1.0:
            v_ce = -vl * (1.0 - f_v) / (1.0 + HILL.K * f_v)
        else:
            v_ce = -vl * (f_v - 1.0) / (HILL.ecc_factor * HILL.K * (f_v - HILL.N) + 1.0 - HILL.N)
        l_ce = l_ce + v_ce * h
        if l_ce < 0.0:
            l_ce = 0.0
    f_ce = f_se + f_be - f_pe * f_v
    if f_ce < 0.0:
        f_ce = 0.0
    return a, l_ce, v_ce, f_se, f_ce


# --- e^x without a libm call (a call would keep LLVM from vectorising the sub-step loop): x = n ln 2 + r with n the
#     nearest integer to x/ln 2 (1.5·2⁵² rounding trick, exact in IEEE double), ln 2 split in two (Cody–Waite; n ln2_hi
#     is exact), e^r from its Taylor polynomial of degree 13 (|r| ≤ ln 2/2: truncation < 5e-18 relative), 2^n by
#     exact power-of-two factors.
EXP_REDUCED_MIN = -10.7
"""Lower end of the domain of :func:`exp_reduced` (inside n ≥ −15, i.e. x > −15.5 ln 2 ≈ −10.744) [-]."""
EXP_REDUCED_MAX = 0.34
"""Upper end of the domain of :func:`exp_reduced` (inside n = 0, i.e. x < ln 2/2 ≈ 0.3466) [-]."""
_LOG2E = 1.4426950408889634
_LN2_HI = 6.93147180369123816490e-01        # 0x1.62e42fee00000p-1 (low 32 bits zero)
_LN2_LO = 1.90821492927058770002e-10        # ln 2 − _LN2_HI
_ROUND = 6755399441055744.0                 # 1.5·2⁵²: (y + _ROUND) − _ROUND = y rounded to the nearest integer
_E2, _E3, _E4, _E5, _E6, _E7, _E8, _E9, _E10, _E11, _E12, _E13 = (1.0 / math.factorial(k) for k in range(2, 14))


@inline_kernel
def exp_reduced(x: float) -> float:
    """e^x [-] for x in [EXP_REDUCED_MIN, EXP_REDUCED_MAX] = [−10.7, 0.34], within about 1 ulp of ``math.exp``.

    Branch-free and call-free, so that loops using it vectorise; outside the domain the result is wrong (the 2^n
    factor only covers n ∈ [−15, 0]).
    """
    n = (x * _LOG2E + _ROUND) - _ROUND
    r = (x - n * _LN2_HI) - n * _LN2_LO
    p = _E13
    p = p * r + _E12
    p = p * r + _E11
    p = p * r + _E10
    p = p * r + _E9
    p = p * r + _E8
    p = p * r + _E7
    p = p * r + _E6
    p = p * r + _E5
    p = p * r + _E4
    p = p * r + _E3
    p = p * r + _E2
    p = p * r + 1.0
    p = p * r + 1.0
    m = -n
    s8 = m >= 8.0
    p = p * (0.00390625 if s8 else 1.0)
    m = m - (8.0 if s8 else 0.0)
    s4 = m >= 4.0
    p = p * (0.0625 if s4 else 1.0)
    m = m - (4.0 if s4 else 0.0)
    s2 = m >= 2.0
    p = p * (0.25 if s2 else 1.0)
    m = m - (2.0 if s2 else 0.0)
    return p * (0.5 if m >= 1.0 else 1.0)


# denominator of the saturated eccentric velocity (f_v = 1.5)
_SAT_Q = HILL.ecc_factor * HILL.K * (HILL.f_v_max - HILL.N) + 1.0 - HILL.N


@numpy_errors_inline_kernel
def _ce_substep(tab: np.ndarray, l_ce: float, l_mtu: float, a_f: float, i: int):
    """One explicit-Euler sub-step's forces and CE velocity of muscle i, branch-free (SIMD across muscles).

    Same maths as the loop body of :func:`hill_step`, with f_v = num/den clamped to [0, 1.5] folded into one division
    (num = F_se + F_be ≥ 0, den = A F_max f_l + F_pe > 0); den is taken as 1 when num = 0 (then v = −v_max l_opt
    exactly, whatever f_l).

    Returns:
        (v_ce [m/s], F_se, F_be, F_pe [N], num [N], den [N]).
    """
    l_opt = tab[SOA_LOPT + i]
    eps = (l_mtu - l_ce - tab[SOA_LSLACK + i]) * tab[SOA_INV_LS + i]
    eps = eps if eps > 0.0 else 0.0
    f_se = tab[SOA_K_SE + i] * eps * eps
    db = tab[SOA_LMIN + i] - l_ce
    db = db if db > 0.0 else 0.0
    f_be = tab[SOA_K_BE + i] * db * db
    dp = l_ce - l_opt
    dp = dp if dp > 0.0 else 0.0
    f_pe = tab[SOA_K_PE + i] * dp * dp
    d = abs(l_ce - l_opt) * tab[SOA_INV_WL + i]
    x = HILL.c * d * d * d
    above = x > _LN_FL_FLOOR
    f_l = exp_reduced(x if above else _LN_FL_FLOOR)
    f_l = f_l if above else HILL.f_l_floor
    num = f_se + f_be
    den = a_f * f_l + f_pe
    den = den if num != 0.0 else 1.0
    conc = num < den
    ecc = num < HILL.f_v_max * den
    p_v = den - num if conc else (num - den if ecc else HILL.f_v_max - 1.0)
    q_v = den + HILL.K * num if conc else (
        HILL.ecc_factor * HILL.K * (num - HILL.N * den) + (1.0 - HILL.N) * den if ecc else _SAT_Q)
    v_ce = -tab[SOA_VL + i] * p_v / q_v
    return v_ce, f_se, f_be, f_pe, num, den


MW_TRIG = 4 * L.N_MUSCLES
"""Offset of cos q_j (10), then sin q_j (10), in the muscle work array (after l_mtu, moment arms, A·F_max)."""
MW_SIZE = MW_TRIG + 2 * L.N_JOINTS
"""Length of the muscle work array of :func:`muscles_step` [-]."""


@kernel
def joint_trig(q: np.ndarray, trig: np.ndarray) -> None:
    """trig[j] = cos q_j, trig[10 + j] = sin q_j for the 10 joint angles q [rad] (layout.JOINT_NAMES order)."""
    for j in range(L.N_JOINTS):
        trig[j] = math.cos(q[j])
        trig[L.N_JOINTS + j] = math.sin(q[j])


@kernel
def muscles_step(tab: np.ndarray, st: np.ndarray, stim: np.ndarray, q: np.ndarray, dt: float, n_sub: int,
                 tau: np.ndarray, work: np.ndarray) -> None:
    """Advance all 24 MTUs by one tick and write their joint torques (the compiled hot path).

    Fills cos/sin q into ``work`` (:func:`joint_trig`) and runs :func:`muscles_step_trig`; same maths as
    :func:`hill_step` for every muscle (equal to rounding).

    Args:
        tab: flat table from :func:`build_muscle_table`.
        st: muscle state block (ST_* offsets), updated in place.
        stim: 24 clamped stimulations (layout.MUSCLE_NAMES order).
        q: 10 current joint angles [rad] (layout.JOINT_NAMES order).
        dt: tick [s]; n_sub: Euler sub-steps (≥ 1).
        tau: float64[10], overwritten with Σ s r(q) F_m per joint [N·m] (same as :func:`joint_torques`).
        work: float64[≥ MW_SIZE = 4 * 24 + 20] scratch (l_mtu, the two moment arms and A·F_max per muscle, cos/sin q).
    """
    joint_trig(q, work[MW_TRIG: MW_SIZE])
    muscles_step_trig(tab, st, stim, q, dt, n_sub, tau, work)


@numpy_errors_kernel
def muscles_step_trig(tab: np.ndarray, st: np.ndarray, stim: np.ndarray, q: np.ndarray, dt: float, n_sub: int,
                      tau: np.ndarray, work: np.ndarray) -> None:
    """:func:`muscles_step` with cos q_j, sin q_j already in work[MW_TRIG: MW_SIZE] (shared with the kinematics).

    The sub-step loop is outside the muscle loop, and its body is branch-free and call-free (:func:`_ce_substep`,
    :func:`exp_reduced`) on the structure-of-arrays constants, so that LLVM vectorises the 24 independent
    integrations. Arguments as in :func:`muscles_step`.
    """
    n = L.N_MUSCLES
    f_act = dt / HILL.tau_act
    h = dt / n_sub
    wq = MW_TRIG                       # cos q_j, sin q_j of the 10 joints
    waf = 3 * n                        # A·F_max
    for i in range(n):
        row = i * TAB_STRIDE
        lm = tab[row + T_LOPT] + tab[row + T_LSLACK]
        for a in range(int(tab[row + T_NARMS])):
            o = row + T_ARM0 + a * ARM_STRIDE
            j = int(tab[o])
            law = tab[o + 1]
            if law == LAW_CONST:
                r = tab[o + 2]
                lm -= tab[o + 6] * tab[o + 5] * tab[o + 2] * (q[j] - tab[o + 4])
            elif law == LAW_COS:           # cos/sin(q − φ_max) from the joint's cos/sin
                cq = work[wq + j]
                sq = work[wq + L.N_JOINTS + j]
                r = tab[o + 2] * (cq * tab[o + 9] + sq * tab[o + 10])
                lm -= tab[o + 6] * tab[o + 5] * tab[o + 2] * (sq * tab[o + 9] - cq * tab[o + 10] - tab[o + 8])
            else:
                kk = tab[o + 7]
                ang = kk * (q[j] - tab[o + 3])
                r = tab[o + 2] * math.cos(ang)
                lm -= tab[o + 6] * tab[o + 5] * tab[o + 2] * (math.sin(ang) - tab[o + 8]) / kk
            work[n + 2 * i + a] = r
        work[i] = lm
    for i in range(n):
        act = (f_act * stim[i] + st[ST_A + i]) / (1.0 + f_act)
        st[ST_A + i] = act
        work[waf + i] = act * tab[SOA_FMAX + i]
    for _ in range(n_sub - 1):
        for i in range(n):
            l_ce = st[ST_LCE + i]
            v_ce = _ce_substep(tab, l_ce, work[i], work[waf + i], i)[0]
            l_new = l_ce + v_ce * h
            st[ST_LCE + i] = l_new if l_new > 0.0 else 0.0
    for i in range(n):                 # the last sub-step also gives the outputs (before its l_ce increment)
        l_ce = st[ST_LCE + i]
        v_ce, f_se, f_be, f_pe, num, den = _ce_substep(tab, l_ce, work[i], work[waf + i], i)
        l_new = l_ce + v_ce * h
        st[ST_LCE + i] = l_new if l_new > 0.0 else 0.0
        st[ST_VCE + i] = v_ce
        st[ST_FM + i] = f_se
        f_v = num / den
        f_v = HILL.f_v_max if f_v > HILL.f_v_max else f_v
        f_ce = f_se + f_be - f_pe * f_v
        st[ST_FCE + i] = f_ce if f_ce > 0.0 else 0.0
    for j in range(L.N_JOINTS):
        tau[j] = 0.0
    for i in range(n):
        row = i * TAB_STRIDE
        fm = st[ST_FM + i]
        for a in range(int(tab[row + T_NARMS])):
            o = row + T_ARM0 + a * ARM_STRIDE
            tau[int(tab[o])] += tab[o + 6] * work[n + 2 * i + a] * fm


@kernel
def joint_torques(tab: np.ndarray, st: np.ndarray, q: np.ndarray, tau: np.ndarray) -> None:
    """tau[j] = Σ_muscles s r(q_j) F_m over the muscles acting on joint j (tau is overwritten) [N·m]."""
    for j in range(L.N_JOINTS):
        tau[j] = 0.0
    for i in range(L.N_MUSCLES):
        row = i * TAB_STRIDE
        fm = st[ST_FM + i]
        for a in range(int(tab[row + T_NARMS])):
            o = row + T_ARM0 + a * ARM_STRIDE
            j = int(tab[o])
            tau[j] += tab[o + 6] * moment_arm(tab[o + 1], tab[o + 2], tab[o + 3], tab[o + 7], q[j]) * fm


@kernel
def soft_limit_raw(q: float, dq: float, q_min: float, q_max: float, k: float) -> float:
    """Raw soft-limit torque τ_s [N·m] (docs/controller.md#joint-torques-and-soft-limits), before its 50 ms low-pass."""
    if q < q_min and dq < SOFT_LIMIT_V_THRESH:
        return k * (q_min - q) * (SOFT_LIMIT_V_THRESH - dq)
    if q > q_max and dq > -SOFT_LIMIT_V_THRESH:
        return -k * (q - q_max) * (SOFT_LIMIT_V_THRESH + dq)
    return 0.0
