"""What the tracking RMS of ``eval.track`` would be for an idealised body, to read the 0.06 m/s bar against.

The idealised body runs at exactly v(t) = a first-order lag, time constant τ [s], of min(c(t − d), v_cap), where c is
the operator's command, d ≥ 0 a dead time [s] (0 in the table) and v_cap [m/s] the fastest speed it can run (τ = 0: no
lag; no cap: ∞). It has no stride
oscillation, no noise and no offset. Its speed is scored as ``eval.track`` scores a run: the RMS of (trailing 1 s
mean of v − c) over t ≥ 5 s (``tracking_rms``), on the same 20 piecewise-random commands (seeds 80000 + j, [1.25,
1.70] m/s, 70 s). So each entry is a lower bound for a real body with that response time and top speed: the bar can
only be met if the entry is well below 0.06.

The body's own response is measured with ``--step-json`` (not in CI): a 10-seed step response of a parameter set,
1.35 → 1.55 m/s at 15 s and back at 30 s, fitted by v0 + Δ·(1 − exp(−(t − t_step − d)/τ)) on the seed-mean of the
centred 1 s mean speed. The idealised body with the measured d and τ (the mean of the two steps) is then scored too.

Usage: ``python -m eval.track_bound [--out eval/results/track_bound.json]``; ``--step PARAMS`` adds the step response
of a parameter set (about 30 s on 2 cores). Exit status 0, 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from eval.track import ANALYSIS, PAPER_TRACKING, RESULTS, SEEDS, tracking_rms

TICK = 1e-3                       # the 1 ms controller period at which commands are sampled [s]
TRACE_EVERY = 10                  # the trace keeps every 10th tick (10 ms), as ``simulate`` does
TAUS = (0.0, 0.25, 0.5, 0.75, 1.0, 1.25)     # response times tabulated [s]
CAPS = (1.585, 1.65, math.inf)                # top speeds tabulated [m/s]; 1.585 is tracking_s7.json's (README)


def first_order_lag(u: np.ndarray, tau: float, dt: float = TICK) -> np.ndarray:
    """y with y[0] = u[0] and y[k] = y[k−1] + (1 − e^(−dt/τ))·(u[k] − y[k−1]) (exact for u held over each step);
    τ = 0 returns u. ``tau`` [s] ≥ 0, ``dt`` [s] > 0."""
    u = np.asarray(u, dtype=np.float64)
    if not (tau >= 0.0 and math.isfinite(tau)):
        raise ValueError(f"tau must be a finite number >= 0 s, got {tau!r}")
    if tau == 0.0 or u.size == 0:
        return u.copy()
    from scipy.signal import lfilter

    a = 1.0 - math.exp(-dt / tau)
    y, _ = lfilter([a], [1.0, a - 1.0], u, zi=[(1.0 - a) * u[0]])
    return y


def trailing_mean(v: np.ndarray, n: int) -> np.ndarray:
    """Mean of the last ``n`` samples (fewer at the start), the trace's ``v_mean_1s`` for n = 1000 ticks."""
    c = np.concatenate(([0.0], np.cumsum(np.asarray(v, dtype=np.float64))))
    k = np.arange(1, len(v) + 1)
    lo = np.maximum(0, k - n)
    return (c[k] - c[lo]) / (k - lo)


def ideal_rms(command, tau: float, v_cap: float = math.inf, duration: float = 70.0, dead_time: float = 0.0) -> float:
    """``tracking_rms`` of the idealised body (module docstring) under ``command`` (a speed profile) [m/s]."""
    if not (dead_time >= 0.0 and math.isfinite(dead_time)):
        raise ValueError(f"dead_time must be a finite number >= 0 s, got {dead_time!r}")
    t = np.arange(int(round(duration / TICK))) * TICK + TICK
    c = np.asarray(command(t), dtype=np.float64)
    c_late = np.asarray(command(np.maximum(t - dead_time, 0.0)), dtype=np.float64)
    v = first_order_lag(np.minimum(c_late, v_cap), tau)
    vm = trailing_mean(v, int(round(1.0 / TICK)))
    s = slice(TRACE_EVERY - 1, None, TRACE_EVERY)
    return tracking_rms(t[s], vm[s], c[s], t_from=ANALYSIS.t_from)


def bound_table(commands: Sequence, taus: Sequence[float] = TAUS, caps: Sequence[float] = CAPS) -> list[dict]:
    """One row per (cap, τ): mean and largest ``ideal_rms`` over ``commands``."""
    rows = []
    for cap in caps:
        for tau in taus:
            r = [ideal_rms(c, tau, cap) for c in commands]
            rows.append({"v_cap": cap if math.isfinite(cap) else None, "tau": tau,
                         "rms_mean": float(np.mean(r)), "rms_max": float(np.max(r))})
    return rows


def _step_job(job: tuple[int, str, float, float]) -> dict:
    from coman_run_env import simulate
    from coman_run_env.params import ControllerParams
    from coman_run_env.task.speed_profiles import steps

    seed, params, lo, hi = job
    r = simulate(ControllerParams.load(params), steps([0.0, 15.0, 30.0], [lo, hi, lo]), duration=45.0, seed=seed,
                 torque_noise=True)
    return {"seed": seed, "fell": bool(r.fell), "t": r.trace["t"], "v": r.trace["v"]}


