"""The key-parameter study (the paper's Fig. 2 / Table I): reduced optimisations at several target speeds, repeated.

From a base controller optimised at one speed (``assets/params/initial_1p5.json``), every parameter is frozen and only
the 11 key quantities of the ``reduced`` search space (τ, k_HFL,1, k_HFL,2, k_HAM, G_VAS, G_SOL, G_GAS, G_S-T, θ_ref,
φ_h,ref, k_φ,k; ``baselines.optim.spaces``) are re-optimised, ``repeats`` times at each target speed. Each
optimisation runs through the project's resumable loop (``baselines.optim.loop.run_optimization``) in its own folder
``<study>/v<speed>_r<repeat>/``. When it finishes, the best set's speed is measured (:func:`measure_speed`) and a
small ``result.json`` is written (:func:`write_result`); a study resumed later skips every optimisation that has one,
and resumes an unfinished one from its own checkpoint.

The plan (:func:`study_plan`) runs repeat 1 at every speed, then repeat 2, and so on, so that a partial study already
covers the whole speed range. Each optimisation's seed derives from the study seed, the target speed (in mm/s) and
the repeat number (:func:`~coman_run_env.seeding.derive_seed`).

Statistics (``baselines.lack_of_fit``): each parameter against the measured speed, polynomials of order 0/1/2, the
lack-of-fit F-test with the repeats' pure error, and the fitted laws written as a ``ControllerParams`` set
(:func:`laws_params`) that the ``tracking`` space can start from.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from baselines.lack_of_fit import HIGHEST_P, Groups, LackOfFit, lack_of_fit_orders, select_order
from baselines.optim.backends import ALGORITHMS, CMA_DEFAULTS
from baselines.optim.checkpoint import atomic_write_text
from baselines.optim.loop import Budget, OptimizerConfig, RunState, run_optimization
from baselines.optim.pool import EvaluationPool
from baselines.optim.spaces import SearchSpace, make_space
from baselines.optim.tasks import EvalSpec
from coman_run_env.params import REDUCED_BOUNDS, SPEED_LAWS, ControllerParams
from coman_run_env.seeding import derive_seed
from coman_run_env.validation import check_choice

log = logging.getLogger(__name__)

KEY_PARAMS: tuple[str, ...] = tuple(b.name for b in REDUCED_BOUNDS)
"""The 11 key quantities, in the reduced space's coordinate order."""
CONSTANT_PARAMS: tuple[str, ...] = ("theta_ref", "phi_h_ref", "k_phi_k")
LAW_BY_NAME = {law.name: law for law in SPEED_LAWS}
PAPER_ORDER_OVERRIDES: Mapping[str, int] = {"phi_h_ref": 0}
"""Orders the paper chose against the highest-p rule: φ_h,ref, order 0 although order 2 has the highest p."""
STUDY_FILE = "study.json"
RESULT_FILE = "result.json"
DEFAULT_INIT = "assets/params/initial_1p5.json"
MIN_REPEATS = 2
"""A target speed enters the statistics once this many of its repeats have finished (pure error needs two)."""


