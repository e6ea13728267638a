"""The fitness of a run: the constants of its two variants, :class:`EpisodeMetrics` and :func:`aggregate`.

The 7 components, their measurement rules and the formula for time-varying commands are documented with the
compiled accumulators that compute them (:mod:`coman_run_env.task.fitness_accumulators`; docs/fitness.md#components,
docs/fitness.md#paper-and-code-variants). This module resolves the variant's constants into the accumulators'
constants array (:func:`make_constants`) and wraps the arrays for Python callers (:class:`EpisodeMetrics`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from coman_run_env import layout
from coman_run_env.task import gait_features as gf
from coman_run_env.task import metabolics as met
from coman_run_env.task.fitness_accumulators import (
    COMPONENT_NAMES,
    CONTROL_DT,
    N_COMPONENTS,
    N_MC,
    N_MS,
    fitness_components,
    metrics_reset,
    metrics_update,
    running_mean_speed,
    uses_time_varying_speed,
)
from coman_run_env.task.fitness_accumulators import CONSTANTS as MC
from coman_run_env.task.fitness_accumulators import STATE as MS
from coman_run_env.validation import check_choice

VARIANTS: tuple[str, ...] = ("code", "paper")
TRACKING_REFERENCES: tuple[str, ...] = ("matched", "raw")


@dataclass(frozen=True)
class FitnessConstants:
    """Shapes and measurement thresholds of the 7 components (docs/fitness.md#components,
    docs/fitness.md#paper-and-code-variants; fitness_params.json components).

    Units: speeds m/s, α of the speed term s²/m², posture α per (posture unit)², distances m, ε in J/(m·kg).
    """

    speed_beta: float = 700.0               # §2.1
    speed_alpha: float = 85.0               # §2.1 [s²/m²]
    speed_flat_halfwidth: float = 0.025     # §2.1 [CODE] flat top [m/s]
    speed_start_x: float = 3.0              # §2.1 waist x that starts the mean [m]
    cpg_beta: float = 500.0                 # §2.2
    cpg_alpha: float = 1100.0               # §2.2 [s⁻²]
    cpg_start_x: float = 0.5                # §2.2 [m]
    posture_beta: float = 350.0             # §2.3
    posture_alpha: float = 20.0             # §2.3 [CODE: rad⁻²; PAPER: °⁻²]
    posture_flat_halfwidth: float = 0.1     # §2.3 [CODE] flat top, in the posture unit
    posture_unit_per_rad: float = 1.0       # 1 (code: radians) or 180/π (paper: degrees)
    posture_start_x: float = 2.0            # §2.3 [m]
    time_gamma: float = 300.0               # §2.4
    distance_gamma: float = 300.0           # §2.5
    distance_horizon_fraction: float = 0.75  # §2.5 [CODE] slope = γ/(0.75·t_final) [m⁻¹ per ...]
    distance_slope_fixed: float = 0.0       # §6 [PAPER] 6 m⁻¹ when > 0 (overrides the horizon fraction)
    distance_min_height: float = 0.45       # §2.5 waist-to-lowest-sole height gate [m]
    flight_beta: float = 250.0              # §2.6
    flight_alpha: float = 450.0             # §2.6
    flight_target: float = 0.10             # §2.6 saturation level of p_f [-]
    flight_start_x: float = 3.0             # §2.6 [m]
    flight_stale_quirk: bool = True         # §2.6 [CODE detail] p_f recomputed only on flight ticks
    energy_beta: float = 200.0              # §2.7
    energy_alpha: float = 0.01              # §2.7 [(m·kg)²/J²]
    energy_start_x: float = 3.0             # §2.7 [m] (also the subtracted 3.0 m of the denominator)
    energy_mass_kg: float = gf.METABOLIC_MASS_KG  # §2.7 controller's hard-coded mass [kg]
    energy_all_muscles: bool = True         # §2.7 [CODE] all 50 muscles; False: 16 sagittal leg muscles [PAPER]


CODE_FITNESS = FitnessConstants()
PAPER_FITNESS = FitnessConstants(
    speed_flat_halfwidth=0.0,
    posture_flat_halfwidth=0.0,
    posture_unit_per_rad=180.0 / math.pi,
    distance_slope_fixed=6.0,
    flight_stale_quirk=False,
    energy_all_muscles=False,
)


@dataclass(frozen=True)
class FitnessResult:
    """Fitness of one run (or a mean over runs): ``total`` = Σ ``components`` (keys: COMPONENT_NAMES)."""

    total: float
    components: dict[str, float]


def _constants_for(variant: str) -> FitnessConstants:
    check_choice("fitness variant", variant, VARIANTS)
    return CODE_FITNESS if variant == "code" else PAPER_FITNESS


def _resolve_windows(feature_window: tuple[float, float] | gf.FeatureWindows | None) -> gf.FeatureWindows:
    if feature_window is None:
        return gf.DEFAULT_WINDOWS
    if isinstance(feature_window, gf.FeatureWindows):
        return feature_window
    try:
        t0, t1 = (float(v) for v in feature_window)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"feature_window must be (t0, t1), a FeatureWindows or None; got {feature_window!r}") from exc
    return gf.FeatureWindows.for_window(t0, t1)


def make_constants(
    t_final: float = 70.0,
    variant: str = "code",
    constant_command: bool = True,
    feature_window: tuple[float, float] | gf.FeatureWindows | None = None,
    tracking_reference: str = "matched",
) -> np.ndarray:
    """Build the constants array ``mc`` (length N_MC) for :func:`metrics_update`. See :class:`EpisodeMetrics`."""
    try:
        t_final_s = float(t_final)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"t_final must be a positive finite number of seconds, got {t_final!r}") from exc
    if not (math.isfinite(t_final_s) and t_final_s > 0):
        raise ValueError(f"t_final must be a positive finite number of seconds, got {t_final!r}")
    check_choice("tracking_reference", tracking_reference, TRACKING_REFERENCES)
    fc = _constants_for(variant)
    windows = _resolve_windows(feature_window)
    if fc.distance_slope_fixed > 0:
        dist_slope = fc.distance_slope_fixed
    else:
        dist_slope = fc.distance_gamma / (fc.distance_horizon_fraction * t_final_s)
    values = {
        "t_final": t_final_s, "dt": CONTROL_DT,
        "constant_cmd": 1.0 if constant_command else 0.0, "track_raw": 1.0 if tracking_reference == "raw" else 0.0,
        "speed_beta": fc.speed_beta, "speed_alpha": fc.speed_alpha, "speed_flat": fc.speed_flat_halfwidth,
        "speed_x_start": fc.speed_start_x,
        "cpg_beta": fc.cpg_beta, "cpg_alpha": fc.cpg_alpha, "cpg_x_start": fc.cpg_start_x,
        "post_beta": fc.posture_beta, "post_alpha": fc.posture_alpha, "post_flat": fc.posture_flat_halfwidth,
        "post_scale": fc.posture_unit_per_rad, "post_x_start": fc.posture_start_x,
        "time_gamma": fc.time_gamma, "dist_gamma": fc.distance_gamma, "dist_slope": dist_slope,
        "dist_min_height": fc.distance_min_height,
        "fl_beta": fc.flight_beta, "fl_alpha": fc.flight_alpha, "fl_target": fc.flight_target,
        "fl_x_start": fc.flight_start_x, "fl_stale": 1.0 if fc.flight_stale_quirk else 0.0,
        "e_beta": fc.energy_beta, "e_alpha": fc.energy_alpha, "e_x_start": fc.energy_start_x,
        "e_mass": fc.energy_mass_kg,
        "e_n_muscles": layout.N_MUSCLES if fc.energy_all_muscles else met.N_LEG_SAGITTAL,
        "e_held_rate": met.HELD_MUSCLES_RATE_W if fc.energy_all_muscles else 0.0,
        "m": met.SAGITTAL_M_MTU, "lam": met.SAGITTAL_SLOW_FRACTION, "lopt": met.SAGITTAL_L_OPT,
    }
    mc = np.zeros(N_MC)
    for name, value in values.items():
        mc[MC.slice(name)] = value
    gf.fill_constants(mc, MC.offset("gf"), windows, CONTROL_DT)
    return mc


class EpisodeMetrics:
    """Online fitness and gait-feature accumulators of one run.

    Args:
        t_final: run horizon [s] (time term 300·t_end/t_final; code distance slope 300/(0.75·t_final)).
        variant: ``"code"`` (default, the original implementation that produced the paper's controller) or
            ``"paper"`` (the paper's text, docs/fitness.md#paper-and-code-variants).
        constant_command: True if the command is constant (original speed formula, as long as the command really
            never changes); False forces the time-varying formula.
        feature_window: gait-analysis windows: None (docs/fitness.md#gait-features defaults for 30 s runs: statistics
        9–29 s, flight
            accumulation from 4 s, speed between waist x = 10 and 30 m), a (t0, t1) pair (statistics over t0–t1,
            flight accumulated from max(0, t0 − 5), speed over the same time window; e.g. (4, 19) for a 20 s run), or a
            :class:`~coman_run_env.task.gait_features.FeatureWindows`.
        tracking_reference: ``"matched"`` (default) or ``"raw"``, the reference of the time-varying speed formula.

    ``mc`` / ``ms`` are the flat arrays the compiled simulation loop passes to :func:`metrics_update`.
    """

    def __init__(
        self,
        t_final: float = 70.0,
        variant: str = "code",
        constant_command: bool = True,
        feature_window: tuple[float, float] | gf.FeatureWindows | None = None,
        tracking_reference: str = "matched",
    ) -> None:
        self.t_final = float(t_final)
        self.variant = variant
        self.constant_command = bool(constant_command)
        self.windows = _resolve_windows(feature_window)
        self.tracking_reference = tracking_reference
        self.mc: np.ndarray = make_constants(t_final, variant, constant_command, self.windows, tracking_reference)
        self.ms: np.ndarray = np.zeros(N_MS)
        self._out = np.zeros(N_COMPONENTS)
        self.reset()

    def __repr__(self) -> str:
        return (
            f"EpisodeMetrics(t_final={self.t_final}, variant={self.variant!r}, "
            f"constant_command={self.constant_command}, feature_window={self.windows!r}, "
            f"tracking_reference={self.tracking_reference!r})"
        )

    def reset(self) -> None:
        """Clear all accumulators (start of a new run)."""
        metrics_reset(self.mc, self.ms)

    def update(self, sensors: np.ndarray, cout: np.ndarray, v_cmd: float, status: int = 0) -> None:
        """Accumulate one 1 ms tick (Python convenience around the compiled :func:`metrics_update`)."""
        metrics_update(self.mc, self.ms, sensors, cout, float(v_cmd), int(status))

    def fitness(self) -> FitnessResult:
        """The fitness so far (exact at any time; the run's fitness once it ended)."""
        fitness_components(self.mc, self.ms, self._out)
        comps = {name: float(self._out[i]) for i, name in enumerate(COMPONENT_NAMES)}
        return FitnessResult(total=float(sum(comps.values())), components=comps)

    def features(self) -> dict[str, float]:
        """Gait features (docs/fitness.md#gait-features) from the accumulators; see
        :func:`gait_features.read_features`."""
        return gf.read_features(self.mc, self.ms, MC.offset("gf"), MS.offset("gf"))

    def measurements(self) -> dict[str, float]:
        """The raw quantities behind the components (NaN where not started)."""
        m = {f.name: float(self.ms[MS.offset(f.name)]) for f in MS.fields if f.size == 1}
        nan = float("nan")
        elapsed = m["t_last"] - m["spd_t0"]
        dx = m["x_last"] - float(self.mc[MC.offset("e_x_start")])
        e_mass = float(self.mc[MC.offset("e_mass")])
        out = {
            "mean_speed": (m["x_last"] - m["spd_x0"]) / elapsed if m["spd_started"] and elapsed > 0 else nan,
            "tracking_rms": math.sqrt(m["spd_sq_sum"] / m["spd_n"]) if m["spd_n"] > 0 else nan,
            "v_mean_1s": float(running_mean_speed(self.mc, self.ms)),
            "prediction_error": m["cpg_err"] if m["cpg_started"] else nan,
            "torso_pitch_mean": m["post_mean"] if m["post_n"] > 0 else nan,
            "distance": m["dist_d"],
            "flight_ratio": m["fl_p"],
            "energy_per_kg_m": (m["e_total"] - m["e_start"]) / dx / e_mass if m["e_started"] and dx > 0 else nan,
            "t_end": m["t_end"],
        }
        return {k: float(v) for k, v in out.items()}

    @property
    def frozen(self) -> bool:
        """True once a non-zero status ended the run."""
        return bool(self.ms[MS.offset("frozen")])

    @property
    def t_end(self) -> float:
        """Time of the last tick, or of the tick at which the run stopped [s]."""
        return float(self.ms[MS.offset("t_end")])

    @property
    def command_changed(self) -> bool:
        """True if the command passed to update() ever differed from its first value."""
        return bool(self.ms[MS.offset("cmd_changed")])

    @property
    def time_varying_scoring(self) -> bool:
        """True if the speed term uses the time-varying formula."""
        return bool(uses_time_varying_speed(self.mc, self.ms))


def aggregate(results: Sequence[FitnessResult], how: str = "mean") -> FitnessResult:
    """Combine per-run results: ``"mean"`` (the original's multi-speed fitness, docs/fitness.md#structure) or ``"sum"``
    (paper)."""
    check_choice("aggregate how", how, ("mean", "sum"))
    results = list(results)
    if not results:
        raise ValueError("aggregate: need at least one FitnessResult")
    scale = 1.0 / len(results) if how == "mean" else 1.0
    comps = {name: scale * sum(r.components[name] for r in results) for name in COMPONENT_NAMES}
    return FitnessResult(total=float(sum(comps.values())), components=comps)
