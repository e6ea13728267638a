"""eval.track and eval.features: the analysis maths, argument errors (exit 2), and tiny real runs of both main()."""

from __future__ import annotations

import json
import math
import operator

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from eval import features as F
from eval import track as T

DT = 0.01


def _exit_code(main, argv: list[str]) -> int:
    with pytest.raises(SystemExit) as e:
        main(argv)
    return e.value.code


# --- tracking maths ----------------------------------------------------------------------------------------------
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


@pytest.mark.parametrize("argv", [["--lead", "-1"], ["--lead", "x"], ["--lead-window", "0"], ["--ref-max", "0"],
                                  ["--ref-min", "-1"], ["--ref-max", "fast"]])
def test_track_bad_lead_arguments_exit_2(argv, tmp_path):
    assert _exit_code(T.main, [*argv, "--out", str(tmp_path)]) == 2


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
    T.run_jobs(operator.itemgetter("x"), [{"x": {"ok": 1}}, {"y": 2}], 1, got.append,
               lambda job, err: bad.append((job, err)))
    assert got == [{"ok": 1}]
    assert bad and bad[0][0] == {"y": 2} and "KeyError" in bad[0][1]


def test_write_json_turns_nan_into_null(tmp_path):
    p = tmp_path / "x.json"
    T.write_json(p, {"a": float("nan"), "b": np.float64(1.5), "c": np.int64(3), "d": np.array([1.0, np.inf])})
    assert json.loads(p.read_text()) == {"a": None, "b": 1.5, "c": 3, "d": [1.0, None]}


# --- features maths ----------------------------------------------------------------------------------------------
def test_parse_speeds_range_is_inclusive():
    s = F.parse_speeds("1.25:1.6:0.05")
    assert len(s) == 8 and s[0] == 1.25 and s[-1] == 1.6
    assert F.parse_speeds("1.3,1.5") == (1.3, 1.5)


@pytest.mark.parametrize("text", ["", "a", "1.6:1.25:0.05", "1.25:1.6:0", "1.2:1.3", "-1", "nan"])
def test_parse_speeds_rejects_malformed_text(text):
    with pytest.raises(ValueError):
        F.parse_speeds(text)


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
    assert [r.v_ref for r in F.PAPER_FIG5] == list(F.parse_speeds("1.25:1.6:0.05"))
    row = F.paper_row(1.45)        # REFERENCE_RESULTS.md §2.1, row v_ref = 1.45, typed in again here
    assert (row.speed, row.stride_frequency, row.stride_length, row.flight_pct, row.energy) == (
        1.4341, 2.0187, 0.7107, 29.90, 8.4311)


def test_analysis_window_matches_the_simulation_windows():
    assert F.analysis_window(30.0) == (9.0, 29.0)
    assert F.analysis_window(20.0) == pytest.approx((4.0, 19.0))


# --- command lines -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [["--seeds", "0"], ["--commands", "-1"], ["--duration", "-3"], ["--duration", "x"],
                                  ["--workers", "0"], ["--fidelity", "slow"], ["--params", "/nonexistent.json"]])
def test_track_bad_arguments_exit_2(argv, tmp_path):
    assert _exit_code(T.main, [*argv, "--out", str(tmp_path)]) == 2


@pytest.mark.parametrize("argv", [["--speeds", "1.6:1.2:0.1"], ["--speeds", "fast"], ["--seeds", "0"],
                                  ["--duration", "0"], ["--params", "/nonexistent.json"]])
def test_features_bad_arguments_exit_2(argv, tmp_path):
    assert _exit_code(F.main, [*argv, "--out", str(tmp_path)]) == 2


