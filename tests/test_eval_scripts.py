"""The eval commands: the analysis maths behind them (baselines.analysis), and the commands themselves run as
subprocesses (--help, argument errors exit 2, tiny real runs)."""

from __future__ import annotations

import json
import math
import operator
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines.analysis import falls
from baselines.analysis import gait as F
from baselines.analysis import tracking as T
from baselines.command_line import repo_relative, write_json
from baselines.optim.pool import JobFailure, run_jobs
from coman_run_env.task.speed_profiles import parse_speeds

DT = 0.01


def test_tracking_rms_of_a_constant_offset_is_the_offset_and_ignores_early_and_nan_samples():
    t = np.arange(0, 20, DT)
    vc = np.full_like(t, 1.4)
    vm = vc + 0.05
    vm[t < 5.0] = 9.0          # before t_from: must not count
    vm[:100] = np.nan
    assert T.tracking_rms(t, vm, vc) == pytest.approx(0.05)


def test_centred_rms_removes_the_half_span_lag_of_a_trailing_mean_on_a_ramp():
    t = np.arange(0.0, 20.0, 0.01)
    vc = 1.3 + 0.1 * t                        # command ramp, 0.1 m/s²
    vm = np.full_like(t, np.nan)
    vm[100:] = 1.3 + 0.1 * (t[100:] - 0.5)    # trailing 1 s mean of a perfect tracker: 0.05 m/s behind
    assert T.tracking_rms(t, vm, vc) == pytest.approx(0.05)
    assert T.centred_rms(t, vm, vc) == pytest.approx(0.0, abs=1e-12)


def test_tracking_rms_is_nan_when_no_sample_is_after_t_from():
    t = np.arange(0, 4, DT)
    assert math.isnan(T.tracking_rms(t, np.ones_like(t), np.ones_like(t)))


@settings(max_examples=40, deadline=None)
@given(slope=st.floats(-1.0, 1.0), offset=st.floats(0.5, 2.0), n=st.integers(120, 400))
def test_sliding_slopes_of_a_line_all_equal_its_slope(slope, offset, n):
    t = np.arange(n) * DT
    s, t_end = T.sliding_slopes(t, offset + slope * t, 1.0)
    assert s.size == n - 100
    np.testing.assert_allclose(s, slope, atol=1e-9)
    assert t_end[0] == pytest.approx(1.0)


def test_sliding_slopes_drop_windows_with_nan():
    t = np.arange(300) * DT
    y = t.copy()
    y[150] = np.nan
    s, t_end = T.sliding_slopes(t, y, 1.0)
    assert s.size == 200 - 101
    assert not np.any((t_end >= 1.5 - 1e-9) & (t_end <= 2.5 + 1e-9))


def _trapezoid(acc: float) -> tuple[np.ndarray, np.ndarray]:
    """1.3 m/s, ramp up at +acc from 10 s for 2 s, hold, ramp down at −acc/2 from 20 s for 4 s, hold."""
    t = np.arange(0, 35, DT)
    v = np.full_like(t, 1.3)
    v += np.clip(t - 10.0, 0, 2.0) * acc
    v -= np.clip(t - 20.0, 0, 4.0) * acc / 2
    return t, v


def test_sustained_accelerations_recover_the_ramp_slopes():
    t, v = _trapezoid(0.145)
    acc, dec = T.sustained_accelerations(t, v)
    assert acc == pytest.approx(0.145, rel=1e-6)
    assert dec == pytest.approx(-0.0725, rel=1e-6)


def test_sustained_accelerations_leave_out_the_last_second_before_a_fall():
    t, v = _trapezoid(0.145)
    v[t > 29.5] -= (t[t > 29.5] - 29.5) * 3.0         # collapse in the final 0.5 s
    t_fall = 30.0
    keep = t <= t_fall
    acc, dec = T.sustained_accelerations(t[keep], v[keep], t_fall=t_fall)
    assert dec == pytest.approx(-0.0725, rel=1e-6)
    _, dec_no_margin = T.sustained_accelerations(t[keep], v[keep], t_fall=None)
    assert dec_no_margin < -0.5


