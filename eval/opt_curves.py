"""Learning curves of optimisation runs: best-so-far and generation-mean fitness against simulated seconds.

Runs are compared at a matched budget: the best fitness each had found once it had spent the smallest total
simulated time among them (simulated seconds are the cost unit: a run whose candidates fall early spends less per
evaluation). Reads each run's ``evaluations.csv`` (``train.optimize --out``) or ``evaluations.csv.gz``.

Usage::

    python -m eval.opt_curves runs/optimize/cma_tracking runs/optimize/pso_tracking [--out runs/opt_curves]
"""

from __future__ import annotations

import argparse
import csv
import gzip
import json
import sys
from pathlib import Path

import numpy as np

from baselines.command_line import add_out_argument


def load_curve(run_dir: Path) -> dict[str, np.ndarray]:
    """Per evaluation in completion order: cumulative simulated seconds, fitness, best so far, generation."""
    path = run_dir / "evaluations.csv"
    if not path.exists() and path.with_suffix(".csv.gz").exists():
        path = path.with_suffix(".csv.gz")              # as committed under eval/results/opt/
    if not path.exists():
        raise FileNotFoundError(f"{path} does not exist (not a train.optimize run folder?)")
    with (gzip.open(path, "rt") if path.suffix == ".gz" else open(path)) as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise ValueError(f"{path} holds no evaluations yet")
    gen = np.array([int(r["generation"]) for r in rows])
    fit = np.array([float(r["fitness"]) if r["ok"] in ("1", "True", "true") else np.nan for r in rows])
    sim = np.cumsum([float(r["sim_seconds"] or 0.0) for r in rows])
    best = np.fmax.accumulate(np.where(np.isnan(fit), -np.inf, fit))
    return {"sim_seconds": sim, "fitness": fit, "best": best, "generation": gen}


def best_at(curve: dict[str, np.ndarray], budget: float) -> float:
    """Best fitness found within ``budget`` simulated seconds."""
    k = int(np.searchsorted(curve["sim_seconds"], budget, side="right"))
    return float(curve["best"][k - 1]) if k > 0 else float("nan")


def summarise(curves: dict[str, dict[str, np.ndarray]]) -> dict:
    budget = min(float(c["sim_seconds"][-1]) for c in curves.values())
    out = {"matched_budget_sim_seconds": budget, "runs": {}}
    for name, c in curves.items():
        k = int(np.searchsorted(c["sim_seconds"], budget, side="right"))
        out["runs"][name] = {"evaluations": int(len(c["fitness"])), "sim_seconds": float(c["sim_seconds"][-1]),
                             "generations": int(c["generation"].max()) + 1, "best": float(c["best"][-1]),
                             "best_at_matched_budget": best_at(c, budget), "evaluations_at_matched_budget": k}
    return out


def plot(curves: dict[str, dict[str, np.ndarray]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for name, c in curves.items():
        (line,) = ax.plot(c["sim_seconds"] / 1e3, c["best"], label=f"{name}: best so far")
        gens = np.unique(c["generation"])
        g_sim = [c["sim_seconds"][c["generation"] == g][-1] / 1e3 for g in gens]
        g_mean = [np.nanmean(c["fitness"][c["generation"] == g]) for g in gens]
        ax.plot(g_sim, g_mean, ".", color=line.get_color(), alpha=0.6, label=f"{name}: generation mean")
    ax.set_xlabel("simulated time spent [10³ s]")
    ax.set_ylabel("fitness (mean over the evaluation's runs)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m eval.opt_curves", description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="train.optimize run folders")
    add_out_argument(ap, "opt_curves")
    a = ap.parse_args(argv)
    try:
        curves = {r.name: load_curve(r) for r in a.runs}
    except (FileNotFoundError, ValueError) as e:
        ap.error(str(e))
    summary = summarise(curves)
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "opt_curves.json").write_text(json.dumps(summary, indent=1) + "\n")
    plot(curves, a.out / "opt_curves.png")
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
