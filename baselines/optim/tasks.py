"""What one evaluation of a candidate controller is: :class:`EvalSpec` (the same for every candidate of a run),
:class:`EvalTask` (one candidate with its run seeds) and :class:`EvalOutcome` ``(fitness, components, sim_seconds,
info)``.

The functions that score a task are in :mod:`baselines.optim.objectives`; :mod:`baselines.optim.pool` runs them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

FAILURE_FITNESS = 0.0
"""Fitness given to an evaluation that failed twice (the paper's fitness is >= 0, so this is the worst score)."""


@dataclass(frozen=True)
class EvalSpec:
    """Everything about an evaluation that is the same for every candidate of a run.

    Attributes:
        objective: ``"sim"``, ``"survival"`` (:data:`SIM_OBJECTIVES`) or ``"analytic:<name>[;opt=value...]"``.
        space: search-space name (``baselines.optim.spaces.SPACES``); ``None`` only for analytic objectives.
        base_params: ``ControllerParams.to_dict()`` of the base set the space fills in (``None``: the space's default).
        space_speed: target speed [m/s] of a single-speed space (``initial``, ``reduced``); ``None`` otherwise.
        speeds: constant target speeds [m/s] of the runs of one evaluation.
        duration: simulated time per run [s].
        fidelity: ``"paper"`` or ``"fast"``.
        torque_noise, stim_noise, training_ground: run conditions, passed to ``evaluate``.
        random_commands: seeded piecewise-random command runs per seed besides the constant speeds (``evaluate``'s
            ``random_commands``; 0 = the paper's constant-speed objective).
        timestep: physics step [s] overriding the fidelity profile's (``None``: the profile's).
        contact_state: ``"accepted"`` or ``"last_stage"`` overriding the profile's contact-state arrangement
            (``None``: the profile's; docs/model.md#the-originals-order-of-work-inside-one-step).
    """

    objective: str = "sim"
    space: str | None = None
    base_params: dict[str, Any] | None = None
    space_speed: float | None = None
    speeds: tuple[float, ...] = (1.5,)
    duration: float = 70.0
    fidelity: str = "paper"
    torque_noise: bool = True
    stim_noise: bool = False
    training_ground: bool = False
    random_commands: int = 0
    timestep: float | None = None
    contact_state: str | None = None

    def physics_kwargs(self) -> dict[str, Any]:
        """The Physics options of every run of this spec: ``timestep`` and ``contact_state`` when set."""
        from baselines.command_line import physics_options

        return physics_options({"timestep": self.timestep, "contact_state": self.contact_state})

    def nominal_sim_seconds(self, n_seeds: int) -> float:
        """Simulated time of one evaluation if no run falls [s]: duration × (speeds + random commands) × seeds."""
        return self.duration * (len(self.speeds) + self.random_commands) * n_seeds

    def identity(self) -> dict[str, Any]:
        """JSON-able description; two runs with equal identities score every point the same way."""
        return {
            "objective": self.objective, "space": self.space, "base_params": self.base_params,
            "space_speed": self.space_speed, "speeds": list(self.speeds), "duration": self.duration,
            "fidelity": self.fidelity, "torque_noise": self.torque_noise, "stim_noise": self.stim_noise,
            "training_ground": self.training_ground, "random_commands": self.random_commands,
            "timestep": self.timestep,
            # only when set, so that the identities of runs made before the option stay the same
            **({} if self.contact_state is None else {"contact_state": self.contact_state}),
        }


@dataclass(frozen=True)
class EvalTask:
    """One evaluation: the candidate ``x`` in [0, 1]^n, its run seeds, and the run-wide spec.

    ``generation`` and ``index`` (position in the optimiser's ask order) identify the task; the seeds derive from
    (run seed, generation, index) so that a retried or resumed task reproduces its result exactly.
    """

    generation: int
    index: int
    x: tuple[float, ...]
    seeds: tuple[int, ...]
    spec: EvalSpec

    @property
    def key(self) -> tuple[int, int]:
        return (self.generation, self.index)


class EvalOutcome(NamedTuple):
    """Result of one evaluation.

    Attributes:
        fitness: the (maximised) fitness; :data:`FAILURE_FITNESS` for a failed evaluation.
        components: the fitness components (empty for a failure).
        sim_seconds: simulated time actually run [s] (0 for a failure).
        info: ``ok`` (bool), ``reason`` (why it failed, "" if ok), ``attempts``, ``failures`` (reasons of failed
            attempts, also when a retry succeeded), ``wall_s`` (worker wall time of the successful attempt), ``pid``,
            and objective-specific entries (``n_runs``, ``n_fell`` for the simulator).
    """

    fitness: float
    components: dict[str, float]
    sim_seconds: float
    info: dict[str, Any]

    @property
    def ok(self) -> bool:
        return bool(self.info.get("ok", False))


def failure_outcome(reason: str, attempts: int, failures: Sequence[str] = ()) -> EvalOutcome:
    """The outcome of an evaluation given up on: fitness :data:`FAILURE_FITNESS`, the reason recorded."""
    return EvalOutcome(FAILURE_FITNESS, {}, 0.0, {"ok": False, "reason": reason, "attempts": attempts,
                                                  "failures": list(failures)})
