"""Hill MTU: force–length, force–velocity, series/parallel/buffer elements, activation, geometry, the compiled step."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from coman_run_env import layout as L
from coman_run_env.control import muscles as M

TAB = M.build_muscle_table()
SOL = M.LEG_MUSCLE_TABLE[L.SOL]


# ------------------------------------------------------------------------------------------------- curves
def test_force_length_is_one_at_optimum_and_0_05_at_the_curve_width():
    l_opt = 0.047
    assert M.force_length(l_opt, l_opt) == 1.0
    for l in (l_opt * (1 - M.HILL.w), l_opt * (1 + M.HILL.w)):
        assert M.force_length(l, l_opt) == pytest.approx(0.05, rel=1e-12)      # exp(ln 0.05 · 1³)


def test_force_length_has_its_floor_far_from_the_optimum():
    assert M.force_length(0.047 * 3.0, 0.047) == M.HILL.f_l_floor
    assert M.force_length(0.0, 0.047) == M.HILL.f_l_floor                       # exp(ln 0.05 / 0.56³) ≈ 4e-8
    assert M.force_length(0.047 * 0.3, 0.047) == pytest.approx(math.exp(math.log(0.05) * (0.7 / 0.56) ** 3))


@settings(max_examples=100, deadline=None)
@given(st.floats(-0.9, 0.9))
def test_force_length_is_symmetric_and_bounded(dx):
    l_opt = 0.03
    a = M.force_length(l_opt * (1 + dx), l_opt)
    b = M.force_length(l_opt * (1 - dx), l_opt)
    assert a == pytest.approx(b, rel=1e-12)
    assert M.HILL.f_l_floor <= a <= 1.0


def test_force_velocity_points():
    v_max = 18.0
    assert M.ce_velocity(1.0, v_max) == 0.0                             # isometric
    assert M.ce_velocity(0.0, v_max) == -v_max                          # maximal shortening
    assert M.ce_velocity(1.5, v_max) == pytest.approx(v_max)            # eccentric saturation: −v_max·0.5/(−0.5)
    assert M.ce_velocity(0.5, v_max) == pytest.approx(-v_max * 0.5 / (1 + 5 * 0.5))
    assert M.ce_velocity(1.2, v_max) == pytest.approx(-v_max * 0.2 / (7.56 * 5 * (1.2 - 1.5) + 1 - 1.5))


@settings(max_examples=100, deadline=None)
@given(st.floats(0.0, 1.49), st.floats(0.001, 0.01))
def test_force_velocity_is_increasing(fv, d):
    assert M.ce_velocity(fv, 18.0) < M.ce_velocity(fv + d, 18.0)


def test_series_element_reaches_f_max_at_the_reference_strain():
    l_slack, f_max = 0.11, 1415.0
    assert M.series_force(l_slack * (1 + M.HILL.eps_ref), l_slack, f_max) == pytest.approx(f_max, rel=1e-12)
    assert M.series_force(l_slack * (1 + 2 * M.HILL.eps_ref), l_slack, f_max) == pytest.approx(4 * f_max, rel=1e-12)
    assert M.series_force(l_slack, l_slack, f_max) == 0.0
    assert M.series_force(0.9 * l_slack, l_slack, f_max) == 0.0


def test_parallel_and_buffer_elements():
    l_opt, f_max = 0.05, 400.0
    assert M.parallel_force(l_opt, l_opt, f_max) == 0.0
    assert M.parallel_force(l_opt * (1 + M.HILL.eps_pe), l_opt, f_max) == pytest.approx(f_max)
    assert M.buffer_force(0.44 * l_opt + 1e-9, l_opt, f_max) == 0.0
    assert M.buffer_force(0.44 * l_opt - M.HILL.eps_be * l_opt, l_opt, f_max) == pytest.approx(f_max)


def test_activation_step_response_is_the_discrete_first_order_filter():
    f = M.HILL.dt / M.HILL.tau_act
    a = 0.0
    for k in range(1, 31):
        a = M.activation_step(a, 1.0, f)
        assert a == pytest.approx(1.0 - (1.0 / (1.0 + f)) ** k, rel=1e-12)
    # about one time constant (10 ticks): ≈ 1 − e^{−1}
    assert 1.0 - (1.0 / 1.1) ** 10 == pytest.approx(1 - math.exp(-1), abs=0.03)


# ------------------------------------------------------------------------------------------------- geometry
def test_rf_knee_arm_follows_the_coded_law():
    assert M.RF_KNEE_K_CODED == pytest.approx(1.88829, abs=1e-5)
    assert M.RF_KNEE_K_INTENDED == pytest.approx(-0.40973, abs=1e-5)
    rf_knee = M.LEG_MUSCLE_TABLE[L.RF].arms[0]
    pmax = math.radians(rf_knee.phi_max_deg)
    r = [M.moment_arm(M.LAW_COS, rf_knee.r0, pmax, M.RF_KNEE_K_CODED, math.radians(d)) for d in (0, 40, 55, 135)]
    np.testing.assert_allclose(r, [-0.0068, -0.0260, -0.0228, 0.026], atol=1e-4)     # docs/controller.md#leg-muscles
    assert abs(M.moment_arm(M.LAW_COS, 0.026, pmax, M.RF_KNEE_K_CODED, math.radians(87.0))) < 5e-4


def _joint_angles_at_reference(i: int) -> np.ndarray:
    q = np.zeros(L.N_JOINTS)
    row = i * M.TAB_STRIDE
    for a in range(int(TAB[row + M.T_NARMS])):
        o = row + M.T_ARM0 + a * M.ARM_STRIDE
        q[int(TAB[o])] = TAB[o + 4]
    return q


@pytest.mark.parametrize("i", range(L.N_MUSCLES))
def test_mtu_length_is_l_opt_plus_l_slack_at_the_reference_angles(i):
    m = M.MUSCLES[i]
    assert M.mtu_length(TAB, i, _joint_angles_at_reference(i)) == pytest.approx(m.l_opt + m.l_slack, abs=1e-15)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, L.N_MUSCLES - 1), st.lists(st.floats(-1.5, 1.5), min_size=10, max_size=10))
def test_length_change_derivative_is_minus_sign_rho_arm(i, qs):
    """dΔl/dq = −s ρ r(q) for every arm (the torque arm and the length law are consistent)."""
    q = np.array(qs)
    row = i * M.TAB_STRIDE
    for a in range(int(TAB[row + M.T_NARMS])):
        o = row + M.T_ARM0 + a * M.ARM_STRIDE
        j = int(TAB[o])
        h = 1e-6
        qp, qm = q.copy(), q.copy()
        qp[j] += h
        qm[j] -= h
        deriv = (M.mtu_length(TAB, i, qp) - M.mtu_length(TAB, i, qm)) / (2 * h)
        r = M.moment_arm(TAB[o + 1], TAB[o + 2], TAB[o + 3], TAB[o + 7], q[j])
        assert deriv == pytest.approx(-TAB[o + 6] * TAB[o + 5] * r, abs=1e-8)


def test_torque_signs_match_the_muscle_roles():
    # SOL plantar-flexes (+ankle), TA dorsi-flexes, VAS extends the knee (−), HAM extends the hip (+), HFL flexes it
    st_ = M.init_muscle_state()
    q = np.zeros(L.N_JOINTS)
    tau = np.zeros(L.N_JOINTS)
    for idx, joint, sign in ((L.SOL, L.J_ANKLE_R, 1), (L.TA, L.J_ANKLE_R, -1), (L.VAS, L.J_KNEE_R, -1),
                             (L.HAM, L.J_HIP_R, 1), (L.HFL, L.J_HIP_R, -1), (L.GLU, L.J_HIP_R, 1)):
        st_[M.ST_FM:M.ST_FM + L.N_MUSCLES] = 0.0
        st_[M.ST_FM + idx] = 100.0
        M.joint_torques(TAB, st_, q, tau)
        assert np.sign(tau[joint]) == sign


# ------------------------------------------------------------------------------------------------- the step
def _reference_hill_tick(a_prev, l_ce, s, l_mtu, m, dt=1e-3, n_sub=5):
    """Independent plain-Python restatement of docs/controller.md#muscles built from the element functions."""
    a = (dt / 0.01 * s + a_prev) / (1 + dt / 0.01)
    out = None
    for _ in range(n_sub):
        f_se = M.series_force(l_mtu - l_ce, m.l_slack, m.F_max)
        f_be = M.buffer_force(l_ce, m.l_opt, m.F_max)
        f_pe = M.parallel_force(l_ce, m.l_opt, m.F_max)
        f_v = min(max((f_se + f_be) / (a * m.F_max * M.force_length(l_ce, m.l_opt) + f_pe), 0.0), 1.5)
        v = M.ce_velocity(f_v, m.v_max) * m.l_opt
        out = (v, f_se, max(0.0, f_se + f_be - f_pe * f_v))
        l_ce = max(l_ce + v * dt / n_sub, 0.0)
    return a, l_ce, *out


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 11), st.floats(0.0, 1.0), st.floats(0.3, 1.7), st.floats(0.01, 1.0), st.floats(0.8, 1.3))
def test_hill_step_matches_the_element_formulas(mi, a_prev, lce_rel, s, lmtu_rel):
    m = (M.LEG_MUSCLE_TABLE + M.ARM_MUSCLE_TABLE)[mi]
    l_ce = lce_rel * m.l_opt
    l_mtu = lmtu_rel * (m.l_opt + m.l_slack)
    got = M.hill_step(a_prev, l_ce, s, l_mtu, m.F_max, m.v_max, m.l_opt, m.l_slack, 1e-3, 5)
    want = _reference_hill_tick(a_prev, l_ce, s, l_mtu, m)
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)


