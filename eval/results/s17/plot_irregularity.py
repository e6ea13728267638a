"""Plot of the session-17 screens (irregularity_screens.csv): share of irregular strides against tracking RMS.

Usage (from the repository root): ``python eval/results/s17/plot_irregularity.py`` writes
eval/results/s17/irregularity_vs_rms.png. Filled dots: controller options of the repository; open dots: scratch
controller changes (the ``note`` column), tried in a throw-away copy and not kept.
"""
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = Path(__file__).resolve().parent
rows = list(csv.DictReader((HERE / "irregularity_screens.csv").open()))
fig, ax = plt.subplots(figsize=(8, 5.5))
for r in rows:
    x, y = float(r["rms"]), float(r["irregular_strides"])
    if x > 0.1:                                     # hE (25 of 40 runs fell, RMS 0.11): in the CSV, not drawn
        continue
    scratch = bool(r["note"])
    ax.plot(x, y, "o", mfc="none" if scratch else "C0", mec="C3" if scratch else "C0", ms=6)
    ax.annotate(r["variant"], (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
ax.axvline(0.06, color="k", ls="--", lw=0.8)
ax.text(0.0601, ax.get_ylim()[1] * 0.98, "RMS bar", va="top", fontsize=8)
ax.set_xlabel("tracking RMS of the 1 s mean [m/s] (40 runs of 40 s, commands 36000+ × seeds 37000+)")
ax.set_ylabel("share of strides changing by > 30 ms")
ax.set_title("tracking_s16.json with options changed (filled) and scratch changes (open)")
fig.tight_layout()
fig.savefig(HERE / "irregularity_vs_rms.png", dpi=110)
print(HERE / "irregularity_vs_rms.png")
