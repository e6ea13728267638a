"""Wrappers that define the benchmark protocol of ``ComanRun-v0``, for agents of any RL library.

* :class:`SeedSchedule` gives every episode a reproducible seed (training workers never share episodes; the
  evaluation env replays the same fixed episodes every time).
* :class:`ResidualAction` makes the action a correction around the paper's controller driven by the command.
* :class:`TrainingReward` replaces the fitness increments by a Markov training reward (tracking, smoothness, falls)
  scaled to follow the fitness's speed term; the fitness stays in ``info``.
* :class:`EpisodeDurationLimit` is the registered step limit of ``ComanRun-v0``: ⌈duration / control_dt⌉ steps.
* :func:`wrap_protocol` stacks them as the baselines do: SeedSchedule → [ResidualAction] → [TrainingReward] →
  ``gymnasium.wrappers.RescaleAction`` to [-1, 1].

The wrappers read the env only through its public attributes: ``env.unwrapped.observation_structure`` (where the
commanded speed sits in the observation), ``env.unwrapped.action_mode`` and, for the params-mode residual,
``env.unwrapped.sim.params`` (the parameter set of the current episode, whose ``speed_laws`` give the baseline).
Units follow the env: speeds in m/s (+ = forward), parameters in their physical units (SPEED_LAW_NAMES order).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import RescaleAction, TimeLimit, TransformAction

from .env_config import RESIDUAL_MODES
from .seeding import derive_seed

__all__ = ["DEFAULT_RESIDUAL_SCALE", "SeedSchedule", "ResidualAction", "TrainingReward", "TrainingRewardWeights",
           "TRAINING_REWARD", "EpisodeDurationLimit", "command_slice", "episode_seed", "speed_law_values",
           "wrap_protocol"]

DEFAULT_RESIDUAL_SCALE = 0.5
"""Half-width of the :class:`ResidualAction` correction as a fraction of the action box half-width [-]
(0.5 → ±0.25 m/s in speed mode, whose box is [1.0, 2.0] m/s)."""


def episode_seed(entropy: Sequence[int]) -> int:
    """A 32-bit seed derived from non-negative integer entropy (at least two integers):
    :func:`coman_run_env.seeding.derive_seed` of them."""
    first, *rest = (int(e) for e in entropy)
    return derive_seed(first, *rest)


class SeedSchedule(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Gives every episode a reproducible seed, so that episodes are a function of the schedule, not of the caller.

    Two modes:

    * ``fixed_seeds=(s0, s1, ...)`` (evaluation): an unseeded reset k uses ``fixed_seeds[k % len]``; :meth:`rewind`
      restarts at s0, so every evaluation scores the same commands and noise. ``reset(seed=s)`` runs that one
      episode with seed s and rewinds the schedule.
    * otherwise (training): episode k of worker ``rank`` uses a seed derived from ``(base_seed, rank, session, k)``,
      so runs with different ``base_seed`` never share episodes (seeding worker k of run s with s + k, as SB3 does,
      would make run s, worker 1 replay run s + 1, worker 0) and a resumed session (``session`` + 1) does not
      replay the first session's episodes. ``reset(seed=s)`` restarts the schedule at k = 0 in a stream that also
      depends on s: the same s gives the same episodes, another s other ones.

    What the agent sees is unchanged (same spaces, observations and rewards); only the episode seeds differ.
    """

    def __init__(self, env: gym.Env, *, base_seed: int = 0, rank: int = 0, session: int = 0,
                 fixed_seeds: Sequence[int] | None = None) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, base_seed=base_seed, rank=rank, session=session,
                                                 fixed_seeds=fixed_seeds)
        gym.Wrapper.__init__(self, env)
        self.base_seed = int(base_seed)
        self.rank = int(rank)
        self.session = int(session)
        self.fixed_seeds = tuple(int(s) for s in fixed_seeds) if fixed_seeds is not None else None
        if self.fixed_seeds is not None and not self.fixed_seeds:
            raise ValueError("fixed_seeds must not be empty")
        for name, v in (("base_seed", self.base_seed), ("rank", self.rank), ("session", self.session)):
            if v < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {v}")
        self.episode = 0
        self.stream: tuple[int, ...] = ()
        self.last_seed: int | None = None

    def next_seed(self) -> int:
        """The seed the next unseeded episode will use (does not advance)."""
        if self.fixed_seeds is not None:
            return self.fixed_seeds[self.episode % len(self.fixed_seeds)]
        return episode_seed((self.base_seed, self.rank, self.session, *self.stream, self.episode))

    def rewind(self) -> None:
        """Restart the schedule at its first seed."""
        self.episode = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict[str, Any]]:
        if seed is not None and self.fixed_seeds is not None:
            self.rewind()
            self.last_seed = int(seed)
            return self.env.reset(seed=self.last_seed, options=options)
        if seed is not None:
            if int(seed) < 0:
                raise ValueError(f"seed must be a non-negative integer, got {seed}")
            self.stream = (int(seed),)
            self.rewind()
        self.last_seed = self.next_seed()
        self.episode += 1
        return self.env.reset(seed=self.last_seed, options=options)