def test_muscles_step_equals_hill_step_and_joint_torques_for_all_24():
    rng = np.random.default_rng(3)
    st_ = M.init_muscle_state()
    st_[M.ST_A:M.ST_A + 24] = rng.uniform(0, 1, 24)
    st_[M.ST_LCE:M.ST_LCE + 24] *= rng.uniform(0.6, 1.4, 24)
    before = st_.copy()
    stim = rng.uniform(0.01, 1, 24)
    q = rng.uniform(-1, 1, 10)
    tau = np.zeros(10)
    M.muscles_step(TAB, st_, stim, q, 1e-3, 5, tau, np.zeros(116))
    for i, m in enumerate(M.MUSCLES):
        want = M.hill_step(before[M.ST_A + i], before[M.ST_LCE + i], stim[i], M.mtu_length(TAB, i, q), m.F_max,
                           m.v_max, m.l_opt, m.l_slack, 1e-3, 5)
        got = [st_[off + i] for off in (M.ST_A, M.ST_LCE, M.ST_VCE, M.ST_FM, M.ST_FCE)]
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    tau_ref = np.zeros(10)
    M.joint_torques(TAB, st_, q, tau_ref)
    np.testing.assert_allclose(tau, tau_ref, rtol=1e-12, atol=1e-12)


