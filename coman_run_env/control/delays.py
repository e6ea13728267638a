"""Neural (sensory) delay lines (docs/controller.md#sensory-delays).

Each delayed signal has a ring buffer of N samples, sampled once per 1 ms tick. The value read is the oldest stored
sample whose time stamp is ≥ t − δ; with N samples spaced by 1 ms this is the sample written N − 1 ticks ago, so the
effective lag of a signal sampled at the current tick is (N − 1) ms = 9 / 4 / 2 ms for the L / M / S classes. Muscle-
internal signals (l_ce, F_m) are sampled from the muscle state of the previous tick, so their effective lag is one tick
more: 10 / 5 / 3 ms. Buffers start filled with zeros (the value read before the buffer has filled is 0).

The controller keeps every buffer in its flat state array; :func:`delay_line` writes one sample and returns the
delayed value in one call.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from coman_run_env.compiled import kernel

__all__ = ["DelayClass", "DELAY_L", "DELAY_M", "DELAY_S", "DELAY_CLASSES", "L_SIGNALS", "M_SIGNALS", "S_SIGNALS",
           "effective_lag_ticks", "delay_line", "DelayBank"]


class DelayClass(NamedTuple):
    """One delay class (docs/controller.md#sensory-delays; controller_params.json ``delays``)."""

    name: str
    nominal_s: float      # nominal delay δ [s] (half of Geyer & Herr's 20/10/5 ms)
    buffer_len: int       # ring-buffer length N [samples]


DELAY_L = DelayClass("L", 0.010, 10)
DELAY_M = DelayClass("M", 0.005, 5)
DELAY_S = DelayClass("S", 0.0025, 3)
DELAY_CLASSES: tuple[DelayClass, ...] = (DELAY_L, DELAY_M, DELAY_S)

# Signal assignment (docs/controller.md#sensory-delays), in the order the controller stores them ("r"/"l" = leg side).
L_SIGNALS: tuple[str, ...] = ("lce_TA_r", "lce_TA_l", "F_SOL_r", "F_SOL_l", "F_GAS_r", "F_GAS_l")
M_SIGNALS: tuple[str, ...] = ("q_knee_r", "q_knee_l", "dq_knee_r", "dq_knee_l", "F_VAS_r", "F_VAS_l")
S_SIGNALS: tuple[str, ...] = ("q_hip_r", "q_hip_l", "dq_hip_r", "dq_hip_l", "torso_pitch", "torso_rate",
                              "F_HAM_r", "F_HAM_l", "F_GLU_r", "F_GLU_l")


def effective_lag_ticks(cls: DelayClass, dt: float = 1e-3, from_previous_tick: bool = False) -> int:
    """Effective lag in ticks: the oldest of N samples with stamp ≥ t − δ, i.e. min(N − 1, ⌊δ/dt⌋), +1 for signals
    sampled from the previous tick (muscle-internal states)."""
    lag = min(cls.buffer_len - 1, int(math.floor(cls.nominal_s / dt + 1e-9)))
    return lag + (1 if from_previous_tick else 0)


@kernel
def delay_line(buf: np.ndarray, base: int, n: int, head: int, x: float) -> float:
    """Write sample ``x`` into the ring buffer buf[base:base + n] at slot ``head`` (= tick index mod n) and return the
    oldest stored sample (written n − 1 ticks ago, 0 before the buffer has filled)."""
    buf[base + head] = x
    nxt = head + 1
    if nxt == n:
        nxt = 0
    return buf[base + nxt]


class DelayBank:
    """Python convenience wrapper: ``n_signals`` delay lines of one class (for tests and debugging)."""

    def __init__(self, cls: DelayClass, n_signals: int = 1) -> None:
        self.cls = cls
        self.n_signals = n_signals
        self.buf = np.zeros(cls.buffer_len * n_signals)
        self.tick = 0

    def step(self, x: np.ndarray | float) -> np.ndarray:
        """Push one sample per signal and return the delayed values."""
        x = np.broadcast_to(np.asarray(x, dtype=np.float64), (self.n_signals,))
        n = self.cls.buffer_len
        head = self.tick % n
        out = np.array([delay_line(self.buf, s * n, n, head, float(x[s])) for s in range(self.n_signals)])
        self.tick += 1
        return out
