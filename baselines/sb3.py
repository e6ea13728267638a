"""Stable-Baselines3 agents (PPO, SAC) on top of the reflex-CPG layer of ``ComanRun-v0``.

The agent does not replace the neuromuscular controller: it sits on top of it. In ``action_mode="speed"`` it chooses
the target speed v_ref [m/s] fed to the controller's 8 speed laws (CONTROLLER.md §11); in ``action_mode="params"`` it
chooses the 8 speed-modulated parameters themselves (SPEED_LAW_NAMES order, physical units). The task is the same in
both modes: follow a piecewise-random commanded speed in [1.25, 1.7] m/s (``speed_profile="random"``). The question
is whether the agent tracks the command better, and with fewer falls, than the paper's polynomial laws driven by the
command, which are provided here as two policy objects with the SB3 ``predict`` interface:

* :class:`PassThroughPolicy` (speed mode): v_ref = the commanded speed read from the observation;
* :class:`SpeedLawPolicy` (params mode): the 8 parameters = ``params.speed_laws(commanded speed)``.

Everything an experiment needs lives here, so that ``train.rl`` (the command line), ``eval.compare`` and the tests
share one code path:

* :class:`TaskSpec` — the env kwargs of one experiment; :func:`make_env` / :func:`make_vec_env` build the wrapped env
  (:class:`SeedSchedule` → optional :class:`ResidualAction` → ``gymnasium.wrappers.RescaleAction`` to [-1, 1] →
  ``Monitor``), vectorised and optionally under ``VecNormalize``;
* :func:`load_hyperparams` — the RL Zoo-format ``train/hyperparams/{ppo,sac}.yml`` entry for ``ComanRun-v0-<mode>``;
* callbacks: :class:`EpisodeFitnessLogger` (per-episode fitness, its 7 components, tracking error and falls to
  TensorBoard), :class:`FitnessEvalCallback` (an ``EvalCallback`` scoring 5 deterministic episodes on fixed seeds by
  the paper's fitness), :class:`RollingCheckpoint` and :class:`BudgetTracker` (``budget.json``);
* :func:`run_episode` — one deterministic episode of any policy with a ``predict`` method, scored on the paper's
  fitness with the tracking RMS of :func:`tracking_rms`; :func:`load_agent` restores a trained run directory.

Sign conventions and units follow the env: speeds in m/s (+ = forward), time in s, fitness dimensionless (max 2600).
"""

from __future__ import annotations

import ast
import json
import math
import os
import re
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml
from gymnasium.wrappers import RescaleAction
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize, sync_envs_normalization

import coman_run_env  # noqa: F401 - registers ComanRun-v0 (cheap: its exports are lazy)
from coman_run_env.task.stress import tracking_rms as _stress_tracking_rms

__all__ = [
    "ENV_ID", "ALGOS", "ACTION_MODES", "PROTOCOL", "Protocol", "TaskSpec", "AgentConfig", "EpisodeResult",
    "SeedSchedule", "ResidualAction", "PassThroughPolicy", "SpeedLawPolicy", "baseline_policy",
    "make_env", "make_vec_env", "make_agent", "load_hyperparams", "parse_hyperparams", "hyperparams_key",
    "parse_policy_kwargs", "linear_schedule", "EpisodeFitnessLogger", "FitnessEvalCallback", "RollingCheckpoint",
    "BudgetTracker", "BudgetCallback", "run_episode", "tracking_rms", "running_mean", "fitness_from_info",
    "load_agent", "LoadedAgent", "latest_checkpoint", "write_checkpoint_budget", "with_task",
]

ENV_ID = "ComanRun-v0"
ALGOS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC}
ACTION_MODES: tuple[str, ...] = ("speed", "params")
HYPERPARAMS_DIR = Path(__file__).resolve().parents[1] / "train" / "hyperparams"


@dataclass(frozen=True)
class Protocol:
    """Fixed numbers of the training/evaluation protocol (issue "SB3 agents on top of the reflex-CPG layer").

    Attributes:
        eval_seeds: seeds of the 5 deterministic episodes scored by :class:`FitnessEvalCallback` during training
            (each seed fixes the episode's random command and noise streams).
        compare_seeds: the 10 seeds of ``eval.compare`` (disjoint from ``eval_seeds`` so that model selection on the
            former does not leak into the comparison).
        command_range: range of the piecewise-random commanded speed [m/s] (the env's ``speed_profile="random"``).
        tracking_t0: start of the tracking-error window [s] (skips the start-up transient).
        running_mean_s: window of the running mean of the forward speed that is compared with the command [s]
            (DESIGN.md Principles: the time-varying speed term uses the 1 s running mean).
        residual_scale: half-width of the :class:`ResidualAction` correction as a fraction of the action box
            half-width (0.5 → ±0.25 m/s in speed mode) [-].
    """

    eval_seeds: tuple[int, ...] = (10_000, 10_001, 10_002, 10_003, 10_004)
    compare_seeds: tuple[int, ...] = tuple(range(20_000, 20_010))
    command_range: tuple[float, float] = (1.25, 1.70)
    tracking_t0: float = 5.0
    running_mean_s: float = 1.0
    residual_scale: float = 0.5


PROTOCOL = Protocol()


