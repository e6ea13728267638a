"""One ask/tell loop for the optimiser baselines: PSO (nevergrad ``ConfPSO``) and CMA-ES (pycma), resumable.

The loop (:func:`run_optimization`) works in the unit cube [0, 1]^n of a search space and MAXIMISES the fitness
(both libraries minimise, so they are told ``−fitness``). One generation is:

1. ``ask`` a full population from the optimiser (PSO: the swarm; CMA-ES: λ samples), in a fixed order;
2. evaluate it through an :class:`~baselines.executors.EvaluationPool`; evaluation ``i`` of generation ``g`` runs
   with seeds derived from (run seed, g, i) (:func:`eval_seeds`), so its result does not depend on which worker ran
   it, when, or whether it was retried or re-run after a resume; results arrive in any order;
3. ``tell`` the results in ask order, update the best so far (with its full fitness components), append the
   generation to the CSV, log it (TensorBoard, progress bar), and write the checkpoint atomically.

The checkpoint (``checkpoint.pkl``: the pickled optimiser object -- which holds its random generator --, the numpy
global RNG state pycma draws from, every evaluation so far, the best, counters) is written after every generation to
a temporary file that then replaces the old one (:func:`atomic_write_bytes`), so a kill at any moment leaves a
complete checkpoint. Completed evaluations of the generation in flight are also appended to ``partial.jsonl``; on
resume they are reused when the re-asked candidate and its seeds are bit-identical, so a kill loses at most the
evaluations that were running (never more than one generation). With the same seed a resumed run therefore reaches
exactly the same final result as an uninterrupted one.

Budgets (:class:`Budget`) count evaluations and simulated seconds; they are checked before each generation, so a run
may exceed them by less than one generation.

Constants: PSO uses the original repository's MPI PSO settings ω = 0.9, φ_p = φ_g = 0.6, 50 particles
(OPTIMIZED_PARAMS.md §7); the paper's own run was 350 particles × 100 generations (§2, §7), see :data:`PAPER_RUN`.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import json
import logging
import math
import os
import pickle
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from baselines.executors import EvalOutcome, EvalSpec, EvalTask, EvaluationPool

log = logging.getLogger(__name__)

ALGORITHMS: tuple[str, ...] = ("pso", "cma")
CHECKPOINT_FORMAT = "coman-run/optimizer-checkpoint"
CHECKPOINT_VERSION = 1
CHECKPOINT_NAME = "checkpoint.pkl"
CSV_NAME = "evaluations.csv"
JOURNAL_NAME = "partial.jsonl"
SUMMARY_NAME = "summary.json"
TENSORBOARD_DIR = "tensorboard"


class PSOConstants(NamedTuple):
    """PSO settings of the original repository's own MPI PSO (OPTIMIZED_PARAMS.md §7)."""

    omega: float = 0.9      # inertia ω
    phi_p: float = 0.6      # cognitive (particle-best) weight φ_p
    phi_g: float = 0.6      # social (swarm-best) weight φ_g
    popsize: int = 50       # particles


PSO_REPOSITORY = PSOConstants()


class PaperRun(NamedTuple):
    """The cluster PSO job that produced the paper's set (OPTIMIZED_PARAMS.md §2, §7)."""

    particles: int = 350
    generations: int = 100


PAPER_RUN = PaperRun()


class CMADefaults(NamedTuple):
    """CMA-ES settings of this project (the pack gives none for the repository's CMA-ES)."""

    sigma0: float = 0.2     # initial step size in unit coordinates (a fifth of every range) -- project choice


CMA_DEFAULTS = CMADefaults()


def derive_seed(*key: int) -> int:
    """A 32-bit seed derived from a tuple of non-negative integers (numpy SeedSequence)."""
    return int(np.random.SeedSequence([int(k) for k in key]).generate_state(1, dtype=np.uint32)[0])


def eval_seeds(run_seed: int, generation: int, index: int, k: int) -> tuple[int, ...]:
    """The ``k`` run seeds of evaluation ``index`` of ``generation``: a function of (run seed, generation, index)."""
    ss = np.random.SeedSequence(entropy=int(run_seed), spawn_key=(int(generation), int(index)))
    return tuple(int(s) for s in ss.generate_state(k, dtype=np.uint32))


