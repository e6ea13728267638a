"""Matsuoka CPG: reference states of the original, oscillation period vs τ, phase order, inputs, prediction error."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from coman_run_env.control import cpg as C
from coman_run_env.params import ControllerParams

P = ControllerParams.paper()
K = np.array([P[n] for n in C.CPG_CONST_NAMES])
TAU = P["K_tau"]


def _free_run(tau, dt, t_end, x5_0=0.1):
    c = C.init_cpg_state()
    c[C.C_X + 4] = x5_0
    n = int(round(t_end / dt))
    xs = np.empty((n, 6))
    for i in range(n):
        C.matsuoka_euler(c, K, tau, dt, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
        xs[i] = c[C.C_X:C.C_X + 6]
    return np.arange(1, n + 1) * dt, xs


def _onsets(t, x, after):
    up = np.flatnonzero((x[:-1] <= 0) & (x[1:] > 0)) + 1
    return t[up][t[up] > after]


def _matsuoka_rhs(_t, s, tau):
    """Independent restatement of docs/controller.md#cpg-dynamics (inhibition matrix form) for scipy."""
    ba, bb, bc, ga, gb, gc, ea, eb, ec, ed, ee, ef, eg = K
    x, v = s[:6], s[6:]
    y = np.maximum(x, 0.0)
    W = np.zeros((6, 6))
    for i, j, w in ((0, 3, ea), (0, 1, ed), (0, 4, ee), (1, 4, eb), (1, 0, ed), (1, 3, ee), (2, 5, ec), (2, 1, ef),
                    (2, 4, eg), (3, 0, ea), (3, 4, ed), (3, 1, ee), (4, 1, eb), (4, 3, ed), (4, 0, ee), (5, 2, ec),
                    (5, 4, ef), (5, 1, eg)):
        W[i, j] = w
    beta = np.array([ba, bb, bc, ba, bb, bc])
    gamma = np.array([ga, gb, gc, ga, gb, gc])
    dx = (-x - beta * v - W @ y + 1.0) / tau
    dv = (-v + y) / (gamma * tau)
    return np.concatenate([dx, dv])


# ------------------------------------------------------------------------------------------------- reference states
def _scripted_run(t_end_ms, strike_ms=78):
    """Open-loop CPG of the first ticks of the paper-era run (docs/results.md#the-originals-published-results): flight
    until the first right
    strike at 78 ms, then right stance (s_R = 1, n_s = 1); τ = K_τ (first six strikes)."""
    c = C.init_cpg_state()
    out = {}
    for i in range(1, t_end_ms + 1):
        after = i >= strike_ms
        C.cpg_tick(c, K, TAU, i * 1e-3, 1e-3, i == strike_ms, False, not after, float(after), float(after), False)
        out[i] = c[C.C_X:C.C_X + 6].copy()
    return out


@pytest.mark.parametrize(("t_ms", "want"), [
    (10, (-0.0533, -0.0702, -0.0508, -0.0541, 0.1534, -0.0649)),
    (50, (-0.1712, -0.2254, -0.1631, -0.1739, 0.0153, -0.2084)),
    (100, (0.0711, -0.0447, 0.1331, 0.0112, 0.2101, -0.0775)),
])
def test_states_match_the_original_first_ticks(t_ms, want):
    got = _scripted_run(100)[t_ms]
    np.testing.assert_allclose(got, want, atol=5.01e-5)          # reference printed to 4 decimals


def test_first_tick_excites_only_n5():
    x = _scripted_run(1)[1]
    np.testing.assert_allclose(x, [0, 0, 0, 0, 1e-3 / TAU, 0], atol=1e-15)


# ------------------------------------------------------------------------------------------------- free oscillation
def test_free_oscillation_period_scales_with_tau():
    periods = []
    for tau in (0.04, 0.05286, 0.07):
        t, xs = _free_run(tau, tau / 200.0, 60 * tau)
        on = _onsets(t, xs[:, 4], 30 * tau)
        periods.append(np.mean(np.diff(on)) / tau)
    np.testing.assert_allclose(periods, periods[0], rtol=2e-3)


