"""Low-level actuation: series-elastic motors with the 1 kHz PI torque loop, or ideal torque; torque-sensor noise.

Series-elastic actuator (docs/model.md#actuators [CODE]), all quantities at the joint side (no gear ratio):

* joint torque  τ = K_s·(q_m − q) + D_s·(q̇_m − q̇)                       [N·m]
* motor         J·q̈_m = V_T·u − D·q̇_m − τ + s·A_co·sgn(q̇)               (q̇ = joint rate)
  with s = +1 as coded (``friction_sign="code"``, default: the friction term pushes along the joint velocity, an
  apparent sign slip of the original) or s = −1 (``"dissipative"``).
* PI loop, once per 1 ms controller tick, zero-order hold on u:
  τ_des = P_stiff·(q_ref − q_m) − D_damp·q̇_m + τ_ref;  e = τ_des − τ + n  (n = torque-sensor noise added to the
  error, docs/model.md#torque-noise);  ∫e += Δt·(e + e_prev)/2 (trapezoidal, never reset, no anti-windup);
  u = clip(P·e + I·∫e, ±100 V).

Actuators are the 10 torque joints (layout.JOINT_NAMES order; τ_ref from the controller, q_ref = 0) plus WaistSag
(position mode, τ_ref = 0, q_ref = 0) as actuator 10. Motor states live in the physics state array, not in MuJoCo.
With ``actuators="ideal"`` the 10 joints get τ = τ_ref + n held over the tick, while WaistSag keeps its SEA loop.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from coman_run_env import layout as L
from coman_run_env.body import robot as R
from coman_run_env.compiled import inline_kernel, kernel


class SeaCommon(NamedTuple):
    """Constants shared by all motors (docs/model.md#actuators)."""

    J: float = 0.1387            # kg·m², reflected motor inertia
    D: float = 25.52             # N·m·s/rad, back-EMF + rotor friction
    V_T: float = 6.175           # N·m/V
    u_max: float = 100.0         # V, voltage saturation
    controller_period: float = 0.001   # s, PI update period (docs/model.md#integration-and-the-physics-step)


class SeaJoint(NamedTuple):
    """Per-joint SEA and PI constants (docs/model.md#actuators table)."""

    K_s: float       # N·m/rad, series spring
    D_s: float       # N·m·s/rad, series damper
    A_co: float      # N·m, Coulomb friction
    P_stiff: float   # N·m/rad, impedance stiffness towards q_ref
    D_damp: float    # N·m·s/rad, impedance damping on the motor rate
    P: float         # V/N·m
    I: float         # V/(N·m·s)
    q_ref: float     # rad


SEA_COMMON = SeaCommon()
_LEG = dict(K_s=395.46, D_s=0.198, P_stiff=0.0, D_damp=0.1, P=10.0, I=0.4, q_ref=0.0)
SEA_JOINTS: dict[str, SeaJoint] = {
    "hip_r": SeaJoint(A_co=2.682984, **_LEG),      # RightHipPitch
    "knee_r": SeaJoint(A_co=2.226734, **_LEG),     # RightKneePitch
    "ankle_r": SeaJoint(A_co=2.521183, **_LEG),    # RightFootPitch
    "hip_l": SeaJoint(A_co=1.76783, **_LEG),       # LeftHipPitch
    "knee_l": SeaJoint(A_co=2.715265, **_LEG),     # LeftKneePitch
    "ankle_l": SeaJoint(A_co=1.588422, **_LEG),    # LeftFootPitch
    "shoulder_r": SeaJoint(120.0, 0.198, 1.372548, 3.0, 0.3, 10.0, 0.4, 0.0),   # RightShPitch
    "elbow_r": SeaJoint(120.0, 0.198, 0.803593, 0.0, 0.1, 10.0, 0.4, 0.0),      # RightElbPitch
    "shoulder_l": SeaJoint(120.0, 0.198, 1.909666, 3.0, 0.3, 10.0, 0.4, 0.0),   # LeftShPitch
    "elbow_l": SeaJoint(120.0, 0.198, 0.803593, 0.0, 0.1, 10.0, 0.4, 0.0),      # LeftElbPitch
    "waist": SeaJoint(395.46, 0.198, 1.820269, 1000.0, 50.0, 0.445, 0.022, 0.0),  # TorsoPitch (position mode)
    # compliant held joints kept as hinges when the MJCF has them (robot.HELD_JOINTS order), position mode
    "waist_yaw": SeaJoint(395.46, 0.198, 2.013845, 1000.0, 50.0, 0.445, 0.022, 0.0),    # TorsoYaw
    "shoulder_roll_r": SeaJoint(120.0, 0.198, 1.790012, 500.0, 50.0, 0.445, 0.022, -0.09),   # RightShRoll
    "shoulder_yaw_r": SeaJoint(8400.0, 4.2, 1.384795, 500.0, 50.0, 0.445, 0.022, -0.14),    # RightShYaw
    "shoulder_roll_l": SeaJoint(120.0, 0.198, 2.076732, 500.0, 50.0, 0.445, 0.022, 0.09),    # LeftShRoll
    "shoulder_yaw_l": SeaJoint(8400.0, 4.2, 1.671781, 500.0, 50.0, 0.445, 0.022, 0.14),     # LeftShYaw
}
"""Actuator order: layout.JOINT_NAMES, then WaistSag (index ``A_WAIST``), then the extra held joints
(``A_HELD0``.., robot.HELD_JOINTS order; skipped when welded)."""
N_ACT = 16
A_WAIST = 10
A_HELD0 = 11
N_NOISY = N_ACT
"""Actuators with a torque-noise channel (the noise array handed to the kernel): one per actuator, as the original's
one per motor (docs/model.md#torque-noise): the 10 joints, WaistSag, then the extra held joints (their channel is drawn
but
unused when they are welded, so welding does not shift the other channels' noise)."""


class TorqueNoise(NamedTuple):
    """Torque-measurement noise (docs/model.md#torque-noise): piecewise linear between uniform nodes."""

    amplitude: float = 0.4       # N·m, nodes uniform in [−a, a]
    node_period: float = 0.01    # s


TORQUE_NOISE = TorqueNoise()
_NODE_PERIOD = TORQUE_NOISE.node_period   # compile-time constant for noise_at

# actuator segment of pc (local offsets)
AP_KS, AP_DS, AP_ACO, AP_PST, AP_DDA, AP_P, AP_I, AP_QREF = range(8)
AP_STRIDE = 8
AC_J = N_ACT * AP_STRIDE
AC_D = AC_J + 1
AC_VT = AC_J + 2
AC_UMAX = AC_J + 3
AC_FRIC_SIGN = AC_J + 4
AC_DT_CTRL = AC_J + 5
AC_INV_J = AC_J + 6
N_AP = AC_J + 7

# actuator segment of ps (local offsets), N_ACT values each unless noted
AS_QM = 0
AS_QDM = N_ACT
AS_INT = 2 * N_ACT
AS_EPREV = 3 * N_ACT
AS_U = 4 * N_ACT
AS_TAU = 5 * N_ACT    # last joint torque applied [N·m]
AS_HELD = 6 * N_ACT   # 10 ideal-mode torques held over the tick
AS_MACC = 6 * N_ACT + 10   # motor accelerations of the current evaluation (scratch)
N_AS = 7 * N_ACT + 10

FRICTION_SIGNS = {"code": 1.0, "dissipative": -1.0}


def actuator_pc(*, friction_sign: str = "code") -> np.ndarray:
    """The actuator segment of ``pc``; ValueError on an unknown ``friction_sign``."""
    if friction_sign not in FRICTION_SIGNS:
        raise ValueError(f"friction_sign must be one of {tuple(FRICTION_SIGNS)}, got {friction_sign!r}")
    ap = np.zeros(N_AP)
    for a, s in enumerate(SEA_JOINTS.values()):
        o = a * AP_STRIDE
        ap[o + AP_KS], ap[o + AP_DS], ap[o + AP_ACO] = s.K_s, s.D_s, s.A_co
        ap[o + AP_PST], ap[o + AP_DDA], ap[o + AP_P], ap[o + AP_I], ap[o + AP_QREF] = (
            s.P_stiff, s.D_damp, s.P, s.I, s.q_ref)
    ap[AC_J], ap[AC_D], ap[AC_VT], ap[AC_UMAX] = SEA_COMMON.J, SEA_COMMON.D, SEA_COMMON.V_T, SEA_COMMON.u_max
    ap[AC_FRIC_SIGN] = FRICTION_SIGNS[friction_sign]
    ap[AC_DT_CTRL] = SEA_COMMON.controller_period
    ap[AC_INV_J] = 1.0 / SEA_COMMON.J
    return ap


def reset_actuator_state(as_: np.ndarray, q: np.ndarray, dq: np.ndarray, *, init_quirk: bool = True) -> None:
    """Motors at the joint positions/velocities (q, dq: float64[N_ACT], actuator order), PI states and u zero.

    ``init_quirk`` (default, [CODE] docs/parameter_sets.md#initial-state): the left-knee motor starts at zero velocity
    (the
    original writes it into the hip-yaw motor slot, which does not exist in this planar model).
    """
    as_[:] = 0.0
    as_[AS_QM:AS_QM + N_ACT] = q
    as_[AS_QDM:AS_QDM + N_ACT] = dq
    if init_quirk:
        as_[AS_QDM + L.J_KNEE_L] = 0.0


# ------------------------------------------------------------------------------------------------------------------
# Compiled pieces
# ------------------------------------------------------------------------------------------------------------------
@inline_kernel
def sea_torque(k_s: float, d_s: float, qm: float, qdm: float, q: float, qd: float) -> float:
    """Series-elastic joint torque K_s·(q_m − q) + D_s·(q̇_m − q̇) [N·m]."""
    return k_s * (qm - q) + d_s * (qdm - qd)


@inline_kernel
def motor_accel(u: float, qdm: float, tau: float, qd: float, a_co: float, fric_sign: float, inv_j: float,
                d: float, v_t: float) -> float:
    """Motor acceleration [rad/s²]: (V_T·u − D·q̇_m − τ + s·A_co·sgn(q̇)) / J, given 1/J."""
    return (v_t * u - d * qdm - tau + fric_sign * a_co * np.sign(qd)) * inv_j


@kernel
def pi_step_at(ap: np.ndarray, as_: np.ndarray, a: int, qm: float, qdm: float, q: float, qd: float, tau_ref: float,
               noise: float) -> None:
    """One 1 ms PI update of actuator ``a`` with motor state (q_m, q̇_m) and joint state (q, q̇); stores the held
    voltage u."""
    o = a * AP_STRIDE
    tau = sea_torque(ap[o + AP_KS], ap[o + AP_DS], qm, qdm, q, qd)
    tau_des = ap[o + AP_PST] * (ap[o + AP_QREF] - qm) - ap[o + AP_DDA] * qdm + tau_ref
    e = tau_des - tau + noise
    integ = as_[AS_INT + a] + 0.5 * ap[AC_DT_CTRL] * (e + as_[AS_EPREV + a])
    as_[AS_INT + a] = integ
    as_[AS_EPREV + a] = e
    umax = ap[AC_UMAX]
    as_[AS_U + a] = min(max(ap[o + AP_P] * e + ap[o + AP_I] * integ, -umax), umax)


@kernel
def pi_step(ap: np.ndarray, as_: np.ndarray, a: int, q: float, qd: float, tau_ref: float, noise: float) -> None:
    """:func:`pi_step_at` with the motor's own (accepted) state."""
    pi_step_at(ap, as_, a, as_[AS_QM + a], as_[AS_QDM + a], q, qd, tau_ref, noise)


@kernel
def _act_index(pi: np.ndarray, a: int) -> int:
    if a < L.N_JOINTS:
        return pi[R.PI_J0 + a]
    if a == A_WAIST:
        return pi[R.PI_WAIST]
    return pi[R.PI_HELD0 + a - A_HELD0]


@kernel
def pi_update_all(ap: np.ndarray, as_: np.ndarray, pi: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
                  qm: np.ndarray, qdm: np.ndarray, tau_ref: np.ndarray, noise: np.ndarray, ideal: bool) -> None:
    """Controller-tick update of every actuator at joint state (qpos, qvel) and motor state (qm, qdm): PI loops
    (SEA), or the held ideal torques τ_ref + n (the WaistSag loop is SEA in both modes; skipped when welded)."""
    for a in range(N_ACT):
        j = _act_index(pi, a)
        if j < 0:
            continue
        if ideal and a < L.N_JOINTS:
            as_[AS_HELD + a] = tau_ref[a] + noise[a]
        else:
            tr = tau_ref[a] if a < L.N_JOINTS else 0.0
            pi_step_at(ap, as_, a, qm[a], qdm[a], qpos[j], qvel[j], tr, noise[a] if a < noise.shape[0] else 0.0)


@kernel
def actuator_forces(qfrc: np.ndarray, ap: np.ndarray, as_: np.ndarray, pi: np.ndarray, qpos: np.ndarray,
                    qvel: np.ndarray, qm: np.ndarray, qdm: np.ndarray, ideal: bool) -> None:
    """Add actuator joint torques to ``qfrc`` for motor states (qm, qdm) and store motor accelerations in
    ``as_[AS_MACC:]`` (SEA) — ideal joints add their held torque and have no motor."""
    for a in range(N_ACT):
        j = _act_index(pi, a)
        if j < 0:
            continue
        if ideal and a < L.N_JOINTS:
            tau = as_[AS_HELD + a]
            as_[AS_MACC + a] = 0.0
        else:
            o = a * AP_STRIDE
            q = qpos[j]
            qd = qvel[j]
            tau = sea_torque(ap[o + AP_KS], ap[o + AP_DS], qm[a], qdm[a], q, qd)
            as_[AS_MACC + a] = motor_accel(as_[AS_U + a], qdm[a], tau, qd, ap[o + AP_ACO], ap[AC_FRIC_SIGN],
                                           ap[AC_INV_J], ap[AC_D], ap[AC_VT])
        as_[AS_TAU + a] = tau
        qfrc[j] += tau


# ------------------------------------------------------------------------------------------------------------------
# Torque-measurement noise
# ------------------------------------------------------------------------------------------------------------------
def torque_noise_nodes(rng: np.random.Generator, duration_s: float, n_act: int = N_NOISY,
                       noise: TorqueNoise = TORQUE_NOISE) -> np.ndarray:
    """Random nodes of the piecewise-linear torque noise: float64[n_nodes, n_act], node k at t = k·0.01 s, uniform in
    [−0.4, 0.4] N·m, covering [0, duration_s] (docs/model.md#torque-noise). One independent column per actuator."""
    if not (duration_s >= 0.0 and math.isfinite(duration_s)):
        raise ValueError(f"duration_s must be finite and >= 0, got {duration_s!r}")
    n_nodes = int(math.floor(duration_s / noise.node_period + 1e-9)) + 2
    return rng.uniform(-noise.amplitude, noise.amplitude, size=(n_nodes, int(n_act)))


@kernel
def noise_at(nodes: np.ndarray, t: float, out: np.ndarray) -> None:
    """Linear interpolation of the noise nodes (period 0.01 s) at time t [s] into ``out`` [N·m]; held at the last
    node beyond the end."""
    period = _NODE_PERIOD
    n = nodes.shape[0]
    s = t / period
    k = int(math.floor(s))
    if k < 0:
        k = 0
        f = 0.0
    elif k >= n - 1:
        k = n - 2
        f = 1.0
    else:
        f = s - k
    for a in range(out.shape[0]):
        out[a] = (1.0 - f) * nodes[k, a] + f * nodes[k + 1, a]