# ============================================================================================ task and env wrappers
@dataclass(frozen=True)
class TaskSpec:
    """The environment of one experiment (the kwargs of ``gym.make("ComanRun-v0", ...)`` plus our wrappers).

    Attributes:
        action_mode: ``"speed"`` (action = v_ref [m/s]) or ``"params"`` (action = the 8 speed-law values).
        fidelity: ``"paper"`` or ``"fast"`` (DESIGN.md "Fidelity profiles").
        duration: episode horizon [s] (70 s in the paper).
        speed_profile: the env's command profile; ``"random"`` = piecewise-random in [1.25, 1.7] m/s.
        reward_mode: ``"dense"`` (per-step reward) or ``"episodic"`` (the fitness at the end).
        control_dt: agent period [s].
        params: path of a controller parameter JSON, ``"paper"`` for ``ControllerParams.paper()``, or ``None`` for
            the env's default set for this fidelity.
        residual: wrap with :class:`ResidualAction` (the agent outputs a correction around the paper's law driven by
            the command instead of an absolute action). Off by default (the issue asks for absolute actions).
        timestep: physics step [s] overriding the fidelity profile's (``None``: the profile's; the paper profile's
            is 62.5 µs since session 14, 125 µs before).
    """

    action_mode: str = "speed"
    fidelity: str = "paper"
    duration: float = 70.0
    speed_profile: str = "random"
    reward_mode: str = "dense"
    control_dt: float = 0.05
    params: str | None = None
    residual: bool = False
    timestep: float | None = None

    def __post_init__(self) -> None:
        if self.action_mode not in ACTION_MODES:
            raise ValueError(f"unknown action_mode {self.action_mode!r}; expected one of {ACTION_MODES}")
        if not (self.duration > 0 and math.isfinite(self.duration)):
            raise ValueError(f"duration must be a positive number of seconds, got {self.duration!r}")
        if not (self.control_dt > 0 and math.isfinite(self.control_dt)):
            raise ValueError(f"control_dt must be a positive number of seconds, got {self.control_dt!r}")
        if self.timestep is not None:
            from coman_run_env.body.physics import check_timestep

            check_timestep(self.timestep)

    @property
    def max_episode_steps(self) -> int:
        """Agent steps in a full episode (the env ends it itself at ``duration``; this is only a safety net)."""
        return int(math.ceil(self.duration / self.control_dt - 1e-9))

    def env_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for ``gym.make(ENV_ID, ...)`` (the parameter file is loaded here)."""
        kw: dict[str, Any] = dict(action_mode=self.action_mode, fidelity=self.fidelity, duration=float(self.duration),
                                  speed_profile=self.speed_profile, reward_mode=self.reward_mode,
                                  control_dt=float(self.control_dt))
        if self.params is not None:
            kw["params"] = load_params(self.params, self.fidelity)
        if self.timestep is not None:
            kw["physics_kwargs"] = {"timestep": float(self.timestep)}
        return kw

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TaskSpec:
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})


def load_params(spec: str, fidelity: str | None = None) -> Any:
    """``"paper"`` → ``ControllerParams.paper()``, else ``ControllerParams.load(path, fidelity)`` (which warns when
    the set was made for another fidelity than the one it is used at)."""
    from coman_run_env import ControllerParams

    if spec == "paper":
        return ControllerParams.paper()
    return ControllerParams.load(spec, fidelity=fidelity)


def _episode_seed(entropy: Sequence[int]) -> int:
    """A 32-bit seed derived from integer entropy, stable across versions."""
    return int(np.random.SeedSequence([int(e) for e in entropy]).generate_state(1)[0])


class SeedSchedule(gym.Wrapper):
    """Gives every episode a reproducible seed, whatever seed (if any) the caller passes to ``reset``.

    Two modes:

    * ``fixed_seeds=(s0, s1, ...)``: episode k uses ``fixed_seeds[k % len]``; :meth:`rewind` restarts at s0. Used by
      the evaluation env so that every evaluation scores the same commands and noise.
    * otherwise (training): episode k of worker ``rank`` uses a seed derived from ``(base_seed, rank, session, k)``,
      so runs with different ``base_seed`` never share episodes (SB3's own ``seed + rank`` scheme would make run
      seed s, worker 1 replay run seed s + 1, worker 0) and a resumed session (``session`` + 1) does not replay the
      first session's episodes.

    The seed passed to ``reset`` is ignored in both modes (SB3 passes ``seed + rank`` on the first reset only).
    """

    def __init__(self, env: gym.Env, *, base_seed: int = 0, rank: int = 0, session: int = 0,
                 fixed_seeds: Sequence[int] | None = None) -> None:
        super().__init__(env)
        self.base_seed = int(base_seed)
        self.rank = int(rank)
        self.session = int(session)
        self.fixed_seeds = tuple(int(s) for s in fixed_seeds) if fixed_seeds is not None else None
        if self.fixed_seeds is not None and not self.fixed_seeds:
            raise ValueError("fixed_seeds must not be empty")
        self.episode = 0
        self.last_seed: int | None = None

    def next_seed(self) -> int:
        """The seed the next episode will use (does not advance)."""
        if self.fixed_seeds is not None:
            return self.fixed_seeds[self.episode % len(self.fixed_seeds)]
        return _episode_seed((self.base_seed, self.rank, self.session, self.episode))

    def rewind(self) -> None:
        """Restart the schedule at its first seed."""
        self.episode = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self.last_seed = self.next_seed()
        self.episode += 1
        return self.env.reset(seed=self.last_seed, options=options)


def _command_index(env: gym.Env) -> slice:
    """Observation slice of the commanded speed (``observation_structure["commanded_speed"]``)."""
    structure = env.unwrapped.observation_structure
    if "commanded_speed" not in structure:
        raise KeyError("the observation has no 'commanded_speed' slice; got " + ", ".join(structure))
    return _as_slice(structure["commanded_speed"])


def _as_slice(s: Any) -> slice:
    if isinstance(s, slice):
        return s
    if isinstance(s, (int, np.integer)):
        return slice(int(s), int(s) + 1)
    if isinstance(s, (tuple, list)) and len(s) == 2:
        return slice(int(s[0]), int(s[1]))
    raise TypeError(f"cannot read an observation slice from {s!r}")


def _speed_laws_fn(env: gym.Env) -> Callable[[float], np.ndarray]:
    """``v -> params.speed_laws(v)`` for the parameter set of the env's current episode (``env.unwrapped.sim.params``,
    read at call time; SPEED_LAW_NAMES order, physical units; the laws after the 6th strike)."""
    base = env.unwrapped
    if getattr(getattr(base, "sim", None), "params", None) is None and getattr(base, "params", None) is None:
        raise AttributeError("the env exposes no parameter set (sim.params); cannot build the speed-law baseline")

    def laws(v: float) -> np.ndarray:
        sim = getattr(base, "sim", None)
        params = sim.params if sim is not None else base.params
        return np.asarray(params.speed_laws(float(v)), dtype=np.float64).reshape(-1)

    return laws


class ResidualAction(gym.ActionWrapper):
    """Opt-in: the action is a correction around the paper's law driven by the current command.

    Physical action = baseline(command) + a, with a in ±``scale`` × (box half-width), clipped to the env's box; the
    baseline is the command itself (speed mode) or ``params.speed_laws(command)`` (params mode). A zero action thus
    reproduces the pass-through / speed-law baseline exactly. The command is read from the latest observation.
    """

    def __init__(self, env: gym.Env, scale: float = PROTOCOL.residual_scale) -> None:
        super().__init__(env)
        box = env.action_space
        if not isinstance(box, gym.spaces.Box):
            raise TypeError("ResidualAction needs a Box action space")
        self._low = box.low.astype(np.float64)
        self._high = box.high.astype(np.float64)
        half = scale * (self._high - self._low) / 2.0
        self.action_space = gym.spaces.Box(-half.astype(np.float32), half.astype(np.float32), dtype=np.float32)
        self._cmd_idx = _command_index(env)
        self._mode = env.unwrapped.action_mode if hasattr(env.unwrapped, "action_mode") else (
            "speed" if box.shape == (1,) else "params")
        self._laws = _speed_laws_fn(env) if self._mode == "params" else None
        self._cmd = float(np.mean(PROTOCOL.command_range))

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._cmd = float(np.asarray(obs)[self._cmd_idx][0])
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        self._cmd = float(np.asarray(obs)[self._cmd_idx][0])
        return obs, reward, terminated, truncated, info

    def action(self, action: np.ndarray) -> np.ndarray:
        base = np.array([self._cmd]) if self._laws is None else self._laws(self._cmd)
        return np.clip(base + np.asarray(action, dtype=np.float64), self._low, self._high).astype(np.float32)


def make_env(task: TaskSpec, *, seed: int = 0, rank: int = 0, session: int = 0,
             fixed_seeds: Sequence[int] | None = None, schedule: bool = True, monitor: bool = True,
             render_mode: str | None = None) -> gym.Env:
    """One wrapped env: ``ComanRun-v0`` → [SeedSchedule] → [ResidualAction] → RescaleAction(-1, 1) → [Monitor].

    With ``schedule=False`` the caller's ``reset(seed=...)`` is honoured (used by :func:`run_episode`).
    """
    kw = task.env_kwargs()
    if render_mode is not None:
        kw["render_mode"] = render_mode
    env = gym.make(ENV_ID, max_episode_steps=task.max_episode_steps + 1, **kw)
    if schedule:
        env = SeedSchedule(env, base_seed=seed, rank=rank, session=session, fixed_seeds=fixed_seeds)
    if task.residual:
        env = ResidualAction(env)
    shape = env.action_space.shape
    env = RescaleAction(env, min_action=np.full(shape, -1.0, np.float32), max_action=np.full(shape, 1.0, np.float32))
    if monitor:
        env = Monitor(env)
    return env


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


# ============================================================================================ baselines
class _CommandDrivenPolicy:
    """Common part of the two baselines: physical action from the command, mapped into the env's action box."""

    def __init__(self, command_index: slice | int | tuple[int, int], physical_low: np.ndarray,
                 physical_high: np.ndarray, target_low: np.ndarray | None = None,
                 target_high: np.ndarray | None = None) -> None:
        self.command_index = _as_slice(command_index)
        self.p_low = np.asarray(physical_low, dtype=np.float64)
        self.p_high = np.asarray(physical_high, dtype=np.float64)
        self.t_low = self.p_low if target_low is None else np.asarray(target_low, dtype=np.float64)
        self.t_high = self.p_high if target_high is None else np.asarray(target_high, dtype=np.float64)

    def physical_action(self, command: float) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _to_target(self, p: np.ndarray) -> np.ndarray:
        p = np.clip(p, self.p_low, self.p_high)
        span = self.p_high - self.p_low
        return self.t_low + (p - self.p_low) * (self.t_high - self.t_low) / span

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """SB3-style ``predict`` on raw (un-normalised) observations, batched ``(n, d)`` or single ``(d,)``."""
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        batch = obs[None] if single else obs
        cmds = batch[:, self.command_index][:, 0]
        acts = np.stack([self._to_target(self.physical_action(float(c))) for c in cmds]).astype(np.float32)
        return (acts[0] if single else acts), None

    @classmethod
    def from_env(cls, env: gym.Env, **kw: Any) -> _CommandDrivenPolicy:
        """Build for ``env`` as wrapped by :func:`make_env` (rescaled to [-1, 1], no residual)."""
        phys = env.unwrapped.action_space
        return cls(_command_index(env), phys.low, phys.high, env.action_space.low, env.action_space.high, **kw)


