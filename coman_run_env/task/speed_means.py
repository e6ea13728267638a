"""Mean forward speeds over a time window, from sampled traces: the one rule for each kind of window.

All speeds in m/s, times in s, positions (waist x, + forward) in m. Three measures, each computed in one place:

* :func:`trailing_mean_speed`: the trailing mean over the last ``lag`` samples of a position trace,
  (x[i] − x[i − lag]) / (t[i] − t[i − lag]); the ``v_mean_1s`` column of a simulation trace (lag = 1 s / 10 ms).
* :func:`mean_speed_between`: (x(t1) − x(t0)) / (t1 − t0) with x linearly interpolated; the centred means of the
  transient protocol.
* :func:`trailing_mean_of_samples`: the trailing mean of a sampled *speed* over ``window`` seconds (trapezoidal
  integral / window), for records that hold speeds but no positions (e.g. an env's per-step ``x_velocity``).

The fitness keeps its own 1 s running mean inside the compiled tick loop
(:func:`coman_run_env.task.fitness_accumulators.running_mean_speed`): a ring buffer of the 1 ms waist x divided by
the ring's span in ticks, the same measure at the tick rate.
"""

from __future__ import annotations

import numpy as np


def trailing_mean_speed(t: np.ndarray, x: np.ndarray, lag: int) -> np.ndarray:
    """Per sample i, the mean speed over the last ``lag`` (≥ 1) samples, (x[i] − x[i − lag]) / (t[i] − t[i − lag]);
    NaN for the first ``lag`` samples. ``t`` [s] and ``x`` [m] are equal-length 1-D arrays."""
    if lag < 1:
        raise ValueError(f"lag must be at least one sample, got {lag!r}")
    t, x = np.asarray(t, dtype=np.float64), np.asarray(x, dtype=np.float64)
    v = np.full_like(x, np.nan)
    if len(x) > lag:
        v[lag:] = (x[lag:] - x[:-lag]) / (t[lag:] - t[:-lag])
    return v


def mean_speed_between(t: np.ndarray, x: np.ndarray, t0: float, t1: float) -> float:
    """(x(t1) − x(t0)) / (t1 − t0) [m/s] with x [m] linearly interpolated in the sampled trace (t [s] increasing);
    ``t0 < t1`` must lie within the trace (the caller checks coverage)."""
    return float((np.interp(t1, t, x) - np.interp(t0, t, x)) / (t1 - t0))


def trailing_mean_of_samples(t: np.ndarray, v: np.ndarray, window: float) -> np.ndarray:
    """Trailing mean of the sampled speed ``v`` [m/s] over ``window`` seconds at every sample (NaN until a full
    window exists): the trapezoidal integral of v over [t − window, t] divided by ``window``, for uniformly or
    non-uniformly sampled t [s]."""
    t = np.asarray(t, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    out = np.full_like(v, np.nan)
    if len(t) < 2:
        return out
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    start = t - window
    ok = start >= t[0] - 1e-12
    out[ok] = (cum[ok] - np.interp(start[ok], t, cum)) / window
    return out
