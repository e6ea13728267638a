"""Where evaluations run: a serial, local process-pool or dask executor behind :class:`EvaluationPool`, with retries
and timeouts; :func:`run_jobs` runs any picklable function over a list of jobs on the same machinery (the eval
commands use it).

* ``"serial"``: in this process (debugging, tiny runs; no timeouts).
* ``"process"`` (default): a local :class:`~concurrent.futures.ProcessPoolExecutor`, one worker per core, started with
  the ``"spawn"`` (or ``"forkserver"``) method -- never ``fork``, since MuJoCo/numba state must not be forked mid-use.
  Each worker runs :func:`~baselines.optim.objectives.init_worker` once, which imports the simulator and runs a tiny
  evaluation so that the numba kernels are loaded (from the on-disk cache) before the first real task arrives.
* ``"dask"``: a ``dask.distributed`` cluster via ``Client(address).get_executor(pure=False)``; a worker plugin warms
  every worker the same way. Workers should be processes with one thread each
  (``dask worker ADDRESS --nworkers N --nthreads 1``).

The pool keeps at most one call in flight per worker slot, gathers results as they complete
(:func:`concurrent.futures.wait` with ``FIRST_COMPLETED``) and returns them in submission order. A call whose worker
crashes, that exceeds its wall-clock timeout, or that raises (or, for an evaluation, returns a failed outcome) is
retried once; a second failure is final (an evaluation is then scored :data:`~baselines.optim.tasks.FAILURE_FITNESS`
with the reason, a job becomes a :class:`JobFailure`), and every failed attempt is logged at WARNING level --
nothing is silently lost. When a process-pool worker dies, the pool cannot tell which of the calls in flight killed
it, so every call in flight is charged one attempt and the retries then run one at a time ("quarantine"), where a
crash is unambiguous.
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import multiprocessing
import os
import time
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from baselines.optim.objectives import THREAD_ENV, evaluate_task, init_worker
from baselines.optim.tasks import FAILURE_FITNESS, EvalOutcome, EvalSpec, EvalTask, failure_outcome
from coman_run_env.validation import check_choice

log = logging.getLogger(__name__)

BACKENDS: tuple[str, ...] = ("serial", "process", "dask")
MP_CONTEXTS: tuple[str, ...] = ("spawn", "forkserver")
MAX_ATTEMPTS = 2
"""One try plus one retry."""


class JobFailure(NamedTuple):
    """The result of a job of :func:`run_jobs` that failed :data:`MAX_ATTEMPTS` times."""

    reason: str
    attempts: int
    failures: list[str]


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


@dataclass(frozen=True)
class _Policy:
    """How a batch judges an attempt and makes the final result of a call.

    ``check(value)``: the failure reason of a returned value, or None if it is a success; ``accept(value, slot)``:
    the final result of a success; ``give_up(reason, slot)``: the final result after the last failed attempt;
    ``name(item)``: how the logs name a call.
    """

    check: Callable[[Any], str | None]
    accept: Callable[[Any, _Slot], Any]
    give_up: Callable[[str, _Slot], Any]
    name: Callable[[Any], Any]


def _task_accept(out: EvalOutcome, slot: _Slot) -> EvalOutcome:
    info = dict(out.info)
    info.update(attempts=slot.attempts + 1, failures=list(slot.failures))
    return out._replace(info=info)


TASK_POLICY = _Policy(check=lambda out: None if out.ok else str(out.info.get("reason", "failed")),
                      accept=_task_accept,
                      give_up=lambda reason, slot: failure_outcome(reason, slot.attempts, slot.failures),
                      name=lambda task: task.key)
JOB_POLICY = _Policy(check=lambda value: None, accept=lambda value, slot: value,
                     give_up=lambda reason, slot: JobFailure(reason, slot.attempts, list(slot.failures)),
                     name=lambda job: job)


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
        check_choice("backend", backend, BACKENDS)
        check_choice("mp_context", mp_context, MP_CONTEXTS)  # never fork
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
            for var in THREAD_ENV:  # inherited by the spawned workers before they import anything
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
        return self._run_batch(evaluate_task, tasks, TASK_POLICY, on_result)

    def map(self, fn: Callable[[Any], Any], jobs: Sequence[Any],
            on_result: Callable[[Any, Any], None] | None = None) -> list[Any]:
        """``[fn(job) for job in jobs]`` on the pool's workers, in job order; a job that failed twice (raised, its
        worker died, or it timed out) gives a :class:`JobFailure`. ``fn`` must be picklable (top-level).

        ``on_result(job, result)`` is called in the calling thread for each final result as it arrives.
        """
        return self._run_batch(fn, jobs, JOB_POLICY, on_result)

    def _run_batch(self, fn: Callable[[Any], Any], items: Sequence[Any], policy: _Policy,
                   on_result: Callable[[Any, Any], None] | None) -> list[Any]:
        assert self._executor is not None, "pool is closed"
        batch = _Batch(self, fn, items, policy, on_result)
        while batch.busy:
            batch.submit_ready(self.n_slots)
            done, _ = cf.wait(list(batch.inflight), timeout=self.poll_s, return_when=cf.FIRST_COMPLETED)
            if batch.settle(done):
                self._restart()
                continue
            if self.timeout_s is not None and self.backend != "serial" and batch.expire(self.timeout_s):
                self._restart()
        return batch.results()


class _Batch:
    """The bookkeeping of one :meth:`EvaluationPool._run_batch`: queues, calls in flight, attempts, results."""

    def __init__(self, pool: EvaluationPool, fn: Callable[[Any], Any], items: Sequence[Any], policy: _Policy,
                 on_result: Callable[[Any, Any], None] | None) -> None:
        self.pool, self.fn, self.items, self.policy, self.on_result = pool, fn, items, policy, on_result
        self._results: list[Any] = [None] * len(items)
        self._done = [False] * len(items)
        self.pending: deque[_Slot] = deque(_Slot(i) for i in range(len(items)))
        self.quarantine: deque[_Slot] = deque()
        self.inflight: dict[cf.Future, tuple[_Slot, float]] = {}

    @property
    def busy(self) -> bool:
        return bool(self.pending or self.quarantine or self.inflight)

    def results(self) -> list[Any]:
        assert all(self._done)
        return self._results

    def _submit(self, slot: _Slot) -> None:
        fut = self.pool._executor.submit(self.fn, self.items[slot.index])
        self.inflight[fut] = (slot, time.monotonic())

    def submit_ready(self, n_slots: int) -> None:
        """Fill the free worker slots (one call at a time while a quarantine is being worked off)."""
        if self.quarantine:
            if not self.inflight:
                self._submit(self.quarantine.popleft())
            return
        while self.pending and len(self.inflight) < n_slots:
            self._submit(self.pending.popleft())

    def _finish(self, slot: _Slot, result: Any) -> None:
        self._results[slot.index] = result
        self._done[slot.index] = True
        if self.on_result is not None:
            self.on_result(self.items[slot.index], result)

    def _charge(self, slot: _Slot, reason: str, retry_queue: deque[_Slot]) -> None:
        slot.attempts += 1
        slot.failures.append(reason)
        name = self.policy.name(self.items[slot.index])
        if slot.attempts >= MAX_ATTEMPTS:
            log.warning("call %s failed %d times, given up (evaluations score %g): %s", name, slot.attempts,
                        FAILURE_FITNESS, reason)
            self._finish(slot, self.policy.give_up(reason, slot))
        else:
            log.warning("call %s failed (attempt %d), retrying: %s", name, slot.attempts, reason)
            retry_queue.append(slot)

    def _settle_one(self, fut: cf.Future, slot: _Slot) -> None:
        """Turn a finished future into a final result or a charged attempt."""
        if fut.cancelled():
            self._charge(slot, "cancelled", self.pending)
            return
        exc = fut.exception()
        if exc is not None:
            self._charge(slot, f"{type(exc).__name__}: {exc}", self.pending)
            return
        value = fut.result()
        reason = self.policy.check(value)
        if reason is None:
            self._finish(slot, self.policy.accept(value, slot))
        else:
            self._charge(slot, reason, self.pending)

    def settle(self, done: set[cf.Future]) -> bool:
        """Settle the finished calls; True if the process pool broke (every call in flight charged; restart it)."""
        broken = False
        for fut in done:
            if isinstance(fut.exception() if not fut.cancelled() else None, BrokenProcessPool):
                broken = True  # handled below with every other call of the pool
                continue
            slot, _t0 = self.inflight.pop(fut)
            self._settle_one(fut, slot)
        if not broken:
            return False
        victims = []
        for fut, (slot, _t0) in list(self.inflight.items()):
            if fut.done() and not fut.cancelled() and fut.exception() is None:
                self._settle_one(fut, slot)  # finished before the pool broke
            else:
                victims.append(slot)
        self.inflight.clear()
        queue = self.quarantine if len(victims) > 1 else self.pending
        for slot in sorted(victims, key=lambda s: s.index):
            self._charge(slot, "worker process died", queue)
        log.warning("process pool broken (%d call(s) in flight); restarting it", len(victims))
        return True

    def expire(self, timeout_s: float) -> bool:
        """Charge the calls in flight for longer than ``timeout_s``; True if the process pool must be restarted
        (the other calls in flight are then resubmitted without being charged)."""
        now = time.monotonic()
        late = [(f, s) for f, (s, t0) in self.inflight.items() if now - t0 > timeout_s]
        if not late:
            return False
        reason = f"timeout after {timeout_s:g} s"
        if self.pool.backend == "process":
            late_ids = {id(s) for _, s in late}
            others = sorted((s for s, _ in self.inflight.values() if id(s) not in late_ids), key=lambda s: s.index)
            self.inflight.clear()
            for _, slot in late:
                self._charge(slot, reason, self.pending)
            self.pending.extendleft(reversed(others))  # innocent: resubmitted, not charged
            log.warning("killing the process pool to stop %d timed-out call(s)", len(late))
            return True
        for fut, slot in late:
            self.inflight.pop(fut)
            fut.cancel()
            self._charge(slot, reason, self.pending)
        return False


def run_jobs(fn: Callable[[Any], Any], jobs: Sequence[Any], workers: int,
             on_result: Callable[[Any, Any], None] | None = None,
             on_failure: Callable[[Any, str], None] | None = None, timeout_s: float | None = None) -> list[Any]:
    """Run ``fn`` (top-level, picklable) on every job, ``workers`` local processes (0: in this process), and return
    the results in job order, a :class:`JobFailure` for a job that failed twice.

    As each job finishes, ``on_result(job, result)`` or ``on_failure(job, reason)`` is called in this process
    (progress lines, partial saves), so a crash of the caller loses at most the jobs in flight.
    """
    if workers < 0:
        raise ValueError(f"workers must be >= 0, got {workers}")

    def settled(job: Any, result: Any) -> None:
        if isinstance(result, JobFailure):
            if on_failure is not None:
                on_failure(job, result.reason)
        elif on_result is not None:
            on_result(job, result)

    backend = "serial" if workers == 0 else "process"
    with EvaluationPool(backend, workers=workers or None, timeout_s=timeout_s) as pool:
        return pool.map(fn, jobs, on_result=settled)
