"""``ControllerParams``: one immutable parameter set of the controller, with its options, JSON form and loading.

A set is the values of every :data:`~coman_run_env.params.specs.SPECS` entry plus its options: the fidelity it was
made for, the three paper-era/HEAD differences (docs/controller.md#where-the-original-is-easy-to-misread items 1, 3, 4:
``v_c`` 1.5 paper-era / 1.6 HEAD,
``hip_ref_convention``, ``cpg_input_variant``), the state machine's minimum stance
(docs/controller.md#gait-state-machine; 0.2 s, the
paper's), the reference pipeline (ours, :mod:`coman_run_env.params.reference`) and the physics step it was made
under. A set carries all of them in its file, so every tool that loads it runs the same controller.
"""

from __future__ import annotations

import functools
import json
import math
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .. import layout as L
from ..fidelity import DEFAULT_PHYSICS_STEP, FIDELITIES
from ..validation import check_choice
from .reference import Stage, parse_reference, reference_to_json
from .specs import (
    _INDEX,
    _SPEC,
    CONVENTIONS,
    GROUPS,
    SPECS,
    SPEED,
    ParamSpec,
    _check_convention,
    effective_hip_ref,
    speed_law_coefficients,
    speed_law_value,
)

FORMAT = "coman-run/controller-params"
FORMAT_VERSION = 2
PAPER_MIN_STANCE = 0.2
"""The paper's shortest stance before a take-off [s] (docs/controller.md#gait-state-machine), the default of
``min_stance``."""
MIN_STANCE_RANGE = (0.05, 0.5)
"""Accepted values of ``ControllerParams.min_stance`` [s]."""


def _checked_min_stance(v: Any) -> float:
    """A valid ``min_stance`` [s]: a finite number in :data:`MIN_STANCE_RANGE`."""
    lo, hi = MIN_STANCE_RANGE
    if (isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v)
            or not lo <= v <= hi):
        raise ValueError(f"min_stance must be a number of seconds in [{lo}, {hi}], got {v!r}")
    return float(v)


def _checked_physics_step(v: Any) -> float | None:
    """A valid ``physics_step`` [s]: None (not recorded) or a positive finite number."""
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not math.isfinite(v) or v <= 0:
        raise ValueError(f"physics_step must be a positive number of seconds or null, got {v!r}")
    return float(v)


class NumericOption(NamedTuple):
    """A scalar numeric option of :class:`ControllerParams` (``with_options(name=value)``)."""

    name: str
    default: float                      # the paper's behaviour; the JSON form writes the option only when it differs
    check: Any                          # validates a value, raises ValueError naming the option


NUMERIC_OPTIONS: tuple[NumericOption, ...] = (NumericOption("min_stance", PAPER_MIN_STANCE, _checked_min_stance),)
"""The scalar numeric options (``eval.survival --vary`` sweeps them)."""

_OPTION_NAMES = ("fidelity", "v_c", "hip_ref_convention", "cpg_input_variant", "min_stance", "reference",
                 "physics_step", "provenance")


