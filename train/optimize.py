"""Optimise the controller's parameters with PSO or CMA-ES: ``python -m train.optimize --help``.

Examples::

    # the paper's multi-speed tuning problem, PSO with the repository's constants, 4 local workers
    python -m train.optimize --algo pso --space tracking --speeds 1.3:1.7:0.05 --workers 4 \\
        --params paper --budget-evals 5000 --out runs/optimize/pso_tracking
    # same command with --resume continues after a crash or a kill
    # a reduced 11-parameter run at 1.4 m/s with CMA-ES on a dask cluster
    python -m train.optimize --algo cma --space reduced --speeds 1.4 --dask-address tcp://10.0.0.1:8786 \\
        --budget-sim-seconds 2e6 --out runs/cma_reduced_1.4

Outputs in ``--out`` (default ``runs/optimize/ALGO_SPACE_sSEED``): ``checkpoint.pkl`` (after every generation),
``evaluations.csv`` (every evaluation), ``tensorboard/`` (per-generation curves), ``best.json`` (best parameter set so
far, with provenance), ``summary.json`` (at the end), ``run.json`` (the command line), ``optimize.log``.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import logging
import math
import os
import signal
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

from baselines.command_line import RUNS, add_workers_argument, load_params
from baselines.optim.analytic import AnalyticObjective
from baselines.optim.backends import ALGORITHMS, CMA_DEFAULTS, PAPER_RUN, PSO_REPOSITORY, PSOConstants, default_popsize
from baselines.optim.checkpoint import atomic_write_text
from baselines.optim.loop import Best, Budget, OptimizerConfig, ResumeMismatch, RunState, run_optimization
from baselines.optim.objectives import SIM_OBJECTIVES
from baselines.optim.pool import MP_CONTEXTS, EvaluationPool
from baselines.optim.spaces import DEFAULT_SPEED, SINGLE_SPEED_SPACES, SPACES, make_space
from baselines.optim.tasks import EvalSpec
from coman_run_env.body.physics import PROFILES, timestep_argument
from coman_run_env.task.speed_profiles import parse_speeds  # noqa: F401  (re-exported: the CLI and its tests use it)

log = logging.getLogger("train.optimize")

TRACKING_SPEEDS = "1.3:1.7:0.05"
"""Default speed sweep of the tracking space: the paper-era code's 1.30 … 1.70 m/s (docs/optimizers.md#pso)."""
EVAL_TIMEOUT_BASE_S = 120.0
EVAL_TIMEOUT_PER_SIM_S = 20.0
"""``--eval-timeout auto`` = 120 s + 20 × the nominal simulated seconds of one evaluation (a hang detector that
allows a simulator 20 × slower than real time)."""


def git_commit() -> dict[str, Any]:
    """Commit of the code that ran (and whether the tree had uncommitted changes)."""
    root = Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                                timeout=10, check=True).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                                    capture_output=True, text=True, timeout=10).stdout.strip())
        return {"commit": commit, "dirty": dirty}
    except (OSError, subprocess.SubprocessError):
        return {"commit": "unknown", "dirty": None}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m train.optimize",
        description="Optimise the neuromuscular controller's parameters with PSO (nevergrad ConfPSO, the original "
                    "repository's constants) or CMA-ES (pycma), on [0,1]-normalised parameters, maximising the "
                    "paper's fitness (or, with --objective survival, a survival score). Resumable: a checkpoint is "
                    "written after every generation.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    _add_optimiser_arguments(p.add_argument_group("optimiser"))
    _add_budget_arguments(
        p.add_argument_group("budget (checked before each generation; the run may exceed it by < 1 generation)"))
    _add_problem_arguments(p.add_argument_group("problem"))
    _add_execution_arguments(p.add_argument_group("execution"))
    _add_output_arguments(p.add_argument_group("output"))
    return p


