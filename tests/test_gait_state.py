"""Gait state machine on synthetic force signals, and the controller's internal kinematic model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coman_run_env import layout as L
from coman_run_env.control import gait_state as G

KIN = G.build_kinematic_table()


def _kinematics(q: np.ndarray, waist_pitch: float, waistsag: float = 0.0):
    """G.kinematics with the joints' cos/sin computed here (the controller shares them with the muscles)."""
    return G.kinematics(KIN, q, waist_pitch, waistsag, np.zeros(5 * G.N_SEG), np.concatenate([np.cos(q), np.sin(q)]))


def run_machine(forces, pitch=(0.0, 0.0), n_ticks=None, min_stance=G.GAIT.min_stance):
    """Drive the machine as the controller does: transitions at t, then this tick's pitch and forces are stored.

    ``forces(t) -> (sole_r, toe_r, sole_l, toe_l)`` [N]; returns per-tick dict of arrays.
    """
    g = G.init_gait_state()
    n_ticks = n_ticks or 1000
    rec = {k: np.zeros(n_ticks) for k in ("stance_r", "stance_l", "strike_r", "strike_l", "takeoff_r", "takeoff_l",
                                          "n_s", "s_r")}
    for i in range(n_ticks):
        t = (i + 1) * 1e-3
        G.gait_transitions(g, t, min_stance)
        p = pitch(t) if callable(pitch) else pitch
        g[G.G_PITCH], g[G.G_PITCH + 1] = p
        G.force_filter(g, *forces(t))
        rec["stance_r"][i], rec["stance_l"][i] = g[G.G_STANCE], g[G.G_STANCE + 1]
        rec["strike_r"][i], rec["strike_l"][i] = g[G.G_EV_STRIKE], g[G.G_EV_STRIKE + 1]
        rec["takeoff_r"][i], rec["takeoff_l"][i] = g[G.G_EV_TAKEOFF], g[G.G_EV_TAKEOFF + 1]
        rec["n_s"][i], rec["s_r"][i] = g[G.G_N_STRIKES], g[G.G_SUPPORT_R]
    rec["t"] = np.arange(1, n_ticks + 1) * 1e-3
    return rec


def first_time(rec, key):
    idx = np.flatnonzero(rec[key] > 0.5)
    return round(rec["t"][idx[0]], 6) if idx.size else None


def test_starts_in_flight_with_no_strikes():
    rec = run_machine(lambda t: (0, 0, 0, 0), n_ticks=50)
    assert not rec["stance_r"].any() and not rec["stance_l"].any()
    assert not rec["n_s"].any() and not rec["s_r"].any()


def test_strike_is_detected_one_tick_after_the_force_appears():
    rec = run_machine(lambda t: (300.0 if t >= 0.0495 else 0.0, 0, 0, 0), n_ticks=100)
    assert first_time(rec, "strike_r") == 0.051          # force first filtered at t = 50 ms, seen at 51 ms
    assert rec["n_s"][-1] == 1 and rec["s_r"][-1] == 1


def test_threshold_is_50_n_before_the_first_strike():
    rec = run_machine(lambda t: (45.0, 0, 0, 0), n_ticks=100)
    assert first_time(rec, "strike_r") is None
    rec = run_machine(lambda t: (0, 55.0, 0, 0), n_ticks=100)                 # toe force counts too
    assert first_time(rec, "strike_r") == 0.002


def test_threshold_drops_to_20_n_after_the_first_strike():
    def forces(t):
        right = 300.0 if 0.01 <= t < 0.1 else 0.0
        left = 30.0 if t >= 0.3 else 0.0                   # between 20 N and 50 N
        return right, 0.0, left, 0.0
    rec = run_machine(forces, n_ticks=400)
    assert first_time(rec, "strike_r") == 0.011
    assert first_time(rec, "strike_l") == 0.301


def test_signed_foot_pitch_below_0_6_is_required():
    rec = run_machine(lambda t: (300.0, 0, 0, 0), pitch=(0.7, 0.0), n_ticks=50)
    assert first_time(rec, "strike_r") is None
    rec = run_machine(lambda t: (300.0, 0, 0, 0), pitch=(-0.767, 0.0), n_ticks=50)   # toes-up landing passes
    assert first_time(rec, "strike_r") == 0.002


def test_minimum_stance_of_0_2_s_delays_the_take_off():
    # contact for 100 ms only: take-off must wait until 0.2 s after the strike
    rec = run_machine(lambda t: (300.0 if 0.0 < t <= 0.1 else 0.0, 0, 0, 0), n_ticks=400)
    t_strike = first_time(rec, "strike_r")
    assert t_strike == 0.002
    assert first_time(rec, "takeoff_r") == pytest.approx(t_strike + 0.2, abs=1e-9)


