"""The COMAN model: MJCF loading, named index maps, planar kinematics, sensors, stop checks, Table I initial state.

Conventions (COMAN_MODEL.md §1): x forward, z up, y to the robot's left. All sagittal hinges turn about +y; a body at
world pitch ``phi`` maps a body-frame vector (bx, bz) to world (cos(phi)·bx + sin(phi)·bz, −sin(phi)·bx + cos(phi)·bz).
Hip + = extension (foot moves backward), knee + = flexion, ankle + = plantar-flexion (toes down), toe + = toe plate
rotated down, waist/torso pitch + = forward lean. Angles rad, lengths m, forces N, torques N·m.

Compiled helpers here work on the robot segment of the flat arrays built by :func:`robot_pi` / :func:`robot_pc`
(offsets ``PI_*`` / ``PC_*`` below, compile-time constants for numba); the physics kernel appends its own segments.
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np
from numba import njit

from coman_run_env import layout as L

# ------------------------------------------------------------------------------------------------------------------
# Tables (every number from the reference pack, with its citation)
# ------------------------------------------------------------------------------------------------------------------

ROOT_JOINTS = ("root_x", "root_z", "root_pitch")
"""Floating-base joints: FJ_T1 (x), FJ_T3 (z), FJ_R2 (pitch) of COMAN_MODEL.md §4; qpos = world x, z, pitch."""
WAIST_JOINT = "waist"
"""The waist pitch hinge (Robotran WaistSag), position-held by its SEA loop."""
TOE_JOINTS = ("toe_r", "toe_l")
HELD_JOINTS = ("waist_yaw", "shoulder_roll_r", "shoulder_yaw_r", "shoulder_roll_l", "shoulder_yaw_l")
"""Compliant position-held joints that the MJCF may keep as hinges (COMAN_MODEL.md §4–5: SEA-held, K_s 395 N·m/rad
for waist_yaw and 120 N·m/rad for the shoulder rolls), in the order of actuators ``A_HELD0..`` (actuators.py); a joint
absent from the model (welded) gets index −1. The MJCF joint names are the code's names (layout.JOINT_NAMES for the
10 torque-controlled hinges)."""
HELD_ANGLES = (0.0, -0.09, -0.14, 0.09, 0.14)
"""Hold references of HELD_JOINTS [rad] (COMAN_MODEL.md §4); the angles they are welded at with ``weld_held``."""

STOP_JOINTS: tuple[str, ...] = (*L.JOINT_NAMES, WAIST_JOINT, *TOE_JOINTS)
"""Joints whose stop range is checked (FITNESS.md §4.2), in the order of the ``PC_LIM_LO`` / ``PC_LIM_HI`` slots:
the 10 JOINT_NAMES, the waist hinge, toes R, L."""


class StopRange(NamedTuple):
    """Stop (termination) range of one joint [rad]: the run ends when the joint angle leaves [lo, hi]."""

    lo: float
    hi: float


def stop_ranges(model: mujoco.MjModel) -> dict[str, StopRange]:
    """Stop ranges of STOP_JOINTS [rad], read from the joints' ``range`` in the MJCF (``limited="false"``: a
    termination, never a limit force; COMAN_MODEL.md §5 table, §6). A joint absent from ``model`` (welded) gets
    (−inf, inf): it is not checked.

    Raises:
        ValueError: a checked joint without a stop range (``range`` missing, i.e. lo ≥ hi).
    """
    out: dict[str, StopRange] = {}
    for name in STOP_JOINTS:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            out[name] = StopRange(-math.inf, math.inf)
            continue
        lo, hi = (float(v) for v in model.jnt_range[jid])
        if not lo < hi:
            raise ValueError(f"MJCF joint {name!r} has no stop range: give it range=\"lo hi\" [rad] "
                             f"with limited=\"false\"")
        out[name] = StopRange(lo, hi)
    return out


class LegGeometry(NamedTuple):
    """Sagittal leg geometry [m] (COMAN_MODEL.md §2 anchors, §7.1–7.2 feet)."""

    hip_to_knee: float = 0.1024 + 0.1234      # RThighUpLeg→RThighLowLeg→RLowLeg anchors (z offsets)
    knee_to_ankle: float = 0.201              # RLowLeg→RFootmot anchor
    ankle_to_sole: float = 0.1                # sole plane z = −0.1 of the foot frame (Point_RFoot_F)
    toe_hinge_x: float = 0.045                # Point_RSpring (0.045, 0, −0.1) of the foot frame
    sole_rows_x: tuple[float, ...] = (-0.060, -0.025, 0.010, 0.045)   # sole grid x (foot frame), z = −0.1
    toe_rows_x: tuple[float, ...] = (0.0, 0.0175, 0.035)              # toe grid x (toe frame), z = 0
    points_per_row: int = 4                   # y ∈ {−0.045, −0.015, 0.015, 0.045}


GEOMETRY = LegGeometry()


class HomePose(NamedTuple):
    """Home-pose facts (COMAN_MODEL.md §2–3) used by tests."""

    waist_height: float = 0.5268              # m, soles on the ground, all q = 0
    com_height: float = 0.5384                # m, whole-body COM (pack value with shoulder roll/yaw at 0)
    total_mass: float = 28.983467             # kg


HOME = HomePose()

FALL_HEIGHT = 0.15
"""Waist-to-lowest-sole height that ends a run [m] (FITNESS.md §4.1)."""


@dataclass(frozen=True)
class InitialStateTable:
    """Table I initial state as used with the paper's parameter set (OPTIMIZED_PARAMS.md §5) [CODE, paper-era].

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
    """Arm initial state (OPTIMIZED_PARAMS.md §5): shoulder = ±gain·(φ_h,L − φ_h,R) + offset (R +, L −)."""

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
# Model loading and index maps
# ------------------------------------------------------------------------------------------------------------------
def default_model_path() -> Path:
    """The shipped ``scene.xml`` (the robot ``coman.xml`` on its floor; checkout ``assets/`` or the installed
    package's ``assets/``)."""
    from coman_run_env import assets_dir

    return assets_dir() / "scene.xml"