def command_slice(env: gym.Env) -> slice:
    """Observation slice of the commanded speed [m/s], from ``env.unwrapped.observation_structure``."""
    structure = getattr(env.unwrapped, "observation_structure", None)
    if structure is None or "commanded_speed" not in structure:
        found = ", ".join(structure) if structure else "no observation_structure"
        raise KeyError(f"the env's observation has no 'commanded_speed' slice ({found})")
    s = structure["commanded_speed"]
    if isinstance(s, (int, np.integer)):
        return slice(int(s), int(s) + 1)
    if not isinstance(s, slice):
        raise TypeError(f"observation_structure['commanded_speed'] must be a slice or an index, got {s!r}")
    return s


def speed_law_values(env: gym.Env, command: float) -> np.ndarray:
    """The 8 speed-modulated parameters the paper's laws give at ``command`` [m/s], for the parameter set of the
    env's current episode (``env.unwrapped.sim.params.speed_laws``; SPEED_LAW_NAMES order, physical units)."""
    sim = getattr(env.unwrapped, "sim", None)
    params = getattr(sim, "params", None)
    if params is None:
        raise AttributeError("the env exposes no parameter set (env.unwrapped.sim.params); cannot evaluate the "
                             "speed laws")
    return np.asarray(params.speed_laws(float(command)), dtype=np.float64).reshape(-1)


def _box_action_space(env: gym.Env, wrapper: str) -> gym.spaces.Box:
    """``env``'s action space, which ``wrapper`` (its class name, for the message) needs to be a Box."""
    box = env.action_space
    if not isinstance(box, gym.spaces.Box):
        raise TypeError(f"{wrapper} needs a Box action space, got {box!r}")
    return box


class ResidualAction(gym.ActionWrapper, gym.utils.RecordConstructorArgs):
    """The action is a correction around the paper's controller driven by the current command.

    The agent sees the same observations; its action space becomes the box ±``scale`` × (half-width of the env's
    box), centred on 0, in the env's physical units (speed mode: m/s; params mode: each parameter's unit). The env
    receives baseline(command) + action, clipped to its box, where the baseline is the command itself (speed mode:
    v_ref = command) or ``params.speed_laws(command)`` (params mode). A zero action therefore reproduces the
    pass-through / speed-law baseline exactly. The command is read from the latest observation (the command at
    the next control tick).
    """

    def __init__(self, env: gym.Env, scale: float = DEFAULT_RESIDUAL_SCALE) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, scale=scale)
        gym.ActionWrapper.__init__(self, env)
        box = _box_action_space(env, "ResidualAction")
        if not (0.0 < float(scale) <= 2.0):
            raise ValueError(f"scale must be in (0, 2] (fraction of the box half-width), got {scale!r}")
        self.scale = float(scale)
        self._low = box.low.astype(np.float64)
        self._high = box.high.astype(np.float64)
        half = (self.scale * (self._high - self._low) / 2.0).astype(np.float32)
        self.action_space = gym.spaces.Box(-half, half, dtype=np.float32)
        self._cmd_idx = command_slice(env)
        self.mode = str(getattr(env.unwrapped, "action_mode", "speed"))
        self._cmd = 0.5 * float(self._low[0] + self._high[0]) if self.mode == "speed" else float("nan")

    @property
    def command(self) -> float:
        """The commanded speed [m/s] the next action is a correction around."""
        return self._cmd

    def baseline(self, command: float) -> np.ndarray:
        """The physical action of the baseline at ``command`` [m/s]: the command (speed) or the speed laws."""
        if self.mode == "speed":
            return np.array([float(command)])
        return speed_law_values(self.env, command)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._cmd = float(np.asarray(obs)[self._cmd_idx][0])
        return obs, info

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = super().step(action)
        self._cmd = float(np.asarray(obs)[self._cmd_idx][0])
        return obs, reward, terminated, truncated, info

    def action(self, action: Any) -> np.ndarray:
        full = self.baseline(self._cmd) + np.asarray(action, dtype=np.float64).reshape(-1)
        return np.clip(full, self._low, self._high).astype(np.float32)