def test_speed_floor_averages_the_minimum_hold_after_settling():
    t = np.arange(0, 30, DT)
    vc = np.where((t >= 8.0) & (t < 18.0), 1.25, 1.5)
    vm = np.where((t >= 8.0) & (t < 9.0), 5.0, 1.32)      # the first second of the hold is left out
    floor, c_min, secs = T.speed_floor(t, vm, vc)
    assert c_min == 1.25
    assert floor == pytest.approx(1.32)
    assert secs == pytest.approx(9.0, abs=0.02)


def test_speed_floor_ignores_a_minimum_held_under_two_seconds():
    t = np.arange(0, 30, DT)
    vc = np.where((t >= 8.0) & (t < 9.5), 1.25, 1.5)
    floor, c_min, _ = T.speed_floor(t, np.full_like(t, 1.3), vc)
    assert c_min == 1.25 and math.isnan(floor)


def test_speed_floor_uses_the_given_command_minimum_and_stops_before_a_fall():
    t = np.arange(0, 12, DT)
    vc = np.where(t >= 6.0, 1.25, 1.5)
    vm = np.where(t > 10.0, 0.2, 1.31)
    floor, _, _ = T.speed_floor(t, vm, vc, c_min=1.25, t_fall=11.0)
    assert floor == pytest.approx(1.31)
    floor_other, _, _ = T.speed_floor(t, vm, vc, c_min=1.20)
    assert math.isnan(floor_other)


def test_profile_minimum_of_fig3_like_is_the_lowest_command():
    from coman_run_env.task.speed_profiles import fig3_like

    assert T.profile_minimum(fig3_like(), 70.0) == pytest.approx(T.PAPER_TRACKING.command_min)


def test_run_jobs_records_a_failing_job_and_finishes_the_others():
    got, bad = [], []
    results = run_jobs(operator.itemgetter("x"), [{"x": {"ok": 1}}, {"y": 2}], 0,
                       lambda job, r: got.append(r), lambda job, err: bad.append((job, err)))
    assert got == [{"ok": 1}] and results[0] == {"ok": 1}
    assert bad and bad[0][0] == {"y": 2} and "KeyError" in bad[0][1]
    assert isinstance(results[1], JobFailure) and results[1].attempts == 2


def test_write_json_turns_nan_into_null(tmp_path):
    p = tmp_path / "x.json"
    write_json(p, {"a": float("nan"), "b": np.float64(1.5), "c": np.int64(3), "d": np.array([1.0, np.inf])})
    assert json.loads(p.read_text()) == {"a": None, "b": 1.5, "c": 3, "d": [1.0, None]}


def test_repo_relative_names_files_inside_the_checkout_from_its_root_and_leaves_others_alone(tmp_path):
    inside = Path(__file__).resolve().parents[1] / "assets" / "params" / "paper.json"
    assert repo_relative(inside) == "assets/params/paper.json"
    assert repo_relative(tmp_path / "x.json") == str(tmp_path / "x.json")
    assert repo_relative("runs/x.json") == "runs/x.json"


# --- features maths ----------------------------------------------------------------------------------------------
def test_parse_speeds_range_is_inclusive():
    s = parse_speeds("1.25:1.6:0.05")
    assert len(s) == 8 and s[0] == 1.25 and s[-1] == 1.6
    assert parse_speeds("1.3,1.5") == (1.3, 1.5)


@pytest.mark.parametrize("text", ["", "a", "1.6:1.25:0.05", "1.25:1.6:0", "1.2:1.3", "-1", "nan"])
def test_parse_speeds_rejects_malformed_text(text):
    with pytest.raises(ValueError):
        parse_speeds(text)


def test_accepted_follows_the_original_rule():
    assert F.accepted(1.55, 1.45, 29.5, 30.0)
    assert not F.accepted(1.56, 1.45, 30.0, 30.0)
    assert not F.accepted(1.45, 1.45, 29.4, 30.0)
    assert not F.accepted(float("nan"), 1.45, 30.0, 30.0)