def test_free_oscillation_period_matches_an_independent_integration():
    tau = TAU
    t, xs = _free_run(tau, 1e-5, 3.0)
    period = np.mean(np.diff(_onsets(t, xs[:, 4], 1.5)))
    s0 = np.zeros(12)
    s0[4] = 0.1
    sol = solve_ivp(_matsuoka_rhs, (0, 3.0), s0, args=(tau,), max_step=5e-4, rtol=1e-9, atol=1e-11,
                    dense_output=True)
    tt = np.arange(0, 3.0, 1e-5)
    x5 = sol.sol(tt)[4]
    period_ref = np.mean(np.diff(_onsets(tt, x5, 1.5)))
    assert period == pytest.approx(period_ref, rel=2e-3)
    # at the 1 ms tick the period is ≈ 0.5 s, i.e. a ≈ 2 Hz stride (docs/results.md#the-originals-published-results item
    # 4)
    t, xs = _free_run(tau, 1e-3, 3.0)
    assert 0.47 <= np.mean(np.diff(_onsets(t, xs[:, 4], 1.5))) <= 0.52


def test_natural_firing_order():
    """N5 → N1/N3 → N2 → N4/N6 → N5 (docs/controller.md#cpg-dynamics)."""
    t, xs = _free_run(TAU, 1e-4, 3.0)
    t5 = _onsets(t, xs[:, 4], 1.5)[0]
    nxt = [(_onsets(t, xs[:, j], t5)[0]) for j in range(6)]
    order = np.argsort(nxt)
    # the first onset after N5's is N1 or N3, then the other, then N2, then N4/N6, then N5 again
    assert set(order[:2]) == {0, 2}
    assert order[2] == 1
    assert set(order[3:5]) == {3, 5}
    assert order[5] == 4


# ------------------------------------------------------------------------------------------------- inputs
def test_initial_inputs_only_excite_n5_before_10_ms():
    c = C.init_cpg_state()
    assert C.cpg_inputs(c, 0.009, True, 0.0, 0.0, False) == (0, 0, 0, 0, 1, 0, False)
    assert C.cpg_inputs(c, 0.010, True, 0.0, 0.0, False)[:6] == (1, 1, 1, 1, 1, 1)


def test_too_fast_reset_zeroes_the_inputs_in_flight():
    c = C.init_cpg_state()
    c[C.C_X + 4] = 0.2                                   # N5 fires while the last stance leg was the left one
    assert C.cpg_inputs(c, 0.5, True, 0.0, 3.0, False) == (0, 0, 0, 0, 0, 0, True)
    assert not C.cpg_inputs(c, 0.5, False, 0.0, 3.0, False)[6]        # not in flight
    c[C.C_LAST_RIGHT] = 1.0
    assert not C.cpg_inputs(c, 0.5, True, 0.0, 3.0, False)[6]         # after a right stance N2 is the one tested
    c[C.C_X + 1] = 0.1
    assert C.cpg_inputs(c, 0.5, True, 0.0, 3.0, False)[6]


def test_strike_alignment_pushes_the_late_neuron_and_suppresses_competitors():
    c = C.init_cpg_state()
    c[C.C_X:C.C_X + 6] = (0.3, -0.2, 0.0, 0.4, -0.5, 0.0)
    c[C.C_FR] = 1.0
    u = C.cpg_inputs(c, 0.5, False, 1.0, 2.0, True)           # HEAD variant: attenuation only by support
    # f_R: u4 −= y4, u5 += [x5]⁻ ; support right (s_R = 1): u2 −= y2 (= 0), u4 −= y4, u6 −= y6
    assert u[3] == pytest.approx(1 - 0.4 - 0.4)
    assert u[4] == pytest.approx(1 + 0.5)
    assert u[0] == pytest.approx(1.0)                          # sup_L = 0


