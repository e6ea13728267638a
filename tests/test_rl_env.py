"""The benchmark task of ComanRun-v0: defaults, the task observation blocks, the residual action modes (zero action =
the shipped controller bit for bit), the start-up option, the training reward's scaling and the wrappers."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import coman_run_env  # noqa: F401  (registers ComanRun-v0)
from coman_run_env.env import ComanRunEnv
from coman_run_env.env_params import default_params, params_residual_half_widths
from coman_run_env.observation import observation_structure
from coman_run_env.simulation import simulate
from coman_run_env.wrappers import TRAINING_REWARD, TrainingReward

PAPER = dict(fidelity="paper", duration=4.0)


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="parameter set was made for fidelity")
        warnings.filterwarnings("ignore", message=".*symmetric and normalized.*")
        yield


def _table_rows() -> list[tuple[str, int]]:
    doc = ComanRunEnv.__doc__ or ""
    section = doc.split("## Observation Space", 1)[1].split("## Rewards", 1)[0]
    return [(m.group(1), int(m.group(2))) for m in re.finditer(r"^\s*\|\s*[\d–]+\s*\|\s*`(\w+)`\s*\|\s*(\d+)\s*\|",
                                                                   section, re.M)]


def test_default_env_is_the_tracking_task_at_footstep_steps():
    env = gym.make("ComanRun-v0")
    u = env.unwrapped
    assert u.config.task.speed_profile == "random" and u.control_dt == 0.25 and u.duration == 70.0
    assert u.fidelity == "paper" and u._base_params_source.endswith("tracking.json")
    assert env.spec.max_episode_steps == coman_run_env.MAX_EPISODE_STEPS == 280
    assert env._max_episode_steps == 280                      # the registered EpisodeDurationLimit


@pytest.mark.parametrize("dt", [0.01, 0.05, 0.25])
def test_episode_limit_follows_control_dt(dt):
    env = gym.make("ComanRun-v0", fidelity="fast", duration=70.0, control_dt=dt)
    assert env._max_episode_steps == round(70.0 / dt)


def test_observation_table_matches_observation_structure():
    rows = _table_rows()
    struct = observation_structure(1, command_preview=False)
    assert [name for name, _ in rows] == list(struct)
    assert [size for _, size in rows] == [s.stop - s.start for s in struct.values()]


def test_task_blocks_hold_what_the_fitness_scores():
    env = ComanRunEnv(action_mode="speed_residual", command_preview=True, **PAPER)
    obs, _ = env.reset(seed=4)
    for _ in range(6):
        obs, _, _, _, info = env.step([0.05])
    st, sim = env.observation_structure, env.sim
    assert obs[st["mean_speed_1s"]][0] == np.float32(sim.running_mean_speed())
    assert obs[st["mean_command_1s"]][0] == np.float32(sim.running_mean_command())
    assert obs[st["speed_estimate"]][0] == np.float32(sim.speed_estimate)
    assert obs[st["mean_speed_error_1s"]][0] == pytest.approx(
        sim.running_mean_speed() - sim.running_mean_command(), abs=1e-6)
    g = env.config.action.filter_gain
    assert obs[st["last_action"]][0] == np.float32(0.05 * (1 - (1 - g) ** 6))     # the low-passed residual
    t = info["t"] + 1e-3
    np.testing.assert_allclose(obs[st["command_preview"]], env.speed_profile(np.array([t + 0.5, t + 1.0])), rtol=1e-6)
    assert np.linalg.norm(obs[st["cpg_direction"]]) == pytest.approx(1.0, abs=1e-5)
    assert obs[st["time_since_command_change"]][0] >= 0.0


@pytest.mark.parametrize("mode", ["speed_residual", "params_residual"])
def test_zero_residual_is_the_shipped_controller_bit_for_bit(mode):
    env = ComanRunEnv(action_mode=mode, **PAPER)
    env.reset(seed=7, options={"sim_seed": 11})
    done = False
    while not done:
        _, _, term, trunc, info = env.step(np.zeros(env.action_space.shape))
        done = term or trunc
    ref = simulate(env.sim.params, env.speed_profile, duration=PAPER["duration"], seed=11, fidelity="paper")
    got = env.sim.trace()
    for key in ("x", "v", "v_ref", "v_cmd"):
        assert np.array_equal(got[key], ref.trace[key]), key
    assert info["fitness"] == ref.fitness.total


def test_a_residual_acts_only_from_the_6th_strike():
    env = ComanRunEnv(action_mode="params_residual", **PAPER)
    env.reset(seed=7, options={"sim_seed": 11})
    hw = env.action_space.high
    while env.sim.strikes < 6:
        _, _, _, _, info = env.step(hw)
    laws = env.sim.cout[coman_run_env.layout.C_LAWS: coman_run_env.layout.C_LAWS + 8]
    own = env.sim.params.speed_laws(float(env.sim.params.v_c))
    assert not np.allclose(laws, own)                         # switched: the residual acts on the laws


def test_params_residual_box_is_a_fraction_of_each_laws_span():
    p = default_params("paper")
    env = ComanRunEnv(action_mode="params_residual", **PAPER)
    np.testing.assert_allclose(env.action_space.high, params_residual_half_widths(p, 0.25).astype(np.float32))
    assert np.all(env.action_space.high > 0) and np.array_equal(env.action_space.low, -env.action_space.high)


def test_after_startup_hands_over_at_the_6th_strike_and_keeps_the_return_equal_to_the_fitness():
    env = ComanRunEnv(action_mode="speed_residual", start="after_startup", **PAPER)
    _, info = env.reset(seed=2)
    assert info["strikes"] >= 6 and info["t"] > 0.5
    total, done = 0.0, False
    while not done:
        _, r, term, trunc, info = env.step([0.0])
        total += r
        done = term or trunc
    assert total == pytest.approx(info["fitness"], abs=1e-6)


def test_training_reward_sums_to_the_linearised_speed_term():
    env = TrainingReward(ComanRunEnv(action_mode="speed_residual", start="after_startup", **PAPER))
    _, info0 = env.reset(seed=3)
    track, done = 0.0, False
    while not done:
        _, r, term, trunc, info = env.step([0.0])
        track += info["training_reward_terms"]["track"]
        assert info["training_reward_terms"]["smooth"] == 0.0 and info["training_reward_terms"]["fall"] == 0.0
        done = term or trunc
    w = TRAINING_REWARD
    n = info["tracking_ticks"] - info0["tracking_ticks"]
    sq = info["tracking_sq_sum"] - info0["tracking_sq_sum"]
    n_total = round(PAPER["duration"] / 1e-3)
    assert track == pytest.approx(w.beta * n / n_total * (1 - w.alpha * sq / n), rel=1e-9)
    msq = info["tracking_sq_sum"] / info["tracking_ticks"]
    speed = info["fitness_components"]["speed"]
    if msq > 0.025 ** 2:                                       # outside the flat top: the tangent of the Gaussian
        assert 1 - w.alpha * msq <= speed / w.beta <= 1 - w.alpha * msq + (w.alpha * msq) ** 2 / 2 + 1e-12


def test_training_reward_penalises_action_changes_and_falls():
    env = TrainingReward(ComanRunEnv(action_mode="speed_residual", fidelity="fast", duration=8.0))
    env.reset(seed=0)
    _, _, _, _, info = env.step([0.15])
    _, _, term, _, info = env.step([-0.15])
    dt = 0.25
    expected = -TRAINING_REWARD.smoothness * TRAINING_REWARD.beta * dt / 8.0 * 4.0   # Δa = 2 half-widths
    assert info["training_reward_terms"]["smooth"] == pytest.approx(expected)
    while not term:
        _, r, term, trunc, info = env.step([0.0])
        if trunc:
            pytest.skip("this episode did not fall")
    assert info["training_reward_terms"]["fall"] == -TRAINING_REWARD.fall_penalty


@pytest.mark.parametrize("mode", ["speed_residual", "params_residual"])
def test_wrapped_residual_env_passes_check_env(mode):
    env = TrainingReward(ComanRunEnv(action_mode=mode, fidelity="fast", duration=3.0, command_preview=True,
                                     start="after_startup"))
    check_env(env, skip_render_check=True)


def test_stress_task_uses_the_stress_commands():
    env = ComanRunEnv(speed_profile="stress", fidelity="fast", duration=20.0)
    env.reset(seed=0)
    v = env.speed_profile(np.linspace(0, 20, 2001))
    assert v.min() >= 1.4 - 1e-9 and v.max() <= 1.7 + 1e-9
    assert np.max(np.abs(np.diff(v))) / 0.01 <= 0.3 + 1e-6
