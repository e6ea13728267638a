"""coman-run: the Harding et al. neuromuscular running controller for COMAN, in MuJoCo."""

from __future__ import annotations

from pathlib import Path

__version__ = "0.1.0"


def assets_dir() -> Path:
    """Directory of the shipped assets (MJCF model, parameter files), in a checkout or an installed wheel."""
    here = Path(__file__).resolve().parent
    installed = here / "assets"
    if installed.is_dir():
        return installed
    return here.parent / "assets"
