"""Split each set's tracking RMS into response (lag and top speed) and wander (session 13 diagnostic).

Reads the traces written by decompose.py (FILE.npz). For each set it fits one idealised body to all its runs: the
speed is a first-order lag (time constant tau [s], dead time d [s]) of min(command, cap) [m/s], and its trailing 1 s
mean is compared with the real trailing 1 s mean (t >= 5 s, running samples; least squares over a grid). Then
  rms_ideal      = RMS of the fitted idealised body against the command (what its response alone costs),
  rms_wander     = RMS of real minus idealised trailing mean (what the fit does not explain),
  rms_no_cap     = the idealised body with the fitted tau and d but no top speed,
  rms_no_lag     = the idealised body with the fitted cap but tau = d = 0 (the trailing mean's own lag remains).

Usage: python eval/results/rms_budget/fit_budget.py FILE.npz [FILE.npz ...] [--out FILE.json]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from eval.track_bound import first_order_lag, trailing_mean

DT = 0.01          # trace sample period [s]
N_MEAN = 100       # samples in the trailing 1 s mean


def load_runs(path: str) -> list[dict]:
    z = np.load(path)
    keys = sorted({k.rsplit("_", 1)[0] for k in z.files})
    return [{"t": z[f"{k}_t"], "vm": z[f"{k}_vm"], "vc": z[f"{k}_vc"]} for k in keys]


def ideal_mean(vc: np.ndarray, tau: float, d: float, cap: float) -> np.ndarray:
    u = np.minimum(vc, cap)
    shift = int(round(d / DT))
    if shift:
        u = np.concatenate((np.full(shift, u[0]), u[:-shift]))
    return trailing_mean(first_order_lag(u, tau, DT), N_MEAN)


def masks(runs: list[dict]) -> list[np.ndarray]:
    return [(r["t"] >= 5.0) & np.isfinite(r["vm"]) for r in runs]


def rms_of(runs, ms, fn) -> float:
    num = sum(float(np.sum((fn(r)[m]) ** 2)) for r, m in zip(runs, ms, strict=True))
    return float(np.sqrt(num / sum(int(m.sum()) for m in ms)))


def fit(runs: list[dict]) -> dict:
    ms = masks(runs)
    best = None
    for cap in np.arange(1.50, 1.721, 0.01):
        for tau in np.arange(0.0, 3.01, 0.1):
            for d in np.arange(0.0, 0.81, 0.1):
                e = rms_of(runs, ms, lambda r, tau=tau, d=d, cap=cap: r["vm"] - ideal_mean(r["vc"], tau, d, cap))
                if best is None or e < best[0]:
                    best = (e, float(cap), float(tau), float(d))
    e, cap, tau, d = best
    return {"runs": len(runs), "cap": round(cap, 3), "tau": round(tau, 2), "dead_time": round(d, 2),
            "rms": rms_of(runs, ms, lambda r: r["vm"] - r["vc"]),
            "rms_ideal": rms_of(runs, ms, lambda r: ideal_mean(r["vc"], tau, d, cap) - r["vc"]),
            "rms_wander": e,
            "rms_no_cap": rms_of(runs, ms, lambda r: ideal_mean(r["vc"], tau, d, np.inf) - r["vc"]),
            "rms_no_lag": rms_of(runs, ms, lambda r: ideal_mean(r["vc"], 0.0, 0.0, cap) - r["vc"]),
            "rms_perfect": rms_of(runs, ms, lambda r: ideal_mean(r["vc"], 0.0, 0.0, np.inf) - r["vc"])}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("files", nargs="+")
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    out = {}
    for f in a.files:
        out[Path(f).stem] = fit(load_runs(f))
        print(Path(f).stem, json.dumps(out[Path(f).stem]), flush=True)
    if a.out:
        Path(a.out).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
