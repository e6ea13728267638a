"""``make demo``: run the neuromuscular controller in our simulator, print a summary (and a video if possible).

Default parameters: the environment's default set for the fidelity (``assets/params/tracking.json``, our optimised
speed-tracking set, under ``paper``); ``--params paper`` runs the published set, which in our simulator falls within
seconds noise-free (issue "Fitness, simulate()/evaluate()").

Usage: ``python -m eval.demo [--speed 1.5] [--duration 20] [--seed 0] [--fidelity paper] [--params FILE|paper]
[--no-video]``
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m eval.demo", description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=1.5, help="constant target speed [m/s] (default 1.5)")
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds (default 20)")
    ap.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
    ap.add_argument("--fidelity", choices=("paper", "fast"), default="paper")
    ap.add_argument("--params", default=None,
                    help="parameter JSON, or 'paper' for the published set (default: the environment's default set "
                         "for --fidelity, assets/params/tracking.json under paper)")
    ap.add_argument("--torque-noise", action="store_true", help="enable the ±0.4 N·m torque-sensor noise")
    ap.add_argument("--no-video", action="store_true", help="do not try to write runs/demo.mp4")
    args = ap.parse_args(argv)

    from coman_run_env import ControllerParams, simulate
    from coman_run_env.env import default_params

    if args.params == "paper":
        params = ControllerParams.paper()
    elif args.params:
        params = ControllerParams.load(args.params)
    else:
        params = default_params(args.fidelity)
    print(f"coman-run demo: {args.duration:.0f} s at v_ref = {args.speed} m/s, fidelity={args.fidelity}, "
          f"torque noise {'on' if args.torque_noise else 'off'}, seed {args.seed}")
    t0 = time.perf_counter()
    res = simulate(params, args.speed, duration=args.duration, seed=args.seed, fidelity=args.fidelity,
                   torque_noise=args.torque_noise,
                   progress=lambda t: print(f"  t = {t:5.1f} s", end="\r", flush=True))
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
    if not args.no_video:
        try:
            from coman_run_env.rendering import record_video

            out = Path("runs") / "demo.mp4"
            record_video(out, params=params, target_speed=args.speed, duration=min(args.duration, 5.0),
                         seed=args.seed, fidelity=args.fidelity)
            print(f"  video: {out}")
        except Exception as exc:  # the demo must not fail because a GL backend or imageio is missing
            print(f"  (no video: {exc})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
