"""The observation of ``ComanRun-v0``: its named blocks (:data:`OBS_LAYOUT`) and the compiled read-out that fills it
from a :class:`~coman_run_env.simulation.Simulation`'s sensors and controller outputs.

The observation is float32, noise-free (the true model state after a step's last tick) and always finite: a
non-finite value (only an unstable simulation produces one) becomes 0 (NaN) or ±``clip`` (±inf), and every value is
clipped to ±``clip``; the read-out reports whether all raw values were finite.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from . import layout as L

__all__ = ["ObsSlice", "OBS_LAYOUT", "N_OBS", "observation_structure", "ObservationReader"]


class ObsSlice(NamedTuple):
    """One named block of the observation vector."""

    name: str
    size: int
    unit: str
    doc: str


OBS_LAYOUT: tuple[ObsSlice, ...] = (
    ObsSlice("joint_angles", L.N_JOINTS, "rad", "layout.JOINT_NAMES order; hip + ext., knee + flex., ankle + plantar"),
    ObsSlice("joint_rates", L.N_JOINTS, "rad/s", "same order"),
    ObsSlice("torso_pitch", 1, "rad", "world pitch of the torso, + = forward lean"),
    ObsSlice("torso_pitch_rate", 1, "rad/s", ""),
    ObsSlice("forward_speed", 1, "m/s", "waist forward velocity"),
    ObsSlice("height", 1, "m", "waist (hip-axis) height above the ground plane"),
    ObsSlice("foot_forces", 4, "m·g", "vertical ground force on sole R, toe R, sole L, toe L / robot weight"),
    ObsSlice("cpg_states", 6, "-", "Matsuoka firing states x1..x6"),
    ObsSlice("muscle_activations", L.N_MUSCLES, "-", "layout.MUSCLE_NAMES order"),
    ObsSlice("gait_phase", 3, "-", "0/1 flags: stance R, stance L, flight (controller state machine)"),
    ObsSlice("commanded_speed", 1, "m/s", "the task's command for the coming control interval"),
    ObsSlice("speed_law_values", L.N_LAWS, "phys.", "current values of the 8 speed-modulated parameters"),
    ObsSlice("time", 1, "s", "simulated time"),
)
N_OBS = sum(s.size for s in OBS_LAYOUT)


def observation_structure() -> dict[str, slice]:
    """Block name → its slice of the observation vector (:data:`OBS_LAYOUT` order; the slices tile it)."""
    out, i = {}, 0
    for s in OBS_LAYOUT:
        out[s.name] = slice(i, i + s.size)
        i += s.size
    return out


def _gather_map() -> np.ndarray:
    """Index map from the source vector [sensors | cout | command, time] to the observation (OBS_LAYOUT order)."""
    ns, nc = L.N_SENSORS, L.N_COUT
    cmd, t = ns + nc, ns + nc + 1
    idx: list[int] = []
    idx += [L.S_Q + j for j in range(L.N_JOINTS)]
    idx += [L.S_DQ + j for j in range(L.N_JOINTS)]
    idx += [L.S_TORSO_PITCH, L.S_TORSO_RATE, L.S_WAIST_VX, L.S_WAIST_Z]
    idx += [L.S_F_SOLE_R, L.S_F_TOE_R, L.S_F_SOLE_L, L.S_F_TOE_L]
    idx += [ns + L.C_CPG_X + k for k in range(6)]
    idx += [ns + L.C_ACT + m for m in range(L.N_MUSCLES)]
    idx += [ns + L.C_STANCE_R, ns + L.C_STANCE_L, ns + L.C_FLIGHT]
    idx += [cmd]
    idx += [ns + L.C_LAWS + k for k in range(L.N_LAWS)]
    idx += [t]
    assert len(idx) == N_OBS
    return np.array(idx, dtype=np.int64)


@njit(cache=True)
def _read(sensors: np.ndarray, cout: np.ndarray, cmd_next: float, gather: np.ndarray, scale: np.ndarray, lim: float,
          obs: np.ndarray) -> bool:
    """Write the observation into ``obs`` (float32; non-finite values replaced by 0 / ±lim, all clipped to ±lim);
    return whether every observed value was finite."""
    ns, nc = sensors.shape[0], cout.shape[0]
    finite = True
    for i in range(gather.shape[0]):
        g = gather[i]
        if g < ns:
            x = sensors[g]
        elif g < ns + nc:
            x = cout[g - ns]
        elif g == ns + nc:
            x = cmd_next
        else:
            x = sensors[L.S_T]
        x = x * scale[i]
        if not math.isfinite(x):
            finite = False
            x = 0.0 if math.isnan(x) else (lim if x > 0.0 else -lim)
        obs[i] = min(max(x, -lim), lim)
    return finite


class ObservationReader:
    """Fills the observation from a Simulation's ``sensors`` and ``cout`` (layout.S_* / layout.C_*) in one compiled
    call.

    Args:
        weight: the robot's weight m·g [N]; the foot forces are observed in units of it.
        clip: observations are clipped to ±clip (keeps float32 finite).
    """

    def __init__(self, weight: float, clip: float) -> None:
        if not (math.isfinite(weight) and weight > 0.0):
            raise ValueError(f"weight must be a positive force [N], got {weight!r}")
        self.clip = float(clip)
        self._gather = _gather_map()
        self._scale = np.ones(N_OBS)
        self._scale[observation_structure()["foot_forces"]] = 1.0 / weight

    def read(self, sensors: np.ndarray, cout: np.ndarray, commanded_speed: float) -> tuple[np.ndarray, bool]:
        """The observation (float32, finite) and whether the raw values were all finite; ``commanded_speed`` [m/s]
        is the command for the coming control interval."""
        obs = np.empty(N_OBS, dtype=np.float32)
        finite = _read(sensors, cout, float(commanded_speed), self._gather, self._scale, self.clip, obs)
        return obs, bool(finite)
