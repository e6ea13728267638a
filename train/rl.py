"""Train PPO or SAC on ``ComanRun-v0`` (speed or params action mode) on the piecewise-random speed-tracking task.

Usage::

    python -m train.rl --algo {ppo,sac} --action-mode {speed,params} --fidelity {paper,fast} --timesteps N \\
        --seed S --n-envs K --out runs/NAME [--resume] [--duration 70] [--eval-freq 50000] [--save-freq 100000]

Hyperparameters come from ``train/hyperparams/<algo>.yml`` (RL Zoo format, key ``ComanRun-v0-<mode>``);
``--hp key=value`` overrides one entry (value parsed as YAML). ``--timesteps`` and ``--n-envs`` default to the file's
``n_timesteps`` and ``n_envs``.

The run directory ``--out`` receives::

    config.json           everything needed to rebuild the env and the agent (read by --resume and eval.compare)
    model.zip             final model;  vecnormalize.pkl  its observation/reward statistics (when normalize is on)
    best/                 best evaluation by mean fitness: best_model.zip, vecnormalize.pkl, best.json
    checkpoints/          model_<steps>_steps.zip (+ _vecnormalize_, + SAC _replay_buffer_ for the newest only)
    evaluations.jsonl     one line per evaluation (5 deterministic episodes on fixed seeds, the paper's fitness)
    evaluations.npz       the same in SB3's EvalCallback layout (+ fitness, sim_seconds)
    budget.json           agent steps, simulated seconds (training and evaluation) and wall hours, all sessions
    tb/                   TensorBoard: SB3's scalars, episode/* (fitness, 7 components, tracking error, falls), eval/*

``--resume`` continues from the newest checkpoint (model, VecNormalize statistics, SAC replay buffer, evaluation
history and budget) up to ``--timesteps`` in total.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from baselines.sb3 import (
    ACTION_MODES,
    ALGOS,
    PROTOCOL,
    BudgetCallback,
    BudgetTracker,
    EpisodeFitnessLogger,
    FitnessEvalCallback,
    RollingCheckpoint,
    TaskSpec,
    latest_checkpoint,
    load_hyperparams,
    make_agent,
    make_vec_env,
    parse_hyperparams,
    write_checkpoint_budget,
)
from coman_run_env.body.physics import timestep_argument

CKPT_PREFIX = "model"
# Options stored in config.json that a --resume must not change (they define what is being trained).
_FROZEN = ("algo", "action_mode", "fidelity", "duration", "reward_mode", "control_dt", "speed_profile", "params",
           "residual", "seed", "timestep")
_DEFAULTS: dict[str, Any] = dict(fidelity="paper", duration=70.0, reward_mode="dense", control_dt=0.05,
                                 speed_profile="random", params=None, residual=False, seed=0, timestep=None)
OLD_PAPER_TIMESTEP = 1.25e-4
"""[s] The paper profile's step before session 14: the step of runs whose config.json records none."""


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m train.rl", description=__doc__.splitlines()[0])
    ap.add_argument("--algo", choices=sorted(ALGOS), default=None, help="required unless --resume")
    ap.add_argument("--action-mode", choices=ACTION_MODES, default=None, help="required unless --resume")
    ap.add_argument("--fidelity", choices=("paper", "fast"), default=None, help="default: paper")
    ap.add_argument("--timestep", type=timestep_argument, default=None, metavar="SECONDS",
                    help="physics step [s], dividing 1 ms (default: the fidelity profile's; the paper profile's is "
                         "62.5e-6 since session 14, 1.25e-4 before)")
    ap.add_argument("--timesteps", type=int, default=None, help="total agent steps (default: the yml n_timesteps)")
    ap.add_argument("--seed", type=int, default=None, help="default: 0")
    ap.add_argument("--n-envs", type=int, default=None, help="parallel envs (default: the yml n_envs)")
    ap.add_argument("--out", required=True, help="run directory, e.g. runs/ppo-speed-paper-s0")
    ap.add_argument("--resume", action="store_true", help="continue the run in --out from its newest checkpoint")
    ap.add_argument("--duration", type=float, default=None, help="episode horizon [s] (default 70)")
    ap.add_argument("--control-dt", type=float, default=None, help="agent period [s] (default 0.05)")
    ap.add_argument("--reward-mode", choices=("dense", "episodic"), default=None, help="default: dense")
    ap.add_argument("--speed-profile", default=None, help="env speed_profile (default: random)")
    ap.add_argument("--params", default=None, help="controller parameter JSON or 'paper' (default: env default)")
    ap.add_argument("--residual", action="store_true", default=None,
                    help="opt-in: act as a correction around the paper's law driven by the command")
    ap.add_argument("--eval-freq", type=int, default=25_000, help="agent steps between evaluations (0: none)")
    ap.add_argument("--eval-episodes", type=int, default=len(PROTOCOL.eval_seeds))
    ap.add_argument("--save-freq", type=int, default=100_000, help="agent steps between checkpoints")
    ap.add_argument("--keep-checkpoints", type=int, default=3)
    ap.add_argument("--hyperparams", default=None, help="yml file (default: train/hyperparams/<algo>.yml)")
    ap.add_argument("--hp", action="append", default=[], metavar="KEY=VALUE", help="override a yml entry")
    ap.add_argument("--vec", choices=("auto", "dummy", "subproc"), default="auto",
                    help="auto: SubprocVecEnv when n_envs > 1")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--torch-threads", type=int, default=1)
    ap.add_argument("--verbose", type=int, default=0)
    ap.add_argument("--no-final-eval", action="store_true", help="skip the evaluation at the end of training")
    return ap


