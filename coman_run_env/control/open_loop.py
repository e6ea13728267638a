"""Open-loop controller runs on a synthetic sensor trace, for tests and benchmarks of the controller alone.

:func:`synthetic_sensor_trace` is a deterministic "running-like" sensor history (periodic joint motion and
alternating foot forces, so that strikes, take-offs, all CPG phases and the speed-law switch are exercised);
:func:`run_trace` ticks a controller over it in compiled code, without the body. Units and sign conventions are the
sensors' (coman_run_env.layout, docs/model.md#conventions).
"""

from __future__ import annotations

import math

import numpy as np

from coman_run_env.compiled import kernel

from .. import layout as L
from .controller import controller_tick

STRIDE_HZ = 2.0
"""Stride frequency of the synthetic trace [Hz]."""


def synthetic_sensor_trace(n_ticks: int, stride_hz: float = STRIDE_HZ) -> np.ndarray:
    """float64[n_ticks, layout.N_SENSORS]: a deterministic open-loop "running-like" sensor trace at t = 1, 2, ... ms.

    Legs swing in anti-phase (hip ±0.45 rad about −0.25, knee 0.25 ± 0.25 rad, ankle ±0.2 rad), the waist pitches
    around 0.1 rad, the arms follow the paper's shoulder rule, and each sole carries 400 N for 40 % of the stride
    (the toe 150 N at the end of it), the left half a stride after the right.
    """
    out = np.zeros((n_ticks, L.N_SENSORS))
    t = np.arange(1, n_ticks + 1) * 1e-3
    w = 2 * math.pi * stride_hz
    for side, ph in ((0, 0.0), (1, math.pi)):
        j0 = 3 * side
        hip = -0.25 + 0.45 * np.sin(w * t + ph)
        knee = 0.25 + 0.25 * np.sin(w * t + ph - 1.2)
        ankle = 0.2 * np.sin(w * t + ph + 0.5)
        dhip = 0.45 * w * np.cos(w * t + ph)
        dknee = 0.25 * w * np.cos(w * t + ph - 1.2)
        dankle = 0.2 * w * np.cos(w * t + ph + 0.5)
        out[:, L.S_Q + j0: L.S_Q + j0 + 3] = np.stack([hip, knee, ankle], 1)
        out[:, L.S_DQ + j0: L.S_DQ + j0 + 3] = np.stack([dhip, dknee, dankle], 1)
        phase = (t * stride_hz + 0.45 - 0.5 * side) % 1.0
        sole = np.where(phase < 0.4, 400.0, 0.0)
        toe = np.where((phase > 0.3) & (phase < 0.42), 150.0, 0.0)
        out[:, L.S_F_SOLE_R + 2 * side] = sole
        out[:, L.S_F_TOE_R + 2 * side] = toe
    hip_r, hip_l = out[:, L.S_Q + L.J_HIP_R], out[:, L.S_Q + L.J_HIP_L]
    out[:, L.S_Q + L.J_SH_R] = 0.3 * (hip_l - hip_r) - 0.3
    out[:, L.S_Q + L.J_SH_L] = 0.3 * (hip_r - hip_l) - 0.3
    out[:, L.S_Q + L.J_ELB_R] = -0.25 + 0.05 * np.sin(w * t)
    out[:, L.S_Q + L.J_ELB_L] = -0.25 - 0.05 * np.sin(w * t)
    out[:, L.S_T] = t
    out[:, L.S_WAIST_PITCH] = 0.1 + 0.05 * np.sin(2 * w * t)
    out[:, L.S_WAIST_RATE] = 0.1 * w * np.cos(2 * w * t)
    out[:, L.S_TORSO_PITCH] = out[:, L.S_WAIST_PITCH]
    out[:, L.S_TORSO_RATE] = out[:, L.S_WAIST_RATE]
    out[:, L.S_WAIST_Z] = 0.51
    out[:, L.S_WAIST_VX] = 1.5
    out[:, L.S_WAIST_X] = 1.5 * t
    return out


@kernel
def run_trace(cp: np.ndarray, cs: np.ndarray, trace: np.ndarray, v_ref: float, noise: np.ndarray,
              cout: np.ndarray, log: np.ndarray) -> None:
    """Tick the controller over every row of ``trace``; log[k] = cout after tick k (if ``log`` has rows)."""
    n_log = log.shape[0]
    for k in range(trace.shape[0]):
        controller_tick(cp, cs, trace[k], v_ref, noise, cout)
        if k < n_log:
            for i in range(cout.shape[0]):
                log[k, i] = cout[i]
