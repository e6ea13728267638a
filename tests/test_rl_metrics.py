"""Episode measures of the RL protocol: running mean, tracking RMS, fitness from info, episode accumulation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines.rl.evaluation import EpisodeScores, benchmark_verdict, row_report, summarise
from baselines.rl.metrics import (
    EpisodeAccumulator,
    fitness_from_info,
    is_fall,
    matched_tracking_rms,
    running_mean,
    tracking_rms,
)
from coman_run_env.task.speed_means import trailing_mean_speed


@settings(max_examples=50, deadline=None)
@given(v=st.floats(0.5, 3.0), n=st.integers(30, 200), dt=st.floats(0.005, 0.1))
def test_running_mean_of_a_constant_is_that_constant_after_one_window(v, n, dt):
    t = np.arange(n) * dt
    m = running_mean(t, np.full(n, v), window=1.0)
    full = t >= 1.0 - 1e-12
    assert np.all(np.isnan(m[~full]))
    np.testing.assert_allclose(m[full], v, rtol=1e-9)


@settings(max_examples=50, deadline=None)
@given(a=st.floats(-2.0, 2.0), b=st.floats(-2.0, 2.0))
def test_running_mean_of_a_ramp_lags_it_by_half_a_window(a, b):
    t = np.linspace(0.0, 5.0, 501)
    m = running_mean(t, a * t + b, window=1.0)
    ok = t >= 1.0
    np.testing.assert_allclose(m[ok], a * (t[ok] - 0.5) + b, atol=1e-9)


@settings(max_examples=50, deadline=None)
@given(c=st.floats(-1.0, 1.0), t0=st.floats(0.0, 4.0))
def test_tracking_rms_of_a_constant_offset_is_its_magnitude_from_t0(c, t0):
    t = np.linspace(0.0, 10.0, 1001)
    cmd = 1.25 + 0.45 * np.sin(t)
    v = cmd + c
    v[t < t0 - 1e-9] += 5.0     # errors before t0 must not count (1 ns slack for sampled times)
    assert tracking_rms(t, v, cmd, t0=t0) == pytest.approx(abs(c), abs=1e-12)


def test_tracking_rms_is_nan_when_the_run_ends_before_t0():
    t = np.linspace(0.0, 3.0, 31)
    assert math.isnan(tracking_rms(t, np.ones_like(t), np.ones_like(t), t0=5.0))


def test_simulated_time_is_counted_exactly_across_falls_and_resets():
    acc = EpisodeAccumulator(1, control_dt=0.05)
    steps = [0.05, 0.10, 0.112]                          # the third step ends in a fall 12 ms into it
    assert sum(acc.step(0, {"t": t, "tracking_error": 0.1}) for t in steps) == pytest.approx(0.112)
    ep = acc.close(0, {"fitness": 10.0}, fell=True)
    assert ep["sim_seconds"] == pytest.approx(0.112) and ep["length"] == 3 and ep["fall"] == 1.0
    assert ep["tracking_error_rms"] == pytest.approx(0.1)
    assert acc.step(0, {"t": 0.05}) == pytest.approx(0.05)   # the next episode starts again from t = 0
    assert acc.step(0, {}) == pytest.approx(0.05)            # no "t" in info: one control_dt


def test_an_evaluated_episode_records_the_matched_rms_of_the_fitness_speed_term():
    acc = EpisodeAccumulator(1, control_dt=0.25)
    acc.step(0, {"t": 0.25, "tracking_error": 0.3})
    ep = acc.close(0, {"fitness": 10.0, "tracking_sq_sum": 0.0009 * 400, "tracking_ticks": 400}, fell=False)
    assert ep["matched_rms"] == pytest.approx(0.03) and ep["tracking_error_rms"] == pytest.approx(0.3)
    acc.step(0, {"t": 0.25})
    assert math.isnan(acc.close(0, {"fitness": 1.0}, fell=True)["matched_rms"])


def test_fitness_is_read_from_the_env_episode_end_info():
    total, comps = fitness_from_info({"fitness": 1234.5, "fitness_components": {"speed": 700.0, "time": 300.0}})
    assert total == 1234.5 and comps == {"speed": 700.0, "time": 300.0}
    assert math.isnan(fitness_from_info({})[0])


def test_an_episode_cut_by_the_time_limit_is_not_a_fall():
    assert not is_fall({"TimeLimit.truncated": True})
    assert is_fall({"TimeLimit.truncated": False}) and is_fall({})


def _piecewise_command(t):
    """1.3 m/s, a 0.145 m/s² ramp from 10 s to 1.6 m/s, held: the shape of the tracking task's commands."""
    return np.clip(1.3 + 0.145 * (t - 10.0), 1.3, 1.6)


