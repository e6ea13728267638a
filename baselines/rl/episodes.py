"""One scored, reproducible episode of any policy with SB3's ``predict`` (the row unit of ``eval.compare``)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.rl.metrics import fitness_from_info, matched_tracking_rms, running_mean, tracking_rms

__all__ = ["EpisodeResult", "run_episode"]


@dataclass
class EpisodeResult:
    """One scored episode.

    Attributes: seed; fitness (the paper's, from the env's episode-end info) and its components; fell (a stop
    condition ended it), unstable, t_end [s]; tracking_rms [m/s] (1 s running mean of the forward speed vs the
    command, t ≥ 5 s: ``eval.track``'s measure; from the simulation trace when the env exposes one, else from the
    per-step ``x_velocity``); matched_rms [m/s] (the same against the command's own 1 s running mean: the
    benchmark's measure, :func:`~baselines.rl.metrics.matched_tracking_rms`);
    tracking_source ("trace" or "steps"); steps; reward (sum); mean_abs_action_change (mean |Δa| in the agent's
    action units).
    """

    seed: int
    fitness: float
    components: dict[str, float]
    fell: bool
    unstable: bool
    t_end: float
    tracking_rms: float
    tracking_source: str
    steps: int
    reward: float
    mean_abs_action_change: float = float("nan")
    matched_rms: float = float("nan")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _trace_of(env: gym.Env) -> dict[str, np.ndarray] | None:
    """The simulation trace of the finished episode (``env.unwrapped.sim.trace()``) if it holds the running-mean
    speed and the command, else None."""
    trace = getattr(getattr(env.unwrapped, "sim", None), "trace", None)
    if not callable(trace):
        return None
    tr = trace()
    if isinstance(tr, dict) and all(k in tr for k in ("t", "v_mean_1s", "v_cmd")) and len(tr["t"]) > 0:
        return tr
    return None


@dataclass
class _Rollout:
    """What :func:`run_episode` records step by step."""

    ts: list[float]
    vs: list[float]
    cs: list[float]
    reward: float = 0.0
    steps: int = 0
    action_change: float = 0.0


def _roll_out(policy: Any, env: gym.Env, obs: Any, normalize: Callable[[np.ndarray], np.ndarray] | None,
              deterministic: bool) -> tuple[_Rollout, dict[str, Any], bool]:
    """Step ``policy`` to the end of the episode; (record, last info, terminated). A recurrent policy's state is
    carried from step to step (``episode_start`` is true on the first)."""
    dt = float(getattr(env.unwrapped, "control_dt", 0.05))
    rec = _Rollout([], [], [])
    state, prev_a, info = None, None, {}
    terminated = truncated = False
    while not (terminated or truncated):
        o = normalize(obs) if normalize is not None else obs
        action, state = policy.predict(o, state=state, episode_start=np.array([rec.steps == 0]),
                                       deterministic=deterministic)
        action = np.asarray(action, dtype=np.float32).reshape(env.action_space.shape)
        if prev_a is not None:
            rec.action_change += float(np.mean(np.abs(action - prev_a)))
        prev_a = action
        obs, reward, terminated, truncated, info = env.step(action)
        rec.reward += float(reward)
        rec.steps += 1
        rec.ts.append(rec.steps * dt)
        rec.vs.append(float(info.get("x_velocity", np.nan)))
        rec.cs.append(float(info.get("commanded_speed", np.nan)))
    return rec, info, bool(terminated)


def run_episode(policy: Any, env: gym.Env, seed: int, *, obs_normalizer: Callable[[np.ndarray], np.ndarray] | None
                = None, deterministic: bool = True, sim_seed: int | None = None) -> EpisodeResult:
    """One episode of ``policy`` (anything with SB3's ``predict(obs, state, episode_start, deterministic)``) on
    ``env`` (built with ``schedule=False``, so that ``seed`` picks the episode).

    ``obs_normalizer`` maps the raw observation to what the policy expects (``VecNormalize.normalize_obs`` for a
    model trained under VecNormalize). ``sim_seed`` (the env's reset option) fixes the noise streams apart from the
    command, which ``seed`` fixes. Reproducible: same policy, env config and seeds → same result.
    """
    obs, _ = env.reset(seed=int(seed), options=None if sim_seed is None else {"sim_seed": int(sim_seed)})
    rec, info, terminated = _roll_out(policy, env, obs, obs_normalizer, deterministic)
    tr = _trace_of(env)
    if tr is not None:
        t_arr, v_mean, v_cmd, source, t_end = tr["t"], tr["v_mean_1s"], tr["v_cmd"], "trace", float(tr["t"][-1])
    else:
        t_arr, v_cmd = np.array(rec.ts), np.array(rec.cs)
        v_mean = running_mean(t_arr, np.array(rec.vs))
        source, t_end = "steps", rec.steps * float(getattr(env.unwrapped, "control_dt", 0.05))
    rms, matched = tracking_rms(t_arr, v_mean, v_cmd), matched_tracking_rms(t_arr, v_mean, v_cmd)
    total, comps = fitness_from_info(info)
    return EpisodeResult(seed=int(seed), fitness=total, components=comps, fell=terminated,
                         unstable=bool(info.get("unstable", False)), t_end=t_end, tracking_rms=rms,
                         tracking_source=source, steps=rec.steps, reward=rec.reward,
                         mean_abs_action_change=rec.action_change / max(rec.steps - 1, 1), matched_rms=matched)
