"""Evaluation pool: backends agree, failures are retried once then scored, nothing is lost; dask matches the pool."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.optim.analytic import AnalyticObjective, analytic_optimum
from baselines.optim.loop import Budget, OptimizerConfig, run_optimization
from baselines.optim.objectives import evaluate_task
from baselines.optim.pool import EvaluationPool
from baselines.optim.tasks import FAILURE_FITNESS, EvalSpec, EvalTask


def tasks_for(objective: str, n: int = 6, dim: int = 3, generation: int = 0) -> list[EvalTask]:
    spec = EvalSpec(objective=objective, duration=1.5, speeds=(1.3, 1.5))
    rng = np.random.default_rng(0)
    return [EvalTask(generation, i, tuple(rng.uniform(size=dim)), (i, i + 100), spec) for i in range(n)]


def expected_sphere(task: EvalTask) -> float:
    x = np.asarray(task.x)
    return x.size - float(np.sum((x - analytic_optimum(x.size)) ** 2))


def test_analytic_task_scores_the_sphere_and_reports_nominal_simulated_time():
    t = tasks_for("analytic:sphere", n=1)[0]
    out = evaluate_task(t)
    assert out.ok and out.fitness == pytest.approx(expected_sphere(t), abs=1e-15)
    assert out.sim_seconds == 1.5 * 2 * 2
    assert set(out.components) == {"value", "sq_distance"}


def test_noisy_objective_depends_on_the_task_seeds_only():
    a, b = tasks_for("analytic:noisy_sphere", n=2)
    same = EvalTask(5, 9, a.x, a.seeds, a.spec)
    assert evaluate_task(a).fitness == evaluate_task(same).fitness
    assert evaluate_task(a).fitness != evaluate_task(EvalTask(0, 0, a.x, b.seeds, a.spec)).fitness


def test_process_pool_returns_the_serial_results_in_task_order():
    tasks = tasks_for("analytic:sphere;delay=0.02", n=7)
    with EvaluationPool("serial") as pool:
        serial = pool.run(tasks)
    seen = []
    with EvaluationPool("process", workers=2, spec=tasks[0].spec) as pool:
        parallel = pool.run(tasks, on_result=lambda t, o: seen.append(t.index))
    assert [o.fitness for o in parallel] == [o.fitness for o in serial] == [expected_sphere(t) for t in tasks]
    assert sorted(seen) == list(range(7))
    assert len({o.info["pid"] for o in parallel}) == 2


def test_worker_crash_is_retried_once_and_then_succeeds(tmp_path):
    tasks = tasks_for(f"analytic:sphere;crash=0.2;crash_dir={tmp_path}", n=4)
    with EvaluationPool("process", workers=2, spec=tasks[0].spec) as pool:
        outs = pool.run(tasks)
    assert all(o.ok for o in outs)
    assert outs[2].info["attempts"] == 2 and outs[2].info["failures"] == ["worker process died"]
    assert [o.fitness for o in outs] == [expected_sphere(t) for t in tasks]


def test_task_that_always_crashes_is_scored_as_failure_and_the_others_survive():
    tasks = tasks_for("analytic:sphere;delay=0.05;crash=0.1", n=5)
    with EvaluationPool("process", workers=2, spec=tasks[0].spec) as pool:
        outs = pool.run(tasks)
    assert not outs[1].ok and outs[1].fitness == FAILURE_FITNESS and outs[1].info["attempts"] == 2
    assert outs[1].info["reason"] == "worker process died"
    for i in (0, 2, 3, 4):  # a task in flight beside the crash is retried alone and keeps its result
        assert outs[i].ok and outs[i].fitness == expected_sphere(tasks[i])


def test_hanging_task_times_out_twice_and_the_others_finish():
    tasks = tasks_for("analytic:sphere;hang=0.0", n=3)
    with EvaluationPool("process", workers=2, spec=tasks[0].spec, timeout_s=1.0, poll_s=0.05) as pool:
        outs = pool.run(tasks)
    assert not outs[0].ok and "timeout" in outs[0].info["reason"] and outs[0].info["attempts"] == 2
    assert all(o.ok for o in outs[1:])


def test_exception_in_the_objective_is_retried_then_reported_with_its_reason():
    tasks = tasks_for("analytic:sphere;raise=0.1", n=2)
    with EvaluationPool("serial") as pool:
        outs = pool.run(tasks)
    assert outs[0].ok
    assert not outs[1].ok and outs[1].info["attempts"] == 2 and "told to raise" in outs[1].info["reason"]
    assert len(outs[1].info["failures"]) == 2


def test_fork_is_refused_and_bad_arguments_are_errors():
    with pytest.raises(ValueError, match="unknown mp_context 'fork'"):
        EvaluationPool("process", workers=1, mp_context="fork")
    with pytest.raises(ValueError):
        EvaluationPool("threads")
    with pytest.raises(ValueError):
        EvaluationPool("dask")
    with pytest.raises(ValueError):
        AnalyticObjective.parse("analytic:nope")
    with pytest.raises(ValueError):
        AnalyticObjective.parse("analytic:sphere;volume=11")


def test_unknown_objective_is_a_failed_evaluation_not_an_exception():
    t = EvalTask(0, 0, (0.5,), (0,), EvalSpec(objective="astrology"))
    out = evaluate_task(t)
    assert not out.ok and "unknown objective" in out.info["reason"]


def _small_run(pool: EvaluationPool, out, algo: str):
    spec = EvalSpec(objective="analytic:noisy_sphere", duration=1.0)
    cfg = OptimizerConfig(algo=algo, dim=4, seed=11, popsize=6)
    return run_optimization(cfg, spec, pool, out, Budget(evals=24), progress=False, tensorboard=False)


def test_dask_local_cluster_gives_the_process_pool_results(tmp_path):
    distributed = pytest.importorskip("distributed")
    spec = EvalSpec(objective="analytic:noisy_sphere", duration=1.0)
    with EvaluationPool("process", workers=2, spec=spec) as pool:
        ref = {a: _small_run(pool, tmp_path / f"pool_{a}", a) for a in ("pso", "cma")}
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        with EvaluationPool("dask", dask_client=client, spec=spec) as pool:
            assert pool.n_slots == 2
            got = {a: _small_run(pool, tmp_path / f"dask_{a}", a) for a in ("pso", "cma")}
    for a in ("pso", "cma"):
        assert [r.fitness for r in got[a].records] == [r.fitness for r in ref[a].records]
        assert [tuple(r.x) for r in got[a].records] == [tuple(r.x) for r in ref[a].records]
        assert got[a].best.fitness == ref[a].best.fitness


def test_random_commands_count_in_the_nominal_budget_and_the_identity():
    plain = EvalSpec(speeds=(1.3, 1.5), duration=10.0)
    mixed = EvalSpec(speeds=(1.3, 1.5), duration=10.0, random_commands=2)
    assert plain.nominal_sim_seconds(3) == pytest.approx(60.0)
    assert mixed.nominal_sim_seconds(3) == pytest.approx(120.0)
    assert plain.identity()["random_commands"] == 0
    assert mixed.identity()["random_commands"] == 2 and mixed.identity() != plain.identity()


def test_a_physics_step_reaches_the_runs_and_the_identity(monkeypatch):
    """``EvalSpec.timestep`` reaches ``evaluate`` and the identity; without it the profile's step is used."""
    import coman_run_env.evaluation as sim_mod
    from baselines.optim import objectives

    seen = []
    real = sim_mod.evaluate

    def spy(*args, **kwargs):
        seen.append(kwargs.get("timestep"))
        return real(*args, **kwargs)

    monkeypatch.setattr(sim_mod, "evaluate", spy)
    plain = EvalSpec(space="reduced", space_speed=1.5, speeds=(1.5,), duration=0.05)
    coarse = EvalSpec(space="reduced", space_speed=1.5, speeds=(1.5,), duration=0.05, timestep=1.25e-4)
    assert plain.identity()["timestep"] is None and coarse.identity()["timestep"] == 1.25e-4
    x = tuple([0.5] * 11)
    for spec in (plain, coarse):
        objectives._simulate_task(EvalTask(0, 0, x, (1,), spec))
    assert seen == [None, 1.25e-4]


def test_derive_seed_is_the_first_word_of_the_seed_sequence_of_seed_and_index():
    import numpy as np

    from coman_run_env.seeding import derive_seed

    for seed, index in ((0, 0), (7, 3), (123456, 41)):
        assert derive_seed(seed, index) == int(np.random.SeedSequence([seed, index]).generate_state(1)[0])


def test_check_choice_names_the_value_and_the_choices():
    from coman_run_env.validation import check_choice

    check_choice("backend", "serial", ("serial", "process"))
    with pytest.raises(ValueError, match=r"unknown backend 'threads'; expected one of \('serial', 'process'\)"):
        check_choice("backend", "threads", ("serial", "process"))
