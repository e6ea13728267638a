"""The task's command over one episode of ``ComanRun-v0``: what it is now, at the next tick, when it last changed,
its slope and its preview, and how one control interval samples it.

The command is the task's speed profile (t [s] → v [m/s]) sampled at the 1 ms controller ticks t = k·1 ms. The
environment reads it through one :class:`EpisodeCommand` per episode, so that the observation's task blocks and the
info keys ``commanded_speed`` / ``tracking_error`` come from one bookkeeping.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from . import layout as L
from .observation import COMMAND_SLOPE_WINDOW, PREVIEW_TIMES, TaskSignals
from .simulation import TICK, SimState, Simulation
from .task import speed_profiles as sp
from .task.speed_profiles import sample_profile

__all__ = ["EpisodeCommand"]


class EpisodeCommand:
    """The command of one episode.

    Attributes:
        profile: the speed profile (t [s] → v [m/s]).
        now: the command at the last tick run [m/s].
        next: the command at the next tick [m/s] (the observation's ``commanded_speed``).
        t_change: time of the tick of the last change of the command [s] (0 at reset).
    """

    def __init__(self, profile: Callable, ticks_per_step: int) -> None:
        self.profile = profile
        self._arange = np.arange(ticks_per_step + 1, dtype=np.int64)
        self.reset()

    def reset(self) -> None:
        """Back to t = 0: the command at the first two ticks' times (0 and 1 ms)."""
        v = sample_profile(self.profile, np.array([0.0, TICK]))
        self.now, self.next = float(v[0]), float(v[1])
        self.t_change = 0.0

    def run_interval(self, sim: Simulation, n: int, v_ref: float | None) -> SimState:
        """Advance ``sim`` by ``n`` ticks: the controller gets ``v_ref`` [m/s] held for the interval or, with
        ``None``, the command at every tick; the fitness scores the command. Updates ``now``, ``next`` and
        ``t_change``."""
        ticks_before = sim.ticks
        if n <= 0:                                          # the start-up reached the horizon: nothing to run
            return sim.advance(self.next, 0)
        profile = self.profile
        constant = type(profile) is sp.Constant
        if constant:                                        # the command is one number: no sampling needed
            v_cmd = v_next = v_now = profile.v
        else:                                               # ... and the next interval's first tick
            v = sample_profile(profile, (ticks_before + 1 + self._arange[: n + 1]) * TICK)
            v_cmd, v_next = v[:n], float(v[n])
        state = sim.advance(v_cmd if v_ref is None else v_ref, n, v_cmd)
        if not constant:
            ran = max(state.ticks - ticks_before, 1)                       # < n after a stop
            v_now = float(v_cmd[ran - 1])                                  # last tick run
            changed = np.flatnonzero(np.diff(np.concatenate([[self.next], v[: ran + 1]])) != 0.0)
            if changed.size:                                               # tick of the last change, up to the next
                self.t_change = (ticks_before + 1 + int(changed[-1])) * TICK
        self.now, self.next = v_now, v_next
        return state

    def signals(self, sim: Simulation, last_action: np.ndarray, preview: bool) -> TaskSignals:
        """The values of the observation's task blocks now (before the second tick the 1 s means are the waist speed
        and the command themselves); ``preview`` adds the command at the ``PREVIEW_TIMES`` ahead."""
        t_next = sim.ticks * TICK + TICK                    # time of the next tick, where commanded_speed is read
        mean_v, mean_c = sim.running_mean_speed(), sim.running_mean_command()
        if not math.isfinite(mean_c):
            mean_v, mean_c = float(sim.sensors[L.S_WAIST_VX]), self.next
        profile = self.profile
        ahead = None
        if type(profile) is sp.Constant:
            slope = 0.0
            if preview:
                ahead = np.full(len(PREVIEW_TIMES), profile.v)
        else:
            h = min(COMMAND_SLOPE_WINDOW, t_next)
            past = float(sample_profile(profile, np.array([t_next - h]))[0])
            slope = (self.next - past) / COMMAND_SLOPE_WINDOW
            if preview:
                ahead = sample_profile(profile, t_next + np.array(PREVIEW_TIMES))
        return TaskSignals(mean_speed=mean_v, mean_command=mean_c, command_slope=slope,
                           time_since_change=t_next - self.t_change, speed_estimate=sim.speed_estimate,
                           last_action=last_action, preview=ahead)
