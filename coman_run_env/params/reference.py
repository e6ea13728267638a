"""The reference pipeline's stages as data: what each stage is, its fields, their units and their bounds.

Not in the paper: the paper's controller feeds the operator's command straight to the speed laws. A parameter set may
list stages that shape that command on its way (JSON key ``"reference"``, a list applied in order)::

    "reference": [{"stage": "command_lead", "time": 0.4, "window": 0.4, "gap": 0.0},
                  {"stage": "lead_limit", "max_lead": 0.05},
                  {"stage": "tau_feedback", "gain": 1.75}]

A stage acts either on the reference (``ACTS_ON = "reference"``: before the speed laws, from the first tick) or on
the CPG time constant τ (``"tau"``: after the laws, from the 6th strike on, never while the env's
``action_mode="params"`` overrides the laws). Reference stages come first in the list. Both kinds may read the
controller's speed estimate v̂: the waist's forward speed low-passed with time constant
``SPEED.speed_estimate_tau`` (0.5 s), v̂ = v_x at the first tick, updated with this tick's v_x before any stage runs
(the previous tick's v̂ is also at hand). Each stage is compiled into the controller by ``control.reference``, which
holds its step function.

Adding a stage: a frozen dataclass here (validated fields, docstring with units and sign conventions) registered in
:data:`STAGES`, and its block builder and step function in ``control.reference``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any, ClassVar

__all__ = ["CommandLead", "LeadLimit", "TauFeedback", "Stage", "STAGES", "parse_reference", "reference_to_json"]


def _number(stage: str, name: str, v: Any, lo: float, hi: float, unit: str, *, lo_open: bool = False) -> float:
    """``v`` as a float in [lo, hi] (or (lo, hi] with ``lo_open``), else ValueError naming the stage's field."""
    ok = not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)
    if ok:
        v = float(v)
        ok = (lo < v if lo_open else lo <= v) and v <= hi
    if not ok:
        interval = f"{'(' if lo_open else '['}{lo}, {hi}]"
        raise ValueError(f"reference stage {stage!r}: {name} must be a number [{unit}] in {interval}, got {v!r}")
    return v


@dataclass(frozen=True)
class CommandLead:
    """A lead on the command's slope: the reference becomes c(t) + ℓ, ℓ = T·(c(t) − c(t − h))/h.

    c is the command this tick, c(t − h) the command h earlier (the first command before that). A constant command
    passes unchanged; a ramp is led by T times its slope, as :func:`~coman_run_env.task.speed_profiles.
    shaped_reference` does offline (the same function computes ℓ).

    Attributes:
        time: T [s], in (0, 5].
        window: h [s], in [0.001, 2], rounded to whole 1 ms ticks (at least one).
        gap: g [m/s] in [0, 1], or None (no bound): from the second tick ℓ is cut by the body's shortfall
            s = c − v̂ (v̂ of the previous tick) to at most max(s + g, 0) when positive and at least min(s − g, 0)
            when negative. With g = 0 the lead acts only while the body still trails the command, so it fades as the
            body arrives instead of overshooting the command's end.
    """

    time: float
    window: float = 0.25
    gap: float | None = None

    STAGE: ClassVar[str] = "command_lead"
    ACTS_ON: ClassVar[str] = "reference"

    def __post_init__(self) -> None:
        object.__setattr__(self, "time", _number(self.STAGE, "time", self.time, 0.0, 5.0, "s", lo_open=True))
        object.__setattr__(self, "window", _number(self.STAGE, "window", self.window, 0.001, 2.0, "s"))
        if self.gap is not None:
            object.__setattr__(self, "gap", _number(self.STAGE, "gap", self.gap, 0.0, 1.0, "m/s"))


