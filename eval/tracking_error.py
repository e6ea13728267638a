"""Where the tracking error of the law and of trained agents sits: on the command's ramps or in its holds, on the
benchmark's matched measure and against the command itself, and how much of the latter the 1 s trailing mean itself
imposes (the perfect tracker's floor, baselines.rl.tracking_phases).

Runs the law (the zero residual of the benchmark task) and every given run on the same held-out episodes
(``PROTOCOL.heldout_episodes``: the first ``--commands`` commands × ``--noise`` noise seeds), deterministic actions,
and pools each contender's samples (t ≥ 5 s) by phase: ramps, then holds by time since the last change. Writes
``tracking_error.md``, ``.json`` and ``.png`` (each phase's contribution to the mean squared error) to ``--out``.

Usage: ``python -m eval.tracking_error [RUN ...] [--commands 20] [--noise 1] [--workers 2]
[--out runs/tracking_error]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.command_line import add_out_argument, add_workers_argument, positive_int
from baselines.optim.pool import JobFailure, run_jobs
from baselines.rl.protocol import PROTOCOL, TaskSpec
from baselines.rl.tracking_phases import floor_rms, phase_breakdown

LAW = "law"
"""Label of the law (the shipped controller driven by the command)."""


def episode_job(job: dict[str, Any]) -> dict[str, Any]:
    """One (contender, episode): its trace (t, 1 s mean speed, command), tracking RMS and fall."""
    import torch

    from baselines.rl.episodes import run_episode
    from baselines.rl.heldout import load_contender

    torch.set_num_threads(1)
    policy, env = load_contender(job["run_dir"], TaskSpec())
    r = run_episode(policy, env, job["seed"], sim_seed=job["sim_seed"])
    tr = env.unwrapped.sim.trace()
    return {"label": job["label"], "seed": job["seed"], "sim_seed": job["sim_seed"], "fell": r.fell,
            "tracking_rms": r.tracking_rms, "matched_rms": r.matched_rms, "t": tr["t"].tolist(),
            "v_mean": tr["v_mean_1s"].tolist(), "v_cmd": tr["v_cmd"].tolist()}


def analyse(results: Sequence[dict[str, Any]], labels: Sequence[str]) -> dict[str, Any]:
    """Per contender: the pooled phase breakdown, the mean episode RMS and the falls; and the floor of the
    commands (the same episodes for every contender)."""
    out: dict[str, Any] = {"contenders": {}}
    for label in labels:
        rows = [r for r in results if r["label"] == label]
        eps = [(np.asarray(r["t"]), np.asarray(r["v_mean"]), np.asarray(r["v_cmd"])) for r in rows]
        out["contenders"][label] = {"episodes": len(rows), "falls": int(sum(r["fell"] for r in rows)),
                                    "mean_episode_rms": float(np.nanmean([r["tracking_rms"] for r in rows])),
                                    "mean_episode_matched_rms": float(np.nanmean([r["matched_rms"] for r in rows])),
                                    "phases": phase_breakdown(eps),
                                    "matched_phases": phase_breakdown(eps, matched=True)}
    law = [r for r in results if r["label"] == labels[0]]
    out["floor_rms"] = float(np.nanmean([floor_rms(np.asarray(r["t"]), np.asarray(r["v_cmd"])) for r in law]))
    return out


def markdown(report: dict[str, Any], meta: dict[str, Any]) -> str:
    """The breakdown as one table per contender, both measures side by side."""
    lines = [f"# Where the tracking error sits ({meta['episodes']} held-out episodes per contender)", "",
             "Matched error (the benchmark's) = 1 s trailing mean of the speed − 1 s trailing mean of the command; "
             "against the command = 1 s trailing mean of the speed − command [m/s]; samples from 5 s on, pooled over "
             "the episodes. A ramp sample is one where the command changed since the previous sample; holds are "
             "binned by the time since the last change. Floor: the RMS against the command of a robot whose speed "
             f"equals the command at every instant (the trailing mean's lag on ramps): **{report['floor_rms']:.4f} "
             "m/s**; its matched error is 0.", ""]
    for label, c in report["contenders"].items():
        mw, cw = c["matched_phases"]["all"], c["phases"]["all"]
        lines += [f"## {label}: matched RMS {mw['rms']:.4f} m/s (bias {mw['bias']:+.4f}), against the command "
                  f"{cw['rms']:.4f} m/s (bias {cw['bias']:+.4f}), {c['falls']}/{c['episodes']} falls", "",
                  "| phase | share of samples | matched: share of squared error | RMS [m/s] | bias [m/s] | "
                  "against the command: share of squared error | RMS [m/s] | bias [m/s] |",
                  "|---|---|---|---|---|---|---|---|"]
        for name, p in c["phases"].items():
            m = c["matched_phases"].get(name)
            if name == "all" or m is None:
                continue
            lines.append(f"| {name} | {p['share_of_samples']:.2f} | {m['share_of_squared_error']:.2f} | "
                         f"{m['rms']:.4f} | {m['bias']:+.4f} | {p['share_of_squared_error']:.2f} | "
                         f"{p['rms']:.4f} | {p['bias']:+.4f} |")
        lines.append("")
    return "\n".join(lines)


def plot(report: dict[str, Any], path: Path) -> None:
    """Stacked bars: each phase's contribution to the mean squared error, per contender; the matched measure on the
    left, against the command (with the perfect tracker's floor) on the right."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(report["contenders"])
    phases = [p for p in next(iter(report["contenders"].values()))["phases"] if p != "all"]
    fig, axes = plt.subplots(1, 2, figsize=(2.0 + 2.4 * len(labels), 4.0), sharey=True)
    for ax, key, title in ((axes[0], "matched_phases", "matched (the benchmark's)"),
                           (axes[1], "phases", "against the command")):
        bottom = np.zeros(len(labels))
        for k, ph in enumerate(phases):
            ms = np.array([report["contenders"][c][key].get(ph, {}).get("share_of_squared_error", 0.0)
                           * report["contenders"][c][key]["all"]["rms"] ** 2 for c in labels])
            ax.bar(labels, ms, bottom=bottom, color=f"C{k}", label=ph)
            bottom += ms
        ax.set_title(title, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
        ax.tick_params(axis="x", labelsize=7, rotation=15)
    axes[1].axhline(report["floor_rms"] ** 2, color="k", ls="--", lw=1, label="floor (perfect tracker)")
    axes[0].set_ylabel("mean squared error [(m/s)²]")
    axes[1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m eval.tracking_error", description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="*", help="run directories of train.rl / train.linear_policy (the law is always in)")
    ap.add_argument("--commands", type=positive_int, default=20, help="held-out commands (default 20)")
    ap.add_argument("--noise", type=positive_int, default=1, help="noise seeds per command (default 1)")
    add_workers_argument(ap)
    add_out_argument(ap, "tracking_error")
    a = ap.parse_args(argv)
    missing = [r for r in a.runs if not Path(r).is_dir()]
    if missing:
        ap.error(f"no run directory: {', '.join(missing)}")
    return a


def main(argv: list[str] | None = None) -> int:
    a = parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    contenders = [(LAW, None)] + [(Path(r).name, str(r)) for r in a.runs]
    episodes = PROTOCOL.heldout_episodes(n_commands=a.commands, n_noise=a.noise)
    jobs = [{"label": lab, "run_dir": rd, "seed": s, "sim_seed": n} for lab, rd in contenders for s, n in episodes]
    t0 = time.perf_counter()
    done = [0]

    def progress(_job: dict, _res: Any) -> None:
        done[0] += 1
        print(f"  {done[0]}/{len(jobs)} episodes ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)

    results = run_jobs(episode_job, jobs, a.workers, on_result=progress)
    failed = [r.reason for r in results if isinstance(r, JobFailure)]
    if failed:
        print(f"{len(failed)} episodes failed, first: {failed[0]}", file=sys.stderr)
        return 1
    report = analyse(results, [lab for lab, _ in contenders])
    meta = {"episodes": len(episodes), "commands": a.commands, "noise": a.noise, "runs": list(a.runs),
            "wall_s": round(time.perf_counter() - t0, 1)}
    md = markdown(report, meta)
    print(md)
    (out / "tracking_error.md").write_text(md, encoding="utf-8")
    (out / "tracking_error.json").write_text(json.dumps({"meta": meta, **report}, indent=1), encoding="utf-8")
    plot(report, out / "tracking_error.png")
    print(f"wrote {out}/tracking_error.md, .json, .png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
