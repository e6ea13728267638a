"""CMA-ES (pycma) on a linear residual policy over the RL observation: the same-policy-class optimiser baseline.

The policy is :class:`baselines.rl.linear.LinearPolicy`, a = clip(W (o − μ)/σ + b, −1, 1), acting in the same env
stack as the RL learners (``baselines.rl.envs.make_env``: the residual action mode, after the start-up, 0.25 s
steps). θ = 0 (the search's start) is the law. Every candidate of a generation is scored on the same ``--episodes``
training episodes (common random numbers: the same commands and noise, from this run's seed stream, never the
evaluation's), by the return of the training reward (``--objective training_reward``, the RL learners' signal) or the
paper's fitness (``--objective fitness``). μ, σ are measured on the law's episodes first (their simulated time counts
in the budget; :func:`baselines.rl.linear.observation_scale`).

Why common episodes: the return of a 70 s episode depends on its random command far more than on a small change of
the policy, so candidates scored on episodes of their own are ranked mostly by the luck of their commands. Ranking
them on the same episodes compares the policies.

Usage::

    python -m train.linear_policy --action-mode speed_residual --budget-sim-s 70000 --checkpoint-sim-s 5000 \\
        --seed 0 --workers 2 --out runs/cma_linear-speed_residual-s0 [--resume]

The run directory: ``config.json``, ``checkpoints/cma_<sim s>.pkl`` (the whole CMA-ES state, the budget) and
``linear_<sim s>.npz`` (its mean policy) at every ``--checkpoint-sim-s`` mark, ``evaluations.jsonl`` (the mean policy
on the protocol's model-selection seeds at every mark), ``budget.json`` and, at the end, ``linear.npz``.
``--resume`` restarts from the newest checkpoint (at most one mark interval is lost) with the run's stored options:
``--out DIR --resume`` is enough, and an option that would change what is searched (:data:`FROZEN`) is refused.
"""

from __future__ import annotations

import argparse
import json
import pickle
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from baselines.rl.callbacks import next_mark
from baselines.rl.linear import LINEAR_ALGO, LinearPolicy, observation_scale
from baselines.rl.protocol import PROTOCOL, TaskSpec
from coman_run_env.wrappers import episode_seed

_ENVS: dict[TaskSpec, Any] = {}


def _env(task: TaskSpec, training: bool) -> Any:
    from baselines.rl.envs import make_env

    key = (task, training)
    if key not in _ENVS:
        _ENVS[key] = make_env(task, schedule=False, monitor=False, training_reward=training)
    return _ENVS[key]


def episode_job(job: dict[str, Any]) -> dict[str, float]:
    """One episode of a linear policy (``job``: task, theta, mu, sigma, n_act, seed, training, objective):
    its objective value, fitness, simulated seconds, and the observations' sums (for μ, σ)."""
    env = _env(job["task"], job["training"])
    pol = LinearPolicy(job["theta"], job["mu"], job["sigma"], job["n_act"])
    obs, _ = env.reset(seed=int(job["seed"]))
    ret, done, s1, s2, n = 0.0, False, 0.0, 0.0, 0
    info: dict[str, Any] = {}
    while not done:
        s1, s2, n = s1 + obs, s2 + obs.astype(np.float64) ** 2, n + 1
        obs, r, term, trunc, info = env.step(pol.act(obs))
        ret += float(r)
        done = term or trunc
    value = ret if job["objective"] == "training_reward" else float(info["fitness"])
    return {"value": value, "fitness": float(info["fitness"]), "sim_s": float(info["t"]), "fell": bool(term),
            "s1": s1, "s2": s2, "n": n}


def _run(jobs: list[dict], workers: int) -> list[dict]:
    from baselines.optim.pool import JobFailure, run_jobs

    res = run_jobs(episode_job, jobs, workers)
    bad = [r.reason for r in res if isinstance(r, JobFailure)]
    if bad:
        raise RuntimeError(f"{len(bad)} episodes failed, first: {bad[0]}")
    return res


FROZEN = ("action_mode", "fidelity", "duration", "episodes", "sigma0", "popsize", "objective", "normalise_episodes",
          "eval_episodes", "seed")
