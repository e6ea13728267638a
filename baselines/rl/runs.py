"""Run directories written by ``train.rl``: their checkpoints, the options a ``--resume`` must keep, and loading a
trained agent for evaluation.

A run directory holds ``config.json`` (everything needed to rebuild the env and the agent), ``model.zip`` and
``vecnormalize.pkl`` (final), ``best/`` (best evaluation by mean fitness), ``checkpoints/`` (SB3
``CheckpointCallback`` naming: ``model_<steps>_steps.zip``, ``model_vecnormalize_<steps>_steps.pkl``,
``model_replay_buffer_<steps>_steps.pkl``, plus our ``model_budget_<steps>_steps.json``), ``evaluations.jsonl``,
``budget.json`` and ``tb/``.
"""

from __future__ import annotations

import json
import pickle
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecNormalize

from baselines.rl.agents import ALGOS
from baselines.rl.protocol import LEGACY_TASK, TaskSpec

__all__ = ["CKPT_PREFIX", "FROZEN_OPTIONS", "OLD_PAPER_TIMESTEP", "LoadedAgent", "latest_checkpoint",
           "list_checkpoints", "load_agent", "read_run_config", "resolve_options", "write_checkpoint_budget"]

CKPT_PREFIX = "model"
FROZEN_OPTIONS = ("algo", "action_mode", "fidelity", "duration", "reward_mode", "control_dt", "speed_profile",
                  "params", "residual", "seed", "timestep", "start", "training_reward", "command_preview")
"""Options stored in config.json that a ``--resume`` must not change (they define what is being trained)."""
DEFAULT_OPTIONS: dict[str, Any] = dict(fidelity="paper", duration=70.0, reward_mode="dense", control_dt=0.25,
                                       speed_profile="random", params=None, residual=False, seed=0, timestep=None,
                                       start="after_startup", training_reward=True, command_preview=False)

OLD_PAPER_TIMESTEP = 1.25e-4
"""[s] The paper profile's former physics step: the step of runs whose config.json records none."""
_CKPT = re.compile(r"^(?P<prefix>.+)_(?P<steps>\d+)_steps\.zip$")


# ---------------------------------------------------------------------------------------------- checkpoints
def write_checkpoint_budget(directory: Path, prefix: str, steps: int, train_sim_seconds: float) -> None:
    """Sidecar of a checkpoint: the exact training simulated seconds at that point (restored by ``--resume``)."""
    (Path(directory) / f"{prefix}_budget_{steps}_steps.json").write_text(
        json.dumps({"timesteps": int(steps), "train_sim_seconds": float(train_sim_seconds)}))


def list_checkpoints(directory: Path, prefix: str = CKPT_PREFIX) -> list[tuple[int, Path]]:
    """(steps, model path) of every model checkpoint in ``directory`` (unsorted; empty if it does not exist)."""
    if not Path(directory).is_dir():
        return []
    out = []
    for p in Path(directory).iterdir():
        m = _CKPT.match(p.name)
        if m and m.group("prefix") == prefix:
            out.append((int(m.group("steps")), p))
    return out


def latest_checkpoint(directory: str | Path, prefix: str = CKPT_PREFIX) -> dict[str, Path | int] | None:
    """The newest checkpoint in ``directory``: ``{"steps", "model", "vecnormalize"?, "replay_buffer"?, "budget"?}``
    or None."""
    directory = Path(directory)
    ckpts = list_checkpoints(directory, prefix)
    if not ckpts:
        return None
    steps, model = max(ckpts)
    out: dict[str, Path | int] = {"steps": steps, "model": model}
    for key, name in (("vecnormalize", f"{prefix}_vecnormalize_{steps}_steps.pkl"),
                      ("replay_buffer", f"{prefix}_replay_buffer_{steps}_steps.pkl"),
                      ("budget", f"{prefix}_budget_{steps}_steps.json")):
        if (directory / name).exists():
            out[key] = directory / name
    return out


# ---------------------------------------------------------------------------------------------- resume
def read_run_config(run_dir: Path) -> dict[str, Any]:
    """``{"flat": the frozen options, "full": config.json}`` of a run directory. A run whose config records no
    physics step was made when the paper profile stepped at :data:`OLD_PAPER_TIMESTEP`."""
    cfg = json.loads((Path(run_dir) / "config.json").read_text())
    flat = {"algo": cfg["algo"], "seed": cfg["seed"]}
    flat.update({k: cfg["task"][k] for k in FROZEN_OPTIONS if k in cfg["task"]})
    for k, v in LEGACY_TASK.items():
        flat.setdefault(k, v)
    if "timestep" not in cfg["task"]:
        flat["timestep"] = OLD_PAPER_TIMESTEP if flat.get("fidelity", "paper") == "paper" else None
    return {"flat": flat, "full": cfg}


