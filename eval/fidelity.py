"""How faithfully does our simulator reproduce the original with the paper's own parameters?

Writes ``fidelity.json``, ``fidelity.png`` (speed trace with its 1 s mean, and strikes), the step study's table
``fidelity_steps.md`` / ``fidelity_steps.csv`` and its plot ``fidelity_steps.png`` in ``--out`` (default
``runs/fidelity``) and prints the tables. One *cell* is one physics step with one contact-state arrangement
(``contact_state``, docs/model.md#the-originals-order-of-work-inside-one-step); every cell runs:

* noise-free 1.475 and 1.5 m/s, 70 s: survival, time of fall, mean speed, fitness and components;
* 20 noisy seeds at 1.475 and at 1.5 m/s: survival count, falls per 100 s with a 95 % interval, median time of fall,
  mean speed while running;
* gait features at v_ref 1.45 and 1.5 (3 noisy seeds, 30 s or the horizon if shorter) against
  docs/results.md#the-originals-published-results, each flagged within or outside :data:`FEATURE_TOLERANCE`;
* the first controller ticks and the first strikes against the original's (noise off);
* the share of the contact rows' ground time spent in stiction (pooled over the noisy runs).

The cells are the steps of ``--steps`` (default 125, 62.5 and 31.25 µs) × the arrangements of ``--contact-states``
(default both); the *main* cell (the profile's step and arrangement, or ``--timestep`` / ``--contact-state``) is
reported in full first.

Usage: ``python -m eval.fidelity [--workers auto] [--seeds 20] [--duration 70] [--fidelity paper] [--timestep S]
[--contact-state accepted|last_stage] [--steps 1.25e-4,6.25e-5,3.125e-5] [--contact-states accepted,last_stage]
[--out runs/fidelity]`` (``--steps ""`` runs only the main cell). ``python -m eval.fidelity --combine A.json B.json
[--out DIR]`` tabulates and plots the cells of stored runs together.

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
    physics_step,
    positive_seconds,
)
from baselines.optim.pool import JobFailure, run_jobs
from coman_run_env import layout as L

STEP_STUDY_SPEED = 1.475
"""m/s: the speed at which the original survives noise-free and about half of its noisy seeds survive 70 s."""
SPEEDS = (1.475, 1.5)
"""m/s: the noise-free and noisy runs of every cell (the original: at 1.5 most noisy seeds fall after 5–40 s)."""
FEATURE_SPEEDS = (1.45, 1.5)
FEATURE_SEEDS = 3
FEATURE_TOLERANCE = {"speed": 0.025, "stride_frequency": 0.025, "stride_length": 0.025, "energy_per_kg_m": 0.025,
                     "flight_ratio": 0.07}
"""How close a gait feature must be to the original's to count as matching: relative for speed, stride frequency and
length and energy (2.5 %, about two 0.05 m/s steps of the original's Fig. 5 trend), absolute for the flight ratio
(0.07: the original's "about 30 %, within 7 %")."""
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
    from coman_run_env import ControllerParams
    from coman_run_env.simulation import Simulation

    sim = Simulation(ControllerParams.paper(), duration=job["duration"], seed=job["seed"], fidelity=job["fidelity"],
                     torque_noise=job["noise"], physics_kwargs=_physics_kwargs(job) or None)
    sim.advance(job["speed"], int(round(job["duration"] * 1000)))
    r = sim.result()
    tr = r.trace
    running = tr["t"] > 5.0
    v_run = float(np.mean(tr["v"][running])) if running.any() else float("nan")
    out = {**job, "fell": r.fell, "t_fall": r.t_fall, "t_end": r.t_end, "status": r.status, "mean_speed": v_run,
           "fitness": r.fitness.total, "components": r.fitness.components, "features": r.features,
           "n_strikes_r": int(tr["strike_r"].sum()), "n_strikes_l": int(tr["strike_l"].sum()),
           "row_steps": list(sim.physics.contact_row_steps)}
    if job.get("keep_trace"):
        out["trace"] = {k: v.tolist() for k, v in tr.items() if k in ("t", "v", "v_mean_1s", "strike_r", "strike_l")}
    return out


def _physics_kwargs(job: dict) -> dict:
    """The physics keyword arguments of a job: its ``timestep``, ``contact_state`` and ``integrator`` when given."""
    return {k: job[k] for k in ("timestep", "contact_state", "integrator") if job.get(k) is not None}


def first_ticks(fidelity: str, timestep: float | None = None, contact_state: str | None = None) -> dict:
    """Torque references at the reference ticks and the first controller events (noise off, v_ref 1.5)."""
    from coman_run_env.simulation import Simulation

    sim = Simulation(fidelity=fidelity, seed=0, torque_noise=False, duration=3.0,
                     physics_kwargs=_physics_kwargs({"timestep": timestep, "contact_state": contact_state}) or None)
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


def tick_agreement(ticks: dict) -> dict:
    """Largest |Δτ_ref| [N·m] over the first 50 ms, and over all reference ticks; largest event-time gap [s] and
    whether the first events come in the original's order."""
    d50 = [max(abs(a - b) for a, b in zip(ticks["tau"][k], REF_TAU[k], strict=True))
           for k in REF_TICKS_MS if k <= 50 and k in ticks["tau"]]
    d_all = [max(abs(a - b) for a, b in zip(ticks["tau"][k], REF_TAU[k], strict=True))
             for k in REF_TICKS_MS if k in ticks["tau"]]
    ev = ticks["events"][:len(REF_EVENTS)]
    same_order = len(ev) == len(REF_EVENTS) and all(a[0] == b[0] for a, b in zip(ev, REF_EVENTS, strict=True))
    gap = max((abs(a[1] - b[1]) for a, b in zip(ev, REF_EVENTS, strict=False) if a[0] == b[0]), default=float("nan"))
    return {"tau_max_diff_50ms": max(d50, default=float("nan")), "tau_max_diff_200ms": max(d_all, default=float("nan")),
            "events_same_order": same_order, "events_max_gap_s": gap}


def cell_jobs(cell: dict, seeds: int, duration: float, keep_trace: bool) -> list[dict]:
    """Every run of one cell (``cell``: fidelity, timestep, contact_state)."""
    jobs = [{**cell, "kind": "noise_free", "speed": v, "seed": 0, "noise": False, "duration": duration,
             "keep_trace": keep_trace} for v in SPEEDS]
    jobs += [{**cell, "kind": "noisy", "speed": v, "seed": 1000 + s, "noise": True, "duration": duration}
             for v in SPEEDS for s in range(seeds)]
    jobs += [{**cell, "kind": "features", "speed": v, "seed": 2000 + s, "noise": True,
              "duration": min(30.0, duration)}
             for v in FEATURE_SPEEDS for s in range(FEATURE_SEEDS)]
    return jobs


def cell_summary(runs: list[dict]) -> dict:
    """Noise-free, noisy, gait-feature and stiction statistics of one cell's runs."""
    out: dict = {"noise_free": {}, "noisy": {}, "features": {}}
    for r in (r for r in runs if r["kind"] == "noise_free"):
        out["noise_free"][str(r["speed"])] = {k: r[k] for k in ("fell", "t_fall", "t_end", "mean_speed", "fitness",
                                                                "components", "features", "n_strikes_r",
                                                                "n_strikes_l")}
    noisy = [r for r in runs if r["kind"] == "noisy"]
    for v in SPEEDS:
        rs = [r for r in noisy if r["speed"] == v]
        tf = [r["t_fall"] for r in rs if r["fell"]]
        vs = [r["mean_speed"] for r in rs if np.isfinite(r["mean_speed"])]
        h, lo, hi = hazard_per_100s(rs)
        out["noisy"][str(v)] = {
            "survived": sum(not r["fell"] for r in rs), "n": len(rs), "hazard_per_100s": h, "hazard_ci95": [lo, hi],
            "median_t_fall": float(np.median(tf)) if tf else None,
            "falls_5_40s": sum(5.0 <= t <= 40.0 for t in tf),
            "mean_speed_running": float(np.mean(vs)) if vs else None,
            "fitness_mean": float(np.mean([r["fitness"] for r in rs])) if rs else None}
    for v in FEATURE_SPEEDS:
        rs = [r for r in runs if r["kind"] == "features" and r["speed"] == v and not r["fell"]]
        feats = {k: float(np.nanmean([r["features"].get(k, np.nan) for r in rs])) if rs else None
                 for k in PAPER_FEATURES[v]}
        within = {k: feats[k] is not None and _within(k, feats[k], ref) for k, ref in PAPER_FEATURES[v].items()}
        out["features"][str(v)] = {"ours": feats, "original": PAPER_FEATURES[v], "n_survived": len(rs),
                                   "within_tolerance": within}
    on = sum(r["row_steps"][0] for r in noisy)
    out["stiction_share"] = sum(r["row_steps"][1] for r in noisy) / on if on > 0 else None
    return out


def _within(name: str, ours: float, ref: float) -> bool:
    tol = FEATURE_TOLERANCE[name]
    return bool(abs(ours - ref) <= (tol if name == "flight_ratio" else tol * abs(ref)))


def _parse(argv: list[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m eval.fidelity", description=__doc__.splitlines()[0])
    add_seeds_argument(ap, 20, "noise seeds per speed")
    ap.add_argument("--duration", type=positive_seconds, default=70.0, help="horizon [s] (default 70)")
    add_run_arguments(ap, "fidelity")         # its --timestep and --contact-state set the main cell
    ap.add_argument("--steps", default="1.25e-4,6.25e-5,3.125e-5", metavar="S1,S2,...",
                    help="physics steps [s] of the step study; empty: only the main cell")
    ap.add_argument("--contact-states", default="accepted,last_stage", metavar="A1,A2",
                    help="contact-state arrangements of the step study (default: both)")
    args = ap.parse_args(argv)
    try:
        args.steps = [physics_step(x) for x in args.steps.split(",") if x.strip()]
    except argparse.ArgumentTypeError as exc:
        ap.error(f"--steps: {exc}")
    args.contact_states = [a.strip() for a in args.contact_states.split(",") if a.strip()]
    bad = [a for a in args.contact_states if a not in ("accepted", "last_stage")]
    if bad or not args.contact_states:
        ap.error(f"--contact-states: expected accepted and/or last_stage, got {args.contact_states!r}")
    return args


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--transient" in argv:
        from eval import transient

        return transient.main([a for a in argv if a != "--transient"])
    if "--combine" in argv:
        return combine(argv)
    args = _parse(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    from coman_run_env.body.physics import PROFILES

    prof = PROFILES[args.fidelity]
    main_cell = {"fidelity": args.fidelity, "timestep": args.timestep or prof["timestep"],
                 "contact_state": args.contact_state or prof["contact_state"]}
    cells = [main_cell] + [{"fidelity": args.fidelity, "timestep": dt, "contact_state": a}
                           for a in (args.contact_states if args.steps else []) for dt in args.steps]
    cells = [c for i, c in enumerate(cells) if c not in cells[:i]]
    jobs = [j for i, c in enumerate(cells) for j in cell_jobs({**c, "cell": i}, args.seeds, args.duration, i == 0)]
    jobs.sort(key=lambda j: j["timestep"])          # the longest runs first: better load balance
    announce_compilation()
    done = [0]

    def progress(job: dict, r: dict) -> None:
        done[0] += 1
        if done[0] % 20 == 0 or done[0] == len(jobs):
            print(f"  {done[0]}/{len(jobs)} runs ({time.perf_counter() - t0:.0f} s)", flush=True)

    results = run_jobs(_run, jobs, args.workers, on_result=progress)
    failed = [r.reason for r in results if isinstance(r, JobFailure)]
    if failed:
        raise RuntimeError(f"{len(failed)} of {len(jobs)} runs failed: {failed[:3]}")
    rows = []
    for i, c in enumerate(cells):
        ticks = first_ticks(args.fidelity, c["timestep"], c["contact_state"])
        summary = cell_summary([r for r in results if r["cell"] == i])
        rows.append({**c, **summary, "first_ticks": ticks, "first_ticks_agreement": tick_agreement(ticks)})
    report_main(rows[0], args.seeds)
    out = {"duration": args.duration, "seeds": args.seeds, **rows[0],
           "first_ticks": {"ours": rows[0]["first_ticks"], "original": {"tau": REF_TAU, "events": REF_EVENTS}},
           "step_convergence": [{k: v for k, v in r.items() if k != "first_ticks"} for r in rows]}
    table = step_table(rows)
    print("\n" + table)
    out["wall_seconds"] = time.perf_counter() - t0
    (args.out / "fidelity.json").write_text(json.dumps(out, indent=1, default=float))
    (args.out / "fidelity_steps.md").write_text(table + "\n")
    _write_csv(rows, args.out / "fidelity_steps.csv")
    main_trace = [r for r in results if r["cell"] == 0 and r["kind"] == "noise_free"]
    longest = max(main_trace, key=lambda r: r["t_end"])   # plot the longer of the two noise-free runs
    _plot(longest["trace"], args.out / "fidelity.png", longest)
    if len(rows) > 1:
        _plot_steps(rows, args.out / "fidelity_steps.png")
    print(f"wrote {args.out / 'fidelity.json'} in {out['wall_seconds']:.0f} s")
    return 0


def combine(argv: list[str]) -> int:
    """``--combine A.json B.json ... [--out DIR]``: the step study's table, CSV and plot of the cells of several
    stored ``fidelity.json`` (e.g. a 31.25 µs run added to a 125/62.5 µs run); a later file's cell replaces an
    earlier one's."""
    ap = argparse.ArgumentParser(prog="python -m eval.fidelity --combine")
    ap.add_argument("--combine", nargs="+", type=Path, required=True, metavar="JSON")
    ap.add_argument("--out", type=Path, default=Path("runs/fidelity"))
    args = ap.parse_args(argv)
    cells: dict = {}
    for path in args.combine:
        for row in json.loads(path.read_text(encoding="utf-8"))["step_convergence"]:
            cells[(row["timestep"], row["contact_state"], row.get("integrator"))] = row
    rows = list(cells.values())
    args.out.mkdir(parents=True, exist_ok=True)
    table = step_table(rows)
    print(table)
    (args.out / "fidelity_steps.md").write_text(table + "\n")
    _write_csv(rows, args.out / "fidelity_steps.csv")
    _plot_steps(rows, args.out / "fidelity_steps.png")
    print(f"wrote {args.out / 'fidelity_steps.md'}")
    return 0


def report_main(row: dict, seeds: int) -> None:
    """Print the main cell in full: noise-free, noisy, features, first ticks and events."""
    print(f"\n== Paper parameters in coman-run (fidelity={row['fidelity']}, physics step {row['timestep']:g} s, "
          f"contact_state={row['contact_state']}) ==")
    print("noise-free runs:")
    for v, r in row["noise_free"].items():
        end = f"FELL at {r['t_fall']:.2f} s" if r["fell"] else "survived"
        print(f"  v_ref {float(v):.3f}: {end}, mean speed {r['mean_speed']:.3f} m/s, fitness {r['fitness']:.1f}, "
              f"strikes {r['n_strikes_r']}/{r['n_strikes_l']}, "
              f"flight {r['features'].get('flight_ratio', float('nan')):.3f}")
    print(f"noisy runs ({seeds} seeds, torque noise on):")
    for v, n in row["noisy"].items():
        print(f"  v_ref {float(v):.3f}: survived {n['survived']}/{n['n']}, falls/100 s {n['hazard_per_100s']:.2f} "
              f"({n['hazard_ci95'][0]:.2f}-{n['hazard_ci95'][1]:.2f}), median fall "
              f"{n['median_t_fall'] if n['median_t_fall'] is not None else float('nan'):.1f} s")
    print("gait features (30 s, 3 noisy seeds) vs the original (docs/results.md#the-originals-published-results):")
    for v, f in row["features"].items():
        for k, ref in f["original"].items():
            o = f["ours"][k] if f["ours"][k] is not None else float("nan")
            print(f"  v_ref {float(v):.2f} {k:18s} ours {o:8.4f}   original {ref:8.4f}"
                  f"   {'ok' if f['within_tolerance'][k] else 'OUTSIDE tolerance'}")
    ticks = row["first_ticks"]
    print("first ticks, torque refs [N·m] (R hip, R knee, R ankle, L hip, L knee, L ankle, R sh, L sh, R elb, L elb):")
    for tick in REF_TICKS_MS:
        ours = ticks["tau"].get(tick)
        print(f"  {tick:4d} ms ours  " + (" ".join(f"{x:8.2f}" for x in ours) if ours else "n/a"))
        print("          orig  " + " ".join(f"{x:8.2f}" for x in REF_TAU[tick]))
    print("first controller events (ours vs original):")
    for i, (name, t) in enumerate(REF_EVENTS):
        ours = ticks["events"][i] if i < len(ticks["events"]) else None
        print(f"  {name:11s} {t:6.3f} s   ours: {f'{ours[0]} {ours[1]:.3f} s' if ours else 'n/a'}")


def _end(r: dict) -> str:
    return f"{r['t_end']:.0f}" if not r["fell"] else f"{r['t_fall']:.1f}"


def step_table(rows: list[dict]) -> str:
    """The step study as a markdown table, one line per cell."""
    lines = ["| step | contact states on | 1.475 m/s: survived, falls/100 s (95 %) | 1.5 m/s: survived, falls/100 s "
             "(95 %), falls in 5–40 s | noise-free end 1.475 / 1.5 [s] | stiction share | features within tol. "
             "(1.45 / 1.5) | stride freq. at 1.45 [Hz] | first events |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (-r["timestep"], r["contact_state"])):
        a, b = r["noisy"]["1.475"], r["noisy"]["1.5"]
        nf = r["noise_free"]
        feats = " / ".join(f"{sum(f['within_tolerance'].values())}/{len(f['within_tolerance'])}"
                           if f["n_survived"] else "none ran 30 s" for f in r["features"].values())
        f145 = r["features"]["1.45"]["ours"]["stride_frequency"]
        ta = r["first_ticks_agreement"]
        lines.append(
            f"| {r['timestep'] * 1e6:g} µs | {r['contact_state'].replace('_', ' ')} | {a['survived']}/{a['n']}, "
            f"{a['hazard_per_100s']:.2f} ({a['hazard_ci95'][0]:.2f}–{a['hazard_ci95'][1]:.2f}) | "
            f"{b['survived']}/{b['n']}, {b['hazard_per_100s']:.2f} ({b['hazard_ci95'][0]:.2f}–"
            f"{b['hazard_ci95'][1]:.2f}), {b['falls_5_40s']} | {_end(nf['1.475'])} / {_end(nf['1.5'])} | "
            f"{r['stiction_share']:.0%} | {feats} | {f145 if f145 is not None else float('nan'):.3f} | "
            f"{'same order' if ta['events_same_order'] else 'order differs'}, "
            f"≤ {ta['events_max_gap_s'] * 1e3:.0f} ms |")
    return "\n".join(lines)


def _write_csv(rows: list[dict], path: Path) -> None:
    import csv

    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["timestep_s", "contact_state", "speed", "survived", "n", "hazard_per_100s", "hazard_lo",
                    "hazard_hi", "median_t_fall", "falls_5_40s", "noise_free_t_end", "stiction_share"])
        for r in rows:
            for v in SPEEDS:
                n = r["noisy"][str(v)]
                w.writerow([r["timestep"], r["contact_state"], v, n["survived"], n["n"],
                            f"{n['hazard_per_100s']:.4f}", f"{n['hazard_ci95'][0]:.4f}", f"{n['hazard_ci95'][1]:.4f}",
                            n["median_t_fall"], n["falls_5_40s"], r["noise_free"][str(v)]["t_end"],
                            f"{r['stiction_share']:.4f}"])


def _plot_steps(rows: list[dict], path: Path) -> None:
    """Fall hazard of the paper set against the physics step, one line per arrangement, one panel per speed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9.5, 3.8), sharey=True)
    for ax, v in zip(axes, SPEEDS, strict=True):
        for k, arr in enumerate(("accepted", "last_stage")):
            rs = sorted((r for r in rows if r["contact_state"] == arr), key=lambda r: r["timestep"])
            if not rs:
                continue
            dt = np.array([r["timestep"] * 1e6 for r in rs]) * (1.0 + 0.03 * (k - 0.5))
            n = [r["noisy"][str(v)] for r in rs]
            h = np.array([x["hazard_per_100s"] for x in n])
            lo = np.array([x["hazard_ci95"][0] for x in n])
            hi = np.array([x["hazard_ci95"][1] for x in n])
            floor = 0.02
            hp = np.maximum(h, floor)
            ax.errorbar(dt, hp, yerr=[hp - np.maximum(lo, floor), np.maximum(hi - hp, 0.0)], marker="o", capsize=3,
                        color=f"C{k}", label=f"contact states on the {arr.replace('_', ' ')} state")
            for x, y, e in zip(dt, hp, n, strict=True):
                ax.annotate(f"{e['survived']}/{e['n']}", (x, y), textcoords="offset points", xytext=(5, 3),
                            fontsize=7, color=f"C{k}")
        if v == STEP_STUDY_SPEED:
            ax.axhline(ORIGINAL_HAZARD_1P475, ls="--", color="k", lw=1, label="original: about half survive 70 s")
        ax.set_xscale("log")
        ax.set_yscale("log")
        steps = sorted({r["timestep"] * 1e6 for r in rows})
        ax.xaxis.set_minor_formatter(plt.NullFormatter())
        ax.set_xticks(steps, [f"{x:g}" for x in steps])
        ax.set_xlabel("physics step [µs] (RK4 stages)")
        ax.set_title(f"paper set at {v} m/s, torque noise on", fontsize=10)
    axes[0].set_ylabel("falls per 100 s")
    axes[0].legend(fontsize=7)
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
