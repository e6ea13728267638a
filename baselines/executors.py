"""Evaluation of candidate controllers through a :class:`concurrent.futures.Executor`.

One evaluation is one :class:`EvalTask` (a point of the unit cube plus everything needed to score it) handed to the
top-level, picklable :func:`evaluate_task`, which returns an :class:`EvalOutcome`
``(fitness, components, sim_seconds, info)``. The same function runs in every backend:

* ``"serial"``: in this process (debugging, tiny runs; no timeouts).
* ``"process"`` (default): a local :class:`~concurrent.futures.ProcessPoolExecutor`, one worker per core, started with
  the ``"spawn"`` (or ``"forkserver"``) method -- never ``fork``, since MuJoCo/numba state must not be forked mid-use.
  Each worker runs :func:`init_worker` once, which imports the simulator and runs a tiny evaluation so that the numba
  kernels are loaded (from the on-disk cache) before the first real task arrives.
* ``"dask"``: a ``dask.distributed`` cluster via ``Client(address).get_executor(pure=False)``; a worker plugin warms
  every worker the same way. Workers should be processes with one thread each
  (``dask worker ADDRESS --nworkers N --nthreads 1``).

:class:`EvaluationPool` keeps at most one task in flight per worker slot, gathers results as they complete
(:func:`concurrent.futures.wait` with ``FIRST_COMPLETED``) and returns them in task order. A task whose worker
crashes, that exceeds its wall-clock timeout, or that raises inside the worker is retried once; a second failure is
scored as a failure (fitness 0.0, ``info["ok"] = False`` with the reason), and every failed attempt is logged at
WARNING level -- nothing is silently lost. When a process-pool worker dies, the pool cannot tell which of the tasks in
flight killed it, so every task in flight is charged one attempt and the retries then run one at a time
("quarantine"), where a crash is unambiguous.

Objectives: ``"sim"`` scores the point with :func:`coman_run_env.simulation.evaluate` after mapping it to a
``ControllerParams`` through the named search space; ``"survival"`` scores the same runs with the survival score of
:mod:`coman_run_env.task.robustness` instead of the paper's fitness. ``"analytic:<name>[;opt=value...]"`` scores
it with a cheap analytic function of the unit vector, used by the tests and benchmarks of the optimisation machinery;
see :class:`AnalyticObjective`.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import logging
import math
import multiprocessing
import os
import time
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

log = logging.getLogger(__name__)

BACKENDS: tuple[str, ...] = ("serial", "process", "dask")
MP_CONTEXTS: tuple[str, ...] = ("spawn", "forkserver")
FAILURE_FITNESS = 0.0
"""Fitness given to an evaluation that failed twice (the paper's fitness is >= 0, so this is the worst score)."""
MAX_ATTEMPTS = 2
"""One try plus one retry."""
_THREAD_ENV = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS")


# ---------------------------------------------------------------------------------------------------------------
# What is evaluated
# ---------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EvalSpec:
    """Everything about an evaluation that is the same for every candidate of a run.

    Attributes:
        objective: ``"sim"``, ``"survival"`` (:data:`SIM_OBJECTIVES`) or ``"analytic:<name>[;opt=value...]"``.
        space: search-space name (``baselines.search_spaces.SPACES``); ``None`` only for analytic objectives.
        base_params: ``ControllerParams.to_dict()`` of the base set the space fills in (``None``: the space's default).
        space_speed: target speed [m/s] of a single-speed space (``initial``, ``reduced``); ``None`` otherwise.
        speeds: constant target speeds [m/s] of the runs of one evaluation.
        duration: simulated time per run [s].
        fidelity: ``"paper"`` or ``"fast"``.
        torque_noise, stim_noise, training_ground: run conditions, passed to ``evaluate``.
        random_commands: seeded piecewise-random command runs per seed besides the constant speeds (``evaluate``'s
            ``random_commands``; 0 = the paper's constant-speed objective).
        timestep: physics step [s] overriding the fidelity profile's (``None``: the profile's; the paper profile's
            is 62.5 µs since session 14, 125 µs before, so resume an earlier run with ``timestep=1.25e-4``).
    """

    objective: str = "sim"
    space: str | None = None
    base_params: dict[str, Any] | None = None
    space_speed: float | None = None
    speeds: tuple[float, ...] = (1.5,)
    duration: float = 70.0
    fidelity: str = "paper"
    torque_noise: bool = True
    stim_noise: bool = False
    training_ground: bool = False
    random_commands: int = 0
    timestep: float | None = None

    def nominal_sim_seconds(self, n_seeds: int) -> float:
        """Simulated time of one evaluation if no run falls [s]: duration × (speeds + random commands) × seeds."""
        return self.duration * (len(self.speeds) + self.random_commands) * n_seeds

    def identity(self) -> dict[str, Any]:
        """JSON-able description; two runs with equal identities score every point the same way (``random_commands``
        and ``timestep`` appear only when used, so that the identities of earlier runs are unchanged)."""
        ident = {
            "objective": self.objective, "space": self.space, "base_params": self.base_params,
            "space_speed": self.space_speed, "speeds": list(self.speeds), "duration": self.duration,
            "fidelity": self.fidelity, "torque_noise": self.torque_noise, "stim_noise": self.stim_noise,
            "training_ground": self.training_ground,
        }
        if self.random_commands:
            ident["random_commands"] = self.random_commands
        if self.timestep is not None:
            ident["timestep"] = self.timestep
        return ident


@dataclass(frozen=True)
class EvalTask:
    """One evaluation: the candidate ``x`` in [0, 1]^n, its run seeds, and the run-wide spec.

    ``generation`` and ``index`` (position in the optimiser's ask order) identify the task; the seeds derive from
    (run seed, generation, index) so that a retried or resumed task reproduces its result exactly.
    """

    generation: int
    index: int
    x: tuple[float, ...]
    seeds: tuple[int, ...]
    spec: EvalSpec

    @property
    def key(self) -> tuple[int, int]:
        return (self.generation, self.index)


class EvalOutcome(NamedTuple):
    """Result of one evaluation.

    Attributes:
        fitness: the (maximised) fitness; :data:`FAILURE_FITNESS` for a failed evaluation.
        components: the fitness components (empty for a failure).
        sim_seconds: simulated time actually run [s] (0 for a failure).
        info: ``ok`` (bool), ``reason`` (why it failed, "" if ok), ``attempts``, ``failures`` (reasons of failed
            attempts, also when a retry succeeded), ``wall_s`` (worker wall time of the successful attempt), ``pid``,
            and objective-specific entries (``n_runs``, ``n_fell`` for the simulator).
    """

    fitness: float
    components: dict[str, float]
    sim_seconds: float
    info: dict[str, Any]

    @property
    def ok(self) -> bool:
        return bool(self.info.get("ok", False))


def failure_outcome(reason: str, attempts: int, failures: Sequence[str] = ()) -> EvalOutcome:
    """The outcome of an evaluation given up on: fitness :data:`FAILURE_FITNESS`, the reason recorded."""
    return EvalOutcome(FAILURE_FITNESS, {}, 0.0, {"ok": False, "reason": reason, "attempts": attempts,
                                                  "failures": list(failures)})


# ---------------------------------------------------------------------------------------------------------------
# Analytic objectives (tests and benchmarks of the optimisation machinery)
# ---------------------------------------------------------------------------------------------------------------
def _parse_keys(text: str) -> frozenset[tuple[int, int]]:
    keys = set()
    for item in text.split("+"):
        g, i = item.split(".")
        keys.add((int(g), int(i)))
    return frozenset(keys)


@dataclass(frozen=True)
class AnalyticObjective:
    """A cheap function of the unit vector behind the same task interface as the simulator.

    Spelled ``"analytic:<name>[;opt=value...]"``. Functions (``n`` = dimension, optimum ``x*`` from
    :func:`analytic_optimum`, all fitness values in [0, n], maximised):

    * ``sphere``: ``n − ‖x − x*‖²``.
    * ``noisy_sphere``: ``sphere`` plus N(0, 0.01²) noise drawn from the task's seeds (exercises seed derivation).

    Options (for testing the machinery): ``delay=S`` sleep S seconds per evaluation; ``log=DIR`` append one line per
    executed evaluation to ``DIR/<pid>.log``; ``crash=G.I+G.I`` kill the worker process (``os._exit``) on those
    tasks; ``crash_dir=DIR`` only on their first attempt (a marker file in DIR remembers it); ``hang=G.I+...`` sleep
    forever on those tasks; ``hang_dir=DIR`` only on their first attempt; ``raise=G.I+...`` raise inside the worker
    on those tasks.
    """

    name: str
    delay_s: float = 0.0
    log_dir: str | None = None
    crash: frozenset[tuple[int, int]] = frozenset()
    crash_dir: str | None = None
    hang: frozenset[tuple[int, int]] = frozenset()
    hang_dir: str | None = None
    raises: frozenset[tuple[int, int]] = frozenset()

    FUNCTIONS = ("sphere", "noisy_sphere")

    @classmethod
    def parse(cls, objective: str) -> AnalyticObjective:
        """Parse ``"analytic:<name>[;opt=value...]"``; ValueError on anything else."""
        if not objective.startswith("analytic:"):
            raise ValueError(f"not an analytic objective: {objective!r}")
        name, *opts = objective[len("analytic:"):].split(";")
        if name not in cls.FUNCTIONS:
            raise ValueError(f"unknown analytic function {name!r}; known: {', '.join(cls.FUNCTIONS)}")
        kw: dict[str, Any] = {}
        for opt in opts:
            if not opt:
                continue
            k, _, v = opt.partition("=")
            if k == "delay":
                kw["delay_s"] = float(v)
            elif k == "log":
                kw["log_dir"] = v
            elif k == "crash":
                kw["crash"] = _parse_keys(v)
            elif k == "crash_dir":
                kw["crash_dir"] = v
            elif k == "hang":
                kw["hang"] = _parse_keys(v)
            elif k == "hang_dir":
                kw["hang_dir"] = v
            elif k == "raise":
                kw["raises"] = _parse_keys(v)
            else:
                raise ValueError(f"unknown analytic objective option {k!r} in {objective!r}")
        return cls(name=name, **kw)

    def __call__(self, task: EvalTask) -> EvalOutcome:
        key = task.key
        if self.log_dir is not None:
            with open(Path(self.log_dir) / f"{os.getpid()}.log", "a") as fh:
                fh.write(f"{key[0]} {key[1]}\n")
        if key in self.crash and _first_time(self.crash_dir, "crashed", key):
            os._exit(17)
        if key in self.hang and _first_time(self.hang_dir, "hung", key):
            while True:
                time.sleep(3600.0)
        if key in self.raises:
            raise RuntimeError(f"analytic objective told to raise on task {key}")
        if self.delay_s > 0:
            time.sleep(self.delay_s)
        x = np.asarray(task.x, dtype=float)
        d2 = float(np.sum((x - analytic_optimum(x.size)) ** 2))
        value = x.size - d2
        if self.name == "noisy_sphere":
            rng = np.random.default_rng(np.random.SeedSequence(list(task.seeds)))
            value += 0.01 * float(rng.standard_normal())
        return EvalOutcome(value, {"value": value, "sq_distance": d2},
                           task.spec.nominal_sim_seconds(len(task.seeds)), {})


def _first_time(folder: str | None, what: str, key: tuple[int, int]) -> bool:
    """True if no marker folder is used, or if this is the first call for ``key`` (then the marker is created)."""
    if folder is None:
        return True
    marker = Path(folder) / f"{what}_{key[0]}_{key[1]}"
    if marker.exists():
        return False
    marker.touch()
    return True


def analytic_optimum(dim: int) -> np.ndarray:
    """Optimum ``x*`` of the analytic functions in [0, 1]^dim: spread over [0.2, 0.8] (golden-ratio sequence)."""
    golden = 0.5 * (math.sqrt(5.0) - 1.0)
    return 0.2 + 0.6 * np.mod(np.arange(1, dim + 1) * golden, 1.0)


# ---------------------------------------------------------------------------------------------------------------
# The worker side
# ---------------------------------------------------------------------------------------------------------------
_SPACE_CACHE: dict[str, Any] = {}
"""Worker-local cache of built search spaces (keyed by the spec's JSON), so a worker builds each space once."""


def _space_for(spec: EvalSpec) -> Any:
    from baselines.search_spaces import make_space

    key = json.dumps([spec.space, spec.base_params, spec.space_speed], sort_keys=True)
    space = _SPACE_CACHE.get(key)
    if space is None:
        base = None
        if spec.base_params is not None:
            from coman_run_env.params import ControllerParams

            base = ControllerParams.from_dict(spec.base_params)
        space = make_space(spec.space, base=base, speed=spec.space_speed, fidelity=spec.fidelity)
        _SPACE_CACHE.clear()
        _SPACE_CACHE[key] = space
    return space


def _simulate_task(task: EvalTask, keep_traces: bool = False) -> tuple[Any, dict[str, int]]:
    """The runs of one simulator task (``evaluate``'s report) and the ``n_runs`` / ``n_fell`` info entries."""
    from coman_run_env.simulation import evaluate

    spec = task.spec
    params = _space_for(spec).to_params(np.asarray(task.x, dtype=float))
    report = evaluate(params, speeds=spec.speeds, seeds=task.seeds, duration=spec.duration, fidelity=spec.fidelity,
                      torque_noise=spec.torque_noise, stim_noise=spec.stim_noise,
                      training_ground=spec.training_ground, random_commands=spec.random_commands,
                      keep_traces=keep_traces, **({} if spec.timestep is None else {"timestep": spec.timestep}))
    return report, {"n_runs": len(report.runs), "n_fell": int(sum(bool(r.fell) for r in report.runs))}


def _evaluate_sim(task: EvalTask) -> EvalOutcome:
    report, info = _simulate_task(task)
    return EvalOutcome(float(report.fitness), {k: float(v) for k, v in report.components.items()},
                       float(report.sim_seconds), info)


def _evaluate_survival(task: EvalTask) -> EvalOutcome:
    """The ``survival`` objective: :func:`coman_run_env.task.robustness.survival_score` of the same runs as
    ``sim`` (the paper's fitness of those runs is kept as the component ``paper_fitness``)."""
    from coman_run_env.task.robustness import mean_speed_from, run_survival_score, survival_score

    report, info = _simulate_task(task, keep_traces=True)
    per_run = [run_survival_score(r.t_end, task.spec.duration, mean_speed_from(r.trace["t"], r.trace["v"]),
                                  r.meta.get("v_ref")) for r in report.runs]
    score = survival_score(per_run)
    components = {k: v for k, v in score.items() if k != "score"}
    components["paper_fitness"] = float(report.fitness)
    return EvalOutcome(score["score"], components, float(report.sim_seconds), info)


def _evaluate_stress(task: EvalTask) -> EvalOutcome:
    """The ``stress`` objective (``coman_run_env.simulation.stress_evaluate``; not in the paper): per seed, one run at
    each constant speed of the spec and ``random_commands`` runs under stress commands (fast-changing, 1.4–1.7 m/s),
    all scored by ``coman_run_env.task.stress.stress_score``: tracking RMS, stride irregularity and the share of the
    horizon lost to falls."""
    from coman_run_env.simulation import stress_evaluate

    spec = task.spec
    params = _space_for(spec).to_params(np.asarray(task.x, dtype=float))
    score, runs = stress_evaluate(params, speeds=spec.speeds, seeds=task.seeds, duration=spec.duration,
                                  random_commands=spec.random_commands, fidelity=spec.fidelity,
                                  torque_noise=spec.torque_noise, stim_noise=spec.stim_noise,
                                  training_ground=spec.training_ground,
                                  **({} if spec.timestep is None else {"timestep": spec.timestep}))
    components = {k: v for k, v in score.items() if k != "score"}
    return EvalOutcome(score["score"], components, float(sum(r["sim_seconds"] for r in runs)),
                       {"n_runs": len(runs), "n_fell": int(sum(r["fell"] for r in runs))})


SIM_OBJECTIVES: dict[str, Any] = {"sim": _evaluate_sim, "survival": _evaluate_survival, "stress": _evaluate_stress}
"""Simulator objectives by name: ``sim`` = the paper's fitness (FITNESS.md), ``survival`` = the survival score of
``coman_run_env.task.robustness``, ``stress`` = the stress-tracking score of ``coman_run_env.task.stress`` (the last
two are not in the paper; robustness objectives)."""


def evaluate_task(task: EvalTask) -> EvalOutcome:
    """Score one task; never raises for a problem of the candidate (it returns ``info["ok"] = False`` instead).

    This is the function every backend runs; it is top-level and its argument and result are picklable.
    """
    t0 = time.perf_counter()
    try:
        objective = task.spec.objective
        if objective in SIM_OBJECTIVES:
            out = SIM_OBJECTIVES[objective](task)
        elif objective.startswith("analytic:"):
            out = AnalyticObjective.parse(objective)(task)
        else:
            raise ValueError(f"unknown objective {objective!r}")
        if not math.isfinite(out.fitness):
            raise FloatingPointError(f"non-finite fitness {out.fitness!r}")
    except Exception as exc:  # reported to the parent, which retries once and then logs a failure
        tb = traceback.format_exc(limit=6)
        return EvalOutcome(FAILURE_FITNESS, {}, 0.0, {"ok": False, "reason": f"{type(exc).__name__}: {exc}",
                                                      "traceback": tb, "pid": os.getpid(),
                                                      "wall_s": time.perf_counter() - t0})
    info = dict(out.info)
    info.update(ok=True, reason="", pid=os.getpid(), wall_s=time.perf_counter() - t0)
    return EvalOutcome(float(out.fitness), dict(out.components), float(out.sim_seconds), info)


def init_worker(spec: EvalSpec | None) -> None:
    """Worker initializer: one thread per library, and (for the simulator) a tiny warm-up evaluation.

    The warm-up loads the compiled kernels (numba ``cache=True``) and MuJoCo model before the first real task, so
    task timeouts measure simulation, not start-up. A failing warm-up is logged, not raised: the tasks will then
    fail with their own reason.
    """
    for var in _THREAD_ENV:
        os.environ.setdefault(var, "1")
    if spec is None or spec.objective not in SIM_OBJECTIVES:
        return
    try:
        from coman_run_env.params import ControllerParams
        from coman_run_env.simulation import evaluate

        evaluate(ControllerParams.paper(), speeds=(spec.speeds[0],), seeds=(0,), duration=0.02,
                 fidelity=spec.fidelity)
    except Exception:  # pragma: no cover - reported by the tasks themselves
        log.exception("simulator warm-up failed in worker %d", os.getpid())


def _ping(delay: float) -> int:
    time.sleep(delay)
    return os.getpid()


def _dask_warmup_plugin(spec: EvalSpec | None) -> Any:
    """A dask ``WorkerPlugin`` running :func:`init_worker` on every worker, also on workers that join later.

    The class is made here so that ``distributed`` is imported only when the dask backend is used (dask ships it
    to the workers with cloudpickle).
    """
    from distributed import WorkerPlugin

    class WarmupPlugin(WorkerPlugin):
        name = "coman-run-warmup"

        def __init__(self, spec: EvalSpec | None) -> None:
            self.spec = spec

        def setup(self, worker: Any) -> None:
            init_worker(self.spec)

    return WarmupPlugin(spec)


# ---------------------------------------------------------------------------------------------------------------
# Executors
# ---------------------------------------------------------------------------------------------------------------
class SerialExecutor(cf.Executor):
    """An :class:`~concurrent.futures.Executor` that runs each call at submission, in this process."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future:
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except Exception as exc:
            fut.set_exception(exc)
        return fut


def default_workers() -> int:
    """One worker per core usable by this process."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _kill_pool(executor: cf.ProcessPoolExecutor) -> None:
    """Kill the worker processes of a pool (Python < 3.14 has no public API for it) and shut it down."""
    procs = list(getattr(executor, "_processes", {}).values())
    for p in procs:
        try:
            p.kill()
        except Exception:  # pragma: no cover - already gone
            pass
    executor.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        p.join(timeout=5.0)


@dataclass
class _Slot:
    index: int
    attempts: int = 0
    failures: list[str] = field(default_factory=list)


class EvaluationPool:
    """Runs batches of :class:`EvalTask` on a serial, process-pool or dask executor, with retries and timeouts.

    Args:
        backend: ``"serial"``, ``"process"`` or ``"dask"``.
        workers: process-pool size (``None``: :func:`default_workers`); ignored by the other backends.
        spec: the run's spec, used to warm the workers (``None``: no warm-up).
        timeout_s: wall-clock limit per evaluation attempt [s], counted from submission (at most one task per
            worker slot is in flight, so that is close to its start); ``None``: no limit. Not enforced by the serial
            backend. A timed-out process-pool task kills the pool, which is rebuilt; the other tasks in flight are
            resubmitted without being charged. A timed-out dask task is cancelled (dask cannot stop a running task;
            its worker thread stays busy until the task returns).
        dask_address: scheduler address (``tcp://host:8786``) for the dask backend, unless ``dask_client`` is given.
        dask_client: an existing ``distributed.Client`` (not closed by this pool).
        mp_context: ``"spawn"`` (default) or ``"forkserver"``.
        poll_s: how often the timeout check runs while waiting [s].
        startup_timeout_s: how long the process-pool workers may take to start and warm up [s].

    The process backend sets ``OMP_NUM_THREADS``, ``MKL_NUM_THREADS``, ``OPENBLAS_NUM_THREADS`` and
    ``NUMBA_NUM_THREADS`` to 1 in this process's environment unless already set, so that the spawned workers (one
    per core) do not oversubscribe the cores. Leaving the ``with`` block through an exception kills the workers
    instead of waiting for the evaluations in flight.
    """

    def __init__(self, backend: str = "process", *, workers: int | None = None, spec: EvalSpec | None = None,
                 timeout_s: float | None = None, dask_address: str | None = None, dask_client: Any = None,
                 mp_context: str = "spawn", poll_s: float = 0.5, startup_timeout_s: float = 900.0) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend {backend!r}; known: {', '.join(BACKENDS)}")
        if mp_context not in MP_CONTEXTS:
            raise ValueError(f"mp_context must be one of {MP_CONTEXTS} (never fork), got {mp_context!r}")
        if workers is not None and workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        if timeout_s is not None and not timeout_s > 0:
            raise ValueError(f"timeout_s must be > 0, got {timeout_s}")
        self.backend = backend
        self.spec = spec
        self.timeout_s = timeout_s
        self.poll_s = poll_s
        self.startup_timeout_s = startup_timeout_s
        self.mp_context = mp_context
        self._workers = workers or default_workers()
        self._executor: cf.Executor | None = None
        self._client = dask_client
        self._own_client = False
        if backend == "dask":
            if self._client is None:
                if not dask_address:
                    raise ValueError("the dask backend needs dask_address or dask_client")
                from distributed import Client

                self._client = Client(dask_address)
                self._own_client = True
            self._client.register_plugin(_dask_warmup_plugin(spec), name="coman-run-warmup")
        self._start()

    # -- lifecycle --------------------------------------------------------------------------------------------
    def _start(self) -> None:
        if self.backend == "serial":
            init_worker(self.spec)
            self._executor = SerialExecutor()
        elif self.backend == "process":
            for var in _THREAD_ENV:  # inherited by the spawned workers before they import anything
                os.environ.setdefault(var, "1")
            ctx = multiprocessing.get_context(self.mp_context)
            ex = cf.ProcessPoolExecutor(max_workers=self._workers, mp_context=ctx, initializer=init_worker,
                                        initargs=(self.spec,))
            # start every worker and let its initializer finish before the first timed task
            try:
                pids = [f.result(timeout=self.startup_timeout_s)
                        for f in [ex.submit(_ping, 0.2) for _ in range(self._workers)]]
            except (cf.TimeoutError, BrokenProcessPool) as e:
                _kill_pool(ex)
                raise RuntimeError(f"process pool workers did not start within {self.startup_timeout_s:g} s "
                                   f"({type(e).__name__})") from e
            log.debug("process pool up: %d workers (%s)", len(set(pids)), self.mp_context)
            self._executor = ex
        else:
            self._executor = self._client.get_executor(pure=False)

    def _restart(self) -> None:
        if isinstance(self._executor, cf.ProcessPoolExecutor):
            _kill_pool(self._executor)
        self._start()

    def close(self, kill: bool = False) -> None:
        """Shut the executor down (and the dask client if this pool opened it); ``kill``: do not wait for the
        evaluations in flight (process backend: the workers are killed)."""
        if self._executor is not None:
            if isinstance(self._executor, cf.ProcessPoolExecutor):
                if kill:
                    _kill_pool(self._executor)
                else:
                    self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None
        if self._own_client and self._client is not None:
            self._client.close()
            self._client = None

    def __enter__(self) -> EvaluationPool:
        return self

    def __exit__(self, exc_type: Any, *exc: Any) -> None:
        self.close(kill=exc_type is not None)

    @property
    def n_slots(self) -> int:
        """How many tasks run at once."""
        if self.backend == "serial":
            return 1
        if self.backend == "process":
            return self._workers
        return max(1, int(sum(self._client.nthreads().values())))

    @property
    def description(self) -> str:
        if self.backend == "dask":
            return f"dask ({self.n_slots} threads at {self._client.scheduler.address})"
        if self.backend == "process":
            return f"process pool ({self._workers} workers, {self.mp_context})"
        return "serial"

    # -- running a batch --------------------------------------------------------------------------------------
    def run(self, tasks: Sequence[EvalTask],
            on_result: Callable[[EvalTask, EvalOutcome], None] | None = None) -> list[EvalOutcome]:
        """Evaluate ``tasks``; return their outcomes in task order (failures included, never missing).

        ``on_result(task, outcome)`` is called in the calling thread for each final outcome as it arrives.
        """
        assert self._executor is not None, "pool is closed"
        slots = [_Slot(i) for i in range(len(tasks))]
        results: list[EvalOutcome | None] = [None] * len(tasks)
        pending: deque[_Slot] = deque(slots)
        quarantine: deque[_Slot] = deque()
        inflight: dict[cf.Future, tuple[_Slot, float]] = {}

        def finish(slot: _Slot, outcome: EvalOutcome) -> None:
            results[slot.index] = outcome
            if on_result is not None:
                on_result(tasks[slot.index], outcome)

        def charge(slot: _Slot, reason: str, retry_queue: deque[_Slot]) -> None:
            slot.attempts += 1
            slot.failures.append(reason)
            key = tasks[slot.index].key
            if slot.attempts >= MAX_ATTEMPTS:
                log.warning("evaluation %s failed %d times, scored as failure (fitness %g): %s", key,
                            slot.attempts, FAILURE_FITNESS, reason)
                finish(slot, failure_outcome(reason, slot.attempts, slot.failures))
            else:
                log.warning("evaluation %s failed (attempt %d), retrying: %s", key, slot.attempts, reason)
                retry_queue.append(slot)

        n_slots = self.n_slots

        def submit(slot: _Slot) -> None:
            fut = self._executor.submit(evaluate_task, tasks[slot.index])
            inflight[fut] = (slot, time.monotonic())

        while pending or quarantine or inflight:
            if quarantine:
                if not inflight:
                    submit(quarantine.popleft())
            else:
                while pending and len(inflight) < n_slots:
                    submit(pending.popleft())
            done, _ = cf.wait(list(inflight), timeout=self.poll_s, return_when=cf.FIRST_COMPLETED)
            broken = False
            for fut in done:
                if isinstance(fut.exception() if not fut.cancelled() else None, BrokenProcessPool):
                    broken = True  # handled below with every other task of the pool
                    continue
                slot, _t0 = inflight.pop(fut)
                self._settle(fut, slot, finish, charge, pending)
            if broken:
                victims = []
                for fut, (slot, _t0) in list(inflight.items()):
                    if fut.done() and not fut.cancelled() and fut.exception() is None:
                        self._settle(fut, slot, finish, charge, pending)  # finished before the pool broke
                    else:
                        victims.append(slot)
                inflight.clear()
                queue = quarantine if len(victims) > 1 else pending
                for slot in sorted(victims, key=lambda s: s.index):
                    charge(slot, "worker process died", queue)
                log.warning("process pool broken (%d task(s) in flight); restarting it", len(victims))
                self._restart()
                continue
            if self.timeout_s is not None and self.backend != "serial":
                now = time.monotonic()
                late = [(f, s) for f, (s, t0) in inflight.items() if now - t0 > self.timeout_s]
                if late:
                    reason = f"timeout after {self.timeout_s:g} s"
                    if self.backend == "process":
                        late_ids = {id(s) for _, s in late}
                        others = sorted((s for s, _ in inflight.values() if id(s) not in late_ids),
                                        key=lambda s: s.index)
                        inflight.clear()
                        for _, slot in late:
                            charge(slot, reason, pending)
                        pending.extendleft(reversed(others))  # innocent: resubmitted, not charged
                        log.warning("killing the process pool to stop %d timed-out task(s)", len(late))
                        self._restart()
                    else:
                        for fut, slot in late:
                            inflight.pop(fut)
                            fut.cancel()
                            charge(slot, reason, pending)
        assert all(r is not None for r in results)
        return results  # type: ignore[return-value]

    @staticmethod
    def _settle(fut: cf.Future, slot: _Slot, finish: Callable, charge: Callable, retry_queue: deque) -> None:
        """Turn a finished future into a final outcome or a charged attempt."""
        if fut.cancelled():
            charge(slot, "cancelled", retry_queue)
            return
        exc = fut.exception()
        if exc is not None:
            charge(slot, f"{type(exc).__name__}: {exc}", retry_queue)
            return
        out: EvalOutcome = fut.result()
        if out.ok:
            info = dict(out.info)
            info.update(attempts=slot.attempts + 1, failures=list(slot.failures))
            finish(slot, out._replace(info=info))
        else:
            charge(slot, str(out.info.get("reason", "failed")), retry_queue)