def _add_optimiser_arguments(g: argparse._ArgumentGroup) -> None:
    g.add_argument("--algo", choices=ALGORITHMS, default="pso",
                   help="pso: nevergrad ConfPSO with omega/phi_p/phi_g below; cma: pycma CMA-ES")
    g.add_argument("--popsize", type=int, default=None,
                   help=f"population per generation (default: {PSO_REPOSITORY.popsize} for pso, as the repository's "
                        f"PSO; 4 + 3 ln(n) for cma; the paper's run used {PAPER_RUN.particles} particles)")
    g.add_argument("--seed", type=int, default=0, help="run seed: optimiser RNG and every evaluation's seeds")
    g.add_argument("--sigma0", type=float, default=CMA_DEFAULTS.sigma0,
                   help="cma: initial step, in [0,1] units (--sigma-scale unit) or as a share of each coordinate's "
                        "natural scale (--sigma-scale natural)")
    g.add_argument("--sigma-scale", choices=("unit", "natural"), default="unit",
                   help="cma: unit = the same initial step in every [0,1] coordinate; natural = per-coordinate steps "
                        "of the same relative size (SearchSpace.natural_steps of the --params set; not in the paper)")
    g.add_argument("--omega", type=float, default=PSO_REPOSITORY.omega, help="pso: inertia")
    g.add_argument("--phi-p", type=float, default=PSO_REPOSITORY.phi_p, help="pso: particle-best weight")
    g.add_argument("--phi-g", type=float, default=PSO_REPOSITORY.phi_g, help="pso: swarm-best weight")
    g.add_argument("--params", default=None, metavar="NAME|PATH",
                   help="parameter set (a shipped name such as paper or tracking, or a file): the base set for "
                        "the parameters not searched, and the warm start (the CMA-ES mean / one PSO particle of "
                        "the first generation). Default: base = the paper set, no warm start")


def _add_budget_arguments(g: argparse._ArgumentGroup) -> None:
    g.add_argument("--budget-evals", type=int, default=None,
                   help=f"evaluations (default, if no budget is given: {PAPER_RUN.generations} generations)")
    g.add_argument("--budget-sim-seconds", type=float, default=None, help="simulated seconds")


def _add_problem_arguments(g: argparse._ArgumentGroup) -> None:
    g.add_argument("--space", choices=SPACES, default="tracking",
                   help="initial: all optimised parameters + Table I initial state, one speed; tracking: the 20 "
                        "speed-law coefficients + theta_ref, phi_h_ref, k_phi_k over a list of speeds; full: the "
                        "initial space's coordinates over a list of speeds; reduced: the 11 "
                        "Fig. 2 quantities at one speed; robust: the tracking coordinates + 6 stance-preparation / "
                        "swing-initiation reflexes (d_sp with its widened bound) over a list of speeds")
    g.add_argument("--speeds", default=None,
                   help=f"target speeds [m/s]: START:STOP:STEP (inclusive), a comma list, or one value. Default: "
                        f"{TRACKING_SPEEDS} for tracking, full and robust, {DEFAULT_SPEED} for the single-speed spaces")
    g.add_argument("--duration", type=float, default=70.0, help="simulated seconds per run")
    g.add_argument("--random-commands", type=int, default=0,
                   help="per seed, also run this many seeded piecewise-random commands in [1.25, 1.7] m/s over "
                        "--duration and average them with the --speeds runs into the fitness (not in the paper: a "
                        "speed-tracking robustness objective); with --objective stress, this many stress commands "
                        "(1.4-1.7 m/s, holds of 1-3 s, ramps of 0.3 m/s^2)")
    g.add_argument("--seeds-per-eval", type=int, default=1,
                   help="noise seeds per evaluation (each runs every speed); the fitness is the mean over runs")
    g.add_argument("--common-seeds", action="store_true",
                   help="every candidate of a generation runs the same seeds (common random numbers; the seeds "
                        "change between generations): ranks candidates of a noisy objective on the same noise")
    g.add_argument("--fidelity", choices=("paper", "fast"), default="paper", help="simulator fidelity profile")
    g.add_argument("--timestep", type=timestep_argument, default=None, metavar="SECONDS",
                   help="physics step [s], dividing 1 ms (default: the fidelity profile's)")
    g.add_argument("--contact-state", choices=("accepted", "last_stage"), default=None,
                   help="contact-state arrangement: accepted state or last RK4 stage (default: the profile's)")
    g.add_argument("--torque-noise", action=argparse.BooleanOptionalAction, default=True,
                   help="torque-sensor noise (on in the paper's runs)")
    g.add_argument("--stim-noise", action=argparse.BooleanOptionalAction, default=False,
                   help="the original optimisation's +-5%% muscle stimulation noise")
    g.add_argument("--training-ground", action=argparse.BooleanOptionalAction, default=False,
                   help="the original optimisation's growing ground bumps after 10 s")
    g.add_argument("--objective", default="sim",
                   help="sim (the simulator, maximising the paper's fitness), survival (the same runs scored by the "
                        "share of the horizon survived less a penalty for a constant command run more than 0.025 "
                        "m/s off its speed; coman_run_env.task.robustness; not in the paper), stress (per seed the "
                        "--speeds runs and --random-commands stress-command runs, scored 1 - mean(RMS + 0.1 x "
                        "irregular-stride share), falls costing 0.5 m/s per share of the horizon lost; "
                        "coman_run_env.task.stress; not in the paper), or analytic:sphere / analytic:noisy_sphere "
                        "(cheap test functions of the unit vector, for testing and benchmarking this machinery)")


