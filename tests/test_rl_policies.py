"""The command-driven baseline policies and scored episodes of any ``predict`` policy (1 s episodes at paper
fidelity, where the robot does not fall, so that the episode is non-trivial)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from baselines.rl.envs import make_env
from baselines.rl.episodes import run_episode
from baselines.rl.policies import PassThroughPolicy, SpeedLawPolicy, baseline_policy
from baselines.rl.protocol import LEGACY_TASK, TaskSpec, with_task

DURATION = 1.0


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="parameter set was made for fidelity")
        yield


def test_pass_through_policy_returns_the_commanded_speed_in_rescaled_units():
    env = make_env(TaskSpec(**LEGACY_TASK, fidelity="paper", duration=DURATION), schedule=False, monitor=False)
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
    pol = SpeedLawPolicy(slice(0, 1), np.zeros(3), np.full(3, 4.0), -np.ones(3), np.ones(3), laws=laws)
    a, _ = pol.predict(np.array([1.5, 0.0]))
    np.testing.assert_allclose(a, [1.5 / 2 - 1, 3.0 / 2 - 1, 1.0], atol=1e-6)


def test_baseline_policy_follows_the_action_mode():
    task = TaskSpec(**LEGACY_TASK, fidelity="fast", duration=DURATION)
    assert isinstance(baseline_policy(make_env(task, schedule=False)), PassThroughPolicy)
    params_env = make_env(with_task(task, action_mode="params"), schedule=False)
    pol = baseline_policy(params_env)
    assert isinstance(pol, SpeedLawPolicy)
    obs, _ = params_env.reset(seed=1)
    a, _ = pol.predict(obs)
    assert a.shape == params_env.action_space.shape and np.all(np.abs(a) <= 1.0)


def test_baseline_episode_is_reproducible_and_scored_from_the_trace():
    env = make_env(TaskSpec(**LEGACY_TASK, fidelity="paper", duration=DURATION), schedule=False, monitor=False)
    pol = PassThroughPolicy.from_env(env)
    a, b = run_episode(pol, env, seed=7), run_episode(pol, env, seed=7)
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())          # NaN-aware: tracking starts at t = 5 s
    assert a.steps == 20 and not a.fell and np.isfinite(a.fitness) and a.tracking_source == "trace"


def test_zero_residual_action_reproduces_the_pass_through_baseline():
    task = TaskSpec(**LEGACY_TASK, fidelity="paper", duration=DURATION)
    plain = make_env(task, schedule=False, monitor=False)
    residual = make_env(with_task(task, residual=True), schedule=False, monitor=False)

    class Zero:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros(1, np.float32), None

    a = run_episode(PassThroughPolicy.from_env(plain), plain, seed=5)
    b = run_episode(Zero(), residual, seed=5)
    assert a.fitness == b.fitness and a.steps == b.steps == 20


def test_run_episode_carries_a_recurrent_policy_state_and_flags_the_episode_start():
    env = make_env(TaskSpec(**LEGACY_TASK, fidelity="fast", duration=0.3), schedule=False, monitor=False)
    seen = []

    class Counting:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            seen.append((state, bool(episode_start[0])))
            return np.zeros(1, np.float32), (0 if state is None else state + 1)

    res = run_episode(Counting(), env, seed=0)
    assert seen[0] == (None, True)
    assert [s for s, _ in seen[1:]] == list(range(res.steps - 1)) and not any(f for _, f in seen[1:])
