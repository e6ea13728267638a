"""ComanRun-v0: Gymnasium API conformance, seeding, reward/fitness consistency and bad input (rendering:
test_env_rendering.py).

Episodes are short (``duration`` 0.1–3 s) to keep the file fast; API-only tests use fidelity "fast", tests that need
a running gait use "paper" (``GAIT``).
"""

from __future__ import annotations

import json
import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from env_helpers import FAST, GAIT, GAIT_FID, HAS_GL, quiet_fidelity_warning  # noqa: F401
from gymnasium.utils.env_checker import check_env

import coman_run_env  # noqa: F401  (registers ComanRun-v0)
from coman_run_env import env_params
from coman_run_env import layout as L
from coman_run_env.env import (
    N_OBS,
    OBS_LAYOUT,
    REDUCED_LAW_BOUNDS,
    ComanRunEnv,
    default_params,
    default_params_path,
    speed_law_action_bounds,
)
from coman_run_env.env_config import ActionConfig, EnvConfig, RenderConfig, SimConfig, TaskConfig
from coman_run_env.observation import task_layout
from coman_run_env.params import ControllerParams
from coman_run_env.simulation import simulate

FID = FAST["fidelity"]


def _run_episode(env: gym.Env, seed: int | None, actions=None, max_steps: int = 10_000):
    """Reset (with ``seed``) and step until the end; ``actions``: None = pass the command through, or a callable
    (k, obs, info) -> action. Returns (reset obs, reset info, list of (obs, reward, term, trunc, info))."""
    obs0, info0 = env.reset(seed=seed)
    out, info = [], info0
    obs = obs0
    for k in range(max_steps):
        a = [info["commanded_speed"]] if actions is None else actions(k, obs, info)
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            break
    return obs0, info0, out


# --------------------------------------------------------------------------------------------------- API conformance
def test_check_env_passes_in_speed_mode_with_rendering():
    env = gym.make("ComanRun-v0", render_mode="rgb_array" if HAS_GL else None, **FAST)
    try:
        check_env(env.unwrapped, skip_render_check=not HAS_GL)
    finally:
        env.close()


def test_check_env_passes_in_params_mode_with_rendering():
    env = gym.make("ComanRun-v0", action_mode="params", render_mode="rgb_array" if HAS_GL else None, **FAST)
    try:
        check_env(env.unwrapped, skip_render_check=not HAS_GL)
    finally:
        env.close()


def test_spaces_and_observation_structure_are_consistent():
    env = ComanRunEnv(**FAST)
    n = env.observation_space.shape[0]
    assert N_OBS == 71 and n == N_OBS + sum(b.size for b in task_layout(1))
    assert env.observation_space.dtype == np.float32
    assert env.action_space.shape == (1,)
    assert env.action_space.low[0] == 1.0 and env.action_space.high[0] == 2.0
    struct = env.observation_structure
    assert list(struct)[:len(OBS_LAYOUT)] == [s.name for s in OBS_LAYOUT]     # the state blocks first, in order
    covered = np.zeros(n, dtype=int)
    for sl in struct.values():
        covered[sl] += 1
    assert np.all(covered == 1), "the named slices must tile the observation exactly once"


def test_observation_slices_hold_the_quantities_they_name():
    env = ComanRunEnv(**GAIT)
    obs, info = env.reset(seed=1)
    for _ in range(4):
        obs, _, _, _, info = env.step([1.55])
    s, c = env.sim.sensors, env.sim.cout
    st = env.observation_structure
    np.testing.assert_array_equal(obs[st["joint_angles"]], s[L.S_Q:L.S_Q + 10].astype(np.float32))
    np.testing.assert_array_equal(obs[st["muscle_activations"]], c[L.C_ACT:L.C_ACT + 24].astype(np.float32))
    np.testing.assert_array_equal(obs[st["speed_law_values"]], c[L.C_LAWS:L.C_LAWS + 8].astype(np.float32))
    assert obs[st["forward_speed"]][0] == np.float32(info["x_velocity"])
    assert obs[st["commanded_speed"]][0] == np.float32(info["commanded_speed"])
    assert obs[st["time"]][0] == np.float32(info["t"]) and math.isclose(info["t"], 0.2, abs_tol=1e-12)
    mass = float(np.sum(env.sim.model.body_mass))
    weight_n = mass * 9.81
    np.testing.assert_allclose(obs[st["foot_forces"]] * weight_n,
                               s[[L.S_F_SOLE_R, L.S_F_TOE_R, L.S_F_SOLE_L, L.S_F_TOE_L]], rtol=1e-5, atol=1e-3)
    assert set(obs[st["gait_phase"]].tolist()) <= {0.0, 1.0}