def _parse_overrides(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise SystemExit(f"--hp expects KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = yaml.safe_load(v)
    return out


def _resolve(args: argparse.Namespace, stored: dict[str, Any] | None) -> dict[str, Any]:
    """The frozen options: from the CLI (fresh run) or from config.json (resume; a conflicting CLI value errors)."""
    cli = {"algo": args.algo, "action_mode": args.action_mode, "fidelity": args.fidelity, "duration": args.duration,
           "reward_mode": args.reward_mode, "control_dt": args.control_dt, "speed_profile": args.speed_profile,
           "params": args.params, "residual": args.residual, "seed": args.seed, "timestep": args.timestep}
    if stored is None:
        if cli["algo"] is None or cli["action_mode"] is None:
            raise SystemExit("--algo and --action-mode are required for a new run")
        return {k: (v if v is not None else _DEFAULTS.get(k)) for k, v in cli.items()}
    conflicts = [f"--{k.replace('_', '-')} {cli[k]!r} (run has {stored[k]!r})" for k in _FROZEN
                 if cli[k] is not None and cli[k] != stored[k]]
    if conflicts:
        raise SystemExit("--resume cannot change what is trained: " + "; ".join(conflicts))
    return {k: stored[k] for k in _FROZEN}


def _stored_config(out: Path) -> dict[str, Any]:
    cfg = json.loads((out / "config.json").read_text())
    flat = {"algo": cfg["algo"], "seed": cfg["seed"]}
    flat.update({k: cfg["task"][k] for k in _FROZEN if k in cfg["task"]})
    if "timestep" not in cfg["task"]:       # made before session 14: the paper profile then stepped at 125 µs
        flat["timestep"] = OLD_PAPER_TIMESTEP if flat.get("fidelity", "paper") == "paper" else None
    return {"flat": flat, "full": cfg}


def _versions() -> dict[str, str]:
    import gymnasium
    import stable_baselines3
    import torch

    import coman_run_env

    return {"stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__,
            "gymnasium": gymnasium.__version__, "coman_run": coman_run_env.__version__,
            "python": sys.version.split()[0]}


def _save_checkpoint(model: Any, ckpt_dir: Path, algo: str, budget: BudgetTracker) -> None:
    """Write a checkpoint in RollingCheckpoint's naming (so --resume finds it)."""
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    steps = model.num_timesteps
    write_checkpoint_budget(ckpt_dir, CKPT_PREFIX, steps, budget.train_sim_s)
    model.save(ckpt_dir / f"{CKPT_PREFIX}_{steps}_steps.zip")
    venv = model.get_vec_normalize_env()
    if venv is not None:
        venv.save(str(ckpt_dir / f"{CKPT_PREFIX}_vecnormalize_{steps}_steps.pkl"))
    if algo == "sac":
        model.save_replay_buffer(ckpt_dir / f"{CKPT_PREFIX}_replay_buffer_{steps}_steps.pkl")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    import torch
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(max(1, args.torch_threads))
    out = Path(args.out)
    stored = None
    if args.resume:
        if not (out / "config.json").exists():
            raise SystemExit(f"--resume: {out}/config.json not found")
        stored = _stored_config(out)
    elif (out / "config.json").exists():
        raise SystemExit(f"{out} already holds a run; use --resume to continue it or choose another --out")
    opts = _resolve(args, stored["flat"] if stored else None)
    algo, seed = opts["algo"], int(opts["seed"])

    if stored is not None:
        raw = dict(stored["full"]["hyperparams"])
    else:
        raw = load_hyperparams(algo, opts["action_mode"], args.hyperparams)
        raw.update(_parse_overrides(args.hp))
    hp = parse_hyperparams(raw)
    n_envs = int(args.n_envs or (stored["full"]["n_envs"] if stored else hp.n_envs))
    total = int(args.timesteps or (stored["full"]["timesteps"] if stored else hp.n_timesteps))
    task = TaskSpec(action_mode=opts["action_mode"], fidelity=opts["fidelity"], duration=float(opts["duration"]),
                    speed_profile=opts["speed_profile"], reward_mode=opts["reward_mode"],
                    control_dt=float(opts["control_dt"]), params=opts["params"], residual=bool(opts["residual"]),
                    timestep=opts["timestep"])

    out.mkdir(parents=True, exist_ok=True)
    budget = BudgetTracker(out / "budget.json", task.control_dt, n_envs)
    session = len(budget.sessions)
    config = {"algo": algo, "seed": seed, "n_envs": n_envs, "timesteps": total, "task": task.to_dict(),
              "hyperparams": raw, "normalize": hp.normalize, "eval_freq": args.eval_freq,
              "eval_episodes": args.eval_episodes, "eval_seeds": list(PROTOCOL.eval_seeds[: args.eval_episodes]),
              "save_freq": args.save_freq, "versions": _versions(),
              "created": stored["full"]["created"] if stored else time.strftime("%Y-%m-%dT%H:%M:%S"),
              "commands": (stored["full"].get("commands", []) if stored else []) + [" ".join(sys.argv)]}
    (out / "config.json").write_text(json.dumps(config, indent=1, default=str))

    subproc = args.vec == "subproc" or (args.vec == "auto" and n_envs > 1)
    venv = make_vec_env(task, n_envs, seed=seed, session=session, subproc=subproc)
    eval_seeds = PROTOCOL.eval_seeds[: args.eval_episodes] if args.eval_episodes <= len(PROTOCOL.eval_seeds) else \
        tuple(PROTOCOL.eval_seeds[0] + k for k in range(args.eval_episodes))
    eval_env = make_vec_env(task, 1, fixed_seeds=eval_seeds)

    ckpt_dir = out / "checkpoints"
    ck = latest_checkpoint(ckpt_dir, CKPT_PREFIX) if args.resume else None
    if args.resume and ck is None:
        print(f"--resume: no checkpoint in {ckpt_dir}; starting from scratch", flush=True)
    if hp.normalize is not None:
        if ck is not None and "vecnormalize" in ck:
            venv = VecNormalize.load(str(ck["vecnormalize"]), venv)
            venv.training = True
        else:
            venv = VecNormalize(venv, **hp.normalize)
        eval_env = VecNormalize(eval_env, training=False, norm_obs=hp.normalize.get("norm_obs", True),
                                norm_reward=False, clip_obs=hp.normalize.get("clip_obs", 10.0),
                                gamma=hp.normalize.get("gamma", 0.99))

    tb = str(out / "tb")
    if ck is not None:
        model = ALGOS[algo].load(str(ck["model"]), env=venv, tensorboard_log=tb, device=args.device)
        if algo == "sac" and "replay_buffer" in ck:
            model.load_replay_buffer(str(ck["replay_buffer"]))
        print(f"resumed from {ck['model']} at {model.num_timesteps} steps", flush=True)
    else:
        # residual actions: start at the polynomial law itself (zero action mean), not at a random correction
        model = make_agent(algo, venv, hp, seed=seed, tensorboard_log=tb, verbose=args.verbose, device=args.device,
                           zero_action_mean=task.residual)
    start_steps = int(model.num_timesteps)

    eval_cb = FitnessEvalCallback(eval_env, control_dt=task.control_dt, log_dir=out,
                                  n_eval_episodes=args.eval_episodes, eval_freq=max(args.eval_freq // n_envs, 1)
                                  if args.eval_freq > 0 else 0, best_model_save_path=out / "best", budget=budget,
                                  verbose=1)
    if args.resume:
        # roll the budget back to the checkpoint (wall time of every session is kept: it was spent)
        eval_cb.restore(start_steps)
        budget.eval_sim_s = sum(r["eval_sim_seconds"] for r in eval_cb.history)
        side = json.loads(Path(ck["budget"]).read_text()) if ck is not None and "budget" in ck else None
        budget.train_sim_s = float(side["train_sim_seconds"]) if side else start_steps * task.control_dt
    ckpt_cb = RollingCheckpoint(max(args.save_freq // n_envs, 1), ckpt_dir, name_prefix=CKPT_PREFIX,
                                save_replay_buffer=(algo == "sac"), save_vecnormalize=hp.normalize is not None,
                                keep_last=args.keep_checkpoints, budget=budget)
    callbacks = CallbackList([EpisodeFitnessLogger(task.control_dt, budget), eval_cb, ckpt_cb,
                              BudgetCallback(budget)])

    remaining = total - start_steps
    interrupted = False

    def _on_term(signum: int, frame: Any) -> None:  # SIGTERM → same clean path as Ctrl-C
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _on_term)
    t0 = time.time()
    try:
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=callbacks, log_interval=1, tb_log_name=algo.upper(),
                        reset_num_timesteps=ck is None, progress_bar=False)
        else:
            print(f"{out}: already at {start_steps} >= {total} steps; nothing to train", flush=True)
    except KeyboardInterrupt:
        interrupted = True
        print("interrupted: saving a checkpoint", flush=True)
    _save_checkpoint(model, ckpt_dir, algo, budget)
    ckpt_cb.init_callback(model)
    ckpt_cb._prune()
    model.save(out / "model.zip")
    if model.get_vec_normalize_env() is not None:
        model.get_vec_normalize_env().save(str(out / "vecnormalize.pkl"))
    if not interrupted and not args.no_final_eval and args.eval_episodes > 0 and remaining > 0 and (
            not eval_cb.history or eval_cb.history[-1]["timesteps"] != model.num_timesteps):
        eval_cb.init_callback(model)
        eval_cb.evaluate_now()
    info = budget.write(model.num_timesteps)
    venv.close()
    eval_env.close()
    print(f"{out}: {model.num_timesteps} steps, {info['train_sim_seconds']:.0f} simulated s of training, "
          f"{info['wall_hours']:.3f} wall h in total ({time.time() - t0:.1f} s this session)", flush=True)
    return 130 if interrupted else 0


if __name__ == "__main__":
    sys.exit(main())
