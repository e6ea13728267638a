"""Benchmark of ``ComanRun-v0``: ``env.step`` throughput, its overhead over bare ``Simulation.advance`` and
``make_vec`` scaling. Every ratio compares two things measured in the same run (the machine is shared and noisy).

* Throughput: simulated seconds per wall second of ``env.step`` at the default ``control_dt`` (0.05 s).
* Overhead over ``Simulation.advance`` (target ≤ 5 %), two ways: lock-step (a bare Simulation runs the same
  episodes, same seeds and command, one ``advance(v, ticks_per_step)`` after each ``env.step``: env wall / bare
  wall − 1, of the totals and as the median of per-step ratios) and in-call (the time ``env.step`` spends outside
  its own ``advance`` call, over the advance time; per-step medians, which discard the scheduler's outliers).
  Only step calls are timed; resets are excluded.
* Back-to-back: the env's own work per step (outside ``advance``) when it is stepped in a loop, as in training.
* make_vec: aggregate simulated seconds per wall second of ``gym.make_vec(..., vectorization_mode="sync")`` with 1
  and 2 sub-environments and of ``"async"`` with 2 (one process each), interleaved in rounds, and the async/sync
  speed-up at 2 envs.

Usage: ``python -m eval.bench_env [--fidelity paper] [--seconds 20] [--rounds 5] [--json out.json]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from coman_run_env.fidelity import FIDELITIES

ACTION = 1.5
"""Constant speed action and command [m/s] of every benchmark episode."""


def _make_env(fidelity: str, control_dt: float, episode_s: float):  # noqa: ANN202
    from coman_run_env.env import ComanRunEnv

    return ComanRunEnv(fidelity=fidelity, control_dt=control_dt, duration=episode_s, target_speed=ACTION)


def _time_advance(env) -> dict[str, float]:  # noqa: ANN001
    """Wrap ``env.sim.advance`` (an instance attribute; ``del env.sim.advance`` undoes it) so that each call's wall
    time lands in ``["last"]`` and their sum in ``["t"]`` [s]."""
    inner = {"t": 0.0, "last": 0.0}
    real_advance = env.sim.advance

    def timed_advance(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        t0 = time.perf_counter()
        try:
            return real_advance(*args, **kwargs)
        finally:
            inner["last"] = time.perf_counter() - t0
            inner["t"] += inner["last"]

    env.sim.advance = timed_advance
    return inner


def bench_overhead(fidelity: str = "paper", control_dt: float = 0.05, sim_seconds: float = 20.0,
                   episode_s: float = 10.0, seed: int = 0) -> dict:
    """env.step throughput and its overhead over Simulation.advance, two ways in the same run:

    * lock-step: a bare Simulation runs the very same episodes (same seeds, same command) alternately with the env,
      one ``advance(v, ticks_per_step)`` after each ``env.step``, so both see the same machine load;
    * in-call: the time ``env.step`` spends outside ``Simulation.advance`` (the env's own work), timed inside the
      same calls.
    """
    from coman_run_env.simulation import Simulation

    env = _make_env(fidelity, control_dt, episode_s)
    bare = Simulation(env._base_params, fidelity=fidelity, seed=0, duration=env.duration, constant_command=True)
    ticks, n_total = env._ticks_per_step, env._n_total
    inner = _time_advance(env)
    a = np.array([ACTION], dtype=np.float32)
    walls = {"env": 0.0, "bare": 0.0}
    sim_t, steps, first = 0.0, 0, True
    ratios, own_steps, adv_steps = [], [], []
    while sim_t < sim_seconds or first:
        _, info = env.reset(seed=seed if first else None)
        bare.reset(info["sim_seed"])
        done = False
        while not done:
            t0 = time.perf_counter()
            _, _, term, trunc, info = env.step(a)
            t1 = time.perf_counter()
            bare.advance(ACTION, min(ticks, n_total - bare.ticks))
            t2 = time.perf_counter()
            done = term or trunc
            if not first:                       # the first episode is the warm-up (compilation, caches)
                walls["env"] += t1 - t0
                walls["bare"] += t2 - t1
                ratios.append((t1 - t0) / (t2 - t1))
                own_steps.append(t1 - t0 - inner["last"])
                adv_steps.append(inner["last"])
                steps += 1
        if bare.t != env.sim.t or bare.status != env.sim.status:
            raise RuntimeError("the bare Simulation and the env did not run the same episode")
        if first:
            inner["t"], first = 0.0, False
        else:
            sim_t += info["t"]
    del env.sim.advance                      # back to the class method
    env.close()
    own = walls["env"] - inner["t"]
    return {
        "fidelity": fidelity, "control_dt": control_dt, "sim_seconds": sim_t, "steps": steps,
        "env_sim_s_per_wall_s": sim_t / walls["env"],
        "advance_sim_s_per_wall_s": sim_t / walls["bare"],
        "overhead_pct_lockstep": 100.0 * (walls["env"] / walls["bare"] - 1.0),
        "overhead_pct_lockstep_median_step": 100.0 * (statistics.median(ratios) - 1.0),
        "env_own_us_per_step_mean": 1e6 * own / steps,
        "env_own_us_per_step": 1e6 * statistics.median(own_steps),
        "overhead_pct_in_call_mean": 100.0 * own / inner["t"],
        "overhead_pct_in_call": 100.0 * statistics.median(own_steps) / statistics.median(adv_steps),
        "env_step_us": 1e6 * walls["env"] / steps,
        "advance_call_us": 1e6 * walls["bare"] / steps,
    }


def bench_in_call(fidelity: str = "paper", control_dt: float = 0.05, sim_seconds: float = 20.0,
                  episode_s: float = 10.0, seed: int = 0) -> dict:
    """The env's own work per step when stepped back to back (as in a training loop): the time ``env.step`` spends
    outside its ``Simulation.advance`` call, per-step median and mean, and as a share of the advance call."""
    env = _make_env(fidelity, control_dt, episode_s)
    inner = _time_advance(env)
    a = np.array([ACTION], dtype=np.float32)
    own, adv, sim_t, first = [], [], 0.0, True
    while sim_t < sim_seconds or first:
        env.reset(seed=seed if first else None)
        done = False
        while not done:
            t0 = time.perf_counter()
            _, _, term, trunc, info = env.step(a)
            dt = time.perf_counter() - t0
            done = term or trunc
            if not first:
                own.append(dt - inner["last"])
                adv.append(inner["last"])
        if not first:
            sim_t += info["t"]
        first = False
    del env.sim.advance                      # back to the class method
    env.close()
    return {"steps": len(own), "env_own_us_median": 1e6 * statistics.median(own),
            "env_own_us_mean": 1e6 * statistics.fmean(own), "advance_us_median": 1e6 * statistics.median(adv),
            "overhead_pct": 100.0 * statistics.median(own) / statistics.median(adv),
            "overhead_pct_mean_based": 100.0 * sum(own) / sum(adv)}


class _VecRunner:
    """One make_vec configuration, stepped in slices so configurations can be interleaved."""

    def __init__(self, mode: str, num_envs: int, fidelity: str, control_dt: float, episode_s: float) -> None:
        import gymnasium as gym

        import coman_run_env  # noqa: F401  (registers ComanRun-v0)

        self.venv = gym.make_vec("ComanRun-v0", num_envs=num_envs, vectorization_mode=mode, fidelity=fidelity,
                                 control_dt=control_dt, duration=episode_s, target_speed=ACTION,
                                 max_episode_steps=int(round(episode_s / control_dt)) + 1)
        self.action = np.full((num_envs, 1), ACTION, dtype=np.float32)
        _, info = self.venv.reset(seed=0)
        for _ in range(5):                               # warm-up (worker start, compilation)
            self.venv.step(self.action)
        self.t_prev = np.asarray(self.venv.reset(seed=1)[1]["t"], dtype=np.float64)
        self.sim_t = 0.0
        self.wall = 0.0

    def run_for(self, wall_s: float) -> None:
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < wall_s:
            _, _, _, _, info = self.venv.step(self.action)
            t_now = np.asarray(info["t"], dtype=np.float64)
            self.sim_t += float(np.sum(np.maximum(t_now - self.t_prev, 0.0)))  # an autoreset step restarts at t = 0
            self.t_prev = t_now
        self.wall += time.perf_counter() - t0

    @property
    def rate(self) -> float:
        return self.sim_t / self.wall

    def close(self) -> None:
        self.venv.close()


def bench_vec(fidelity: str = "paper", control_dt: float = 0.05, episode_s: float = 10.0, wall_s: float = 8.0,
              rounds: int = 5) -> dict:
    """make_vec scaling: sync ×1, sync ×2, async ×2 (simulated s per wall s, all sub-environments together), each
    run for ``wall_s`` seconds in ``rounds`` interleaved slices so that they share the machine's load."""
    configs = {"sync_1": ("sync", 1), "sync_2": ("sync", 2), "async_1": ("async", 1), "async_2": ("async", 2)}
    runners = {k: _VecRunner(m, n, fidelity, control_dt, episode_s) for k, (m, n) in configs.items()}
    try:
        for _ in range(rounds):
            for r in runners.values():
                r.run_for(wall_s / rounds)
        rates = {k: r.rate for k, r in runners.items()}
    finally:
        for r in runners.values():
            r.close()
    rates["async_2_over_sync_2"] = rates["async_2"] / rates["sync_2"]
    rates["async_2_over_sync_1"] = rates["async_2"] / rates["sync_1"]
    rates["async_2_over_async_1"] = rates["async_2"] / rates["async_1"]
    return rates


def run(fidelity: str = "paper", sim_seconds: float = 20.0, rounds: int = 5, vec_wall_s: float = 8.0,
        verbose: bool = True) -> dict:
    """All env benchmarks at the default control_dt; returns a dict of the numbers (and prints them)."""
    from coman_run_env.env import ENV_DEFAULTS

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="parameter set was made for fidelity")
        dt = ENV_DEFAULTS.control_dt
        out = {"in_call": bench_in_call(fidelity, dt, sim_seconds),
               "overhead": bench_overhead(fidelity, dt, sim_seconds),
               "vec": bench_vec(fidelity, dt, wall_s=vec_wall_s, rounds=rounds)}
    out["load_average_1min"] = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    out["cpu_count"] = os.cpu_count()
    if verbose:
        o, v, c = out["overhead"], out["vec"], out["in_call"]
        print(f"  machine: {out['cpu_count']} CPUs, 1-min load average {out['load_average_1min']:.1f} at the end")
        print(f"  env.step ({fidelity}, control_dt {dt} s): {o['env_sim_s_per_wall_s']:.2f} sim s / wall s "
              f"({o['env_step_us']:.0f} µs per step); Simulation.advance: {o['advance_sim_s_per_wall_s']:.2f} "
              f"({o['advance_call_us']:.0f} µs per call)")
        print(f"  env overhead over Simulation.advance: lock-step {o['overhead_pct_lockstep']:.2f} % of the totals, "
              f"{o['overhead_pct_lockstep_median_step']:.2f} % per-step median; in-call: the env's own work is "
              f"{o['env_own_us_per_step']:.1f} µs per step (median; mean {o['env_own_us_per_step_mean']:.1f}) = "
              f"{o['overhead_pct_in_call']:.2f} % of the advance call "
              f"(mean-based {o['overhead_pct_in_call_mean']:.2f} %)")
        print(f"  back-to-back env.step: the env's own work is {c['env_own_us_median']:.1f} µs per step (median; mean "
              f"{c['env_own_us_mean']:.1f}) = {c['overhead_pct']:.2f} % of the {c['advance_us_median']:.0f} µs advance "
              f"call (mean-based {c['overhead_pct_mean_based']:.2f} %)")
        print(f"  make_vec: sync x1 {v['sync_1']:.2f}, sync x2 {v['sync_2']:.2f}, async x1 {v['async_1']:.2f}, "
              f"async x2 {v['async_2']:.2f} "
              f"sim s / wall s; async x2 / sync x2 = {v['async_2_over_sync_2']:.2f}, async x2 / async x1 = "
              f"{v['async_2_over_async_1']:.2f}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m eval.bench_env", description=__doc__.splitlines()[0])
    ap.add_argument("--fidelity", choices=FIDELITIES, default="paper")
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds of the overhead measurement")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved slices of the make_vec measurement")
    ap.add_argument("--vec-wall", type=float, default=8.0, help="wall seconds per make_vec configuration")
    ap.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    args = ap.parse_args(argv)
    out = run(args.fidelity, args.seconds, args.rounds, args.vec_wall)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
