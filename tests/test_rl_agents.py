"""Learner factories: every algorithm builds from its hyperparameter file, survives save/load with its
VecNormalize, and can start at the baseline (zero action mean) for residual control. Fast fidelity, 1 s episodes,
64 training steps."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from baselines.rl.agents import ALGOS, is_off_policy, make_agent
from baselines.rl.envs import make_vec_env
from baselines.rl.hyperparams import load_hyperparams, parse_hyperparams
from baselines.rl.protocol import LEGACY_TASK, TaskSpec, with_task

TASK = TaskSpec(**LEGACY_TASK, fidelity="fast", duration=1.0)
SMALL = {"ppo": {"n_steps": 32, "batch_size": 16, "n_epochs": 1},
         "ppo_lstm": {"n_steps": 32, "batch_size": 16, "n_epochs": 1},
         "sac": {"learning_starts": 16, "batch_size": 16, "buffer_size": 500},
         "tqc": {"learning_starts": 16, "batch_size": 16, "buffer_size": 500}}


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="parameter set was made for fidelity")
        yield


def test_every_algo_has_small_test_settings_and_off_policy_ones_keep_a_replay_buffer():
    assert set(SMALL) == set(ALGOS)
    assert {a for a in ALGOS if is_off_policy(a)} == {"sac", "tqc"}


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_agent_round_trips_through_save_and_load_with_its_vecnormalize(algo, tmp_path):
    from stable_baselines3.common.vec_env import VecNormalize

    cfg = parse_hyperparams(load_hyperparams(algo, "speed"))
    venv = VecNormalize(make_vec_env(TASK, 1, seed=0), **cfg.normalize)
    model = make_agent(algo, venv, cfg, seed=0, overrides=SMALL[algo])
    model.learn(64)
    model.save(tmp_path / "m.zip")
    venv.save(str(tmp_path / "vn.pkl"))
    obs = np.random.default_rng(0).normal(size=(5, venv.observation_space.shape[0])).astype(np.float32)
    a0, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
    loaded = ALGOS[algo].load(tmp_path / "m.zip", device="cpu")
    vn = VecNormalize.load(str(tmp_path / "vn.pkl"), make_vec_env(TASK, 1))
    a1, _ = loaded.predict(vn.normalize_obs(obs), deterministic=True)
    np.testing.assert_array_equal(a0, a1)
    venv.close()


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_zero_action_mean_starts_the_residual_agent_at_the_baseline(algo):
    cfg = parse_hyperparams(load_hyperparams(algo, "speed"))
    venv = make_vec_env(with_task(TASK, residual=True), 1, seed=0)
    obs = np.random.default_rng(1).normal(size=(6, venv.observation_space.shape[0])).astype(np.float32)
    plain = make_agent(algo, venv, cfg, seed=0)
    assert np.abs(plain.predict(obs, deterministic=True)[0]).max() > 1e-3      # a random correction by default
    zeroed = make_agent(algo, venv, cfg, seed=0, zero_action_mean=True)
    np.testing.assert_array_equal(zeroed.predict(obs, deterministic=True)[0], np.zeros((6, 1), np.float32))
    stochastic = zeroed.predict(obs, deterministic=False)[0]                   # exploration noise is kept
    assert np.abs(stochastic).max() > 0.0
    if is_off_policy(algo):                                 # log σ starts at the file's log_std_init (SB3 ignores it)
        import torch

        _, log_std, _ = zeroed.actor.get_action_dist_params(torch.as_tensor(obs))
        np.testing.assert_allclose(log_std.detach().numpy(), cfg.policy_kwargs["log_std_init"], atol=1e-6)
    venv.close()


def test_unknown_algo_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown algo"):
        make_agent("a2c", make_vec_env(TASK, 1), parse_hyperparams({}))


BENCHMARK_ENTRIES = [(algo, mode) for algo in sorted(ALGOS) for mode in ("speed_residual", "params_residual")]


@pytest.mark.parametrize(("algo", "mode"), BENCHMARK_ENTRIES)
def test_every_benchmark_entry_builds_at_the_baseline_and_takes_a_training_step(algo, mode):
    # The benchmark's own hyperparameters (gSDE for SAC/TQC, frame history for PPO) with their residual task: the
    # agent starts with deterministic action 0 (the law itself) and learns without error.
    cfg = parse_hyperparams(load_hyperparams(algo, mode))
    venv = make_vec_env(TaskSpec(action_mode=mode, fidelity="fast", duration=2.0), 1, seed=0)
    model = make_agent(algo, venv, cfg, seed=0, overrides=SMALL[algo], zero_action_mean=True)
    obs = np.random.default_rng(2).normal(size=(4, venv.observation_space.shape[0])).astype(np.float32)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0],
                                  np.zeros((4, venv.action_space.shape[0]), np.float32))
    model.learn(64)
    venv.close()
