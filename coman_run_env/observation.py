"""The observation of ``ComanRun-v0``: its named blocks and the read-out that fills them.

The state blocks (:data:`OBS_LAYOUT`) come first, filled in one compiled call from a
:class:`~coman_run_env.simulation.Simulation`'s sensors and controller outputs; the task blocks
(:func:`task_layout`: what the fitness scores, the command's shape, the speed estimate, the last action, the gait
phase and an optional command preview) follow them, in that order (:func:`observation_layout`). Both are
described as data, the tables ``observation_state`` and ``observation_task`` of ``layouts.toml``.

The observation is float32, noise-free (the true model state after a step's last tick) and always finite: a
non-finite value (only an unstable simulation produces one) becomes 0 (NaN) or ±``clip`` (±inf), and every value is
clipped to ±``clip``; the read-out reports whether all raw values were finite.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from coman_run_env.compiled import kernel

from . import layout as L

__all__ = ["ObsSlice", "OBS_LAYOUT", "N_OBS", "COMMAND_SLOPE_WINDOW", "PREVIEW_TIMES", "task_layout",
           "observation_layout", "observation_structure", "ObservationReader", "TaskSignals", "task_values"]

COMMAND_SLOPE_WINDOW = 0.5
"""Window of the ``command_slope`` block [s]: (c(t) − c(t − 0.5 s)) / 0.5 s."""
PREVIEW_TIMES = (0.5, 1.0)
"""Look-ahead of the ``command_preview`` block [s] (the command at t + 0.5 s and t + 1 s)."""


class ObsSlice(NamedTuple):
    """One named block of the observation vector."""

    name: str
    size: int
    unit: str
    doc: str


def _blocks(table: str, **sizes: int) -> tuple[ObsSlice, ...]:
    """The blocks of the ``layouts.toml`` table ``table`` (:func:`~coman_run_env.layout.block`), in order."""
    return tuple(ObsSlice(f.name, f.size, f.unit, f.doc) for f in L.block(table, **sizes).fields)


OBS_LAYOUT: tuple[ObsSlice, ...] = _blocks("observation_state", n_joints=L.N_JOINTS, n_muscles=L.N_MUSCLES,
                                           n_laws=L.N_LAWS)
"""The state blocks of the observation (``layouts.toml`` table ``observation_state``)."""
N_OBS = sum(s.size for s in OBS_LAYOUT)
"""Size of the state blocks (:data:`OBS_LAYOUT`); the whole observation is ``observation_layout``'s."""


_TASK_BLOCKS: tuple[ObsSlice, ...] = _blocks("observation_task", action_dim=1, n_preview=len(PREVIEW_TIMES))
"""The task blocks (``layouts.toml`` table ``observation_task``) for a 1-value action, with the command preview."""


def task_layout(action_dim: int = 1, command_preview: bool = False) -> tuple[ObsSlice, ...]:
    """The task blocks that follow :data:`OBS_LAYOUT`, for an action of ``action_dim`` values; the last one,
    ``command_preview``, only where ``command_preview``."""
    return tuple(b._replace(size=int(action_dim)) if b.name == "last_action" else b for b in _TASK_BLOCKS
                 if command_preview or b.name != "command_preview")


def observation_layout(action_dim: int = 1, command_preview: bool = False) -> tuple[ObsSlice, ...]:
    """Every block of the observation, in order: :data:`OBS_LAYOUT` then :func:`task_layout`."""
    return OBS_LAYOUT + task_layout(action_dim, command_preview)


def observation_structure(action_dim: int = 1, command_preview: bool = False) -> dict[str, slice]:
    """Block name → its slice of the observation vector (:func:`observation_layout` order; the slices tile it)."""
    out, i = {}, 0
    for s in observation_layout(action_dim, command_preview):
        out[s.name] = slice(i, i + s.size)
        i += s.size
    return out


class TaskSignals(NamedTuple):
    """The values behind the task blocks (units as in :func:`task_layout`)."""

    mean_speed: float
    mean_command: float
    command_slope: float
    time_since_change: float
    speed_estimate: float
    last_action: np.ndarray
    preview: np.ndarray | None


def task_values(sig: TaskSignals, cpg_states: np.ndarray) -> np.ndarray:
    """The task blocks as one float64 vector (:func:`task_layout` order; may hold non-finite values, which the
    reader replaces). The CPG direction is x / ‖x‖ (zeros while x = 0, at reset)."""
    norm = float(np.sqrt(np.dot(cpg_states, cpg_states)))
    direction = cpg_states / norm if norm > 0.0 else np.zeros_like(cpg_states)
    head = [sig.mean_speed, sig.mean_command, sig.mean_speed - sig.mean_command, sig.command_slope,
            sig.time_since_change, sig.speed_estimate]
    parts = [np.array(head), np.asarray(sig.last_action, dtype=np.float64).reshape(-1), direction]
    if sig.preview is not None:
        parts.append(np.asarray(sig.preview, dtype=np.float64))
    return np.concatenate(parts)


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


@kernel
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

    def read(self, sensors: np.ndarray, cout: np.ndarray, commanded_speed: float,
             task: np.ndarray | None = None) -> tuple[np.ndarray, bool]:
        """The observation (float32, finite) and whether the raw values were all finite; ``commanded_speed`` [m/s]
        is the command for the coming control interval, ``task`` the task blocks (:func:`task_values`) appended
        after the state blocks."""
        n_task = 0 if task is None else task.shape[0]
        obs = np.empty(N_OBS + n_task, dtype=np.float32)
        finite = _read(sensors, cout, float(commanded_speed), self._gather, self._scale, self.clip, obs)
        if task is not None:
            ok = np.isfinite(task)
            vals = np.where(ok, task, np.where(np.isnan(task), 0.0, np.sign(task) * self.clip))
            obs[N_OBS:] = np.clip(vals, -self.clip, self.clip)
            finite = finite and bool(ok.all())
        return obs, bool(finite)
