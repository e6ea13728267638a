"""Session 18 validation of stress-optimised sets on held-out stress runs (``simulation.stress_evaluate``).

Each set runs the same runs: seeds 40000 + k (k < SEEDS), each with one constant 1.3 m/s run and COMMANDS stress
commands (1.4–1.7 m/s, holds 1–3 s, ramps 0.3 m/s²), DURATION s, torque noise on. The optimiser's seeds are 32-bit
hashes of its run seed, so these runs are not among the ones it was scored on.

Usage (from the repository root):
    python eval/results/s18/stress_validate.py SETS_JSON SEEDS COMMANDS DURATION OUT_JSON
with SETS_JSON = '{"name": "path/to/params.json", ...}'. Prints one line per set: falls, stress score, mean RMS and
irregular share, and writes every run to OUT_JSON.
"""

import json
import sys
from multiprocessing import get_context

import numpy as np

SEED_BASE = 40000


def run(job: dict) -> list[dict]:
    from coman_run_env.params import ControllerParams
    from coman_run_env.simulation import stress_evaluate

    _, runs = stress_evaluate(ControllerParams.load(job["params"]), speeds=(1.3,), seeds=(job["seed"],),
                              duration=job["duration"], random_commands=job["commands"])
    return [dict(r, name=job["name"]) for r in runs]


def main() -> None:
    from coman_run_env.task.stress import stress_score

    sets = json.loads(sys.argv[1])
    n_seed, n_cmd, duration = int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
    jobs = [dict(name=name, params=path, seed=SEED_BASE + k, commands=n_cmd, duration=duration)
            for name, path in sets.items() for k in range(n_seed)]
    with get_context("spawn").Pool(2) as pool:
        res = [r for rs in pool.map(run, jobs, chunksize=1) for r in rs]
    with open(sys.argv[5], "w") as f:
        json.dump(res, f)
    for name in sets:
        rs = [r for r in res if r["name"] == name]
        s = stress_score(rs)
        print(f"{name}: falls {sum(r['fell'] for r in rs)}/{len(rs)} score {s['score']:.4f} rms {s['rms']:.4f} "
              f"irregular {s['irregular']:.4f} horizon {s['horizon']:.4f} "
              f"stress-only rms {np.nanmean([r['rms'] for r in rs if r['command'].startswith('stress')]):.4f}",
              flush=True)


if __name__ == "__main__":
    main()