class PassThroughPolicy(_CommandDrivenPolicy):
    """Speed-mode baseline: v_ref = the commanded speed [m/s] (the paper's controller, driven by the command)."""

    def physical_action(self, command: float) -> np.ndarray:
        return np.array([command])


class SpeedLawPolicy(_CommandDrivenPolicy):
    """Params-mode baseline: the 8 parameters = ``params.speed_laws(commanded speed)`` (CONTROLLER.md §11)."""

    def __init__(self, command_index: slice | int | tuple[int, int], physical_low: np.ndarray,
                 physical_high: np.ndarray, target_low: np.ndarray | None = None, target_high: np.ndarray | None = None,
                 *, laws: Callable[[float], np.ndarray]) -> None:
        super().__init__(command_index, physical_low, physical_high, target_low, target_high)
        self.laws = laws

    def physical_action(self, command: float) -> np.ndarray:
        return np.asarray(self.laws(command), dtype=np.float64)

    @classmethod
    def from_env(cls, env: gym.Env, **kw: Any) -> SpeedLawPolicy:
        phys = env.unwrapped.action_space
        return cls(_command_index(env), phys.low, phys.high, env.action_space.low, env.action_space.high,
                   laws=kw.pop("laws", None) or _speed_laws_fn(env), **kw)


