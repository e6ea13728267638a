"""Live runs steered from the keyboard (``python -m eval.play``): key handling, command recording, pacing, summary.

Everything here is free of any window or OpenGL code, so it is tested directly; ``eval.play`` adds the viewer.

* :class:`LiveCommand` — the operator's command and run switches, changed by key codes (GLFW codes, which the
  MuJoCo viewer's ``key_callback`` passes on; :data:`KEY_MAP` lists them).
* :class:`CommandRecorder` — writes the command trace as a CSV (``speed_profiles.recorded`` reads it back).
* :class:`LiveRun` — a :class:`~coman_run_env.simulation.Simulation` advanced in whole 1 ms ticks under the live
  command; a command change applies from the next tick and is recorded at that tick's time, (k + 1)·1 ms, exactly
  where ``Simulation.advance_profile`` samples a profile, so ``simulate(params, recorded(csv), seed=...)`` replays
  the run bit for bit.
* :class:`RealTimeClock` — how many ticks should have run by a wall-clock time, at a speed-up factor.
"""

from __future__ import annotations

import enum
import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from .simulation import TICK, Simulation
from .task.speed_profiles import FIG3_OPERATOR, RECORDED_COLUMNS, TRACKING_RANGE
from .task.stress import tracking_rms

__all__ = ["KEY_MAP", "KeyAction", "LiveCommand", "CommandRecorder", "LiveRun", "RealTimeClock", "strike_count",
           "trace_digest", "COARSE_STEP"]

# GLFW key codes (glfw.KEY_*; the MuJoCo viewer's key_callback receives these).
KEY_SPACE = 32
KEY_N = 78
KEY_P = 80
KEY_R = 82
KEY_BACKSPACE = 259
KEY_DOWN = 264
KEY_UP = 265
KEY_PAGE_UP = 266
KEY_PAGE_DOWN = 267
KEY_HOME = 268

COARSE_STEP = 0.05
"""Command change per PageUp / PageDown event [m/s]."""


class KeyAction(enum.Enum):
    """What a key event did."""

    NONE = "none"            # not a key of the map
    COMMAND = "command"      # the command changed (or was asked to and stayed at a bound)
    PAUSE = "pause"          # pause toggled
    RESET = "reset"          # restart the run
    NOISE = "noise"          # torque noise toggled (the run restarts with the new setting)


KEY_MAP: dict[int, str] = {
    KEY_UP: "command + 0.00225 m/s (one key event of the paper's operator)",
    KEY_DOWN: "command − 0.00225 m/s",
    KEY_PAGE_UP: "command + 0.05 m/s",
    KEY_PAGE_DOWN: "command − 0.05 m/s",
    KEY_HOME: "command back to its initial value",
    KEY_SPACE: "pause / resume",
    KEY_P: "pause / resume",
    KEY_R: "reset: a new run (next seed) at the initial command",
    KEY_BACKSPACE: "reset",
    KEY_N: "toggle the ±0.4 N·m torque noise (restarts the run with the new setting)",
}
"""Key code → what it does (the help text of ``eval.play``)."""


