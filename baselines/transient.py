"""Fidelity under changing speed requests: the transient protocols, their runs, and the comparison statistics.

A *transient protocol* is a speed request made of straight segments through a few knots (``protocols.csv`` of
``eval/reference/transient/``, see its README): holds, ramps at about 0.25 m/s², a plateau at 1.60 or 1.70 m/s and a
1.25 m/s hold at the end. The controller ignores the request until its 6th detected strike (it runs at v_c then),
as in the original.

From each run this module extracts

* ``fell`` and ``t_fall`` [s];
* the **centred** 1 s mean waist speed v_c(t) = (x(t + 0.5) − x(t − 0.5)) / 1 s [m/s] at t = 5 … 10 s, undefined
  (NaN) once the run has fallen before t + 0.5 s;
* from an instrumented run (one 1 ms tick per ``Simulation.advance`` call), one row per controller-detected strike:
  the request the speed laws used, τ, waist speed, torso and waist pitch [rad, + forward] and rate [rad/s], the
  duration of the stance that ended before the strike, the flight before it, step and stride period [s] and step
  length [m] (the columns of the original's per-strike tables).

The statistics compare two samples of runs: fall counts with Clopper–Pearson 95 % intervals and Fisher's exact test,
speeds with their mean difference and a Welch-style z-score, and per-strike means in the protocol's windows
(steady, plateau, ramp, after). Our seed s is ``Simulation``'s master seed s, so seed s of one protocol sees the
same noise streams as seed s of another; the original's seeds are its own noise and are not matched to ours.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from coman_run_env import layout as L
from coman_run_env.params import SPEED, ControllerParams
from coman_run_env.simulation import TICK, Simulation, simulate
from coman_run_env.task.speed_means import mean_speed_between
from coman_run_env.task.speed_profiles import PiecewiseLinear

REFERENCE_DIR = Path(__file__).resolve().parents[1] / "eval" / "reference" / "transient"
"""The original simulator's transient measurements (see its README.md)."""
SPEED_TIMES: tuple[float, ...] = (5.0, 6.0, 7.0, 8.0, 9.0, 10.0)
"""Centres [s] of the 1 s mean speeds v5 … v10."""
HALF_WINDOW = 0.5
"""Half span [s] of the centred mean speed."""
SWITCH_STRIKE = SPEED.switch_after_strikes
"""From this strike count on the speed laws use the request (before it: v_c)."""
AT_MIN_STANCE_TOL = 1.5e-3
"""A stance "ends at the minimum" if it lasts at most min_stance + this [s]: the state machine lets the foot go on
the tick after the minimum is reached, so a stance cut by the minimum lasts 0.200 or 0.201 s."""
STRIKE_COLUMNS: tuple[str, ...] = (
    "t", "leg", "nb", "vreq", "tau", "vx", "theta_torso", "omega_torso", "theta_waist", "omega_waist",
    "stance_prev", "flight", "step_period", "stride_period", "step_length")
WINDOW_STATS: tuple[str, ...] = ("vreq", "tau", "vx", "theta_torso", "omega_torso", "stance_prev", "flight",
                                 "step_period", "stride_period", "step_length")


# ---------------------------------------------------------------------------------------------------- protocols
@dataclass(frozen=True)
class Protocol:
    """A speed-request protocol: knots (``times`` [s], ``values`` [m/s]), run length and the ramp window start [s]."""

    name: str
    times: tuple[float, ...]
    values: tuple[float, ...]
    duration: float
    ramp_window_start: float
    role: str = ""

    def profile(self) -> PiecewiseLinear:
        """The request t [s] → v [m/s]: straight segments through the knots, constant outside them."""
        return PiecewiseLinear(self.times, self.values)

    def windows(self) -> dict[str, tuple[float, float]]:
        """Strike windows [t0, t1) in s, named from the segments between knots: ``steady`` is the first segment,
        ``after`` the last, ``ramp`` the one before the last and ``plateau`` the one before the ramp, when that is
        not the first (protocol A has no plateau; the rise of D, G, S and L is in no window)."""
        seg = list(zip(self.times[:-1], self.times[1:], strict=True))
        out = {"steady": seg[0]}
        if len(seg) >= 4:
            out["plateau"] = seg[-3]
        if len(seg) >= 2:
            out["ramp"] = seg[-2]
        out["after"] = (seg[-1][0], math.inf)
        return out


