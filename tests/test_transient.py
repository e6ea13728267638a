"""baselines.transient: protocols, centred mean speeds, strike rows, comparison statistics, and one pinned run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines import transient as T

PROTOCOLS = T.load_protocols()


def _run(seed: int, fell: bool, t_fall: float | None = None, **speeds: float) -> T.TransientRun:
    return T.TransientRun("X", seed, fell, t_fall, {tc: speeds.get(f"v{tc:g}", math.nan) for tc in T.SPEED_TIMES})


# --- statistics ----------------------------------------------------------------------------------------------------
def test_clopper_pearson_has_the_closed_form_bounds_at_zero_and_all_and_the_reference_interval_of_7_of_39():
    lo, hi = T.clopper_pearson(0, 40)
    assert lo == 0.0 and hi == pytest.approx(1.0 - 0.025 ** (1 / 40), rel=1e-9)
    lo, hi = T.clopper_pearson(40, 40)
    assert lo == pytest.approx(0.025 ** (1 / 40), rel=1e-9) and hi == 1.0
    lo, hi = T.clopper_pearson(7, 39)
    assert (round(100 * lo), round(100 * hi)) == (8, 34)
    assert all(math.isnan(v) for v in T.clopper_pearson(0, 0))


def test_fisher_p_is_the_two_sided_hypergeometric_sum_of_tables_no_more_likely():
    k1, n1, k2, n2 = 1, 10, 11, 14
    total, col = n1 + n2, k1 + k2

    def prob(a: int) -> float:
        return math.comb(n1, a) * math.comb(n2, col - a) / math.comb(total, col)

    p_obs = prob(k1)
    expected = sum(prob(a) for a in range(max(0, col - n2), min(n1, col) + 1) if prob(a) <= p_obs * (1 + 1e-7))
    assert T.fisher_p(k1, n1, k2, n2) == pytest.approx(expected, rel=1e-9)
    assert T.fisher_p(3, 40, 3, 40) == pytest.approx(1.0)
    assert math.isnan(T.fisher_p(0, 0, 1, 4))


def test_welch_z_divides_the_mean_difference_by_the_pooled_standard_error():
    # se = sqrt(0.3²/9 + 0.4²/16) = sqrt(0.02)
    assert T.welch_z(1.0, 0.3, 9, 0.8, 0.4, 16) == pytest.approx(0.2 / math.sqrt(0.02), rel=1e-12)
    assert math.isnan(T.welch_z(1.0, 0.3, 1, 0.8, 0.4, 16))
    assert math.isnan(T.welch_z(1.0, 0.0, 5, 0.8, 0.0, 5))


def test_mean_sd_skips_missing_values_and_uses_the_sample_sd():
    m, s, n = T.mean_sd([1.0, None, math.nan, 2.0, 3.0])
    assert (m, s, n) == (2.0, 1.0, 3)
    m, s, n = T.mean_sd([math.nan])
    assert n == 0 and math.isnan(m) and math.isnan(s)


def test_fall_counts_split_at_the_ramp_start_and_count_late_falls_among_the_standing():
    runs = [_run(1, True, 2.0), _run(2, True, 7.0), _run(3, True, 9.0), _run(4, False), _run(5, False)]
    f = T.fall_counts(runs, ramp_start=6.0)
    assert (f["before"]["k"], f["before"]["n"]) == (1, 5)
    assert (f["from_ramp"]["k"], f["from_ramp"]["n"]) == (2, 4)
    assert f["from_ramp"]["median_t_fall"] == pytest.approx(8.0)
    assert f["from_ramp"]["ci"] == pytest.approx(T.clopper_pearson(2, 4))


def test_compare_speeds_reports_difference_and_z_over_standing_runs_only():
    ours = [_run(1, False, v5=1.6), _run(2, False, v5=1.8), _run(3, True, 4.0)]
    orig = [_run(1, False, v5=1.5), _run(2, False, v5=1.5), _run(3, False, v5=1.8)]
    c = T.compare_speeds(ours, orig)["v5"]
    assert (c["ours_n"], c["original_n"]) == (2, 3)
    assert c["diff"] == pytest.approx(1.7 - 1.6)
    assert c["z"] == pytest.approx(T.welch_z(1.7, c["ours_sd"], 2, 1.6, c["original_sd"], 3))
    assert c["ours_sd"] == pytest.approx(math.sqrt(0.02))
    assert T.compare_speeds(ours, orig)["v6"]["ours_n"] == 0


def test_the_originals_fall_counts_reproduce_the_reference_summary():
    expected = {"A": (0, 40, 39, 40), "D": (22, 40, 18, 18), "S": (1, 40, 7, 39), "L": (3, 40, 2, 37)}
    for name, (k0, n0, k1, n1) in expected.items():
        f = T.fall_counts(T.original_runs(name), PROTOCOLS[name].ramp_window_start)
        assert (f["before"]["k"], f["before"]["n"], f["from_ramp"]["k"], f["from_ramp"]["n"]) == (k0, n0, k1, n1)


# --- protocols and speeds ------------------------------------------------------------------------------------------
def test_every_protocol_profile_passes_through_its_knots_and_is_straight_between_them():
    assert set(PROTOCOLS) == {"A", "D", "G", "S", "L"}
    for p in PROTOCOLS.values():
        prof = p.profile()
        np.testing.assert_allclose(prof(np.array(p.times)), p.values, atol=1e-12)
        mid = 0.5 * (np.array(p.times[:-1]) + np.array(p.times[1:]))
        np.testing.assert_allclose(prof(mid), 0.5 * (np.array(p.values[:-1]) + np.array(p.values[1:])), atol=1e-12)
    d = PROTOCOLS["D"]
    assert d.profile()(6.9) == pytest.approx(1.70 - 0.25 * 0.9)        # the 0.25 m/s² slow-down
    assert (d.duration, d.ramp_window_start) == (12.0, 6.0)


def test_windows_name_the_segments_between_knots():
    d = PROTOCOLS["D"].windows()
    assert d == {"steady": (0.0, 2.2), "plateau": (3.1, 6.0), "ramp": (6.0, 7.8), "after": (7.8, math.inf)}
    a = PROTOCOLS["A"].windows()
    assert a == {"steady": (0.0, 5.0), "ramp": (5.0, 6.6), "after": (6.6, math.inf)}


def test_centred_mean_speed_of_a_linearly_accelerating_trace_is_the_speed_at_the_centre():
    t = np.arange(0.0, 12.0 + 1e-9, 0.01)
    x = 1.3 * t + 0.1 * t * t                       # v(t) = 1.3 + 0.2 t
    for tc in T.SPEED_TIMES:
        assert T.centred_mean_speed(t, x, tc) == pytest.approx(1.3 + 0.2 * tc, rel=1e-12)
    assert T.centred_mean_speed(t, x, 5.0, t_fall=5.6) == pytest.approx(2.3)
    assert math.isnan(T.centred_mean_speed(t, x, 5.0, t_fall=5.4))     # fell before t + 0.5 s
    assert math.isnan(T.centred_mean_speed(t[:1000], x[:1000], 10.0))   # trace ends at 9.99 s
    trace = T.centred_mean_trace(t, x, np.array([1.0, 11.8]))
    assert trace[0] == pytest.approx(1.5) and math.isnan(trace[1])


# --- strike rows ---------------------------------------------------------------------------------------------------
def _probe(t: float, **flags) -> dict:
    p = {"t": t, "strike_R": False, "strike_L": False, "takeoff_R": False, "takeoff_L": False, "nb": 0,
         "vreq": 1.5, "tau": 0.05, "vx": 1.6, "theta_torso": 0.1, "omega_torso": -1.0, "theta_waist": 0.09,
         "omega_waist": 0.0, "x_R": 10.0 * t, "x_L": 10.0 * t + 0.5}
    p.update(flags)
    return p


def test_strike_recorder_measures_stance_flight_periods_and_step_length():
    rec = T.StrikeRecorder()
    for p in (_probe(0.100, strike_R=True, nb=1), _probe(0.250, strike_L=True, nb=2),   # R still in stance
              _probe(0.300, takeoff_R=True), _probe(0.460, takeoff_L=True),
              _probe(0.500, strike_R=True, nb=3), _probe(0.700, takeoff_R=True, strike_L=True, nb=4)):
        rec.update(p)
    r1, l2, r3, l4 = rec.rows
    assert math.isnan(r1["stride_period"]) and math.isnan(r1["step_period"]) and r1["flight"] == 0.0
    assert math.isnan(l2["stance_prev"]) and l2["flight"] == 0.0
    assert l2["step_length"] == pytest.approx((10 * 0.25 + 0.5) - 10 * 0.1)
    assert r3["stance_prev"] == pytest.approx(0.21) and r3["flight"] == pytest.approx(0.04)
    assert r3["stride_period"] == pytest.approx(0.4) and r3["step_period"] == pytest.approx(0.25)
    assert l4["stance_prev"] == pytest.approx(0.2) and l4["flight"] == pytest.approx(0.0)   # take-off counts first
    assert [r["leg"] for r in rec.rows] == ["R", "L", "R", "L"] and list(r1) == list(T.STRIKE_COLUMNS)


def test_strike_window_stats_count_strikes_from_the_switch_on_and_the_share_at_the_minimum_stance():
    table = {c: np.full(8, 1.0) for c in T.WINDOW_STATS}
    table["t"] = np.array([0.5, 1.0, 1.5, 1.8, 3.0, 3.2, 3.4, 3.6])
    table["nb"] = np.array([4, 5, 6, 7, 8, 9, 10, 11])
    table["stance_prev"] = np.array([0.2, 0.2, 0.2, 0.23, 0.201, 0.2012, 0.21, np.nan])
    table["stride_period"] = np.array([9, 9, 0.5, 0.6, 0.4, 0.4, 0.4, 0.4])
    s = T.strike_window_stats(table, {"steady": (0.0, 2.0), "plateau": (3.0, 4.0)})
    assert s["steady"]["n"] == 2 and s["steady"]["stride_period"] == pytest.approx(0.55)
    assert s["steady"]["at_min_stance"] == pytest.approx(0.5)
    assert s["plateau"]["n"] == 4 and s["plateau"]["at_min_stance"] == pytest.approx(2 / 3)


# --- a transient run through the simulator -------------------------------------------------------------------------
def test_noise_free_protocol_L_truncated_to_8s_is_pinned_and_the_instrumented_run_has_the_same_dynamics():
    # Pins today's behaviour (paper set, fidelity "paper", torque noise off): a regression of one transient case.
    proto = PROTOCOLS["L"]
    r = T.run_protocol(proto, seed=0, torque_noise=False, duration=8.0)
    assert r.fell is False and r.t_fall is None
    assert r.speeds[5.0] == pytest.approx(1.724931255145691, abs=1e-9)
    assert r.speeds[6.0] == pytest.approx(1.7427611680207402, abs=1e-9)
    assert r.speeds[7.0] == pytest.approx(1.6405434197551099, abs=1e-9)
    assert math.isnan(r.speeds[8.0])                                   # the window would end at 8.5 s
    ri = T.run_protocol(proto, seed=0, torque_noise=False, duration=8.0, instrumented=True)
    assert ri.fell is False and ri.speeds == r.speeds
    nb = [s["nb"] for s in ri.strikes]
    assert nb == list(range(1, len(nb) + 1)) and len(nb) > 25
    assert all(a["leg"] != b["leg"] for a, b in zip(ri.strikes, ri.strikes[1:], strict=False))
    late = [s for s in ri.strikes if s["nb"] >= T.SWITCH_STRIKE]
    assert all(s["vreq"] == pytest.approx(1.6, abs=1e-12) for s in late if 3.0 < s["t"] < 6.0)
    assert all(0.19 < s["stance_prev"] < 0.3 for s in late if math.isfinite(s["stance_prev"]))


def test_first_strikes_pairs_the_two_runs_strike_by_strike_with_the_offset_in_ms():
    from eval.transient import first_strikes

    orig = {"t": np.array([0.078, 0.368, 0.578]), "vx": np.array([1.6, 1.9, 1.9]),
            "theta_torso": np.array([0.26, 0.23, 0.04])}
    ours = {"t": np.array([0.078, 0.366]), "vx": np.array([1.59, 1.96]), "theta_torso": np.array([0.26, 0.24])}
    rows = first_strikes(ours, orig, n=5)
    assert [r["nb"] for r in rows] == [1, 2]                            # as many as the shorter run has
    assert rows[1]["dt_ms"] == pytest.approx(-2.0)
    assert rows[1]["vx_ours"] == 1.96 and rows[1]["theta_torso_original"] == 0.23
    assert len(first_strikes(orig, orig, n=2)) == 2
