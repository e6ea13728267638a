"""Run the key-parameter study (the paper's Fig. 2 / Table I): ``python -m train.speed_study --help``.

Example (the full study, one worker; resumable)::

    python -m train.speed_study --speeds 1.3:1.7:0.05 --repeats 5 --algo cma --budget 5000 --workers 1 \\
        --out runs/speed_study
    # after a crash or a kill, the same command with --resume continues where it stopped

Outputs in ``--out``: ``study.json`` (settings and plan), one folder per optimisation ``v<speed>_r<repeat>/`` with the
optimisation loop's files (``checkpoint.pkl``, ``evaluations.csv``, ``best.json``, ``summary.json``), the best set as
``best_params.json`` and ``result.json`` (the 11 values, best fitness, measured speed, budget used),
``speed_study.log``. Analyse with ``python -m eval.speed_study OUT``.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import signal
import sys
import warnings
from pathlib import Path
from typing import Any

from baselines.optim.backends import ALGORITHMS, CMA_DEFAULTS
from baselines.optim.loop import ResumeMismatch
from baselines.optim.pool import EvaluationPool
from baselines.speed_study import DEFAULT_INIT, StudyRun, StudySettings, run_study, study_plan
from coman_run_env.task.speed_profiles import parse_speeds

log = logging.getLogger("train.speed_study")

REDUCED_WARNING_PREFIX = "reduced space: OPTIMIZED_PARAMS"
REDUCED_CONFLICT_NOTE = ("where a reduced-optimisation bound exceeds the ControllerParams bound of its parameter, the "
                         "intersection is searched (baselines.optim.spaces.reduced_bound_conflicts)")

EVAL_TIMEOUT_BASE_S = 120.0
EVAL_TIMEOUT_PER_SIM_S = 20.0
"""Per-evaluation hang detector: 120 s + 20 × the simulated seconds of one evaluation (as ``train.optimize``)."""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m train.speed_study",
        description="The paper's key-parameter study: from a base controller, re-optimise only the 11 key "
                    "quantities of the reduced space, --repeats times at each target speed, each in its own "
                    "resumable run folder; then analyse with python -m eval.speed_study.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--speeds", default="1.3:1.7:0.05", help="target speeds [m/s]: START:STOP:STEP, list or value")
    p.add_argument("--repeats", type=int, default=5, help="optimisations per target speed")
    p.add_argument("--algo", choices=ALGORITHMS, default="cma")
    p.add_argument("--budget", type=float, default=5000.0, help="simulated seconds per optimisation")
    p.add_argument("--duration", type=float, default=20.0, help="simulated seconds per evaluation")
    p.add_argument("--seeds-per-eval", type=int, default=1, help="noise seeds per evaluation")
    p.add_argument("--popsize", type=int, default=None, help="population (default: the loop's, 11 for cma)")
    p.add_argument("--sigma0", type=float, default=CMA_DEFAULTS.sigma0, help="cma: initial step in [0,1] units")
    p.add_argument("--seed", type=int, default=0, help="study seed (each optimisation's seed derives from it)")
    p.add_argument("--init", default=DEFAULT_INIT, help="base parameter file (frozen values and warm start)")
    p.add_argument("--fidelity", choices=("paper", "fast"), default="paper")
    p.add_argument("--torque-noise", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument("--stim-noise", action=argparse.BooleanOptionalAction, default=True,
                   help="the original optimisations' +-5%% muscle stimulation noise")
    p.add_argument("--training-ground", action=argparse.BooleanOptionalAction, default=False,
                   help="the original optimisations' growing bumps after 10 s")
    p.add_argument("--measure-seeds", type=int, default=5, help="noise seeds of each result's speed measurement")
    p.add_argument("--measure-start", type=float, default=5.0, help="speed measured over t > this [s]")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (0: in this process)")
    p.add_argument("--dask-address", default=None, help="dask.distributed scheduler (tcp://host:8786)")
    p.add_argument("--max-runs", type=int, default=None,
                   help="stop after this many optimisations were run or resumed (finished ones do not count)")
    p.add_argument("--out", type=Path, default=Path("runs/speed_study"), help="study folder")
    p.add_argument("--resume", action="store_true", help="continue the study in --out")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=False, help="tqdm bar per run")
    p.add_argument("--tensorboard", action=argparse.BooleanOptionalAction, default=False)
    p.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"))
    return p


def settings_from_args(p: argparse.ArgumentParser, a: argparse.Namespace) -> StudySettings:
    """Validated study settings (errors through ``p.error``, exit code 2)."""
    try:
        speeds = parse_speeds(a.speeds)
    except ValueError as e:
        p.error(f"--speeds: {e}")
    if a.workers < 0:
        p.error(f"--workers must be >= 0, got {a.workers}")
    if a.max_runs is not None and a.max_runs < 1:
        p.error(f"--max-runs must be >= 1, got {a.max_runs}")
    if a.popsize is not None and a.popsize < 2:
        p.error(f"--popsize must be >= 2, got {a.popsize}")
    if not Path(a.init).is_file():
        p.error(f"--init: no such file {a.init}")
    try:
        return StudySettings(speeds=speeds, repeats=a.repeats, algo=a.algo, budget_sim_seconds=a.budget,
                             duration=a.duration, seeds_per_eval=a.seeds_per_eval, popsize=a.popsize,
                             sigma0=a.sigma0, study_seed=a.seed, fidelity=a.fidelity, torque_noise=a.torque_noise,
                             stim_noise=a.stim_noise, training_ground=a.training_ground, init=str(a.init),
                             measure_seeds=a.measure_seeds, measure_start=a.measure_start)
    except ValueError as e:
        p.error(str(e))


class _RunLabel(logging.Filter):
    """Prefixes every log line with the optimisation in progress (``[3/45 v1.40_r1]``)."""

    def __init__(self) -> None:
        super().__init__()
        self.label = ""

    def filter(self, record: logging.LogRecord) -> bool:
        if self.label and not getattr(record, "_labelled", False):
            record.msg = f"{self.label} {record.msg}"
            record._labelled = True
        return True


def _make_pool(a: argparse.Namespace, settings: StudySettings, p: argparse.ArgumentParser) -> EvaluationPool:
    timeout = EVAL_TIMEOUT_BASE_S + EVAL_TIMEOUT_PER_SIM_S * settings.duration * settings.seeds_per_eval
    if a.dask_address:
        try:
            return EvaluationPool("dask", dask_address=a.dask_address, timeout_s=timeout)
        except (OSError, TimeoutError, ValueError) as e:
            p.error(f"--dask-address: cannot use the scheduler at {a.dask_address}: {e}")
    if a.workers == 0:
        return EvaluationPool("serial")
    return EvaluationPool("process", workers=a.workers, timeout_s=timeout)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    a = parser.parse_args(argv)
    settings = settings_from_args(parser, a)
    out: Path = a.out
    if (out / "study.json").exists() and not a.resume:
        parser.error(f"{out}/study.json exists: add --resume to continue that study, or choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    fmt = logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s")
    label = _RunLabel()
    handlers: list[logging.Handler] = [logging.StreamHandler(sys.stderr), logging.FileHandler(out / "speed_study.log")]
    root = logging.getLogger()
    root.setLevel(getattr(logging, a.log_level))
    for h in handlers:
        h.setFormatter(fmt)
        h.addFilter(label)
        root.addHandler(h)
    n_total = len(study_plan(settings))

    def on_event(kind: str, run: StudyRun, rec: Any) -> None:
        label.label = f"[{run.index + 1}/{n_total} {run.name}]"
        if kind == "skip":
            log.info("finished before, skipped")
        elif kind == "start":
            log.info("target %.2f m/s, repeat %d, seed %d: running (resumes its checkpoint if any)",
                     run.speed, run.repeat, run.seed)
        else:
            log.info("done: best fitness %.6g, measured speed %.4f m/s, %.0f simulated s in %.0f s",
                     rec["best_fitness"], rec["measured_speed"] or math.nan, rec["budget_used"]["sim_seconds"],
                     rec["budget_used"]["wall_seconds"])

    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    log.info("reduced space: %s", REDUCED_CONFLICT_NOTE)
    # the space warns about these bound intersections at every space it builds: said once above (worker processes
    # still print it once per optimisation: PYTHONWARNINGS cannot match a message that contains a colon)
    warnings.filterwarnings("ignore", message=REDUCED_WARNING_PREFIX, category=UserWarning)
    previous = signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # unwind: checkpoints are kept
    log.info("study of %d optimisations (%d speeds x %d repeats), %s, %g simulated s each, in %s", n_total,
             len(settings.speeds), settings.repeats, settings.algo, settings.budget_sim_seconds, out)
    try:
        with _make_pool(a, settings, parser) as pool:
            records = run_study(settings, out, pool, resume=a.resume, max_runs=a.max_runs, progress=a.progress,
                                tensorboard=a.tensorboard, on_event=on_event)
    except (ResumeMismatch, ValueError, FileExistsError) as e:
        parser.error(str(e))
    finally:
        signal.signal(signal.SIGTERM, previous)
        for h in handlers:
            root.removeHandler(h)
            h.close()
    print(f"{len(records)}/{n_total} optimisations finished in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
