"""The controller parameter set of ``ComanRun-v0``: the shipped default per fidelity, what a ``params`` argument
(a set, a file, a dict) stands for, and the bounds of the ``"params"`` action."""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from . import assets_dir
from .env_config import ENV_DEFAULTS, REDUCED_LAW_BOUNDS
from .params import FIDELITIES, FORMAT, ControllerParams
from .validation import check_choice

__all__ = ["default_params_path", "default_params", "resolve_params", "speed_law_action_bounds", "law_spans",
           "params_residual_half_widths"]


def _file_fidelity(path: Path) -> str | None:
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return d.get("fidelity") if isinstance(d, dict) else None


def default_params_path(fidelity: str = "paper") -> Path | None:
    """The shipped parameter file the environment uses by default for ``fidelity``.

    Fallback order: ``assets/params/tracking.json`` if it exists and records ``fidelity``; else
    ``assets/params/<fidelity>.json`` (``fast.json`` / ``paper.json``); else ``assets/params/paper.json``;
    ``None`` if none exists (then :meth:`ControllerParams.paper` is used).
    """
    check_choice("fidelity", fidelity, FIDELITIES)
    d = assets_dir() / "params"
    tracking = d / "tracking.json"
    if tracking.is_file() and _file_fidelity(tracking) == fidelity:
        return tracking
    for candidate in (d / f"{fidelity}.json", d / "paper.json"):
        if candidate.is_file():
            return candidate
    return None


def default_params(fidelity: str = "paper") -> ControllerParams:
    """The best shipped controller parameter set for ``fidelity`` (see :func:`default_params_path`).

    Loading a set made for another fidelity (e.g. ``paper.json`` under ``"fast"`` when no ``fast.json`` ships) gives
    the UserWarning of :meth:`ControllerParams.load`.
    """
    path = default_params_path(fidelity)
    return ControllerParams.paper() if path is None else ControllerParams.load(path, fidelity=fidelity)


def resolve_params(spec: Any, fidelity: str, base: tuple[ControllerParams, str] | None = None,
                   where: str = "kwarg") -> tuple[ControllerParams, str]:
    """``spec`` as a parameter set and a description of its source.

    Args:
        spec: a ``ControllerParams``; a path to a parameter file; a whole set as a dict (recognised by its "format"
            key); a dict of overrides name → value applied to ``base``; or ``None`` for ``base``.
        fidelity: the fidelity the set is used with (a set made for another one warns).
        base: (set, source) that ``None`` and a dict of overrides refer to; ``None``: :func:`default_params`.
        where: where ``spec`` came from, for the source description (``"kwarg"``, ``"options"``).
    """
    if isinstance(spec, Mapping) and spec.get("format") == FORMAT:       # a whole set, as in a parameter file
        return ControllerParams.from_dict(spec, fidelity=fidelity), f"parameter dict ({where})"
    if isinstance(spec, ControllerParams):
        if spec.fidelity != fidelity:        # as ControllerParams.load warns for a file
            warnings.warn(f"parameter set was made for fidelity {spec.fidelity!r} but is used with fidelity "
                          f"{fidelity!r}", UserWarning, stacklevel=3)
        return spec, f"ControllerParams given ({where})"
    if isinstance(spec, (str, os.PathLike)):
        return ControllerParams.load(spec, fidelity=fidelity), str(spec)
    if spec is not None and not isinstance(spec, Mapping):
        raise ValueError(f"params must be a ControllerParams, a path to a parameter file, a dict of overrides or "
                         f"None; got {type(spec).__name__}")
    if base is None:
        path = default_params_path(fidelity)
        params = ControllerParams.paper() if path is None else ControllerParams.load(path, fidelity=fidelity)
        base = params, str(path) if path is not None else "ControllerParams.paper()"
    if spec is None:
        return base
    params, source = base
    return params.replace(**{str(k): v for k, v in spec.items()}), f"{source} with overrides {sorted(spec)}"


def speed_law_action_bounds(params: ControllerParams) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the ``"params"`` action: union of :data:`~coman_run_env.env_config.REDUCED_LAW_BOUNDS` and the range
    that ``params``'s speed laws take for target speeds in [1.0, 2.0] m/s (layout.SPEED_LAW_NAMES order, physical
    units)."""
    d = ENV_DEFAULTS
    v = np.linspace(d.law_speed_low, d.law_speed_high, d.law_samples)
    laws = np.array([params.speed_laws(float(vi)) for vi in v])      # after the 6th strike: the laws themselves
    low = np.minimum(np.array([b.low for b in REDUCED_LAW_BOUNDS]), laws.min(axis=0))
    high = np.maximum(np.array([b.high for b in REDUCED_LAW_BOUNDS]), laws.max(axis=0))
    return low, high


def law_spans(params: ControllerParams, speeds: tuple[float, float] = ENV_DEFAULTS.law_span) -> np.ndarray:
    """max − min of each of ``params``'s 8 speed laws over target speeds in ``speeds`` [m/s] (physical units,
    layout.SPEED_LAW_NAMES order; sampled every 5 mm/s, ends included)."""
    lo, hi = speeds
    v = np.linspace(lo, hi, max(int(round((hi - lo) / 0.005)) + 1, 2))
    laws = np.array([params.speed_laws(float(vi)) for vi in v])
    return laws.max(axis=0) - laws.min(axis=0)


def params_residual_half_widths(params: ControllerParams,
                                fraction: float = ENV_DEFAULTS.params_residual_fraction) -> np.ndarray:
    """Half-widths of the ``"params_residual"`` action: ``fraction`` × :func:`law_spans` (the range each law spans
    over the tracking range 1.25–1.7 m/s), each at least ``fraction`` × 1 % of the law's value at v_c (so that a
    law flat over the range keeps a usable residual); physical units, layout.SPEED_LAW_NAMES order."""
    span = law_spans(params)
    at_vc = np.abs(np.asarray(params.speed_laws(float(params.v_c)), dtype=np.float64))
    return float(fraction) * np.maximum(span, 0.01 * at_vc)
