"""SB3 callbacks of a training run: per-episode fitness logging, evaluation on the paper's fitness, rolling
checkpoints and the budget ledger."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecEnv, sync_envs_normalization

from baselines.rl.budget import BudgetTracker
from baselines.rl.metrics import EpisodeAccumulator, finite_mean, is_fall
from baselines.rl.runs import list_checkpoints, write_checkpoint_budget

__all__ = ["BudgetCallback", "EpisodeFitnessLogger", "FitnessEvalCallback", "RollingCheckpoint", "SimSecondMarks",
           "next_mark"]


class EpisodeFitnessLogger(BaseCallback):
    """Logs, per finished training episode, the paper's fitness, its 7 components, the RMS of ``tracking_error``
    over the episode [m/s], falls and instabilities (``episode/*``, averaged between dumps), and the training budget
    in simulated seconds (``time/sim_seconds``, exact: summed from ``info["t"]``). With a :class:`BudgetTracker`
    the simulated time is added to it."""

    def __init__(self, control_dt: float, budget: BudgetTracker | None = None, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.control_dt = float(control_dt)
        self.budget = budget
        self.n_episodes = 0
        self.sim_seconds = 0.0
        self._acc: EpisodeAccumulator | None = None

    def _on_training_start(self) -> None:
        self._acc = EpisodeAccumulator(self.training_env.num_envs, self.control_dt)

    def _on_step(self) -> bool:
        assert self._acc is not None
        infos = self.locals.get("infos", [])
        dones = self.locals.get("dones", np.zeros(len(infos), dtype=bool))
        advanced = 0.0
        for i, (info, done) in enumerate(zip(infos, dones, strict=False)):
            advanced += self._acc.step(i, info)
            if done:
                for k, v in self._acc.close(i, info, is_fall(info)).items():
                    self.logger.record_mean(f"episode/{k}", v)
                self.n_episodes += 1
        self.sim_seconds += advanced
        if self.budget is not None:
            self.budget.train_sim_s += advanced
        total = self.budget.train_sim_s if self.budget is not None else self.sim_seconds
        self.logger.record("time/sim_seconds", total)
        self.logger.record("time/episodes", self.n_episodes)
        return True


class BudgetCallback(BaseCallback):
    """Writes ``budget.json`` every ``every_s`` wall seconds and at the start and end of training."""

    def __init__(self, tracker: BudgetTracker, every_s: float = 60.0) -> None:
        super().__init__(0)
        self.tracker = tracker
        self.every_s = float(every_s)
        self._last = 0.0

    def _on_training_start(self) -> None:
        self.tracker.write(self.num_timesteps)
        self._last = time.time()

    def _on_step(self) -> bool:
        if time.time() - self._last >= self.every_s:
            self.tracker.write(self.num_timesteps)
            self._last = time.time()
        return True

    def _on_training_end(self) -> None:
        self.tracker.write(self.num_timesteps)


class RollingCheckpoint(CheckpointCallback):
    """SB3's ``CheckpointCallback`` (model + VecNormalize + replay buffer) that keeps the last ``keep_last`` model
    checkpoints and only the newest replay buffer (a full SAC buffer is hundreds of MB), and writes each
    checkpoint's budget sidecar and ``budget.json``."""

    def __init__(self, save_freq: int, save_path: str | Path, *, name_prefix: str = "model",
                 save_replay_buffer: bool = False, save_vecnormalize: bool = True, keep_last: int = 3,
                 budget: BudgetTracker | None = None, verbose: int = 0) -> None:
        super().__init__(save_freq, str(save_path), name_prefix=name_prefix, save_replay_buffer=save_replay_buffer,
                         save_vecnormalize=save_vecnormalize, verbose=verbose)
        self.keep_last = int(keep_last)
        self.budget = budget

    def _on_step(self) -> bool:
        saving = self.n_calls % self.save_freq == 0
        ok = super()._on_step()
        if saving:
            self._after_save()
        return ok

    def save_now(self, model: BaseAlgorithm) -> None:
        """Write a checkpoint of ``model`` at its current step count now (end of training, interruption), in the
        same files as the periodic ones, then prune."""
        self.init_callback(model)
        self.num_timesteps = model.num_timesteps
        self.model.save(self._checkpoint_path(extension="zip"))
        if self.save_replay_buffer and getattr(self.model, "replay_buffer", None) is not None:
            self.model.save_replay_buffer(self._checkpoint_path("replay_buffer_", extension="pkl"))
        venv = self.model.get_vec_normalize_env()
        if self.save_vecnormalize and venv is not None:
            venv.save(self._checkpoint_path("vecnormalize_", extension="pkl"))
        self._after_save()

    def _after_save(self) -> None:
        if self.budget is not None:
            write_checkpoint_budget(Path(self.save_path), self.name_prefix, self.num_timesteps,
                                    self.budget.train_sim_s)
            self.budget.write(self.num_timesteps)
        self.prune()

    def prune(self) -> None:
        """Delete replay buffers but the newest, and model checkpoints (with their sidecars) but the last
        ``keep_last`` (all kept if ``keep_last`` ≤ 0)."""
        directory = Path(self.save_path)
        ckpts = sorted(list_checkpoints(directory, self.name_prefix))
        for steps, _ in ckpts[:-1]:
            (directory / f"{self.name_prefix}_replay_buffer_{steps}_steps.pkl").unlink(missing_ok=True)
        if self.keep_last <= 0:
            return
        for steps, path in ckpts[:-self.keep_last]:
            path.unlink(missing_ok=True)
            for kind, ext in (("vecnormalize_", "pkl"), ("budget_", "json")):
                (directory / f"{self.name_prefix}_{kind}{steps}_steps.{ext}").unlink(missing_ok=True)


class FitnessEvalCallback(EvalCallback):
    """``EvalCallback`` scoring the agent on the paper's fitness.

    Every ``eval_freq`` calls (one call = ``n_envs`` agent steps) it rewinds the eval env's ``SeedSchedule`` (so
    every evaluation sees the same commands and noise), runs ``n_eval_episodes`` deterministic episodes with
    ``evaluate_policy``, and logs ``eval/fitness`` (mean), ``eval/fitness_std``, each component, ``eval/tracking_
    error_rms``, ``eval/falls`` (fraction) and SB3's ``eval/mean_reward``. Every evaluation is appended to
    ``<log_dir>/evaluations.jsonl`` (timesteps, train/eval simulated seconds, wall seconds, per-episode fitness …)
    and ``evaluations.npz`` (SB3 layout plus ``fitness`` and ``sim_seconds``). The best model *by mean fitness* is
    saved to ``<best_model_save_path>/best_model.zip`` with its ``vecnormalize.pkl``.
    """

    def __init__(self, eval_env: VecEnv, *, control_dt: float, log_dir: str | Path, n_eval_episodes: int = 5,
                 eval_freq: int = 10_000, best_model_save_path: str | Path | None = None,
                 budget: BudgetTracker | None = None, verbose: int = 1) -> None:
        super().__init__(eval_env, n_eval_episodes=n_eval_episodes, eval_freq=eval_freq, log_path=None,
                         best_model_save_path=None, deterministic=True, verbose=verbose, warn=False)
        self.control_dt = float(control_dt)
        self.log_dir = Path(log_dir)
        self.best_dir = Path(best_model_save_path) if best_model_save_path is not None else None
        self.budget = budget
        self.history: list[dict[str, Any]] = []
        self.best_fitness = -math.inf
        self._episodes: list[dict[str, float]] = []
        self._acc: EpisodeAccumulator | None = None

    @property
    def history_path(self) -> Path:
        return self.log_dir / "evaluations.jsonl"

    def restore(self, up_to_timesteps: int) -> None:
        """On resume: reload the history up to the checkpoint being resumed (later entries are dropped)."""
        if not self.history_path.exists():
            return
        rows = [json.loads(line) for line in self.history_path.read_text().splitlines() if line.strip()]
        self.history = [r for r in rows if r["timesteps"] <= up_to_timesteps]
        self.best_fitness = max((r["fitness_mean"] for r in self.history), default=-math.inf)
        self._rewrite_history()

    def init_callback(self, model: BaseAlgorithm) -> None:
        if getattr(model, "_logger", None) is None:  # a freshly loaded model has no logger until learn()
            from stable_baselines3.common.logger import Logger

            model.set_logger(Logger(folder=None, output_formats=[]))
        super().init_callback(model)

    def _init_callback(self) -> None:
        super()._init_callback()
        self.log_dir.mkdir(parents=True, exist_ok=True)
        if self.best_dir is not None:
            self.best_dir.mkdir(parents=True, exist_ok=True)

    def _collect(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        i = int(locals_["i"])
        info = locals_["info"]
        assert self._acc is not None
        self._acc.step(i, info)
        if locals_["done"]:
            self._episodes.append(self._acc.close(i, info, is_fall(info)))

    def _run_episodes(self) -> tuple[list[float], list[int]]:
        """The evaluation episodes (same seeds every time), scored into ``self._episodes``."""
        if self.model.get_vec_normalize_env() is not None:
            sync_envs_normalization(self.training_env, self.eval_env)
        self.eval_env.env_method("rewind")
        self._episodes = []
        self._acc = EpisodeAccumulator(self.eval_env.num_envs, self.control_dt)
        return evaluate_policy(self.model, self.eval_env, n_eval_episodes=self.n_eval_episodes, deterministic=True,
                               return_episode_rewards=True, warn=False, callback=self._collect)

    def _row(self, rewards: list[float], lengths: list[int]) -> dict[str, Any]:
        """The history row of the evaluation just run (also adds its simulated time to the budget)."""
        eps = self._episodes
        fit = np.array([e["fitness"] for e in eps], dtype=np.float64)
        eval_sim = float(sum(e["sim_seconds"] for e in eps))
        if self.budget is not None:
            self.budget.eval_sim_s += eval_sim
        return {
            "timesteps": int(self.num_timesteps),
            "train_sim_seconds": self.budget.train_sim_s if self.budget is not None else
            self.num_timesteps * self.control_dt,
            "eval_sim_seconds": eval_sim,
            "wall_seconds": self.budget.wall_seconds() if self.budget is not None else None,
            "fitness": fit.tolist(), "fitness_mean": float(np.mean(fit)), "fitness_std": float(np.std(fit)),
            "episode_sim_seconds": [e["sim_seconds"] for e in eps],
            "falls": float(np.mean([e["fall"] for e in eps])),
            "tracking_error_rms": float(np.mean([e["tracking_error_rms"] for e in eps])),
            "matched_rms": finite_mean([e.get("matched_rms", np.nan) for e in eps]),
            "reward": [float(r) for r in rewards], "length": [int(n) for n in lengths],
            "components": {k[len("fitness_"):]: float(np.mean([e[k] for e in eps]))
                           for k in eps[0] if k.startswith("fitness_")} if eps else {},
        }

    def _log(self, row: dict[str, Any]) -> None:
        self.last_mean_reward = float(np.mean(row["reward"]))
        self.logger.record("eval/mean_reward", self.last_mean_reward)
        self.logger.record("eval/mean_ep_length", float(np.mean(row["length"])))
        for key in ("fitness", "fitness_std", "falls", "tracking_error_rms", "matched_rms"):
            self.logger.record(f"eval/{key}", row["fitness_mean" if key == "fitness" else key])
        for k, v in row["components"].items():
            self.logger.record(f"eval/fitness_{k}", v)
        self.logger.record("eval/sim_seconds", row["train_sim_seconds"])
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)
        if self.verbose >= 1:
            print(f"eval @ {self.num_timesteps} steps ({row['train_sim_seconds']:.0f} sim-s): fitness "
                  f"{row['fitness_mean']:.1f} ± {row['fitness_std']:.1f}, falls {row['falls']:.0%}", flush=True)

    def _save_best(self, row: dict[str, Any]) -> None:
        self.best_fitness = row["fitness_mean"]
        if self.best_dir is None:
            return
        self.model.save(self.best_dir / "best_model")
        venv = self.model.get_vec_normalize_env()
        if venv is not None:
            venv.save(str(self.best_dir / "vecnormalize.pkl"))
        (self.best_dir / "best.json").write_text(json.dumps({k: row[k] for k in (
            "timesteps", "train_sim_seconds", "fitness_mean", "fitness_std", "falls")}, indent=1))

    def evaluate_now(self) -> dict[str, Any]:
        """Run one evaluation and log it (what ``_on_step`` does every ``eval_freq`` calls)."""
        row = self._row(*self._run_episodes())
        self.history.append(row)
        self._rewrite_history()
        self._log(row)
        if row["fitness_mean"] > self.best_fitness:
            self._save_best(row)
        if self.budget is not None:
            self.budget.write(self.num_timesteps)
        return row

    def _rewrite_history(self) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.history_path.write_text("".join(json.dumps(r) + "\n" for r in self.history))
        np.savez(self.log_dir / "evaluations.npz",
                 timesteps=np.array([r["timesteps"] for r in self.history]),
                 results=np.array([r["reward"] for r in self.history], dtype=object),
                 ep_lengths=np.array([r["length"] for r in self.history], dtype=object),
                 fitness=np.array([r["fitness"] for r in self.history], dtype=object),
                 sim_seconds=np.array([r["train_sim_seconds"] for r in self.history]))

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self.evaluate_now()
        return True


def next_mark(sim_seconds: float, every_s: float) -> float:
    """The first checkpoint mark (a multiple of ``every_s`` simulated seconds) above ``sim_seconds``."""
    return (math.floor(sim_seconds / every_s + 1e-9) + 1) * every_s


class SimSecondMarks(BaseCallback):
    """Checkpoint and evaluate at fixed training simulated seconds (``every_s``, 2·every_s, …), so that every learner
    shares one learning-curve axis, and stop training at ``budget_s`` simulated seconds.

    The budget is the :class:`BudgetTracker`'s ``train_sim_s`` (exact, summed from ``info["t"]`` by
    :class:`EpisodeFitnessLogger`, which must run before this callback). At a mark: a checkpoint
    (:meth:`RollingCheckpoint.save_now`, whose sidecar records the simulated seconds) then, if given, an evaluation.
    A checkpoint lands on the first step at or past the mark (within one step of n_envs × control_dt), and a
    ``--resume`` restarts from the newest one: at most one interval is lost. A run resumed from a mark's checkpoint
    whose evaluation a stop cut off evaluates first (:meth:`missing_mark`), so its learning curve keeps every mark.
    """

    def __init__(self, budget: BudgetTracker, every_s: float, budget_s: float, checkpoint: RollingCheckpoint,
                 evaluation: FitnessEvalCallback | None = None) -> None:
        super().__init__(0)
        if not (every_s > 0 and budget_s > 0):
            raise ValueError(f"every_s and budget_s must be > 0 simulated seconds, got {every_s}, {budget_s}")
        self.budget = budget
        self.every_s = float(every_s)
        self.budget_s = float(budget_s)
        self.checkpoint = checkpoint
        self.evaluation = evaluation
        self.mark = next_mark(budget.train_sim_s, self.every_s)
        self.reached = budget.train_sim_s >= self.budget_s

    def missing_mark(self) -> float | None:
        """The last mark passed [simulated s] if the evaluation has no row at or after it, else None."""
        if self.evaluation is None:
            return None
        passed = min(next_mark(self.budget.train_sim_s, self.every_s) - self.every_s, self.budget_s)
        if passed <= 0:
            return None
        last = max((r["train_sim_seconds"] for r in self.evaluation.history), default=-math.inf)
        return passed if last < passed - 1e-6 else None

    def _on_training_start(self) -> None:
        mark = self.missing_mark()
        if mark is not None:
            print(f"mark {mark:.0f} sim-s has no evaluation (the run stopped between its checkpoint and its "
                  "evaluation): evaluating now", flush=True)
            self._evaluate()

    def _evaluate(self) -> None:
        assert self.evaluation is not None
        self.evaluation.init_callback(self.model)
        self.evaluation.num_timesteps = self.model.num_timesteps
        self.evaluation.evaluate_now()

    def _on_step(self) -> bool:
        done = self.budget.train_sim_s
        if done >= min(self.mark, self.budget_s):
            print(f"mark {min(self.mark, self.budget_s):.0f} sim-s reached at {done:.1f} sim-s "
                  f"({self.num_timesteps} steps): checkpoint", flush=True)
            self.checkpoint.save_now(self.model)
            if self.evaluation is not None:
                self._evaluate()
            self.mark = next_mark(done, self.every_s)
        self.reached = done >= self.budget_s
        return not self.reached
