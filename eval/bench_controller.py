"""Controller speed benchmark: µs per ``controller_tick`` inside a compiled loop (target ≤ 2 µs).

The workload is an open-loop run on a synthetic sensor trace (:func:`synthetic_sensor_trace`: periodic joint motion
and alternating foot forces, so that strikes, take-offs, all CPG phases and the speed-law switch are exercised).
Every timing is the best of several repetitions of this process's CPU time (``time.process_time``; the machine is
shared), and the same run also times the muscle step alone and a loop of 120 ``exp`` calls (the transcendental work
of the 24 × 5 Hill sub-steps; ``exp_reduced120_us``: the same through the polynomial ``muscles.exp_reduced`` that the
vectorised muscle step uses) so that the numbers can be compared across machines and loads.

Usage: ``python -m eval.bench_controller`` (prints a JSON dict); ``run()`` returns the same dict.
"""

from __future__ import annotations

import json
import math
import time
from typing import Any

import numpy as np
from numba import njit

from coman_run_env import layout as L
from coman_run_env.control import muscles as M
from coman_run_env.control.controller import CP_MUSCLE, CP_SOFT, NeuromuscularController, controller_tick
from coman_run_env.params import ControllerParams

STRIDE_HZ = 2.0          # synthetic stride frequency [Hz]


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


@njit(cache=True)
def run_trace(cp: np.ndarray, cs: np.ndarray, trace: np.ndarray, v_ref: float, noise: np.ndarray,
              cout: np.ndarray, log: np.ndarray) -> None:
    """Tick the controller over every row of ``trace``; log[k] = cout after tick k (if ``log`` has rows)."""
    n_log = log.shape[0]
    for k in range(trace.shape[0]):
        controller_tick(cp, cs, trace[k], v_ref, noise, cout)
        if k < n_log:
            for i in range(cout.shape[0]):
                log[k, i] = cout[i]


@njit(cache=True)
def _muscle_loop(tab: np.ndarray, st: np.ndarray, stim: np.ndarray, q: np.ndarray, tau: np.ndarray,
                 work: np.ndarray, n: int) -> None:
    for _ in range(n):
        M.muscles_step(tab, st, stim, q, 1e-3, 5, tau, work)


@njit(cache=True)
def _exp_loop(n: int) -> float:
    s = 0.0
    for i in range(n):
        for j in range(120):
            s += math.exp(-0.001 * j - i * 1e-9)
    return s


@njit(cache=True)
def _exp_reduced_loop(n: int, out: np.ndarray) -> float:
    """The same 120 arguments through the call-free polynomial ``muscles.exp_reduced`` (a SIMD loop)."""
    s = 0.0
    for i in range(n):
        for j in range(120):
            out[j] = M.exp_reduced(-0.001 * j - i * 1e-9)
        s += out[i % 120]
    return s


def _best_cpu_time(fn, reps: int) -> float:
    best = math.inf
    for _ in range(reps):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def run(n_ticks: int = 20000, reps: int = 5) -> dict[str, Any]:
    """Measure; returns µs per tick of the full controller tick, of the muscle step, and of 120 exp calls (libm and
    polynomial)."""
    ctrl = NeuromuscularController(ControllerParams.paper())
    trace = synthetic_sensor_trace(n_ticks)
    noise = np.zeros(L.N_MUSCLES)
    no_log = np.zeros((0, L.N_COUT))
    run_trace(ctrl.cp, ctrl.cs, trace[:20], 1.5, noise, ctrl.cout, no_log)          # compile / load the cache

    def full() -> None:
        ctrl.reset()
        run_trace(ctrl.cp, ctrl.cs, trace, 1.5, noise, ctrl.cout, no_log)

    tab = ctrl.cp[CP_MUSCLE:CP_SOFT].copy()
    st = M.init_muscle_state()
    stim = np.full(L.N_MUSCLES, 0.1)
    q = trace[100, L.S_Q:L.S_Q + L.N_JOINTS].copy()
    tau = np.zeros(L.N_JOINTS)
    work = np.zeros(M.MW_SIZE)
    out = np.zeros(120)
    _muscle_loop(tab, st, stim, q, tau, work, 2)
    _exp_loop(2)
    _exp_reduced_loop(2, out)
    t_full = _best_cpu_time(full, reps)
    t_mus = _best_cpu_time(lambda: _muscle_loop(tab, st, stim, q, tau, work, n_ticks), reps)
    t_exp = _best_cpu_time(lambda: _exp_loop(n_ticks), reps)
    t_exp_red = _best_cpu_time(lambda: _exp_reduced_loop(n_ticks, out), reps)
    us = 1e6 / n_ticks
    return {"controller_tick_us": t_full * us, "muscle_step_us": t_mus * us, "exp120_us": t_exp * us,
            "exp_reduced120_us": t_exp_red * us, "target_us": 2.0, "n_ticks": n_ticks, "reps": reps,
            "strikes": int(ctrl.cout[L.C_N_STRIKES]), "clock": "process_time, best of reps"}


if __name__ == "__main__":
    print(json.dumps(run(), indent=1))
