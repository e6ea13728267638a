"""Speed tracking over time-varying commands (the paper's Fig. 3 experiment), over noisy seeds.

Runs the Fig. 3-like operator command (``fig3_like()``) and ``--commands`` seeded piecewise-random commands in
[1.25, 1.70] m/s (``piecewise_random``), each over ``--seeds`` torque-noise seeds, and reports per command and overall:

* survival: runs that reach the horizon ``--duration``;
* tracking RMS [m/s]: root mean square of (trace ``v_mean_1s`` − ``v_cmd``) over the samples with t ≥ 5 s while the
  robot is running (``v_mean_1s`` is the *trailing* 1 s mean, so it lags a changing command by ≈ 0.5 s; the RMS
  includes that lag, as a real-time tracker would be judged);
* sustained acceleration / deceleration [m/s²]: the largest and smallest slope of a least-squares line fitted to
  ``v_mean_1s`` over every sliding 1 s window (101 trace samples) with t ≥ 5 s; for a run that fell, windows reaching
  into the last 1 s before the fall are left out, so that the collapse itself is not counted as a deceleration;
* speed floor [m/s]: mean ``v_mean_1s`` while the command sits at its minimum over the run for ≥ 2 s, leaving out the
  first 1 s of each such hold (the trailing mean still contains the approach); for ``fig3_like`` that is the 1.25 m/s
  segment (≈ 8.6–18 s);
* the 5th–95th percentile of ``v_mean_1s`` from t ≥ 5 s (the speed range actually run);
* how many random commands reach the survival bar, ≥ 95 % of their seeds surviving (19 of 20; JSON
  ``random_commands_at_bar``);
* a gait diagnostic, step irregularity: for each foot, the change |d_i − d_(i−1)| between successive stride
  durations (strike to strike of the same foot) for the strides that end at t ≥ 5 s; the JSON gives its mean
  (``stride_change``, s) and the share of strides that change by more than 30 ms (``irregular_strides``). Over
  the same 40 random-command runs of 40 s, ``tracking_s15.json`` averages 0.05 and ``tracking_s16.json`` 0.09
  (session 17); a period-2 limp of one leg, seen before falls after a command change, raises it;
* a diagnostic beside the RMS, ``rms_centred``: the same RMS with the *centred* 1 s mean (the trailing mean 0.5 s
  later), i.e. without the filter's own lag; it is not the tracking metric, only a split of it.

``--lead T``, ``--ref-min U`` and ``--ref-max V`` feed the controller ``shaped_reference(command, lead=T, v_min=U,
v_max=V)`` instead of the command (a causal reference shaper: T × the command's slope added, the result clipped to
[U, V]; not in the paper). Every
metric is still computed against the command itself. The defaults (no lead, no cap) are the paper's controller.

``--stim-noise`` and ``--training-ground`` add the original's optimisation-only disturbances (±5 % stimulation
noise; ground bumps after 10 s, growing to 15 mm at the horizon; ``simulate``'s options of the same names) to the
torque noise. They make falls more frequent, so that a stress screen tells candidates apart in fewer runs than the
evaluation itself; an evaluation for the issue's bars leaves them off (the default).

Paper values printed beside them (REFERENCE_RESULTS.md §1): |acceleration| ≈ 0.145 m/s², floor ≈ 1.3 m/s for the
1.25 command, stable tracking 1.3–1.6 m/s.

Seeds never used by optimisation: run seeds 70000 + k, command seeds 80000 + j (both written into the JSON).

Outputs (``--out``, default ``eval/results``): ``track.json`` (rewritten after every finished run, so a crash loses
nothing; ``"complete": false`` until the end; failed runs are recorded with their error), ``track_fig3.png`` (Fig. 3
style plot of the ``fig3_like`` run that lasted longest, lowest seed first) and ``track_fig3_trace.npz`` (its trace).

Usage: ``python -m eval.track [--params FILE|paper] [--seeds 20] [--commands 20] [--duration 70] [--workers 2]
[--fidelity paper] [--out eval/results]``. Exit status 0, 1 if any run failed (recorded in the JSON), 2 for bad
arguments.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from coman_run_env.task.speed_profiles import REFERENCE_SHAPING
from coman_run_env.task.stress import STRESS_SCORING, step_irregularity, tracking_rms  # noqa: F401  (re-exported)

RESULTS = Path(__file__).resolve().parent / "results"


class PaperTracking(NamedTuple):
    """Published tracking results of Fig. 3 (REFERENCE_RESULTS.md §1, "Speed range and tracking")."""

    acceleration: float = 0.145            # |acceleration| and |deceleration| during speed changes [m/s²]
    floor: float = 1.30                    # actual speed "hovered above" this for the 1.25 m/s command [m/s]
    stable_min: float = 1.30               # stable tracking range, lower end [m/s]
    stable_max: float = 1.60               # stable tracking range, upper end [m/s]
    command_min: float = 1.25              # operator command range, lower end [m/s]
    command_max: float = 1.70              # operator command range, upper end [m/s]


PAPER_TRACKING = PaperTracking()


class TrackAnalysis(NamedTuple):
    """Analysis settings of this script (my choices, documented in the module docstring)."""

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
    from coman_run_env.simulation import sample_profile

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


# ------------------------------------------------------------------------------------------------ shared CLI helpers
def add_params_argument(ap: argparse.ArgumentParser) -> None:
    """``--params FILE|paper`` (default the paper set)."""
    ap.add_argument("--params", default="paper", help='controller parameter JSON file, or "paper" (default)')


def check_params(ap: argparse.ArgumentParser, spec: str, fidelity: str) -> str:
    """Validate ``--params`` in the parent (argparse error, exit 2, if missing or invalid); return the spec."""
    if spec == "paper":
        return spec
    if not Path(spec).is_file():
        ap.error(f"--params: parameter file not found: {spec}")
    from coman_run_env import ControllerParams

    try:
        ControllerParams.load(spec, fidelity=fidelity)
    except (ValueError, OSError, KeyError, TypeError) as e:
        ap.error(f"--params: cannot load {spec}: {e}")
    return str(Path(spec).resolve())


def load_params(spec: str, fidelity: str) -> Any:
    """The ControllerParams of ``--params`` (worker side)."""
    from coman_run_env import ControllerParams

    return ControllerParams.paper() if spec == "paper" else ControllerParams.load(spec, fidelity=fidelity)


def _int_at_least(minimum: int):
    """argparse type factory: an integer ≥ ``minimum``."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            v = minimum - 1
        if v < minimum:
            raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {text!r}")
        return v

    return parse