def _add_execution_arguments(g: argparse._ArgumentGroup) -> None:
    add_workers_argument(g)
    g.add_argument("--dask-address", default=None,
                   help="dask.distributed scheduler (tcp://host:8786); start workers with --nthreads 1")
    g.add_argument("--mp-context", choices=MP_CONTEXTS, default="spawn", help="process start method (never fork)")
    g.add_argument("--eval-timeout", default="auto",
                   help="wall-clock seconds per evaluation attempt before it is killed and retried; auto = "
                        f"{EVAL_TIMEOUT_BASE_S:g} + {EVAL_TIMEOUT_PER_SIM_S:g} x simulated seconds per evaluation; "
                        "0 = none")


def _add_output_arguments(g: argparse._ArgumentGroup) -> None:
    g.add_argument("--out", type=Path, default=None,
                   help="run folder (checkpoint, CSV, TensorBoard, best.json); default runs/optimize/ALGO_SPACE_sSEED")
    g.add_argument("--resume", action="store_true",
                   help="continue from --out/checkpoint.pkl (same settings required; budgets may grow); starts "
                        "afresh if there is no checkpoint yet")
    g.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True, help="tqdm progress bar")
    g.add_argument("--tensorboard", action=argparse.BooleanOptionalAction, default=True, help="TensorBoard logs")
    g.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"))


def _validate(p: argparse.ArgumentParser, a: argparse.Namespace) -> dict[str, Any]:
    """Check the arguments; return derived settings. Errors go through ``p.error`` (exit code 2)."""
    try:
        speeds = parse_speeds(a.speeds if a.speeds is not None
                              else (TRACKING_SPEEDS if a.space not in SINGLE_SPEED_SPACES else str(DEFAULT_SPEED)))
    except ValueError as e:
        p.error(f"--speeds: {e}")
    if a.space in SINGLE_SPEED_SPACES and len(speeds) != 1:
        p.error(f"--space {a.space} is evaluated at one target speed; got {len(speeds)} speeds")
    if a.budget_evals is not None and a.budget_evals <= 0:
        p.error(f"--budget-evals must be > 0, got {a.budget_evals}")
    if a.budget_sim_seconds is not None and not a.budget_sim_seconds > 0:
        p.error(f"--budget-sim-seconds must be > 0, got {a.budget_sim_seconds}")
    if a.popsize is not None and a.popsize < 2:
        p.error(f"--popsize must be >= 2, got {a.popsize}")
    if not (math.isfinite(a.duration) and a.duration > 0):
        p.error(f"--duration must be > 0, got {a.duration}")
    if a.random_commands < 0:
        p.error(f"--random-commands must be >= 0, got {a.random_commands}")
    if a.seeds_per_eval < 1:
        p.error(f"--seeds-per-eval must be >= 1, got {a.seeds_per_eval}")
    if a.seed < 0:
        p.error(f"--seed must be >= 0, got {a.seed}")
    if not a.sigma0 > 0:
        p.error(f"--sigma0 must be > 0, got {a.sigma0}")
    workers = a.workers
    if a.objective not in SIM_OBJECTIVES:
        try:
            AnalyticObjective.parse(a.objective)
        except ValueError as e:
            p.error(f"--objective: {e}")
    if a.eval_timeout == "auto":
        timeout: float | None = None  # filled in once the spec is known
    else:
        try:
            timeout = float(a.eval_timeout)
        except ValueError:
            p.error(f"--eval-timeout must be auto or a number of seconds, got {a.eval_timeout!r}")
        if not timeout >= 0:
            p.error(f"--eval-timeout must be >= 0, got {a.eval_timeout!r}")
        timeout = timeout or None

    init = None
    if a.params is not None:
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                init = load_params(a.params, fidelity=a.fidelity)
            for w in caught:
                log.warning("--params: %s", w.message)
        except (OSError, ValueError) as e:
            p.error(f"--params: cannot read {a.params}: {e}")
    return {"speeds": speeds, "workers": workers, "timeout": timeout, "init": init}


def physics_step(spec: EvalSpec) -> float:
    """The physics step [s] the run's evaluations use: ``spec.timestep``, or else the fidelity profile's."""
    return float(PROFILES[spec.fidelity]["timestep"] if spec.timestep is None else spec.timestep)


