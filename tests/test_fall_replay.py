"""eval.fall_replay: a replay is the simulate() run, and its landings are read off the foot forces."""

from __future__ import annotations

import json

import numpy as np

from coman_run_env import ControllerParams, assets_dir, constant, simulate
from eval import fall_replay as FR


def test_a_replay_ends_where_simulate_ends():
    p = ControllerParams.paper()
    rec = FR.replay(p, constant(1.5), duration=6.0, seed=50000)
    r = simulate(p, constant(1.5), duration=6.0, seed=50000, torque_noise=True)
    assert (rec["fell"], rec["t_end"]) == (bool(r.fell), float(r.t_end))
    assert len(rec["t"]) == int(np.ceil(r.t_end / 0.01 - 1e-9))
    np.testing.assert_allclose(rec["t"][-1], r.t_end)
    np.testing.assert_array_equal(rec["t"], r.trace["t"])
    np.testing.assert_array_equal(rec["waist_vx"], r.trace["v"])      # the same run, sample for sample


def test_landings_start_with_the_right_foot_and_alternate_once_running():
    rec = FR.replay(ControllerParams.paper(), constant(1.5), duration=2.0, seed=50000)
    ls = FR.landings(rec)
    assert ls[0]["leg"] == "R" and 0.06 <= ls[0]["t"] <= 0.10    # the run starts in flight; first strike at 78 ms
    legs = [d["leg"] for d in ls if d["t"] > 0.3]                  # after the first landing's rebound (~0.28 s)
    assert len(legs) >= 6 and all(a != b for a, b in zip(legs, legs[1:], strict=False))
    assert all(d["peak_force"] > FR.LANDING_FORCE for d in ls)


def test_landings_of_a_synthetic_record_are_the_upward_crossings():
    t = np.arange(14) * 0.01
    # a 10 ms dip inside a contact, then a 30 ms gap and a second landing, then a light touch (never body weight)
    f_r = np.array([0, 80, 900, 0, 400, 0, 0, 0, 600, 0, 0, 0, 120, 0], dtype=float)
    rec = {"t": t, "force_r": f_r, "force_l": np.zeros(14), "knee_r": np.arange(14) / 10.0,
           "knee_l": np.zeros(14), "waist_z": np.full(14, 0.5), "waist_vx": np.full(14, 1.5)}
    ls = FR.landings(rec)
    assert [(d["t"], d["leg"], d["peak_force"]) for d in ls] == [(0.01, "R", 900.0), (0.08, "R", 600.0)]
    assert ls[1]["knee"] == 0.8
    assert [d["t"] for d in FR.landings(rec, min_peak=0.0)] == [0.01, 0.08, 0.12]   # the touch, when kept


def test_the_script_replays_a_run_named_in_a_track_file(tmp_path, capsys):
    track = {"config": {"duration": 2.0, "fidelity": "paper",
                        "params_arg": str(assets_dir() / "params" / "paper.json")},
             "runs": [{"command": "fig3", "command_seed": None, "seed": 7, "fell": False, "lead": 0.0,
                       "lead_window": 0.25, "ref_min": None, "ref_max": None}]}
    f = tmp_path / "track.json"
    f.write_text(json.dumps(track))
    png = tmp_path / "fall.png"
    assert FR.main([str(f), "--run", "fig3:7", "--plot", str(png), "--last", "3"]) == 0
    out = capsys.readouterr().out
    assert "survived 2.0 s" in out and png.stat().st_size > 0