@dataclass(frozen=True)
class LeadLimit:
    """A bound on how far the reference may lead the body: v ← min(v, v̂ + d).

    v is the reference as the stages before this one left it, v̂ this tick's speed estimate. The reference may ask for
    at most d more than the body's own speed; a slower reference passes unchanged. It acts from the first tick and
    under a constant command too, whenever the body runs more than d below it: a stumble does not face a reference
    far above the speed it can hold, and a rise goes as fast as the body follows. It never raises the reference.

    Attributes:
        max_lead: d [m/s], in (0, 1].
    """

    max_lead: float

    STAGE: ClassVar[str] = "lead_limit"
    ACTS_ON: ClassVar[str] = "reference"

    def __post_init__(self) -> None:
        object.__setattr__(self, "max_lead", _number(self.STAGE, "max_lead", self.max_lead, 0.0, 1.0, "m/s",
                                                     lo_open=True))


@dataclass(frozen=True)
class TauFeedback:
    """A feedback from the body's speed on the CPG time constant alone: τ += k·(τ(v) − τ(v − e)).

    v is the shaped reference, τ(·) τ's speed law, e = clip(v − v̂, −brake_clip, clip) the body's speed deficit. A body
    slower than its reference gets a shorter τ (τ falls with speed), a faster one a longer τ; the other seven laws stay
    at v. τ is floored at 0.01 s.

    Attributes:
        gain: k [-], in (0, 5].
        clip: the largest deficit v − v̂ it acts on [m/s], in [0.01, 1].
        brake_clip: the largest excess v̂ − v it acts on [m/s], in [0, 1] (0: it only speeds the body up).
    """

    gain: float
    clip: float = 0.2
    brake_clip: float = 0.2

    STAGE: ClassVar[str] = "tau_feedback"
    ACTS_ON: ClassVar[str] = "tau"

    def __post_init__(self) -> None:
        object.__setattr__(self, "gain", _number(self.STAGE, "gain", self.gain, 0.0, 5.0, "-", lo_open=True))
        object.__setattr__(self, "clip", _number(self.STAGE, "clip", self.clip, 0.01, 1.0, "m/s"))
        object.__setattr__(self, "brake_clip", _number(self.STAGE, "brake_clip", self.brake_clip, 0.0, 1.0, "m/s"))


Stage = CommandLead | LeadLimit | TauFeedback
STAGES: dict[str, type] = {cls.STAGE: cls for cls in (CommandLead, LeadLimit, TauFeedback)}
"""Stage name (the JSON ``"stage"`` key) → its dataclass."""
_ORDER = ("reference", "tau")


def parse_reference(items: Sequence[Any]) -> tuple[Stage, ...]:
    """The stages of a ``"reference"`` list: stage objects or JSON dicts ``{"stage": NAME, field: value, ...}``.

    Raises ValueError for an unknown stage or field, a bad value, or a τ stage listed before a reference stage.
    """
    if isinstance(items, (str, bytes, Mapping)) or not isinstance(items, Sequence):
        raise ValueError(f"field 'reference' must be a list of stages, got {items!r}")
    out = []
    for i, item in enumerate(items):
        if isinstance(item, tuple(STAGES.values())):
            out.append(item)
            continue
        if not isinstance(item, Mapping) or "stage" not in item:
            raise ValueError(f"reference stage {i} must be an object with a 'stage' key, got {item!r}")
        name = item["stage"]
        if name not in STAGES:
            raise ValueError(f"reference stage {i}: unknown stage {name!r} (known: {sorted(STAGES)})")
        cls = STAGES[name]
        allowed = {f.name for f in fields(cls)}
        extra = sorted(set(item) - allowed - {"stage"})
        if extra:
            raise ValueError(f"reference stage {name!r}: unknown field(s) {extra} (fields: {sorted(allowed)})")
        try:
            out.append(cls(**{k: v for k, v in item.items() if k != "stage"}))
        except TypeError as e:
            raise ValueError(f"reference stage {name!r}: {e}") from None
    ranks = [_ORDER.index(s.ACTS_ON) for s in out]
    if ranks != sorted(ranks):
        raise ValueError(f"reference stages acting on the reference must come before those acting on τ, got "
                         f"{[s.STAGE for s in out]}")
    return tuple(out)


def reference_to_json(stages: Sequence[Stage]) -> list[dict[str, Any]]:
    """The JSON form of ``stages`` (inverse of :func:`parse_reference`)."""
    return [{"stage": s.STAGE, **asdict(s)} for s in stages]
