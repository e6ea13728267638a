"""The COMAN model: named index maps, planar kinematics, sensors, stop checks, Table I initial state.

The MJCF files, their names, loading and the stop ranges read from the model are in :mod:`coman_run_env.body.mjcf`
(re-exported here).

Conventions (docs/model.md#conventions): x forward, z up, y to the robot's left. All sagittal hinges turn about +y; a
body at
world pitch ``phi`` maps a body-frame vector (bx, bz) to world (cos(phi)·bx + sin(phi)·bz, −sin(phi)·bx + cos(phi)·bz).
Hip + = extension (foot moves backward), knee + = flexion, ankle + = plantar-flexion (toes down), toe + = toe plate
rotated down, waist/torso pitch + = forward lean. Angles rad, lengths m, forces N, torques N·m.

Compiled helpers here work on the robot segment of the flat arrays built by :func:`robot_pi` / :func:`robot_pc`
(offsets ``PI_*`` / ``PC_*`` below, compile-time constants for numba); the physics kernel appends its own segments.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import numpy as np

from coman_run_env import layout as L
from coman_run_env.body.mjcf import (  # the MJCF names and loading, re-exported
    HELD_ANGLES,  # noqa: F401
    HELD_JOINTS,
    ROOT_JOINTS,
    STOP_JOINTS,  # noqa: F401
    TOE_JOINTS,
    WAIST_JOINT,
    StopRange,
    default_model_path,  # noqa: F401
    load_model,
    stop_ranges,
)
from coman_run_env.compiled import inline_kernel, kernel


# ------------------------------------------------------------------------------------------------------------------
# Tables (every number from the reference pack, with its citation)
# ------------------------------------------------------------------------------------------------------------------
class LegGeometry(NamedTuple):
    """Sagittal leg geometry [m] (docs/model.md#bodies-and-masses anchors, §7.1–7.2 feet)."""

    hip_to_knee: float = 0.1024 + 0.1234      # RThighUpLeg→RThighLowLeg→RLowLeg anchors (z offsets)
    knee_to_ankle: float = 0.201              # RLowLeg→RFootmot anchor
    ankle_to_sole: float = 0.1                # sole plane z = −0.1 of the foot frame (Point_RFoot_F)
    toe_hinge_x: float = 0.045                # Point_RSpring (0.045, 0, −0.1) of the foot frame
    sole_rows_x: tuple[float, ...] = (-0.060, -0.025, 0.010, 0.045)   # sole grid x (foot frame), z = −0.1
    toe_rows_x: tuple[float, ...] = (0.0, 0.0175, 0.035)              # toe grid x (toe frame), z = 0
    points_per_row: int = 4                   # y ∈ {−0.045, −0.015, 0.015, 0.045}


GEOMETRY = LegGeometry()


class HomePose(NamedTuple):
    """Home-pose facts (docs/model.md#bodies-and-masses) used by tests."""

    waist_height: float = 0.5268              # m, soles on the ground, all q = 0
    com_height: float = 0.5384                # m, whole-body COM (pack value with shoulder roll/yaw at 0)
    total_mass: float = 28.983467             # kg


HOME = HomePose()

FALL_HEIGHT = 0.15
"""Waist-to-lowest-sole height that ends a run [m] (docs/model.md#stop-conditions)."""


@dataclass(frozen=True)
class InitialStateTable:
    """Table I initial state as used with the paper's parameter set (docs/parameter_sets.md#initial-state) [CODE,
    paper-era].

    Keys of :data:`INIT_DEFAULTS` are ``layout.INIT_FIELDS``; waist x = 0. Rates in rad/s or m/s.
    """

    vx_w: float = 1.5                 # m/s, floating-base x velocity (HEAD: 1.6)
    z_w: float = 0.51223863           # m, waist origin height
    vz_w: float = 0.00185412          # m/s
    theta_w: float = 0.06613346       # rad, waist pitch (+ forward lean)
    dtheta_w: float = 3.91008657      # rad/s
    q_hip_r: float = -0.77071918
    dq_hip_r: float = -3.83071851
    q_knee_r: float = 0.24857749
    dq_knee_r: float = -3.64650428
    q_ankle_r: float = 0.07297330
    dq_ankle_r: float = -3.85941459
    q_hip_l: float = 0.06109374
    dq_hip_l: float = -1.23523796
    q_knee_l: float = 1.22608835
    dq_knee_l: float = 3.78344275
    q_ankle_l: float = 0.30323805
    dq_ankle_l: float = 4.18894087


class ArmInit(NamedTuple):
    """Arm initial state (docs/parameter_sets.md#initial-state): shoulder = ±gain·(φ_h,L − φ_h,R) + offset (R +, L
    −)."""

    shoulder_gain: float = 0.3
    shoulder_offset: float = -0.3         # rad
    shoulder_rate: float = 4.87004676     # rad/s, right +, left −
    elbow: float = -0.25                  # rad (flexion), rate 0


INIT_DEFAULTS: dict[str, float] = {k: float(getattr(InitialStateTable(), k)) for k in L.INIT_FIELDS}
ARM_INIT = ArmInit()

# ------------------------------------------------------------------------------------------------------------------
# Flat-array layout of the robot segment (int64 ``pi`` and float64 ``pc``); the physics kernel appends after these
# ------------------------------------------------------------------------------------------------------------------
PI_X = 0            # qpos/qvel index of root_x (all joints are 1-dof: qpos index == dof index)
PI_Z = 1
PI_PITCH = 2
PI_J0 = 3           # 10 indices, layout.JOINT_NAMES order
PI_WAIST = 13       # waist hinge index, −1 when welded
PI_TOE_R = 14
PI_TOE_L = 15
PI_NQ = 16
PI_HELD0 = 17       # len(HELD_JOINTS) indices of the extra held hinges (HELD_JOINTS order), −1 when welded
N_HELD = 5
N_PI_ROBOT = PI_HELD0 + N_HELD

PC_L_THIGH = 0
PC_L_SHANK = 1
PC_SOLE_DEPTH = 2
PC_TOE_X = 3
PC_SOLE_ROWS = 4    # 4 values
PC_TOE_ROWS = 8     # 3 values
PC_FALL_H = 11
PC_LIM_LO = 12      # 13 values (STOP_JOINTS order) [rad]
PC_LIM_HI = 25      # 13 values
N_PC_ROBOT = 38
N_LIMITS = 13

# Leg kinematics scratch (float64[K_N] per leg): (x, z, vx, vz) of the points below
K_KNEE = 0
K_ANKLE = 4
K_SOLE = 8          # sole sensor point under the ankle (foot frame (0, 0, −0.1))
K_TOE = 12          # toe hinge = toe sensor point
K_ROWS = 16         # 7 contact rows: 4 sole rows then 3 toe rows
N_ROWS_LEG = 7
K_WAIST = K_ROWS + 4 * N_ROWS_LEG    # waist origin = hip axis
K_N = K_WAIST + 4


# ------------------------------------------------------------------------------------------------------------------
# Index maps
# ------------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RobotIndex:
    """qpos/qvel indices (equal for these 1-dof joints) of the named joints of a compiled model."""

    x: int
    z: int
    pitch: int
    joints: tuple[int, ...]       # layout.JOINT_NAMES order
    waist: int                    # −1 when the waist hinge is welded
    toe_r: int
    toe_l: int
    nq: int
    held: tuple[int, ...] = (-1, -1, -1, -1, -1)   # HELD_JOINTS order, −1 when welded

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> RobotIndex:
        """Build the maps by joint name; checks the planar structure (hinge/slide only, qpos == dof index)."""
        if model.nq != model.nv:
            raise ValueError("COMAN model must have only hinge/slide joints (nq == nv)")

        def idx(name: str) -> int:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise ValueError(f"MJCF lacks joint {name!r}")
            qa, da = int(model.jnt_qposadr[jid]), int(model.jnt_dofadr[jid])
            if qa != da:
                raise ValueError(f"joint {name!r}: qpos index {qa} != dof index {da}")
            return qa

        def opt_idx(name: str) -> int:
            return idx(name) if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) >= 0 else -1

        return cls(x=idx(ROOT_JOINTS[0]), z=idx(ROOT_JOINTS[1]), pitch=idx(ROOT_JOINTS[2]),
                   joints=tuple(idx(j) for j in L.JOINT_NAMES),
                   waist=opt_idx(WAIST_JOINT),
                   toe_r=idx(TOE_JOINTS[0]), toe_l=idx(TOE_JOINTS[1]), nq=int(model.nq),
                   held=tuple(opt_idx(n) for n in HELD_JOINTS))