def test_first_tick_transient_from_l_opt_is_a_saturated_eccentric_stretch():
    """Right GLU at t = 1 ms (docs/controller.md#muscles): l_ce = l_opt, l_mtu stretched → f_v = 1.5 (v = +v_max) in the
    first
    four sub-steps, so F_m = F_max((l_mtu − l_opt − 4 h v_max l_opt − l_slack)/(l_slack ε_ref))²."""
    glu = M.LEG_MUSCLE_TABLE[L.GLU]
    q_hip = -0.77071918 - 3.83071851e-3                     # Table I hip angle + rate · 1 ms
    l_mtu = glu.l_opt + glu.l_slack - 0.5 * 0.043 * (q_hip - math.radians(-30))
    a, l_ce, v, f_m, _ = M.hill_step(0.0, glu.l_opt, 0.2991, l_mtu, glu.F_max, glu.v_max, glu.l_opt, glu.l_slack,
                                     1e-3, 5)
    h = 0.2e-3
    hand = glu.F_max * ((l_mtu - glu.l_opt - 4 * h * glu.v_max * glu.l_opt - glu.l_slack) / glu.l_slack / 0.04) ** 2
    assert f_m == pytest.approx(hand, rel=1e-12)
    assert v == pytest.approx(glu.v_max * glu.l_opt)
    # docs/results.md#the-originals-published-results (angles extrapolated)
    assert f_m == pytest.approx(2351.24, rel=2e-3)


def test_initial_state_is_l_opt_and_zero_activation():
    st_ = M.init_muscle_state()
    np.testing.assert_array_equal(st_[M.ST_LCE:M.ST_LCE + 24], [m.l_opt for m in M.MUSCLES])
    assert not st_[M.ST_A:M.ST_A + 24].any() and not st_[M.ST_FM:M.ST_FM + 24].any()