# --------------------------------------------------------------------------------------------------- seeding
def _trajectory_bytes(env: ComanRunEnv, seed: int | None) -> tuple[bytes, list[float], dict]:
    env.action_space.seed(123 if seed is None else seed)
    obs0, info0, steps = _run_episode(env, seed, actions=lambda k, o, i: env.action_space.sample())
    blob = obs0.tobytes() + b"".join(o.tobytes() for o, *_ in steps)
    return blob, [r for _, r, *_ in steps], info0


@pytest.mark.parametrize("profile", ["constant", "random"])
def test_two_envs_seeded_alike_are_bit_identical_in_episode_one_and_two(profile):
    kw = dict(GAIT, speed_profile=profile, reset_noise_scale=0.01)
    a, b = ComanRunEnv(**kw), ComanRunEnv(**kw)
    ep1a, ep1b = _trajectory_bytes(a, 7), _trajectory_bytes(b, 7)
    assert ep1a[0] == ep1b[0] and ep1a[1] == ep1b[1]
    ep2a, ep2b = _trajectory_bytes(a, None), _trajectory_bytes(b, None)      # reset() without a seed
    assert ep2a[0] == ep2b[0] and ep2a[1] == ep2b[1]
    assert ep2a[2]["sim_seed"] != ep1a[2]["sim_seed"], "episode 2 must draw a new simulation seed"
    if profile == "random":
        assert ep2a[2]["speed_profile"] != ep1a[2]["speed_profile"]


def test_different_seeds_give_different_noise():
    a, b = ComanRunEnv(**GAIT), ComanRunEnv(**GAIT)
    ta, tb = _trajectory_bytes(a, 0), _trajectory_bytes(b, 1)
    assert ta[2]["sim_seed"] != tb[2]["sim_seed"]
    assert ta[0] != tb[0], "torque noise from different seeds must change the trajectory"


def test_reset_noise_perturbs_only_when_scaled():
    quiet, noisy = ComanRunEnv(**FAST), ComanRunEnv(**FAST, reset_noise_scale=0.05)
    o_q, _ = quiet.reset(seed=0)
    o_n, _ = noisy.reset(seed=0)
    st = quiet.observation_structure
    table_i = default_params(FID).init_state()
    assert o_q[st["joint_angles"]][L.J_HIP_R] == np.float32(table_i["q_hip_r"])
    d = np.abs(o_n[st["joint_angles"]][:6] - o_q[st["joint_angles"]][:6])
    assert np.all(d > 0) and np.all(d <= 0.05 + 1e-6)
    assert o_n[st["forward_speed"]][0] == o_q[st["forward_speed"]][0]   # waist translation is not perturbed


# --------------------------------------------------------------------------------------------------- fitness / reward
def test_passing_a_constant_command_through_reproduces_simulate():
    env = ComanRunEnv(fidelity=GAIT_FID, duration=1.0, speed_profile="constant", control_dt=0.05)
    _, info0, steps = _run_episode(env, seed=11)
    final = steps[-1][4]
    assert final["t_end"] > 0.5, "the comparison needs a non-trivial episode"
    ref = simulate(env.sim.params, env.speed_profile, duration=1.0, seed=info0["sim_seed"], fidelity=GAIT_FID)
    assert math.isclose(final["fitness"], ref.fitness.total, rel_tol=0, abs_tol=1e-9)
    for k, v in ref.fitness.components.items():
        assert math.isclose(final["fitness_components"][k], v, rel_tol=0, abs_tol=1e-9)
    assert math.isclose(final["t_end"], ref.t_end, abs_tol=1e-12)


