"""The RL benchmark protocol: its fixed numbers (:data:`PROTOCOL`) and the environment of one experiment
(:class:`TaskSpec`).

The agent sits on top of the reflex-CPG controller of ``ComanRun-v0``. The benchmark's action modes are the
residual ones: ``"speed_residual"`` (a correction of the reference the speed laws see [m/s]) and
``"params_residual"`` (corrections of the 8 law outputs), whose zero action is the shipped controller; the absolute
modes ``"speed"`` and ``"params"`` remain available. The task: follow a piecewise-random commanded speed in
[1.25, 1.7] m/s (``speed_profile="random"``), scored by the paper's fitness (dimensionless, max 2600) and the RMS
tracking error [m/s] of the 1 s means (docs/fitness.md). The agent takes over after the controller's start-up
(``start="after_startup"``) and learns from :class:`~coman_run_env.wrappers.TrainingReward`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from coman_run_env.env_config import ACTION_MODES
from coman_run_env.wrappers import DEFAULT_RESIDUAL_SCALE

__all__ = ["ENV_ID", "ACTION_MODES", "Protocol", "PROTOCOL", "TaskSpec", "LEGACY_TASK", "load_params", "with_task"]

ENV_ID = "ComanRun-v0"


@dataclass(frozen=True)
class Protocol:
    """Fixed numbers of the training and evaluation protocol.

    Attributes:
        eval_seeds: seeds of the 5 deterministic episodes scored during training (each seed fixes the episode's
            random command and noise streams).
        compare_seeds: the 10 seeds of ``eval.compare`` (disjoint from ``eval_seeds``, so that model selection on
            the former does not leak into the comparison).
        command_range: range of the piecewise-random commanded speed [m/s] (the env's ``speed_profile="random"``).
        tracking_t0: start of the tracking-error window [s] (skips the start-up transient).
        running_mean_s: window of the running mean of the forward speed compared with the command [s].
        residual_scale: half-width of the residual correction as a fraction of the action box half-width [-].
        heldout_commands, heldout_noise: the held-out evaluation (:mod:`baselines.rl.evaluation`): reset seeds
            2**32 + c (c < heldout_commands) fix the command, Simulation seeds heldout_noise_base + n the noise.
            Training episode seeds are 32-bit (``SeedSchedule``), model selection uses ``eval_seeds``: the held-out
            episodes are disjoint from both by construction.
    """

    eval_seeds: tuple[int, ...] = (10_000, 10_001, 10_002, 10_003, 10_004)
    compare_seeds: tuple[int, ...] = tuple(range(20_000, 20_010))
    command_range: tuple[float, float] = (1.25, 1.70)
    tracking_t0: float = 5.0
    running_mean_s: float = 1.0
    residual_scale: float = DEFAULT_RESIDUAL_SCALE
    heldout_commands: int = 20
    heldout_noise: int = 5
    heldout_noise_base: int = 2**32 + 1000

    def heldout_episodes(self, n_commands: int | None = None, n_noise: int | None = None) -> list[tuple[int, int]]:
        """(reset seed, Simulation seed) of the held-out episodes: every command with every noise seed."""
        nc = self.heldout_commands if n_commands is None else int(n_commands)
        nn = self.heldout_noise if n_noise is None else int(n_noise)
        return [(2**32 + c, self.heldout_noise_base + n) for c in range(nc) for n in range(nn)]

    def seeds(self, which: str, n: int) -> tuple[int, ...]:
        """The first ``n`` seeds of ``"eval"`` or ``"compare"`` (continued by +1 steps past the listed ones)."""
        base = {"eval": self.eval_seeds, "compare": self.compare_seeds}[which]
        if n <= len(base):
            return base[:n]
        return tuple(base[0] + k for k in range(n))


PROTOCOL = Protocol()


@dataclass(frozen=True)
class TaskSpec:
    """The environment of one experiment (the kwargs of ``gym.make("ComanRun-v0", ...)`` plus the protocol
    wrappers).

    Attributes:
        action_mode: one of the env's action modes (the benchmark: ``"speed_residual"`` or ``"params_residual"``).
        fidelity: ``"paper"`` or ``"fast"`` (docs: fidelity profiles).
        duration: episode horizon [s] (70 s in the paper).
        speed_profile: the env's command profile; ``"random"`` = piecewise-random in [1.25, 1.7] m/s.
        reward_mode: ``"dense"`` (per-step reward) or ``"episodic"`` (the fitness at the end).
        control_dt: agent period [s].
        params: path of a controller parameter JSON, ``"paper"`` for ``ControllerParams.paper()``, or ``None`` for
            the env's default set for this fidelity.
        residual: wrap with ``ResidualAction`` (the agent outputs a correction around the paper's law driven by the
            command instead of an absolute action). Off by default.
        timestep: physics step [s] overriding the fidelity profile's (``None``: the profile's).
        start: the env's ``start`` (``"after_startup"``: the agent takes over at the 6th strike).
        training_reward: learn from :class:`~coman_run_env.wrappers.TrainingReward` instead of the fitness
            increments (evaluation always scores the fitness).
        command_preview: add the env's ``command_preview`` block (not available to the law).
    """

    action_mode: str = "speed_residual"
    fidelity: str = "paper"
    duration: float = 70.0
    speed_profile: str = "random"
    reward_mode: str = "dense"
    control_dt: float = 0.25
    params: str | None = None
    residual: bool = False
    timestep: float | None = None
    start: str = "after_startup"
    training_reward: bool = True
    command_preview: bool = False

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
                                  control_dt=float(self.control_dt), start=self.start,
                                  command_preview=bool(self.command_preview))
        if self.params is not None:
            kw["params"] = load_params(self.params, self.fidelity)
        if self.timestep is not None:
            kw["physics_kwargs"] = {"timestep": float(self.timestep)}
        return kw

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TaskSpec:
        """The task of a stored config; fields it predates take :data:`LEGACY_TASK` (what such runs trained with)."""
        names = {f.name for f in fields(cls)}
        return cls(**{**LEGACY_TASK, **{k: v for k, v in d.items() if k in names}})


LEGACY_TASK: dict[str, Any] = dict(action_mode="speed", control_dt=0.05, start="reset", training_reward=False,
                                   command_preview=False)
"""The values of :class:`TaskSpec` fields for a stored config written before the field existed."""


def with_task(task: TaskSpec, **changes: Any) -> TaskSpec:
    """``task`` with some fields changed (e.g. evaluate a run at another duration or fidelity)."""
    return replace(task, **changes)


def load_params(spec: str, fidelity: str | None = None) -> Any:
    """``"paper"`` → ``ControllerParams.paper()``, else ``ControllerParams.load(path, fidelity)`` (which warns when
    the set was made for another fidelity than the one it is used at)."""
    from coman_run_env import ControllerParams

    if spec == "paper":
        return ControllerParams.paper()
    return ControllerParams.load(spec, fidelity=fidelity)
