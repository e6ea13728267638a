"""``make demo``: run the neuromuscular controller in our simulator, print a summary, and record a video.

``--params NAME|PATH`` picks the parameter set (default: the environment's default set for the fidelity,
``tracking`` under ``paper``); ``--policy PATH`` records a trained agent instead: a ``train.rl`` run folder or one of
its SB3 model zips (``model.zip``, ``best/best_model.zip``), on the task it was trained for. The real-time factor
printed is measured after a short warm-up, so that it leaves out the one-off kernel compilation.

Usage: ``python -m eval.demo [--params tracking] [--policy runs/ppo-speed-s0/model.zip] [--speed 1.5]
[--duration 20] [--seed 0] [--fidelity paper] [--torque-noise] [--no-video] [--out runs/demo]``
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from baselines.command_line import add_out_argument, add_params_argument, announce_compilation, check_params

WARMUP_S = 0.05
"""Simulated seconds run before the timed run (loads or compiles the kernels) [s]."""


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m eval.demo", description=__doc__.splitlines()[0])
    add_params_argument(ap, None)
    ap.add_argument("--policy", type=Path, default=None, metavar="PATH",
                    help="record a trained agent: a train.rl run folder or its SB3 model zip")
    ap.add_argument("--speed", type=float, default=1.5, help="constant target speed [m/s] (default 1.5)")
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds (default 20)")
    ap.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
    ap.add_argument("--fidelity", choices=("paper", "fast"), default="paper")
    ap.add_argument("--torque-noise", action="store_true", help="enable the ±0.4 N·m torque-sensor noise")
    ap.add_argument("--video-seconds", type=float, default=5.0, help="length of the video [s] (default 5)")
    ap.add_argument("--no-video", action="store_true", help="do not write the video")
    add_out_argument(ap, "demo")
    return ap


def _run_params(a: argparse.Namespace, params: Any) -> None:
    """Simulate the parameter set and print the summary (real-time factor without the compilation)."""
    from coman_run_env import simulate

    simulate(params, a.speed, duration=WARMUP_S, seed=a.seed, fidelity=a.fidelity)
    t0 = time.perf_counter()
    res = simulate(params, a.speed, duration=a.duration, seed=a.seed, fidelity=a.fidelity,
                   torque_noise=a.torque_noise, progress=lambda t: print(f"  t = {t:5.1f} s", end="\r", flush=True))
    wall = time.perf_counter() - t0
    print()
    tr = res.trace
    run = tr["t"] > 5.0
    v_mean = float(np.nanmean(tr["v"][run])) if run.any() else float("nan")
    print(f"  {f'fell at {res.t_fall:.2f} s' if res.fell else 'ran the whole horizon'}; "
          f"simulated {res.sim_seconds:.1f} s in {wall:.1f} s wall ({res.sim_seconds / wall:.1f}x real time)")
    print(f"  mean speed after 5 s: {v_mean:.3f} m/s; strikes R/L: {int(tr['strike_r'].sum())}/"
          f"{int(tr['strike_l'].sum())}")
    f = res.features
    print("  gait features: " + ", ".join(f"{k} = {v:.3f}" for k, v in f.items() if isinstance(v, float)))
    print(f"  fitness {res.fitness.total:.1f} / 2600: "
          + ", ".join(f"{k} {v:.1f}" for k, v in res.fitness.components.items()))


def agent_video(policy_path: Path, out: Path, duration: float, seed: int) -> Path:
    """Record one episode of a trained agent (a ``train.rl`` run folder or its model zip) as an mp4."""
    from baselines.rl.envs import make_env
    from baselines.rl.protocol import with_task
    from baselines.rl.runs import load_agent
    from coman_run_env.video import record_video

    path = Path(policy_path)
    if path.is_dir():
        run_dir, which = path, "final"
    elif path.name == "best_model.zip":
        run_dir, which = path.parent.parent, "best"
    else:
        run_dir, which = path.parent, "final"
    agent = load_agent(run_dir, which=which)
    env = make_env(with_task(agent.task, duration=duration), schedule=False, monitor=False, render_mode="rgb_array")
    try:
        return record_video(out, env=env, policy=lambda obs, info: agent.predict(obs, deterministic=True)[0],
                            seed=seed)
    finally:
        env.close()


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    from coman_run_env import ControllerParams
    from coman_run_env.env import default_params

    if a.policy is not None and not a.policy.exists():
        ap.error(f"--policy: not found: {a.policy}")
    params = (ControllerParams.load(check_params(ap, a.params, a.fidelity), fidelity=a.fidelity) if a.params
              else default_params(a.fidelity))
    announce_compilation()
    if a.policy is None:
        print(f"coman-run demo: {a.duration:.0f} s at v_ref = {a.speed} m/s, fidelity={a.fidelity}, "
              f"torque noise {'on' if a.torque_noise else 'off'}, seed {a.seed}")
        _run_params(a, params)
    if a.no_video:
        return 0
    out = Path(a.out) / "demo.mp4"
    try:
        if a.policy is not None:
            agent_video(a.policy, out, a.video_seconds, a.seed)
        else:
            from coman_run_env.video import record_video

            record_video(out, params=params, target_speed=a.speed, duration=min(a.duration, a.video_seconds),
                         seed=a.seed, fidelity=a.fidelity)
        print(f"  video: {out}")
    except Exception as exc:  # the demo must not fail because a GL backend or imageio is missing
        if a.policy is not None and not isinstance(exc, (ImportError, RuntimeError)):
            raise
        print(f"  (no video: {exc})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
