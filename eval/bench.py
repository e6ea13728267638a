"""Speed benchmarks, every ratio measured within one run (the machine is noisy).

Sections: physics (raw ``mj_step`` vs our contact + SEA step; real-time factors of the paper and fast profiles),
controller (µs per tick), the closed loop (``Simulation.advance``: real-time factor and the controller's share of
it), and the Gymnasium env (``env.step`` overhead over ``Simulation.advance``, ``make_vec`` scaling).

Usage: ``python -m eval.bench [--sections physics,controller,loop,env] [--json eval/results/bench.json]``
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from pathlib import Path


def bench_loop(seconds: float = 5.0, repeats: int = 3) -> dict:
    """Closed-loop real-time factor of ``Simulation.advance`` per fidelity, best of ``repeats``."""
    from coman_run_env.simulation import Simulation

    out = {}
    for fid in ("paper", "fast"):
        sim = Simulation(fidelity=fid, seed=0, duration=seconds * (repeats + 1) + 1)
        sim.advance(1.475, 50)  # compile / warm
        best = float("inf")
        for _ in range(repeats):
            sim.reset(0)
            t0 = time.perf_counter()
            sim.advance(1.475, int(seconds * 1000))
            best = min(best, (time.perf_counter() - t0) / max(sim.t, 1e-9))
        out[fid] = {"wall_s_per_sim_s": best, "realtime_factor": 1.0 / best, "fell": sim.done, "t": sim.t}
    return out


SECTIONS = {
    "physics": ("eval.bench_physics", "run"),
    "controller": ("eval.bench_controller", "run"),
    "env": ("eval.bench_env", "run"),
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m eval.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--sections", default="physics,controller,loop,env")
    ap.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    args = ap.parse_args(argv)
    report: dict = {}
    for name in args.sections.split(","):
        name = name.strip()
        print(f"\n=== {name} ===", flush=True)
        if name == "loop":
            report[name] = bench_loop()
            for fid, r in report[name].items():
                print(f"  Simulation.advance, {fid:5s}: {r['realtime_factor']:.1f}x real time")
            continue
        if name not in SECTIONS:
            print(f"  unknown section {name!r}")
            continue
        module, fn = SECTIONS[name]
        try:
            report[name] = getattr(importlib.import_module(module), fn)()
        except ImportError as exc:
            print(f"  skipped: {exc}")
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
