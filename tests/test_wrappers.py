"""The protocol wrappers of ``coman_run_env.wrappers``: seed schedules, residual actions, the rescaled stack, and
Gymnasium's env checker on each of them (fast fidelity, 0.5 s episodes)."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import coman_run_env  # noqa: F401 - registers ComanRun-v0
from coman_run_env.env import ComanRunEnv
from coman_run_env.wrappers import (
    DEFAULT_RESIDUAL_SCALE,
    ResidualAction,
    SeedSchedule,
    command_slice,
    speed_law_values,
    wrap_protocol,
)

FAST = dict(fidelity="fast", duration=0.5, speed_profile="random", control_dt=0.05)


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*different from the unwrapped version.*")
        warnings.filterwarnings("ignore", message="parameter set was made for fidelity")
        yield


class _SeedProbe(gym.Env):
    """Minimal env recording the seeds it is reset with."""

    observation_space = gym.spaces.Box(-1, 1, (1,))
    action_space = gym.spaces.Box(-1, 1, (1,))

    def __init__(self):
        self.seeds = []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.seeds.append(seed)
        return np.zeros(1, np.float32), {}

    def step(self, action):
        return np.zeros(1, np.float32), 0.0, True, False, {}


def _seeds(base=0, rank=0, session=0, n=5, reset_seed=None):
    probe = _SeedProbe()
    env = SeedSchedule(probe, base_seed=base, rank=rank, session=session)
    env.reset(seed=reset_seed)
    for _ in range(n - 1):
        env.reset()
    return probe.seeds


# ------------------------------------------------------------------------------------------------ SeedSchedule
def test_fixed_seed_schedule_cycles_and_rewinds():
    probe = _SeedProbe()
    env = SeedSchedule(probe, fixed_seeds=(7, 8, 9))
    for _ in range(4):
        env.reset()
    env.rewind()
    env.reset()
    assert probe.seeds == [7, 8, 9, 7, 7]


def test_fixed_seed_schedule_runs_an_explicit_seed_once_then_restarts():
    probe = _SeedProbe()
    env = SeedSchedule(probe, fixed_seeds=(7, 8))
    env.reset()
    env.reset(seed=123)
    env.reset()
    assert probe.seeds == [7, 123, 7]


def test_training_seed_schedules_of_different_runs_workers_and_sessions_do_not_share_episodes():
    # SB3 alone seeds worker k of run seed s with s + k, so (s, worker 1) would replay (s + 1, worker 0)
    assert _seeds(0, 0) == _seeds(0, 0)
    assert not set(_seeds(0, 1, reset_seed=1)) & set(_seeds(1, 0, reset_seed=1))
    assert not set(_seeds(0, 1)) & set(_seeds(1, 0))
    assert not set(_seeds(0, 0, session=0)) & set(_seeds(0, 0, session=1))
    assert len(set(_seeds(0, 0, n=50))) == 50


def test_an_explicit_seed_restarts_the_training_schedule_in_its_own_stream():
    assert _seeds(reset_seed=5) == _seeds(reset_seed=5)
    assert not set(_seeds(reset_seed=5)) & set(_seeds(reset_seed=6))
    assert not set(_seeds(reset_seed=5)) & set(_seeds())


def test_seed_schedule_refuses_an_empty_fixed_list_and_negative_seeds():
    with pytest.raises(ValueError, match="empty"):
        SeedSchedule(_SeedProbe(), fixed_seeds=())
    with pytest.raises(ValueError, match="base_seed"):
        SeedSchedule(_SeedProbe(), base_seed=-1)


# ------------------------------------------------------------------------------------------------ ResidualAction
class _Recorder(gym.ActionWrapper):
    """Records the actions the env receives."""

    def __init__(self, env):
        super().__init__(env)
        self.sent = []

    def action(self, action):
        self.sent.append(np.asarray(action, dtype=np.float64).copy())
        return action


def test_zero_residual_sends_the_commanded_speed_and_the_box_is_a_fraction_of_the_env_box():
    inner = _Recorder(gym.make("ComanRun-v0", **FAST))
    env = ResidualAction(inner)
    low, high = inner.action_space.low, inner.action_space.high
    np.testing.assert_allclose(env.action_space.high, DEFAULT_RESIDUAL_SCALE * (high - low) / 2, rtol=1e-6)
    np.testing.assert_allclose(env.action_space.low, -env.action_space.high)
    obs, info = env.reset(seed=2)
    for _ in range(3):
        cmd = float(obs[command_slice(inner)][0])
        obs, *_ = env.step(np.zeros(1, np.float32))
        assert inner.sent[-1][0] == pytest.approx(cmd, abs=1e-6)
    env.step(env.action_space.high)
    assert inner.sent[-1][0] <= high[0] + 1e-6            # clipped to the env's box


def test_zero_residual_in_params_mode_sends_the_speed_laws_of_the_command():
    inner = _Recorder(gym.make("ComanRun-v0", action_mode="params", **FAST))
    env = ResidualAction(inner)
    obs, _ = env.reset(seed=4)
    cmd = float(obs[command_slice(inner)][0])
    env.step(np.zeros(env.action_space.shape, np.float32))
    expected = np.clip(speed_law_values(inner, cmd), inner.action_space.low, inner.action_space.high)
    np.testing.assert_allclose(inner.sent[-1], expected, rtol=1e-6)


def test_residual_action_needs_a_box_and_a_command_slice():
    class NoCommand(_SeedProbe):
        observation_structure = {"joint_angles": slice(0, 1)}

    with pytest.raises(KeyError, match="commanded_speed"):
        ResidualAction(NoCommand())
    with pytest.raises(ValueError, match="scale"):
        ResidualAction(gym.make("ComanRun-v0", **FAST), scale=0.0)


# ------------------------------------------------------------------------------------------------ the stack
def test_protocol_stack_acts_in_minus_one_to_one():
    env = wrap_protocol(gym.make("ComanRun-v0", **FAST), residual=True)
    assert isinstance(env.action_space, gym.spaces.Box)
    np.testing.assert_array_equal(env.action_space.low, -1.0)
    np.testing.assert_array_equal(env.action_space.high, 1.0)
    assert isinstance(env.env, ResidualAction) and isinstance(env.env.env, SeedSchedule)


@pytest.mark.parametrize("make", [
    pytest.param(lambda e: SeedSchedule(e, base_seed=3, rank=1), id="seed-schedule"),
    pytest.param(lambda e: SeedSchedule(e, fixed_seeds=(10, 11)), id="fixed-seed-schedule"),
    pytest.param(lambda e: ResidualAction(e), id="residual-speed"),
    pytest.param(lambda e: wrap_protocol(e, residual=True), id="protocol-stack"),
])
def test_every_wrapper_passes_the_gymnasium_env_checker(make):
    env = make(gym.make("ComanRun-v0", **FAST))
    try:
        check_env(env, skip_render_check=True)
    finally:
        env.close()


def test_residual_params_mode_passes_the_gymnasium_env_checker():
    env = ResidualAction(gym.make("ComanRun-v0", action_mode="params", **FAST))
    try:
        check_env(env, skip_render_check=True)
    finally:
        env.close()


@pytest.mark.parametrize("mode", ["speed_residual", "params_residual"])
def test_the_protocols_zero_action_reaches_the_env_as_exactly_zero_and_its_edges_stay_in_the_box(mode):
    env = wrap_protocol(ComanRunEnv(action_mode=mode, fidelity="paper", duration=1.0), schedule=False)  # tracking.json
    box = env.unwrapped.action_space
    for a, check in ((0.0, lambda x: np.all(x == 0.0)), (1.0, lambda x: np.all(x <= box.high)),
                     (-1.0, lambda x: np.all(x >= box.low))):
        x = np.full(env.action_space.shape, a, np.float32)
        w = env
        while w is not env.unwrapped:
            if isinstance(w, gym.ActionWrapper):
                x = w.action(x)
            w = w.env
        assert check(np.asarray(x)), (mode, a, x)
