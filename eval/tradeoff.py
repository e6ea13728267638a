"""Falls against tracking error: one point per stored ``eval.track`` result, with the issue's two bars.

Each ``track.json`` (written by ``python -m eval.track``) gives one point:

* x: the tracking RMS of the 1 s mean against the command, mean over all runs [m/s] (``overall.rms.mean``);
* y: the fraction of the random-command runs that fell [-] (the Fig. 3 command is left out, as in the survival bar).

The plot draws the RMS bar (0.06 m/s) and the per-run fall rate at which all 20 random commands keep ≥ 19 of their
20 seeds with probability 1/2 (about 1.5 %; a binomial computation, :func:`fall_rate_for_bar`). A point left of the
first line and under the second meets both. Labels are the folder names, or ``--label`` values in the same order.

Usage: ``python -m eval.tradeoff eval/results/track.json eval/results/track_slow/track.json ... --out
eval/results/tradeoff.png [--label A --label B ...]``. Prints the table it plots. Exit status 0, 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import NamedTuple

RMS_BAR = 0.06             # issue 7: RMS of the 1 s mean against the command [m/s]
SEEDS_PER_COMMAND = 20     # issue 7: seeds per random command
SEEDS_TO_KEEP = 19         # issue 7: survivors needed per command
N_COMMANDS = 20            # issue 7: random commands


class TrackPoint(NamedTuple):
    """One stored tracking result."""

    label: str
    rms: float             # mean tracking RMS over all runs [m/s]
    falls: int             # random-command runs that fell
    runs: int              # random-command runs
    commands_at_bar: int   # random commands with ≥ SEEDS_TO_KEEP / SEEDS_PER_COMMAND of their seeds surviving
    commands: int

    @property
    def fall_rate(self) -> float:
        return self.falls / self.runs if self.runs else math.nan


def command_passes_probability(p_fall: float, seeds: int = SEEDS_PER_COMMAND, keep: int = SEEDS_TO_KEEP) -> float:
    """P(at least ``keep`` of ``seeds`` independent runs survive) at a per-run fall probability ``p_fall``."""
    if not 0.0 <= p_fall <= 1.0:
        raise ValueError(f"p_fall must be in [0, 1], got {p_fall!r}")
    q = 1.0 - p_fall
    return sum(math.comb(seeds, k) * q ** k * p_fall ** (seeds - k) for k in range(keep, seeds + 1))


def fall_rate_for_bar(target: float = 0.5, commands: int = N_COMMANDS) -> float:
    """The per-run fall probability at which all ``commands`` pass with probability ``target`` (bisection)."""
    if not 0.0 < target < 1.0:
        raise ValueError(f"target must be in (0, 1), got {target!r}")
    lo, hi = 0.0, 0.5
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if command_passes_probability(mid) ** commands > target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def load_point(path: Path, label: str | None = None) -> TrackPoint:
    """The :class:`TrackPoint` of one ``track.json`` (its per-command summary; the bar as ``eval.track`` counts it)."""
    from eval.track import commands_at_bar

    d = json.loads(path.read_text(encoding="utf-8"))
    if "summary" not in d or "overall" not in d:
        raise ValueError(f"{path}: not an eval.track result (no 'summary' / 'overall')")
    rand = {k: v for k, v in d["summary"].items() if k.startswith("rand")}
    runs = sum(v["n"] for v in rand.values())
    falls = runs - sum(v["survived"] for v in rand.values())
    at_bar = len(commands_at_bar(d["summary"], SEEDS_TO_KEEP / SEEDS_PER_COMMAND)["passed"])
    return TrackPoint(label or path.parent.name, float(d["overall"]["rms"]["mean"]), falls, runs, at_bar, len(rand))


def plot(points: list[TrackPoint], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    bar = fall_rate_for_bar()
    ax.axvline(RMS_BAR, color="tab:green", ls="--", lw=1, label=f"RMS bar {RMS_BAR} m/s")
    ax.axhline(100 * bar, color="tab:red", ls="--", lw=1,
               label=f"fall rate at which all {N_COMMANDS} commands pass half the time ({100 * bar:.1f} %)")
    ax.fill_between([0.0, RMS_BAR], -0.3, 100 * bar, color="tab:green", alpha=0.08, label="both bars met")
    placed: list[tuple[float, float]] = []
    for p in points:
        x, y = p.rms, 100 * p.fall_rate
        ax.plot(x, y, "o", color="tab:blue")
        crowded = any(abs(x - u) < 0.008 and abs(y - w) < 0.4 for u, w in placed)   # label below left then
        ax.annotate(f"{p.label} ({p.commands_at_bar}/{p.commands})", (x, y), textcoords="offset points",
                    xytext=(-5, -11) if crowded else (5, 4), ha="right" if crowded else "left", fontsize=8)
        placed.append((x, y))
    ax.set_xlabel("tracking RMS of the 1 s mean [m/s]")
    ax.set_ylabel("random-command runs that fell [%]")
    ax.set_xlim(0.0, max([RMS_BAR] + [p.rms for p in points]) * 1.25)
    ax.set_ylim(bottom=-0.3)
    ax.set_title("Falls against tracking error (label: commands at the 19/20 bar)", fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m eval.tradeoff", description=__doc__.split("\n\n")[0])
    ap.add_argument("results", nargs="+", type=Path, help="track.json files written by eval.track")
    ap.add_argument("--label", action="append", default=None, help="a label per file, in order")
    ap.add_argument("--out", type=Path, default=None, help="write the plot (PNG) here")
    a = ap.parse_args(argv)
    if a.label is not None and len(a.label) != len(a.results):
        ap.error(f"{len(a.label)} --label values for {len(a.results)} files")
    points: list[TrackPoint] = []
    for i, path in enumerate(a.results):
        if not path.is_file():
            ap.error(f"no such file: {path}")
        try:
            points.append(load_point(path, a.label[i] if a.label else None))
        except (ValueError, KeyError) as e:
            ap.error(str(e))
    print(f"{'result':>24}  {'RMS [m/s]':>9}  {'falls':>9}  {'rate':>6}  commands at bar")
    for p in points:
        print(f"{p.label:>24}  {p.rms:9.3f}  {p.falls:4d}/{p.runs:<4d}  {100 * p.fall_rate:5.2f}%  "
              f"{p.commands_at_bar}/{p.commands}")
    if a.out is not None:
        plot(points, a.out)
        print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