def default_popsize(algo: str, dim: int) -> int:
    """PSO: the repository's 50 particles; CMA-ES: pycma's default λ = 4 + ⌊3 ln n⌋."""
    if algo == "pso":
        return PSO_REPOSITORY.popsize
    if algo == "cma":
        return 4 + int(3 * math.log(dim))
    raise ValueError(f"unknown algorithm {algo!r}; known: {', '.join(ALGORITHMS)}")


# ---------------------------------------------------------------------------------------------------------------
# The two optimiser back-ends behind one ask/tell interface
# ---------------------------------------------------------------------------------------------------------------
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
    raise ValueError(f"unknown algorithm {algo!r}; known: {', '.join(ALGORITHMS)}")


# ---------------------------------------------------------------------------------------------------------------
# Configuration and state
# ---------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class OptimizerConfig:
    """What defines an optimisation run (together with the EvalSpec); all of it must match on resume.

    Attributes:
        algo: ``"pso"`` or ``"cma"``.
        dim: number of searched coordinates.
        seed: run seed (optimiser RNG and every evaluation's seeds derive from it).
        popsize: population per generation (``None``: :func:`default_popsize`).
        seeds_per_eval: simulation seeds per evaluation (each run over every speed).
        sigma0: CMA-ES initial step in unit coordinates.
        pso: PSO constants.
        x0: warm start in unit coordinates (CMA-ES mean / one PSO particle), or None.
        names: coordinate names (for the CSV).
        sigma_stds: CMA-ES per-coordinate multipliers of ``sigma0`` (``None``: the same step in every unit
            coordinate, as in every run before session 11); see ``SearchSpace.natural_steps``.
        common_seeds: every evaluation of a generation runs the same seeds (common random numbers: candidates are
            ranked on the same noise and commands, which cuts the ranking noise of a noisy objective; the seeds still
            change from one generation to the next). ``False`` (default): seeds per (generation, index).
    """

    algo: str
    dim: int
    seed: int = 0
    popsize: int | None = None
    seeds_per_eval: int = 1
    sigma0: float = CMA_DEFAULTS.sigma0
    pso: PSOConstants = PSO_REPOSITORY
    x0: tuple[float, ...] | None = None
    names: tuple[str, ...] | None = None
    sigma_stds: tuple[float, ...] | None = None
    common_seeds: bool = False

    def __post_init__(self) -> None:
        if self.algo not in ALGORITHMS:
            raise ValueError(f"unknown algorithm {self.algo!r}; known: {', '.join(ALGORITHMS)}")
        if self.dim < 1:
            raise ValueError(f"dim must be >= 1, got {self.dim}")
        if self.popsize is not None and self.popsize < 2:
            raise ValueError(f"popsize must be >= 2, got {self.popsize}")
        if self.seeds_per_eval < 1:
            raise ValueError(f"seeds_per_eval must be >= 1, got {self.seeds_per_eval}")
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")
        if not self.sigma0 > 0:
            raise ValueError(f"sigma0 must be > 0, got {self.sigma0}")
        if self.x0 is not None and len(self.x0) != self.dim:
            raise ValueError(f"x0 has {len(self.x0)} entries for {self.dim} dimensions")
        if self.names is not None and len(self.names) != self.dim:
            raise ValueError(f"names has {len(self.names)} entries for {self.dim} dimensions")
        if self.sigma_stds is not None:
            if self.algo != "cma":
                raise ValueError("sigma_stds applies to CMA-ES only")
            if len(self.sigma_stds) != self.dim or not all(math.isfinite(v) and v > 0 for v in self.sigma_stds):
                raise ValueError(f"sigma_stds must be {self.dim} positive numbers")

    @property
    def population(self) -> int:
        """The population size actually used."""
        return self.popsize if self.popsize is not None else default_popsize(self.algo, self.dim)

    def identity(self) -> dict[str, Any]:
        """JSON-able description (checked on resume)."""
        d = dataclasses.asdict(self)
        d["pso"] = self.pso._asdict()
        d["population"] = self.population
        for k in ("x0", "names", "sigma_stds"):
            if d[k] is not None:
                d[k] = list(d[k])
        if d["sigma_stds"] is None:
            del d["sigma_stds"]          # the identity of an isotropic run is that of runs made before the option
        if not d["common_seeds"]:
            del d["common_seeds"]        # likewise for runs made before session 18
        return d

    def task_seeds(self, generation: int, index: int) -> tuple[int, ...]:
        """The run seeds of evaluation ``index`` of ``generation`` (:func:`eval_seeds`; index 0's for every index
        with ``common_seeds``)."""
        return eval_seeds(self.seed, generation, 0 if self.common_seeds else index, self.seeds_per_eval)


