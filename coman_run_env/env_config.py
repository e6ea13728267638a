"""Configuration of ``ComanRun-v0``: the environment's numbers, its option names, the typed groups of its keyword
arguments (:class:`TaskConfig`, :class:`ActionConfig`, :class:`SimConfig`, :class:`RenderConfig`, bundled by
:class:`EnvConfig`) and the per-episode options of ``reset`` (:func:`check_reset_options`, :func:`initial_state`).

``gym.make("ComanRun-v0", **kwargs)`` takes the flat keyword arguments documented on
:class:`~coman_run_env.env.ComanRunEnv`; :meth:`EnvConfig.from_kwargs` sorts them into the groups (an unknown keyword
raises ``TypeError``) and every group checks its values when built (``ValueError`` on a bad one).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from . import layout as L
from .params import FIDELITIES, REDUCED_BOUNDS, ControllerParams
from .simulation import TICK
from .task import speed_profiles as sp
from .task.fitness import VARIANTS as FITNESS_VARIANTS
from .task.stress import STRESS_COMMANDS
from .validation import as_float, check_choice

__all__ = [
    "EnvDefaults", "ENV_DEFAULTS", "LawBound", "REDUCED_LAW_BOUNDS", "ACTION_MODES", "RESIDUAL_MODES",
    "PARAMS_STARTUPS", "STARTS",
    "REWARD_MODES", "SPEED_PROFILES", "RENDER_MODES", "TaskConfig", "ActionConfig", "SimConfig", "RenderConfig",
    "EnvConfig", "whole_ticks", "check_speed", "RESET_OPTIONS", "NOISY_INIT_FIELDS", "check_reset_options",
    "initial_state",
]

ACTION_MODES: tuple[str, ...] = ("speed", "params", "speed_residual", "params_residual")
"""What the agent sets: the target speed fed to the speed laws, the eight speed-modulated parameters, a residual on
the shaped reference, or residuals on the eight law outputs (see the env's Action Space)."""
RESIDUAL_MODES: tuple[str, ...] = ("speed_residual", "params_residual")
"""The action modes whose zero action is the shipped controller driven by the task's command, bit for bit."""
PARAMS_STARTUPS: tuple[str, ...] = ("hold", "action")
STARTS: tuple[str, ...] = ("reset", "after_startup")
"""When the agent takes over: at reset, or after the controller's start-up (the env runs it up to the strike that
switches the laws to v_ref, the 6th, with a zero action)."""
REWARD_MODES: tuple[str, ...] = ("dense", "episodic")
SPEED_PROFILES: tuple[str, ...] = ("random", "constant", "stress", "steps", "fig3")
"""The named tasks: "random" (the tracking benchmark, default), "constant", "stress" (faster ramps, shorter holds),
"steps" and "fig3"."""
RENDER_MODES: tuple[str, ...] = ("human", "rgb_array")
RESET_OPTIONS: tuple[str, ...] = ("params", "target_speed", "initial_speed", "sim_seed")
NOISY_INIT_FIELDS: tuple[str, ...] = tuple(f for f in L.INIT_FIELDS if f not in ("vx_w", "z_w", "vz_w"))
"""The initial-state fields that reset noise perturbs: every angle [rad] and rate [rad/s] but the waist translation
(layout.INIT_FIELDS)."""


class EnvDefaults(NamedTuple):
    """The environment's own numbers (chosen for the environment, not taken from the reference pack unless cited)."""

    speed_action_low: float = 1.0       # speed action lower bound [m/s]
    speed_action_high: float = 2.0      # speed action upper bound [m/s]
    law_speed_low: float = 1.0          # the speed laws are sampled over [low, high] for the params-mode bounds [m/s]
    law_speed_high: float = 2.0
    law_samples: int = 201              # number of evenly spaced speeds in that sweep (5 mm/s apart)
    target_speed: float = 1.5           # default constant command [m/s] (paper-era speed-law centre v_c)
    control_dt: float = 0.25            # default action period [s], about one footstep (70 s / 280 steps)
    speed_residual: float = 0.15        # half-width of the "speed_residual" action [m/s]
    residual_filter_tau: float = 0.5    # time constant of the "speed_residual" low-pass [s] (0: none)
    params_residual_fraction: float = 0.25  # "params_residual" half-width / span of each law over law_span [-]
    law_span: tuple[float, float] = (1.25, 1.70)  # speeds over which a law's span is measured [m/s] (tracking range)
    duration: float = 70.0              # default horizon t_final [s] (the paper's 70 s)
    obs_clip: float = 1.0e6             # observations are clipped to ±obs_clip (keeps float32 finite)
    # "steps" profile: these values, each held for an equal share of the horizon (a staircase through the tracking
    # range [1.25, 1.70] m/s; the sequence itself is the environment's choice)
    steps_values: tuple[float, ...] = (1.50, 1.60, 1.70, 1.55, 1.40, 1.25, 1.45)


ENV_DEFAULTS = EnvDefaults()


class LawBound(NamedTuple):
    """Bound of one speed-modulated parameter in the reduced optimisations."""

    name: str           # layout.SPEED_LAW_NAMES entry
    low: float
    high: float
    unit: str


def _reduced_law_bounds() -> tuple[LawBound, ...]:
    by_name = {b.name: b for b in REDUCED_BOUNDS}
    return tuple(LawBound(n, by_name[n].lower, by_name[n].upper, by_name[n].unit) for n in L.SPEED_LAW_NAMES)


REDUCED_LAW_BOUNDS: tuple[LawBound, ...] = _reduced_law_bounds()
"""The reduced-optimisation bounds of the 8 speed laws, layout.SPEED_LAW_NAMES order (params.REDUCED_BOUNDS)."""


# ------------------------------------------------------------------------------------------------- value checks
def whole_ticks(seconds: Any, what: str) -> int:
    """``seconds`` as a whole number of 1 ms ticks (ValueError if it is not a positive multiple of 1 ms)."""
    s = as_float(what, seconds, "a number of seconds")
    if not (math.isfinite(s) and s > 0):
        raise ValueError(f"{what} must be a positive finite number of seconds, got {seconds!r}")
    n = round(s / TICK)
    if n < 1 or abs(n * TICK - s) > 1e-9:
        raise ValueError(f"{what} must be a positive multiple of the 1 ms controller tick, got {seconds!r} s")
    return int(n)


def check_speed(name: str, v: Any) -> float:
    """``v`` as a positive finite speed [m/s] (ValueError otherwise)."""
    f = as_float(name, v, "a speed in m/s")
    if not (math.isfinite(f) and f > 0.0):
        raise ValueError(f"{name} must be a positive finite speed [m/s], got {v!r}")
    return f


def _check_pixels(name: str, v: Any) -> None:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v <= 0:
        raise ValueError(f"{name} must be a positive integer number of pixels, got {v!r}")


# ------------------------------------------------------------------------------------------------- the groups
@dataclass(frozen=True)
class TaskConfig:
    """What the agent is asked to do and how it is scored (see the Arguments table of ``ComanRunEnv``).

    The values are kept as given; :attr:`n_ticks` and :attr:`command_speed` are the checked forms.
    """

    speed_profile: str | Callable = "random"
    target_speed: float = ENV_DEFAULTS.target_speed
    duration: float = ENV_DEFAULTS.duration
    reward_mode: str = "dense"
    fitness_variant: str = "code"
    reset_noise_scale: float = 0.0
    torque_noise: bool = True
    stim_noise: bool = False
    training_ground: bool = False
    command_preview: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.command_preview, (bool, np.bool_)):
            raise ValueError(f"command_preview must be a bool, got {self.command_preview!r}")
        if not callable(self.speed_profile):
            check_choice("speed_profile", self.speed_profile, SPEED_PROFILES, alternative="a callable t -> v [m/s]")
        check_speed("target_speed", self.target_speed)
        whole_ticks(self.duration, "duration")
        check_choice("reward_mode", self.reward_mode, REWARD_MODES)
        check_choice("fitness_variant", self.fitness_variant, FITNESS_VARIANTS)
        try:
            rns = float(self.reset_noise_scale)
        except (TypeError, ValueError):
            rns = math.nan
        if not (math.isfinite(rns) and rns >= 0.0):
            raise ValueError(f"reset_noise_scale must be a finite number >= 0, got {self.reset_noise_scale!r}")

    @property
    def n_ticks(self) -> int:
        """The horizon in 1 ms ticks."""
        return whole_ticks(self.duration, "duration")

    @property
    def command_speed(self) -> float:
        """``target_speed`` as a float [m/s]."""
        return float(self.target_speed)

    @property
    def reset_noise(self) -> float:
        """``reset_noise_scale`` as a float [rad, rad/s]."""
        return float(self.reset_noise_scale)

    def make_profile(self, seed: int) -> Callable:
        """The command profile of an episode: the callable itself, or the named profile (``"random"`` drawn from
        ``seed``) over the horizon."""
        spec = self.speed_profile
        if callable(spec):
            return spec
        if spec == "constant":
            return sp.constant(self.command_speed)
        duration = self.n_ticks * TICK
        if spec == "steps":
            vals = ENV_DEFAULTS.steps_values
            return sp.steps([duration * i / len(vals) for i in range(len(vals))], list(vals))
        if spec == "random":
            tr = sp.TRACKING_RANGE
            return sp.piecewise_random(seed, v_min=tr.v_min, v_max=tr.v_max, duration=duration)
        if spec == "stress":
            st = STRESS_COMMANDS
            return sp.piecewise_random(seed, v_min=st.v_min, v_max=st.v_max, segment_duration=st.segment_duration,
                                       duration=duration, max_acceleration=st.max_acceleration)
        return sp.fig3_like()


