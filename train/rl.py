"""Train an SB3 / sb3-contrib agent on ``ComanRun-v0``'s tracking benchmark (docs/rl.md).

Usage (the benchmark: a budget and checkpoints in simulated seconds)::

    python -m train.rl --algo {ppo,sac,tqc,ppo_lstm} --action-mode {speed_residual,params_residual} \\
        --budget-sim-s 70000 --checkpoint-sim-s 5000 --seed S --out runs/NAME [--resume]

or by agent steps (``--timesteps N``, checkpoints every ``--save-freq`` steps, evaluations every ``--eval-freq``).

Hyperparameters come from ``train/hyperparams/<algo>.yml`` (RL Zoo format, key ``ComanRun-v0-<mode>``);
``--hp key=value`` overrides one entry (value parsed as YAML). ``--timesteps`` and ``--n-envs`` default to the file's
``n_timesteps`` and ``n_envs``.

The run directory ``--out`` receives::

    config.json           everything needed to rebuild the env and the agent (read by --resume and eval.compare)
    model.zip             final model;  vecnormalize.pkl  its observation/reward statistics (when normalize is on)
    best/                 best evaluation by mean fitness: best_model.zip, vecnormalize.pkl, best.json
    checkpoints/          model_<steps>_steps.zip (+ _vecnormalize_, + the replay buffer of the newest only)
    evaluations.jsonl     one line per evaluation (5 deterministic episodes on fixed seeds, the paper's fitness)
    evaluations.npz       the same in SB3's EvalCallback layout (+ fitness, sim_seconds)
    budget.json           agent steps, simulated seconds (training and evaluation) and wall hours, all sessions
    tb/                   TensorBoard: SB3's scalars, episode/* (fitness, 7 components, tracking error, falls), eval/*

``--resume`` continues from the newest checkpoint (model, VecNormalize statistics, replay buffer, evaluation
history and budget) up to ``--timesteps`` in total.
"""

from __future__ import annotations

import argparse
import json
import shlex
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from baselines.rl.agents import ALGOS, is_off_policy, make_agent
from baselines.rl.budget import BudgetTracker
from baselines.rl.callbacks import (
    BudgetCallback,
    EpisodeFitnessLogger,
    FitnessEvalCallback,
    RollingCheckpoint,
    SimSecondMarks,
)
from baselines.rl.envs import make_vec_env
from baselines.rl.hyperparams import AgentConfig, load_hyperparams, parse_hyperparams
from baselines.rl.protocol import ACTION_MODES, PROTOCOL, TaskSpec
from baselines.rl.runs import (
    CKPT_PREFIX,
    FROZEN_OPTIONS,
    latest_checkpoint,
    read_run_config,
    resolve_options,
)
from coman_run_env.body.physics import timestep_argument
from coman_run_env.env_config import RESIDUAL_MODES