@dataclass(frozen=True)
class Budget:
    """Stop once ``evals`` evaluations or ``sim_seconds`` simulated seconds are reached (None = no limit)."""

    evals: int | None = None
    sim_seconds: float | None = None

    def __post_init__(self) -> None:
        if self.evals is not None and self.evals <= 0:
            raise ValueError(f"evaluation budget must be > 0, got {self.evals}")
        if self.sim_seconds is not None and not self.sim_seconds > 0:
            raise ValueError(f"simulated-seconds budget must be > 0, got {self.sim_seconds}")
        if self.evals is None and self.sim_seconds is None:
            raise ValueError("a budget needs evals or sim_seconds")

    def exhausted(self, n_evals: int, sim_seconds: float) -> str | None:
        if self.evals is not None and n_evals >= self.evals:
            return f"evaluation budget reached ({n_evals} >= {self.evals})"
        if self.sim_seconds is not None and sim_seconds >= self.sim_seconds:
            return f"simulated-time budget reached ({sim_seconds:.1f} s >= {self.sim_seconds:g} s)"
        return None


@dataclass
class EvalRecord:
    """One finished evaluation as stored in the checkpoint and the CSV."""

    generation: int
    index: int
    x: np.ndarray
    seeds: tuple[int, ...]
    fitness: float
    components: dict[str, float]
    sim_seconds: float
    ok: bool
    attempts: int
    reason: str
    wall_s: float

    @classmethod
    def from_outcome(cls, task: EvalTask, out: EvalOutcome) -> EvalRecord:
        return cls(task.generation, task.index, np.asarray(task.x, dtype=float), tuple(task.seeds),
                   float(out.fitness), dict(out.components), float(out.sim_seconds), out.ok,
                   int(out.info.get("attempts", 1)), str(out.info.get("reason", "")),
                   float(out.info.get("wall_s", float("nan"))))


@dataclass
class Best:
    """The best evaluation so far (highest fitness; the earliest one on ties)."""

    fitness: float
    components: dict[str, float]
    x: np.ndarray
    generation: int
    index: int
    seeds: tuple[int, ...]

    def to_json(self) -> dict[str, Any]:
        return {"fitness": self.fitness, "components": self.components, "x": [float(v) for v in self.x],
                "generation": self.generation, "index": self.index, "seeds": list(self.seeds)}


@dataclass
class GenerationStats:
    """What is logged per generation. Throughput counts only the evaluations run in this process (``n_fresh``),
    not those recovered from the journal on resume."""

    generation: int
    n_evals: int             # cumulative
    best: float
    mean: float
    worst: float
    n_failed: int
    n_fresh: int             # evaluated now
    n_reused: int            # taken from the partial-generation journal on resume
    wall_s: float
    sim_seconds: float       # simulated time of the whole generation [s]
    sim_seconds_fresh: float
    best_so_far: float

    @property
    def evals_per_s(self) -> float:
        return self.n_fresh / self.wall_s if self.wall_s > 0 else float("nan")

    @property
    def sim_s_per_s(self) -> float:
        return self.sim_seconds_fresh / self.wall_s if self.wall_s > 0 else float("nan")