def baseline_policy(env: gym.Env) -> _CommandDrivenPolicy:
    """The command-driven baseline for ``env``'s action mode (``env`` as built by :func:`make_env`)."""
    if getattr(env.unwrapped, "action_mode", "speed") == "params":
        return SpeedLawPolicy.from_env(env)
    return PassThroughPolicy.from_env(env)


# ============================================================================================ hyperparameters
@dataclass
class AgentConfig:
    """One parsed RL Zoo hyperparameter entry.

    Attributes:
        n_envs: parallel envs; n_timesteps: default training budget [agent steps]; policy: SB3 policy name;
        normalize: ``VecNormalize`` kwargs, or ``None`` for no normalisation; policy_kwargs: parsed dict;
        algo_kwargs: everything else, passed to the algorithm's constructor (schedules already built).
    """

    n_envs: int = 1
    n_timesteps: int = 1_000_000
    policy: str = "MlpPolicy"
    normalize: dict[str, Any] | None = None
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    raw: dict[str, Any] = field(default_factory=dict)


def hyperparams_key(action_mode: str, env_id: str = ENV_ID) -> str:
    """Key of the hyperparameter entry: ``"ComanRun-v0-speed"`` / ``"ComanRun-v0-params"``."""
    if action_mode not in ACTION_MODES:
        raise ValueError(f"unknown action_mode {action_mode!r}; expected one of {ACTION_MODES}")
    return f"{env_id}-{action_mode}"


