"""RMS of the idealised body (fit_budget.py) on the 60 decompose.py commands, over response times and dead times at
a 1.59 m/s top speed, and combined in quadrature with a wander RMS: where the 0.06 m/s bar lies (session 13).

Usage: python eval/results/rms_budget/bar_map.py eval/results/rms_budget/tracking_lead05_fbup.npz [--out FILE.json]
[--plot FILE.png] [--fit eval/results/rms_budget/fit_budget.json] (the fitted sets are marked on the plot)
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fit_budget import ideal_mean, load_runs, masks, rms_of  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("npz")
    ap.add_argument("--cap", type=float, default=1.59)
    ap.add_argument("--out", default=None)
    ap.add_argument("--plot", default=None)
    ap.add_argument("--fit", default=None)
    a = ap.parse_args()
    runs = load_runs(a.npz)
    ms = masks(runs)
    rows = []
    for d in (0.0, 0.25, 0.5):
        for tau in (0.0, 0.25, 0.5, 0.75, 1.0):
            r = rms_of(runs, ms, lambda x, tau=tau, d=d: ideal_mean(x["vc"], tau, d, a.cap) - x["vc"])
            row = {"dead_time": d, "tau": tau, "rms_ideal": round(r, 4)}
            for w in (0.044, 0.03, 0.02):
                row[f"with_wander_{w}"] = round(float(np.hypot(r, w)), 4)
            rows.append(row)
            print(json.dumps(row), flush=True)
    if a.out:
        Path(a.out).write_text(json.dumps({"cap": a.cap, "rows": rows}, indent=1) + "\n")
    if a.plot:
        plot(rows, a.cap, a.plot, json.loads(Path(a.fit).read_text()) if a.fit else {})
    return 0


def plot(rows: list[dict], cap: float, path: str, fits: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for d, colour in zip((0.0, 0.25, 0.5), ("C0", "C1", "C3"), strict=True):
        rr = [r for r in rows if r["dead_time"] == d]
        taus = [r["tau"] for r in rr]
        ax.plot(taus, [r["rms_ideal"] for r in rr], "-o", color=colour, label=f"idealised body, dead time {d} s")
        ax.plot(taus, [r["with_wander_0.03"] for r in rr], "--", color=colour,
                label=f"  + 0.03 m/s wander, dead time {d} s")
    for name, f in fits.items():
        ax.plot([f["tau"]], [f["rms"]], "k*", ms=10)
        ax.annotate(f"{name}: fit τ {f['tau']} s, d {f['dead_time']} s,\nwander {f['rms_wander']:.3f}",
                    (f["tau"], f["rms"]), textcoords="offset points", xytext=(-60, 8), fontsize=7)
    ax.axhline(0.06, color="k", lw=1)
    ax.text(0.02, 0.061, "bar 0.06 m/s", fontsize=8)
    ax.set_xlabel("response time constant τ [s]")
    ax.set_ylabel("tracking RMS (trailing 1 s mean) [m/s]")
    ax.set_title(f"RMS of an idealised body (top speed {cap} m/s) on 60 random commands")
    ax.legend(fontsize=7, loc="lower right")
    ax.set_ylim(0.02, 0.14)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


if __name__ == "__main__":
    sys.exit(main())
