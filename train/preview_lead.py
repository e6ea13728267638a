"""The preview track's reference: the law plus a lead read from the command preview, chosen by a small grid search.

:class:`baselines.rl.policies.PreviewLeadPolicy` adds r = offset + gain·(v_cmd(t + horizon) − v_cmd(t)) [m/s] to the
law's reference (the ``speed_residual`` action mode with ``command_preview``). Every (offset, gain, horizon) of the
grid and the law run on the same model-selection episodes (the protocol's ``eval`` seeds, never the held-out ones);
the choice is the smallest mean paired difference in the benchmark's tracking RMS (the matched error of the 1 s
means, :func:`baselines.rl.metrics.matched_tracking_rms`) against the law among the candidates whose mean paired
fitness difference is not negative (the law itself if none). Its simulated time is the run's budget.

Usage::

    python -m train.preview_lead --episodes 20 --workers 2 --out runs/preview_lead-speed_residual

The run directory: ``config.json`` (``"algo": "preview_lead"``, the task, the chosen numbers), ``budget.json`` (its
simulated and wall seconds) and ``grid.json`` (every candidate's paired differences); ``eval.compare`` and
``eval.compare --benchmark`` score it like a trained run.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from baselines.rl.preview import PREVIEW_ALGO, preview_task
from baselines.rl.protocol import PROTOCOL, TaskSpec


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m train.preview_lead", description=__doc__.splitlines()[0])
    ap.add_argument("--offsets", default="0,0.015", help="constant residuals to try [m/s], comma-separated")
    ap.add_argument("--gains", default="0,0.25,0.5,1", help="lead gains to try [-], comma-separated")
    ap.add_argument("--horizons", default="0.5,1", help="look-aheads to try [s] (of the preview times)")
    ap.add_argument("--episodes", type=int, default=20, help="model-selection episodes (the protocol's eval seeds)")
    ap.add_argument("--fidelity", choices=("paper", "fast"), default="paper")
    ap.add_argument("--duration", type=float, default=70.0, help="episode horizon [s]")
    ap.add_argument("--workers", type=int, default=0, help="worker processes (0: this one)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error("--episodes must be at least 1")
    return args


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x.strip()]


def candidates(args: argparse.Namespace) -> list[tuple[float, float, float]]:
    """The law (0, 0, longest horizon) first, then every other (offset, gain, horizon) of the grid (with gain 0 the
    horizon does not matter: those are tried once)."""
    longest = max(_floats(args.horizons))
    grid = [(o, g, h if g else longest) for o, g, h in itertools.product(_floats(args.offsets), _floats(args.gains),
                                                                          _floats(args.horizons))]
    law = (0.0, 0.0, longest)
    return [law, *(c for c in dict.fromkeys(grid) if c != law)]


def episode_job(job: dict[str, Any]) -> dict[str, Any]:
    """One model-selection episode of one candidate: its fitness, matched tracking RMS, tracking RMS against the
    command, fall, simulated seconds."""
    from baselines.rl.episodes import run_episode
    from baselines.rl.preview import preview_policy

    policy, env = preview_policy(job["task"], *job["candidate"])
    r = run_episode(policy, env, job["seed"])
    return {"fitness": r.fitness, "rms": r.matched_rms, "rms_cmd": r.tracking_rms, "fell": r.fell, "sim_s": r.t_end}


def score(cands: list[tuple], res: list[dict], n_eps: int) -> list[dict[str, Any]]:
    """Per candidate: mean fitness and RMS, and the mean paired differences against the law (candidate 0)."""
    law = res[:n_eps]
    rows = []
    for i, c in enumerate(cands):
        mine = res[i * n_eps:(i + 1) * n_eps]
        rows.append({"offset": c[0], "gain": c[1], "horizon": c[2],
                     "fitness": float(np.mean([r["fitness"] for r in mine])),
                     "rms": float(np.nanmean([r["rms"] for r in mine])),
                     "rms_cmd": float(np.nanmean([r["rms_cmd"] for r in mine])),
                     "d_fitness": float(np.mean([m["fitness"] - b["fitness"] for m, b in zip(mine, law, strict=True)])),
                     "d_rms": float(np.nanmean([m["rms"] - b["rms"] for m, b in zip(mine, law, strict=True)])),
                     "d_rms_cmd": float(np.nanmean([m["rms_cmd"] - b["rms_cmd"]
                                                    for m, b in zip(mine, law, strict=True)])),
                     "falls": int(sum(r["fell"] for r in mine))})
    return rows


def choose(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The row with the smallest paired RMS difference among those with a non-negative paired fitness difference
    (row 0, the law, qualifies by definition)."""
    ok = [r for r in rows if r["d_fitness"] >= 0.0]
    return min(ok, key=lambda r: r["d_rms"] if np.isfinite(r["d_rms"]) else np.inf)


def main(argv: list[str] | None = None) -> int:
    from baselines.optim.pool import JobFailure, run_jobs

    args = parse_args(argv)
    out = Path(args.out)
    if (out / "config.json").exists():
        raise SystemExit(f"{out} already holds a run; choose another --out")
    task: TaskSpec = preview_task(fidelity=args.fidelity, duration=args.duration)
    cands = candidates(args)
    seeds = PROTOCOL.seeds("eval", args.episodes)
    jobs = [{"task": task, "candidate": c, "seed": s} for c in cands for s in seeds]
    done = [0]
    t0 = time.time()

    def progress(job: dict, r: dict) -> None:
        done[0] += 1
        if done[0] % len(seeds) == 0 or done[0] == len(jobs):
            print(f"  {done[0]}/{len(jobs)} episodes ({time.time() - t0:.0f} s)", flush=True)

    print(f"{len(cands)} candidates x {len(seeds)} model-selection episodes", flush=True)
    res = run_jobs(episode_job, jobs, args.workers, on_result=progress)
    bad = [r.reason for r in res if isinstance(r, JobFailure)]
    if bad:
        raise RuntimeError(f"{len(bad)} episodes failed, first: {bad[0]}")
    rows = score(cands, res, len(seeds))
    best = choose(rows)
    for r in rows:
        mark = "  <- chosen" if r is best else ""
        print(f"offset {r['offset']:+.3f} gain {r['gain']:.2f} horizon {r['horizon']:.1f}: RMS {r['rms']:.4f} "
              f"(paired {r['d_rms']:+.4f}; against the command {r['d_rms_cmd']:+.4f}), fitness {r['fitness']:.1f} "
              f"(paired {r['d_fitness']:+.1f}), "
              f"falls {r['falls']}{mark}", flush=True)
    out.mkdir(parents=True, exist_ok=True)
    (out / "grid.json").write_text(json.dumps({"seeds": list(seeds), "rows": rows}, indent=1))
    budget = {"train_sim_seconds": float(sum(r["sim_s"] for r in res)), "wall_seconds": time.time() - t0}
    sim_s = budget["train_sim_seconds"]
    (out / "budget.json").write_text(json.dumps(budget))
    (out / "config.json").write_text(json.dumps({
        "algo": PREVIEW_ALGO, "task": task.to_dict(), "policy": {k: best[k] for k in ("offset", "gain", "horizon")},
        "budget": budget, "args": vars(args)}, indent=1))
    print(f"{out}: offset {best['offset']:+.3f} m/s, gain {best['gain']:.2f}, horizon {best['horizon']:.1f} s "
          f"({sim_s:.0f} simulated s)", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
