"""The preview track's reference policy (``PreviewLeadPolicy``), its grid search (``train.preview_lead``) and its
run directories as held-out contenders."""

from __future__ import annotations

import json
import warnings
from argparse import Namespace

import numpy as np
import pytest

from baselines.rl.envs import make_env
from baselines.rl.episodes import run_episode
from baselines.rl.heldout import load_contender
from baselines.rl.policies import PreviewLeadPolicy, ZeroResidualPolicy
from baselines.rl.preview import is_preview_run, load_preview_policy, preview_policy, preview_task
from baselines.rl.protocol import TaskSpec
from eval.compare import run_label
from train import preview_lead


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="parameter set was made for fidelity")
        warnings.filterwarnings("ignore", message="Mean of empty slice")
        yield


def _policy(**kw: float) -> PreviewLeadPolicy:
    # observation: [command, preview(t + 0.5), preview(t + 1)]; residual box ±0.15 m/s, agent box [-1, 1]
    return PreviewLeadPolicy(slice(0, 1), slice(1, 3), np.array([-0.15]), np.array([0.15]), -np.ones(1), np.ones(1),
                             **kw)


def test_preview_lead_adds_offset_plus_gain_times_the_previewed_change():
    obs = np.array([1.40, 1.45, 1.55])
    a, state = _policy(offset=0.01, gain=0.5, horizon=1.0).predict(obs)
    assert state is None and a.dtype == np.float32
    assert a[0] == pytest.approx((0.01 + 0.5 * (1.55 - 1.40)) / 0.15, abs=1e-6)
    b, _ = _policy(offset=0.0, gain=1.0, horizon=0.5).predict(np.stack([obs, obs]))
    np.testing.assert_allclose(b[:, 0], (1.45 - 1.40) / 0.15, atol=1e-6)


def test_preview_lead_clips_to_the_residual_box_and_rejects_a_horizon_it_cannot_see():
    a, _ = _policy(offset=0.0, gain=2.0, horizon=1.0).predict(np.array([1.25, 1.5, 1.7]))
    assert a[0] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="preview times"):
        _policy(horizon=0.75)


def test_preview_lead_with_zero_offset_and_gain_is_the_law_bit_for_bit():
    task = preview_task(fidelity="paper", duration=1.0)
    policy, env = preview_policy(task, 0.0, 0.0, 1.0)
    a = run_episode(policy, env, seed=4)
    b = run_episode(ZeroResidualPolicy(env.action_space.shape), env, seed=4)
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())


def test_preview_lead_needs_the_preview_observation():
    env = make_env(TaskSpec(fidelity="fast", duration=1.0), schedule=False, monitor=False)
    with pytest.raises(ValueError, match="command_preview"):
        PreviewLeadPolicy.from_env(env)


def test_grid_puts_the_law_first_and_tries_gain_zero_once():
    args = Namespace(offsets="0,0.015", gains="0,1", horizons="0.5,1")
    assert preview_lead.candidates(args) == [(0.0, 0.0, 1.0), (0.0, 1.0, 0.5), (0.0, 1.0, 1.0), (0.015, 0.0, 1.0),
                                             (0.015, 1.0, 0.5), (0.015, 1.0, 1.0)]


def test_choice_is_the_smallest_paired_rms_that_keeps_the_fitness():
    rows = [{"d_rms": 0.0, "d_fitness": 0.0}, {"d_rms": -0.02, "d_fitness": -5.0},
            {"d_rms": -0.01, "d_fitness": 3.0}, {"d_rms": float("nan"), "d_fitness": 9.0}]
    assert preview_lead.choose(rows) is rows[2]
    assert preview_lead.choose(rows[:2]) is rows[0]


def test_grid_run_writes_a_contender_that_the_benchmark_scores_in_a_row_of_its_own(tmp_path):
    out = tmp_path / "preview_lead"
    assert preview_lead.main(["--fidelity", "fast", "--duration", "1", "--episodes", "2", "--offsets", "0",
                              "--gains", "0,1", "--horizons", "1", "--out", str(out)]) == 0
    assert is_preview_run(out)
    task, numbers = load_preview_policy(out)
    assert task.command_preview and set(numbers) == {"offset", "gain", "horizon"}
    assert len(json.loads((out / "grid.json").read_text())["rows"]) == 2
    policy, env = load_contender(str(out), TaskSpec(fidelity="fast", duration=1.0))
    assert isinstance(policy, PreviewLeadPolicy) and "command_preview" in env.unwrapped.observation_structure
    assert run_label(out)[0] == "PREVIEW_LEAD (speed_residual, preview)"
    with pytest.raises(SystemExit, match="already holds a run"):
        preview_lead.main(["--fidelity", "fast", "--duration", "1", "--episodes", "1", "--out", str(out)])


def test_benchmark_compares_each_row_with_the_reference_on_the_same_episodes(tmp_path):
    from eval.compare import run_benchmark

    runs = []
    for name, gains in (("a", "1"), ("b", "0.5")):
        out = tmp_path / name
        preview_lead.main(["--fidelity", "fast", "--duration", "6", "--episodes", "1", "--offsets", "0.01",
                           "--gains", gains, "--horizons", "1", "--out", str(out)])
        runs.append(str(out))
    report = run_benchmark(runs[:1], fidelity="fast", duration=6.0, workers=0, out=tmp_path / "bench", n_commands=2,
                           n_noise=1, reference=runs[1])
    row = report["rows"]["PREVIEW_LEAD (speed_residual, preview)"]
    assert report["reference"]["run"] == runs[1] and row["against_reference"]["episodes"] == 2
    assert "against PREVIEW_LEAD" in (tmp_path / "bench" / "benchmark.md").read_text()


def test_fixed_seed_comparison_scores_a_preview_run_like_a_trained_one(tmp_path):
    from eval.compare import run_compare

    out = tmp_path / "preview"
    preview_lead.main(["--fidelity", "fast", "--duration", "1", "--episodes", "1", "--offsets", "0.01", "--gains", "0",
                       "--horizons", "1", "--out", str(out)])
    report = run_compare([str(out)], fidelity="fast", n_seeds=1, duration=1.0, timestep=None, workers=0,
                         which="final", out=tmp_path / "compare", opt_runs={}, plot=False)
    row = next(r for r in report["rows"] if r["row"] == "PREVIEW_LEAD (speed_residual, preview)")
    assert row["n_episodes"] == 1 and row["budget"]["sim_seconds"] > 0 and not report["skipped"]


def test_a_reference_that_is_also_a_row_is_scored_once(tmp_path, monkeypatch):
    import baselines.rl.heldout as heldout
    from eval.compare import run_benchmark

    out = tmp_path / "lead"
    preview_lead.main(["--fidelity", "fast", "--duration", "6", "--episodes", "1", "--offsets", "0.01",
                       "--gains", "0.5", "--horizons", "1", "--out", str(out)])
    calls: list[list] = []
    real = heldout.evaluate_contenders

    def counted(run_dirs, *a, **kw):
        calls.append(list(run_dirs))
        return real(run_dirs, *a, **kw)

    monkeypatch.setattr(heldout, "evaluate_contenders", counted)
    report = run_benchmark([str(out)], fidelity="fast", duration=6.0, workers=0, out=tmp_path / "bench",
                           n_commands=1, n_noise=1, reference=str(out))
    assert sum(c == [str(out)] for c in calls) == 1
    row = report["rows"]["PREVIEW_LEAD (speed_residual, preview)"]
    assert "against_reference" not in row and row["summary"]["episodes"] == 1
