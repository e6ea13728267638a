"""Named search spaces over :class:`~coman_run_env.params.ControllerParams`: which parameters an optimiser searches.

Every space maps the unit cube [0, 1]^n to a full parameter set and back, with physical value
``lower + x·(upper − lower)`` per coordinate (docs/parameter_sets.md#parameters-and-bounds: the original optimisers
manipulated exactly
such normalised values). Parameters a space does not search keep the values of its *base* set (default: the paper's
set, ``ControllerParams.paper()``; the command line's ``--init`` file replaces it).

Spaces (:data:`SPACES`):

* ``initial`` -- one target speed: every parameter the paper's optimisation searched (the CPG's γ_a..γ_c and
  η_a..η_e, the 20 speed-law coefficients, θ_ref, φ_h,ref, k_φ,k, the 40 reflex parameters) plus the initial state of
  Table I (all of docs/parameter_sets.md#initial-state's fields except ẋ_w, which Table I does not list and the paper
  fixed at
  1.5 m/s). Not searched: β_a..β_c, η_f, η_g (fixed code defaults in the paper-era run,
  docs/parameter_sets.md#parameters-and-bounds) and
  the dead parameters (no effect, docs/controller.md#inert-parameters). Bounds: ``ControllerParams.bounds`` (paper-era
  code bounds,
  Table I ranges), with :data:`~coman_run_env.params.PAPER_ERA_SEARCH_BOUNDS` where this project widened a bound.
* ``tracking`` -- a list of speeds: the 20 speed-law coefficients (K, L, M of the 8 laws) plus θ_ref, φ_h,ref and
  k_φ,k (23 coordinates), bounds ``ControllerParams.bounds``.
* ``full`` -- a list of speeds: the coordinates of ``initial`` (every optimised parameter and the initial state),
  scored over several target speeds at once. Not in the paper, which searched the reflex gains at one speed and then
  only the speed laws; it lets a robustness search move the reflex gains while holding every speed of the range.
* ``robust`` -- a list of speeds: the ``tracking`` coordinates plus the reflexes that decide when a swing leg
  prepares for stance and when a stance leg starts its swing (:data:`ROBUST_REFLEXES`: d_sp, d_si, the stance-prep
  VAS knee PD k_p,sp,VAS, k_d,sp,VAS, φ_k,th,sw, and si_VAS), 29 coordinates. Not in the paper. d_sp uses its
  widened ``ControllerParams`` bound [−0.3, 0.3]: the paper set and every set optimised from it sit at the paper-era
  bound 0.1, and the falls we traced start with a short swing whose knee never extends because stance preparation
  waits for the foot to come within d_sp of the COM.
* ``reduced`` -- one target speed: the 11 key quantities of Fig. 2 / Table I (the 8 speed-law values, θ_ref,
  φ_h,ref, k_φ,k) with the reduced optimisations' bounds (:data:`REDUCED_BOUNDS`,
  docs/parameter_sets.md#reduced-optimisation-bounds). A searched
  speed-law value becomes the law's constant term K and the law is made constant: its L and M terms are set to 0.
  Where ``ControllerParams`` bounds do not admit 0 for an L or M term, the space instead sets the set's speed-law
  centre v_c to the target speed (then v* = v_ref − v_c = 0 at that speed, so every law equals K there, before and
  after the 6th strike: the same behaviour at the evaluated speed, since the controller uses v_c only in the speed
  laws) and leaves L and M at the base values. Where a
  §4 bound exceeds the ``ControllerParams`` bound of its parameter, the space uses the intersection and warns
  (:func:`reduced_bound_conflicts` lists them).

Sign conventions are those of ``ControllerParams``: φ_h,ref is the *effective* hip reference (negative = hip flexed),
θ_ref + = forward lean.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from coman_run_env.params import PAPER_ERA_SEARCH_BOUNDS, REDUCED_BOUNDS, SPEED_LAWS, ControllerParams
from coman_run_env.validation import check_choice

SPACES: tuple[str, ...] = ("initial", "tracking", "full", "reduced", "robust")
SINGLE_SPEED_SPACES: frozenset[str] = frozenset({"initial", "reduced"})
MULTI_SPEED_SPACES: frozenset[str] = frozenset({"tracking", "full", "robust"})
DEFAULT_SPEED = 1.5
"""Target speed of the single-speed spaces when none is given [m/s] (the paper-era v_c and initial speed)."""

NATURAL_DV = 0.25
"""Speed offset from v_c [m/s] at which a speed law's L and M terms get the step of its K term
(:meth:`SearchSpace.natural_steps`): half the 1.25–1.75 m/s range around v_c = 1.5."""
NATURAL_FLOOR = 1e-3
"""Smallest natural scale, as a share of a coordinate's search interval (for values at or near 0)."""

