"""eval.fidelity's step-study bookkeeping: per-cell statistics, feature tolerances, the table (no simulation)."""

from __future__ import annotations

import math

import pytest

from eval import fidelity as F


def _run(kind: str, speed: float, fell: bool, t_end: float, on: float = 100.0, stuck: float = 50.0,
         features: dict | None = None) -> dict:
    return {"kind": kind, "speed": speed, "fell": fell, "t_fall": t_end if fell else None, "t_end": t_end,
            "mean_speed": speed - 0.01, "fitness": 1.0, "components": {}, "n_strikes_r": 1, "n_strikes_l": 1,
            "features": features or {}, "row_steps": [on, stuck]}


def _cell() -> list[dict]:
    orig = F.PAPER_FEATURES[1.45]
    good = dict(orig)
    bad = {**orig, "stride_frequency": orig["stride_frequency"] * 1.04, "flight_ratio": orig["flight_ratio"] + 0.1}
    runs = [_run("noise_free", v, False, 70.0) for v in F.SPEEDS]
    runs += [_run("noisy", 1.475, s < 2, 10.0 if s < 2 else 70.0) for s in range(4)]
    runs += [_run("noisy", 1.5, True, t, stuck=0.0) for t in (3.0, 20.0, 45.0)]
    runs += [_run("features", 1.45, False, 30.0, features=good), _run("features", 1.5, False, 30.0, features=bad)]
    return runs


def test_cell_summary_counts_survivors_hazard_and_stiction_over_the_noisy_runs() -> None:
    s = F.cell_summary(_cell())
    a, b = s["noisy"]["1.475"], s["noisy"]["1.5"]
    assert (a["survived"], a["n"], b["survived"], b["n"]) == (2, 4, 0, 3)
    assert a["hazard_per_100s"] == pytest.approx(100.0 * 2 / 160.0)
    assert a["hazard_ci95"][0] < a["hazard_per_100s"] < a["hazard_ci95"][1]
    assert b["falls_5_40s"] == 1 and b["median_t_fall"] == 20.0
    assert s["stiction_share"] == pytest.approx(200.0 / 700.0)       # stuck row-steps over on-ground row-steps


def test_features_are_flagged_by_relative_and_flight_ratio_tolerances() -> None:
    s = F.cell_summary(_cell())
    assert all(s["features"]["1.45"]["within_tolerance"].values())
    flags = s["features"]["1.5"]["within_tolerance"]
    # 1.5 m/s got the 1.45 row's values, the frequency × 1.04 and the flight ratio + 0.1: the length and energy are
    # within 2.5 % of the 1.5 row, the frequency (3 % off) and the flight ratio (0.1 > 0.07) are not
    assert not flags["flight_ratio"] and not flags["stride_frequency"]
    assert flags["stride_length"] and flags["energy_per_kg_m"]


def test_step_table_has_one_line_per_cell_ordered_by_step() -> None:
    agree = {"events_same_order": True, "events_max_gap_s": 0.02}
    rows = [{"timestep": dt, "contact_state": cs, **F.cell_summary(_cell()), "first_ticks_agreement": agree}
            for dt in (6.25e-5, 1.25e-4) for cs in ("last_stage", "accepted")]
    lines = F.step_table(rows).splitlines()
    assert len(lines) == 2 + 4
    assert lines[2].startswith("| 125 µs | accepted | 2/4") and lines[5].startswith("| 62.5 µs | last stage |")
    assert "29%" in lines[2] and not math.isnan(rows[0]["noisy"]["1.475"]["hazard_per_100s"])