def robot_pi(index: RobotIndex) -> np.ndarray:
    """The robot segment of the int64 ``pi`` array (``PI_*`` offsets)."""
    pi = np.zeros(N_PI_ROBOT, dtype=np.int64)
    pi[PI_X], pi[PI_Z], pi[PI_PITCH] = index.x, index.z, index.pitch
    pi[PI_J0:PI_J0 + L.N_JOINTS] = index.joints
    pi[PI_WAIST], pi[PI_TOE_R], pi[PI_TOE_L], pi[PI_NQ] = index.waist, index.toe_r, index.toe_l, index.nq
    pi[PI_HELD0:PI_HELD0 + N_HELD] = index.held
    return pi


@functools.cache
def _shipped_stop_ranges() -> tuple[StopRange, ...]:
    return tuple(stop_ranges(load_model()).values())


def robot_pc(model: mujoco.MjModel | None = None, geometry: LegGeometry = GEOMETRY) -> np.ndarray:
    """The robot segment of the float64 ``pc`` array (``PC_*`` offsets): geometry, fall height, stop ranges [rad].

    The stop ranges are read from ``model`` (:func:`stop_ranges`; default: the shipped model).
    """
    pc = np.zeros(N_PC_ROBOT)
    pc[PC_L_THIGH], pc[PC_L_SHANK] = geometry.hip_to_knee, geometry.knee_to_ankle
    pc[PC_SOLE_DEPTH], pc[PC_TOE_X] = geometry.ankle_to_sole, geometry.toe_hinge_x
    pc[PC_SOLE_ROWS:PC_SOLE_ROWS + 4] = geometry.sole_rows_x
    pc[PC_TOE_ROWS:PC_TOE_ROWS + 3] = geometry.toe_rows_x
    pc[PC_FALL_H] = FALL_HEIGHT
    ranges = _shipped_stop_ranges() if model is None else tuple(stop_ranges(model).values())
    for i, r in enumerate(ranges):
        pc[PC_LIM_LO + i] = r.lo
        pc[PC_LIM_HI + i] = r.hi
    return pc