def test_measured_speed_falls_back_to_the_trace_mean_over_the_window():
    t = np.arange(0, 30, DT)
    v = np.where(t > 9.0, 1.4, 7.0)
    assert F.measured_speed(1.45, t, v, (9.0, 29.0)) == (1.45, False)
    s, fb = F.measured_speed(float("nan"), t, v, (9.0, 29.0))
    assert fb and s == pytest.approx(1.4)


def test_paper_fig5_table_covers_fig5_speeds_and_spot_values():
    assert [r.v_ref for r in F.PAPER_FIG5] == list(parse_speeds("1.25:1.6:0.05"))
    # docs/results.md#the-originals-published-results, row v_ref = 1.45, typed in again here
    row = F.paper_row(1.45)
    assert (row.speed, row.stride_frequency, row.stride_length, row.flight_pct, row.energy) == (
        1.4341, 2.0187, 0.7107, 29.90, 8.4311)


def test_analysis_window_matches_the_simulation_windows():
    assert F.analysis_window(30.0) == (9.0, 29.0)
    assert F.analysis_window(20.0) == pytest.approx((4.0, 19.0))


# --- command lines -----------------------------------------------------------------------------------------------
def test_commands_at_bar_counts_random_commands_with_19_of_20_survivors():
    summary = {"fig3": {"n": 20, "survived": 10}, "rand00": {"n": 20, "survived": 19},
               "rand01": {"n": 20, "survived": 18}, "rand02": {"n": 20, "survived": 20},
               "rand03": {"n": 0, "survived": 0}}
    got = T.commands_at_bar(summary)
    assert got["passed"] == ["rand00", "rand02"]                   # fig3 is not a random command
    assert got["below"] == {"rand01": "18/20", "rand03": "0/0"}
    assert T.commands_at_bar(summary, bar=1.0)["passed"] == ["rand02"]


def test_screen_variants_step_each_parameter_down_and_up_within_its_bounds():
    from coman_run_env import ControllerParams
    screen_variants = falls.screen_variants

    p = ControllerParams.paper()
    got = screen_variants(p, ["constant"], 0.1)
    assert [n for n, _ in got] == ["theta_ref", "theta_ref", "phi_h_ref", "phi_h_ref", "k_phi_k", "k_phi_k"]
    x = p["k_phi_k"]
    assert got[4][1] == pytest.approx(0.9 * x) and got[5][1] == pytest.approx(1.1 * x)
    lo, hi = p.bounds("d_sp")
    at_top = p.replace(d_sp=hi)                                   # the up step is clipped away
    assert [v for n, v in screen_variants(at_top, ["reflex"], 0.1) if n == "d_sp"] == [pytest.approx(0.9 * hi)]
    near0 = p.replace(d_sp=0.0)                                   # below 2 % of the range: step = 2 % of the range
    assert [v for n, v in screen_variants(near0, ["reflex"], 0.1) if n == "d_sp"] == [
        pytest.approx(-0.02 * (hi - lo)), pytest.approx(0.02 * (hi - lo))]


def test_fall_hazard_is_falls_over_running_time_with_a_poisson_interval():
    hazard_per_100s = falls.hazard_per_100s

    runs = [{"fell": True, "t_end": 10.0}, {"fell": False, "t_end": 70.0}, {"fell": True, "t_end": 20.0}]
    h, lo, hi = hazard_per_100s(runs)
    assert h == pytest.approx(2.0)                       # 2 falls in 100 s
    # exact 95 % Poisson limits for k = 2: 0.2422 and 7.2247 events
    assert lo == pytest.approx(0.2422, abs=1e-4) and hi == pytest.approx(7.2247, abs=1e-4)
    h0, lo0, hi0 = hazard_per_100s([{"fell": False, "t_end": 50.0}])
    assert h0 == 0.0 and lo0 == 0.0 and hi0 == pytest.approx(100 * 3.6889 / 50, abs=1e-3)