@dataclass
class RunState:
    """Everything a checkpoint holds."""

    config: OptimizerConfig
    spec: dict[str, Any]
    backend: Backend
    generation: int = 0                      # completed generations
    records: list[EvalRecord] = field(default_factory=list)
    best: Best | None = None
    sim_seconds: float = 0.0
    wall_seconds: float = 0.0
    history: list[GenerationStats] = field(default_factory=list)
    stop_reason: str | None = None

    @property
    def n_evals(self) -> int:
        return len(self.records)


class ResumeMismatch(ValueError):
    """The checkpoint was written by a run with other settings."""


# ---------------------------------------------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------------------------------------------
def atomic_write_bytes(path: Path, data: bytes, fsync: bool = True) -> None:
    """Write ``data`` to ``path`` atomically: a temporary file in the same folder, then ``os.replace``.

    A killed process leaves either the old or the new file, never a torn one. ``fsync=True`` also flushes the data to
    disk before the replace, so that the same holds after a machine crash (used for the checkpoint).
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as fh:
        fh.write(data)
        if fsync:
            fh.flush()
            os.fsync(fh.fileno())
    os.replace(tmp, path)


def atomic_write_text(path: Path, text: str, fsync: bool = False) -> None:
    """:func:`atomic_write_bytes` for UTF-8 text (no fsync by default: logs and summaries)."""
    atomic_write_bytes(path, text.encode("utf-8"), fsync=fsync)


def save_checkpoint(path: Path, state: RunState) -> None:
    """Pickle ``state`` atomically."""
    payload = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "state": state}
    atomic_write_bytes(path, pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL))


def load_checkpoint(path: Path) -> RunState:
    """Load a checkpoint written by :func:`save_checkpoint` (ValueError if it is not one)."""
    with open(path, "rb") as fh:
        payload = pickle.load(fh)
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path} is not a coman-run optimiser checkpoint")
    if payload.get("version") != CHECKPOINT_VERSION:
        raise ValueError(f"{path}: checkpoint version {payload.get('version')} is not supported")
    return payload["state"]


class Journal:
    """Append-only record of the evaluations of the generation in flight (``partial.jsonl``).

    One JSON line per finished evaluation. On resume, :meth:`lookup` returns the outcomes whose generation, index,
    candidate and seeds equal the re-asked task bit for bit (JSON floats round-trip exactly); torn or stale lines are
    ignored.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._fh: io.TextIOBase | None = None

    def lookup(self, tasks: Sequence[EvalTask]) -> dict[int, EvalOutcome]:
        found: dict[int, EvalOutcome] = {}
        if not self.path.exists():
            return found
        by_index = {t.index: t for t in tasks}
        with open(self.path, encoding="utf-8") as fh:
            for line in fh:
                try:
                    d = json.loads(line)
                except json.JSONDecodeError:
                    continue
                t = by_index.get(d.get("index"))
                if (t is None or d.get("generation") != t.generation or d.get("x") != list(t.x)
                        or d.get("seeds") != list(t.seeds)):
                    continue
                found[t.index] = EvalOutcome(d["fitness"], d["components"], d["sim_seconds"], d["info"])
        return found

    def start(self, keep: Sequence[tuple[EvalTask, EvalOutcome]] = ()) -> None:
        """Begin a generation: the journal then holds exactly ``keep``."""
        self.close()
        if keep:
            atomic_write_text(self.path, "".join(self._line(t, o) for t, o in keep))
            self._fh = open(self.path, "a", encoding="utf-8")
        else:
            self._fh = open(self.path, "w", encoding="utf-8")

    def append(self, task: EvalTask, out: EvalOutcome) -> None:
        assert self._fh is not None
        self._fh.write(self._line(task, out))
        self._fh.flush()

    def clear(self) -> None:
        self.close()
        with contextlib.suppress(FileNotFoundError):
            os.remove(self.path)

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    @staticmethod
    def _line(task: EvalTask, out: EvalOutcome) -> str:
        d = {"generation": task.generation, "index": task.index, "x": list(task.x), "seeds": list(task.seeds),
             "fitness": out.fitness, "components": out.components, "sim_seconds": out.sim_seconds,
             "info": out.info}
        return json.dumps(d, default=str) + "\n"


