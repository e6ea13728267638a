"""Contact-based stance/swing state machine, strike counter, support flag and the COM–foot distance d̃.

State machine (docs/controller.md#gait-state-machine), per leg, evaluated at the start of each tick on the *previous*
tick's filtered foot
forces and foot pitch (a one-tick lag):

* "no contact" ⇔ mean and instantaneous sole force and mean and instantaneous toe force are all < F_th, with
  F_th = 50 N until the first strike and 20 N afterwards; forces are |F_z| clamped to 700 N and the mean is over the
  last 50 samples (50 ms, buffer starts at zero);
* take-off (stance → swing): no contact, ≥ 0.2 s since this leg's last strike (the paper's minimum stance; other
  values through ``ControllerParams.min_stance``, not in the paper) and > 5 ms since the last tick with contact; the
  take-off time is recorded only once the first strike has happened;
* strike (swing → stance): contact, SIGNED world foot pitch < 0.6 rad (toes-up landings always pass;
docs/controller.md#where-the-original-is-easy-to-misread) and
  ≥ 0.15 s since this leg's last take-off; each strike increments n_s;
* support flag s_R: 1 at a right strike or a left take-off, 0 at a left strike or a right take-off (right-leg events
  are processed before left-leg events within a tick); flight = both legs in swing; double support = both in stance.
* initial state: both legs in swing, s_R = 0, n_s = 0.

Internal kinematic model (docs/controller.md#com-foot-distance, docs/model.md#bodies-and-masses): the controller's own
"short feet" model, i.e.
the 2-D sagittal projection of the Robotran bodies with the foot replaced by the older short foot (0.489756 kg,
COM (0.01, −0.095) in the foot frame) and no toe bodies, total 28.004 kg. Lateral and yaw joints are taken at 0
(the held shoulder roll/yaw references ±0.09/±0.14 rad move the COM by < 0.1 mm).
d̃_i = (x_COM − x_sole,i)/0.427 m, where x_sole,i is the point 0.1 m below the ankle axis in the foot frame;
d̃ > 0 = COM ahead of the foot. Foot pitch = waist pitch + hip + knee + ankle (> 0 = toes down).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from coman_run_env.compiled import kernel
from coman_run_env.data_files import read_toml

from .. import layout as L
from ..layout import block
from ..params.parameter_set import PAPER_MIN_STANCE

__all__ = [
    "GaitConstants", "GAIT", "KinSegment", "KinBody", "KIN_SEGMENTS", "KIN_BODIES", "SHORT_FOOT_MASS",
    "build_kinematic_table", "segment_mass_properties", "internal_model_mass", "kinematics", "force_filter",
    "gait_transitions", "init_gait_state", "GS_SIZE",
    "G_STANCE", "G_T_STRIKE", "G_T_TAKEOFF", "G_T_CONTACT", "G_N_STRIKES", "G_SUPPORT_R", "G_EV_STRIKE",
    "G_EV_TAKEOFF", "G_F_INST", "G_F_MEAN", "G_F_SUM", "G_PITCH", "G_BUF_HEAD", "G_BUF",
]


class GaitConstants(NamedTuple):
    """State-machine constants (docs/controller.md#gait-state-machine; controller_params.json
    ``gait_state_machine``)."""

    force_th_initial: float = 50.0      # contact threshold until the first strike [N]
    force_th_after: float = 20.0        # after the first strike [N]
    fz_clamp: float = 700.0             # |F_z| clamp [N]
    mean_samples: int = 50              # running-mean length [samples] (50 ms at 1 ms)
    min_stance: float = PAPER_MIN_STANCE  # minimum time since own strike before a take-off [s] (the paper's
                                          # 0.2 s, the default of ControllerParams.min_stance)
    min_swing: float = 0.15             # minimum time since own take-off before a strike [s]
    wait_no_contact: float = 0.005      # a take-off needs > 5 ms since the last tick with contact [s]
    strike_max_pitch: float = 0.6       # strike needs signed foot pitch < 0.6 rad [rad]
    leg_length: float = 0.427           # d̃ normalisation [m]
    sole_depth: float = 0.1             # sole point below the ankle axis, foot frame [m]


GAIT = GaitConstants()
_TIME_EPS = 1e-9        # tolerance on time comparisons [s]: tick times are multiples of 1 ms up to rounding
_NEVER = -1.0e9         # "no event yet" time stamp [s]


# ------------------------------------------------------------------------------------------------- internal model
class KinSegment(NamedTuple):
    """A rigid planar segment of the internal model: its origin in the parent segment frame and its joint."""

    name: str
    parent: str | None
    joint: str                 # "waist_pitch" (root), "waistsag", or a layout.JOINT_NAMES entry
    origin_x: float            # [m] in the parent frame (sum of the Robotran anchors, docs/model.md#bodies-and-masses)
    origin_z: float


class KinBody(NamedTuple):
    """A Robotran body in its segment: body-origin offset in the segment frame, mass, COM in the body frame (x, z)."""

    name: str
    segment: str
    x0: float
    z0: float
    mass: float
    com_x: float
    com_z: float


INTERNAL_MODEL_FILE = Path(__file__).with_name("internal_model.toml")
"""The internal model's data: its segments (anchors from docs/model.md#bodies-and-masses, in topological order) and
its bodies (masses and COMs; the feet: docs/controller.md#com-foot-distance)."""


def _coordinate(value: float | list[float]) -> float:
    """An origin coordinate of :data:`INTERNAL_MODEL_FILE` [m]: a number, or a list of Robotran anchors to add up."""
    return float(sum(value)) if isinstance(value, list) else float(value)


def _load_internal_model() -> tuple[tuple[KinSegment, ...], tuple[KinBody, ...]]:
    """The segments and bodies of :data:`INTERNAL_MODEL_FILE`; each parent must come before its child segments and
    each body must name a segment."""
    data = read_toml(INTERNAL_MODEL_FILE)
    segments: list[KinSegment] = []
    for name, parent, joint, x, z in data["segments"]:
        if parent and parent not in [s.name for s in segments]:
            raise ValueError(f"{INTERNAL_MODEL_FILE.name}: segment {name!r} comes before its parent {parent!r}")
        segments.append(KinSegment(name, parent or None, joint, _coordinate(x), _coordinate(z)))
    bodies = tuple(KinBody(name, segment, *map(float, values)) for name, segment, *values in data["bodies"])
    unknown = {b.segment for b in bodies} - {s.name for s in segments}
    if unknown:
        raise ValueError(f"{INTERNAL_MODEL_FILE.name}: bodies name unknown segments {sorted(unknown)}")
    return tuple(segments), bodies


KIN_SEGMENTS, KIN_BODIES = _load_internal_model()
SHORT_FOOT_MASS = next(b.mass for b in KIN_BODIES if b.name == "RFoot_short")
"""Foot mass of the controller's internal short-feet model [kg] (docs/controller.md#com-foot-distance,
docs/model.md#bodies-and-masses)."""

N_SEG = len(KIN_SEGMENTS)
SEG_STRIDE = 7          # [parent index (−1 root), joint code, origin x, origin z, mass, COM x, COM z] per segment
JOINT_WAIST_PITCH = -1  # joint codes besides the layout.JOINT_NAMES indices
JOINT_WAISTSAG = -2
KIN_TOTAL_MASS = N_SEG * SEG_STRIDE
KIN_SIZE = KIN_TOTAL_MASS + 1
SEG_FOOT_R = [s.name for s in KIN_SEGMENTS].index("foot_r")
SEG_FOOT_L = [s.name for s in KIN_SEGMENTS].index("foot_l")


def segment_mass_properties() -> dict[str, tuple[float, float, float]]:
    """Lumped (mass [kg], COM x [m], COM z [m]) of each segment in its own frame."""
    out = {}
    for s in KIN_SEGMENTS:
        bodies = [b for b in KIN_BODIES if b.segment == s.name]
        m = sum(b.mass for b in bodies)
        cx = sum(b.mass * (b.x0 + b.com_x) for b in bodies) / m
        cz = sum(b.mass * (b.z0 + b.com_z) for b in bodies) / m
        out[s.name] = (m, cx, cz)
    return out


def internal_model_mass() -> float:
    """Total mass of the internal model [kg] (28.004 per docs/controller.md#com-foot-distance)."""
    return sum(b.mass for b in KIN_BODIES)


def build_kinematic_table() -> np.ndarray:
    """Flat float64 table of the internal model for :func:`kinematics` (segments, then the total mass)."""
    names = [s.name for s in KIN_SEGMENTS]
    props = segment_mass_properties()
    tab = np.zeros(KIN_SIZE)
    for i, s in enumerate(KIN_SEGMENTS):
        parent = -1 if s.parent is None else names.index(s.parent)
        if s.joint == "waist_pitch":
            joint = JOINT_WAIST_PITCH
        elif s.joint == "waistsag":
            joint = JOINT_WAISTSAG
        else:
            joint = L.JOINT_NAMES.index(s.joint)
        tab[i * SEG_STRIDE: (i + 1) * SEG_STRIDE] = (parent, joint, s.origin_x, s.origin_z, *props[s.name])
    tab[KIN_TOTAL_MASS] = internal_model_mass()
    return tab


@kernel
def kinematics(kin: np.ndarray, q: np.ndarray, waist_pitch: float, waistsag: float, scratch: np.ndarray,
               trig: np.ndarray):
    """Forward kinematics of the internal model, relative to the waist origin (world-aligned axes).

    A segment's rotation is composed from its parent's and its joint's by angle addition (cos(φ + q) =
    cos φ cos q − sin φ sin q, sin(φ + q) = sin φ cos q + cos φ sin q), so that only the joints' own cos/sin are
    needed (shared with the muscle geometry); equal to cos/sin of the accumulated pitch up to rounding.

    Args:
        kin: table from :func:`build_kinematic_table`.
        q: 10 joint angles [rad] (layout.JOINT_NAMES order); waist_pitch, waistsag [rad] (+ = forward lean).
        scratch: float64[≥ 5 * N_SEG] work space (segment pitch, origin x, origin z, cos and sin of the pitch).
        trig: float64[≥ 20]: cos q_j (10), then sin q_j (10), e.g. from ``muscles.joint_trig``.

    Returns:
        (x_com, z_com, x_sole_r, x_sole_l, pitch_foot_r, pitch_foot_l) in m and rad; a point (x, z) of a frame with
        pitch φ lies at (x cos φ + z sin φ, −x sin φ + z cos φ) from the frame origin.
    """
    c_wp = math.cos(waist_pitch)
    s_wp = math.sin(waist_pitch)
    c_ws = math.cos(waistsag)
    s_ws = math.sin(waistsag)
    mx = 0.0
    mz = 0.0
    for i in range(N_SEG):
        o = i * SEG_STRIDE
        parent = int(kin[o])
        joint = int(kin[o + 1])
        if joint == JOINT_WAIST_PITCH:
            ang = waist_pitch
            ca = c_wp
            sa = s_wp
        elif joint == JOINT_WAISTSAG:
            ang = waistsag
            ca = c_ws
            sa = s_ws
        else:
            ang = q[joint]
            ca = trig[joint]
            sa = trig[L.N_JOINTS + joint]
        if parent < 0:
            pitch = ang
            ox = kin[o + 2]
            oz = kin[o + 3]
            c = ca
            s = sa
        else:
            pc = scratch[3 * N_SEG + parent]
            ps = scratch[4 * N_SEG + parent]
            ox = scratch[N_SEG + parent] + kin[o + 2] * pc + kin[o + 3] * ps
            oz = scratch[2 * N_SEG + parent] - kin[o + 2] * ps + kin[o + 3] * pc
            pitch = scratch[parent] + ang
            c = pc * ca - ps * sa
            s = ps * ca + pc * sa
        scratch[i] = pitch
        scratch[N_SEG + i] = ox
        scratch[2 * N_SEG + i] = oz
        scratch[3 * N_SEG + i] = c
        scratch[4 * N_SEG + i] = s
        m = kin[o + 4]
        mx += m * (ox + kin[o + 5] * c + kin[o + 6] * s)
        mz += m * (oz - kin[o + 5] * s + kin[o + 6] * c)
    mtot = kin[KIN_TOTAL_MASS]
    x_sole_r = scratch[N_SEG + SEG_FOOT_R] - GAIT.sole_depth * scratch[4 * N_SEG + SEG_FOOT_R]
    x_sole_l = scratch[N_SEG + SEG_FOOT_L] - GAIT.sole_depth * scratch[4 * N_SEG + SEG_FOOT_L]
    return mx / mtot, mz / mtot, x_sole_r, x_sole_l, scratch[SEG_FOOT_R], scratch[SEG_FOOT_L]


# ------------------------------------------------------------------------------------------------- state machine
# Per-leg pairs are (right, left); force channels are (sole_r, toe_r, sole_l, toe_l).
GAIT_STATE = block("gait_state", mean_samples=GAIT.mean_samples)
(G_STANCE, G_T_STRIKE, G_T_TAKEOFF, G_T_CONTACT, G_N_STRIKES, G_SUPPORT_R, G_EV_STRIKE, G_EV_TAKEOFF, G_F_INST,
 G_F_MEAN, G_F_SUM, G_PITCH, G_BUF_HEAD, G_BUF) = GAIT_STATE.offsets()
GS_SIZE = GAIT_STATE.size
GAIT_STATE.export(globals(), "G_", "GS_SIZE")

_F_TH0 = GAIT.force_th_initial
_F_TH1 = GAIT.force_th_after
_FZ_CLAMP = GAIT.fz_clamp
_NMEAN = GAIT.mean_samples
_MIN_SWING = GAIT.min_swing - _TIME_EPS
_WAIT = GAIT.wait_no_contact + _TIME_EPS
_MAX_PITCH = GAIT.strike_max_pitch


def init_gait_state() -> np.ndarray:
    """Initial gait block: both legs in swing, no events yet, s_R = 0, n_s = 0, zero force history."""
    g = np.zeros(GS_SIZE)
    g[G_T_STRIKE: G_T_STRIKE + 2] = _NEVER
    g[G_T_TAKEOFF: G_T_TAKEOFF + 2] = _NEVER
    g[G_T_CONTACT: G_T_CONTACT + 2] = _NEVER
    return g


@kernel
def force_filter(g: np.ndarray, f_sole_r: float, f_toe_r: float, f_sole_l: float, f_toe_l: float) -> None:
    """Clamp |F_z| to 700 N and update the 50-sample running means (step 3 of the tick)."""
    head = int(g[G_BUF_HEAD])
    for ch in range(4):
        if ch == 0:
            f = f_sole_r
        elif ch == 1:
            f = f_toe_r
        elif ch == 2:
            f = f_sole_l
        else:
            f = f_toe_l
        f = abs(f)
        if f > _FZ_CLAMP:
            f = _FZ_CLAMP
        slot = G_BUF + ch * _NMEAN + head
        s = g[G_F_SUM + ch] + f - g[slot]
        g[slot] = f
        g[G_F_SUM + ch] = s
        g[G_F_INST + ch] = f
        g[G_F_MEAN + ch] = s / _NMEAN
    head += 1
    if head == _NMEAN:
        head = 0
    g[G_BUF_HEAD] = head


@kernel
def gait_transitions(g: np.ndarray, t: float, min_stance: float = GAIT.min_stance) -> None:
    """Step 1 of the tick: stance/swing transitions at time t [s] from the stored previous-tick forces and pitch.

    ``min_stance`` [s] is the shortest stance before a take-off (GAIT.min_stance = 0.2 s, the paper's). Writes the
    per-tick event flags (G_EV_*), updates n_s and s_R.
    """
    min_st = min_stance - _TIME_EPS
    th = _F_TH0 if g[G_N_STRIKES] < 0.5 else _F_TH1
    g[G_EV_STRIKE] = 0.0
    g[G_EV_STRIKE + 1] = 0.0
    g[G_EV_TAKEOFF] = 0.0
    g[G_EV_TAKEOFF + 1] = 0.0
    for leg in range(2):
        c = 2 * leg
        contact = not (g[G_F_MEAN + c] < th and g[G_F_INST + c] < th
                       and g[G_F_MEAN + c + 1] < th and g[G_F_INST + c + 1] < th)
        if contact:
            g[G_T_CONTACT + leg] = t
        if g[G_STANCE + leg] > 0.5:
            if (not contact and t - g[G_T_STRIKE + leg] >= min_st
                    and t - g[G_T_CONTACT + leg] > _WAIT):
                g[G_STANCE + leg] = 0.0
                g[G_EV_TAKEOFF + leg] = 1.0
                if g[G_N_STRIKES] > 0.5:
                    g[G_T_TAKEOFF + leg] = t
                g[G_SUPPORT_R] = 0.0 if leg == 0 else 1.0
        else:
            if contact and g[G_PITCH + leg] < _MAX_PITCH and t - g[G_T_TAKEOFF + leg] >= _MIN_SWING:
                g[G_STANCE + leg] = 1.0
                g[G_EV_STRIKE + leg] = 1.0
                g[G_T_STRIKE + leg] = t
                g[G_N_STRIKES] += 1.0
                g[G_SUPPORT_R] = 1.0 if leg == 0 else 0.0
