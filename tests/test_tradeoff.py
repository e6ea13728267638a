"""eval.tradeoff: the binomial survival bar and the points read from eval.track results."""

from __future__ import annotations

import json
import math

import pytest

from eval.tradeoff import command_passes_probability, fall_rate_for_bar, load_point, main


def test_a_command_passes_with_the_binomial_probability_of_at_most_one_fall_in_20():
    assert command_passes_probability(0.0) == 1.0
    q = 0.99
    assert command_passes_probability(0.01) == pytest.approx(q ** 20 + 20 * q ** 19 * 0.01, rel=1e-12)
    assert command_passes_probability(1.0) == 0.0
    with pytest.raises(ValueError):
        command_passes_probability(1.5)


def test_the_bar_fall_rate_makes_all_20_commands_pass_half_the_time():
    r = fall_rate_for_bar()
    assert command_passes_probability(r) ** 20 == pytest.approx(0.5, abs=1e-9)
    assert 0.01 < r < 0.03
    assert fall_rate_for_bar(0.9) < r                     # a surer pass needs fewer falls


def _track_json(tmp_path, falls_per_command):
    summary = {"fig3": {"n": 20, "survived": 0}}          # the Fig. 3 runs are not counted
    summary.update({f"rand{j:02d}": {"n": 20, "survived": 20 - falls} for j, falls in enumerate(falls_per_command)})
    f = tmp_path / "some_set" / "track.json"
    f.parent.mkdir()
    f.write_text(json.dumps({"summary": summary, "overall": {"rms": {"mean": 0.1}}}))
    return f


def test_a_point_counts_random_command_falls_and_commands_at_the_bar(tmp_path, capsys):
    f = _track_json(tmp_path, [0, 1, 2, 0])
    p = load_point(f)
    assert (p.label, p.rms, p.falls, p.runs, p.commands_at_bar, p.commands) == ("some_set", 0.1, 3, 80, 3, 4)
    assert math.isclose(p.fall_rate, 3 / 80)
    assert main([str(f), "--out", str(tmp_path / "t.png")]) == 0
    assert (tmp_path / "t.png").stat().st_size > 0
    assert "3/80" in capsys.readouterr().out


def test_bad_arguments_exit_with_status_2(tmp_path):
    with pytest.raises(SystemExit) as e:
        main([str(tmp_path / "missing.json")])
    assert e.value.code == 2
    f = _track_json(tmp_path, [0])
    with pytest.raises(SystemExit) as e:
        main([str(f), "--label", "a", "--label", "b"])
    assert e.value.code == 2
