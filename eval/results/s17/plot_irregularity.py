"""Plot of the session-17 screens (irregularity_screens.csv): share of irregular strides against tracking RMS.

Usage (from the repository root): ``python eval/results/s17/plot_irregularity.py`` writes
eval/results/s17/irregularity_vs_rms.png, and stress_falls.png from stress_screens.csv (hard_screen.py's 120-run
rows: falls against the share of irregular strides under the hard commands). Filled dots: controller options of
the repository; open dots: scratch controller changes (the ``note`` column), tried in a throw-away copy, not kept.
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
    if r["variant"] == "hE":                        # 25 of 40 runs fell, RMS 0.11: in the CSV, not drawn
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

rows = [r for r in csv.DictReader((HERE / "stress_screens.csv").open()) if r["note"] != "probe"]
fig, ax = plt.subplots(figsize=(7, 4.5))
for r in rows:
    x, y = float(r["irregular_strides"]), int(r["falls"])
    scratch = bool(r["note"])
    ax.plot(x, y, "o", mfc="none" if scratch else "C0", mec="C3" if scratch else "C0", ms=6)
    ax.annotate(f"{r['variant']} (RMS {float(r['rms']):.3f})", (x, y), fontsize=7, xytext=(3, 3),
                textcoords="offset points")
ax.set_xlabel("share of strides changing by > 30 ms")
ax.set_ylabel(f"falls in {rows[0]['runs']} runs of 40 s")
ax.set_title("hard commands: 1.4-1.7 m/s, holds of 1-3 s, ramps of 0.3 m/s²")
fig.tight_layout()
fig.savefig(HERE / "stress_falls.png", dpi=110)
print(HERE / "stress_falls.png")