def test_survival_curve_steps_down_at_each_fall():
    survival_curve = falls.survival_curve

    t, frac = survival_curve([{"fell": True, "t_end": 30.0}, {"fell": False, "t_end": 70.0},
                              {"fell": True, "t_end": 5.0}, {"fell": False, "t_end": 70.0}], 70.0)
    assert t.tolist() == [0.0, 5.0, 30.0, 70.0] and frac.tolist() == [1.0, 0.75, 0.5, 0.5]


def _write_evaluations(folder, rows):
    folder.mkdir()
    with open(folder / "evaluations.csv", "w") as fh:
        fh.write("generation,index,fitness,ok,attempts,reason,sim_seconds\n")
        for g, i, f, ok, s in rows:
            fh.write(f"{g},{i},{f},{ok},1,,{s}\n")


def _strike_flags(t, times):
    f = np.zeros_like(t)
    f[np.rint(np.asarray(times) / 0.01).astype(int)] = 1.0      # the 10 ms sample each strike falls in
    return f


@settings(max_examples=25, deadline=None)
@given(st.floats(0.35, 0.7), st.floats(0.0, 0.3))
def test_step_irregularity_of_a_regular_gait_is_zero(period, offset):
    t = np.round(np.arange(0.0, 30.0, 0.01), 2)            # the trace's 10 ms samples
    right = 0.2 + np.arange(int(28.0 / period)) * round(period, 2)
    left = right + round(offset, 2)
    change, share = T.step_irregularity(t, _strike_flags(t, right), _strike_flags(t, left))
    assert change < 1e-6 and share == 0.0


def test_step_irregularity_counts_a_period_two_limp_of_one_leg():
    t = np.round(np.arange(0.0, 30.0, 0.01), 2)
    right = np.arange(0.0, 29.0, 1.0)                                 # strides of 1.00 s
    left = np.cumsum(np.tile([0.96, 1.04], 15))[:-2] + 0.5          # strides alternating 0.96 / 1.04 s: Δ 0.08 s
    change, share = T.step_irregularity(t, _strike_flags(t, right), _strike_flags(t, left), t_from=5.0)
    n_r = np.sum(right[2:] >= 5.0)
    n_l = np.sum(left[2:] >= 5.0)
    assert share == pytest.approx(n_l / (n_r + n_l))
    assert change == pytest.approx(0.08 * n_l / (n_r + n_l))
    assert T.step_irregularity(t, np.zeros_like(t), np.zeros_like(t)) == (pytest.approx(float("nan"), nan_ok=True),) * 2
    only_early = T.step_irregularity(t, _strike_flags(t, right), _strike_flags(t, left), t_from=40.0)
    assert all(math.isnan(x) for x in only_early)


# --- the commands, as a user runs them ---------------------------------------------------------------------------
COMMANDS = ("track", "survival", "features", "fidelity", "compare", "bench", "demo", "opt_curves", "tracking_error")


ROOT = Path(__file__).resolve().parents[1]


def _cli(*argv: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "egl"}
    return subprocess.run([sys.executable, "-m", *argv], capture_output=True, text=True, timeout=timeout, env=env,
                          cwd=ROOT)


@pytest.mark.parametrize("command", COMMANDS)
def test_every_eval_command_has_help_with_the_shared_out_flag(command):
    r = _cli(f"eval.{command}", "--help", timeout=120)
    assert r.returncode == 0, r.stderr
    assert "--out" in r.stdout and f"runs/{command}" in r.stdout


@pytest.mark.parametrize("argv", [["eval.track", "--lead", "-1"], ["eval.track", "--ref-max", "fast"],
                                  ["eval.track", "--params", "no_such_set"], ["eval.features", "--speeds", "fast"],
                                  ["eval.features", "--seeds", "0"], ["eval.survival", "--params", "paper",
                                                                      "--vary", "timestep=3e-4"],
                                  ["eval.survival", "--params", "paper", "--vary", "d_sp=0.5"],
                                  ["eval.survival", "--params", "paper", "--contact-state", "final"],
                                  ["eval.transient", "--contact-state", "y_n"],
                                  ["eval.tracking_error", "runs/no_such_run"], ["eval.track", "--agent", "runs/nope"]])
