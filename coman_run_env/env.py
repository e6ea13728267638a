r"""``ComanRun-v0``: the Gymnasium environment over :class:`~coman_run_env.simulation.Simulation`.

The environment is a thin layer: it maps the action to a command, calls :meth:`Simulation.advance` for
``control_dt`` worth of 1 ms controller ticks, and turns the resulting state into (obs, reward, terminated,
truncated, info). The simulation loop (physics, neuromuscular controller and fitness accumulators) runs compiled;
nothing in this module runs per tick.
"""

from __future__ import annotations

import json
import math
import os
import sys
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from numba import njit

from . import assets_dir
from . import layout as L
from .params import FIDELITIES, FORMAT, REDUCED_BOUNDS, ControllerParams
from .simulation import TICK, Simulation, sample_profile
from .task import speed_profiles as sp
from .task.fitness import COMPONENT_NAMES, N_COMPONENTS, fitness_components, running_mean_speed

__all__ = [
    "ComanRunEnv", "default_params", "default_params_path", "speed_law_action_bounds", "ENV_DEFAULTS",
    "REDUCED_LAW_BOUNDS", "OBS_LAYOUT", "ACTION_MODES", "REWARD_MODES", "SPEED_PROFILES",
]

ACTION_MODES: tuple[str, ...] = ("speed", "params")
REWARD_MODES: tuple[str, ...] = ("dense", "episodic")
PARAMS_STARTUPS: tuple[str, ...] = ("hold", "action")
SPEED_PROFILES: tuple[str, ...] = ("constant", "steps", "random", "fig3")
RESET_OPTIONS: tuple[str, ...] = ("params", "target_speed", "initial_speed", "sim_seed")


# ------------------------------------------------------------------------------------------------- number tables
class EnvDefaults(NamedTuple):
    """The environment's own numbers (chosen for the environment, not taken from the reference pack unless cited)."""

    speed_action_low: float = 1.0       # speed action lower bound [m/s] (issue "ComanRun-v0")
    speed_action_high: float = 2.0      # speed action upper bound [m/s] (issue "ComanRun-v0")
    law_speed_low: float = 1.0          # the speed laws are sampled over [low, high] for the params-mode bounds [m/s]
    law_speed_high: float = 2.0
    law_samples: int = 201              # number of evenly spaced speeds in that sweep (5 mm/s apart)
    target_speed: float = 1.5           # default constant command [m/s] (paper-era speed-law centre v_c)
    control_dt: float = 0.05            # default action period [s] (70 s / 1400 = MAX_EPISODE_STEPS)
    duration: float = 70.0              # default horizon t_final [s] (FITNESS.md §1)
    obs_clip: float = 1.0e6             # observations are clipped to ±obs_clip (keeps float32 finite)
    # "steps" profile: these values, each held for an equal share of the horizon (a staircase through the tracking
    # range of REFERENCE_RESULTS.md §1, [1.25, 1.70] m/s; the sequence itself is the environment's choice)
    steps_values: tuple[float, ...] = (1.50, 1.60, 1.70, 1.55, 1.40, 1.25, 1.45)


ENV_DEFAULTS = EnvDefaults()


class LawBound(NamedTuple):
    """Bound of one speed-modulated parameter in the reduced optimisations (OPTIMIZED_PARAMS.md §4)."""

    name: str           # layout.SPEED_LAW_NAMES entry
    low: float
    high: float
    unit: str


# OPTIMIZED_PARAMS.md §4 reduced-optimisation bounds of the 8 laws, in layout.SPEED_LAW_NAMES order (the table itself
# is params.REDUCED_BOUNDS, shared with the ``reduced`` search space).
_REDUCED = {b.name: b for b in REDUCED_BOUNDS}
REDUCED_LAW_BOUNDS: tuple[LawBound, ...] = tuple(
    LawBound(n, _REDUCED[n].lower, _REDUCED[n].upper, _REDUCED[n].unit) for n in L.SPEED_LAW_NAMES)
assert tuple(b.name for b in REDUCED_LAW_BOUNDS) == L.SPEED_LAW_NAMES


class ObsSlice(NamedTuple):
    """One named block of the observation vector."""

    name: str
    size: int
    unit: str
    doc: str


OBS_LAYOUT: tuple[ObsSlice, ...] = (
    ObsSlice("joint_angles", L.N_JOINTS, "rad", "layout.JOINT_NAMES order; hip + ext., knee + flex., ankle + plantar"),
    ObsSlice("joint_rates", L.N_JOINTS, "rad/s", "same order"),
    ObsSlice("torso_pitch", 1, "rad", "world pitch of the torso, + = forward lean"),
    ObsSlice("torso_pitch_rate", 1, "rad/s", ""),
    ObsSlice("forward_speed", 1, "m/s", "waist forward velocity"),
    ObsSlice("height", 1, "m", "waist (hip-axis) height above the ground plane"),
    ObsSlice("foot_forces", 4, "m·g", "vertical ground force on sole R, toe R, sole L, toe L / robot weight"),
    ObsSlice("cpg_states", 6, "-", "Matsuoka firing states x1..x6"),
    ObsSlice("muscle_activations", L.N_MUSCLES, "-", "layout.MUSCLE_NAMES order"),
    ObsSlice("gait_phase", 3, "-", "0/1 flags: stance R, stance L, flight (controller state machine)"),
    ObsSlice("commanded_speed", 1, "m/s", "the task's command for the coming control interval"),
    ObsSlice("speed_law_values", L.N_LAWS, "phys.", "current values of the 8 speed-modulated parameters"),
    ObsSlice("time", 1, "s", "simulated time"),
)
N_OBS = sum(s.size for s in OBS_LAYOUT)

# Reset noise is added to these initial-state fields (angles [rad] and rates [rad/s]; layout.INIT_FIELDS).
_NOISY_INIT_FIELDS: tuple[str, ...] = tuple(f for f in L.INIT_FIELDS if f not in ("vx_w", "z_w", "vz_w"))


# ------------------------------------------------------------------------------------------------- helpers
def _file_fidelity(path: Path) -> str | None:
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return d.get("fidelity") if isinstance(d, dict) else None


