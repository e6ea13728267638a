"""The held-out evaluation's episode cache: what its keys depend on, and that a report scores an episode once."""

from __future__ import annotations

import json

import numpy as np

from baselines.rl.episode_cache import EpisodeCache, code_fingerprint, contender_fingerprint
from baselines.rl.protocol import PROTOCOL, TaskSpec

TASK = TaskSpec(action_mode="speed", fidelity="fast", duration=1.0, start="reset")


def _tree(root):
    (root / "coman_run_env").mkdir(parents=True)
    (root / "baselines" / "rl").mkdir(parents=True)
    (root / "assets").mkdir()
    (root / "coman_run_env" / "physics.py").write_text("K = 1\n")
    (root / "assets" / "coman.xml").write_text("<mujoco/>\n")
    return root


def test_code_fingerprint_follows_the_sources_and_assets_only(tmp_path):
    root = _tree(tmp_path)
    before = code_fingerprint(root)
    (root / "README.md").write_text("docs do not change the numbers\n")
    (root / "coman_run_env" / "notes.txt").write_text("neither do other files\n")
    (root / "baselines" / "analysis.py").write_text("nor code that episodes do not import\n")
    assert code_fingerprint(root) == before
    (root / "coman_run_env" / "physics.py").write_text("K = 2\n")
    changed = code_fingerprint(root)
    assert changed != before
    (root / "assets" / "coman.xml").write_text("<mujoco model='x'/>\n")
    assert code_fingerprint(root) != changed
    changed = code_fingerprint(root)
    (root / "baselines" / "rl" / "policies.py").write_text("LEAD = 1\n")
    assert code_fingerprint(root) != changed


def test_code_fingerprint_ignores_docstrings_comments_and_layout(tmp_path):
    root = _tree(tmp_path)
    src = root / "coman_run_env" / "physics.py"
    src.write_text('"""Module."""\n\n\ndef f(x):\n    """Old words."""\n    return x + 1\n')
    before = code_fingerprint(root)
    src.write_text('"""Module, reworded."""\n\n\ndef f(x):  # a comment\n    """New words."""\n\n    return x + 1\n')
    assert code_fingerprint(root) == before
    src.write_text('"""Module, reworded."""\n\n\ndef f(x):\n    """New words."""\n    return x + 2\n')
    assert code_fingerprint(root) != before
    src.write_text('def f(x):\n    "a string that is the function\'s only statement"\n')
    only_doc = code_fingerprint(root)
    src.write_text('def f(x):\n    pass\n')
    assert code_fingerprint(root) == only_doc


def _run(d, algo, files):
    d.mkdir()
    (d / "config.json").write_text(json.dumps({"algo": algo}))
    for name, data in files.items():
        (d / name).write_bytes(data)
    return d


def test_contender_fingerprint_needs_a_finished_run(tmp_path):
    assert contender_fingerprint(None) == "law"
    assert contender_fingerprint(_run(tmp_path / "ppo", "ppo", {})) is None
    assert contender_fingerprint(_run(tmp_path / "lin", "cma_linear", {"budget.json": b"{}"})) is None
    assert contender_fingerprint(_run(tmp_path / "lead", "preview_lead", {"grid.json": b"{}"})) is not None
    assert contender_fingerprint(tmp_path / "nothing") is None


def test_contender_fingerprint_changes_with_the_model(tmp_path):
    d = _run(tmp_path / "ppo", "ppo", {"model.zip": b"weights 1"})
    first = contender_fingerprint(d)
    (d / "model.zip").write_bytes(b"weights 2")
    assert contender_fingerprint(d) not in (None, first)


def test_cache_keeps_its_entries_across_a_crash(tmp_path):
    cache = EpisodeCache(tmp_path, code="abc")
    k1, k2 = cache.key(None, TASK, 1, 2), cache.key(None, TASK, 1, 3)
    assert k1 != k2 and cache.get(k1) is None
    cache.put(k1, {"fitness": 1.0, "matched_rms": float("nan")})
    cache.put(k2, {"fitness": 2.0})
    with cache.path.open("a") as f:
        f.write('{"key": "cut by a cra')                    # the line a crash left half written
    again = EpisodeCache(tmp_path, code="abc")
    assert len(again) == 2 and again.get(k2) == {"fitness": 2.0} and np.isnan(again.get(k1)["matched_rms"])
    assert len(EpisodeCache(tmp_path, code="other code")) == 0
    assert again.key(str(tmp_path / "unfinished"), TASK, 1, 2) is None


def test_a_cached_report_scores_each_episode_once(tmp_path):
    from baselines.rl.heldout import evaluate_contenders

    episodes = PROTOCOL.heldout_episodes(2, 1)
    scored: list[tuple] = []

    def progress(job, result):
        scored.append((job["seed"], job["sim_seed"]))

    first = evaluate_contenders([None], TASK, episodes=episodes, progress=progress, cache=EpisodeCache(tmp_path))[0]
    assert len(scored) == 2
    second = evaluate_contenders([None], TASK, episodes=episodes, progress=progress,
                                 cache=EpisodeCache(tmp_path))[0]
    assert len(scored) == 2                                   # nothing scored again
    np.testing.assert_array_equal(first.fitness, second.fitness)
    np.testing.assert_array_equal(first.fell, second.fell)
    uncached = evaluate_contenders([None], TASK, episodes=episodes)[0]
    np.testing.assert_array_equal(first.fitness, uncached.fitness)