def load_protocols(path: str | Path = REFERENCE_DIR / "protocols.csv") -> dict[str, Protocol]:
    """Protocols by name from a CSV with columns protocol, knot, t, v_request, duration_s, ramp_window_start_s, role."""
    rows: dict[str, list[dict[str, str]]] = {}
    with open(path, newline="", encoding="utf-8") as f:
        for r in csv.DictReader(f):
            rows.setdefault(r["protocol"], []).append(r)
    out = {}
    for name, rs in rows.items():
        rs.sort(key=lambda r: int(r["knot"]))
        out[name] = Protocol(name, tuple(float(r["t"]) for r in rs), tuple(float(r["v_request"]) for r in rs),
                             float(rs[0]["duration_s"]), float(rs[0]["ramp_window_start_s"]), rs[0].get("role", ""))
    return out


# ---------------------------------------------------------------------------------------------------- speeds
def centred_mean_speed(t: np.ndarray, x: np.ndarray, t_centre: float, t_fall: float | None = None,
                       half: float = HALF_WINDOW) -> float:
    """(x(t_c + half) − x(t_c − half)) / (2·half) [m/s] from a sampled position trace (x linearly interpolated);
    NaN if the run fell before t_c + half or the trace does not cover the window."""
    lo, hi = t_centre - half, t_centre + half
    if t_fall is not None and t_fall < hi:
        return math.nan
    if len(t) == 0 or lo < t[0] - 1e-9 or hi > t[-1] + 1e-9:
        return math.nan
    return mean_speed_between(t, x, lo, hi)


def centred_mean_trace(t: np.ndarray, x: np.ndarray, grid: np.ndarray, t_fall: float | None = None) -> np.ndarray:
    """:func:`centred_mean_speed` at every time of ``grid`` [s]."""
    return np.array([centred_mean_speed(t, x, float(tc), t_fall) for tc in grid])


# ---------------------------------------------------------------------------------------------------- one run
@dataclass
class TransientRun:
    """One run of a protocol: ``speeds`` maps 5 … 10 s to v_c [m/s] (NaN if fallen); ``strikes`` holds the
    per-strike rows of an instrumented run (empty otherwise)."""

    protocol: str
    seed: int
    fell: bool
    t_fall: float | None
    speeds: dict[float, float]
    trace_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    trace_v: np.ndarray = field(default_factory=lambda: np.zeros(0))
    strikes: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able row in the columns of the original's runs table (v5 … v10 as None when undefined)."""
        d: dict[str, Any] = {"protocol": self.protocol, "seed": self.seed, "fell": int(self.fell),
                             "t_fall": self.t_fall}
        for tc in SPEED_TIMES:
            v = self.speeds.get(tc, math.nan)
            d[f"v{tc:g}"] = None if not math.isfinite(v) else v
        return d


def probe(sim: Simulation) -> dict[str, float]:
    """What the strike recorder reads after a tick, from ``sim.sensors`` and ``sim.cout``: the only place this
    module names the layout's indices. Angles in rad (+ = forward lean), rates in rad/s, x in m, speeds in m/s."""
    s, c = sim.sensors, sim.cout
    return {"t": float(s[L.S_T]), "strike_R": c[L.C_STRIKE_R] > 0.5, "strike_L": c[L.C_STRIKE_L] > 0.5,
            "takeoff_R": c[L.C_TAKEOFF_R] > 0.5, "takeoff_L": c[L.C_TAKEOFF_L] > 0.5,
            "nb": int(round(c[L.C_N_STRIKES])), "vreq": float(c[L.C_V_REF_EFF]), "tau": float(c[L.C_LAWS]),
            "vx": float(s[L.S_WAIST_VX]), "theta_torso": float(s[L.S_TORSO_PITCH]),
            "omega_torso": float(s[L.S_TORSO_RATE]), "theta_waist": float(s[L.S_WAIST_PITCH]),
            "omega_waist": float(s[L.S_WAIST_RATE]), "x_R": float(s[L.S_SOLE_X_R]), "x_L": float(s[L.S_SOLE_X_L])}


