"""The action of ``ComanRun-v0``: its Box per action mode and the check of an action before it is applied.

Modes (docstring of :class:`~coman_run_env.env.ComanRunEnv`, "Action Space"): ``"speed"`` the target speed [m/s];
``"params"`` the 8 speed-law values in physical units; ``"speed_residual"`` a residual [m/s] added to the reference
after the command lead; ``"params_residual"`` residuals on the 8 law outputs after the τ feedback.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from coman_run_env.compiled import kernel

from .env_config import ENV_DEFAULTS
from .env_params import params_residual_half_widths, speed_law_action_bounds
from .params import ControllerParams

__all__ = ["action_bounds", "checked_action"]


def action_bounds(mode: str, params: ControllerParams, residual_fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the action Box of ``mode`` for the parameter set ``params`` (float64, physical units)."""
    d = ENV_DEFAULTS
    if mode == "speed":
        return np.array([d.speed_action_low]), np.array([d.speed_action_high])
    if mode == "speed_residual":
        return np.array([-d.speed_residual]), np.array([d.speed_residual])
    if mode == "params_residual":
        high = params_residual_half_widths(params, residual_fraction)
        return -high, high
    return speed_law_action_bounds(params)


@kernel
def _clip_action(a: np.ndarray, low: np.ndarray, high: np.ndarray, out: np.ndarray) -> int:
    """Clip ``a`` into ``out`` (float64); return −1 if ``a`` has a non-finite value, 1 if clipped, else 0."""
    flag = 0
    for i in range(a.shape[0]):
        x = float(a[i])
        if not math.isfinite(x):
            return -1
        if x < low[i]:
            x = low[i]
            flag = 1
        elif x > high[i]:
            x = high[i]
            flag = 1
        out[i] = x
    return flag


def checked_action(action: Any, shape: tuple[int, ...], low: np.ndarray, high: np.ndarray,
                   mode: str) -> tuple[np.ndarray, bool]:
    """The action clipped to [low, high] (float64) and whether clipping changed it; ValueError on a non-numeric
    action, a wrong shape or a NaN/inf value."""
    if not (isinstance(action, np.ndarray) and action.shape == shape and action.dtype.kind == "f"):
        try:
            action = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"action must be numeric with shape {shape}, got {action!r}") from None
        if action.size != shape[0]:
            raise ValueError(f"action must have shape {shape} ({mode!r} mode), got shape {action.shape}")
        action = action.reshape(shape)
    out = np.empty(shape[0])
    flag = _clip_action(action, low, high, out)
    if flag < 0:
        raise ValueError(f"action contains NaN or inf: {np.asarray(action).tolist()}")
    return out, flag == 1
