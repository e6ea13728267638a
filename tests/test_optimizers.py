"""The ask/tell loop: both algorithms on an analytic objective, RNG round-trips, checkpoints and exact resume."""

from __future__ import annotations

import csv
import json
import os
import pickle
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from baselines.optim.analytic import analytic_optimum
from baselines.optim.backends import PSO_REPOSITORY, make_backend
from baselines.optim.checkpoint import CHECKPOINT_NAME, JOURNAL_NAME, load_checkpoint
from baselines.optim.logs import CSV_NAME
from baselines.optim.loop import Budget, OptimizerConfig, ResumeMismatch, eval_seeds, run_optimization
from baselines.optim.pool import EvaluationPool
from baselines.optim.tasks import EvalSpec

ROOT = Path(__file__).resolve().parents[1]
SPHERE = EvalSpec(objective="analytic:sphere", duration=1.0)


def run(tmp: Path, algo: str, budget: int, *, seed: int = 0, dim: int = 5, popsize: int | None = None,
        spec: EvalSpec = SPHERE, resume: bool = False, x0=None, sim_budget: float | None = None):
    cfg = OptimizerConfig(algo=algo, dim=dim, seed=seed, popsize=popsize, x0=x0)
    with EvaluationPool("serial", spec=spec) as pool:
        return run_optimization(cfg, spec, pool, tmp, Budget(evals=budget, sim_seconds=sim_budget), resume=resume,
                                progress=False, tensorboard=False)


def fitness_table(state) -> list[tuple]:
    return [(r.generation, r.index, r.fitness, tuple(r.x), r.seeds) for r in state.records]


# --- both algorithms find the optimum -------------------------------------------------------------------------------
def test_cma_finds_the_sphere_optimum(tmp_path):
    state = run(tmp_path, "cma", 1500, seed=1)
    assert np.max(np.abs(state.best.x - analytic_optimum(5))) < 1e-3
    assert state.best.fitness == pytest.approx(5.0, abs=1e-5)


def test_pso_finds_the_sphere_optimum(tmp_path):
    state = run(tmp_path, "pso", 1200, seed=1, popsize=20)
    assert np.max(np.abs(state.best.x - analytic_optimum(5))) < 2e-2
    assert state.best.fitness == pytest.approx(5.0, abs=1e-3)


def test_best_so_far_is_the_maximum_over_all_evaluations_with_its_components(tmp_path):
    state = run(tmp_path, "pso", 60, popsize=10)
    top = max(state.records, key=lambda r: r.fitness)
    assert state.best.fitness == top.fitness == max(r.fitness for r in state.records)
    assert state.best.components == top.components and state.best.components["value"] == top.fitness
    np.testing.assert_array_equal(state.best.x, top.x)


def test_pso_uses_the_repository_constants_by_default():
    b = make_backend("pso", 4, PSO_REPOSITORY.popsize, seed=0)
    conf = b.opt._config
    assert (conf.omega, conf.phip, conf.phig) == (0.9, 0.6, 0.6)
    assert b.opt.llambda == 50 and len(b.ask()) == 50


# --- warm start -----------------------------------------------------------------------------------------------------
def test_pso_warm_start_is_a_particle_of_the_first_generation():
    x0 = np.array([0.1, 0.2, 0.3, 0.4])
    xs = make_backend("pso", 4, 8, seed=0, x0=x0).ask()
    assert any(np.array_equal(x, x0) for x in xs)


def test_cma_warm_start_is_the_initial_mean():
    x0 = np.array([0.1, 0.2, 0.3, 0.4])
    b = make_backend("cma", 4, 8, seed=0, x0=x0)
    np.testing.assert_array_equal(b.es.mean, x0)
    np.testing.assert_allclose(np.mean(b.ask(), axis=0), x0, atol=0.25)


# --- determinism and RNG ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("algo", ["pso", "cma"])
def test_pickled_optimizer_continues_with_the_same_random_stream(algo):
    b = make_backend(algo, 6, 10, seed=4)
    f = lambda xs: [6.0 - float(np.sum((x - 0.7) ** 2)) for x in xs]  # noqa: E731
    for _ in range(3):
        b.tell(f(b.ask()))
    clone = pickle.loads(pickle.dumps(b))
    np.random.seed(123)  # the global RNG must not matter (pycma draws from its own copy of it)
    for _ in range(3):
        xa, xb = b.ask(), clone.ask()
        np.random.rand(7)
        assert all(np.array_equal(u, v) for u, v in zip(xa, xb, strict=True))
        b.tell(f(xa))
        clone.tell(f(xb))