class StrikeRecorder:
    """Turns per-tick probes (see :func:`probe`) into one row per detected strike (``STRIKE_COLUMNS``).

    ``stance_prev`` is the duration of the other leg's last stance (its strike to its take-off) and ``flight`` the
    time from that take-off to this strike; while the other leg is still in stance they are NaN and 0. Step period:
    since the previous strike of either leg; stride period: since this leg's previous strike; step length: this
    foot's x minus the other foot's x at its last strike. Unknown values (the first strikes) are NaN. A take-off
    and a strike on the same tick: the take-off counts first.
    """

    def __init__(self) -> None:
        self.rows: list[dict[str, Any]] = []
        self._strike_t = {"R": math.nan, "L": math.nan}
        self._strike_x = {"R": math.nan, "L": math.nan}
        self._takeoff_t = {"R": math.nan, "L": math.nan}
        self._stance = {"R": math.nan, "L": math.nan}
        self._last_strike_t = math.nan

    def update(self, p: Mapping[str, Any]) -> None:
        t = float(p["t"])
        for leg in ("R", "L"):
            if p[f"takeoff_{leg}"]:
                self._takeoff_t[leg] = t
                self._stance[leg] = t - self._strike_t[leg]
        for leg in ("R", "L"):
            if p[f"strike_{leg}"]:
                self._record(p, leg, t)

    def _record(self, p: Mapping[str, Any], leg: str, t: float) -> None:
        other = "L" if leg == "R" else "R"
        other_in_stance = not (self._takeoff_t[other] >= self._strike_t[other])  # NaN-safe: never lifted off
        row = {k: p[k] for k in ("nb", "vreq", "tau", "vx", "theta_torso", "omega_torso", "theta_waist",
                                 "omega_waist")}
        row.update(t=t, leg=leg,
                   stance_prev=math.nan if other_in_stance else self._stance[other],
                   flight=0.0 if other_in_stance else t - self._takeoff_t[other],
                   step_period=t - self._last_strike_t, stride_period=t - self._strike_t[leg],
                   step_length=p[f"x_{leg}"] - self._strike_x[other])
        self.rows.append({k: row[k] for k in STRIKE_COLUMNS})
        self._strike_t[leg], self._strike_x[leg] = t, p[f"x_{leg}"]
        self._last_strike_t = t


def run_protocol(protocol: Protocol, seed: int, params: ControllerParams | None = None, *, torque_noise: bool = True,
                 fidelity: str = "paper", duration: float | None = None, instrumented: bool = False,
                 trace_grid: np.ndarray | None = None, physics_kwargs: Mapping[str, Any] | None = None) -> TransientRun:
    """One run of ``protocol`` with master seed ``seed`` (default parameters: the paper set; ``duration`` defaults
    to the protocol's). ``instrumented`` steps a :class:`Simulation` one tick per call and records the strikes; the
    dynamics are the same as :func:`simulate`'s. ``trace_grid`` [s]: times at which to keep v_c for plots.
    ``physics_kwargs``: :class:`~coman_run_env.body.physics.Physics` options (``timestep``, ``contact_state``, ...)."""
    params = params if params is not None else ControllerParams.paper()
    duration = float(protocol.duration if duration is None else duration)
    profile = protocol.profile()
    kw = {"fidelity": fidelity, "torque_noise": torque_noise}
    pk = dict(physics_kwargs or {})
    strikes: list[dict[str, Any]] = []
    if instrumented:
        sim = Simulation(params, seed=seed, duration=duration, constant_command=False, physics_kwargs=pk, **kw)
        rec = StrikeRecorder()
        n_ticks = int(round(duration / TICK))
        while sim.ticks < n_ticks and not sim.done:
            sim.advance(float(profile((sim.ticks + 1) * TICK)), 1)
            rec.update(probe(sim))
        res, strikes = sim.result(), rec.rows
    else:
        res = simulate(params, profile, duration=duration, seed=seed, **kw, **pk)
    t, x = res.trace["t"], res.trace["x"]
    speeds = {tc: centred_mean_speed(t, x, tc, res.t_fall) for tc in SPEED_TIMES}
    grid = np.zeros(0) if trace_grid is None else np.asarray(trace_grid, dtype=float)
    return TransientRun(protocol.name, int(seed), bool(res.fell), res.t_fall, speeds, grid,
                        centred_mean_trace(t, x, grid, res.t_fall), strikes)