def load_hyperparams(algo: str, action_mode: str, path: str | Path | None = None) -> dict[str, Any]:
    """The raw yml entry for (algo, action mode) from ``train/hyperparams/<algo>.yml`` (or ``path``)."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; expected one of {tuple(ALGOS)}")
    path = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    with open(path) as fh:
        doc = yaml.safe_load(fh) or {}
    key = hyperparams_key(action_mode)
    if key not in doc:
        raise KeyError(f"{path} has no entry {key!r} (entries: {sorted(doc)})")
    return dict(doc[key])


def linear_schedule(initial: float) -> Callable[[float], float]:
    """RL Zoo ``lin_<x>``: value = progress_remaining × x (progress_remaining goes 1 → 0)."""
    initial = float(initial)

    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial

    return schedule


def parse_policy_kwargs(spec: str | Mapping[str, Any] | None) -> dict[str, Any]:
    """RL Zoo ``policy_kwargs``: a dict, or a string like ``"dict(net_arch=[64, 64], activation_fn=nn.Tanh)"``.

    The string is evaluated with only ``dict`` and ``torch.nn`` in scope (hyperparameter files are trusted config,
    as in the RL Zoo, but nothing else is reachable from them).
    """
    if spec is None:
        return {}
    if isinstance(spec, Mapping):
        return dict(spec)
    import torch.nn as nn

    value = eval(str(spec), {"__builtins__": {}}, {"dict": dict, "nn": nn})  # noqa: S307 - trusted config
    if not isinstance(value, dict):
        raise ValueError(f"policy_kwargs must evaluate to a dict, got {value!r}")
    return value


_SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")
_LIN = re.compile(r"^lin_([-+0-9.eE]+)$")


def parse_hyperparams(raw: Mapping[str, Any]) -> AgentConfig:
    """Turn one RL Zoo entry into an :class:`AgentConfig` (``normalize`` gets the agent's gamma, as in the Zoo)."""
    d = dict(raw)
    cfg = AgentConfig(raw=dict(raw))
    cfg.n_envs = int(d.pop("n_envs", 1))
    cfg.n_timesteps = int(float(d.pop("n_timesteps", 1e6)))
    cfg.policy = str(d.pop("policy", "MlpPolicy"))
    cfg.policy_kwargs = parse_policy_kwargs(d.pop("policy_kwargs", None))
    norm = d.pop("normalize", False)
    norm_kwargs = d.pop("normalize_kwargs", None)
    if isinstance(norm, str):
        norm_kwargs = ast.literal_eval(norm)
        norm = True
    if norm:
        nk = dict(norm_kwargs or {})
        nk.setdefault("gamma", float(d.get("gamma", 0.99)))
        cfg.normalize = nk
    for key in _SCHEDULE_KEYS:
        if isinstance(d.get(key), str):
            m = _LIN.match(d[key])
            if not m:
                raise ValueError(f"cannot parse schedule {key}={d[key]!r} (only 'lin_<value>' is supported)")
            d[key] = linear_schedule(float(m.group(1)))
    if "train_freq" in d and isinstance(d["train_freq"], list):
        d["train_freq"] = tuple(d["train_freq"])
    cfg.algo_kwargs = d
    return cfg


def make_agent(algo: str, env: VecEnv, config: AgentConfig, *, seed: int = 0, tensorboard_log: str | None = None,
               verbose: int = 0, device: str = "cpu", overrides: Mapping[str, Any] | None = None,
               zero_action_mean: bool = False) -> BaseAlgorithm:
    """A fresh PPO/SAC on ``env`` with the parsed hyperparameters (``overrides`` win over the file).

    ``zero_action_mean``: start from a policy whose deterministic action is exactly 0 (:func:`zero_action_head`);
    with :class:`ResidualAction` that is the polynomial-law baseline itself, so training starts from it.
    """
    kwargs = dict(config.algo_kwargs)
    kwargs.update(overrides or {})
    model = ALGOS[algo](config.policy, env, policy_kwargs=dict(config.policy_kwargs) or None, seed=seed,
                        tensorboard_log=tensorboard_log, verbose=verbose, device=device, **kwargs)
    if zero_action_mean:
        zero_action_head(model, log_std_init=dict(config.policy_kwargs).get("log_std_init"))
    return model


def zero_action_head(model: BaseAlgorithm, log_std_init: float | None = None) -> None:
    """Zero the weights and bias of the layer giving the policy's action mean (PPO ``policy.action_net``, SAC
    ``actor.mu``), so that the deterministic action is 0 for every observation (SAC: tanh(0) = 0, the centre of the
    rescaled box). The hidden layers keep their initialisation, and the zeroed layer still receives gradients (they
    are proportional to its inputs).

    Exploration: PPO keeps its ``log_std`` parameter (set from ``log_std_init`` by SB3). SB3's SAC ignores
    ``log_std_init`` without gSDE and predicts log σ with a freshly initialised layer (σ ≈ 1 before the tanh); with
    ``log_std_init`` given, that layer starts at the constant ``log_std_init`` (zero weights, bias = log_std_init),
    which is what the hyperparameter files ask for.
    """
    import torch

    sac_actor = getattr(model, "actor", None)
    layer = sac_actor.mu if sac_actor is not None and hasattr(sac_actor, "mu") else model.policy.action_net
    with torch.no_grad():
        layer.weight.zero_()
        layer.bias.zero_()
        if sac_actor is not None and log_std_init is not None and isinstance(sac_actor.log_std, torch.nn.Linear):
            sac_actor.log_std.weight.zero_()
            sac_actor.log_std.bias.fill_(float(log_std_init))


# ============================================================================================ episode bookkeeping
def fitness_from_info(info: Mapping[str, Any]) -> tuple[float, dict[str, float]]:
    """(total fitness, components) from an episode-end ``info`` (``fitness`` as a number or a FitnessResult)."""
    fit = info.get("fitness")
    comps = info.get("fitness_components") or info.get("components") or {}
    if fit is not None and hasattr(fit, "total"):
        comps = dict(getattr(fit, "components", comps) or comps)
        fit = fit.total
    total = float(fit) if fit is not None else float("nan")
    return total, {str(k): float(v) for k, v in dict(comps).items()}


def _is_fall(info: Mapping[str, Any], terminated: bool | None = None) -> bool:
    if terminated is not None:
        return bool(terminated)
    return not bool(info.get("TimeLimit.truncated", False))


class _EpisodeAccumulator:
    """Per-env running sums over one episode: squared tracking error, steps and simulated time.

    Simulated time comes from ``info["t"]`` (the env's simulated time after the step, reset to 0 by ``reset``), so a
    step cut short by a fall counts only the time actually simulated; ``control_dt`` is the fallback without it.
    """

    def __init__(self, n: int, control_dt: float) -> None:
        self.sq = np.zeros(n)
        self.steps = np.zeros(n, dtype=np.int64)
        self.t = np.zeros(n)
        self.control_dt = float(control_dt)

    def step(self, i: int, info: Mapping[str, Any]) -> float:
        """Account one step of env ``i``; returns the simulated seconds it advanced."""
        te = info.get("tracking_error")
        if te is not None and np.isfinite(te):
            self.sq[i] += float(te) ** 2
        self.steps[i] += 1
        t = info.get("t")
        t_new = float(t) if t is not None and np.isfinite(t) else self.t[i] + self.control_dt
        dt = max(t_new - self.t[i], 0.0)
        self.t[i] = t_new
        return dt

    def close(self, i: int, info: Mapping[str, Any], fell: bool) -> dict[str, float]:
        total, comps = fitness_from_info(info)
        n = max(int(self.steps[i]), 1)
        out = {"fitness": total, "tracking_error_rms": math.sqrt(self.sq[i] / n), "fall": float(fell),
               "unstable": float(bool(info.get("unstable", False))), "length": float(self.steps[i]),
               "sim_seconds": float(self.t[i])}
        out.update({f"fitness_{k}": v for k, v in comps.items()})
        self.sq[i] = 0.0
        self.steps[i] = 0
        self.t[i] = 0.0
        return out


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
        self._acc: _EpisodeAccumulator | None = None

    def _on_training_start(self) -> None:
        self._acc = _EpisodeAccumulator(self.training_env.num_envs, self.control_dt)

    def _on_step(self) -> bool:
        assert self._acc is not None
        infos = self.locals.get("infos", [])
        dones = self.locals.get("dones", np.zeros(len(infos), dtype=bool))
        advanced = 0.0
        for i, (info, done) in enumerate(zip(infos, dones, strict=False)):
            advanced += self._acc.step(i, info)
            if done:
                for k, v in self._acc.close(i, info, _is_fall(info)).items():
                    self.logger.record_mean(f"episode/{k}", v)
                self.n_episodes += 1
        self.sim_seconds += advanced
        if self.budget is not None:
            self.budget.train_sim_s += advanced
        total = self.budget.train_sim_s if self.budget is not None else self.sim_seconds
        self.logger.record("time/sim_seconds", total)
        self.logger.record("time/episodes", self.n_episodes)
        return True


class BudgetTracker:
    """Training budget of a run directory, kept in ``budget.json`` across ``--resume`` sessions.

    Fields written: ``timesteps`` (agent steps learned from), ``train_sim_seconds`` (simulated time of those steps
    [s], exact: summed from ``info["t"]`` by :class:`EpisodeFitnessLogger`; ``timesteps`` × control_dt would count
    a step cut short by a fall as a whole one), ``eval_sim_seconds`` (simulated time of the evaluation episodes [s],
    not learned from), ``sim_seconds`` (their sum),
    ``wall_seconds`` / ``wall_hours`` (wall time of all sessions, including time lost after the last checkpoint of
    an interrupted session), ``sessions``.
    """

    def __init__(self, path: str | Path, control_dt: float, n_envs: int) -> None:
        self.path = Path(path)
        self.control_dt = float(control_dt)
        self.n_envs = int(n_envs)
        prior = json.loads(self.path.read_text()) if self.path.exists() else {}
        self.prior_wall_s = float(prior.get("wall_seconds", 0.0))
        self.eval_sim_s = float(prior.get("eval_sim_seconds", 0.0))
        self.train_sim_s = float(prior.get("train_sim_seconds", 0.0))
        self.sessions = list(prior.get("sessions", []))
        self.t_start = time.time()
        self.session_start_steps: int | None = None
        self.timesteps = int(prior.get("timesteps", 0))

    def wall_seconds(self) -> float:
        return self.prior_wall_s + (time.time() - self.t_start)

    def as_dict(self) -> dict[str, Any]:
        train = self.train_sim_s
        wall = self.wall_seconds()
        return {"timesteps": self.timesteps, "control_dt": self.control_dt, "n_envs": self.n_envs,
                "train_sim_seconds": train, "eval_sim_seconds": self.eval_sim_s, "sim_seconds": train + self.eval_sim_s,
                "wall_seconds": wall, "wall_hours": wall / 3600.0,
                "sessions": self.sessions + [{"start": self.t_start, "wall_seconds": time.time() - self.t_start,
                                              "from_timesteps": self.session_start_steps,
                                              "to_timesteps": self.timesteps}]}

    def write(self, timesteps: int | None = None) -> dict[str, Any]:
        if timesteps is not None:
            self.timesteps = int(timesteps)
            if self.session_start_steps is None:
                self.session_start_steps = int(timesteps)
        d = self.as_dict()
        tmp = self.path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(d, indent=1))
        tmp.replace(self.path)
        return d


