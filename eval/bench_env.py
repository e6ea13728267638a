"""Benchmark of ``ComanRun-v0``: ``env.step`` throughput, its overhead over bare ``Simulation.advance`` and
``make_vec`` scaling. Every ratio compares two things measured in the same run (the machine is shared and noisy).

* Throughput: simulated seconds per wall second of ``env.step`` at the default ``control_dt`` (0.05 s).
* Overhead: the same episodes (same simulation seeds, same constant speed action) run by ``env.step`` and by bare
  ``Simulation.advance(v, ticks_per_step)`` calls, in alternating rounds; overhead = env wall / advance wall − 1,
  median over rounds (target ≤ 5 %). Only the step calls are timed (resets are excluded on both sides).
* make_vec: aggregate simulated seconds per wall second of ``gym.make_vec(..., vectorization_mode="sync")`` with 1
  and 2 sub-environments and of ``"async"`` with 2 (one process each), and the async/sync speed-up at 2 envs.

Usage: ``python -m eval.bench_env [--fidelity paper] [--seconds 20] [--rounds 5] [--json out.json]``
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ACTION = 1.5
"""Constant speed action and command [m/s] of every benchmark episode."""


def _make_env(fidelity: str, control_dt: float, episode_s: float):  # noqa: ANN202
    from coman_run_env.env import ComanRunEnv

    return ComanRunEnv(fidelity=fidelity, control_dt=control_dt, duration=episode_s, target_speed=ACTION)


def _env_block(env, sim_seconds: float, seed: int) -> tuple[float, float, list[int]]:  # noqa: ANN001
    """Step ``env`` until ``sim_seconds`` are simulated; returns (simulated s, wall s of the step calls, seeds)."""
    seeds, sim_t, wall = [], 0.0, 0.0
    a = np.array([ACTION], dtype=np.float32)
    _, info = env.reset(seed=seed)
    seeds.append(info["sim_seed"])
    while sim_t < sim_seconds:
        t0 = time.perf_counter()
        _, _, term, trunc, info = env.step(a)
        wall += time.perf_counter() - t0
        if term or trunc:
            sim_t += info["t"]
            _, info = env.reset()
            seeds.append(info["sim_seed"])
    sim_t += info["t"]
    return sim_t, wall, seeds


def _advance_block(sim, seeds: list[int], sim_seconds: float, ticks: int, n_total: int) -> tuple[float, float]:  # noqa: ANN001
    """The same episodes by bare ``Simulation.advance`` calls; returns (simulated s, wall s of the advance calls)."""
    sim_t, wall = 0.0, 0.0
    for s in seeds:
        sim.reset(s)
        while not sim.done and sim.ticks < n_total:
            n = min(ticks, n_total - sim.ticks)
            t0 = time.perf_counter()
            sim.advance(ACTION, n)
            wall += time.perf_counter() - t0
        sim_t += sim.t
        if sim_t >= sim_seconds:
            break
    return sim_t, wall


def bench_overhead(fidelity: str = "paper", control_dt: float = 0.05, sim_seconds: float = 20.0, rounds: int = 5,
                   episode_s: float = 10.0) -> dict:
    """env.step throughput and its overhead over Simulation.advance (alternating rounds, same episodes)."""
    from coman_run_env.simulation import Simulation

    env = _make_env(fidelity, control_dt, episode_s)
    sim = Simulation(env._base_params, fidelity=fidelity, seed=0, duration=env.duration, constant_command=True)
    ticks = env._ticks_per_step
    _env_block(env, 1.0, seed=999)                     # warm-up (compilation, caches)
    _advance_block(sim, [0], 1.0, ticks, env._n_total)
    env_rates, adv_rates, ratios = [], [], []
    for r in range(rounds):
        e_sim, e_wall, seeds = _env_block(env, sim_seconds, seed=r)
        a_sim, a_wall = _advance_block(sim, seeds, e_sim, ticks, env._n_total)
        if abs(a_sim - e_sim) > 1e-6:
            raise RuntimeError(f"env and advance simulated different time ({e_sim} vs {a_sim} s)")
        env_rates.append(e_sim / e_wall)
        adv_rates.append(a_sim / a_wall)
        ratios.append(e_wall / a_wall - 1.0)
    env.close()
    return {
        "fidelity": fidelity, "control_dt": control_dt, "sim_seconds_per_round": sim_seconds, "rounds": rounds,
        "env_sim_s_per_wall_s": statistics.median(env_rates),
        "advance_sim_s_per_wall_s": statistics.median(adv_rates),
        "overhead_pct": 100.0 * statistics.median(ratios),
        "overhead_pct_rounds": [100.0 * x for x in ratios],
        "env_step_us": 1e6 * control_dt / statistics.median(env_rates),
        "advance_call_us": 1e6 * control_dt / statistics.median(adv_rates),
    }


def _vec_rate(mode: str, num_envs: int, fidelity: str, control_dt: float, episode_s: float, wall_s: float) -> float:
    """Aggregate simulated s per wall s of make_vec(mode, num_envs), stepping for about ``wall_s`` seconds."""
    import gymnasium as gym

    import coman_run_env  # noqa: F401  (registers ComanRun-v0)

    venv = gym.make_vec("ComanRun-v0", num_envs=num_envs, vectorization_mode=mode, fidelity=fidelity,
                        control_dt=control_dt, duration=episode_s, target_speed=ACTION,
                        max_episode_steps=int(round(episode_s / control_dt)) + 1)
    try:
        _, info = venv.reset(seed=0)
        a = np.full((num_envs, 1), ACTION, dtype=np.float32)
        for _ in range(5):                               # warm-up (worker start, compilation)
            venv.step(a)
        t_prev = np.asarray(venv.reset(seed=1)[1]["t"], dtype=np.float64)
        sim_t, t0 = 0.0, time.perf_counter()
        while time.perf_counter() - t0 < wall_s:
            _, _, _, _, info = venv.step(a)
            t_now = np.asarray(info["t"], dtype=np.float64)
            sim_t += float(np.sum(np.maximum(t_now - t_prev, 0.0)))  # an autoreset step restarts at t = 0
            t_prev = t_now
        return sim_t / (time.perf_counter() - t0)
    finally:
        venv.close()


def bench_vec(fidelity: str = "paper", control_dt: float = 0.05, episode_s: float = 10.0, wall_s: float = 8.0) -> dict:
    """make_vec scaling: sync ×1, sync ×2, async ×2 (simulated s per wall s, all sub-environments together)."""
    rates = {
        "sync_1": _vec_rate("sync", 1, fidelity, control_dt, episode_s, wall_s),
        "sync_2": _vec_rate("sync", 2, fidelity, control_dt, episode_s, wall_s),
        "async_2": _vec_rate("async", 2, fidelity, control_dt, episode_s, wall_s),
    }
    rates["async_2_over_sync_2"] = rates["async_2"] / rates["sync_2"]
    rates["async_2_over_sync_1"] = rates["async_2"] / rates["sync_1"]
    return rates


def run(fidelity: str = "paper", sim_seconds: float = 20.0, rounds: int = 5, vec_wall_s: float = 8.0,
        verbose: bool = True) -> dict:
    """All env benchmarks at the default control_dt; returns a dict of the numbers (and prints them)."""
    from coman_run_env.env import ENV_DEFAULTS

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="parameter set was made for fidelity")
        dt = ENV_DEFAULTS.control_dt
        out = {"overhead": bench_overhead(fidelity, dt, sim_seconds, rounds), "vec": bench_vec(fidelity, dt,
                                                                                               wall_s=vec_wall_s)}
    if verbose:
        o, v = out["overhead"], out["vec"]
        print(f"  env.step ({fidelity}, control_dt {dt} s): {o['env_sim_s_per_wall_s']:.2f} sim s / wall s "
              f"({o['env_step_us']:.0f} µs per step); Simulation.advance: {o['advance_sim_s_per_wall_s']:.2f} "
              f"({o['advance_call_us']:.0f} µs per call)")
        print(f"  env overhead over Simulation.advance: {o['overhead_pct']:.2f} % (median of {o['rounds']} rounds: "
              + ", ".join(f"{x:.1f}" for x in o["overhead_pct_rounds"]) + ")")
        print(f"  make_vec: sync x1 {v['sync_1']:.2f}, sync x2 {v['sync_2']:.2f}, async x2 {v['async_2']:.2f} "
              f"sim s / wall s; async x2 / sync x2 = {v['async_2_over_sync_2']:.2f}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m eval.bench_env", description=__doc__.splitlines()[0])
    ap.add_argument("--fidelity", choices=("paper", "fast"), default="paper")
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per overhead round")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--vec-wall", type=float, default=8.0, help="wall seconds per make_vec configuration")
    ap.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    args = ap.parse_args(argv)
    out = run(args.fidelity, args.seconds, args.rounds, args.vec_wall)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
