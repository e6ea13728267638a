"""Stimulation rules: distal reflexes by contact state, CPG-driven hip muscles, torso PD signs, arms, clamps, noise."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coman_run_env import layout as L
from coman_run_env.control import reflexes as R
from coman_run_env.params import ControllerParams

P = ControllerParams.paper()
RP = np.array([P[n] for n in R.REFLEX_PARAM_NAMES])
LAWS = P.speed_laws(1.5)
EFF = P.effective_constants()
TH_REF, PHI_H, K_PHI = EFF["theta_ref"], EFF["phi_h_ref"], EFF["k_phi_k"]
LAW = dict(zip(L.SPEED_LAW_NAMES, LAWS, strict=True))


def stims(stance=False, swing_init=False, stance_prep=False, f_sol=0.0, f_gas=0.0, f_vas=0.0, f_ham=0.0, f_glu=0.0,
          l_ta=0.0, qk=0.0, dqk=0.0, qh=0.0, dqh=0.0, th=0.0, om=0.0, y=(0.0, 0.0, 0.0, 0.0, 0.0)):
    out = np.zeros(24)
    R.leg_stimulations(RP, LAWS, (TH_REF, PHI_H, K_PHI), (stance, swing_init, stance_prep),
                       (f_sol, f_gas, f_vas, f_ham, f_glu, l_ta, qk, dqk, qh, dqh, th, om), tuple(y), out, L.M_LEG_L)
    return dict(zip(L.LEG_MUSCLES, out[L.M_LEG_L:L.M_LEG_L + 8], strict=True))


def clamp(s):
    return min(max(s, 0.01), 1.0)


def test_reflex_parameter_names_are_the_reflex_group():
    assert set(R.REFLEX_PARAM_NAMES) == set(P.names("reflex"))


def test_stance_distal_rules():
    s = stims(stance=True, f_sol=0.05, f_gas=0.02, f_vas=0.03, l_ta=0.9, qk=0.3, dqk=0.5)
    assert s["SOL"] == pytest.approx(clamp(P["S0_SOL_st"] + LAW["G_SOL"] * 0.05))
    assert s["TA"] == pytest.approx(clamp(P["S0_TA_st"] - LAW["G_ST"] * 0.05
                                          + max(P["G_TA_st"] * (0.9 - P["l_off_TA_st"]), 0)))
    assert s["GAS"] == pytest.approx(clamp(P["S0_GAS_st"] + LAW["G_GAS"] * 0.02))
    assert s["VAS"] == pytest.approx(clamp(P["S0_VAS_st"] + LAW["G_VAS"] * 0.03))
    assert s["RF"] == pytest.approx(P["S0_RF_st"])


def test_stance_vas_is_reduced_when_the_knee_is_nearly_straight_and_extending():
    base = P["S0_VAS_st"]
    s = stims(stance=True, qk=0.0, dqk=-0.1)
    assert s["VAS"] == pytest.approx(clamp(base + K_PHI * (0.0 - P["phi_k_th_st"])))
    assert stims(stance=True, qk=0.0, dqk=0.1)["VAS"] == pytest.approx(base)       # flexing: no reduction
    assert stims(stance=True, qk=0.3, dqk=-0.1)["VAS"] == pytest.approx(base)      # bent knee: no reduction


def test_swing_initiation_transfers_vas_to_rf():
    s = stims(stance=True, swing_init=True)
    assert s["VAS"] == pytest.approx(clamp(clamp(P["S0_VAS_st"]) - P["si_VAS"]))
    assert s["RF"] == pytest.approx(clamp(P["S0_RF_st"] + P["si_RF"]))


def test_swing_distal_rules_and_stance_preparation():
    s = stims(l_ta=0.9, qk=1.0, dqk=-2.0)
    assert s["SOL"] == P["S0_SOL_sw"] and s["GAS"] == P["S0_GAS_sw"] and s["RF"] == P["S0_RF_sw"]
    assert s["TA"] == pytest.approx(clamp(P["S0_TA_sw"] + P["G_TA_sw"] * (0.9 - P["l_off_TA_sw"])))
    assert s["VAS"] == P["S0_VAS_sw"]
    sp = stims(stance_prep=True, qk=1.0, dqk=-2.0)
    want = P["S0_VAS_sw"] + max(P["k_p_sp_VAS"] * (1.0 - P["phi_k_th_sw"]) + P["k_d_sp_VAS"] * -2.0, 0.0)
    assert sp["VAS"] == pytest.approx(clamp(want))


def test_stance_torso_pd_recruits_extensors_when_leaning_forward():
    fwd = stims(th=TH_REF + 0.05, y=(0.2, 0, 0, 0, 0))
    assert fwd["GLU"] == pytest.approx(clamp(P["S0_GLU_st"] + P["k_p_GLU"] * 0.05))
    assert fwd["HAM"] == pytest.approx(clamp(P["S0_HAM_st"] + P["k_p_HAM"] * 0.05))
    assert fwd["HFL"] == pytest.approx(P["S0_HFL_st"])
    back = stims(th=TH_REF - 0.05, om=-0.1, y=(0.2, 0, 0, 0, 0))
    assert back["HFL"] == pytest.approx(clamp(P["S0_HFL_st"] + P["k_p_HFL"] * 0.05 + P["k_d_HFL"] * 0.1))
    assert back["GLU"] == pytest.approx(P["S0_GLU_st"]) and back["HAM"] == pytest.approx(P["S0_HAM_st"])


def test_first_tick_hip_stimulations_of_the_reference():
    """docs/results.md#the-originals-published-results: delayed pitch 0 → right HFL = S0_HFL,st + K_HFL θ_ref =
    0.5239."""
    assert stims(y=(1e-3 / P["K_tau"], 0, 0, 0, 0))["HFL"] == pytest.approx(0.5239, abs=5e-5)
    # left leg, N5 firing: HFL = k_HFL,2 y5, GLU/HAM by force feedback (zero delayed force)
    s = stims(y=(0.0, 0.0, 1e-3 / P["K_tau"], 0.0, 0.0))
    assert s["HFL"] == pytest.approx(0.1798, abs=5e-5)
    assert s["GLU"] == pytest.approx(0.0187, abs=5e-5) and s["HAM"] == pytest.approx(0.0889, abs=5e-5)


def test_cpg_swing_phases():
    s = stims(f_glu=0.5, f_ham=0.5, y=(0, 0.01, 0.02, 0, 0))         # y_sw1 > 0: GLU, HAM silent
    assert s["HFL"] == pytest.approx(LAW["k_HFL1"] * 0.01 + LAW["k_HFL2"] * 0.02)
    assert s["GLU"] == 0.01 and s["HAM"] == 0.01
    s = stims(f_glu=0.5, f_ham=0.2, y=(0, 0, 0.05, 0, 0))            # only y_sw2: force feedback
    assert s["GLU"] == pytest.approx(clamp(P["S0_GLU_sw"] + P["G_GLU"] * 0.5))
    assert s["HAM"] == pytest.approx(clamp(P["S0_HAM_sw"] + P["G_HAM"] * 0.2))


def test_stance_preparation_hip_pd_and_cpg_ham():
    s = stims(qh=PHI_H + 0.1, dqh=0.0, y=(0, 0, 0, 0.3, 0.05))       # leg behind the target → HFL
    assert s["HFL"] == pytest.approx(clamp(P["S0_HFL_sw"] + P["k_p_sp_HFL"] * 0.1))
    assert s["GLU"] == pytest.approx(P["S0_GLU_sw"])
    assert s["HAM"] == pytest.approx(clamp(LAW["k_HAM"] * 0.05))
    s = stims(qh=PHI_H - 0.1, dqh=0.0, y=(0, 0, 0, 0.3, 0.0))        # leg ahead of the target → GLU
    assert s["GLU"] == pytest.approx(clamp(P["S0_GLU_sw"] + P["k_p_sp_GLU"] * 0.1))
    assert s["HFL"] == pytest.approx(P["S0_HFL_sw"])


def test_priority_order_and_silent_default():
    s = stims(th=TH_REF, y=(0.1, 0.1, 0.1, 0.1, 0.1))                # stance phase wins
    assert s["HFL"] == pytest.approx(P["S0_HFL_st"])
    s = stims(y=(0, 0, 0, 0, 0))
    assert s["HFL"] == s["GLU"] == s["HAM"] == 0.01


@settings(max_examples=200, deadline=None)
@given(st.booleans(), st.booleans(), st.booleans(), st.lists(st.floats(-3, 3), min_size=12, max_size=12),
       st.lists(st.floats(0, 1), min_size=5, max_size=5))
def test_all_stimulations_are_clamped(stance, si, sp, vals, y):
    s = stims(stance, si, sp, *vals, y=tuple(y))
    assert all(0.01 <= v <= 1.0 for v in s.values())


def test_arm_rules():
    out = np.zeros(24)
    q_hr, q_hl = -0.7, 0.1
    ref_r = 0.3 * (q_hl - q_hr) - 0.3
    R.arm_stimulations(q_hr, q_hl, ref_r - 0.1, -0.25 + 0.05, ref_r, -0.25 - 0.1, out)
    r, lft = out[L.M_ARM_R:L.M_ARM_R + 4], out[L.M_ARM_L:L.M_ARM_L + 4]
    assert r[L.SET] == pytest.approx(0.5) and r[L.SFL] == 0.01              # Δ_sh = +0.1 → SET = 5·0.1
    assert r[L.EFL] == pytest.approx(0.25) and r[L.EET] == 0.01             # Δ_elb = −0.05 → EFL
    ref_l = 0.3 * (q_hr - q_hl) - 0.3
    d = ref_l - ref_r
    assert lft[L.SFL] == pytest.approx(clamp(5 * max(-d, 0))) and lft[L.SET] == pytest.approx(clamp(5 * max(d, 0)))
    assert lft[L.EET] == pytest.approx(0.5)


def test_noise_is_multiplicative_then_clamped():
    s = np.full(24, 0.5)
    s[0] = 0.01
    s[1] = 0.99
    n = np.full(24, 0.05)
    n[0] = -0.05
    R.apply_noise(s, n)
    assert s[2] == pytest.approx(0.525) and s[0] == 0.01 and s[1] == 1.0