def test_soft_limit_law():
    q_min, q_max, k = math.radians(5), math.radians(110), 135.514
    v = M.SOFT_LIMIT_V_THRESH
    assert M.soft_limit_raw(0.5, 0.0, q_min, q_max, k) == 0.0
    assert M.soft_limit_raw(0.0, -1.0, q_min, q_max, k) == pytest.approx(k * q_min * (v + 1.0))
    assert M.soft_limit_raw(0.0, 1.0, q_min, q_max, k) == 0.0                 # already moving back in
    assert M.soft_limit_raw(2.0, 1.0, q_min, q_max, k) == pytest.approx(-k * (2.0 - q_max) * (v + 1.0))


def test_tables_transcribe_the_pack():
    assert (SOL.F_max, SOL.v_max, SOL.l_opt, SOL.l_slack) == (1415.0, 9.0, 0.017, 0.110)
    assert len(M.MUSCLES) == 24
    assert [m.name for m in M.MUSCLES[:8]] == list(L.LEG_MUSCLES)
    assert M.ARM_MUSCLE_TABLE[L.EFL].arms[0].rho == 1.0


# ------------------------------------------------------------------------------------------------- vectorised step
@settings(max_examples=300, deadline=None)
@given(st.floats(M.EXP_REDUCED_MIN, M.EXP_REDUCED_MAX))
def test_exp_reduced_is_within_one_ulp_of_math_exp(x):
    e = math.exp(x)
    assert abs(M.exp_reduced(x) - e) <= math.ulp(e)
    assert abs(M.exp_reduced(x) - e) <= 2.3e-16 * e


def test_exp_reduced_over_the_force_length_range_and_at_the_reduction_boundaries():
    xs = np.concatenate([np.linspace(math.log(M.HILL.f_l_floor), 0.0, 20001),
                         [(k + 0.5) * math.log(2.0) * f for k in range(-15, 0) for f in (1 - 1e-15, 1 + 1e-15)],
                         [M.EXP_REDUCED_MIN, M.EXP_REDUCED_MAX, 0.0, -0.0, -1e-300]])
    got = np.array([M.exp_reduced(x) for x in xs])
    want = np.array([math.exp(x) for x in xs])
    assert np.all(np.abs(got - want) <= np.spacing(want))
    assert M.exp_reduced(0.0) == 1.0


def test_soa_block_copies_the_rows():
    rows = TAB[:M.T_SOA].reshape(L.N_MUSCLES, M.TAB_STRIDE)
    for off, col in ((M.SOA_LOPT, M.T_LOPT), (M.SOA_LSLACK, M.T_LSLACK), (M.SOA_INV_LS, M.T_INV_LS),
                     (M.SOA_K_SE, M.T_K_SE), (M.SOA_LMIN, M.T_LMIN), (M.SOA_K_BE, M.T_K_BE), (M.SOA_K_PE, M.T_K_PE),
                     (M.SOA_INV_WL, M.T_INV_WL), (M.SOA_VL, M.T_VL), (M.SOA_FMAX, M.T_FMAX)):
        np.testing.assert_array_equal(TAB[off: off + L.N_MUSCLES], rows[:, col])
    assert TAB.shape == (M.TAB_SIZE,)


