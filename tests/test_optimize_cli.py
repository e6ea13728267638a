"""``python -m train.optimize``: argument checks (exit code 2), outputs of a run, resume; a tiny real-simulator run."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from baselines.optim.checkpoint import CHECKPOINT_NAME, load_checkpoint
from baselines.optim.logs import CSV_NAME
from coman_run_env.body.physics import PROFILES
from coman_run_env.params import ControllerParams
from train.optimize import build_parser, main, parse_speeds

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "assets" / "params" / "paper.json"
ANALYTIC = ["--objective", "analytic:sphere", "--no-progress", "--log-level", "WARNING"]


def exit_code(argv: list[str]) -> int:
    with pytest.raises(SystemExit) as e:
        main(argv)
    return e.value.code


# --- speeds --------------------------------------------------------------------------------------------------------
def test_speed_range_is_inclusive_of_both_ends():
    speeds = parse_speeds("1.3:1.7:0.05")
    assert len(speeds) == 9 and speeds[0] == 1.3 and speeds[-1] == 1.7
    assert speeds[1] == 1.35


def test_speed_lists_and_single_speeds():
    assert parse_speeds("1.3,1.5") == (1.3, 1.5)
    assert parse_speeds("1.45") == (1.45,)


@pytest.mark.parametrize("bad", ["", "1.7:1.3:0.05", "1.3:1.7:0", "1.3:1.7", "a,b", "-1.0", "1.3,nan", " , "])
def test_bad_speed_text_is_refused(bad):
    with pytest.raises(ValueError):
        parse_speeds(bad)


# --- bad input → exit code 2 ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [
    ["--space", "everything"],
    ["--speeds", ""],
    ["--speeds", "1.7:1.3:0.05"],
    ["--budget-evals", "0"],
    ["--budget-evals", "-5"],
    ["--budget-sim-seconds", "0"],
    ["--space", "reduced", "--speeds", "1.3,1.5"],
    ["--popsize", "1"],
    ["--workers", "many"],
    ["--seeds-per-eval", "0"],
    ["--random-commands", "-1"],
    ["--duration", "-1"],
    ["--algo", "de"],
    ["--objective", "analytic:nope"],
    ["--eval-timeout", "soon"],
    ["--timestep", "3e-4"],
    ["--timestep", "fine"],
])
def test_bad_arguments_exit_with_code_2(tmp_path, argv, capsys):
    assert exit_code(["--out", str(tmp_path / "run"), *argv]) == 2
    assert "error:" in capsys.readouterr().err


def test_missing_or_malformed_init_file_exits_with_code_2(tmp_path, capsys):
    assert exit_code(["--out", str(tmp_path / "a"), "--params", str(tmp_path / "missing.json")]) == 2
    assert "--params" in capsys.readouterr().err
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    assert exit_code(["--out", str(tmp_path / "b"), "--params", str(broken)]) == 2
    assert "not valid JSON" in capsys.readouterr().err


def test_real_command_line_exits_with_code_2_on_bad_input(tmp_path):
    r = subprocess.run([sys.executable, "-m", "train.optimize", "--out", str(tmp_path), "--space", "nope"],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "invalid choice" in r.stderr


def test_help_documents_every_option():
    text = build_parser().format_help()
    for opt in ("--algo", "--space", "--speeds", "--duration", "--seeds-per-eval", "--budget-evals",
                "--budget-sim-seconds", "--popsize", "--workers", "--dask-address", "--seed", "--params", "--fidelity",
                "--torque-noise", "--no-torque-noise", "--stim-noise", "--training-ground", "--out", "--resume",
                "--eval-timeout", "--objective", "--sigma0", "--omega", "--random-commands"):
        assert opt in text, opt
    r = subprocess.run([sys.executable, "-m", "train.optimize", "--help"], cwd=ROOT, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0 and "--budget-sim-seconds" in r.stdout


# --- a run through the command line (analytic objective behind a real search space) ----------------------------------
def _tb_scalars(folder: Path) -> set[str]:
    from tensorboard.backend.event_processing.event_file_loader import EventFileLoader

    tags = set()
    for f in folder.glob("events.out.tfevents*"):
        for ev in EventFileLoader(str(f)).Load():
            for v in ev.summary.value:
                tags.add(v.tag)
    return tags


def test_best_params_record_the_physics_step_they_were_optimised_at(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["--algo", "cma", "--space", "reduced", "--speeds", "1.4", "--budget-evals", "8", "--popsize", "4",
            "--workers", "0", "--params", str(PAPER), "--timestep", "1.25e-4", "--out", str(out), *ANALYTIC]
    assert main(argv) == 0
    capsys.readouterr()
    best = ControllerParams.load(out / "best.json", fidelity="paper")
    assert best.provenance["physics_step_s"] == 1.25e-4 and best.physics_step == 1.25e-4


def test_a_set_optimised_at_the_default_step_records_that_step_not_its_starts(tmp_path, capsys):
    start = ControllerParams.load(PAPER, fidelity="paper").with_options(physics_step=1.25e-4)
    start.save(tmp_path / "start.json")
    out = tmp_path / "run"
    argv = ["--algo", "cma", "--space", "reduced", "--speeds", "1.4", "--budget-evals", "8", "--popsize", "4",
            "--workers", "0", "--params", str(tmp_path / "start.json"), "--out", str(out), *ANALYTIC]
    assert main(argv) == 0
    capsys.readouterr()
    default = PROFILES["paper"]["timestep"]
    assert ControllerParams.load(out / "best.json", fidelity="paper").physics_step == default
    from train.export import main as export_main
    assert export_main([str(out), "--what", "mean", "--out", str(tmp_path / "mean.json")]) == 0
    assert ControllerParams.load(tmp_path / "mean.json", fidelity="paper").physics_step == default


def test_cli_run_writes_checkpoint_csv_tensorboard_and_best_params(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["--algo", "cma", "--space", "reduced", "--speeds", "1.4", "--budget-evals", "40", "--popsize", "8",
            "--workers", "2", "--params", str(PAPER), "--seed", "3", "--out", str(out), *ANALYTIC]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    state = load_checkpoint(out / CHECKPOINT_NAME)
    assert state.n_evals == summary["n_evals"] == 40 and state.generation == 5
    rows = list(csv.DictReader(open(out / CSV_NAME)))
    assert len(rows) == 40 and {"u_tau", "p_tau", "value", "fitness"} <= set(rows[0])
    assert {"fitness/best", "fitness/mean", "fitness/worst", "best_components/value",
            "throughput/evals_per_s", "throughput/sim_s_per_s"} <= _tb_scalars(out / "tensorboard")
    best = ControllerParams.load(out / "best.json", fidelity="paper")
    prov = best.provenance
    assert prov["algorithm"] == "cma" and prov["seed"] == 3 and prov["fidelity"] == "paper"
    assert prov["budget"] == {"evals": 40, "sim_seconds": None} and prov["final"] is True
    assert prov["git_commit"] and prov["date"] and prov["fitness"] == pytest.approx(summary["best_fitness"])
    assert prov["space"] == "reduced" and prov["speeds"] == [1.4]
    assert prov["physics_step_s"] == 62.5e-6 and prov["pso_constants"] is None
    # an existing run is not overwritten, and resuming it with a larger budget continues it
    assert exit_code(argv) == 2
    argv_more = [a if a != "40" else "64" for a in argv]
    assert main([*argv_more, "--resume"]) == 0
    state = load_checkpoint(out / CHECKPOINT_NAME)
    assert state.n_evals == 64 and len(list(csv.DictReader(open(out / CSV_NAME)))) == 64
    # resuming with other settings is refused
    assert exit_code([*[a if a != "3" else "4" for a in argv_more], "--resume"]) == 2


def test_cli_runs_on_a_dask_scheduler_address(tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cl:
        argv = ["--algo", "pso", "--space", "tracking", "--speeds", "1.3,1.5", "--budget-evals", "12", "--popsize",
                "6", "--dask-address", cl.scheduler_address, "--out", str(tmp_path / "run"), *ANALYTIC]
        assert main(argv) == 0
    state = load_checkpoint(tmp_path / "run" / CHECKPOINT_NAME)
    assert state.n_evals == 12 and all(r.ok for r in state.records)
    assert "dask" in json.loads((tmp_path / "run" / "summary.json").read_text())["pool"]


def test_unreachable_dask_scheduler_exits_with_code_2(tmp_path, capsys):
    pytest.importorskip("distributed")
    import dask

    argv = ["--dask-address", "tcp://127.0.0.1:9", "--budget-evals", "4", "--out", str(tmp_path / "run"), *ANALYTIC]
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert exit_code(argv) == 2
    assert "--dask-address" in capsys.readouterr().err


# --- the real simulator --------------------------------------------------------------------------------------------
def test_tiny_real_run_writes_outputs_and_resumes(tmp_path):
    # A simulator error fails this test (non-zero exit of the command, with its stderr), it never skips it.
    out = tmp_path / "real"
    base = [sys.executable, "-m", "train.optimize", "--algo", "pso", "--space", "reduced", "--speeds", "1.5",
            "--duration", "1.0", "--popsize", "4", "--workers", "2", "--params", str(PAPER), "--out", str(out),
            "--no-progress", "--random-commands", "1"]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([*base, "--budget-evals", "8"], cwd=ROOT, env=env, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    state = load_checkpoint(out / CHECKPOINT_NAME)
    assert state.generation == 2 and state.n_evals == 8
    assert all(rec.ok for rec in state.records), [rec.reason for rec in state.records if not rec.ok]
    assert state.sim_seconds > 0
    assert len(list(csv.DictReader(open(out / CSV_NAME)))) == 8
    assert list((out / "tensorboard").glob("events.out.tfevents*"))
    best = ControllerParams.load(out / "best.json", fidelity="paper")
    assert best.provenance["algorithm"] == "pso" and best.provenance["duration_s"] == 1.0
    assert best.provenance["random_commands"] == 1
    # the run's own population, not the repository constants' 50
    assert best.provenance["popsize"] == 4 and "popsize" not in best.provenance["pso_constants"]
    r = subprocess.run([*base, "--budget-evals", "12", "--resume"], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert load_checkpoint(out / CHECKPOINT_NAME).n_evals == 12


def test_export_writes_the_cma_mean_of_a_full_space_run(tmp_path):
    from train.export import main as export_main

    out = tmp_path / "run"
    argv = ["--algo", "cma", "--space", "full", "--speeds", "1.3,1.6", "--budget-evals", "16", "--popsize", "8",
            "--workers", "0", "--params", str(PAPER), "--seed", "4", "--sigma0", "0.05", "--out", str(out), *ANALYTIC]
    assert main(argv) == 0
    state = load_checkpoint(out / CHECKPOINT_NAME)
    assert state.spec["space"] == "full" and list(state.spec["speeds"]) == [1.3, 1.6]
    assert export_main([str(out), "--what", "mean", "--out", str(tmp_path / "mean.json")]) == 0
    mean = ControllerParams.load(tmp_path / "mean.json", fidelity="paper")
    assert mean.provenance["what"] == "cma-es mean" and mean.provenance["generation"] == 2
    assert mean.provenance["physics_step_s"] == 62.5e-6       # from run.json: the profile's step, no --timestep
    paper = ControllerParams.load(PAPER)
    moved = [n for n in paper.names() if mean[n] != paper[n]]
    assert moved and set(moved) <= set(state.config.names)      # only the searched coordinates move
    assert export_main([str(out), "--what", "best", "--out", str(tmp_path / "best.json")]) == 0
    assert ControllerParams.load(tmp_path / "best.json", fidelity="paper").provenance["space"] == "full"


def test_the_contact_state_reaches_every_run_and_the_provenance_and_leaves_old_identities_alone(tmp_path, capsys):
    from baselines.optim.tasks import EvalSpec

    assert EvalSpec().physics_kwargs() == {} and "contact_state" not in EvalSpec().identity()
    spec = EvalSpec(timestep=1.25e-4, contact_state="last_stage")
    assert spec.physics_kwargs() == {"timestep": 1.25e-4, "contact_state": "last_stage"}
    assert spec.identity()["contact_state"] == "last_stage"
    out = tmp_path / "run"
    argv = ["--algo", "cma", "--space", "reduced", "--speeds", "1.4", "--budget-evals", "4", "--popsize", "4",
            "--workers", "0", "--params", str(PAPER), "--timestep", "1.25e-4", "--contact-state", "last_stage",
            "--out", str(out), *ANALYTIC]
    assert main(argv) == 0
    capsys.readouterr()
    best = ControllerParams.load(out / "best.json", fidelity="paper")
    assert best.provenance["contact_state"] == "last_stage" and best.provenance["physics_step_s"] == 1.25e-4
