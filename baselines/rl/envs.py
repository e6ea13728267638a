"""Environments of an experiment: ``ComanRun-v0`` with the protocol wrappers, single or vectorised for SB3."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import gymnasium as gym
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

import coman_run_env  # noqa: F401 - registers ComanRun-v0 (cheap: its exports are lazy)
from baselines.rl.protocol import ENV_ID, TaskSpec
from coman_run_env.wrappers import wrap_protocol

__all__ = ["make_env", "make_vec_env"]


def make_env(task: TaskSpec, *, seed: int = 0, rank: int = 0, session: int = 0,
             fixed_seeds: Sequence[int] | None = None, schedule: bool = True, monitor: bool = True,
             render_mode: str | None = None, training_reward: bool = True,
             speed_profile: Callable[[float], float] | None = None) -> gym.Env:
    """One env: ``ComanRun-v0`` → [SeedSchedule] → [ResidualAction] → [TrainingReward] → RescaleAction(-1, 1) →
    [Monitor]. ``training_reward=False`` keeps the fitness increments whatever the task says (evaluation envs).
    ``speed_profile`` (t [s] → v [m/s]) replaces the task's command family by one fixed command (``eval.track``).

    With ``schedule=False`` the caller's ``reset(seed=...)`` is honoured (as in :func:`~baselines.rl.episodes.
    run_episode`).
    """
    kw = task.env_kwargs()
    if render_mode is not None:
        kw["render_mode"] = render_mode
    if speed_profile is not None:
        kw["speed_profile"] = speed_profile
    env = gym.make(ENV_ID, **kw)                    # its step limit follows control_dt (EpisodeDurationLimit)
    env = wrap_protocol(env, residual=task.residual, schedule=schedule, base_seed=seed, rank=rank, session=session,
                        fixed_seeds=fixed_seeds, training_reward=task.training_reward and training_reward)
    return Monitor(env) if monitor else env


def make_vec_env(task: TaskSpec, n_envs: int = 1, *, seed: int = 0, session: int = 0,
                 fixed_seeds: Sequence[int] | None = None, subproc: bool = False) -> VecEnv:
    """``n_envs`` copies of :func:`make_env` in a ``DummyVecEnv`` (or ``SubprocVecEnv`` with ``subproc=True``)."""
    if n_envs < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs}")
    fns = [_EnvFactory(task, seed, rank, session, fixed_seeds) for rank in range(n_envs)]
    if subproc and n_envs > 1:
        return SubprocVecEnv(fns, start_method="forkserver" if os.name == "posix" else "spawn")
    return DummyVecEnv(fns)


@dataclass(frozen=True)
class _EnvFactory:
    """Picklable env constructor for (Subproc|Dummy)VecEnv."""

    task: TaskSpec
    seed: int
    rank: int
    session: int
    fixed_seeds: Sequence[int] | None

    def __call__(self) -> gym.Env:
        return make_env(self.task, seed=self.seed, rank=self.rank, session=self.session, fixed_seeds=self.fixed_seeds)