@pytest.mark.parametrize("min_stance", [0.17, 0.18, 0.25])   # contact ends at 0.1 s, its mean at 0.153 s
def test_another_minimum_stance_moves_the_take_off_to_it(min_stance):
    rec = run_machine(lambda t: (300.0 if 0.0 < t <= 0.1 else 0.0, 0, 0, 0), n_ticks=400, min_stance=min_stance)
    assert first_time(rec, "takeoff_r") == pytest.approx(first_time(rec, "strike_r") + min_stance, abs=1e-9)


def test_a_minimum_stance_shorter_than_the_contact_leaves_the_take_off_to_the_force_mean():
    lift = lambda t: (300.0 if t <= 0.5 else 0.0, 0, 0, 0)   # noqa: E731
    np.testing.assert_array_equal(run_machine(lift, n_ticks=700, min_stance=0.1)["takeoff_r"],
                                  run_machine(lift, n_ticks=700)["takeoff_r"])


def test_take_off_waits_for_the_50_ms_mean_and_5_ms_without_contact():
    # long contact, then lift at 0.5 s: the 50-sample mean of 300 N stays >= 20 N for 47 more samples
    rec = run_machine(lambda t: (300.0 if t <= 0.5 else 0.0, 0, 0, 0), n_ticks=700)
    # samples from t = 0.501 on are 0; the mean drops below 20 N once ≤ 3 of 50 samples are 300 N (filtered at
    # t = 0.547); the machine, one tick behind, last sees contact at 0.547 and needs > 5 ms without contact
    t_off = first_time(rec, "takeoff_r")
    assert t_off == pytest.approx(0.547 + 0.006, abs=1e-9)


def test_minimum_swing_of_0_15_s_before_the_next_strike():
    def forces(t):
        if t <= 0.3:
            return 300.0, 0.0, 0.0, 0.0
        if 0.37 <= t:                                       # touches again 70 ms after lift-off
            return 300.0, 0.0, 0.0, 0.0
        return 0.0, 0.0, 0.0, 0.0
    rec = run_machine(forces, n_ticks=700)
    t_off = first_time(rec, "takeoff_r")
    strikes = rec["t"][rec["strike_r"] > 0.5]
    assert len(strikes) == 2
    assert strikes[1] == pytest.approx(t_off + 0.15, abs=1e-9)


def test_support_flag_and_counter_follow_the_strikes_and_take_offs():
    def forces(t):
        r = 300.0 if 0.01 <= t < 0.25 else 0.0
        lf = 300.0 if 0.2 <= t < 0.6 else 0.0
        return r, 0.0, lf, 0.0
    rec = run_machine(forces, n_ticks=700)
    t = rec["t"]
    i_rs = np.flatnonzero(rec["strike_r"])[0]
    i_ls = np.flatnonzero(rec["strike_l"])[0]
    i_rt = np.flatnonzero(rec["takeoff_r"])[0]
    i_lt = np.flatnonzero(rec["takeoff_l"])[0]
    assert t[i_rs] < t[i_ls] < t[i_rt] < t[i_lt]
    assert rec["s_r"][i_rs] == 1 and rec["s_r"][i_ls] == 0 and rec["s_r"][i_rt] == 0 and rec["s_r"][i_lt] == 1
    assert rec["n_s"][-1] == 2
    both = (rec["stance_r"] > 0.5) & (rec["stance_l"] > 0.5)
    assert both[i_ls] and not both[i_rt]


def test_forces_are_clamped_at_700_n():
    g = G.init_gait_state()
    G.force_filter(g, -900.0, 1000.0, 10.0, 0.0)
    assert g[G.G_F_INST] == 700.0 and g[G.G_F_INST + 1] == 700.0 and g[G.G_F_INST + 2] == 10.0
    assert g[G.G_F_MEAN] == pytest.approx(14.0)


# ------------------------------------------------------------------------------------------------- internal model
def test_internal_model_mass_is_28_004_kg():
    assert G.internal_model_mass() == pytest.approx(28.004, abs=5e-4)
    assert KIN[G.KIN_TOTAL_MASS] == pytest.approx(G.internal_model_mass())


def test_lumped_segments_match_the_pack_table():
    p = G.segment_mass_properties()
    for seg, (m, cx, cz) in {"thigh_r": (3.617306, 0.000740, -0.100464), "shank_l": (2.139739, 0.001922, -0.125144),
                             "upperarm_r": (2.390890, 0.002092, -0.045280)}.items():
        assert p[seg] == pytest.approx((m, cx, cz), abs=1e-6)                # docs/model.md#bodies-and-masses (x, z)
    mw, xw, zw = p["waist"]
    mt, xt, zt = p["torso"]
    seg = next(s for s in G.KIN_SEGMENTS if s.name == "torso")
    m = mw + mt
    trunk = (m, (mw * xw + mt * (xt + seg.origin_x)) / m, (mw * zw + mt * (zt + seg.origin_z)) / m)
    assert trunk == pytest.approx((9.462459, -0.012848, 0.219261), abs=1e-6)


