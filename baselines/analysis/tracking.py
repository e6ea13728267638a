"""Speed-tracking metrics of one run and of groups of runs (``python -m eval.track``, the paper's Fig. 3 experiment).

Per run (:func:`analyse_trace`): the tracking RMS of the trailing 1 s mean against the command
(:func:`coman_run_env.task.stress.tracking_rms`), its centred variant, the sustained accelerations, the speed floor,
the 5th–95th percentile of the speed run, and the stride irregularity. Per group (:func:`summarise`): survival and
the statistics of each metric; :func:`commands_at_bar` counts the random commands that reach the survival bar.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any, NamedTuple

import numpy as np

from coman_run_env.task.stress import STRESS_SCORING, step_irregularity, tracking_rms


class PaperTracking(NamedTuple):
    """Published tracking results of Fig. 3 (docs/results.md#the-originals-published-results, "Speed range and
    tracking")."""

    acceleration: float = 0.145            # |acceleration| and |deceleration| during speed changes [m/s²]
    floor: float = 1.30                    # actual speed "hovered above" this for the 1.25 m/s command [m/s]
    stable_min: float = 1.30               # stable tracking range, lower end [m/s]
    stable_max: float = 1.60               # stable tracking range, upper end [m/s]
    command_min: float = 1.25              # operator command range, lower end [m/s]
    command_max: float = 1.70              # operator command range, upper end [m/s]


PAPER_TRACKING = PaperTracking()


class TrackAnalysis(NamedTuple):
    """Analysis settings of the tracking metrics (project choices, see the function docstrings)."""

    t_from: float = STRESS_SCORING.t_from  # metrics use trace samples with t ≥ t_from [s] (5 s)
    slope_window: float = 1.0              # length of the sliding line-fit window [s]
    fall_margin: float = 1.0               # slope windows ending later than t_fall − fall_margin are dropped [s]
    floor_min_hold: float = 2.0            # a minimum-command hold must last at least this long [s]
    floor_settle: float = 1.0              # first part of a hold left out of the floor mean [s]
    cmd_tol: float = 1e-9                  # "command at its minimum" tolerance [m/s]
    survival_bar: float = 0.95             # a command passes when this share of its seeds survives (19 of 20)
    irregular_step: float = STRESS_SCORING.irregular_step  # a stride is irregular when it differs from the
    #                                         foot's last by more [s] (30 ms)


ANALYSIS = TrackAnalysis()


class SeedBases(NamedTuple):
    """Seed bases of the evaluation scripts; far from the optimisers' seeds (and from eval.survival's 50000+)."""

    track_run: int = 70000                 # eval.track run (noise) seeds: 70000 + k
    track_command: int = 80000             # eval.track piecewise-random command seeds: 80000 + j
    features_run: int = 90000              # eval.features run seeds: 90000 + k


SEEDS = SeedBases()


# ------------------------------------------------------------------------------------------------ pure analysis
def centred_rms(t: np.ndarray, v_mean: np.ndarray, v_cmd: np.ndarray, t_from: float = ANALYSIS.t_from,
                span: float = ANALYSIS.slope_window) -> float:
    """:func:`tracking_rms` with the centred ``span`` mean instead of the trailing one: the trailing mean at t + span/2
    compared with the command at t (samples whose shifted partner lies beyond the trace are dropped)."""
    t, vm, vc = (np.asarray(a, dtype=np.float64) for a in (t, v_mean, v_cmd))
    if len(t) < 2:
        return float("nan")
    shift = int(round(0.5 * span / float(np.median(np.diff(t)))))
    if shift >= len(t):
        return float("nan")
    n = len(t) - shift
    return tracking_rms(t[:n], vm[shift:], vc[:n], t_from)


def sliding_slopes(t: np.ndarray, y: np.ndarray,
                   window: float = ANALYSIS.slope_window) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares slope [y/s] of ``y`` against ``t`` over every run of consecutive samples spanning ``window`` s.

    The window holds ``round(window / dt) + 1`` samples, with dt the median sample spacing. Windows containing a
    non-finite ``y`` are dropped. Returns (slopes, end time of each window) — empty arrays if no window fits.
    """
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if len(t) < 2:
        return np.zeros(0), np.zeros(0)
    dt = float(np.median(np.diff(t)))
    if not dt > 0:
        return np.zeros(0), np.zeros(0)
    n = int(round(window / dt)) + 1
    if len(t) < n or n < 2:
        return np.zeros(0), np.zeros(0)
    tw = np.lib.stride_tricks.sliding_window_view(t, n)
    yw = np.lib.stride_tricks.sliding_window_view(y, n)
    ok = np.all(np.isfinite(yw), axis=1)
    tw, yw = tw[ok], yw[ok]
    tc = tw - tw.mean(axis=1, keepdims=True)
    yc = yw - yw.mean(axis=1, keepdims=True)
    den = np.sum(tc * tc, axis=1)
    good = den > 0
    return np.sum(tc * yc, axis=1)[good] / den[good], tw[good, -1]


def sustained_accelerations(t: np.ndarray, v_mean: np.ndarray, t_fall: float | None = None,
                            a: TrackAnalysis = ANALYSIS) -> tuple[float, float]:
    """(largest, smallest) slope [m/s²] of the 1 s mean speed over sliding ``a.slope_window`` windows.

    Only samples with t ≥ ``a.t_from`` are used; if the run fell at ``t_fall``, windows ending after
    ``t_fall − a.fall_margin`` are dropped. Acceleration > 0, deceleration < 0. (NaN, NaN) if no window fits.
    """
    t = np.asarray(t, dtype=np.float64)
    v = np.asarray(v_mean, dtype=np.float64)
    m = t >= a.t_from
    slopes, t_end = sliding_slopes(t[m], v[m], a.slope_window)
    if t_fall is not None:
        slopes = slopes[t_end <= t_fall - a.fall_margin]
    if slopes.size == 0:
        return float("nan"), float("nan")
    return float(slopes.max()), float(slopes.min())


def _runs_of_true(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index pairs of the runs of True in a boolean array."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def speed_floor(t: np.ndarray, v_mean: np.ndarray, v_cmd: np.ndarray, c_min: float | None = None,
                t_fall: float | None = None, a: TrackAnalysis = ANALYSIS) -> tuple[float, float, float]:
    """Mean 1 s speed [m/s] while the command is at its minimum ``c_min`` (default: the minimum of ``v_cmd``).

    Only holds of ``c_min`` lasting ≥ ``a.floor_min_hold`` s (within the trace) count; the first ``a.floor_settle`` s
    of each hold, samples before ``a.t_from`` and, if the run fell at ``t_fall``, samples after
    ``t_fall − a.fall_margin`` are left out, as are non-finite ``v_mean`` samples. Returns (floor, c_min, seconds
    averaged); floor is NaN when nothing qualifies.
    """
    t, vm, vc = (np.asarray(x, dtype=np.float64) for x in (t, v_mean, v_cmd))
    if len(t) == 0:
        return float("nan"), float("nan") if c_min is None else float(c_min), 0.0
    c_min = float(np.nanmin(vc)) if c_min is None else float(c_min)
    sel = np.zeros(len(t), dtype=bool)
    for i0, i1 in _runs_of_true(np.abs(vc - c_min) <= a.cmd_tol):
        if t[i1 - 1] - t[i0] >= a.floor_min_hold - 1e-9:
            sel[i0:i1] = t[i0:i1] >= t[i0] + a.floor_settle
    sel &= np.isfinite(vm) & (t >= a.t_from)
    if t_fall is not None:
        sel &= t <= t_fall - a.fall_margin
    if not sel.any():
        return float("nan"), c_min, 0.0
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    return float(np.mean(vm[sel])), c_min, float(sel.sum() * dt)


def profile_minimum(profile: Callable, duration: float, dt: float = 1e-3) -> float:
    """Minimum [m/s] of a speed profile over [0, duration] sampled every ``dt`` s (the controller tick)."""
    from coman_run_env.task.speed_profiles import sample_profile

    return float(np.min(sample_profile(profile, np.arange(0.0, duration + dt / 2, dt))))


def speed_percentiles(t: np.ndarray, v_mean: np.ndarray, t_from: float = ANALYSIS.t_from,
                      q: tuple[float, float] = (5.0, 95.0)) -> tuple[float, float]:
    """Percentiles ``q`` of the finite 1 s mean speed [m/s] with t ≥ t_from; NaN if none."""
    t, vm = np.asarray(t, dtype=np.float64), np.asarray(v_mean, dtype=np.float64)
    m = (t >= t_from) & np.isfinite(vm)
    if not m.any():
        return float("nan"), float("nan")
    lo, hi = np.percentile(vm[m], q)
    return float(lo), float(hi)


def nan_stats(values: Iterable[float]) -> dict[str, float | int]:
    """mean, population std, min, max and count of the finite values (NaN stats and n = 0 if none)."""
    v = np.asarray([x for x in values if x is not None], dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        nan = float("nan")
        return {"mean": nan, "std": nan, "min": nan, "max": nan, "n": 0}
    return {"mean": float(v.mean()), "std": float(v.std()), "min": float(v.min()), "max": float(v.max()),
            "n": int(v.size)}


def make_command(job: dict) -> Any:
    """The speed profile of a job: ``fig3_like()`` or ``piecewise_random(seed=command_seed)`` over the horizon."""
    from coman_run_env.task.speed_profiles import fig3_like, piecewise_random

    if job["command"] == "fig3":
        return fig3_like()
    return piecewise_random(seed=job["command_seed"], v_min=PAPER_TRACKING.command_min,
                            v_max=PAPER_TRACKING.command_max, duration=job["duration"])


def make_reference(job: dict, command: Any) -> Any:
    """The reference fed to the controller for a job: ``shaped_reference`` of the command when the job has a lead,
    a floor or a cap (``lead``, ``ref_min``, ``ref_max``), else None (the controller gets the command)."""
    from coman_run_env import shaped_reference

    lead, floor, cap = job.get("lead", 0.0), job.get("ref_min"), job.get("ref_max")
    if lead > 0 or floor is not None or cap is not None:
        return shaped_reference(command, lead, job["lead_window"], v_min=floor, v_max=cap)
    return None


def analyse_trace(tr: dict[str, np.ndarray], t_fall: float | None, c_min: float | None = None) -> dict[str, float]:
    """All per-run tracking metrics of one trace (see the module docstring); ``c_min`` = the command's minimum."""
    t, vm, vc = tr["t"], tr["v_mean_1s"], tr["v_cmd"]
    acc, dec = sustained_accelerations(t, vm, t_fall)
    floor, c_min, floor_s = speed_floor(t, vm, vc, c_min=c_min, t_fall=t_fall)
    p5, p95 = speed_percentiles(t, vm)
    change, irregular = (step_irregularity(t, tr["strike_r"], tr["strike_l"]) if "strike_r" in tr
                         else (float("nan"), float("nan")))
    return {"rms": tracking_rms(t, vm, vc), "rms_centred": centred_rms(t, vm, vc), "acc_max": acc, "dec_min": dec,
            "floor": floor, "cmd_min": c_min,
            "floor_seconds": floor_s, "v_p5": p5, "v_p95": p95, "stride_change": change,
            "irregular_strides": irregular}


def summarise(runs: list[dict], duration: float) -> dict:
    """Per-group statistics of a list of per-run results."""
    return {"n": len(runs), "survived": sum(not r["fell"] for r in runs),
            "median_t_end": float(np.median([r["t_end"] for r in runs])) if runs else float("nan"),
            **{k: nan_stats(r.get(k, float("nan")) for r in runs)
               for k in ("rms", "rms_centred", "acc_max", "dec_min", "floor", "v_p5", "v_p95", "stride_change",
                         "irregular_strides")},
            "duration": duration}


def commands_at_bar(summary: dict[str, dict], bar: float = ANALYSIS.survival_bar) -> dict:
    """Which random commands (names ``rand*``) reach the survival bar: {"bar", "passed": [names], "below": {name:
    "survived/n"}}."""
    rand = {k: v for k, v in summary.items() if k.startswith("rand")}
    passed = [k for k, v in rand.items() if v["n"] and v["survived"] >= bar * v["n"] - 1e-9]
    return {"bar": bar, "passed": passed,
            "below": {k: f"{v['survived']}/{v['n']}" for k, v in rand.items() if k not in passed}}