@dataclass
class Args:
    """Command-line options (see ``python -m train.rl --help``). ``None``: the stored run's value on ``--resume``,
    else the default of :data:`baselines.rl.runs.DEFAULT_OPTIONS` or of the hyperparameter file."""

    out: str
    algo: str | None = None
    action_mode: str | None = None
    fidelity: str | None = None
    timestep: float | None = None
    timesteps: int | None = None
    seed: int | None = None
    n_envs: int | None = None
    resume: bool = False
    duration: float | None = None
    control_dt: float | None = None
    reward_mode: str | None = None
    speed_profile: str | None = None
    params: str | None = None
    residual: bool | None = None
    eval_freq: int | None = None                  # None (these four): the resumed run's own, else SCHEDULE
    eval_episodes: int | None = None
    save_freq: int | None = None
    keep_checkpoints: int = 3
    hyperparams: str | None = None
    hp: list[str] = field(default_factory=list)
    vec: str = "auto"
    device: str = "cpu"
    torch_threads: int = 1
    verbose: int = 0
    no_final_eval: bool = False
    progress: bool | None = None
    budget_sim_s: float | None = None
    checkpoint_sim_s: float | None = None
    start: str | None = None
    training_reward: bool | None = None
    command_preview: bool | None = None

    def frozen(self) -> dict[str, Any]:
        """The options that define what is trained, as given on the command line."""
        return {k: getattr(self, k) for k in FROZEN_OPTIONS}

    def overrides(self) -> dict[str, Any]:
        """``--hp KEY=VALUE`` entries, values parsed as YAML."""
        out: dict[str, Any] = {}
        for item in self.hp:
            if "=" not in item:
                raise SystemExit(f"--hp expects KEY=VALUE, got {item!r}")
            k, v = item.split("=", 1)
            out[k.strip()] = yaml.safe_load(v)
        return out


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m train.rl", description=__doc__.splitlines()[0])
    ap.add_argument("--algo", choices=sorted(ALGOS), help="required unless --resume")
    ap.add_argument("--action-mode", choices=ACTION_MODES, help="required unless --resume")
    ap.add_argument("--fidelity", choices=("paper", "fast"), help="default: paper")
    ap.add_argument("--timestep", type=timestep_argument, metavar="SECONDS",
                    help="physics step [s], dividing 1 ms (default: the fidelity profile's)")
    ap.add_argument("--timesteps", type=int, help="total agent steps (default: the yml n_timesteps)")
    ap.add_argument("--seed", type=int, help="default: 0")
    ap.add_argument("--n-envs", type=int, help="parallel envs (default: the yml n_envs)")
    ap.add_argument("--out", required=True, help="run directory, e.g. runs/ppo-speed-paper-s0")
    ap.add_argument("--resume", action="store_true", help="continue the run in --out from its newest checkpoint")
    ap.add_argument("--duration", type=float, help="episode horizon [s] (default 70)")
    ap.add_argument("--control-dt", type=float, help="agent period [s] (default 0.25)")
    ap.add_argument("--start", choices=("reset", "after_startup"), help="when the agent takes over (default: "
                    "after_startup, the 6th strike)")
    ap.add_argument("--training-reward", action=argparse.BooleanOptionalAction, default=None,
                    help="learn from coman_run_env.wrappers.TrainingReward (default: on) or the fitness increments")
    ap.add_argument("--command-preview", action=argparse.BooleanOptionalAction, default=None,
                    help="observe the command 0.5 s and 1 s ahead (default: off)")
    ap.add_argument("--budget-sim-s", type=float, help="training budget in simulated seconds (stops there; "
                    "replaces --timesteps; checkpoints and evaluations at --checkpoint-sim-s marks)")
    ap.add_argument("--checkpoint-sim-s", type=float,
                    help="with --budget-sim-s: checkpoint + evaluation every this many simulated seconds (default "
                         "5000)")
    ap.add_argument("--reward-mode", choices=("dense", "episodic"), help="default: dense")
    ap.add_argument("--speed-profile", help="env speed_profile (default: random)")
    ap.add_argument("--params", help="controller parameter JSON or 'paper' (default: env default)")
    ap.add_argument("--residual", action="store_true", default=None,
                    help="opt-in: act as a correction around the paper's law driven by the command")
    ap.add_argument("--eval-freq", type=int, help="agent steps between evaluations (0: none; default 25000; "
                    "--resume: the run's own, as for the next three)")
    ap.add_argument("--eval-episodes", type=int, help=f"model-selection episodes (default {len(PROTOCOL.eval_seeds)})")
    ap.add_argument("--save-freq", type=int, help="agent steps between checkpoints (default 100000)")
    ap.add_argument("--keep-checkpoints", type=int, default=3)
    ap.add_argument("--hyperparams", help="yml file (default: train/hyperparams/<algo>.yml)")
    ap.add_argument("--hp", action="append", default=[], metavar="KEY=VALUE", help="override a yml entry")
    ap.add_argument("--vec", choices=("auto", "dummy", "subproc"), default="auto",
                    help="auto: SubprocVecEnv when n_envs > 1")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--torch-threads", type=int, default=1)
    ap.add_argument("--verbose", type=int, default=0)
    ap.add_argument("--no-final-eval", action="store_true", help="skip the evaluation at the end of training")
    ap.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="a progress bar of the agent steps (tqdm + rich; default: on in a terminal)")
    return ap


def parse_args(argv: list[str] | None = None) -> Args:
    return Args(**vars(build_parser().parse_args(argv)))


SCHEDULE = {"eval_freq": 25_000, "eval_episodes": len(PROTOCOL.eval_seeds), "save_freq": 100_000,
            "checkpoint_sim_s": 5000.0}
