"""Where in the command each fall of an eval.track run happened: python eval/results/taulead_combo/fall_phase.py
track.json [...]

For every run that ended before its horizon: the fall time, the command then, and what the command did in the 3 s
before the fall: "rise" (it rose, slope > 0.01 m/s²), "fall" (it decreased), "both", or "hold" (constant).
"""
import json
import sys
from collections import Counter

import numpy as np

from coman_run_env.task.speed_profiles import fig3_like, piecewise_random


def phases(path: str) -> list[tuple[float, float, str]]:
    out = []
    for r in json.load(open(path))["runs"]:
        if r["t_end"] >= r["duration"] - 1e-6:
            continue
        t = r["t_end"]
        c = fig3_like() if r["command_seed"] is None else piecewise_random(r["command_seed"])
        slope = np.diff(np.asarray(c(np.arange(max(0.0, t - 3.0), t + 1e-9, 0.01)))) / 0.01
        rise, drop = bool(np.any(slope > 0.01)), bool(np.any(slope < -0.01))
        out.append((round(t, 1), round(float(c(t)), 3),
                    "both" if rise and drop else "rise" if rise else "fall" if drop else "hold"))
    return out


if __name__ == "__main__":
    for p in sys.argv[1:]:
        ph = phases(p)
        print(p, f"{len(ph)} falls", dict(Counter(x[2] for x in ph)))