def test_passing_a_piecewise_constant_command_through_reproduces_simulate_with_given_sim_seed():
    def profile(t):  # 1.4 m/s up to and including the 0.25 s tick, then 1.6 m/s: constant over each 50 ms step
        t = np.asarray(t, dtype=np.float64)
        return np.where(np.round(t * 1000.0) <= 250.0, 1.4, 1.6)

    env = ComanRunEnv(fidelity=GAIT_FID, duration=0.6, speed_profile=profile)
    obs, info = env.reset(seed=0, options={"sim_seed": 4242})
    assert info["sim_seed"] == 4242
    cmds, done = [], False
    while not done:
        cmds.append(info["commanded_speed"])
        obs, _, term, trunc, info = env.step([info["commanded_speed"]])
        done = term or trunc
    assert 1.4 in cmds and 1.6 in cmds, "the episode must run past the command change"
    ref = simulate(env.base_params, profile, duration=0.6, seed=4242, fidelity=GAIT_FID)
    assert math.isclose(info["fitness"], ref.fitness.total, rel_tol=0, abs_tol=1e-9)


def test_dense_return_telescopes_to_the_episodic_fitness():
    dense = ComanRunEnv(**dict(GAIT, duration=1.0), reward_mode="dense")
    epi = ComanRunEnv(**dict(GAIT, duration=1.0), reward_mode="episodic")
    _, _, sd = _run_episode(dense, seed=5)
    _, _, se = _run_episode(epi, seed=5)
    f_dense, f_epi = sd[-1][4]["fitness"], se[-1][4]["fitness"]
    assert f_dense == f_epi
    assert math.isclose(sum(r for _, r, *_ in sd), f_dense, rel_tol=1e-12, abs_tol=1e-9)
    assert all(r == 0.0 for _, r, *_ in se[:-1]) and se[-1][1] == f_epi
    assert f_dense > 0


def test_fitness_scores_the_command_not_the_action():
    """Same seed and same actions under two commands: identical physics and identical non-speed components, but a
    different speed term (it starts once the waist passes x = 3 m, hence the 3 s episodes)."""
    act = lambda k, o, i: [1.5]  # noqa: E731
    runs = {}
    for v_cmd in (1.5, 1.3):
        env = ComanRunEnv(**dict(GAIT, duration=3.0), target_speed=v_cmd)
        _, _, steps = _run_episode(env, seed=3, actions=act)
        assert all(s[4]["commanded_speed"] == v_cmd for s in steps)
        runs[v_cmd] = steps[-1]
    (obs_a, *_, info_a), (obs_b, *_, info_b) = runs[1.5], runs[1.3]
    np.testing.assert_array_equal(obs_a[:24], obs_b[:24])
    assert info_a["x_position"] > 3.0, "the robot must pass x = 3 m for the speed term to start"
    ca, cb = info_a["fitness_components"], info_b["fitness_components"]
    assert ca["speed"] != cb["speed"]
    assert {k: v for k, v in ca.items() if k != "speed"} == {k: v for k, v in cb.items() if k != "speed"}


def test_info_carries_state_and_components_so_far():
    env = ComanRunEnv(**FAST)
    _, info0 = env.reset(seed=2)
    for key in ("fidelity", "speed_profile", "params_source", "sim_seed", "profile_seed", "t", "x_velocity",
                "commanded_speed", "tracking_error", "stance_r", "stance_l", "flight", "fitness_so_far",
                "fitness_components", "unstable"):
        assert key in info0, key
    assert info0["fidelity"] == FID and info0["speed_profile"] == "constant(1.5)"
    _, _, _, _, info = env.step([1.5])
    assert math.isclose(sum(info["fitness_components"].values()), info["fitness_so_far"], rel_tol=1e-12)
    assert math.isclose(info["tracking_error"], info["x_velocity"] - 1.5, abs_tol=1e-12)
    assert "fitness" not in info or info["fell"]


