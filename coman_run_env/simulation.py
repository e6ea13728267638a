"""One run of body + neuromuscular controller + task: ``Simulation``, ``simulate()`` and ``evaluate()``.

The whole 1 ms tick — physics (contact, series-elastic actuators, MuJoCo integration), the controller and the fitness
accumulators — runs inside one numba-compiled loop per :meth:`Simulation.advance` call (docs/architecture.md,
Principles). Python only prepares the per-tick command arrays and reads results.

Tick order (docs/model.md#integration-and-the-physics-step, docs/controller.md#tick-order): the run starts at t = 0 with
zero torque references; each tick first advances the physics by 1 ms (the low-level PI loop runs at the start of
every tick except the first, so that the controller and PI loop are first called at t = 1 ms as in the original),
then calls the controller with the sensors at the new time, then updates the metrics. A stop condition
(docs/model.md#stop-conditions) ends the run at the tick where it occurs.

Randomness: one seed is split with ``numpy.random.SeedSequence(seed).spawn(4)`` into independent streams for
torque-sensor noise, stimulation noise, the speed command and reset noise, so changing the use of one stream never
shifts another.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit

from coman_run_env.compiled import kernel

from . import layout as L
from .body.actuators import N_NOISY, noise_at, torque_noise_nodes
from .body.contact import N_CS, TRAINING_GROUND, ground_update
from .body.physics import PS_CONTACT, Physics, physics_tick
from .control.controller import (
    CS_V_REF,
    NeuromuscularController,
    controller_tick,
    stim_noise_at,
    stim_noise_nodes,
)
from .fidelity import FIDELITIES
from .layout import block
from .params import ControllerParams
from .task.fitness import EpisodeMetrics, FitnessResult
from .task.fitness_accumulators import metrics_update, running_mean_command, running_mean_speed, speed_error_sums
from .task.speed_means import trailing_mean_speed
from .task.speed_profiles import constant, sample_profile
from .validation import check_choice

__all__ = ["Simulation", "SimResult", "SimState", "simulate", "TRACE_KEYS", "TRACE_DT"]

TICK = 1e-3
"""Controller period [s] (docs/model.md#integration-and-the-physics-step)."""
TRACE_DT = 0.01
"""Trace sampling period [s] (docs/architecture.md, Interfaces)."""
_TRACE_EVERY = 10
# Raw trace columns written by the kernel; ``v_mean_1s`` is derived from ``x`` afterwards.
_TR_T, _TR_X, _TR_V, _TR_VREF, _TR_STRIKE_R, _TR_STRIKE_L, _TR_FLIGHT, _TR_VCMD = range(8)
_N_TR = 8
TRACE_KEYS = ("t", "x", "v", "v_mean_1s", "v_ref", "v_cmd", "strike_r", "strike_l", "flight")

N_NOISY_ACTUATORS = N_NOISY
"""Torque-sensor noise channels: the 10 torque-controlled joints (layout.JOINT_NAMES order), WaistSag, then the held
SEA hinges (body.actuators.N_NOISY)."""


DISTURBANCES = block("disturbances")
"""The float64 switches array of :func:`_advance_kernel`."""
_D_STIM_NOISE, _D_GROUND, _D_GROUND_T_START, _D_GROUND_T_FINAL, _D_GROUND_H_MAX = DISTURBANCES.offsets()
DISTURBANCES.export(globals(), "_D_")


@kernel
def _training_ground(ps, cout, sensors, disturbances):
    """Grow the training ground's bumps to this tick's height and place them at the last strikes."""
    t_now = sensors[L.S_T]
    t0, t1 = disturbances[_D_GROUND_T_START], disturbances[_D_GROUND_T_FINAL]
    h = 0.0
    if t_now > t0 and t1 > t0:
        h = disturbances[_D_GROUND_H_MAX] * min(1.0, (t_now - t0) / (t1 - t0))
    ground_update(ps[PS_CONTACT:PS_CONTACT + N_CS], h, cout[L.C_STRIKE_R] > 0.5, cout[L.C_STRIKE_L] > 0.5,
                  sensors[L.S_SOLE_X_R], sensors[L.S_SOLE_X_L])


@kernel
def _record(trace, trace_row, tick, status, sensors, cout, v_ref_shaped, v_cmd):
    """Write one tick into the 10 ms trace: strikes and flight are "any within the window", the rest is sampled at
    the window's end (``trace_row`` is a 1-element int64 cursor)."""
    r = trace_row[0]
    if r >= trace.shape[0]:
        return
    if cout[L.C_STRIKE_R] > 0.5:
        trace[r, _TR_STRIKE_R] = 1.0
    if cout[L.C_STRIKE_L] > 0.5:
        trace[r, _TR_STRIKE_L] = 1.0
    if cout[L.C_FLIGHT] > 0.5:
        trace[r, _TR_FLIGHT] = 1.0
    if (tick + 1) % _TRACE_EVERY == 0 or status != L.ST_OK:
        trace[r, _TR_T] = sensors[L.S_T]
        trace[r, _TR_X] = sensors[L.S_WAIST_X]
        trace[r, _TR_V] = sensors[L.S_WAIST_VX]
        trace[r, _TR_VREF] = v_ref_shaped
        trace[r, _TR_VCMD] = v_cmd
        trace_row[0] = r + 1


@njit(cache=True)
def _advance_kernel(n_ticks, start_tick, body, controller, metrics, commands, noise, disturbances, record):
    """Run up to ``n_ticks`` ticks; return (ticks run, status).

    Args (array groups, see :meth:`Simulation.advance`):
        n_ticks, start_tick: ticks to run, ticks done before.
        body: (pc, ps, pi, qpos, qvel, qacc, qfrc, sensors), the physics arrays (``Physics.kernel_args`` + sensors).
        controller: (cp, cs, cout), the controller's arrays.
        metrics: (mc, ms), the fitness accumulators.
        commands: (v_ref, v_cmd) per tick [m/s]: fed to the controller, scored.
        noise: (torque nodes, stimulation nodes, torque noise now, stimulation noise now).
        disturbances: float64[DISTURBANCES.size], the switches of :data:`DISTURBANCES`.
        record: (trace, trace_row), the 10 ms trace and its cursor.
    """
    pc, ps, pi, qpos, qvel, qacc, qfrc, sensors = body
    cp, cs, cout = controller
    mc, ms = metrics
    v_ref, v_cmd = commands
    tnodes, snodes, tnoise, snoise = noise
    trace, trace_row = record
    use_stim_noise = disturbances[_D_STIM_NOISE] != 0.0
    ground_on = disturbances[_D_GROUND] != 0.0
    status = L.ST_OK
    k = 0
    tau = np.zeros(L.N_JOINTS)
    for k in range(n_ticks):
        tick = start_tick + k
        t = sensors[L.S_T]
        noise_at(tnodes, t, tnoise)
        for j in range(L.N_JOINTS):
            tau[j] = cout[L.C_TAU_REF + j]
        status = physics_tick(pc, ps, pi, qpos, qvel, qacc, qfrc, tau, tnoise, tick > 0, sensors)
        if status == L.ST_OK:
            if use_stim_noise:
                stim_noise_at(snodes, sensors[L.S_T], snoise)
            controller_tick(cp, cs, sensors, v_ref[k], snoise, cout)
            if ground_on:
                _training_ground(ps, cout, sensors, disturbances)
        metrics_update(mc, ms, sensors, cout, v_cmd[k], status)
        _record(trace, trace_row, tick, status, sensors, cout, cs[CS_V_REF], v_cmd[k])
        if status != L.ST_OK:
            return k + 1, status
    return n_ticks, status


@dataclass
class SimResult:
    """Outcome of one run.

    Attributes:
        fell: the run ended on a stop condition (fall, joint stop limit or numerical instability) before ``duration``.
        t_fall: time of the stop [s], ``None`` if it did not fall.
        t_end: time the run ended [s].
        status: ``layout.ST_*`` code of the end (0 = reached the horizon).
        unstable: the end was a numerical instability (NaN/inf), not a physical fall.
        fitness: the paper's fitness (docs/fitness.md) with its 7 components.
        features: gait features of docs/fitness.md#gait-features (stride frequency [Hz], stride length [m], flight
            ratio [-], energy [J/(kg·m)], speed [m/s]).
        trace: equal-length arrays sampled every 10 ms, keys ``TRACE_KEYS``: "t" [s], "x" waist [m], "v" waist
            forward speed [m/s], "v_mean_1s" its trailing 1 s mean [m/s], "v_ref" the speed fed to the controller
            after the set's reference stages (``ControllerParams.reference``), "v_cmd" the scored command [m/s],
            "strike_r"/"strike_l"/"flight" 0/1 flags (any within the 10 ms).
        sim_seconds: simulated time [s].
    """

    fell: bool
    t_fall: float | None
    t_end: float
    status: int
    unstable: bool
    fitness: FitnessResult
    features: dict[str, float]
    trace: dict[str, np.ndarray]
    sim_seconds: float
    seed: int | None = None
    meta: dict = field(default_factory=dict)


@dataclass
class SimState:
    """What :meth:`Simulation.advance` returns: where the run stands after the call."""

    t: float
    ticks: int
    status: int
    done: bool
    fell: bool
    unstable: bool


class Simulation:
    """Body + neuromuscular controller + fitness accumulators for one run.

    Args:
        params: controller parameter set (default ``ControllerParams.paper()``).
        fidelity: ``"paper"`` (SEA motors with the 1 kHz PI loop, the paper's penalty contact, reference-grade
            integration) or ``"fast"`` (cheaper physics for large budgets); see docs/model.md#fidelity-profiles.
        seed: master seed; split into torque-noise, stimulation-noise, command and reset-noise streams.
        duration: horizon t_final [s]; the fitness time and distance terms are normalised by it
            (docs/fitness.md#time-before-the-fall).
        torque_noise: torque-sensor noise of ±0.4 N·m in the PI loop (docs/model.md#torque-noise); on in evaluation.
        stim_noise: ±5 % multiplicative stimulation noise (docs/controller.md#stimulation-noise-and-bounds);
            optimisation-only disturbance.
        training_ground: the growing ground bumps after 10 s (docs/model.md#training-ground): trapezoids 40 mm long
            around the other foot's last strike, growing linearly to 15 mm at ``duration``; optimisation-only.
        fitness_variant: ``"code"`` (as the original computed it, default) or ``"paper"``
            (docs/fitness.md#paper-and-code-variants).
        constant_command: whether the scored command is constant (exact original speed term) or time-varying
            (speed term on the 1 s running mean, docs/architecture.md Principles).
        physics_kwargs: extra keyword arguments for :class:`~coman_run_env.body.physics.Physics`.
    """

    def __init__(self, params: ControllerParams | None = None, *, fidelity: str = "paper", seed: int | None = 0,
                 duration: float = 70.0, torque_noise: bool = True, stim_noise: bool = False,
                 training_ground: bool = False, fitness_variant: str = "code", constant_command: bool = True,
                 physics_kwargs: dict | None = None) -> None:
        check_choice("fidelity", fidelity, FIDELITIES)
        if not (duration > 0 and math.isfinite(duration)):
            raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
        self.fidelity = fidelity
        self.params = params if params is not None else ControllerParams.paper()
        self.duration = float(duration)
        self.torque_noise = bool(torque_noise)
        self.stim_noise = bool(stim_noise)
        self.training_ground = bool(training_ground)
        g = TRAINING_GROUND
        self._disturbances = np.zeros(DISTURBANCES.size)
        self._disturbances[[_D_STIM_NOISE, _D_GROUND, _D_GROUND_T_START, _D_GROUND_T_FINAL, _D_GROUND_H_MAX]] = (
            1.0 if self.stim_noise else 0.0, 1.0 if training_ground else 0.0, g.t_start, self.duration, g.h_max)
        self.physics = Physics(fidelity, **dict(physics_kwargs or {}))
        self.controller = NeuromuscularController(self.params)
        # docs/fitness.md#gait-features windows are for 30 s runs; shorter runs use 20 %–95 % of the horizon
        window = None if self.duration >= 30.0 else (0.2 * self.duration, 0.95 * self.duration)
        self.metrics = EpisodeMetrics(t_final=self.duration, variant=fitness_variant,
                                      constant_command=constant_command, feature_window=window)
        self._tnoise = np.zeros(N_NOISY_ACTUATORS)
        self._snoise = np.zeros(L.N_MUSCLES)
        self.reset(seed)

    # ------------------------------------------------------------------------------------------------ set-up
    def reset(self, seed: int | None = None, params: ControllerParams | None = None,
              init: dict[str, float] | None = None) -> None:
        """Restart the run at t = 0 from the Table I initial state (or ``init`` overrides) with fresh noise streams."""
        if params is not None:
            self.params = params
            self.controller = NeuromuscularController(params)
        self.seed = seed
        ss = np.random.SeedSequence(seed)
        s_torque, s_stim, s_cmd, s_reset = ss.spawn(4)
        self.rng_torque = np.random.default_rng(s_torque)
        self.rng_stim = np.random.default_rng(s_stim)
        self.rng_command = np.random.default_rng(s_cmd)
        self.rng_reset = np.random.default_rng(s_reset)
        state = self.params.init_state()
        if init:
            unknown = set(init) - set(L.INIT_FIELDS)
            if unknown:
                raise ValueError(f"unknown initial-state fields {sorted(unknown)}; expected {L.INIT_FIELDS}")
            state.update({k: float(v) for k, v in init.items()})
        self.physics.reset(state)
        self.controller.reset()
        self.metrics.reset()
        self._noise_horizon = 0.0
        self._tnodes = np.zeros((2, N_NOISY_ACTUATORS))
        self._snodes = np.zeros((2, L.N_MUSCLES))
        self._extend_noise(self.duration + 1.0)
        self.ticks = 0
        self.status = L.ST_OK
        n_rows = int(round(self.duration / TRACE_DT)) + 2
        self._trace = np.zeros((n_rows, _N_TR))
        self._trace_row = np.zeros(1, dtype=np.int64)

    def set_speed_law_values(self, values: np.ndarray | None, *, hold_until_switch: bool = True) -> None:
        """Override the 8 speed-modulated parameters (SPEED_LAW_NAMES order, physical units), or restore the laws.

        With values, each law becomes the constant ``value`` (the controller's override coefficient block holds
        K = value, L = M = 0); the §11 clamps (≥ 0) still apply inside the controller. This is the env's
        ``action_mode="params"``, where the agent sets the parameters directly.

        Args:
            values: float[8], or ``None`` to restore the polynomial laws of the parameter set.
            hold_until_switch: True (default, the paper's start-up rule, docs/controller.md#speed-laws): before the
                strike that switches the laws to v_ref (the 6th) the controller keeps its own laws at v_c, exactly
                as a speed command is ignored until then, and the override takes effect from that strike on. False:
                the override applies from the next tick, start-up included.
        """
        if values is None:
            self.controller.restore_speed_laws()
        else:
            self.controller.override_speed_laws(values, hold_until_switch=hold_until_switch)

    def _extend_noise(self, horizon: float) -> None:
        """Draw noise nodes up to ``horizon`` seconds (more of the same streams, so extension is deterministic)."""
        if horizon <= self._noise_horizon:
            return
        if self.torque_noise:
            new = torque_noise_nodes(self.rng_torque, horizon - self._noise_horizon, N_NOISY_ACTUATORS)
            self._tnodes = new if self._noise_horizon == 0.0 else np.vstack([self._tnodes, new[1:]])
        elif self._noise_horizon == 0.0:
            self._tnodes = np.zeros((int(horizon / 0.01) + 2, N_NOISY_ACTUATORS))
        if self.stim_noise:
            new = stim_noise_nodes(self.rng_stim, horizon - self._noise_horizon, L.N_MUSCLES)
            self._snodes = new if self._noise_horizon == 0.0 else np.vstack([self._snodes, new[1:]])
        self._noise_horizon = horizon

    # ------------------------------------------------------------------------------------------------ running
    @property
    def t(self) -> float:
        """Simulated time [s]."""
        return float(self.physics.sensors[L.S_T])

    @property
    def sensors(self) -> np.ndarray:
        """Current sensor vector (layout.S_*)."""
        return self.physics.sensors

    @property
    def cout(self) -> np.ndarray:
        """Latest controller outputs (layout.C_*)."""
        return self.controller.cout

    @property
    def done(self) -> bool:
        return self.status != L.ST_OK

    def advance(self, command: float | np.ndarray, n_ticks: int, v_cmd: float | np.ndarray | None = None) -> SimState:
        """Advance ``n_ticks`` controller ticks of 1 ms.

        Args:
            command: target speed v_ref [m/s] fed to the speed laws, a scalar held for the call or one value per tick.
            n_ticks: number of 1 ms ticks.
            v_cmd: the task's commanded speed that the fitness scores (default: ``command``) [m/s].
        """
        if self.done:
            return self._state()
        n_ticks = int(n_ticks)
        if n_ticks <= 0:
            return self._state()
        v_ref = np.broadcast_to(np.asarray(command, dtype=np.float64), (n_ticks,)).copy()
        if not np.all(np.isfinite(v_ref)):
            raise ValueError("target speed must be finite")
        vc = v_ref if v_cmd is None else np.broadcast_to(np.asarray(v_cmd, dtype=np.float64), (n_ticks,)).copy()
        self._extend_noise(self.t + n_ticks * TICK + 1.0)
        if self._trace_row[0] + n_ticks // _TRACE_EVERY + 2 > self._trace.shape[0]:
            extra = np.zeros((n_ticks // _TRACE_EVERY + 2 + self._trace.shape[0], _N_TR))
            self._trace = np.vstack([self._trace, extra])
        c = self.controller
        ran, status = _advance_kernel(
            n_ticks, self.ticks, (*self.physics.kernel_args(), self.physics.sensors), (c.cp, c.cs, c.cout),
            (self.metrics.mc, self.metrics.ms), (v_ref, vc), (self._tnodes, self._snodes, self._tnoise, self._snoise),
            self._disturbances, (self._trace, self._trace_row))
        self.ticks += int(ran)
        self.status = int(status)
        return self._state()

    def advance_profile(self, command: Callable, n_ticks: int, reference: Callable | None = None) -> SimState:
        """Advance ``n_ticks`` ticks under a speed profile: ``command`` (t [s] -> v [m/s]) and, if given,
        ``reference`` (fed to the controller while ``command`` is scored; see :func:`simulate`) are sampled at the
        ticks' own times, t = (ticks done + k + 1) ms for the k-th tick of the call."""
        t = (self.ticks + 1 + np.arange(int(n_ticks))) * TICK
        v = sample_profile(command, t)
        if reference is None:
            return self.advance(v, n_ticks)
        return self.advance(sample_profile(reference, t), n_ticks, v_cmd=v)

    def _state(self) -> SimState:
        return SimState(t=self.t, ticks=self.ticks, status=self.status, done=self.done,
                        fell=self.status != L.ST_OK, unstable=self.status == L.ST_UNSTABLE)

    # ------------------------------------------------------------------------------------------------ results
    def trace(self) -> dict[str, np.ndarray]:
        """The 10 ms trace so far (see :class:`SimResult`)."""
        raw = self._trace[: int(self._trace_row[0])]
        t, x = raw[:, _TR_T], raw[:, _TR_X]
        v_mean = trailing_mean_speed(t, x, int(round(1.0 / TRACE_DT)))
        return {"t": t.copy(), "x": x.copy(), "v": raw[:, _TR_V].copy(), "v_mean_1s": v_mean,
                "v_ref": raw[:, _TR_VREF].copy(), "v_cmd": raw[:, _TR_VCMD].copy(),
                "strike_r": raw[:, _TR_STRIKE_R].copy(), "strike_l": raw[:, _TR_STRIKE_L].copy(),
                "flight": raw[:, _TR_FLIGHT].copy()}

    def result(self) -> SimResult:
        fell = self.status != L.ST_OK
        return SimResult(fell=fell, t_fall=self.t if fell else None, t_end=self.t, status=self.status,
                         unstable=self.status == L.ST_UNSTABLE, fitness=self.metrics.fitness(),
                         features=self.metrics.features(), trace=self.trace(), sim_seconds=self.t, seed=self.seed,
                         meta={"fidelity": self.fidelity, "physics": dict(self.physics.settings)})

    # ------------------------------------ public accessors: what the env reads and sets (no behaviour of their own)
    @property
    def model(self) -> Any:
        """The body's ``mujoco.MjModel`` (only its ``vis`` settings may be changed, for rendering)."""
        return self.physics.model

    @property
    def qpos(self) -> np.ndarray:
        """Generalised positions now (MuJoCo order; a read-only view)."""
        v = self.physics.data.qpos.view()
        v.flags.writeable = False
        return v

    @property
    def constant_command(self) -> bool:
        """Whether the fitness scores a constant command (original speed term) or a time-varying one."""
        return self.metrics.constant_command

    def set_constant_command(self, constant_command: bool) -> None:
        """Choose the fitness' speed-term formula (:attr:`constant_command`); clears the accumulators if it changes,
        so call it before :meth:`reset`."""
        m = self.metrics
        if bool(constant_command) != m.constant_command:
            self.metrics = EpisodeMetrics(t_final=m.t_final, variant=m.variant, constant_command=bool(constant_command),
                                          feature_window=m.windows, tracking_reference=m.tracking_reference)

    def fitness(self) -> FitnessResult:
        """The fitness so far (exact at any time; the run's fitness once it ended)."""
        return self.metrics.fitness()

    def running_mean_speed(self) -> float:
        """1 s trailing mean of the waist forward speed [m/s] at the last tick (NaN before the second tick)."""
        return float(running_mean_speed(self.metrics.mc, self.metrics.ms))

    def running_mean_command(self) -> float:
        """1 s trailing mean of the scored command [m/s] at the last tick (NaN before the second tick)."""
        return float(running_mean_command(self.metrics.mc, self.metrics.ms))

    def speed_error_sums(self) -> tuple[float, int]:
        """(Σ e², ticks) of the time-varying speed term so far (docs/fitness.md#time-varying-commands)."""
        return speed_error_sums(self.metrics.ms)

    @property
    def speed_estimate(self) -> float:
        """The controller's speed estimate v̂ after the last tick [m/s] (the waist speed, low-passed)."""
        return self.controller.speed_estimate

    @property
    def strikes(self) -> int:
        """Foot strikes the controller has detected so far (the speed laws follow v_ref from the 6th on)."""
        return int(self.controller.cout[L.C_N_STRIKES])

    def set_residuals(self, v_residual: float = 0.0, law_residual: np.ndarray | None = None) -> None:
        """The controller's residual hook (:meth:`NeuromuscularController.set_residuals`), from the next tick; zero
        residuals change no bit of the run. Kept across :meth:`reset` unless the parameter set changes."""
        self.controller.set_residuals(v_residual, law_residual)

    def copy_state_to(self, data: Any) -> Any:
        """Write qpos, qvel (non-finite -> 0) and time into ``data`` (a ``mujoco.MjData`` of :attr:`model`) and run
        ``mj_forward`` there (the physics' own MjData has stale positions between ticks); returns ``data``."""
        import mujoco

        data.qpos[:], data.qvel[:] = np.nan_to_num(self.physics.data.qpos), np.nan_to_num(self.physics.data.qvel)
        data.time = self.t
        mujoco.mj_forward(self.physics.model, data)
        return data


def simulate(params: ControllerParams | None = None, speed_profile: Callable | float = 1.5, duration: float = 70.0,
             seed: int | None = 0, fidelity: str = "paper", torque_noise: bool = True, stim_noise: bool = False,
             training_ground: bool = False, fitness_variant: str = "code", chunk_s: float = 10.0,
             progress: Callable[[float], None] | None = None, reference: Callable | None = None,
             **physics_kwargs) -> SimResult:
    """Run one episode and return its :class:`SimResult`.

    Args:
        params: controller parameters (default: the paper set).
        speed_profile: a number (constant target speed [m/s]) or any callable t [s] -> v_ref [m/s], sampled at every
            1 ms controller tick. The same profile is the scored command.
        reference: optional callable t [s] -> v_ref [m/s] fed to the controller instead of ``speed_profile``, which
            then is only the scored command (trace "v_cmd"); e.g. ``shaped_reference(profile, lead=1.0, v_max=1.6)``.
            Default: the controller gets the command itself (the paper).
        duration: horizon [s] (70 s in the paper).
        seed: master seed (torque noise, stimulation noise, command and reset streams).
        fidelity, torque_noise, stim_noise, training_ground, fitness_variant: see :class:`Simulation`.
        chunk_s: simulated seconds per compiled call (affects only how often ``progress`` is called).
        progress: optional callback receiving the simulated time after every chunk.
        **physics_kwargs: forwarded to :class:`~coman_run_env.body.physics.Physics` (e.g. ``contact="mujoco"``).
    """
    profile = constant(float(speed_profile)) if isinstance(speed_profile, (int, float)) else speed_profile
    is_const = bool(getattr(profile, "is_constant", False))
    sim = Simulation(params, fidelity=fidelity, seed=seed, duration=duration, torque_noise=torque_noise,
                     stim_noise=stim_noise, training_ground=training_ground, fitness_variant=fitness_variant,
                     constant_command=is_const, physics_kwargs=physics_kwargs or None)
    n_total = int(round(duration / TICK))
    chunk = max(1, int(round(chunk_s / TICK)))
    done = 0
    while done < n_total and not sim.done:
        n = min(chunk, n_total - done)
        sim.advance_profile(profile, n, reference)
        done += n
        if progress is not None:
            progress(sim.t)
    return sim.result()
