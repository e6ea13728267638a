"""Session 18: per-generation summary and plot of a stress-objective run's ``evaluations.csv``.

Usage (from the repository root):
    python eval/results/s18/summarise_run.py RUN_DIR OUT_STEM
writes OUT_STEM.csv (per generation: mean and best score, mean RMS, irregular share and survival of the
population) and OUT_STEM.png (the four against the generation).
"""

import csv
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

KEYS = ("fitness", "rms", "irregular", "survival")


def main() -> None:
    rows = list(csv.DictReader(open(f"{sys.argv[1]}/evaluations.csv")))
    by_gen: dict[int, list[dict]] = defaultdict(list)
    for r in rows:
        by_gen[int(r["generation"])].append(r)
    table = []
    for g in sorted(by_gen):
        vals = {k: np.array([float(r[k]) for r in by_gen[g]]) for k in KEYS}
        table.append({"generation": g, "n": len(by_gen[g]), "score_mean": np.nanmean(vals["fitness"]),
                      "score_best": np.nanmax(vals["fitness"]), "rms_mean": np.nanmean(vals["rms"]),
                      "irregular_mean": np.nanmean(vals["irregular"]), "survival_mean": np.nanmean(vals["survival"])})
    stem = sys.argv[2]
    with open(f"{stem}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(table[0]))
        w.writeheader()
        for t in table:
            w.writerow({k: (f"{v:.5f}" if isinstance(v, float) else v) for k, v in t.items()})
    g = [t["generation"] for t in table]
    fig, ax = plt.subplots(2, 2, figsize=(9, 6), sharex=True)
    ax[0, 0].plot(g, [t["score_mean"] for t in table], label="population mean")
    ax[0, 0].plot(g, [t["score_best"] for t in table], label="generation best")
    ax[0, 0].set_ylabel("stress score")
    ax[0, 0].legend()
    for a, key, label in ((ax[0, 1], "survival_mean", "runs survived (share)"),
                          (ax[1, 0], "rms_mean", "tracking RMS [m/s]"),
                          (ax[1, 1], "irregular_mean", "irregular strides (share)")):
        a.plot(g, [t[key] for t in table])
        a.set_ylabel(label)
    for a in ax[1]:
        a.set_xlabel("generation (each on its own common seeds)")
    fig.suptitle("CMA-ES on the stress objective from tracking_s16.json (population means)")
    fig.tight_layout()
    fig.savefig(f"{stem}.png", dpi=110)


if __name__ == "__main__":
    main()