def test_bad_arguments_exit_2_before_any_run(argv, tmp_path):
    r = _cli(*argv, "--out", str(tmp_path), timeout=120)
    assert r.returncode == 2, r.stderr


def test_track_tiny_run_writes_json_plot_and_seeds(tmp_path):
    r = _cli("eval.track", "--params", "tracking", "--duration", "2", "--seeds", "1", "--commands", "1",
             "--workers", "0", "--seed-base", "63000", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    d = json.loads((tmp_path / "track.json").read_text())
    assert d["complete"] and len(d["runs"]) == 2 and not d["failed"]
    assert {x["seed"] for x in d["runs"]} == {63000}
    assert d["config"]["params"] == "assets/params/tracking.json"
    assert {x["params"] for x in d["runs"]} == {"assets/params/tracking.json"}
    assert (tmp_path / "track_fig3.png").stat().st_size > 10_000


def test_survival_vary_runs_one_labelled_variant_per_value_and_replots(tmp_path):
    r = _cli("eval.survival", "--params", "paper", "--vary", "d_sp=0.1,0.25", "--speeds", "1.5", "--seeds", "1",
             "--duration", "0.05", "--workers", "0", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    d = json.loads((tmp_path / "survival.json").read_text())
    assert [row["set"] for row in d["summary"]] == ["paper[d_sp=0.1]", "paper[d_sp=0.25]"]
    assert [run["vary"] for run in d["runs"]] == [{"d_sp": 0.1}, {"d_sp": 0.25}]
    replot = tmp_path / "replot"
    r = _cli("eval.survival", "--replot", str(tmp_path / "survival.json"), "--hazard-plot", "--out", str(replot))
    assert r.returncode == 0, r.stderr
    assert (replot / "survival.png").stat().st_size > 10_000 and (replot / "hazard.png").exists()


def test_physics_options_pass_the_step_and_the_contact_state_only_when_given():
    from baselines.command_line import physics_options

    assert physics_options({"timestep": None, "contact_state": None}) == {}
    assert physics_options({"timestep": "1.25e-4", "contact_state": "last_stage"}) == {
        "timestep": 1.25e-4, "contact_state": "last_stage"}


def test_transient_under_another_arrangement_records_it_and_resume_does_not_mix_arrangements(tmp_path):
    args = ["eval.transient", "--protocols", "S", "--seeds", "1", "--workers", "0", "--out", str(tmp_path)]
    r = _cli(*args, "--timestep", "1.25e-4", "--contact-state", "last_stage")
    assert r.returncode == 0, r.stderr
    d = json.loads((tmp_path / "transient.json").read_text())
    assert d["meta"]["timestep"] == 1.25e-4 and d["meta"]["contact_state"] == "last_stage"
    assert "timestep 0.000125, contact_state last_stage" in (tmp_path / "transient.md").read_text()
    last_stage_run = d["runs"][0]
    r = _cli(*args, "--timestep", "1.25e-4", "--contact-state", "last_stage", "--resume")
    assert r.returncode == 0 and "1 reused" in r.stderr, r.stderr
    r = _cli(*args, "--resume")                              # the default arrangement: a different run
    assert r.returncode == 0 and "0 reused" in r.stderr, r.stderr
    default_run = json.loads((tmp_path / "transient.json").read_text())["runs"][0]
    assert default_run["v5"] != last_stage_run["v5"]


def test_tracking_error_of_the_law_on_one_episode_breaks_the_error_down_by_phase(tmp_path):
    r = _cli("eval.tracking_error", "--commands", "1", "--workers", "0", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    d = json.loads((tmp_path / "tracking_error.json").read_text())
    law = d["contenders"]["law"]
    parts = [p for k, p in law["phases"].items() if k != "all"]
    assert law["episodes"] == 1 and "ramp" in law["phases"]
    assert sum(p["share_of_squared_error"] for p in parts) == pytest.approx(1.0)
    assert 0.0 < d["floor_rms"] < law["phases"]["all"]["rms"]            # nobody beats a perfect tracker
    assert (tmp_path / "tracking_error.png").stat().st_size > 10_000


def test_track_agent_with_a_zero_residual_runs_exactly_the_law(tmp_path):
    """eval.track --agent drives the env; a preview lead of offset 0 and gain 0 adds nothing to the law, so every
    run must equal the law's run of the same seed and command (the env's default set, the same noise)."""
    from coman_run_env.env_params import default_params_path
    from eval import track
    from train import preview_lead

    lead = tmp_path / "zero_lead"
    preview_lead.main(["--fidelity", "fast", "--duration", "6", "--episodes", "1", "--offsets", "0", "--gains", "0",
                       "--horizons", "1", "--out", str(lead)])
    common = ["--fidelity", "fast", "--duration", "6", "--seeds", "2", "--commands", "1", "--workers", "0",
              "--seed-base", "63000"]
    assert track.main(["--agent", str(lead), *common, "--out", str(tmp_path / "agent")]) == 0
    assert track.main(["--params", str(default_params_path("fast")), *common, "--out", str(tmp_path / "law")]) == 0
    agent, law = (json.loads((tmp_path / d / "track.json").read_text()) for d in ("agent", "law"))
    keys = ("command", "seed", "fell", "t_end", "rms", "acc_max", "dec_min")
    assert [{k: r[k] for k in keys} for r in agent["runs"]] == [{k: r[k] for k in keys} for r in law["runs"]]
    assert len(agent["runs"]) == 4 and agent["config"]["agent"] == str(lead)
    assert agent["config"]["params"] == law["config"]["params"]            # the set under the env is recorded


@pytest.mark.parametrize("extra", [["--lead", "0.5"], ["--stim-noise"], ["--contact-state", "last_stage"]])
def test_track_agent_refuses_options_the_env_does_not_take(extra, tmp_path):
    from eval import track

    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "config.json").write_text("{}")
    with pytest.raises(SystemExit) as e:
        track.main(["--agent", str(tmp_path / "run"), *extra, "--out", str(tmp_path / "out")])
    assert e.value.code == 2


def _track_report(rms_shift: float = 0.0, fall: tuple[str, int] | None = None) -> dict:
    runs = []
    for c in ("fig3", "rand00", "rand01"):
        for s in (70000, 70001, 70002):
            base = 0.05 + 0.001 * (s % 7) + (0.01 if c == "rand01" else 0.0)
            runs.append({"command": c, "seed": s, "fell": (c, s) == fall, "rms": base + rms_shift,
                         "rms_centred": base / 2 + rms_shift})
    return {"runs": runs}


def test_pairing_two_track_reports_gives_the_exact_shift_and_counts_the_falls():
    from eval.track import paired_tracking

    p = paired_tracking(_track_report(-0.004, fall=("rand01", 70001)), _track_report())
    assert p["commands"] == 2 and p["seeds"] == 3
    assert p["agent"]["random_survived"] == 5 and p["base"]["random_survived"] == 6
    assert p["agent"]["fig3_survived"] == p["base"]["fig3_survived"] == 3
    for key in ("rms", "rms_centred"):
        assert p[key]["paired"] == pytest.approx(-0.004) and p[key]["ci"] == pytest.approx([-0.004, -0.004])
    assert 0.0 < p["random_falls_fisher_p"] <= 1.0


def test_pairing_refuses_reports_of_different_runs_and_the_command_line_exits_2(tmp_path):
    from eval.track import main, paired_tracking

    other = _track_report()
    other["runs"] = other["runs"][:-1]
    with pytest.raises(ValueError, match="different"):
        paired_tracking(_track_report(), other)
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(_track_report()))
    b.write_text(json.dumps(other))
    with pytest.raises(SystemExit) as e:
        main(["--pair", str(a), str(b), "--out", str(tmp_path / "out")])
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        main(["--pair", str(a), str(a), "--agent", str(tmp_path), "--out", str(tmp_path / "out")])
    assert e.value.code == 2
    b.write_text(json.dumps(_track_report(0.002)))
    assert main(["--pair", str(a), str(b), "--out", str(tmp_path / "out")]) == 0
    assert json.loads((tmp_path / "out" / "paired.json").read_text())["rms"]["paired"] == pytest.approx(-0.002)
