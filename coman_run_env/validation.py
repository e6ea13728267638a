"""Checks of user input shared by the package, the agents and the commands."""

from __future__ import annotations

from collections.abc import Collection
from numbers import Integral
from typing import Any


def check_choice(name: str, value: Any, choices: Collection[Any], *, alternative: str | None = None) -> None:
    """Raise ValueError "unknown {name} {value!r}; expected one of {choices}" unless ``value`` is in ``choices``.

    ``alternative`` names what else the caller accepts besides the choices (e.g. ``"a callable"``; the caller checks
    it first); it is appended to the message as " or {alternative}".
    """
    if value not in choices:
        extra = f" or {alternative}" if alternative else ""
        raise ValueError(f"unknown {name} {value!r}; expected one of {choices}{extra}")


def as_float(name: str, value: Any, expected: str) -> float:
    """``float(value)``; ValueError "{name} must be {expected}, got {value!r}" where ``float`` refuses it (None, a
    string that is not a number, ...). Range checks are the caller's."""
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {expected}, got {value!r}") from None


def check_count(name: str, value: Any, minimum: int = 0) -> None:
    """Raise ValueError "{name} must be an integer >= {minimum}, got {value!r}" unless ``value`` is such an integer
    (Python or numpy; a bool is not a count)."""
    if isinstance(value, bool) or not isinstance(value, Integral) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