class EpisodeDurationLimit(TimeLimit):
    """``TimeLimit`` at ⌈duration / control_dt⌉ steps of the wrapped ``ComanRun-v0`` (280 at the defaults), so that
    the limit follows ``control_dt``; the env truncates itself at ``duration`` first, this is a safety net.
    ``max_episode_steps`` given explicitly wins."""

    def __init__(self, env: gym.Env, max_episode_steps: int | None = None) -> None:
        if max_episode_steps is None:
            u = env.unwrapped
            max_episode_steps = int(math.ceil(float(u.duration) / float(u.control_dt) - 1e-9))
        super().__init__(env, int(max_episode_steps))


class TrainingRewardWeights(NamedTuple):
    """Constants of :class:`TrainingReward`.

    Attributes:
        beta: weight of the fitness's speed term (700, docs/fitness.md#components).
        alpha: its Gaussian coefficient [s²/m²] (85).
        smoothness: weight λ of the action-change penalty, relative to the largest tracking reward of one step [-].
        fall_penalty: reward of a fall (a stop condition), once [-]; 700 = one whole speed term.
    """

    beta: float = 700.0
    alpha: float = 85.0
    smoothness: float = 0.1
    fall_penalty: float = 700.0


TRAINING_REWARD = TrainingRewardWeights()