def _home_com_independent():
    """COM of the internal model in the home pose from the body table alone (sum over bodies of segment origin +
    body offset + COM)."""
    origin = {}
    for s in G.KIN_SEGMENTS:
        ox, oz = (0.0, 0.0) if s.parent is None else origin[s.parent]
        origin[s.name] = (ox + s.origin_x, oz + s.origin_z)
    m = sum(b.mass for b in G.KIN_BODIES)
    x = sum(b.mass * (origin[b.segment][0] + b.x0 + b.com_x) for b in G.KIN_BODIES) / m
    z = sum(b.mass * (origin[b.segment][1] + b.z0 + b.com_z) for b in G.KIN_BODIES) / m
    return x, z


@settings(max_examples=50, deadline=None)
@given(st.floats(-1.0, 1.0))
def test_waist_pitch_rotates_the_whole_model_rigidly(phi):
    x0, z0 = _home_com_independent()
    xc, zc, xsr, xsl, pr, pl = _kinematics(np.zeros(10), phi)
    assert xc == pytest.approx(x0 * math.cos(phi) + z0 * math.sin(phi), abs=1e-12)
    assert zc == pytest.approx(-x0 * math.sin(phi) + z0 * math.cos(phi), abs=1e-12)
    assert xsr == pytest.approx(-0.5268 * math.sin(phi), abs=1e-12)    # hip axis → sole = 0.5268 m
    assert pr == pl == pytest.approx(phi)


@settings(max_examples=50, deadline=None)
@given(st.floats(-0.5, 0.5), st.floats(-1.2, 0.5), st.floats(0.0, 1.5), st.floats(-0.5, 0.5))
def test_foot_pitch_and_sole_position_follow_the_leg_chain(theta, qh, qk, qa):
    q = np.zeros(10)
    q[L.J_HIP_L], q[L.J_KNEE_L], q[L.J_ANKLE_L] = qh, qk, qa
    _, _, _, xsl, _, pl = _kinematics(q, theta)
    assert pl == pytest.approx(theta + qh + qk + qa, abs=1e-12)
    x_ankle = -0.2258 * math.sin(theta + qh) - 0.201 * math.sin(theta + qh + qk)
    assert xsl == pytest.approx(x_ankle - 0.1 * math.sin(pl), abs=1e-12)


def test_d_tilde_is_positive_when_the_com_is_ahead_of_the_foot():
    q = np.zeros(10)
    q[L.J_HIP_R] = 0.4            # right leg extended backward → its foot behind the COM
    xc, _, xsr, _, _, _ = _kinematics(q, 0.0)
    assert (xc - xsr) / G.GAIT.leg_length > 0.3


def _kinematics_direct(q: np.ndarray, waist_pitch: float, waistsag: float):
    """Plain restatement with cos/sin of each segment's accumulated pitch (no angle addition)."""
    seg = {}
    mx = mz = 0.0
    props = G.segment_mass_properties()
    for s_ in G.KIN_SEGMENTS:
        ang = {"waist_pitch": waist_pitch, "waistsag": waistsag}.get(s_.joint)
        ang = q[L.JOINT_NAMES.index(s_.joint)] if ang is None else ang
        if s_.parent is None:
            pitch, ox, oz = ang, s_.origin_x, s_.origin_z
        else:
            pp, px, pz = seg[s_.parent]
            ox = px + s_.origin_x * math.cos(pp) + s_.origin_z * math.sin(pp)
            oz = pz - s_.origin_x * math.sin(pp) + s_.origin_z * math.cos(pp)
            pitch = pp + ang
        seg[s_.name] = (pitch, ox, oz)
        m, cx, cz = props[s_.name]
        mx += m * (ox + cx * math.cos(pitch) + cz * math.sin(pitch))
        mz += m * (oz - cx * math.sin(pitch) + cz * math.cos(pitch))
    mtot = G.internal_model_mass()
    sole = [seg[f][1] - G.GAIT.sole_depth * math.sin(seg[f][0]) for f in ("foot_r", "foot_l")]
    return mx / mtot, mz / mtot, sole[0], sole[1], seg["foot_r"][0], seg["foot_l"][0]


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-2.0, 2.0), min_size=12, max_size=12))
def test_angle_addition_kinematics_equals_cos_sin_of_the_accumulated_pitch(angles):
    q = np.array(angles[:10])
    got = _kinematics(q, angles[10], angles[11])
    want = _kinematics_direct(q, angles[10], angles[11])
    np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-14)     # lengths in m, pitches in rad
    assert got[4:] == want[4:]                                       # the pitches themselves are the same sums