def _random_muscle_state(rng, lce_lo=0.6, lce_hi=1.4):
    st_ = M.init_muscle_state()
    st_[M.ST_A:M.ST_A + 24] = rng.uniform(0, 1, 24)
    st_[M.ST_LCE:M.ST_LCE + 24] *= rng.uniform(lce_lo, lce_hi, 24)
    return st_


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.0, 0.8), st.floats(1.0, 2.5), st.floats(0.0, 2.0))
@example(232, 0.229389675665572, 1.588422, 1.9210661779569573)     # GAS at l_CE ≈ 0.46 l_opt: v_CE differs 1.9e-13
def test_muscles_step_equals_hill_step_on_random_states(seed, lce_lo, lce_hi, q_scale):
    """All branches of the folded, branch-free sub-step (slack tendon, buffer, concentric, eccentric, saturated,
    f_l floor) against the per-muscle reference, to rounding.

    v_CE comes from inverting the force-velocity curve, F_CE / (a·f_l), so its rounding is amplified by 1/(a·f_l)
    on a short fibre: the two orderings of the same sums then differ by up to ~2e-13 of v_max·l_opt (seen in CI with
    the example above, while a, l_CE and the forces agree to 2e-14). v_CE gets an absolute tolerance of 1e-12 of its
    scale; the other four keep 1e-13."""
    rng = np.random.default_rng(seed)
    st_ = _random_muscle_state(rng, lce_lo, lce_hi)
    before = st_.copy()
    stim = rng.uniform(0.01, 1, 24)
    q = rng.uniform(-q_scale, q_scale, 10)
    tau = np.zeros(10)
    M.muscles_step(TAB, st_, stim, q, 1e-3, 5, tau, np.zeros(M.MW_SIZE))
    for i, m in enumerate(M.MUSCLES):
        want = M.hill_step(before[M.ST_A + i], before[M.ST_LCE + i], stim[i], M.mtu_length(TAB, i, q), m.F_max,
                           m.v_max, m.l_opt, m.l_slack, 1e-3, 5)
        got = [st_[off + i] for off in (M.ST_A, M.ST_LCE, M.ST_VCE, M.ST_FM, M.ST_FCE)]
        scale = (1.0, m.l_opt, m.v_max * m.l_opt, m.F_max, m.F_max)
        atol = (1e-13, 1e-13, 1e-12, 1e-13, 1e-13)
        for g, w, sc, tol in zip(got, want, scale, atol, strict=True):
            np.testing.assert_allclose(g / sc, w / sc, rtol=1e-12, atol=tol)


def test_muscles_step_trig_uses_the_shared_cos_sin():
    rng = np.random.default_rng(5)
    st_a = _random_muscle_state(rng)
    st_b = st_a.copy()
    stim = rng.uniform(0.01, 1, 24)
    q = rng.uniform(-1, 1, 10)
    tau_a, tau_b = np.zeros(10), np.zeros(10)
    M.muscles_step(TAB, st_a, stim, q, 1e-3, 5, tau_a, np.zeros(M.MW_SIZE))
    work = np.zeros(M.MW_SIZE)
    M.joint_trig(q, work[M.MW_TRIG:])
    np.testing.assert_array_equal(work[M.MW_TRIG:], np.concatenate([np.cos(q), np.sin(q)]))
    M.muscles_step_trig(TAB, st_b, stim, q, 1e-3, 5, tau_b, work)
    np.testing.assert_array_equal(st_a, st_b)
    np.testing.assert_array_equal(tau_a, tau_b)


def test_muscles_step_equals_hill_step_tick_by_tick_along_a_long_run():
    """3000 ticks of the vectorised step on periodic joint motion and stimulations; each tick is checked against 24
    hill_step calls from the same pre-tick state (the trajectory itself is sensitive to rounding: explicit-Euler CE
    dynamics, so two integrations of it are only compared tick by tick)."""
    st_ = M.init_muscle_state()
    work, tau = np.zeros(M.MW_SIZE), np.zeros(10)
    mc = M.muscle_constants()
    scale = np.concatenate([np.ones(24), mc["l_opt"], mc["v_max"] * mc["l_opt"], mc["F_max"], mc["F_max"]])
    ref = np.zeros(M.STATE_SIZE)
    worst = 0.0
    for k in range(3000):
        t = k * 1e-3
        q = 0.6 * np.sin(2 * math.pi * 2.0 * t + np.arange(10)) - 0.1
        stim = np.clip(0.4 + 0.4 * np.sin(2 * math.pi * 1.5 * t + 0.7 * np.arange(24)), 0.01, 1.0)
        before = st_.copy()
        M.muscles_step(TAB, st_, stim, q, 1e-3, 5, tau, work)
        for i, m in enumerate(M.MUSCLES):
            out = M.hill_step(before[M.ST_A + i], before[M.ST_LCE + i], stim[i], M.mtu_length(TAB, i, q), m.F_max,
                              m.v_max, m.l_opt, m.l_slack, 1e-3, 5)
            for off, v in zip((M.ST_A, M.ST_LCE, M.ST_VCE, M.ST_FM, M.ST_FCE), out, strict=True):
                ref[off + i] = v
        worst = max(worst, float(np.max(np.abs(st_ - ref) / scale)))
    assert worst < 1e-12
