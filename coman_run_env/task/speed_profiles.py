"""Commanded-speed profiles: callables t [s] → v_ref [m/s], vectorised over numpy arrays.

Every profile accepts a float (returns a float) or a numpy array of times (returns an array of the same shape), has a
readable ``repr`` and an ``is_constant`` attribute (True when the command can never change; the fitness then uses the
original constant-command speed formula). Any other callable t → v_ref is accepted by the simulation as well.

* :func:`constant` — v_ref fixed.
* :func:`steps` — piecewise constant (a staircase).
* :func:`ramp` — v0, linear change between t0 and t1, then v1.
* :func:`piecewise_random` — seeded random holds and acceleration-limited ramps within [v_min, v_max].
* :func:`fig3_like` — a reconstruction of the operator command of the paper's Fig. 3
(docs/results.md#the-originals-published-results).
* :func:`shaped_reference` — not a command but the speed fed to the controller in its place: a lead on the command's
  slope and/or a speed cap (not in the paper; off unless asked for).

:func:`sample_profile` samples any of them (or any callable t → v) at the ticks of a run.

Bad arguments raise ``ValueError`` with a message naming the argument.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from ..control.reference import slope_lead
from ..validation import as_float


class TrackingRange(NamedTuple):
    """Speed range of the tracking experiment (docs/results.md#the-originals-published-results, Fig. 3) and its measured
    acceleration."""

    v_min: float = 1.25                 # lowest command of Fig. 3 [m/s]
    v_max: float = 1.70                 # highest command of Fig. 3 [m/s]
    acceleration: float = 0.145         # measured |acceleration| of the robot during speed changes [m/s²]


TRACKING_RANGE = TrackingRange()


class Fig3Operator(NamedTuple):
    """How the Fig. 3 operator moved the command (docs/results.md#the-originals-published-results;
    docs/controller.md#speed-laws)."""

    duration: float = 70.0              # experiment length [s]
    v_initial: float = 1.5              # command until the first move (≈ 1.3 s) [m/s]
    key_step: float = 0.00225           # command change per key event [m/s]
    key_period: float = 0.009           # time between key events while a key is held [s] (≈ 0.25 m/s²)


FIG3_OPERATOR = Fig3Operator()


@dataclass(frozen=True)
class _Move:
    """One operator move: from ``t_start`` [s], key events every key_period towards ``target`` [m/s]."""

    t_start: float
    target: float


# Reconstruction of the Fig. 3 command (interpretation of docs/results.md#the-originals-published-results): 1.5 until
# ~1.3 s; a rise to ≈ 1.6;
# above 1.65 m/s from ≈ 5.8 s to ≈ 7.0 s (peak 1.70); the lowest command 1.25 from ≈ 8.6 s to 18 s; mid-range 1.45;
# above 1.55 from ≈ 24.8 s to ≈ 30.2 s (≈ 1.60); mid-range 1.40 then 1.50; above 1.55 from ≈ 43.8 s to ≈ 48.4 s
# (≈ 1.62); mid-range 1.45, 1.35, and 1.50 until 70 s. Targets are approximate: each move is a whole number of key
# steps from the previous value, clamped to [1.25, 1.70].
_FIG3_MOVES: tuple[_Move, ...] = (
    _Move(1.3, 1.60),
    _Move(5.6, 1.70),
    _Move(6.8, 1.25),
    _Move(18.0, 1.45),
    _Move(24.4, 1.60),
    _Move(30.0, 1.40),
    _Move(36.0, 1.50),
    _Move(43.6, 1.62),
    _Move(48.0, 1.45),
    _Move(55.0, 1.35),
    _Move(62.0, 1.50),
)


def _check_speed(name: str, v: Any) -> float:
    f = as_float(name, v, "a number [m/s]")
    if not math.isfinite(f) or f < 0.0:
        raise ValueError(f"{name} must be a finite speed >= 0 m/s, got {v!r}")
    return f


def _check_time(name: str, t: Any) -> float:
    f = as_float(name, t, "a number [s]")
    if not math.isfinite(f):
        raise ValueError(f"{name} must be a finite time [s], got {t!r}")
    return f


def _fmt(seq: np.ndarray, limit: int = 8) -> str:
    items = [f"{v:g}" for v in seq[:limit]]
    if len(seq) > limit:
        items.append(f"... ({len(seq)} total)")
    return "[" + ", ".join(items) + "]"


def sample_profile(profile: Callable, t: np.ndarray) -> np.ndarray:
    """Sample a speed profile (any callable t [s] -> v [m/s], vectorised or not) at the times ``t``; finite check."""
    try:
        v = np.asarray(profile(t), dtype=np.float64)
        if v.shape != t.shape:
            v = np.broadcast_to(v, t.shape).astype(np.float64)
    except (TypeError, ValueError):
        v = np.array([float(profile(float(ti))) for ti in t], dtype=np.float64)
    if not np.all(np.isfinite(v)):
        raise ValueError("speed profile returned a non-finite target speed")
    return v


class SpeedProfile:
    """Base class: a command profile t [s] → v_ref [m/s]. Subclasses implement ``_eval(array) -> array``."""

    is_constant: bool = False

    def __call__(self, t: float | np.ndarray) -> float | np.ndarray:
        arr = np.asarray(t, dtype=np.float64)
        out = self._eval(arr)
        if arr.ndim == 0:
            return float(out)
        return out

    def _eval(self, t: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


class Constant(SpeedProfile):
    """v_ref(t) = v for all t."""

    def __init__(self, v: float) -> None:
        self.v = _check_speed("v", v)
        self.is_constant = True

    def _eval(self, t: np.ndarray) -> np.ndarray:
        return np.full(t.shape, self.v)

    def __repr__(self) -> str:
        return f"constant({self.v:g})"


class KnotProfile(SpeedProfile):
    """A profile through knots (times[i] [s], strictly increasing; values[i] [m/s], finite and ≥ 0); subclasses say
    how it runs between them (``_eval``) and name themselves in ``repr`` (``_repr_name``)."""

    _repr_name = "KnotProfile"

    def __init__(self, times: Sequence[float] | np.ndarray, values: Sequence[float] | np.ndarray) -> None:
        self.times, self.values = _check_knots(times, values)
        self.is_constant = bool(np.all(self.values == self.values[0]))

    def __repr__(self) -> str:
        return f"{self._repr_name}(times={_fmt(self.times)}, values={_fmt(self.values)})"


class Steps(KnotProfile):
    """Staircase: v(t) = values[i] for times[i] ≤ t < times[i+1]; values[0] before times[0]; values[-1] after."""

    _repr_name = "steps"

    def _eval(self, t: np.ndarray) -> np.ndarray:
        idx = np.searchsorted(self.times, t, side="right") - 1
        return self.values[np.clip(idx, 0, len(self.values) - 1)]


class PiecewiseLinear(KnotProfile):
    """Linear interpolation between knots (times[i], values[i]); constant before the first and after the last."""

    _repr_name = "PiecewiseLinear"

    def _eval(self, t: np.ndarray) -> np.ndarray:
        return np.interp(t, self.times, self.values)


def _check_knots(times: Any, values: Any) -> tuple[np.ndarray, np.ndarray]:
    try:
        t = np.asarray(times, dtype=np.float64).ravel()
        v = np.asarray(values, dtype=np.float64).ravel()
    except (TypeError, ValueError) as exc:
        raise ValueError(f"times and values must be sequences of numbers, got {times!r}, {values!r}") from exc
    if t.size == 0 or t.size != v.size:
        raise ValueError(f"times and values must be non-empty and of equal length, got {t.size} and {v.size}")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"times must be finite, got {times!r}")
    if not np.all(np.isfinite(v)) or np.any(v < 0):
        raise ValueError(f"values must be finite speeds >= 0 m/s, got {values!r}")
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"times must be strictly increasing, got {times!r}")
    t.setflags(write=False)
    v.setflags(write=False)
    return t, v


class _Ramp(PiecewiseLinear):
    def __init__(self, t0: float, t1: float, v0: float, v1: float) -> None:
        self.args = (t0, t1, v0, v1)
        super().__init__([t0, t1], [v0, v1])

    def __repr__(self) -> str:
        t0, t1, v0, v1 = self.args
        return f"ramp(t0={t0:g}, t1={t1:g}, v0={v0:g}, v1={v1:g})"


class _RandomProfile(PiecewiseLinear):
    def __init__(self, times: np.ndarray, values: np.ndarray, description: str) -> None:
        super().__init__(times, values)
        self._description = description

    def __repr__(self) -> str:
        return self._description


class _Fig3(Steps):
    def __repr__(self) -> str:
        return "fig3_like()"


# --- Factories ------------------------------------------------------------------------------------------------------
def constant(v: float) -> Constant:
    """Constant command v [m/s]."""
    return Constant(v)


def steps(times: Sequence[float] | np.ndarray, values: Sequence[float] | np.ndarray) -> Steps:
    """Piecewise-constant command: ``values[i]`` [m/s] from ``times[i]`` [s] (strictly increasing) to the next time;
    ``values[0]`` before ``times[0]``."""
    return Steps(times, values)


def ramp(t0: float, t1: float, v0: float, v1: float) -> PiecewiseLinear:
    """``v0`` until ``t0``, linear to ``v1`` at ``t1`` (t1 > t0, seconds), then ``v1`` [m/s]."""
    t0f, t1f = _check_time("t0", t0), _check_time("t1", t1)
    if not t1f > t0f:
        raise ValueError(f"ramp needs t1 > t0, got t0={t0!r}, t1={t1!r}")
    return _Ramp(t0f, t1f, _check_speed("v0", v0), _check_speed("v1", v1))


def piecewise_random(
    seed: int | np.random.Generator | np.random.SeedSequence,
    v_min: float = TRACKING_RANGE.v_min,
    v_max: float = TRACKING_RANGE.v_max,
    segment_duration: tuple[float, float] = (2.0, 6.0),
    duration: float = FIG3_OPERATOR.duration,
    max_acceleration: float = TRACKING_RANGE.acceleration,
    v_initial: float | None = None,
) -> PiecewiseLinear:
    """Seeded random command: holds of uniform random length in ``segment_duration`` [s], each followed by a ramp at
    ``max_acceleration`` [m/s²] to a new uniform random target in [v_min, v_max] [m/s], until ``duration`` [s]; constant
    afterwards. The first value is ``v_initial`` or uniform random. Reproducible: the same integer seed (or an equal
    SeedSequence) gives the same profile; a Generator is consumed (draws from it).
    """
    lo, hi = _check_speed("v_min", v_min), _check_speed("v_max", v_max)
    if not lo <= hi:
        raise ValueError(f"piecewise_random needs v_min <= v_max, got {v_min!r} > {v_max!r}")
    try:
        s_lo, s_hi = (float(x) for x in segment_duration)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"segment_duration must be a (min, max) pair of seconds, got {segment_duration!r}") from exc
    if not (math.isfinite(s_lo) and math.isfinite(s_hi) and 0.0 < s_lo <= s_hi):
        raise ValueError(f"segment_duration must satisfy 0 < min <= max (seconds), got {segment_duration!r}")
    dur = _check_time("duration", duration)
    if dur <= 0:
        raise ValueError(f"duration must be > 0 s, got {duration!r}")
    acc = float(max_acceleration)
    if not (math.isfinite(acc) and acc > 0):
        raise ValueError(f"max_acceleration must be a finite number > 0 m/s², got {max_acceleration!r}")
    if v_initial is not None:
        v0 = _check_speed("v_initial", v_initial)
        if not lo <= v0 <= hi:
            raise ValueError(f"v_initial must lie in [v_min, v_max] = [{lo}, {hi}], got {v_initial!r}")

    if isinstance(seed, np.random.Generator):
        rng, seed_txt = seed, "<Generator>"
    elif isinstance(seed, (int, np.integer, np.random.SeedSequence)) and not isinstance(seed, bool):
        rng, seed_txt = np.random.default_rng(seed), repr(seed)
    else:
        raise ValueError(f"seed must be an int, a numpy SeedSequence or a numpy Generator, got {seed!r}")

    v = float(v_initial) if v_initial is not None else float(rng.uniform(lo, hi))
    times, values = [0.0], [v]
    t = 0.0
    while t < dur:
        t += float(rng.uniform(s_lo, s_hi))
        target = float(rng.uniform(lo, hi))
        t_ramp = abs(target - v) / acc
        if t_ramp <= 1e-9:
            continue
        times += [t, t + t_ramp]
        values += [v, target]
        t += t_ramp
        v = target
    desc = (
        f"piecewise_random(seed={seed_txt}, v_min={lo:g}, v_max={hi:g}, segment_duration=({s_lo:g}, {s_hi:g}), "
        f"duration={dur:g}, max_acceleration={acc:g}, v_initial={v_initial!r})"
    )
    return _RandomProfile(np.array(times), np.array(values), desc)


