"""SB3 agents on ComanRun-v0: hyperparameter files, wrappers, baselines, callbacks, the train.rl CLI (smoke training,
save/load, resume), deterministic evaluation and eval.compare.

Kept fast: episodes of 1 s (20 agent steps), a few hundred training steps. Training smoke runs use fidelity "fast"
(as the issue asks); the determinism checks also run at "paper" fidelity, where the robot does not fall within 1 s,
so that the episode is non-trivial.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines import sb3
from baselines.sb3 import (
    ACTION_MODES,
    ALGOS,
    PROTOCOL,
    PassThroughPolicy,
    SeedSchedule,
    SpeedLawPolicy,
    TaskSpec,
    fitness_from_info,
    load_agent,
    load_hyperparams,
    make_agent,
    make_env,
    make_vec_env,
    parse_hyperparams,
    parse_policy_kwargs,
    run_episode,
    running_mean,
    tracking_rms,
)
from coman_run_env.simulation import Simulation

HAS_PARAMS_MODE = hasattr(Simulation, "set_speed_law_values")
SMOKE_FID = "fast"
DURATION = 1.0


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="parameter set was made for fidelity")
        warnings.filterwarnings("ignore", message=".*precision lowered.*")
        yield


# ------------------------------------------------------------------------------------------------ hyperparameters
@pytest.mark.parametrize("algo", sorted(ALGOS))
@pytest.mark.parametrize("mode", ACTION_MODES)
def test_hyperparameter_files_hold_an_rl_zoo_entry_per_algo_and_mode(algo, mode):
    raw = load_hyperparams(algo, mode)
    for key in ("n_envs", "n_timesteps", "normalize", "policy_kwargs", "policy"):
        assert key in raw, f"{algo}/{mode} misses {key}"
    cfg = parse_hyperparams(raw)
    assert cfg.n_envs >= 1 and cfg.n_timesteps > 0
    assert cfg.normalize is not None and cfg.normalize["norm_obs"] is True
    assert isinstance(cfg.policy_kwargs, dict) and cfg.policy_kwargs


def test_unknown_hyperparameter_entry_is_a_clear_error(tmp_path):
    p = tmp_path / "ppo.yml"
    p.write_text("ComanRun-v0-speed: {n_envs: 1}\n")
    with pytest.raises(KeyError, match="ComanRun-v0-params"):
        load_hyperparams("ppo", "params", p)


def test_linear_schedule_and_normalize_take_rl_zoo_semantics():
    cfg = parse_hyperparams({"learning_rate": "lin_3e-4", "gamma": 0.95,
                             "normalize": "{'norm_obs': True, 'norm_reward': False}", "n_timesteps": 1e5})
    lr = cfg.algo_kwargs["learning_rate"]
    assert lr(1.0) == pytest.approx(3e-4) and lr(0.5) == pytest.approx(1.5e-4) and lr(0.0) == 0.0
    assert cfg.normalize == {"norm_obs": True, "norm_reward": False, "gamma": 0.95}
    assert cfg.n_timesteps == 100_000
    assert parse_hyperparams({"normalize": False}).normalize is None


def test_policy_kwargs_strings_see_only_dict_and_torch_nn():
    import torch.nn as nn

    kw = parse_policy_kwargs("dict(activation_fn=nn.ReLU, net_arch=dict(pi=[8], vf=[8]))")
    assert kw == {"activation_fn": nn.ReLU, "net_arch": {"pi": [8], "vf": [8]}}
    with pytest.raises(NameError):
        parse_policy_kwargs("__import__('os').getcwd()")
    with pytest.raises(ValueError, match="dict"):
        parse_policy_kwargs("[1, 2]")


# ------------------------------------------------------------------------------------------------ maths
@settings(max_examples=50, deadline=None)
@given(v=st.floats(0.5, 3.0), n=st.integers(30, 200), dt=st.floats(0.005, 0.1))
def test_running_mean_of_a_constant_is_that_constant_after_one_window(v, n, dt):
    t = np.arange(n) * dt
    m = running_mean(t, np.full(n, v), window=1.0)
    full = t >= 1.0 - 1e-12
    assert np.all(np.isnan(m[~full]))
    np.testing.assert_allclose(m[full], v, rtol=1e-9)


@settings(max_examples=50, deadline=None)
@given(a=st.floats(-2.0, 2.0), b=st.floats(-2.0, 2.0))
def test_running_mean_of_a_ramp_lags_it_by_half_a_window(a, b):
    t = np.linspace(0.0, 5.0, 501)
    m = running_mean(t, a * t + b, window=1.0)
    ok = t >= 1.0
    np.testing.assert_allclose(m[ok], a * (t[ok] - 0.5) + b, atol=1e-9)


@settings(max_examples=50, deadline=None)
@given(c=st.floats(-1.0, 1.0), t0=st.floats(0.0, 4.0))
def test_tracking_rms_of_a_constant_offset_is_its_magnitude_from_t0(c, t0):
    t = np.linspace(0.0, 10.0, 1001)
    cmd = 1.25 + 0.45 * np.sin(t)
    v = cmd + c
    v[t < t0 - 1e-9] += 5.0     # errors before t0 must not count (1 ns slack for sampled times)
    assert tracking_rms(t, v, cmd, t0=t0) == pytest.approx(abs(c), abs=1e-12)


def test_tracking_rms_is_nan_when_the_run_ends_before_t0():
    t = np.linspace(0.0, 3.0, 31)
    assert math.isnan(tracking_rms(t, np.ones_like(t), np.ones_like(t), t0=5.0))


def test_simulated_time_is_counted_exactly_across_falls_and_resets():
    acc = sb3._EpisodeAccumulator(1, control_dt=0.05)
    steps = [0.05, 0.10, 0.112]                          # the third step ends in a fall 12 ms into it
    assert sum(acc.step(0, {"t": t, "tracking_error": 0.1}) for t in steps) == pytest.approx(0.112)
    ep = acc.close(0, {"fitness": 10.0}, fell=True)
    assert ep["sim_seconds"] == pytest.approx(0.112) and ep["length"] == 3 and ep["fall"] == 1.0
    assert ep["tracking_error_rms"] == pytest.approx(0.1)
    assert acc.step(0, {"t": 0.05}) == pytest.approx(0.05)   # the next episode starts again from t = 0
    assert acc.step(0, {}) == pytest.approx(0.05)            # no "t" in info: one control_dt


def test_fitness_is_read_from_the_env_episode_end_info():
    total, comps = fitness_from_info({"fitness": 1234.5, "fitness_components": {"speed": 700.0, "time": 300.0}})
    assert total == 1234.5 and comps == {"speed": 700.0, "time": 300.0}
    assert math.isnan(fitness_from_info({})[0])


# ------------------------------------------------------------------------------------------------ wrappers
class _SeedProbe:
    """Minimal env recording the seeds it is reset with."""

    def __init__(self):
        import gymnasium as gym

        self.observation_space = gym.spaces.Box(-1, 1, (1,))
        self.action_space = gym.spaces.Box(-1, 1, (1,))
        self.seeds = []

    def make(self):
        import gymnasium as gym

        probe = self

        class Env(gym.Env):
            observation_space = probe.observation_space
            action_space = probe.action_space

            def reset(self, *, seed=None, options=None):
                probe.seeds.append(seed)
                return np.zeros(1, np.float32), {}

            def step(self, action):
                return np.zeros(1, np.float32), 0.0, True, False, {}

        return Env()


def test_fixed_seed_schedule_cycles_and_rewinds_whatever_seed_reset_is_given():
    probe = _SeedProbe()
    env = SeedSchedule(probe.make(), fixed_seeds=(7, 8, 9))
    for s in (None, 123, None, None):
        env.reset(seed=s)
    env.rewind()
    env.reset()
    assert probe.seeds == [7, 8, 9, 7, 7]


def test_training_seed_schedules_of_different_runs_do_not_share_episodes():
    # SB3 alone seeds worker k of run seed s with s + k, so (s, worker 1) would replay (s + 1, worker 0)
    def seeds(base, rank, session=0, n=5):
        probe = _SeedProbe()
        env = SeedSchedule(probe.make(), base_seed=base, rank=rank, session=session)
        for _ in range(n):
            env.reset(seed=base + rank)
        return probe.seeds

    assert seeds(0, 0) == seeds(0, 0)
    assert not set(seeds(0, 1)) & set(seeds(1, 0))
    assert not set(seeds(0, 0, session=0)) & set(seeds(0, 0, session=1))


def test_pass_through_policy_returns_the_commanded_speed_in_rescaled_units():
    env = make_env(TaskSpec(fidelity="paper", duration=DURATION), schedule=False, monitor=False)
    pol = PassThroughPolicy.from_env(env)
    obs, info = env.reset(seed=3)
    a, state = pol.predict(obs, deterministic=True)
    assert state is None and a.shape == (1,) and a.dtype == np.float32
    low, high = env.unwrapped.action_space.low[0], env.unwrapped.action_space.high[0]
    assert low + (a[0] + 1.0) / 2.0 * (high - low) == pytest.approx(info["commanded_speed"], abs=1e-6)
    batch, _ = pol.predict(np.stack([obs, obs]))
    assert batch.shape == (2, 1) and np.all(batch == a)


def test_speed_law_policy_maps_the_laws_of_the_command_into_the_box():
    laws = lambda v: np.array([v, 2.0 * v, 100.0])  # noqa: E731 - third value beyond the box is clipped
    pol = SpeedLawPolicy(0, np.zeros(3), np.full(3, 4.0), -np.ones(3), np.ones(3), laws=laws)
    a, _ = pol.predict(np.array([1.5, 0.0]))
    np.testing.assert_allclose(a, [1.5 / 2 - 1, 3.0 / 2 - 1, 1.0], atol=1e-6)


# ------------------------------------------------------------------------------------------------ agents
@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_agent_round_trips_through_save_and_load_with_its_vecnormalize(algo, tmp_path):
    from stable_baselines3.common.vec_env import VecNormalize

    task = TaskSpec(fidelity=SMOKE_FID, duration=DURATION)
    cfg = parse_hyperparams(load_hyperparams(algo, "speed"))
    venv = VecNormalize(make_vec_env(task, 1, seed=0), **cfg.normalize)
    small = {"n_steps": 32, "batch_size": 16, "n_epochs": 1} if algo == "ppo" else \
        {"learning_starts": 16, "batch_size": 16, "buffer_size": 500}
    model = make_agent(algo, venv, cfg, seed=0, overrides=small)
    model.learn(64)
    model.save(tmp_path / "m.zip")
    venv.save(str(tmp_path / "vn.pkl"))
    obs = np.random.default_rng(0).normal(size=(5, venv.observation_space.shape[0])).astype(np.float32)
    a0, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
    loaded = ALGOS[algo].load(tmp_path / "m.zip", device="cpu")
    vn = VecNormalize.load(str(tmp_path / "vn.pkl"), make_vec_env(task, 1))
    a1, _ = loaded.predict(vn.normalize_obs(obs), deterministic=True)
    np.testing.assert_array_equal(a0, a1)
    venv.close()


def _train(tmp_path: Path, algo: str, steps: int, *extra: str, resume: bool = False) -> Path:
    from train.rl import main

    out = tmp_path / f"{algo}-run"
    hp = ["--hp", "n_steps=32", "--hp", "batch_size=16", "--hp", "n_epochs=2"] if algo == "ppo" else \
        ["--hp", "learning_starts=32", "--hp", "batch_size=16", "--hp", "buffer_size=2000"]
    argv = ["--out", str(out), "--timesteps", str(steps), "--eval-freq", "64", "--save-freq", "64",
            "--eval-episodes", "2", "--vec", "dummy"]
    if resume:
        argv += ["--resume"]
    else:
        argv += ["--algo", algo, "--action-mode", "speed", "--fidelity", SMOKE_FID, "--duration", str(DURATION),
                 "--seed", "1", "--n-envs", "2" if algo == "ppo" else "1", *hp]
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


def test_sac_smoke_training_keeps_a_replay_buffer_for_resume(tmp_path):
    out = _train(tmp_path, "sac", 128)
    ck = sb3.latest_checkpoint(out / "checkpoints")
    assert ck is not None and ck["steps"] == 128 and "replay_buffer" in ck and "vecnormalize" in ck
    assert len(list((out / "checkpoints").glob("*replay_buffer*"))) == 1
    agent = load_agent(out)
    assert agent.algo == "sac" and agent.obs_normalizer is not None


@pytest.mark.parametrize("fidelity", ["fast", "paper"])
def test_deterministic_evaluation_gives_the_same_fitness_twice(ppo_run, fidelity):
    agent = load_agent(ppo_run)
    task = sb3.with_task(agent.task, fidelity=fidelity, duration=DURATION, speed_profile="random")
    env = make_env(task, schedule=False, monitor=False)
    a = run_episode(agent, env, seed=PROTOCOL.compare_seeds[0])
    b = run_episode(agent, env, seed=PROTOCOL.compare_seeds[0])
    assert np.isfinite(a.fitness) and a.fitness == b.fitness and a.components == b.components
    assert a.steps == b.steps and a.t_end == b.t_end
    if fidelity == "paper":
        assert not a.fell and a.steps == 20


def test_fitness_eval_callback_scores_the_same_episodes_every_evaluation(ppo_run):
    from stable_baselines3.common.vec_env import VecNormalize

    from baselines.sb3 import FitnessEvalCallback

    agent = load_agent(ppo_run)
    task = sb3.with_task(agent.task, fidelity="paper")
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


def test_compare_scores_every_agent_on_the_same_protocol(ppo_run, tmp_path):
    from eval.compare import run_compare

    report = run_compare([str(ppo_run)], fidelity="paper", n_seeds=1, duration=DURATION, workers=1, out=tmp_path,
                         params_dir=tmp_path / "no-params", plot=False)
    rows = {r["row"]: r for r in report["rows"]}
    assert "PPO (speed)" in rows and "pass-through baseline (speed)" in rows and "paper set (pass-through)" in rows
    assert all(r["n_episodes"] == 1 and np.isfinite(r["fitness_mean"]) for r in rows.values())
    budget = json.loads((ppo_run / "budget.json").read_text())
    assert rows["PPO (speed)"]["budget"]["sim_seconds"] == pytest.approx(budget["train_sim_seconds"])
    assert sum("does not exist" in s for s in report["skipped"]) == 2
    if not HAS_PARAMS_MODE:
        assert any("speed-law baseline" in s for s in report["skipped"])
    assert (tmp_path / "compare.md").exists() and (tmp_path / "compare.json").exists()


def test_zero_residual_action_reproduces_the_pass_through_baseline():
    task = TaskSpec(fidelity="paper", duration=DURATION)
    plain = make_env(task, schedule=False, monitor=False)
    residual = make_env(sb3.with_task(task, residual=True), schedule=False, monitor=False)

    class Zero:
        def predict(self, obs, deterministic=True):
            return np.zeros(1, np.float32), None

    a = run_episode(PassThroughPolicy.from_env(plain), plain, seed=5)
    b = run_episode(Zero(), residual, seed=5)
    assert a.fitness == b.fitness and a.steps == b.steps == 20


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_zero_action_mean_starts_the_residual_agent_at_the_baseline(algo):
    task = sb3.with_task(TaskSpec(fidelity=SMOKE_FID, duration=DURATION), residual=True)
    cfg = parse_hyperparams(load_hyperparams(algo, "speed"))
    venv = make_vec_env(task, 1, seed=0)
    obs = np.random.default_rng(1).normal(size=(6, venv.observation_space.shape[0])).astype(np.float32)
    plain = make_agent(algo, venv, cfg, seed=0)
    assert np.abs(plain.predict(obs, deterministic=True)[0]).max() > 1e-3      # a random correction by default
    zeroed = make_agent(algo, venv, cfg, seed=0, zero_action_mean=True)
    np.testing.assert_array_equal(zeroed.predict(obs, deterministic=True)[0], np.zeros((6, 1), np.float32))
    stochastic = zeroed.predict(obs, deterministic=False)[0]                   # exploration noise is kept
    assert np.abs(stochastic).max() > 0.0
    if algo == "sac":                                       # log σ starts at the file's log_std_init (SB3 ignores it)
        import torch

        _, log_std, _ = zeroed.actor.get_action_dist_params(torch.as_tensor(obs))
        np.testing.assert_allclose(log_std.detach().numpy(), cfg.policy_kwargs["log_std_init"], atol=1e-6)
    venv.close()


def test_a_task_physics_step_reaches_the_env_and_old_runs_resume_at_their_step(tmp_path):
    """``TaskSpec.timestep`` becomes the env's ``physics_kwargs``; a bad step is refused; a run directory made before
    session 14 (no timestep in its config) resumes at the paper profile's old 125 µs, a fast-fidelity one at its
    profile's step."""
    from train import rl

    task = sb3.TaskSpec(timestep=1.25e-4)
    assert task.env_kwargs()["physics_kwargs"] == {"timestep": 1.25e-4}
    assert "physics_kwargs" not in sb3.TaskSpec().env_kwargs()
    assert sb3.TaskSpec.from_dict(task.to_dict()) == task
    with pytest.raises(ValueError, match="divide"):
        sb3.TaskSpec(timestep=3e-4)
    for fidelity, expected in (("paper", rl.OLD_PAPER_TIMESTEP), ("fast", None)):
        old = sb3.TaskSpec(fidelity=fidelity).to_dict()
        del old["timestep"]
        (tmp_path / "config.json").write_text(json.dumps({"algo": "ppo", "seed": 0, "task": old}))
        assert rl._stored_config(tmp_path)["flat"]["timestep"] == expected
    assert rl.build_parser().parse_args(["--out", "x", "--timestep", "6.25e-5"]).timestep == 6.25e-5
