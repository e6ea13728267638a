"""Session 17 screen: falls, tracking RMS and stride irregularity of controller-option variants, paired runs.

Every variant runs the same 40 runs: piecewise-random commands 36000 + j (j < COMMANDS) × noise seeds 37000 + k
(k < SEEDS), DURATION s each, torque noise on (the evaluation's conditions). Per run: fell, RMS of the trailing 1 s
mean against the command (``eval.track.analyse_trace``), and ``eval.track.step_irregularity``: mean stride-duration
change (``irr``, s) and the share of strides that change by more than 30 ms (``frac``).

Usage (from the repository root):
    python eval/results/s17/irregularity_screen.py VARIANTS_JSON COMMANDS SEEDS DURATION OUT_JSON
with VARIANTS_JSON = '{"name": ["assets/params/FILE.json", {"option": value, ...}], ...}' (``with_options`` keywords).
Prints one summary line per variant and writes every run to OUT_JSON.
"""

import json
import sys
from multiprocessing import get_context

import numpy as np

sys.path.insert(0, ".")

from eval.track import analyse_trace, make_command  # noqa: E402


def run(job: dict) -> dict:
    from coman_run_env import simulate
    from coman_run_env.params import ControllerParams

    p = ControllerParams.load(job["params"])
    if job["opts"]:
        p = p.with_options(**job["opts"])
    r = simulate(p, make_command(job), duration=job["duration"], seed=job["seed"])
    a = analyse_trace(r.trace, r.t_fall)
    return dict(job, fell=bool(r.fell), t_fall=r.t_fall, irr=a["stride_change"], frac=a["irregular_strides"],
                rms=a["rms"])


def run_all(run_fn, jobs: list[dict], out_path: str) -> list[dict]:
    """``run_fn`` over ``jobs`` in a 2-process spawn pool; every result written to ``out_path`` (JSON)."""
    with get_context("spawn").Pool(2) as pool:
        res = pool.map(run_fn, jobs, chunksize=1)
    with open(out_path, "w") as f:
        json.dump(res, f)
    return res


def report(variants: dict, res: list[dict]) -> None:
    """One line per variant: falls, mean RMS and mean share of irregular strides (and mean stride change)."""
    for name in variants:
        rs = [r for r in res if r["name"] == name]
        line = f"{name} falls {sum(r['fell'] for r in rs)} / {len(rs)}"
        for key, label in (("irr", "irr"), ("frac", "frac>30ms"), ("rms", "rms")):
            if key in rs[0]:
                line += f" {label} {np.nanmean([r[key] for r in rs]):.4f}"
        print(line, flush=True)


def main() -> None:
    variants = json.loads(sys.argv[1])
    n_cmd, n_seed, duration = int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
    jobs = [dict(name=name, params=pf, opts=opts, command=f"rand{j:02d}", command_seed=36000 + j, seed=37000 + k,
                 duration=duration)
            for name, (pf, opts) in variants.items() for j in range(n_cmd) for k in range(n_seed)]
    report(variants, run_all(run, jobs, sys.argv[5]))


if __name__ == "__main__":
    main()
