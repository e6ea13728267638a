"""Survival of parameter sets over noisy seeds: the robustness check used to accept an optimised set.

Every set runs the same (speed, seed) grid, so the comparison is paired. Seeds default to 50000+, which no
optimisation run uses (optimisers derive their evaluation seeds from the run seed, generation and index).

Usage: ``python -m eval.survival --params paper tracking assets/params/x.json [--speeds 1.5] [--seeds 10]
[--duration 30] [--workers auto] [--out runs/survival] [--hazard-plot]``: writes ``survival.json`` (per-run results
and the summary) and ``survival.png`` (survival curves; for a screen, the hazard against speed) in ``--out``, and
``hazard.png`` with ``--hazard-plot``. ``python -m eval.survival --replot runs/survival/survival.json`` redraws (and
re-tabulates) a stored result in ``--out`` without running anything.
``--vary NAME=V1,V2,...`` runs every set once per value of one parameter (a one-parameter sweep); the variants are
labelled ``file[NAME=V]``. NAME is a controller parameter, one of the options of :data:`VARY_OPTIONS`
(``min_stance`` [s] and the reference options, e.g. ``v_ref_max``; ``inf`` removes a limit), or the physics step
``timestep`` [s] (:data:`VARY_PHYSICS`; a convergence study). ``--timestep`` sets the physics step of every run.
``--screen GROUPS [--rel 0.1]`` is a one-at-a-time sensitivity screen: every parameter of the given groups
(``ControllerParams.spec(name).group``: cpg, speed_law, constant, reflex, ...) is moved down and up by ``rel`` of its
value (by 2 % of its bound range where the value is within 2 % of the range from 0), clipped to its bounds, and every
variant runs the same seeds as the set itself; the table ends with the variants ranked by hazard.

Besides the survival count, the table gives the fall hazard: falls per 100 s of running, with every run's time up
to its end as exposure (the maximum-likelihood rate of a constant hazard). Falls of our controllers are spread over
the whole run, so the hazard separates two sets with fewer runs than the count of 70 s survivors does. The plot shows
the fraction of runs still running against time, one panel per speed.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from baselines.analysis.falls import hazard_per_100s, screen_variants, survival_curve
from baselines.command_line import (
    add_params_argument,
    add_run_arguments,
    add_seeds_argument,
    announce_compilation,
    check_params,
    load_params,
    physics_options,
    physics_step,
    positive_seconds,
    write_json,
)
from baselines.optim.pool import JobFailure, run_jobs
from coman_run_env.params import NUMERIC_OPTIONS
from coman_run_env.task.robustness import mean_speed_from
from coman_run_env.task.speed_profiles import parse_speeds

VARY_OPTIONS = tuple(o.name for o in NUMERIC_OPTIONS)   # the ControllerParams options --vary accepts
VARY_PHYSICS = ("timestep",)                             # and the physics settings it accepts (simulate kwargs)

SEED_BASE = 50000


def _run(job: dict) -> dict:
    from coman_run_env import simulate

    p = load_params(job["file"])
    physics = physics_options(job)
    if job.get("vary"):
        vary = job["vary"]
        p = p.replace(**{k: v for k, v in vary.items() if k not in VARY_OPTIONS and k not in VARY_PHYSICS})
        p = p.with_options(**{k: v for k, v in vary.items() if k in VARY_OPTIONS})
        physics.update({k: v for k, v in vary.items() if k in VARY_PHYSICS})
    r = simulate(p, job["speed"], duration=job["duration"], seed=job["seed"], fidelity=job["fidelity"],
                 torque_noise=True, **physics)
    return {**job, "fell": r.fell, "t_end": r.t_end, "fitness": r.fitness.total,
            "mean_speed": mean_speed_from(r.trace["t"], r.trace["v"], 5.0),
            "flight_ratio": r.features.get("flight_ratio", float("nan"))}


def _nanmean(values: list[float]) -> float:
    finite = [v for v in values if np.isfinite(v)]
    return float(np.mean(finite)) if finite else float("nan")


def print_ranking(summary: list[dict], top: int) -> None:
    """The ``top`` (set, speed) rows by hazard, lowest first, with their mean speed."""
    rows = sorted(summary, key=lambda r: (r["hazard_per_100s"], -r["mean_speed"]))
    print(f"\nlowest hazard first ({min(top, len(rows))} of {len(rows)}):")
    for r in rows[:top]:
        lo, hi = r["hazard_ci95"]
        print(f"{r['set']:48s} {r['speed']:6.3f} {r['survived']:4d}/{r['n']:<4d} speed {r['mean_speed']:6.3f} "
              f"falls/100 s {r['hazard_per_100s']:5.2f} ({lo:4.2f}-{hi:4.2f})")


def summarise(res: list[dict], sets: list[str], speeds: list[float]) -> list[dict]:
    """One row per (set, speed): survival, median end, mean fitness and speed, hazard, and the issue's bars over the
    survivors (speed error, flight ratio); prints the table."""
    summary = []
    print(f"{'set':40s} {'v_ref':>6s} {'survived':>9s} {'median t_end':>13s} {'mean fitness':>13s} {'speed':>7s} "
          f"{'falls/100 s (95 % CI)':>22s}")
    for s in sets:
        for v in speeds:
            rs = [r for r in res if r["set"] == s and r["speed"] == v]
            if not rs:
                continue
            h, h_lo, h_hi = hazard_per_100s(rs)
            row = {"set": s, "speed": v, "survived": sum(not r["fell"] for r in rs), "n": len(rs),
                   "median_t_end": float(np.median([r["t_end"] for r in rs])),
                   "mean_fitness": float(np.mean([r["fitness"] for r in rs])),
                   "mean_speed": _nanmean([r["mean_speed"] for r in rs]),
                   "hazard_per_100s": h, "hazard_ci95": [h_lo, h_hi]}
            alive = [r for r in rs if not r["fell"]]
            # over the runs that survived: the issue's speed-error and flight bars
            row["mean_speed_survivors"] = float(np.mean([r["mean_speed"] for r in alive])) if alive else None
            row["max_speed_error_survivors"] = (float(max(abs(r["mean_speed"] - v) for r in alive)) if alive
                                                else None)
            row["min_flight_ratio_survivors"] = (float(min(r["flight_ratio"] for r in alive)) if alive else None)
            summary.append(row)
            print(f"{s:40s} {v:6.3f} {row['survived']:4d}/{row['n']:<4d} {row['median_t_end']:13.1f} "
                  f"{row['mean_fitness']:13.1f} {row['mean_speed']:7.3f} "
                  f"{h:9.2f} ({h_lo:4.2f}-{h_hi:4.2f})")
    return summary


PLOT_COLUMNS = 5
"""Panels per row of the survival plot (one panel per speed)."""


def plot_survival(res: list[dict], sets: list[str], speeds: list[float], duration: float, path: str) -> None:
    """Fraction of runs still running against time, one panel per speed, one line per set."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ncol = min(len(speeds), PLOT_COLUMNS)
    nrow = -(-len(speeds) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol + 0.8, 3.2 * nrow), sharey=True, squeeze=False)
    for ax in axes.flat[len(speeds):]:
        ax.set_visible(False)
    for ax, v in zip(axes.flat, speeds, strict=False):
        for s in sets:
            rs = [r for r in res if r["set"] == s and r["speed"] == v]
            if rs:
                t, frac = survival_curve(rs, duration)
                base, _, vary = s.partition("[")
                name = (Path(base).parent.name if Path(base).stem == "mean" else Path(base).stem) + (
                    f" [{vary}" if vary else "")
                ax.step(t, frac, where="post", label=f"{name} ({sum(not r['fell'] for r in rs)}/{len(rs)})")
        ax.axhline(0.95, color="0.6", lw=0.8, ls=":")
        ax.set_title(f"{v:.2f} m/s")
        ax.set_xlabel("time [s]")
        ax.set_xlim(0, duration)
        ax.set_ylim(0, 1.02)
        ax.legend(fontsize=7, loc="lower left")
    for row in axes:
        row[0].set_ylabel("fraction still running")
    fig.suptitle("Survival under torque noise (dotted: 19/20)", fontsize=10)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _rank_and_plot(res: list[dict], summary: list[dict], sets: list[str], speeds: list[float], duration: float,
                   screen: bool, out: Path, reference: list[dict] | None, hazard_plot: bool = False) -> None:
    """After the table: a screen's ranking, and ``out/survival.png`` (a screen's hazard against speed, else survival
    curves); ``hazard_plot``: also ``out/hazard.png``, the hazard against speed, one line per set."""
    out = Path(out)
    if screen:
        print_ranking(summary, 30)
        plot_hazard_vs_speed(summary, str(out / "survival.png"), reference)
    else:
        plot_survival(res, sets, speeds, duration, str(out / "survival.png"))
    if hazard_plot:
        plot_hazard_lines(summary, sets, str(out / "hazard.png"))