class ControllerParams:
    """An immutable set of controller parameters (values of every :data:`SPECS` entry) plus its options.

    Attributes:
        fidelity: "paper" or "fast" — the simulator fidelity the set was made for (docs/architecture.md, Fidelity
        profiles).
        v_c: speed-law centre [m/s] (1.5 paper-era, 1.6 HEAD).
        hip_ref_convention: "paper-era" (φ_h,ref clamped at ≤ −0.005) or "head" (no clamp).
        cpg_input_variant: "paper-era" or "head" CPG support attenuation (docs/controller.md#cpg-inputs).
        min_stance: shortest stance of the gait state machine before a take-off [s]
        (docs/controller.md#gait-state-machine; the paper's
            0.2 s, :data:`PAPER_MIN_STANCE`). Written to the JSON file only when it differs.
        reference: the reference pipeline, a tuple of stages (:mod:`coman_run_env.params.reference`); empty = the
            paper's controller, which feeds the command to the speed laws as it is.
        physics_step: the physics step [s] the set is meant to run under (the step it was optimised or validated
            at), or None if not recorded. Loading a set whose step differs from its fidelity's default
            (``fidelity.DEFAULT_PHYSICS_STEP``) warns once per file.
        provenance: free-form dict describing where the values come from.
    """

    SPECS: tuple[ParamSpec, ...] = SPECS
    __slots__ = ("_values", *_OPTION_NAMES)

    def __init__(self, values: Mapping[str, float] | None = None, *, fidelity: str = "paper",
                 v_c: float = SPEED.v_c_paper_era, hip_ref_convention: str = "paper-era",
                 cpg_input_variant: str = "paper-era", min_stance: float = PAPER_MIN_STANCE,
                 reference: Sequence[Stage | Mapping[str, Any]] = (), physics_step: float | None = None,
                 provenance: Mapping[str, Any] | None = None) -> None:
        """Build a set from ``values`` (missing names take their default; unknown names are an error)."""
        vals = np.array([s.default for s in SPECS], dtype=np.float64)
        if values:
            unknown = sorted(set(values) - set(_INDEX))
            if unknown:
                raise ValueError(f"unknown controller parameter(s) {unknown}")
            for name, v in values.items():
                vals[_INDEX[name]] = _checked_value(name, v)
        check_choice("fidelity", fidelity, FIDELITIES)
        _check_convention(hip_ref_convention, "hip_ref_convention")
        _check_convention(cpg_input_variant, "cpg_input_variant")
        if isinstance(v_c, bool) or not isinstance(v_c, (int, float, np.floating)) or not math.isfinite(v_c) \
                or v_c <= 0.0:
            raise ValueError(f"v_c must be a positive finite speed [m/s], got {v_c!r}")
        vals.setflags(write=False)
        setter = object.__setattr__
        setter(self, "_values", vals)
        setter(self, "fidelity", fidelity)
        setter(self, "v_c", float(v_c))
        setter(self, "hip_ref_convention", hip_ref_convention)
        setter(self, "cpg_input_variant", cpg_input_variant)
        setter(self, "min_stance", _checked_min_stance(min_stance))
        setter(self, "reference", parse_reference(reference))
        setter(self, "physics_step", _checked_physics_step(physics_step))
        setter(self, "provenance", dict(provenance or {}))

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("ControllerParams is immutable; use replace() or with_options()")

    def __reduce__(self):  # pickling (process pools, vector envs) goes through the validated dict form
        return (self.__class__.from_dict, (self.to_dict(),))

    # --- access
    def __getitem__(self, name: str) -> float:
        try:
            return float(self._values[_INDEX[name]])
        except KeyError:
            raise KeyError(f"unknown controller parameter {name!r}") from None

    def __contains__(self, name: object) -> bool:
        return name in _INDEX

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ControllerParams):
            return NotImplemented
        return np.array_equal(self._values, other._values) and self._options() == other._options()

    def __hash__(self) -> int:
        return hash((self._values.tobytes(), self._options()))

    def __repr__(self) -> str:
        return (f"ControllerParams(fidelity={self.fidelity!r}, v_c={self.v_c}, hip_ref_convention="
                f"{self.hip_ref_convention!r}, cpg_input_variant={self.cpg_input_variant!r}, min_stance="
                f"{self.min_stance}, reference={list(self.reference)!r}, physics_step={self.physics_step}, "
                f"{len(SPECS)} values)")

    def _options(self) -> tuple:
        """The options that define the controller (everything but the provenance)."""
        return tuple(getattr(self, n) for n in _OPTION_NAMES if n != "provenance")

    def values(self) -> dict[str, float]:
        """All values, name → value, in declaration order."""
        return {s.name: float(v) for s, v in zip(SPECS, self._values, strict=True)}

    def names(self, group: str | None = None) -> list[str]:
        """Parameter names in declaration order, optionally only those of ``group``."""
        if group is not None and group not in GROUPS:
            raise ValueError(f"unknown group {group!r}; groups are {GROUPS}")
        return [s.name for s in SPECS if group is None or s.group == group]

    @staticmethod
    def spec(name: str) -> ParamSpec:
        """The :class:`ParamSpec` of ``name``."""
        try:
            return _SPEC[name]
        except KeyError:
            raise KeyError(f"unknown controller parameter {name!r}") from None

    def bounds(self, name: str) -> tuple[float, float]:
        """(lower, upper) bounds of ``name``."""
        s = self.spec(name)
        return (s.lower, s.upper)

    # --- derived copies
    def replace(self, **values: float) -> ControllerParams:
        """A copy with some values changed (ValueError naming the field if unknown, non-finite or out of bounds)."""
        new = self.values()
        for name, v in values.items():
            if name not in _INDEX:
                raise ValueError(f"unknown controller parameter {name!r}")
            new[name] = _checked_value(name, v)
        return ControllerParams(new, **self._option_kwargs())

    def with_options(self, **options: Any) -> ControllerParams:
        """A copy with other options: any of ``fidelity``, ``v_c``, ``hip_ref_convention``, ``cpg_input_variant``,
        ``min_stance``, ``reference`` (a list of stages or their JSON dicts; ``()`` removes the pipeline),
        ``physics_step``, ``provenance``; e.g. ``with_options(v_c=1.6, hip_ref_convention="head",
        cpg_input_variant="head")`` for the HEAD behaviour."""
        unknown = sorted(set(options) - set(_OPTION_NAMES))
        if unknown:
            raise TypeError(f"unknown option(s) {unknown}; options are {_OPTION_NAMES}")
        return ControllerParams(self.values(), **{**self._option_kwargs(), **options})

    def _option_kwargs(self) -> dict[str, Any]:
        return {n: getattr(self, n) for n in _OPTION_NAMES}

    # --- normalised vectors
    def to_unit(self, names: Sequence[str]) -> np.ndarray:
        """Values of ``names`` mapped to [0, 1]: (v − lower)/(upper − lower)
        (docs/parameter_sets.md#parameters-and-bounds)."""
        out = np.empty(len(names))
        for i, n in enumerate(names):
            s = self.spec(n)
            out[i] = (self[n] - s.lower) / (s.upper - s.lower)
        return out

    def from_unit(self, x: np.ndarray, names: Sequence[str]) -> ControllerParams:
        """A copy whose ``names`` take lower + x (upper − lower); x must be finite and in [0, 1]."""
        x = np.asarray(x, dtype=np.float64).ravel()
        if x.shape[0] != len(names):
            raise ValueError(f"from_unit: {x.shape[0]} values for {len(names)} names")
        new = {}
        for xi, n in zip(x, names, strict=True):
            s = self.spec(n)
            if not math.isfinite(xi) or xi < 0.0 or xi > 1.0:
                raise ValueError(f"normalised value of {n!r} must be finite and in [0, 1], got {xi!r}")
            new[n] = min(max(s.lower + float(xi) * (s.upper - s.lower), s.lower), s.upper)
        return self.replace(**new)

    # --- speed laws and effective constants
    def speed_law_coefficients(self) -> np.ndarray:
        """float64[24]: (K, L, M) of each speed law, layout.SPEED_LAW_NAMES order (M = 0 for linear laws)."""
        return speed_law_coefficients(self.values())

    def speed_laws(self, v_ref: float, n_strikes: int = SPEED.switch_after_strikes) -> np.ndarray:
        """The 8 speed-law values (layout.SPEED_LAW_NAMES order) at target speed ``v_ref`` [m/s], clamps applied.

        Before the 6th strike (``n_strikes < 6``) v_ref is replaced by v_c, i.e. the constant terms are returned.
        The reference stages need the past of the command or the body's speed; they act only in the controller.
        """
        v_ref = float(v_ref)
        if not math.isfinite(v_ref):
            raise ValueError(f"v_ref must be finite, got {v_ref!r}")
        v_eff = v_ref if n_strikes >= SPEED.switch_after_strikes else self.v_c
        coef = self.speed_law_coefficients()
        return np.array([speed_law_value(coef, i, v_eff - self.v_c) for i in range(L.N_LAWS)])

    def effective_constants(self) -> dict[str, float]:
        """The speed-independent constants as the rules use them: θ_ref ≥ 0.005, φ_h,ref (convention), k_φ,k ≥ 0."""
        return {"theta_ref": max(self["theta_ref"], SPEED.theta_ref_min),
                "phi_h_ref": effective_hip_ref(self["phi_h_ref"], self.hip_ref_convention),
                "k_phi_k": max(self["k_phi_k"], SPEED.law_min)}

    def init_state(self) -> dict[str, float]:
        """Initial state, layout.INIT_FIELDS → value (with the paper set: the values of
        docs/parameter_sets.md#initial-state)."""
        return {n: self[n] for n in L.INIT_FIELDS}

    # --- serialisation
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (see :meth:`from_dict` for the format)."""
        d: dict[str, Any] = {"format": FORMAT, "format_version": FORMAT_VERSION, "fidelity": self.fidelity,
                             "physics_step": self.physics_step, "v_c": self.v_c,
                             "hip_ref_convention": self.hip_ref_convention, "cpg_input_variant": self.cpg_input_variant}
        if self.min_stance != PAPER_MIN_STANCE:
            d["min_stance"] = self.min_stance
        d.update(reference=reference_to_json(self.reference), provenance=dict(self.provenance), values=self.values())
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], fidelity: str | None = None) -> ControllerParams:
        """Build from a dict written by :meth:`to_dict`.

        Keys: "fidelity" (required: "paper" | "fast"), "values" (required: name → value for every non-dead
        parameter; dead ones optional), optional "physics_step" [s] (null = not recorded), "v_c" (default 1.5),
        "hip_ref_convention", "cpg_input_variant" (default "paper-era"), "min_stance" [s] (default 0.2),
        "reference" (a list of stages, default none), "provenance", "format", "format_version" (2). Unknown,
        missing, non-finite or out-of-bounds values raise ValueError naming the field. If ``fidelity`` is given and
        differs from the file's, a UserWarning is issued (the set is still loaded, keeping its own fidelity).
        """
        fid = _checked_header(d, fidelity)
        values = d.get("values")
        if not isinstance(values, Mapping):
            raise ValueError("field 'values' is missing or not an object")
        unknown = sorted(set(values) - set(_INDEX))
        if unknown:
            raise ValueError(f"unknown controller parameter(s) {unknown} in field 'values'")
        missing = [s.name for s in SPECS if s.group != "dead" and s.name not in values]
        if missing:
            raise ValueError(f"missing controller parameter(s) {missing} in field 'values'")
        prov = d.get("provenance", {})
        if not isinstance(prov, Mapping):
            raise ValueError("field 'provenance' must be an object")
        return cls(values, fidelity=fid, v_c=d.get("v_c", SPEED.v_c_paper_era),
                   hip_ref_convention=d.get("hip_ref_convention", "paper-era"),
                   cpg_input_variant=d.get("cpg_input_variant", "paper-era"),
                   min_stance=d.get("min_stance", PAPER_MIN_STANCE), reference=d.get("reference", ()),
                   physics_step=d.get("physics_step"), provenance=prov)

    @classmethod
    def load(cls, path: str | Path, fidelity: str | None = None) -> ControllerParams:
        """Load a parameter set: a JSON file, or the name of a shipped set (``load("tracking")`` loads
        ``assets/params/tracking.json`` from any working directory and from an installed wheel). Validated as
        :meth:`from_dict`; ``fidelity`` = the fidelity it is used for. Warns once per file if the set's recorded
        physics step differs from its fidelity's default."""
        path = shipped_set_path(path) if _is_set_name(path) else Path(path)
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as e:
            raise ValueError(f"{path}: not valid JSON ({e})") from None
        try:
            p = cls.from_dict(d, fidelity=fidelity)
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from None
        _warn_other_physics_step(p, path)
        return p

    def save(self, path: str | Path, provenance: Mapping[str, Any] | None = None) -> None:
        """Write the set as JSON; ``provenance`` (if given) replaces the stored provenance in the file."""
        d = self.to_dict()
        if provenance is not None:
            d["provenance"] = dict(provenance)
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(d, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")

    @classmethod
    def paper(cls) -> ControllerParams:
        """The paper's optimised set (assets/params/paper.json, transcribed from docs/parameter_sets.md); loaded once
        per process (the set is immutable, so the instance is shared)."""
        return _paper_cached()


def shipped_sets() -> tuple[str, ...]:
    """Names of the shipped parameter sets (``assets/params/*.json``), sorted."""
    return tuple(sorted(p.stem for p in _params_dir().glob("*.json")))


def shipped_set_path(name: str) -> Path:
    """The file of the shipped set ``name`` (ValueError listing the shipped sets if there is none)."""
    path = _params_dir() / f"{name}.json"
    if not path.is_file():
        raise ValueError(f"no shipped parameter set {name!r}; shipped sets: {', '.join(shipped_sets())}")
    return path


def _params_dir() -> Path:
    from .. import assets_dir

    return assets_dir() / "params"


def _is_set_name(path: str | Path) -> bool:
    """A bare name (no directory, no suffix) that is not an existing file names a shipped set."""
    return isinstance(path, str) and Path(path).name == path and not Path(path).suffix and not Path(path).exists()


def _checked_header(d: Any, fidelity: str | None) -> str:
    """Check the top level of a parameter dict (fields, format, fidelity); return the file's fidelity."""
    if not isinstance(d, Mapping):
        raise ValueError("controller parameter file must hold a JSON object")
    allowed = {"format", "format_version", *_OPTION_NAMES, "values"}
    extra = sorted(set(d) - allowed)
    if extra:
        raise ValueError(f"unknown top-level field(s) {extra} in controller parameter file")
    if "format" in d and d["format"] != FORMAT:
        raise ValueError(f"field 'format' must be {FORMAT!r}, got {d['format']!r}")
    if "format_version" in d and d["format_version"] != FORMAT_VERSION:
        raise ValueError(f"field 'format_version' must be {FORMAT_VERSION}, got {d['format_version']!r}")
    if "fidelity" not in d:
        raise ValueError(f"field 'fidelity' is missing (expected one of {FIDELITIES})")
    fid = d["fidelity"]
    if fid not in FIDELITIES:
        raise ValueError(f"field 'fidelity' has unknown value {fid!r} (expected one of {FIDELITIES})")
    if fidelity is not None:
        check_choice("fidelity", fidelity, FIDELITIES)
        if fidelity != fid:
            warnings.warn(f"parameter set was made for fidelity {fid!r} but is loaded for {fidelity!r}",
                          UserWarning, stacklevel=4)
    return fid


_WARNED_STEPS: set[tuple[str, float]] = set()


def _warn_other_physics_step(p: ControllerParams, path: Path) -> None:
    """Warn (once per file and step) when ``p`` was made under another physics step than its fidelity's default."""
    default = DEFAULT_PHYSICS_STEP[p.fidelity]
    if p.physics_step is None or p.physics_step == default:
        return
    key = (str(path.resolve()), p.physics_step)
    if key in _WARNED_STEPS:
        return
    _WARNED_STEPS.add(key)
    warnings.warn(f"{path.name} records a {p.physics_step * 1e6:g} µs physics step; the {p.fidelity!r} "
                  f"default is {default * 1e6:g} µs (the physics argument timestep sets the step)",
                  UserWarning, stacklevel=3)


@functools.lru_cache(maxsize=1)
def _paper_cached() -> ControllerParams:
    return ControllerParams.load("paper", fidelity="paper")


def _checked_value(name: str, v: Any) -> float:
    s = _SPEC[name]
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ValueError(f"controller parameter {name!r} must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"controller parameter {name!r} is not finite ({v!r})")
    if v < s.lower or v > s.upper:
        raise ValueError(f"controller parameter {name!r} = {v!r} is outside its bounds [{s.lower}, {s.upper}]")
    return v


__all__ = ["ControllerParams", "FORMAT", "FORMAT_VERSION", "PAPER_MIN_STANCE", "MIN_STANCE_RANGE", "NumericOption",
           "NUMERIC_OPTIONS", "shipped_sets", "shipped_set_path", "CONVENTIONS"]