def _parse(p: Path) -> ET.Element:
    if not p.is_file():
        raise ValueError(f"MJCF model not found: {p}")
    try:
        return ET.parse(p).getroot()
    except ET.ParseError as exc:
        raise ValueError(f"malformed MJCF model {p}: {exc}") from exc


def _expand_includes(root: ET.Element, base: Path) -> None:
    """Replace every ``<include file=...>`` by the children of the included file's ``<mujoco>`` element, as MuJoCo
    does (file names relative to ``base``, the main file's folder), so that the whole model can be edited."""
    for parent in list(root.iter()):
        for pos, child in reversed(list(enumerate(parent))):
            if child.tag != "include":
                continue
            sub = _parse(base / child.get("file", ""))
            _expand_includes(sub, base)
            parent.remove(child)
            for k, el in enumerate(sub):
                parent.insert(pos + k, el)


def _load_tree(path: str | Path | None) -> ET.Element:
    p = Path(path) if path is not None else default_model_path()
    root = _parse(p)
    _expand_includes(root, p.parent)
    return root


def _robot_joints(root: ET.Element) -> list[ET.Element]:
    """The joint elements of the kinematic tree, in document order (= qpos order; joints in ``<default>`` skipped)."""
    return [j for wb in root.findall("worldbody") for j in wb.iter("joint")]


def _weld_joints(root: ET.Element, drop: Mapping[str, float | None]) -> None:
    """Remove the named hinges, welding each child body at the given angle about the joint axis (None or 0: at 0),
    and drop their entries from the keyframes."""
    names = [j.get("name") for j in _robot_joints(root)]
    keep = [i for i, n in enumerate(names) if n not in drop]
    for body in root.iter("body"):
        for child in list(body):
            if child.tag == "joint" and child.get("name") in drop:
                angle = drop[child.get("name")]
                if angle:
                    body.set("axisangle", child.get("axis", "0 1 0") + f" {angle!r}")
                body.remove(child)
    for key in root.iter("key"):
        vals = key.get("qpos", "").split()
        if len(vals) == len(names):
            key.set("qpos", " ".join(vals[i] for i in keep))


def _enable_mujoco_contact(root: ET.Element, solref: tuple[float, float], friction: float) -> None:
    """Turn on MuJoCo collisions between the ``collision``-class foot plates and the floor (constraint solver on)
    and add touch sensors ``{sole,toe}_touch_{r,l}`` (in that order) on the plates."""
    opt = root.find("option")
    flag = opt.find("flag") if opt is not None else None
    if flag is not None:
        flag.set("contact", "enable")
        flag.set("constraint", "enable")
    tr, dr = solref
    for g in root.iter("geom"):
        if g.get("class") == "collision":
            g.set("contype", "1")
            g.set("conaffinity", "0")
            g.set("solref", f"{tr} {dr}")
            g.set("friction", f"{friction} 0.005 0.0001")
            g.set("condim", "3")
        elif g.get("name") == "floor":
            g.set("contype", "0")
            g.set("conaffinity", "1")
    sensor = root.find("sensor")
    if sensor is None:
        sensor = ET.SubElement(root, "sensor")
    for plate, side in (("sole", "r"), ("toe", "r"), ("sole", "l"), ("toe", "l")):
        col = next((g for g in root.iter("geom") if g.get("name") == f"{plate}_collision_{side}"), None)
        body = next((b for b in root.iter("body") if col is not None and col in list(b)), None)
        if body is None:
            raise ValueError(f"MJCF lacks the collision plate {plate}_collision_{side} needed for contact='mujoco'")
        size = [float(s) for s in col.get("size", "0 0 0").split()]
        ET.SubElement(body, "site", name=f"{plate}_touch_{side}", type="box", pos=col.get("pos", "0 0 0"),
                      size=f"{size[0] + 0.01} {size[1] + 0.01} {size[2] + 0.02}")
        ET.SubElement(sensor, "touch", name=f"{plate}_touch_{side}", site=f"{plate}_touch_{side}")


