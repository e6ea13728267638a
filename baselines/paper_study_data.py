"""The paper's key-parameter study as data: its 45 reduced optimisations and its Table I.

Two small CSV files hold them (``tests/data/paper_key_params.csv``: per optimisation, its target speed, repeat,
measured speed and the 11 normalised values with their bounds; ``tests/data/paper_table1.csv``: the published
p-values and selected orders). They are read here for the tests and for ``python -m eval.speed_study``, which plots our
study beside the paper's.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

DATA_DIR = Path(__file__).resolve().parents[1] / "tests" / "data"
KEY_PARAMS_CSV = DATA_DIR / "paper_key_params.csv"
TABLE1_CSV = DATA_DIR / "paper_table1.csv"
HIP_PARAM = "phi_h_ref"
"""Stored as the original's hip parameter P in [0.005, 0.9] (column bounds ``phi_h_ref_P``): φ_h,ref = −P [rad]."""


def _data_lines(path: Path) -> list[str]:
    return [line for line in path.read_text().splitlines() if line.strip() and not line.startswith("#")]


def _bounds(path: Path, which: str) -> dict[str, float]:
    prefix = f"# {which}:"
    line = next((ln for ln in path.read_text().splitlines() if ln.startswith(prefix)), None)
    if line is None:
        raise ValueError(f"{path}: no '{prefix}' line")
    return {k: float(v) for k, v in (tok.split("=") for tok in line[len(prefix):].split())}


def load_paper_results(path: Path = KEY_PARAMS_CSV) -> list[dict[str, Any]]:
    """The paper's optimisations in the form of ``baselines.speed_study`` results (physical units): dicts with
    ``target_speed``, ``repeat``, ``measured_speed`` and ``values`` (the 11 key parameters)."""
    lower, upper = _bounds(path, "lower"), _bounds(path, "upper")
    out = []
    for row in csv.DictReader(_data_lines(path)):
        values = {}
        for name in list(row)[3:]:
            key = f"{name}_P" if name == HIP_PARAM else name
            v = lower[key] + float(row[name]) * (upper[key] - lower[key])
            values[name] = -v if name == HIP_PARAM else v
        out.append({"target_speed": float(row["v_target"]), "repeat": int(row["repeat"]),
                    "measured_speed": float(row["speed"]), "values": values})
    return out


def load_paper_table1(path: Path = TABLE1_CSV) -> dict[str, dict[str, Any]]:
    """The paper's Table I: per parameter, ``p`` (orders 0, 1, 2) and ``selected``."""
    out = {}
    for row in csv.DictReader(_data_lines(path)):
        out[row["param"]] = {"p": [float(row[f"p_order{k}"]) for k in range(3)], "selected": int(row["selected"])}
    return out


def paper_means(results: list[dict[str, Any]]) -> dict[float, dict[str, Any]]:
    """Per target speed: mean measured speed and mean (and population std) of each parameter."""
    out: dict[float, dict[str, Any]] = {}
    for v in sorted({r["target_speed"] for r in results}):
        rs = [r for r in results if r["target_speed"] == v]
        out[v] = {"speed": float(np.mean([r["measured_speed"] for r in rs])),
                  "mean": {p: float(np.mean([r["values"][p] for r in rs])) for p in rs[0]["values"]},
                  "std": {p: float(np.std([r["values"][p] for r in rs])) for p in rs[0]["values"]}}
    return out