# ------------------------------------------------------------------------------------------------------------------
# Initial state (Table I)
# ------------------------------------------------------------------------------------------------------------------
def resolve_init(init: Mapping[str, float] | None) -> dict[str, float]:
    """Table I values with the given overrides; ValueError on an unknown key or a non-finite value."""
    out = dict(INIT_DEFAULTS)
    if init is not None:
        for k, v in init.items():
            if k not in out:
                raise ValueError(f"unknown initial-state field {k!r}; expected a subset of {L.INIT_FIELDS}")
            fv = float(v)
            if not math.isfinite(fv):
                raise ValueError(f"initial-state field {k!r} is not finite: {v!r}")
            out[k] = fv
    return out


def initial_qpos_qvel(index: RobotIndex, init: Mapping[str, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """qpos, qvel of the Table I initial state (docs/parameter_sets.md#initial-state), including the arm formula.

    Waist x = 0; the waist hinge and toes at 0 with zero rate (welded joints are absent).
    """
    v = resolve_init(init)
    q = np.zeros(index.nq)
    dq = np.zeros(index.nq)
    q[index.z], dq[index.z] = v["z_w"], v["vz_w"]
    dq[index.x] = v["vx_w"]
    q[index.pitch], dq[index.pitch] = v["theta_w"], v["dtheta_w"]
    for j, name in enumerate(("hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l")):
        q[index.joints[j]] = v["q_" + name]
        dq[index.joints[j]] = v["dq_" + name]
    dh = v["q_hip_l"] - v["q_hip_r"]
    q[index.joints[L.J_SH_R]] = ARM_INIT.shoulder_gain * dh + ARM_INIT.shoulder_offset
    q[index.joints[L.J_SH_L]] = -ARM_INIT.shoulder_gain * dh + ARM_INIT.shoulder_offset
    dq[index.joints[L.J_SH_R]] = ARM_INIT.shoulder_rate
    dq[index.joints[L.J_SH_L]] = -ARM_INIT.shoulder_rate
    q[index.joints[L.J_ELB_R]] = ARM_INIT.elbow
    q[index.joints[L.J_ELB_L]] = ARM_INIT.elbow
    return q, dq


# ------------------------------------------------------------------------------------------------------------------
# Compiled kinematics, sensors and stop checks
# ------------------------------------------------------------------------------------------------------------------
@inline_kernel
def _put(kin, k, x, z, vx, vz):  # type: ignore[no-untyped-def]
    kin[k] = x
    kin[k + 1] = z
    kin[k + 2] = vx
    kin[k + 3] = vz


@inline_kernel
def _put_offset(kin, k, x, z, vx, vz, w, rx, rz):  # type: ignore[no-untyped-def]
    """Write to kin[k: k + 4] and return the world (x, z, vx, vz) [m, m/s] of the point at offset (rx, rz) [m] from
    the point (x, z) moving at (vx, vz), both fixed to a body rotating at w [rad/s] about +y:
    (x + rx, z + rz, vx + w·rz, vz − w·rx)."""
    px, pz, pvx, pvz = x + rx, z + rz, vx + w * rz, vz - w * rx
    _put(kin, k, px, pz, pvx, pvz)
    return px, pz, pvx, pvz


@kernel
def leg_kinematics(qpos: np.ndarray, qvel: np.ndarray, pi: np.ndarray, pc: np.ndarray, side: int,
                   kin: np.ndarray) -> None:
    """World (x, z, vx, vz) of the waist origin and one leg's knee, ankle, sole point, toe hinge, 7 contact rows.

    Written into ``kin`` (``K_*`` offsets).

    side 0 = right, 1 = left. Analytic planar chain: waist origin (= hip axis) → thigh (pitch + hip) → knee →
    shank (+ knee) → ankle → foot (+ ankle) → toe hinge → toe (+ toe). A rotation rate w about +y gives a point at
    offset r from the rotation centre the velocity (w·r_z, −w·r_x).
    """
    jh = pi[PI_J0 + 3 * side]
    jk = pi[PI_J0 + 3 * side + 1]
    ja = pi[PI_J0 + 3 * side + 2]
    jt = pi[PI_TOE_R + side]
    wx = qpos[pi[PI_X]]
    wz = qpos[pi[PI_Z]]
    vwx = qvel[pi[PI_X]]
    vwz = qvel[pi[PI_Z]]
    _put(kin, K_WAIST, wx, wz, vwx, vwz)
    p_t = qpos[pi[PI_PITCH]] + qpos[jh]
    w_t = qvel[pi[PI_PITCH]] + qvel[jh]
    p_s = p_t + qpos[jk]
    w_s = w_t + qvel[jk]
    p_f = p_s + qpos[ja]
    w_f = w_s + qvel[ja]
    p_o = p_f + qpos[jt]
    w_o = w_f + qvel[jt]
    # knee = W + R(p_t)(0, −l1), ankle = knee + R(p_s)(0, −l2); sole points and toe hinge = ankle + R(p_f)(b_x, −d)
    l1 = pc[PC_L_THIGH]
    kx, kz, kvx, kvz = _put_offset(kin, K_KNEE, wx, wz, vwx, vwz, w_t, -math.sin(p_t) * l1, -math.cos(p_t) * l1)
    l2 = pc[PC_L_SHANK]
    ax, az, avx, avz = _put_offset(kin, K_ANKLE, kx, kz, kvx, kvz, w_s, -math.sin(p_s) * l2, -math.cos(p_s) * l2)
    sf, cf = math.sin(p_f), math.cos(p_f)
    d = pc[PC_SOLE_DEPTH]
    _put_offset(kin, K_SOLE, ax, az, avx, avz, w_f, -sf * d, -cf * d)
    for i in range(4):
        bx = pc[PC_SOLE_ROWS + i]
        _put_offset(kin, K_ROWS + 4 * i, ax, az, avx, avz, w_f, cf * bx - sf * d, -sf * bx - cf * d)
    bx = pc[PC_TOE_X]
    tx, tz, tvx, tvz = _put_offset(kin, K_TOE, ax, az, avx, avz, w_f, cf * bx - sf * d, -sf * bx - cf * d)
    # toe rows = toe hinge + R(p_o)(b_x, 0)
    so, co = math.sin(p_o), math.cos(p_o)
    for i in range(3):
        bx = pc[PC_TOE_ROWS + i]
        _put_offset(kin, K_ROWS + 4 * (4 + i), tx, tz, tvx, tvz, w_o, co * bx, -so * bx)


@kernel
def sole_point(qpos: np.ndarray, pi: np.ndarray, pc: np.ndarray, side: int) -> tuple[float, float]:
    """World (x, z) of the sole point under the ankle (foot frame (0, 0, −0.1)) of one leg (0 = right)."""
    j = PI_J0 + 3 * side
    p_t = qpos[pi[PI_PITCH]] + qpos[pi[j]]
    p_s = p_t + qpos[pi[j + 1]]
    p_f = p_s + qpos[pi[j + 2]]
    l1, l2, d = pc[PC_L_THIGH], pc[PC_L_SHANK], pc[PC_SOLE_DEPTH]
    x = qpos[pi[PI_X]] - l1 * math.sin(p_t) - l2 * math.sin(p_s) - d * math.sin(p_f)
    z = qpos[pi[PI_Z]] - l1 * math.cos(p_t) - l2 * math.cos(p_s) - d * math.cos(p_f)
    return x, z


@kernel
def read_sensors(pi: np.ndarray, pc: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, t: float,
                 plates: np.ndarray, sensors: np.ndarray) -> None:
    """Fill ``sensors`` (float64[layout.N_SENSORS], layout.S_* slots) from the true state.

    ``plates`` = float64[12]: (Fx, Fz, My) of the ground force on the right sole, right toe, left sole, left toe
    plates (world axes, N and N·m). Angles in the raw joint convention; torso pitch = waist pitch + waist hinge angle.
    """
    sensors[L.S_T] = t
    for j in range(L.N_JOINTS):
        sensors[L.S_Q + j] = qpos[pi[PI_J0 + j]]
        sensors[L.S_DQ + j] = qvel[pi[PI_J0 + j]]
    iw = pi[PI_WAIST]
    qw = qpos[iw] if iw >= 0 else 0.0
    dqw = qvel[iw] if iw >= 0 else 0.0
    sensors[L.S_WAIST_PITCH] = qpos[pi[PI_PITCH]]
    sensors[L.S_WAIST_RATE] = qvel[pi[PI_PITCH]]
    sensors[L.S_TORSO_PITCH] = qpos[pi[PI_PITCH]] + qw
    sensors[L.S_TORSO_RATE] = qvel[pi[PI_PITCH]] + dqw
    sensors[L.S_WAIST_X] = qpos[pi[PI_X]]
    sensors[L.S_WAIST_Z] = qpos[pi[PI_Z]]
    sensors[L.S_WAIST_VX] = qvel[pi[PI_X]]
    sensors[L.S_WAIST_VZ] = qvel[pi[PI_Z]]
    sensors[L.S_WAISTSAG_Q] = qw
    sensors[L.S_WAISTSAG_DQ] = dqw
    sensors[L.S_F_SOLE_R] = plates[1]
    sensors[L.S_F_TOE_R] = plates[4]
    sensors[L.S_F_SOLE_L] = plates[7]
    sensors[L.S_F_TOE_L] = plates[10]
    sensors[L.S_FX_SOLE_R] = plates[0]
    sensors[L.S_FX_TOE_R] = plates[3]
    sensors[L.S_FX_SOLE_L] = plates[6]
    sensors[L.S_FX_TOE_L] = plates[9]
    sensors[L.S_Q_TOE_R] = qpos[pi[PI_TOE_R]]
    sensors[L.S_Q_TOE_L] = qpos[pi[PI_TOE_L]]
    xr, zr = sole_point(qpos, pi, pc, 0)
    xl, zl = sole_point(qpos, pi, pc, 1)
    sensors[L.S_SOLE_X_R] = xr
    sensors[L.S_SOLE_Z_R] = zr
    sensors[L.S_SOLE_X_L] = xl
    sensors[L.S_SOLE_Z_L] = zl


@kernel
def check_stop(pi: np.ndarray, pc: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> int:
    """Stop conditions of docs/model.md#stop-conditions on a state: NaN/inf or absurd values → ST_UNSTABLE,
    waist-to-lowest-sole
    height ≤ 0.15 m → ST_FELL_HEIGHT, a checked joint outside its stop range → ST_JOINT_LIMIT, else ST_OK.
    """
    nq = pi[PI_NQ]
    for i in range(nq):
        if not (abs(qpos[i]) < 1e6 and abs(qvel[i]) < 1e6):   # also catches NaN
            return L.ST_UNSTABLE
    _, zr = sole_point(qpos, pi, pc, 0)
    _, zl = sole_point(qpos, pi, pc, 1)
    if qpos[pi[PI_Z]] - min(zr, zl) <= pc[PC_FALL_H]:
        return L.ST_FELL_HEIGHT
    for j in range(L.N_JOINTS):
        q = qpos[pi[PI_J0 + j]]
        if q < pc[PC_LIM_LO + j] or q > pc[PC_LIM_HI + j]:
            return L.ST_JOINT_LIMIT
    iw = pi[PI_WAIST]
    if iw >= 0 and (qpos[iw] < pc[PC_LIM_LO + 10] or qpos[iw] > pc[PC_LIM_HI + 10]):
        return L.ST_JOINT_LIMIT
    for s in range(2):
        q = qpos[pi[PI_TOE_R + s]]
        if q < pc[PC_LIM_LO + 11 + s] or q > pc[PC_LIM_HI + 11 + s]:
            return L.ST_JOINT_LIMIT
    return L.ST_OK
