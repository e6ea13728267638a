"""Neural delay lines: exact lag of each class, zero start, and the lags seen through the controller."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coman_run_env.control import delays as D


@pytest.mark.parametrize(("cls", "lag"), [(D.DELAY_L, 9), (D.DELAY_M, 4), (D.DELAY_S, 2)])
def test_sensor_signal_lag_is_buffer_length_minus_one(cls, lag):
    bank = D.DelayBank(cls)
    impulse_at = 5
    out = [bank.step(1.0 if k == impulse_at else 0.0)[0] for k in range(30)]
    assert int(np.argmax(out)) == impulse_at + lag
    assert sum(out) == 1.0
    assert D.effective_lag_ticks(cls) == lag


@pytest.mark.parametrize(("cls", "lag"), [(D.DELAY_L, 10), (D.DELAY_M, 5), (D.DELAY_S, 3)])
def test_muscle_internal_signals_lag_one_tick_more(cls, lag):
    assert D.effective_lag_ticks(cls, from_previous_tick=True) == lag


def test_buffers_start_at_zero():
    bank = D.DelayBank(D.DELAY_L)
    out = [bank.step(7.0)[0] for _ in range(12)]
    assert out[:9] == [0.0] * 9
    assert out[9:] == [7.0] * 3


def test_the_read_is_the_oldest_sample_within_the_nominal_delay():
    """Oldest of N samples with stamp ≥ t − δ: N samples cover (N − 1) ms ≤ δ for all three classes."""
    for cls in D.DELAY_CLASSES:
        assert (cls.buffer_len - 1) * 1e-3 <= cls.nominal_s + 1e-12


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-10, 10), min_size=1, max_size=60), st.sampled_from(D.DELAY_CLASSES))
def test_delay_line_is_a_pure_shift(xs, cls):
    bank = D.DelayBank(cls, n_signals=2)
    lag = cls.buffer_len - 1
    for k, x in enumerate(xs):
        y = bank.step(np.array([x, -x]))
        want = xs[k - lag] if k >= lag else 0.0
        assert y[0] == want and y[1] == -want


def test_signal_assignment_matches_the_pack():
    assert set(D.L_SIGNALS) == {"lce_TA_r", "lce_TA_l", "F_SOL_r", "F_SOL_l", "F_GAS_r", "F_GAS_l"}
    assert "q_knee_r" in D.M_SIGNALS and "F_VAS_l" in D.M_SIGNALS
    assert {"torso_pitch", "torso_rate", "F_HAM_r", "F_GLU_l", "q_hip_l"} <= set(D.S_SIGNALS)
