"""Episode measures of the RL protocol: the paper's fitness read from the env's info, the tracking error of the
1 s running-mean speed, and per-episode accumulation of simulated time and tracking error across vector envs.

Units: speeds in m/s (+ = forward), times in s, fitness dimensionless (max 2600).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from baselines.rl.protocol import PROTOCOL
from coman_run_env.task.speed_means import trailing_mean_of_samples
from coman_run_env.task.stress import tracking_rms as _stress_tracking_rms

__all__ = ["EpisodeAccumulator", "finite_mean", "fitness_from_info", "is_fall", "matched_tracking_rms", "running_mean",
           "tracking_rms"]


def finite_mean(values: Any) -> float:
    """Mean of the finite entries; NaN, without a warning, when there is none (every episode fell before the
    tracking window)."""
    a = np.asarray(values, dtype=np.float64)
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else math.nan


def running_mean(t: np.ndarray, v: np.ndarray, window: float = PROTOCOL.running_mean_s) -> np.ndarray:
    """Trailing running mean of samples ``v`` over ``window`` seconds (NaN until a full window exists):
    :func:`coman_run_env.task.speed_means.trailing_mean_of_samples`."""
    return trailing_mean_of_samples(t, v, window)


def tracking_rms(t: np.ndarray, v_mean: np.ndarray, v_cmd: np.ndarray, t0: float = PROTOCOL.tracking_t0) -> float:
    """RMS of (running-mean speed − command) [m/s] over samples with t ≥ t0 (1 ns slack for float sample times)
    and a defined running mean; NaN if no sample qualifies (e.g. the robot fell before t0).

    The same measure as ``eval.track``'s (``coman_run_env.task.stress.tracking_rms``).
    """
    return _stress_tracking_rms(t, v_mean, v_cmd, t_from=t0 - 1e-9)


def matched_tracking_rms(t: np.ndarray, v_mean: np.ndarray, v_cmd: np.ndarray,
                         t0: float = PROTOCOL.tracking_t0) -> float:
    """RMS of (1 s running-mean speed − 1 s running mean of the command) [m/s] over samples with t ≥ t0: the
    benchmark's tracking measure, the error the fitness's time-varying speed term and the training reward score
    (docs/fitness.md#time-varying-commands). Both sides are trailing means over the same window, so a body whose speed
    equals the command at every sample scores 0 on any profile, where :func:`tracking_rms` charges it the trailing
    mean's lag on ramps (half the window times the slope).

    ``v_mean`` is the trailing mean of the speed over ``PROTOCOL.running_mean_s``; the command's is computed here from
    the samples ``v_cmd`` (:func:`running_mean`). NaN if no sample qualifies.
    """
    return tracking_rms(t, v_mean, running_mean(np.asarray(t, dtype=np.float64), v_cmd), t0)


def fitness_from_info(info: Mapping[str, Any]) -> tuple[float, dict[str, float]]:
    """(total fitness, components) from an episode-end ``info`` (``fitness`` as a number or a FitnessResult);
    NaN without one."""
    fit = info.get("fitness")
    comps = info.get("fitness_components") or info.get("components") or {}
    if fit is not None and hasattr(fit, "total"):
        comps = dict(getattr(fit, "components", comps) or comps)
        fit = fit.total
    total = float(fit) if fit is not None else float("nan")
    return total, {str(k): float(v) for k, v in dict(comps).items()}


def is_fall(info: Mapping[str, Any]) -> bool:
    """Whether a finished episode ended on a stop condition rather than at the horizon (SB3's VecEnvs set
    ``TimeLimit.truncated`` for episodes cut by time)."""
    return not bool(info.get("TimeLimit.truncated", False))


class EpisodeAccumulator:
    """Per-env running sums over one episode: squared tracking error, steps and simulated time.

    Simulated time comes from ``info["t"]`` (the env's simulated time after the step, reset to 0 by ``reset``), so a
    step cut short by a fall counts only the time actually simulated; ``control_dt`` [s] is the fallback without it.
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
        """The finished episode of env ``i`` (fitness, components, tracking RMS of the per-step speed against the
        command, the matched RMS of the fitness's speed term √(Σe²/ticks) from its episode-end info, fall, length,
        simulated s); restarts its sums."""
        total, comps = fitness_from_info(info)
        n = max(int(self.steps[i]), 1)
        sq, ticks = info.get("tracking_sq_sum"), info.get("tracking_ticks")
        matched = math.sqrt(float(sq) / int(ticks)) if sq is not None and ticks else math.nan
        out = {"fitness": total, "tracking_error_rms": math.sqrt(self.sq[i] / n), "matched_rms": matched,
               "fall": float(fell),
               "unstable": float(bool(info.get("unstable", False))), "length": float(self.steps[i]),
               "sim_seconds": float(self.t[i])}
        out.update({f"fitness_{k}": v for k, v in comps.items()})
        self.sq[i] = 0.0
        self.steps[i] = 0
        self.t[i] = 0.0
        return out