def step_response(params: str, seeds: int = 10, lo: float = 1.35, hi: float = 1.55, workers: int = 2) -> dict:
    """The fitted step response of a parameter set (module docstring): dead time d and time constant τ [s] of the
    rise at 15 s and of the fall at 30 s, plus the times to 50 % and 90 % of the change."""
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    jobs = [(SEEDS.track_run + 5000 + k, params, lo, hi) for k in range(seeds)]
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as ex:
        res = list(ex.map(_step_job, jobs))
    ok = [r for r in res if not r["fell"]]
    if not ok:
        return {"params": params, "seeds": seeds, "survived": 0}
    steps_fit = fit_steps(ok[0]["t"], [r["v"] for r in ok], ((15.0, lo, hi), (30.0, hi, lo)))
    return {"params": params, "seeds": seeds, "survived": len(ok), "lo": lo, "hi": hi, "steps": steps_fit}


def fit_steps(t: np.ndarray, runs: Sequence[np.ndarray], steps: Sequence[tuple[float, float, float]]) -> list[dict]:
    """Fit a dead time d and a time constant τ [s] to the seed-mean speed's answer to each step.

    Args:
        t: sample times [s] (10 ms apart), shared by the runs.
        runs: speed traces [m/s] of the runs that survived, each at least as long as ``t``.
        steps: (t_step [s], speed before [m/s], speed after [m/s]) per step.

    Returns:
        One dict per step: the fitted v0, dv, dead_time, tau and the times t50, t90 to 50 % and 90 % of the change
        (``None`` if not reached), fitted to the centred 1 s mean of the seed mean over [t_step − 5, t_step + 12] s.
    """
    from scipy.optimize import curve_fit

    t = np.asarray(t, dtype=float)
    v = np.mean([np.asarray(r, dtype=float)[:t.size] for r in runs], axis=0)
    vc = np.convolve(v, np.ones(100) / 100, mode="same")                 # centred 1 s mean of 10 ms samples
    out = []
    for t0, v_from, v_to in steps:
        m = (t > t0 - 5.0) & (t < t0 + 12.0)

        def model(tt, v0, dv, d, tau, t0=t0):
            return v0 + dv * (1.0 - np.exp(-np.clip(tt - t0 - d, 0.0, None) / tau))

        (v0, dv, d, tau), _ = curve_fit(model, t[m], vc[m], p0=[v_from, v_to - v_from, 0.3, 1.0])
        times = {}
        for frac in (0.5, 0.9):
            hit = np.nonzero((t >= t0) & ((vc - (v0 + frac * dv)) * np.sign(dv) >= 0.0))[0]
            times[f"t{int(frac * 100)}"] = float(t[hit[0]] - t0) if hit.size else None
        out.append({"t_step": t0, "from": v_from, "to": v_to, "v0": float(v0), "dv": float(dv),
                    "dead_time": float(d), "tau": float(tau), **times})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m eval.track_bound", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=RESULTS / "track_bound.json", help="JSON output file")
    ap.add_argument("--step", metavar="PARAMS", help="also measure the step response of this parameter file")
    ap.add_argument("--workers", type=int, default=2, help="processes for --step (default 2)")
    args = ap.parse_args(argv)
    if args.workers < 1:
        ap.error("--workers must be >= 1")
    if args.step is not None and not Path(args.step).is_file():
        ap.error(f"--step: no such parameter file {args.step!r}")
    from coman_run_env.task.speed_profiles import piecewise_random

    commands = [piecewise_random(seed=SEEDS.track_command + j, v_min=PAPER_TRACKING.command_min,
                                 v_max=PAPER_TRACKING.command_max, duration=70.0) for j in range(20)]
    rows = bound_table(commands)
    print("idealised body: tracking RMS [m/s] (mean / largest over the 20 eval.track commands)")
    print("  top speed \\ tau [s] " + "".join(f"{tau:>13.2f}" for tau in TAUS))
    for cap in CAPS:
        cells = [r for r in rows if (r["v_cap"] or math.inf) == cap]
        print(f"  {cap:>19.3f} " + "".join(f"  {r['rms_mean']:.3f}/{r['rms_max']:.3f}" for r in cells))
    data: dict = {"commands": [SEEDS.track_command + j for j in range(20)], "t_from": ANALYSIS.t_from,
                  "table": rows}
    if args.step is not None:
        data["step_response"] = step_response(args.step, workers=args.workers)
        sr = data["step_response"]
        for s in sr.get("steps", []):
            t50, t90 = (f"{x:.2f} s" if x is not None else "never" for x in (s["t50"], s["t90"]))
            print(f"step {s['from']} -> {s['to']} m/s at {s['t_step']} s: dead time {s['dead_time']:.2f} s, "
                  f"tau {s['tau']:.2f} s, 50 % after {t50}, 90 % after {t90}")
        if sr.get("steps"):
            d = float(np.mean([s["dead_time"] for s in sr["steps"]]))
            tau = float(np.mean([s["tau"] for s in sr["steps"]]))
            body = {"dead_time": d, "tau": tau}
            for cap in CAPS:
                r = [ideal_rms(c, tau, cap, dead_time=d) for c in commands]
                body[f"rms_mean_cap_{cap}"] = float(np.mean(r))
                print(f"idealised body with the measured response (d {d:.2f} s, tau {tau:.2f} s), top speed {cap}: "
                      f"RMS {np.mean(r):.3f} m/s (largest {np.max(r):.3f})")
            sr["idealised_body"] = body
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
