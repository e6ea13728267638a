"""Session 17 stress screen on hard commands: falls of controller-option variants under fast-changing fast commands.

The falls of the lead sets gather 1–3 s after the ramps of the commands with the most changes and the fastest
running. This screen runs only such commands: ``piecewise_random(seed=38000 + j, v_min=1.4, v_max=1.7,
segment_duration=(1, 3))`` (holds of 1–3 s instead of 2–6 s, the same ramps of 0.145 m/s²), j < COMMANDS, × noise
seeds 39000 + k, k < SEEDS, DURATION s each, torque noise on. Every variant runs the same runs. Per run: fell, t_fall,
and the tracking RMS against the command.

Usage (from the repository root):
    python eval/results/s17/hard_screen.py VARIANTS_JSON COMMANDS SEEDS DURATION OUT_JSON [ACCELERATION]
with VARIANTS_JSON = '{"name": ["assets/params/FILE.json", {"option": value, ...}, {"param": value, ...}], ...}'
(``with_options`` keywords, then optionally ``replace`` values of controller parameters).
"""

import json
import sys

sys.path.insert(0, ".")

from irregularity_screen import report, run_all  # noqa: E402  (this script's folder is on sys.path)

from eval.track import analyse_trace  # noqa: E402

HARD = {"v_min": 1.4, "v_max": 1.7, "segment_duration": (1.0, 3.0)}
if len(sys.argv) > 6:                                   # optional 6th argument: the ramps' acceleration [m/s²]
    HARD["max_acceleration"] = float(sys.argv[6])


def run(job: dict) -> dict:
    from coman_run_env import simulate
    from coman_run_env.params import ControllerParams
    from coman_run_env.task.speed_profiles import piecewise_random

    p = ControllerParams.load(job["params"])
    if job["opts"]:
        p = p.with_options(**job["opts"])
    if job.get("values"):
        p = p.replace(**job["values"])
    cmd = piecewise_random(seed=job["command_seed"], duration=job["duration"], **HARD)
    r = simulate(p, cmd, duration=job["duration"], seed=job["seed"])
    a = analyse_trace(r.trace, r.t_fall)
    return dict(job, fell=bool(r.fell), t_fall=r.t_fall, rms=a["rms"], frac=a["irregular_strides"])


def main() -> None:
    variants = json.loads(sys.argv[1])
    n_cmd, n_seed, duration = int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
    jobs = [dict(name=name, params=spec[0], opts=spec[1], values=spec[2] if len(spec) > 2 else {},
                 command_seed=38000 + j, seed=39000 + k, duration=duration)
            for name, spec in variants.items() for j in range(n_cmd) for k in range(n_seed)]
    report(variants, run_all(run, jobs, sys.argv[5]))


if __name__ == "__main__":
    main()