@pytest.mark.parametrize("algo", ["pso", "cma"])
def test_same_seed_same_run_and_other_seed_other_run(tmp_path, algo):
    a = run(tmp_path / "a", algo, 40, seed=7, popsize=8)
    b = run(tmp_path / "b", algo, 40, seed=7, popsize=8)
    c = run(tmp_path / "c", algo, 40, seed=8, popsize=8)
    assert fitness_table(a) == fitness_table(b)
    assert fitness_table(a) != fitness_table(c)


def test_evaluation_seeds_depend_only_on_run_seed_generation_and_index():
    assert eval_seeds(3, 2, 5, 4) == eval_seeds(3, 2, 5, 4)
    seen = {eval_seeds(s, g, i, 2) for s in range(3) for g in range(4) for i in range(6)}
    assert len(seen) == 3 * 4 * 6
    assert eval_seeds(3, 2, 5, 4)[:2] == eval_seeds(3, 2, 5, 2)


# --- budgets ------------------------------------------------------------------------------------------------------
def test_evaluation_budget_stops_within_one_generation(tmp_path):
    state = run(tmp_path, "pso", 45, popsize=10)
    assert 45 <= state.n_evals < 45 + 10 and state.n_evals % 10 == 0
    assert "evaluation budget" in state.stop_reason


def test_simulated_time_budget_counts_simulated_seconds(tmp_path):
    spec = EvalSpec(objective="analytic:sphere", duration=2.0, speeds=(1.3, 1.5))  # 4 simulated s per evaluation
    state = run(tmp_path, "cma", None, popsize=6, spec=spec, sim_budget=100.0)
    assert state.sim_seconds == 4.0 * state.n_evals
    assert 100.0 <= state.sim_seconds < 100.0 + 6 * 4.0
    assert "simulated-time budget" in state.stop_reason


def test_budget_must_be_positive():
    for kw in ({"evals": 0}, {"evals": -3}, {"sim_seconds": 0.0}, {}):
        with pytest.raises(ValueError):
            Budget(**kw)


# --- checkpoint and resume -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("algo", ["pso", "cma"])
def test_resumed_run_equals_uninterrupted_run(tmp_path, algo):
    ref = run(tmp_path / "ref", algo, 80, seed=2, popsize=8)
    run(tmp_path / "split", algo, 32, seed=2, popsize=8)
    resumed = run(tmp_path / "split", algo, 80, seed=2, popsize=8, resume=True)
    assert fitness_table(resumed) == fitness_table(ref)
    assert resumed.best.fitness == ref.best.fitness and resumed.best.index == ref.best.index
    rows = list(csv.DictReader(open(tmp_path / "split" / CSV_NAME)))
    assert len(rows) == resumed.n_evals  # the CSV was rewritten from the checkpoint, no duplicates
    assert [float(r["fitness"]) for r in rows] == [r.fitness for r in ref.records]


def test_checkpoint_holds_every_evaluation_and_no_temporary_file_is_left(tmp_path):
    state = run(tmp_path, "cma", 30, popsize=6)
    loaded = load_checkpoint(tmp_path / CHECKPOINT_NAME)
    assert loaded.generation == state.generation and loaded.n_evals == state.n_evals == 30
    assert fitness_table(loaded) == fitness_table(state)
    assert not [p for p in os.listdir(tmp_path) if ".tmp" in p]
    assert not (tmp_path / JOURNAL_NAME).exists()


def test_existing_checkpoint_needs_resume_and_matching_settings(tmp_path):
    run(tmp_path, "pso", 20, popsize=10)
    with pytest.raises(FileExistsError):
        run(tmp_path, "pso", 40, popsize=10)
    with pytest.raises(ResumeMismatch, match="seed"):
        run(tmp_path, "pso", 40, popsize=10, seed=9, resume=True)
    with pytest.raises(ResumeMismatch, match="spec.duration"):
        run(tmp_path, "pso", 40, popsize=10, resume=True, spec=EvalSpec(objective="analytic:sphere", duration=2.0))