UNIT_TOLERANCE = 1e-9
"""How far outside [0, 1] a unit coordinate may be (rounding) before :meth:`SearchSpace.to_params` refuses it."""





INITIAL_EXCLUDED: tuple[str, ...] = ("beta_a", "beta_b", "beta_c", "eta_f", "eta_g", "vx_w")
"""Parameters of the cpg/init groups the ``initial`` space leaves at the base values (see module docstring)."""

CONSTANTS: tuple[str, ...] = ("theta_ref", "phi_h_ref", "k_phi_k")
ROBUST_REFLEXES: tuple[str, ...] = ("d_sp", "d_si", "k_p_sp_VAS", "k_d_sp_VAS", "phi_k_th_sw", "si_VAS")
"""Reflex parameters the ``robust`` space adds to the ``tracking`` coordinates (see module docstring)."""
_LAW_BY_NAME = {law.name: law for law in SPEED_LAWS}


@dataclass(frozen=True)
class Coordinate:
    """One searched coordinate: its physical interval and the parameter it sets.

    Attributes:
        name: coordinate name (a parameter name, or a speed-law name in the reduced space).
        lower, upper: physical interval mapped from [0, 1].
        unit: physical unit.
        param: the ControllerParams field that receives the value (the law's K term for a speed-law value).
    """

    name: str
    lower: float
    upper: float
    unit: str
    param: str


