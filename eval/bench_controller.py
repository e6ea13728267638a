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
from coman_run_env.control.controller import CP_MUSCLE, CP_SOFT, NeuromuscularController
from coman_run_env.control.open_loop import run_trace, synthetic_sensor_trace
from coman_run_env.params import ControllerParams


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