def test_a_checkpoint_of_another_kind_is_refused(tmp_path):
    p = tmp_path / "x.pkl"
    p.write_bytes(pickle.dumps({"something": 1}))
    with pytest.raises(ValueError, match="not a coman-run optimiser checkpoint"):
        load_checkpoint(p)


def test_a_generation_where_every_evaluation_fails_stops_the_run(tmp_path):
    spec = EvalSpec(objective="analytic:sphere;raise=" + "+".join(f"0.{i}" for i in range(6)), duration=1.0)
    with pytest.raises(RuntimeError, match="every evaluation of generation 0 failed"):
        run(tmp_path, "cma", 30, popsize=6, spec=spec)
    assert not (tmp_path / CHECKPOINT_NAME).exists()


def test_failed_evaluations_are_scored_zero_and_recorded(tmp_path):
    spec = EvalSpec(objective="analytic:sphere;raise=1.2", duration=1.0)
    state = run(tmp_path, "pso", 30, popsize=6, spec=spec)
    bad = [r for r in state.records if (r.generation, r.index) == (1, 2)]
    assert len(bad) == 1 and bad[0].fitness == 0.0 and not bad[0].ok and bad[0].attempts == 2
    assert "told to raise" in bad[0].reason
    rows = list(csv.DictReader(open(tmp_path / CSV_NAME)))
    assert [r["ok"] for r in rows if (r["generation"], r["index"]) == ("1", "2")] == ["0"]


# --- kill -9 in the middle of a generation, then resume -------------------------------------------------------------
DRIVER = textwrap.dedent("""
    import json, sys
    from baselines.optim.pool import EvaluationPool
    from baselines.optim.tasks import EvalSpec
    from baselines.optim.loop import Budget, OptimizerConfig, run_optimization
    if __name__ == "__main__":
        a = json.loads(sys.argv[1])
        spec = EvalSpec(objective=a["objective"], duration=1.0)
        cfg = OptimizerConfig(algo=a["algo"], dim=a["dim"], seed=a["seed"], popsize=a["popsize"])
        with EvaluationPool("process", workers=2, spec=spec) as pool:
            run_optimization(cfg, spec, pool, a["out"], Budget(evals=a["budget"]), resume=a["resume"],
                             progress=False, tensorboard=False)
""")


def _executed(log_dir: Path) -> int:
    return sum(len(p.read_text().splitlines()) for p in log_dir.glob("*.log"))


def _checkpoint_generation(path: Path) -> int:
    try:
        return load_checkpoint(path).generation
    except (FileNotFoundError, EOFError, pickle.UnpicklingError):
        return -1


@pytest.mark.parametrize("algo", ["pso", "cma"])
def test_sigkill_mid_generation_loses_at_most_one_generation_and_resume_is_exact(tmp_path, algo):
    popsize, budget, dim, seed, kill_gen = 6, 66, 4, 5, 3
    ref = run(tmp_path / "ref", algo, budget, seed=seed, dim=dim, popsize=popsize)
    log_dir, marks = tmp_path / "evals", tmp_path / "marks"
    log_dir.mkdir()
    marks.mkdir()
    out = tmp_path / "run"
    # the last evaluation of generation 3 hangs on its first attempt, so the kill surely lands mid-generation
    objective = f"analytic:sphere;delay=0.02;log={log_dir};hang={kill_gen}.{popsize - 1};hang_dir={marks}"
    args = {"algo": algo, "dim": dim, "seed": seed, "popsize": popsize, "budget": budget, "out": str(out),
            "objective": objective, "resume": False}
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-c", DRIVER, json.dumps(args)], cwd=ROOT, env=env,
                            start_new_session=True)
    journal = out / JOURNAL_NAME
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:  # wait until every other evaluation of generation 3 is journaled
            if (_checkpoint_generation(out / CHECKPOINT_NAME) == kill_gen and journal.exists()
                    and journal.read_text().count("\n") == popsize - 1):
                break
            assert proc.poll() is None, "driver ended before it could be killed"
            time.sleep(0.02)
        else:
            pytest.fail("driver made no progress")
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and its workers, as a node failure would
    finally:
        proc.wait(timeout=30)
    killed_at = load_checkpoint(out / CHECKPOINT_NAME)
    assert killed_at.generation == kill_gen and killed_at.n_evals == kill_gen * popsize
    assert _executed(log_dir) == (kill_gen + 1) * popsize  # generation 3 had started all its evaluations

    args["resume"] = True
    subprocess.run([sys.executable, "-c", DRIVER, json.dumps(args)], cwd=ROOT, env=env, check=True, timeout=120)
    resumed = load_checkpoint(out / CHECKPOINT_NAME)

    assert fitness_table(resumed) == fitness_table(ref)
    assert resumed.best.fitness == ref.best.fitness
    np.testing.assert_array_equal(resumed.best.x, ref.best.x)
    lost = _executed(log_dir) - resumed.n_evals
    assert lost == 1  # only the evaluation in flight: the 5 journaled ones were reused
    recovered = [h for h in resumed.history if h.generation == kill_gen]
    assert recovered and recovered[0].n_reused == popsize - 1