def _reference_rows(ap: argparse.ArgumentParser, path: str | None) -> list[dict] | None:
    """The summary rows of a stored ``survival.json`` (``--reference``), or None."""
    if path is None:
        return None
    if not Path(path).is_file():
        ap.error(f"--reference: result file not found: {path}")
    return json.loads(Path(path).read_text())["summary"]


def _save_hazard_axes(fig, ax, any_rows: bool, ylabel: str, path: str) -> None:
    """Common finish of the hazard-against-speed plots: log hazard axis (or a note when nothing ran past 5 s),
    labels, legend, and the PNG at ``path``."""
    import matplotlib.pyplot as plt

    if any_rows:
        ax.set_yscale("log")
    else:
        ax.text(0.5, 0.5, "no run lasted past 5 s", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("mean running speed from 5 s [m/s]")
    ax.set_ylabel(ylabel)
    ax.set_title("Fall hazard against the speed actually run", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_hazard_vs_speed(summary: list[dict], path: str, reference: list[dict] | None = None) -> None:
    """Screen plot: fall hazard against mean running speed, one point per variant, the unmodified set(s) as stars;
    ``reference`` rows (e.g. the unmodified set at several commands, from another ``survival.json``) as a line.
    Runs with no fall are drawn at a tenth of the lowest non-zero hazard, with an open marker."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in summary if np.isfinite(r["mean_speed"])]
    ref = sorted((r for r in reference or [] if np.isfinite(r["mean_speed"])), key=lambda r: r["mean_speed"])
    nonzero = [r["hazard_per_100s"] for r in rows + ref if r["hazard_per_100s"] > 0]
    floor = 0.1 * min(nonzero) if nonzero else 0.01
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    var = [r for r in rows if "[" in r["set"]]
    for zero in (False, True):
        sel = [r for r in var if (r["hazard_per_100s"] == 0) == zero]
        ax.scatter([r["mean_speed"] for r in sel], [max(r["hazard_per_100s"], floor) for r in sel], s=14,
                   facecolors="none" if zero else "C0", edgecolors="C0", alpha=0.7,
                   label=("variants without a fall" if zero else "one-at-a-time variants"))
    base = [r for r in rows if "[" not in r["set"]]
    ax.scatter([r["mean_speed"] for r in base], [max(r["hazard_per_100s"], floor) for r in base], marker="*", s=160,
               color="C3", zorder=3, label="unmodified set")
    if ref:
        ax.plot([r["mean_speed"] for r in ref], [max(r["hazard_per_100s"], floor) for r in ref], "k.-", lw=1,
                label="unmodified set at other commands")
    _save_hazard_axes(fig, ax, bool(rows or ref), "falls per 100 s", path)


def plot_hazard_lines(summary: list[dict], sets: list[str], path: str) -> None:
    """Fall hazard [falls per 100 s] against the mean running speed [m/s], one line per set over its commanded
    speeds, with the 95 % intervals as bars; a row without a fall is drawn at a tenth of the lowest non-zero hazard,
    open. Sets whose speed map jumps show it as a gap along the speed axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in summary if np.isfinite(r["mean_speed"])]
    nonzero = [r["hazard_per_100s"] for r in rows if r["hazard_per_100s"] > 0]
    floor = 0.1 * min(nonzero) if nonzero else 0.01
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for i, name in enumerate(sets):
        sel = sorted((r for r in rows if r["set"] == name), key=lambda r: r["mean_speed"])
        if not sel:
            continue
        x = np.array([r["mean_speed"] for r in sel])
        h = np.array([max(r["hazard_per_100s"], floor) for r in sel])
        lo = np.array([max(r["hazard_ci95"][0], floor) for r in sel])
        hi = np.array([max(r["hazard_ci95"][1], floor) for r in sel])
        c = f"C{i % 10}"
        ax.errorbar(x, h, yerr=[h - lo, hi - h], color=c, lw=1.2, capsize=2, marker="o", ms=4,
                    label=name.replace("assets/params/", "").replace(".json", ""))
        zero = np.array([r["hazard_per_100s"] == 0 for r in sel])
        if zero.any():
            ax.scatter(x[zero], h[zero], s=40, facecolors="white", edgecolors=c, zorder=3)
    _save_hazard_axes(fig, ax, bool(rows), "falls per 100 s (95 % interval)", path)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m eval.survival", description=__doc__.splitlines()[0])
    add_params_argument(ap, None, multiple=True)
    ap.add_argument("--speeds", default="1.5", help="comma-separated constant speeds [m/s] (default 1.5)")
    add_seeds_argument(ap, 10)
    ap.add_argument("--seed-base", type=int, default=SEED_BASE,
                    help=f"run seeds are SEED_BASE + k (default {SEED_BASE}); use another base to screen candidates "
                         "on seeds that the final evaluation does not use")
    ap.add_argument("--duration", type=positive_seconds, default=30.0, help="run length [s] (default 30)")
    add_run_arguments(ap, "survival")
    ap.add_argument("--hazard-plot", action="store_true",
                    help="also write hazard.png: the fall hazard against the speed actually run, one line per set")
    ap.add_argument("--vary", default=None, metavar="NAME=V1,V2,...",
                    help="run each set once per value of this controller parameter or option "
                         f"({', '.join(VARY_OPTIONS)}), or of the physics setting {', '.join(VARY_PHYSICS)} [s] "
                         "(a one-parameter sweep)")
    ap.add_argument("--screen", default=None, metavar="GROUP1,GROUP2",
                    help="one-at-a-time screen of every parameter in these groups (e.g. cpg,speed_law,constant,reflex)")
    ap.add_argument("--rel", type=float, default=0.1, help="--screen step, relative to each value (default 0.1)")
    ap.add_argument("--reference", default=None, metavar="JSON",
                    help="with --screen (or --replot of a screen): draw a stored result's rows as a hazard-speed line")
    ap.add_argument("--replot", default=None, metavar="JSON",
                    help="tabulate and plot a stored survival.json instead of running")
    return ap


def _screen_variants(ap: argparse.ArgumentParser, a: argparse.Namespace, sets: list[str]) -> list[tuple]:
    """The (label, file, changes) variants of ``--screen``: each set, then its one-at-a-time variants."""
    from coman_run_env import ControllerParams

    groups = [g.strip() for g in a.screen.split(",") if g.strip()]
    known = {ControllerParams.spec(n).group for n in ControllerParams.paper().names()}
    if not groups or set(groups) - known:
        ap.error(f"--screen: unknown groups {sorted(set(groups) - known)}; expected some of {sorted(known)}")
    if not (np.isfinite(a.rel) and a.rel > 0):
        ap.error(f"--rel must be > 0, got {a.rel}")
    variants = [(s, s, None) for s in sets]
    for s, name in zip(sets, a.params, strict=True):
        variants += [(f"{name}[{n}={v:.6g}]", s, {n: v}) for n, v in screen_variants(load_params(s), groups, a.rel)]
    return variants


def _vary_variants(ap: argparse.ArgumentParser, a: argparse.Namespace, sets: list[str]) -> list[tuple]:
    """The (label, file, changes) variants of ``--vary NAME=V1,V2,...``, every value checked first."""
    from coman_run_env import ControllerParams

    name, _, values = a.vary.partition("=")
    name = name.strip()
    if name not in ControllerParams.paper() and name not in VARY_OPTIONS and name not in VARY_PHYSICS:
        ap.error(f"--vary: unknown controller parameter, option or physics setting {name!r}")
    try:
        vals = [float(x) for x in values.split(",") if x.strip()]
    except ValueError:
        ap.error(f"--vary needs NAME=V1,V2,... with numbers, got {a.vary!r}")
    if not vals:
        ap.error(f"--vary needs at least one value, got {a.vary!r}")
    for v in vals:
        try:
            if name in VARY_PHYSICS:
                physics_step(repr(v))
            elif name in VARY_OPTIONS:
                ControllerParams.paper().with_options(**{name: v})
        except (argparse.ArgumentTypeError, ValueError) as exc:
            ap.error(f"--vary: {exc}")
    if name not in VARY_PHYSICS and name not in VARY_OPTIONS:
        lo, hi = ControllerParams.paper().bounds(name)
        bad = [v for v in vals if not lo <= v <= hi]
        if bad:
            ap.error(f"--vary: {name} values {bad} are outside its bounds [{lo}, {hi}]")
    return [(f"{label}[{name}={v:g}]", s, {name: v}) for s, label in zip(sets, a.params, strict=True) for v in vals]


def _replot(ap: argparse.ArgumentParser, a: argparse.Namespace, ref_rows: list[dict] | None) -> int:
    if a.params:
        ap.error("--replot takes no parameter sets")
    if not Path(a.replot).is_file():
        ap.error(f"result file not found: {a.replot}")
    d = json.loads(Path(a.replot).read_text())
    nan = float("nan")  # survival.json stores NaN as null
    res = [{**r, **{k: nan for k in ("mean_speed", "flight_ratio") if r.get(k) is None}} for r in d["runs"]]
    sets = list(dict.fromkeys(r["set"] for r in res))
    speeds = sorted({float(r["speed"]) for r in res})
    summary = summarise(res, sets, speeds)
    _rank_and_plot(res, summary, sets, speeds, float(d["duration"]), bool(d.get("screen")), a.out, ref_rows,
                   a.hazard_plot)
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    ref_rows = _reference_rows(ap, a.reference)         # checked before any run, not after a long screen
    if a.replot:
        return _replot(ap, a, ref_rows)
    if not a.params:
        ap.error("give at least one parameter set with --params (or --replot)")
    sets = [check_params(ap, s, a.fidelity) for s in a.params]
    try:
        speeds = parse_speeds(a.speeds)
    except ValueError as exc:
        ap.error(str(exc))
    if a.vary and a.screen:
        ap.error("--vary and --screen are exclusive")
    variants = (_screen_variants(ap, a, sets) if a.screen else _vary_variants(ap, a, sets) if a.vary
                else list(zip(a.params, sets, [None] * len(sets), strict=True)))
    jobs = [{"set": label, "file": f, "vary": vary, "speed": v, "seed": a.seed_base + k, "duration": a.duration,
             "fidelity": a.fidelity, "timestep": a.timestep, "contact_state": a.contact_state}
            for label, f, vary in variants for v in speeds for k in range(a.seeds)]
    t0 = time.perf_counter()
    done = [0]

    def progress(job: dict, result: object) -> None:
        done[0] += 1
        if done[0] % max(1, len(jobs) // 10) == 0 or done[0] == len(jobs):
            print(f"  {done[0]}/{len(jobs)} runs done ({time.perf_counter() - t0:.0f} s)", file=sys.stderr,
                  flush=True)

    announce_compilation()
    results = run_jobs(_run, jobs, a.workers, on_result=progress, on_failure=lambda job, err: progress(job, err))
    failed = [{**j, "error": r.reason} for j, r in zip(jobs, results, strict=True) if isinstance(r, JobFailure)]
    res = [r for r in results if not isinstance(r, JobFailure)]
    labels = [label for label, _, _ in variants]
    summary = summarise(res, labels, speeds)
    _rank_and_plot(res, summary, labels, speeds, a.duration, bool(a.screen), a.out, ref_rows, a.hazard_plot)
    print(f"({len(jobs)} runs of {a.duration:.0f} s, torque noise on, {time.perf_counter() - t0:.0f} s wall, "
          f"{len(failed)} failed)")
    write_json(Path(a.out) / "survival.json", {"summary": summary, "runs": res, "failed": failed,
                                                "duration": a.duration, "fidelity": a.fidelity,
                                                "timestep": a.timestep, "contact_state": a.contact_state,
                                                "screen": a.screen, "rel": a.rel})
    print(f"wrote {Path(a.out) / 'survival.json'}")
    return 0 if not failed else 1


if __name__ == "__main__":
    sys.exit(main())