# --------------------------------------------------------------------------------------------------- episode end
def test_truncates_at_duration_when_control_dt_does_not_divide_it():
    env = ComanRunEnv(fidelity=GAIT_FID, duration=0.1, control_dt=0.03)
    env.reset(seed=0)
    times, done, info = [], False, {}
    while not done:
        _, _, term, trunc, info = env.step([1.5])
        times.append(info["t"])
        done = term or trunc
    assert trunc and not term
    assert np.allclose(times, [0.03, 0.06, 0.09, 0.1])
    assert "fitness" in info and math.isclose(info["t_end"], 0.1)


def test_step_after_the_end_requires_reset():
    env = ComanRunEnv(fidelity=FID, duration=0.1, speed_profile="constant")
    _run_episode(env, seed=0)
    with pytest.raises(RuntimeError, match="reset"):
        env.step([1.5])


def test_unstable_episode_terminates_cleanly():
    """An absurd initial waist speed drives the state to the instability check: the episode terminates with
    info['unstable'], finite obs and reward, and the exact fitness."""
    env = ComanRunEnv(fidelity=FID, duration=0.5, speed_profile="constant", control_dt=0.05)
    obs, info = env.reset(seed=0, options={"initial_speed": 1.0e9})
    steps = []
    for _ in range(20):
        obs, r, term, trunc, info = env.step([1.5])
        steps.append((obs, r))
        if term or trunc:
            break
    assert term and info["unstable"] and info["status"] == L.ST_UNSTABLE
    assert all(np.all(np.isfinite(o)) and math.isfinite(r) for o, r in steps)
    assert env.observation_space.contains(obs)
    assert math.isfinite(info["fitness"])


# --------------------------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_action_raises_value_error(bad):
    env = ComanRunEnv(**FAST)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(np.array([bad], dtype=np.float32))


def test_wrong_action_shape_raises_value_error():
    env = ComanRunEnv(**FAST)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step([1.5, 1.5])


def test_out_of_box_actions_are_clipped_and_flagged():
    a, b = ComanRunEnv(**GAIT), ComanRunEnv(**GAIT)
    a.reset(seed=0)
    b.reset(seed=0)
    oa, ra, *_, ia = a.step([7.0])
    ob, rb, *_, ib = b.step([2.0])
    assert ia["action_clipped"] and not ib["action_clipped"]
    np.testing.assert_array_equal(oa, ob)
    assert ra == rb
    _, _, *_, ic = a.step(np.array([0.2]))
    assert ic["action_clipped"]


def test_unknown_kwargs_and_mode_names_raise_at_make_time():
    with pytest.raises(TypeError):
        gym.make("ComanRun-v0", no_such_option=1)
    for kw in ({"action_mode": "torque"}, {"reward_mode": "sparse"}, {"fidelity": "exact"},
               {"speed_profile": "sine"}, {"render_mode": "ansi"}, {"control_dt": 0.0015}, {"control_dt": 0.0},
               {"duration": -1.0}, {"target_speed": float("nan")}, {"reset_noise_scale": -0.1},
               {"camera": "no_such_camera"}, {"width": 0}, {"params": 3.0}, {"fitness_variant": "other"},
               {"action_mode": "params", "params_startup": "never"}):
        with pytest.raises(ValueError):
            gym.make("ComanRun-v0", **kw)


def test_unknown_reset_option_raises_value_error():
    env = ComanRunEnv(**FAST)
    with pytest.raises(ValueError, match="reset option"):
        env.reset(seed=0, options={"speed": 1.5})


def test_params_file_for_another_fidelity_warns(tmp_path):
    p = tmp_path / "fast_set.json"
    d = ControllerParams.paper().to_dict()
    d["fidelity"] = "fast"
    p.write_text(json.dumps(d))
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        ComanRunEnv(params=str(p), fidelity="paper", duration=0.1)
    assert any("made for fidelity 'fast'" in str(w.message) for w in rec)