class SearchSpace:
    """A map between [0, 1]^n and full :class:`ControllerParams` sets.

    Attributes:
        name: one of :data:`SPACES`.
        coords: the searched coordinates, in vector order.
        base: the set that supplies every value not searched (with the run's fidelity).
        speed: target speed of a single-speed space [m/s]; ``None`` for ``tracking``.
        zero_terms: (reduced space) the L/M parameter names set to 0.
        v_c_override: (reduced space) the speed-law centre set on every produced set, or ``None``.
    """

    def __init__(self, name: str, coords: Sequence[Coordinate], base: ControllerParams, speed: float | None,
                 zero_terms: Sequence[str] = (), v_c_override: float | None = None) -> None:
        self.name = name
        self.coords = tuple(coords)
        self.base = base
        self.speed = speed
        self.zero_terms = tuple(zero_terms)
        self.v_c_override = v_c_override
        self.lower = np.array([c.lower for c in self.coords])
        self.upper = np.array([c.upper for c in self.coords])
        if not np.all(self.upper > self.lower):
            raise ValueError(f"search space {name!r} has an empty interval")
        self._fixed = {n: 0.0 for n in self.zero_terms}
        self._base_out = base if v_c_override is None else base.with_options(v_c=v_c_override)

    @property
    def dim(self) -> int:
        """Number of searched coordinates."""
        return len(self.coords)

    @property
    def names(self) -> tuple[str, ...]:
        """Coordinate names, in vector order."""
        return tuple(c.name for c in self.coords)

    @property
    def multi_speed(self) -> bool:
        """Whether the space is meant to be evaluated over several speeds (``tracking``)."""
        return self.name not in SINGLE_SPEED_SPACES

    def to_physical(self, x: np.ndarray) -> np.ndarray:
        """Physical coordinate values of a unit vector (ValueError if not finite or outside [0, 1])."""
        x = np.asarray(x, dtype=np.float64).ravel()
        if x.shape != (self.dim,):
            raise ValueError(f"space {self.name!r} has {self.dim} coordinates, got a vector of shape {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"unit vector has non-finite entries: {x}")
        bad = (x < -UNIT_TOLERANCE) | (x > 1.0 + UNIT_TOLERANCE)
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f"unit coordinate {self.coords[i].name!r} = {x[i]!r} is outside [0, 1]")
        x = np.clip(x, 0.0, 1.0)
        return np.clip(self.lower + x * (self.upper - self.lower), self.lower, self.upper)

    def to_params(self, x: np.ndarray) -> ControllerParams:
        """The full parameter set of unit vector ``x`` (base values for everything not searched)."""
        values = dict(self._fixed)
        for c, v in zip(self.coords, self.to_physical(x), strict=True):
            values[c.param] = float(v)
        return self._base_out.replace(**values)

    def physical_of(self, params: ControllerParams) -> np.ndarray:
        """Physical coordinate values that describe ``params`` in this space (not clipped).

        For a speed-law coordinate of the reduced space this is the law's value at the space's target speed after
        the 6th strike (``params.speed_laws(speed)``); for every other coordinate the parameter itself.
        """
        laws = None
        out = np.empty(self.dim)
        for i, c in enumerate(self.coords):
            if c.name in _LAW_BY_NAME and c.param != c.name:
                if laws is None:
                    laws = dict(zip((law.name for law in SPEED_LAWS), params.speed_laws(self.speed), strict=True))
                out[i] = laws[c.name]
            else:
                out[i] = params[c.param]
        return out

    def to_unit(self, params: ControllerParams, clip: bool = True) -> np.ndarray:
        """Unit vector of ``params`` (e.g. a warm start); values outside the space are clipped unless ``clip=False``.

        A warning names the coordinates that had to be clipped.
        """
        x = (self.physical_of(params) - self.lower) / (self.upper - self.lower)
        outside = (x < 0.0) | (x > 1.0)
        if clip and np.any(outside):
            names = [self.coords[i].name for i in np.flatnonzero(outside)]
            warnings.warn(f"space {self.name!r}: {names} lie outside the search bounds and were clipped",
                          UserWarning, stacklevel=2)
            x = np.clip(x, 0.0, 1.0)
        return x

    def natural_steps(self, params: ControllerParams | None = None) -> np.ndarray:
        """Per-coordinate step multipliers in unit coordinates that give every coordinate a step of the same
        *relative* size, for CMA-ES's initial steps (``OptimizerConfig.sigma_stds``; not in the paper).

        With these multipliers, ``sigma0`` is a fraction of each coordinate's natural scale s_i instead of a fraction
        of its search interval: the step of coordinate i is ``sigma0 · s_i`` in physical units. s_i is |value| for a
        parameter; for a speed-law coefficient it is set by the law's constant term K so that each term moves the law
        by the same share within ±``NATURAL_DV`` of v_c: |K| for K, |K|/Δv for L, |K|/Δv² for M. Each s_i is at
        least ``NATURAL_FLOOR`` of its interval. In unit coordinates the multiplier is s_i/(upper − lower).

        Why: the paper-era bounds are far wider for some coordinates than for others. L_tau and M_tau span
        [−1, 0.5] s per (m/s)ⁿ around a τ of about 0.05 s, so an isotropic unit step of 0.01 moves τ by up to 6 %
        at 1.3 or 1.7 m/s, while 1 % of τ alone moves the running speed by about 5 % (README); the same
        step moves each of the other speed laws by 0.2–1.7 % (tracking_robust.json). (In the reduced space every
        coordinate is a law value carried by its K term, so each gets |value|.)

        Args:
            params: the set whose values set the scales (default: the space's base).
        """
        params = self.base if params is None else params
        out = np.empty(self.dim)
        for i, c in enumerate(self.coords):
            law = next((law for law in SPEED_LAWS if c.param in (law.L, law.M)), None)
            if law is None:
                scale = abs(float(params[c.param]))
            else:
                k = abs(float(params[law.K]))
                scale = k / NATURAL_DV if c.param == law.L else k / NATURAL_DV ** 2
            width = c.upper - c.lower
            out[i] = max(scale, NATURAL_FLOOR * width) / width
        return out

    def describe(self) -> list[dict[str, object]]:
        """One dict per coordinate (name, parameter, unit, lower, upper), for logs and provenance."""
        return [{"name": c.name, "param": c.param, "unit": c.unit, "lower": c.lower, "upper": c.upper}
                for c in self.coords]

    def __repr__(self) -> str:
        where = "" if self.speed is None else f", speed={self.speed}"
        return f"SearchSpace({self.name!r}, dim={self.dim}{where})"


def _param_coord(base: ControllerParams, name: str, paper_era: bool = True) -> Coordinate:
    """The coordinate of parameter ``name``: its ControllerParams bounds, or with ``paper_era`` its
    PAPER_ERA_SEARCH_BOUNDS entry where it has one."""
    spec = base.spec(name)
    lo, hi = PAPER_ERA_SEARCH_BOUNDS.get(name, (spec.lower, spec.upper)) if paper_era else (spec.lower, spec.upper)
    return Coordinate(name, lo, hi, spec.unit, name)


