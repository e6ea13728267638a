"""baselines.rl.tracking_phases: ramp and hold labels, the pooled breakdown and the perfect tracker's floor."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.rl.tracking_phases import floor_rms, phase_breakdown, phase_labels

T = np.round(np.arange(0.0, 20.0, 0.01), 10)


def _command(t: np.ndarray, slope: float = 0.145) -> np.ndarray:
    """1.3 m/s until 8 s, a ramp at ``slope`` m/s² for 2 s, then held."""
    return 1.3 + slope * np.clip(t - 8.0, 0.0, 2.0)


def test_ramp_samples_are_labelled_ramp_and_holds_by_time_since_the_ramp_ended():
    lab = np.array(phase_labels(T, _command(T)))
    assert set(lab[(T > 8.0) & (T < 10.0)]) == {"ramp"}
    assert lab[np.searchsorted(T, 10.5)] == "hold 0–1 s" and lab[np.searchsorted(T, 13.5)] == "hold 3–5 s"
    assert lab[np.searchsorted(T, 16.0)] == "hold 5+ s" and lab[np.searchsorted(T, 6.5)] == "hold 5+ s"


def test_the_perfect_trackers_floor_is_the_trailing_means_lag_on_ramps():
    # window on the ramp (9–10 s): the 1 s trailing mean lags by slope x 0.5 s = 0.0725 m/s; in the second after
    # the ramp the lag decays as 0.0725 (1 − s)², mean square 0.0725² / 5; zero afterwards (t0 = 9 s to 20 s)
    assert floor_rms(T, np.full_like(T, 1.4)) == pytest.approx(0.0, abs=1e-12)
    lag = 0.145 * 0.5
    expected = lag * np.sqrt((1.0 + 1.0 / 5.0) / 11.0)
    assert floor_rms(T, _command(T), t0=9.0) == pytest.approx(expected, rel=0.01)


def test_the_breakdown_shares_add_up_and_a_constant_offset_is_a_bias():
    v = _command(T)
    bd = phase_breakdown([(T, v + 0.05, v), (T, v - 0.01, v)], t0=5.0)
    parts = [k for k in bd if k != "all"]
    assert sum(bd[k]["share_of_samples"] for k in parts) == pytest.approx(1.0)
    assert sum(bd[k]["share_of_squared_error"] for k in parts) == pytest.approx(1.0)
    assert bd["all"]["bias"] == pytest.approx(0.02) and bd["ramp"]["rms"] == pytest.approx(np.sqrt(0.0013))


def test_the_matched_breakdown_of_a_perfect_tracker_is_zero_on_ramps_where_the_other_shows_the_lag():
    from baselines.rl.metrics import running_mean

    v = _command(T)
    vm = running_mean(T, v)                                 # the 1 s trailing mean of a speed equal to the command
    matched = phase_breakdown([(T, vm, v)], t0=5.0, matched=True)
    plain = phase_breakdown([(T, vm, v)], t0=5.0)
    assert matched["all"]["rms"] == pytest.approx(0.0, abs=1e-9)
    assert plain["ramp"]["bias"] < -0.05