# --------------------------------------------------------------------------------------------------- reset options
def test_reset_options_apply_to_one_episode():
    env = ComanRunEnv(**FAST)
    obs, info = env.reset(seed=0, options={"target_speed": 1.3, "initial_speed": 1.2, "params": {"G_HAM": 1.5}})
    st = env.observation_structure
    assert info["speed_profile"] == "constant(1.3)" and info["commanded_speed"] == 1.3
    assert obs[st["forward_speed"]][0] == np.float32(1.2)
    assert env.sim.params["G_HAM"] == 1.5
    obs, info = env.reset()
    assert info["speed_profile"] == "constant(1.5)"
    assert env.sim.params["G_HAM"] == env.base_params["G_HAM"] != 1.5
    assert obs[st["forward_speed"]][0] == np.float32(env.base_params["vx_w"])


def test_time_varying_profile_uses_time_varying_scoring_and_constant_option_switches_back():
    env = ComanRunEnv(fidelity=FID, duration=0.3, speed_profile="steps")
    env.reset(seed=0)
    sim = env.sim
    assert not sim.constant_command
    env.reset(seed=0, options={"target_speed": 1.5})
    assert env.sim is sim, "one Simulation serves both scoring modes"
    assert sim.constant_command


def test_switching_the_scoring_mode_back_and_forth_keeps_episodes_reproducible():
    """An episode after a scoring-mode switch of the one Simulation equals the same episode of a fresh env."""
    kw = dict(fidelity=GAIT_FID, duration=0.3, speed_profile="steps")
    switched, fresh = ComanRunEnv(**kw), ComanRunEnv(**kw)
    _run_episode(switched, seed=0)
    switched.reset(seed=1, options={"target_speed": 1.4})
    assert switched.sim.constant_command
    _, info_s, steps_s = _run_episode(switched, seed=2)
    _, info_f, steps_f = _run_episode(fresh, seed=2)
    assert not switched.sim.constant_command and info_s["sim_seed"] == info_f["sim_seed"]
    assert [r for _, r, *_ in steps_s] == [r for _, r, *_ in steps_f]
    assert b"".join(o.tobytes() for o, *_ in steps_s) == b"".join(o.tobytes() for o, *_ in steps_f)


@pytest.mark.parametrize("profile", ["steps", "random", "fig3"])
def test_named_profiles_stay_in_the_tracking_range(profile):
    env = ComanRunEnv(fidelity=FID, duration=70.0, speed_profile=profile)
    env.reset(seed=4)
    v = env.speed_profile(np.linspace(0.0, 70.0, 7001))
    assert v.min() >= 1.25 - 1e-12 and v.max() <= 1.70 + 1e-12
    assert v.max() - v.min() > 0.1


# --------------------------------------------------------------------------------------------------- parameters
def test_default_params_fallback_order(tmp_path, monkeypatch):
    assert default_params_path("paper").name in ("tracking.json", "paper.json")
    monkeypatch.setattr(env_params, "assets_dir", lambda: tmp_path)
    (tmp_path / "params").mkdir()
    assert default_params_path("fast") is None
    d = ControllerParams.paper().to_dict()
    (tmp_path / "params" / "paper.json").write_text(json.dumps(d))
    assert default_params_path("fast").name == "paper.json"
    (tmp_path / "params" / "fast.json").write_text(json.dumps({**d, "fidelity": "fast"}))
    assert default_params_path("fast").name == "fast.json"
    (tmp_path / "params" / "tracking.json").write_text(json.dumps({**d, "fidelity": "fast"}))
    assert default_params_path("fast").name == "tracking.json"
    assert default_params_path("paper").name == "paper.json"     # tracking.json records another fidelity
    assert default_params("fast").fidelity == "fast"


def test_params_action_bounds_cover_reduced_bounds_and_shipped_laws():
    p = ControllerParams.paper()
    low, high = speed_law_action_bounds(p)
    for i, b in enumerate(REDUCED_LAW_BOUNDS):
        assert low[i] <= b.low and high[i] >= b.high
    for v in np.linspace(1.0, 2.0, 11):
        laws = p.speed_laws(float(v))
        assert np.all(laws >= low - 1e-12) and np.all(laws <= high + 1e-12)
    # the k_HFL2 law of the paper set exceeds the reduced bound at high speed, so the union is wider there
    assert high[L.SPEED_LAW_NAMES.index("k_HFL2")] > 12.0


