"""Physics speed benchmark: raw ``mj_step`` vs the full kernel (contact + SEA), and real-time factors per profile.

Everything is measured in the same run (the machine is shared, so only same-run ratios mean anything); each timing
is the best of several repetitions of the CPU time of this process (``time.process_time``: one core, robust to
other processes competing for the CPU), so "real-time factor" = simulated seconds per CPU second on one core.
The workload is a PD-held stance (``physics.pd_hold_kernel``) with torque noise, started 2 cm above the ground,
i.e. the robot stands on its feet with all contact points active after the landing.

Usage: ``python -m eval.bench_physics`` (prints a JSON dict); ``run()`` returns the same dict.
"""

from __future__ import annotations

import json
import time
from typing import Any

import numpy as np
from numba import njit

from coman_run_env.body import actuators as A
from coman_run_env.body import mjcapi
from coman_run_env.body.integrators import forward
from coman_run_env.body.physics import PI_DATA, PI_MODEL, Physics, pd_hold_kernel

KP_LEG, KD_LEG, KP_ARM, KD_ARM = 300.0, 1.5, 20.0, 0.5   # stand-in PD gains [N·m/rad, N·m·s/rad]
KD_ARM_IDEAL = 0.05    # with ideal torque the 1 ms zero-order-held arm damping must be lower (forearm 2.8e-4 kg·m²)
DROP = 0.02            # m, initial height of the soles above the ground


@njit(cache=True)
def _raw_steps(fn: int, m: int, d: int, n: int) -> None:
    for _ in range(n):
        mjcapi.call_model_data(fn, m, d)


def _standing(phys: Physics, drop: float = DROP) -> None:
    q = np.zeros(phys.model.nq)
    q[phys.index.z] = 0.5268 + drop
    phys.set_state(q, np.zeros(phys.model.nv))


def _gains(ideal: bool = False) -> tuple[np.ndarray, np.ndarray]:
    kp = np.array([KP_LEG] * 6 + [KP_ARM] * 4)
    kd = np.array([KD_LEG] * 6 + [KD_ARM_IDEAL if ideal else KD_ARM] * 4)
    return kp, kd


def time_profile(phys: Physics, sim_seconds: float = 2.0, reps: int = 3, seed: int = 0) -> dict[str, float]:
    """Best-of-``reps`` wall time of a PD-held stance of ``sim_seconds``; returns timings and the outcome."""
    kp, kd = _gains(phys.settings["actuators"] == "ideal")
    n = int(round(sim_seconds * 1000))
    nodes = A.torque_noise_nodes(np.random.default_rng(seed), sim_seconds)
    log_q = np.zeros((n, phys.model.nq))
    log_f = np.zeros((n, 4))
    best = np.inf
    done = 0
    for r in range(reps + 1):          # the first pass warms the caches (and compiles if needed)
        _standing(phys)
        t0 = time.process_time()
        done = pd_hold_kernel((*phys.kernel_args(), phys.sensors), (np.zeros(10), kp, kd), nodes, n, (log_q, log_f))
        if r:
            best = min(best, time.process_time() - t0)
    steps = done * phys.settings["substeps"]
    return {"wall_s": best, "ticks": float(done), "rtf": done / 1000.0 / best, "us_per_step": best / steps * 1e6,
            "final_waist_z": float(log_q[done - 1, phys.index.z])}


def time_raw_mj_step(phys: Physics, n: int = 16000, reps: int = 3) -> float:
    """Best-of-``reps`` cost of one raw ``mj_step`` [µs] of this model (no forces of ours), from a standing state."""
    best = np.inf
    for r in range(reps + 1):
        _standing(phys, 0.0)
        t0 = time.process_time()
        _raw_steps(mjcapi.MJ_STEP, int(phys.pi[PI_MODEL]), int(phys.pi[PI_DATA]), n)
        if r:
            best = min(best, time.process_time() - t0)
    return best / n * 1e6


@njit(cache=True)
def _forward_loop(pi: np.ndarray, n: int) -> None:
    for _ in range(n):
        forward(pi)


def time_forward(phys: Physics, n: int = 16000, reps: int = 3) -> float:
    """Best-of-``reps`` cost [µs] of the kernel's forward evaluation (``integrators.forward``: the lean ``mj_forward``
    stages that give q̈), from a standing state."""
    best = np.inf
    for r in range(reps + 1):
        _standing(phys, 0.0)
        t0 = time.process_time()
        _forward_loop(phys.pi, n)
        if r:
            best = min(best, time.process_time() - t0)
    return best / n * 1e6


