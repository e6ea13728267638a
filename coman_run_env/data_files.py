"""The package's data files: the TOML tables (layouts, parameter table, internal model, held muscles) beside the
modules that read them.

Tables of numbers and names are data, not code: they live in ``*.toml`` files inside the package (shipped in the
wheel) and are read once at import, through :func:`read_toml`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib


def read_toml(path: Path) -> dict[str, Any]:
    """The parsed TOML file ``path`` (tables keep their order in the file); a clear error if it is missing or
    malformed."""
    try:
        with Path(path).open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise FileNotFoundError(f"data file {path} is missing from the package installation") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"data file {path} is not valid TOML: {exc}") from None
