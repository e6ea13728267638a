"""Paper contact law (docs/model.md#feet): single-point forces, state machine, clamp, planar row equivalence."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from coman_run_env.body import contact as C
from coman_run_env.body import physics as P
from coman_run_env.body import robot as R

K = C.PAPER_CONTACT
finite = st.floats(-1.0, 1.0, allow_nan=False)


# ---------------------------------------------------------------------------------------------- single-point laws
def test_normal_force_hand_computed() -> None:
    assert C.normal_force(-0.001, -0.1, K.k_n, K.d_n) == pytest.approx(81500.0 * 0.001 * (1.0 + 30.0 * 0.1))
    assert C.normal_force(-0.002, 0.0, K.k_n, K.d_n) == pytest.approx(163.0)
    assert C.normal_force(-0.001, 0.05, K.k_n, K.d_n) == 0.0          # separating fast: damping cancels the spring
    assert C.normal_force(0.001, -1.0, K.k_n, K.d_n) == 0.0            # above ground


def test_stiction_force_hand_computed() -> None:
    assert C.stiction_force(0.001, 0.01, K.k_t, K.d_t) == pytest.approx(-8200.0 * 0.001 * (1.0 + 30.0 * 0.01))
    assert C.stiction_force(-0.002, 0.0, K.k_t, K.d_t) == pytest.approx(16.4)
    assert C.stiction_force(0.001, -0.1, K.k_t, K.d_t) == 0.0          # moving back to the anchor fast


def test_sliding_force_hand_computed() -> None:
    assert C.sliding_force(100.0, 0.2, K.mu_slide) == pytest.approx(-80.0)
    assert C.sliding_force(100.0, -1e-6, K.mu_slide) == pytest.approx(80.0)
    assert C.sliding_force(100.0, 0.0, K.mu_slide) == 0.0


@given(z=finite, zd=st.floats(-10, 10))
def test_normal_force_is_nonnegative_and_vanishes_above_ground(z: float, zd: float) -> None:
    f = C.normal_force(z * 0.01, zd, K.k_n, K.d_n)
    assert f >= 0.0
    if z > 0:
        assert f == 0.0


@given(dx=finite, xd=st.floats(-10, 10))
def test_stiction_force_never_pushes_away_from_the_anchor(dx: float, xd: float) -> None:
    f = C.stiction_force(dx * 0.01, xd, K.k_t, K.d_t)
    assert f * dx <= 0.0


@given(fn=st.floats(0, 5000), xd=st.floats(-10, 10))
def test_sliding_force_magnitude_is_mu_fn_against_motion(fn: float, xd: float) -> None:
    f = C.sliding_force(fn, xd, K.mu_slide)
    if xd != 0.0:
        assert abs(f) == pytest.approx(K.mu_slide * fn)
        assert f * xd <= 0.0


@given(y0=st.floats(-100, 100), x=st.floats(-100, 100))
def test_lowpass_moves_toward_input_by_backward_euler_gain(y0: float, x: float) -> None:
    a = C.lowpass_gain(125e-6, 0.01)
    assert a == pytest.approx(125e-6 / 0.010125)
    y1 = C.lowpass(y0, x, a)
    assert min(y0, x) - 1e-9 <= y1 <= max(y0, x) + 1e-9
    assert (y1 - y0) == pytest.approx(a * (x - y0), abs=1e-9)


# ---------------------------------------------------------------------------------------------- state machine
def _cp(quirk: bool = True) -> np.ndarray:
    return C.contact_pc(K, dt=125e-6, stiction_quirk=quirk)


def test_swing_to_sliding_on_first_contact_then_stiction_when_slow() -> None:
    cs = np.zeros(C.N_CS)
    cp = _cp()
    C.update_row_state(cs, 0, 0.01, 0.3, 0.5, 0.0, cp)          # airborne
    assert cs[C.CS_MODE] == C.MODE_SWING
    C.update_row_state(cs, 0, -1e-4, 0.3, 0.5, 8.0, cp)         # touches down, moving fast
    assert cs[C.CS_MODE] == C.MODE_SLIDE
    for _ in range(5):
        C.update_row_state(cs, 0, -1e-4, 0.3, 0.5, 8.0, cp)
    assert cs[C.CS_MODE] == C.MODE_SLIDE                          # filtered velocity still large
    for _ in range(2000):                                          # slows down: filter follows with τ = 10 ms
        C.update_row_state(cs, 0, -1e-4, 0.3, 0.0, 8.0, cp)
        if cs[C.CS_MODE] == C.MODE_STICK:
            break
    assert cs[C.CS_MODE] == C.MODE_STICK
    assert cs[C.CS_ANCHOR] == 0.3
    assert abs(cs[C.CS_V_F]) < K.v_stick


def test_anchor_kept_when_within_tolerance_of_previous() -> None:
    cp = _cp()
    cs = np.zeros(C.N_CS)
    cs[C.CS_MODE], cs[C.CS_ANCHOR] = C.MODE_SLIDE, 0.30
    C.update_row_state(cs, 0, -1e-4, 0.30005, 0.0, 8.0, cp)
    assert cs[C.CS_MODE] == C.MODE_STICK and cs[C.CS_ANCHOR] == 0.30
    cs[C.CS_MODE] = C.MODE_SLIDE
    C.update_row_state(cs, 0, -1e-4, 0.3002, 0.0, 8.0, cp)
    assert cs[C.CS_ANCHOR] == 0.3002


def test_liftoff_returns_to_swing_and_decays_force_filters() -> None:
    cp = _cp()
    cs = np.zeros(C.N_CS)
    cs[C.CS_MODE], cs[C.CS_FN_F], cs[C.CS_T_F], cs[C.CS_V_F] = C.MODE_STICK, 100.0, 5.0, 0.0
    C.update_row_state(cs, 0, 0.001, 0.0, 1.0, 0.0, cp)
    a = C.lowpass_gain(125e-6, 0.01)
    assert cs[C.CS_MODE] == C.MODE_SWING
    assert cs[C.CS_FN_F] == pytest.approx(100.0 * (1 - a)) and cs[C.CS_T_F] == pytest.approx(5.0 * (1 - a))
    assert cs[C.CS_V_F] == pytest.approx(a * 1.0)                   # the velocity filter keeps tracking


@pytest.mark.parametrize("quirk", [True, False])
def test_breakaway_only_with_physical_variant(quirk: bool) -> None:
    """Stuck point held 5 mm from its anchor under a light load: k_t·Δx = 41 N > 0.9·F_n = 9 N breaks it loose
    (then, being at rest, it re-sticks with a new anchor); with the quirk the test quantity is Δx = 0.005 (metres)
    and the point stays stuck at its old anchor."""
    cp = _cp(quirk)
    cs = np.zeros(C.N_CS)
    cs[C.CS_MODE], cs[C.CS_ANCHOR], cs[C.CS_FN_F] = C.MODE_STICK, 0.0, 10.0
    slid = False
    for _ in range(400):
        C.update_row_state(cs, 0, -1e-4, 0.005, 0.0, 10.0, cp)
        slid = slid or bool(cs[C.CS_MODE] == C.MODE_SLIDE)
    assert slid == (not quirk)
    assert cs[C.CS_ANCHOR] == (0.0 if quirk else 0.005)


def test_reset_puts_every_point_in_sliding() -> None:
    cs = np.ones(C.N_CS)
    C.reset_contact_state(cs)
    assert np.all(cs[C.CS_MODE:C.CS_PLATES:C.CS_STRIDE] == C.MODE_SLIDE)
    assert np.all(cs[C.CS_PLATES:C.CS_GROUND + 1] == 0.0)           # plate forces, bump height
    assert np.all(cs[C.CS_GROUND + 1:C.CS_GROUND + 3] == C.NO_STRIKE_X)


# ---------------------------------------------------------------------------------------------- plate clamp
def _flat_kin(z_rows: float, x_scale: float = 1.0) -> np.ndarray:
    kin = np.zeros(R.K_N)
    xs = [-0.06, -0.025, 0.01, 0.045, 0.045, 0.0625, 0.08]
    for i, x in enumerate(xs):
        kin[R.K_ROWS + 4 * i:R.K_ROWS + 4 * i + 2] = (x * x_scale, z_rows)
    kin[R.K_TOE:R.K_TOE + 2] = (0.045, 0.0)
    kin[R.K_WAIST:R.K_WAIST + 2] = (0.0, 0.5)
    kin[R.K_KNEE:R.K_KNEE + 2] = (0.0, 0.3)
    kin[R.K_ANKLE:R.K_ANKLE + 2] = (0.0, 0.1)
    return kin


def _pi_pc() -> tuple[np.ndarray, np.ndarray]:
    idx = R.RobotIndex.from_model(R.load_model())
    return R.robot_pi(idx), R.robot_pc()


def test_plate_force_clamped_at_5kN() -> None:
    pi, pc = _pi_pc()
    cs = np.zeros(C.N_CS)
    C.reset_contact_state(cs)
    qfrc = np.zeros(16)
    C.leg_contact(qfrc, pi, pc, _cp(), cs, _flat_kin(-0.01), 0, False)
    sole = cs[C.CS_PLATES:C.CS_PLATES + 3]
    toe = cs[C.CS_PLATES + 3:C.CS_PLATES + 6]
    assert 4 * 4 * K.k_n * 0.01 > 5000.0
    assert sole[1] == 5000.0
    assert toe[1] == 5000.0                            # 3 rows × 4 × 815 N = 9780 N → clamped
    assert qfrc[pi[R.PI_Z]] == pytest.approx(10000.0)
    cs2 = np.zeros(C.N_CS)
    C.reset_contact_state(cs2)
    C.leg_contact(np.zeros(16), pi, pc, _cp(), cs2, _flat_kin(-0.001), 0, False)
    assert cs2[C.CS_PLATES + 1] == pytest.approx(16 * K.k_n * 0.001)   # below the clamp: exact sum


def test_plate_moment_clamped_at_5kNm() -> None:
    pi, pc = _pi_pc()
    cs = np.zeros(C.N_CS)
    C.reset_contact_state(cs)
    kin = _flat_kin(-0.001, x_scale=2000.0)         # fake lever arms of up to 120 m: |M_y| ≈ 2e4 N·m
    C.leg_contact(np.zeros(16), pi, pc, _cp(), cs, kin, 0, False)
    assert abs(cs[C.CS_PLATES + 2]) == 5000.0
    assert abs(cs[C.CS_PLATES + 1]) < 5000.0


# ---------------------------------------------------------------------------------------------- planar equivalence
def _point_reference(model: mujoco.MjModel, data: mujoco.MjData, cs: np.ndarray, cp: np.ndarray) -> tuple:
    """3-D per-point evaluation (16 + 12 points per foot, with their y offsets) through MuJoCo kinematics."""
    g = R.GEOMETRY
    ys = (-0.045, -0.015, 0.015, 0.045)
    qfrc = np.zeros(model.nv)
    wrenches = []
    jacp = np.zeros((3, model.nv))
    for side, (foot, toe) in enumerate((("foot_r", "toe_r"), ("foot_l", "toe_l"))):
        for plate, body, rows, z0, sensor in ((0, foot, g.sole_rows_x, -0.1, (0, 0, -0.1)),
                                              (1, toe, g.toe_rows_x, 0.0, (0, 0, 0))):
            b = model.body(body).id
            xm = data.xmat[b].reshape(3, 3)
            s = data.xpos[b] + xm @ np.array(sensor, float)
            F = np.zeros(3)
            M = np.zeros(3)
            for i, bx in enumerate(rows):
                r = side * 7 + (0 if plate == 0 else 4) + i
                for y in ys:
                    p = data.xpos[b] + xm @ np.array([bx, y, z0])
                    mujoco.mj_jac(model, data, jacp, None, p, b)
                    v = jacp @ data.qvel
                    fz = C.normal_force(p[2], v[2], cp[C.CP_KN], cp[C.CP_DN])
                    fx = C.row_tangential(cs, r, p[2], p[0], v[0], fz, cp)
                    f = np.array([fx, 0.0, fz])
                    F += f
                    M += np.cross(p - s, f)
                    qfrc += jacp.T @ f
            wrenches.append((F, M))
    return qfrc, wrenches


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_row_evaluation_equals_sixteen_point_evaluation(seed: int) -> None:
    """x-row × 4 (planar shortcut) == the 16/12 individual points with their y offsets, incl. the Jacobian."""
    phys = P.Physics(contact="paper")
    m, d = phys.model, phys.data
    rng = np.random.default_rng(seed)
    q = np.zeros(m.nq)
    q[phys.index.z] = 0.5268 - 0.0008
    for j in [*phys.index.joints, phys.index.toe_r, phys.index.toe_l, phys.index.pitch]:
        q[j] = rng.uniform(-0.01, 0.01)
    v = rng.uniform(-0.05, 0.05, m.nv)
    d.qpos[:], d.qvel[:] = q, v
    mujoco.mj_forward(m, d)
    cp = phys.pc[P.PC_CONTACT:P.PC_CONTACT + C.N_CP]
    cs = np.zeros(C.N_CS)
    C.reset_contact_state(cs)
    kin = np.zeros(R.K_N)
    for side in range(2):                                  # random frozen states, anchors within 2 mm (no clamp)
        R.leg_kinematics(d.qpos, d.qvel, phys.pi, phys.pc, side, kin)
        for i in range(7):
            r = side * 7 + i
            cs[r * C.CS_STRIDE + C.CS_MODE] = rng.choice([C.MODE_SWING, C.MODE_SLIDE, C.MODE_STICK])
            cs[r * C.CS_STRIDE + C.CS_ANCHOR] = kin[R.K_ROWS + 4 * i] + rng.uniform(-0.002, 0.002)
    qfrc = np.zeros(m.nv)
    for side in range(2):
        R.leg_kinematics(d.qpos, d.qvel, phys.pi, phys.pc, side, kin)
        C.leg_contact(qfrc, phys.pi, phys.pc, cp, cs, kin, side, False)
    ref, wrenches = _point_reference(m, d, cs, cp)
    assert np.abs(ref).max() > 10.0                       # the test configuration does touch the ground
    assert np.abs(cs[C.CS_PLATES:C.CS_GROUND]).max() < 4000.0   # and stays below the clamp
    np.testing.assert_allclose(qfrc, ref, rtol=1e-9, atol=1e-9)
    for p, (F, M) in enumerate(wrenches):
        assert F[1] == 0.0 and abs(M[0]) < 1e-9 and abs(M[2]) < 1e-9    # y-offsets cancel out of plane
        np.testing.assert_allclose(cs[C.CS_PLATES + 3 * p:C.CS_PLATES + 3 * p + 3], [F[0], F[2], M[1]],
                                   rtol=1e-9, atol=1e-9)


def test_analytic_foot_kinematics_match_mujoco_sites() -> None:
    phys = P.Physics(contact="paper")
    m, d = phys.model, phys.data
    rng = np.random.default_rng(7)
    kin = np.zeros(R.K_N)
    for _ in range(5):
        d.qpos[:] = rng.uniform(-1.0, 1.0, m.nq)
        d.qvel[:] = rng.uniform(-4.0, 4.0, m.nv)
        mujoco.mj_forward(m, d)
        for side, (sole, toe) in enumerate((("sole_r", "toe_r"), ("sole_l", "toe_l"))):
            R.leg_kinematics(d.qpos, d.qvel, phys.pi, phys.pc, side, kin)
            for site, k in ((sole, R.K_SOLE), (toe, R.K_TOE)):
                sid = m.site(site).id
                vel = np.zeros(6)
                mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, sid, vel, 0)
                np.testing.assert_allclose(kin[k:k + 2], d.site_xpos[sid][[0, 2]], atol=1e-12)
                np.testing.assert_allclose(kin[k + 2:k + 4], vel[[3, 5]], atol=1e-10)
            x, z = R.sole_point(d.qpos, phys.pi, phys.pc, side)
            np.testing.assert_allclose([x, z], d.site_xpos[m.site(sole).id][[0, 2]], atol=1e-12)


# ---------------------------------------------------------------------------------------------- training ground
def test_bump_profile_is_a_40mm_trapezoid_with_5mm_flanks() -> None:
    amp, half, ramp = 0.012, C.TRAINING_GROUND.half_width, C.TRAINING_GROUND.ramp
    assert (half, ramp) == (0.02, 0.005)
    xs = 1.3
    assert C.bump_profile(xs - 0.021, xs, amp, half, ramp) == (0.0, 0.0)
    h, s = C.bump_profile(xs - 0.0175, xs, amp, half, ramp)                              # mid-rise
    assert h == pytest.approx(amp / 2) and s == pytest.approx(amp / 0.005)
    for x in (xs - 0.015, xs, xs + 0.015):
        assert C.bump_profile(x, xs, amp, half, ramp) == (pytest.approx(amp), 0.0)
    h, s = C.bump_profile(xs + 0.0185, xs, amp, half, ramp)
    assert h == pytest.approx(amp * 0.0015 / 0.005) and s == pytest.approx(-amp / 0.005)
    assert C.bump_profile(xs + 0.0201, xs, amp, half, ramp) == (0.0, 0.0)


def test_bump_grows_linearly_from_10s_to_the_end_of_the_run() -> None:
    assert C.bump_amplitude(5.0, 70.0) == 0.0
    assert C.bump_amplitude(10.0, 70.0) == 0.0
    assert C.bump_amplitude(40.0, 70.0) == pytest.approx(0.0075)
    assert C.bump_amplitude(70.0, 70.0) == pytest.approx(0.015)
    assert C.bump_amplitude(75.0, 70.0) == pytest.approx(0.015)


def test_ground_update_records_strike_x_per_foot() -> None:
    cs = np.zeros(C.N_CS)
    C.reset_contact_state(cs)
    C.ground_update(cs, 0.004, True, False, 2.5, 9.0)
    assert cs[C.CS_GROUND] == 0.004 and cs[C.CS_GROUND + 1] == 2.5 and cs[C.CS_GROUND + 2] == C.NO_STRIKE_X
    C.ground_update(cs, 0.005, False, True, 7.0, 2.9)
    assert cs[C.CS_GROUND + 1] == 2.5 and cs[C.CS_GROUND + 2] == 2.9


def _one_row_kin(x: float, z: float, xd: float = 0.0, zd: float = 0.0) -> np.ndarray:
    """Only the heel row of the sole touches (the others far above the ground)."""
    kin = _flat_kin(1.0)
    kin[R.K_ROWS:R.K_ROWS + 4] = (x, z, xd, zd)
    kin[R.K_SOLE:R.K_SOLE + 2] = (x, 0.0)
    return kin


def test_flat_bump_top_acts_as_raised_ground_and_only_for_the_other_foots_strike() -> None:
    pi, pc = _pi_pc()
    amp, depth = 0.01, 0.0005
    cs = np.zeros(C.N_CS)
    C.reset_contact_state(cs)
    C.ground_update(cs, amp, True, True, 5.0, 1.0)          # right struck at 5.0, left at 1.0
    # a right-foot heel row at x = 1.0 (on the left foot's bump), 0.5 mm into the bump's top: like flat ground
    C.leg_contact(np.zeros(16), pi, pc, _cp(), cs, _one_row_kin(1.0, amp - depth), 0, False)
    assert cs[C.CS_PLATES + 1] == pytest.approx(4 * K.k_n * depth)
    assert cs[C.CS_PLATES] == 0.0                           # sliding at rest: no tangential force
    # the same row over the right foot's own strike sees flat ground: 9.5 mm above it, no force
    C.leg_contact(np.zeros(16), pi, pc, _cp(), cs, _one_row_kin(5.0, amp - depth), 0, False)
    assert cs[C.CS_PLATES + 1] == 0.0
    # but the left foot does see it
    C.leg_contact(np.zeros(16), pi, pc, _cp(), cs, _one_row_kin(5.0, amp - depth), 1, False)
    assert cs[C.CS_PLATES + 6 + 1] == pytest.approx(4 * K.k_n * depth)


def test_bump_flank_pushes_along_its_tilted_normal() -> None:
    pi, pc = _pi_pc()
    amp = 0.01
    cs = np.zeros(C.N_CS)
    C.reset_contact_state(cs)
    C.ground_update(cs, amp, False, True, 0.0, 1.0)
    x, z = 1.0 - 0.0175, 0.004                              # rising flank: h = 5 mm, slope 2, 1 mm under the surface
    C.leg_contact(np.zeros(16), pi, pc, _cp(), cs, _one_row_kin(x, z), 0, False)
    c = 1.0 / np.sqrt(1.0 + 2.0 ** 2)
    fn = 4 * K.k_n * (0.001 * c)                            # penetration along the normal, at rest
    assert cs[C.CS_PLATES] == pytest.approx(-2.0 * fn * c)  # pushed back, against the rise
    assert cs[C.CS_PLATES + 1] == pytest.approx(fn * c)