def test_paper_era_and_head_attenuation_differ():
    c = C.init_cpg_state()
    c[C.C_X:C.C_X + 6] = (0.3, 0.2, 0.1, 0.4, 0.5, 0.6)
    # n_s = 0, left support (s_R = 0, not in flight): paper-era attenuates u1 by y1 always; HEAD only once n_s > 0
    pe = C.cpg_inputs(c, 0.5, False, 0.0, 0.0, False)
    hd = C.cpg_inputs(c, 0.5, False, 0.0, 0.0, True)
    assert pe[0] == pytest.approx(1 - 0.3) and hd[0] == 1.0
    # n_s > 0: paper-era subtracts y1 twice from u1 and never touches u2, u5
    pe = C.cpg_inputs(c, 0.5, False, 0.0, 1.0, False)
    hd = C.cpg_inputs(c, 0.5, False, 0.0, 1.0, True)
    assert pe[0] == pytest.approx(1 - 0.6) and pe[4] == 1.0 and pe[2] == pytest.approx(1 - 0.1)
    assert hd[0] == pytest.approx(1 - 0.3) and hd[4] == pytest.approx(1 - 0.5)


def test_flight_after_a_right_take_off_has_no_left_support():
    c = C.init_cpg_state()
    c[C.C_X:C.C_X + 6] = (0.3, -0.1, 0.0, -0.1, -0.1, 0.0)
    c[C.C_LAST_RIGHT] = 1.0                                   # x2 < 0: not too fast
    u = C.cpg_inputs(c, 0.5, True, 0.0, 1.0, True)            # flight, s_R = 0 → sup_L = 0
    assert u[0] == 1.0


# ------------------------------------------------------------------------------------------------- prediction error
def test_late_neuron_gives_a_positive_error_from_the_strike():
    c = C.init_cpg_state()
    c[C.C_X:C.C_X + 6] = (-0.1, -0.1, -0.1, -0.1, -0.2, -0.1)       # N5 silent at the right strike
    c[C.C_V:C.C_V + 6] = 0.0
    t_strike = 1.0
    closed_at = None
    for i in range(200):
        t = t_strike + i * 1e-3
        C.cpg_tick(c, K, TAU, t, 1e-3, i == 0, False, False, 1.0, 3.0, False)
        if c[C.C_ERR_COUNT] == 1 and closed_at is None:
            closed_at = t
    assert closed_at is not None
    assert c[C.C_ERR_MEAN] == pytest.approx(closed_at - t_strike)
    assert c[C.C_ERR_MEAN] > 0


def test_early_neuron_gives_the_time_between_too_fast_and_strike():
    c = C.init_cpg_state()
    c[C.C_X:C.C_X + 6] = (-0.2, -0.2, -0.2, -0.2, 0.3, -0.2)        # flight, last stance left, N5 already firing
    C.cpg_tick(c, K, TAU, 0.40, 1e-3, False, False, True, 0.0, 3.0, False)
    assert c[C.C_PENDING] == 1.0
    for i in range(1, 30):
        C.cpg_tick(c, K, TAU, 0.40 + i * 1e-3, 1e-3, False, False, True, 0.0, 3.0, False)
    C.cpg_tick(c, K, TAU, 0.43, 1e-3, True, False, False, 1.0, 4.0, False)       # right strike, N5 > 0
    assert c[C.C_ERR_COUNT] == 1
    assert c[C.C_ERR_MEAN] == pytest.approx(0.43 - 0.40)


def test_phases_follow_the_primary_neurons():
    c = C.init_cpg_state()
    for xs, want in (((0, 0, 0, 0, 0.1, 0), (1, 3)), ((0.1, 0, 0, 0, 0, 0), (2, 4)), ((0, 0.1, 0, 0, 0, 0), (3, 1)),
                     ((0, 0, 0, 0.1, 0, 0), (4, 2)), ((0, 0, 0.3, 0, 0, 0.2), (0, 0))):
        c[C.C_X:C.C_X + 6] = xs
        assert C.leg_phases(c) == want