def fig3_like() -> Steps:
    """A reconstruction of the 70 s operator command of the paper's Fig. 3
    (docs/results.md#the-originals-published-results).

    1.5 m/s until 1.3 s, then operator moves made of 0.00225 m/s key steps every 9 ms (≈ 0.25 m/s²), clamped to
    [1.25, 1.70]: above 1.65 around 6–7 s, 1.25 from ≈ 8.6 to 18 s, above 1.55 at ≈ 25–30 s and ≈ 44–48 s, mid-range
    (1.35–1.50) otherwise. The published command files are not in the reference pack; the timing of each move is my
    reading of the figure's description (see ``_FIG3_MOVES``).
    """
    op, rng_ = FIG3_OPERATOR, TRACKING_RANGE
    v = op.v_initial
    times, values = [0.0], [v]
    for move in _FIG3_MOVES:
        n = int(round(abs(move.target - v) / op.key_step))
        direction = 1.0 if move.target > v else -1.0
        for k in range(n):
            v_new = min(rng_.v_max, max(rng_.v_min, v + direction * op.key_step))
            if v_new == v:
                break
            v = v_new
            times.append(move.t_start + k * op.key_period)
            values.append(v)
    return _Fig3(times, values)


class ReferenceShaping(NamedTuple):
    """Defaults of :func:`shaped_reference` (my choices; measured in the README's tracking section)."""

    slope_window: float = 0.25          # backward-difference span of the command slope estimate [s]