def initial_names(base: ControllerParams) -> list[str]:
    """Parameters of the ``initial`` space, in ControllerParams declaration order."""
    groups = ("cpg", "speed_law", "constant", "reflex", "init")
    return [n for n in base.names() if base.spec(n).group in groups and n not in INITIAL_EXCLUDED]


def tracking_names(base: ControllerParams) -> list[str]:
    """Parameters of the ``tracking`` space: the speed-law coefficients, then θ_ref, φ_h,ref, k_φ,k."""
    return base.names("speed_law") + list(CONSTANTS)


class BoundConflict(NamedTuple):
    """A reduced-space bound (docs/parameter_sets.md#reduced-optimisation-bounds) that ControllerParams does not
    admit."""

    coordinate: str
    param: str
    reduced: tuple[float, float]
    params_bounds: tuple[float, float]


def reduced_bound_conflicts(base: ControllerParams | None = None) -> list[BoundConflict]:
    """The §4 reduced bounds that exceed the ControllerParams bounds of the parameter they set."""
    base = ControllerParams.paper() if base is None else base
    out = []
    for b in REDUCED_BOUNDS:
        param = _LAW_BY_NAME[b.name].K if b.name in _LAW_BY_NAME else b.name
        lo, hi = base.bounds(param)
        if b.lower < lo or b.upper > hi:
            out.append(BoundConflict(b.name, param, (b.lower, b.upper), (lo, hi)))
    return out


def reduced_zero_conflicts(base: ControllerParams | None = None) -> list[str]:
    """L/M speed-law terms whose ControllerParams bounds exclude 0."""
    base = ControllerParams.paper() if base is None else base
    out = []
    for law in SPEED_LAWS:
        for term in (law.L, law.M):
            if term is not None:
                lo, hi = base.bounds(term)
                if not lo <= 0.0 <= hi:
                    out.append(term)
    return out


def _reduced_coords(base: ControllerParams) -> list[Coordinate]:
    coords = []
    for b in REDUCED_BOUNDS:
        param = _LAW_BY_NAME[b.name].K if b.name in _LAW_BY_NAME else b.name
        lo, hi = base.bounds(param)
        coords.append(Coordinate(b.name, max(b.lower, lo), min(b.upper, hi), b.unit, param))
    return coords


def make_space(name: str, base: ControllerParams | None = None, speed: float | None = None,
               fidelity: str | None = None) -> SearchSpace:
    """Build a named search space.

    Args:
        name: one of :data:`SPACES`.
        base: the set supplying the values not searched (default ``ControllerParams.paper()``).
        speed: target speed [m/s] of a single-speed space (default :data:`DEFAULT_SPEED`); must be ``None`` for
            ``tracking``.
        fidelity: if given, the produced sets carry this fidelity (the one the optimisation runs under).
    """
    check_choice("search space", name, SPACES)
    base = ControllerParams.paper() if base is None else base
    if fidelity is not None and fidelity != base.fidelity:
        base = base.with_options(fidelity=fidelity)
    if name in MULTI_SPEED_SPACES:
        if speed is not None:
            raise ValueError(f"the {name} space is evaluated over a list of speeds; it takes no single speed")
        names = {"tracking": tracking_names, "full": initial_names,
                 "robust": lambda b: tracking_names(b) + list(ROBUST_REFLEXES)}[name](base)
        # only "robust" searches the widened d_sp bound; the paper's spaces keep the paper-era bounds
        return SearchSpace(name, [_param_coord(base, n, paper_era=name != "robust") for n in names], base, None)
    speed = DEFAULT_SPEED if speed is None else float(speed)
    if not (math.isfinite(speed) and speed > 0):
        raise ValueError(f"target speed must be a positive finite number [m/s], got {speed!r}")
    if name == "initial":
        return SearchSpace(name, [_param_coord(base, n) for n in initial_names(base)], base, speed)
    conflicts = reduced_bound_conflicts(base)
    if conflicts:
        warnings.warn("reduced space: docs/parameter_sets.md#reduced-optimisation-bounds bounds exceed "
                      "ControllerParams bounds, using the "
                      "intersection for " + ", ".join(f"{c.coordinate} {c.reduced} vs {c.param} {c.params_bounds}"
                                                       for c in conflicts), UserWarning, stacklevel=2)
    zero_terms = [t for law in SPEED_LAWS for t in (law.L, law.M) if t is not None]
    if reduced_zero_conflicts(base):
        return SearchSpace(name, _reduced_coords(base), base, speed, v_c_override=speed)
    return SearchSpace(name, _reduced_coords(base), base, speed, zero_terms=zero_terms)

