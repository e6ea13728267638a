"""The physics kernel and the Physics object: options, reset, determinism, stance, stop conditions, integrator
tolerance against RK4, pure-Python agreement, start-up time."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest
from numba import njit

from coman_run_env import layout as L
from coman_run_env.body import actuators as A
from coman_run_env.body import arrays as K
from coman_run_env.body import contact as C
from coman_run_env.body import mjcapi
from coman_run_env.body import physics as P
from coman_run_env.body import robot as R

REPO = Path(__file__).resolve().parents[1]
KP = np.array([300.0] * 6 + [20.0] * 4)     # stand-in PD gains for a held stance [N·m/rad]
KD = np.array([1.5] * 6 + [0.5] * 4)        # [N·m·s/rad]
KD_IDEAL = np.array([1.5] * 6 + [0.05] * 4)  # ideal torque, 1 ms zero-order hold: lighter arm damping


def stance_run(phys: P.Physics, seed: int, seconds: float = 2.0, drop: float = 0.02) -> tuple[int, np.ndarray,
                                                                                              np.ndarray]:
    """PD-held stance (targets all 0) with torque noise from ``seed``, soles ``drop`` above the ground at t = 0."""
    q = np.zeros(phys.model.nq)
    q[phys.index.z] = R.HOME.waist_height + drop
    phys.set_state(q, np.zeros(phys.model.nv))
    n = int(round(seconds * 1000))
    nodes = A.torque_noise_nodes(np.random.default_rng(seed), seconds)
    log_q = np.zeros((n, phys.model.nq))
    log_f = np.zeros((n, 4))
    kd = KD_IDEAL if phys.settings["actuators"] == "ideal" else KD
    done = P.pd_hold_kernel((*phys.kernel_args(), phys.sensors), (np.zeros(10), KP, kd), nodes, n, (log_q, log_f))
    return done, log_q, log_f


# ---------------------------------------------------------------------------------------------- options
@pytest.mark.parametrize("kwargs", [
    {"fidelity": "ultra"}, {"contact": "rubber"}, {"actuators": "hydraulic"}, {"integrator": "rk45"},
    {"friction_sign": "up"}, {"timestep": 3e-4}, {"timestep": -1e-4}, {"timestep": float("nan")},
    {"model_path": "/nonexistent/coman.xml"},
])
def test_bad_options_raise_value_error(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        P.Physics(**kwargs)


def test_profiles_set_defaults_and_kwargs_override() -> None:
    paper = P.Physics("paper")
    prof = P.PROFILES["paper"]
    assert {k: paper.settings[k] for k in prof if k != "inertia_refresh_interval"} == {
        k: v for k, v in prof.items() if k != "inertia_refresh_interval"}
    assert paper.settings["substeps"] == round(1e-3 / prof["timestep"])
    # the inertia refresh is an interval in time: 8 steps of 62.5 µs, 4 of 125 µs, 16 of 31.25 µs
    assert paper.settings["inertia_refresh"] * prof["timestep"] == pytest.approx(prof["inertia_refresh_interval"])
    assert P.Physics("paper", timestep=125e-6).settings["inertia_refresh"] == 4
    assert P.Physics("paper", timestep=31.25e-6).settings["inertia_refresh"] == 16
    assert P.Physics("paper", timestep=125e-6, inertia_refresh=2).settings["inertia_refresh"] == 2
    fast = P.Physics("fast", integrator="rk4")
    assert fast.settings["integrator"] == "rk4" and fast.settings["actuators"] == P.PROFILES["fast"]["actuators"]
    assert fast.settings["fidelity"] == "fast"


def test_kernel_args_alias_mujoco_memory() -> None:
    phys = P.Physics()
    pc, ps, pi, qpos, qvel, qacc, qfrc = phys.kernel_args()
    assert np.shares_memory(qpos, phys.data.qpos) and np.shares_memory(qfrc, phys.data.qfrc_applied)
    assert pc.dtype == ps.dtype == np.float64 and pi.dtype == np.int64
    assert pc.shape == (P.N_PC,) and ps.shape == (P.N_PS,) and pi.shape == (P.N_PI,)


def test_lean_forward_sequence_gives_mj_forward_qacc() -> None:
    """The kernel's forward evaluation (mjcapi.LEAN_FORWARD) reproduces mj_forward's qacc on moving states."""
    import mujoco

    from coman_run_env.body import mjcapi

    phys = P.Physics()
    m, d = phys.model, phys.data
    rng = np.random.default_rng(11)
    for _ in range(5):
        d.qpos[:] = rng.uniform(-1, 1, m.nq)
        d.qvel[:] = rng.uniform(-5, 5, m.nv)
        d.qfrc_applied[:] = rng.uniform(-50, 50, m.nv)
        mujoco.mj_forward(m, d)
        want = d.qacc.copy()
        d.qacc[:] = np.nan
        for fn in mjcapi.LEAN_FORWARD:
            mjcapi.call_from_python(fn, mjcapi.model_address(m), mjcapi.data_address(d))
        np.testing.assert_array_equal(d.qacc, want)


def test_reset_is_table_one_with_sliding_contacts_and_fresh_sensors() -> None:
    phys = P.Physics()
    phys.tick(np.ones(10), np.zeros(A.N_NOISY))
    phys.reset()
    s = phys.sensors
    assert phys.time == 0.0 and s[L.S_T] == 0.0
    assert s[L.S_WAIST_Z] == 0.51223863 and s[L.S_WAIST_VX] == 1.5 and s[L.S_WAIST_X] == 0.0
    assert s[L.S_Q + L.J_HIP_R] == -0.77071918 and s[L.S_DQ + L.J_ANKLE_L] == 4.18894087
    assert s[L.S_TORSO_PITCH] == s[L.S_WAIST_PITCH] == 0.06613346
    assert np.all(phys.contact_rows()[:, 0] == C.MODE_SLIDE)
    assert np.all(phys.plate_forces == 0.0)
    phys.reset({"vx_w": 1.2})
    assert phys.sensors[L.S_WAIST_VX] == 1.2
    with pytest.raises(ValueError):
        phys.reset({"vx": 1.2})


# ---------------------------------------------------------------------------------------------- behaviour
def test_same_seed_is_bit_identical_after_one_second() -> None:
    a, b, c = P.Physics(), P.Physics(), P.Physics()
    ra, rb, rc = stance_run(a, 5, 1.0), stance_run(b, 5, 1.0), stance_run(c, 6, 1.0)
    assert ra[0] == rb[0] == 1000
    np.testing.assert_array_equal(ra[1], rb[1])
    np.testing.assert_array_equal(a.ps, b.ps)
    assert not np.array_equal(ra[1], rc[1])


def test_pd_held_stance_settles_on_the_ground() -> None:
    phys = P.Physics()
    done, log_q, log_f = stance_run(phys, 0, 2.0)
    assert done == 2000
    assert np.all(np.isfinite(phys.sensors)) and np.all(np.isfinite(phys.ps))
    assert all(w.number == 0 for w in phys.data.warning)
    weight = phys.model.body_subtreemass[0] * 9.81
    late = log_f[-200:].sum(axis=1)
    assert late.mean() == pytest.approx(weight, rel=0.02)         # stands: ground carries the weight
    last = log_q[-1000:]                                            # last second: bounded sway, no drift
    assert np.abs(last[:, [phys.index.pitch, *phys.index.joints]]).max() < 0.03
    assert np.ptp(last[:, phys.index.x]) < 0.01 and np.ptp(last[:, phys.index.z]) < 0.001
    for side in range(2):                                           # the feet do not slip
        sole_x = [R.sole_point(row, phys.pi, phys.pc, side)[0] for row in last]
        assert np.ptp(sole_x) < 5e-4
    rms_rate = np.sqrt((np.diff(last, axis=0) * 1000.0) ** 2).mean(axis=0)
    assert rms_rate.max() < 0.3                                     # noise-driven jitter only [rad/s]
    kin = np.zeros(R.K_N)
    pen = []
    for side in range(2):
        R.leg_kinematics(phys.data.qpos, phys.data.qvel, phys.pi, phys.pc, side, kin)
        pen += [-kin[R.K_ROWS + 4 * i + 1] for i in range(7)]
    pen = np.array(pen)
    print(f"\nstance penetration [mm]: max {1e3 * pen.max():.3f}, mean of rows in contact "
          f"{1e3 * pen[pen > 0].mean():.3f}")
    assert 0.0 < pen.max() < 0.5e-3                                   # sub-millimetre penetration


def test_table_one_run_starts_in_flight_and_right_foot_lands_first() -> None:
    phys = P.Physics()
    first = {}
    for k in range(150):
        st = phys.tick(np.zeros(10), np.zeros(A.N_NOISY), do_pi=k > 0)
        f = phys.sensors
        for side, (a, b) in (("r", (L.S_F_SOLE_R, L.S_F_TOE_R)), ("l", (L.S_F_SOLE_L, L.S_F_TOE_L))):
            if side not in first and f[a] + f[b] > 0.0:
                first[side] = phys.time
        if st != L.ST_OK:
            break
    assert first["r"] > 0.02
    assert first["r"] < first.get("l", np.inf)


def test_stop_conditions() -> None:
    phys = P.Physics(contact="none")
    q = np.zeros(phys.model.nq)
    q[phys.index.z] = 0.6
    phys.set_state(q, np.zeros(phys.model.nv))
    assert phys.tick(np.zeros(10), np.zeros(A.N_NOISY)) == L.ST_OK
    q[phys.index.pitch] = 1.4                # body lying forward: waist 0.5268·cos(1.4) = 0.089 m above the soles
    phys.set_state(q, np.zeros(phys.model.nv))
    assert phys.tick(np.zeros(10), np.zeros(A.N_NOISY)) == L.ST_FELL_HEIGHT
    for name, angle in (("knee_r", np.radians(-16)), ("elbow_l", np.radians(46)), ("toe_r", np.radians(46))):
        q = np.zeros(phys.model.nq)
        q[phys.index.z] = 0.6
        j = phys.index.toe_r if name == "toe_r" else phys.index.joints[L.JOINT_NAMES.index(name)]
        q[j] = angle
        phys.set_state(q, np.zeros(phys.model.nv))
        assert phys.tick(np.zeros(10), np.zeros(A.N_NOISY)) == L.ST_JOINT_LIMIT, name
        assert phys.time == pytest.approx(phys.settings["timestep"])       # stopped after the first step


def test_nan_state_reports_unstable_and_keeps_sensors_finite() -> None:
    phys = P.Physics()
    phys.tick(np.zeros(10), np.zeros(A.N_NOISY), do_pi=False)
    phys.data.qvel[phys.index.joints[0]] = np.nan
    assert phys.tick(np.zeros(10), np.zeros(A.N_NOISY)) == L.ST_UNSTABLE
    assert np.all(np.isfinite(phys.sensors))
    phys.reset()
    # SEA: the voltage saturates, nothing explodes
    assert phys.tick(np.full(10, 1e12), np.zeros(A.N_NOISY)) == L.ST_OK
    ideal = P.Physics(actuators="ideal")
    assert ideal.tick(np.full(10, 1e12), np.zeros(A.N_NOISY)) == L.ST_UNSTABLE   # absurd applied forces are refused
    assert np.all(np.isfinite(ideal.sensors)) and ideal.time == pytest.approx(ideal.settings["timestep"])
    assert ideal.sensors[L.S_WAIST_Z] == 0.51223863                     # state before the refused step


def test_weld_waist_and_mujoco_contact_variants_run() -> None:
    welded = P.Physics(weld_waist=True)
    assert welded.model.nq == 20
    done, _, _ = stance_run(welded, 0, 0.3)
    assert done == 300 and welded.sensors[L.S_WAISTSAG_Q] == 0.0
    mj = P.Physics(contact="mujoco", actuators="ideal", integrator="implicitfast", timestep=1e-3)
    done, _, log_f = stance_run(mj, 0, 0.5)
    assert done == 500
    weight = mj.model.body_subtreemass[0] * 9.81
    assert log_f[-50:].sum(axis=1).mean() == pytest.approx(weight, rel=0.1)


def test_fast_profile_lands_without_bouncing_and_stands() -> None:
    """The fast profile (soft contact, SEA, 1 ms) stays stable through the 2 cm landing and then carries the weight.
    Its softer damping lets the feet unload briefly in some noise seeds (measured over seeds 0-5: 12-13 ms of zero
    force about 35 ms after touch-down in 2 seeds, none in 4; from 5 cm it bounces for ~40 ms; the paper contact
    does not bounce)."""
    unloaded = []
    for seed in range(4):
        fast = P.Physics("fast")
        done, log_q, log_f = stance_run(fast, seed, 1.0, drop=0.02)
        assert done == 1000
        total = log_f.sum(axis=1)
        first = int(np.argmax(total > 0))
        assert 0 < first < 150
        unloaded.append(np.count_nonzero(total[first:first + 300] == 0.0))
        assert total[-100:].mean() == pytest.approx(fast.model.body_subtreemass[0] * 9.81, rel=0.03)
        assert abs(log_q[-1, fast.index.z] - R.HOME.waist_height) < 2e-3
    assert max(unloaded) <= 20 and sorted(unloaded)[1] == 0


# ---------------------------------------------------------------------------------------------- integrator tolerance
def _stance_tolerance(cheap: P.Physics, ref: P.Physics, label: str) -> tuple[float, float, float, float]:
    """The stance-drop tolerance quantities: (max|Δq| cheap vs ref, max|Δq| between two ref noise seeds, peak ground
    force of cheap, of ref) [rad or m, N]."""
    n0, q_ref, f_ref = stance_run(ref, 0)
    n1, q_ref1, _ = stance_run(ref, 1)
    nd, q_cheap, f_cheap = stance_run(cheap, 0)
    assert n0 == n1 == nd == 2000
    noise_gap = float(np.abs(q_ref - q_ref1).max())
    integ_gap = float(np.abs(q_cheap - q_ref).max())
    peak_ref, peak_cheap = float(f_ref.sum(axis=1).max()), float(f_cheap.sum(axis=1).max())
    print(f"\n{label}, 2 cm drop: max|dq| vs RK4 {integ_gap:.2e} (seed gap {noise_gap:.2e}); "
          f"peak force {peak_cheap:.0f} N vs {peak_ref:.0f} N")
    return integ_gap, noise_gap, peak_cheap, peak_ref


def _running_landing(phys: P.Physics, n: int = 250) -> tuple[np.ndarray, np.ndarray]:
    """Table I state (in flight at 1.5 m/s), joints PD-held at their initial angles, no noise: qpos and the 1 ms-mean
    right-foot force per tick."""
    q_t = phys.sensors[L.S_Q:L.S_Q + L.N_JOINTS].copy()
    log_q, log_f = np.zeros((n, phys.model.nq)), np.zeros((n, 4))
    no_noise = np.zeros((3, A.N_NOISY))
    assert P.pd_hold_kernel((*phys.kernel_args(), phys.sensors), (q_t, KP, KD), no_noise, n, (log_q, log_f)) == n
    return log_q, log_f[:, 0] + log_f[:, 1]


def _running_landing_peak(phys: P.Physics) -> float:
    return float(_running_landing(phys)[1].max())


def test_running_landing_peak_of_the_paper_default_is_within_10_percent_of_fine_rk4() -> None:
    """At a running landing full RK4 at 125 µs and the paper default (RK4 stages, inertia refreshed every 0.5 ms)
    put the peak ground force within 10 % of RK4 at 31.25 µs (cheaper one-stage schemes overshoot it by 50 % or
    more, docs/model.md#integration-and-the-physics-step)."""
    assert P.PROFILES["paper"]["integrator"] == "rk4_frozen"
    default = _running_landing_peak(P.Physics("paper"))
    rk4 = _running_landing_peak(P.Physics("paper", integrator="rk4", timestep=125e-6))
    fine = _running_landing_peak(P.Physics("paper", integrator="rk4", timestep=31.25e-6))
    print(f"\nrunning landing peak: default {default:.0f} N, rk4@125 {rk4:.0f} N, rk4@31.25 {fine:.0f} N")
    assert rk4 == pytest.approx(fine, rel=0.10)
    assert default == pytest.approx(fine, rel=0.10)


@pytest.mark.parametrize("dt", [125e-6, 62.5e-6])
def test_frozen_inertia_costs_less_accuracy_than_doubling_the_rk4_step(dt: float) -> None:
    """Over a running landing (0.25 s, no noise), refreshing M and the bias forces only every 0.5 ms moves the joint
    trajectory less from full RK4 at the same step than full RK4 at twice the step does (that step's own
    discretisation error); refreshing every step moves it less still. At the default 62.5 µs and at 125 µs."""
    ref, _ = _running_landing(P.Physics("paper", integrator="rk4", timestep=dt))
    double, _ = _running_landing(P.Physics("paper", integrator="rk4", timestep=2 * dt))
    every, _ = _running_landing(P.Physics("paper", integrator="rk4_frozen", inertia_refresh=1, timestep=dt))
    frozen = P.Physics("paper", timestep=dt)
    assert frozen.settings["inertia_refresh"] == round(5e-4 / dt)
    default, _ = _running_landing(frozen)
    step_err = np.abs(double - ref).max()
    err1, err_f = np.abs(every - ref).max(), np.abs(default - ref).max()
    print(f"\nmax|dq| vs rk4@{dt * 1e6:g} us: refresh 1 {err1:.1e}, every 0.5 ms {err_f:.1e}; "
          f"rk4@{dt * 2e6:g} us {step_err:.1e}")
    assert 0.0 < err1 < err_f < step_err


def test_paper_default_meets_the_stance_drop_tolerance_against_rk4() -> None:
    """Issue "Simulation core" §7 criterion for the paper default (RK4 stages with the inertia refreshed every
    0.5 ms) against full RK4 at 125 µs, with the SEA-held hinges as in the paper profile: on a 2 s PD-held stance with
    SEA + torque noise, dropped 2 cm, its max|Δq| is below that between two RK4 runs that differ only in the noise
    seed, and the peak ground force (1 ms-mean total) is within 5 %."""
    ref = P.Physics("paper", integrator="rk4")
    default = P.Physics("paper")
    assert ref.settings["weld_held"] is False and default.settings["weld_held"] is False
    integ_gap, noise_gap, peak_def, peak_ref = _stance_tolerance(default, ref, "paper default")
    assert integ_gap < noise_gap
    assert peak_def == pytest.approx(peak_ref, rel=0.05)


def test_solve_m_intrinsic_applies_the_inverse_mass_matrix() -> None:
    """``mjcapi.call_solve`` (compiled) and ``solve_from_python`` give M⁻¹·y for the factorised M of this state."""
    phys = P.Physics("paper")
    mujoco.mj_forward(phys.model, phys.data)
    nv = phys.model.nv
    m_full = np.zeros((nv, nv))
    mujoco.mj_fullM(phys.model, phys.data, m_full)
    y = np.random.default_rng(0).normal(size=K.NQ_MAX)
    x_c, x_py = np.zeros(K.NQ_MAX), np.zeros(nv)
    _call_solve(int(phys.pi[P.PI_FN_SOLVE]), int(phys.pi[P.PI_MODEL]), int(phys.pi[P.PI_DATA]), x_c, y)
    mjcapi.solve_from_python(mjcapi.MJ_SOLVEM, int(phys.pi[P.PI_MODEL]), int(phys.pi[P.PI_DATA]), x_py,
                             np.ascontiguousarray(y[:nv]))
    expected = np.linalg.solve(m_full, y[:nv])
    np.testing.assert_allclose(x_c[:nv], expected, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(x_py, expected, rtol=1e-9, atol=1e-12)
    assert np.all(x_c[nv:] == 0.0)


@njit(cache=False)
def _call_solve(fn: int, m: int, d: int, x: np.ndarray, y: np.ndarray) -> None:
    mjcapi.call_solve(fn, m, d, x, y)


@pytest.mark.parametrize("kwargs", [dict(integrator="rk4_frozen", contact="mujoco"), dict(inertia_refresh=0),
                                    dict(inertia_refresh=2.5), dict(inertia_refresh=True)])
def test_frozen_integrator_rejects_bad_settings(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        P.Physics("paper", **kwargs)


# ---------------------------------------------------------------------------------------------- pure Python path
_PURE_SCRIPT = """
import json, sys
import numpy as np
from coman_run_env.body import physics as P
phys = P.Physics(integrator=sys.argv[1])
out = []
for k in range(20):
    tau = np.sin(np.arange(10) + 0.1 * k) * 5.0
    noise = np.cos(np.arange(16) + 0.3 * k) * 0.2
    st = phys.tick(tau, noise, do_pi=k > 0)
    out.append(st)
print(json.dumps({"qpos": phys.data.qpos.tolist(), "qvel": phys.data.qvel.tolist(), "ps": phys.ps.tolist(),
                  "sensors": phys.sensors.tolist(), "status": out}))
"""


def _run_script(env_extra: dict[str, str], integrator: str) -> dict:
    env = dict(os.environ, **env_extra)
    res = subprocess.run([sys.executable, "-c", _PURE_SCRIPT, integrator], cwd=REPO, env=env, capture_output=True,
                         text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("integrator", ["implicitfast", "rk4", "rk4_frozen"])
def test_pure_python_path_agrees_with_compiled(integrator: str) -> None:
    pure = _run_script({"NUMBA_DISABLE_JIT": "1"}, integrator)
    jit = _run_script({}, integrator)
    assert pure["status"] == jit["status"]
    for key in ("qpos", "qvel", "ps", "sensors"):
        np.testing.assert_allclose(pure[key], jit[key], rtol=1e-9, atol=1e-9)


def test_fresh_process_first_simulation_is_fast_with_cache() -> None:
    P.Physics().tick(np.zeros(10), np.zeros(A.N_NOISY))       # make sure the cache is populated
    t0 = time.perf_counter()
    _run_script({}, P.PROFILES["paper"]["integrator"])
    assert time.perf_counter() - t0 < 15.0


def test_held_torso_yaw_and_shoulder_joints_start_at_zero_and_settle_at_their_references() -> None:
    """docs/model.md#joints, docs/parameter_sets.md#initial-state: WaistYaw and the shoulder roll/yaw joints are SEA
    position loops
    that start at 0 and are driven to 0, ∓0.09 and ∓0.14 rad from t = 0; welded variant at the references."""
    phys = P.Physics("paper")
    assert all(j >= 0 for j in phys.index.held)
    done, log_q, _ = stance_run(phys, 0, 0.4)
    assert done == 400
    assert np.all(log_q[0, list(phys.index.held)] == pytest.approx(0.0, abs=0.02))
    np.testing.assert_allclose(log_q[-1, list(phys.index.held)], R.HELD_ANGLES, atol=0.01)
    welded = P.Physics("paper", weld_held=True)
    assert welded.model.nq == phys.model.nq - len(R.HELD_JOINTS) and all(j == -1 for j in welded.index.held)


# ------------------------------------------------------------------------------------------ contact-state arrangement
@pytest.mark.parametrize("kwargs", [{"contact_state": "stage4"}, {"fidelity": "fast", "contact_state": "last_stage"},
                                    {"integrator": "implicitfast", "contact_state": "last_stage"}])
def test_bad_contact_state_options_raise_value_error(kwargs: dict) -> None:
    with pytest.raises(ValueError, match="contact_state"):
        P.Physics(**kwargs)


def _sliding_stance(contact_state: str) -> P.Physics:
    """Full RK4 at 125 µs, soles 0.5 mm into the ground, the body sliding forward at 0.2 m/s."""
    phys = P.Physics("paper", integrator="rk4", timestep=125e-6, contact_state=contact_state)
    q, v = np.zeros(phys.model.nq), np.zeros(phys.model.nv)
    q[phys.index.z] = R.HOME.waist_height - 5e-4
    v[phys.index.x] = 0.2
    phys.set_state(q, v)
    return phys


def _derivative(phys: P.Physics, ps: np.ndarray, y: tuple) -> tuple:
    """(q̇, q̈, q̇_m, q̈_m) at y = (q, q̇, q_m, q̇_m) with the contact modes of ``ps`` frozen (one full-RK4 stage)."""
    from coman_run_env.body import integrators as I

    q, v, qm, qdm = (np.array(x) for x in y)
    phys.data.qpos[:], phys.data.qvel[:] = q, v
    I.eval_forces(phys.pc, ps, phys.pi, phys.data.qpos, phys.data.qvel, phys.data.qfrc_applied, qm, qdm, False, False)
    I.forward(phys.pi)
    macc = ps[P.PS_ACT + A.AS_MACC:P.PS_ACT + A.AS_MACC + A.N_ACT].copy()
    return v.copy(), phys.data.qacc.copy(), qdm.copy(), macc


def _stage4_point(phys: P.Physics, y0: tuple, ps_step: np.ndarray) -> tuple:
    """y0 + h·k₃ of classical RK4 (k₁ = f(y0), k₂ = f(y0 + h/2·k₁), k₃ = f(y0 + h/2·k₂)), computed here."""
    h = phys.settings["timestep"]
    k = _derivative(phys, ps_step, y0)
    for c in (0.5 * h, 0.5 * h):
        k = _derivative(phys, ps_step, tuple(a + c * b for a, b in zip(y0, k, strict=True)))
    return tuple(a + h * b for a, b in zip(y0, k, strict=True))


def _row_velocities(phys: P.Physics, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Tangential velocity ẋ of the 14 contact rows at (q, q̇) [m/s] (contact.py row order)."""
    kin = np.zeros(R.K_N)
    out = []
    for side in range(2):
        R.leg_kinematics(np.ascontiguousarray(q), np.ascontiguousarray(v), phys.pi, phys.pc, side, kin)
        out += [kin[R.K_ROWS + 4 * i + 2] for i in range(R.N_ROWS_LEG)]
    return np.array(out)


@pytest.mark.parametrize("contact_state", ["last_stage", "accepted"])
def test_contact_filters_see_the_stage4_point_with_last_stage_and_y_n_with_accepted(contact_state: str) -> None:
    """docs/model.md#the-originals-order-of-work-inside-one-step: with ``contact_state="last_stage"`` the velocity
    filters of step 2 are fed the stage-4 evaluation point of step 1, y_0 + h·k₃ (reconstructed here stage by
    stage), not the accepted y_1; with ``"accepted"`` they are fed y_1. Two single steps of the integrator."""
    from coman_run_env.body import integrators as I

    phys = _sliding_stance(contact_state)
    args = (phys.pc, phys.ps, phys.pi, phys.data.qpos, phys.data.qvel, phys.data.qacc, phys.data.qfrc_applied)
    as_ = phys.ps[P.PS_ACT:P.PS_ACT + A.N_AS]
    y0 = (phys.data.qpos.copy(), phys.data.qvel.copy(), as_[A.AS_QM:A.AS_QM + A.N_ACT].copy(),
          as_[A.AS_QDM:A.AS_QDM + A.N_ACT].copy())
    np.testing.assert_array_equal(phys.last_stage_state[0], y0[0])        # after a reset the stage state is y_0
    assert I.step_rk4(*args)
    rows1 = phys.contact_rows()
    assert np.all(rows1[:, 0] != C.MODE_SWING)                          # every row on the ground and sliding
    y1 = (phys.data.qpos.copy(), phys.data.qvel.copy())
    stage4 = _stage4_point(phys, y0, phys.ps.copy())                    # the modes of step 1 are still in ps
    phys.data.qpos[:], phys.data.qvel[:] = y1
    np.testing.assert_allclose(phys.last_stage_state[0], stage4[0], rtol=0, atol=1e-13)
    np.testing.assert_allclose(phys.last_stage_state[1], stage4[1], rtol=0, atol=1e-10)
    assert I.step_rk4(*args)
    alpha = phys.pc[P.PC_CONTACT + C.CP_ALPHA]
    want_stage4 = rows1[:, 4] + alpha * (_row_velocities(phys, stage4[0], stage4[1]) - rows1[:, 4])
    want_accepted = rows1[:, 4] + alpha * (_row_velocities(phys, *y1) - rows1[:, 4])
    assert np.abs(want_stage4 - want_accepted).max() > 1e-5              # the two points differ measurably
    want, other = (want_stage4, want_accepted) if contact_state == "last_stage" else (want_accepted, want_stage4)
    np.testing.assert_allclose(phys.contact_rows()[:, 4], want, rtol=0, atol=1e-12)
    assert np.abs(phys.contact_rows()[:, 4] - other).max() > 1e-5


def test_last_stage_sensors_and_stiction_share_come_from_the_stage_state() -> None:
    """With ``contact_state="last_stage"`` the sensors of a tick are the stage-4 point's joint state, and the
    stiction diagnostics count the rows' modes (a sliding stance: some rows stick within 0.2 s)."""
    phys = _sliding_stance("last_stage")
    for _ in range(200):
        phys.tick(np.zeros(10), np.zeros(A.N_NOISY))
    q, v = phys.last_stage_state
    assert phys.sensors[L.S_WAIST_X] == q[phys.index.x] != phys.data.qpos[phys.index.x]
    assert phys.sensors[L.S_DQ + L.J_KNEE_R] == v[phys.index.joints[L.J_KNEE_R]]
    on, stuck = phys.contact_row_steps
    assert on > 0 and 0.0 < phys.stiction_share == stuck / on <= 1.0