def test_track_params_file_that_is_not_valid_json_exits_2(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert _exit_code(T.main, ["--params", str(bad), "--out", str(tmp_path)]) == 2


def test_track_main_tiny_run_writes_json_plot_and_seeds(tmp_path):
    rc = T.main(["--duration", "7", "--seeds", "1", "--commands", "1", "--workers", "2", "--out", str(tmp_path)])
    assert rc == 0
    d = json.loads((tmp_path / "track.json").read_text())
    assert d["complete"] and not d["failed"]
    assert sorted((r["command"], r["seed"]) for r in d["runs"]) == [("fig3", 70000), ("rand00", 70000)]
    assert d["config"]["command_seeds"] == {"fig3": None, "rand00": 80000}
    assert d["config"]["run_seeds"] == [70000]
    assert set(d["summary"]) == {"fig3", "rand00"} and d["overall"]["n"] == 2
    assert d["random_commands"]["n"] == 1                 # the random commands alone, without the Fig. 3 command
    assert d["random_commands"]["rms"]["mean"] == d["summary"]["rand00"]["rms"]["mean"]
    bar = d["random_commands_at_bar"]
    assert bar["bar"] == 0.95 and set(bar["passed"]) | set(bar["below"]) == {"rand00"}
    for r in d["runs"]:
        assert 0 < r["t_end"] <= 7.0 + 1e-9 and r["fell"] == (r["t_end"] < 7.0 - 1e-6)
    assert d["fig3_plotted_seed"] == 70000
    assert (tmp_path / "track_fig3.png").stat().st_size > 10_000
    tr = np.load(tmp_path / "track_fig3_trace.npz")
    assert set(tr.files) == {"t", "v", "v_mean_1s", "v_cmd", "v_ref"} and tr["v_cmd"][0] == 1.5
    np.testing.assert_array_equal(tr["v_ref"], tr["v_cmd"])          # no --lead: the controller gets the command


def test_commands_at_bar_counts_random_commands_with_19_of_20_survivors():
    summary = {"fig3": {"n": 20, "survived": 10}, "rand00": {"n": 20, "survived": 19},
               "rand01": {"n": 20, "survived": 18}, "rand02": {"n": 20, "survived": 20},
               "rand03": {"n": 0, "survived": 0}}
    got = T.commands_at_bar(summary)
    assert got["passed"] == ["rand00", "rand02"]                   # fig3 is not a random command
    assert got["below"] == {"rand01": "18/20", "rand03": "0/0"}
    assert T.commands_at_bar(summary, bar=1.0)["passed"] == ["rand02"]


def test_track_seed_bases_choose_the_run_and_command_seeds(tmp_path):
    rc = T.main(["--duration", "2", "--seeds", "1", "--commands", "1", "--workers", "1", "--seed-base", "63000",
                 "--command-seed-base", "85000", "--out", str(tmp_path)])
    assert rc == 0
    d = json.loads((tmp_path / "track.json").read_text())
    assert d["config"]["run_seeds"] == [63000]
    assert d["config"]["command_seeds"] == {"fig3": None, "rand00": 85000}
    assert sorted((r["command"], r["command_seed"], r["seed"]) for r in d["runs"]) == [
        ("fig3", None, 63000), ("rand00", 85000, 63000)]


def test_track_lead_feeds_the_shaped_reference_but_scores_the_command(tmp_path):
    rc = T.main(["--duration", "4", "--seeds", "1", "--commands", "0", "--workers", "1", "--lead", "1.0",
                 "--ref-min", "1.25", "--ref-max", "1.7", "--out", str(tmp_path)])
    assert rc == 0
    d = json.loads((tmp_path / "track.json").read_text())
    assert d["config"]["lead"] == 1.0 and d["config"]["lead_window"] == T.REFERENCE_SHAPING.slope_window
    assert d["config"]["ref_max"] == 1.7 and d["config"]["ref_min"] == 1.25
    tr = np.load(tmp_path / "track_fig3_trace.npz")
    up = (tr["t"] > 1.6) & (tr["t"] < 1.7)          # fig3_like rises from 1.5 at 1.3 s to 1.6 at 1.75 s (0.25 m/s²)
    np.testing.assert_allclose(tr["v_ref"][up], 1.7)     # 1.58 + 1 s × 0.25 m/s², capped at --ref-max 1.70
    assert np.all(tr["v_cmd"][up] < 1.6)
    still = (tr["t"] < 1.2) | (tr["t"] > 2.1)       # the command has been still for longer than the slope window
    np.testing.assert_array_equal(tr["v_ref"][still], tr["v_cmd"][still])


def test_features_main_tiny_run_writes_json_markdown_and_plot(tmp_path):
    rc = F.main(["--speeds", "1.5", "--seeds", "1", "--duration", "7", "--workers", "1", "--out", str(tmp_path)])
    assert rc == 0
    d = json.loads((tmp_path / "features.json").read_text())
    assert d["complete"] and not d["failed"] and len(d["runs"]) == 1
    r = d["runs"][0]
    assert r["seed"] == 90000 and r["v_ref"] == 1.5
    assert r["kept"] == F.accepted(r["speed"] if r["speed"] is not None else float("nan"), 1.5, r["t_end"], 7.0)
    row = d["summary"][0]
    assert row["n_runs"] == 1 and row["n_kept"] == int(r["kept"]) and row["paper"]["speed"] == 1.4655
    md = (tmp_path / "features.md").read_text()
    assert "| 1.50 |" in md and "1.4655 ± 0.0070" in md
    assert (tmp_path / "features_fig5.png").stat().st_size > 10_000


def test_survival_script_summarises_paired_runs(tmp_path):
    from eval import survival

    out = tmp_path / "survival.json"
    assert survival.main(["paper", "--speeds", "1.4,1.5", "--seeds", "2", "--duration", "0.3", "--workers", "1",
                          "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert len(d["runs"]) == 4 and {r["seed"] for r in d["runs"]} == {survival.SEED_BASE, survival.SEED_BASE + 1}
    for row in d["summary"]:
        assert row["n"] == 2 and row["survived"] == 2                     # nobody falls in 0.3 s
        assert row["max_speed_error_survivors"] is not None and row["min_flight_ratio_survivors"] is not None
        assert row["hazard_per_100s"] == 0.0 and row["hazard_ci95"][0] == 0.0
    png = tmp_path / "survival.png"
    assert survival.main(["--replot", str(out), "--plot", str(png)]) == 0
    assert png.stat().st_size > 10_000


def test_survival_vary_runs_one_labelled_variant_per_value(tmp_path, monkeypatch):
    from eval import survival

    seen = []
    real_run = survival._run

    def spy(job):
        seen.append(job["vary"])
        return real_run(job)

    # workers=1 still goes through a process pool, so run the jobs in this process to see their parameters
    from baselines.executors import SerialExecutor

    monkeypatch.setattr(survival, "ProcessPoolExecutor", lambda *args, **kwargs: SerialExecutor())
    monkeypatch.setattr(survival, "_run", spy)
    out = tmp_path / "vary.json"
    assert survival.main(["paper", "--vary", "d_sp=0.1,0.25", "--speeds", "1.5", "--seeds", "1", "--duration", "0.05",
                          "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert [row["set"] for row in d["summary"]] == ["paper[d_sp=0.1]", "paper[d_sp=0.25]"]
    assert seen == [{"d_sp": 0.1}, {"d_sp": 0.25}]
    with pytest.raises(SystemExit):
        survival.main(["paper", "--vary", "d_sp=0.5", "--seeds", "1"])      # outside the bounds
    with pytest.raises(SystemExit):
        survival.main(["paper", "--vary", "no_such=1", "--seeds", "1"])


def _spy_on_survival_runs(monkeypatch, what) -> list:
    """Run eval.survival's jobs in this process and record ``what(params, simulate_kwargs)`` of every run."""
    import coman_run_env
    from baselines.executors import SerialExecutor
    from eval import survival

    seen = []
    real_simulate = coman_run_env.simulate

    def spy(p, *args, **kwargs):
        seen.append(what(p, kwargs))
        return real_simulate(p, *args, **kwargs)

    monkeypatch.setattr(survival, "ProcessPoolExecutor", lambda *args, **kwargs: SerialExecutor())
    monkeypatch.setattr(coman_run_env, "simulate", spy)
    return seen


def test_survival_vary_sets_a_controller_option_and_rejects_bad_option_values(tmp_path, monkeypatch):
    from eval import survival

    seen = _spy_on_survival_runs(monkeypatch, lambda p, kwargs: p.min_stance)
    out = tmp_path / "vary.json"
    assert survival.main(["paper", "--vary", "min_stance=0.2,0.18", "--speeds", "1.5", "--seeds", "1",
                          "--duration", "0.05", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert [row["set"] for row in d["summary"]] == ["paper[min_stance=0.2]", "paper[min_stance=0.18]"]
    assert seen == [0.2, 0.18]
    png = tmp_path / "hazard.png"
    assert survival.main(["--replot", str(out), "--hazard-plot", str(png)]) == 0
    assert png.stat().st_size > 10_000
    for bad in ("min_stance=0.01", "v_ref_max=-1"):
        with pytest.raises(SystemExit):
            survival.main(["paper", "--vary", bad, "--seeds", "1"])


def test_screen_variants_step_each_parameter_down_and_up_within_its_bounds():
    from coman_run_env import ControllerParams
    from eval.survival import screen_variants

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


def test_survival_screen_runs_the_set_and_every_variant_on_the_same_seeds(tmp_path, monkeypatch):
    from baselines.executors import SerialExecutor
    from eval import survival

    monkeypatch.setattr(survival, "ProcessPoolExecutor", lambda *args, **kwargs: SerialExecutor())
    out = tmp_path / "screen.json"
    assert survival.main(["paper", "--screen", "constant", "--speeds", "1.5", "--seeds", "2", "--duration", "0.05",
                          "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    sets = [row["set"] for row in d["summary"]]
    assert sets[0] == "paper" and len(sets) == 7 and all(s.startswith("paper[") for s in sets[1:])
    seeds = {name: {r["seed"] for r in d["runs"] if r["set"] == name} for name in sets}
    assert all(v == seeds["paper"] for v in seeds.values()) and len(seeds["paper"]) == 2
    assert d["screen"] == "constant" and d["rel"] == 0.1
    png = tmp_path / "screen.png"
    assert survival.main(["--replot", str(out), "--plot", str(png), "--reference", str(out)]) == 0
    assert png.stat().st_size > 5_000          # 0.05 s runs: no mean speed, so an annotated empty plot
    for argv in (["--screen", "no_group"], ["--screen", "constant", "--vary", "d_sp=0.2"],
                 ["--screen", "constant", "--rel", "0"]):
        with pytest.raises(SystemExit):
            survival.main(["paper", *argv, "--seeds", "1"])


def test_fall_hazard_is_falls_over_running_time_with_a_poisson_interval():
    from eval.survival import hazard_per_100s

    runs = [{"fell": True, "t_end": 10.0}, {"fell": False, "t_end": 70.0}, {"fell": True, "t_end": 20.0}]
    h, lo, hi = hazard_per_100s(runs)
    assert h == pytest.approx(2.0)                       # 2 falls in 100 s
    # exact 95 % Poisson limits for k = 2: 0.2422 and 7.2247 events
    assert lo == pytest.approx(0.2422, abs=1e-4) and hi == pytest.approx(7.2247, abs=1e-4)
    h0, lo0, hi0 = hazard_per_100s([{"fell": False, "t_end": 50.0}])
    assert h0 == 0.0 and lo0 == 0.0 and hi0 == pytest.approx(100 * 3.6889 / 50, abs=1e-3)


def test_survival_curve_steps_down_at_each_fall():
    from eval.survival import survival_curve

    t, frac = survival_curve([{"fell": True, "t_end": 30.0}, {"fell": False, "t_end": 70.0},
                              {"fell": True, "t_end": 5.0}, {"fell": False, "t_end": 70.0}], 70.0)
    assert t.tolist() == [0.0, 5.0, 30.0, 70.0] and frac.tolist() == [1.0, 0.75, 0.5, 0.5]


def _write_evaluations(folder, rows):
    folder.mkdir()
    with open(folder / "evaluations.csv", "w") as fh:
        fh.write("generation,index,fitness,ok,attempts,reason,sim_seconds\n")
        for g, i, f, ok, s in rows:
            fh.write(f"{g},{i},{f},{ok},1,,{s}\n")


def test_opt_curves_compare_runs_at_the_smallest_total_simulated_time(tmp_path):
    from eval import opt_curves

    _write_evaluations(tmp_path / "a", [(0, 0, 10.0, 1, 50.0), (0, 1, 30.0, 1, 50.0), (1, 0, 99.0, 1, 100.0)])
    _write_evaluations(tmp_path / "b", [(0, 0, 20.0, 1, 40.0), (0, 1, 0.0, 0, 10.0), (1, 0, 25.0, 1, 70.0)])
    assert opt_curves.main([str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "c")]) == 0
    s = json.loads((tmp_path / "c.json").read_text())
    assert s["matched_budget_sim_seconds"] == 120.0                 # run b's total
    assert s["runs"]["a"]["best_at_matched_budget"] == 30.0           # a's 99 came at 200 s
    assert s["runs"]["a"]["best"] == 99.0 and s["runs"]["b"]["best_at_matched_budget"] == 25.0
    assert s["runs"]["b"]["evaluations"] == 3 and (tmp_path / "c.png").stat().st_size > 1000


def test_survival_vary_timestep_sets_the_physics_step_of_each_variant(tmp_path, monkeypatch):
    from eval import survival

    seen = _spy_on_survival_runs(monkeypatch, lambda p, kwargs: kwargs.get("timestep"))
    out = tmp_path / "steps.json"
    assert survival.main(["paper", "--vary", "timestep=1.25e-4,6.25e-5", "--speeds", "1.5", "--seeds", "1",
                          "--duration", "0.05", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert [row["set"] for row in d["summary"]] == ["paper[timestep=0.000125]", "paper[timestep=6.25e-05]"]
    assert seen == [1.25e-4, 6.25e-5]
    seen.clear()
    assert survival.main(["paper", "--timestep", "3.125e-5", "--speeds", "1.5", "--seeds", "1", "--duration", "0.05",
                          "--json", str(out)]) == 0
    assert seen == [3.125e-5] and json.loads(out.read_text())["timestep"] == 3.125e-5


@pytest.mark.parametrize("argv", [["--timestep", "3e-4"], ["--timestep", "0"], ["--vary", "timestep=3e-4"]])
def test_survival_rejects_a_physics_step_that_does_not_divide_1_ms(argv):
    from eval import survival

    with pytest.raises(SystemExit) as exc:
        survival.main(["paper", "--seeds", "1", *argv])
    assert exc.value.code == 2


def test_track_timestep_option_reaches_the_jobs_and_rejects_bad_steps(tmp_path):
    assert T.build_parser().parse_args(["--timestep", "2e-4"]).timestep == 2e-4     # divides 1 ms: accepted
    assert T.build_parser().parse_args([]).timestep is None                         # default: the profile's
    assert _exit_code(T.main, ["--timestep", "3e-4", "--out", str(tmp_path)]) == 2
    assert T.physics_options({"timestep": None}) == {}
    assert T.physics_options({"timestep": 6.25e-5}) == {"timestep": 6.25e-5}


def test_fidelity_report_tiny_run_writes_the_step_study(tmp_path):
    from eval import fidelity

    assert fidelity.main(["--seeds", "1", "--duration", "0.5", "--workers", "1", "--steps", "1.25e-4,6.25e-5",
                          "--out", str(tmp_path)]) == 0
    d = json.loads((tmp_path / "fidelity.json").read_text())
    assert d["timestep"] == 6.25e-5                                   # the paper profile's default step
    assert [r["timestep"] for r in d["step_convergence"]] == [1.25e-4, 6.25e-5]
    assert all(r["n"] == 1 and r["survived"] == 1 for r in d["step_convergence"])   # nobody falls in 0.5 s
    assert d["first_ticks"]["ours"]["tau"]["1"][0] == pytest.approx(120.418, abs=0.01)
    assert (tmp_path / "fidelity_steps.png").stat().st_size > 5_000 and (tmp_path / "fidelity.png").exists()


def test_track_disturbance_flags_reach_the_runs_and_change_the_trajectory(tmp_path):
    a = T.build_parser().parse_args(["--stim-noise", "--training-ground"])
    assert a.stim_noise and a.training_ground
    assert not T.build_parser().parse_args([]).stim_noise                           # off by default
    job = {"params": "paper", "duration": 1.5, "fidelity": "paper", "timestep": None, "lead": 0.0,
           "lead_window": 0.25, "ref_min": None, "ref_max": None, "command": "fig3", "command_seed": None, "seed": 5}
    plain = T._run(job)["trace"]["v"]
    np.testing.assert_array_equal(T._run({**job, "stim_noise": False})["trace"]["v"], plain)
    assert not np.array_equal(T._run({**job, "stim_noise": True})["trace"]["v"], plain)
    rc = T.main(["--duration", "1", "--seeds", "1", "--commands", "0", "--workers", "1", "--stim-noise",
                 "--out", str(tmp_path)])
    assert rc == 0
    d = json.loads((tmp_path / "track.json").read_text())
    assert d["config"]["stim_noise"] and not d["config"]["training_ground"] and d["runs"][0]["stim_noise"]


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