def default_params_path(fidelity: str = "paper") -> Path | None:
    """The shipped parameter file the environment uses by default for ``fidelity``.

    Fallback order: ``assets/params/tracking.json`` if it exists and records ``fidelity``; else
    ``assets/params/<fidelity>.json`` (``fast.json`` / ``paper.json``); else ``assets/params/paper.json``;
    ``None`` if none exists (then :meth:`ControllerParams.paper` is used).
    """
    if fidelity not in FIDELITIES:
        raise ValueError(f"unknown fidelity {fidelity!r}; expected one of {FIDELITIES}")
    d = assets_dir() / "params"
    tracking = d / "tracking.json"
    if tracking.is_file() and _file_fidelity(tracking) == fidelity:
        return tracking
    for candidate in (d / f"{fidelity}.json", d / "paper.json"):
        if candidate.is_file():
            return candidate
    return None


def default_params(fidelity: str = "paper") -> ControllerParams:
    """The best shipped controller parameter set for ``fidelity`` (see :func:`default_params_path`).

    Loading a set made for another fidelity (e.g. ``paper.json`` under ``"fast"`` when no ``fast.json`` ships) gives
    the UserWarning of :meth:`ControllerParams.load`.
    """
    path = default_params_path(fidelity)
    return ControllerParams.paper() if path is None else ControllerParams.load(path, fidelity=fidelity)


