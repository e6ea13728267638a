"""Session 18: one CSV row per set from ``stress_validate.py`` outputs, with paired differences against a reference.

Usage (from the repository root):
    python eval/results/s18/tabulate_validation.py OUT_CSV REFERENCE_NAME VALIDATE_JSON [VALIDATE_JSON ...]
Per set: runs, falls, stress score, mean RMS, mean irregular share, and, over the runs that neither the set nor the
reference fell in, the mean paired RMS and irregularity differences to the reference with their standard errors.
"""

import csv
import json
import sys

import numpy as np

from coman_run_env.task.stress import stress_score


def se(d: np.ndarray) -> float:
    """Standard error of the mean of ``d`` (NaN for fewer than two values)."""
    return float(d.std(ddof=1) / np.sqrt(len(d))) if len(d) > 1 else float("nan")


def main() -> None:
    out, ref = sys.argv[1], sys.argv[2]
    by: dict[str, dict] = {}
    for path in sys.argv[3:]:
        for r in json.load(open(path)):
            by.setdefault(r["name"], {})[(r["seed"], r["command"])] = r
    rows = []
    for name, runs in by.items():
        s = stress_score(list(runs.values()))
        both = [k for k in runs if k in by[ref] and not runs[k]["fell"] and not by[ref][k]["fell"]]
        d_rms = np.array([runs[k]["rms"] - by[ref][k]["rms"] for k in both])
        d_irr = np.array([runs[k]["irregular"] - by[ref][k]["irregular"] for k in both])
        rows.append({"set": name, "runs": len(runs), "falls": sum(r["fell"] for r in runs.values()),
                     "score": f"{s['score']:.4f}", "rms": f"{s['rms']:.4f}", "irregular": f"{s['irregular']:.4f}",
                     "paired_runs": len(both), f"d_rms_vs_{ref}": f"{d_rms.mean():+.4f}",
                     "d_rms_se": f"{se(d_rms):.4f}", f"d_irregular_vs_{ref}": f"{d_irr.mean():+.4f}",
                     "d_irregular_se": f"{se(d_irr):.4f}"})
    with open(out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    for r in rows:
        print(r)


if __name__ == "__main__":
    main()
