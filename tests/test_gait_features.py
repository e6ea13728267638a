"""Online Fig. 5 gait analysis (docs/fitness.md#gait-features) on synthetic 1 kHz traces with known gait features."""

from __future__ import annotations

import numpy as np
import pytest

from coman_run_env import layout as L
from coman_run_env.task import fitness as F
from coman_run_env.task import fitness_accumulators as FA
from coman_run_env.task import gait_features as gf
from coman_run_env.task import metabolics as met

DT = 0.001
V = 1.4                 # waist speed [m/s]
PERIOD_TICKS = 500      # stride period 0.5 s → 2 Hz
STANCE_TICKS = 170      # ground contact of each foot per stride [ticks]
R_OFFSET, L_OFFSET = 250, 0     # right feet land at 0.25 + 0.5 n s, left feet at 0.5 n s


def periodic_run(n_ticks: int, metrics: F.EpisodeMetrics, toe_share: float = 0.3) -> None:
    """A running gait: each foot is loaded with 300 N (split sole/toe) for 170 ticks every 500 ticks; the sole point
    stays where it landed during stance and moves linearly to the next landing point during swing; all leg muscles
    at S = A = 1, l_ce = l_opt, v_ce = 0."""
    s = np.zeros(L.N_SENSORS)
    c = np.zeros(L.N_COUT)
    c[L.C_STIM:L.C_STIM + 16] = 1.0
    c[L.C_ACT:L.C_ACT + 16] = 1.0
    c[L.C_LCE:L.C_LCE + L.N_MUSCLES] = met.SAGITTAL_L_OPT
    s[L.S_WAIST_Z] = 0.55
    for k in range(1, n_ticks + 1):
        t = k * DT
        s[L.S_T] = t
        s[L.S_WAIST_X] = V * t
        for offset, i_sole, i_toe, i_x in (
            (R_OFFSET, L.S_F_SOLE_R, L.S_F_TOE_R, L.S_SOLE_X_R),
            (L_OFFSET, L.S_F_SOLE_L, L.S_F_TOE_L, L.S_SOLE_X_L),
        ):
            phase = (k - offset) % PERIOD_TICKS
            landing = (k - phase) * DT                       # time of this cycle's landing [s]
            loaded = phase < STANCE_TICKS
            s[i_sole] = 300.0 * (1 - toe_share) if loaded else 0.0
            s[i_toe] = 300.0 * toe_share if loaded else 0.0
            p_now = V * landing + 0.05
            if loaded:
                s[i_x] = p_now
            else:
                frac = (phase - STANCE_TICKS) / (PERIOD_TICKS - STANCE_TICKS)
                s[i_x] = p_now + frac * V * PERIOD_TICKS * DT
        metrics.update(s, c, V)


@pytest.fixture(scope="module")
def run30() -> F.EpisodeMetrics:
    m = F.EpisodeMetrics(t_final=30.0)
    periodic_run(30000, m)
    return m


def test_stride_frequency_and_length_of_a_periodic_gait(run30):
    f = run30.features()
    assert f["stride_frequency"] == pytest.approx(2.0, rel=1e-9)
    assert f["stride_period"] == pytest.approx(0.5, rel=1e-9)
    assert f["stride_length"] == pytest.approx(V * 0.5, rel=1e-9)
    # strikes with 9 < t < 29: right at 9.25 … 28.75 (40), left at 9.5 … 28.5 (39)
    assert f["n_strides"] == 79


def test_flight_ratio_counts_analysis_flight_between_right_strikes(run30):
    # Analysis stance = 170 loaded ticks + 2 ticks until "F_z ≤ 0 and ≥ 2.5 ms since F_z ≥ 5 N" (take-off at the 3rd
    # unloaded tick) = 172 ticks per foot; flight per 500-tick stride = 500 − 2·172 = 156 ticks → 0.312.
    f = run30.features()
    assert f["flight_ratio"] == pytest.approx(0.312, rel=1e-9)
    assert f["double_support_ratio"] == 0.0
    assert f["n_flight_samples"] == 40


def test_speed_between_10_and_30_m(run30):
    assert run30.features()["speed"] == pytest.approx(V, rel=1e-9)


def test_energy_per_distance_uses_the_16_leg_muscles_between_9_and_29_s(run30):
    # S = A = 1, l~ = 1, v = 0: per muscle m·(40λ + 133(1−λ) + 74λ + 111(1−λ) + 0.0225) = m·(244 − 130λ + 0.0225) W
    m = met.SAGITTAL_M_MTU[:16]
    lam = met.SAGITTAL_SLOW_FRACTION[:16]
    power = float(np.sum(m * (244.0 - 130.0 * lam + 0.0225)))
    expected = power * 20.0 / (V * 20.0) / 28.3574
    assert run30.features()["energy_per_kg_m"] == pytest.approx(expected, rel=1e-9)


