"""Fidelity under changing speed requests: our runs of the transient protocols beside the original simulator's.

Runs every (protocol, seed) of ``baselines.transient`` with the paper's set (or ``--params``), fidelity "paper" and
torque noise on, instruments the runs of D and S (per-strike rows) plus one noise-free run of D, and compares them
with the original's measurements in ``eval/reference/transient/``: falls before and from the ramp window on (Clopper–
Pearson 95 % intervals, Fisher's exact p), the centred 1 s mean speeds at 5 … 10 s (difference and z-score), and the
per-strike means per window. Writes ``transient.md``, ``transient.json`` and ``transient.png`` (mean speed traces,
one panel per protocol) to ``--out``, plus ``runs.jsonl`` (one line per finished run, written as they finish) and
``strikes_<P>.csv`` for the instrumented protocols; ``--resume`` reuses the runs of an earlier ``runs.jsonl`` in
``--out`` (same parameter set) and runs only the missing ones. See docs/transient.md.

Usage: ``python -m eval.transient [--protocols A,D,G,S,L] [--seeds 40] [--workers 1] [--out runs/transient]
[--params paper|NAME|FILE] [--resume] [--timestep SECONDS] [--contact-state accepted|last_stage]``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines import transient as T
from baselines.command_line import add_contact_state_argument, add_timestep_argument, physics_options
from baselines.optim.pool import run_jobs

ROOT = Path(__file__).resolve().parents[1]
INSTRUMENTED = ("D", "S")
"""Protocols whose runs record per-strike rows (the original's strike tables cover these)."""
NOISE_FREE = "D"
"""Protocol of the extra noise-free instrumented run (the original's falls at 6.76 s)."""
TRACE_STEP = 0.05
"""Spacing [s] of the kept centred-mean trace."""
MIN_RUNS_PLOTTED = 5
"""The plotted mean trace stops where fewer runs than this are standing."""
FIRST_STRIKES = 16
"""Strikes of the noise-free D run compared one by one."""


# ------------------------------------------------------------------------------------------------ runs
def resolve_params(spec: str) -> Any:
    """``paper`` → the paper set; an existing file → that file; ``NAME`` → ``assets/params/NAME.json``."""
    from coman_run_env import ControllerParams, assets_dir

    if spec == "paper":
        return ControllerParams.paper()
    path = Path(spec)
    if not path.is_file():
        path = assets_dir() / "params" / f"{spec}.json"
    if not path.is_file():
        raise ValueError(f"no parameter file {spec!r} (nor {path})")
    return ControllerParams.load(path, fidelity="paper")


def run_job(job: dict[str, Any]) -> dict[str, Any]:
    """One run (worker side): the run row, its centred-mean trace and, if instrumented, its strikes."""
    proto = T.load_protocols()[job["protocol"]]
    grid = np.arange(T.HALF_WINDOW, proto.duration - T.HALF_WINDOW + 1e-9, TRACE_STEP)
    r = T.run_protocol(proto, job["seed"], job["params"], torque_noise=job["noise"],
                       instrumented=job["instrumented"], trace_grid=grid, physics_kwargs=job.get("physics"))
    trace = [None if not math.isfinite(v) else v for v in r.trace_v]
    return {**r.to_dict(), "noise": job["noise"], "params": job["params_name"], "physics": job.get("physics") or {},
            "trace_v": trace, "strikes": r.strikes}


def make_jobs(protocols: Sequence[str], seeds: int, params: Any, params_name: str,
              physics: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """Seeds 1 … ``seeds`` of every protocol (torque noise on), plus the noise-free run of D when D is asked for.
    ``physics``: Physics options of every run (``timestep``, ``contact_state``); empty: the profile's."""
    base = {"params": params, "params_name": params_name, "physics": dict(physics or {})}
    jobs = [{"protocol": p, "seed": s, "noise": True, "instrumented": p in INSTRUMENTED, **base}
            for p in protocols for s in range(1, seeds + 1)]
    if NOISE_FREE in protocols:
        jobs.append({"protocol": NOISE_FREE, "seed": 0, "noise": False, "instrumented": True, **base})
    return jobs


def _job_key(d: dict[str, Any]) -> tuple:
    """(protocol, seed, noise, parameter-set name, physics options) of a job or of a finished run's row."""
    name = d["params_name"] if "params_name" in d else d.get("params")
    return d["protocol"], d["seed"], d["noise"], name, json.dumps(d.get("physics") or {}, sort_keys=True)


def finished_runs(path: Path) -> dict[tuple, dict[str, Any]]:
    """The runs already in a ``runs.jsonl`` (for ``--resume``), by (protocol, seed, noise, params)."""
    if not path.is_file():
        return {}
    rows = [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
    return {_job_key(r): r for r in rows}


# ------------------------------------------------------------------------------------------------ comparison
def _runs_of(results: Sequence[dict[str, Any]], protocol: str) -> list[T.TransientRun]:
    return [T.TransientRun(r["protocol"], r["seed"], bool(r["fell"]), r["t_fall"],
                           {tc: math.nan if r[f"v{tc:g}"] is None else r[f"v{tc:g}"] for tc in T.SPEED_TIMES})
            for r in results if r["protocol"] == protocol and r["noise"]]


def _strikes_of(results: Sequence[dict[str, Any]], protocol: str, noise: bool) -> dict[str, np.ndarray]:
    rows = [{"seed": r["seed"], **s} for r in results if r["protocol"] == protocol and r["noise"] == noise
            for s in r["strikes"]]
    return T.rows_to_table(rows, ("seed",) + T.STRIKE_COLUMNS)


def build_report(results: Sequence[dict[str, Any]], protocols: Sequence[str], min_stance: float) -> dict[str, Any]:
    """The comparison of every protocol, and of the noise-free D run, with the original's measurements."""
    protos = T.load_protocols()
    report: dict[str, Any] = {"protocols": {}}
    for name in protocols:
        strikes = {}
        if name in INSTRUMENTED:
            strikes = {"ours_strikes": _strikes_of(results, name, True),
                       "original_strikes": T.read_table(T.REFERENCE_DIR / f"original_strikes_{name}.csv")}
        report["protocols"][name] = T.compare_protocol(protos[name], _runs_of(results, name),
                                                        T.original_runs(name), min_stance=min_stance, **strikes)
    nf = [r for r in results if r["protocol"] == NOISE_FREE and not r["noise"]]
    if nf:
        w = protos[NOISE_FREE].windows()
        orig = T.read_table(T.REFERENCE_DIR / "original_noisefree_D_strikes.csv")
        report["noise_free_D"] = {
            "ours": {"fell": bool(nf[0]["fell"]), "t_fall": nf[0]["t_fall"],
                     "strikes": T.strike_window_stats(_strikes_of(results, NOISE_FREE, False), w, min_stance)},
            "original": {"fell": bool(orig["run_fell"][0] > 0.5), "t_fall": float(orig["run_t_fall"][0]),
                         "strikes": T.strike_window_stats(orig, w, min_stance)},
            "first_strikes": first_strikes(_strikes_of(results, NOISE_FREE, False), orig)}
    return report


def first_strikes(ours: dict[str, np.ndarray], original: dict[str, np.ndarray], n: int = FIRST_STRIKES
                  ) -> list[dict[str, float]]:
    """Strike by strike, the first ``n`` strikes of two deterministic runs: time [s], its offset ours − original
    [ms], waist speed [m/s] and torso pitch [rad] at the strike. Where the two runs part shows here first."""
    rows = []
    for i in range(min(n, len(ours["t"]), len(original["t"]))):
        row = {"nb": i + 1, "t_original": float(original["t"][i]), "t_ours": float(ours["t"][i]),
               "dt_ms": 1e3 * float(ours["t"][i] - original["t"][i])}
        for c in ("vx", "theta_torso"):
            row[f"{c}_original"], row[f"{c}_ours"] = float(original[c][i]), float(ours[c][i])
        rows.append(row)
    return rows


# ------------------------------------------------------------------------------------------------ output
def _falls_cell(c: dict[str, Any]) -> str:
    lo, hi = c["ci"]
    if c["n"] == 0:
        return "0/0"
    return f"{c['k']}/{c['n']} = {100 * c['k'] / c['n']:.0f} % [{100 * lo:.0f}–{100 * hi:.0f}]"


def _num(v: float | None, fmt: str = ".3f") -> str:
    return "" if v is None or not math.isfinite(v) else format(v, fmt)


def markdown(report: dict[str, Any], meta: dict[str, Any]) -> str:
    """The report as markdown: the falls and speeds table in the reference pack's columns, the speed differences,
    and the per-strike windows."""
    vs = [f"v{tc:g}" for tc in T.SPEED_TIMES]
    physics = "".join(f", {k} {meta[k]:g}" if k == "timestep" else f", {k} {meta[k]}"
                      for k in ("timestep", "contact_state") if k in meta)
    lines = [f"# Transient protocols: ours vs the original ({meta['params']}, fidelity paper{physics}, torque noise "
             f"on, seeds 1–{meta['seeds']})", "",
             "Falls: k/n with 95 % Clopper–Pearson interval; speeds: mean of the centred 1 s mean waist speed [m/s] "
             "over the runs standing at t + 0.5 s; p: Fisher's exact test of ours against the original.", "",
             "| protocol | sim | falls before the ramp | falls from the ramp on, of those standing | median fall [s] | "
             + " | ".join(vs) + " |", "|---" * (5 + len(vs)) + "|"]
    for name, c in report["protocols"].items():
        f = c["falls"]
        for sim in ("original", "ours"):
            sp = [_num(c["speeds"][v][f"{sim}_mean"]) for v in vs]
            lines.append(f"| {name} | {sim} | {_falls_cell(f[sim]['before'])} | {_falls_cell(f[sim]['from_ramp'])} "
                         f"| {_num(f[sim]['from_ramp']['median_t_fall'], '.2f')} | " + " | ".join(sp) + " |")
        p = f["fisher_p"]
        lines.append(f"| {name} | p | {_num(p['before'])} | {_num(p['from_ramp'])} | | " + " | ".join(
            "" for _ in vs) + " |")
    lines += ["", "Speed difference ours − original [m/s] (z: Welch-style, both sds and counts; n ours/original)", "",
              "| protocol | " + " | ".join(vs) + " |", "|---" * (1 + len(vs)) + "|"]
    for name, c in report["protocols"].items():
        cells = [f"{_num(s['diff'], '+.3f')} (z {_num(s['z'], '+.1f')}, {s['ours_n']}/{s['original_n']})"
                 if s["ours_n"] and s["original_n"] else "" for s in (c["speeds"][v] for v in vs)]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += _strike_lines(report)
    return "\n".join(lines) + "\n"


_STRIKE_COLS = (("n", "d"), ("vreq", ".3f"), ("tau", ".4f"), ("stride_period", ".3f"), ("stance_prev", ".3f"),
                ("at_min_stance", ".0%"), ("flight", ".3f"), ("theta_torso", ".3f"), ("omega_torso", ".2f"),
                ("vx", ".3f"), ("step_length", ".3f"))


def _strike_table(rows: list[tuple[str, str, dict[str, dict[str, float]]]]) -> list[str]:
    out = ["| protocol | window | sim | " + " | ".join(c for c, _ in _STRIKE_COLS) + " |",
           "|---" * (3 + len(_STRIKE_COLS)) + "|"]
    for label, window, by_sim in rows:
        for sim, st in by_sim.items():
            out.append(f"| {label} | {window} | {sim} | " + " | ".join(_num(st[c], f) for c, f in _STRIKE_COLS)
                       + " |")
    return out


def _window_text(windows: dict[str, list[float | None]]) -> str:
    return ", ".join(f"{w} {a:g}–{'end' if b is None else format(b, 'g')}" for w, (a, b) in windows.items())


def _fall_text(d: dict[str, Any]) -> str:
    return f"falls at {d['t_fall']:.2f} s" if d["fell"] else "stands"


def _strike_lines(report: dict[str, Any]) -> list[str]:
    done = {n: c for n, c in report["protocols"].items() if "strikes" in c}
    if not done:
        return []
    rows = [(n, w, {s: c["strikes"][s][w] for s in ("original", "ours")}) for n, c in done.items()
            for w in c["windows"]]
    windows = "; ".join(f"{n}: {_window_text(c['windows'])}" for n, c in done.items())
    lines = ["", f"Per-strike means per window (strikes from the 6th on; windows [t0, t1) in s: {windows}). "
             "at_min_stance: share of the stances that end at the 0.2 s minimum stance.", ""]
    lines += _strike_table(rows)
    nf = report.get("noise_free_D")
    if nf:
        lines += ["", f"Noise-free D: the original {_fall_text(nf['original'])}, ours {_fall_text(nf['ours'])}.", ""]
        lines += _strike_table([("D noise-free", w, {s: nf[s]["strikes"][w] for s in ("original", "ours")})
                                for w in nf["ours"]["strikes"]])
        lines += _first_strike_lines(nf.get("first_strikes", []))
    return lines


def _first_strike_lines(rows: list[dict[str, float]]) -> list[str]:
    if not rows:
        return []
    out = ["", "Noise-free D, strike by strike (the same request until 2.2 s; Δt = ours − original):", "",
           "| strike | t original [s] | t ours [s] | Δt [ms] | vx original | vx ours | pitch original | pitch ours |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['nb']} | {r['t_original']:.3f} | {r['t_ours']:.3f} | {r['dt_ms']:+.0f} | "
                   f"{r['vx_original']:.3f} | {r['vx_ours']:.3f} | {r['theta_torso_original']:.3f} | "
                   f"{r['theta_torso_ours']:.3f} |")
    return out


def plot(results: Sequence[dict[str, Any]], report: dict[str, Any], protocols: Sequence[str], path: Path) -> None:
    """One panel per protocol: the request, our mean centred-mean speed over the standing runs, and both
    simulators' v5 … v10 (mean ± sd)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    protos = T.load_protocols()
    fig, axes = plt.subplots(len(protocols), 1, figsize=(8, 2.6 * len(protocols)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], protocols, strict=True):
        p = protos[name]
        grid = np.arange(T.HALF_WINDOW, p.duration - T.HALF_WINDOW + 1e-9, TRACE_STEP)
        tr = np.array([[np.nan if v is None else v for v in r["trace_v"]] for r in results
                       if r["protocol"] == name and r["noise"]], dtype=float)
        tt = np.linspace(0.0, p.duration, 500)
        ax.plot(tt, p.profile()(tt), "k--", lw=1, label="request (the laws get 1.5 until the 6th strike)")
        if tr.size:
            n = np.sum(np.isfinite(tr), axis=0)
            mean = np.where(n >= MIN_RUNS_PLOTTED, np.nansum(tr, axis=0) / np.maximum(n, 1), np.nan)
            ax.plot(grid, mean, "C0", lw=1.2, label=f"ours: mean centred 1 s speed (≥ {MIN_RUNS_PLOTTED} standing)")
        sp = report["protocols"][name]["speeds"]
        for sim, colour, dx in (("ours", "C0", -0.06), ("original", "C3", 0.06)):
            m = [sp[f"v{tc:g}"][f"{sim}_mean"] for tc in T.SPEED_TIMES]
            s = [sp[f"v{tc:g}"][f"{sim}_sd"] for tc in T.SPEED_TIMES]
            ax.errorbar(np.array(T.SPEED_TIMES) + dx, m, yerr=s, fmt="o", color=colour, ms=4, capsize=2,
                        label=f"{sim}: v5…v10 ± sd")
        ax.set_ylabel(f"{name}: speed [m/s]")
        ax.set_ylim(1.1, 2.1)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="upper left")
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _clean(obj: Any) -> Any:
    """JSON-safe copy: NaN/inf → None, numpy scalars → Python, tuples → lists."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def _write_strikes(results: Sequence[dict[str, Any]], out: Path) -> None:
    for name in sorted({r["protocol"] for r in results if r["strikes"]}):
        for noise, suffix in ((True, ""), (False, "_noisefree")):
            rows = [{"seed": r["seed"], **s} for r in results if r["protocol"] == name and r["noise"] == noise
                    for s in r["strikes"]]
            if rows:
                with open(out / f"strikes_{name}{suffix}.csv", "w", newline="", encoding="utf-8") as f:
                    w = csv.DictWriter(f, fieldnames=["seed", *T.STRIKE_COLUMNS])
                    w.writeheader()
                    w.writerows(rows)


# ------------------------------------------------------------------------------------------------ CLI
def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m eval.transient", description=__doc__.split("\n\n")[0])
    ap.add_argument("--protocols", default="A,D,G,S,L", help="comma-separated protocol names (default A,D,G,S,L)")
    ap.add_argument("--seeds", type=int, default=40, help="seeds 1..N per protocol (default 40)")
    ap.add_argument("--workers", type=int, default=1, help="worker processes, 0 = in this process (default 1)")
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "transient", help="output folder")
    ap.add_argument("--params", default="paper", help="paper (default), a name in assets/params, or a JSON file")
    ap.add_argument("--resume", action="store_true", help="reuse the finished runs of --out/runs.jsonl")
    add_timestep_argument(ap)
    add_contact_state_argument(ap)
    a = ap.parse_args(argv)
    a.physics = physics_options(vars(a))
    known = T.load_protocols()
    a.protocols = [p.strip() for p in a.protocols.split(",") if p.strip()]
    bad = [p for p in a.protocols if p not in known]
    if bad or not a.protocols:
        ap.error(f"--protocols: unknown {bad or 'empty list'}; known: {', '.join(known)}")
    if a.seeds < 1 or a.workers < 0:
        ap.error("--seeds must be >= 1 and --workers >= 0")
    try:
        a.params_set = resolve_params(a.params)
    except (ValueError, OSError, KeyError, TypeError) as e:
        ap.error(f"--params: {e}")
    return a


def main(argv: list[str] | None = None) -> int:
    a = parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    jobs = make_jobs(a.protocols, a.seeds, a.params_set, a.params, a.physics)
    old = finished_runs(a.out / "runs.jsonl") if a.resume else {}
    kept = {i: old[_job_key(j)] for i, j in enumerate(jobs) if _job_key(j) in old}
    todo = [j for i, j in enumerate(jobs) if i not in kept]
    print(f"{len(jobs)} runs, {len(kept)} reused from {a.out / 'runs.jsonl'}", file=sys.stderr)
    t0 = time.perf_counter()
    log = open(a.out / "runs.jsonl", "a" if a.resume else "w", encoding="utf-8")
    done = [0]

    def on_result(_job: dict[str, Any], r: dict[str, Any]) -> None:
        log.write(json.dumps(_clean(r)) + "\n")
        log.flush()
        done[0] += 1
        print(f"  {done[0]}/{len(todo)} {r['protocol']} seed {r['seed']}: {_fall_text(r)} "
              f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)

    def on_failure(job: dict[str, Any], reason: str) -> None:
        raise RuntimeError(f"{job['protocol']} seed {job['seed']} failed: {reason}")

    with log:
        new = iter(_clean(run_jobs(run_job, todo, a.workers, on_result=on_result, on_failure=on_failure)))
    results = [kept[i] if i in kept else next(new) for i in range(len(jobs))]
    report = build_report(results, a.protocols, a.params_set.min_stance)
    meta = {"params": a.params, "seeds": a.seeds, "protocols": a.protocols, "fidelity": "paper", **a.physics,
            "torque_noise": True, "reused_runs": len(kept), "wall_s": round(time.perf_counter() - t0, 1)}
    md = markdown(report, meta)
    print(md)
    (a.out / "transient.md").write_text(md, encoding="utf-8")
    runs = [{k: v for k, v in r.items() if k not in ("trace_v", "strikes")} for r in results]
    (a.out / "transient.json").write_text(json.dumps(_clean({"meta": meta, **report, "runs": runs}), indent=1),
                                          encoding="utf-8")
    _write_strikes(results, a.out)
    plot(results, report, a.protocols, a.out / "transient.png")
    print(f"wrote {a.out}/transient.md, .json, .png ({len(jobs)} runs, {meta['wall_s']:.0f} s wall)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
