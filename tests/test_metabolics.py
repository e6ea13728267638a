"""Bhargava 2004 energy rate (docs/fitness.md#metabolic-energy) and the 50-muscle energy table
(docs/controller.md#muscle-geometry)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coman_run_env import layout
from coman_run_env.task import metabolics as met

SOL = (0.24, 0.81)      # m_mtu [kg], λ of SOL (docs/controller.md#leg-muscles)


def test_length_factor_follows_the_four_pieces():
    assert met.length_factor_g(0.2) == 0.5
    assert met.length_factor_g(0.5) == 0.5
    assert met.length_factor_g(0.8) == pytest.approx(0.8)
    assert met.length_factor_g(1.0) == pytest.approx(1.0)
    assert met.length_factor_g(1.25) == pytest.approx(0.5)      # −2·1.25 + 3
    assert met.length_factor_g(1.5) == pytest.approx(0.0)
    assert met.length_factor_g(2.0) == 0.0


def test_activation_heat_matches_hand_value():
    # S = 0.5: sin(π/4) = 0.7071068, 1 − cos(π/4) = 0.2928932
    # 0.24·(40·0.81·0.7071068 + 133·0.19·0.2928932) = 0.24·(22.910260 + 7.401411) = 7.274801 W
    assert met.activation_heat_rate(*SOL, 0.5) == pytest.approx(7.274801, rel=1e-6)
    # S = 1: 0.24·(40·0.81 + 133·0.19) = 0.24·57.67 = 13.8408 W
    assert met.activation_heat_rate(*SOL, 1.0) == pytest.approx(13.8408, rel=1e-9)


def test_maintenance_heat_uses_activation_and_length_factor():
    # A = 1, l~ = 1.2 → g = 0.6: 0.24·0.6·(74·0.81 + 111·0.19) = 0.144·(59.94 + 21.09) = 11.66832 W
    assert met.maintenance_heat_rate(*SOL, 1.0, 1.2) == pytest.approx(11.66832, rel=1e-9)
    # A = 0 → no maintenance heat
    assert met.maintenance_heat_rate(*SOL, 0.0, 1.0) == 0.0


def test_shortening_heat_only_while_shortening():
    assert met.shortening_heat_rate(100.0, -0.2) == pytest.approx(5.0)     # 0.25·100·0.2
    assert met.shortening_heat_rate(100.0, 0.2) == 0.0
    assert met.shortening_heat_rate(100.0, 0.0) == 0.0


def test_mechanical_work_gives_no_credit_for_negative_work():
    assert met.mechanical_work_rate(100.0, -0.2) == pytest.approx(20.0)
    assert met.mechanical_work_rate(100.0, 0.3) == 0.0


def test_basal_rate_is_per_muscle_mass():
    assert met.basal_rate(0.24) == pytest.approx(0.0054)


def test_total_rate_is_the_sum_of_the_five_terms():
    # SOL, S = 1, A = 1, l_ce = 1.2·l_opt, v_ce = −0.2 m/s, F_m = 100 N, F_ce = 80 N:
    # 13.8408 + 11.66832 + 5.0 + 0.0054 + 16.0 = 46.51452 W
    rate = met.muscle_energy_rate(0.24, 0.81, 0.017, 1.0, 1.0, 1.2 * 0.017, -0.2, 100.0, 80.0)
    assert rate == pytest.approx(46.51452, rel=1e-9)


def test_sagittal_table_follows_layout_muscle_order():
    names = tuple(r.name for r in met.SAGITTAL_ENERGY_TABLE)
    assert names == layout.MUSCLE_NAMES
    sol_r = met.SAGITTAL_ENERGY_TABLE[layout.M_LEG_R + layout.SOL]
    assert (sol_r.m_mtu_kg, sol_r.slow_fraction, sol_r.l_opt_m) == (0.24, 0.81, 0.017)
    eet_l = met.SAGITTAL_ENERGY_TABLE[layout.M_ARM_L + layout.EET]
    assert (eet_l.m_mtu_kg, eet_l.slow_fraction, eet_l.l_opt_m) == (0.24, 0.32, 0.053)
    # Σ m: 2·(0.24+0.07+0.11+0.72+0.45+0.25+0.33+0.14) + 2·(0.23+0.11+0.19+0.24) = 4.62 + 1.54 kg
    assert met.SAGITTAL_M_MTU.sum() == pytest.approx(6.16)
    assert met.SAGITTAL_M_MTU[: met.N_LEG_SAGITTAL].sum() == pytest.approx(4.62)


def test_held_table_has_the_26_energy_only_muscles():
    names = [r.name for r in met.HELD_ENERGY_TABLE]
    assert len(names) == met.N_HELD_MUSCLES == len(set(names))
    for side in ("_r", "_l"):
        for base in ("HAB", "HAD", "HER", "HIR", "EVE", "INV", "SAB", "SAD", "SER", "SIR"):
            assert base + side in names
    for base in ("BFL", "BET", "BTR", "BTL", "BRR", "BRL"):
        assert base in names
    # 24 sagittal + 26 held = the original's 50 muscles (docs/fitness.md#metabolic-energy)
    assert len(met.SAGITTAL_ENERGY_TABLE) + len(names) == 50


def test_held_muscles_rate_matches_closed_form():
    # At S = A = 0.01, l~ = 1 (g = 1), v = 0: m·[(40+74)·λ·sin(0.005π) + (133+111)·(1−λ)·(1−cos(0.005π)) + 0.0225]
    s, c = math.sin(0.005 * math.pi), 1.0 - math.cos(0.005 * math.pi)
    m = np.array([r.m_mtu_kg for r in met.HELD_ENERGY_TABLE])
    lam = np.array([r.slow_fraction for r in met.HELD_ENERGY_TABLE])
    expected = 114.0 * s * np.sum(m * lam) + 244.0 * c * np.sum(m * (1 - lam)) + 0.0225 * m.sum()
    assert met.HELD_MUSCLES_RATE_W == pytest.approx(expected, rel=1e-12)
    assert m.sum() == pytest.approx(6.094)


def test_sagittal_rates_read_the_controller_output_blocks():
    cout = np.zeros(layout.N_COUT)
    i = layout.M_LEG_L + layout.VAS
    cout[layout.C_STIM + i] = 0.7
    cout[layout.C_ACT + i] = 0.6
    cout[layout.C_LCE + i] = 0.9 * 0.034
    cout[layout.C_VCE + i] = -0.05
    cout[layout.C_FM + i] = 900.0
    cout[layout.C_FCE + i] = 850.0
    out = np.zeros(layout.N_MUSCLES)
    met.sagittal_energy_rates(met.SAGITTAL_M_MTU, met.SAGITTAL_SLOW_FRACTION, met.SAGITTAL_L_OPT, cout, out)
    assert out[i] == pytest.approx(met.muscle_energy_rate(0.72, 0.50, 0.034, 0.7, 0.6, 0.9 * 0.034, -0.05, 900, 850))
    others = np.delete(out, i)
    assert np.allclose(others, 0.0225 * np.delete(met.SAGITTAL_M_MTU, i))  # S = A = 0, v = 0: basal only


unit = st.floats(0.01, 1.0)


@settings(max_examples=200, deadline=None)
@given(unit, unit, st.floats(0.0, 3.0), st.floats(-5.0, 5.0), st.floats(0.0, 5000.0), st.floats(0.0, 5000.0),
       st.floats(0.01, 1.0), st.floats(0.0, 1.0))
def test_total_rate_is_never_below_basal(stim, act, l_tilde, v_ce, f_m, f_ce, m, lam):
    rate = met.muscle_energy_rate(m, lam, 0.05, stim, act, l_tilde * 0.05, v_ce, f_m, f_ce)
    assert rate >= met.basal_rate(m) - 1e-12


@settings(max_examples=200, deadline=None)
@given(unit, unit, st.floats(0.01, 1.0), st.floats(0.0, 1.0))
def test_activation_heat_is_monotone_in_stimulation(s1, s2, m, lam):
    lo, hi = min(s1, s2), max(s1, s2)
    assert met.activation_heat_rate(m, lam, lo) <= met.activation_heat_rate(m, lam, hi) + 1e-12


@settings(max_examples=200, deadline=None)
@given(unit, unit, st.floats(0.0, 3.0), st.floats(0.01, 1.0), st.floats(0.0, 1.0))
def test_maintenance_heat_is_monotone_in_activation(a1, a2, l_tilde, m, lam):
    lo, hi = min(a1, a2), max(a1, a2)
    assert met.maintenance_heat_rate(m, lam, lo, l_tilde) <= met.maintenance_heat_rate(m, lam, hi, l_tilde) + 1e-12


@settings(max_examples=200, deadline=None)
@given(st.floats(0.0, 3.0))
def test_length_factor_is_bounded_and_continuous(x):
    g = met.length_factor_g(x)
    assert 0.0 <= g <= 1.0
    assert abs(met.length_factor_g(x + 1e-7) - g) <= 3e-7


@settings(max_examples=100, deadline=None)
@given(st.floats(0.0, 5000.0), st.floats(-5.0, 5.0))
def test_work_and_shortening_terms_vanish_unless_shortening(force, v_ce):
    if v_ce >= 0:
        assert met.shortening_heat_rate(force, v_ce) == 0.0
        assert met.mechanical_work_rate(force, v_ce) == 0.0
    else:
        assert met.mechanical_work_rate(force, v_ce) == pytest.approx(4.0 * met.shortening_heat_rate(force, v_ce))