@dataclass
class LiveCommand:
    """The operator's command [m/s] and the run switches; :meth:`press` applies one key event.

    The command moves by ``fine_step`` (Up/Down) or ``coarse_step`` (PageUp/PageDown) per event and is clamped to
    [v_min, v_max]; it is rounded to 1e-9 m/s so that repeated steps do not accumulate floating-point drift.
    """

    v_initial: float = FIG3_OPERATOR.v_initial
    v_min: float = TRACKING_RANGE.v_min
    v_max: float = TRACKING_RANGE.v_max
    fine_step: float = FIG3_OPERATOR.key_step
    coarse_step: float = COARSE_STEP
    torque_noise: bool = True
    paused: bool = False
    v: float = field(default=math.nan)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.v_min) and math.isfinite(self.v_max) and 0.0 <= self.v_min <= self.v_max):
            raise ValueError(f"need finite 0 <= v_min <= v_max [m/s], got {self.v_min!r}, {self.v_max!r}")
        if not self.v_min <= self.v_initial <= self.v_max:
            raise ValueError(f"v_initial {self.v_initial!r} m/s is outside [{self.v_min}, {self.v_max}]")
        if not (self.fine_step > 0 and self.coarse_step > 0):
            raise ValueError(f"key steps must be > 0 m/s, got {self.fine_step!r}, {self.coarse_step!r}")
        if math.isnan(self.v):
            self.v = float(self.v_initial)

    def _move(self, dv: float) -> KeyAction:
        self.v = round(min(self.v_max, max(self.v_min, self.v + dv)), 9)
        return KeyAction.COMMAND

    def press(self, key: int) -> KeyAction:
        """Apply the key event ``key`` (a GLFW key code) and say what it did."""
        moves = {KEY_UP: self.fine_step, KEY_DOWN: -self.fine_step, KEY_PAGE_UP: self.coarse_step,
                 KEY_PAGE_DOWN: -self.coarse_step}
        if key in moves:
            return self._move(moves[key])
        if key == KEY_HOME:
            self.v = float(self.v_initial)
            return KeyAction.COMMAND
        if key in (KEY_SPACE, KEY_P):
            self.paused = not self.paused
            return KeyAction.PAUSE
        if key in (KEY_R, KEY_BACKSPACE):
            self.reset()
            return KeyAction.RESET
        if key == KEY_N:
            self.torque_noise = not self.torque_noise
            self.reset()
            return KeyAction.NOISE
        return KeyAction.NONE

    def reset(self) -> None:
        """Back to the initial command, running (the torque-noise switch is kept)."""
        self.v = float(self.v_initial)
        self.paused = False


class CommandRecorder:
    """Writes a command trace as CSV (header ``time_s,command_mps``, one row per change), flushed row by row so
    that a crash loses nothing; ``path=None`` keeps the rows in memory only."""

    def __init__(self, path: str | Path | None) -> None:
        self.path = None if path is None else Path(path)
        self.times: list[float] = []
        self.values: list[float] = []
        self._fh: TextIO | None = None
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = open(self.path, "w", encoding="utf-8", newline="")  # noqa: SIM115 - closed in close()
            self._fh.write(",".join(RECORDED_COLUMNS) + "\n")
            self._fh.flush()

    def record(self, t: float, v: float) -> None:
        """The command is ``v`` [m/s] from time ``t`` [s] on (times must increase; an unchanged value is skipped)."""
        if self.values and self.values[-1] == v:
            return
        if self.times and not t > self.times[-1]:
            raise ValueError(f"recorded times must increase: {t!r} after {self.times[-1]!r}")
        self.times.append(float(t))
        self.values.append(float(v))
        if self._fh is not None:
            self._fh.write(f"{float(t)!r},{float(v)!r}\n")
            self._fh.flush()

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


class LiveRun:
    """One live run: ``sim`` advanced tick by tick under the command set with :meth:`set_command`, recorded.

    The first row of the record is (0, initial command). A change is applied from the next tick, k + 1, and
    recorded when that tick runs, at its time (k + 1)·TICK computed as ``Simulation.advance_profile`` computes it;
    several changes between two ticks record only the last, the one the tick uses.
    """

    def __init__(self, sim: Simulation, command: float, recorder: CommandRecorder) -> None:
        self.sim = sim
        self.recorder = recorder
        self.command = float(command)
        recorder.record(0.0, self.command)

    @property
    def done(self) -> bool:
        """The run ended: a stop condition or the horizon."""
        return self.sim.done or self.ticks_left == 0

    @property
    def ticks_left(self) -> int:
        return max(0, int(round(self.sim.duration / TICK)) - self.sim.ticks)

    def set_command(self, v: float) -> None:
        """The command from the next tick on [m/s]."""
        self.command = float(v)

    def advance(self, n_ticks: int) -> int:
        """Run up to ``n_ticks`` ticks (not past the horizon); returns the ticks run."""
        n = min(int(n_ticks), self.ticks_left)
        if n <= 0 or self.sim.done:
            return 0
        before = self.sim.ticks
        self.recorder.record((before + 1) * TICK, self.command)
        self.sim.advance(self.command, n)
        return self.sim.ticks - before

    def summary(self, **extra: Any) -> dict[str, Any]:
        """Survival, tracking RMS (``task.stress.tracking_rms``), fitness and the trace digest of the run so far."""
        sim = self.sim
        self.recorder.close()
        return run_summary(sim, command_csv=None if self.recorder.path is None else str(self.recorder.path),
                           n_changes=len(self.recorder.times) - 1, **extra)


