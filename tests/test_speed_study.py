"""The key-parameter study: plan, statistics into laws, and both commands end to end (with a SIGKILL resume)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from baselines.paper_study_data import load_paper_results
from baselines.speed_study import (
    KEY_PARAMS,
    RESULT_FILE,
    StudySettings,
    fit_study,
    group_results,
    laws_params,
    study_plan,
)
from coman_run_env.params import ControllerParams

ROOT = Path(__file__).resolve().parents[1]
# the paper's Fig. 2 laws, recomputed from its 45 optimisations (centred at 1.5 m/s; K, L, M)
PAPER_LAWS = {"tau": (0.04789, -0.01123, -0.02767), "k_HFL1": (5.41797, -3.15437),
              "k_HFL2": (3.70914, 13.00968, 84.80071), "k_HAM": (3.28545, 1.89849, 34.0513),
              "G_VAS": (1.39876, 2.0708), "G_GAS": (8.94134, -13.75748), "G_SOL": (2.72775, 0.73215, 13.5518),
              "G_ST": (4.41274, 9.09765), "theta_ref": (0.06085,), "phi_h_ref": (-0.16163,), "k_phi_k": (8.61577,)}
TINY = ["--speeds", "1.4,1.6", "--budget", "30", "--duration", "1.5", "--popsize", "4", "--measure-seeds", "2",
        "--measure-start", "1.1", "--workers", "0", "--seed", "5"]


def test_plan_runs_every_speed_of_a_repeat_before_the_next_repeat_with_derived_seeds():
    s = StudySettings(speeds=(1.3, 1.5, 1.7), repeats=2)
    plan = study_plan(s)
    assert [(r.speed, r.repeat) for r in plan] == [(1.3, 1), (1.5, 1), (1.7, 1), (1.3, 2), (1.5, 2), (1.7, 2)]
    assert [r.name for r in plan[:2]] == ["v1.30_r1", "v1.50_r1"]
    assert len({r.seed for r in plan}) == 6
    assert [r.seed for r in study_plan(s)] == [r.seed for r in plan]
    assert study_plan(StudySettings(speeds=(1.3, 1.5, 1.7), repeats=3))[:6] == plan   # more repeats: same start
    assert [r.seed for r in study_plan(StudySettings(speeds=(1.3, 1.5, 1.7), repeats=2, study_seed=1))] != \
        [r.seed for r in plan]


@pytest.mark.parametrize("kw", [dict(speeds=()), dict(speeds=(1.4, 1.4)), dict(speeds=(-1.0,)), dict(repeats=0),
                                dict(algo="de"), dict(budget_sim_seconds=0.0), dict(measure_start=30.0)])
def test_settings_refuse_bad_input(kw):
    base = dict(speeds=(1.4, 1.5))
    with pytest.raises(ValueError):
        StudySettings(**{**base, **kw})


def test_laws_fitted_to_the_papers_optimisations_are_the_papers_laws():
    grouped, _ = group_results(load_paper_results())
    fits = fit_study(grouped, center=1.5)
    for p, coef in PAPER_LAWS.items():
        assert fits[p].used_order == len(coef) - 1, p
        assert fits[p].coef() == pytest.approx(coef, abs=6e-6), p
    base = ControllerParams.load(ROOT / "assets/params/initial_1p5.json")
    params, notes = laws_params(base, fits)
    assert notes == []
    assert params["K_HFL2"] == pytest.approx(3.70914, abs=1e-5)
    assert params["M_HFL2"] == pytest.approx(84.80071, abs=1e-5)
    assert params["L_G_ST"] == pytest.approx(9.09765, abs=1e-5)
    assert params["phi_h_ref"] == pytest.approx(-0.16163, abs=1e-5)
    assert params["gamma_a"] == base["gamma_a"]                 # everything else is the base's
    assert params.v_c == base.v_c == 1.5


def test_a_speed_with_fewer_than_two_repeats_is_left_out():
    results = [r for r in load_paper_results() if not (r["target_speed"] == 1.7 and r["repeat"] > 1)]
    grouped, short = group_results(results)
    assert sorted(grouped) == [1.3, 1.35, 1.4, 1.45, 1.5, 1.55, 1.6, 1.65]
    assert short == {1.7: 1}


def _cli(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=240, **kw)


@pytest.fixture(scope="module")
def tiny_study(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("study") / "s"
    r = _cli("-m", "train.speed_study", *TINY, "--repeats", "2", "--out", str(out))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "4/4 optimisations finished" in r.stdout
    assert "gen 0: best" in r.stderr and "[1/4 v1.40_r1]" in r.stderr
    return out


def test_tiny_study_through_both_commands(tiny_study, tmp_path):
    rec = json.loads((tiny_study / "v1.60_r2" / RESULT_FILE).read_text())
    assert set(rec["values"]) == set(KEY_PARAMS)
    assert rec["budget_used"]["sim_seconds"] >= 30.0
    assert 1.0 < rec["measured_speed"] < 2.0
    r = _cli("-m", "eval.speed_study", str(tiny_study), "--out", str(tmp_path / "an"))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "4/4 planned optimisations finished" in r.stdout
    table = json.loads((tmp_path / "an" / "table1.json").read_text())
    assert [row["param"] for row in table["rows"]] == list(KEY_PARAMS)
    assert all(row["p"][0] is not None and row["p"][1] is None for row in table["rows"])  # 2 speeds: order 0 only
    laws = ControllerParams.load(tmp_path / "an" / "laws.json")
    assert laws["K_tau"] == pytest.approx(table["rows"][0]["coef"][0])
    assert (tmp_path / "an" / "fig2.png").stat().st_size > 10_000
    # a resumed finished study redoes nothing
    before = (tiny_study / "v1.40_r1" / RESULT_FILE).stat().st_mtime_ns
    r = _cli("-m", "train.speed_study", *TINY, "--repeats", "2", "--out", str(tiny_study), "--resume")
    assert r.returncode == 0 and "gen 0" not in r.stderr
    assert (tiny_study / "v1.40_r1" / RESULT_FILE).stat().st_mtime_ns == before


def test_partial_study_analysis_says_what_is_missing(tiny_study, tmp_path):
    r = _cli("-m", "eval.speed_study", str(tiny_study), "--out", str(tmp_path / "an"))
    assert r.returncode == 0
    study = tmp_path / "partial"
    study.mkdir()
    (study / "study.json").write_text((tiny_study / "study.json").read_text())
    for name in ("v1.40_r1", "v1.40_r2", "v1.60_r1"):
        (study / name).mkdir()
        (study / name / RESULT_FILE).write_text((tiny_study / name / RESULT_FILE).read_text())
    r = _cli("-m", "eval.speed_study", str(study), "--out", str(tmp_path / "p"))
    assert r.returncode == 0, r.stderr[-2000:]
    assert "3/4 planned optimisations finished; missing: v1.60_r2" in r.stdout
    assert "target 1.60 m/s left out" in r.stdout and "no polynomial fit" in r.stdout
    assert (tmp_path / "p" / "fig2.png").exists() and not (tmp_path / "p" / "laws.json").exists()


def test_bad_input_is_a_clear_error(tmp_path):
    r = _cli("-m", "train.speed_study", "--speeds", "1.7:1.3:0.05", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "--speeds" in r.stderr
    r = _cli("-m", "train.speed_study", "--speeds", "1.4", "--repeats", "0", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "repeats" in r.stderr
    r = _cli("-m", "eval.speed_study", str(tmp_path))
    assert r.returncode == 2 and "no finished optimisation" in r.stderr


def test_resume_after_sigkill_redoes_nothing_finished_and_ends_as_an_uninterrupted_study(tiny_study, tmp_path):
    out = tmp_path / "k"
    cmd = [sys.executable, "-m", "train.speed_study", *TINY, "--repeats", "1", "--out", str(out)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    ckpt = out / "v1.60_r1" / "checkpoint.pkl"     # the second optimisation's first checkpoint
    deadline = time.monotonic() + 180
    while not ckpt.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    still_running = proc.poll() is None
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert still_running and ckpt.exists(), "the study ended before its second optimisation could be killed"
    assert not (out / "v1.60_r1" / RESULT_FILE).exists()
    first = (out / "v1.40_r1" / RESULT_FILE).stat().st_mtime_ns
    r = _cli("-m", "train.speed_study", *TINY, "--repeats", "1", "--out", str(out), "--resume")
    assert r.returncode == 0, r.stderr[-3000:]
    assert "[1/2 v1.40_r1] finished before, skipped" in r.stderr
    assert "resumed" in r.stderr and "at generation" in r.stderr
    assert (out / "v1.40_r1" / RESULT_FILE).stat().st_mtime_ns == first
    resumed = json.loads((out / "v1.60_r1" / RESULT_FILE).read_text())
    reference = json.loads((tiny_study / "v1.60_r1" / RESULT_FILE).read_text())   # same seed, never killed
    assert resumed["values"] == reference["values"]
    assert resumed["budget_used"]["n_evals"] == reference["budget_used"]["n_evals"]
    assert resumed["measured_speed"] == reference["measured_speed"]
