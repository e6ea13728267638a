"""The COMAN MJCF files: the names the code looks up, loading with the edits made at load time, stop ranges.

``assets/scene.xml`` includes ``assets/coman.xml`` (the robot) and adds the floor, light and sky. The model's names
are the code's (lower snake_case, side suffix ``_r`` / ``_l``; layout.JOINT_NAMES for the 10 torque-controlled
hinges). :func:`load_model` resolves the include itself so that it can weld joints or turn MuJoCo's contacts on in the
whole tree before compiling it.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

import mujoco

from coman_run_env import layout as L

ROOT_JOINTS = ("root_x", "root_z", "root_pitch")
"""Floating-base joints: FJ_T1 (x), FJ_T3 (z), FJ_R2 (pitch) of docs/model.md#joints; qpos = world x, z, pitch."""
WAIST_JOINT = "waist"
"""The waist pitch hinge (Robotran WaistSag), position-held by its SEA loop."""
TOE_JOINTS = ("toe_r", "toe_l")
HELD_JOINTS = ("waist_yaw", "shoulder_roll_r", "shoulder_yaw_r", "shoulder_roll_l", "shoulder_yaw_l")
"""Compliant position-held joints that the MJCF may keep as hinges (docs/model.md#joints: SEA-held, K_s 395 N·m/rad
for waist_yaw and 120 N·m/rad for the shoulder rolls), in the order of actuators ``A_HELD0..`` (actuators.py); a joint
absent from the model (welded) gets index −1. The MJCF joint names are the code's names (layout.JOINT_NAMES for the
10 torque-controlled hinges)."""
HELD_ANGLES = (0.0, -0.09, -0.14, 0.09, 0.14)
"""Hold references of HELD_JOINTS [rad] (docs/model.md#joints); the angles they are welded at with ``weld_held``."""

STOP_JOINTS: tuple[str, ...] = (*L.JOINT_NAMES, WAIST_JOINT, *TOE_JOINTS)
"""Joints whose stop range is checked (docs/model.md#stop-conditions), in the order of the ``robot.PC_LIM_LO`` /
``PC_LIM_HI``
slots: the 10 JOINT_NAMES, the waist hinge, toes R, L."""


class StopRange(NamedTuple):
    """Stop (termination) range of one joint [rad]: the run ends when the joint angle leaves [lo, hi]."""

    lo: float
    hi: float


def stop_ranges(model: mujoco.MjModel) -> dict[str, StopRange]:
    """Stop ranges of STOP_JOINTS [rad], read from the joints' ``range`` in the MJCF (``limited="false"``: a
    termination, never a limit force; docs/model.md#actuators table, §6). A joint absent from ``model`` (welded) gets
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


# ------------------------------------------------------------------------------------------------------------------
# Loading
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