@dataclass(frozen=True)
class ActionConfig:
    """What the action is and how often it is taken."""

    action_mode: str = "speed"
    params_startup: str = "hold"
    control_dt: float = ENV_DEFAULTS.control_dt
    start: str = "reset"
    residual_filter_tau: float = ENV_DEFAULTS.residual_filter_tau
    params_residual_fraction: float = ENV_DEFAULTS.params_residual_fraction

    def __post_init__(self) -> None:
        check_choice("action_mode", self.action_mode, ACTION_MODES)
        check_choice("params_startup", self.params_startup, PARAMS_STARTUPS)
        check_choice("start", self.start, STARTS)
        whole_ticks(self.control_dt, "control_dt")
        for name, lo in (("residual_filter_tau", 0.0), ("params_residual_fraction", None)):
            try:
                v = float(getattr(self, name))
            except (TypeError, ValueError):
                v = math.nan
            if not (math.isfinite(v) and (v >= 0.0 if lo is not None else v > 0.0)):
                raise ValueError(f"{name} must be a finite number {'>= 0' if lo is not None else '> 0'}, got "
                                 f"{getattr(self, name)!r}")

    @property
    def residual(self) -> bool:
        """Whether the action is a residual on the shipped controller (:data:`RESIDUAL_MODES`)."""
        return self.action_mode in RESIDUAL_MODES

    @property
    def filter_gain(self) -> float:
        """Per-step gain g of the speed residual's first-order low-pass u ← u + g (a − u): 1 − exp(−Δt/τ) (1 with
        τ = 0)."""
        tau = float(self.residual_filter_tau)
        return 1.0 if tau == 0.0 else 1.0 - math.exp(-float(self.control_dt) / tau)

    @property
    def ticks_per_step(self) -> int:
        """1 ms controller ticks per step."""
        return whole_ticks(self.control_dt, "control_dt")


