"""The two optimiser back-ends behind one ask/tell interface in [0, 1]^n: PSO (nevergrad ``ConfPSO``) and CMA-ES
(pycma). Both MAXIMISE (both libraries minimise, so they are told ``−fitness``), and all their randomness comes from
generators seeded from the run seed (:func:`coman_run_env.seeding.derive_seed`) and pickled with them, so a run
resumed from a checkpoint continues exactly.

Constants: PSO uses the original repository's MPI PSO settings ω = 0.9, φ_p = φ_g = 0.6, 50 particles
(docs/optimizers.md#pso); the paper's own run was 350 particles × 100 generations, see :data:`PAPER_RUN`.
"""

from __future__ import annotations

import contextlib
import math
import warnings
from collections.abc import Iterator, Sequence
from typing import Any, NamedTuple

import numpy as np

from coman_run_env.seeding import derive_seed
from coman_run_env.validation import check_choice

ALGORITHMS: tuple[str, ...] = ("pso", "cma")


class PSOConstants(NamedTuple):
    """PSO settings of the original repository's own MPI PSO (docs/optimizers.md#pso)."""

    omega: float = 0.9      # inertia ω
    phi_p: float = 0.6      # cognitive (particle-best) weight φ_p
    phi_g: float = 0.6      # social (swarm-best) weight φ_g
    popsize: int = 50       # particles


PSO_REPOSITORY = PSOConstants()


class PaperRun(NamedTuple):
    """The cluster PSO job that produced the paper's set (docs/parameter_sets.md#parameters-and-bounds,
    docs/optimizers.md#pso)."""

    particles: int = 350
    generations: int = 100


PAPER_RUN = PaperRun()


class CMADefaults(NamedTuple):
    """CMA-ES settings of this project (the pack gives none for the repository's CMA-ES)."""

    sigma0: float = 0.2     # initial step size in unit coordinates (a fifth of every range) -- project choice


CMA_DEFAULTS = CMADefaults()


def default_popsize(algo: str, dim: int) -> int:
    """PSO: the repository's 50 particles; CMA-ES: pycma's default λ = 4 + ⌊3 ln n⌋."""
    if algo == "pso":
        return PSO_REPOSITORY.popsize
    if algo == "cma":
        return 4 + int(3 * math.log(dim))
    check_choice("algorithm", algo, ALGORITHMS)
    raise AssertionError(algo)

class Backend:
    """A population-based optimiser in [0, 1]^dim: ``ask()`` a generation, then ``tell()`` its fitness values."""

    algo: str
    popsize: int
    dim: int

    def ask(self) -> list[np.ndarray]:  # pragma: no cover - interface
        raise NotImplementedError

    def tell(self, fitness: Sequence[float]) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def stop_reason(self) -> str | None:
        """Why the optimiser itself wants to stop (e.g. CMA-ES converged), or None."""
        return None

    def scalars(self) -> dict[str, float]:
        """Optimiser-internal values worth logging (e.g. CMA-ES σ)."""
        return {}


class PSOBackend(Backend):
    """nevergrad ``ConfPSO`` on a [0, 1]^dim array (bounds handled by clipping), told in ask order.

    The swarm is synchronous: a whole generation is asked before any tell, so every particle of a generation sees
    the same swarm best. The initial swarm is sampled uniformly in the cube with initial velocities ~ N(0, 1/6) per
    coordinate (nevergrad's standardised space, σ = range/6); a warm start ``x0`` becomes one particle of the first
    generation. All randomness comes from the parametrization's ``RandomState``, pickled with the optimiser.
    """

    algo = "pso"

    def __init__(self, dim: int, popsize: int, seed: int, x0: np.ndarray | None = None,
                 constants: PSOConstants = PSO_REPOSITORY) -> None:
        import nevergrad as ng
        from nevergrad.optimization import utils as ng_utils

        self.dim = int(dim)
        self.popsize = int(popsize)
        param = ng.p.Array(init=np.full(self.dim, 0.5))
        param.set_mutation(sigma=1.0 / 6.0)
        param.set_bounds(0.0, 1.0, method="clipping", full_range_sampling=True)
        param.random_state = np.random.RandomState(derive_seed(seed, 1))
        conf = ng.optimizers.ConfPSO(transform="identity", popsize=self.popsize, omega=constants.omega,
                                     phip=constants.phi_p, phig=constants.phi_g)
        self.opt = conf(parametrization=param, budget=None, num_workers=self.popsize)
        # the optimiser's archive of told points is not used by PSO; nevergrad's default cap (70 × popsize entries)
        # would make every checkpoint tens of MB for the paper's 350 particles, so keep it to 3 × max(100, popsize)
        keep = max(100, self.popsize)
        self.opt.pruning = ng_utils.Pruning(min_len=keep, max_len=3 * keep)
        if x0 is not None:
            self.opt.suggest(np.clip(np.asarray(x0, dtype=float), 0.0, 1.0))
        self._pending: list[Any] = []

    def ask(self) -> list[np.ndarray]:
        if self._pending:
            raise RuntimeError("ask() called twice without tell()")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self._pending = [self.opt.ask() for _ in range(self.popsize)]
        return [np.clip(np.array(c.value, dtype=float), 0.0, 1.0) for c in self._pending]

    def tell(self, fitness: Sequence[float]) -> None:
        if len(fitness) != len(self._pending):
            raise ValueError(f"tell() needs {len(self._pending)} values, got {len(fitness)}")
        for cand, f in zip(self._pending, fitness, strict=True):
            self.opt.tell(cand, -float(f))
        self._pending = []

    def __getstate__(self) -> dict[str, Any]:
        if self._pending:
            raise RuntimeError("cannot checkpoint a PSO generation in flight")
        return self.__dict__.copy()