def test_kill_before_the_first_checkpoint_restarts_cleanly(tmp_path):
    out = tmp_path / "run"
    args = {"algo": "cma", "dim": 3, "seed": 1, "popsize": 4, "budget": 12, "out": str(out),
            "objective": f"analytic:sphere;hang=0.0;hang_dir={tmp_path}", "resume": False}
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-c", DRIVER, json.dumps(args)], cwd=ROOT, env=env,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not ((out / JOURNAL_NAME).exists() and (out / JOURNAL_NAME).read_text().count("\n") == 3):
            assert time.monotonic() < deadline and proc.poll() is None
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert not (out / CHECKPOINT_NAME).exists()
    args["resume"] = True  # no checkpoint yet: starts afresh
    subprocess.run([sys.executable, "-c", DRIVER, json.dumps(args)], cwd=ROOT, env=env, check=True, timeout=120)
    ref = run(tmp_path / "ref", "cma", 12, seed=1, dim=3, popsize=4)
    assert fitness_table(load_checkpoint(out / CHECKPOINT_NAME)) == fitness_table(ref)


def test_cma_per_coordinate_steps_scale_the_first_samples():
    b = make_backend("cma", 4, 400, seed=0, x0=np.full(4, 0.5), sigma0=0.01, stds=[1.0, 0.1, 1.0, 3.0])
    spread = np.std(np.asarray(b.ask()), axis=0)
    np.testing.assert_allclose(spread, [0.01, 0.001, 0.01, 0.03], rtol=0.15)


def test_sigma_stds_are_checked_and_recorded_in_the_identity():
    with pytest.raises(ValueError, match="CMA-ES only"):
        OptimizerConfig(algo="pso", dim=3, sigma_stds=(1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="3 positive"):
        OptimizerConfig(algo="cma", dim=3, sigma_stds=(1.0, 0.0, 1.0))
    assert OptimizerConfig(algo="cma", dim=3).identity()["sigma_stds"] is None
    assert OptimizerConfig(algo="cma", dim=3, sigma_stds=(1.0, 2.0, 3.0)).identity()["sigma_stds"] == [1.0, 2.0, 3.0]


# --- common random numbers -----------------------------------------------------------------------------------------
def test_common_seeds_give_every_candidate_of_a_generation_the_same_seeds_and_new_ones_per_generation(tmp_path):
    cfg = OptimizerConfig(algo="cma", dim=3, seed=4, popsize=4, seeds_per_eval=2, common_seeds=True)
    assert cfg.task_seeds(1, 0) == cfg.task_seeds(1, 3) == eval_seeds(4, 1, 0, 2)
    assert cfg.task_seeds(1, 0) != cfg.task_seeds(2, 0)
    plain = OptimizerConfig(algo="cma", dim=3, seed=4, popsize=4, seeds_per_eval=2)
    assert plain.task_seeds(1, 3) == eval_seeds(4, 1, 3, 2) != plain.task_seeds(1, 0)
    assert plain.identity()["common_seeds"] is False and cfg.identity()["common_seeds"] is True
    with EvaluationPool("serial", spec=SPHERE) as pool:
        state = run_optimization(cfg, SPHERE, pool, tmp_path, Budget(evals=12), progress=False, tensorboard=False)
    by_gen: dict[int, set] = {}
    for r in state.records:
        by_gen.setdefault(r.generation, set()).add(r.seeds)
    assert len(by_gen) == 3 and all(len(s) == 1 for s in by_gen.values())
    assert len(set.union(*by_gen.values())) == 3