@dataclass(frozen=True)
class StudySettings:
    """Everything that defines a study (all of it but the budget must match on resume).

    Attributes:
        speeds: target speeds [m/s].
        repeats: optimisations per target speed.
        algo: ``"cma"`` or ``"pso"``.
        budget_sim_seconds: simulated seconds per optimisation (checked before each generation).
        duration: simulated seconds per evaluation run.
        seeds_per_eval: noise seeds per evaluation.
        popsize, sigma0: optimiser settings (``None`` popsize: the loop's default).
        study_seed: the seed every optimisation's seed derives from.
        fidelity, torque_noise, stim_noise, training_ground: evaluation conditions of the optimisations.
        init: the base parameter file (frozen values, warm start).
        measure_seeds, measure_start: the speed measurement of each result (:func:`measure_speed`).
    """

    speeds: tuple[float, ...]
    repeats: int = 5
    algo: str = "cma"
    budget_sim_seconds: float = 5000.0
    duration: float = 20.0
    seeds_per_eval: int = 1
    popsize: int | None = None
    sigma0: float = CMA_DEFAULTS.sigma0
    study_seed: int = 0
    fidelity: str = "paper"
    torque_noise: bool = True
    stim_noise: bool = True
    training_ground: bool = False
    init: str = DEFAULT_INIT
    measure_seeds: int = 5
    measure_start: float = 5.0

    def __post_init__(self) -> None:
        if not self.speeds or not all(math.isfinite(v) and v > 0 for v in self.speeds):
            raise ValueError(f"speeds must be positive finite numbers [m/s], got {self.speeds!r}")
        if len(set(self.speeds)) != len(self.speeds):
            raise ValueError(f"speeds must be distinct, got {self.speeds!r}")
        if self.repeats < 1:
            raise ValueError(f"repeats must be >= 1, got {self.repeats}")
        check_choice("algorithm", self.algo, ALGORITHMS)
        for name in ("budget_sim_seconds", "duration", "sigma0"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v!r}")
        if self.seeds_per_eval < 1 or self.measure_seeds < 1:
            raise ValueError("seeds_per_eval and measure_seeds must be >= 1")
        if not 0 <= self.measure_start < self.duration:
            raise ValueError(f"measure_start must be in [0, duration), got {self.measure_start!r}")
        if self.study_seed < 0:
            raise ValueError(f"study_seed must be >= 0, got {self.study_seed}")

    def to_json(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["speeds"] = list(self.speeds)
        return d

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> StudySettings:
        d = dict(d)
        d["speeds"] = tuple(float(v) for v in d["speeds"])
        return cls(**d)


class StudyRun(NamedTuple):
    """One planned optimisation."""

    index: int        # position in the plan (0-based)
    speed: float      # target speed [m/s]
    repeat: int       # 1-based
    seed: int         # its optimisation seed

    @property
    def name(self) -> str:
        """Its folder name under the study folder, e.g. ``v1.45_r2``."""
        return f"v{self.speed:.2f}_r{self.repeat}"


def study_plan(settings: StudySettings) -> list[StudyRun]:
    """Every optimisation of the study, repeat-major (repeat 1 at every speed first, then repeat 2, …)."""
    out = []
    for r in range(1, settings.repeats + 1):
        for v in settings.speeds:
            out.append(StudyRun(len(out), float(v), r, derive_seed(settings.study_seed, round(v * 1000), r)))
    return out


def load_base(settings: StudySettings) -> ControllerParams:
    """The base parameter set of the study (ValueError/OSError for an unreadable file)."""
    return ControllerParams.load(settings.init, fidelity=settings.fidelity)


def reduced_space(base: ControllerParams, speed: float, fidelity: str) -> SearchSpace:
    """The reduced space at ``speed`` (its bound-intersection warning is logged once, not repeated per run)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        space = make_space("reduced", base=base, speed=speed, fidelity=fidelity)
    for w in caught:
        log.debug("%s", w.message)
    return space


def optimisation_setup(run: StudyRun, settings: StudySettings,
                       base: ControllerParams) -> tuple[SearchSpace, EvalSpec, OptimizerConfig, Budget]:
    """Space, evaluation spec, optimiser config and budget of one planned optimisation (warm start: the base)."""
    space = reduced_space(base, run.speed, settings.fidelity)
    base_dict = space.base.to_dict()
    base_dict["provenance"] = {}
    spec = EvalSpec(objective="sim", space="reduced", base_params=base_dict, space_speed=space.speed,
                    speeds=(run.speed,), duration=settings.duration, fidelity=settings.fidelity,
                    torque_noise=settings.torque_noise, stim_noise=settings.stim_noise,
                    training_ground=settings.training_ground)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # coordinates of the base outside the reduced bounds are clipped
        x0 = tuple(float(v) for v in space.to_unit(base))
    cfg = OptimizerConfig(algo=settings.algo, dim=space.dim, seed=run.seed, popsize=settings.popsize,
                          seeds_per_eval=settings.seeds_per_eval, sigma0=settings.sigma0, x0=x0, names=space.names)
    return space, spec, cfg, Budget(sim_seconds=settings.budget_sim_seconds)


def measure_speed(params: ControllerParams, speed: float, settings: StudySettings, seed: int) -> dict[str, Any]:
    """Measured speed of ``params`` at target ``speed`` [m/s]: per noise seed, the mean of the trailing 1 s mean
    forward speed over t > ``measure_start``; then the mean over the seeds that reached ``measure_start``.

    Runs: ``measure_seeds`` seeds (derived from ``seed``), ``duration`` s each, torque noise as the optimisation,
    no stimulation noise and flat ground (the conditions of the original's evaluation runs). NaN if every run fell
    before ``measure_start``.
    """
    from coman_run_env.evaluation import evaluate

    seeds = [derive_seed(seed, 7, k) for k in range(settings.measure_seeds)]
    report = evaluate(params, speeds=(speed,), seeds=seeds, duration=settings.duration, fidelity=settings.fidelity,
                      torque_noise=settings.torque_noise, stim_noise=False, training_ground=False, keep_traces=True)
    per_seed = []
    for r in report.runs:
        t, v = np.asarray(r.trace["t"]), np.asarray(r.trace["v_mean_1s"])
        sel = t > settings.measure_start
        per_seed.append(float(np.mean(v[sel])) if np.any(sel) else math.nan)
    finite = [v for v in per_seed if math.isfinite(v)]
    return {"speed": float(np.mean(finite)) if finite else math.nan, "per_seed": per_seed, "seeds": seeds,
            "n_fell": int(sum(bool(r.fell) for r in report.runs)), "sim_seconds": float(report.sim_seconds)}


def result_record(run: StudyRun, space: SearchSpace, state: RunState, measured: Mapping[str, Any]) -> dict[str, Any]:
    """The ``result.json`` content of a finished optimisation."""
    assert state.best is not None
    values = space.to_physical(state.best.x)
    return {"format": "coman-run/speed-study-result", "name": run.name, "target_speed": run.speed,
            "repeat": run.repeat, "seed": run.seed,
            "values": {n: float(v) for n, v in zip(space.names, values, strict=True)},
            "best_fitness": float(state.best.fitness), "best_components": dict(state.best.components),
            "measured_speed": measured["speed"], "measurement": dict(measured),
            "budget_used": {"sim_seconds": float(state.sim_seconds), "n_evals": int(state.n_evals),
                            "generations": int(state.generation), "wall_seconds": float(state.wall_seconds)},
            "stop_reason": state.stop_reason}


def json_safe(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by ``None`` (JSON has no NaN) and numpy scalars made floats."""
    if isinstance(obj, Mapping):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def write_result(folder: Path, record: Mapping[str, Any]) -> None:
    """Write ``result.json`` atomically (NaN written as null)."""
    atomic_write_text(folder / RESULT_FILE, json.dumps(json_safe(record), indent=2) + "\n", fsync=True)


def run_one(run: StudyRun, settings: StudySettings, base: ControllerParams, pool: EvaluationPool, study_dir: Path,
            *, progress: bool = False, tensorboard: bool = False) -> dict[str, Any]:
    """Run (or resume, or skip if finished) one planned optimisation; return its result record."""
    folder = study_dir / run.name
    if (folder / RESULT_FILE).exists():
        return json.loads((folder / RESULT_FILE).read_text())
    space, spec, cfg, budget = optimisation_setup(run, settings, base)
    state = run_optimization(cfg, spec, pool, folder, budget, resume=True, physical=space.to_physical,
                             progress=progress, tensorboard=tensorboard)
    if state.best is None:
        raise RuntimeError(f"{run.name}: the optimisation ended without a single evaluation")
    params = space.to_params(state.best.x)
    params.save(folder / "best_params.json", provenance={"created_by": "baselines.speed_study", "run": run.name,
                                                         "fitness": state.best.fitness})
    measured = measure_speed(params, run.speed, settings, run.seed)
    record = result_record(run, space, state, measured)
    write_result(folder, record)
    return record


def open_study(study_dir: Path, settings: StudySettings, resume: bool) -> None:
    """Create ``study.json``, or check it against ``settings`` when resuming (the budget may change).

    Raises FileExistsError (a study is there and ``resume`` is false) or ValueError (other settings).
    """
    path = study_dir / STUDY_FILE
    if path.exists():
        if not resume:
            raise FileExistsError(f"{path} exists: resume that study or choose another folder")
        old = json.loads(path.read_text())["settings"]
        new = settings.to_json()
        diff = [k for k in sorted(set(old) | set(new)) if k != "budget_sim_seconds" and old.get(k) != new.get(k)]
        if diff:
            raise ValueError(f"{path} was written with other settings: {', '.join(diff)}")
    study_dir.mkdir(parents=True, exist_ok=True)
    plan = [{"index": r.index, "name": r.name, "speed": r.speed, "repeat": r.repeat, "seed": r.seed}
            for r in study_plan(settings)]
    atomic_write_text(path, json.dumps({"format": "coman-run/speed-study", "settings": settings.to_json(),
                                        "plan": plan}, indent=2) + "\n")


def run_study(settings: StudySettings, study_dir: Path, pool: EvaluationPool, *, resume: bool = False,
              max_runs: int | None = None, progress: bool = False, tensorboard: bool = False,
              on_event: Callable[[str, StudyRun, Mapping[str, Any] | None], None] | None = None) -> list[dict]:
    """Run the plan in order (finished optimisations skipped); return the records of the finished ones.

    ``max_runs`` stops after that many optimisations were run or resumed in this call (skipped ones do not count).
    ``on_event(kind, run, record)`` is called with kind ``"skip"``, ``"start"`` or ``"done"``.
    """
    study_dir = Path(study_dir)
    open_study(study_dir, settings, resume)
    base = load_base(settings)
    records, ran = [], 0
    for run in study_plan(settings):
        finished = (study_dir / run.name / RESULT_FILE).exists()
        if not finished and max_runs is not None and ran >= max_runs:
            break
        if on_event:
            on_event("skip" if finished else "start", run, None)
        rec = run_one(run, settings, base, pool, study_dir, progress=progress, tensorboard=tensorboard)
        records.append(rec)
        if not finished:
            ran += 1
            if on_event:
                on_event("done", run, rec)
    return records


# ---------------------------------------------------------------------------------------------------------------
# Results and statistics
# ---------------------------------------------------------------------------------------------------------------
def load_results(study_dir: Path) -> list[dict[str, Any]]:
    """Every ``*/result.json`` under ``study_dir`` (also a flat folder of ``*.json`` results), sorted by (speed,
    repeat)."""
    study_dir = Path(study_dir)
    paths = sorted(study_dir.glob(f"*/{RESULT_FILE}")) or sorted(study_dir.glob("*.json"))
    out = []
    for p in paths:
        d = json.loads(p.read_text())
        if d.get("format") == "coman-run/speed-study-result":
            out.append(d)
    return sorted(out, key=lambda d: (d["target_speed"], d["repeat"]))


def group_results(results: Sequence[Mapping[str, Any]],
                  min_repeats: int = MIN_REPEATS) -> tuple[dict[float, list[Mapping[str, Any]]], dict[float, int]]:
    """Results per target speed: (speeds with ≥ ``min_repeats`` usable results, speeds left out → their count).

    A result is usable when its measured speed is finite (every measurement run fell early otherwise).
    """
    by_speed: dict[float, list[Mapping[str, Any]]] = {}
    for r in results:
        if r.get("measured_speed") is not None and math.isfinite(r["measured_speed"]):
            by_speed.setdefault(float(r["target_speed"]), []).append(r)
    kept = {v: rs for v, rs in sorted(by_speed.items()) if len(rs) >= min_repeats}
    short = {v: len(rs) for v, rs in sorted(by_speed.items()) if len(rs) < min_repeats}
    return kept, short


def param_groups(grouped: Mapping[float, Sequence[Mapping[str, Any]]], param: str) -> Groups:
    """:class:`Groups` of one key parameter against the measured speed."""
    speeds = sorted(grouped)
    return Groups.from_lists([[r["measured_speed"] for r in grouped[v]] for v in speeds],
                             [[r["values"][param] for r in grouped[v]] for v in speeds])


def law_max_order(param: str) -> int:
    """Highest order the controller can represent: 0 for a constant, 1 for a linear law, 2 for a quadratic one."""
    if param in CONSTANT_PARAMS:
        return 0
    return 1 if LAW_BY_NAME[param].M is None else 2


@dataclass(frozen=True)
class ParamFit:
    """Lack-of-fit tests of one parameter and the orders chosen from them."""

    param: str
    tests: tuple[LackOfFit, ...]
    rule_order: int | None       # the selection rule's order among all tested orders
    used_order: int | None       # the order written into the laws (override, then capped at law_max_order)

    def coef(self) -> tuple[float, ...]:
        """K, L, M of the used order (shorter for lower orders); empty if no order was usable."""
        t = next((t for t in self.tests if t.order == self.used_order), None)
        return () if t is None else t.coef


def fit_study(grouped: Mapping[float, Sequence[Mapping[str, Any]]], center: float = 1.5, rule: str = HIGHEST_P,
              overrides: Mapping[str, int] = PAPER_ORDER_OVERRIDES) -> dict[str, ParamFit]:
    """:class:`ParamFit` of every key parameter (needs ≥ 2 speed groups; orders needing more groups are left out)."""
    out = {}
    for p in KEY_PARAMS:
        tests = tuple(lack_of_fit_orders(param_groups(grouped, p), center=center))
        rule_order = select_order(tests, rule)
        used = overrides.get(p, rule_order)
        if used is not None:
            used = min(used, law_max_order(p), max((t.order for t in tests), default=0))
        out[p] = ParamFit(p, tests, rule_order, used)
    return out


def laws_params(base: ControllerParams, fits: Mapping[str, ParamFit]) -> tuple[ControllerParams, list[str]]:
    """``base`` with the 8 laws' K, L, M and θ_ref, φ_h,ref, k_φ,k replaced by the fitted polynomials.

    The fits must be centred at ``base.v_c``. A term the used order does not have is set to 0. A value outside its
    ``ControllerParams`` bounds is clipped to them; the returned notes say which.
    """
    values, notes = {}, []
    for p, fit in fits.items():
        coef = list(fit.coef())
        if not coef:
            notes.append(f"{p}: no usable fit, base value kept")
            continue
        names = list(CONSTANT_PARAMS) if p in CONSTANT_PARAMS else None
        terms = [p] if names else [t for t in (LAW_BY_NAME[p].K, LAW_BY_NAME[p].L, LAW_BY_NAME[p].M) if t]
        coef += [0.0] * (len(terms) - len(coef))
        for term, c in zip(terms, coef, strict=True):
            lo, hi = base.bounds(term)
            v = min(max(float(c), lo), hi)
            if v != c:
                notes.append(f"{term} = {c:.6g} clipped to its bounds [{lo:g}, {hi:g}]")
            values[term] = v
    return base.replace(**values), notes
