"""The CMA-ES baseline's linear policy: its observation scale, its clipping, and the search's common episodes."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from baselines.rl.linear import SIGMA_FLOOR_SHARE, Z_CLIP, LinearPolicy, observation_scale
from baselines.rl.protocol import PROTOCOL
from coman_run_env.observation import observation_structure

STRUCTURE = observation_structure(1, False)
N_OBS = max(sl.stop for sl in STRUCTURE.values())
ACTION = STRUCTURE["last_action"]
MUSCLES = STRUCTURE["muscle_activations"]


def _law_statistics() -> tuple[np.ndarray, np.ndarray]:
    """Observation statistics shaped like the law's: the last action never moves, one muscle barely does."""
    rng = np.random.default_rng(0)
    mean = rng.normal(size=N_OBS)
    sd = rng.uniform(0.1, 1.0, size=N_OBS)
    sd[ACTION] = 0.0
    sd[MUSCLES.start] = 1e-4
    return mean, sd


def test_observation_scale_takes_the_last_action_at_its_range():
    mu, sigma = observation_scale(*_law_statistics(), STRUCTURE)
    assert mu[ACTION].tolist() == [0.0] and sigma[ACTION].tolist() == [1.0]


def test_observation_scale_floors_a_still_observation_at_a_share_of_its_block():
    mean, sd = _law_statistics()
    mu, sigma = observation_scale(mean, sd, STRUCTURE)
    assert sigma[MUSCLES.start] == pytest.approx(SIGMA_FLOOR_SHARE * sd[MUSCLES].max())
    moving = np.ones(N_OBS, dtype=bool)
    moving[[MUSCLES.start, ACTION.start]] = False
    np.testing.assert_array_equal(sigma[moving], sd[moving])
    np.testing.assert_array_equal(mu[moving], mean[moving])


def test_observation_scale_rejects_a_structure_that_misses_values():
    mean, sd = _law_statistics()
    with pytest.raises(ValueError, match="covers"):
        observation_scale(np.append(mean, 0.0), np.append(sd, 1.0), STRUCTURE)
    with pytest.raises(ValueError, match="shape"):
        observation_scale(mean, sd[:-1], STRUCTURE)


def _policy(weights: dict[int, float], bias: float = 0.0) -> LinearPolicy:
    mu, sigma = observation_scale(*_law_statistics(), STRUCTURE)
    theta = np.zeros(LinearPolicy.size(N_OBS, 1))
    for i, w in weights.items():
        theta[i] = w
    theta[-1] = bias
    return LinearPolicy(theta, mu, sigma, 1)


def test_zero_parameters_are_the_law_whatever_the_observation():
    pol = _policy({})
    obs = np.random.default_rng(1).normal(scale=1e6, size=N_OBS)
    assert pol.act(obs).tolist() == [0.0]


def test_normalised_observation_is_clipped():
    pol = _policy({0: 0.01})
    far = pol.mu.copy()
    far[0] += 1e3 * pol.sigma[0]
    assert float(pol.act(far)[0]) == pytest.approx(0.01 * Z_CLIP)


def test_a_small_weight_on_the_last_action_does_not_latch_the_residual():
    """Under the law's own σ of the last action (0, floored), a weight of 0.05 was a gain of 50 on a_{t-1}: the
    residual latched at ±1. Scaled by the action's range it is a gain of 0.05, and a kick dies away."""
    pol = _policy({ACTION.start: 0.05})
    obs = pol.mu.copy()
    a = 0.5
    for _ in range(20):
        obs[ACTION] = a
        a = float(pol.act(obs)[0])
    assert abs(a) < 1e-6


def test_all_candidates_of_a_generation_share_its_episodes(monkeypatch):
    import cma

    from train import linear_policy as lp

    seen: list[list[int]] = []

    def fake_run(jobs, workers):
        seen.append([j["seed"] for j in jobs])
        return [{"value": float(k), "sim_s": 1.0} for k in range(len(jobs))]

    monkeypatch.setattr(lp, "_run", fake_run)
    es = cma.CMAEvolutionStrategy(np.zeros(4), 0.01, {"seed": 1, "verbose": -9, "popsize": 5})
    state = {"es": es, "mu": np.zeros(3), "sigma": np.ones(3), "n_act": 1, "sim_s": 0.0, "generation": 0}
    args = argparse.Namespace(seed=7, episodes=2, objective="fitness", workers=0)
    for _ in range(2):
        lp._generation(state, None, args)
    first, second = seen
    assert first == lp.generation_seeds(7, 0, 2) * 5
    assert second == lp.generation_seeds(7, 1, 2) * 5
    assert len(set(first)) == 2 and not set(first) & set(second)
    assert lp.generation_seeds(8, 0, 2) != lp.generation_seeds(7, 0, 2)


def test_linear_policy_training_checkpoints_resumes_with_its_own_options_and_refuses_a_change(tmp_path, capsys):
    from train import linear_policy as lp

    out = tmp_path / "cma"
    argv = ["--fidelity", "fast", "--duration", "1", "--budget-sim-s", "6", "--checkpoint-sim-s", "3", "--popsize",
            "4", "--normalise-episodes", "1", "--eval-episodes", "1", "--seed", "3", "--out", str(out)]
    assert lp.main(argv) == 0
    first = [json.loads(x) for x in (out / "evaluations.jsonl").read_text().splitlines()]
    assert len(first) == 2 and (out / "linear.npz").is_file()
    with pytest.raises(SystemExit) as e:
        lp.main(["--out", str(out), "--resume", "--seed", "4"])
    assert e.value.code == 2 and "--seed 4 (the run has 3)" in capsys.readouterr().err
    assert lp.main(["--out", str(out), "--resume", "--budget-sim-s", "15"]) == 0
    config = json.loads((out / "config.json").read_text())["args"]
    assert config["seed"] == 3 and config["fidelity"] == "fast" and config["budget_sim_s"] == 15
    rows = [json.loads(x) for x in (out / "evaluations.jsonl").read_text().splitlines()]
    assert rows[:2] == first and len(rows) > 2 and rows[-1]["train_sim_seconds"] >= 15
    assert json.loads((out / "budget.json").read_text())["train_sim_seconds"] >= 15
    from baselines.rl.envs import make_env
    from baselines.rl.episodes import run_episode
    from baselines.rl.linear import load_linear_policy

    policy = load_linear_policy(out)
    env = make_env(policy.task, schedule=False, monitor=False, training_reward=False)
    seed, sim_seed = PROTOCOL.heldout_episodes(1, 1)[0]
    scores = [run_episode(policy, env, seed=seed, sim_seed=sim_seed).fitness for _ in range(2)]
    assert np.isfinite(scores[0]) and scores[0] == scores[1]