def load_model(path: str | Path | None = None, *, weld_waist: bool = False, weld_held: bool = False,
               mujoco_contact: bool = False,
               mujoco_contact_solref: tuple[float, float] = (0.004, 1.0),
               mujoco_contact_friction: float = 0.9) -> mujoco.MjModel:
    """Compile the COMAN MJCF.

    Args:
        path: MJCF file (default: the shipped ``assets/scene.xml``, which includes ``assets/coman.xml``).
        weld_waist: remove the waist pitch hinge (torso rigidly attached to the waist), for comparison runs.
        weld_held: remove the HELD_JOINTS hinges, welding their bodies at the hold angles HELD_ANGLES (cheaper and
            stable at a 1 ms step; the original holds them by compliant SEA loops that start at 0).
        mujoco_contact: enable MuJoCo's own collisions between the foot plates (``collision``-class boxes) and the
            floor, with the constraint solver on, and add touch sensors ``{sole,toe}_touch_{r,l}`` (in that order)
            on the plates.
        mujoco_contact_solref: (time constant [s], damping ratio) of those contacts.
        mujoco_contact_friction: sliding friction coefficient of those contacts.

    Raises:
        ValueError: missing file, malformed XML, or a model MuJoCo rejects.
    """
    root = _load_tree(path)
    drop: dict[str, float | None] = {WAIST_JOINT: None} if weld_waist else {}
    if weld_held:
        drop.update(zip(HELD_JOINTS, HELD_ANGLES, strict=True))
    if drop:
        _weld_joints(root, drop)
    if mujoco_contact:
        _enable_mujoco_contact(root, mujoco_contact_solref, mujoco_contact_friction)
    xml = ET.tostring(root, encoding="unicode")
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        raise ValueError(f"MuJoCo rejected the MJCF model: {exc}") from exc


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

        return cls(x=idx("root_x"), z=idx("root_z"), pitch=idx("root_pitch"),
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
    """qpos, qvel of the Table I initial state (OPTIMIZED_PARAMS.md §5), including the arm formula.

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
@njit(cache=True, inline="always")
def _put(kin, k, x, z, vx, vz):  # type: ignore[no-untyped-def]
    kin[k] = x
    kin[k + 1] = z
    kin[k + 2] = vx
    kin[k + 3] = vz


@njit(cache=True)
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
    # knee = W + R(p_t)(0, −l1)
    l1 = pc[PC_L_THIGH]
    st, ct = math.sin(p_t), math.cos(p_t)
    rx, rz = -st * l1, -ct * l1
    kx, kz = wx + rx, wz + rz
    kvx, kvz = vwx + w_t * rz, vwz - w_t * rx
    _put(kin, K_KNEE, kx, kz, kvx, kvz)
    l2 = pc[PC_L_SHANK]
    ss, cs = math.sin(p_s), math.cos(p_s)
    rx, rz = -ss * l2, -cs * l2
    ax, az = kx + rx, kz + rz
    avx, avz = kvx + w_s * rz, kvz - w_s * rx
    _put(kin, K_ANKLE, ax, az, avx, avz)
    sf, cf = math.sin(p_f), math.cos(p_f)
    d = pc[PC_SOLE_DEPTH]
    rx, rz = -sf * d, -cf * d
    _put(kin, K_SOLE, ax + rx, az + rz, avx + w_f * rz, avz - w_f * rx)
    for i in range(4):
        bx = pc[PC_SOLE_ROWS + i]
        rx, rz = cf * bx - sf * d, -sf * bx - cf * d
        _put(kin, K_ROWS + 4 * i, ax + rx, az + rz, avx + w_f * rz, avz - w_f * rx)
    bx = pc[PC_TOE_X]
    rx, rz = cf * bx - sf * d, -sf * bx - cf * d
    tx, tz = ax + rx, az + rz
    tvx, tvz = avx + w_f * rz, avz - w_f * rx
    _put(kin, K_TOE, tx, tz, tvx, tvz)
    so, co = math.sin(p_o), math.cos(p_o)
    for i in range(3):
        bx = pc[PC_TOE_ROWS + i]
        rx, rz = co * bx, -so * bx
        _put(kin, K_ROWS + 4 * (4 + i), tx + rx, tz + rz, tvx + w_o * rz, tvz - w_o * rx)


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
def check_stop(pi: np.ndarray, pc: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> int:
    """Stop conditions of FITNESS.md §4 on a state: NaN/inf or absurd values → ST_UNSTABLE, waist-to-lowest-sole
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
