"""Multi-run scores of a parameter set: the paper's multi-speed fitness (:func:`evaluate`) and the stress-tracking
score (:func:`stress_evaluate`), both over :func:`~coman_run_env.simulation.simulate` runs with seeds derived from
the caller's seeds (:func:`~coman_run_env.seeding.derive_seed`), so that every (seed, run) pair sees its own noise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .params import ControllerParams
from .seeding import derive_seed
from .simulation import SimResult, simulate
from .task.fitness import aggregate
from .task.speed_profiles import constant, piecewise_random
from .task.stress import STRESS_COMMANDS, step_irregularity, stress_score, tracking_rms
from .validation import check_count

__all__ = ["EvalReport", "evaluate", "stress_evaluate", "COMMAND_SEED_OFFSET", "RANDOM_RUN_SEED_OFFSET",
           "STRESS_COMMAND_SEED_OFFSET", "STRESS_RUN_SEED_OFFSET"]


@dataclass
class EvalReport:
    """Multi-run fitness as the original's ``speed_range_fitness`` computed it (docs/fitness.md#structure: mean over
    runs).

    Attributes:
        fitness: mean total fitness over all (speed, seed) runs.
        components: mean of each component.
        runs: the individual :class:`SimResult` (traces dropped to keep reports small).
        sim_seconds: total simulated time [s] (the optimisation budget unit).
        speeds, seeds: what was run.
    """

    fitness: float
    components: dict[str, float]
    runs: list[SimResult]
    sim_seconds: float
    speeds: tuple[float, ...]
    seeds: tuple[int, ...]

    @property
    def survival(self) -> float:
        """Fraction of runs that reached the horizon."""
        return float(np.mean([not r.fell for r in self.runs])) if self.runs else float("nan")


COMMAND_SEED_OFFSET = 1000
"""``evaluate``'s random command j of seed s is ``piecewise_random(derive_seed(s, 1000 + j))``."""
RANDOM_RUN_SEED_OFFSET = 2000
"""... and its run (noise) seed is ``derive_seed(s, 2000 + j)``."""


def evaluate(params: ControllerParams, speeds: Sequence[float] = (1.30, 1.35, 1.40, 1.45, 1.50, 1.55, 1.60, 1.65, 1.70),
             seeds: Sequence[int] = (0,), duration: float = 70.0, fidelity: str = "paper", torque_noise: bool = True,
             stim_noise: bool = False, training_ground: bool = False, fitness_variant: str = "code",
             keep_traces: bool = False, random_commands: int = 0,
             command_range: tuple[float, float] = (1.25, 1.70), **physics_kwargs) -> EvalReport:
    """The paper's multi-speed fitness: one run per (constant speed, seed), fitness averaged over all runs.

    The default speed sweep is the paper-era code's 1.30 … 1.70 m/s in 0.05 steps (docs/fitness.md#structure,
    docs/parameter_sets.md §7). Each run's seed is combined with its speed index (``derive_seed(s, i)``) so that
    runs at different speeds see independent noise.

    ``random_commands`` = K > 0 adds, per seed, K runs under seeded piecewise-random commands in ``command_range``
    [m/s] (``speed_profiles.piecewise_random`` over ``duration``; not in the paper: a robustness objective for speed
    tracking). They are scored like any time-varying command and averaged with the constant-speed runs; their
    ``meta["v_ref"]`` is ``None`` and ``meta["command"]`` describes the profile.
    """
    speeds = tuple(float(v) for v in speeds)
    seeds = tuple(int(s) for s in seeds)
    if not speeds and random_commands <= 0:
        raise ValueError("evaluate() needs at least one speed or random command")
    if not seeds:
        raise ValueError("evaluate() needs at least one seed")
    check_count("random_commands", random_commands)
    lo, hi = (float(v) for v in command_range)
    if not (0.0 < lo <= hi and math.isfinite(hi)):
        raise ValueError(f"command_range must be (v_min, v_max) with 0 < v_min <= v_max, got {command_range!r}")
    kw = dict(duration=duration, fidelity=fidelity, torque_noise=torque_noise, stim_noise=stim_noise,
              training_ground=training_ground, fitness_variant=fitness_variant, **physics_kwargs)
    plan = [(constant(v), derive_seed(s, i), {"v_ref": v}) for i, v in enumerate(speeds) for s in seeds]
    for j in range(int(random_commands)):
        for s in seeds:
            cmd = piecewise_random(derive_seed(s, COMMAND_SEED_OFFSET + j), v_min=lo, v_max=hi, duration=duration)
            plan.append((cmd, derive_seed(s, RANDOM_RUN_SEED_OFFSET + j), {"v_ref": None, "command": repr(cmd)}))
    runs = []
    for cmd, run_seed, meta in plan:
        r = simulate(params, cmd, seed=run_seed, **kw)
        if not keep_traces:
            r.trace = {}
        r.meta.update(meta)
        runs.append(r)
    agg = aggregate([r.fitness for r in runs])
    return EvalReport(fitness=agg.total, components=dict(agg.components), runs=runs,
                      sim_seconds=float(sum(r.sim_seconds for r in runs)), speeds=speeds, seeds=seeds)


