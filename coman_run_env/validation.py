"""Checks of user input shared by the package, the agents and the commands."""

from __future__ import annotations

from collections.abc import Collection
from typing import Any


def check_choice(name: str, value: Any, choices: Collection[Any]) -> None:
    """Raise ValueError "unknown {name} {value!r}; expected one of {choices}" unless ``value`` is in ``choices``."""
    if value not in choices:
        raise ValueError(f"unknown {name} {value!r}; expected one of {choices}")