def test_params_mode_action_sets_the_law_values_the_controller_uses():
    env = ComanRunEnv(action_mode="params", params_startup="action", **FAST)
    env.reset(seed=0)
    a = 0.5 * (env.action_space.low + env.action_space.high)
    obs, *_ = env.step(a)
    np.testing.assert_allclose(obs[env.observation_structure["speed_law_values"]], a, rtol=1e-6)


def test_params_mode_holds_the_laws_at_v_c_until_the_6th_strike_like_speed_mode():
    """Default params_startup="hold": before the 6th strike the action is ignored, as the speed command is, so the
    run is bit-identical to speed mode's up to there; from that strike on the controller uses the action."""
    kw = dict(FAST, duration=3.0, speed_profile="constant", target_speed=1.3)
    speed_env = ComanRunEnv(action_mode="speed", **kw)
    hold_env = ComanRunEnv(action_mode="params", **kw)
    early_env = ComanRunEnv(action_mode="params", params_startup="action", **kw)
    p = hold_env.sim.params
    a = p.speed_laws(1.3).astype(np.float32)
    at_v_c = p.speed_laws(p.v_c)
    assert np.abs(a - at_v_c).max() > 0.05                  # the laws at 1.3 and at v_c differ
    for e in (speed_env, hold_env, early_env):
        e.reset(seed=4)
    sl = hold_env.observation_structure["speed_law_values"]
    n_before = n_after = 0
    for k in range(50):
        o_s, _, term_s, *_ = speed_env.step(np.array([1.3], dtype=np.float32))
        o_h, _, term_h, *_ = hold_env.step(a)
        if k == 0:                                           # "action": the action is used from the first tick
            o_e, *_ = early_env.step(a)
            np.testing.assert_allclose(o_e[sl], a, rtol=1e-6)
            assert not np.array_equal(early_env.sim.qpos, speed_env.sim.qpos)
        if term_s or term_h:
            break
        if hold_env.sim.cout[L.C_N_STRIKES] < 6:
            n_before += 1
            np.testing.assert_array_equal(hold_env.sim.qpos, speed_env.sim.qpos)
            np.testing.assert_allclose(o_h[sl], at_v_c, rtol=1e-6)       # float32 observations
        else:
            n_after += 1
            np.testing.assert_allclose(o_h[sl], a, rtol=1e-6)
    assert n_before >= 10 and n_after >= 5


# --------------------------------------------------------------------------------------------------- configuration
def test_a_config_builds_the_same_env_as_the_flat_keywords():
    cfg = EnvConfig(task=TaskConfig(speed_profile="random", duration=0.3), sim=SimConfig(fidelity=GAIT_FID))
    a = ComanRunEnv(config=cfg)
    b = gym.make("ComanRun-v0", speed_profile="random", duration=0.3, fidelity=GAIT_FID).unwrapped
    assert a.config == b.config
    ta, tb = _trajectory_bytes(a, 5), _trajectory_bytes(b, 5)
    assert ta[0] == tb[0] and ta[1] == tb[1]


def test_flat_keywords_replace_fields_of_a_given_config():
    cfg = EnvConfig(task=TaskConfig(target_speed=1.3, duration=0.2), action=ActionConfig(control_dt=0.02))
    env = ComanRunEnv(config=cfg, target_speed=1.6, fidelity=FID)
    assert env.config.task == TaskConfig(target_speed=1.6, duration=0.2)
    assert env.config.sim.fidelity == FID and env.control_dt == 0.02
    assert (env.target_speed, env.duration) == (1.6, 0.2)
    assert EnvConfig.from_kwargs(**env.config.to_kwargs()) == env.config