# ---------------------------------------------------------------------------------------------------- tables
def read_table(path: str | Path) -> dict[str, np.ndarray]:
    """A CSV as columns: numbers as float arrays (empty cells NaN), other columns as str arrays."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    return rows_to_table(rows, list(rows[0]) if rows else [])


def rows_to_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> dict[str, np.ndarray]:
    """Rows (dicts) as columns; a column whose every non-empty value is a number becomes float (None/'' = NaN)."""
    out = {}
    for c in columns:
        vals = [r.get(c) for r in rows]
        try:
            out[c] = np.array([math.nan if v is None or v == "" else float(v) for v in vals], dtype=float)
        except (TypeError, ValueError):
            out[c] = np.array(["" if v is None else str(v) for v in vals])
    return out


def original_runs(protocol: str, path: str | Path = REFERENCE_DIR / "original_runs.csv") -> list[TransientRun]:
    """The original simulator's runs of ``protocol`` (its fell, t_fall and v5 … v10)."""
    tab = read_table(path)
    out = []
    for i in np.flatnonzero(tab["protocol"] == protocol):
        fell = bool(tab["fell"][i] > 0.5)
        speeds = {tc: float(tab[f"v{tc:g}"][i]) for tc in SPEED_TIMES}
        out.append(TransientRun(protocol, int(tab["seed"][i]), fell, float(tab["t_fall"][i]) if fell else None,
                                speeds))
    return out


# ---------------------------------------------------------------------------------------------------- statistics
def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper–Pearson) interval of a proportion k/n; (nan, nan) for n = 0."""
    if n <= 0:
        return math.nan, math.nan
    ci = stats.binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method="exact")
    return float(ci.low), float(ci.high)


def fisher_p(k1: int, n1: int, k2: int, n2: int) -> float:
    """Two-sided Fisher's exact p of k1/n1 against k2/n2; nan if either sample is empty."""
    if n1 <= 0 or n2 <= 0:
        return math.nan
    return float(stats.fisher_exact([[k1, n1 - k1], [k2, n2 - k2]]).pvalue)


def welch_z(m1: float, s1: float, n1: int, m2: float, s2: float, n2: int) -> float:
    """(m1 − m2) / sqrt(s1²/n1 + s2²/n2): the difference of two means in units of its standard error (sample sds
    and counts of both); nan when a sample has fewer than 2 values or the error is 0."""
    if n1 < 2 or n2 < 2:
        return math.nan
    se = math.sqrt(s1 * s1 / n1 + s2 * s2 / n2)
    return (m1 - m2) / se if se > 0 else math.nan


def mean_sd(values: Iterable[float]) -> tuple[float, float, int]:
    """Mean, sample sd (ddof 1) and count of the finite values; nan where undefined."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return math.nan, math.nan, 0
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else math.nan, int(v.size)


def fall_counts(runs: Sequence[TransientRun], ramp_start: float) -> dict[str, Any]:
    """Falls before ``ramp_start`` [s] out of all runs, and from it on out of those still standing at it, each with
    its Clopper–Pearson interval; the median fall time from the ramp on [s]."""
    n = len(runs)
    early = sum(1 for r in runs if r.fell and r.t_fall < ramp_start)
    late_t = [r.t_fall for r in runs if r.fell and r.t_fall >= ramp_start]
    return {"before": {"k": early, "n": n, "ci": clopper_pearson(early, n)},
            "from_ramp": {"k": len(late_t), "n": n - early, "ci": clopper_pearson(len(late_t), n - early),
                          "median_t_fall": float(np.median(late_t)) if late_t else math.nan}}


def compare_falls(ours: Sequence[TransientRun], original: Sequence[TransientRun], ramp_start: float) -> dict:
    """:func:`fall_counts` of both samples and Fisher's p of each of the two counts."""
    a, b = fall_counts(ours, ramp_start), fall_counts(original, ramp_start)
    p = {w: fisher_p(a[w]["k"], a[w]["n"], b[w]["k"], b[w]["n"]) for w in ("before", "from_ramp")}
    return {"ours": a, "original": b, "fisher_p": p}