REFERENCE_SHAPING = ReferenceShaping()


class ShapedReference(SpeedProfile):
    """v_ref(t) = clip(c(t) + T·(c(t) − c(t − h))/h, v_min, v_max) for a command c; see :func:`shaped_reference`."""

    def __init__(self, command: Any, lead: float, slope_window: float, v_min: float | None,
                 v_max: float | None) -> None:
        if not callable(command):
            raise ValueError(f"command must be a speed profile (a callable t -> v), got {command!r}")
        self.command = command
        self.lead = _check_time("lead", lead)
        if self.lead < 0:
            raise ValueError(f"lead must be >= 0 s, got {lead!r}")
        self.slope_window = _check_time("slope_window", slope_window)
        if not self.slope_window > 0:
            raise ValueError(f"slope_window must be > 0 s, got {slope_window!r}")
        self.v_min = None if v_min is None else _check_speed("v_min", v_min)
        self.v_max = None if v_max is None else _check_speed("v_max", v_max)
        if self.v_min is not None and self.v_max is not None and not self.v_min <= self.v_max:
            raise ValueError(f"shaped_reference needs v_min <= v_max, got {v_min!r} > {v_max!r}")
        self.is_constant = bool(getattr(command, "is_constant", False))

    def _eval(self, t: np.ndarray) -> np.ndarray:
        c = np.broadcast_to(np.asarray(self.command(t), dtype=np.float64), t.shape).astype(np.float64)
        if self.lead > 0.0:
            c_past = np.asarray(self.command(t - self.slope_window), dtype=np.float64)
            c = c + slope_lead(c, c_past, self.lead, self.slope_window)
        if self.v_min is not None or self.v_max is not None:
            c = np.clip(c, -np.inf if self.v_min is None else self.v_min, np.inf if self.v_max is None else self.v_max)
        return c

    def __repr__(self) -> str:
        return (f"shaped_reference({self.command!r}, lead={self.lead:g}, slope_window={self.slope_window:g}, "
                f"v_min={self.v_min!r}, v_max={self.v_max!r})")