def contact_state(spec: EvalSpec) -> str:
    """The contact-state arrangement the run's evaluations use: ``spec.contact_state``, or else the profile's."""
    return str(PROFILES[spec.fidelity].get("contact_state", "accepted") if spec.contact_state is None
               else spec.contact_state)


def _provenance(a: argparse.Namespace, spec: EvalSpec, cfg: OptimizerConfig, budget: Budget, best: Best,
                state: RunState, final: bool, git: dict[str, Any], command: list[str]) -> dict[str, Any]:
    return {
        "created_by": "train.optimize",
        "algorithm": cfg.algo,
        # the PSO constants without their popsize field (the repository's 50): the run's own is "popsize" below
        "pso_constants": ({k: v for k, v in cfg.pso._asdict().items() if k != "popsize"} if cfg.algo == "pso"
                          else None),
        "cma_sigma0": cfg.sigma0 if cfg.algo == "cma" else None,
        "cma_sigma_scale": a.sigma_scale if cfg.algo == "cma" else None,
        "popsize": cfg.population,
        "seed": cfg.seed,
        "budget": {"evals": budget.evals, "sim_seconds": budget.sim_seconds},
        "fidelity": spec.fidelity,
        # the physics step the set was optimised at [s]: the profile's unless --timestep
        "physics_step_s": physics_step(spec),
        "contact_state": contact_state(spec),
        "objective": spec.objective,
        "space": spec.space,
        "speeds": list(spec.speeds),
        "duration_s": spec.duration,
        "seeds_per_eval": cfg.seeds_per_eval,
        "common_seeds": cfg.common_seeds,
        "random_commands": spec.random_commands,
        "run_conditions": {"torque_noise": spec.torque_noise, "stim_noise": spec.stim_noise,
                           "training_ground": spec.training_ground},
        "init": a.params,
        "git_commit": git["commit"],
        "git_dirty": git["dirty"],
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "fitness": best.fitness,
        "components": best.components,
        "found_at": {"generation": best.generation, "index": best.index, "seeds": list(best.seeds)},
        "unit_x": [float(v) for v in best.x],
        "n_evals": state.n_evals,
        "generations": state.generation,
        "sim_seconds": state.sim_seconds,
        "final": final,
        "stop_reason": state.stop_reason if final else None,
        "command": " ".join(command),
    }


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    a = parser.parse_args(argv)
    logging.basicConfig(level=getattr(logging, a.log_level), format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    d = _validate(parser, a)
    space, spec, cfg, budget, timeout = _problem(parser, a, d)
    out, fh, git, command = _open_run_folder(parser, a, spec, argv)

    def save_best(best: Best, state: RunState, final: bool) -> None:
        params = space.to_params(best.x).with_options(physics_step=physics_step(spec))   # the step it was made at
        tmp = out / ".best.json.tmp"
        params.save(tmp, provenance=_provenance(a, spec, cfg, budget, best, state, final, git, command))
        os.replace(tmp, out / "best.json")

    state = _optimise(parser, a, d["workers"], space, spec, cfg, budget, timeout, out, fh, save_best)
    if state.best is not None:
        log.info("best fitness %.6g (generation %d, index %d) -> %s", state.best.fitness, state.best.generation,
                 state.best.index, out / "best.json")
        comps = ", ".join(f"{k}={v:.4g}" for k, v in state.best.components.items())
        log.info("components: %s", comps)
    print(json.dumps({"best_fitness": None if state.best is None else state.best.fitness,
                      "n_evals": state.n_evals, "generations": state.generation,
                      "sim_seconds": state.sim_seconds, "stop_reason": state.stop_reason,
                      "best": str(out / "best.json")}))
    return 0


def _problem(parser: argparse.ArgumentParser, a: argparse.Namespace,
             d: dict[str, Any]) -> tuple[Any, EvalSpec, OptimizerConfig, Budget, float | None]:
    """The search space, the evaluation spec, the optimiser settings, the budget and the evaluation timeout [s]."""
    space = make_space(a.space, base=d["init"], speed=d["speeds"][0] if a.space in SINGLE_SPEED_SPACES else None,
                       fidelity=a.fidelity)
    base = space.base.to_dict()
    base["provenance"] = {}
    spec = EvalSpec(objective=a.objective, space=a.space, base_params=base, space_speed=space.speed,
                    speeds=d["speeds"], duration=float(a.duration), fidelity=a.fidelity,
                    torque_noise=a.torque_noise, stim_noise=a.stim_noise, training_ground=a.training_ground,
                    random_commands=a.random_commands, timestep=a.timestep, contact_state=a.contact_state)
    x0 = None
    if d["init"] is not None:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            x0 = tuple(float(v) for v in space.to_unit(d["init"]))
        for w in caught:
            log.warning("warm start: %s", w.message)
    stds = None
    if a.sigma_scale == "natural":
        if a.algo != "cma":
            parser.error("--sigma-scale natural applies to --algo cma only")
        stds = tuple(float(v) for v in space.natural_steps(d["init"]))
    try:
        cfg = OptimizerConfig(algo=a.algo, dim=space.dim, seed=a.seed, popsize=a.popsize,
                              seeds_per_eval=a.seeds_per_eval, sigma0=a.sigma0,
                              pso=PSOConstants(a.omega, a.phi_p, a.phi_g, PSO_REPOSITORY.popsize), x0=x0,
                              names=space.names, sigma_stds=stds, common_seeds=a.common_seeds)
    except ValueError as e:
        parser.error(str(e))
    budget_evals = a.budget_evals
    if budget_evals is None and a.budget_sim_seconds is None:
        budget_evals = PAPER_RUN.generations * (a.popsize or default_popsize(a.algo, space.dim))
    budget = Budget(evals=budget_evals, sim_seconds=a.budget_sim_seconds)
    timeout = d["timeout"]
    if a.eval_timeout == "auto":
        timeout = EVAL_TIMEOUT_BASE_S + EVAL_TIMEOUT_PER_SIM_S * spec.nominal_sim_seconds(a.seeds_per_eval)
    return space, spec, cfg, budget, timeout


def _open_run_folder(parser: argparse.ArgumentParser, a: argparse.Namespace, spec: EvalSpec,
                     argv: list[str] | None) -> tuple[Path, logging.Handler, dict[str, Any], list[str]]:
    """Create the run folder, start its log file and write ``run.json``; returns (folder, log handler, git commit,
    command line)."""
    out: Path = a.out if a.out is not None else RUNS / "optimize" / f"{a.algo}_{a.space}_s{a.seed}"
    if (out / "checkpoint.pkl").exists() and not a.resume:
        parser.error(f"{out}/checkpoint.pkl exists: add --resume to continue that run, or choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    fh = logging.FileHandler(out / "optimize.log")
    fh.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    logging.getLogger().addHandler(fh)
    git = git_commit()
    command = ["python", "-m", "train.optimize", *(sys.argv[1:] if argv is None else argv)]
    atomic_write_text(out / "run.json", json.dumps({"command": command,
                                                    "args": {k: (str(v) if isinstance(v, Path) else v)
                                                             for k, v in vars(a).items()},
                                                    "physics_step_s": physics_step(spec),
                                                    "git": git}, indent=2) + "\n")
    return out, fh, git, command


def _optimise(parser: argparse.ArgumentParser, a: argparse.Namespace, n_workers: int, space: Any, spec: EvalSpec,
              cfg: OptimizerConfig, budget: Budget, timeout: float | None, out: Path, fh: logging.Handler,
              save_best: Any) -> RunState:
    """Run the optimisation on the chosen backend (SIGTERM unwinds and keeps the checkpoint); closes ``fh``."""
    previous_sigterm = signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # unwind, keep the checkpoint
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    if a.dask_address:
        backend, workers = "dask", None
    elif n_workers == 0:
        backend, workers = "serial", None
    else:
        backend, workers = "process", n_workers
    log.info("%s on %s space (%d coordinates), popsize %d, speeds %s, budget %s", a.algo, a.space, space.dim,
             cfg.population, list(spec.speeds), budget)
    try:
        try:
            pool = EvaluationPool(backend, workers=workers, spec=spec, timeout_s=timeout,
                                  dask_address=a.dask_address, mp_context=a.mp_context)
        except (OSError, TimeoutError, ValueError) as e:
            if backend != "dask":
                raise
            parser.error(f"--dask-address: cannot use the scheduler at {a.dask_address}: {e}")
        with pool:
            log.info("evaluating on %s", pool.description)
            return run_optimization(cfg, spec, pool, out, budget, resume=a.resume, save_best=save_best,
                                    physical=space.to_physical, progress=a.progress, tensorboard=a.tensorboard)
    except ResumeMismatch as e:
        parser.error(str(e))
    finally:
        signal.signal(signal.SIGTERM, previous_sigterm)
        logging.getLogger().removeHandler(fh)
        fh.close()


if __name__ == "__main__":
    sys.exit(main())
