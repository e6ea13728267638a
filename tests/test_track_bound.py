"""The idealised-body bound of eval.track_bound: lag filter, trailing mean and the RMS it implies."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coman_run_env.task.speed_profiles import constant, piecewise_random, ramp
from eval.track_bound import first_order_lag, ideal_rms, trailing_mean


def test_first_order_lag_follows_the_exponential_step_response():
    u = np.r_[np.zeros(10), np.ones(3000)]
    y = first_order_lag(u, tau=0.5, dt=1e-3)
    k = np.arange(3000) + 1
    np.testing.assert_allclose(y[10:], 1.0 - np.exp(-k * 1e-3 / 0.5), atol=1e-12)
    np.testing.assert_array_equal(first_order_lag(u, 0.0), u)
    with pytest.raises(ValueError, match="tau"):
        first_order_lag(u, -1.0)


def test_a_dead_time_adds_to_the_trailing_means_half_second_on_a_ramp():
    # over a ramp spanning the whole run, the trailing 1 s mean of a body d seconds late trails by slope·(0.5 + d)
    cmd = ramp(0.0, 70.0, 1.3, 1.65)                                    # 0.005 m/s²
    for d in (0.0, 0.3, 1.0):
        assert ideal_rms(cmd, 0.0, dead_time=d) == pytest.approx(0.005 * (0.5 + d), rel=1e-3)
    with pytest.raises(ValueError, match="dead_time"):
        ideal_rms(cmd, 0.0, dead_time=-0.1)


def test_trailing_mean_averages_the_last_n_samples():
    v = np.arange(10.0)
    np.testing.assert_allclose(trailing_mean(v, 3), [0, 0.5, 1, 2, 3, 4, 5, 6, 7, 8])


def test_a_body_that_runs_the_constant_command_scores_zero_and_a_capped_one_scores_its_shortfall():
    assert ideal_rms(constant(1.5), tau=0.8) == pytest.approx(0.0, abs=1e-9)      # cumulative-sum rounding
    assert ideal_rms(constant(1.7), tau=0.0, v_cap=1.6) == pytest.approx(0.1, abs=1e-9)


def test_the_trailing_mean_alone_lags_a_ramp_by_half_a_second():
    # a perfect body on a 0.1 m/s² ramp from 10 to 14 s; its trailing 1 s mean trails the command by
    # 0.1·s − 0.05·s² over 10-11 s (s = t − 10 s), by 0.05 m/s over 11-14 s and by 0.05·(1 − s)² over 14-15 s
    # (s = t − 14 s); zero elsewhere from 5 s on
    r = ideal_rms(ramp(10.0, 14.0, 1.3, 1.7), tau=0.0, duration=20.0)
    gap = (0.01 / 3 - 0.005 / 2 + 0.0025 / 5) + 3.0 * 0.05**2 + 0.05**2 / 5.0      # ∫ error² dt [m²/s]
    assert r == pytest.approx(math.sqrt(gap / 15.0), rel=0.005)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000), tau=st.floats(0.0, 1.5), extra=st.floats(0.05, 1.0))
def test_a_slower_body_never_tracks_better(seed, tau, extra):
    cmd = piecewise_random(seed=seed, duration=30.0)
    assert ideal_rms(cmd, tau + extra, duration=30.0) >= ideal_rms(cmd, tau, duration=30.0) - 1e-12


@pytest.mark.parametrize("tau, dead", [(0.8, 0.3), (2.0, 0.5)])
def test_fit_steps_recovers_a_first_order_answer_within_the_bias_of_the_centred_mean(tau, dead):
    """The fit is made to the centred 1 s mean, which rounds the corner of the answer: the fitted time constant comes
    out up to 0.15 s long and the dead time up to 0.1 s short (0.905 s and 0.245 s for 0.8 s and 0.3 s)."""
    from eval.track_bound import fit_steps

    t = np.arange(1, 4501) * 0.01
    v = np.full_like(t, 1.35)
    up = t > 15.0 + dead
    v[up] = 1.35 + 0.2 * (1.0 - np.exp(-(t[up] - 15.0 - dead) / tau))
    fit = fit_steps(t, [v, v], [(15.0, 1.35, 1.55)])[0]
    assert fit["dv"] == pytest.approx(0.2, abs=0.005)
    assert tau <= fit["tau"] <= tau + 0.15
    assert dead - 0.1 <= fit["dead_time"] <= dead
    assert fit["t90"] > fit["t50"] > dead
