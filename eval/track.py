"""Speed tracking over time-varying commands (the paper's Fig. 3 experiment), over noisy seeds.

Runs the Fig. 3-like operator command (``fig3_like()``) and ``--commands`` seeded piecewise-random commands in
[1.25, 1.70] m/s (``piecewise_random``), each over ``--seeds`` torque-noise seeds, and reports per command and overall:

* survival: runs that reach the horizon ``--duration``;
* tracking RMS [m/s]: root mean square of (trace ``v_mean_1s`` − ``v_cmd``) over the samples with t ≥ 5 s while the
  robot is running (``v_mean_1s`` is the *trailing* 1 s mean, so it lags a changing command by ≈ 0.5 s; the RMS
  includes that lag, as a real-time tracker would be judged);
* sustained acceleration / deceleration [m/s²]: the largest and smallest slope of a least-squares line fitted to
  ``v_mean_1s`` over every sliding 1 s window (101 trace samples) with t ≥ 5 s; for a run that fell, windows reaching
  into the last 1 s before the fall are left out, so that the collapse itself is not counted as a deceleration;
* speed floor [m/s]: mean ``v_mean_1s`` while the command sits at its minimum over the run for ≥ 2 s, leaving out the
  first 1 s of each such hold (the trailing mean still contains the approach); for ``fig3_like`` that is the 1.25 m/s
  segment (≈ 8.6–18 s);
* the 5th–95th percentile of ``v_mean_1s`` from t ≥ 5 s (the speed range actually run);
* how many random commands reach the survival bar, ≥ 95 % of their seeds surviving (19 of 20; JSON
  ``random_commands_at_bar``);
* a gait diagnostic, step irregularity: for each foot, the change |d_i − d_(i−1)| between successive stride
  durations (strike to strike of the same foot) for the strides that end at t ≥ 5 s; the JSON gives its mean
  (``stride_change``, s) and the share of strides that change by more than 30 ms (``irregular_strides``). Over
  the same 40 random-command runs of 40 s, ``tracking_s15.json`` averages 0.05 and ``tracking_s16.json`` 0.09;
  a period-2 limp of one leg, seen before falls after a command change, raises it;
* a diagnostic beside the RMS, ``rms_centred``: the same RMS with the *centred* 1 s mean (the trailing mean 0.5 s
  later), i.e. without the filter's own lag; it is not the tracking metric, only a split of it.

``--lead T``, ``--ref-min U`` and ``--ref-max V`` feed the controller ``shaped_reference(command, lead=T, v_min=U,
v_max=V)`` instead of the command (a causal reference shaper: T × the command's slope added, the result clipped to
[U, V]; not in the paper). Every
metric is still computed against the command itself. The defaults (no lead, no cap) are the paper's controller.

``--stim-noise`` and ``--training-ground`` add the original's optimisation-only disturbances (±5 % stimulation
noise; ground bumps after 10 s, growing to 15 mm at the horizon; ``simulate``'s options of the same names) to the
torque noise. They make falls more frequent, so that a stress screen tells candidates apart in fewer runs than the
evaluation itself; an evaluation for the issue's bars leaves them off (the default).

Paper values printed beside them (docs/results.md#the-originals-published-results): |acceleration| ≈ 0.145 m/s², floor ≈
1.3 m/s for the
1.25 command, stable tracking 1.3–1.6 m/s.

Seeds never used by optimisation: run seeds 70000 + k, command seeds 80000 + j (both written into the JSON).

Outputs (``--out``, default ``runs/track``): ``track.json`` (rewritten after every finished run, so a crash loses
nothing; ``"complete": false`` until the end; failed runs are recorded with their error), ``track_fig3.png`` (Fig. 3
style plot of the ``fig3_like`` run that lasted longest, lowest seed first) and ``track_fig3_trace.npz`` (its trace).

``--agent RUN_DIR`` runs a benchmark agent (a ``train.rl``, ``train.linear_policy`` or ``train.preview_lead`` run,
docs/rl.md) instead: it drives ``ComanRun-v0`` on the same commands, each run seed being the simulation's master
seed, so every run sees the noise of the law's run with that seed; the controller under it is the env's default
set (``tracking.json``, the benchmark's law: compare with ``--params tracking``).

``--pair AGENT_JSON BASE_JSON`` runs nothing: it compares two finished reports of the same commands and seeds, run by
run (survival with Fisher's exact p, and the paired RMS differences over the random commands with bootstrap 95 %
CIs), e.g. an agent's against the law's ``eval/results/tracking/track.json``.

Usage: ``python -m eval.track [--params NAME|PATH | --agent RUN_DIR] [--seeds 20] [--commands 20] [--duration 70]
[--workers auto] [--fidelity paper] [--out runs/track]``. Exit status 0, 1 if any run failed (recorded in the JSON),
2 for bad arguments.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from baselines.analysis.tracking import (
    ANALYSIS,
    PAPER_TRACKING,
    SEEDS,
    analyse_trace,
    commands_at_bar,
    make_command,
    make_reference,
    profile_minimum,
    summarise,
)
from baselines.command_line import (
    add_params_argument,
    add_run_arguments,
    add_seeds_argument,
    announce_compilation,
    check_params,
    failure_printer,
    load_params,
    nonneg_int,
    nonneg_seconds,
    physics_options,
    positive_seconds,
    positive_speed,
    repo_relative,
    write_json,
)
from baselines.optim.pool import run_jobs
from coman_run_env.task.speed_profiles import REFERENCE_SHAPING


def _agent_run(job: dict, cmd: Any) -> Any:
    """The :class:`~coman_run_env.simulation.SimResult` of the benchmark run ``job["agent"]`` (a ``train.rl``,
    ``train.linear_policy`` or ``train.preview_lead`` directory) driving ``ComanRun-v0`` on the command ``cmd``, with
    the run seed as the simulation's master seed (the same noise as the law's run with that seed)."""
    from baselines.rl.episodes import run_episode
    from baselines.rl.heldout import load_contender
    from baselines.rl.protocol import TaskSpec

    task = TaskSpec(fidelity=job["fidelity"], duration=job["duration"], timestep=job.get("timestep"))
    policy, env = load_contender(job["agent"], task, speed_profile=cmd)
    run_episode(policy, env, job["seed"], sim_seed=job["seed"])
    return env.unwrapped.sim.result()


def _run(job: dict) -> dict:
    from coman_run_env import simulate

    cmd = make_command(job)
    if job.get("agent"):
        r = _agent_run(job, cmd)
    else:
        p = load_params(job["params"], job["fidelity"])
        r = simulate(p, cmd, duration=job["duration"], seed=job["seed"], fidelity=job["fidelity"], torque_noise=True,
                     stim_noise=job.get("stim_noise", False), training_ground=job.get("training_ground", False),
                     reference=make_reference(job, cmd), **physics_options(job))
    out = {**job, "fell": bool(r.fell), "t_end": float(r.t_end), "t_fall": r.t_fall, "status": int(r.status),
           "unstable": bool(r.unstable), **analyse_trace(r.trace, r.t_fall, profile_minimum(cmd, job["duration"]))}
    if job["command"] == "fig3":
        out["trace"] = {k: r.trace[k] for k in ("t", "v", "v_mean_1s", "v_cmd", "v_ref")}
    return out


def _fmt(s: dict, key: str, digits: int = 3) -> str:
    m, sd = s[key]["mean"], s[key]["std"]
    if not math.isfinite(m):
        return "n/a"
    return f"{m:.{digits}f}±{sd:.{digits}f}"


def print_table(summary: dict[str, dict], overall: dict, random: dict | None = None) -> None:
    """Per-command table, then the random commands together (``random``: the group the issue's tracking bar is
    about) and all runs, paper values in the last line."""
    head = (f"{'command':>10s} {'survived':>9s} {'RMS [m/s]':>12s} {'RMS centred':>12s} {'acc [m/s²]':>12s} "
            f"{'dec [m/s²]':>13s} "
            f"{'floor [m/s]':>12s} {'v p5–p95 [m/s]':>15s} {'irregular':>9s}")
    print(head)
    groups = [*summary.items(), *([("random", random)] if random and random["n"] else []), ("overall", overall)]
    for name, s in groups:
        rng = (f"{s['v_p5']['mean']:.2f}–{s['v_p95']['mean']:.2f}" if math.isfinite(s["v_p5"]["mean"]) else "n/a")
        print(f"{name:>10s} {s['survived']:4d}/{s['n']:<4d} {_fmt(s, 'rms'):>12s} {_fmt(s, 'rms_centred'):>12s} "
              f"{_fmt(s, 'acc_max'):>12s} "
              f"{_fmt(s, 'dec_min'):>13s} {_fmt(s, 'floor'):>12s} {rng:>15s} {_fmt(s, 'irregular_strides'):>9s}")
    p = PAPER_TRACKING
    print(f"{'paper':>10s} {'(70 s)':>9s} {'':>12s} {'':>12s} {p.acceleration:>12.3f} {-p.acceleration:>13.3f} "
          f"{'>' + format(p.floor, '.2f'):>12s} {f'{p.stable_min:.2f}–{p.stable_max:.2f}':>15s}"
          "   (docs/results.md#the-originals-published-results)")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m eval.track", description=__doc__.splitlines()[0])
    add_params_argument(ap, "paper")
    add_seeds_argument(ap, 20, "noise seeds per command")
    ap.add_argument("--commands", type=nonneg_int, default=20,
                    help="piecewise-random commands besides fig3_like (default 20)")
    ap.add_argument("--duration", type=positive_seconds, default=70.0, help="horizon [s] (default 70)")
    ap.add_argument("--lead", type=nonneg_seconds, default=0.0,
                    help="feed the controller shaped_reference(command, lead=T) [s] (default 0: no lead)")
    ap.add_argument("--lead-window", type=positive_seconds, default=REFERENCE_SHAPING.slope_window,
                    help=f"slope span of --lead [s] (default {REFERENCE_SHAPING.slope_window:g})")
    ap.add_argument("--ref-min", type=positive_speed, default=None,
                    help="floor of the speed fed to the controller [m/s] (default: no floor)")
    ap.add_argument("--ref-max", type=positive_speed, default=None,
                    help="cap the speed fed to the controller at this value [m/s] (default: no cap)")
    ap.add_argument("--stim-noise", action="store_true",
                    help="add the ±5%% stimulation noise (an optimisation-only disturbance; default off)")
    ap.add_argument("--training-ground", action="store_true",
                    help="add the growing ground bumps after 10 s (an optimisation-only disturbance; default off)")
    ap.add_argument("--seed-base", type=int, default=SEEDS.track_run,
                    help=f"run (noise) seeds are SEED_BASE + k (default {SEEDS.track_run}); another base screens "
                         "candidates on seeds that the final evaluation does not use")
    ap.add_argument("--command-seed-base", type=int, default=SEEDS.track_command,
                    help=f"random command j uses seed COMMAND_SEED_BASE + j (default {SEEDS.track_command})")
    ap.add_argument("--agent", default=None, metavar="RUN_DIR",
                    help="drive the env with this benchmark run (train.rl, train.linear_policy or train.preview_lead "
                         "directory) instead of running the law of --params")
    ap.add_argument("--pair", nargs=2, metavar=("AGENT_JSON", "BASE_JSON"), default=None,
                    help="run nothing: compare two track.json reports of the same commands and seeds (e.g. an "
                         "--agent run against eval/results/tracking/track.json), paired by (command, seed); writes "
                         "paired.json to --out")
    add_run_arguments(ap, "track")
    return ap


def _keyed(report: dict) -> dict[tuple[str, int], dict]:
    return {(r["command"], int(r["seed"])): r for r in report["runs"]}


def paired_tracking(agent: dict, base: dict) -> dict[str, Any]:
    """Two ``track.json`` reports of the same commands and seeds, compared run by run: survival (with Fisher's exact
    p on the random commands' falls) and, over the random commands, the paired differences agent − base of the
    tracking RMS and of ``rms_centred`` [m/s], with a bootstrap 95 % CI resampling commands, then seeds
    (``baselines.rl.evaluation.paired_bootstrap``). Raises ValueError if the two reports hold different runs."""
    from scipy.stats import fisher_exact

    from baselines.rl.evaluation import paired_bootstrap

    a, b = _keyed(agent), _keyed(base)
    if set(a) != set(b):
        only = sorted(set(a) ^ set(b))[:3]
        raise ValueError(f"the reports hold different (command, seed) runs, e.g. {only}")
    commands = sorted({c for c, _ in a if c.startswith("rand")})
    seeds = sorted({s for _, s in a})
    out: dict[str, Any] = {"commands": len(commands), "seeds": len(seeds)}
    falls = []
    for name, runs in (("agent", a), ("base", b)):
        fell = sum(runs[(c, s)]["fell"] for c in commands for s in seeds)
        falls.append(fell)
        out[name] = {"random_survived": len(commands) * len(seeds) - fell,
                     "fig3_survived": sum(not r["fell"] for (c, _), r in runs.items() if c == "fig3")}
    n = len(commands) * len(seeds)
    out["random_falls_fisher_p"] = float(fisher_exact([[falls[0], n - falls[0]], [falls[1], n - falls[1]]])[1])
    for key in ("rms", "rms_centred"):
        ma, mb = (np.array([[runs[(c, s)][key] for s in seeds] for c in commands], dtype=np.float64)
                  for runs in (a, b))
        mean, lo, hi = paired_bootstrap(ma - mb)
        out[key] = {"agent": float(np.nanmean(ma)), "base": float(np.nanmean(mb)), "paired": mean, "ci": [lo, hi]}
    return out


def print_pairing(p: dict[str, Any], agent_name: str, base_name: str) -> None:
    a, b = p["agent"], p["base"]
    print(f"{agent_name} against {base_name}, {p['commands']} random commands × {p['seeds']} seeds:")
    print(f"  random commands survived {a['random_survived']} vs {b['random_survived']} (falls: Fisher p "
          f"{p['random_falls_fisher_p']:.2f}); fig3 {a['fig3_survived']} vs {b['fig3_survived']}")
    for key, label in (("rms", "RMS against the command"), ("rms_centred", "the same, centred 1 s mean")):
        r = p[key]
        print(f"  {label}: {r['agent']:.4f} vs {r['base']:.4f} m/s, paired {r['paired']:+.4f} "
              f"[{r['ci'][0]:+.4f}, {r['ci'][1]:+.4f}]")


def run_pairing(ap: argparse.ArgumentParser, a: argparse.Namespace) -> int:
    """``--pair AGENT_JSON BASE_JSON``: the paired comparison, printed and written to ``--out``/paired.json."""
    if a.agent is not None:
        ap.error("--pair compares two finished reports and runs nothing: it takes no --agent")
    reports = []
    for path in a.pair:
        try:
            reports.append(json.loads(Path(path).read_text()))
        except (OSError, ValueError) as e:
            ap.error(f"--pair: cannot read {path}: {e}")
    try:
        pairing = paired_tracking(*reports)
    except ValueError as e:
        ap.error(f"--pair: {e}")
    print_pairing(pairing, a.pair[0], a.pair[1])
    out_dir = Path(a.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(out_dir / "paired.json", {"agent": a.pair[0], "base": a.pair[1], **pairing})
    return 0


def check_agent(ap: argparse.ArgumentParser, a: argparse.Namespace) -> str | None:
    """``--agent``'s run directory, or an argparse error for options the env path does not take."""
    if a.agent is None:
        return None
    if not (Path(a.agent) / "config.json").is_file():
        ap.error(f"--agent: {a.agent} holds no config.json (not a benchmark run directory)")
    clash = [name for name, on in (("--lead", a.lead > 0), ("--ref-min", a.ref_min is not None),
                                   ("--ref-max", a.ref_max is not None), ("--stim-noise", a.stim_noise),
                                   ("--training-ground", a.training_ground),
                                   ("--contact-state", a.contact_state is not None)) if on]
    if clash:
        ap.error(f"--agent drives the env, which takes none of {', '.join(clash)}")
    return str(a.agent)


def agent_params(run_dir: str, fidelity: str) -> str | None:
    """The parameter file under a benchmark run's env: its task's ``params``, else the env's default set."""
    from coman_run_env.env_params import default_params_path

    task = json.loads((Path(run_dir) / "config.json").read_text()).get("task", {})
    path = task.get("params") or default_params_path(fidelity)
    return None if path is None else str(path)


def plan(a: argparse.Namespace, agent: str | None, params: str | None) -> tuple[list, list[dict], dict]:
    """The commands, one job per (command, seed), and the run's recorded configuration."""
    base = {"params": params, "duration": a.duration, "fidelity": a.fidelity, "timestep": a.timestep,
            "contact_state": a.contact_state, "lead": a.lead,
            "lead_window": a.lead_window, "ref_min": a.ref_min, "ref_max": a.ref_max, "stim_noise": a.stim_noise,
            "training_ground": a.training_ground, "agent": agent}
    commands = [("fig3", None)] + [(f"rand{j:02d}", a.command_seed_base + j) for j in range(a.commands)]
    jobs = [{**base, "command": name, "command_seed": cs, "seed": a.seed_base + k}
            for name, cs in commands for k in range(a.seeds)]
    config = {**base, "params": repo_relative(params), "params_arg": a.params,
              "agent": repo_relative(agent) if agent else None, "seeds": a.seeds, "commands": a.commands,
              "run_seeds": [a.seed_base + k for k in range(a.seeds)],
              "command_seeds": {name: cs for name, cs in commands}, "analysis": ANALYSIS._asdict(),
              "paper": PAPER_TRACKING._asdict(), "torque_noise": True}
    return commands, jobs, config


def conclude(runs: list[dict], commands: list, duration: float, fig3_traces: dict[int, dict],
             out_dir: Path) -> dict:
    """Print the per-command table and the bar count, plot the best ``fig3`` run; the report's summary fields."""
    runs.sort(key=lambda r: (r["command"], r["seed"]))
    summary = {name: summarise([r for r in runs if r["command"] == name], duration) for name, _ in commands}
    overall = summarise(runs, duration)
    random = summarise([r for r in runs if r["command"].startswith("rand")], duration)
    print_table(summary, overall, random)
    at_bar = commands_at_bar(summary)
    n_rand = len(at_bar["passed"]) + len(at_bar["below"])
    if n_rand:
        below = ", ".join(f"{k} {v}" for k, v in at_bar["below"].items())
        print(f"random commands with >= {at_bar['bar']:.0%} of their seeds surviving: {len(at_bar['passed'])} of "
              f"{n_rand}" + (f" (below: {below})" if below else ""))
    best = None
    if fig3_traces:
        fig3_runs = [r for r in runs if r["command"] == "fig3"]
        best = max(fig3_runs, key=lambda r: (r["t_end"], -r["seed"]))
        tr = fig3_traces[best["seed"]]
        np.savez_compressed(out_dir / "track_fig3_trace.npz", **tr)
        plot_fig3(tr, best, out_dir / "track_fig3.png")
    return {"summary": summary, "overall": overall, "random_commands": random, "random_commands_at_bar": at_bar,
            "fig3_plotted_seed": best["seed"] if best else None}


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.pair is not None:
        return run_pairing(ap, a)
    agent = check_agent(ap, a)
    params = agent_params(agent, a.fidelity) if agent else check_params(ap, a.params, a.fidelity)
    out_dir = Path(a.out)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        ap.error(f"--out: cannot create {out_dir}: {e}")
    commands, jobs, config = plan(a, agent, params)
    runs: list[dict] = []
    failed: list[dict] = []
    fig3_traces: dict[int, dict] = {}
    json_path = out_dir / "track.json"
    t0 = time.perf_counter()

    def save(complete: bool, extra: dict | None = None) -> None:
        write_json(json_path, {"config": config, "complete": complete, "n_jobs": len(jobs), "runs": runs,
                               "failed": failed, **(extra or {}), "wall_seconds": time.perf_counter() - t0})

    def on_result(r: dict) -> None:
        for key in ("params", "agent"):
            if r.get(key):
                r[key] = repo_relative(r[key])
        tr = r.pop("trace", None)
        if tr is not None:
            fig3_traces[r["seed"]] = tr
        runs.append(r)
        end = f"fell {r['t_end']:5.1f} s" if r["fell"] else "survived"
        print(f"[{len(runs) + len(failed):4d}/{len(jobs)}] {r['command']:>7s} seed {r['seed']}: {end:>12s}  RMS "
              f"{r['rms']:.3f}  acc {r['acc_max']:+.3f} / {r['dec_min']:+.3f}  floor {r['floor']:.3f}", flush=True)
        save(False)

    on_failure = failure_printer(runs, failed, len(jobs), lambda j: f"{j['command']:>7s} seed {j['seed']}", save)

    print(f"{len(jobs)} runs: fig3_like + {a.commands} random commands × {a.seeds} seeds × {a.duration:g} s, "
          + (f"agent {agent}" if agent else f"params {a.params}") + f", fidelity {a.fidelity}, {a.workers} workers"
          + (", with stimulation noise" if a.stim_noise else "") + (", on the training ground" if a.training_ground
                                                                    else ""), flush=True)
    save(False)
    announce_compilation()
    run_jobs(_run, jobs, a.workers, lambda job, r: on_result(r), on_failure)
    extra = conclude(runs, commands, a.duration, fig3_traces, out_dir)
    save(True, extra)
    plotted = extra["fig3_plotted_seed"] is not None
    print(f"wrote {json_path}" + (f" and {out_dir / 'track_fig3.png'}" if plotted else "")
          + f" in {time.perf_counter() - t0:.0f} s ({len(failed)} failed runs)")
    return 0 if not failed else 1


def plot_fig3(tr: dict, r: dict, path: Path) -> None:
    """Fig. 3 style: command dashed, 1 s centred mean solid (the trailing mean shifted by −0.5 s, as Fig. 3 plots a
    centred average, docs/results.md#the-originals-published-results), raw waist speed thin; the paper's stable band
    shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(tr["t"])
    fig, ax = plt.subplots(figsize=(10, 4))
    p = PAPER_TRACKING
    ax.axhspan(p.stable_min, p.stable_max, color="C2", alpha=0.08, label="paper: stable 1.3–1.6 m/s")
    ax.plot(t, tr["v"], lw=0.4, color="0.65", label="waist forward speed")
    ax.plot(t - ANALYSIS.slope_window / 2, tr["v_mean_1s"], lw=1.6, color="C0", label="1 s running mean (centred)")
    ax.plot(t, tr["v_cmd"], ls="--", lw=1.2, color="k", label="command")
    if "v_ref" in tr and not np.array_equal(np.asarray(tr["v_ref"]), np.asarray(tr["v_cmd"])):
        ax.plot(t, tr["v_ref"], ls=":", lw=1.0, color="C3", label="controller reference (shaped or limited)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("speed [m/s]")
    ax.set_xlim(0, max(float(t[-1]) if len(t) else 0.0, r["duration"]))
    ax.set_ylim(0.8, 2.2)
    end = f"fell at {r['t_end']:.1f} s" if r["fell"] else f"survived {r['duration']:g} s"
    ax.set_title(f"Speed tracking, fig3_like command, seed {r['seed']} ({end}); RMS {r['rms']:.3f} m/s, "
                 f"acc {r['acc_max']:+.3f} / {r['dec_min']:+.3f} m/s²")
    ax.legend(loc="upper right", fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
