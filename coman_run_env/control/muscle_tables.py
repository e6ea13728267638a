"""Constants of the 24 sagittal muscle–tendon units and of the controller's joint soft limits, as typed tables.

Units are in each field's comment; angles of the tables are in degrees (converted to rad where the compiled tables are
built, :mod:`coman_run_env.control.muscles`). Sign conventions (docs/model.md#conventions): hip + = extension, knee + =
flexion, ankle + = plantar-flexion, shoulder + = arm backward, elbow + = forearm backward; a muscle's torque sign
s = +1 if its torque increases the joint angle.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .. import layout as L


class HillConstants(NamedTuple):
    """Shared Hill-model constants (docs/controller.md#muscles; controller_params.json ``hill_model``, ``timing``)."""

    eps_ref: float = 0.04                   # SE strain at F_max [-]
    w: float = 0.56                         # width of the force–length curve [-]
    c: float = math.log(0.05)               # force–length shape constant ln(0.05) [-]
    K: float = 5.0                          # force–velocity curvature [-]
    N: float = 1.5                          # eccentric force enhancement [-]
    ecc_factor: float = 7.56                # eccentric branch factor [-]
    eps_be: float = 0.28                    # BE reference strain = w/2 [-]
    eps_pe: float = 0.56                    # PE reference strain = w [-]
    l_min_factor: float = 0.44              # l_min = (1 − w) l_opt [-]
    f_l_floor: float = 0.001                # lower bound of f_l [-]
    f_v_max: float = 1.5                    # f_v clamped to [0, 1.5] [-]
    tau_act: float = 0.01                   # activation time constant [s]
    dt: float = 0.001                       # controller tick [s]
    n_substeps: int = 5                     # explicit Euler sub-steps of l_ce per tick


HILL = HillConstants()


class JointArm(NamedTuple):
    """A muscle's action on one joint (docs/controller.md#muscle-geometry).

    law "cos": r = r0 cos(q − φ_max), Δl = −s ρ r0 [sin(q − φ_max) − sin(φ_ref − φ_max)];
    law "const": r = r0, Δl = −s ρ r0 (q − φ_ref);
    law "rf": the coded RF knee law r = r0 cos(k(q − φ_max)),
    Δl = −s ρ r0 [sin(k(q − φ_max)) − sin(k(φ_ref − φ_max))]/k,
    with k = arccos((r_min/r0)/(φ_min − φ_max)) (angles in rad; docs/controller.md#leg-muscles, "[CODE, important]").
    """

    joint: str                  # "hip", "knee", "ankle", "shoulder", "elbow"
    law: str                    # "cos", "const", "rf"
    r0: float                   # moment arm (r_max for "rf") [m]
    phi_max_deg: float          # angle of maximal arm [deg] (unused for "const")
    phi_ref_deg: float          # angle where l_mtu = l_opt + l_slack [deg]
    rho: float                  # length-change scale [-]
    sign: int                   # torque sign s
    r_min: float = 0.0          # "rf" only [m]
    phi_min_deg: float = 0.0    # "rf" only [deg]


class MuscleSpec(NamedTuple):
    """Constants of one MTU (docs/controller.md#leg-muscles)."""

    name: str
    F_max: float                # maximal isometric force [N]
    v_max: float                # maximal shortening velocity [l_opt/s]
    l_opt: float                # optimal CE length [m]
    l_slack: float              # SE slack length [m]
    m_mtu: float                # MTU mass [kg] (energy only)
    lam: float                  # slow-twitch fibre fraction [-] (energy only)
    arms: tuple[JointArm, ...]


# docs/controller.md#leg-muscles (per leg), layout.LEG_MUSCLES order
LEG_MUSCLE_TABLE: tuple[MuscleSpec, ...] = (
    MuscleSpec("SOL", 1415.0, 9.0, 0.017, 0.110, 0.24, 0.81, (JointArm("ankle", "cos", 0.021, 20, -10, 0.5, 1),)),
    MuscleSpec("TA", 285.0, 18.0, 0.026, 0.100, 0.07, 0.70, (JointArm("ankle", "cos", 0.017, -10, 20, 0.7, -1),)),
    MuscleSpec("GAS", 530.0, 18.0, 0.021, 0.170, 0.11, 0.54, (JointArm("ankle", "cos", 0.021, 20, -10, 0.7, 1),
                                                               JointArm("knee", "cos", 0.021, 40, 15, 0.7, 1))),
    MuscleSpec("VAS", 2125.0, 18.0, 0.034, 0.098, 0.72, 0.50, (JointArm("knee", "cos", 0.026, 15, 55, 0.7, -1),)),
    MuscleSpec("HAM", 1060.0, 18.0, 0.043, 0.132, 0.45, 0.44, (JointArm("knee", "cos", 0.021, 0, 0, 0.7, 1),
                                                                JointArm("hip", "const", 0.034, 0, -25, 0.7, 1))),
    MuscleSpec("GLU", 530.0, 18.0, 0.047, 0.056, 0.25, 0.50, (JointArm("hip", "const", 0.043, 0, -30, 0.5, 1),)),
    MuscleSpec("HFL", 710.0, 18.0, 0.047, 0.043, 0.33, 0.50, (JointArm("hip", "const", 0.043, 0, 0, 0.5, -1),)),
    MuscleSpec("RF", 425.0, 18.0, 0.034, 0.149, 0.14, 0.45, (JointArm("knee", "rf", 0.026, 135, 55, 0.5, -1,
                                                                      r_min=0.017, phi_min_deg=15),
                                                             JointArm("hip", "const", 0.034, 0, 10, 0.3, -1))),
)
# docs/controller.md#arm-muscles (per arm), layout.ARM_MUSCLES order
ARM_MUSCLE_TABLE: tuple[MuscleSpec, ...] = (
    MuscleSpec("SFL", 525.0, 18.0, 0.043, 0.042, 0.23, 0.57, (JointArm("shoulder", "cos", 0.014, -30, -15, 0.7, -1),)),
    MuscleSpec("SET", 180.0, 18.0, 0.059, 0.038, 0.11, 0.42, (JointArm("shoulder", "cos", 0.018, -70, -120, 0.6, 1),)),
    MuscleSpec("EFL", 390.0, 18.0, 0.050, 0.072, 0.19, 0.46, (JointArm("elbow", "cos", 0.016, -70, -60, 1.0, -1),)),
    MuscleSpec("EET", 460.0, 18.0, 0.053, 0.051, 0.24, 0.32, (JointArm("elbow", "cos", 0.010, -25, -60, 0.8, 1),)),
)
assert tuple(m.name for m in LEG_MUSCLE_TABLE) == L.LEG_MUSCLES
assert tuple(m.name for m in ARM_MUSCLE_TABLE) == L.ARM_MUSCLES

MUSCLES: tuple[MuscleSpec, ...] = LEG_MUSCLE_TABLE * 2 + ARM_MUSCLE_TABLE * 2
"""The 24 MTUs in layout.MUSCLE_NAMES order (right leg, left leg, right arm, left arm)."""


def rf_arm_scale(r_max: float, r_min: float, phi_min_deg: float, phi_max_deg: float) -> float:
    """The RF knee-arm scale as coded: arccos((r_min/r_max)/(φ_min − φ_max)) (docs/controller.md#leg-muscles)."""
    return math.acos((r_min / r_max) / (math.radians(phi_min_deg) - math.radians(phi_max_deg)))


RF_KNEE_K_CODED = rf_arm_scale(0.026, 0.017, 15.0, 135.0)
"""1.88829: the coded k (used; RF is a knee flexor below ≈ 87°)."""
RF_KNEE_K_INTENDED = math.acos(0.017 / 0.026) / (math.radians(15.0) - math.radians(135.0))
"""−0.40973: the evident intent (not used by the paper's results; kept for reference)."""


class SoftLimit(NamedTuple):
    """Controller soft limit of one torque-controlled joint (docs/controller.md#joint-torques-and-soft-limits;
    controller_params.json)."""

    joint: str
    q_min_deg: float
    q_max_deg: float
    k: float                  # gain [N·m·s/rad²]


SOFT_LIMITS: tuple[SoftLimit, ...] = (     # layout.JOINT_NAMES order
    SoftLimit("hip_r", -100, 30, 135.514), SoftLimit("knee_r", 5, 110, 135.514), SoftLimit("ankle_r", -20, 40, 135.514),
    SoftLimit("hip_l", -100, 30, 135.514), SoftLimit("knee_l", 5, 110, 135.514), SoftLimit("ankle_l", -20, 40, 135.514),
    SoftLimit("shoulder_r", -180, 20, 0.0), SoftLimit("elbow_r", -100, -5, 150.0),
    SoftLimit("shoulder_l", -180, 20, 0.0), SoftLimit("elbow_l", -100, -5, 150.0),
)
assert tuple(s.joint for s in SOFT_LIMITS) == L.JOINT_NAMES
SOFT_LIMIT_V_THRESH = 0.01745
"""Velocity threshold of the soft-limit law [rad/s] (docs/controller.md#joint-torques-and-soft-limits)."""
SOFT_LIMIT_TAU = 0.05
"""Time constant of the soft-limit torque low-pass [s] (backward Euler at 1 ms)."""
