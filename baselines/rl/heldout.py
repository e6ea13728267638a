"""Running the held-out evaluation: every contender (a trained run, or the law) on every held-out episode
(:meth:`~baselines.rl.protocol.Protocol.heldout_episodes`), in worker processes, into :class:`~baselines.rl.
evaluation.EpisodeScores`.

A contender is a run directory of ``train.rl``, ``train.linear_policy`` or ``train.preview_lead``, or ``None`` for
the law: the zero residual of the task's action mode, i.e. the shipped controller driven by the command. All are
scored on the paper's fitness with deterministic actions, on the same (command, noise) episodes.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

from baselines.rl.episode_cache import EpisodeCache
from baselines.rl.evaluation import EpisodeScores
from baselines.rl.preview import is_preview_run, load_preview_policy, preview_policy
from baselines.rl.protocol import PROTOCOL, TaskSpec, with_task

__all__ = ["heldout_job", "evaluate_contenders", "load_contender", "EpisodeCache"]

_CACHE: dict[tuple, tuple[Any, Any]] = {}
_POLICIES: dict[str, Any] = {}
"""The loaded policy of each trained run directory, per process: a fixed-command env is built per call, the policy
once (its per-episode state, a frame history, restarts at each episode's start)."""


def _trained_policy(run_dir: str) -> Any:
    """The policy of a ``train.rl`` or ``train.linear_policy`` run (cached per process)."""
    if run_dir not in _POLICIES:
        from baselines.rl.linear import is_linear_run, load_linear_policy
        from baselines.rl.runs import load_agent

        _POLICIES[run_dir] = load_linear_policy(run_dir) if is_linear_run(run_dir) else load_agent(run_dir)
    return _POLICIES[run_dir]


def load_contender(run_dir: str | None, task: TaskSpec,
                   speed_profile: Callable[[float], float] | None = None) -> tuple[Any, Any]:
    """(policy with ``predict``, env without schedule or training reward) of a run directory or of the law, at
    ``task``'s fidelity and duration; cached per process. ``speed_profile``: one fixed command (t [s] → v [m/s])
    instead of the task's command family (not cached)."""
    key = (run_dir, task)
    if speed_profile is None and key in _CACHE:
        return _CACHE[key]
    from baselines.rl.envs import make_env
    from baselines.rl.policies import baseline_policy

    def env_for(t: TaskSpec) -> Any:
        return make_env(t, schedule=False, monitor=False, training_reward=False, speed_profile=speed_profile)

    def at_task(run_task: TaskSpec) -> TaskSpec:
        return with_task(run_task, fidelity=task.fidelity, duration=task.duration, speed_profile=task.speed_profile,
                         timestep=task.timestep)

    if run_dir is None:
        env = env_for(task)
        built = (baseline_policy(env), env)
    elif is_preview_run(run_dir):
        run_task, numbers = load_preview_policy(run_dir)
        built = preview_policy(at_task(run_task), **numbers, speed_profile=speed_profile)
    else:
        policy = _trained_policy(run_dir)
        built = (policy, env_for(at_task(policy.task)))
    if speed_profile is None:
        _CACHE[key] = built
    return built


def heldout_job(job: dict[str, Any]) -> dict[str, Any]:
    """One (contender, episode): the :class:`~baselines.rl.episodes.EpisodeResult` as a dict (+ wall seconds)."""
    import torch

    from baselines.rl.episodes import run_episode

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    policy, env = load_contender(job["run_dir"], job["task"])
    res = run_episode(policy, env, job["seed"], sim_seed=job["sim_seed"]).to_dict()
    res["wall_s"] = time.perf_counter() - t0
    return res


def evaluate_contenders(run_dirs: Sequence[str | None], task: TaskSpec, *, episodes: Sequence[tuple[int, int]]
                        | None = None, workers: int = 0, progress: Callable[[dict, dict], None] | None = None,
                        cache: EpisodeCache | None = None) -> list[EpisodeScores]:
    """The scores of each contender (``None``: the law) on the held-out episodes, in ``run_dirs`` order.

    ``task`` fixes the evaluation's fidelity, duration and command family (the runs keep their action mode and
    observation); ``workers`` processes (0: this one). With a ``cache``, episodes scored before under the same code
    are taken from it, and every newly scored one is stored as soon as it finishes; ``progress`` sees only those.
    """
    from baselines.optim.pool import JobFailure, run_jobs

    eps = list(episodes if episodes is not None else PROTOCOL.heldout_episodes())
    jobs = [{"run_dir": rd, "task": task, "seed": s, "sim_seed": n} for rd in run_dirs for s, n in eps]
    for j in jobs:
        j["cache_key"] = cache.key(j["run_dir"], task, j["seed"], j["sim_seed"]) if cache is not None else None
    results: list[Any] = [cache.get(j["cache_key"]) if cache is not None else None for j in jobs]
    todo = [i for i, r in enumerate(results) if r is None]

    def scored(job: dict, result: Any) -> None:
        if cache is not None:
            cache.put(job["cache_key"], result)
        if progress is not None:
            progress(job, result)

    fresh = run_jobs(heldout_job, [jobs[i] for i in todo], workers, on_result=scored) if todo else []
    for i, r in zip(todo, fresh, strict=True):
        results[i] = r
    failed = [r.reason for r in results if isinstance(r, JobFailure)]
    if failed:
        raise RuntimeError(f"{len(failed)} held-out episodes failed, first: {failed[0]}")
    per = [results[i * len(eps):(i + 1) * len(eps)] for i in range(len(run_dirs))]
    return [EpisodeScores.from_results([r]) for r in per]