"""What defines the search: ``--resume`` takes these from the run's ``config.json`` and refuses a different value."""


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The command line; with ``--resume`` of an existing run, its stored arguments fill every option not given, and
    a given option of :data:`FROZEN` that differs from the stored one is refused."""
    ap = build_parser()
    args = ap.parse_args(argv)
    config = Path(args.out) / "config.json"
    if not args.resume or not config.is_file():
        return args
    explicit_parser = build_parser()
    explicit_parser.set_defaults(**{k: None for k in vars(args)})
    given = {k: v for k, v in vars(explicit_parser.parse_args(argv)).items() if v is not None}
    stored = json.loads(config.read_text())["args"]
    changed = [f"--{k.replace('_', '-')} {given[k]} (the run has {stored[k]})" for k in FROZEN
               if k in given and k in stored and given[k] != stored[k]]
    if changed:
        ap.error("--resume cannot change what is searched: " + ", ".join(changed))
    kept = {k: v for k, v in stored.items() if k in vars(args) and k not in ("out", "resume")}
    merged = {**vars(args), **kept, **given}
    return argparse.Namespace(**merged)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m train.linear_policy", description=__doc__.splitlines()[0])
    ap.add_argument("--action-mode", choices=("speed_residual", "params_residual"), default="speed_residual")
    ap.add_argument("--fidelity", choices=("paper", "fast"), default="paper")
    ap.add_argument("--duration", type=float, default=70.0, help="episode horizon [s]")
    ap.add_argument("--budget-sim-s", type=float, default=70_000.0, help="training budget [simulated s]")
    ap.add_argument("--checkpoint-sim-s", type=float, default=5000.0, help="checkpoint + evaluation marks [sim s]")
    ap.add_argument("--episodes", type=int, default=1, help="training episodes per candidate")
    ap.add_argument("--sigma0", type=float, default=0.01, help="CMA-ES initial step [action units per normalised obs]")
    ap.add_argument("--popsize", type=int, default=None, help="default: pycma's 4 + 3 ln(n)")
    ap.add_argument("--objective", choices=("training_reward", "fitness"), default="training_reward")
    ap.add_argument("--normalise-episodes", type=int, default=2, help="law episodes measuring μ, σ")
    ap.add_argument("--eval-episodes", type=int, default=len(PROTOCOL.eval_seeds))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=0, help="worker processes (0: this one)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--resume", action="store_true",
                    help="continue the run in --out from its newest checkpoint, with its stored options")
    return ap


def _normalisation(task: TaskSpec, n_obs: int, n_act: int, args: argparse.Namespace) -> tuple[Any, float]:
    """(μ, σ) of the observation on the law's episodes, and their simulated seconds."""
    zero = np.zeros(LinearPolicy.size(n_obs, n_act))
    jobs = [dict(task=task, theta=zero, mu=np.zeros(n_obs), sigma=np.ones(n_obs), n_act=n_act, training=True,
                 objective="fitness", seed=episode_seed((args.seed, 1, k))) for k in range(args.normalise_episodes)]
    from coman_run_env.observation import observation_structure

    res = _run(jobs, args.workers)
    n = sum(r["n"] for r in res)
    mean = (sum(r["s1"] for r in res) / n).astype(np.float64)
    sd = np.sqrt(np.maximum(sum(r["s2"] for r in res) / n - mean ** 2, 0.0))
    structure = observation_structure(n_act, task.command_preview)
    return observation_scale(mean, sd, structure), sum(r["sim_s"] for r in res)


def generation_seeds(run_seed: int, generation: int, episodes: int) -> list[int]:
    """The training episodes' seeds of one generation, shared by all its candidates (module docstring)."""
    return [episode_seed((run_seed, 2, generation, k)) for k in range(episodes)]


def _evaluate(state: dict[str, Any], task: TaskSpec, args: argparse.Namespace) -> dict[str, Any]:
    """The mean policy on the model-selection seeds (fitness increments, deterministic)."""
    es = state["es"]
    seeds = PROTOCOL.seeds("eval", args.eval_episodes)
    jobs = [dict(task=task, theta=np.asarray(es.mean), mu=state["mu"], sigma=state["sigma"], n_act=state["n_act"],
                 training=False, objective="fitness", seed=s) for s in seeds]
    res = _run(jobs, args.workers)
    fit = [r["fitness"] for r in res]
    return {"train_sim_seconds": state["sim_s"], "eval_sim_seconds": sum(r["sim_s"] for r in res),
            "generation": state["generation"], "fitness": fit, "fitness_mean": float(np.mean(fit)),
            "falls": float(np.mean([r["fell"] for r in res])), "wall_seconds": state["wall_s"]}


