r"""``ComanRun-v0``: the Gymnasium environment over :class:`~coman_run_env.simulation.Simulation`, in the style of
Gymnasium's MuJoCo v5 environments (``step`` → ``_do_simulation``, ``_get_obs``, ``_get_rew``, ``_get_info``).

The environment is a thin layer: it maps the action to a command, calls :meth:`Simulation.advance` for
``control_dt`` worth of 1 ms controller ticks, and turns the resulting state into (obs, reward, terminated,
truncated, info) through the Simulation's public API. The simulation loop (physics, neuromuscular controller and
fitness accumulators) runs compiled; nothing in this module runs per tick. Its configuration (option names, defaults,
typed groups) is :mod:`coman_run_env.env_config`, its parameter sets :mod:`coman_run_env.env_params`, its observation
:mod:`coman_run_env.observation`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

from . import layout as L
from .actions import action_bounds, checked_action
from .env_config import (
    ACTION_MODES,
    ENV_DEFAULTS,
    NOISY_INIT_FIELDS,
    REDUCED_LAW_BOUNDS,
    RENDER_MODES,
    RESET_OPTIONS,
    REWARD_MODES,
    SPEED_PROFILES,
    EnvConfig,
    check_reset_options,
    check_speed,
    initial_state,
)
from .env_params import default_params, default_params_path, resolve_params, speed_law_action_bounds
from .episode_command import EpisodeCommand
from .observation import N_OBS, OBS_LAYOUT, ObservationReader, observation_layout, observation_structure, task_values
from .params import ControllerParams
from .rendering import EnvFrames
from .simulation import TICK, SimState, Simulation
from .task import speed_profiles as sp

__all__ = [
    "ComanRunEnv", "default_params", "default_params_path", "speed_law_action_bounds", "ENV_DEFAULTS",
    "REDUCED_LAW_BOUNDS", "OBS_LAYOUT", "N_OBS", "ACTION_MODES", "REWARD_MODES", "SPEED_PROFILES", "RESET_OPTIONS",
    "observation_layout", "observation_structure",
]


def _describe(profile: Callable) -> str:
    return repr(profile) if isinstance(profile, sp.SpeedProfile) else getattr(profile, "__name__", repr(profile))


def _setting(group: str, name: str) -> property:
    """A read-only attribute of the environment that is the field ``name`` of its configuration group ``group``."""
    return property(lambda self: getattr(getattr(self.config, group), name),
                    doc=f"``config.{group}.{name}`` (see the Arguments table).")


class ComanRunEnv(gym.Env, EzPickle):
    r"""
    ## Description
    COMAN, a compliant humanoid of 28.98 kg (docs/model.md#bodies-and-masses), runs in the sagittal plane under the
    neuromuscular controller of Harding et al., *Augmented Neuromuscular Gait Controller Enables Real-time Tracking
    of Bipedal Running Speed*: 24 Hill muscles driven by reflexes and a 6-neuron Matsuoka CPG produce the joint
    torques; eight controller parameters are modulated by the target speed ("speed laws"). The task is to run at the
    task's commanded speed. The agent acts *on the controller*, not on the joints: either it chooses the target
    speed fed to the speed laws (``action_mode="speed"``) or it sets the eight speed-modulated parameters directly
    (``action_mode="params"``). The episode is scored with the paper's 7-term fitness (maximum 2600), the number
    that :func:`coman_run_env.evaluate` computes.

    ## Action Space
    Actions are in physical units, held for ``control_dt`` (default 0.25 s ≈ one footstep; 0.05 s is kept as an
    ablation). Actions outside the Box are clipped (``info["action_clipped"]`` is then True); a NaN or infinite
    action raises ``ValueError``. Four modes; the two residual ones are the benchmark's: their zero action is the
    shipped controller driven by the task's command, bit for bit (the same trajectory as ``simulate()`` with that
    command and the episode's Simulation seed).

    | Mode                | Box                         | The action is                                               |
    |---------------------|-----------------------------|-------------------------------------------------------------|
    | `"speed"` (default) | [1.0, 2.0] m/s, (1,)        | the target speed v_ref fed to the speed laws, held per step |
    | `"params"`          | see below, (8,)             | the 8 speed-modulated parameters, overriding the laws       |
    | `"speed_residual"`  | [−0.15, 0.15] m/s, (1,)     | a residual on the reference the speed laws see              |
    | `"params_residual"` | ±0.25 × each law's span, (8,) | residuals on the 8 law outputs                            |

    ``"speed"``: passing the observed command through (``info["commanded_speed"]``) is the paper's controller, up
    to holding it for the step. A set with a speed limit (``ControllerParams.v_ref_max``) feeds min(action,
    v_ref_max) to the laws from the 6th strike on; a set with a command lead (``command_lead_time``) leads the
    action as any command.

    ``"speed_residual"``: the controller gets the task's command at every tick; the residual u is added to the
    reference AFTER the set's reference stages (the command lead), i.e. to the reference the speed laws and the τ
    feedback see (the controller's residual hook, ``Simulation.set_residuals``). The action is low-passed per step,
    u ← u + g (a − u) with g = 1 − exp(−control_dt / τ_u), τ_u = ``residual_filter_tau`` (default 0.5 s; 0: no
    filter, e.g. with gSDE exploration); ``last_action`` observes u.

    ``"params_residual"``: the controller gets the task's command; the residual r_i is added to law i's output
    AFTER the command lead and the τ feedback (τ floored at 0.01 s, the gains at 0). Its half-width is
    ``params_residual_fraction`` (default 0.25) × the range law i of the construction-time set spans over
    1.25–1.7 m/s (at least that fraction of 1 % of its value at v_c; :func:`~coman_run_env.env_params.
    params_residual_half_widths`). Both residual modes act on the laws from the 6th strike on only (before it the
    laws hold at v_c, docs/controller.md#speed-laws).

    ``"params"``: ``Box(low, high, (8,), float32)``, the eight speed-modulated parameters (layout.SPEED_LAW_NAMES
    order), overriding the polynomial laws and the τ stages through ``Simulation.set_speed_law_values`` (the target
    speed fed to the controller is then the task's command). Start-up (`params_startup`): with `"hold"` (default)
    the controller keeps its own laws at v_c until the 6th detected strike and the action takes effect from that
    strike on; `"action"`: from the first step. The bounds are the union of the reduced-optimisation bounds
    (``params.REDUCED_BOUNDS``) and the range the construction-time set's own laws take for v_ref in [1.0, 2.0] m/s
    (:func:`speed_law_action_bounds`). With ``assets/params/paper.json`` (v_c = 1.5 m/s):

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
    G_GAS 10.80, G_SOL 4.605, G_ST 6.913.) The Boxes are fixed at construction: a different set passed later through
    ``reset(options={"params": ...})`` does not change them.

    ## Observation Space
    A flat ``Box(-1e6, 1e6, (n,), float32)``: the state blocks (``OBS_LAYOUT``, 71 values), then the task blocks
    (:func:`~coman_run_env.observation.task_layout`); n = 84 with a 1-value action, 91 with 8, + 2 with
    ``command_preview``. ``env.unwrapped.observation_structure`` maps each block name to its slice. Values are
    noise-free, read from the true model state after the step's last tick. Observations are always finite:
    non-finite values (only an unstable simulation produces them) are replaced by 0 / ±1e6 and the episode
    terminates with ``info["unstable"]``. Indices for a 1-value action:

    | Num   | Key                         | Size | Observation                                                | Unit  |
    |-------|-----------------------------|------|------------------------------------------------------------|-------|
    | 0–9   | `joint_angles`              | 10   | hip, knee, ankle R; hip, knee, ankle L; shoulder, elbow R, L | rad |
    | 10–19 | `joint_rates`               | 10   | their rates                                                | rad/s |
    | 20    | `torso_pitch`               | 1    | world pitch of the torso, + = forward lean                 | rad   |
    | 21    | `torso_pitch_rate`          | 1    | its rate                                                   | rad/s |
    | 22    | `forward_speed`             | 1    | waist forward velocity                                     | m/s   |
    | 23    | `height`                    | 1    | waist (hip-axis) height                                    | m     |
    | 24–27 | `foot_forces`               | 4    | vertical force on sole R, toe R, sole L, toe L / (m·g)     | -     |
    | 28–33 | `cpg_states`                | 6    | Matsuoka CPG firing states x1..x6                          | -     |
    | 34–57 | `muscle_activations`        | 24   | muscle activations, layout.MUSCLE_NAMES order              | -     |
    | 58–60 | `gait_phase`                | 3    | 0/1 flags: stance R, stance L, flight (controller state)   | -     |
    | 61    | `commanded_speed`           | 1    | the task's command at the next tick                        | m/s   |
    | 62–69 | `speed_law_values`          | 8    | current τ, k_HFL1, k_HFL2, k_HAM, G_VAS, G_GAS, G_SOL, G_ST | phys. |
    | 70    | `time`                      | 1    | simulated time                                             | s     |
    | 71    | `mean_speed_1s`             | 1    | 1 s trailing mean of the waist speed (what is scored)      | m/s   |
    | 72    | `mean_command_1s`           | 1    | 1 s trailing mean of the command (the scored reference)    | m/s   |
    | 73    | `mean_speed_error_1s`       | 1    | their difference e, the speed term's error                 | m/s   |
    | 74    | `command_slope`             | 1    | (c(t) − c(t − 0.5 s)) / 0.5 s                              | m/s²  |
    | 75    | `time_since_command_change` | 1    | since the command last changed (since t = 0 if never)      | s     |
    | 76    | `speed_estimate`            | 1    | the controller's speed estimate v̂                          | m/s   |
    | 77    | `last_action`               | 1    | the previous action as applied (speed_residual: u)        | action |
    | 78–83 | `cpg_direction`             | 6    | x1..x6 / ‖x‖: the gait phase as continuous values          | -     |

    With ``command_preview=True`` a last block `command_preview` (2) holds the command at t + 0.5 s and t + 1 s:
    information the controller's law does not have. Joint order is layout.JOINT_NAMES; hip + = extension, knee + =
    flexion, ankle + = plantar-flexion, shoulder + = arm backward. m·g is the model's total weight. Before the
    second tick the 1 s means are the waist speed and the command themselves. `speed_law_values` are the values
    the controller uses (0 at reset before the first tick).

    ## Rewards
    The fitness F (docs/fitness.md#components; 7 components: speed 700, CPG prediction 500, posture 350, time 300,
    distance 300, flight 250, energy 200) always scores the *task's commanded speed*, never the action. A constant
    command uses the original formula; a time-varying one scores the 1 s running mean speed against the 1 s mean
    command (docs/fitness.md#time-varying-commands).

    - ``reward_mode="dense"`` (default): reward_k = F(t_{k+1}) − F(t_k), F(t_0) := 0 at reset (also with
      ``start="after_startup"``: the first step's reward includes the start-up). The undiscounted return equals
      the final fitness (up to floating-point summation). This is the evaluation signal, not a good training one:
      use :class:`coman_run_env.wrappers.TrainingReward` (a Markov reward scaled to follow the speed term) to learn.
    - ``reward_mode="episodic"``: 0 on every step, then the exact fitness on the last one.

    In both modes ``info["fitness"]`` on the last step is the exact fitness of ``Simulation.fitness()``, the
    code path of :func:`~coman_run_env.evaluate`.

    ## Starting State
    The initial state of the parameter set (``ControllerParams.init_state()``, the paper's Table I; waist forward
    speed 1.5 m/s with the paper set); ``options["initial_speed"]`` overrides the speed. With ``reset_noise_scale``
    = s > 0, each initial angle and rate except the waist translation (θ_w, θ̇_w and the six leg joint angles and
    rates) gets :math:`\mathcal{U}(-s, s)` noise [rad, rad/s] drawn from ``np_random``.

    ## Episode End
    ### Termination
    On a stop condition of the paper (docs/model.md#stop-conditions): waist-to-lowest-sole height ≤ 0.15 m, a joint
    outside its stop range, or a numerical instability (NaN/inf or absurd state; then ``info["unstable"]`` is True).
    ### Truncation
    When the simulated time reaches ``duration``: the environment truncates itself there whatever ``control_dt`` is
    (the last step is shortened if ``control_dt`` does not divide ``duration``). ``ComanRun-v0`` is registered with
    the step limit :class:`~coman_run_env.wrappers.EpisodeDurationLimit`, ⌈duration / control_dt⌉ steps (280 at the
    defaults), so no control_dt cuts an episode before ``duration``.

    ## Arguments
    All keyword-only; an unknown keyword or mode name raises at ``gym.make`` time.

    ```python
    import gymnasium as gym
    import coman_run_env  # registers ComanRun-v0
    env = gym.make("ComanRun-v0", action_mode="speed_residual", start="after_startup", fidelity="fast")
    ```

    | Parameter           | Type                | Default      | Description                                         |
    |---------------------|---------------------|--------------|-----------------------------------------------------|
    | `action_mode`       | **str**             | `"speed"`    | see Action Space (four modes)                       |
    | `params_startup`    | **str**             | `"hold"`     | params mode before the 6th strike (Action Space)    |
    | `control_dt`        | **float**           | `0.25`       | action period [s], a positive multiple of 1 ms      |
    | `start`             | **str**             | `"reset"`    | `"after_startup"`: agent from the 6th strike        |
    | `residual_filter_tau` | **float**         | `0.5`        | speed_residual low-pass time constant [s] (0: none) |
    | `params_residual_fraction` | **float**    | `0.25`       | params_residual half-width / each law's span        |
    | `speed_profile`     | **str \| callable** | `"random"`   | the task (see below)                                |
    | `command_preview`   | **bool**            | `False`      | observe the command at t + 0.5 s and t + 1 s        |
    | `target_speed`      | **float**           | `1.5`        | command of `"constant"` [m/s]                       |
    | `duration`          | **float**           | `70.0`       | horizon t_final [s], a positive multiple of 1 ms    |
    | `reward_mode`       | **str**             | `"dense"`    | `"dense"` or `"episodic"` (see Rewards)             |
    | `fitness_variant`   | **str**             | `"code"`     | `"code"` or `"paper"` (fitness variants)            |
    | `reset_noise_scale` | **float**           | `0.0`        | initial angle/rate noise half-width [rad, rad/s]    |
    | `torque_noise`      | **bool**            | `True`       | ±0.4 N·m torque-sensor noise                        |
    | `stim_noise`        | **bool**            | `False`      | ±5 % stimulation noise                              |
    | `training_ground`   | **bool**            | `False`      | ground bumps after 10 s                             |
    | `fidelity`          | **str**             | `"paper"`    | `"paper"` or `"fast"` (fidelity profiles)           |
    | `params`            | **see below**       | `None`       | controller parameters                               |
    | `physics_kwargs`    | **dict \| None**    | `None`       | extra `Physics` options, e.g. `{"contact": "soft"}` |
    | `render_mode`       | **str \| None**     | `None`       | `"rgb_array"` or `"human"` (see below)              |
    | `width`, `height`   | **int**             | `640`, `480` | rendered frame size [px]                            |
    | `camera`            | **str \| None**     | `None`       | MJCF camera name (default: the tracking camera)     |

    The noises and the ground are described in docs/model.md#torque-noise,
    docs/controller.md#stimulation-noise-and-bounds and docs/model.md#training-ground, the fitness variants in
    docs/fitness.md#paper-and-code-variants, the fidelity profiles in docs/model.md#fidelity-profiles.

    - `speed_profile`, the task: `"random"`, the tracking benchmark (default: `piecewise_random` in
      [1.25, 1.70] m/s, holds of 2–6 s, ramps of 0.145 m/s², over `duration`, re-drawn at every reset from
      `np_random`); `"constant"` (`target_speed`); `"stress"` (the stress commands of
      ``task.stress.STRESS_COMMANDS``: [1.4, 1.7] m/s, holds of 1–3 s, ramps of 0.3 m/s²); `"steps"` (the staircase
      1.50, 1.60, 1.70, 1.55, 1.40, 1.25, 1.45 m/s, each value held for 1/7 of `duration`); `"fig3"`
      (`fig3_like()`, 70 s); or any callable
      t [s] → v [m/s], vectorised or scalar, whose `is_constant` attribute (default False) selects the
      constant-command formula. ``env.unwrapped.speed_profile`` is the profile of the current episode.
    - `params`: a `ControllerParams`; a path to a parameter file (loaded for `fidelity`, with a warning if it was
      made for another) or the same content as a dict (`ControllerParams.to_dict()`, recognised by its "format"
      key); a dict of overrides name → value of some values of the default set (bound-checked); or `None` for
      :func:`default_params` (`assets/params/tracking.json` if it records this fidelity, else
      `assets/params/<fidelity>.json`, else `paper.json`). ``info["params_source"]`` says which.
    - `torque_noise` is on in evaluation runs; `stim_noise` and `training_ground` are the original's
      optimisation-only disturbances.
    - `render_mode="rgb_array"` renders offscreen through Gymnasium's ``MujocoRenderer`` (headless machines:
      ``MUJOCO_GL=egl`` set before mujoco is imported); `"human"` opens its window viewer (without a display it
      warns once and does nothing). The default camera is the model's `"track"` camera (trackcom: it follows the
      robot), else a free camera looking at the start. ``metadata["render_fps"]`` is 1 / `control_dt`.

    The keywords form four typed groups (``coman_run_env.env_config``): :class:`TaskConfig` (`speed_profile`,
    `target_speed`, `duration`, `reward_mode`, `fitness_variant`, `reset_noise_scale` and the noise/disturbance
    switches, `command_preview`), :class:`ActionConfig` (`action_mode`, `params_startup`, `control_dt`, `start`,
    `residual_filter_tau`, `params_residual_fraction`), :class:`SimConfig`
    (`fidelity`, `params`, `physics_kwargs`) and :class:`RenderConfig` (`render_mode`, `width`, `height`,
    `camera`), bundled by :class:`EnvConfig`. ``ComanRunEnv(config=EnvConfig(...))`` builds from a configuration;
    flat keywords given with it replace its fields. ``env.unwrapped.config`` is the environment's configuration.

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
    | `strikes`, `speed_estimate`      | always    | strikes detected so far; the controller's v̂ [m/s]            |
    | `tracking_sq_sum`, `tracking_ticks` | always | Σe² [m²/s²] and ticks of the time-varying speed term so far  |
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
    ``env.unwrapped`` exposes ``config`` (the :class:`EnvConfig`), ``sim`` (its one
    :class:`~coman_run_env.simulation.Simulation`, read through its public API: ``sensors``, ``cout``, ``params``,
    ``fitness()``, ``constant_command``, ``qpos``/``qvel``), ``base_params`` (the constructor's parameter set),
    ``speed_profile`` (this episode's command profile), ``observation_structure``, ``control_dt`` (= ``dt``) and
    ``duration`` [s]. Pickling re-creates the environment from its constructor arguments (the state of a running
    episode is not carried over; a lambda speed profile cannot be pickled, a module-level function can).

    ## Version History
    * v0: initial version.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 20}

    action_mode = _setting("action", "action_mode")
    params_startup = _setting("action", "params_startup")
    reward_mode = _setting("task", "reward_mode")
    fidelity = _setting("sim", "fidelity")
    camera = _setting("render", "camera")
    width = _setting("render", "width")
    height = _setting("render", "height")

    def __init__(self, config: EnvConfig | None = None, **kwargs: Any) -> None:
        cfg = EnvConfig.from_kwargs(config, **kwargs)
        if isinstance(kwargs.get("params"), ControllerParams):
            kwargs["params"] = kwargs["params"].to_dict()                    # pickles as a plain dict
        EzPickle.__init__(self, config=config, **kwargs)
        self.config = cfg
        self.render_mode = cfg.render.render_mode
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.control_dt}
        self._n_total = cfg.task.n_ticks
        self._ticks_per_step = cfg.action.ticks_per_step
        self._base_params, self._base_params_source = resolve_params(cfg.sim.params, self.fidelity)
        self.speed_profile: Callable = cfg.task.make_profile(seed=0)
        self.sim = self._make_simulation()
        self.action_space = self._make_action_space()
        clip = ENV_DEFAULTS.obs_clip
        n_act, preview = self.action_space.shape[0], bool(cfg.task.command_preview)
        self.observation_structure: dict[str, slice] = observation_structure(n_act, preview)
        n_obs = sum(b.size for b in observation_layout(n_act, preview))
        self.observation_space = spaces.Box(-clip, clip, shape=(n_obs,), dtype=np.float32)
        model = self.sim.model
        self._obs_reader = ObservationReader(float(np.sum(model.body_mass)) * abs(float(model.opt.gravity[2])), clip)
        self._frames = EnvFrames(self.sim, self.render_mode, self.width, self.height, self._resolve_camera())
        # episode state
        self._needs_reset = True
        self._command = EpisodeCommand(self.speed_profile, self._ticks_per_step)
        self._command.now = self._command.next = cfg.task.command_speed
        self._f_prev = 0.0
        self._last_action = np.zeros(n_act)

    # ------------------------------------------------------------------------------------------- construction
    def _make_simulation(self) -> Simulation:
        task, sim_cfg = self.config.task, self.config.sim
        sim = Simulation(self._base_params, seed=0, fidelity=self.fidelity, duration=self.duration,
                         torque_noise=bool(task.torque_noise), stim_noise=bool(task.stim_noise),
                         training_ground=bool(task.training_ground), fitness_variant=task.fitness_variant,
                         constant_command=bool(getattr(self.speed_profile, "is_constant", False)),
                         physics_kwargs=dict(sim_cfg.physics_kwargs) if sim_cfg.physics_kwargs else None)
        return sim

    def _make_action_space(self) -> spaces.Box:
        low, high = action_bounds(self.action_mode, self._base_params, self.config.action.params_residual_fraction)
        space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self._act_low, self._act_high = space.low.astype(np.float64), space.high.astype(np.float64)
        return space

    def _resolve_camera(self) -> int:
        """MJCF id of the rendering camera: ``camera`` (ValueError if the model has none of that name), else the
        tracking camera "track", else −1 (a free camera)."""
        import mujoco

        name = self.camera if self.camera is not None else "track"
        cid = int(mujoco.mj_name2id(self.sim.model, mujoco.mjtObj.mjOBJ_CAMERA, name))
        if cid < 0 and self.camera is not None:
            raise ValueError(f"camera {self.camera!r} is not in the model")
        return cid

    # ------------------------------------------------------------------------------------------- properties
    @property
    def control_dt(self) -> float:
        """Duration of one step [s]."""
        return float(self.config.action.control_dt)

    @property
    def dt(self) -> float:
        """Duration of one step [s] (= ``control_dt``)."""
        return self.control_dt

    @property
    def duration(self) -> float:
        """The horizon t_final [s] (a whole number of 1 ms ticks)."""
        return self._n_total * TICK

    @property
    def target_speed(self) -> float:
        """The command of the ``"constant"`` profile [m/s]."""
        return self.config.task.command_speed

    @property
    def reset_noise_scale(self) -> float:
        """Half-width of the initial angle/rate noise [rad, rad/s]."""
        return self.config.task.reset_noise

    @property
    def base_params(self) -> ControllerParams:
        """The constructor's parameter set (``reset(options={"params": ...})`` replaces it for one episode)."""
        return self._base_params

    # ------------------------------------------------------------------------------------------- gym API
    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("ComanRunEnv.step() called before reset() or after the episode ended; call reset()")
        action, clipped = self._check_action(action)
        state = self._do_simulation(action)
        observation, finite = self._get_obs()
        terminated = state.fell or not finite
        truncated = (not terminated) and self.sim.ticks >= self._n_total
        self._needs_reset = terminated or truncated
        reward, reward_info = self._get_rew()
        info = {**self._get_info(), **reward_info, "action_clipped": clipped}
        if not finite:
            info["unstable"] = info["fell"] = True
        if self._needs_reset:
            info["fitness"] = reward_info["fitness_so_far"]   # evaluate()'s number: what agents are compared on
            info["t_end"] = self.sim.t
        if self.render_mode == "human":
            self.render()
        return observation, reward, terminated, truncated, info

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        opts = check_reset_options(options)
        sim_seed, profile_seed, noise = self._draw_episode(opts)
        if "params" in opts:
            params, params_source = resolve_params(opts["params"], self.fidelity,
                                                   (self._base_params, self._base_params_source), "options")
        else:
            params, params_source = self._base_params, self._base_params_source
        if opts.get("target_speed") is not None:
            self.speed_profile = sp.constant(check_speed("options['target_speed']", opts["target_speed"]))
        else:
            self.speed_profile = self.config.task.make_profile(profile_seed)
        self._reset_simulation(sim_seed, params, initial_state(params, noise, opts.get("initial_speed")))

        observation, _ = self._get_obs()
        info = {**self._get_info(), **self._fitness_info(self.sim.fitness()),
                "fidelity": self.fidelity, "speed_profile": _describe(self.speed_profile),
                "params_source": params_source, "sim_seed": sim_seed, "profile_seed": profile_seed,
                "action_mode": self.action_mode, "reward_mode": self.reward_mode}
        if self.render_mode == "human":
            self.render()
        return observation, info

    def render(self) -> np.ndarray | None:
        """Render the current state: an (height, width, 3) uint8 frame for ``"rgb_array"``, ``None`` otherwise."""
        if self.render_mode is None:
            gym.logger.warn("ComanRunEnv.render() called without a render_mode; pass render_mode='rgb_array' or "
                            "'human' to the constructor (gym.make)")
            return None
        return self._frames.render()

    def close(self) -> None:
        """Release the renderer and its viewers (safe to call more than once)."""
        self._frames.close()

    # ------------------------------------------------------------------------------------------- step parts
    def _check_action(self, action: Any) -> tuple[np.ndarray, bool]:
        """The action clipped to the Box (float64) and whether clipping changed it; ValueError on bad input."""
        return checked_action(action, self.action_space.shape, self._act_low, self._act_high, self.action_mode)

    def _do_simulation(self, action: np.ndarray) -> SimState:
        """Run one control interval (the last one is shorter if ``control_dt`` does not divide ``duration``) under
        the task's command, sampled at the interval's ticks t = (ticks + 1 … ticks + n) ms."""
        sim = self.sim
        mode = self.action_mode
        if mode == "speed_residual":
            u = self._last_action
            u += self.config.action.filter_gain * (action - u)          # first-order low-pass, per step
            sim.set_residuals(v_residual=float(u[0]))
        elif mode == "params_residual":
            sim.set_residuals(law_residual=action)
            self._last_action[:] = action
        else:
            self._last_action[:] = action
        if mode == "params":
            sim.set_speed_law_values(action, hold_until_switch=self.params_startup == "hold")
        return self._run_interval(float(action[0]) if mode == "speed" else None)

    def _run_interval(self, v_ref: float | None) -> SimState:
        """Advance one control interval (the last one is shorter if ``control_dt`` does not divide ``duration``):
        the controller gets ``v_ref`` [m/s] held for the interval or, with ``None``, the task's command at every tick
        (the shipped controller); the fitness scores the command (:meth:`EpisodeCommand.run_interval`)."""
        n = min(self._ticks_per_step, self._n_total - self.sim.ticks)
        return self._command.run_interval(self.sim, n, v_ref)

    def _run_startup(self) -> None:
        """``start="after_startup"``: run the shipped controller (zero action, the command fed through) in whole
        control intervals until the strike that switches the laws to v_ref (the 6th), a stop or the horizon."""
        n_switch = 6
        while self.sim.strikes < n_switch and not self.sim.done and self.sim.ticks < self._n_total:
            self._run_interval(None)

    def _get_obs(self) -> tuple[np.ndarray, bool]:
        """The observation (float32, finite) and whether the raw values were all finite."""
        sim = self.sim
        signals = self._command.signals(sim, self._last_action, bool(self.config.task.command_preview))
        return self._obs_reader.read(sim.sensors, sim.cout, self._command.next,
                                     task_values(signals, sim.cout[L.C_CPG_X: L.C_CPG_X + 6]))

    def _get_rew(self) -> tuple[float, dict[str, Any]]:
        """The reward of the step just run and its reward info (``fitness_so_far``, ``fitness_components``).

        F(t) is the fitness so far (``Simulation.fitness()``, evaluate()'s code path); a non-finite F (only an
        unstable run) counts as the previous one. Dense: F(t_{k+1}) − F(t_k), F(t_0) := 0; episodic: F on the
        episode's last step, else 0.
        """
        fit = self.sim.fitness()
        f_now = fit.total if math.isfinite(fit.total) else self._f_prev
        if self.reward_mode == "dense":
            reward = f_now - self._f_prev
        else:
            reward = f_now if self._needs_reset else 0.0
        self._f_prev = f_now
        return reward, self._fitness_info(fit)

    @staticmethod
    def _fitness_info(fit: Any) -> dict[str, Any]:
        return {"fitness_so_far": fit.total, "fitness_components": dict(fit.components)}

    def _get_info(self) -> dict[str, Any]:
        """The per-step state info (see the Info table)."""
        sim = self.sim
        s, c = sim.sensors, sim.cout
        vx = float(s[L.S_WAIST_VX])
        v_mean = sim.running_mean_speed()
        sq_sum, n_scored = sim.speed_error_sums()
        status = sim.status
        return {
            "t": float(s[L.S_T]),
            "x_position": float(s[L.S_WAIST_X]),
            "x_velocity": vx,
            "v_mean_1s": v_mean if math.isfinite(v_mean) else vx,
            "commanded_speed": self._command.next,
            "tracking_error": vx - self._command.now,
            "stance_r": bool(c[L.C_STANCE_R] > 0.5),
            "stance_l": bool(c[L.C_STANCE_L] > 0.5),
            "flight": bool(c[L.C_FLIGHT] > 0.5),
            "unstable": status == L.ST_UNSTABLE,
            "fell": status != L.ST_OK,
            "status": status,
            "strikes": sim.strikes,
            "speed_estimate": sim.speed_estimate,
            "tracking_sq_sum": sq_sum,
            "tracking_ticks": n_scored,
        }

    # ------------------------------------------------------------------------------------------- reset parts
    def _draw_episode(self, opts: dict[str, Any]) -> tuple[int, int, np.ndarray | None]:
        """The episode's draws from ``np_random``, always in this order: Simulation seed, profile seed, reset noise
        (only if ``reset_noise_scale`` > 0); ``options["sim_seed"]`` replaces the drawn Simulation seed."""
        rng, scale = self.np_random, self.reset_noise_scale
        sim_seed = int(rng.integers(2**63))
        profile_seed = int(rng.integers(2**63))
        noise = rng.uniform(-scale, scale, size=len(NOISY_INIT_FIELDS)) if scale > 0.0 else None
        if opts.get("sim_seed") is not None:
            sim_seed = int(opts["sim_seed"])
        return sim_seed, profile_seed, noise

    def _reset_simulation(self, sim_seed: int, params: ControllerParams, init: dict[str, float]) -> None:
        """Restart the one Simulation for this episode's profile (its scoring mode), parameter set and initial
        state, and the command read-out at t = 0 and at the first tick."""
        sim = self.sim
        sim.set_constant_command(bool(getattr(self.speed_profile, "is_constant", False)))
        sim.reset(sim_seed, params=params if params is not sim.params else None, init=init or None)
        if self.action_mode == "params":
            sim.set_speed_law_values(None)
        sim.set_residuals()
        self._command = EpisodeCommand(self.speed_profile, self._ticks_per_step)
        self._f_prev = 0.0
        self._last_action[:] = 0.0
        self._needs_reset = False
        if self.config.action.start == "after_startup":
            self._run_startup()
