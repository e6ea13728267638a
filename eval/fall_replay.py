"""Replay one run of an ``eval.track`` result and show how it ended: the landings before the fall, and a plot.

A run of ``eval.track`` is fixed by its parameter set, command (``fig3`` or a piecewise-random seed), noise seed,
horizon and reference shaping, all of which ``track.json`` records. This script runs it again, bit for bit (the same
per-tick command as ``simulate``), sampling every 10 ms:

* waist height z [m] and forward speed [m/s], torso pitch [rad] (+ forward lean);
* knee angles [rad] (+ flexion), vertical ground force on each foot (sole + toe) [N];
* the VAS stimulation of each leg [-].

It prints the last ``--last`` landings (a foot's force crossing 50 N upwards after at least 30 ms below it, and then
reaching the body weight): time,
leg, knee angle, waist height and speed at landing, and the peak force of that contact; beside them the run's median
landing values. ``--plot`` draws
the last ``--window`` seconds.

Usage: ``python -m eval.fall_replay eval/results/track_slow/track.json --run rand16:70019
[--params assets/params/tracking_slow.json] [--last 6] [--plot fall.png] [--window 3]``. The parameter file defaults to
the one ``track.json`` names (``config.params_arg``); give ``--params`` when that file is not in this checkout. Exit
status 0, 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

LANDING_FORCE = 50.0           # a landing: the foot's vertical force rises through this [N]
MIN_GAP = 0.03                 # a contact ends after the force stays below LANDING_FORCE this long [s]
MIN_PEAK = 284.3               # a contact whose force never reaches the body weight (28.98 kg · g) [N] is a touch,
                               # not a landing: e.g. the toe re-touching late in a stance (62.5 µs step, session 14)
SAMPLE_TICKS = 10              # one sample every 10 controller ticks (10 ms)
COLUMNS = ("t", "waist_z", "waist_vx", "torso_pitch", "knee_r", "knee_l", "force_r", "force_l", "vas_r", "vas_l")


def replay(params: Any, command: Any, duration: float, seed: int, fidelity: str = "paper",
           reference: Any = None) -> dict[str, np.ndarray]:
    """Run one episode as ``simulate`` does (torque noise on) and return the :data:`COLUMNS` sampled every 10 ms,
    plus "fell" (bool) and "t_end" [s]."""
    from coman_run_env import layout as L
    from coman_run_env.simulation import TICK, Simulation

    sim = Simulation(params, fidelity=fidelity, seed=seed, duration=duration, torque_noise=True,
                     constant_command=bool(getattr(command, "is_constant", False)))
    n_total = int(round(duration / TICK))
    rows = []
    while sim.ticks < n_total and not sim.done:
        sim.advance_profile(command, min(SAMPLE_TICKS, n_total - sim.ticks), reference)
        s, c = sim.sensors, sim.cout
        rows.append((sim.t, s[L.S_WAIST_Z], s[L.S_WAIST_VX], s[L.S_TORSO_PITCH], s[L.S_Q + L.J_KNEE_R],
                     s[L.S_Q + L.J_KNEE_L], s[L.S_F_SOLE_R] + s[L.S_F_TOE_R], s[L.S_F_SOLE_L] + s[L.S_F_TOE_L],
                     c[L.C_STIM + L.M_LEG_R + L.VAS], c[L.C_STIM + L.M_LEG_L + L.VAS]))
    a = np.array(rows, dtype=np.float64).reshape(-1, len(COLUMNS))
    out = {name: a[:, i] for i, name in enumerate(COLUMNS)}
    res = sim.result()
    out["fell"] = bool(res.fell)
    out["t_end"] = float(res.t_end)
    return out


def landings(rec: dict[str, np.ndarray], threshold: float = LANDING_FORCE,
             min_gap: float = MIN_GAP, min_peak: float = MIN_PEAK) -> list[dict[str, float | str]]:
    """Every landing in a replay, in time order: t [s], leg "R"/"L", knee [rad], waist_z [m], waist_vx [m/s] at the
    first sample above ``threshold`` [N], and peak_force [N] of that contact. A contact ends when the foot's force
    stays below the threshold for at least ``min_gap`` [s]; shorter dips (a heel-to-toe bounce) do not start a new
    landing. Contacts whose peak stays below ``min_peak`` [N] are touches, not landings, and are left out."""
    t = rec["t"]
    out = []
    for leg in ("r", "l"):
        f = rec[f"force_{leg}"]
        idx = np.nonzero(f > threshold)[0]
        if idx.size == 0:
            continue
        breaks = np.nonzero(np.diff(t[idx]) > min_gap + 1e-9)[0]
        starts = np.r_[idx[0], idx[breaks + 1]]
        stops = np.r_[idx[breaks], idx[-1]]
        for i, j in zip(starts, stops, strict=True):
            if f[i:j + 1].max() < min_peak:
                continue
            out.append({"t": float(t[i]), "leg": leg.upper(), "knee": float(rec[f"knee_{leg}"][i]),
                        "waist_z": float(rec["waist_z"][i]), "waist_vx": float(rec["waist_vx"][i]),
                        "peak_force": float(f[i:j + 1].max())})
    out.sort(key=lambda d: d["t"])
    return out


def _find_run(track: dict, spec: str) -> dict:
    name, _, seed = spec.partition(":")
    try:
        seed_i = int(seed)
    except ValueError:
        raise ValueError(f"--run must be COMMAND:SEED (e.g. rand16:70019), got {spec!r}") from None
    for r in track.get("runs", []):
        if r.get("command") == name and r.get("seed") == seed_i:
            return r
    raise ValueError(f"no run {spec!r} in this track.json")


def _plot(rec: dict[str, np.ndarray], window: float, title: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = rec["t"] >= rec["t"][-1] - window
    t = rec["t"][m]
    fig, axes = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    axes[0].plot(t, rec["waist_z"][m], label="waist height [m]")
    axes[0].plot(t, rec["waist_vx"][m] / 4.0, label="waist speed / 4 [m/s]")
    axes[1].plot(t, rec["knee_r"][m], label="knee R [rad]")
    axes[1].plot(t, rec["knee_l"][m], label="knee L [rad]")
    axes[2].plot(t, rec["force_r"][m], label="foot force R [N]")
    axes[2].plot(t, rec["force_l"][m], label="foot force L [N]")
    axes[3].plot(t, rec["vas_r"][m], label="VAS stimulation R")
    axes[3].plot(t, rec["vas_l"][m], label="VAS stimulation L")
    for ax in axes:
        ax.legend(loc="upper left", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m eval.fall_replay", description=__doc__.split("\n\n")[0])
    ap.add_argument("track", type=Path, help="a track.json written by eval.track")
    ap.add_argument("--run", required=True, help="COMMAND:SEED of the run, e.g. rand16:70019 or fig3:70002")
    ap.add_argument("--params", help="parameter file (default: the one track.json names)")
    ap.add_argument("--last", type=int, default=6, help="landings to list before the end (default 6)")
    ap.add_argument("--plot", type=Path, help="PNG of the last --window seconds")
    ap.add_argument("--window", type=float, default=3.0, help="plot window before the end [s] (default 3)")
    args = ap.parse_args(argv)
    if args.last < 1 or not args.window > 0:
        ap.error("--last must be >= 1 and --window > 0")
    try:
        track = json.loads(args.track.read_text())
        run = _find_run(track, args.run)
    except (OSError, ValueError) as exc:
        ap.error(str(exc))
    cfg = track["config"]
    params_file = args.params or cfg.get("params_arg") or cfg.get("params")
    if not params_file or not Path(params_file).is_file():
        ap.error(f"parameter file {params_file!r} not found: pass --params")

    from coman_run_env.params import ControllerParams
    from eval.track import make_command, make_reference

    params = ControllerParams.load(params_file, fidelity=cfg["fidelity"])
    job = {"lead_window": cfg.get("lead_window"), **run, "duration": cfg["duration"]}
    command = make_command(job)
    reference = make_reference(job, command)
    rec = replay(params, command, cfg["duration"], run["seed"], cfg["fidelity"], reference)
    end = f"fell at {rec['t_end']:.3f} s" if rec["fell"] else f"survived {rec['t_end']:.1f} s"
    was = f"fell at {run['t_fall']:.3f} s" if run.get("fell") else "survived"
    print(f"{args.run} with {params_file}: {end} (track.json: {was})")
    ls = landings(rec)
    normal = [d for d in ls if 5.0 <= d["t"] <= rec["t_end"] - 3.0]
    if normal:
        print("median landing (5 s .. end − 3 s): knee {:.2f} rad, waist {:.3f} m, speed {:.2f} m/s, peak {:.0f} N"
              .format(*(float(np.median([d[k] for d in normal])) for k in ("knee", "waist_z", "waist_vx",
                                                                               "peak_force"))))
    print("   t [s]  leg  knee [rad]  waist z [m]  waist speed [m/s]  peak force [N]")
    for d in ls[-args.last:]:
        print(f"  {d['t']:6.2f}   {d['leg']}     {d['knee']:5.2f}        {d['waist_z']:.3f}          "
              f"{d['waist_vx']:5.2f}           {d['peak_force']:6.0f}")
    if args.plot is not None:
        _plot(rec, args.window, f"{args.run}, {params_file}: {end}", args.plot)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
