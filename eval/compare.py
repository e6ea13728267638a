"""Every agent side by side on one protocol, scored on the paper's fitness.

Protocol (one for all agents): the piecewise-random speed command of ``ComanRun-v0`` (``speed_profile="random"``,
1.25–1.7 m/s), the same 10 fixed seeds for every agent (a seed fixes the command and the noise streams, so every
agent sees the same 10 commands), ``--duration`` seconds (70 s, the paper's horizon), one stated ``--fidelity``,
deterministic actions, torque noise on (the env's evaluation conditions).

Rows:

* ``paper set (pass-through)``: the paper's parameters (``ControllerParams.paper()``), v_ref = command;
* ``PSO set`` / ``CMA set``: ``assets/params/tracking_pso.json`` / ``tracking_cma.json`` driven the same way
  (rows whose file does not exist are skipped and listed under "skipped");
* ``pass-through baseline (speed)``: the env's default parameter set at this fidelity, v_ref = command — the
  reference the speed-mode agents must beat (same controller underneath);
* ``speed-law baseline (params)``: params mode, the 8 parameters = ``params.speed_laws(command)`` — the reference of
  the params-mode agents;
* one row per (algorithm, action mode) from the ``runs/`` directories given on the command line (several training
  seeds pool into one row).

Columns: fitness (mean ± std over all episodes of the row), survival (fraction of episodes reaching the horizon),
mean end time [s] (the horizon, or the time of the fall),
tracking RMS [m/s] (1 s running mean of the forward speed against the command, from t = 5 s; mean ± std over
episodes), the matched RMS [m/s] (the same against the command's 1 s running mean: the benchmark's measure and the
error the fitness scores), and the training budget (simulated seconds and wall hours; RL: ``budget.json`` of each
run, mean over the row's runs; optimiser sets: the ``summary.json`` of ``--pso-run`` / ``--cma-run`` or the file's
provenance).

Outputs: ``<out>/compare.md``, ``<out>/compare.json`` and ``<out>/learning_curves.png`` (fitness against simulated
seconds: the RL runs' training evaluations — 5 fixed-seed episodes at the training fidelity and duration —, the
optimisers' best-so-far when their run directories are given, and the fixed rows as horizontal lines).

Usage::

    python -m eval.compare runs/ppo-speed-s0 runs/sac-params-s0 ... [--fidelity paper] [--timestep S] [--seeds 10]
        [--duration 70] [--workers 2] [--which final|best] [--pso-run runs/pso] [--cma-run runs/cma]
        [--out runs/compare]

The benchmark's evaluation (docs/rl.md#evaluation)::

    python -m eval.compare --benchmark runs/ppo-speed_residual-s* runs/sac-speed_residual-s* ... --workers 2

scores every run and the law of its action mode on the 100 held-out episodes (baselines.rl.heldout), pools the runs
of each (algorithm, action mode) row, and prints and writes (``benchmark.json``, ``benchmark.md``) each row's
statistics and the verdict of the acceptance test (baselines.rl.evaluation.benchmark_verdict). ``--reference RUN``
also compares every row with that run on the same episodes, paired (the preview track's ``train.preview_lead`` run,
docs/rl.md#the-preview-track). Scored episodes are kept in ``--cache-dir`` (default ``runs/heldout_cache``) as they
finish, and a later report under the same code takes them from there: adding a run scores only that run, and a
crash loses only the episodes in flight (``--no-cache`` scores everything again).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baselines.command_line import (
    add_out_argument,
    add_seeds_argument,
    add_timestep_argument,
    add_workers_argument,
    announce_compilation,
    positive_seconds,
    repo_relative,
)
from baselines.optim.pool import JobFailure, run_jobs

ROOT = Path(__file__).resolve().parents[1]
PARAMS_DIR = ROOT / "assets" / "params"
OPTIMISED_SETS: tuple[tuple[str, str, str], ...] = (
    ("PSO set (pass-through)", "tracking_pso.json", "pso"),
    ("CMA set (pass-through)", "tracking_cma.json", "cma"),
)


@dataclass(frozen=True)
class AgentSpec:
    """One agent to evaluate.

    Attributes:
        row: label of the table row it is pooled into.
        kind: ``"passthrough"`` (speed mode, v_ref = command), ``"laws"`` (params mode, speed laws of the command)
            or ``"sb3"`` (a trained run directory).
        action_mode: ``"speed"`` or ``"params"``.
        params: parameter file, ``"paper"`` or ``None`` (env default) — baselines only (a run keeps its own).
        run_dir: the run directory (``kind="sb3"``).
        which: ``"final"`` or ``"best"`` model of the run.
    """

    row: str
    kind: str
    action_mode: str
    params: str | None = None
    run_dir: str | None = None
    which: str = "final"


# ---------------------------------------------------------------------------------------------- worker side
_CACHE: dict[tuple, tuple[Any, Any]] = {}


def _worker_init() -> None:
    import torch

    torch.set_num_threads(1)
    warnings.filterwarnings("ignore", message=".*precision lowered.*")


_INITIALISED = [False]


def _compare_job(job: dict) -> dict:
    """One (agent, seed) episode of the protocol, run by the job runner (torch set to one thread per worker)."""
    if not _INITIALISED[0]:
        _worker_init()
        _INITIALISED[0] = True
    return evaluate_job(job["agent"], job["seed"], job["fidelity"], job["duration"], job["timestep"])


def is_sb3_run(run_dir: str | Path | None) -> bool:
    """Whether ``run_dir`` holds an SB3 agent of ``train.rl`` (not a ``train.linear_policy`` or
    ``train.preview_lead`` run, which :func:`baselines.rl.heldout.load_contender` builds)."""
    from baselines.rl.linear import is_linear_run
    from baselines.rl.preview import is_preview_run

    return run_dir is not None and not (is_linear_run(run_dir) or is_preview_run(run_dir))


def _build(agent: AgentSpec, fidelity: str, duration: float, timestep: float | None = None) -> tuple[Any, Any]:
    """(policy, env) for ``agent`` at the evaluation fidelity, duration and physics step (``None``: the fidelity
    profile's), cached per worker process."""
    key = (agent, fidelity, duration, timestep)
    if key in _CACHE:
        return _CACHE[key]
    from baselines.rl.envs import make_env
    from baselines.rl.policies import baseline_policy
    from baselines.rl.protocol import TaskSpec, with_task
    from baselines.rl.runs import load_agent

    if agent.kind == "sb3" and not is_sb3_run(agent.run_dir):      # train.linear_policy, train.preview_lead
        from baselines.rl.heldout import load_contender

        built = load_contender(agent.run_dir, TaskSpec(fidelity=fidelity, duration=duration, speed_profile="random",
                                                       timestep=timestep))
    elif agent.kind == "sb3":
        assert agent.run_dir is not None
        loaded = load_agent(agent.run_dir, which=agent.which)
        task = with_task(loaded.task, fidelity=fidelity, duration=duration, speed_profile="random", timestep=timestep)
        env = make_env(task, schedule=False, monitor=False)
        built = (loaded, env)
    else:
        task = TaskSpec(action_mode=agent.action_mode, fidelity=fidelity, duration=duration, speed_profile="random",
                        params=agent.params, timestep=timestep)
        env = make_env(task, schedule=False, monitor=False)
        built = (baseline_policy(env), env)
    _CACHE[key] = built
    return built


def evaluate_job(agent: AgentSpec, seed: int, fidelity: str, duration: float,
                 timestep: float | None = None) -> dict[str, Any]:
    """One (agent, seed) episode → its :class:`~baselines.rl.episodes.EpisodeResult` as a dict (+ wall seconds)."""
    from baselines.rl.episodes import run_episode

    t0 = time.perf_counter()
    try:
        policy, env = _build(agent, fidelity, duration, timestep)
        res = run_episode(policy, env, seed).to_dict()
    except Exception as exc:  # noqa: BLE001 - one broken agent must not sink the whole comparison
        return {"error": f"{type(exc).__name__}: {exc}", "seed": int(seed)}
    res["wall_s"] = time.perf_counter() - t0
    return res


# ---------------------------------------------------------------------------------------------- rows and budgets
def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def run_label(run_dir: str | Path) -> tuple[str, str, dict[str, Any]]:
    """(row label, action mode, config) of a run directory written by ``train.rl`` (or ``train.linear_policy``,
    ``train.preview_lead``); runs with the command preview form rows of their own."""
    cfg = _read_json(Path(run_dir) / "config.json")
    if cfg is None:
        raise FileNotFoundError(f"{run_dir}: no config.json (not a train.rl run directory)")
    mode = cfg["task"]["action_mode"]
    task = cfg["task"]
    extras = [x for x, on in (("residual", task.get("residual")), ("preview", task.get("command_preview"))) if on]
    label = f"{cfg['algo'].upper()} ({', '.join([mode, *extras])})"
    return label, mode, cfg


def _find_budget(d: Any) -> dict[str, float]:
    """Budget numbers found anywhere in a provenance dict (keys sim_seconds, wall_seconds / wall_hours)."""
    out: dict[str, float] = {}
    if isinstance(d, dict):
        for k, v in d.items():
            if k in ("sim_seconds", "wall_seconds", "wall_hours") and isinstance(v, (int, float)):
                out.setdefault(k, float(v))
            elif isinstance(v, dict):
                for kk, vv in _find_budget(v).items():
                    out.setdefault(kk, vv)
    if "wall_seconds" in out and "wall_hours" not in out:
        out["wall_hours"] = out["wall_seconds"] / 3600.0
    return out


def collect_agents(run_dirs: Sequence[str], *, which: str = "final", params_dir: Path = PARAMS_DIR,
                   opt_runs: dict[str, str | None] | None = None) -> tuple[list[AgentSpec], dict[str, dict],
                                                                         list[str]]:
    """The agents of the comparison, each row's budget, and the rows skipped (with the reason)."""
    agents: list[AgentSpec] = []
    budgets: dict[str, dict] = {}
    skipped: list[str] = []
    opt_runs = opt_runs or {}
    agents.append(AgentSpec("paper set (pass-through)", "passthrough", "speed", params="paper"))
    budgets["paper set (pass-through)"] = {"note": "the original's optimisation (not re-run here)"}
    for label, fname, algo in OPTIMISED_SETS:
        path = params_dir / fname
        if not path.exists():
            skipped.append(f"{label}: {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path} does not exist")
            continue
        agents.append(AgentSpec(label, "passthrough", "speed", params=str(path)))
        b: dict[str, Any] = {}
        summary = _read_json(Path(opt_runs[algo]) / "summary.json") if opt_runs.get(algo) else None
        if summary is not None:
            b = {"sim_seconds": float(summary.get("sim_seconds", math.nan)),
                 "wall_hours": float(summary.get("wall_seconds", math.nan)) / 3600.0, "source": opt_runs[algo]}
        else:
            b = _find_budget((_read_json(path) or {}).get("provenance", {}))
            if b:
                b["source"] = f"{fname} provenance"
        budgets[label] = b
    agents.append(AgentSpec("pass-through baseline (speed)", "passthrough", "speed"))
    budgets["pass-through baseline (speed)"] = {"note": "no training"}
    agents.append(AgentSpec("speed-law baseline (params)", "laws", "params"))
    budgets["speed-law baseline (params)"] = {"note": "no training"}
    per_row: dict[str, list[dict]] = {}
    for rd in run_dirs:
        try:
            label, mode, _cfg = run_label(rd)
        except FileNotFoundError as e:
            skipped.append(str(e))
            continue
        agents.append(AgentSpec(label, "sb3", mode, run_dir=str(rd), which=which))
        b = _read_json(Path(rd) / "budget.json") or {}
        per_row.setdefault(label, []).append(b)
    for label, bs in per_row.items():
        budgets[label] = {
            "sim_seconds": float(np.mean([b.get("train_sim_seconds", math.nan) for b in bs])),
            "eval_sim_seconds": float(np.mean([b.get("eval_sim_seconds", math.nan) for b in bs])),
            "wall_hours": float(np.mean([b.get("wall_hours", b.get("wall_seconds", math.nan) / 3600.0) for b in bs])),
            "timesteps": float(np.mean([b.get("timesteps", math.nan) for b in bs])),
            "n_runs": len(bs), "source": "budget.json (mean over the row's runs; sim_seconds = training steps)"}
    return agents, budgets, skipped


def _mean_std(x: Sequence[float]) -> tuple[float, float]:
    a = np.asarray([v for v in x if v is not None and np.isfinite(v)], dtype=np.float64)
    if a.size == 0:
        return float("nan"), float("nan")
    return float(a.mean()), float(a.std())


def summarise(agents: Sequence[AgentSpec], results: Sequence[dict], budgets: dict[str, dict]) -> list[dict]:
    """One table row per ``AgentSpec.row`` (episodes of all its agents pooled)."""
    rows: dict[str, dict] = {}
    for agent, res in zip(agents, results, strict=True):
        r = rows.setdefault(agent.row, {"row": agent.row, "kind": agent.kind, "action_mode": agent.action_mode,
                                        "agents": [], "episodes": []})
        ident = repo_relative(agent.run_dir or agent.params or "env default")
        if ident not in r["agents"]:
            r["agents"].append(ident)
        r["episodes"].extend(res)
    out = []
    for label, r in rows.items():
        eps = r["episodes"]
        fm, fs = _mean_std([e["fitness"] for e in eps])
        tm, tsd = _mean_std([e["tracking_rms"] for e in eps])
        mm, msd = _mean_std([e.get("matched_rms", math.nan) for e in eps])
        comps = sorted({k for e in eps for k in e["components"]})
        r.update(fitness_mean=fm, fitness_std=fs, survival=float(np.mean([not e["fell"] for e in eps])),
                 t_end_mean=float(np.mean([e["t_end"] for e in eps])),
                 tracking_rms_mean=tm, tracking_rms_std=tsd, matched_rms_mean=mm, matched_rms_std=msd,
                 n_episodes=len(eps),
                 components={k: _mean_std([e["components"].get(k, math.nan) for e in eps])[0] for k in comps},
                 unstable=int(sum(bool(e["unstable"]) for e in eps)), budget=budgets.get(label, {}),
                 tracking_source=sorted({e["tracking_source"] for e in eps}))
        out.append(r)
    return out


def _fmt(x: float, nd: int = 1) -> str:
    return "—" if x is None or not np.isfinite(x) else f"{x:.{nd}f}"


def to_markdown(rows: Sequence[dict], protocol: dict[str, Any], skipped: Sequence[str]) -> str:
    lines = [
        "# Agents compared on the paper's fitness",
        "",
        f"Protocol: {protocol['n_seeds']} fixed seeds (the same piecewise-random commands in "
        f"[{protocol['command_range'][0]}, {protocol['command_range'][1]}] m/s for every agent), "
        f"{protocol['duration']:g} s each, fidelity **{protocol['fidelity']}**, deterministic actions. "
        "Fitness: the paper's (max 2600), mean ± std over episodes. Tracking RMS: 1 s running mean of the forward "
        f"speed vs the command from t = {protocol['tracking_t0']:g} s [m/s] (none for episodes that fell earlier); "
        "matched: the same vs the command's own 1 s running mean (the RL benchmark's measure, the error the fitness "
        "scores). Budget: training simulated seconds "
        "and wall hours (RL: mean over the row's runs).",
        "",
        "| agent | mode | runs | fitness | survival | mean t_end [s] | tracking RMS [m/s] | matched RMS [m/s] | "
        "budget [sim s] | budget [wall h] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        b = r["budget"]
        lines.append(
            f"| {r['row']} | {r['action_mode']} | {len(r['agents'])} | {_fmt(r['fitness_mean'])} ± "
            f"{_fmt(r['fitness_std'])} | {r['survival']:.0%} | {_fmt(r['t_end_mean'])} | "
            f"{_fmt(r['tracking_rms_mean'], 3)} ± "
            f"{_fmt(r['tracking_rms_std'], 3)} | {_fmt(r['matched_rms_mean'], 3)} ± {_fmt(r['matched_rms_std'], 3)} | "
            f"{_fmt(b.get('sim_seconds', math.nan), 0)} | "
            f"{_fmt(b.get('wall_hours', math.nan), 2)} |")
    if skipped:
        lines += ["", "Skipped:", *[f"- {s}" for s in skipped]]
    notes = [r for r in rows if r.get("unstable")]
    if notes:
        lines += ["", "Numerically unstable episodes: " + ", ".join(f"{r['row']}: {r['unstable']}" for r in notes)]
    lines += ["", f"Generated by `python -m eval.compare` in {protocol['wall_s']:.0f} s wall "
              f"({protocol['workers']} workers).", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------- learning curves
def learning_curves(run_dirs: Sequence[str], opt_runs: dict[str, str | None]) -> list[dict]:
    """Curves of fitness against simulated seconds: RL evaluations and optimisers' best-so-far."""
    curves = []
    for rd in run_dirs:
        path = Path(rd) / "evaluations.jsonl"
        if not path.exists():
            continue
        try:
            label, _, _ = run_label(rd)
        except FileNotFoundError:
            continue
        rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
        curves.append({"label": label, "run": str(rd), "kind": "rl",
                       "sim_seconds": [r["train_sim_seconds"] for r in rows],
                       "fitness": [r["fitness_mean"] for r in rows]})
    for algo, rd in opt_runs.items():
        summary = _read_json(Path(rd) / "summary.json") if rd else None
        if not summary or not summary.get("history"):
            continue
        hist = summary["history"]
        curves.append({"label": f"{algo.upper()} (best so far, its own objective)", "run": str(rd), "kind": "opt",
                       "sim_seconds": np.cumsum([h["sim_seconds"] for h in hist]).tolist(),
                       "fitness": [h["best_so_far"] for h in hist]})
    return curves


def plot_curves(curves: Sequence[dict], rows: Sequence[dict], path: Path) -> bool:
    """Write the learning-curve figure; False if matplotlib is unavailable."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, ax = plt.subplots(figsize=(8, 5))
    colours: dict[str, Any] = {}
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]

    def colour(label: str) -> Any:
        return colours.setdefault(label, cycle[len(colours) % len(cycle)])

    labelled: set[str] = set()
    for c in curves:
        ax.plot(c["sim_seconds"], c["fitness"], "-" if c["kind"] == "rl" else "--", color=colour(c["label"]),
                alpha=0.8, marker="o" if c["kind"] == "rl" else None, ms=3,
                label=None if c["label"] in labelled else c["label"])
        labelled.add(c["label"])
    for r in rows:
        if r["kind"] != "sb3" and np.isfinite(r["fitness_mean"]):
            ax.axhline(r["fitness_mean"], ls=":", lw=1, color=colour(r["row"]), label=f"{r['row']} (compare protocol)")
    if any(c["sim_seconds"] and max(c["sim_seconds"]) > 0 for c in curves):
        ax.set_xscale("log")
    ax.set_xlabel("training budget [simulated s]")
    ax.set_ylabel("fitness (paper's, max 2600)")
    ax.set_title("Learning curves (RL: 5 fixed-seed evaluation episodes at the training fidelity)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


# ---------------------------------------------------------------------------------------------- driver
def drop_failed(agents: list, per_agent: list[list[dict]], skipped: list[str]) -> tuple[list, list[list[dict]]]:
    """The agents whose every episode ran, with their results; each other agent is added to ``skipped`` (and
    printed) with its first error."""
    ok_agents, ok_results = [], []
    for agent, res in zip(agents, per_agent, strict=True):
        errors = sorted({r["error"] for r in res if "error" in r})
        if errors:
            skipped.append(f"{agent.row} ({agent.run_dir or agent.params or 'env default'}): failed: {errors[0]}")
            print(f"skipped: {skipped[-1]}", flush=True)
            continue
        ok_agents.append(agent)
        ok_results.append(res)
    return ok_agents, ok_results


def run_compare(run_dirs: Sequence[str], *, fidelity: str = "paper", n_seeds: int = 10, duration: float = 70.0,
                timestep: float | None = None, workers: int = 2, which: str = "final",
                out: str | Path = Path("runs") / "compare",
                opt_runs: dict[str, str | None] | None = None, params_dir: Path = PARAMS_DIR,
                plot: bool = True) -> dict[str, Any]:
    """Evaluate every agent on the protocol, write ``compare.{md,json}`` and the learning-curve plot to ``out``."""
    from baselines.rl.protocol import PROTOCOL

    if n_seeds > len(PROTOCOL.compare_seeds):
        seeds = tuple(PROTOCOL.compare_seeds[0] + k for k in range(n_seeds))
    else:
        seeds = PROTOCOL.compare_seeds[:n_seeds]
    opt_runs = opt_runs or {}
    agents, budgets, skipped = collect_agents(run_dirs, which=which, params_dir=params_dir, opt_runs=opt_runs)
    for s in skipped:
        print(f"skipped: {s}", flush=True)
    jobs = [(a, s) for a in agents for s in seeds]
    t0 = time.perf_counter()
    job_list = [{"agent": a, "seed": s, "fidelity": fidelity, "duration": duration, "timestep": timestep}
                for a, s in jobs]
    done = [0]

    def progress(job: dict, r: dict) -> None:
        done[0] += 1
        print(f"  {done[0]}/{len(jobs)} {job['agent'].row} seed {job['seed']}: "
              + (f"fitness {r['fitness']:.1f}" if "error" not in r else r["error"]), flush=True)

    announce_compilation()
    flat = run_jobs(_compare_job, job_list, workers, on_result=progress,
                    on_failure=lambda job, err: progress(job, {"error": err}))
    flat = [{"error": r.reason} if isinstance(r, JobFailure) else r for r in flat]
    wall = time.perf_counter() - t0
    per_agent = [flat[i * len(seeds):(i + 1) * len(seeds)] for i in range(len(agents))]
    agents, ok_results = drop_failed(agents, per_agent, skipped)
    rows = summarise(agents, ok_results, budgets)
    protocol = {"seeds": list(seeds), "n_seeds": len(seeds), "duration": duration, "fidelity": fidelity,
                "timestep": timestep,
                "speed_profile": "random", "command_range": list(PROTOCOL.command_range),
                "tracking_t0": PROTOCOL.tracking_t0, "running_mean_s": PROTOCOL.running_mean_s,
                "deterministic": True, "which_model": which, "workers": workers, "wall_s": wall}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    curves = learning_curves(run_dirs, opt_runs)
    shown = [{k: repo_relative(v) if k in ("run_dir", "params") and v else v for k, v in asdict(a).items()}
             for a in agents]
    report = {"protocol": protocol, "rows": rows, "skipped": skipped, "agents": shown,
              "learning_curves": curves}
    (out / "compare.json").write_text(json.dumps(report, indent=1, default=float))
    (out / "compare.md").write_text(to_markdown(rows, protocol, skipped))
    if plot:
        plot_curves(curves, rows, out / "learning_curves.png")
    return report


def run_benchmark(run_dirs: Sequence[str], *, fidelity: str = "paper", duration: float = 70.0, workers: int = 2,
                  out: str | Path = Path("runs") / "benchmark", n_commands: int | None = None,
                  n_noise: int | None = None, reference: str | None = None,
                  cache_dir: str | Path | None = None) -> dict[str, Any]:
    """The held-out evaluation of every row (runs pooled by algorithm and action mode) against the law of its action
    mode on the same episodes, with the verdict; writes ``benchmark.{json,md}`` to ``out``. ``reference``: a run
    directory (e.g. ``train.preview_lead``'s) scored on the same episodes, against which every other row is also
    compared (paired; the verdict stays against the law). ``cache_dir``: scored episodes are kept there and reused
    under the same code (``baselines.rl.episode_cache``; None, the default here: score everything; the command line
    defaults to ``runs/heldout_cache``)."""
    from baselines.rl.evaluation import EpisodeScores, row_report
    from baselines.rl.heldout import EpisodeCache, evaluate_contenders
    from baselines.rl.protocol import PROTOCOL, TaskSpec

    rows: dict[str, list[str]] = {}
    modes: dict[str, str] = {}
    for rd in run_dirs:
        label, mode, _ = run_label(rd)
        rows.setdefault(label, []).append(str(rd))
        modes[label] = mode
    episodes = PROTOCOL.heldout_episodes(n_commands, n_noise)
    done = [0]

    def progress(job: dict, r: dict) -> None:
        done[0] += 1
        print(f"  {done[0]} {job['run_dir'] or 'law'} {job['seed']}/{job['sim_seed']}: fitness {r['fitness']:.1f}",
              flush=True)

    cache = EpisodeCache(cache_dir) if cache_dir is not None else None
    if cache is not None:
        print(f"episode cache {cache.path}: {len(cache)} scored episodes under this code", flush=True)
    announce_compilation()
    laws = {m: evaluate_contenders([None], TaskSpec(action_mode=m, fidelity=fidelity, duration=duration),
                                   episodes=episodes, workers=workers, progress=progress, cache=cache)[0]
            for m in sorted(set(modes.values()))}
    report: dict[str, Any] = {"episodes": episodes, "fidelity": fidelity, "duration": duration, "rows": {}}
    ref_label, ref_scores = None, None
    if reference is not None:
        ref_label, ref_mode, _ = run_label(reference)
        ref_scores = evaluate_contenders([reference], TaskSpec(action_mode=ref_mode, fidelity=fidelity,
                                                               duration=duration), episodes=episodes,
                                         workers=workers, progress=progress, cache=cache)[0]
        report["reference"] = {"label": ref_label, "run": str(reference)}
    text = []
    for label, dirs in rows.items():
        task = TaskSpec(action_mode=modes[label], fidelity=fidelity, duration=duration)
        if ref_scores is not None and dirs == [str(reference)]:
            scores = ref_scores                                 # the reference is also a row: scored once
        else:
            scores = EpisodeScores.stack(evaluate_contenders(dirs, task, episodes=episodes, workers=workers,
                                                             progress=progress, cache=cache))
        against = (ref_label, ref_scores) if ref_scores is not None and dirs != [str(reference)] else None
        report["rows"][label], lines = row_report(label, dirs, scores, laws[modes[label]], against)
        text += lines + [""]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "benchmark.json").write_text(json.dumps(report, indent=1, default=float))
    (out / "benchmark.md").write_text("```\n" + "\n".join(text) + "```\n")
    print("\n".join(text), flush=True)
    return report


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m eval.compare", description=__doc__.splitlines()[0])
    ap.add_argument("--benchmark", action="store_true",
                    help="the benchmark's held-out evaluation and verdict (see the module docstring)")
    ap.add_argument("runs", nargs="*", help="train.rl run directories (runs/NAME)")
    ap.add_argument("--reference", default=None,
                    help="--benchmark: a run directory every row is also compared with on the same episodes (the "
                         "preview track's train.preview_lead run)")
    ap.add_argument("--fidelity", choices=("paper", "fast"), default="paper")
    add_timestep_argument(ap)
    add_seeds_argument(ap, 10, "fixed evaluation seeds")
    ap.add_argument("--duration", type=positive_seconds, default=70.0, help="episode horizon [s] (default 70)")
    add_workers_argument(ap)
    ap.add_argument("--which", choices=("final", "best"), default="final", help="model of each run")
    ap.add_argument("--pso-run", default=None, help="PSO optimiser run directory (summary.json: budget, curve)")
    ap.add_argument("--cma-run", default=None, help="CMA-ES optimiser run directory")
    add_out_argument(ap, "compare")
    ap.add_argument("--no-plot", action="store_true")
    ap.add_argument("--cache-dir", default=str(Path("runs") / "heldout_cache"),
                    help="--benchmark: where scored held-out episodes are kept and reused under the same code")
    ap.add_argument("--no-cache", action="store_true", help="--benchmark: score every episode again")
    args = ap.parse_args(argv)
    if args.benchmark:
        out = args.out if Path(args.out).name != "compare" else Path(args.out).parent / "benchmark"
        bench = run_benchmark(args.runs, fidelity=args.fidelity, duration=args.duration, workers=args.workers,
                              out=out, reference=args.reference, cache_dir=None if args.no_cache else args.cache_dir)
        return 0 if bench["rows"] else 1
    report = run_compare(args.runs, fidelity=args.fidelity, n_seeds=args.seeds, duration=args.duration,
                         timestep=args.timestep, workers=args.workers, which=args.which, out=args.out,
                         opt_runs={"pso": args.pso_run, "cma": args.cma_run}, plot=not args.no_plot)
    print((Path(args.out) / "compare.md").read_text())
    return 0 if report["rows"] else 1


if __name__ == "__main__":
    sys.exit(main())
