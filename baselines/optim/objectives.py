"""The functions that score an :class:`~baselines.optim.tasks.EvalTask`, run by every pool backend.

Objectives: ``"sim"`` scores the point with :func:`coman_run_env.evaluation.evaluate` after mapping it to a
``ControllerParams`` through the named search space; ``"survival"`` scores the same runs with the survival score of
:mod:`coman_run_env.task.robustness` instead of the paper's fitness; ``"stress"`` with the stress-tracking score of
:mod:`coman_run_env.task.stress`. ``"analytic:<name>[;opt=value...]"`` scores it with a cheap analytic function of
the unit vector (:class:`~baselines.optim.analytic.AnalyticObjective`).
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
import traceback
from typing import Any

import numpy as np

from baselines.optim.analytic import AnalyticObjective
from baselines.optim.tasks import FAILURE_FITNESS, EvalOutcome, EvalSpec, EvalTask

log = logging.getLogger(__name__)

THREAD_ENV = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS")
"""Thread-pool variables set to 1 in every worker (one worker per core)."""

_SPACE_CACHE: dict[str, Any] = {}
"""Worker-local cache of built search spaces (keyed by the spec's JSON), so a worker builds each space once."""


def _space_for(spec: EvalSpec) -> Any:
    from baselines.optim.spaces import make_space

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
    from coman_run_env.evaluation import evaluate

    spec = task.spec
    params = _space_for(spec).to_params(np.asarray(task.x, dtype=float))
    report = evaluate(params, speeds=spec.speeds, seeds=task.seeds, duration=spec.duration, fidelity=spec.fidelity,
                      torque_noise=spec.torque_noise, stim_noise=spec.stim_noise,
                      training_ground=spec.training_ground, random_commands=spec.random_commands,
                      keep_traces=keep_traces, **spec.physics_kwargs())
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
    """The ``stress`` objective (``coman_run_env.evaluation.stress_evaluate``; not in the paper): per seed, one run at
    each constant speed of the spec and ``random_commands`` runs under stress commands (fast-changing, 1.4–1.7 m/s),
    all scored by ``coman_run_env.task.stress.stress_score``: tracking RMS, stride irregularity and the share of the
    horizon lost to falls."""
    from coman_run_env.evaluation import stress_evaluate

    spec = task.spec
    params = _space_for(spec).to_params(np.asarray(task.x, dtype=float))
    score, runs = stress_evaluate(params, speeds=spec.speeds, seeds=task.seeds, duration=spec.duration,
                                  random_commands=spec.random_commands, fidelity=spec.fidelity,
                                  torque_noise=spec.torque_noise, stim_noise=spec.stim_noise,
                                  training_ground=spec.training_ground,
                                  **spec.physics_kwargs())
    components = {k: v for k, v in score.items() if k != "score"}
    return EvalOutcome(score["score"], components, float(sum(r["sim_seconds"] for r in runs)),
                       {"n_runs": len(runs), "n_fell": int(sum(r["fell"] for r in runs))})


SIM_OBJECTIVES: dict[str, Any] = {"sim": _evaluate_sim, "survival": _evaluate_survival, "stress": _evaluate_stress}
"""Simulator objectives by name: ``sim`` = the paper's fitness (docs/fitness.md), ``survival`` = the survival score of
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
    for var in THREAD_ENV:
        os.environ.setdefault(var, "1")
    if spec is None or spec.objective not in SIM_OBJECTIVES:
        return
    try:
        from coman_run_env.evaluation import evaluate
        from coman_run_env.params import ControllerParams

        evaluate(ControllerParams.paper(), speeds=(spec.speeds[0],), seeds=(0,), duration=0.02,
                 fidelity=spec.fidelity)
    except Exception:  # pragma: no cover - reported by the tasks themselves
        log.exception("simulator warm-up failed in worker %d", os.getpid())
