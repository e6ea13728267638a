"""Run directories of ``train.preview_lead`` (the preview track's reference policy) and building that policy.

The policy is :class:`baselines.rl.policies.PreviewLeadPolicy` on the speed-residual task with the command preview
(:func:`preview_task`). A run directory holds ``config.json`` with ``"algo": "preview_lead"``, the task and the
chosen ``offset``, ``gain`` and ``horizon``.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from baselines.rl.protocol import TaskSpec

__all__ = ["PREVIEW_ALGO", "is_preview_run", "load_preview_policy", "preview_policy", "preview_task"]

PREVIEW_ALGO = "preview_lead"

_ENVS: dict[TaskSpec, Any] = {}


def preview_task(**kw: Any) -> TaskSpec:
    """The benchmark task (speed residual) with the command preview; ``kw`` overrides other TaskSpec fields."""
    return TaskSpec(action_mode="speed_residual", command_preview=True, **kw)


def preview_policy(task: TaskSpec, offset: float, gain: float, horizon: float,
                   speed_profile: Callable[[float], float] | None = None) -> tuple[Any, Any]:
    """(PreviewLeadPolicy, its evaluation env) for ``task``; the env is built once per process and task.
    ``speed_profile``: one fixed command (t [s] → v [m/s]) instead of the task's command family (a new env)."""
    from baselines.rl.envs import make_env
    from baselines.rl.policies import PreviewLeadPolicy

    if speed_profile is not None:
        env = make_env(task, schedule=False, monitor=False, training_reward=False, speed_profile=speed_profile)
    else:
        if task not in _ENVS:
            _ENVS[task] = make_env(task, schedule=False, monitor=False, training_reward=False)
        env = _ENVS[task]
    return PreviewLeadPolicy.from_env(env, offset=offset, gain=gain, horizon=horizon), env


def _config(run_dir: str | Path) -> dict[str, Any] | None:
    path = Path(run_dir) / "config.json"
    return json.loads(path.read_text()) if path.exists() else None


def is_preview_run(run_dir: str | Path) -> bool:
    """Whether ``run_dir`` was written by ``train.preview_lead``."""
    cfg = _config(run_dir)
    return cfg is not None and cfg.get("algo") == PREVIEW_ALGO


def load_preview_policy(run_dir: str | Path) -> tuple[TaskSpec, dict[str, float]]:
    """(task, {offset, gain, horizon}) of a ``train.preview_lead`` run directory."""
    cfg = _config(run_dir)
    if cfg is None or cfg.get("algo") != PREVIEW_ALGO:
        raise FileNotFoundError(f"{run_dir}: not a train.preview_lead run directory")
    return TaskSpec.from_dict(cfg["task"]), {k: float(cfg["policy"][k]) for k in ("offset", "gain", "horizon")}
