"""Series-elastic actuators, PI loop, ideal torque and torque noise (docs/model.md#actuators,
docs/model.md#torque-noise)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit
from scipy.integrate import solve_ivp

from coman_run_env import layout as L
from coman_run_env.body import actuators as A
from coman_run_env.body import physics as P


@njit(cache=True)
def _blocked_joint_response(ap: np.ndarray, a: int, tau_ref: float, dt: float, n_ticks: int,
                            out: np.ndarray) -> None:
    """Actuator ``a`` with its joint blocked at q = 0: PI once per 1 ms (ZOH), motor ODE by semi-implicit Euler."""
    as_ = np.zeros(A.N_AS)
    qm = as_[A.AS_QM:A.AS_QM + A.N_ACT]
    qdm = as_[A.AS_QDM:A.AS_QDM + A.N_ACT]
    nsub = int(round(1e-3 / dt))
    o = a * A.AP_STRIDE
    for k in range(n_ticks):
        A.pi_step(ap, as_, a, 0.0, 0.0, tau_ref, 0.0)
        for _ in range(nsub):
            tau = A.sea_torque(ap[o + A.AP_KS], ap[o + A.AP_DS], qm[a], qdm[a], 0.0, 0.0)
            acc = A.motor_accel(as_[A.AS_U + a], qdm[a], tau, 0.0, ap[o + A.AP_ACO], ap[A.AC_FRIC_SIGN],
                                ap[A.AC_INV_J], ap[A.AC_D], ap[A.AC_VT])
            qdm[a] += dt * acc
            qm[a] += dt * qdm[a]
        out[k] = A.sea_torque(ap[o + A.AP_KS], ap[o + A.AP_DS], qm[a], qdm[a], 0.0, 0.0)


def _scipy_blocked_response(s: A.SeaJoint, tau_ref: float, n_ticks: int) -> np.ndarray:
    """The same hybrid system solved independently: exact ODE between ticks, PI with trapezoidal integral at ticks."""
    c = A.SEA_COMMON
    y = np.zeros(2)
    integ, e_prev = 0.0, 0.0
    out = np.zeros(n_ticks)
    for k in range(n_ticks):
        qm, qdm = y
        tau = s.K_s * qm + s.D_s * qdm
        e = s.P_stiff * (s.q_ref - qm) - s.D_damp * qdm + tau_ref - tau
        integ += 0.5 * c.controller_period * (e + e_prev)
        e_prev = e
        u = float(np.clip(s.P * e + s.I * integ, -c.u_max, c.u_max))

        def rhs(_t: float, yy: np.ndarray, u: float = u) -> list[float]:
            t_j = s.K_s * yy[0] + s.D_s * yy[1]
            return [yy[1], (c.V_T * u - c.D * yy[1] - t_j) / c.J]   # joint at rest: friction sgn(0) = 0

        sol = solve_ivp(rhs, (0.0, c.controller_period), y, rtol=1e-10, atol=1e-12)
        y = sol.y[:, -1]
        out[k] = s.K_s * y[0] + s.D_s * y[1]
    return out


@pytest.mark.parametrize("joint,tau_ref", [("hip_r", 10.0), ("shoulder_l", -3.0), ("waist", 0.0)])
def test_sea_step_response_matches_scipy(joint: str, tau_ref: float) -> None:
    a = list(A.SEA_JOINTS).index(joint)
    ap = A.actuator_pc()
    n = 200
    ours = np.zeros(n)
    finer = np.zeros(n)
    _blocked_joint_response(ap, a, tau_ref, 1e-5, n, ours)
    _blocked_joint_response(ap, a, tau_ref, 2.5e-6, n, finer)
    ref = _scipy_blocked_response(A.SEA_JOINTS[joint], tau_ref, n)
    scale = max(abs(tau_ref), 1e-3)
    err, err_fine = np.abs(ours - ref).max(), np.abs(finer - ref).max()
    assert err < 3e-3 * scale
    if tau_ref != 0.0:
        assert err_fine < err / 3.0          # first-order convergence to the scipy solution: a discretisation gap
    if tau_ref != 0.0:
        assert ours[-1] == pytest.approx(tau_ref, rel=0.05)     # the torque loop tracks the reference
        assert np.argmax(np.abs(ours) > 0.5 * abs(tau_ref)) < 50  # within tens of ms


def test_first_tick_without_pi_keeps_voltage_zero() -> None:
    phys = P.Physics(contact="none")
    phys.tick(np.full(10, 5.0), np.zeros(A.N_NOISY), do_pi=False)
    u = phys.ps[P.PS_ACT + A.AS_U:P.PS_ACT + A.AS_U + A.N_ACT]
    assert np.all(u == 0.0)
    phys.tick(np.full(10, 5.0), np.zeros(A.N_NOISY))
    assert np.all(phys.ps[P.PS_ACT + A.AS_U:P.PS_ACT + A.AS_U + L.N_JOINTS] != 0.0)


def test_ideal_actuators_apply_reference_plus_noise() -> None:
    phys = P.Physics(contact="none", actuators="ideal")
    tau = np.linspace(-5, 5, 10)
    noise = np.linspace(0.1, 0.3, A.N_NOISY)
    phys.tick(tau, noise)
    np.testing.assert_allclose(phys.joint_torques[:L.N_JOINTS], tau + noise[:L.N_JOINTS], rtol=0, atol=0)


def test_left_knee_motor_velocity_init_quirk() -> None:
    quirky = P.Physics(contact="none")
    fixed = P.Physics(contact="none", init_quirk=False)
    dq_knee_l = quirky.data.qvel[quirky.index.joints[L.J_KNEE_L]]
    assert dq_knee_l == pytest.approx(3.78344275)
    assert quirky.motor_state[1][L.J_KNEE_L] == 0.0
    assert fixed.motor_state[1][L.J_KNEE_L] == dq_knee_l
    np.testing.assert_array_equal(np.delete(quirky.motor_state[1], L.J_KNEE_L),
                                  np.delete(fixed.motor_state[1], L.J_KNEE_L))
    np.testing.assert_array_equal(quirky.motor_state[0][:L.N_JOINTS],
                                  quirky.data.qpos[list(quirky.index.joints)])


def test_friction_sign_as_coded_pushes_along_joint_velocity() -> None:
    code = A.actuator_pc(friction_sign="code")
    diss = A.actuator_pc(friction_sign="dissipative")
    args = dict(u=0.0, qdm=0.0, tau=0.0, qd=1.0, a_co=2.0, d=A.SEA_COMMON.D, v_t=A.SEA_COMMON.V_T)
    assert A.motor_accel(fric_sign=code[A.AC_FRIC_SIGN], inv_j=code[A.AC_INV_J], **args) > 0.0
    assert A.motor_accel(fric_sign=diss[A.AC_FRIC_SIGN], inv_j=diss[A.AC_INV_J], **args) < 0.0
    with pytest.raises(ValueError):
        A.actuator_pc(friction_sign="backwards")


def test_voltage_saturates_at_100V() -> None:
    ap = A.actuator_pc()
    as_ = np.zeros(A.N_AS)
    A.pi_step(ap, as_, 0, 0.0, 0.0, 1e4, 0.0)
    assert as_[A.AS_U] == 100.0
    A.pi_step(ap, as_, 1, 0.0, 0.0, -1e4, 0.0)
    assert as_[A.AS_U + 1] == -100.0


def test_pi_integral_is_trapezoidal() -> None:
    ap = A.actuator_pc()
    as_ = np.zeros(A.N_AS)
    A.pi_step(ap, as_, 0, 0.0, 0.0, 2.0, 0.0)       # e = 2 (motor at rest)
    assert as_[A.AS_INT] == pytest.approx(0.5e-3 * 2.0)
    A.pi_step(ap, as_, 0, 0.0, 0.0, 4.0, 0.0)       # e = 4
    assert as_[A.AS_INT] == pytest.approx(0.5e-3 * 2.0 + 0.5e-3 * 6.0)
    assert as_[A.AS_U] == pytest.approx(10.0 * 4.0 + 0.4 * as_[A.AS_INT])


# ---------------------------------------------------------------------------------------------- torque noise
def test_noise_nodes_bounds_shape_and_seed_determinism() -> None:
    a = A.torque_noise_nodes(np.random.default_rng(3), 2.0, 11)
    b = A.torque_noise_nodes(np.random.default_rng(3), 2.0, 11)
    c = A.torque_noise_nodes(np.random.default_rng(4), 2.0, 11)
    assert a.shape == (202, 11)
    assert np.abs(a).max() <= 0.4 and np.abs(a).max() > 0.3
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert abs(np.corrcoef(a[:, 0], a[:, 1])[0, 1]) < 0.3     # independent per actuator
    with pytest.raises(ValueError):
        A.torque_noise_nodes(np.random.default_rng(0), -1.0)


@settings(max_examples=50, deadline=None)
@given(t=st.floats(0.0, 0.999))
def test_noise_is_piecewise_linear_between_10ms_nodes(t: float) -> None:
    nodes = A.torque_noise_nodes(np.random.default_rng(1), 1.0, 3)
    out = np.zeros(3)
    A.noise_at(nodes, t, out)
    k = int(t / 0.01)
    f = t / 0.01 - k
    np.testing.assert_allclose(out, (1 - f) * nodes[k] + f * nodes[k + 1], atol=1e-12)
    assert np.all(np.abs(out) <= 0.4)


def test_noise_at_nodes_and_beyond_end() -> None:
    nodes = A.torque_noise_nodes(np.random.default_rng(2), 0.05, 2)
    out = np.zeros(2)
    A.noise_at(nodes, 0.02, out)
    np.testing.assert_allclose(out, nodes[2], atol=1e-12)
    A.noise_at(nodes, 10.0, out)
    np.testing.assert_allclose(out, nodes[-1])


def test_every_actuator_has_a_torque_noise_channel() -> None:
    # docs/model.md#torque-noise: one independent noise signal per motor, the SEA-held hinges included
    assert A.N_NOISY == A.N_ACT
    phys = P.Physics(contact="none")
    held = A.A_HELD0
    quiet = P.Physics(contact="none")
    noise = np.zeros(A.N_NOISY)
    noise[held] = 0.4
    for _ in range(20):
        phys.tick(np.zeros(10), noise)
        quiet.tick(np.zeros(10), np.zeros(A.N_NOISY))
    u = phys.ps[P.PS_ACT + A.AS_U:P.PS_ACT + A.AS_U + A.N_ACT]
    u0 = quiet.ps[P.PS_ACT + A.AS_U:P.PS_ACT + A.AS_U + A.N_ACT]
    assert u[held] != u0[held]