"""The evaluation and checkpoint schedule's defaults, used where neither the command line nor the resumed run's
``config.json`` names a value."""


@dataclass
class Run:
    """One training session of a run directory: what is trained and its bookkeeping."""

    out: Path
    algo: str
    seed: int
    task: TaskSpec
    raw_hp: dict[str, Any]
    hp: AgentConfig
    n_envs: int
    total: int
    stored: dict[str, Any] | None
    budget: BudgetTracker


def open_run(args: Args) -> Run:
    """The run of ``--out``: a new one (refused if ``--out`` already holds a run) or the stored one (``--resume``)."""
    out = Path(args.out)
    stored = None
    if args.resume:
        if not (out / "config.json").exists():
            raise SystemExit(f"--resume: {out}/config.json not found")
        stored = read_run_config(out)
    elif (out / "config.json").exists():
        raise SystemExit(f"{out} already holds a run; use --resume to continue it or choose another --out")
    opts = resolve_options(args.frozen(), stored["flat"] if stored else None)
    full = stored["full"] if stored else None
    if full is not None and args.budget_sim_s is None and full.get("budget_sim_s") is not None:
        args.budget_sim_s = float(full["budget_sim_s"])                 # --resume keeps the run's budget
    for name, default in SCHEDULE.items():             # ... and its evaluation and checkpoint schedule, even when
        if getattr(args, name) is None:                 # it is given a new budget
            stored_value = (full or {}).get(name)
            setattr(args, name, type(default)(stored_value if stored_value is not None else default))
    if full is not None:
        raw = dict(full["hyperparams"])
    else:
        raw = load_hyperparams(opts["algo"], opts["action_mode"], args.hyperparams)
        raw.update(args.overrides())
    hp = parse_hyperparams(raw)
    n_envs = int(args.n_envs or (full["n_envs"] if full else hp.n_envs))
    task = TaskSpec(action_mode=opts["action_mode"], fidelity=opts["fidelity"], duration=float(opts["duration"]),
                    speed_profile=opts["speed_profile"], reward_mode=opts["reward_mode"],
                    control_dt=float(opts["control_dt"]), params=opts["params"], residual=bool(opts["residual"]),
                    timestep=opts["timestep"], start=opts["start"], training_reward=bool(opts["training_reward"]),
                    command_preview=bool(opts["command_preview"]))
    out.mkdir(parents=True, exist_ok=True)
    return Run(out=out, algo=opts["algo"], seed=int(opts["seed"]), task=task, raw_hp=raw, hp=hp, n_envs=n_envs,
               total=_total_steps(args, full, hp, task, n_envs), stored=full,
               budget=BudgetTracker(out / "budget.json", task.control_dt, n_envs))


def _total_steps(args: Args, full: dict[str, Any] | None, hp: AgentConfig, task: TaskSpec, n_envs: int) -> int:
    """The agent-step budget: ``--timesteps``, else enough steps for ``--budget-sim-s`` (the marks callback stops
    at the simulated-second budget first), else the stored run's or the yml's."""
    if args.timesteps:
        return int(args.timesteps)
    if args.budget_sim_s:
        return int(args.budget_sim_s / task.control_dt) + 2 * n_envs
    return int(full["timesteps"] if full else hp.n_timesteps)


def _versions() -> dict[str, str]:
    import gymnasium
    import sb3_contrib
    import stable_baselines3
    import torch

    import coman_run_env

    return {"stable_baselines3": stable_baselines3.__version__, "sb3_contrib": sb3_contrib.__version__,
            "torch": torch.__version__, "gymnasium": gymnasium.__version__, "coman_run": coman_run_env.__version__,
            "python": sys.version.split()[0]}


def write_config(run: Run, args: Args, command: str) -> None:
    """``config.json``: what ``--resume`` and ``eval.compare`` rebuild the run from, and ``command``, this session's
    command line, after those of the earlier sessions."""
    config = {"algo": run.algo, "seed": run.seed, "n_envs": run.n_envs, "timesteps": run.total,
              "task": run.task.to_dict(), "hyperparams": run.raw_hp, "normalize": run.hp.normalize,
              "eval_freq": args.eval_freq, "eval_episodes": args.eval_episodes,
              "eval_seeds": list(PROTOCOL.seeds("eval", args.eval_episodes)), "save_freq": args.save_freq,
              "budget_sim_s": args.budget_sim_s, "checkpoint_sim_s": args.checkpoint_sim_s,
              "frame_stack": run.hp.frame_stack,
              "versions": _versions(),
              "created": run.stored["created"] if run.stored else time.strftime("%Y-%m-%dT%H:%M:%S"),
              "commands": (run.stored.get("commands", []) if run.stored else []) + [command]}
    (run.out / "config.json").write_text(json.dumps(config, indent=1, default=str))