positive_int = _int_at_least(1)
"""argparse type: an integer ≥ 1."""
nonneg_int = _int_at_least(0)
"""argparse type: an integer ≥ 0."""


def add_run_arguments(ap: argparse.ArgumentParser) -> None:
    """The eval scripts' shared execution options: --workers, --fidelity, --timestep, --out."""
    ap.add_argument("--workers", type=positive_int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--fidelity", choices=("paper", "fast"), default="paper")
    add_timestep_argument(ap)
    ap.add_argument("--out", default=str(RESULTS), help="output folder (default eval/results)")


def add_timestep_argument(ap: argparse.ArgumentParser) -> None:
    """``--timestep SECONDS``: the physics step, overriding the fidelity profile's (the paper profile: 62.5 µs since
    session 14; ``1.25e-4`` reproduces the results made before it)."""
    ap.add_argument("--timestep", type=physics_step, default=None, metavar="SECONDS",
                    help="physics step [s], dividing 1 ms (default: the fidelity profile's; the paper profile's is "
                         "62.5e-6 since session 14, 1.25e-4 before)")


def physics_options(job: dict) -> dict:
    """The physics keyword arguments of a job (``simulate(**...)``): its ``timestep`` when one was given."""
    return {} if job.get("timestep") is None else {"timestep": float(job["timestep"])}


def _finite_number(text: str, what: str, allow_zero: bool) -> float:
    """Parse ``text`` as a finite number > 0 (or ≥ 0 with ``allow_zero``) for argparse; ``what`` names it."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if not (math.isfinite(v) and (v >= 0 if allow_zero else v > 0)):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return v


def positive_speed(text: str) -> float:
    """argparse type: a finite speed > 0 [m/s]."""
    return _finite_number(text, "a speed > 0 m/s", allow_zero=False)


def nonneg_seconds(text: str) -> float:
    """argparse type: a finite number of seconds >= 0."""
    return _finite_number(text, "a number of seconds >= 0", allow_zero=True)


def positive_seconds(text: str) -> float:
    """argparse type: a finite number of seconds > 0."""
    return _finite_number(text, "a number of seconds > 0", allow_zero=False)


def physics_step(text: str) -> float:
    """argparse type: a physics step [s] > 0 that divides the 1 ms controller period."""
    from coman_run_env.body.physics import timestep_argument

    return timestep_argument(text)


def write_json(path: Path, data: dict) -> None:
    """Write ``data`` as JSON atomically (temporary file + rename); NaN becomes null."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(_jsonable(data), indent=1, allow_nan=False))
    os.replace(tmp, path)


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        f = float(x)
        return f if math.isfinite(f) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    return x


def failure_printer(runs: list[dict], failed: list[dict], n_jobs: int, label: Callable[[dict], str],
                    save: Callable[[bool], None]) -> Callable[[dict, str], None]:
    """The ``on_failure`` callback of :func:`run_jobs` shared by the eval scripts: record the failed job, print a
    progress line ``[done/total] <label(job)>: FAILED <error>``, save the partial results."""

    def on_failure(job: dict, err: str) -> None:
        failed.append({**job, "error": err})
        print(f"[{len(runs) + len(failed):4d}/{n_jobs}] {label(job)}: FAILED {err}", flush=True)
        save(False)

    return on_failure


def run_jobs(fn: Callable[[dict], dict], jobs: list[dict], workers: int,
             on_result: Callable[[dict], None], on_failure: Callable[[dict, str], None]) -> None:
    """Run ``fn`` on every job in a spawn process pool, calling back as each finishes (progress, partial saves).

    A job that raises is reported to ``on_failure`` with the formatted error; the others go on.
    """
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as ex:
        futs = {ex.submit(fn, j): j for j in jobs}
        for fut in as_completed(futs):
            job = futs[fut]
            try:
                res = fut.result()
            except Exception as e:  # noqa: BLE001 - recorded, the other runs go on
                on_failure(job, "".join(traceback.format_exception_only(type(e), e)).strip())
                continue
            on_result(res)


# ------------------------------------------------------------------------------------------------ runs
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


def _run(job: dict) -> dict:
    from coman_run_env import simulate

    p = load_params(job["params"], job["fidelity"])
    cmd = make_command(job)
    ref = make_reference(job, cmd)
    r = simulate(p, cmd, duration=job["duration"], seed=job["seed"], fidelity=job["fidelity"], torque_noise=True,
                 stim_noise=job.get("stim_noise", False), training_ground=job.get("training_ground", False),
                 reference=ref, **physics_options(job))
    out = {**job, "fell": bool(r.fell), "t_end": float(r.t_end), "t_fall": r.t_fall, "status": int(r.status),
           "unstable": bool(r.unstable), **analyse_trace(r.trace, r.t_fall, profile_minimum(cmd, job["duration"]))}
    if job["command"] == "fig3":
        out["trace"] = {k: r.trace[k] for k in ("t", "v", "v_mean_1s", "v_cmd", "v_ref")}
    return out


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


def _fmt(s: dict, key: str, digits: int = 3) -> str:
    m, sd = s[key]["mean"], s[key]["std"]
    if not math.isfinite(m):
        return "n/a"
    return f"{m:.{digits}f}±{sd:.{digits}f}"


def print_table(summary: dict[str, dict], overall: dict, random: dict | None = None) -> None:
    """Per-command table, then the random commands together (``random``: the group the issue's tracking bar is
    about) and all runs, paper values in the last line."""
    head = (f"{'command':>10s} {'survived':>9s} {'RMS [m/s]':>12s} {'RMS centred':>12s} {'acc [m/s²]':>12s} "
            f"{'dec [m/s²]':>13s} "
            f"{'floor [m/s]':>12s} {'v p5–p95 [m/s]':>15s} {'irregular':>9s}")
    print(head)
    groups = [*summary.items(), *([("random", random)] if random and random["n"] else []), ("overall", overall)]
    for name, s in groups:
        rng = (f"{s['v_p5']['mean']:.2f}–{s['v_p95']['mean']:.2f}" if math.isfinite(s["v_p5"]["mean"]) else "n/a")
        print(f"{name:>10s} {s['survived']:4d}/{s['n']:<4d} {_fmt(s, 'rms'):>12s} {_fmt(s, 'rms_centred'):>12s} "
              f"{_fmt(s, 'acc_max'):>12s} "
              f"{_fmt(s, 'dec_min'):>13s} {_fmt(s, 'floor'):>12s} {rng:>15s} {_fmt(s, 'irregular_strides'):>9s}")
    p = PAPER_TRACKING
    print(f"{'paper':>10s} {'(70 s)':>9s} {'':>12s} {'':>12s} {p.acceleration:>12.3f} {-p.acceleration:>13.3f} "
          f"{'>' + format(p.floor, '.2f'):>12s} {f'{p.stable_min:.2f}–{p.stable_max:.2f}':>15s}"
          "   (REFERENCE_RESULTS.md §1)")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m eval.track", description=__doc__.splitlines()[0])
    add_params_argument(ap)
    ap.add_argument("--seeds", type=positive_int, default=20, help="noisy seeds per command (default 20)")
    ap.add_argument("--commands", type=nonneg_int, default=20,
                    help="piecewise-random commands besides fig3_like (default 20)")
    ap.add_argument("--duration", type=positive_seconds, default=70.0, help="horizon [s] (default 70)")
    ap.add_argument("--lead", type=nonneg_seconds, default=0.0,
                    help="feed the controller shaped_reference(command, lead=T) [s] (default 0: no lead)")
    ap.add_argument("--lead-window", type=positive_seconds, default=REFERENCE_SHAPING.slope_window,
                    help=f"slope span of --lead [s] (default {REFERENCE_SHAPING.slope_window:g})")
    ap.add_argument("--ref-min", type=positive_speed, default=None,
                    help="floor of the speed fed to the controller [m/s] (default: no floor)")
    ap.add_argument("--ref-max", type=positive_speed, default=None,
                    help="cap the speed fed to the controller at this value [m/s] (default: no cap)")
    ap.add_argument("--stim-noise", action="store_true",
                    help="add the ±5%% stimulation noise (an optimisation-only disturbance; default off)")
    ap.add_argument("--training-ground", action="store_true",
                    help="add the growing ground bumps after 10 s (an optimisation-only disturbance; default off)")
    ap.add_argument("--seed-base", type=int, default=SEEDS.track_run,
                    help=f"run (noise) seeds are SEED_BASE + k (default {SEEDS.track_run}); another base screens "
                         "candidates on seeds that the final evaluation does not use")
    ap.add_argument("--command-seed-base", type=int, default=SEEDS.track_command,
                    help=f"random command j uses seed COMMAND_SEED_BASE + j (default {SEEDS.track_command})")
    add_run_arguments(ap)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    params = check_params(ap, a.params, a.fidelity)
    out_dir = Path(a.out)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        ap.error(f"--out: cannot create {out_dir}: {e}")
    base = {"params": params, "duration": a.duration, "fidelity": a.fidelity, "timestep": a.timestep, "lead": a.lead,
            "lead_window": a.lead_window, "ref_min": a.ref_min, "ref_max": a.ref_max, "stim_noise": a.stim_noise,
            "training_ground": a.training_ground}
    commands = [("fig3", None)] + [(f"rand{j:02d}", a.command_seed_base + j) for j in range(a.commands)]
    jobs = [{**base, "command": name, "command_seed": cs, "seed": a.seed_base + k}
            for name, cs in commands for k in range(a.seeds)]
    config = {**base, "params_arg": a.params, "seeds": a.seeds, "commands": a.commands,
              "run_seeds": [a.seed_base + k for k in range(a.seeds)],
              "command_seeds": {name: cs for name, cs in commands}, "analysis": ANALYSIS._asdict(),
              "paper": PAPER_TRACKING._asdict(), "torque_noise": True}
    runs: list[dict] = []
    failed: list[dict] = []
    fig3_traces: dict[int, dict] = {}
    json_path = out_dir / "track.json"
    t0 = time.perf_counter()

    def save(complete: bool, extra: dict | None = None) -> None:
        write_json(json_path, {"config": config, "complete": complete, "n_jobs": len(jobs), "runs": runs,
                               "failed": failed, **(extra or {}), "wall_seconds": time.perf_counter() - t0})

    def on_result(r: dict) -> None:
        tr = r.pop("trace", None)
        if tr is not None:
            fig3_traces[r["seed"]] = tr
        runs.append(r)
        end = f"fell {r['t_end']:5.1f} s" if r["fell"] else "survived"
        print(f"[{len(runs) + len(failed):4d}/{len(jobs)}] {r['command']:>7s} seed {r['seed']}: {end:>12s}  RMS "
              f"{r['rms']:.3f}  acc {r['acc_max']:+.3f} / {r['dec_min']:+.3f}  floor {r['floor']:.3f}", flush=True)
        save(False)

    on_failure = failure_printer(runs, failed, len(jobs), lambda j: f"{j['command']:>7s} seed {j['seed']}", save)

    print(f"{len(jobs)} runs: fig3_like + {a.commands} random commands × {a.seeds} seeds × {a.duration:g} s, "
          f"params {a.params}, fidelity {a.fidelity}, {a.workers} workers"
          + (", with stimulation noise" if a.stim_noise else "") + (", on the training ground" if a.training_ground
                                                                    else ""), flush=True)
    save(False)
    run_jobs(_run, jobs, a.workers, on_result, on_failure)
    runs.sort(key=lambda r: (r["command"], r["seed"]))
    summary = {name: summarise([r for r in runs if r["command"] == name], a.duration) for name, _ in commands}
    overall = summarise(runs, a.duration)
    random = summarise([r for r in runs if r["command"].startswith("rand")], a.duration)
    print_table(summary, overall, random)
    at_bar = commands_at_bar(summary)
    n_rand = len(at_bar["passed"]) + len(at_bar["below"])
    if n_rand:
        below = ", ".join(f"{k} {v}" for k, v in at_bar["below"].items())
        print(f"random commands with >= {at_bar['bar']:.0%} of their seeds surviving: {len(at_bar['passed'])} of "
              f"{n_rand}" + (f" (below: {below})" if below else ""))
    best = None
    if fig3_traces:
        fig3_runs = [r for r in runs if r["command"] == "fig3"]
        best = max(fig3_runs, key=lambda r: (r["t_end"], -r["seed"]))
        tr = fig3_traces[best["seed"]]
        np.savez_compressed(out_dir / "track_fig3_trace.npz", **tr)
        plot_fig3(tr, best, out_dir / "track_fig3.png")
    save(True, {"summary": summary, "overall": overall, "random_commands": random, "random_commands_at_bar": at_bar,
                "fig3_plotted_seed": best["seed"] if best else None})
    print(f"wrote {json_path}" + (f" and {out_dir / 'track_fig3.png'}" if best else "")
          + f" in {time.perf_counter() - t0:.0f} s ({len(failed)} failed runs)")
    return 0 if not failed else 1


def plot_fig3(tr: dict, r: dict, path: Path) -> None:
    """Fig. 3 style: command dashed, 1 s centred mean solid (the trailing mean shifted by −0.5 s, as Fig. 3 plots a
    centred average, REFERENCE_RESULTS.md §2.3), raw waist speed thin; the paper's stable band shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(tr["t"])
    fig, ax = plt.subplots(figsize=(10, 4))
    p = PAPER_TRACKING
    ax.axhspan(p.stable_min, p.stable_max, color="C2", alpha=0.08, label="paper: stable 1.3–1.6 m/s")
    ax.plot(t, tr["v"], lw=0.4, color="0.65", label="waist forward speed")
    ax.plot(t - ANALYSIS.slope_window / 2, tr["v_mean_1s"], lw=1.6, color="C0", label="1 s running mean (centred)")
    ax.plot(t, tr["v_cmd"], ls="--", lw=1.2, color="k", label="command")
    if "v_ref" in tr and not np.array_equal(np.asarray(tr["v_ref"]), np.asarray(tr["v_cmd"])):
        ax.plot(t, tr["v_ref"], ls=":", lw=1.0, color="C3", label="controller reference (shaped or limited)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("speed [m/s]")
    ax.set_xlim(0, max(float(t[-1]) if len(t) else 0.0, r["duration"]))
    ax.set_ylim(0.8, 2.2)
    end = f"fell at {r['t_end']:.1f} s" if r["fell"] else f"survived {r['duration']:g} s"
    ax.set_title(f"Speed tracking, fig3_like command, seed {r['seed']} ({end}); RMS {r['rms']:.3f} m/s, "
                 f"acc {r['acc_max']:+.3f} / {r['dec_min']:+.3f} m/s²")
    ax.legend(loc="upper right", fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
