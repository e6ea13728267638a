"""The optimisation loop: ask a generation, evaluate it on a pool, tell it, log it, checkpoint it; resumable.

:func:`run_optimization` works in the unit cube [0, 1]^n of a search space and MAXIMISES the fitness. One generation:

1. ``ask`` a full population from the back-end (:mod:`baselines.optim.backends`; PSO: the swarm; CMA-ES: λ samples),
   in a fixed order;
2. evaluate it through an :class:`~baselines.optim.pool.EvaluationPool`; evaluation ``i`` of generation ``g`` runs
   with seeds derived from (run seed, g, i) (:func:`eval_seeds`), so its result does not depend on which worker ran
   it, when, or whether it was retried or re-run after a resume; results arrive in any order;
3. ``tell`` the results in ask order, update the best so far (with its full fitness components), log the generation
   (:mod:`baselines.optim.logs`: CSV, TensorBoard, progress bar), and write the checkpoint atomically
   (:mod:`baselines.optim.checkpoint`). With the same seed a resumed run reaches exactly the same final result as an
   uninterrupted one.

Budgets (:class:`Budget`) count evaluations and simulated seconds; they are checked before each generation, so a run
may exceed them by less than one generation.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from baselines.optim.backends import (
    ALGORITHMS,
    CMA_DEFAULTS,
    PSO_REPOSITORY,
    Backend,
    PSOConstants,
    default_popsize,
    make_backend,
)
from baselines.optim.checkpoint import (
    CHECKPOINT_NAME,
    JOURNAL_NAME,
    Journal,
    atomic_write_text,
    load_checkpoint,
    save_checkpoint,
)
from baselines.optim.logs import CSV_NAME, TENSORBOARD_DIR, CsvLog, import_summary_writer, log_tensorboard
from baselines.optim.pool import EvaluationPool
from baselines.optim.tasks import EvalOutcome, EvalSpec, EvalTask
from coman_run_env.validation import check_choice

log = logging.getLogger(__name__)

SUMMARY_NAME = "summary.json"


def eval_seeds(run_seed: int, generation: int, index: int, k: int) -> tuple[int, ...]:
    """The ``k`` run seeds of evaluation ``index`` of ``generation``: a function of (run seed, generation, index)."""
    ss = np.random.SeedSequence(entropy=int(run_seed), spawn_key=(int(generation), int(index)))
    return tuple(int(s) for s in ss.generate_state(k, dtype=np.uint32))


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
            coordinate); see ``SearchSpace.natural_steps``.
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
        check_choice("algorithm", self.algo, ALGORITHMS)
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
    names = list(config.names) if config.names is not None else [str(i) for i in range(config.dim)]
    csv_log = CsvLog(out / CSV_NAME, names, physical)
    journal = Journal(out / JOURNAL_NAME)
    state = _open_run(config, spec, out, resume, csv_log, journal, save_best)
    writer = None
    if tensorboard:
        SummaryWriter = import_summary_writer()
        writer = SummaryWriter(logdir=str(out / TENSORBOARD_DIR), purge_step=state.generation, flush_secs=10)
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
    _write_summary(out / SUMMARY_NAME, state, pool)
    return state


def _open_run(config: OptimizerConfig, spec: EvalSpec, out: Path, resume: bool, csv_log: CsvLog, journal: Journal,
              save_best: SaveBest) -> RunState:
    """The state to continue from: the checkpoint's (``resume``; its settings must match) or a fresh one."""
    ckpt_path = out / CHECKPOINT_NAME
    spec_id = spec.identity()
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
        return state
    x0 = None if config.x0 is None else np.asarray(config.x0, dtype=float)
    backend = make_backend(config.algo, config.dim, config.population, config.seed, x0=x0,
                           sigma0=config.sigma0, pso=config.pso, stds=config.sigma_stds)
    with contextlib.suppress(FileNotFoundError):
        os.remove(out / CSV_NAME)
    journal.clear()
    return RunState(config=config, spec=spec_id, backend=backend)


def _write_summary(path: Path, state: RunState, pool: EvaluationPool) -> None:
    """``summary.json``: how the run stopped, its totals, the best, its settings and its per-generation history."""
    summary = {"stop_reason": state.stop_reason, "generations": state.generation, "n_evals": state.n_evals,
               "sim_seconds": state.sim_seconds, "wall_seconds": state.wall_seconds,
               "best": None if state.best is None else state.best.to_json(), "config": state.config.identity(),
               "spec": state.spec, "pool": pool.description,
               "history": [dict(dataclasses.asdict(h), evals_per_s=h.evals_per_s, sim_s_per_s=h.sim_s_per_s)
                           for h in state.history]}
    atomic_write_text(path, json.dumps(summary, indent=2, default=str) + "\n")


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
        log_tensorboard(writer, stats, state)
    bar.set_description(f"{cfg.algo} gen {state.generation}")
    bar.set_postfix(best=f"{state.best.fitness:.4g}", refresh=False)
    log.info("gen %d: best %.4g mean %.4g worst %.4g | best so far %.4g | %d failed | %.2f eval/s, %.2f sim-s/s",
             g, stats.best, stats.mean, stats.worst, stats.best_so_far, stats.n_failed, stats.evals_per_s,
             stats.sim_s_per_s)
    if improved:
        save_best(state.best, state, False)