def make_envs(run: Run, args: Args, ck: dict[str, Any] | None) -> tuple[Any, Any]:
    """(training VecEnv, evaluation VecEnv), under VecNormalize when the hyperparameters ask for it (training
    statistics restored from the checkpoint on resume; the evaluation env's are synced, never learned)."""
    from stable_baselines3.common.vec_env import VecNormalize

    subproc = args.vec == "subproc" or (args.vec == "auto" and run.n_envs > 1)
    venv = make_vec_env(run.task, run.n_envs, seed=run.seed, session=len(run.budget.sessions), subproc=subproc)
    eval_env = make_vec_env(run.task, 1, fixed_seeds=PROTOCOL.seeds("eval", max(args.eval_episodes, 1)))
    norm = run.hp.normalize
    if norm is not None:
        if ck is not None and "vecnormalize" in ck:
            venv = VecNormalize.load(str(ck["vecnormalize"]), venv)
            venv.training = True
        else:
            venv = VecNormalize(venv, **norm)
        eval_env = VecNormalize(eval_env, training=False, norm_obs=norm.get("norm_obs", True), norm_reward=False,
                                clip_obs=norm.get("clip_obs", 10.0), gamma=norm.get("gamma", 0.99))
    if run.hp.frame_stack > 1:                  # the RL Zoo's order: normalise, then stack
        from stable_baselines3.common.vec_env import VecFrameStack

        venv = VecFrameStack(venv, run.hp.frame_stack)
        eval_env = VecFrameStack(eval_env, run.hp.frame_stack)
    return venv, eval_env


def make_model(run: Run, args: Args, venv: Any, ck: dict[str, Any] | None) -> Any:
    """A fresh agent, or the checkpointed one (with its replay buffer) on resume."""
    tb = str(run.out / "tb")
    if ck is None:
        # residual actions: start at the polynomial law itself (zero action mean), not at a random correction
        return make_agent(run.algo, venv, run.hp, seed=run.seed, tensorboard_log=tb, verbose=args.verbose,
                          device=args.device, zero_action_mean=run.task.residual or run.task.action_mode in
                          RESIDUAL_MODES)
    model = ALGOS[run.algo].load(str(ck["model"]), env=venv, tensorboard_log=tb, device=args.device)
    if "replay_buffer" in ck:
        model.load_replay_buffer(str(ck["replay_buffer"]))
    print(f"resumed from {ck['model']} at {model.num_timesteps} steps", flush=True)
    return model