def compare_speeds(ours: Sequence[TransientRun], original: Sequence[TransientRun]) -> dict[str, dict[str, float]]:
    """Per centre time: mean, sd and n of both samples (standing runs only), ours − original, and its z-score."""
    out = {}
    for tc in SPEED_TIMES:
        m1, s1, n1 = mean_sd(r.speeds.get(tc, math.nan) for r in ours)
        m2, s2, n2 = mean_sd(r.speeds.get(tc, math.nan) for r in original)
        out[f"v{tc:g}"] = {"ours_mean": m1, "ours_sd": s1, "ours_n": n1, "original_mean": m2, "original_sd": s2,
                           "original_n": n2, "diff": m1 - m2 if n1 and n2 else math.nan,
                           "z": welch_z(m1, s1, n1, m2, s2, n2)}
    return out


def strike_window_stats(strikes: Mapping[str, np.ndarray], windows: Mapping[str, tuple[float, float]],
                        min_stance: float = 0.2) -> dict[str, dict[str, float]]:
    """Per window [t0, t1) [s]: the number of strikes (from the 6th strike on, so that the laws use the request),
    the mean of each ``WINDOW_STATS`` column over its finite values, and ``at_min_stance``: the share of the known
    stance durations that end at the state machine's minimum ``min_stance`` [s] (within ``AT_MIN_STANCE_TOL``)."""
    t, nb = np.asarray(strikes["t"], dtype=float), np.asarray(strikes["nb"], dtype=float)
    out = {}
    for name, (t0, t1) in windows.items():
        m = (t >= t0) & (t < t1) & (nb >= SWITCH_STRIKE)
        row = {"n": int(m.sum())}
        for c in WINDOW_STATS:
            v = np.asarray(strikes[c], dtype=float)[m]
            v = v[np.isfinite(v)]
            row[c] = float(v.mean()) if v.size else math.nan
        st = np.asarray(strikes["stance_prev"], dtype=float)[m]
        st = st[np.isfinite(st)]
        row["at_min_stance"] = float(np.mean(st <= min_stance + AT_MIN_STANCE_TOL)) if st.size else math.nan
        out[name] = row
    return out


def strikes_table(runs: Sequence[TransientRun]) -> dict[str, np.ndarray]:
    """The strike rows of instrumented runs as columns, with a ``seed`` column."""
    rows = [{"seed": r.seed, **s} for r in runs for s in r.strikes]
    return rows_to_table(rows, ("seed",) + STRIKE_COLUMNS)


def compare_protocol(protocol: Protocol, ours: Sequence[TransientRun], original: Sequence[TransientRun],
                     ours_strikes: Mapping[str, np.ndarray] | None = None,
                     original_strikes: Mapping[str, np.ndarray] | None = None,
                     min_stance: float = 0.2) -> dict[str, Any]:
    """Falls, speeds and (when both strike tables are given) per-strike window statistics of one protocol."""
    out: dict[str, Any] = {"protocol": protocol.name, "ramp_window_start": protocol.ramp_window_start,
                           "falls": compare_falls(ours, original, protocol.ramp_window_start),
                           "speeds": compare_speeds(ours, original)}
    if ours_strikes is not None and original_strikes is not None:
        w = protocol.windows()
        out["windows"] = {name: [t0, None if math.isinf(t1) else t1] for name, (t0, t1) in w.items()}
        out["strikes"] = {"ours": strike_window_stats(ours_strikes, w, min_stance),
                          "original": strike_window_stats(original_strikes, w, min_stance)}
    return out
