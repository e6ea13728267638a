"""Where the tracking RMS comes from (session 13 diagnostic).

Runs one parameter set on piecewise-random commands (as eval.track) and splits the squared error of the trailing
1 s mean against the command (t >= 5 s, while running) into phases: within ``--window`` s after a command rise,
after a command drop, and holds (everything else). Also the hold part's bias and spread, and the part where the
command lies above ``--top`` m/s. Contributions are shares of the mean squared error, so they add up to RMS².

Usage: python eval/results/rms_budget/decompose.py PARAMS.json [--seeds 3] [--commands 20] [--seed-base 97000]
[--command-seed-base 86000] [--window 3] [--out FILE.json] (also writes the traces to FILE.npz)
"""
from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np


def run_one(job: dict) -> dict:
    from coman_run_env import ControllerParams, simulate
    from coman_run_env.task.speed_profiles import piecewise_random

    p = ControllerParams.load(job["params"], fidelity="paper")
    cmd = piecewise_random(seed=job["cseed"], v_min=1.25, v_max=1.70, duration=70.0)
    r = simulate(p, cmd, duration=70.0, seed=job["seed"], fidelity="paper", torque_noise=True)
    tr = r.trace
    return {"job": job, "fell": bool(r.fell), "t": tr["t"], "vm": tr["v_mean_1s"], "vc": tr["v_cmd"],
            "vref": tr["v_ref"]}


def phases(t: np.ndarray, vc: np.ndarray, window: float) -> np.ndarray:
    """0 hold, 1 within ``window`` s after a rise, 2 after a drop."""
    ph = np.zeros(len(t), dtype=int)
    d = np.diff(vc)
    for i in np.nonzero(np.abs(d) > 1e-9)[0]:
        t0 = t[i + 1]
        m = (t >= t0) & (t < t0 + window)
        ph[m] = 1 if d[i] > 0 else 2
    return ph


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("params")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--commands", type=int, default=20)
    ap.add_argument("--seed-base", type=int, default=97000)
    ap.add_argument("--command-seed-base", type=int, default=86000)
    ap.add_argument("--window", type=float, default=3.0)
    ap.add_argument("--top", type=float, default=1.6)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    jobs = [{"params": a.params, "seed": a.seed_base + k, "cseed": a.command_seed_base + j}
            for j in range(a.commands) for k in range(a.seeds)]
    with ProcessPoolExecutor(a.workers, mp_context=get_context("spawn")) as ex:
        res = list(ex.map(run_one, jobs))
    sq = {0: [], 1: [], 2: []}
    top_sq, hold_err, hold_low, n_tot, per_run = [], [], [], 0, []
    for r in res:
        t, vm, vc = r["t"], r["vm"], r["vc"]
        m = (t >= 5.0) & np.isfinite(vm) & np.isfinite(vc)
        ph = phases(t, vc, a.window)
        e = vm - vc
        n_tot += int(m.sum())
        per_run.append(float(np.sqrt(np.mean(e[m] ** 2))))
        for k in sq:
            sq[k].append(e[m & (ph == k)] ** 2)
        hold_err.append(e[m & (ph == 0)])
        hold_low.append(e[m & (ph == 0) & (vc <= a.top - 0.03)])
        top_sq.append(e[m & (vc > a.top)] ** 2)
    total = sum(float(np.sum(np.concatenate(v))) for v in sq.values()) / n_tot
    he = np.concatenate(hold_err)
    hl = np.concatenate(hold_low)
    out = {"params": a.params, "runs": len(res), "falls": sum(r["fell"] for r in res),
           "rms": float(np.sqrt(total)), "rms_per_run_mean": float(np.mean(per_run)),
           "share_of_msq": {name: float(np.sum(np.concatenate(sq[k])) / n_tot / total)
                            for k, name in ((0, "hold"), (1, "after_rise"), (2, "after_drop"))},
           "time_fraction": {name: float(len(np.concatenate(sq[k])) / n_tot)
                             for k, name in ((0, "hold"), (1, "after_rise"), (2, "after_drop"))},
           "hold_bias": float(he.mean()), "hold_sd": float(he.std()),
           "hold_below_top_bias": float(hl.mean()), "hold_below_top_sd": float(hl.std()),
           "hold_below_top_time_fraction": float(len(hl) / n_tot),
           "share_cmd_above_top": float(np.sum(np.concatenate(top_sq)) / n_tot / total),
           "window_s": a.window, "top": a.top}
    print(json.dumps(out, indent=1))
    if a.out:
        Path(a.out).write_text(json.dumps(out, indent=1) + "\n")
        np.savez_compressed(Path(a.out).with_suffix(".npz"), **{f"{r['job']['cseed']}_{r['job']['seed']}_{k}": r[k]
                            for r in res for k in ("t", "vm", "vc", "vref")})
    return 0


if __name__ == "__main__":
    sys.exit(main())
