"""Metabolic energy rate of a Hill muscle: Bhargava, Pandy & Anderson (2004) as implemented in the original code.

Reference: docs/fitness.md#metabolic-energy ("Metabolic rate per muscle ... [CODE]"), fitness_params.json
``metabolic_model``.

For one muscle with mass ``m`` [kg], slow-twitch fibre fraction ``lam`` [-], stimulation ``S`` (after clamping to
[0.01, 1]), activation ``A`` [-], normalised contractile length ``l~ = l_ce / l_opt`` [-], contractile velocity
``v_ce`` [m/s] (< 0 = shortening), series-element force ``F_m`` [N] and contractile-element force ``F_ce`` [N]:

* activation heat   Ȧ = m·[40 λ sin(πS/2) + 133 (1 − λ)(1 − cos(πS/2))]                         [W]
* maintenance heat  Ṁ = m·g(l~)·[74 λ sin(πA/2) + 111 (1 − λ)(1 − cos(πA/2))]                   [W]
  with g(l~) = 0.5 (l~ ≤ 0.5), l~ (0.5 < l~ ≤ 1), −2 l~ + 3 (1 < l~ ≤ 1.5), 0 (l~ > 1.5)
* shortening heat   Ṡ = 0.25·F_m·(−v_ce) if v_ce < 0 else 0                                       [W]
* basal rate        Ḃ = 0.0225·m                                                                   [W]
* mechanical work   Ẇ = F_ce·(−v_ce) if v_ce < 0 else 0 (no credit for negative work)              [W]
* total             Ė = Ȧ + Ṁ + Ṡ + Ḃ + Ẇ                                                         [W]

The original integrates Ė with explicit Euler at the 1 ms controller tick;
:mod:`coman_run_env.task.fitness_accumulators` does the same. All rate functions are compiled kernels
(:mod:`coman_run_env.compiled`), pure functions of floats (callable from other compiled code, and plain Python under
``NUMBA_DISABLE_JIT=1``).

Muscle table: the original simulates 50 muscles. The 24 sagittal ones (layout.MUSCLE_NAMES order;
docs/controller.md#leg-muscles,
§5.2) have dynamics; the 26 muscles of the position-held joints (docs/controller.md#muscles-of-the-held-joints: per leg
HAB, HAD, HER, HIR, EVE,
INV; torso BFL, BET, BTR, BTL, BRR, BRL; per arm SAB, SAD, SER, SIR) always have S = 0.01 and are taken here at
A = 0.01, l_ce = l_opt, v_ce = 0, so their summed rate is a constant (:data:`HELD_MUSCLES_RATE_W`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from coman_run_env import layout
from coman_run_env.compiled import kernel
from coman_run_env.control.muscles import ARM_MUSCLE_TABLE, LEG_MUSCLE_TABLE
from coman_run_env.data_files import read_toml


class BhargavaConstants(NamedTuple):
    """Coefficients of the Bhargava 2004 heat-rate model as coded (docs/fitness.md#metabolic-energy;
    fitness_params.json)."""

    activation_slow_w_per_kg: float = 40.0      # slow-twitch activation heat coefficient [W/kg]
    activation_fast_w_per_kg: float = 133.0     # fast-twitch activation heat coefficient [W/kg]
    maintenance_slow_w_per_kg: float = 74.0     # slow-twitch maintenance heat coefficient [W/kg]
    maintenance_fast_w_per_kg: float = 111.0    # fast-twitch maintenance heat coefficient [W/kg]
    shortening_coefficient: float = 0.25        # shortening heat per unit of F_m·(−v_ce) [-]
    basal_w_per_kg: float = 0.0225              # basal rate per muscle mass [W/kg]
    # S = A of the held-joint muscles (docs/controller.md#muscles-of-the-held-joints,
    # docs/controller.md#stimulation-noise-and-bounds S_MIN) [-]
    held_muscle_stimulation: float = 0.01


BHARGAVA = BhargavaConstants()

_HALF_PI = 0.5 * math.pi


@dataclass(frozen=True)
class MuscleEnergyConstants:
    """Per-muscle constants of the energy model.

    Attributes:
        name: muscle name (sagittal: layout.MUSCLE_NAMES spelling; held: e.g. ``"HAB_r"``, ``"BFL"``).
        m_mtu_kg: muscle-tendon unit mass m [kg].
        slow_fraction: slow-twitch fibre fraction λ [-].
        l_opt_m: optimal contractile length l_opt [m] (for l~ = l_ce / l_opt in g(l~)).
    """

    name: str
    m_mtu_kg: float
    slow_fraction: float
    l_opt_m: float


# The 24 sagittal muscles' m_mtu, λ and l_opt live in the controller's muscle table (docs/controller.md#leg-muscles);
# the energy model reads them from there so that each constant has one home. The held-joint muscles live in a data file.
HELD_MUSCLES_FILE = Path(__file__).with_name("held_joint_muscles.toml")
"""m_mtu, λ and l_opt of the held-joint muscles (docs/controller.md#muscles-of-the-held-joints): ``per_leg`` and
``per_arm`` rows stand once per side, ``torso`` rows once."""

_SAGITTAL_SPECS = {m.name: m for m in LEG_MUSCLE_TABLE + ARM_MUSCLE_TABLE}


def _sagittal_table() -> tuple[MuscleEnergyConstants, ...]:
    rows = []
    for name in layout.MUSCLE_NAMES:
        base = name[:-2]
        spec = _SAGITTAL_SPECS[base]
        rows.append(MuscleEnergyConstants(name, spec.m_mtu, spec.lam, spec.l_opt))
    return tuple(rows)


def _held_table() -> tuple[MuscleEnergyConstants, ...]:
    groups = read_toml(HELD_MUSCLES_FILE)

    def rows(group: str, suffix: str = "") -> list[MuscleEnergyConstants]:
        return [MuscleEnergyConstants(name + suffix, *map(float, values)) for name, *values in groups[group]]

    return (*rows("per_leg", "_r"), *rows("per_leg", "_l"), *rows("torso"), *rows("per_arm", "_r"),
            *rows("per_arm", "_l"))


SAGITTAL_ENERGY_TABLE: tuple[MuscleEnergyConstants, ...] = _sagittal_table()
"""The 24 sagittal muscles, layout.MUSCLE_NAMES order (indices match cout's C_STIM.. blocks)."""

HELD_ENERGY_TABLE: tuple[MuscleEnergyConstants, ...] = _held_table()
"""The 26 muscles of the position-held joints (energy only): 2×6 leg, 6 torso, 2×4 arm."""

N_HELD_MUSCLES = 26
N_LEG_SAGITTAL = 16     # the first 16 entries of MUSCLE_NAMES are the two legs (docs/fitness.md#gait-features, Fig. 5d)

SAGITTAL_M_MTU = np.array([r.m_mtu_kg for r in SAGITTAL_ENERGY_TABLE], dtype=np.float64)
SAGITTAL_SLOW_FRACTION = np.array([r.slow_fraction for r in SAGITTAL_ENERGY_TABLE], dtype=np.float64)
SAGITTAL_L_OPT = np.array([r.l_opt_m for r in SAGITTAL_ENERGY_TABLE], dtype=np.float64)


# --- Pure rate functions ---------------------------------------------------------------------------------------------
@kernel
def length_factor_g(l_tilde: float) -> float:
    """Maintenance-heat length factor g(l~) [-], l~ = l_ce/l_opt (docs/fitness.md#metabolic-energy)."""
    if l_tilde <= 0.5:
        return 0.5
    if l_tilde <= 1.0:
        return l_tilde
    if l_tilde <= 1.5:
        return -2.0 * l_tilde + 3.0
    return 0.0


@kernel
def activation_heat_rate(m: float, lam: float, stim: float) -> float:
    """Activation heat rate Ȧ [W] for muscle mass m [kg], slow fraction lam [-], stimulation stim [-]."""
    a = _HALF_PI * stim
    return m * (BHARGAVA.activation_slow_w_per_kg * lam * math.sin(a)
                + BHARGAVA.activation_fast_w_per_kg * (1.0 - lam) * (1.0 - math.cos(a)))


@kernel
def maintenance_heat_rate(m: float, lam: float, act: float, l_tilde: float) -> float:
    """Maintenance heat rate Ṁ [W] for activation act [-] at normalised length l_tilde [-]."""
    a = _HALF_PI * act
    return m * length_factor_g(l_tilde) * (
        BHARGAVA.maintenance_slow_w_per_kg * lam * math.sin(a)
        + BHARGAVA.maintenance_fast_w_per_kg * (1.0 - lam) * (1.0 - math.cos(a))
    )


@kernel
def shortening_heat_rate(f_m: float, v_ce: float) -> float:
    """Shortening heat rate Ṡ [W] = 0.25·F_m·(−v_ce) while shortening (v_ce < 0 [m/s]), else 0. f_m in N."""
    if v_ce < 0.0:
        return BHARGAVA.shortening_coefficient * f_m * (-v_ce)
    return 0.0


@kernel
def basal_rate(m: float) -> float:
    """Basal metabolic rate Ḃ [W] = 0.0225 W/kg · m [kg]."""
    return BHARGAVA.basal_w_per_kg * m


@kernel
def mechanical_work_rate(f_ce: float, v_ce: float) -> float:
    """Positive mechanical power Ẇ [W] = F_ce·(−v_ce) while shortening, else 0 (no negative-work credit)."""
    if v_ce < 0.0:
        return f_ce * (-v_ce)
    return 0.0


@kernel
def muscle_energy_rate(
    m: float, lam: float, l_opt: float, stim: float, act: float, l_ce: float, v_ce: float, f_m: float, f_ce: float
) -> float:
    """Total metabolic rate Ė [W] of one muscle: activation + maintenance + shortening + basal + work.

    Args: m [kg], lam [-], l_opt [m], stim [-] (clamped stimulation), act [-], l_ce [m], v_ce [m/s] (< 0 shortening),
    f_m = F_se [N], f_ce [N].
    """
    return (
        activation_heat_rate(m, lam, stim)
        + maintenance_heat_rate(m, lam, act, l_ce / l_opt)
        + shortening_heat_rate(f_m, v_ce)
        + basal_rate(m)
        + mechanical_work_rate(f_ce, v_ce)
    )


@kernel
def sagittal_energy_rates(
    m: np.ndarray, lam: np.ndarray, l_opt: np.ndarray, cout: np.ndarray, out: np.ndarray
) -> None:
    """Write the metabolic rates [W] of the 24 sagittal muscles into ``out[0:24]`` (layout.MUSCLE_NAMES order).

    ``m``, ``lam``, ``l_opt`` are the 24-entry constant arrays (e.g. :data:`SAGITTAL_M_MTU`); ``cout`` is the
    controller output array (layout.C_STIM, C_ACT, C_LCE, C_VCE, C_FM, C_FCE blocks).
    """
    for i in range(layout.N_MUSCLES):
        out[i] = muscle_energy_rate(
            m[i], lam[i], l_opt[i],
            cout[layout.C_STIM + i], cout[layout.C_ACT + i], cout[layout.C_LCE + i],
            cout[layout.C_VCE + i], cout[layout.C_FM + i], cout[layout.C_FCE + i],
        )


@kernel
def resting_muscle_rate(m: float, lam: float, level: float) -> float:
    """Rate [W] of a muscle held at S = A = level, l_ce = l_opt (g = 1), v_ce = 0 (no shortening heat, no work)."""
    return activation_heat_rate(m, lam, level) + maintenance_heat_rate(m, lam, level, 1.0) + basal_rate(m)


def held_muscles_rate(table: tuple[MuscleEnergyConstants, ...] = HELD_ENERGY_TABLE,
                      level: float = BHARGAVA.held_muscle_stimulation) -> float:
    """Summed constant rate [W] of the held-joint muscles at S = A = ``level``
    (docs/controller.md#muscles-of-the-held-joints)."""
    return float(sum(resting_muscle_rate(r.m_mtu_kg, r.slow_fraction, level) for r in table))


HELD_MUSCLES_RATE_W: float = held_muscles_rate()
"""Constant metabolic rate [W] of the 26 held-joint muscles (added every tick to the fitness energy, code variant)."""