def make_callbacks(run: Run, args: Args, eval_env: Any, ck: dict[str, Any] | None,
                   start_steps: int) -> tuple[FitnessEvalCallback, RollingCheckpoint, list[Any]]:
    """(evaluation, checkpoint, all callbacks); on resume the evaluation history and the budget are rolled back to
    the checkpoint (the wall time of every session is kept: it was spent)."""
    def every(agent_steps: int) -> int:                     # one callback call = n_envs agent steps
        return max(agent_steps // run.n_envs, 1)

    by_sim = args.budget_sim_s is not None
    eval_cb = FitnessEvalCallback(eval_env, control_dt=run.task.control_dt, log_dir=run.out,
                                  n_eval_episodes=args.eval_episodes,
                                  eval_freq=every(args.eval_freq) if args.eval_freq > 0 and not by_sim else 0,
                                  best_model_save_path=run.out / "best", budget=run.budget, verbose=1)
    if args.resume:
        eval_cb.restore(start_steps)
        run.budget.eval_sim_s = sum(r["eval_sim_seconds"] for r in eval_cb.history)
        side = json.loads(Path(ck["budget"]).read_text()) if ck is not None and "budget" in ck else None
        run.budget.train_sim_s = float(side["train_sim_seconds"]) if side else start_steps * run.task.control_dt
    ckpt_cb = RollingCheckpoint(every(args.save_freq) if not by_sim else 2**62, run.out / "checkpoints",
                                name_prefix=CKPT_PREFIX,
                                save_replay_buffer=is_off_policy(run.algo),
                                save_vecnormalize=run.hp.normalize is not None, keep_last=args.keep_checkpoints,
                                budget=run.budget)
    callbacks = [EpisodeFitnessLogger(run.task.control_dt, run.budget), eval_cb, ckpt_cb, BudgetCallback(run.budget)]
    if by_sim:
        callbacks.append(SimSecondMarks(run.budget, args.checkpoint_sim_s, args.budget_sim_s, ckpt_cb,
                                        eval_cb if args.eval_episodes > 0 else None))
    return eval_cb, ckpt_cb, callbacks


def learn(model: Any, run: Run, callbacks: list[Any], remaining: int, fresh: bool, progress: bool = False) -> bool:
    """Train ``remaining`` agent steps; True if interrupted (Ctrl-C or SIGTERM, which take the same clean path)."""
    from stable_baselines3.common.callbacks import CallbackList

    def _on_term(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _on_term)
    try:
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=CallbackList(callbacks), log_interval=1,
                        tb_log_name=run.algo.upper(), reset_num_timesteps=fresh, progress_bar=progress)
        else:
            print(f"{run.out}: already at {model.num_timesteps} >= {run.total} steps; nothing to train", flush=True)
    except KeyboardInterrupt:
        print("interrupted: saving a checkpoint", flush=True)
        return True
    return False


def finished_run(out: Path, budget_sim_s: float | None) -> bool:
    """The run in ``out`` holds its final model and has spent its training budget [simulated s], so ``--resume`` has
    nothing to do (a finished run kept without its checkpoints, as the committed benchmark runs are)."""
    budget = out / "budget.json"
    if budget_sim_s is None or not (out / "model.zip").is_file() or not budget.is_file():
        return False
    return float(json.loads(budget.read_text()).get("train_sim_seconds", 0.0)) >= budget_sim_s


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    import torch

    torch.set_num_threads(max(1, args.torch_threads))
    run = open_run(args)
    ck = latest_checkpoint(run.out / "checkpoints", CKPT_PREFIX) if args.resume else None
    if args.resume and ck is None and finished_run(run.out, args.budget_sim_s):
        print(f"{run.out}: finished ({args.budget_sim_s:g} simulated s of training spent); nothing to resume",
              flush=True)
        return 0
    write_config(run, args, "python -m train.rl " + shlex.join(sys.argv[1:] if argv is None else argv))
    if args.resume and ck is None:
        print(f"--resume: no checkpoint in {run.out / 'checkpoints'}; starting from scratch", flush=True)
    venv, eval_env = make_envs(run, args, ck)
    model = make_model(run, args, venv, ck)
    start_steps = int(model.num_timesteps)
    eval_cb, ckpt_cb, callbacks = make_callbacks(run, args, eval_env, ck, start_steps)
    remaining = run.total - start_steps
    t0 = time.time()
    progress = sys.stdout.isatty() if args.progress is None else bool(args.progress)
    interrupted = learn(model, run, callbacks, remaining, fresh=ck is None, progress=progress)
    ckpt_cb.save_now(model)
    model.save(run.out / "model.zip")
    if model.get_vec_normalize_env() is not None:
        model.get_vec_normalize_env().save(str(run.out / "vecnormalize.pkl"))
    if not interrupted and not args.no_final_eval and args.eval_episodes > 0 and remaining > 0 and (
            not eval_cb.history or eval_cb.history[-1]["timesteps"] != model.num_timesteps):
        eval_cb.init_callback(model)
        eval_cb.evaluate_now()
    info = run.budget.write(model.num_timesteps)
    for env in (venv, eval_env):
        try:
            env.close()
        except (EOFError, BrokenPipeError, ConnectionResetError):
            if not interrupted:       # a signal to the whole process group has already ended the env workers
                raise
    print(f"{run.out}: {model.num_timesteps} steps, {info['train_sim_seconds']:.0f} simulated s of training, "
          f"{info['wall_hours']:.3f} wall h in total ({time.time() - t0:.1f} s this session)", flush=True)
    return 130 if interrupted else 0


if __name__ == "__main__":
    sys.exit(main())
