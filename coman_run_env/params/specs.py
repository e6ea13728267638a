"""The controller's parameter table: every parameter's name, unit, bounds and default, and the speed laws' form.

Every parameter carries its name from the paper (docs/parameter_sets.md#parameters-and-bounds, "paper name" column with
"-" removed, e.g.
``K_G_ST`` for K_G,S-T), the original code name, its unit, its bounds and its default (the PAPER set). The table is
data, ``parameter_table.toml`` beside this module (one row per parameter, grouped), read into :data:`SPECS` at import.

Bounds (docs/parameter_sets.md#parameters-and-bounds, optimized_params.json): the paper-era code bounds
(``bounds_paper_era_code``, the
optimisation setup that produced the paper set) where they exist, Table II's (README) for the parameters that setup
did not optimise (β_a, β_b, β_c, η_f, η_g); the initial-state fields use Table I's ranges (rates [−5, 5], ż_w
[−0.5, 0.5]); ẋ_w, which Table I does not list, uses [1.0, 2.0] m/s (this project's choice).

One bound is wider than the paper-era code's (:data:`PAPER_ERA_SEARCH_BOUNDS` keeps the original for the searches
that follow the paper): the stance-preparation threshold d_sp admits up to 0.3 instead of 0.1. The PAPER set sits at
that bound (0.0999) and so does every set we optimised from it; beyond it, falls under torque noise at 1.5–1.6 m/s are
several times rarer (README, "Why the stage-2 sets fall, and the fix"). Table II gives [−0.3, 0.2].

Hip reference φ_h,ref (docs/controller.md#speed-laws) is stored as its *effective* value (negative = hip flexed). The
paper-era
code stored P_θhip > 0 and used φ_h,ref = −max(P_θhip, 0.005), so the effective value is clamped at −0.005 when the
paper-era convention is selected (``hip_ref_convention="paper-era"``, the default); HEAD used φ_h,ref = P_θhip without
clamp (``"head"``). The paper-era code bounds P_θhip ∈ [0, 0.3] become φ_h,ref ∈ [−0.3, 0]. Use
:func:`stored_hip_ref_to_effective` / :func:`effective_hip_ref_to_stored` to convert the original files' values.

Speed laws (docs/controller.md#speed-laws): the 8 speed-modulated quantities (layout.SPEED_LAW_NAMES) are polynomials of
v* = v_ref − v_c; until the 6th controller-detected strike v_ref is replaced by v_c (constant terms only); every law is
clamped at ≥ 0 (:func:`speed_law_value`, compiled for the controller by ``control.speed_laws``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from coman_run_env.data_files import read_toml

from .. import layout as L
from ..validation import check_choice

CONVENTIONS: tuple[str, ...] = ("paper-era", "head")
GROUPS: tuple[str, ...] = ("cpg", "speed_law", "constant", "reflex", "init", "dead")



# ------------------------------------------------------------------------------------------------- pack constants
class SpeedAdaptation(NamedTuple):
    """Constants of the speed adaptation (docs/controller.md#speed-laws, controller_params.json
    ``speed_adaptation``)."""

    v_c_paper_era: float = 1.5          # speed-law centre v_c [m/s], paper-era / README
    v_c_head: float = 1.6               # [m/s], HEAD
    switch_after_strikes: int = 6       # v_ref replaced by v_c while n_s < 6
    theta_ref_min: float = 0.005        # θ_ref ≥ 0.005 rad
    hip_ref_min_stored: float = 0.005   # paper-era: φ_h,ref = −max(P_θhip, 0.005) [rad]
    law_min: float = 0.0                # every speed law and k_φ,k clamped at ≥ 0
    speed_estimate_tau: float = 0.5     # low-pass time constant of the controller's speed estimate v̂ [s], read by
                                        # the reference stages (ours, not the paper's: about one stride)


SPEED = SpeedAdaptation()


class SpeedLaw(NamedTuple):
    """One speed law: value = K + L v* + M v*² (M absent for linear laws), clamped at ≥ ``minimum``."""

    name: str                 # layout.SPEED_LAW_NAMES entry
    K: str                    # parameter names of the coefficients
    L: str
    M: str | None
    unit: str


# docs/controller.md#speed-laws / docs/parameter_sets.md#reduced-optimisation-bounds, layout.SPEED_LAW_NAMES order
SPEED_LAWS: tuple[SpeedLaw, ...] = (
    SpeedLaw("tau", "K_tau", "L_tau", "M_tau", "s"),
    SpeedLaw("k_HFL1", "K_HFL1", "L_HFL1", None, "-"),
    SpeedLaw("k_HFL2", "K_HFL2", "L_HFL2", "M_HFL2", "-"),
    SpeedLaw("k_HAM", "K_HAM", "L_HAM", "M_HAM", "-"),
    SpeedLaw("G_VAS", "K_G_VAS", "L_G_VAS", None, "-"),
    SpeedLaw("G_GAS", "K_G_GAS", "L_G_GAS", None, "-"),
    SpeedLaw("G_SOL", "K_G_SOL", "L_G_SOL", "M_G_SOL", "-"),
    SpeedLaw("G_ST", "K_G_ST", "L_G_ST", None, "-"),
)
assert tuple(law.name for law in SPEED_LAWS) == L.SPEED_LAW_NAMES


# ------------------------------------------------------------------------------------------------- the parameter table
@dataclass(frozen=True)
class ParamSpec:
    """One controller parameter.

    Attributes:
        name: canonical name (paper name of docs/parameter_sets.md#parameters-and-bounds with "-" removed;
        layout.INIT_FIELDS for "init").
        paper_name: the symbol as the pack writes it (e.g. "K_G_S-T").
        code_name: the original C++ name (e.g. "P_G_SOL_TA"); for "init" the original joint-init name.
        unit: physical unit ("-" = dimensionless).
        lower, upper: bounds (see module docstring for their source).
        default: the PAPER set value (docs/parameter_sets.md#parameters-and-bounds / §5).
        group: "cpg", "speed_law", "constant", "reflex", "init" or "dead".
        doc: meaning, with its pack citation.
    """

    name: str
    paper_name: str
    code_name: str
    unit: str
    lower: float
    upper: float
    default: float
    group: str
    doc: str


PARAMETER_TABLE_FILE = Path(__file__).with_name("parameter_table.toml")
"""The parameter table as data: one TOML table per group, one row per parameter, in :data:`SPECS` order."""


def _read_parameter_table() -> tuple[ParamSpec, ...]:
    """:data:`SPECS` from :data:`PARAMETER_TABLE_FILE`: the groups in file order, each row
    ``[name, paper_name, code_name, unit, lower, upper, default, doc]``."""
    tables = read_toml(PARAMETER_TABLE_FILE)
    specs = []
    for group, table in tables.items():
        check_choice(f"parameter group of {PARAMETER_TABLE_FILE.name}", group, GROUPS)
        for row in table["params"]:
            if len(row) != 8:
                raise ValueError(f"{PARAMETER_TABLE_FILE.name} [{group}]: a row is [name, paper_name, code_name, "
                                 f"unit, lower, upper, default, doc], got {row!r}")
            name, paper, code, unit, lo, hi, default, doc = row
            specs.append(ParamSpec(name, paper, code, unit, float(lo), float(hi), float(default), group, doc))
    return tuple(specs)


SPECS: tuple[ParamSpec, ...] = _read_parameter_table()
"""Every controller parameter: CPG, speed-law coefficients, constants, reflexes, dead parameters, initial state.
Defaults = the PAPER set, bounds as the module docstring says (:data:`PARAMETER_TABLE_FILE`)."""

_INDEX: dict[str, int] = {s.name: i for i, s in enumerate(SPECS)}
_SPEC: dict[str, ParamSpec] = {s.name: s for s in SPECS}
assert len(_INDEX) == len(SPECS), "duplicate parameter names"
assert tuple(s.name for s in SPECS if s.group == "init") == L.INIT_FIELDS
assert all(s.group in GROUPS and s.lower < s.upper for s in SPECS)


PAPER_ERA_SEARCH_BOUNDS: dict[str, tuple[float, float]] = {"d_sp": (-0.3, 0.1)}
"""The paper-era code's optimiser bounds of the parameters whose ``ParamSpec`` bounds this project widened. The
searches that follow the paper (spaces ``initial``, ``full``) keep these, so their unit coordinates mean what they
meant in the paper-era setup and in this project's earlier runs."""


# ------------------------------------------------------------------------------------------------- hip reference rules
def stored_hip_ref_to_effective(p_stored: float, convention: str = "paper-era") -> float:
    """Effective hip reference [rad] from an original file's stored P_θhip (docs/controller.md#speed-laws).

    paper-era: φ_h,ref = −max(P, 0.005); head: φ_h,ref = P.
    """
    _check_convention(convention, "hip_ref_convention")
    if convention == "paper-era":
        return -max(float(p_stored), SPEED.hip_ref_min_stored)
    return float(p_stored)


def effective_hip_ref_to_stored(phi_eff: float, convention: str = "paper-era") -> float:
    """Inverse of :func:`stored_hip_ref_to_effective` (paper-era: P = −φ; exact for φ ≤ −0.005)."""
    _check_convention(convention, "hip_ref_convention")
    return -float(phi_eff) if convention == "paper-era" else float(phi_eff)


def effective_hip_ref(phi_param: float, convention: str = "paper-era") -> float:
    """Hip reference actually used by the rule from the stored effective parameter: paper-era min(φ, −0.005)."""
    _check_convention(convention, "hip_ref_convention")
    if convention == "paper-era":
        return min(float(phi_param), -SPEED.hip_ref_min_stored)
    return float(phi_param)


def _check_convention(value: str, what: str) -> None:
    check_choice(what, value, CONVENTIONS)


def speed_law_value(coef: np.ndarray, i: int, v_star: float) -> float:
    """Law ``i`` at v* = v_ref − v_c [m/s]: max(K_i + L_i v* + M_i v*², 0), ``coef`` = float64[24] (K, L, M) per law
    in layout.SPEED_LAW_NAMES order (M = 0 for linear laws). Pure: ``control.speed_laws`` compiles this function."""
    v = coef[3 * i] + coef[3 * i + 1] * v_star + coef[3 * i + 2] * v_star * v_star
    return v if v > 0.0 else 0.0


def speed_law_coefficients(values: Mapping[str, float]) -> np.ndarray:
    """float64[24] (K, L, M) coefficients of the 8 laws from a name → value mapping."""
    out = np.zeros(3 * L.N_LAWS)
    for i, law in enumerate(SPEED_LAWS):
        out[3 * i] = values[law.K]
        out[3 * i + 1] = values[law.L]
        out[3 * i + 2] = values[law.M] if law.M is not None else 0.0
    return out



class ReducedBound(NamedTuple):
    """Bound of one coordinate of the paper's reduced 11-parameter optimisations
    (docs/parameter_sets.md#reduced-optimisation-bounds)."""

    name: str           # a layout.SPEED_LAW_NAMES entry, or a constant's parameter name
    lower: float
    upper: float
    unit: str


# docs/parameter_sets.md#reduced-optimisation-bounds, "The reduced optimisations ... bounds"
REDUCED_BOUNDS: tuple[ReducedBound, ...] = (
    ReducedBound("tau", 0.01, 0.15, "s"),
    ReducedBound("theta_ref", 0.0, 0.25, "rad"),
    ReducedBound("phi_h_ref", -0.9, -0.005, "rad"),
    ReducedBound("k_HFL1", 0.3, 8.1, "-"),
    ReducedBound("k_HFL2", 1.0, 12.0, "-"),
    ReducedBound("k_HAM", 0.3, 7.0, "-"),
    ReducedBound("G_SOL", 0.6, 5.0, "-"),
    ReducedBound("G_ST", 0.4, 7.0, "-"),
    ReducedBound("G_GAS", 0.0, 20.0, "-"),
    ReducedBound("G_VAS", 0.82, 5.0, "-"),
    ReducedBound("k_phi_k", 1.0, 15.0, "1/rad"),
)
"""Shared by the ``reduced`` search space (baselines) and the env's ``"params"`` action bounds."""