def test_matched_rms_of_a_body_that_follows_the_command_exactly_is_zero_where_the_unmatched_one_is_the_ramp_lag():
    t = np.arange(0, 3001) * 0.01                           # a 10 ms trace, 30 s
    v_cmd = _piecewise_command(t)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v_cmd[1:] + v_cmd[:-1]) * 0.01)])   # exact for a piecewise-linear v
    v_mean = trailing_mean_speed(t, x, 100)                 # the trace's v_mean_1s
    assert matched_tracking_rms(t, v_mean, v_cmd) == pytest.approx(0.0, abs=1e-6)
    on_ramp = (t >= 11.0) & (t <= 12.0)
    np.testing.assert_allclose((v_mean - v_cmd)[on_ramp], -0.145 * 0.5, atol=1e-9)
    assert tracking_rms(t, v_mean, v_cmd) > 0.015


@settings(max_examples=30, deadline=None)
@given(c=st.floats(-0.3, 0.3))
def test_matched_rms_of_a_constant_speed_offset_is_its_magnitude_on_any_command(c):
    t = np.arange(0, 2001) * 0.01
    v_cmd = _piecewise_command(t)
    v_mean = running_mean(t, v_cmd) + c
    assert matched_tracking_rms(t, v_mean, v_cmd) == pytest.approx(abs(c), abs=1e-9)


def _scores(fit, rms, fell, rms_cmd=None):
    a = [np.atleast_2d(np.asarray(x, dtype=float)) for x in (fit, rms)]
    fell = np.atleast_2d(np.asarray(fell, dtype=bool))
    return EpisodeScores(a[0], a[1], fell, a[1] if rms_cmd is None else np.atleast_2d(np.asarray(rms_cmd, float)))


def test_benchmark_statistics_score_the_matched_rms_and_report_the_command_referenced_one_beside_it():
    rng = np.random.default_rng(0)
    n = 400
    law = _scores(2350 + rng.normal(0, 10, n), 0.050 + rng.normal(0, 0.003, n), np.zeros(n), np.full(n, 0.060))
    agent = _scores(law.fitness + 5 + rng.normal(0, 1, n), law.rms - 0.008, np.zeros(n), np.full(n, 0.061))
    s = summarise(agent, law, reps=300)
    assert s["delta_rms"] == pytest.approx(-0.008) and s["delta_rms_cmd"] == pytest.approx(0.001)
    assert s["delta_rms_ci"][1] < 0 < s["delta_rms_cmd_ci"][0]
    v = benchmark_verdict(s)
    assert v.passed and [ok for _, ok, _ in v.checks] == [True, True, True]


def test_verdict_fails_on_each_bar_alone():
    rng = np.random.default_rng(1)
    n = 400
    law = _scores(2350 + rng.normal(0, 10, n), 0.050 + rng.normal(0, 0.003, n), np.zeros(n))
    small_gain = _scores(law.fitness + 5, law.rms - 0.003, np.zeros(n))
    falls = _scores(law.fitness + 5, law.rms - 0.008, np.arange(n) < 12)         # 3 %: upper bound above 1 %
    no_fitness = _scores(law.fitness + rng.normal(0, 1, n), law.rms - 0.008, np.zeros(n))
    for contender, failed in ((small_gain, "tracking"), (falls, "falls"), (no_fitness, "fitness")):
        v = benchmark_verdict(summarise(contender, law, reps=300))
        assert not v.passed and [name for name, ok, _ in v.checks if not ok] == [failed]



def test_a_pooled_row_reports_each_run_against_the_law_beside_the_pooled_verdict():
    rng = np.random.default_rng(2)
    n = 100
    law = _scores(2350 + rng.normal(0, 10, n), 0.046 + rng.normal(0, 0.003, n), np.zeros(n))
    gains = (-0.006, -0.002)
    runs = [_scores(law.fitness[0] + 10, law.rms[0] + g, np.arange(n) < k) for g, k in zip(gains, (0, 2), strict=True)]
    pooled = EpisodeScores.stack(runs)
    row, lines = row_report("PPO (speed_residual)", ["runs/a-s0", "runs/a-s1/"], pooled, law)
    assert row["summary"]["delta_rms"] == pytest.approx(np.mean(gains))
    per = row["per_run"]
    assert [per[r]["delta_rms"] for r in ("runs/a-s0", "runs/a-s1/")] == pytest.approx(list(gains))
    assert [per[r]["falls"] for r in per] == [0, 2] and per["runs/a-s0"]["delta_rms_ci"][1] < 0
    assert lines[1].startswith("  a-s0: ") and "falls 2/100" in lines[2] and lines[-1].startswith("VERDICT")
    single, single_lines = row_report("CMA-ES", ["runs/b-s0"], runs[0], law)
    assert "per_run" not in single and len(single_lines) == len(lines) - 2
