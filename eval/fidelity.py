"""How faithfully does our simulator reproduce the original with the paper's own parameters?

Writes ``fidelity.json`` and ``fidelity.png`` (speed trace with its 1 s mean, and strikes) in ``--out`` (default
``runs/fidelity``) and prints a table. It covers:

* noise-free 1.475 and 1.5 m/s, 70 s: survival, time of fall, mean speed, fitness and components;
* 20 noisy seeds at 1.475 and at 1.5 m/s: survival count, median time of fall, mean speed while running;
* gait features at 1.45–1.5 m/s against docs/results.md#the-originals-published-results;
* the first controller ticks and the first strikes against docs/results.md#the-originals-published-results (noise off);
* the physics-step study: the same 20 noisy seeds at 1.475 m/s at each step of ``--steps`` (default
  125, 62.5 and 31.25 µs): survival, fall hazard and speed, against the original's "about half survive". Its plot is
  ``fidelity_steps.png``.

Usage: ``python -m eval.fidelity [--workers auto] [--seeds 20] [--duration 70] [--fidelity paper] [--timestep S]
[--steps 1.25e-4,6.25e-5,3.125e-5] [--out runs/fidelity]`` (``--steps ""`` skips the step study).

``python -m eval.fidelity --transient [eval.transient's options]`` runs the comparison under changing speed requests
instead (:mod:`eval.transient`: the original's five request protocols, 40 seeds each).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from baselines.analysis.falls import hazard_per_100s
from baselines.analysis.gait import (
    PAPER_FIG5,  # docs/results.md#the-originals-published-results, one table for all eval commands
)
from baselines.command_line import (
    add_run_arguments,
    add_seeds_argument,
    announce_compilation,
    physics_options,
    physics_step,
    positive_seconds,
)
from baselines.optim.pool import JobFailure, run_jobs
from coman_run_env import layout as L

STEP_STUDY_SPEED = 1.475
"""m/s: the speed at which the original survives noise-free and about half of its noisy seeds survive 70 s."""
ORIGINAL_HAZARD_1P475 = 100.0 * np.log(2.0) / 70.0
"""Falls per 100 s that make about half of 70 s runs survive (the original at 1.475 m/s with torque noise)."""

# the two rows this report compares against, in the feature names of SimResult.features (flight as a ratio)
PAPER_FEATURES = {r.v_ref: {"speed": r.speed, "stride_frequency": r.stride_frequency,
                            "stride_length": r.stride_length, "flight_ratio": r.flight_pct / 100.0,
                            "energy_per_kg_m": r.energy} for r in PAPER_FIG5 if r.v_ref in (1.45, 1.50)}
# docs/results.md#the-originals-published-results: torque references [N·m] at t = 1, 2, 3, 5, 10, 20, 50, 100, 200 ms
# (noise off, v_ref 1.5)
REF_TICKS_MS = (1, 2, 3, 5, 10, 20, 50, 100, 200)
REF_TAU = {
    1: (120.418, 11.574, 0.000, -3.854, -16.029, 0.000, -4.230, 0.000, -40.041, -40.041),
    2: (84.453, 8.103, 0.000, -1.712, -10.077, -0.011, -0.888, 0.000, -32.958, -32.958),
    3: (54.678, 5.274, 0.000, -2.072, -5.507, -0.022, -0.097, 0.000, -26.505, -26.504),
    5: (17.218, 3.500, 0.000, -4.094, -1.066, -0.042, -0.193, -0.027, -15.348, -15.339),
    10: (19.590, 5.964, 0.163, -13.495, -1.028, -0.132, -0.488, -0.043, 0.200, 0.217),
    20: (36.220, 13.459, 0.618, -23.119, -1.061, -1.183, -1.208, 0.348, 1.384, 1.416),
    50: (47.100, 23.838, 1.149, -18.418, -1.436, -2.268, -2.759, 0.782, 1.187, 1.255),
    100: (44.680, 12.766, 1.028, -26.928, -1.672, -2.487, -1.687, 0.617, -0.224, -0.161),
    200: (34.166, 27.621, 12.641, -7.454, -1.311, -1.493, 0.234, 0.083, 0.028, -0.003),
}
# column order of the table above: R hip, R knee, R ankle, L hip, L knee, L ankle, R sh, L sh, R elb, L elb
_REF_COLS = (L.J_HIP_R, L.J_KNEE_R, L.J_ANKLE_R, L.J_HIP_L, L.J_KNEE_L, L.J_ANKLE_L, L.J_SH_R, L.J_SH_L, L.J_ELB_R,
             L.J_ELB_L)
REF_EVENTS = [("R strike", 0.078), ("L strike", 0.368), ("R take-off", 0.377), ("L take-off", 0.568),
              ("R strike", 0.578), ("R take-off", 0.778), ("L strike", 0.814), ("L take-off", 1.029),
              ("R strike", 1.063), ("R take-off", 1.287), ("L strike", 1.313), ("L take-off", 1.514),
              ("R strike", 1.550), ("R take-off", 1.773), ("L strike", 1.803), ("L take-off", 2.022),
              ("R strike", 2.044)]


def _run(job: dict) -> dict:
    from coman_run_env import ControllerParams, simulate

    p = ControllerParams.paper()
    r = simulate(p, job["speed"], duration=job["duration"], seed=job["seed"], fidelity=job["fidelity"],
                 torque_noise=job["noise"], **physics_options(job))
    tr = r.trace
    running = tr["t"] > 5.0
    v_run = float(np.mean(tr["v"][running])) if running.any() else float("nan")
    out = {**job, "fell": r.fell, "t_fall": r.t_fall, "t_end": r.t_end, "status": r.status, "mean_speed": v_run,
           "fitness": r.fitness.total, "components": r.fitness.components, "features": r.features,
           "n_strikes_r": int(tr["strike_r"].sum()), "n_strikes_l": int(tr["strike_l"].sum())}
    if job.get("keep_trace"):
        out["trace"] = {k: v.tolist() for k, v in tr.items() if k in ("t", "v", "v_mean_1s", "strike_r", "strike_l")}
    return out


def first_ticks(fidelity: str, timestep: float | None = None) -> dict:
    """Torque references at the reference ticks and the first controller events (noise off, v_ref 1.5)."""
    from coman_run_env.simulation import Simulation

    sim = Simulation(fidelity=fidelity, seed=0, torque_noise=False, duration=3.0,
                     physics_kwargs=physics_options({"timestep": timestep}) or None)
    taus, events = {}, []
    for tick in range(1, 2101):
        sim.advance(1.5, 1)
        if sim.done:
            break
        c = sim.cout
        if tick in REF_TICKS_MS:
            taus[tick] = [float(c[L.C_TAU_REF + j]) for j in _REF_COLS]
        t = round(sim.t, 4)
        for flag, name in ((L.C_STRIKE_R, "R strike"), (L.C_STRIKE_L, "L strike"), (L.C_TAKEOFF_R, "R take-off"),
                           (L.C_TAKEOFF_L, "L take-off")):
            if c[flag] > 0.5:
                events.append((name, t))
    return {"tau": taus, "events": events}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--transient" in argv:
        from eval import transient

        return transient.main([a for a in argv if a != "--transient"])
    ap = argparse.ArgumentParser(prog="python -m eval.fidelity", description=__doc__.splitlines()[0])
    add_seeds_argument(ap, 20, "noise seeds per speed")
    ap.add_argument("--duration", type=positive_seconds, default=70.0, help="horizon [s] (default 70)")
    add_run_arguments(ap, "fidelity")
    ap.add_argument("--steps", default="1.25e-4,6.25e-5,3.125e-5", metavar="S1,S2,...",
                    help="physics steps [s] of the step study (noisy seeds at 1.475 m/s); empty: skip it")
    args = ap.parse_args(argv)
    out_dir = args.out
    try:
        steps = [physics_step(x) for x in args.steps.split(",") if x.strip()]
    except argparse.ArgumentTypeError as exc:
        ap.error(f"--steps: {exc}")
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    common = {"fidelity": args.fidelity, "timestep": args.timestep}
    jobs = [{"speed": v, "seed": 0, "noise": False, "duration": args.duration, **common,
             "keep_trace": True} for v in (1.475, 1.5)]
    jobs += [{"speed": v, "seed": 1000 + s, "noise": True, "duration": args.duration, **common}
             for v in (1.475, 1.5) for s in range(args.seeds)]
    jobs += [{"speed": v, "seed": 2000 + s, "noise": True, "duration": 30.0, **common}
             for v in (1.45, 1.5) for s in range(3)]
    from coman_run_env.body.physics import PROFILES

    main_step = args.timestep or PROFILES[args.fidelity]["timestep"]
    n_main = len(jobs)
    # the step study's runs at the main step are the main noisy runs at STEP_STUDY_SPEED (same seeds): not run twice
    jobs += [{"speed": STEP_STUDY_SPEED, "seed": 1000 + s, "noise": True, "duration": args.duration,
              "fidelity": args.fidelity, "timestep": dt}
             for dt in steps if dt != main_step for s in range(args.seeds)]
    announce_compilation()
    results = run_jobs(_run, jobs, args.workers)
    failed = [r.reason for r in results if isinstance(r, JobFailure)]
    if failed:
        raise RuntimeError(f"{len(failed)} of {len(jobs)} runs failed: {failed[:3]}")
    ticks = first_ticks(args.fidelity, args.timestep)
    results, step_runs = results[:n_main], results[n_main:]
    step_runs += [{**r, "timestep": main_step} for r in results[2:2 + 2 * args.seeds]
                  if r["speed"] == STEP_STUDY_SPEED and main_step in steps]

    out: dict = {"fidelity": args.fidelity, "duration": args.duration, "timestep": main_step, "noise_free": {},
                 "noisy": {}, "features": {}, "first_ticks": {}}
    print(f"\n== Paper parameters in coman-run (fidelity={args.fidelity}, physics step {out['timestep']:g} s) ==")
    print("noise-free runs:")
    for r in results[:2]:
        out["noise_free"][str(r["speed"])] = {k: r[k] for k in ("fell", "t_fall", "t_end", "mean_speed", "fitness",
                                                                "components", "features", "n_strikes_r",
                                                                "n_strikes_l")}
        end = f"FELL at {r['t_fall']:.2f} s" if r["fell"] else "survived"
        print(f"  v_ref {r['speed']:.3f}: {end}"
              f", mean speed {r['mean_speed']:.3f} m/s, fitness {r['fitness']:.1f}, strikes "
              f"{r['n_strikes_r']}/{r['n_strikes_l']}, flight {r['features'].get('flight_ratio', float('nan')):.3f}")
    print(f"noisy runs ({args.seeds} seeds, torque noise on):")
    for v in (1.475, 1.5):
        rs = [r for r in results[2:2 + 2 * args.seeds] if r["speed"] == v]
        surv = sum(not r["fell"] for r in rs)
        tf = [r["t_fall"] for r in rs if r["fell"]]
        vs = [r["mean_speed"] for r in rs if np.isfinite(r["mean_speed"])]
        out["noisy"][str(v)] = {"survived": surv, "n": len(rs), "median_t_fall": float(np.median(tf)) if tf else None,
                                "mean_speed_running": float(np.mean(vs)) if vs else None,
                                "fitness_mean": float(np.mean([r["fitness"] for r in rs]))}
        print(f"  v_ref {v:.3f}: survived {surv}/{len(rs)}, median fall time "
              f"{np.median(tf) if tf else float('nan'):.1f} s, mean speed {np.mean(vs) if vs else float('nan'):.3f}")
    print("gait features (30 s, 3 noisy seeds) vs the original (docs/results.md#the-originals-published-results):")
    for v in (1.45, 1.5):
        rs = [r for r in results[2 + 2 * args.seeds:] if r["speed"] == v and not r["fell"]]
        feats = {k: float(np.nanmean([r["features"].get(k, np.nan) for r in rs])) if rs else None
                 for k in PAPER_FEATURES[v]}
        out["features"][str(v)] = {"ours": feats, "original": PAPER_FEATURES[v], "n_survived": len(rs)}
        for k, ref in PAPER_FEATURES[v].items():
            ours = feats[k]
            o = ours if ours is not None else float("nan")
            print(f"  v_ref {v:.2f} {k:18s} ours {o:8.4f}   original {ref:8.4f}")
    out["first_ticks"] = {"ours": ticks, "original": {"tau": REF_TAU, "events": REF_EVENTS}}
    print("first ticks, torque refs [N·m] (R hip, R knee, R ankle, L hip, L knee, L ankle, R sh, L sh, R elb, L elb):")
    for tick in REF_TICKS_MS:
        ours = ticks["tau"].get(tick)
        print(f"  {tick:4d} ms ours  " + (" ".join(f"{x:8.2f}" for x in ours) if ours else "n/a"))
        print("          orig  " + " ".join(f"{x:8.2f}" for x in REF_TAU[tick]))
    print("first controller events (ours vs original):")
    for i, (name, t) in enumerate(REF_EVENTS):
        ours = ticks["events"][i] if i < len(ticks["events"]) else None
        print(f"  {name:11s} {t:6.3f} s   ours: {f'{ours[0]} {ours[1]:.3f} s' if ours else 'n/a'}")
    out["step_convergence"] = step_study(step_runs, steps)
    wall = time.perf_counter() - t0
    out["wall_seconds"] = wall
    longest = max(results[:2], key=lambda r: r["t_end"])   # plot the longer of the two noise-free runs
    (out_dir / "fidelity.json").write_text(json.dumps(out, indent=1, default=float))
    _plot(longest["trace"], out_dir / "fidelity.png", longest)
    if steps:
        _plot_steps(out["step_convergence"], out_dir / "fidelity_steps.png")
    print(f"wrote {out_dir / 'fidelity.json'} in {wall:.0f} s")
    return 0


def step_study(runs: list[dict], steps: list[float]) -> list[dict]:
    """One row per physics step: survival, median end, fall hazard (95 % interval) and mean speed from 5 s of the
    noisy runs at :data:`STEP_STUDY_SPEED`; prints the table."""
    rows = []
    if steps:
        print(f"physics step study ({STEP_STUDY_SPEED} m/s, torque noise on; the original: about half survive 70 s,"
              f" i.e. about {ORIGINAL_HAZARD_1P475:.1f} falls per 100 s):")
    for dt in steps:
        rs = [r for r in runs if r["timestep"] == dt]
        h, lo, hi = hazard_per_100s(rs)
        vs = [r["mean_speed"] for r in rs if np.isfinite(r["mean_speed"])]
        row = {"timestep": dt, "survived": sum(not r["fell"] for r in rs), "n": len(rs),
               "median_t_end": float(np.median([r["t_end"] for r in rs])), "hazard_per_100s": h,
               "hazard_ci95": [lo, hi], "mean_speed": float(np.mean(vs)) if vs else None}
        rows.append(row)
        print(f"  {dt * 1e6:7.2f} us: survived {row['survived']}/{row['n']}, median end {row['median_t_end']:.1f} s,"
              f" falls/100 s {h:.2f} ({lo:.2f}-{hi:.2f}), mean speed "
              f"{row['mean_speed'] if row['mean_speed'] is not None else float('nan'):.3f}")
    return rows


def _plot_steps(rows: list[dict], path: Path) -> None:
    """Fall hazard of the paper set against the physics step, with the original's level."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dt = np.array([r["timestep"] * 1e6 for r in rows])
    h = np.array([r["hazard_per_100s"] for r in rows])
    lo = np.array([r["hazard_ci95"][0] for r in rows])
    hi = np.array([r["hazard_ci95"][1] for r in rows])
    floor = 0.5 * min([x for x in np.concatenate([h, lo]) if x > 0], default=0.01)
    fig, ax = plt.subplots(figsize=(5.6, 3.8))
    ax.errorbar(dt, np.maximum(h, floor), yerr=[np.maximum(h, floor) - np.maximum(lo, floor),
                                              hi - np.maximum(h, floor)], marker="o", capsize=3, color="C0",
                label="paper set, ours (95 % interval)")
    for x, y, r in zip(dt, np.maximum(h, floor), rows, strict=True):
        ax.annotate(f"{r['survived']}/{r['n']}", (x, y), textcoords="offset points", xytext=(6, 4), fontsize=8)
    ax.axhline(ORIGINAL_HAZARD_1P475, ls="--", color="k", lw=1, label="original: about half survive 70 s")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.xaxis.set_minor_formatter(plt.NullFormatter())
    ax.set_xticks(dt, [f"{x:g}" for x in dt])
    ax.set_xlabel("physics step [µs] (RK4 stages)")
    ax.set_ylabel("falls per 100 s")
    ax.set_title(f"Paper set at {STEP_STUDY_SPEED} m/s, torque noise on", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot(trace: dict, path: Path, r: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(trace["t"])
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 5), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    a1.plot(t, trace["v"], lw=0.5, color="0.6", label="waist forward speed")
    a1.plot(t, trace["v_mean_1s"], lw=1.5, color="C0", label="1 s running mean")
    a1.axhline(r["speed"], ls="--", color="k", lw=1, label=f"v_ref = {r['speed']} m/s")
    a1.set_ylabel("speed [m/s]")
    a1.set_title("Paper parameters in coman-run, torque noise off"
                 + (f" (fell at {r['t_fall']:.1f} s)" if r["fell"] else ""))
    a1.legend(loc="lower right", fontsize=8)
    for key, y, c in (("strike_r", 1, "C3"), ("strike_l", 0, "C2")):
        ts = t[np.asarray(trace[key]) > 0.5]
        a2.vlines(ts, y, y + 0.8, color=c, lw=0.8)
    a2.set_yticks([0.4, 1.4], ["L strike", "R strike"])
    a2.set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