class _Randn:
    """Picklable N(0, 1) source for pycma's ``randn`` option (its default, ``np.random.randn``, is the global RNG)."""

    def __init__(self, seed: int) -> None:
        self.rs = np.random.RandomState(seed)

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rs.randn(*shape)


class CMABackend(Backend):
    """pycma ``CMAEvolutionStrategy`` with bounds [0, 1] (pycma's boundary transformation), told in ask order.

    pycma samples through its ``randn`` option, here a :class:`_Randn` with its own ``RandomState`` that is pickled
    with the strategy. Any other draw pycma might make from numpy's *global* RNG is covered too: this back-end keeps a
    private copy of that global state, swaps it in around every pycma call and pickles it. Runs are thus reproducible,
    exactly resumable, and independent of anything else that uses ``np.random`` in the process. ``x0`` (default: the
    centre of the cube) is the initial mean. ``stds`` (optional) are per-coordinate multipliers of ``sigma0``
    (pycma's ``CMA_stds``): the initial standard deviation of coordinate i is ``sigma0 · stds[i]`` in unit
    coordinates.
    """

    algo = "cma"

    def __init__(self, dim: int, popsize: int, seed: int, x0: np.ndarray | None = None,
                 sigma0: float = CMA_DEFAULTS.sigma0, stds: Sequence[float] | None = None) -> None:
        import cma

        self.dim = int(dim)
        self.popsize = int(popsize)
        self._np_state = np.random.RandomState(derive_seed(seed, 2)).get_state()
        mean = np.full(self.dim, 0.5) if x0 is None else np.clip(np.asarray(x0, dtype=float), 0.0, 1.0)
        opts = {"bounds": [0.0, 1.0], "popsize": self.popsize, "seed": np.nan, "randn": _Randn(derive_seed(seed, 3)),
                "verbose": -9, "verb_disp": 0,
                "verb_log": 0, "maxiter": np.inf, "maxfevals": np.inf}
        if stds is not None:
            stds = np.asarray(stds, dtype=float)
            if stds.shape != (self.dim,) or not np.all(np.isfinite(stds) & (stds > 0)):
                raise ValueError(f"stds must be {self.dim} positive numbers, got {stds!r}")
            opts["CMA_stds"] = stds.tolist()
        with self._rng():
            self.es = cma.CMAEvolutionStrategy(mean, float(sigma0), opts)
        self._pending: list[np.ndarray] = []

    @contextlib.contextmanager
    def _rng(self) -> Iterator[None]:
        outer = np.random.get_state()
        np.random.set_state(self._np_state)
        try:
            yield
        finally:
            self._np_state = np.random.get_state()
            np.random.set_state(outer)

    def ask(self) -> list[np.ndarray]:
        if self._pending:
            raise RuntimeError("ask() called twice without tell()")
        with self._rng():
            self._pending = [np.asarray(x, dtype=float) for x in self.es.ask()]
        return [np.clip(x, 0.0, 1.0) for x in self._pending]

    def tell(self, fitness: Sequence[float]) -> None:
        if len(fitness) != len(self._pending):
            raise ValueError(f"tell() needs {len(self._pending)} values, got {len(fitness)}")
        with self._rng():
            self.es.tell(self._pending, [-float(f) for f in fitness])
        self._pending = []

    def stop_reason(self) -> str | None:
        stop = {k: v for k, v in self.es.stop().items() if k not in ("maxiter", "maxfevals")}
        return None if not stop else "cma-es: " + ", ".join(f"{k}={v}" for k, v in stop.items())

    def scalars(self) -> dict[str, float]:
        return {"cma/sigma": float(self.es.sigma)}

    def __getstate__(self) -> dict[str, Any]:
        if self._pending:
            raise RuntimeError("cannot checkpoint a CMA-ES generation in flight")
        return self.__dict__.copy()


def make_backend(algo: str, dim: int, popsize: int, seed: int, x0: np.ndarray | None = None,
                 sigma0: float = CMA_DEFAULTS.sigma0, pso: PSOConstants = PSO_REPOSITORY,
                 stds: Sequence[float] | None = None) -> Backend:
    """Create the optimiser back-end ``"pso"`` or ``"cma"`` (``stds``: CMA-ES per-coordinate step multipliers)."""
    if algo == "pso":
        return PSOBackend(dim, popsize, seed, x0=x0, constants=pso)
    if algo == "cma":
        if dim < 2:
            raise ValueError("pycma needs at least 2 dimensions")
        return CMABackend(dim, popsize, seed, x0=x0, sigma0=sigma0, stds=stds)
    check_choice("algorithm", algo, ALGORITHMS)
    raise AssertionError(algo)