def run_summary(sim: Simulation, **extra: Any) -> dict[str, Any]:
    """What a live run's summary JSON holds: the run's end, tracking RMS, fitness, strikes and trace digest."""
    tr = sim.trace()
    res = sim.result()
    rms = tracking_rms(tr["t"], tr["v_mean_1s"], tr["v_cmd"])
    return {
        "t_end": res.t_end, "duration": sim.duration, "fell": res.fell, "status": res.status,
        "survival": float(res.t_end / sim.duration) if res.fell else 1.0,
        "tracking_rms": None if math.isnan(rms) else rms,
        "fitness": float(res.fitness.total), "fitness_components": dict(res.fitness.components),
        "strikes": strike_count(tr), "seed": sim.seed, "fidelity": sim.fidelity, "torque_noise": sim.torque_noise,
        "trace_sha256": trace_digest(tr), **extra,
    }


def strike_count(trace: dict[str, np.ndarray]) -> int:
    """Foot strikes in a trace (rising edges of ``strike_r`` and ``strike_l``, both feet)."""
    n = 0
    for key in ("strike_r", "strike_l"):
        f = np.asarray(trace[key]) > 0.5
        n += int(np.count_nonzero(f[1:] & ~f[:-1])) + int(bool(f.size and f[0]))
    return n


def trace_digest(trace: dict[str, np.ndarray]) -> str:
    """SHA-256 of a trace's arrays (keys sorted, float64 bytes): equal digests = bit-identical trajectories."""
    h = hashlib.sha256()
    for key in sorted(trace):
        h.update(key.encode())
        h.update(np.ascontiguousarray(trace[key], dtype=np.float64).tobytes())
    return h.hexdigest()


class RealTimeClock:
    """Ticks due by a wall-clock time: ``speed_up`` simulated seconds per wall second from an anchor.

    When the simulation falls behind by more than ``max_lag`` simulated seconds (a slow frame, a stall), the clock
    re-anchors instead of racing to catch up, and counts it in ``resyncs``.
    """

    def __init__(self, speed_up: float = 1.0, max_lag: float = 0.1) -> None:
        if not (math.isfinite(speed_up) and speed_up > 0):
            raise ValueError(f"speed_up must be a positive number, got {speed_up!r}")
        self.speed_up = float(speed_up)
        self.max_lag = float(max_lag)
        self.resyncs = 0
        self._wall0 = 0.0
        self._tick0 = 0

    def anchor(self, wall: float, ticks: int) -> None:
        """Tick count ``ticks`` is due at wall time ``wall`` [s] (start, resume after a pause, reset)."""
        self._wall0, self._tick0 = float(wall), int(ticks)

    def due(self, wall: float, ticks: int) -> int:
        """Ticks to run now so that the run is on time at wall time ``wall``, given ``ticks`` done (≥ 0)."""
        target = self._tick0 + int(math.floor((wall - self._wall0) * self.speed_up / TICK + 1e-9))
        behind = target - ticks
        if behind * TICK > self.max_lag:
            self.resyncs += 1
            n = int(round(self.max_lag / TICK))
            self.anchor(wall, ticks + n)
            return n
        return max(0, behind)