def test_config_groups_check_their_values_and_unknown_keywords_raise_type_error():
    bad = (lambda: TaskConfig(reward_mode="sparse"), lambda: TaskConfig(speed_profile="sine"),
           lambda: ActionConfig(control_dt=0.0015), lambda: ActionConfig(action_mode="torque"),
           lambda: SimConfig(fidelity="exact"), lambda: RenderConfig(width=0), lambda: RenderConfig(render_mode="ansi"))
    for make in bad:
        with pytest.raises(ValueError, match="must be|expected one of"):
            make()
    with pytest.raises(TypeError, match="no_such_option"):
        ComanRunEnv(no_such_option=1)


def test_pickled_env_built_from_a_config_keeps_it():
    cfg = EnvConfig(task=TaskConfig(speed_profile="steps", duration=0.2), sim=SimConfig(fidelity=FID))
    clone = pickle.loads(pickle.dumps(ComanRunEnv(config=cfg, reward_mode="episodic")))
    assert clone.config == EnvConfig.from_kwargs(cfg, reward_mode="episodic")


# --------------------------------------------------------------------------------------------------- vector, pickle
@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec_runs(mode):
    venv = gym.make_vec("ComanRun-v0", num_envs=2, vectorization_mode=mode, **dict(FAST, duration=0.2))
    try:
        obs, info = venv.reset(seed=0)
        assert obs.shape == (2, N_OBS + sum(b.size for b in task_layout(1))) and obs.dtype == np.float32
        assert info["sim_seed"][0] != info["sim_seed"][1]
        for _ in range(5):
            obs, r, term, trunc, info = venv.step(np.full((2, 1), 1.5, dtype=np.float32))
            assert np.all(np.isfinite(obs)) and r.shape == (2,)
    finally:
        venv.close()


def test_env_pickles_and_closes_twice():
    env = gym.make("ComanRun-v0", **FAST)
    clone = pickle.loads(pickle.dumps(env))
    o1, i1 = env.reset(seed=9)
    o2, i2 = clone.reset(seed=9)
    np.testing.assert_array_equal(o1, o2)
    assert i1["sim_seed"] == i2["sim_seed"]
    env.close()
    env.close()
    clone.close()
    clone.close()


def test_docstring_params_table_matches_the_computed_bounds():
    """The Action Space table of the class docstring lists the paper set's law ranges and Box bounds; keep it true."""
    import re

    p = ControllerParams.paper()
    low, high = speed_law_action_bounds(p)
    v = np.linspace(1.0, 2.0, 201)
    laws = np.array([p.speed_laws(float(x)) for x in v])
    row = (r"\| (\d)   \| \S+(?: \(tau\))?\s+\| \[[^]]+\]\s+"        # num, name, reduced bounds
           r"\| \[([^,]+), ([^]]+)\]\s+\| (\S+)\s+\| (\S+)\s+\|")       # law range, Box low, Box high
    rows = re.findall(row, ComanRunEnv.__doc__)
    assert len(rows) == 8
    for i, lo_law, hi_law, lo_box, hi_box in rows:
        k = int(i)
        for text, value in ((lo_law, laws[:, k].min()), (hi_law, laws[:, k].max()), (lo_box, low[k]),
                            (hi_box, high[k])):
            assert float(text) == pytest.approx(value, rel=5e-4, abs=1e-12), (L.SPEED_LAW_NAMES[k], text, value)


def test_pickled_env_keeps_every_constructor_argument():
    kw = dict(action_mode="params", speed_profile="steps", target_speed=1.4, reward_mode="episodic", fidelity="fast",
              control_dt=0.02, duration=0.3, reset_noise_scale=0.01, torque_noise=False, stim_noise=True,
              fitness_variant="paper", width=64, height=48, camera="track")
    clone = pickle.loads(pickle.dumps(ComanRunEnv(**kw)))
    assert {k: clone._ezpickle_kwargs[k] for k in kw} == kw
    assert (clone.action_mode, clone.reward_mode, clone.control_dt, clone.duration) == ("params", "episodic", 0.02, 0.3)
    assert clone.sim.stim_noise and not clone.sim.torque_noise
