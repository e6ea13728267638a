"""Soak test of ``ComanRun-v0`` (not part of CI): many short episodes with random actions; the resident memory must
not grow by more than 5 % between the end of the warm-up and the end of the run.

Each episode alternates the action mode's random actions, the "random" speed profile (a new profile object per
episode), reset options (parameter overrides, a constant command, which rebuilds the Simulation when the scoring
changes) and, every 50 episodes, a rendered frame (when an OpenGL backend is available).

Usage: ``python -m eval.bench --sections soak`` (the defaults below), or
``python -m eval.bench_soak [--episodes 1000] [--duration 0.5] [--fidelity fast] [--action-mode speed]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

from coman_run_env.fidelity import FIDELITIES

RSS_GROWTH_LIMIT = 0.05
"""Allowed relative growth of the resident set size after warm-up."""


def rss_bytes() -> int:
    """Resident set size of this process [bytes] (Linux /proc; 0 elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def run(episodes: int = 1000, duration: float = 0.5, fidelity: str = "fast", action_mode: str = "speed",
        warmup: int = 50, render: bool = True, seed: int = 0, verbose: bool = True) -> dict:
    """Run the soak; returns RSS numbers and ``passed`` (growth ≤ 5 %)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from coman_run_env.env import ComanRunEnv

    warnings.filterwarnings("ignore", message="parameter set was made for fidelity")
    env = ComanRunEnv(fidelity=fidelity, duration=duration, speed_profile="random", action_mode=action_mode,
                      reset_noise_scale=0.01, render_mode="rgb_array" if render else None, width=96, height=72)
    env.action_space.seed(seed)
    rss_warm, steps, sim_s, t0 = 0, 0, 0.0, time.perf_counter()
    can_render = render
    marks: list[float] = []
    for ep in range(episodes):
        options = None
        if ep % 7 == 3:
            options = {"params": {"G_HAM": 1.0 + 0.001 * (ep % 100)}}
        elif ep % 7 == 5:
            options = {"target_speed": 1.3 + 0.001 * (ep % 100)}
        obs, info = env.reset(seed=seed + ep if ep == 0 else None, options=options)
        done = False
        while not done:
            obs, reward, term, trunc, info = env.step(env.action_space.sample())
            steps += 1
            done = term or trunc
        sim_s += info["t"]
        if can_render and ep % 50 == 0:
            try:
                env.render()
            except RuntimeError:
                can_render = False
        if ep + 1 == warmup:
            rss_warm = rss_bytes()
        if (ep + 1) % 100 == 0:
            marks.append(round(rss_bytes() / 2**20, 1))
    rss_end = rss_bytes()
    env.close()
    wall = time.perf_counter() - t0
    growth = (rss_end - rss_warm) / rss_warm if rss_warm else float("nan")
    out = {"episodes": episodes, "steps": steps, "sim_seconds": sim_s, "wall_seconds": wall,
           "rss_after_warmup_mb": rss_warm / 2**20, "rss_end_mb": rss_end / 2**20, "rss_growth": growth,
           "rss_every_100_mb": marks, "rendered": can_render, "passed": bool(growth <= RSS_GROWTH_LIMIT)}
    if verbose:
        print(f"soak: {episodes} episodes, {steps} steps, {sim_s:.1f} sim s in {wall:.1f} s wall; RSS "
              f"{out['rss_after_warmup_mb']:.1f} MB after {warmup} episodes -> {out['rss_end_mb']:.1f} MB "
              f"({100 * growth:+.2f} %, limit {100 * RSS_GROWTH_LIMIT:.0f} %): {'PASS' if out['passed'] else 'FAIL'}")
        print("  RSS every 100 episodes [MB]: " + " ".join(f"{m:.1f}" for m in marks))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m eval.bench_soak", description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--duration", type=float, default=0.5, help="episode length [s]")
    ap.add_argument("--fidelity", choices=FIDELITIES, default="fast")
    ap.add_argument("--action-mode", choices=("speed", "params"), default="speed")
    ap.add_argument("--no-render", action="store_true")
    args = ap.parse_args(argv)
    out = run(args.episodes, args.duration, args.fidelity, args.action_mode, render=not args.no_render)
    return 0 if out["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