def shaped_reference(command: Any, lead: float = 0.0, slope_window: float = REFERENCE_SHAPING.slope_window,
                     v_min: float | None = None, v_max: float | None = None) -> ShapedReference:
    """The reference fed to the controller in place of the operator's command: a lead on its slope and/or bounds.

    The speed laws set the gait parameters of a speed at once, but the body needs about a second to reach that speed:
    the 1 s mean of the running speed trails a ramp of the command by ≈ 1.25 s; and the fall hazard rises steeply
    with speed above about 1.6 m/s (README, "What limits survival above 1.5 m/s"). This shaper offers a remedy for
    each, a lead and a cap:

        v_ref(t) = clip(c(t) + lead · (c(t) − c(t − h)) / h, v_min, v_max),   h = ``slope_window``.

    It is causal: v_ref(t) uses the command at t and at t − h only, as an operator's input would allow. The lead is
    the controller's ``command_lead`` reference stage (``control.reference.slope_lead``, the same function) applied
    offline, to a command known as a function of time; the stage applies it online, to any command. With
    ``lead = 0`` and no bounds it is the command itself; a constant command within the bounds passes unchanged, and a
    lead acts only while the command has changed within the last h. Not in the paper: the paper's controller gets the
    command (the default of ``simulate``, the env and every eval script).

    Args:
        command: the operator's command, a speed profile t [s] → c [m/s] (any callable).
        lead: T [s] (≥ 0), the gain on the command's slope; 0 = no lead.
        slope_window: h [s] (> 0); a longer span turns the reference's jump at the start of a ramp into a ramp over h.
        v_min, v_max: bounds of v_ref [m/s], ``None`` = unbounded. ``v_max`` caps the speed the laws are asked for
            (a speed limit: the robot then runs at the cap's speed when the command is above it).
    """
    return ShapedReference(command, lead, slope_window, v_min, v_max)


