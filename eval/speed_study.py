"""Analyse a key-parameter study (``train.speed_study``): the paper's Fig. 2, Table I and the fitted speed laws.

Usage::

    python -m eval.speed_study runs/speed_study --out eval/results/speed_study

Writes into ``--out`` (default: ``runs/speed_study_analysis/<name of RUN>``):

* ``fig2.png`` -- 11 panels, each key parameter against the measured speed: per target speed the mean ± half the
  standard deviation of the repeats (ours, blue), the polynomial of the order used for the laws (dashed), and the
  paper's per-speed means (grey squares);
* ``table1.md`` / ``table1.json`` -- lack-of-fit p-values of orders 0/1/2, the order the highest-p rule selects, the
  order written into the laws, and the paper's p-values and selection beside them;
* ``laws.json`` -- a ControllerParams set: the study's base with the 8 speed laws' K, L, M and θ_ref, φ_h,ref, k_φ,k
  replaced by the fits (centred at the base's v_c), a start for the ``tracking`` space.

Works on a partial study: target speeds with at least 2 finished repeats enter the statistics; what is missing is
listed in ``table1.md`` and printed.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

if __package__ in (None, ""):  # run as a script: import this checkout's packages
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from baselines.command_line import repo_relative  # noqa: E402
from baselines.lack_of_fit import eval_polynomial  # noqa: E402
from baselines.paper_study_data import load_paper_results, load_paper_table1, paper_means  # noqa: E402
from baselines.speed_study import (  # noqa: E402
    DEFAULT_INIT,
    KEY_PARAMS,
    MIN_REPEATS,
    STUDY_FILE,
    ParamFit,
    fit_study,
    group_results,
    json_safe,
    laws_params,
    load_results,
)
from coman_run_env.params import ControllerParams  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LABELS = {"tau": "τ [s]", "theta_ref": "θ_ref [rad]", "phi_h_ref": "φ_h,ref [rad]", "k_HFL1": "k_HFL,1",
          "k_HFL2": "k_HFL,2", "k_HAM": "k_HAM", "G_SOL": "G_SOL", "G_ST": "G_S-T", "G_GAS": "G_GAS",
          "G_VAS": "G_VAS", "k_phi_k": "k_φ,k [1/rad]"}


def missing_report(run_dir: Path, results: list[dict[str, Any]], short: dict[float, int]) -> list[str]:
    """Lines saying which planned optimisations have no result and which speeds were left out."""
    lines = []
    study = run_dir / STUDY_FILE
    if study.exists():
        plan = json.loads(study.read_text())["plan"]
        done = {(r["target_speed"], r["repeat"]) for r in results}
        todo = [p["name"] for p in plan if (p["speed"], p["repeat"]) not in done]
        lines.append(f"{len(plan) - len(todo)}/{len(plan)} planned optimisations finished"
                     + (f"; missing: {', '.join(todo)}" if todo else ""))
    for v, n in short.items():
        lines.append(f"target {v:.2f} m/s left out of the statistics: {n} usable repeat(s) (< {MIN_REPEATS})")
    bad = [r["name"] for r in results if r.get("measured_speed") is None]
    if bad:
        lines.append(f"no measured speed (every measurement run fell early), left out: {', '.join(bad)}")
    return lines


def _p(t: Any) -> str:
    return "—" if t is None else f"{t.p:.3f}"


def table1_rows(fits: dict[str, ParamFit], paper: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    rows = []
    for p in KEY_PARAMS:
        f = fits[p]
        by_order = {t.order: t for t in f.tests}
        rows.append({"param": p, "p": [None if k not in by_order else by_order[k].p for k in range(3)],
                     "F": [None if k not in by_order else by_order[k].F for k in range(3)],
                     "selected_rule": f.rule_order, "used_order": f.used_order, "coef": list(f.coef()),
                     "paper_p": paper[p]["p"], "paper_selected": paper[p]["selected"]})
    return rows


def table1_markdown(rows: list[dict[str, Any]], notes: list[str]) -> str:
    head = ("| parameter | p order 0 | p order 1 | p order 2 | selected (highest p) | used in laws | "
            "paper p 0 / 1 / 2 | paper selected |\n|---|---|---|---|---|---|---|---|\n")
    body = ""
    for r in rows:
        ps = ["—" if v is None else f"{v:.3f}" for v in r["p"]]
        pp = " / ".join(f"{v:g}" for v in r["paper_p"])
        body += (f"| {LABELS[r['param']]} | {' | '.join(ps)} | {r['selected_rule']} | {r['used_order']} | {pp} | "
                 f"{r['paper_selected']} |\n")
    text = "# Table I: lack-of-fit p-values of the key parameters against the measured speed\n\n" + head + body
    if notes:
        text += "\n" + "\n".join(f"* {n}" for n in notes) + "\n"
    return text


def plot_fig2(grouped: dict[float, list], fits: dict[str, ParamFit], center: float, path: Path) -> None:
    """The 11 panels of Fig. 2 (ours beside the paper's per-speed means)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paper = paper_means(load_paper_results())
    fig, axes = plt.subplots(3, 4, figsize=(15, 10))
    for ax, p in zip(axes.flat, KEY_PARAMS, strict=False):
        pv = sorted(paper)
        ax.plot([paper[v]["speed"] for v in pv], [paper[v]["mean"][p] for v in pv], "s", color="0.6", ms=5,
                label="paper (mean of 5)")
        if grouped:
            xs = [np.mean([r["measured_speed"] for r in grouped[v]]) for v in sorted(grouped)]
            ys = [[r["values"][p] for r in grouped[v]] for v in sorted(grouped)]
            ax.errorbar(xs, [np.mean(y) for y in ys], yerr=[np.std(y) / 2 for y in ys], fmt="o", color="C0",
                        capsize=3, label="ours (mean ± std/2 per target speed)")
            coef = fits[p].coef() if fits else ()
            if coef:
                grid = np.linspace(min(xs), max(xs), 50)
                ax.plot(grid, eval_polynomial(coef, grid, center), "k--", label="our chosen polynomial")
        order = f", order {fits[p].used_order}" if fits and fits[p].coef() else ""
        ax.set_title(LABELS[p] + order, fontsize=10)
        ax.set_xlabel("measured speed [m/s]", fontsize=8)
        ax.tick_params(labelsize=8)
    axes.flat[-1].axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    axes.flat[-1].legend(handles, labels, loc="center")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def base_path(run_dir: Path) -> Path:
    """The study's base parameter file (``study.json``'s ``init``, relative to the repository root)."""
    init = DEFAULT_INIT
    study = run_dir / STUDY_FILE
    if study.exists():
        init = json.loads(study.read_text())["settings"].get("init", DEFAULT_INIT)
    return Path(init) if Path(init).is_absolute() else ROOT / init


def analyse(run_dir: Path, out: Path) -> dict[str, Any]:
    """Write the figure, Table I and the laws of the study in ``run_dir``; return the summary."""
    results = load_results(run_dir)
    if not results:
        raise FileNotFoundError(f"{run_dir}: no finished optimisation (no */result.json)")
    grouped, short = group_results(results)
    notes = missing_report(run_dir, results, short)
    out.mkdir(parents=True, exist_ok=True)
    base = ControllerParams.load(base_path(run_dir))
    center = float(base.v_c)
    summary: dict[str, Any] = {"run": str(run_dir), "n_results": len(results), "speeds_used": sorted(grouped),
                               "notes": notes, "center": center}
    fits: dict[str, ParamFit] = {}
    if len(grouped) >= 2:
        fits = fit_study(grouped, center=center)
        rows = table1_rows(fits, load_paper_table1())
        params, clip_notes = laws_params(base, fits)
        notes += clip_notes
        params.save(out / "laws.json", provenance={
            "created_by": "eval.speed_study", "study": str(run_dir), "base": repo_relative(base_path(run_dir)),
            "speeds_used": sorted(grouped), "orders": {p: fits[p].used_order for p in KEY_PARAMS},
            "coefficients": {p: list(fits[p].coef()) for p in KEY_PARAMS}, "notes": clip_notes})
        clean = json_safe(rows)
        (out / "table1.json").write_text(json.dumps({"rows": clean, "notes": notes, "center": center}, indent=2)
                                         + "\n")
        (out / "table1.md").write_text(table1_markdown(rows, notes))
        summary["table1"] = clean
    else:
        notes.append(f"fewer than 2 target speeds with >= {MIN_REPEATS} repeats: no polynomial fit, no Table I, "
                     "no laws")
    plot_fig2(grouped, fits, center, out / "fig2.png")
    (out / "summary.json").write_text(json.dumps(json_safe(summary), indent=2) + "\n")
    return summary


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m eval.speed_study", description=__doc__.split("\n\n")[0])
    p.add_argument("run", type=Path, help="study folder of train.speed_study (or a folder of result.json files)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default runs/speed_study_analysis/<name of RUN>)")
    a = p.parse_args(argv)
    if not a.run.is_dir():
        p.error(f"{a.run} is not a folder")
    try:
        a.out = a.out or Path("runs") / "speed_study_analysis" / a.run.resolve().name
        summary = analyse(a.run, a.out)
    except FileNotFoundError as e:
        p.error(str(e))
    for n in summary["notes"]:
        print(n)
    for row in summary.get("table1", []):
        ps = " ".join("   —  " if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:6.3f}"
                      for v in row["p"])
        print(f"{row['param']:10s} p = {ps}  selected {row['selected_rule']}  used {row['used_order']}  "
              f"(paper {row['paper_selected']})")
    print(f"written to {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