class TrainingReward(gym.Wrapper, gym.utils.RecordConstructorArgs):
    r"""A Markov training reward in place of the fitness increments; the fitness itself stays in ``info``.

    Per step k, with n_k the ticks the step adds to the fitness's time-varying speed term and Σ_k e² their squared
    errors (e = 1 s mean speed − 1 s mean command [m/s], ``info["tracking_sq_sum"]`` / ``["tracking_ticks"]``),
    N the episode's ticks (duration / 1 ms) and Δa the change of the action in units of the action box's half-width:

    .. math::
        r_k = rac{eta}{N}\,(n_k - lpha\,\Sigma_k e^2)
              - \lambda\,rac{eta\,\Delta t_k}{T}\,\overline{\Delta a^2}
              - P\,[	ext{the step ended on a stop condition}]

    Scaling: the tracking terms of an episode sum to (β n/N)(1 − α·msq), msq = Σe²/n the mean square error that the
    speed term scores: the tangent at msq = 0 of the speed term β·exp(−α·msq), times the share of the horizon n/N
    scored. A step's tracking reward is at most β·Δt/T (2.5 at 0.25 s of 70 s), whatever the time since the start:
    credit does not fade like 1/(t − t₀), and a step late in the episode counts as much as an early one. The
    smoothness term costs λ times that at a mean squared change of one half-width; a fall costs P once (plus the
    tracking reward of the unrun horizon). No normalisation of the reward. Ticks run by the env before the agent's
    first step (``start="after_startup"``) are not rewarded. ``info["training_reward_terms"]`` holds the three terms,
    ``info["fitness_reward"]`` the env's own reward.
    """

    def __init__(self, env: gym.Env, weights: TrainingRewardWeights = TRAINING_REWARD) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, weights=weights)
        gym.Wrapper.__init__(self, env)
        box = _box_action_space(env, "TrainingReward")
        self.weights = TrainingRewardWeights(*weights)
        self._half = (box.high.astype(np.float64) - box.low.astype(np.float64)) / 2.0
        self._n_ticks = int(round(float(env.unwrapped.duration) / 1e-3))
        self._prev_sq = 0.0
        self._prev_n = 0
        self._prev_a: np.ndarray | None = None

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._prev_sq, self._prev_n = float(info["tracking_sq_sum"]), int(info["tracking_ticks"])
        self._prev_a = None
        return obs, info

    def terms(self, sq_sum: float, n_scored: int, action: np.ndarray, dt: float, fell: bool) -> dict[str, float]:
        """The three reward terms of a step ending with the running sums ``sq_sum`` [m²/s²] and ``n_scored``, after
        ``action`` (the env's units) over ``dt`` simulated seconds."""
        w = self.weights
        d_sq, d_n = sq_sum - self._prev_sq, n_scored - self._prev_n
        track = w.beta / self._n_ticks * (d_n - w.alpha * d_sq)
        if self._prev_a is None:
            smooth = 0.0
        else:
            change = float(np.mean(((action - self._prev_a) / self._half) ** 2))
            smooth = -w.smoothness * w.beta * dt / (self._n_ticks * 1e-3) * change
        return {"track": track, "smooth": smooth, "fall": -w.fall_penalty if fell else 0.0}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        t_before = float(self.env.unwrapped.sim.t)
        obs, reward, terminated, truncated, info = self.env.step(action)
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        terms = self.terms(float(info["tracking_sq_sum"]), int(info["tracking_ticks"]), a,
                           float(info["t"]) - t_before, bool(terminated))
        self._prev_sq, self._prev_n, self._prev_a = float(info["tracking_sq_sum"]), int(info["tracking_ticks"]), a
        info["fitness_reward"] = reward
        info["training_reward_terms"] = terms
        return obs, float(sum(terms.values())), terminated, truncated, info


def wrap_protocol(env: gym.Env, *, residual: bool = False, schedule: bool = True, base_seed: int = 0,
                  rank: int = 0, session: int = 0, fixed_seeds: Sequence[int] | None = None,
                  training_reward: bool = False) -> gym.Env:
    """The protocol stack of the RL baselines: [SeedSchedule] → [ResidualAction] → [TrainingReward] →
    RescaleAction to [-1, 1].

    The agent acts in [-1, 1] per dimension (affinely mapped onto the env's box, or the residual box). With
    ``schedule=False`` the caller's ``reset(seed=...)`` picks every episode.
    """
    if schedule:
        env = SeedSchedule(env, base_seed=base_seed, rank=rank, session=session, fixed_seeds=fixed_seeds)
    if residual:
        env = ResidualAction(env)
    if training_reward:
        env = TrainingReward(env)
    return _unit_box(env, zero_is_law=residual or env.unwrapped.action_mode in RESIDUAL_MODES)


def _shifted(action: np.ndarray, by: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    return np.clip(action - by, low, high)


def _unit_box(env: gym.Env, zero_is_law: bool) -> gym.Env:
    """``RescaleAction`` to [-1, 1]; where the zero action is the law (a residual), it maps 0 to exactly 0.

    RescaleAction keeps its affine map in the box's float32: on a symmetric box it can send 0 to a few 1e-8 (the
    params_residual box sends it to 2.8e-8 on one law), so the "zero" residual was not the law bit for bit. The
    map's value at 0 is subtracted below it; where it is already 0 (speed_residual) nothing changes.
    """
    shape = env.action_space.shape
    lo, hi = np.full(shape, -1.0, np.float32), np.full(shape, 1.0, np.float32)
    scaled = RescaleAction(env, min_action=lo, max_action=hi)
    at_zero = np.asarray(scaled.action(np.zeros(shape, np.float32)))
    if not zero_is_law or not np.any(at_zero):
        return scaled
    box = env.action_space
    centred = TransformAction(env, functools.partial(_shifted, by=at_zero, low=box.low, high=box.high), box)
    return RescaleAction(centred, min_action=lo, max_action=hi)