def run(sim_seconds: float = 2.0, reps: int = 3) -> dict[str, Any]:
    """Measure, in one run: raw mj_step, one forward evaluation, the kernel per physics step for the paper default
    (RK4 stages with the inertia refreshed every 0.5 ms), for the same at 125 µs with the original's order of work
    (``eval.bench.ORIGINAL_ORDER_125US``), for full RK4 at the default step (the accuracy reference: 4
    forward evaluations per step), and the real-time factors.

    "Our additions" per step are the issue's measure: the paper kernel's cost per step (contact + SEA +
    integration) minus one raw ``mj_step`` of the model without contacts. A finer breakdown is given too: the paper
    default's own work per step (its cost minus its share of forward evaluations, 1/``inertia_refresh`` per step:
    four force evaluations, three ``mj_solveM`` and the RK4 bookkeeping)."""
    from eval.bench import ORIGINAL_ORDER_125US

    paper = Physics("paper")
    coarse = Physics("paper", **ORIGINAL_ORDER_125US)
    rk4 = Physics("paper", integrator="rk4")
    fast = Physics("fast")
    out: dict[str, Any] = {"paper_settings": paper.settings, "fast_settings": fast.settings}
    raw = time_raw_mj_step(paper, reps=reps)
    fwd = time_forward(paper, reps=reps)
    tp = time_profile(paper, sim_seconds, reps)
    t125 = time_profile(coarse, sim_seconds, reps)
    tr = time_profile(rk4, sim_seconds, reps)
    tf = time_profile(fast, sim_seconds, reps)
    raw_fast = time_raw_mj_step(fast, n=4000, reps=reps)
    refresh = paper.settings.get("inertia_refresh", 1)
    own = tp["us_per_step"] - fwd / refresh
    out.update({
        "raw_mj_step_us": raw,
        "forward_us": fwd,
        "paper_kernel_us_per_step": tp["us_per_step"],
        "paper_rtf": tp["rtf"],
        "paper_ticks_completed": tp["ticks"],
        "paper_additions_us_per_step": tp["us_per_step"] - raw,
        "paper_additions_fraction_of_mj_step": (tp["us_per_step"] - raw) / raw,
        "paper_own_us_per_step": own,
        "paper_own_fraction_of_mj_step": own / raw,
        "paper_125us_last_stage_kernel_us_per_step": t125["us_per_step"],
        "paper_125us_last_stage_rtf": t125["rtf"],
        "speedup_125us_last_stage_over_default": t125["rtf"] / tp["rtf"],
        "rk4_reference_kernel_us_per_step": tr["us_per_step"],
        "rk4_reference_rtf": tr["rtf"],
        "paper_speedup_over_rk4": tr["us_per_step"] / tp["us_per_step"],
        "fast_raw_mj_step_us": raw_fast,
        "fast_kernel_us_per_step": tf["us_per_step"],
        "fast_rtf": tf["rtf"],
        "fast_ticks_completed": tf["ticks"],
    })
    return out


def summary(r: dict[str, Any]) -> str:
    """Human-readable lines for :func:`run`'s dict."""
    return "\n".join([
        f"  raw mj_step {r['raw_mj_step_us']:.2f} us, forward evaluation {r['forward_us']:.2f} us",
        f"  paper default ({r['paper_settings']['integrator']}, refresh {r['paper_settings'].get('inertia_refresh')}):"
        f" {r['paper_kernel_us_per_step']:.2f} us/step, {r['paper_rtf']:.1f}x real time; additions over raw"
        f" mj_step {r['paper_additions_fraction_of_mj_step']:+.0%}; own work without its forward evaluations"
        f" {r['paper_own_us_per_step']:.2f} us/step = {r['paper_own_fraction_of_mj_step']:.0%} of mj_step",
        f"  125 us with the original's order of work: {r['paper_125us_last_stage_rtf']:.1f}x real time"
        f" ({r['speedup_125us_last_stage_over_default']:.2f}x the default)",
        f"  full RK4 reference: {r['rk4_reference_kernel_us_per_step']:.2f} us/step, {r['rk4_reference_rtf']:.1f}x"
        f" real time (default is {r['paper_speedup_over_rk4']:.2f}x faster)",
        f"  fast: {r['fast_rtf']:.1f}x real time",
    ])


if __name__ == "__main__":
    res = run()
    print(json.dumps(res, indent=2, default=str))
    print(summary(res))