class CsvLog:
    """``evaluations.csv``: one row per evaluation, appended each generation; rewritten from the checkpoint on
    resume (so it never holds rows of a lost generation)."""

    FIXED = ("generation", "index", "fitness", "ok", "attempts", "reason", "sim_seconds", "wall_s", "seeds")

    def __init__(self, path: Path, names: Sequence[str], physical: Callable[[np.ndarray], np.ndarray] | None) -> None:
        self.path = Path(path)
        self.names = list(names)
        self.physical = physical
        self.components: list[str] = []

    def _header(self) -> list[str]:
        cols = list(self.FIXED) + self.components + [f"u_{n}" for n in self.names]
        if self.physical is not None:
            cols += [f"p_{n}" for n in self.names]
        return cols

    def _row(self, r: EvalRecord) -> list[Any]:
        row: list[Any] = [r.generation, r.index, repr(r.fitness), int(r.ok), r.attempts, r.reason,
                          repr(r.sim_seconds), f"{r.wall_s:.4f}", " ".join(str(s) for s in r.seeds)]
        row += [repr(r.components[c]) if c in r.components else "" for c in self.components]
        row += [repr(float(v)) for v in r.x]
        if self.physical is not None:
            row += [repr(float(v)) for v in self.physical(r.x)]
        return row

    def _learn(self, records: Sequence[EvalRecord]) -> bool:
        new = [c for r in records for c in r.components if c not in self.components]
        for c in new:
            if c not in self.components:
                self.components.append(c)
        return bool(new)

    def rewrite(self, records: Sequence[EvalRecord]) -> None:
        self._learn(records)
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(self._header())
        for r in records:
            w.writerow(self._row(r))
        atomic_write_text(self.path, buf.getvalue())

    def append(self, new: Sequence[EvalRecord], all_records: Sequence[EvalRecord]) -> None:
        if self._learn(new) or not self.path.exists():
            self.rewrite(all_records)
            return
        with open(self.path, "a", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            for r in new:
                w.writerow(self._row(r))


# ---------------------------------------------------------------------------------------------------------------
# The loop
# ---------------------------------------------------------------------------------------------------------------
SaveBest = Callable[[Best, RunState, bool], None]


def _default_save_best(out_dir: Path) -> SaveBest:
    def save(best: Best, state: RunState, final: bool) -> None:
        d = {"best": best.to_json(), "config": state.config.identity(), "spec": state.spec,
             "n_evals": state.n_evals, "generation": state.generation, "final": final}
        atomic_write_text(out_dir / "best.json", json.dumps(d, indent=2) + "\n")

    return save


def _mismatch(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    keys = sorted(set(a) | set(b))
    return [k for k in keys if json.dumps(a.get(k), sort_keys=True, default=str)
            != json.dumps(b.get(k), sort_keys=True, default=str)]


def run_optimization(config: OptimizerConfig, spec: EvalSpec, pool: EvaluationPool, out_dir: str | Path,
                     budget: Budget, *, resume: bool = False, save_best: SaveBest | None = None,
                     physical: Callable[[np.ndarray], np.ndarray] | None = None, progress: bool = True,
                     tensorboard: bool = True) -> RunState:
    """Run (or resume) an optimisation; return the final state.

    Args:
        config: optimiser settings (must equal the checkpoint's when resuming).
        spec: the evaluation spec (idem).
        pool: where evaluations run.
        out_dir: folder of ``checkpoint.pkl``, ``evaluations.csv``, ``partial.jsonl``, ``tensorboard/``,
            ``summary.json`` and the best-so-far file.
        budget: when to stop (may differ from the checkpoint's, e.g. to extend a run).
        resume: continue from ``out_dir/checkpoint.pkl`` if it exists (else start afresh). Without ``resume`` an
            existing checkpoint is an error (FileExistsError).
        save_best: called as ``save_best(best, state, final)`` whenever the best improves (before that generation's
            checkpoint is written), on resume, and at the end (default: writes ``best.json`` with the unit vector).
        physical: optional map from unit vector to physical coordinates (extra ``p_*`` CSV columns).
        progress: show a tqdm progress bar.
        tensorboard: log every generation with tensorboardX.

    Raises:
        ResumeMismatch: the checkpoint was written with another config or spec.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path = out / CHECKPOINT_NAME
    save_best = save_best or _default_save_best(out)
    spec_id = spec.identity()
    names = list(config.names) if config.names is not None else [str(i) for i in range(config.dim)]
    csv_log = CsvLog(out / CSV_NAME, names, physical)
    journal = Journal(out / JOURNAL_NAME)

    if ckpt_path.exists():
        if not resume:
            raise FileExistsError(f"{ckpt_path} exists: pass resume=True (--resume) or choose another folder")
        state = load_checkpoint(ckpt_path)
        diff = _mismatch(state.config.identity(), config.identity())
        diff += [f"spec.{k}" for k in _mismatch(state.spec, spec_id)]
        if diff:
            raise ResumeMismatch(f"{ckpt_path} was written with other settings: {', '.join(diff)}")
        state.stop_reason = None
        csv_log.rewrite(state.records)
        if state.best is not None:
            save_best(state.best, state, False)
        log.info("resumed %s at generation %d (%d evaluations, %.0f simulated s)", ckpt_path, state.generation,
                 state.n_evals, state.sim_seconds)
    else:
        x0 = None if config.x0 is None else np.asarray(config.x0, dtype=float)
        backend = make_backend(config.algo, config.dim, config.population, config.seed, x0=x0,
                               sigma0=config.sigma0, pso=config.pso, stds=config.sigma_stds)
        state = RunState(config=config, spec=spec_id, backend=backend)
        with contextlib.suppress(FileNotFoundError):
            os.remove(out / CSV_NAME)
        journal.clear()

    writer = None
    if tensorboard:
        SummaryWriter = _import_summary_writer()
        writer = SummaryWriter(logdir=str(out / TENSORBOARD_DIR), purge_step=state.generation,
                               flush_secs=10)
    from tqdm import tqdm

    bar = tqdm(total=budget.evals, initial=state.n_evals, unit="eval", disable=not progress, dynamic_ncols=True,
               desc=f"{config.algo} gen {state.generation}")
    try:
        while True:
            reason = budget.exhausted(state.n_evals, state.sim_seconds) or state.backend.stop_reason()
            if reason:
                state.stop_reason = reason
                break
            _run_generation(state, spec, pool, journal, csv_log, writer, bar, save_best)
            save_checkpoint(ckpt_path, state)
            journal.clear()
    finally:
        bar.close()
        journal.close()
        if writer is not None:
            writer.close()
    log.info("stopped: %s", state.stop_reason)
    if state.best is not None:
        save_best(state.best, state, True)
    save_checkpoint(ckpt_path, state)
    summary = {"stop_reason": state.stop_reason, "generations": state.generation, "n_evals": state.n_evals,
               "sim_seconds": state.sim_seconds, "wall_seconds": state.wall_seconds,
               "best": None if state.best is None else state.best.to_json(), "config": config.identity(),
               "spec": spec_id, "pool": pool.description,
               "history": [dict(dataclasses.asdict(h), evals_per_s=h.evals_per_s, sim_s_per_s=h.sim_s_per_s)
                           for h in state.history]}
    atomic_write_text(out / SUMMARY_NAME, json.dumps(summary, indent=2, default=str) + "\n")
    return state


def _run_generation(state: RunState, spec: EvalSpec, pool: EvaluationPool, journal: Journal, csv_log: CsvLog,
                    writer: Any, bar: Any, save_best: SaveBest) -> None:
    cfg = state.config
    g = state.generation
    t0 = time.monotonic()
    xs = state.backend.ask()
    tasks = [EvalTask(g, i, tuple(float(v) for v in x), cfg.task_seeds(g, i), spec) for i, x in enumerate(xs)]
    reused = journal.lookup(tasks)
    journal.start([(tasks[i], o) for i, o in sorted(reused.items())])
    if reused:
        log.info("generation %d: %d evaluation(s) recovered from %s", g, len(reused), journal.path.name)
        bar.update(len(reused))
    todo = [t for t in tasks if t.index not in reused]

    def on_result(task: EvalTask, out: EvalOutcome) -> None:
        journal.append(task, out)
        bar.update(1)

    outcomes = dict(reused)
    for t, o in zip(todo, pool.run(todo, on_result=on_result), strict=True):
        outcomes[t.index] = o
    ordered = [outcomes[i] for i in range(len(tasks))]
    if not any(o.ok for o in ordered):
        reasons = sorted({str(o.info.get("reason", "")) for o in ordered})
        raise RuntimeError(f"every evaluation of generation {g} failed (not told to the optimiser, no checkpoint "
                           f"written); reasons: {reasons[:3]}")
    fitness = [o.fitness for o in ordered]
    state.backend.tell(fitness)

    new = [EvalRecord.from_outcome(t, o) for t, o in zip(tasks, ordered, strict=True)]
    state.records.extend(new)
    improved = False
    for r in new:
        if state.best is None or r.fitness > state.best.fitness:
            state.best = Best(r.fitness, dict(r.components), r.x.copy(), r.generation, r.index, r.seeds)
            improved = True
    wall = time.monotonic() - t0
    sim = float(sum(o.sim_seconds for o in ordered))
    state.sim_seconds += sim
    state.wall_seconds += wall
    state.generation = g + 1
    sim_fresh = float(sum(outcomes[t.index].sim_seconds for t in todo))
    stats = GenerationStats(generation=g, n_evals=state.n_evals, best=max(fitness), mean=float(np.mean(fitness)),
                            worst=min(fitness), n_failed=sum(not o.ok for o in ordered), n_fresh=len(todo),
                            n_reused=len(reused), wall_s=wall, sim_seconds=sim, sim_seconds_fresh=sim_fresh,
                            best_so_far=state.best.fitness)
    state.history.append(stats)
    csv_log.append(new, state.records)
    if writer is not None:
        _log_tensorboard(writer, stats, state)
    bar.set_description(f"{cfg.algo} gen {state.generation}")
    bar.set_postfix(best=f"{state.best.fitness:.4g}", refresh=False)
    log.info("gen %d: best %.4g mean %.4g worst %.4g | best so far %.4g | %d failed | %.2f eval/s, %.2f sim-s/s",
             g, stats.best, stats.mean, stats.worst, stats.best_so_far, stats.n_failed, stats.evals_per_s,
             stats.sim_s_per_s)
    if improved:
        save_best(state.best, state, False)


def _import_summary_writer() -> Any:
    """tensorboardX's SummaryWriter, imported without pulling in torch when torch is not loaded yet.

    tensorboardX imports torch at module level only to recognise tensors; the scalars logged here are plain floats,
    and skipping that import saves seconds at every start. torch stays importable afterwards.
    """
    import sys

    if "tensorboardX" in sys.modules or "torch" in sys.modules:
        from tensorboardX import SummaryWriter

        return SummaryWriter
    sys.modules["torch"] = None  # type: ignore[assignment]  # makes "import torch" raise ImportError
    try:
        from tensorboardX import SummaryWriter
    finally:
        del sys.modules["torch"]
    return SummaryWriter


def _log_tensorboard(writer: Any, s: GenerationStats, state: RunState) -> None:
    step = s.generation
    writer.add_scalar("fitness/best", s.best, step)
    writer.add_scalar("fitness/mean", s.mean, step)
    writer.add_scalar("fitness/worst", s.worst, step)
    writer.add_scalar("fitness/best_so_far", s.best_so_far, step)
    for k, v in state.best.components.items():
        writer.add_scalar(f"best_components/{k}", v, step)
    writer.add_scalar("evals/failed", s.n_failed, step)
    writer.add_scalar("evals/total", s.n_evals, step)
    if s.n_fresh > 0:
        writer.add_scalar("throughput/evals_per_s", s.evals_per_s, step)
        writer.add_scalar("throughput/sim_s_per_s", s.sim_s_per_s, step)
    for k, v in state.backend.scalars().items():
        writer.add_scalar(k, v, step)
