"""The ``train.rl`` command line end to end: smoke training, run directory contents, resume, checkpoints, the
fitness evaluation callback, loading for evaluation and ``eval.compare``.

Kept fast: episodes of 1 s (20 agent steps), a few hundred training steps at fidelity "fast"; the determinism
checks also run at "paper" fidelity, where the robot does not fall within 1 s, so that the episode is non-trivial.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from baselines.rl.envs import make_env, make_vec_env
from baselines.rl.episodes import run_episode
from baselines.rl.protocol import PROTOCOL, TaskSpec, with_task
from baselines.rl.runs import latest_checkpoint, load_agent
from coman_run_env.simulation import Simulation

HAS_PARAMS_MODE = hasattr(Simulation, "set_speed_law_values")
SMOKE_FID = "fast"
DURATION = 1.0
SMALL_HP = {"ppo": ["n_steps=32", "batch_size=16", "n_epochs=2"],
            "ppo_lstm": ["n_steps=32", "batch_size=16", "n_epochs=1"],
            "sac": ["learning_starts=32", "batch_size=16", "buffer_size=2000"],
            "tqc": ["learning_starts=32", "batch_size=16", "buffer_size=2000"]}


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="parameter set was made for fidelity")
        warnings.filterwarnings("ignore", message=".*precision lowered.*")
        yield


def _train(tmp_path: Path, algo: str, steps: int, *extra: str, resume: bool = False) -> Path:
    from train.rl import main

    out = tmp_path / f"{algo}-run"
    argv = ["--out", str(out), "--timesteps", str(steps), "--eval-freq", "64", "--save-freq", "64",
            "--eval-episodes", "2", "--vec", "dummy"]
    if resume:
        argv += ["--resume"]
    else:
        argv += ["--algo", algo, "--action-mode", "speed", "--fidelity", SMOKE_FID, "--duration", str(DURATION),
                 "--start", "reset", "--control-dt", "0.05", "--no-training-reward",
                 "--seed", "1", "--n-envs", "1" if algo in ("sac", "tqc") else "2"]
        for item in SMALL_HP[algo]:
            argv += ["--hp", item]
    assert main(argv + list(extra)) == 0
    return out


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    return _train(tmp_path_factory.mktemp("rl"), "ppo", 128)


def _tb_tags(run: Path) -> set[str]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tags: set[str] = set()
    for d in (run / "tb").iterdir():
        ea = EventAccumulator(str(d))
        ea.Reload()
        tags |= set(ea.Tags()["scalars"])
    return tags


def test_ppo_smoke_training_writes_model_budget_evaluations_and_fitness_scalars(ppo_run):
    for f in ("config.json", "model.zip", "vecnormalize.pkl", "budget.json", "evaluations.jsonl", "evaluations.npz",
              "best/best_model.zip", "best/vecnormalize.pkl"):
        assert (ppo_run / f).exists(), f
    budget = json.loads((ppo_run / "budget.json").read_text())
    assert budget["timesteps"] == 128
    assert 0 < budget["train_sim_seconds"] <= 128 * 0.05 + 1e-9      # falls cut steps short
    assert budget["wall_hours"] > 0 and budget["eval_sim_seconds"] > 0
    evals = [json.loads(x) for x in (ppo_run / "evaluations.jsonl").read_text().splitlines()]
    assert [e["timesteps"] for e in evals] == [64, 128]
    assert all(len(e["fitness"]) == 2 and np.all(np.isfinite(e["fitness"])) for e in evals)
    tags = _tb_tags(ppo_run)
    for t in ("episode/fitness", "episode/fall", "episode/tracking_error_rms", "eval/fitness", "time/sim_seconds",
              "train/value_loss"):
        assert t in tags, t
    assert sum(t.startswith("episode/fitness_") for t in tags) == 7
    config = json.loads((ppo_run / "config.json").read_text())
    assert config["eval_seeds"] == list(PROTOCOL.eval_seeds[:2]) and "sb3_contrib" in config["versions"]
    # the command that made the run, as a user would type it (not this process's argv or a checkout's path)
    command = config["commands"][-1]
    assert command.startswith("python -m train.rl --out ") and "--algo ppo" in command and str(ppo_run) in command


def test_resume_continues_the_run_and_its_budget(tmp_path):
    out = _train(tmp_path, "ppo", 64)
    first = json.loads((out / "budget.json").read_text())
    _train(tmp_path, "ppo", 128, resume=True)
    second = json.loads((out / "budget.json").read_text())
    assert second["timesteps"] == 128 and len(second["sessions"]) == 2
    assert second["wall_seconds"] > first["wall_seconds"]
    evals = [json.loads(x)["timesteps"] for x in (out / "evaluations.jsonl").read_text().splitlines()]
    assert evals == [64, 128]


def test_resume_refuses_to_change_what_is_trained(ppo_run):
    from train.rl import main

    with pytest.raises(SystemExit, match="cannot change"):
        main(["--out", str(ppo_run), "--resume", "--algo", "sac"])
    with pytest.raises(SystemExit, match="already holds a run"):
        main(["--out", str(ppo_run), "--algo", "ppo", "--action-mode", "speed"])
    with pytest.raises(SystemExit, match="required for a new run"):
        main(["--out", str(ppo_run.parent / "new-run"), "--algo", "ppo"])


@pytest.mark.parametrize("algo", ["sac", "tqc"])
def test_off_policy_smoke_training_keeps_only_the_newest_replay_buffer_for_resume(tmp_path, algo):
    out = _train(tmp_path, algo, 128, "--keep-checkpoints", "1")
    ck = latest_checkpoint(out / "checkpoints")
    assert ck is not None and ck["steps"] == 128 and {"replay_buffer", "vecnormalize", "budget"} <= set(ck)
    assert len(list((out / "checkpoints").glob("*replay_buffer*"))) == 1
    assert len(list((out / "checkpoints").glob("model_*_steps.zip"))) == 1
    agent = load_agent(out)
    assert agent.algo == algo and agent.obs_normalizer is not None


def test_recurrent_ppo_trains_and_evaluates_deterministically_with_its_lstm_state(tmp_path):
    out = _train(tmp_path, "ppo_lstm", 128)
    agent = load_agent(out)
    env = make_env(with_task(agent.task, fidelity="paper"), schedule=False, monitor=False)
    a = run_episode(agent, env, seed=PROTOCOL.compare_seeds[0])
    b = run_episode(agent, env, seed=PROTOCOL.compare_seeds[0])
    assert np.isfinite(a.fitness) and a.fitness == b.fitness and a.steps == b.steps == 20


@pytest.mark.parametrize("fidelity", ["fast", "paper"])
def test_deterministic_evaluation_gives_the_same_fitness_twice(ppo_run, fidelity):
    agent = load_agent(ppo_run)
    task = with_task(agent.task, fidelity=fidelity, duration=DURATION, speed_profile="random")
    env = make_env(task, schedule=False, monitor=False)
    a = run_episode(agent, env, seed=PROTOCOL.compare_seeds[0])
    b = run_episode(agent, env, seed=PROTOCOL.compare_seeds[0])
    assert np.isfinite(a.fitness) and a.fitness == b.fitness and a.components == b.components
    assert a.steps == b.steps and a.t_end == b.t_end
    if fidelity == "paper":
        assert not a.fell and a.steps == 20


def test_fitness_eval_callback_scores_the_same_episodes_every_evaluation(ppo_run):
    from stable_baselines3.common.vec_env import VecNormalize

    from baselines.rl.callbacks import FitnessEvalCallback

    agent = load_agent(ppo_run)
    task = with_task(agent.task, fidelity="paper")
    venv = VecNormalize.load(str(ppo_run / "vecnormalize.pkl"), make_vec_env(task, 2))
    agent.model.set_env(venv)
    eval_env = VecNormalize(make_vec_env(task, 1, fixed_seeds=PROTOCOL.eval_seeds[:2]), training=False,
                            norm_reward=False)
    cb = FitnessEvalCallback(eval_env, control_dt=task.control_dt, log_dir=ppo_run / "eval-test", n_eval_episodes=2,
                             eval_freq=0, verbose=0)
    cb.init_callback(agent.model)
    r1, r2 = cb.evaluate_now(), cb.evaluate_now()
    assert r1["fitness"] == r2["fitness"] and len(r1["fitness"]) == 2
    assert r1["length"] == [20, 20]                     # paper fidelity: no fall within the 1 s episodes
    np.testing.assert_array_equal(eval_env.obs_rms.mean, venv.obs_rms.mean)   # statistics synced, not learned


def test_heldout_evaluation_scores_a_run_and_the_law_on_the_same_episodes(ppo_run):
    from baselines.rl.evaluation import benchmark_verdict, summarise
    from baselines.rl.heldout import evaluate_contenders

    task = TaskSpec(action_mode="speed", fidelity=SMOKE_FID, duration=DURATION, start="reset")
    episodes = PROTOCOL.heldout_episodes(2, 1)
    law, agent = evaluate_contenders([None, str(ppo_run)], task, episodes=episodes)
    again = evaluate_contenders([str(ppo_run)], task, episodes=episodes)[0]
    assert np.array_equal(agent.fitness, again.fitness)                 # deterministic: the same fitness twice
    assert law.fitness.shape == agent.fitness.shape == (1, 2) and np.all(np.isfinite(law.fitness))
    summary = summarise(agent, law, reps=200)
    assert summary["episodes"] == 2 and isinstance(benchmark_verdict(summary).passed, bool)


def test_fixed_command_contenders_load_the_trained_policy_once_and_build_an_env_per_command(ppo_run, monkeypatch):
    from baselines.rl import heldout, runs

    loads = []
    monkeypatch.setattr(heldout, "_POLICIES", {})
    monkeypatch.setattr(runs, "load_agent", lambda d, *a, **k: loads.append(d) or load_agent(d, *a, **k))
    task = TaskSpec(fidelity=SMOKE_FID, duration=DURATION)
    (p1, e1), (p2, e2) = (heldout.load_contender(str(ppo_run), task, speed_profile=lambda t, v=v: v)
                          for v in (1.3, 1.6))
    assert p1 is p2 and e1 is not e2 and len(loads) == 1


def test_sim_second_budget_checkpoints_at_marks_and_resumes(tmp_path):
    from train.rl import main

    out = tmp_path / "marks"
    argv = ["--out", str(out), "--algo", "ppo", "--action-mode", "speed_residual", "--fidelity", SMOKE_FID,
            "--duration", "3", "--budget-sim-s", "12", "--checkpoint-sim-s", "6", "--eval-episodes", "0",
            "--keep-checkpoints", "0", "--vec", "dummy", "--hp", "n_steps=8", "--hp", "batch_size=8",
            "--hp", "n_epochs=1"]
    assert main(argv) == 0
    sides = [json.loads(p.read_text()) for p in (out / "checkpoints").glob("model_budget_*_steps.json")]
    assert min(s["train_sim_seconds"] for s in sides) >= 6.0 and max(s["train_sim_seconds"] for s in sides) >= 12.0
    assert main(["--out", str(out), "--resume", "--budget-sim-s", "18"]) == 0
    assert json.loads((out / "budget.json").read_text())["train_sim_seconds"] >= 18.0


def test_a_task_physics_step_reaches_the_env_and_old_runs_resume_at_their_step(tmp_path):
    """``TaskSpec.timestep`` becomes the env's ``physics_kwargs``; a bad step is refused; a run directory whose
    config records no step resumes at the paper profile's former 125 µs, a fast-fidelity one at its profile's."""
    from baselines.rl.runs import OLD_PAPER_TIMESTEP, read_run_config
    from train import rl

    task = TaskSpec(timestep=1.25e-4)
    assert task.env_kwargs()["physics_kwargs"] == {"timestep": 1.25e-4}
    assert "physics_kwargs" not in TaskSpec().env_kwargs()
    assert TaskSpec.from_dict(task.to_dict()) == task
    with pytest.raises(ValueError, match="divide"):
        TaskSpec(timestep=3e-4)
    for fidelity, expected in (("paper", OLD_PAPER_TIMESTEP), ("fast", None)):
        old = TaskSpec(fidelity=fidelity).to_dict()
        del old["timestep"]
        (tmp_path / "config.json").write_text(json.dumps({"algo": "ppo", "seed": 0, "task": old}))
        assert read_run_config(tmp_path)["flat"]["timestep"] == expected
    assert rl.parse_args(["--out", "x", "--timestep", "6.25e-5"]).timestep == 6.25e-5


def test_resuming_a_finished_run_kept_without_checkpoints_does_nothing(tmp_path, capsys, monkeypatch):
    import shutil

    import train.rl
    from train.rl import main as rl_main

    def no_training(*a, **k):
        raise AssertionError("a finished run must not train again")

    monkeypatch.setattr(train.rl, "make_envs", no_training)

    src = Path(__file__).resolve().parents[1] / "eval" / "results" / "rl" / "benchmark" / "ppo-speed_residual-s0"
    run = tmp_path / "ppo-speed_residual-s0"
    shutil.copytree(src, run)
    before = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()}
    assert rl_main(["--out", str(run), "--resume"]) == 0
    assert "nothing to resume" in capsys.readouterr().out
    assert {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()} == before
    assert not (run / "checkpoints").exists()


def test_a_sigterm_during_training_saves_a_checkpoint_exits_130_and_the_run_resumes_from_it(tmp_path, monkeypatch):
    import os
    import signal

    from stable_baselines3.common.callbacks import BaseCallback

    import train.rl

    class TermAt(BaseCallback):
        """Sends this process a SIGTERM at the 48th agent step, as ``timeout`` or a scheduler would."""

        def _on_step(self) -> bool:
            if self.num_timesteps == 48:
                os.kill(os.getpid(), signal.SIGTERM)
            return True

    make_callbacks = train.rl.make_callbacks

    def with_term(*a, **k):
        eval_cb, ckpt_cb, callbacks = make_callbacks(*a, **k)
        return eval_cb, ckpt_cb, callbacks + [TermAt()]

    monkeypatch.setattr(train.rl, "make_callbacks", with_term)
    previous = signal.getsignal(signal.SIGTERM)
    out = tmp_path / "ppo-run"
    argv = ["--out", str(out), "--timesteps", "128", "--eval-freq", "64", "--save-freq", "64", "--eval-episodes", "1",
            "--vec", "dummy", "--algo", "ppo", "--action-mode", "speed", "--fidelity", SMOKE_FID, "--duration",
            str(DURATION), "--start", "reset", "--control-dt", "0.05", "--no-training-reward", "--seed", "1",
            "--n-envs", "1", *(x for item in SMALL_HP["ppo"] for x in ("--hp", item))]
    try:
        assert train.rl.main(argv) == 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    ck = latest_checkpoint(out / "checkpoints")
    assert ck is not None and ck["steps"] == 48
    assert json.loads((out / "budget.json").read_text())["timesteps"] == 48
    monkeypatch.setattr(train.rl, "make_callbacks", make_callbacks)
    assert train.rl.main(["--out", str(out), "--resume"]) == 0
    budget = json.loads((out / "budget.json").read_text())
    # the resumed session starts at the checkpoint's 48 steps and collects whole 32-step rollouts: 48 + 3 × 32
    assert [s["from_timesteps"] for s in budget["sessions"]] == [0, 48] and budget["timesteps"] == 144


def test_a_run_stopped_between_a_marks_checkpoint_and_its_evaluation_evaluates_it_on_resume_with_its_own_schedule(
        tmp_path):
    from train.rl import main

    out = tmp_path / "marks"
    argv = ["--out", str(out), "--algo", "ppo", "--action-mode", "speed_residual", "--fidelity", SMOKE_FID,
            "--duration", "3", "--budget-sim-s", "12", "--checkpoint-sim-s", "6", "--eval-episodes", "1",
            "--keep-checkpoints", "0", "--vec", "dummy", "--no-final-eval", "--hp", "n_steps=8", "--hp",
            "batch_size=8", "--hp", "n_epochs=1"]
    assert main(argv) == 0
    history = out / "evaluations.jsonl"
    rows = history.read_text().splitlines()
    marks = [json.loads(r)["train_sim_seconds"] for r in rows]
    assert len(marks) == 2 and 6.0 <= marks[0] < 12.0 <= marks[1]
    history.write_text(rows[0] + "\n")          # the stop came after the 12 s checkpoint, before its evaluation
    assert main(["--out", str(out), "--resume", "--budget-sim-s", "18"]) == 0
    resumed = [json.loads(r) for r in history.read_text().splitlines()]
    assert [r["train_sim_seconds"] for r in resumed][:2] == marks and len(resumed) == 3
    assert resumed[2]["train_sim_seconds"] >= 18.0
    assert all(len(r["fitness"]) == 1 for r in resumed)     # the run's own --eval-episodes, not the default 5