@dataclass(frozen=True)
class SimConfig:
    """The simulated robot: fidelity profile, controller parameter set (``None``: the shipped default) and extra
    ``Physics`` options."""

    fidelity: str = "paper"
    params: ControllerParams | str | Any | Mapping[str, Any] | None = None
    physics_kwargs: Mapping[str, Any] | None = None

    def __post_init__(self) -> None:
        check_choice("fidelity", self.fidelity, FIDELITIES)


@dataclass(frozen=True)
class RenderConfig:
    """How frames are made (the camera name is checked against the model when the environment is built)."""

    render_mode: str | None = None
    width: int = 640
    height: int = 480
    camera: str | None = None

    def __post_init__(self) -> None:
        if self.render_mode is not None:
            check_choice("render_mode", self.render_mode, RENDER_MODES, alternative="None")
        _check_pixels("width", self.width)
        _check_pixels("height", self.height)


_GROUPS: dict[str, type] = {"task": TaskConfig, "action": ActionConfig, "sim": SimConfig, "render": RenderConfig}


@dataclass(frozen=True)
class EnvConfig:
    """All settings of one ``ComanRunEnv``, by group."""

    task: TaskConfig = field(default_factory=TaskConfig)
    action: ActionConfig = field(default_factory=ActionConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    render: RenderConfig = field(default_factory=RenderConfig)

    @classmethod
    def keywords(cls) -> dict[str, str]:
        """Flat keyword argument → the group that holds it."""
        return {f.name: group for group, kind in _GROUPS.items() for f in dataclasses.fields(kind)}

    @classmethod
    def from_kwargs(cls, base: EnvConfig | None = None, **kwargs: Any) -> EnvConfig:
        """``base`` (default: all defaults) with the flat keyword arguments ``kwargs`` replacing its fields.

        Raises:
            TypeError: an unknown keyword.
            ValueError: a bad value (from the group's checks).
        """
        base = base if base is not None else cls()
        where = cls.keywords()
        unknown = sorted(set(kwargs) - set(where))
        if unknown:
            raise TypeError(f"ComanRunEnv got unexpected keyword argument(s) {unknown}; expected some of "
                            f"{sorted(where)}")
        groups = {}
        for group in _GROUPS:
            mine = {k: v for k, v in kwargs.items() if where[k] == group}
            current = getattr(base, group)
            groups[group] = dataclasses.replace(current, **mine) if mine else current
        return cls(**groups)

    def to_kwargs(self) -> dict[str, Any]:
        """The flat keyword arguments that rebuild this configuration."""
        return {f.name: getattr(getattr(self, g), f.name) for g, kind in _GROUPS.items()
                for f in dataclasses.fields(kind)}


# ------------------------------------------------------------------------------------------------- reset options
def check_reset_options(options: Mapping[str, Any] | None) -> dict[str, Any]:
    """``reset``'s ``options`` as a dict (ValueError on an unknown key or a bad ``sim_seed``)."""
    opts = dict(options or {})
    unknown = sorted(set(opts) - set(RESET_OPTIONS))
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}; expected a subset of {RESET_OPTIONS}")
    s = opts.get("sim_seed")
    if s is not None and (isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0):
        raise ValueError(f"options['sim_seed'] must be a non-negative integer, got {s!r}")
    return opts


def initial_state(params: ControllerParams, noise: np.ndarray | None, initial_speed: Any) -> dict[str, float]:
    """Initial-state overrides of an episode: the set's state plus ``noise`` on :data:`NOISY_INIT_FIELDS` (if
    given), and the initial waist forward speed ``vx_w`` [m/s] (if given)."""
    init: dict[str, float] = {}
    if noise is not None:
        base = params.init_state()
        init = {f: base[f] + float(n) for f, n in zip(NOISY_INIT_FIELDS, noise, strict=True)}
    if initial_speed is not None:
        v0 = float(initial_speed)
        if not math.isfinite(v0):
            raise ValueError(f"options['initial_speed'] must be a finite speed [m/s], got {v0!r}")
        init["vx_w"] = v0
    return init