def resolve_options(cli: Mapping[str, Any], stored: Mapping[str, Any] | None) -> dict[str, Any]:
    """The frozen options: from the command line (new run; unset ones take :data:`DEFAULT_OPTIONS`) or from the
    stored config (resume; a conflicting command-line value is an error)."""
    if stored is None:
        if cli.get("algo") is None or cli.get("action_mode") is None:
            raise SystemExit("--algo and --action-mode are required for a new run")
        return {k: (cli.get(k) if cli.get(k) is not None else DEFAULT_OPTIONS.get(k)) for k in FROZEN_OPTIONS}
    conflicts = [f"--{k.replace('_', '-')} {cli[k]!r} (run has {stored[k]!r})" for k in FROZEN_OPTIONS
                 if cli.get(k) is not None and cli[k] != stored[k]]
    if conflicts:
        raise SystemExit("--resume cannot change what is trained: " + "; ".join(conflicts))
    return {k: stored[k] for k in FROZEN_OPTIONS}


# ---------------------------------------------------------------------------------------------- loading
@dataclass
class LoadedAgent:
    """A trained run restored for evaluation: the model, its task, and the observation normaliser (or None)."""

    model: BaseAlgorithm
    task: TaskSpec
    algo: str
    obs_normalizer: Callable[[np.ndarray], np.ndarray] | None
    run_dir: Path
    which: str
    frame_stack: int = 1
    _history: list[np.ndarray] | None = None

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """``predict`` on raw observations of one env (normalised here when the run used VecNormalize; stacked
        with the previous ``frame_stack`` − 1 of the episode, zeros before its start, as ``VecFrameStack``)."""
        o = self.obs_normalizer(observation) if self.obs_normalizer is not None else observation
        if self.frame_stack > 1:
            o = np.asarray(o, dtype=np.float32).reshape(-1)
            if self._history is None or (episode_start is not None and bool(np.asarray(episode_start).any())):
                self._history = [np.zeros_like(o) for _ in range(self.frame_stack)]
            self._history = self._history[1:] + [o]
            o = np.concatenate(self._history)
        return self.model.predict(o, state=state, episode_start=episode_start, deterministic=deterministic)


def _vecnorm_normalizer(path: Path) -> Callable[[np.ndarray], np.ndarray]:
    """Frozen observation normaliser from a saved VecNormalize (``training=False``, rewards untouched)."""
    with open(path, "rb") as fh:
        vn: VecNormalize = pickle.load(fh)
    vn.training = False
    vn.norm_reward = False
    if not vn.norm_obs:
        return lambda o: o
    return lambda o: vn.normalize_obs(np.asarray(o, dtype=np.float32))


def _model_files(run_dir: Path, which: str) -> tuple[Path, Path | None]:
    """(model, VecNormalize statistics or None) of ``which`` model of a run directory."""
    if which == "best" and (run_dir / "best" / "best_model.zip").exists():
        return run_dir / "best" / "best_model.zip", run_dir / "best" / "vecnormalize.pkl"
    if which in ("final", "best") and (run_dir / "model.zip").exists():
        return run_dir / "model.zip", run_dir / "vecnormalize.pkl"
    ck = latest_checkpoint(run_dir / "checkpoints")
    if ck is None:
        raise FileNotFoundError(f"no model in {run_dir} (looked for {which!r}, model.zip and checkpoints/)")
    return Path(ck["model"]), Path(ck["vecnormalize"]) if "vecnormalize" in ck else None  # type: ignore[arg-type]


def load_agent(run_dir: str | Path, which: str = "final", device: str = "cpu") -> LoadedAgent:
    """Restore a run directory written by ``train.rl``.

    Args:
        run_dir: ``runs/NAME``.
        which: ``"final"`` (``model.zip``, else the newest checkpoint), ``"best"`` (``best/best_model.zip``, the
            best evaluation by mean fitness) or ``"latest"`` (the newest checkpoint).
    """
    if which not in ("final", "best", "latest"):
        raise ValueError(f"which must be 'final', 'best' or 'latest', got {which!r}")
    run_dir = Path(run_dir)
    cfg = json.loads((run_dir / "config.json").read_text())
    task = TaskSpec.from_dict(cfg["task"])
    algo = cfg["algo"]
    if algo not in ALGOS:
        raise ValueError(f"{run_dir} was trained with {algo!r}, which is not one of {tuple(ALGOS)}")
    model_path, vn_path = _model_files(run_dir, which)
    model = ALGOS[algo].load(str(model_path), device=device)
    norm = _vecnorm_normalizer(vn_path) if vn_path is not None and vn_path.exists() else None
    if cfg.get("normalize") and norm is None:
        raise FileNotFoundError(f"{run_dir} was trained with VecNormalize but its statistics are missing")
    stack = int(cfg.get("frame_stack", 1))
    return LoadedAgent(model=model, task=task, algo=algo, obs_normalizer=norm, run_dir=run_dir, which=which,
                       frame_stack=stack)
