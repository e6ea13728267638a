"""Where a tracking error sits: on the command's ramps or in its holds, by time since the last change, and how much
of it no controller can remove.

Two measures. The benchmark's compares the 1 s trailing mean of the forward speed with the 1 s trailing mean of the
command (``matched=True``, :func:`baselines.rl.metrics.matched_tracking_rms`): a robot whose speed equals the command
at every instant scores 0. ``eval.track``'s compares it with the command itself
(:func:`baselines.rl.metrics.tracking_rms`): during a ramp of slope a [m/s²] that perfect robot shows an error of
−a·0.5 s once the window lies on the ramp, because the trailing mean lags. The *floor* of an episode is that perfect
tracker's RMS on the second measure, computed from the command alone.

All functions take samples ``t`` [s] (increasing), ``v_mean`` [m/s] (the 1 s trailing mean of the speed, NaN where
undefined) and ``v_cmd`` [m/s], and keep the samples with t ≥ ``t0`` and a defined mean, as the benchmark does.
Errors are v_mean − v_cmd (or − its 1 s mean) [m/s]: negative = slower than the command.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from baselines.rl.metrics import running_mean
from baselines.rl.protocol import PROTOCOL

__all__ = ["HOLD_BINS", "phase_labels", "phase_breakdown", "floor_rms"]

HOLD_BINS: tuple[float, ...] = (0.0, 1.0, 2.0, 3.0, 5.0, np.inf)
"""Edges [s] of the time-since-the-last-change bins of the holds."""

_SLOPE_EPS = 1e-9      # m/s per sample: a smaller change of the command between samples is no change


def phase_labels(t: np.ndarray, v_cmd: np.ndarray, bins: Sequence[float] = HOLD_BINS) -> list[str]:
    """One label per sample: ``"ramp"`` where the command changed since the previous sample, else
    ``"hold lo–hi s"`` by the time since the last change (0 before any change)."""
    t, v = np.asarray(t, dtype=float), np.asarray(v_cmd, dtype=float)
    changed = np.r_[False, np.abs(np.diff(v)) > _SLOPE_EPS] if len(v) else np.zeros(0, bool)
    last = np.maximum.accumulate(np.where(changed, t, -np.inf)) if len(t) else t
    since = t - np.where(np.isfinite(last), last, 0.0)         # the end of the last ramp (or the episode's start)
    idx = np.clip(np.searchsorted(np.asarray(bins, dtype=float), since, side="right") - 1, 0, len(bins) - 2)
    names = [_bin_name(bins[i], bins[i + 1]) for i in range(len(bins) - 1)]
    return ["ramp" if c else names[i] for c, i in zip(changed, idx, strict=True)]


def _bin_name(lo: float, hi: float) -> str:
    return f"hold {lo:g}+ s" if not np.isfinite(hi) else f"hold {lo:g}–{hi:g} s"


def _kept(t: np.ndarray, v_mean: np.ndarray, t0: float) -> np.ndarray:
    return (np.asarray(t) >= t0 - 1e-9) & np.isfinite(np.asarray(v_mean, dtype=float))


def phase_breakdown(episodes: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
                    t0: float = PROTOCOL.tracking_t0, matched: bool = False) -> dict[str, dict[str, float]]:
    """Pooled over episodes (t, v_mean, v_cmd): per phase label (of the command) and for ``"all"``, the share of the
    samples, the share of the summed squared error, the RMS [m/s] and the mean error (bias) [m/s]. ``matched``: the
    error against the command's 1 s trailing mean (the benchmark's measure), else against the command."""
    errs: list[np.ndarray] = []
    labs: list[np.ndarray] = []
    for t, vm, vc in episodes:
        ref = running_mean(np.asarray(t, dtype=float), vc) if matched else np.asarray(vc, dtype=float)
        k = _kept(t, vm, t0) & np.isfinite(ref)
        errs.append((np.asarray(vm, dtype=float) - ref)[k])
        labs.append(np.asarray(phase_labels(t, vc), dtype=object)[k])
    e = np.concatenate(errs) if errs else np.zeros(0)
    lab = np.concatenate(labs) if labs else np.zeros(0, dtype=object)
    total = float(np.sum(e ** 2))
    out: dict[str, dict[str, float]] = {}
    for name in ["all", "ramp", *[_bin_name(a, b) for a, b in zip(HOLD_BINS[:-1], HOLD_BINS[1:], strict=True)]]:
        m = np.ones(len(e), bool) if name == "all" else lab == name
        if not m.any():
            continue
        out[name] = {"share_of_samples": float(m.mean()),
                     "share_of_squared_error": float(np.sum(e[m] ** 2) / total) if total > 0 else float("nan"),
                     "rms": float(np.sqrt(np.mean(e[m] ** 2))), "bias": float(np.mean(e[m]))}
    return out


def floor_rms(t: np.ndarray, v_cmd: np.ndarray, t0: float = PROTOCOL.tracking_t0) -> float:
    """The tracking RMS [m/s] of a robot whose speed equals the command at every sample: the error that the 1 s
    trailing mean itself adds on ramps. NaN if no sample qualifies."""
    t, vc = np.asarray(t, dtype=float), np.asarray(v_cmd, dtype=float)
    vm = running_mean(t, vc)
    k = _kept(t, vm, t0)
    return float(np.sqrt(np.mean((vm - vc)[k] ** 2))) if k.any() else float("nan")
