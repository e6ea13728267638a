"""Gait features against measured speed (the paper's Fig. 5), ours beside the original's.

Constant commands at each ``--speeds`` value, ``--seeds`` torque-noise seeds (90000 + k, never used by optimisation)
× ``--duration`` s each. From every run's ``SimResult.features`` (docs/fitness.md#gait-features): stride frequency [Hz],
stride length
[m], flight ratio [%] and energy of the 16 sagittal leg muscles per kg and metre [J/(kg·m)], against the measured
speed ``features["speed"]`` (waist displacement from x = 10 m to 30 m over the elapsed time; if that is NaN — a short
or slow run — the mean trace ``v`` over the analysis time window instead, flagged ``speed_fallback`` in the JSON).

Runs are kept as in the original evaluation (docs/fitness.md#gait-features): |v̄ − v_ref| ≤ 0.1 m/s and t_end ≥ duration
− 0.5 s;
per speed we report mean ± population std over the kept runs and how many were kept (the original repeated runs
until 10 were kept; here the number of seeds is fixed, so fewer may be).

Outputs (``--out``, default ``runs/features``): ``features.json`` (rewritten after every finished run; failed runs
recorded with their error; ``"complete": false`` until the end), ``features.md`` (ours beside the paper's, per
v_ref), ``features_fig5.png`` (four panels against the measured speed, ours with error bars, the original's
docs/results.md#the-originals-published-results values).

Usage: ``python -m eval.features [--params NAME|PATH] [--speeds 1.25:1.6:0.05] [--seeds 10] [--duration 30]
[--workers auto] [--fidelity paper] [--out runs/features]``. Exit status 0, 1 if any run failed (recorded in the JSON),
2 for bad arguments.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from baselines.analysis.gait import (
    ACCEPT,
    FEATURES,
    PAPER_FIG5,
    SIM_KEYS,
    accepted,
    analysis_window,
    measured_speed,
    paper_row,
)
from baselines.analysis.tracking import SEEDS
from baselines.command_line import (
    add_params_argument,
    add_run_arguments,
    add_seeds_argument,
    announce_compilation,
    check_params,
    failure_printer,
    load_params,
    physics_options,
    positive_seconds,
    repo_relative,
    write_json,
)
from baselines.optim.pool import run_jobs
from coman_run_env.task.speed_profiles import parse_speeds


def _run(job: dict) -> dict:
    from coman_run_env import simulate
    from coman_run_env.task.speed_profiles import constant

    p = load_params(job["params"], job["fidelity"])
    r = simulate(p, constant(job["v_ref"]), duration=job["duration"], seed=job["seed"], fidelity=job["fidelity"],
                 torque_noise=True, **physics_options(job))
    speed, fallback = measured_speed(r.features.get("speed", float("nan")), r.trace["t"], r.trace["v"],
                                     analysis_window(job["duration"]))
    out = {**job, "fell": bool(r.fell), "t_end": float(r.t_end), "status": int(r.status), "speed": speed,
           "speed_fallback": fallback, "raw_features": dict(r.features)}
    for f in FEATURES:
        out[f.key] = float(r.features.get(SIM_KEYS[f.key], float("nan"))) * f.scale
    out["kept"] = accepted(speed, job["v_ref"], out["t_end"], job["duration"])
    return out


def _mean_std(values: list[float]) -> dict[str, float | int]:
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    nan = float("nan")
    return {"mean": float(v.mean()) if v.size else nan, "std": float(v.std()) if v.size else nan, "n": int(v.size)}


def summarise(runs: list[dict], speeds: tuple[float, ...]) -> list[dict]:
    """Per v_ref: kept / total runs and mean ± population std of the speed and each feature over the kept runs."""
    rows = []
    for v in speeds:
        rs = [r for r in runs if abs(r["v_ref"] - v) < 1e-9]
        kept = [r for r in rs if r["kept"]]
        row = {"v_ref": v, "n_runs": len(rs), "n_kept": len(kept), "n_survived": sum(not r["fell"] for r in rs),
               "speed": _mean_std([r["speed"] for r in kept])}
        for f in FEATURES:
            row[f.key] = _mean_std([r[f.key] for r in kept])
        pr = paper_row(v)
        row["paper"] = pr._asdict() if pr else None
        rows.append(row)
    return rows


def _ms(d: dict, digits: int) -> str:
    return "n/a" if not math.isfinite(d["mean"]) else f"{d['mean']:.{digits}f} ± {d['std']:.{digits}f}"


_DIGITS = {"speed": 4, "stride_frequency": 4, "stride_length": 4, "flight_pct": 2, "energy": 4}


def markdown_table(rows: list[dict], config: dict) -> str:
    """Markdown: per v_ref, ours (mean ± std over kept runs) beside the original's
    (docs/results.md#the-originals-published-results)."""
    lines = ["# Gait features vs speed (Fig. 5): ours vs the original\n",
             f"params `{config['params_arg']}`, fidelity {config['fidelity']}, {config['seeds']} noisy seeds × "
             f"{config['duration']:g} s per v_ref (seeds {SEEDS.features_run}+k); kept = |v̄ − v_ref| ≤ "
             f"{ACCEPT.max_speed_error} m/s and t_end ≥ duration − {ACCEPT.end_margin} s "
             f"(docs/fitness.md#gait-features). "
             "Original: 10 accepted 30 s runs per v_ref, docs/results.md#the-originals-published-results. Mean ± "
             "population std.\n",
             "| v_ref | kept | speed [m/s] ours | orig | stride freq [Hz] ours | orig | stride length [m] ours | orig "
             "| flight [%] ours | orig | energy [J/(kg·m)] ours | orig |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        p = row["paper"]
        cells = [f"{row['v_ref']:.2f}", f"{row['n_kept']}/{row['n_runs']}"]
        for key, pf in (("speed", "speed"), *((f.key, f.paper_field) for f in FEATURES)):
            d = _DIGITS[key]
            cells.append(_ms(row[key], d))
            cells.append(f"{p[pf]:.{d}f} ± {p[pf + '_std']:.{d}f}" if p else "—")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot_fig5(rows: list[dict], path: Path, title: str) -> None:
    """Four panels against the measured speed: ours (error bars both ways) and the original's PAPER_FIG5 values."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    for ax, f in zip(axes.ravel(), FEATURES, strict=True):
        ax.errorbar([r.speed for r in PAPER_FIG5], [getattr(r, f.paper_field) for r in PAPER_FIG5],
                    xerr=[r.speed_std for r in PAPER_FIG5],
                    yerr=[getattr(r, f.paper_field + "_std") for r in PAPER_FIG5],
                    fmt="s--", color="0.4", ms=4, capsize=2, lw=1, label="original (REF. §2.1)")
        ok = [r for r in rows if math.isfinite(r["speed"]["mean"]) and math.isfinite(r[f.key]["mean"])]
        if ok:
            ax.errorbar([r["speed"]["mean"] for r in ok], [r[f.key]["mean"] for r in ok],
                        xerr=[r["speed"]["std"] for r in ok], yerr=[r[f.key]["std"] for r in ok],
                        fmt="o-", color="C0", ms=4, capsize=2, lw=1.2, label="coman-run")
            for r in ok:
                ax.annotate(f"{r['v_ref']:.2f}", (r["speed"]["mean"], r[f.key]["mean"]), fontsize=6,
                            xytext=(3, 3), textcoords="offset points", color="C0")
        ax.set_xlabel("measured speed [m/s]")
        ax.set_ylabel(f.label)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m eval.features", description=__doc__.splitlines()[0])
    add_params_argument(ap, "paper")
    ap.add_argument("--speeds", default="1.25:1.6:0.05",
                    help="START:STOP:STEP (inclusive) or comma list of constant commands [m/s] (default 1.25:1.6:0.05)")
    add_seeds_argument(ap, 10, "noise seeds per speed")
    ap.add_argument("--duration", type=positive_seconds, default=30.0, help="run length [s] (default 30)")
    add_run_arguments(ap, "features")
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    try:
        speeds = parse_speeds(a.speeds)
    except ValueError as e:
        ap.error(f"--speeds: {e}")
    params = check_params(ap, a.params, a.fidelity)
    out_dir = Path(a.out)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        ap.error(f"--out: cannot create {out_dir}: {e}")
    base = {"params": params, "duration": a.duration, "fidelity": a.fidelity, "timestep": a.timestep,
            "contact_state": a.contact_state}
    jobs = [{**base, "v_ref": v, "seed": SEEDS.features_run + k} for v in speeds for k in range(a.seeds)]
    config = {**base, "params": repo_relative(params), "params_arg": a.params, "speeds": list(speeds), "seeds": a.seeds,
              "run_seeds": [SEEDS.features_run + k for k in range(a.seeds)], "accept": ACCEPT._asdict(),
              "analysis_window": list(analysis_window(a.duration)), "torque_noise": True}
    runs: list[dict] = []
    failed: list[dict] = []
    json_path = out_dir / "features.json"
    t0 = time.perf_counter()

    def save(complete: bool, extra: dict | None = None) -> None:
        write_json(json_path, {"config": config, "complete": complete, "n_jobs": len(jobs), "runs": runs,
                               "failed": failed, **(extra or {}), "wall_seconds": time.perf_counter() - t0})

    def on_result(r: dict) -> None:
        if "params" in r:
            r["params"] = repo_relative(r["params"])
        runs.append(r)
        end = f"fell {r['t_end']:5.1f} s" if r["fell"] else "survived"
        print(f"[{len(runs) + len(failed):4d}/{len(jobs)}] v_ref {r['v_ref']:.2f} seed {r['seed']}: {end:>12s} "
              f"speed {r['speed']:.3f}{'*' if r['speed_fallback'] else ' '} f {r['stride_frequency']:.3f} Hz "
              f"L {r['stride_length']:.3f} m flight {r['flight_pct']:.1f} % E {r['energy']:.2f} "
              f"{'kept' if r['kept'] else 'rejected'}", flush=True)
        save(False)

    on_failure = failure_printer(runs, failed, len(jobs), lambda j: f"v_ref {j['v_ref']:.2f} seed {j['seed']}", save)

    print(f"{len(jobs)} runs: {len(speeds)} speeds × {a.seeds} seeds × {a.duration:g} s, params {a.params}, "
          f"fidelity {a.fidelity}, {a.workers} workers (* = speed from the trace fallback)", flush=True)
    save(False)
    announce_compilation()
    run_jobs(_run, jobs, a.workers, lambda job, r: on_result(r), on_failure)
    runs.sort(key=lambda r: (r["v_ref"], r["seed"]))
    rows = summarise(runs, speeds)
    md = markdown_table(rows, config)
    (out_dir / "features.md").write_text(md)
    print(md)
    plot_fig5(rows, out_dir / "features_fig5.png",
              f"Gait features vs measured speed — params {a.params}, {a.seeds} seeds × {a.duration:g} s, kept runs")
    save(True, {"summary": rows})
    print(f"wrote {json_path}, {out_dir / 'features.md'}, {out_dir / 'features_fig5.png'} in "
          f"{time.perf_counter() - t0:.0f} s ({len(failed)} failed runs)")
    return 0 if not failed else 1


if __name__ == "__main__":
    sys.exit(main())
