"""Survival of parameter sets over noisy seeds: the robustness check used to accept an optimised set.

Every set runs the same (speed, seed) grid, so the comparison is paired. Seeds default to 50000+, which no
optimisation run uses (optimisers derive their evaluation seeds from the run seed, generation and index).

Usage: ``python -m eval.survival paper assets/params/x.json [--speeds 1.5] [--seeds 10] [--duration 30]
[--workers 2] [--json eval/results/survival.json]`` ("paper" = the paper set).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from coman_run_env.task.speed_profiles import parse_speeds

SEED_BASE = 50000


def _run(job: dict) -> dict:
    from coman_run_env import ControllerParams, simulate

    p = ControllerParams.paper() if job["set"] == "paper" else ControllerParams.load(job["set"])
    r = simulate(p, job["speed"], duration=job["duration"], seed=job["seed"], fidelity=job["fidelity"],
                 torque_noise=True)
    tr = r.trace
    run = tr["t"] > 5.0
    return {**job, "fell": r.fell, "t_end": r.t_end, "fitness": r.fitness.total,
            "mean_speed": float(np.mean(tr["v"][run])) if run.any() else float("nan"),
            "flight_ratio": r.features.get("flight_ratio", float("nan"))}


def _nanmean(values: list[float]) -> float:
    finite = [v for v in values if np.isfinite(v)]
    return float(np.mean(finite)) if finite else float("nan")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m eval.survival", description=__doc__.splitlines()[0])
    ap.add_argument("sets", nargs="+", help='parameter files, or "paper"')
    ap.add_argument("--speeds", default="1.5", help="comma-separated constant speeds [m/s] (default 1.5)")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--seed-base", type=int, default=SEED_BASE,
                    help=f"run seeds are SEED_BASE + k (default {SEED_BASE}); use another base to screen candidates "
                         "on seeds that the final evaluation does not use")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--fidelity", choices=("paper", "fast"), default="paper")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--json", default=None, help="write the per-run results and the summary here")
    a = ap.parse_args(argv)
    for s in a.sets:
        if s != "paper" and not Path(s).is_file():
            ap.error(f"parameter file not found: {s}")
    try:
        speeds = parse_speeds(a.speeds)
    except ValueError as exc:
        ap.error(str(exc))
    if a.seeds <= 0 or a.duration <= 0:
        ap.error("need --seeds > 0 and --duration > 0")
    jobs = [{"set": s, "speed": v, "seed": a.seed_base + k, "duration": a.duration, "fidelity": a.fidelity}
            for s in a.sets for v in speeds for k in range(a.seeds)]
    t0 = time.perf_counter()
    res = []
    with ProcessPoolExecutor(max_workers=a.workers, mp_context=get_context("spawn")) as ex:
        for i, r in enumerate(ex.map(_run, jobs), 1):
            res.append(r)
            if i % max(1, len(jobs) // 10) == 0 or i == len(jobs):
                print(f"  {i}/{len(jobs)} runs done ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    summary = []
    print(f"{'set':40s} {'v_ref':>6s} {'survived':>9s} {'median t_end':>13s} {'mean fitness':>13s} {'speed':>7s}")
    for s in a.sets:
        for v in speeds:
            rs = [r for r in res if r["set"] == s and r["speed"] == v]
            row = {"set": s, "speed": v, "survived": sum(not r["fell"] for r in rs), "n": len(rs),
                   "median_t_end": float(np.median([r["t_end"] for r in rs])),
                   "mean_fitness": float(np.mean([r["fitness"] for r in rs])),
                   "mean_speed": _nanmean([r["mean_speed"] for r in rs])}
            alive = [r for r in rs if not r["fell"]]
            # over the runs that survived: the issue's speed-error and flight bars
            row["mean_speed_survivors"] = float(np.mean([r["mean_speed"] for r in alive])) if alive else None
            row["max_speed_error_survivors"] = (float(max(abs(r["mean_speed"] - v) for r in alive)) if alive
                                                else None)
            row["min_flight_ratio_survivors"] = (float(min(r["flight_ratio"] for r in alive)) if alive else None)
            summary.append(row)
            print(f"{s:40s} {v:6.3f} {row['survived']:4d}/{row['n']:<4d} {row['median_t_end']:13.1f} "
                  f"{row['mean_fitness']:13.1f} {row['mean_speed']:7.3f}")
    print(f"({len(jobs)} runs of {a.duration:.0f} s, torque noise on, {time.perf_counter() - t0:.0f} s wall)")
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps({"summary": summary, "runs": res, "duration": a.duration,
                                            "fidelity": a.fidelity}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
