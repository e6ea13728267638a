"""Speed-command profiles: values, vectorisation, reproducibility, bounds and the Fig. 3 reconstruction."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coman_run_env.task import speed_profiles as sp

T = np.arange(0.0, 70.0, 0.001)


def test_constant_is_constant_scalar_and_vector():
    p = sp.constant(1.5)
    assert p.is_constant
    assert p(3.0) == 1.5 and isinstance(p(3.0), float)
    assert np.array_equal(p(np.array([0.0, 1.0, 2.0])), [1.5, 1.5, 1.5])
    assert repr(p) == "constant(1.5)"


def test_steps_hold_each_value_from_its_time():
    p = sp.steps([0.0, 10.0, 20.0], [1.5, 1.3, 1.6])
    assert not p.is_constant
    assert [p(t) for t in (-1.0, 0.0, 9.999, 10.0, 19.0, 20.0, 99.0)] == [1.5, 1.5, 1.5, 1.3, 1.3, 1.6, 1.6]
    assert np.array_equal(p(np.array([5.0, 15.0, 25.0])), [1.5, 1.3, 1.6])
    assert "steps(" in repr(p)
    assert sp.steps([0.0, 5.0], [1.4, 1.4]).is_constant


def test_ramp_interpolates_between_t0_and_t1():
    p = sp.ramp(2.0, 4.0, 1.3, 1.7)
    assert p(0.0) == 1.3 and p(2.0) == 1.3
    assert p(3.0) == pytest.approx(1.5)
    assert p(4.0) == 1.7 and p(10.0) == 1.7
    assert repr(p) == "ramp(t0=2, t1=4, v0=1.3, v1=1.7)"
    assert not p.is_constant


def test_vector_and_scalar_evaluation_agree():
    for p in (sp.fig3_like(), sp.piecewise_random(1), sp.ramp(1, 2, 1.4, 1.5)):
        t = np.linspace(0, 70, 97)
        assert np.array_equal(p(t), np.array([p(float(x)) for x in t]))
        assert p(t.reshape(97, 1)).shape == (97, 1)


def test_piecewise_random_is_reproducible_from_seed():
    a, b, c = sp.piecewise_random(7), sp.piecewise_random(7), sp.piecewise_random(8)
    assert np.array_equal(a(T), b(T))
    assert not np.array_equal(a(T), c(T))
    g1, g2 = np.random.default_rng(5), np.random.default_rng(5)
    assert np.array_equal(sp.piecewise_random(g1)(T), sp.piecewise_random(g2)(T))
    assert "seed=7" in repr(a)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31), st.floats(0.5, 1.5), st.just(0.0) | st.floats(0.01, 0.5), st.floats(0.05, 0.5))
def test_piecewise_random_stays_in_bounds_and_respects_acceleration(seed, v_min, width, acc):
    p = sp.piecewise_random(seed, v_min=v_min, v_max=v_min + width, max_acceleration=acc, duration=30.0)
    v = p(np.arange(0.0, 35.0, 0.01))
    assert v.min() >= v_min - 1e-12 and v.max() <= v_min + width + 1e-12
    if width == 0.0:
        assert p.is_constant
        return
    slopes = np.abs(np.diff(p.values)) / np.diff(p.times)
    assert slopes.max() <= acc * (1 + 1e-9)
    assert p.times[-1] >= 30.0


def test_piecewise_random_holds_segments_of_the_requested_length():
    p = sp.piecewise_random(0, segment_duration=(2.0, 6.0), v_initial=1.5)
    assert p(0.0) == 1.5
    holds = np.diff(p.times)[0::2]          # knots alternate: hold start → ramp start → ramp end (= next hold start)
    assert holds.min() >= 2.0 - 1e-12 and holds.max() <= 6.0 + 1e-12


def test_fig3_starts_at_1_5_until_about_1_3_s():
    p = sp.fig3_like()
    assert np.all(p(np.arange(0.0, 1.3, 0.001)) == 1.5)
    assert p(1.5) > 1.5
    assert repr(p) == "fig3_like()"


def test_fig3_shape_facts():
    p = sp.fig3_like()
    v = p(T)
    assert v.min() == 1.25 and v.max() == 1.70                       # the operator's range
    fast = T[v > 1.65]
    assert fast.min() > 5.5 and fast.max() < 7.2                      # > 1.65 only around 6–7 s
    assert np.all(v[(T >= 8.7) & (T < 18.0)] == 1.25)                 # lowest command ≈ 8–18 s
    assert np.all(v[(T >= 25.0) & (T < 30.0)] > 1.55)                 # ≈ 25–30 s
    assert np.all(v[(T >= 44.0) & (T < 48.0)] > 1.55)                 # ≈ 44–48 s
    assert np.all(v[(T >= 32.0) & (T < 43.0)] <= 1.55)                # mid-range between
    assert np.all((v[T >= 50.0] >= 1.3) & (v[T >= 50.0] <= 1.55))
    assert not p.is_constant


def test_fig3_moves_in_key_steps_every_9_ms():
    p = sp.fig3_like()
    steps = np.abs(np.diff(p.values))
    assert np.all(steps <= 0.00225 + 1e-12)
    assert np.mean(np.isclose(steps, 0.00225)) > 0.99                 # only the clamped last steps are shorter
    assert np.diff(p.times).min() == pytest.approx(0.009)


def test_profiles_pickle_for_worker_processes():
    for p in (sp.constant(1.4), sp.fig3_like(), sp.piecewise_random(2), sp.ramp(0, 1, 1.3, 1.4)):
        q = pickle.loads(pickle.dumps(p))
        assert np.array_equal(q(T[::100]), p(T[::100])) and repr(q) == repr(p)


@pytest.mark.parametrize("factory", [
    lambda: sp.constant(float("nan")),
    lambda: sp.constant(-1.0),
    lambda: sp.constant("fast"),
    lambda: sp.steps([0.0, 1.0], [1.5]),
    lambda: sp.steps([1.0, 0.5], [1.5, 1.4]),
    lambda: sp.steps([], []),
    lambda: sp.ramp(2.0, 1.0, 1.3, 1.5),
    lambda: sp.ramp(0.0, float("inf"), 1.3, 1.5),
    lambda: sp.piecewise_random(0, v_min=1.7, v_max=1.2),
    lambda: sp.piecewise_random(0, segment_duration=(0.0, 1.0)),
    lambda: sp.piecewise_random(0, max_acceleration=0.0),
    lambda: sp.piecewise_random(0, duration=-1.0),
    lambda: sp.piecewise_random(0, v_initial=2.0),
    lambda: sp.piecewise_random("zero"),
])
def test_bad_arguments_raise_value_error(factory):
    with pytest.raises(ValueError):
        factory()


# --- shaped reference -------------------------------------------------------------------------------------------
def test_shaped_reference_leads_a_ramp_by_lead_times_slope():
    cmd = sp.ramp(1.0, 3.0, 1.3, 1.5)                         # 0.1 m/s² between 1 s and 3 s
    ref = sp.shaped_reference(cmd, lead=1.5, slope_window=0.25)
    t = np.array([0.5, 2.0, 2.9, 3.1, 3.3])
    # before the ramp: unchanged; on it: c + 1.5 s × 0.1 m/s²; 0.1 s after it the window still sees 0.15 s of ramp
    want = np.array([1.3, 1.4 + 0.15, 1.49 + 0.15, 1.5 + 1.5 * (1.5 - (1.3 + 0.1 * 1.85)) / 0.25, 1.5])
    np.testing.assert_allclose(ref(t), want, atol=1e-12)
    assert ref(2.0) == pytest.approx(1.55)


def test_shaped_reference_bounds_clip_the_lead_and_cap_the_command():
    ref = sp.shaped_reference(sp.ramp(0.0, 1.0, 1.3, 1.7), lead=3.0, v_max=1.7)
    assert ref(0.9) == pytest.approx(1.7)                     # 1.66 + 3 × 0.4 capped
    down = sp.shaped_reference(sp.ramp(0.0, 1.0, 1.7, 1.3), lead=3.0, v_min=1.25)
    assert down(0.9) == pytest.approx(1.25)
    cap = sp.shaped_reference(sp.steps([0.0, 5.0], [1.5, 1.7]), v_max=1.6)    # no lead: a pure speed limit
    np.testing.assert_allclose(cap(np.array([1.0, 6.0])), [1.5, 1.6])


@settings(max_examples=40, deadline=None)
@given(v=st.floats(1.25, 1.7), lead=st.floats(0.0, 5.0), window=st.floats(0.01, 2.0),
       t=st.floats(0.0, 100.0))
def test_shaped_reference_passes_a_constant_command_within_its_bounds_unchanged(v, lead, window, t):
    ref = sp.shaped_reference(sp.constant(v), lead=lead, slope_window=window, v_min=1.2, v_max=1.8)
    assert ref.is_constant
    assert ref(t) == pytest.approx(v, abs=1e-12)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), t=st.floats(0.5, 60.0))
def test_shaped_reference_is_causal(seed, t):
    """v_ref(t) depends only on the command at t and t − h: changing the command after t changes nothing."""
    cmd = sp.piecewise_random(seed, duration=70.0)
    cut = sp.PiecewiseLinear([0.0, t, t + 1.0], [float(cmd(0.0)), float(cmd(t)), 1.7])
    spliced = lambda x: np.where(np.asarray(x) <= t, cmd(x), cut(x))  # noqa: E731 - same past, another future
    a = sp.shaped_reference(cmd, lead=1.2, v_max=1.65)
    b = sp.shaped_reference(spliced, lead=1.2, v_max=1.65)
    assert a(t) == pytest.approx(b(t), abs=1e-12)


def test_shaped_reference_without_lead_or_bounds_is_the_command():
    cmd = sp.fig3_like()
    t = np.linspace(0.0, 70.0, 7001)
    np.testing.assert_array_equal(sp.shaped_reference(cmd)(t), cmd(t))


@pytest.mark.parametrize("kwargs", [{"lead": -0.1}, {"lead": float("nan")}, {"slope_window": 0.0},
                                    {"v_min": 1.7, "v_max": 1.3}, {"v_max": -1.0}, {"command": 1.5}])
def test_shaped_reference_bad_arguments_raise_value_error(kwargs):
    args = {"command": sp.constant(1.5), "lead": 1.0, **kwargs}
    with pytest.raises(ValueError):
        sp.shaped_reference(**args)