def speed_law_action_bounds(params: ControllerParams) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the ``"params"`` action: union of :data:`REDUCED_LAW_BOUNDS` and the range that ``params``'s speed
    laws take for target speeds in [1.0, 2.0] m/s (layout.SPEED_LAW_NAMES order, physical units)."""
    d = ENV_DEFAULTS
    v = np.linspace(d.law_speed_low, d.law_speed_high, d.law_samples)
    laws = np.array([params.speed_laws(float(vi)) for vi in v])      # after the 6th strike: the laws themselves
    low = np.minimum(np.array([b.low for b in REDUCED_LAW_BOUNDS]), laws.min(axis=0))
    high = np.maximum(np.array([b.high for b in REDUCED_LAW_BOUNDS]), laws.max(axis=0))
    return low, high


def _obs_gather() -> np.ndarray:
    """Index map from the source vector [sensors | cout | command, time] to the observation (OBS_LAYOUT order)."""
    ns, nc = L.N_SENSORS, L.N_COUT
    cmd, t = ns + nc, ns + nc + 1
    idx: list[int] = []
    idx += [L.S_Q + j for j in range(L.N_JOINTS)]
    idx += [L.S_DQ + j for j in range(L.N_JOINTS)]
    idx += [L.S_TORSO_PITCH, L.S_TORSO_RATE, L.S_WAIST_VX, L.S_WAIST_Z]
    idx += [L.S_F_SOLE_R, L.S_F_TOE_R, L.S_F_SOLE_L, L.S_F_TOE_L]
    idx += [ns + L.C_CPG_X + k for k in range(6)]
    idx += [ns + L.C_ACT + m for m in range(L.N_MUSCLES)]
    idx += [ns + L.C_STANCE_R, ns + L.C_STANCE_L, ns + L.C_FLIGHT]
    idx += [cmd]
    idx += [ns + L.C_LAWS + k for k in range(L.N_LAWS)]
    idx += [t]
    assert len(idx) == N_OBS
    return np.array(idx, dtype=np.int64)


def _observation_structure() -> dict[str, slice]:
    out, i = {}, 0
    for s in OBS_LAYOUT:
        out[s.name] = slice(i, i + s.size)
        i += s.size
    return out


# Scalar read-out of one step (filled by _readout): indices into the float64 array
SC_T, SC_X, SC_VX, SC_V1, SC_STANCE_R, SC_STANCE_L, SC_FLIGHT, SC_TOTAL = range(8)
SC_COMP = 8                                    # the 7 fitness components so far, task.fitness.COMPONENT_NAMES order
N_SC = SC_COMP + N_COMPONENTS


@njit(cache=True)
def _clip_action(a: np.ndarray, low: np.ndarray, high: np.ndarray, out: np.ndarray) -> int:
    """Clip ``a`` into ``out`` (float64); return −1 if ``a`` has a non-finite value, 1 if clipped, else 0."""
    flag = 0
    for i in range(a.shape[0]):
        x = float(a[i])
        if not math.isfinite(x):
            return -1
        if x < low[i]:
            x = low[i]
            flag = 1
        elif x > high[i]:
            x = high[i]
            flag = 1
        out[i] = x
    return flag


@njit(cache=True)
def _readout(sensors: np.ndarray, cout: np.ndarray, mc: np.ndarray, ms: np.ndarray, cmd_next: float,
             gather: np.ndarray, scale: np.ndarray, lim: float, obs: np.ndarray, sc: np.ndarray) -> bool:
    """Write the observation (float32; non-finite values replaced by 0 / ±lim, all clipped to ±lim) and the scalar
    read-out ``sc`` (SC_* layout); return whether every observed value was finite."""
    ns, nc = sensors.shape[0], cout.shape[0]
    finite = True
    for i in range(gather.shape[0]):
        g = gather[i]
        if g < ns:
            x = sensors[g]
        elif g < ns + nc:
            x = cout[g - ns]
        elif g == ns + nc:
            x = cmd_next
        else:
            x = sensors[L.S_T]
        x = x * scale[i]
        if not math.isfinite(x):
            finite = False
            x = 0.0 if math.isnan(x) else (lim if x > 0.0 else -lim)
        obs[i] = min(max(x, -lim), lim)
    comp = sc[SC_COMP:SC_COMP + N_COMPONENTS]
    fitness_components(mc, ms, comp)
    total = 0.0
    for k in range(N_COMPONENTS):          # left to right, as FitnessResult.total = sum(components)
        total += comp[k]
    sc[SC_TOTAL] = total
    sc[SC_T] = sensors[L.S_T]
    sc[SC_X] = sensors[L.S_WAIST_X]
    sc[SC_VX] = sensors[L.S_WAIST_VX]
    v1 = running_mean_speed(mc, ms)
    sc[SC_V1] = v1 if math.isfinite(v1) else sensors[L.S_WAIST_VX]
    sc[SC_STANCE_R] = cout[L.C_STANCE_R]
    sc[SC_STANCE_L] = cout[L.C_STANCE_L]
    sc[SC_FLIGHT] = cout[L.C_FLIGHT]
    return finite


def _ticks(seconds: float, what: str) -> int:
    """``seconds`` as a whole number of 1 ms ticks (ValueError if it is not a positive multiple of 1 ms)."""
    try:
        s = float(seconds)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number of seconds, got {seconds!r}") from None
    if not (math.isfinite(s) and s > 0):
        raise ValueError(f"{what} must be a positive finite number of seconds, got {seconds!r}")
    n = round(s / TICK)
    if n < 1 or abs(n * TICK - s) > 1e-9:
        raise ValueError(f"{what} must be a positive multiple of the 1 ms controller tick, got {seconds!r} s")
    return int(n)


def _describe(profile: Callable) -> str:
    return repr(profile) if isinstance(profile, sp.SpeedProfile) else getattr(profile, "__name__", repr(profile))


# ------------------------------------------------------------------------------------------------- the environment
class ComanRunEnv(gym.Env, EzPickle):
    r"""
    ## Description
    COMAN, a compliant humanoid of 28.98 kg (COMAN_MODEL.md §3), runs in the sagittal plane under the neuromuscular
    controller of Harding et al., *Augmented Neuromuscular Gait Controller Enables Real-time Tracking of Bipedal
    Running Speed*: 24 Hill muscles driven by reflexes and a 6-neuron Matsuoka CPG produce the joint torques; eight
    controller parameters are modulated by the target speed ("speed laws"). The task is to run at the task's
    commanded speed. The agent acts *on the controller*, not on the joints: either it chooses the target speed fed to
    the speed laws (``action_mode="speed"``) or it sets the eight speed-modulated parameters directly
    (``action_mode="params"``). The episode is scored with the paper's 7-term fitness (maximum 2600), the number
    that :func:`coman_run_env.evaluate` computes.

    ## Action Space
    Actions are in physical units, held for ``control_dt`` (default 0.05 s = 50 controller ticks of 1 ms). Actions
    outside the Box are clipped (``info["action_clipped"]`` is then True); a NaN or infinite action raises
    ``ValueError``.

    ``action_mode="speed"`` (default): ``Box(1.0, 2.0, (1,), float32)``.

    | Num | Action                                  | Min | Max | Unit |
    |-----|-----------------------------------------|-----|-----|------|
    | 0   | target speed v_ref fed to the speed laws | 1.0 | 2.0 | m/s  |

    Passing the observed command through (``action = obs[observation_structure["commanded_speed"]]``, or exactly
    ``info["commanded_speed"]``) is the paper's controller. A parameter set with a speed limit
    (``ControllerParams.v_ref_max``, e.g. ``tracking_s7.json``'s 1.575 m/s; the default ``tracking.json`` (session 18)
    has none) feeds min(action, v_ref_max) to the laws from the 6th strike on. A set with a lead on the command's
    slope (``ControllerParams.command_lead_time``) applies it to the action as to any command: a changing action is
    led by T times its slope over the last ``command_lead_window`` seconds.

    ``action_mode="params"``: ``Box(low, high, (8,), float32)``, the eight speed-modulated parameters
    (layout.SPEED_LAW_NAMES order), overriding the polynomial speed laws through
    ``Simulation.set_speed_law_values`` (the target speed fed to the controller is then the task's command).
    Start-up (`params_startup`): with `"hold"` (default) the controller keeps its own laws at v_c until the 6th
    detected strike and the action takes effect from that strike on, so both modes share the paper's start-up rule
    (CONTROLLER.md §11: in speed mode the commanded v_ref is ignored until then too) and the speed-law baseline
    ``action = params.speed_laws(command)`` reproduces the speed-mode pass-through exactly. `"action"`: the action
    applies from the first step, start-up included.
    The bounds are the union of the reduced-optimisation bounds (OPTIMIZED_PARAMS.md §4) and the range the
    construction-time parameter set's own laws take for v_ref in [1.0, 2.0] m/s (:func:`speed_law_action_bounds`),
    so that every value the shipped controller would use is reachable. With the default set
    (``assets/params/paper.json``, v_c = 1.5 m/s):

    | Num | Parameter | Reduced bounds | paper.json laws, 1.0–2.0 m/s | Box low | Box high | Unit |
    |-----|-----------|----------------|-------------------------------|---------|----------|------|
    | 0   | τ (tau)   | [0.01, 0.15]   | [0.03993, 0.05732]            | 0.01    | 0.15     | s    |
    | 1   | k_HFL1    | [0.3, 8.1]     | [4.904, 8.368]                | 0.3     | 8.368    | -    |
    | 2   | k_HFL2    | [1, 12]        | [7.012, 37.07]                | 1       | 37.07    | -    |
    | 3   | k_HAM     | [0.3, 7]       | [5.98, 12.9]                  | 0.3     | 12.9     | -    |
    | 4   | G_VAS     | [0.82, 5]      | [0.2005, 4.873]               | 0.2005  | 5        | -    |
    | 5   | G_GAS     | [0, 20]        | [7.683, 13.92]                | 0       | 20       | -    |
    | 6   | G_SOL     | [0.6, 5]       | [3.583, 8.54]                 | 0.6     | 8.54     | -    |
    | 7   | G_ST      | [0.4, 7]       | [3.321, 10.51]                | 0.4     | 10.51    | -    |

    (At v_ref = 1.5 m/s the paper set's laws give τ 0.05286 s, k_HFL1 6.636, k_HFL2 9.503, k_HAM 5.994, G_VAS 2.537,
    G_GAS 10.80, G_SOL 4.605, G_ST 6.913.) The Box is fixed at construction: a different set passed later through
    ``reset(options={"params": ...})`` does not change it.

    ## Observation Space
    A flat ``Box(-1e6, 1e6, (71,), float32)``; ``env.unwrapped.observation_structure`` maps each block name to its
    slice (``OBS_LAYOUT`` lists sizes and units). Values are noise-free, read from the true model state after the
    step's last tick. Observations are always finite: non-finite values (only an unstable simulation produces them)
    are replaced by 0 / ±1e6 and the episode terminates with ``info["unstable"]``.

    | Num   | Key                  | Size | Observation                                                    | Unit  |
    |-------|----------------------|------|----------------------------------------------------------------|-------|
    | 0–9   | `joint_angles`       | 10   | hip, knee, ankle R; hip, knee, ankle L; shoulder, elbow R, L   | rad   |
    | 10–19 | `joint_rates`        | 10   | their rates                                                    | rad/s |
    | 20    | `torso_pitch`        | 1    | world pitch of the torso, + = forward lean                     | rad   |
    | 21    | `torso_pitch_rate`   | 1    | its rate                                                       | rad/s |
    | 22    | `forward_speed`      | 1    | waist forward velocity                                         | m/s   |
    | 23    | `height`             | 1    | waist (hip-axis) height                                        | m     |
    | 24–27 | `foot_forces`        | 4    | vertical ground force on sole R, toe R, sole L, toe L / (m·g)  | -     |
    | 28–33 | `cpg_states`         | 6    | Matsuoka CPG firing states x1..x6                              | -     |
    | 34–57 | `muscle_activations` | 24   | muscle activations, layout.MUSCLE_NAMES order                  | -     |
    | 58–60 | `gait_phase`         | 3    | 0/1 flags: stance R, stance L, flight (controller state)       | -     |
    | 61    | `commanded_speed`    | 1    | the task's command at the next tick                            | m/s   |
    | 62–69 | `speed_law_values`   | 8    | current τ, k_HFL1, k_HFL2, k_HAM, G_VAS, G_GAS, G_SOL, G_ST    | phys. |
    | 70    | `time`               | 1    | simulated time                                                 | s     |

    Joint order is layout.JOINT_NAMES; hip + = extension, knee + = flexion, ankle + = plantar-flexion, shoulder + =
    arm backward. m·g is the model's total weight. `commanded_speed` is what to track during the coming interval.
    `speed_law_values` are the values the controller uses (the laws at v_c before the 6th strike, in params mode too
    unless `params_startup="action"`; after it the laws at the command, or the action in params mode; 0 at reset
    before the first controller tick); τ in s, the gains dimensionless.

    ## Rewards
    The fitness F (FITNESS.md §2; 7 components: speed 700, CPG prediction 500, posture 350, time 300, distance 300,
    flight 250, energy 200) always scores the *task's commanded speed*, never the action. A constant command (the
    profile's ``is_constant`` is True) uses the original formula; a time-varying one ("steps", "random", "fig3", a
    plain callable) scores the 1 s running mean speed against the command (DESIGN.md, Principles).

    - ``reward_mode="dense"`` (default): reward_k = F(t_{k+1}) − F(t_k), where F(t) is the fitness "so far" computed
      from the accumulators and F(t_0) := 0 at reset. The increments telescope: the undiscounted return of an episode
      equals its final fitness (exactly, up to floating-point summation). Increments can be negative (e.g. when the
      mean speed drifts away from the command). The first reward includes the flight term's pre-start value (≈ 2.78).
    - ``reward_mode="episodic"``: 0 on every step, then the exact fitness on the last one.

    In both modes ``info["fitness"]`` on the last step is the exact fitness of ``Simulation.metrics.fitness()``, the
    code path of :func:`~coman_run_env.evaluate`, so agents trained on either reward are compared on the same number.

    ## Starting State
    The Table I initial state of the parameter set (OPTIMIZED_PARAMS.md §5; waist forward speed 1.5 m/s with the
    paper set); ``options["initial_speed"]`` overrides the speed. With ``reset_noise_scale`` = s > 0, each initial
    angle and rate except the waist translation (θ_w, θ̇_w and the six leg joint angles and rates) gets
    :math:`\mathcal{U}(-s, s)` noise [rad, rad/s] drawn from ``np_random``.

    ## Episode End
    ### Termination
    On a stop condition of the paper (FITNESS.md §4): waist-to-lowest-sole height ≤ 0.15 m, a joint outside its stop
    range, or a numerical instability (NaN/inf or absurd state; then ``info["unstable"]`` is True).
    ### Truncation
    When the simulated time reaches ``duration``: the environment truncates itself there whatever ``control_dt`` is
    (the last step is shortened if ``control_dt`` does not divide ``duration``). ``ComanRun-v0`` is registered with
    ``max_episode_steps=1400`` (70 s at 0.05 s); with another ``control_dt``, pass
    ``max_episode_steps=math.ceil(duration / control_dt)`` to ``gym.make``, else the TimeLimit wrapper may cut the
    episode before ``duration`` (it then carries no ``info["fitness"]``; ``info["fitness_so_far"]`` is always there).

    ## Arguments
    All keyword-only; an unknown keyword or mode name raises at ``gym.make`` time.

    ```python
    import gymnasium as gym
    import coman_run_env  # registers ComanRun-v0
    env = gym.make("ComanRun-v0", action_mode="speed", speed_profile="random", fidelity="fast")
    ```

    | Parameter           | Type                  | Default      | Description                                       |
    |---------------------|-----------------------|--------------|---------------------------------------------------|
    | `action_mode`       | **str**               | `"speed"`    | `"speed"` or `"params"` (see Action Space)        |
    | `params_startup`    | **str**               | `"hold"`     | params mode before the 6th strike (Action Space)  |
    | `speed_profile`     | **str \| callable**   | `"constant"` | the task's command (see below)                    |
    | `target_speed`      | **float**             | `1.5`        | command of `"constant"` [m/s]                     |
    | `reward_mode`       | **str**               | `"dense"`    | `"dense"` or `"episodic"` (see Rewards)           |
    | `fidelity`          | **str**               | `"paper"`    | `"paper"` or `"fast"` (DESIGN.md, Fidelity)       |
    | `params`            | **see below**         | `None`       | controller parameters                             |
    | `control_dt`        | **float**             | `0.05`       | action period [s], a positive multiple of 1 ms    |
    | `duration`          | **float**             | `70.0`       | horizon t_final [s], a positive multiple of 1 ms  |
    | `reset_noise_scale` | **float**             | `0.0`        | initial angle/rate noise half-width [rad, rad/s]  |
    | `torque_noise`      | **bool**              | `True`       | ±0.4 N·m torque-sensor noise (COMAN_MODEL.md §8)  |
    | `stim_noise`        | **bool**              | `False`      | ±5 % stimulation noise (CONTROLLER.md §10)        |
    | `training_ground`   | **bool**              | `False`      | ground bumps after 10 s (COMAN_MODEL.md §7.5)     |
    | `fitness_variant`   | **str**               | `"code"`     | `"code"` or `"paper"` (FITNESS.md §6)             |
    | `physics_kwargs`    | **dict \| None**      | `None`       | extra `Physics` options, e.g. `{"contact": "soft"}` |
    | `render_mode`       | **str \| None**       | `None`       | `"rgb_array"` or `"human"` (see below)            |
    | `width`, `height`   | **int**               | `640`, `480` | rendered frame size [px]                          |
    | `camera`            | **str \| None**       | `None`       | MJCF camera name (default: the tracking camera)   |

    - `speed_profile`: `"constant"` (`target_speed`); `"steps"` (the staircase 1.50, 1.60, 1.70, 1.55, 1.40, 1.25,
      1.45 m/s, each value held for 1/7 of `duration`); `"random"` (`piecewise_random` in [1.25, 1.70] m/s over
      `duration`, re-drawn at every reset from `np_random`); `"fig3"` (`fig3_like()`, 70 s); or any callable
      t [s] → v [m/s], vectorised or scalar, whose `is_constant` attribute (default False) selects the
      constant-command formula. ``env.unwrapped.speed_profile`` is the profile of the current episode.
    - `params`: a `ControllerParams`; a path to a parameter file (loaded for `fidelity`, with a warning if it was
      made for another) or the same content as a dict (`ControllerParams.to_dict()`, recognised by its "format"
      key); a dict of overrides name → value of some values of the default set (bound-checked); or `None` for
      :func:`default_params` (`assets/params/tracking.json` if it records this fidelity, else
      `assets/params/<fidelity>.json`, else `paper.json`). ``info["params_source"]`` says which.
    - `torque_noise` is on in evaluation runs; `stim_noise` and `training_ground` are the original's
      optimisation-only disturbances.
    - `render_mode="rgb_array"` renders offscreen with ``mujoco.Renderer`` (headless machines: ``MUJOCO_GL=egl``
      set before mujoco is imported); `"human"` opens ``mujoco.viewer`` (without a display it warns once and does
      nothing). The default camera is the model's `"track"` camera (trackcom), else a free camera following the
      waist. ``metadata["render_fps"]`` is 1 / `control_dt`.

    ## Reset options
    ``reset(seed=None, options=None)``; options apply to that episode only (the next reset without them returns to
    the constructor's settings). Unknown keys raise ``ValueError``.

    | Key               | Type                             | Effect                                               |
    |-------------------|----------------------------------|------------------------------------------------------|
    | `"params"`        | ControllerParams \| path \| dict | this episode's parameters (dict: overrides, checked) |
    | `"target_speed"`  | float                            | this episode's command is `constant(target_speed)`   |
    | `"initial_speed"` | float                            | initial waist forward speed, init field `vx_w` [m/s] |
    | `"sim_seed"`      | int                              | Simulation master seed (instead of a drawn one)      |

    ## Seeding
    ``reset(seed=s)`` seeds ``np_random``. Every reset then draws, in this order, (1) the Simulation master seed
    ``np_random.integers(2**63)`` (torque and stimulation noise; :class:`Simulation` splits it into streams), (2) the
    "random" profile's seed ``np_random.integers(2**63)`` (drawn whatever the profile, so the stream never depends
    on it), (3) the reset noise (only if ``reset_noise_scale`` > 0). Two environments seeded alike are therefore
    bit-identical, also in later episodes reset without a seed. ``info["sim_seed"]`` and ``info["profile_seed"]`` at
    reset record the seeds. ``simulate(env.unwrapped.sim.params, env.unwrapped.speed_profile, duration=duration,
    seed=info["sim_seed"], fidelity=fidelity)`` (same noise options) then reproduces, bit for bit, an episode whose
    speed actions pass ``info["commanded_speed"]`` through, provided the command is constant over each control
    interval (the 1 ms ticks k·control_dt < t ≤ (k+1)·control_dt); ``options["sim_seed"]`` does the converse.

    ## Info
    | Key                              | When      | Meaning                                                       |
    |----------------------------------|-----------|---------------------------------------------------------------|
    | `t`                              | always    | simulated time [s]                                            |
    | `x_position`, `x_velocity`       | always    | waist x [m] and forward velocity [m/s]                        |
    | `v_mean_1s`                      | always    | 1 s trailing mean waist speed [m/s] (`x_velocity` at reset)   |
    | `commanded_speed`                | always    | command at the next tick, float64 (= the observation's) [m/s] |
    | `tracking_error`                 | always    | `x_velocity` − the command at the current time [m/s]          |
    | `stance_r`, `stance_l`, `flight` | always    | gait phase flags (bool)                                       |
    | `fitness_so_far`                 | always    | F(t): the fitness if the run ended now                        |
    | `fitness_components`             | always    | its 7 components, dict name → value                           |
    | `unstable`, `fell`, `status`     | always    | numerical instability; any stop condition; layout.ST_* code   |
    | `action_clipped`                 | step      | the action was outside the Box and was clipped                |
    | `fitness`, `t_end`               | last step | exact final fitness; end time of the run [s]                  |
    | `fidelity`, `speed_profile`      | reset     | the fidelity; repr of this episode's profile                  |
    | `params_source`                  | reset     | where the parameter set came from                             |
    | `sim_seed`, `profile_seed`       | reset     | the seeds drawn for this episode (see Seeding)                |
    | `action_mode`, `reward_mode`     | reset     | the modes                                                     |

    ## Attributes
    ``env.unwrapped`` exposes ``sim`` (the current :class:`~coman_run_env.simulation.Simulation`: sensors, controller
    outputs, metrics), ``speed_profile`` (this episode's command profile), ``observation_structure``, ``control_dt``
    (= ``dt``) and ``duration`` [s]. Pickling re-creates the environment from its constructor arguments (the state
    of a running episode is not carried over; a lambda speed profile cannot be pickled, a module-level function can).

    ## Version History
    * v0: initial version.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(
        self,
        *,
        action_mode: str = "speed",
        params_startup: str = "hold",
        speed_profile: str | Callable = "constant",
        target_speed: float = ENV_DEFAULTS.target_speed,
        reward_mode: str = "dense",
        fidelity: str = "paper",
        params: ControllerParams | str | os.PathLike | Mapping[str, float] | None = None,
        control_dt: float = ENV_DEFAULTS.control_dt,
        duration: float = ENV_DEFAULTS.duration,
        reset_noise_scale: float = 0.0,
        torque_noise: bool = True,
        stim_noise: bool = False,
        training_ground: bool = False,
        fitness_variant: str = "code",
        physics_kwargs: Mapping[str, Any] | None = None,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        camera: str | None = None,
    ) -> None:
        EzPickle.__init__(
            self, action_mode=action_mode, params_startup=params_startup, speed_profile=speed_profile,
            target_speed=target_speed, reward_mode=reward_mode, fidelity=fidelity,
            params=params.to_dict() if isinstance(params, ControllerParams) else params,  # pickles as a plain dict
            control_dt=control_dt, duration=duration,
            reset_noise_scale=reset_noise_scale, torque_noise=torque_noise, stim_noise=stim_noise,
            training_ground=training_ground, fitness_variant=fitness_variant, physics_kwargs=physics_kwargs,
            render_mode=render_mode, width=width, height=height, camera=camera)
        if action_mode not in ACTION_MODES:
            raise ValueError(f"unknown action_mode {action_mode!r}; expected one of {ACTION_MODES}")
        if params_startup not in PARAMS_STARTUPS:
            raise ValueError(f"unknown params_startup {params_startup!r}; expected one of {PARAMS_STARTUPS}")
        if reward_mode not in REWARD_MODES:
            raise ValueError(f"unknown reward_mode {reward_mode!r}; expected one of {REWARD_MODES}")
        if fidelity not in FIDELITIES:
            raise ValueError(f"unknown fidelity {fidelity!r}; expected one of {FIDELITIES}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; expected None or one of "
                             f"{tuple(self.metadata['render_modes'])}")
        if not (isinstance(speed_profile, str) and speed_profile in SPEED_PROFILES) and not callable(speed_profile):
            raise ValueError(f"unknown speed_profile {speed_profile!r}; expected one of {SPEED_PROFILES} or a "
                             "callable t -> v [m/s]")
        self.target_speed = self._check_speed("target_speed", target_speed)
        rns = float(reset_noise_scale)
        if not (math.isfinite(rns) and rns >= 0.0):
            raise ValueError(f"reset_noise_scale must be a finite number >= 0, got {reset_noise_scale!r}")
        for name, v in (("width", width), ("height", height)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v <= 0:
                raise ValueError(f"{name} must be a positive integer number of pixels, got {v!r}")

        self.action_mode = action_mode
        self.params_startup = params_startup
        self.reward_mode = reward_mode
        self.fidelity = fidelity
        self.render_mode = render_mode
        self.reset_noise_scale = rns
        self.control_dt = float(control_dt)
        self._ticks_per_step = _ticks(control_dt, "control_dt")
        self._n_total = _ticks(duration, "duration")
        self.duration = self._n_total * TICK
        self.width, self.height, self.camera = int(width), int(height), camera
        self._profile_spec = speed_profile
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.control_dt}

        # parameter set of the constructor (default: the best shipped set for this fidelity)
        self._base_params, self._base_params_source = self._resolve_params(params, None, "kwarg")

        base_profile = self._make_profile(speed_profile, seed=0)
        self._sim_kwargs = dict(fidelity=fidelity, duration=self.duration, torque_noise=bool(torque_noise),
                                stim_noise=bool(stim_noise), training_ground=bool(training_ground),
                                fitness_variant=fitness_variant,
                                physics_kwargs=dict(physics_kwargs) if physics_kwargs else None)
        # one Simulation per scoring mode (constant / time-varying command), created on first use; the first one's
        # model also serves rendering (all have the same model), so switching never recreates the renderer
        self._sims: dict[bool, Simulation] = {}
        self._render_model = None
        self.sim = self._get_sim(bool(getattr(base_profile, "is_constant", False)))
        if action_mode == "params" and not hasattr(self.sim, "set_speed_law_values"):
            raise NotImplementedError("action_mode='params' needs Simulation.set_speed_law_values(values), which this "
                                      "version of coman_run_env.simulation does not provide yet")
        self.speed_profile: Callable = base_profile

        # spaces
        d = ENV_DEFAULTS
        if action_mode == "speed":
            low, high = np.array([d.speed_action_low]), np.array([d.speed_action_high])
        else:
            low, high = speed_law_action_bounds(self._base_params)
        self.action_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self._act_low = self.action_space.low.astype(np.float64)
        self._act_high = self.action_space.high.astype(np.float64)
        self.observation_space = spaces.Box(-d.obs_clip, d.obs_clip, shape=(N_OBS,), dtype=np.float32)
        self.observation_structure: dict[str, slice] = _observation_structure()
        if camera is not None:
            self._camera_id()                            # unknown camera names fail at make time

        # observation gather map; foot forces scaled by the robot weight
        self._gather = _obs_gather()
        self._scale = np.ones(N_OBS)
        self._scale[self.observation_structure["foot_forces"]] = self._inv_weight
        self._sc = np.zeros(N_SC)
        self._arange = np.arange(self._ticks_per_step + 1, dtype=np.int64)

        # episode state
        self._needs_reset = True
        self._cmd_next = self.target_speed
        self._cmd_now = self.target_speed
        self._f_prev = 0.0
        self._episode_info: dict[str, Any] = {}
        # rendering state (created lazily)
        self._renderer = None
        self._viewer = None
        self._viewer_failed = False
        self._render_data = None
        self._free_cam = None

    # ------------------------------------------------------------------------------------------- construction helpers
    @staticmethod
    def _check_speed(name: str, v: Any) -> float:
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a speed in m/s, got {v!r}") from None
        if not (math.isfinite(f) and f > 0.0):
            raise ValueError(f"{name} must be a positive finite speed [m/s], got {v!r}")
        return f

    def _resolve_params(self, spec: Any, base: ControllerParams | None, where: str) -> tuple[ControllerParams, str]:
        """``spec`` as a parameter set and a description of its source; ``base`` (None = :func:`default_params`)
        is the set that ``None`` stands for and that a dict of overrides modifies."""
        if isinstance(spec, Mapping) and spec.get("format") == FORMAT:       # a whole set, as in a parameter file
            return ControllerParams.from_dict(spec, fidelity=self.fidelity), f"parameter dict ({where})"
        if spec is None or isinstance(spec, Mapping):
            if base is None:
                path = default_params_path(self.fidelity)
                base = ControllerParams.paper() if path is None else ControllerParams.load(path, fidelity=self.fidelity)
                source = str(path) if path is not None else "ControllerParams.paper()"
            else:
                source = self._base_params_source
            if spec is None:
                return base, source
        if isinstance(spec, ControllerParams):
            if spec.fidelity != self.fidelity:        # as ControllerParams.load warns for a file
                warnings.warn(f"parameter set was made for fidelity {spec.fidelity!r} but is used with fidelity "
                              f"{self.fidelity!r}", UserWarning, stacklevel=4)
            return spec, f"ControllerParams given ({where})"
        if isinstance(spec, (str, os.PathLike)):
            return ControllerParams.load(spec, fidelity=self.fidelity), str(spec)
        if isinstance(spec, Mapping):
            return base.replace(**{str(k): v for k, v in spec.items()}), f"{source} with overrides {sorted(spec)}"
        raise ValueError(f"params must be a ControllerParams, a path to a parameter file, a dict of overrides or "
                         f"None; got {type(spec).__name__}")

    def _make_profile(self, spec: str | Callable, seed: int) -> Callable:
        if callable(spec):
            return spec
        if spec == "constant":
            return sp.constant(self.target_speed)
        if spec == "steps":
            vals = ENV_DEFAULTS.steps_values
            return sp.steps([self.duration * i / len(vals) for i in range(len(vals))], list(vals))
        if spec == "random":
            tr = sp.TRACKING_RANGE
            return sp.piecewise_random(seed, v_min=tr.v_min, v_max=tr.v_max, duration=self.duration)
        return sp.fig3_like()

    def _get_sim(self, constant_command: bool) -> Simulation:
        """The Simulation scoring a constant (True) or time-varying (False) command, created on first use."""
        sim = self._sims.get(constant_command)
        if sim is None:
            sim = Simulation(self._base_params, seed=0, constant_command=constant_command, **self._sim_kwargs)
            self._sims[constant_command] = sim
            if self._render_model is None:
                model = sim.physics.model
                self._render_model = model
                self._inv_weight = 1.0 / (float(np.sum(model.body_mass)) * abs(float(model.opt.gravity[2])))
        return sim

    # ------------------------------------------------------------------------------------------- properties
    @property
    def dt(self) -> float:
        """Duration of one step [s] (= ``control_dt``)."""
        return self.control_dt

    # ------------------------------------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        opts = dict(options or {})
        unknown = sorted(set(opts) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; expected a subset of {RESET_OPTIONS}")
        rng = self.np_random
        sim_seed = int(rng.integers(2**63))
        profile_seed = int(rng.integers(2**63))
        noise = (rng.uniform(-self.reset_noise_scale, self.reset_noise_scale, size=len(_NOISY_INIT_FIELDS))
                 if self.reset_noise_scale > 0.0 else None)
        if opts.get("sim_seed") is not None:
            s = opts["sim_seed"]
            if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
                raise ValueError(f"options['sim_seed'] must be a non-negative integer, got {s!r}")
            sim_seed = int(s)

        if "params" in opts:
            params, params_source = self._resolve_params(opts["params"], self._base_params, "options")
        else:
            params, params_source = self._base_params, self._base_params_source
        if opts.get("target_speed") is not None:
            profile = sp.constant(self._check_speed("options['target_speed']", opts["target_speed"]))
        else:
            profile = self._make_profile(self._profile_spec, profile_seed)
        self.speed_profile = profile

        init: dict[str, float] = {}
        if noise is not None:
            base = params.init_state()
            init = {f: base[f] + float(n) for f, n in zip(_NOISY_INIT_FIELDS, noise, strict=True)}
        if opts.get("initial_speed") is not None:
            v0 = float(opts["initial_speed"])
            if not math.isfinite(v0):
                raise ValueError(f"options['initial_speed'] must be a finite speed [m/s], got {v0!r}")
            init["vx_w"] = v0

        is_const = bool(getattr(profile, "is_constant", False))
        self.sim = self._get_sim(is_const)
        self.sim.reset(sim_seed, params=params if params is not self.sim.params else None, init=init or None)
        if self.action_mode == "params":
            self.sim.set_speed_law_values(None)

        v = sample_profile(profile, np.array([0.0, TICK]))
        self._cmd_now, self._cmd_next = float(v[0]), float(v[1])
        self._f_prev = 0.0
        self._needs_reset = False
        self._episode_info = {
            "fidelity": self.fidelity, "speed_profile": _describe(profile), "params_source": params_source,
            "sim_seed": sim_seed, "profile_seed": profile_seed, "action_mode": self.action_mode,
            "reward_mode": self.reward_mode,
        }
        obs, finite = self._get_obs()
        info = self._state_info()
        info.update(self._episode_info)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("ComanRunEnv.step() called before reset() or after the episode ended; call reset()")
        clipped, was_clipped = self._check_action(action)

        sim = self.sim
        ticks_before = sim.ticks
        n = min(self._ticks_per_step, self._n_total - ticks_before)
        profile = self.speed_profile
        if type(profile) is sp.Constant:                    # the command is one number: no sampling needed
            v_cmd = v_next = v_now = profile.v
        else:
            # command at the n ticks of this step (t = ticks + 1 … ticks + n ms) and at the next step's first tick
            v = sample_profile(profile, (ticks_before + 1 + self._arange[: n + 1]) * TICK)
            v_cmd, v_next = v[:n], float(v[n])
        if self.action_mode == "speed":
            state = sim.advance(float(clipped[0]), n, v_cmd)
        else:
            sim.set_speed_law_values(clipped, hold_until_switch=self.params_startup == "hold")
            state = sim.advance(v_cmd, n, v_cmd)
        if type(profile) is not sp.Constant:
            v_now = float(v_cmd[max(state.ticks - ticks_before, 1) - 1])   # last tick run (< n after a stop)
        self._cmd_now, self._cmd_next = v_now, v_next

        obs, finite = self._get_obs()
        terminated = state.fell or not finite
        truncated = (not terminated) and sim.ticks >= self._n_total
        info = self._state_info()
        f_now = info["fitness_so_far"]
        if not finite:
            info["unstable"] = info["fell"] = True
        info["action_clipped"] = was_clipped
        if terminated or truncated:
            final = sim.metrics.fitness()                  # evaluate()'s code path: the number agents are compared on
            f_now = float(final.total)
            info["fitness"] = info["fitness_so_far"] = f_now
            info["fitness_components"] = dict(final.components)
            info["t_end"] = sim.t
            self._needs_reset = True
        if not math.isfinite(f_now):
            f_now = self._f_prev
        if self.reward_mode == "dense":
            reward = f_now - self._f_prev
        else:
            reward = f_now if self._needs_reset else 0.0
        self._f_prev = f_now
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """Render the current state: an (height, width, 3) uint8 frame for ``"rgb_array"``, ``None`` otherwise."""
        if self.render_mode is None:
            gym.logger.warn("ComanRunEnv.render() called without a render_mode; pass render_mode='rgb_array' or "
                            "'human' to the constructor (gym.make)")
            return None
        if self.render_mode == "rgb_array":
            return self._render_rgb(self._sync_render_data())
        return self._render_human()

    def close(self) -> None:
        """Release the renderer and viewer (safe to call more than once)."""
        self._close_renderers()

    # ------------------------------------------------------------------------------------------- internals
    def _check_action(self, action: Any) -> tuple[np.ndarray, bool]:
        """The action clipped to the Box (float64) and whether clipping changed it; ValueError on bad input."""
        shape = self.action_space.shape
        if not (isinstance(action, np.ndarray) and action.shape == shape and action.dtype.kind == "f"):
            try:
                action = np.asarray(action, dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(f"action must be numeric with shape {shape}, got {action!r}") from None
            if action.size != shape[0]:
                raise ValueError(f"action must have shape {shape} ({self.action_mode!r} mode), got shape "
                                 f"{action.shape}")
            action = action.reshape(shape)
        out = np.empty(shape[0])
        flag = _clip_action(action, self._act_low, self._act_high, out)
        if flag < 0:
            raise ValueError(f"action contains NaN or inf: {np.asarray(action).tolist()}")
        return out, flag == 1

    def _get_obs(self) -> tuple[np.ndarray, bool]:
        """The observation (float32, finite) and whether the raw values were all finite; refreshes ``_sc``."""
        obs = np.empty(N_OBS, dtype=np.float32)
        m = self.sim.metrics
        finite = _readout(self.sim.sensors, self.sim.cout, m.mc, m.ms, self._cmd_next, self._gather, self._scale,
                          ENV_DEFAULTS.obs_clip, obs, self._sc)
        return obs, bool(finite)

    def _state_info(self) -> dict[str, Any]:
        """The per-step info from the last :meth:`_get_obs` read-out."""
        sc = self._sc.tolist()
        status = self.sim.status
        return {
            "t": sc[SC_T],
            "x_position": sc[SC_X],
            "x_velocity": sc[SC_VX],
            "v_mean_1s": sc[SC_V1],
            "commanded_speed": self._cmd_next,
            "tracking_error": sc[SC_VX] - self._cmd_now,
            "stance_r": sc[SC_STANCE_R] > 0.5,
            "stance_l": sc[SC_STANCE_L] > 0.5,
            "flight": sc[SC_FLIGHT] > 0.5,
            "fitness_so_far": sc[SC_TOTAL],
            "fitness_components": dict(zip(COMPONENT_NAMES, sc[SC_COMP:], strict=True)),
            "unstable": status == L.ST_UNSTABLE,
            "fell": status != L.ST_OK,
            "status": status,
        }

    # ------------------------------------------------------------------------------------------- rendering
    def _sync_render_data(self):  # noqa: ANN202 - mujoco.MjData
        import mujoco

        model = self._render_model
        if self._render_data is None:
            self._render_data = mujoco.MjData(model)
        d = self._render_data
        qpos, qvel = self.sim.physics.data.qpos, self.sim.physics.data.qvel
        d.qpos[:] = np.nan_to_num(qpos)
        d.qvel[:] = np.nan_to_num(qvel)
        d.time = self.sim.t
        mujoco.mj_forward(model, d)
        return d

    def _camera_id(self) -> int:
        """MJCF id of the rendering camera: ``camera`` if given, else the tracking camera "track", else −1."""
        import mujoco

        name = self.camera if self.camera is not None else "track"
        cid = int(mujoco.mj_name2id(self._render_model, mujoco.mjtObj.mjOBJ_CAMERA, name))
        if cid < 0 and self.camera is not None:
            raise ValueError(f"camera {self.camera!r} is not in the model")
        return cid

    def _render_rgb(self, data) -> np.ndarray:  # noqa: ANN001
        import mujoco

        if self._renderer is None:
            model = self._render_model
            model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), self.width)
            model.vis.global_.offheight = max(int(model.vis.global_.offheight), self.height)
            try:
                self._renderer = mujoco.Renderer(model, height=self.height, width=self.width)
            except Exception as exc:
                raise RuntimeError(
                    "offscreen rendering failed: no usable OpenGL backend. Headless machines need MUJOCO_GL=egl (or "
                    f"osmesa) set before mujoco is imported. Original error: {exc}") from exc
        cid = self._camera_id()
        if cid >= 0:
            self._renderer.update_scene(data, camera=cid)
        else:
            self._renderer.update_scene(data, camera=self._follow_camera(data))
        return self._renderer.render().copy()

    def _follow_camera(self, data):  # noqa: ANN001, ANN202
        import mujoco

        if self._free_cam is None:
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FREE
            cam.distance, cam.azimuth, cam.elevation = 2.6, 90.0, -5.0
            self._free_cam = cam
        self._free_cam.lookat[:] = (float(self.sim.sensors[L.S_WAIST_X]), 0.0, 0.45)
        return self._free_cam

    def _render_human(self) -> None:
        if self._viewer_failed:
            return None
        if self._viewer is None:
            headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
            if sys.platform.startswith("linux") and headless:
                # GLFW's failed initialisation exits the process, so do not even try without a display
                self._viewer_failed = True
                warnings.warn("render_mode='human' needs a display (DISPLAY / WAYLAND_DISPLAY unset); rendering "
                              "disabled — use render_mode='rgb_array' on headless machines", RuntimeWarning,
                              stacklevel=3)
                return None
            try:
                import mujoco
                import mujoco.viewer

                self._viewer = mujoco.viewer.launch_passive(self._render_model, self._sync_render_data())
                cid = self._camera_id()
                if cid >= 0:
                    self._viewer.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
                    self._viewer.cam.fixedcamid = cid
            except Exception as exc:  # no display or no GLFW: human rendering is a convenience, never fatal
                self._viewer_failed = True
                self._viewer = None
                warnings.warn(f"render_mode='human' needs a display for mujoco.viewer ({exc}); rendering disabled",
                              RuntimeWarning, stacklevel=3)
                return None
        if not self._viewer.is_running():
            return None
        with self._viewer.lock():
            self._sync_render_data()
        self._viewer.sync()
        return None

    def _close_renderers(self) -> None:
        if self._renderer is not None:
            try:
                self._renderer.close()
            finally:
                self._renderer = None
        if self._viewer is not None:
            try:
                self._viewer.close()
            finally:
                self._viewer = None
        self._render_data = None