STRESS_COMMAND_SEED_OFFSET = 3000
"""``stress_evaluate``'s stress command j of seed s is
``piecewise_random(derive_seed(s, 3000 + j), **STRESS_COMMANDS)`` (other offsets than ``evaluate``'s random
commands, so that the two never share a command) ..."""
STRESS_RUN_SEED_OFFSET = 4000
"""... and its run (noise) seed is ``derive_seed(s, 4000 + j)``."""


def stress_evaluate(params: ControllerParams, speeds: Sequence[float] = (1.3,), seeds: Sequence[int] = (0,),
                    duration: float = 40.0, random_commands: int = 4,
                    **simulate_kwargs) -> tuple[dict[str, float], list[dict[str, Any]]]:
    """The stress-tracking score (``task.stress``; not in the paper) of ``params``: per seed, one run at each constant
    speed of ``speeds`` [m/s] (run seed ``derive_seed(s, i)``, as ``evaluate``) and ``random_commands`` runs under
    stress commands (``task.stress.STRESS_COMMANDS``: 1.4–1.7 m/s, holds of 1–3 s, ramps of 0.3 m/s²), each
    ``duration`` [s]. ``simulate_kwargs`` go to ``simulate`` (fidelity, noise switches, physics step).

    Returns (``stress_score`` of all runs, the runs: ``rms``, ``irregular``, ``t_end``, ``duration``, ``fell``,
    ``sim_seconds``, ``seed``, ``command`` ("const:<v>" or "stress:<j>")).
    """
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise ValueError("stress_evaluate() needs at least one seed")
    check_count("random_commands", random_commands)
    if not speeds and random_commands == 0:
        raise ValueError("stress_evaluate() needs at least one speed or stress command")
    runs: list[dict[str, Any]] = []
    for s in seeds:
        plan = [(f"const:{float(v)}", constant(float(v)), derive_seed(s, i)) for i, v in enumerate(speeds)]
        plan += [(f"stress:{j}", piecewise_random(derive_seed(s, STRESS_COMMAND_SEED_OFFSET + j), duration=duration,
                                                  **STRESS_COMMANDS._asdict()),
                  derive_seed(s, STRESS_RUN_SEED_OFFSET + j)) for j in range(int(random_commands))]
        for name, cmd, run_seed in plan:
            r = simulate(params, cmd, duration=duration, seed=run_seed, **simulate_kwargs)
            tr = r.trace
            _, irregular = step_irregularity(tr["t"], tr["strike_r"], tr["strike_l"])
            runs.append({"rms": tracking_rms(tr["t"], tr["v_mean_1s"], tr["v_cmd"]), "irregular": irregular,
                         "t_end": float(r.t_end), "duration": float(duration), "fell": bool(r.fell),
                         "sim_seconds": float(r.sim_seconds), "seed": s, "command": name})
    return stress_score(runs), runs
