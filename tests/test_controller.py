"""The composed controller: first tick vs the original, delays through the pipeline, speed-law switch, noise,
determinism, independence of instances, reset, compiled vs pure-Python agreement."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from coman_run_env import layout as L
from coman_run_env.control.controller import (
    CS_SIZE,
    NeuromuscularController,
    controller_tick,
    initial_controller_state,
    stim_noise_at,
    stim_noise_nodes,
)
from coman_run_env.control.open_loop import run_trace, synthetic_sensor_trace
from coman_run_env.params import ControllerParams

P = ControllerParams.paper()
ROOT = Path(__file__).resolve().parents[1]
LEG_ANGLES = (("hip_r", L.J_HIP_R), ("knee_r", L.J_KNEE_R), ("ankle_r", L.J_ANKLE_R), ("hip_l", L.J_HIP_L),
              ("knee_l", L.J_KNEE_L), ("ankle_l", L.J_ANKLE_L))
# shoulder pitch rates of the initial state [rad/s] (docs/parameter_sets.md#initial-state)
SH_RATE = 4.87004676


def table_i_sensors(t: float = 1e-3, params: ControllerParams = P, dq_scale: float = 1.0) -> np.ndarray:
    """Sensors at time t from the Table I initial state by first-order extrapolation q(t) = q0 + q̇0 t (no contact)."""
    s = params.init_state()
    x = np.zeros(L.N_SENSORS)
    x[L.S_T] = t
    for name, j in LEG_ANGLES:
        x[L.S_Q + j] = s["q_" + name] + s["dq_" + name] * t
        x[L.S_DQ + j] = s["dq_" + name] * dq_scale
    diff = s["q_hip_l"] - s["q_hip_r"]
    x[L.S_Q + L.J_SH_R] = 0.3 * diff - 0.3 + SH_RATE * t
    x[L.S_Q + L.J_SH_L] = -0.3 * diff - 0.3 - SH_RATE * t
    x[L.S_DQ + L.J_SH_R], x[L.S_DQ + L.J_SH_L] = SH_RATE * dq_scale, -SH_RATE * dq_scale
    x[L.S_Q + L.J_ELB_R] = x[L.S_Q + L.J_ELB_L] = -0.25
    x[L.S_WAIST_PITCH] = x[L.S_TORSO_PITCH] = s["theta_w"] + s["dtheta_w"] * t
    x[L.S_WAIST_RATE] = x[L.S_TORSO_RATE] = s["dtheta_w"] * dq_scale
    x[L.S_WAIST_Z] = s["z_w"] + s["vz_w"] * t
    x[L.S_WAIST_VX], x[L.S_WAIST_VZ], x[L.S_WAIST_X] = s["vx_w"], s["vz_w"], s["vx_w"] * t
    return x


# docs/results.md#the-originals-published-results, t = 1 ms (torque noise off)
REF_TAU = {L.J_HIP_R: 120.418, L.J_KNEE_R: 11.574, L.J_ANKLE_R: 0.0, L.J_HIP_L: -3.854, L.J_KNEE_L: -16.029,
           L.J_ANKLE_L: 0.0, L.J_SH_R: -4.230, L.J_SH_L: 0.0, L.J_ELB_R: -40.041, L.J_ELB_L: -40.041}
REF_S_R = (0.0155, 0.0266, 0.1365, 0.0269, 0.1289, 0.2991, 0.5239, 0.2369)
REF_S_L = (0.0155, 0.0266, 0.1365, 0.0269, 0.0889, 0.0187, 0.1798, 0.2369)
REF_F = {L.M_LEG_R + L.HAM: 568.07, L.M_LEG_R + L.GLU: 2351.24, L.M_LEG_L + L.VAS: 1087.44,
         L.M_LEG_L + L.HFL: 89.63}
DELTA_Q = 1e-4
"""Bound on the error of the first-order extrapolation of the joint angles at t = 1 ms: ½ |q̈| (1 ms)² with
|q̈| ≤ 200 rad/s² (the references start at zero torque, so only gravity and inertial coupling accelerate the joints)."""


def _first_tick(sensors: np.ndarray) -> np.ndarray:
    return NeuromuscularController(P).tick(sensors, 1.5).copy()


def _sensitivity_tolerance(idx: np.ndarray) -> np.ndarray:
    """Worst-case change of cout[idx] when each joint angle moves by ±DELTA_Q (summed over the joints)."""
    base = _first_tick(table_i_sensors())
    tol = np.zeros(len(idx))
    for j in range(L.N_JOINTS):
        worst = np.zeros(len(idx))
        for sgn in (-1.0, 1.0):
            x = table_i_sensors()
            x[L.S_Q + j] += sgn * DELTA_Q
            worst = np.maximum(worst, np.abs(_first_tick(x)[idx] - base[idx]))
        tol += worst
    return tol


def test_first_tick_matches_the_original():
    out = _first_tick(table_i_sensors())
    # stimulations: independent of the 2nd-order angle error at this tick; reference printed to 4 decimals
    np.testing.assert_allclose(out[L.C_STIM:L.C_STIM + 8], REF_S_R, atol=5.01e-5)
    np.testing.assert_allclose(out[L.C_STIM + 8:L.C_STIM + 16], REF_S_L, atol=5.01e-5)
    # forces and torques: within the sensitivity to the extrapolation error (+ the reference's print rounding)
    f_idx = np.array([L.C_FM + i for i in REF_F])
    f_tol = _sensitivity_tolerance(f_idx) + 0.005
    np.testing.assert_array_less(np.abs(out[f_idx] - np.array(list(REF_F.values()))), f_tol)
    t_idx = np.array([L.C_TAU_REF + j for j in REF_TAU])
    t_tol = _sensitivity_tolerance(t_idx) + 0.0005
    np.testing.assert_array_less(np.abs(out[t_idx] - np.array(list(REF_TAU.values()))), t_tol)
    # every other leg muscle force is zero at the first tick
    others = [i for i in range(16) if i not in REF_F]
    assert not out[L.C_FM + np.array(others)].any()


def test_first_tick_state_flags():
    out = _first_tick(table_i_sensors())
    assert out[L.C_FLIGHT] == 1.0 and out[L.C_N_STRIKES] == 0 and out[L.C_SUPPORT_R] == 0
    assert out[L.C_V_REF_EFF] == 1.5
    np.testing.assert_allclose(out[L.C_CPG_X:L.C_CPG_X + 6], [0, 0, 0, 0, 1e-3 / P["K_tau"], 0], atol=1e-15)
    assert out[L.C_CPG_PHASE_R] == 1 and out[L.C_CPG_PHASE_L] == 3
    assert out[L.C_D_TILDE_R] < 0 < out[L.C_D_TILDE_L]             # right foot ahead (landing), left behind


def test_cout_is_written_fully():
    c = NeuromuscularController(P)
    c.cout[:] = np.nan
    out = c.tick(table_i_sensors(), 1.5)
    assert np.isfinite(out).all()


# ------------------------------------------------------------------------------------------------- delays in the loop
def _run_constant(sensor_fn, n):
    c = NeuromuscularController(P)
    return np.array([c.tick(sensor_fn(k), 1.5).copy() for k in range(1, n + 1)])


def test_muscle_length_delay_is_10_ticks():
    """TA l̃_ce (L class, read from the previous tick): l_ce(0) = l_opt reaches the swing TA rule at t = 10 ms, as in
    the reference (R TA S = 1.0 at 10 ms)."""
    out = _run_constant(lambda k: table_i_sensors(k * 1e-3, dq_scale=0.0), 12)
    s_ta = out[:, L.C_STIM + L.M_LEG_R + L.TA]
    assert np.all(s_ta[:9] == pytest.approx(P["S0_TA_sw"]))
    assert s_ta[9] == 1.0


def test_knee_delay_is_4_ticks():
    """Right leg in swing with stance preparation (d̃ < d_sp): S_VAS follows the delayed knee angle."""
    def sensors(k):
        x = table_i_sensors(1e-3, dq_scale=0.0)
        x[L.S_T] = k * 1e-3
        if k >= 20:
            x[L.S_Q + L.J_KNEE_R] += 0.3
        return x
    s_vas = _run_constant(sensors, 30)[:, L.C_STIM + L.M_LEG_R + L.VAS]
    assert s_vas[22] == s_vas[21]                       # ticks 23, 22: old angle
    assert s_vas[23] != s_vas[22]                       # tick 24 = 20 + 4
    assert s_vas[23] == pytest.approx(s_vas[22] + P["k_p_sp_VAS"] * 0.3)


def test_torso_pitch_delay_is_2_ticks():
    """Right hip in CPG phase 1 (N5 fires early in the run): HFL follows the delayed torso pitch."""
    def sensors(k):
        x = table_i_sensors(1e-3, dq_scale=0.0)
        x[L.S_T] = k * 1e-3
        if k >= 20:
            x[L.S_WAIST_PITCH] = x[L.S_TORSO_PITCH] = 0.3
        return x
    out = _run_constant(sensors, 25)
    s_hfl = out[:, L.C_STIM + L.M_LEG_R + L.HFL]
    assert out[18:24, L.C_CPG_PHASE_R].tolist() == [1.0] * 6
    assert s_hfl[20] == s_hfl[19] > P["S0_HFL_st"]
    assert s_hfl[21] == pytest.approx(P["S0_HFL_st"])          # tick 22 = 20 + 2: leaning forward, HFL silent


# ------------------------------------------------------------------------------------------------- open-loop runs
def _open_loop(params=P, n=1000, v_ref=1.4, noise=None):
    c = NeuromuscularController(params)
    trace = synthetic_sensor_trace(n)
    log = np.zeros((n, L.N_COUT))
    run_trace(c.cp, c.cs, trace, v_ref, np.zeros(L.N_MUSCLES) if noise is None else noise, c.cout, log)
    return log, c


def test_open_loop_run_is_deterministic():
    a, _ = _open_loop()
    b, _ = _open_loop()
    np.testing.assert_array_equal(a, b)
    assert a[:, L.C_STRIKE_R].sum() >= 1 and a[:, L.C_STRIKE_L].sum() >= 1


def test_speed_laws_switch_on_at_the_sixth_strike():
    log, _ = _open_loop(n=2000, v_ref=1.4)
    n_s = log[:, L.C_N_STRIKES]
    assert n_s[-1] >= 7
    before, after = n_s < 6, n_s >= 6
    assert np.all(log[before, L.C_V_REF_EFF] == 1.5)
    assert np.all(log[after, L.C_V_REF_EFF] == 1.4)
    np.testing.assert_allclose(log[before][0, L.C_LAWS:L.C_LAWS + 8], P.speed_laws(1.4, n_strikes=0))
    np.testing.assert_allclose(log[after][0, L.C_LAWS:L.C_LAWS + 8], P.speed_laws(1.4, n_strikes=6))


def test_overridden_speed_laws_act_from_the_sixth_strike_and_restoring_brings_the_laws_back():
    values = np.array([0.05, 6.0, 9.0, 6.0, 2.5, 10.0, 4.6, 6.9])
    c = NeuromuscularController(P)
    c.override_speed_laws(values)
    trace = synthetic_sensor_trace(2000)
    log = np.array([c.tick(trace[k], 1.4).copy() for k in range(2000)])
    before, after = log[:, L.C_N_STRIKES] < 6, log[:, L.C_N_STRIKES] >= 6
    assert before.any() and after.any()
    np.testing.assert_array_equal(log[before][0, L.C_LAWS:L.C_LAWS + 8], P.speed_laws(1.4, n_strikes=0))
    np.testing.assert_array_equal(log[after][-1, L.C_LAWS:L.C_LAWS + 8], values)
    c.restore_speed_laws()
    np.testing.assert_array_equal(c.tick(trace[0], 1.4)[L.C_LAWS:L.C_LAWS + 8], P.speed_laws(1.4))
    c.override_speed_laws(values, hold_until_switch=False)
    c.reset()
    np.testing.assert_array_equal(c.tick(trace[0], 1.4)[L.C_LAWS:L.C_LAWS + 8], values)   # start-up included
    for bad in (np.ones(7), np.full(8, np.nan)):
        with pytest.raises(ValueError):
            c.override_speed_laws(bad)


def test_the_reference_stages_state_follows_the_fixed_state_and_resets_with_it():
    p = ControllerParams.load("tracking")
    c = NeuromuscularController(p)
    assert c.cs.shape == (CS_SIZE + 400,)                          # the command lead's 0.4 s window of commands
    trace = synthetic_sensor_trace(300)
    first = np.array([c.tick(trace[k], 1.3 + 1e-3 * k).copy() for k in range(300)])
    assert c.shaped_reference > 1.3 + 1e-3 * 299                  # a rising command is led
    c.reset()
    np.testing.assert_array_equal(c.cs, initial_controller_state(p))
    np.testing.assert_array_equal(np.array([c.tick(trace[k], 1.3 + 1e-3 * k).copy() for k in range(300)]), first)


def test_two_controllers_do_not_interfere():
    trace_a = synthetic_sensor_trace(400)
    trace_b = synthetic_sensor_trace(400, stride_hz=2.5)
    alone = NeuromuscularController(P)
    ref = np.array([alone.tick(trace_a[k], 1.5).copy() for k in range(400)])
    a = NeuromuscularController(P)
    b = NeuromuscularController(P.replace(K_tau=0.045))
    got = []
    for k in range(400):
        got.append(a.tick(trace_a[k], 1.5).copy())
        b.tick(trace_b[k], 1.6)
    np.testing.assert_array_equal(np.array(got), ref)


def test_reset_restores_exactly():
    c = NeuromuscularController(P)
    trace = synthetic_sensor_trace(600)
    first = np.array([c.tick(trace[k], 1.45).copy() for k in range(600)])
    cs_ref, cout_ref = c.cs, c.cout
    c.reset()
    assert c.cs is cs_ref and c.cout is cout_ref                  # same arrays, restored in place
    np.testing.assert_array_equal(c.cs, initial_controller_state(P))
    again = np.array([c.tick(trace[k], 1.45).copy() for k in range(600)])
    np.testing.assert_array_equal(first, again)
    assert c.cs.shape == (CS_SIZE,)


def test_head_cpg_variant_changes_the_run():
    a, _ = _open_loop()
    b, _ = _open_loop(P.with_options(cpg_input_variant="head"))
    assert not np.array_equal(a[:, L.C_CPG_X:L.C_CPG_X + 6], b[:, L.C_CPG_X:L.C_CPG_X + 6])


def test_kernel_is_callable_from_another_compiled_loop():
    @njit
    def loop(cp, cs, trace, noise, cout):
        for k in range(trace.shape[0]):
            controller_tick(cp, cs, trace[k], 1.5, noise, cout)
        return cout[L.C_N_STRIKES]

    c1, c2 = NeuromuscularController(P), NeuromuscularController(P)
    trace = synthetic_sensor_trace(300)
    loop(c1.cp, c1.cs, trace, np.zeros(24), c1.cout)
    for k in range(300):
        c2.tick(trace[k], 1.5)
    np.testing.assert_array_equal(c1.cout, c2.cout)


# ------------------------------------------------------------------------------------------------- stimulation noise
def test_stimulation_noise_is_multiplicative_on_the_clamped_rules():
    x = table_i_sensors()
    clean = NeuromuscularController(P).tick(x, 1.5).copy()
    noise = np.full(L.N_MUSCLES, 0.04)
    noisy = NeuromuscularController(P).tick(x, 1.5, noise).copy()
    s0, s1 = clean[L.C_STIM:L.C_STIM + 24], noisy[L.C_STIM:L.C_STIM + 24]
    np.testing.assert_allclose(s1, np.clip(s0 * 1.04, 0.01, 1.0), rtol=1e-15)


def test_stimulation_noise_nodes_and_interpolation():
    nodes = stim_noise_nodes(np.random.default_rng(5), 2.0)
    assert nodes.shape == (22, L.N_MUSCLES)
    assert np.all(np.abs(nodes) <= 0.05)
    np.testing.assert_array_equal(nodes, stim_noise_nodes(np.random.default_rng(5), 2.0))
    out = np.zeros(L.N_MUSCLES)
    stim_noise_at(nodes, 0.3, out)
    np.testing.assert_allclose(out, nodes[3], atol=1e-15)
    stim_noise_at(nodes, 0.35, out)
    np.testing.assert_allclose(out, 0.5 * (nodes[3] + nodes[4]), atol=1e-15)
    stim_noise_at(nodes, 99.0, out)
    np.testing.assert_array_equal(out, nodes[-1])


def test_noisy_open_loop_run_differs_but_stays_bounded():
    log, _ = _open_loop(noise=np.full(L.N_MUSCLES, -0.05))
    clean, _ = _open_loop()
    assert not np.array_equal(log[:, L.C_STIM:L.C_STIM + 24], clean[:, L.C_STIM:L.C_STIM + 24])
    assert np.all((log[:, L.C_STIM:L.C_STIM + 24] >= 0.01) & (log[:, L.C_STIM:L.C_STIM + 24] <= 1.0))


# ------------------------------------------------------------------------------------------------- pure-Python path
_PURE_SCRIPT = """
import sys, numpy as np
sys.path.insert(0, {root!r})
from coman_run_env.params import ControllerParams
from coman_run_env.control.controller import NeuromuscularController
from coman_run_env.control.open_loop import synthetic_sensor_trace
import numba
assert numba.config.DISABLE_JIT
c = NeuromuscularController(ControllerParams.paper())
trace = synthetic_sensor_trace(1000)
np.save({out!r}, np.array([c.tick(trace[k], 1.4).copy() for k in range(1000)]))
"""


def test_numba_and_pure_python_paths_agree(tmp_path):
    out = tmp_path / "pure.npy"
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    subprocess.run([sys.executable, "-c", _PURE_SCRIPT.format(root=str(ROOT), out=str(out))], check=True, env=env,
                   cwd=str(ROOT), timeout=300)
    pure = np.load(out)
    compiled, _ = _open_loop(n=1000, v_ref=1.4)
    np.testing.assert_allclose(pure, compiled, rtol=1e-9, atol=1e-9)
    assert compiled[:, L.C_N_STRIKES].max() >= 3