def test_features_complete_only_when_the_window_is_reached(run30):
    assert run30.features()["window_complete"] == 1.0
    short = F.EpisodeMetrics(t_final=30.0)
    periodic_run(15000, short)
    assert short.features()["window_complete"] == 0.0
    assert np.isnan(short.features()["speed"])          # never reached x = 30 m


def test_short_run_reports_features_with_a_custom_window():
    m = F.EpisodeMetrics(t_final=20.0, feature_window=(4.0, 19.0))
    periodic_run(20000, m)
    f = m.features()
    assert f["stride_frequency"] == pytest.approx(2.0, rel=1e-9)
    assert f["flight_ratio"] == pytest.approx(0.312, rel=1e-9)
    assert f["speed"] == pytest.approx(V, rel=1e-9)      # measured over 4 → 19 s
    assert f["window_complete"] == 1.0


def test_features_are_nan_before_any_stride():
    f = F.EpisodeMetrics().features()
    for key in ("speed", "stride_frequency", "stride_length", "flight_ratio", "energy_per_kg_m"):
        assert np.isnan(f[key])


# --- contact rules -------------------------------------------------------------------------------------------------
def _leg_state(m: F.EpisodeMetrics, leg: int, field: int) -> float:
    return float(m.ms[FA.MS_GF + gf.GF_MS_LEG + leg * gf.GF_LEG_STRIDE + field])


def _feed(m: F.EpisodeMetrics, k0: int, forces: list[float], pitch_parts=(0.0, 0.0, 0.0, 0.0)) -> list[float]:
    """Feed right-leg sole forces for ticks k0, k0+1, ...; return the right stance flag after each tick."""
    s = np.zeros(L.N_SENSORS)
    c = np.zeros(L.N_COUT)
    s[L.S_WAIST_PITCH] = pitch_parts[0]
    s[L.S_Q + L.J_HIP_R:L.S_Q + L.J_HIP_R + 3] = pitch_parts[1:]
    out = []
    for i, f in enumerate(forces):
        s[L.S_T] = (k0 + i) * DT
        s[L.S_F_SOLE_R] = f
        m.update(s, c, 1.5)
        out.append(_leg_state(m, 0, gf.GF_LEG_STANCE))
    return out


def _in_swing(k_end: int = 200) -> F.EpisodeMetrics:
    m = F.EpisodeMetrics()
    _feed(m, 1, [0.0] * k_end)                             # take-off at t = 0.05 s (initially in stance)
    assert _leg_state(m, 0, gf.GF_LEG_T_TAKEOFF) == pytest.approx(0.05)
    return m


def test_take_off_waits_2_5_ms_after_the_force_was_last_above_5_newtons():
    m = _in_swing()
    _feed(m, 201, [300.0] * 100)
    states = _feed(m, 301, [0.0] * 5)
    assert states == [1.0, 1.0, 0.0, 0.0, 0.0]          # last ≥ 5 N at 0.300 s → take-off at 0.303 s


def test_take_off_immediate_when_small_forces_already_lasted_2_5_ms():
    m = _in_swing()
    _feed(m, 201, [300.0] * 100 + [3.0] * 10)           # 3 N: neither ≥ 5 N nor ≤ 0 N
    assert _leg_state(m, 0, gf.GF_LEG_STANCE) == 1.0
    assert _feed(m, 311, [0.0]) == [0.0]


def test_strike_needs_0_1_s_since_take_off():
    m = _in_swing(80)                                    # take-off at 0.05 s
    states = _feed(m, 81, [50.0] * 80)                  # 0.081 … 0.160 s
    assert states.index(1.0) == 150 - 81                # first tick with t − 0.05 ≥ 0.1 s is 0.150 s


def test_strike_uses_signed_foot_pitch():
    m = _in_swing()
    assert _feed(m, 201, [50.0], pitch_parts=(0.2, 0.3, 0.1, 0.1)) == [0.0]   # +0.7 rad: toes down, rejected
    assert _feed(m, 202, [50.0], pitch_parts=(-0.3, -0.2, -0.2, -0.1)) == [1.0]  # −0.8 rad: toes up, accepted


def test_toe_force_counts_towards_contact():
    m = F.EpisodeMetrics(t_final=30.0)
    periodic_run(12000, m, toe_share=1.0)               # all the load on the toe plates
    assert m.features()["n_strikes_r"] == 24