class BudgetCallback(BaseCallback):
    """Writes ``budget.json`` every ``every_s`` wall seconds and at the end of training."""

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


class FitnessEvalCallback(EvalCallback):
    """``EvalCallback`` scoring the agent on the paper's fitness.

    Every ``eval_freq`` calls (one call = ``n_envs`` agent steps) it rewinds the eval env's :class:`SeedSchedule`
    (so every evaluation sees the same commands and noise), runs ``n_eval_episodes`` deterministic episodes with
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
        self._eval_sim = 0.0
        self._acc: _EpisodeAccumulator | None = None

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
        self._eval_sim += self._acc.step(i, info)
        if locals_["done"]:
            self._episodes.append(self._acc.close(i, info, _is_fall(info)))

    def evaluate_now(self) -> dict[str, Any]:
        """Run one evaluation and log it (what ``_on_step`` does every ``eval_freq`` calls)."""
        if self.model.get_vec_normalize_env() is not None:
            sync_envs_normalization(self.training_env, self.eval_env)
        self.eval_env.env_method("rewind")
        self._episodes = []
        self._eval_sim = 0.0
        self._acc = _EpisodeAccumulator(self.eval_env.num_envs, self.control_dt)
        rewards, lengths = evaluate_policy(self.model, self.eval_env, n_eval_episodes=self.n_eval_episodes,
                                           deterministic=True, return_episode_rewards=True, warn=False,
                                           callback=self._collect)
        eps = self._episodes
        fit = np.array([e["fitness"] for e in eps], dtype=np.float64)
        eval_sim = float(sum(e["sim_seconds"] for e in eps))
        if self.budget is not None:
            self.budget.eval_sim_s += eval_sim
        row: dict[str, Any] = {
            "timesteps": int(self.num_timesteps),
            "train_sim_seconds": self.budget.train_sim_s if self.budget is not None else
            self.num_timesteps * self.control_dt,
            "eval_sim_seconds": eval_sim,
            "wall_seconds": self.budget.wall_seconds() if self.budget is not None else None,
            "fitness": fit.tolist(), "fitness_mean": float(np.mean(fit)), "fitness_std": float(np.std(fit)),
            "episode_sim_seconds": [e["sim_seconds"] for e in eps],
            "falls": float(np.mean([e["fall"] for e in eps])),
            "tracking_error_rms": float(np.mean([e["tracking_error_rms"] for e in eps])),
            "reward": [float(r) for r in rewards], "length": [int(n) for n in lengths],
            "components": {k[len("fitness_"):]: float(np.mean([e[k] for e in eps]))
                           for k in eps[0] if k.startswith("fitness_")} if eps else {},
        }
        self.history.append(row)
        self._rewrite_history()
        self.last_mean_reward = float(np.mean(rewards))
        self.logger.record("eval/mean_reward", self.last_mean_reward)
        self.logger.record("eval/mean_ep_length", float(np.mean(lengths)))
        self.logger.record("eval/fitness", row["fitness_mean"])
        self.logger.record("eval/fitness_std", row["fitness_std"])
        self.logger.record("eval/falls", row["falls"])
        self.logger.record("eval/tracking_error_rms", row["tracking_error_rms"])
        for k, v in row["components"].items():
            self.logger.record(f"eval/fitness_{k}", v)
        self.logger.record("eval/sim_seconds", row["train_sim_seconds"])
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)
        if self.verbose >= 1:
            print(f"eval @ {self.num_timesteps} steps ({row['train_sim_seconds']:.0f} sim-s): fitness "
                  f"{row['fitness_mean']:.1f} ± {row['fitness_std']:.1f}, falls {row['falls']:.0%}", flush=True)
        if row["fitness_mean"] > self.best_fitness:
            self.best_fitness = row["fitness_mean"]
            if self.best_dir is not None:
                self.model.save(self.best_dir / "best_model")
                venv = self.model.get_vec_normalize_env()
                if venv is not None:
                    venv.save(str(self.best_dir / "vecnormalize.pkl"))
                (self.best_dir / "best.json").write_text(json.dumps({k: row[k] for k in (
                    "timesteps", "train_sim_seconds", "fitness_mean", "fitness_std", "falls")}, indent=1))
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


_CKPT = re.compile(r"^(?P<prefix>.+)_(?P<steps>\d+)_steps\.zip$")


class RollingCheckpoint(CheckpointCallback):
    """``CheckpointCallback`` (model + VecNormalize + SAC replay buffer) that keeps the last ``keep_last`` model
    checkpoints and only the newest replay buffer (a full SAC buffer is hundreds of MB), and refreshes
    ``budget.json`` at every checkpoint."""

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
            if self.budget is not None:
                write_checkpoint_budget(Path(self.save_path), self.name_prefix, self.num_timesteps,
                                        self.budget.train_sim_s)
                self.budget.write(self.num_timesteps)
            self._prune()
        return ok

    def _prune(self) -> None:
        ckpts = sorted(_list_checkpoints(Path(self.save_path), self.name_prefix))
        for steps, _ in ckpts[:-1]:
            rb = Path(self.save_path) / f"{self.name_prefix}_replay_buffer_{steps}_steps.pkl"
            rb.unlink(missing_ok=True)
        if self.keep_last > 0:
            for steps, path in ckpts[:-self.keep_last]:
                path.unlink(missing_ok=True)
                for kind, ext in (("vecnormalize_", "pkl"), ("budget_", "json")):
                    (Path(self.save_path) / f"{self.name_prefix}_{kind}{steps}_steps.{ext}").unlink(missing_ok=True)


def write_checkpoint_budget(directory: Path, prefix: str, steps: int, train_sim_seconds: float) -> None:
    """Sidecar of a checkpoint: the exact training simulated seconds at that point (restored by ``--resume``)."""
    (Path(directory) / f"{prefix}_budget_{steps}_steps.json").write_text(
        json.dumps({"timesteps": int(steps), "train_sim_seconds": float(train_sim_seconds)}))


def _list_checkpoints(directory: Path, prefix: str = "model") -> list[tuple[int, Path]]:
    if not directory.is_dir():
        return []
    out = []
    for p in directory.iterdir():
        m = _CKPT.match(p.name)
        if m and m.group("prefix") == prefix:
            out.append((int(m.group("steps")), p))
    return out


def latest_checkpoint(directory: str | Path, prefix: str = "model") -> dict[str, Path | int] | None:
    """The newest checkpoint in ``directory``: ``{"steps", "model", "vecnormalize"?, "replay_buffer"?, "budget"?}``
    or None."""
    directory = Path(directory)
    ckpts = _list_checkpoints(directory, prefix)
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


# ============================================================================================ evaluation
def running_mean(t: np.ndarray, v: np.ndarray, window: float = PROTOCOL.running_mean_s) -> np.ndarray:
    """Trailing running mean of samples ``v`` over ``window`` seconds (NaN until a full window exists).

    Trapezoidal integral of v over [t − window, t] divided by window, for uniformly or non-uniformly sampled t [s].
    """
    t = np.asarray(t, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    out = np.full_like(v, np.nan)
    if len(t) < 2:
        return out
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    start = t - window
    ok = start >= t[0] - 1e-12
    cum_start = np.interp(start[ok], t, cum)
    out[ok] = (cum[ok] - cum_start) / window
    return out


def tracking_rms(t: np.ndarray, v_mean: np.ndarray, v_cmd: np.ndarray, t0: float = PROTOCOL.tracking_t0) -> float:
    """RMS of (running-mean speed − command) [m/s] over samples with t ≥ t0 (1 ns slack for float sample times)
    and a defined running mean.

    NaN if no sample qualifies (e.g. the robot fell before t0). The same measure as ``eval.track``'s
    (``coman_run_env.task.stress.tracking_rms``), with the slack.
    """
    return _stress_tracking_rms(t, v_mean, v_cmd, t_from=t0 - 1e-9)


@dataclass
class EpisodeResult:
    """One scored episode (the row unit of ``eval.compare``).

    Attributes: seed; fitness (the paper's, from the env's episode-end info) and its components; fell (a stop
    condition ended it), unstable, t_end [s]; tracking_rms [m/s] (1 s running mean of the forward speed vs the
    command, t ≥ 5 s; from the simulation trace when the env exposes one, else from the per-step ``x_velocity``);
    tracking_source ("trace" or "steps"); steps; mean_abs_action_change (mean |Δa| in the agent's action units).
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

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _trace_of(env: gym.Env) -> dict[str, np.ndarray] | None:
    sim = getattr(env.unwrapped, "sim", None) or getattr(env.unwrapped, "simulation", None)
    trace = getattr(sim, "trace", None)
    if callable(trace):
        try:
            tr = trace()
        except Exception:  # noqa: BLE001 - fall back to per-step data
            return None
        if isinstance(tr, dict) and all(k in tr for k in ("t", "v_mean_1s", "v_cmd")) and len(tr["t"]) > 0:
            return tr
    return None


def run_episode(policy: Any, env: gym.Env, seed: int, *, obs_normalizer: Callable[[np.ndarray], np.ndarray] | None
                = None, deterministic: bool = True) -> EpisodeResult:
    """One episode of ``policy`` (anything with SB3's ``predict``) on ``env`` (built with ``schedule=False``).

    ``obs_normalizer`` maps the raw observation to what the policy expects (``VecNormalize.normalize_obs`` for a
    model trained under VecNormalize). The episode is reproducible: same policy, env config and seed → same result.
    """
    obs, _ = env.reset(seed=int(seed))
    ts, vs, cs = [], [], []
    dt = float(getattr(env.unwrapped, "control_dt", 0.05))
    total_reward = 0.0
    steps = 0
    prev_a = None
    dsum = 0.0
    info: dict[str, Any] = {}
    terminated = truncated = False
    while not (terminated or truncated):
        o = obs_normalizer(obs) if obs_normalizer is not None else obs
        action, _ = policy.predict(o, deterministic=deterministic)
        action = np.asarray(action, dtype=np.float32).reshape(env.action_space.shape)
        if prev_a is not None:
            dsum += float(np.mean(np.abs(action - prev_a)))
        prev_a = action
        obs, reward, terminated, truncated, info = env.step(action)
        total_reward += float(reward)
        steps += 1
        ts.append(steps * dt)
        vs.append(float(info.get("x_velocity", np.nan)))
        cs.append(float(info.get("commanded_speed", np.nan)))
    tr = _trace_of(env)
    if tr is not None:
        rms = tracking_rms(tr["t"], tr["v_mean_1s"], tr["v_cmd"])
        source = "trace"
        t_end = float(tr["t"][-1])
    else:
        t_arr = np.array(ts)
        rms = tracking_rms(t_arr, running_mean(t_arr, np.array(vs)), np.array(cs))
        source = "steps"
        t_end = steps * dt
    total, comps = fitness_from_info(info)
    return EpisodeResult(seed=int(seed), fitness=total, components=comps, fell=bool(terminated),
                         unstable=bool(info.get("unstable", False)), t_end=t_end, tracking_rms=rms,
                         tracking_source=source, steps=steps, reward=total_reward,
                         mean_abs_action_change=dsum / max(steps - 1, 1))


@dataclass
class LoadedAgent:
    """A trained run restored for evaluation: the model, its task, and the observation normaliser (or None)."""

    model: BaseAlgorithm
    task: TaskSpec
    algo: str
    obs_normalizer: Callable[[np.ndarray], np.ndarray] | None
    run_dir: Path
    which: str

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """``predict`` on raw observations (normalised here when the run used VecNormalize)."""
        o = self.obs_normalizer(observation) if self.obs_normalizer is not None else observation
        return self.model.predict(o, state=state, episode_start=episode_start, deterministic=deterministic)


def _vecnorm_normalizer(path: Path, task: TaskSpec) -> Callable[[np.ndarray], np.ndarray]:
    """Frozen observation normaliser from a saved VecNormalize (``training=False``, rewards untouched)."""
    import pickle

    with open(path, "rb") as fh:
        vn: VecNormalize = pickle.load(fh)
    vn.training = False
    vn.norm_reward = False
    if not vn.norm_obs:
        return lambda o: o
    return lambda o: vn.normalize_obs(np.asarray(o, dtype=np.float32))


def load_agent(run_dir: str | Path, which: str = "final", device: str = "cpu") -> LoadedAgent:
    """Restore a run directory written by ``train.rl``.

    Args:
        run_dir: ``runs/NAME`` (holds ``config.json``, ``model.zip``, ``vecnormalize.pkl``, ``best/``,
            ``checkpoints/``).
        which: ``"final"`` (``model.zip``, else the newest checkpoint), ``"best"`` (``best/best_model.zip``, the
            best evaluation by mean fitness) or ``"latest"`` (the newest checkpoint).
    """
    run_dir = Path(run_dir)
    cfg = json.loads((run_dir / "config.json").read_text())
    task = TaskSpec.from_dict(cfg["task"])
    algo = cfg["algo"]
    model_path: Path | None = None
    vn_path: Path | None = None
    if which == "best" and (run_dir / "best" / "best_model.zip").exists():
        model_path, vn_path = run_dir / "best" / "best_model.zip", run_dir / "best" / "vecnormalize.pkl"
    elif which in ("final", "best") and (run_dir / "model.zip").exists():
        model_path, vn_path = run_dir / "model.zip", run_dir / "vecnormalize.pkl"
    else:
        ck = latest_checkpoint(run_dir / "checkpoints")
        if ck is None:
            raise FileNotFoundError(f"no model in {run_dir} (looked for {which!r}, model.zip and checkpoints/)")
        model_path = Path(ck["model"])  # type: ignore[arg-type]
        vn_path = Path(ck["vecnormalize"]) if "vecnormalize" in ck else None  # type: ignore[arg-type]
    model = ALGOS[algo].load(str(model_path), device=device)
    norm = _vecnorm_normalizer(vn_path, task) if vn_path is not None and vn_path.exists() else None
    if cfg.get("normalize") and norm is None:
        raise FileNotFoundError(f"{run_dir} was trained with VecNormalize but its statistics are missing")
    return LoadedAgent(model=model, task=task, algo=algo, obs_normalizer=norm, run_dir=run_dir, which=which)


def with_task(task: TaskSpec, **changes: Any) -> TaskSpec:
    """``dataclasses.replace`` for :class:`TaskSpec` (e.g. evaluate a run at another duration or fidelity)."""
    return replace(task, **changes)
