"""Flat-array layouts shared by the compiled simulation kernels, generated from one declarative description.

Every hot-path component (physics, controller, metrics) exchanges data through flat ``float64`` arrays so that the
whole 1 ms tick can run inside one numba-compiled loop. Every such array is described once, in the data file
``layouts.toml`` beside this module: one table per array, one row ``[name, size, unit, meaning]`` per field.
:func:`block` reads a table into a :class:`Block`, which computes the offsets, its size and named slices for Python
callers. :meth:`Block.export` writes the offsets as plain ``int`` module constants (``PREFIX_NAME``, e.g. the field
``waist_vx`` of :data:`SENSORS` becomes ``S_WAIST_VX``), which numba treats as compile-time constants. A module that
uses its own block's constants unpacks :meth:`Block.offsets` into named constants (so that they are visible to
readers and linters) and then calls :meth:`Block.export` with the same prefix, which fails if a name does not match
its field. Nobody counts offsets by hand: a new field is one row in ``layouts.toml``.

Conventions (docs/model.md#conventions): angles in rad, rates in rad/s, positions in m, forces in N, torques in N·m.
Hip + = extension, knee + = flexion, ankle + = plantar-flexion, torso/waist pitch + = forward lean,
shoulder pitch + = arm backward, elbow + = forearm backward (the nominal −0.25 rad is a flexion).

Per-tick data flow inside ``Simulation.advance`` (all compiled)::

    physics_tick(..., cout[TAU_REF], torque_noise, sensors)   # advances 1 ms, refreshes ``sensors``
    controller_tick(..., sensors, v_ref, stim_noise, cout)     # writes torque references and diagnostics
    metrics_update(..., sensors, cout, v_cmd)                  # fitness accumulators
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping, MutableMapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coman_run_env.data_files import read_toml

LAYOUTS_FILE = Path(__file__).with_name("layouts.toml")
"""The declarative description of every flat-array block: one TOML table per block, one row per field."""


@dataclass(frozen=True)
class Field:
    """One named part of a flat array: ``size`` consecutive float64 entries in ``unit``, meaning ``doc``."""

    name: str
    size: int = 1
    unit: str = "-"
    doc: str = ""

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ValueError(f"field name must be an identifier, got {self.name!r}")
        if not isinstance(self.size, int) or self.size < 0:
            raise ValueError(f"field {self.name!r}: size must be an integer >= 0, got {self.size!r}")


class Block:
    """A flat float64 array described field by field, in order: offsets, sizes and named slices.

    Args:
        name: what the array is (used in error messages).
        fields: the :class:`Field` s in array order (names unique).
    """

    def __init__(self, name: str, fields: Iterable[Field]) -> None:
        self.name = name
        self.fields: tuple[Field, ...] = tuple(fields)
        self._offset: dict[str, int] = {}
        at = 0
        for f in self.fields:
            if f.name in self._offset:
                raise ValueError(f"block {name!r}: duplicate field {f.name!r}")
            self._offset[f.name] = at
            at += f.size
        self.size = at
        self._field = {f.name: f for f in self.fields}

    def __contains__(self, name: object) -> bool:
        return name in self._offset

    def offset(self, name: str) -> int:
        """Index of the first entry of field ``name``."""
        try:
            return self._offset[name]
        except KeyError:
            raise KeyError(f"block {self.name!r} has no field {name!r}; fields: {list(self._offset)}") from None

    def field(self, name: str) -> Field:
        """The :class:`Field` ``name``."""
        self.offset(name)
        return self._field[name]

    def slice(self, name: str) -> slice:
        """``slice`` of field ``name`` in the array."""
        o = self.offset(name)
        return slice(o, o + self._field[name].size)

    def view(self, array: np.ndarray, name: str) -> np.ndarray:
        """Field ``name`` of ``array`` (a view: writing it writes the array)."""
        if array.shape[-1] != self.size:
            raise ValueError(f"block {self.name!r} has {self.size} entries, the array {array.shape[-1]}")
        return array[..., self.slice(name)]

    def layout(self) -> dict[str, tuple[int, int]]:
        """name → (offset, size) of every field, in array order."""
        return {f.name: (self._offset[f.name], f.size) for f in self.fields}

    def offsets(self) -> tuple[int, ...]:
        """The offsets of the fields in array order (to unpack into named module constants, then :meth:`export`
        with the same prefix checks that the names match the fields)."""
        return tuple(self._offset[f.name] for f in self.fields)

    def constants(self, prefix: str) -> dict[str, int]:
        """``prefix + NAME`` → offset of every field (the names :meth:`export` writes)."""
        return {prefix + f.name.upper(): self._offset[f.name] for f in self.fields}

    def export(self, namespace: MutableMapping[str, object], prefix: str, size_name: str | None = None) -> None:
        """Write the offsets (and, if ``size_name`` is given, the size) into ``namespace`` as int constants
        (a module's ``globals()``: numba reads them as compile-time constants)."""
        consts = self.constants(prefix)
        if size_name is not None:
            consts[size_name] = self.size
        clash = sorted(k for k, v in consts.items() if k in namespace and namespace[k] != v)
        if clash:
            raise ValueError(f"block {self.name!r}: constants {clash} already defined with other values")
        namespace.update(consts)

    def __repr__(self) -> str:
        return f"Block({self.name!r}, {len(self.fields)} fields, size {self.size})"


@functools.cache
def _tables() -> dict[str, dict]:
    return read_toml(LAYOUTS_FILE)


def _field_size(spec: int | str, sizes: Mapping[str, int], where: str) -> int:
    """A field's size from its TOML entry: an integer, a size name, or a product such as ``"3*n_laws"``."""
    if isinstance(spec, int):
        return spec
    total = 1
    for factor in str(spec).replace(" ", "").split("*"):
        if factor.isdigit():
            total *= int(factor)
        elif factor in sizes:
            total *= int(sizes[factor])
        else:
            raise KeyError(f"{where}: size {spec!r} names {factor!r}, which is not among the given sizes "
                           f"{sorted(sizes)}")
    return total


def block(key: str, **sizes: int) -> Block:
    """The block ``key`` of :data:`LAYOUTS_FILE`, its symbolic field sizes taken from ``sizes``.

    Each TOML table has a ``title`` (the block's name) and ``fields``, rows of ``[name, size, unit, doc]`` in array
    order, where ``size`` is an integer, a name given in ``sizes`` or a product of those (``"4*mean_samples"``).
    """
    tables = _tables()
    if key not in tables:
        raise KeyError(f"{LAYOUTS_FILE.name} has no block {key!r}; blocks: {sorted(tables)}")
    spec = tables[key]
    rows = []
    for row in spec["fields"]:
        if len(row) != 4:
            raise ValueError(f"{LAYOUTS_FILE.name} [{key}]: a field row is [name, size, unit, doc], got {row!r}")
        name, size, unit, doc = row
        rows.append(Field(name, _field_size(size, sizes, f"{LAYOUTS_FILE.name} [{key}].{name}"), unit, doc))
    return Block(spec["title"], rows)


# --- The 10 torque-controlled joints, in the order used by every joint-indexed array -------------------------------
JOINT_NAMES: tuple[str, ...] = (
    "hip_r", "knee_r", "ankle_r",
    "hip_l", "knee_l", "ankle_l",
    "shoulder_r", "elbow_r",
    "shoulder_l", "elbow_l",
)
N_JOINTS = 10
J_HIP_R, J_KNEE_R, J_ANKLE_R, J_HIP_L, J_KNEE_L, J_ANKLE_L, J_SH_R, J_ELB_R, J_SH_L, J_ELB_L = range(10)

# --- Sensors: what the controller (and the metrics) read each 1 ms tick (constants S_*, N_SENSORS) ---------------
# All values are noise-free and taken from the true model state after the physics tick.
SENSORS = block("sensors", n_joints=N_JOINTS)
SENSORS.export(globals(), "S_", "N_SENSORS")

# --- Muscles: the 24 sagittal muscles, MUSCLE_NAMES order ----------------------------------------------------------
LEG_MUSCLES: tuple[str, ...] = ("SOL", "TA", "GAS", "VAS", "HAM", "GLU", "HFL", "RF")
ARM_MUSCLES: tuple[str, ...] = ("SFL", "SET", "EFL", "EET")
MUSCLE_NAMES: tuple[str, ...] = (
    tuple(m + "_r" for m in LEG_MUSCLES) + tuple(m + "_l" for m in LEG_MUSCLES)
    + tuple(m + "_r" for m in ARM_MUSCLES) + tuple(m + "_l" for m in ARM_MUSCLES)
)
N_MUSCLES = 24
M_LEG_R = 0             # first right-leg muscle; leg muscle k of side s is at M_LEG_R + 8*s + k
M_LEG_L = 8
M_ARM_R = 16            # first right-arm muscle; arm muscle k of side s is at M_ARM_R + 4*s + k
M_ARM_L = 20
SOL, TA, GAS, VAS, HAM, GLU, HFL, RF = range(8)     # offsets inside a leg block
SFL, SET, EFL, EET = range(4)                       # offsets inside an arm block

# --- The 8 speed-modulated parameters (docs/controller.md#speed-laws), in this order everywhere
# ---------------------------------
SPEED_LAW_NAMES: tuple[str, ...] = ("tau", "k_HFL1", "k_HFL2", "k_HAM", "G_VAS", "G_GAS", "G_SOL", "G_ST")
N_LAWS = 8

# --- Controller outputs: written by controller_tick every tick (constants C_*, N_COUT) -----------------------------
COUT = block("controller_outputs", n_joints=N_JOINTS, n_muscles=N_MUSCLES, n_laws=N_LAWS)
COUT.export(globals(), "C_", "N_COUT")

# --- Physics status codes returned by physics_tick ------------------------------------------------------------------
ST_OK = 0
ST_FELL_HEIGHT = 1      # waist-to-lowest-sole height <= 0.15 m (docs/model.md#stop-conditions)
ST_JOINT_LIMIT = 2      # a joint left its stop range (docs/model.md#stop-conditions)
ST_UNSTABLE = 3         # NaN/inf or absurd state (docs/model.md#stop-conditions)

# --- Initial-state fields (Table I, docs/parameter_sets.md#initial-state); ControllerParams carries them under these
# names ----------
INIT_FIELDS: tuple[str, ...] = (
    "vx_w", "z_w", "vz_w", "theta_w", "dtheta_w",
    "q_hip_r", "dq_hip_r", "q_knee_r", "dq_knee_r", "q_ankle_r", "dq_ankle_r",
    "q_hip_l", "dq_hip_l", "q_knee_l", "dq_knee_l", "q_ankle_l", "dq_ankle_l",
)
