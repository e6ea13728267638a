"""The paper's controller driven by the command, as policies with SB3's ``predict`` interface.

They are what a learned agent must beat on the tracking task:

* :class:`PassThroughPolicy` (speed mode): v_ref = the commanded speed [m/s] read from the observation;
* :class:`SpeedLawPolicy` (params mode): the 8 parameters = ``params.speed_laws(commanded speed)``;
* :class:`PreviewLeadPolicy` (speed-residual mode with ``command_preview``): the law plus a lead read from the
  command preview, the reference of the preview track (docs/rl.md#the-preview-track).

Both output actions in the units of the wrapped env's action box (the baselines' envs are rescaled to [-1, 1]),
from raw (un-normalised) observations.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from coman_run_env.observation import PREVIEW_TIMES
from coman_run_env.wrappers import command_slice, speed_law_values

__all__ = ["CommandDrivenPolicy", "PassThroughPolicy", "PreviewLeadPolicy", "SpeedLawPolicy", "ZeroResidualPolicy",
           "baseline_policy"]


class ZeroResidualPolicy:
    """The law in the residual action modes: action 0 (in any affinely rescaled symmetric box), i.e. the shipped
    controller driven by the command, bit for bit."""

    def __init__(self, shape: tuple[int, ...]) -> None:
        self.shape = tuple(shape)

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        obs = np.asarray(observation)
        shape = self.shape if obs.ndim == 1 else (obs.shape[0], *self.shape)
        return np.zeros(shape, dtype=np.float32), None


class CommandDrivenPolicy:
    """Physical action from the command, mapped affinely from the env's physical box into the agent's box.

    Args:
        command_index: observation slice of the commanded speed [m/s].
        physical_low, physical_high: the env's action box (physical units); the action is clipped to it.
        target_low, target_high: the box the agent acts in (default: the physical box).
    """

    def __init__(self, command_index: slice, physical_low: np.ndarray, physical_high: np.ndarray,
                 target_low: np.ndarray | None = None, target_high: np.ndarray | None = None) -> None:
        self.command_index = command_index
        self.p_low = np.asarray(physical_low, dtype=np.float64)
        self.p_high = np.asarray(physical_high, dtype=np.float64)
        self.t_low = self.p_low if target_low is None else np.asarray(target_low, dtype=np.float64)
        self.t_high = self.p_high if target_high is None else np.asarray(target_high, dtype=np.float64)

    def physical_action(self, command: float) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _to_target(self, p: np.ndarray) -> np.ndarray:
        p = np.clip(p, self.p_low, self.p_high)
        return self.t_low + (p - self.p_low) * (self.t_high - self.t_low) / (self.p_high - self.p_low)

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """SB3-style ``predict`` on raw observations, batched ``(n, d)`` or single ``(d,)``."""
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        batch = obs[None] if single else obs
        cmds = batch[:, self.command_index][:, 0]
        acts = np.stack([self._to_target(self.physical_action(float(c))) for c in cmds]).astype(np.float32)
        return (acts[0] if single else acts), None

    @classmethod
    def from_env(cls, env: gym.Env, **kw: Any) -> CommandDrivenPolicy:
        """Build for ``env`` as wrapped by ``baselines.rl.envs.make_env`` (rescaled, no residual)."""
        phys = env.unwrapped.action_space
        return cls(command_slice(env), phys.low, phys.high, env.action_space.low, env.action_space.high, **kw)


class PassThroughPolicy(CommandDrivenPolicy):
    """Speed-mode baseline: v_ref = the commanded speed [m/s] (the paper's controller, driven by the command)."""

    def physical_action(self, command: float) -> np.ndarray:
        return np.array([command])


class SpeedLawPolicy(CommandDrivenPolicy):
    """Params-mode baseline: the 8 parameters = ``laws(commanded speed)`` (by default the env's
    ``params.speed_laws``, read at call time for the current episode's parameter set)."""

    def __init__(self, command_index: slice, physical_low: np.ndarray, physical_high: np.ndarray,
                 target_low: np.ndarray | None = None, target_high: np.ndarray | None = None,
                 *, laws: Callable[[float], np.ndarray]) -> None:
        super().__init__(command_index, physical_low, physical_high, target_low, target_high)
        self.laws = laws

    def physical_action(self, command: float) -> np.ndarray:
        return np.asarray(self.laws(command), dtype=np.float64)

    @classmethod
    def from_env(cls, env: gym.Env, **kw: Any) -> SpeedLawPolicy:
        laws = kw.pop("laws", None)
        if laws is None:
            speed_law_values(env, 1.5)          # fail now, not at the first step, if the env has no parameter set
            laws = functools.partial(speed_law_values, env)
        phys = env.unwrapped.action_space
        return cls(command_slice(env), phys.low, phys.high, env.action_space.low, env.action_space.high,
                   laws=laws, **kw)


class PreviewLeadPolicy(CommandDrivenPolicy):
    """Speed-residual baseline of the preview track: residual r = offset + gain·(v_cmd(t + horizon) − v_cmd(t)) [m/s],
    clipped to the residual box, with v_cmd(t + horizon) read from the ``command_preview`` block.

    offset = gain = 0 is the law (zero residual). The three numbers are chosen on the model-selection episodes by
    ``train.preview_lead``.

    Args:
        preview_index: observation slice of the ``command_preview`` block (the command at ``PREVIEW_TIMES``).
        offset: constant residual [m/s] (the law's steady-state bias is negative: it runs slow).
        gain: lead gain [-] on the previewed change of the command.
        horizon: look-ahead [s], one of ``PREVIEW_TIMES``.
    """

    def __init__(self, command_index: slice, preview_index: slice, physical_low: np.ndarray,
                 physical_high: np.ndarray, target_low: np.ndarray | None = None,
                 target_high: np.ndarray | None = None, *, offset: float = 0.0, gain: float = 0.0,
                 horizon: float = PREVIEW_TIMES[-1]) -> None:
        super().__init__(command_index, physical_low, physical_high, target_low, target_high)
        if horizon not in PREVIEW_TIMES:
            raise ValueError(f"horizon must be one of the preview times {PREVIEW_TIMES} s, got {horizon!r}")
        self.preview_column = preview_index.start + PREVIEW_TIMES.index(horizon)
        self.offset, self.gain, self.horizon = float(offset), float(gain), float(horizon)

    def residual(self, command: float, previewed: float) -> np.ndarray:
        """The residual [m/s] (before clipping to the box) for the command now and at t + horizon."""
        return np.array([self.offset + self.gain * (previewed - command)])

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        obs = np.asarray(observation, dtype=np.float64)
        batch = obs[None] if obs.ndim == 1 else obs
        cmds, ahead = batch[:, self.command_index][:, 0], batch[:, self.preview_column]
        acts = np.stack([self._to_target(self.residual(float(c), float(a))) for c, a in zip(cmds, ahead, strict=True)])
        acts = acts.astype(np.float32)
        return (acts[0] if obs.ndim == 1 else acts), None

    @classmethod
    def from_env(cls, env: gym.Env, **kw: Any) -> PreviewLeadPolicy:
        """Build for ``env`` (``make_env`` of a ``speed_residual`` task with ``command_preview``); ``kw``: offset,
        gain, horizon."""
        structure = getattr(env.unwrapped, "observation_structure", {})
        if getattr(env.unwrapped, "action_mode", None) != "speed_residual" or "command_preview" not in structure:
            raise ValueError("PreviewLeadPolicy needs the speed_residual action mode with command_preview=True")
        phys = env.unwrapped.action_space
        return cls(command_slice(env), structure["command_preview"], phys.low, phys.high, env.action_space.low,
                   env.action_space.high, **kw)


def baseline_policy(env: gym.Env) -> CommandDrivenPolicy | ZeroResidualPolicy:
    """The command-driven baseline for ``env``'s action mode (``env`` as built by ``make_env``): the zero residual in
    the residual modes."""
    mode = getattr(env.unwrapped, "action_mode", "speed")
    if mode in ("speed_residual", "params_residual"):
        return ZeroResidualPolicy(env.action_space.shape)
    if mode == "params":
        return SpeedLawPolicy.from_env(env)
    return PassThroughPolicy.from_env(env)