def parse_speeds(text: str) -> tuple[float, ...]:
    """``"1.3:1.7:0.05"`` (inclusive range), ``"1.3,1.5"`` (list) or ``"1.5"`` → speeds [m/s].

    Raises ValueError for malformed text, an empty result, or speeds that are not positive and finite.
    """
    text = text.strip()
    if not text:
        raise ValueError("empty speed list")
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ValueError(f"speed range must be START:STOP:STEP, got {text!r}")
        start, stop, step = (float(p) for p in parts)
        if not (math.isfinite(start) and math.isfinite(stop) and math.isfinite(step)) or step <= 0 or stop < start:
            raise ValueError(f"speed range needs finite START <= STOP and STEP > 0, got {text!r}")
        n = math.floor((stop - start) / step + 1e-9) + 1
        speeds = tuple(round(start + i * step, 10) for i in range(max(n, 0)))
    else:
        speeds = tuple(float(p) for p in text.split(",") if p.strip())
    if not speeds:
        raise ValueError(f"speed list {text!r} is empty")
    bad = [v for v in speeds if not (math.isfinite(v) and v > 0)]
    if bad:
        raise ValueError(f"speeds must be positive and finite, got {bad}")
    return speeds


# --- Recorded commands -----------------------------------------------------------------------------------------------
RECORDED_COLUMNS = ("time_s", "command_mps")
"""Header of a recorded command trace (CSV): the time [s] from which a value holds, and the value [m/s]."""


class Recorded(Steps):
    """A command trace read back from a CSV file (see :func:`recorded`)."""

    def __init__(self, path: str, times: np.ndarray, values: np.ndarray) -> None:
        super().__init__(times, values)
        self.path = path

    def __repr__(self) -> str:
        return f"recorded({self.path!r})"


def recorded(path: Any) -> Recorded:
    """The command of a recorded trace, e.g. one written by ``python -m eval.play``, as a profile.

    The CSV has the header ``time_s,command_mps`` and one row per change: the value holds from its time on
    (``steps`` semantics: v(t) = values[i] for times[i] ≤ t < times[i+1], the first value before the first time).
    Values are read exactly as written (Python's float repr round-trips), so a trace whose times are the 1 ms tick
    times (k + 1)·1e-3 s at which each value first applied replays the recorded run bit for bit under the same seed:
    ``simulate(params, recorded(path), duration=..., seed=...)``.

    Raises ``ValueError`` (naming the file and line) for a missing or wrong header, an empty trace, a malformed
    number, times that do not strictly increase, or speeds that are negative or not finite.
    """
    import csv
    from pathlib import Path

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"cannot read recorded command {str(p)!r}: {exc}") from exc
    rows = [r for r in csv.reader(text.splitlines()) if r and any(c.strip() for c in r)]
    if not rows or tuple(c.strip() for c in rows[0]) != RECORDED_COLUMNS:
        raise ValueError(f"{p}: expected the header {','.join(RECORDED_COLUMNS)!r} on line 1")
    if len(rows) < 2:
        raise ValueError(f"{p}: no command rows after the header")
    times, values = [], []
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != 2:
            raise ValueError(f"{p}, row {i}: expected 2 columns (time_s, command_mps), got {row!r}")
        try:
            times.append(float(row[0]))
            values.append(float(row[1]))
        except ValueError as exc:
            raise ValueError(f"{p}, row {i}: not a number in {row!r}") from exc
    try:
        return Recorded(str(path), np.array(times), np.array(values))
    except ValueError as exc:
        raise ValueError(f"{p}: {exc}") from exc