def _checkpoint(out: Path, state: dict[str, Any], mark: float) -> None:
    ck = out / "checkpoints"
    ck.mkdir(parents=True, exist_ok=True)
    tmp = ck / f"cma_{mark:.0f}.pkl.tmp"
    tmp.write_bytes(pickle.dumps(state))
    tmp.replace(ck / f"cma_{mark:.0f}.pkl")
    LinearPolicy(np.asarray(state["es"].mean), state["mu"], state["sigma"], state["n_act"]).save(
        ck / f"linear_{mark:.0f}.npz")


def _start(args: argparse.Namespace, out: Path, task: TaskSpec) -> dict[str, Any]:
    """A fresh search state, or the newest checkpoint's (``--resume``)."""
    import cma

    if args.resume:
        ckpts = sorted((out / "checkpoints").glob("cma_*.pkl"), key=lambda p: float(p.stem.split("_")[1]))
        if ckpts:
            print(f"resumed from {ckpts[-1]}", flush=True)
            return pickle.loads(ckpts[-1].read_bytes())
    env = _env(task, True)
    n_obs, n_act = env.observation_space.shape[0], env.action_space.shape[0]
    (mu, sigma), sim_s = _normalisation(task, n_obs, n_act, args)
    opts = {"seed": args.seed + 1, "verbose": -9}
    if args.popsize:
        opts["popsize"] = args.popsize
    es = cma.CMAEvolutionStrategy(np.zeros(LinearPolicy.size(n_obs, n_act)), args.sigma0, opts)
    return {"es": es, "mu": mu, "sigma": sigma, "n_act": n_act, "sim_s": sim_s, "generation": 0, "wall_s": 0.0}


def _generation(state: dict[str, Any], task: TaskSpec, args: argparse.Namespace) -> None:
    """Ask, score, tell: one CMA-ES generation (pycma minimises: it is told −objective)."""
    es = state["es"]
    cands = es.ask()
    g = state["generation"]
    seeds = generation_seeds(args.seed, g, args.episodes)
    jobs = [dict(task=task, theta=np.asarray(c), mu=state["mu"], sigma=state["sigma"], n_act=state["n_act"],
                 training=True, objective=args.objective, seed=s) for c in cands for s in seeds]
    res = _run(jobs, args.workers)
    vals = np.array([r["value"] for r in res]).reshape(len(cands), args.episodes).mean(axis=1)
    es.tell(cands, (-vals).tolist())
    state["sim_s"] += sum(r["sim_s"] for r in res)
    state["generation"] = g + 1
    print(f"gen {g + 1}: {state['sim_s']:.0f} sim-s, objective best {vals.max():.1f} mean {vals.mean():.1f}",
          flush=True)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    out = Path(args.out)
    if (out / "config.json").exists() and not args.resume:
        raise SystemExit(f"{out} already holds a run; use --resume or choose another --out")
    task = TaskSpec(action_mode=args.action_mode, fidelity=args.fidelity, duration=args.duration)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps({"algo": LINEAR_ALGO, "seed": args.seed, "task": task.to_dict(),
                                                 "args": vars(args)}, indent=1, default=str))
    state = _start(args, out, task)
    hist_path = out / "evaluations.jsonl"
    history = [json.loads(x) for x in hist_path.read_text().splitlines() if x.strip()] if hist_path.exists() else []
    history = [h for h in history if h["train_sim_seconds"] <= state["sim_s"]]
    mark = next_mark(state["sim_s"], args.checkpoint_sim_s)
    t0, wall0 = time.time(), state["wall_s"]
    while state["sim_s"] < args.budget_sim_s:
        _generation(state, task, args)
        state["wall_s"] = wall0 + time.time() - t0
        if state["sim_s"] >= min(mark, args.budget_sim_s):
            _checkpoint(out, state, min(mark, args.budget_sim_s))
            if args.eval_episodes > 0:
                history.append(_evaluate(state, task, args))
                print(f"eval @ {state['sim_s']:.0f} sim-s: fitness {history[-1]['fitness_mean']:.1f}", flush=True)
            hist_path.write_text("".join(json.dumps(h) + "\n" for h in history))
            (out / "budget.json").write_text(json.dumps({"train_sim_seconds": state["sim_s"], "wall_seconds":
                                                         state["wall_s"], "generations": state["generation"]}))
            mark = next_mark(state["sim_s"], args.checkpoint_sim_s)
    LinearPolicy(np.asarray(state["es"].mean), state["mu"], state["sigma"], state["n_act"]).save(out / "linear.npz")
    print(f"{out}: {state['generation']} generations, {state['sim_s']:.0f} simulated s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
