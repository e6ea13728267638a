"""Six-neuron Matsuoka central pattern generator, strike-aligned inputs, prediction error and phases
(docs/controller.md#cpg).

Dynamics (§8.1), firing x_i, adaptation v_i, outputs y_i = [x_i]⁺, time constant τ (speed law, §11):

    τ ẋ₁ = −x₁ − β_A v₁ − η_A y₄ − η_D y₂ − η_E y₅ + u₁      τ ẋ₄ = −x₄ − β_A v₄ − η_A y₁ − η_D y₅ − η_E y₂ + u₄
    τ ẋ₂ = −x₂ − β_B v₂ − η_B y₅ − η_D y₁ − η_E y₄ + u₂      τ ẋ₅ = −x₅ − β_B v₅ − η_B y₂ − η_D y₄ − η_E y₁ + u₅
    τ ẋ₃ = −x₃ − β_C v₃ − η_C y₆ − η_F y₂ − η_G y₅ + u₃      τ ẋ₆ = −x₆ − β_C v₆ − η_C y₃ − η_F y₅ − η_G y₂ + u₆
    γ_g τ v̇_i = −v_i + y_i   (g = A for N1/N4, B for N2/N5, C for N3/N6)

explicit Euler at the 1 ms tick, x and v from the same state; x = v = 0 initially.

Inputs (§8.3): u = (0, 0, 0, 0, 1, 0) for t < 10 ms (ticks 1..9 ms; the 10 ms tick already uses the regular
inputs, which reproduces the reference CPG states of docs/results.md#the-originals-published-results); then u = 0 while
"too fast" (in
flight and the neuron of the coming strike already fires: x₅ > 0 after a left stance, x₂ > 0 after a right stance);
otherwise u = 1 with the strike-alignment pushes (f_R, f_L) and the support attenuation, paper-era (default) or HEAD.

Tick order (§8.1): (1) τ from the speed laws (caller); (2) strike flags; (3) u; (4) derivatives; (5) Euler step;
(6) y = [x]⁺; (7) prediction-error bookkeeping (§8.4).

Interpretations (the pack leaves them open):
* strike flags: the "taken over" tests (f_R cleared once x₁, x₂, x₄ < 0 < x₅; f_L once x₁, x₄, x₅ < 0 < x₂) use the
  state before this tick's Euler step and are applied before this tick's strikes set the flags, so "last stance leg
  was right" (set to f_R at every strike) is 1 right after a right strike;
* prediction error: the too-fast detection is active from t = 10 ms on (also before the first strike), so the first
  closed event (after the first strike) measures from the pre-landing too-fast onset; an event closes on the first
  tick (the strike tick included) whose post-Euler state satisfies the §8.4 test;
* τ is floored at 1 ms (:data:`CPG`.tau_min) so that a speed law clamped to 0 cannot divide by zero (the original
  would produce inf/NaN and stop as numerically unstable).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from coman_run_env.compiled import inline_kernel, kernel

from ..layout import block

__all__ = [
    "MatsuokaConstants", "CPG", "CPG_CONST_NAMES", "CPG_SIZE", "init_cpg_state", "matsuoka_euler", "cpg_inputs",
    "cpg_tick", "leg_phases", "C_X", "C_V", "C_FR", "C_FL", "C_LAST_RIGHT", "C_PENDING", "C_T_FAST", "C_WAITING",
    "C_T_STRIKE", "C_ERR_MEAN", "C_ERR_COUNT",
]


class MatsuokaConstants(NamedTuple):
    """Fixed CPG constants (docs/controller.md#cpg-constants; controller_params.json ``cpg``)."""

    n_neurons: int = 6
    tonic: float = 1.0              # tonic excitation u₀ [-]
    init_duration: float = 0.01     # initial phase with u = (0, 0, 0, 0, 1, 0) [s]
    init_u5: float = 1.0            # initial excitation of N5 ("right leg first")
    tau_min: float = 1e-3           # project guard on τ [s] (not in the original)


CPG = MatsuokaConstants()

CPG_CONST_NAMES: tuple[str, ...] = ("beta_a", "beta_b", "beta_c", "gamma_a", "gamma_b", "gamma_c",
                                    "eta_a", "eta_b", "eta_c", "eta_d", "eta_e", "eta_f", "eta_g")
"""ControllerParams names of the 13 network constants, in the order of the ``k`` array of the compiled functions."""
K_BA, K_BB, K_BC, K_GA, K_GB, K_GC, K_EA, K_EB, K_EC, K_ED, K_EE, K_EF, K_EG = range(13)

CPG_STATE = block("cpg_state")
(C_X, C_V, C_FR, C_FL, C_LAST_RIGHT, C_PENDING, C_T_FAST, C_WAITING, C_T_STRIKE, C_ERR_MEAN,
 C_ERR_COUNT) = CPG_STATE.offsets()
CPG_SIZE = CPG_STATE.size
CPG_STATE.export(globals(), "C_", "CPG_SIZE")

_INIT_T = CPG.init_duration
_T_TOL = 1e-6       # time tolerance [s]: the tick at t = 10 ms is already past the initial phase (REFERENCE_RESULTS §4)
_TAU_MIN = CPG.tau_min
_U0 = CPG.tonic
_U5_INIT = CPG.init_u5


def init_cpg_state() -> np.ndarray:
    """Initial CPG block: x = v = 0, no flags, no prediction events."""
    return np.zeros(CPG_SIZE)


@kernel
def _pos(x: float) -> float:
    return x if x > 0.0 else 0.0


@kernel
def matsuoka_euler(c: np.ndarray, k: np.ndarray, tau: float, dt: float, u1: float, u2: float, u3: float, u4: float,
                   u5: float, u6: float) -> None:
    """One explicit Euler step of the network (state c[C_X:C_X+6], c[C_V:C_V+6] updated in place).

    Args:
        k: the 13 constants in :data:`CPG_CONST_NAMES` order; tau: firing time constant [s]; dt: step [s];
        u1..u6: inputs.
    """
    x1, x2, x3, x4, x5, x6 = _firing_states(c)
    y1, y2, y3, y4, y5, y6 = _pos(x1), _pos(x2), _pos(x3), _pos(x4), _pos(x5), _pos(x6)
    ba = k[K_BA]
    bb = k[K_BB]
    bc = k[K_BC]
    ea = k[K_EA]
    eb = k[K_EB]
    ec = k[K_EC]
    ed = k[K_ED]
    ee = k[K_EE]
    ef = k[K_EF]
    eg = k[K_EG]
    h = dt / tau
    d1 = -x1 - ba * c[C_V] - ea * y4 - ed * y2 - ee * y5 + u1
    d2 = -x2 - bb * c[C_V + 1] - eb * y5 - ed * y1 - ee * y4 + u2
    d3 = -x3 - bc * c[C_V + 2] - ec * y6 - ef * y2 - eg * y5 + u3
    d4 = -x4 - ba * c[C_V + 3] - ea * y1 - ed * y5 - ee * y2 + u4
    d5 = -x5 - bb * c[C_V + 4] - eb * y2 - ed * y4 - ee * y1 + u5
    d6 = -x6 - bc * c[C_V + 5] - ec * y3 - ef * y5 - eg * y2 + u6
    ga = h / k[K_GA]
    gb = h / k[K_GB]
    gc = h / k[K_GC]
    c[C_V] += ga * (y1 - c[C_V])
    c[C_V + 1] += gb * (y2 - c[C_V + 1])
    c[C_V + 2] += gc * (y3 - c[C_V + 2])
    c[C_V + 3] += ga * (y4 - c[C_V + 3])
    c[C_V + 4] += gb * (y5 - c[C_V + 4])
    c[C_V + 5] += gc * (y6 - c[C_V + 5])
    c[C_X] = x1 + h * d1
    c[C_X + 1] = x2 + h * d2
    c[C_X + 2] = x3 + h * d3
    c[C_X + 3] = x4 + h * d4
    c[C_X + 4] = x5 + h * d5
    c[C_X + 5] = x6 + h * d6


@kernel
def cpg_inputs(c: np.ndarray, t: float, flight: bool, s_r: float, n_s: float, head: bool):
    """Inputs u1..u6 at time t [s] and whether the too-fast reset is active (docs/controller.md#cpg-inputs).

    Args:
        c: CPG block (current x and flags); flight: both legs in swing; s_r: support flag; n_s: strike count;
        head: HEAD support attenuation instead of the paper-era one.

    Returns:
        (u1, u2, u3, u4, u5, u6, too_fast).
    """
    if t < _INIT_T - _T_TOL:
        return 0.0, 0.0, 0.0, 0.0, _U5_INIT, 0.0, False
    x1, x2, x3, x4, x5, x6 = _firing_states(c)
    last_right = c[C_LAST_RIGHT] > 0.5
    if flight and ((not last_right and x5 > 0.0) or (last_right and x2 > 0.0)):
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, True
    fr = c[C_FR]
    fl = c[C_FL]
    y1, y2, y3, y4, y5, y6 = _pos(x1), _pos(x2), _pos(x3), _pos(x4), _pos(x5), _pos(x6)
    u1 = _U0 - fl * y1
    u2 = _U0 + fl * _pos(-x2)
    u3 = _U0
    u4 = _U0 - fr * y4
    u5 = _U0 + fr * _pos(-x5)
    u6 = _U0
    sup_r = s_r
    sup_l = 1.0 - s_r
    if flight and s_r < 0.5:
        sup_l = 0.0
    if head:
        if n_s > 0.5:
            u1 -= sup_l * y1
            u2 -= sup_r * y2
            u3 -= sup_l * y3
            u4 -= sup_r * y4
            u5 -= sup_l * y5
            u6 -= sup_r * y6
    else:
        u1 -= sup_l * y1
        u4 -= sup_r * y4
        if n_s > 0.5:
            u1 -= sup_l * y1
            u3 -= sup_l * y3
            u4 -= sup_r * y4
            u6 -= sup_r * y6
    return u1, u2, u3, u4, u5, u6, False


@kernel
def cpg_tick(c: np.ndarray, k: np.ndarray, tau: float, t: float, dt: float, strike_r: bool, strike_l: bool,
             flight: bool, s_r: float, n_s: float, head: bool) -> None:
    """Steps (2)–(7) of one CPG tick at time t [s] with this tick's strike events and gait state."""
    x1 = c[C_X]
    x2 = c[C_X + 1]
    x4 = c[C_X + 3]
    x5 = c[C_X + 4]
    # (2) strike flags
    if c[C_FR] > 0.5 and x1 < 0.0 and x2 < 0.0 and x4 < 0.0 and x5 > 0.0:
        c[C_FR] = 0.0
    if c[C_FL] > 0.5 and x1 < 0.0 and x4 < 0.0 and x5 < 0.0 and x2 > 0.0:
        c[C_FL] = 0.0
    if strike_r:
        c[C_FR] = 1.0
    if strike_l:
        c[C_FL] = 1.0
    if strike_r or strike_l:
        c[C_LAST_RIGHT] = c[C_FR]
    # (3) inputs
    u1, u2, u3, u4, u5, u6, too_fast = cpg_inputs(c, t, flight, s_r, n_s, head)
    # (4)-(6) Euler step
    matsuoka_euler(c, k, tau if tau > _TAU_MIN else _TAU_MIN, dt, u1, u2, u3, u4, u5, u6)
    # (7) prediction error
    if too_fast and c[C_PENDING] < 0.5:
        c[C_PENDING] = 1.0
        c[C_T_FAST] = t
    if strike_r or strike_l:
        c[C_WAITING] = 1.0
        c[C_T_STRIKE] = t
    if c[C_WAITING] > 0.5:
        if (s_r > 0.5 and c[C_X + 4] > 0.0) or (s_r < 0.5 and not flight and c[C_X + 1] > 0.0):
            if c[C_PENDING] > 0.5:
                e = c[C_T_STRIKE] - c[C_T_FAST]
            else:
                e = t - c[C_T_STRIKE]
            n = c[C_ERR_COUNT] + 1.0
            c[C_ERR_MEAN] += (e - c[C_ERR_MEAN]) / n
            c[C_ERR_COUNT] = n
            c[C_WAITING] = 0.0
            c[C_PENDING] = 0.0


@inline_kernel
def _firing_states(c: np.ndarray):
    """The six firing states x1..x6 of the CPG block ``c``."""
    return c[C_X], c[C_X + 1], c[C_X + 2], c[C_X + 3], c[C_X + 4], c[C_X + 5]


@kernel
def leg_phases(c: np.ndarray):
    """CPG phases (1..4, 0 if none) of the right and left leg (docs/controller.md#leg-phases-from-the-cpg,
    docs/controller.md#hip-muscles-from-the-cpg priority order).

    Right: x5 > 0 → 1 (stance), x1 > 0 → 2 (swing initiation), x2 > 0 → 3 (retraction), x4 > 0 → 4 (stance prep.);
    left: the same with N2, N4, N5, N1.
    """
    x1, x2, _, x4, x5, _ = _firing_states(c)
    return _first_firing(x5, x1, x2, x4), _first_firing(x2, x4, x5, x1)


@inline_kernel
def _first_firing(x_stance: float, x_swing_init: float, x_retraction: float, x_stance_prep: float) -> int:
    """Phase of one leg from its four neurons' firing states: 1 (stance), 2 (swing initiation), 3 (retraction) or
    4 (stance preparation) for the first of them, in that order, that is > 0; 0 if none fires."""
    if x_stance > 0.0:
        return 1
    if x_swing_init > 0.0:
        return 2
    if x_retraction > 0.0:
        return 3
    if x_stance_prep > 0.0:
        return 4
    return 0
