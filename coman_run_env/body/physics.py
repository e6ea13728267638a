"""The physics kernel: one compiled 1 ms controller period of COMAN (contact, actuators, integration, stop checks).

``physics_tick`` is the contract with the simulation loop (which calls it from its own compiled loop)::

    status = physics_tick(pc, ps, pi, qpos, qvel, qacc, qfrc_applied, tau_ref, noise, do_pi, sensors)

* ``pc`` float64 constants, ``ps`` float64 mutable state, ``pi`` int64 configuration (C function and
  mjModel/mjData addresses, indices, modes); ``qpos``..``qfrc_applied`` are the MjData arrays (views).
* ``tau_ref`` float64[10] torque references [N·m] (layout.JOINT_NAMES order), ``noise`` float64[11] torque-sensor
  noise now [N·m] (10 joints then WaistSag), ``do_pi`` runs the PI update at the start of the tick (False only for the
  first tick of a run: the original's controller first runs at t = 1 ms, u = 0 before).
* Per physics step: contact-state update at the step-start state, contact forces and actuator torques into
  ``qfrc_applied``, one integration step, motor ODE, stop checks (docs/model.md#stop-conditions) on the new state.
* Returns a ``layout.ST_*`` code; stops integrating at the first failure. On ``ST_UNSTABLE`` the state before the
  failed step is restored (entries that were already non-finite are set to 0), so ``sensors`` (refreshed at the end
  of the tick) never hold NaN.

Integrators: ``"euler"`` = MuJoCo's semi-implicit Euler through ``mj_step`` (forces from the step-start state; joint
damping, i.e. the toe dampers, implicit); ``"implicitfast"`` = MuJoCo's implicitfast through ``mj_step``;
``"symplectic"`` = semi-implicit Euler with all forces explicit (q̈ from the forward stages, own update, cheaper);
``"rk4"`` =
classical RK4 over (q, q̇, motor q_m, q̇_m) with contact states frozen within the step (docs/model.md#contact-law,
docs/model.md#integration-and-the-physics-step),
one forward evaluation per stage — the accuracy reference at a given step; ``"rk4_frozen"`` (the paper default) = the
same RK4 stages for the contact, SEA and joint spring/damper forces, with the mass matrix and the bias forces from a
forward evaluation every ``inertia_refresh`` steps (``_step_rk4``; accuracy and cost in ``PROFILES``).
The forward evaluation is ``mjcapi.LEAN_FORWARD`` (the ``mj_forward`` stages that matter without MuJoCo contacts),
or ``mj_forward`` for ``contact="mujoco"``. After a tick, mjData's derived quantities (xpos, cam_xpos, ...) are
stale: call ``mujoco.mj_forward`` before rendering.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import mujoco
import numpy as np
from numba import njit

from coman_run_env import layout as L
from coman_run_env.body import actuators as A
from coman_run_env.body import contact as C
from coman_run_env.body import mjcapi
from coman_run_env.body import robot as R
from coman_run_env.fidelity import DEFAULT_PHYSICS_STEP, FIDELITIES
from coman_run_env.layout import Block, Field

# ---------------------------------------------------------------------------------------------- pi (int64) layout
NQ_MAX = 24                         # largest model nq (= nv) the kernel arrays hold
N_FWD_MAX = 8                       # most C stages that compute qacc
INDICES = Block("physics indices pi (int64)", (
    Field("robot", R.N_PI_ROBOT, "-", "the model's indices (body.robot PI_*)"),
    Field("fn_step", 1, "-", "address of mj_step"),
    Field("fn_forward", 1, "-", "address of mj_forward"),
    Field("model", 1, "-", "address of mjModel"),
    Field("data", 1, "-", "address of mjData"),
    Field("nsub", 1, "-", "physics steps per 1 ms tick"),
    Field("integ", 1, "-", "integrator code INTEG_*"),
    Field("contact", 1, "-", "contact code CONTACT_* (none, penalty law (paper / soft), MuJoCo contacts)"),
    Field("act", 1, "-", "actuator code ACT_* (SEA, ideal)"),
    Field("sensor_addr", 1, "-", "address of mjData.sensordata (contact='mujoco': 4 touch sensors)"),
    Field("nsensor", 1, "-", "number of sensor values"),
    Field("nfwd", 1, "-", "number of C stages that compute qacc (1: mj_forward, 7: lean sequence)"),
    Field("fwd", N_FWD_MAX, "-", "their addresses"),
    Field("fn_solve", 1, "-", "address of mj_solveM (integrator 'rk4_frozen')"),
    Field("refresh", 1, "-", "'rk4_frozen': physics steps between refreshes of M and the bias forces"),
))
(_PI_ROBOT, PI_FN_STEP, PI_FN_FORWARD, PI_MODEL, PI_DATA, PI_NSUB, PI_INTEG, PI_CONTACT, PI_ACT, PI_SENSOR_ADDR,
 PI_NSENSOR, PI_NFWD, PI_FWD, PI_FN_SOLVE, PI_REFRESH) = INDICES.offsets()
N_PI = INDICES.size
INDICES.export(globals(), "PI_", "N_PI")

INTEG_MJSTEP = 0
INTEG_RK4 = 1
INTEG_SYMPLECTIC = 2
INTEG_RK2 = 3
INTEG_RK4_FROZEN = 4
CONTACT_NONE = 0
CONTACT_PENALTY = 1
CONTACT_MUJOCO = 2
ACT_SEA = 0
ACT_IDEAL = 1

# ---------------------------------------------------------------------------------------------- pc (float64) layout
CONSTANTS = Block("physics constants pc", (
    Field("robot", R.N_PC_ROBOT, "phys.", "the model's constants (body.robot PC_*)"),
    Field("contact", C.N_CP, "phys.", "contact law constants (body.contact CP_*)"),
    Field("act", A.N_AP, "phys.", "actuator constants (body.actuators)"),
    Field("dt", 1, "s", "physics step"),
    Field("stiff", NQ_MAX, "N·m/rad or N/m", "joint spring stiffness per dof ('rk4_frozen')"),
    Field("springref", NQ_MAX, "rad or m", "spring reference position per dof"),
    Field("damp", NQ_MAX, "N·m·s/rad or N·s/m", "joint damping per dof"),
))
_PC_ROBOT, PC_CONTACT, PC_ACT, PC_DT, PC_STIFF, PC_SPRINGREF, PC_DAMP = CONSTANTS.offsets()
N_PC = CONSTANTS.size
CONSTANTS.export(globals(), "PC_", "N_PC")

# ---------------------------------------------------------------------------------------------- ps (float64) layout
RK4_SCRATCH = Block("RK4 scratch (relative to PS_RK)", (
    *(Field(n, NQ_MAX, "phys.", d) for n, d in (
        ("q0", "positions at the step start"), ("v0", "velocities at the step start"),
        ("sq", "Σ b_s·Δt·q̇ of the stages so far"), ("sv", "Σ b_s·Δt·q̈ of the stages so far"),
        ("kv", "the previous stage's q̇"), ("ka", "the previous stage's q̈"))),
    *(Field(n, A.N_ACT, "phys.", d) for n, d in (
        ("qm0", "motor positions at the step start"), ("qdm0", "motor rates at the step start"),
        ("sqm", "Σ b_s·Δt·motor rate of the stages so far"), ("sqdm", "Σ b_s·Δt·motor acceleration so far"),
        ("qm", "stage motor positions"), ("qdm", "stage motor rates"))),
))
(RK_Q0, RK_V0, RK_SQ, RK_SV, RK_KV, RK_KA, RK_QM0, RK_QDM0, RK_SQM, RK_SQDM, RK_QM,
 RK_QDM) = RK4_SCRATCH.offsets()
N_RK = RK4_SCRATCH.size
RK4_SCRATCH.export(globals(), "RK_", "N_RK")

FROZEN = Block("'rk4_frozen' state (relative to PS_FRZ)", (
    Field("base", NQ_MAX, "phys.", "q̈ at the last refresh: M⁻¹(f + passive − bias)"),
    Field("f0", NQ_MAX, "phys.", "f + passive at the last refresh"),
    Field("rhs", NQ_MAX, "phys.", "scratch: f + passive − FRZ_F0 of the current stage"),
    Field("dacc", NQ_MAX, "phys.", "scratch: M⁻¹·FRZ_RHS"),
))
FRZ_BASE, FRZ_F0, FRZ_RHS, FRZ_DACC = FROZEN.offsets()
N_FRZ = FROZEN.size
FROZEN.export(globals(), "FRZ_", "N_FRZ")

STATE = Block("physics state ps", (
    Field("time", 1, "s", "simulation time"),
    Field("nstep", 1, "-", "physics steps done"),
    Field("fz_peak", 4, "N", "peak plate normal force since reset, per step (diagnostics)"),
    Field("fz_mean", 4, "N", "plate normal force averaged over the last tick's steps"),
    Field("contact", C.N_CS, "phys.", "contact state (body.contact CS_*)"),
    Field("act", A.N_AS, "phys.", "actuator state (body.actuators)"),
    Field("kin", 2 * R.K_N, "phys.", "foot kinematics, 2 legs × body.robot.K_N"),
    Field("bak_q", NQ_MAX, "phys.", "positions at the tick's start (restored if the tick ends non-finite)"),
    Field("bak_v", NQ_MAX, "phys.", "velocities at the tick's start"),
    Field("rk", N_RK, "phys.", "RK4 scratch (RK4_SCRATCH)"),
    Field("frz", N_FRZ, "phys.", "'rk4_frozen' state (FROZEN)"),
))
(PS_TIME, PS_NSTEP, PS_FZ_PEAK, PS_FZ_MEAN, PS_CONTACT, PS_ACT, PS_KIN, PS_BAK_Q, PS_BAK_V, PS_RK,
 PS_FRZ) = STATE.offsets()
N_PS = STATE.size
STATE.export(globals(), "PS_", "N_PS")

_RK_C = (0.0, 0.5, 0.5, 1.0)                           # classical RK4 (stage s starts from y0 + c_s·Δt·k_{s−1})
_RK_B = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)
_RK2_C = (0.0, 0.5, 0.0, 0.0)                          # explicit midpoint (2 stages)
_RK2_B = (0.0, 1.0, 0.0, 0.0)

# ---------------------------------------------------------------------------------------------- options and profiles
CONTACTS = ("paper", "soft", "mujoco", "none")
ACTUATORS = ("sea", "ideal")
INTEGRATORS = ("euler", "implicitfast", "symplectic", "rk2", "rk4", "rk4_frozen")

SOFT_CONTACT = C.ContactParams(k_n=C.PAPER_CONTACT.k_n / 8.0, k_t=C.PAPER_CONTACT.k_t / 8.0, damping_cap=60.0)
"""[DERIVED, not in the pack] ``contact="soft"`` (fast profile): the paper law with k_n, k_t / 8 and the normal damping
coefficient d_n·k_n·(−z) capped at 60 N·s/m per point, so that an explicit 1 ms step stays stable (the uncapped law
at 1 ms explodes at the first landing for any k from /4 to ×1). Chosen on the paper's controller parameters at 1 ms
(SEA, implicitfast): running for ≥ 3 s on seeds 0 and 1 with one lift-off per step; k /4 with cap 60 or k /8 with
cap 120 fell within 2.7 s, k /4 cap 120 needs 0.5 ms. Standing penetration ≈ 0.9 mm."""

PROFILES: dict[str, dict[str, Any]] = {
    "paper": {"contact": "paper", "actuators": "sea", "integrator": "rk4_frozen",
              "timestep": DEFAULT_PHYSICS_STEP["paper"],
              "inertia_refresh_interval": 5e-4},
    "fast": {"contact": "soft", "actuators": "sea", "integrator": "implicitfast",
             "timestep": DEFAULT_PHYSICS_STEP["fast"]},
}
"""Defaults per fidelity (docs/model.md#fidelity-profiles); explicit kwargs override.

paper: RK4 stages at 62.5 µs, with the mass matrix and the bias forces (gravity, Coriolis) refreshed every 0.5 ms
(``inertia_refresh_interval``; 8 steps) instead of at every stage (``"rk4_frozen"``); the contact, SEA and joint
spring forces, which carry the fast dynamics, are evaluated at every stage as in full RK4.

Why 62.5 µs and not the original's 125 µs (docs/model.md#integration-and-the-physics-step) [DERIVED, session 14]: our
integration is not
converged at 125 µs, and the fall hazard, the quantity every robustness result depends on, is dominated by the
discretisation error there. The paper set, 20 noisy seeds at 1.475 m/s for 70 s (``python -m eval.fidelity``, its
step study; seeds 30000+ in the first measurement):

====================  ==========  ===============  =====================
step                  survived    falls / 100 s    noise-free 1.475 m/s
====================  ==========  ===============  =====================
125 µs                0/20        10.7             falls at 4.3 s
100 µs                2/20        4.2              falls at 6.3 s
62.5 µs (default)     8/20        1.3              survives 70 s
31.25 µs              19/20       0.07             survives 70 s
15.625 µs             19/20       0.07             survives 70 s
====================  ==========  ===============  =====================

On ``eval.fidelity``'s own seeds (1000+; ``eval/results/fidelity.json``): 0/20 (6.1 falls per 100 s), 11/20 (0.86)
and 16/20 (0.35) at 125, 62.5 and 31.25 µs. Full RK4 gives the same picture (0/20 at 125 µs, 11/20 at 62.5 µs,
15/20 at 31.25 µs; seeds 30000+, ``eval/results/step_study/``). The original, at its 125 µs,
survives 70 s noise-free at 1.475 m/s, about half of its noisy seeds survive there, and most fall at 1.5 m/s after
5–40 s (docs/results.md#the-originals-published-results, issue 4): that is our behaviour at 62.5 µs (1.5 m/s: 0/20,
median fall 15.8 s), not at
125 µs. The default follows the behaviour that produced the paper's results. The converged dynamics (31.25 µs and
below) are more robust than the original's; ``timestep=31.25e-6`` runs them (3.3× the cost of 125 µs, against 1.8×
for 62.5 µs). ``timestep=125e-6`` is the default before session 14, with which the results of sessions 1–13 were
made. The light toe plate (0.245 kg, 0.108 kg at its tip) on the stiff, strongly damped penalty contact is part of
the stiffness: with a 10× toe inertia (a diagnostic, not the model) 125 µs falls half as often. Over a running
landing the 0.5 ms inertia refresh at 62.5 µs moves the joints by 1.4e-3 rad from full RK4 at the same step, less
than 125 µs moves full RK4 (3.6e-3 rad), and a 0.25 ms refresh gives the same fall statistics (8/20) at 10 % more
cost. On the 2 cm stance-drop test the default deviates from full RK4 at its step by 0.01× the gap between two noise
seeds, peak force within 0.1 %.

Rejected cheaper settings (landing peaks against full RK4 at 31.25 µs, 2640 N): symplectic Euler at 125 µs passes
the stance test (max|Δq| 0.17× the noise-seed gap) but overshoots the running landing (4586 N, +74 %), and with the
paper's controller its feet bounce (≈ 37 lift-offs per foot in 3 s vs 11 for RK4), raising the flight ratio from
0.30 to 0.42. MuJoCo's Euler at 125 µs bounces more (≈ 110 lift-offs). Explicit midpoint (``"rk2"``) at 125 µs
matches the landing peak (2606 N) but has no stability on the imaginary axis: with the controller it falls within
1.2 s in 2 of 4 seeds. RK4 at 250 µs overshoots (4275 N, +62 %), and so does a linearly implicit Euler step at
125 µs with the contact and SEA force Jacobians (4135 N, +57 %): the landing needs a higher-order step at 125 µs,
not only implicit damping.

fast: one step per tick. MuJoCo's implicit joint damping is needed at 1 ms (``"euler"``/``"symplectic"`` let the
free toe diverge within a few ms; ``"implicitfast"`` is stable). SEA actuators are kept: they cost little, and with
ideal torque the paper's first-tick muscle transient (hip τ_ref ≈ 120 N·m at t = 1 ms) throws a joint out of its
stop range within 12 ms."""

CONTROLLER_PERIOD = A.SEA_COMMON.controller_period
WELD_HELD_ABOVE_DT = 2.5e-4
"""[DERIVED] Physics steps above this [s] weld the held joints by default: the shoulder-yaw SEA (K_s = 8400 N·m/rad on
≈ 1e-3 kg·m² of arm yaw inertia, ω ≈ 3e3 rad/s) is unstable for the explicit motor/joint step at 1 ms."""


def check_timestep(timestep: Any) -> float:
    """``timestep`` as a float [s]; ValueError unless it is > 0 and divides the 1 ms controller period."""
    try:
        dt = float(timestep)
    except (TypeError, ValueError):
        raise ValueError(f"timestep must be a number of seconds, got {timestep!r}") from None
    nsub = round(CONTROLLER_PERIOD / dt) if dt > 0 and math.isfinite(dt) else 0
    if nsub < 1 or abs(nsub * dt - CONTROLLER_PERIOD) > 1e-12:
        raise ValueError(f"timestep must divide the 1 ms controller period, got {timestep!r}")
    return dt


def timestep_argument(text: str) -> float:
    """argparse type of the command lines' ``--timestep``: :func:`check_timestep` with argparse's error type."""
    import argparse

    try:
        return check_timestep(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


# ---------------------------------------------------------------------------------------------- compiled kernel
@njit(cache=True)
def _eval_forces(pc: np.ndarray, ps: np.ndarray, pi: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
                 qfrc: np.ndarray, qm: np.ndarray, qdm: np.ndarray, update: bool) -> None:
    """Generalized contact + actuator forces at the state in (qpos, qvel, qm, qdm) into ``qfrc`` (overwritten)."""
    nq = pi[R.PI_NQ]
    for i in range(nq):
        qfrc[i] = 0.0
    if pi[PI_CONTACT] == CONTACT_PENALTY:
        cp = pc[PC_CONTACT:PC_CONTACT + C.N_CP]
        cs = ps[PS_CONTACT:PS_CONTACT + C.N_CS]
        for side in range(2):
            kin = ps[PS_KIN + side * R.K_N:PS_KIN + (side + 1) * R.K_N]
            R.leg_kinematics(qpos, qvel, pi, pc, side, kin)
            C.leg_contact(qfrc, pi, pc, cp, cs, kin, side, update)
    A.actuator_forces(qfrc, pc[PC_ACT:PC_ACT + A.N_AP], ps[PS_ACT:PS_ACT + A.N_AS], pi, qpos, qvel, qm, qdm,
                      pi[PI_ACT] == ACT_IDEAL)


@njit(cache=True)
def _forward(pi: np.ndarray) -> None:
    """qacc for the state in mjData: ``mj_forward`` or its lean stage sequence (mjcapi.LEAN_FORWARD)."""
    for k in range(pi[PI_NFWD]):
        mjcapi.call_model_data(pi[PI_FWD + k], pi[PI_MODEL], pi[PI_DATA])


@njit(cache=True)
def _finite_forces(qfrc: np.ndarray, nq: int) -> bool:
    for i in range(nq):
        if not abs(qfrc[i]) < 1e9:
            return False
    return True


@njit(cache=True)
def _step_mj(pc: np.ndarray, ps: np.ndarray, pi: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
             qfrc: np.ndarray) -> bool:
    """One physics step through ``mj_step`` (MuJoCo's integrator); motors by semi-implicit Euler. False if the
    forces were not finite (nothing integrated)."""
    dt = pc[PC_DT]
    as_ = ps[PS_ACT:PS_ACT + A.N_AS]
    qm = as_[A.AS_QM:A.AS_QM + A.N_ACT]
    qdm = as_[A.AS_QDM:A.AS_QDM + A.N_ACT]
    _eval_forces(pc, ps, pi, qpos, qvel, qfrc, qm, qdm, True)
    if not _finite_forces(qfrc, pi[R.PI_NQ]):
        return False
    mjcapi.call_model_data(pi[PI_FN_STEP], pi[PI_MODEL], pi[PI_DATA])
    for a in range(A.N_ACT):
        qdm[a] += dt * as_[A.AS_MACC + a]
        qm[a] += dt * qdm[a]
    return True


@njit(cache=True)
def _step_symplectic(pc: np.ndarray, ps: np.ndarray, pi: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
                     qacc: np.ndarray, qfrc: np.ndarray) -> bool:
    """One semi-implicit (symplectic) Euler step with every force explicit, joint damping included: ``mj_forward``
    for q̈, then q̇ += Δt·q̈, q += Δt·q̇ (all joints are hinges/slides); motors likewise."""
    dt = pc[PC_DT]
    nq = pi[R.PI_NQ]
    as_ = ps[PS_ACT:PS_ACT + A.N_AS]
    qm = as_[A.AS_QM:A.AS_QM + A.N_ACT]
    qdm = as_[A.AS_QDM:A.AS_QDM + A.N_ACT]
    _eval_forces(pc, ps, pi, qpos, qvel, qfrc, qm, qdm, True)
    if not _finite_forces(qfrc, nq):
        return False
    _forward(pi)
    for i in range(nq):
        qvel[i] += dt * qacc[i]
        qpos[i] += dt * qvel[i]
    for a in range(A.N_ACT):
        qdm[a] += dt * as_[A.AS_MACC + a]
        qm[a] += dt * qdm[a]
    return True


@njit(cache=True)
def _passive_force(pc: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, i: int) -> float:
    """Joint spring and damper force of dof ``i`` (MuJoCo's qfrc_passive for this model): −k·(q − q_ref) − c·q̇."""
    return -pc[PC_STIFF + i] * (qpos[i] - pc[PC_SPRINGREF + i]) - pc[PC_DAMP + i] * qvel[i]


@njit(cache=True)
def _step_rk4(pc: np.ndarray, ps: np.ndarray, pi: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
              qacc: np.ndarray, qfrc: np.ndarray) -> bool:
    """One classical RK4 step (or explicit-midpoint RK2 when pi[PI_INTEG] == INTEG_RK2) over (q, q̇, q_m, q̇_m),
    contact states updated once at the start then frozen.

    With pi[PI_INTEG] == INTEG_RK4_FROZEN only the fast forces are re-evaluated per stage: the contact, actuator
    (SEA) and joint spring/damper forces f at every stage, as in full RK4, while the mass matrix M and the bias forces
    (gravity, Coriolis and centrifugal) come from one MuJoCo forward evaluation at the last refresh (every
    ``pi[PI_REFRESH]`` steps): stage acceleration q̈_s = q̈_r + M_r⁻¹·(f_s − f_r), with q̈_r = M_r⁻¹·(f_r − bias_r)
    from the refresh. A step then costs one ``mj_solveM`` per stage instead of one forward evaluation.
    """
    rk2 = pi[PI_INTEG] == INTEG_RK2
    frozen = pi[PI_INTEG] == INTEG_RK4_FROZEN
    fr = ps[PS_FRZ:PS_FRZ + N_FRZ]
    base = fr[FRZ_BASE:FRZ_BASE + NQ_MAX]
    f0 = fr[FRZ_F0:FRZ_F0 + NQ_MAX]
    rhs = fr[FRZ_RHS:FRZ_RHS + NQ_MAX]
    dacc = fr[FRZ_DACC:FRZ_DACC + NQ_MAX]
    refresh = (not frozen) or int(ps[PS_NSTEP] + 0.5) % pi[PI_REFRESH] == 0
    n_stages = 2 if rk2 else 4
    dt = pc[PC_DT]
    nq = pi[R.PI_NQ]
    rk = ps[PS_RK:PS_RK + N_RK]
    as_ = ps[PS_ACT:PS_ACT + A.N_AS]
    qm = as_[A.AS_QM:A.AS_QM + A.N_ACT]
    qdm = as_[A.AS_QDM:A.AS_QDM + A.N_ACT]
    sqm = rk[RK_QM:RK_QM + A.N_ACT]
    sqdm = rk[RK_QDM:RK_QDM + A.N_ACT]
    for i in range(nq):
        rk[RK_Q0 + i] = qpos[i]
        rk[RK_V0 + i] = qvel[i]
        rk[RK_SQ + i] = 0.0
        rk[RK_SV + i] = 0.0
    for a in range(A.N_ACT):
        rk[RK_QM0 + a] = qm[a]
        rk[RK_QDM0 + a] = qdm[a]
        rk[RK_SQM + a] = 0.0
        rk[RK_SQDM + a] = 0.0
        sqm[a] = qm[a]
        sqdm[a] = qdm[a]
    for s in range(n_stages):
        c = (_RK2_C[s] if rk2 else _RK_C[s]) * dt
        if s > 0:
            for i in range(nq):
                qpos[i] = rk[RK_Q0 + i] + c * rk[RK_KV + i]
                qvel[i] = rk[RK_V0 + i] + c * rk[RK_KA + i]
            for a in range(A.N_ACT):
                kqm = sqdm[a]                       # previous stage motor rate
                sqm[a] = rk[RK_QM0 + a] + c * kqm
                sqdm[a] = rk[RK_QDM0 + a] + c * as_[A.AS_MACC + a]
        _eval_forces(pc, ps, pi, qpos, qvel, qfrc, sqm, sqdm, s == 0)
        if not _finite_forces(qfrc, nq):
            for i in range(nq):
                qpos[i] = rk[RK_Q0 + i]
                qvel[i] = rk[RK_V0 + i]
            return False
        if not frozen:
            _forward(pi)
        elif s == 0 and refresh:
            _forward(pi)                            # q̈_r, and M factorised at this state for mj_solveM
            for i in range(nq):
                base[i] = qacc[i]
                f0[i] = qfrc[i] + _passive_force(pc, qpos, qvel, i)
        else:
            for i in range(nq):
                rhs[i] = qfrc[i] + _passive_force(pc, qpos, qvel, i) - f0[i]
            mjcapi.call_solve(pi[PI_FN_SOLVE], pi[PI_MODEL], pi[PI_DATA], dacc, rhs)
            for i in range(nq):
                qacc[i] = base[i] + dacc[i]
        b = (_RK2_B[s] if rk2 else _RK_B[s]) * dt
        for i in range(nq):
            rk[RK_KV + i] = qvel[i]
            rk[RK_KA + i] = qacc[i]
            rk[RK_SQ + i] += b * qvel[i]
            rk[RK_SV + i] += b * qacc[i]
        for a in range(A.N_ACT):
            rk[RK_SQM + a] += b * sqdm[a]
            rk[RK_SQDM + a] += b * as_[A.AS_MACC + a]
    for i in range(nq):
        qpos[i] = rk[RK_Q0 + i] + rk[RK_SQ + i]
        qvel[i] = rk[RK_V0 + i] + rk[RK_SV + i]
    for a in range(A.N_ACT):
        qm[a] = rk[RK_QM0 + a] + rk[RK_SQM + a]
        qdm[a] = rk[RK_QDM0 + a] + rk[RK_SQDM + a]
    return True


@njit(cache=True)
def _mujoco_plates(ps: np.ndarray, pi: np.ndarray) -> None:
    """contact="mujoco": plate normal forces from the 4 touch sensors (Fx, My not measured: 0)."""
    n = pi[PI_NSENSOR]
    if n < 4:
        return
    sd = mjcapi.f64_view(pi[PI_SENSOR_ADDR], n)
    for p in range(4):
        o = PS_CONTACT + C.CS_PLATES + 3 * p
        ps[o] = 0.0
        ps[o + 1] = sd[p]
        ps[o + 2] = 0.0


@njit(cache=True)
def physics_tick(pc: np.ndarray, ps: np.ndarray, pi: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
                 qacc: np.ndarray, qfrc_applied: np.ndarray, tau_ref: np.ndarray, noise: np.ndarray, do_pi: bool,
                 sensors: np.ndarray) -> int:
    """Advance the world by one 1 ms controller period (module docstring); returns a layout.ST_* code."""
    nq = pi[R.PI_NQ]
    if do_pi:
        A.pi_update_all(pc[PC_ACT:PC_ACT + A.N_AP], ps[PS_ACT:PS_ACT + A.N_AS], pi, qpos, qvel, tau_ref, noise,
                        pi[PI_ACT] == ACT_IDEAL)
    status = L.ST_OK
    dt = pc[PC_DT]
    nsub = pi[PI_NSUB]
    for p in range(4):
        ps[PS_FZ_MEAN + p] = 0.0
    for _ in range(nsub):
        for i in range(nq):
            ps[PS_BAK_Q + i] = qpos[i]
            ps[PS_BAK_V + i] = qvel[i]
        if pi[PI_INTEG] == INTEG_RK4 or pi[PI_INTEG] == INTEG_RK2 or pi[PI_INTEG] == INTEG_RK4_FROZEN:
            ok = _step_rk4(pc, ps, pi, qpos, qvel, qacc, qfrc_applied)
        elif pi[PI_INTEG] == INTEG_SYMPLECTIC:
            ok = _step_symplectic(pc, ps, pi, qpos, qvel, qacc, qfrc_applied)
        else:
            ok = _step_mj(pc, ps, pi, qpos, qvel, qfrc_applied)
            # MuJoCo resets mjData on a bad state (qpos = qpos0, qvel = 0): treat as unstable
            if (qpos[pi[R.PI_Z]] == 0.0 and qvel[pi[R.PI_X]] == 0.0 and qvel[pi[R.PI_Z]] == 0.0
                    and qvel[pi[R.PI_PITCH]] == 0.0):
                ok = False
        if pi[PI_CONTACT] == CONTACT_MUJOCO:
            _mujoco_plates(ps, pi)
        for p in range(4):
            fz = ps[PS_CONTACT + C.CS_PLATES + 3 * p + 1]
            if fz > ps[PS_FZ_PEAK + p]:
                ps[PS_FZ_PEAK + p] = fz
            ps[PS_FZ_MEAN + p] += fz / nsub
        ps[PS_NSTEP] += 1.0
        ps[PS_TIME] = ps[PS_NSTEP] * dt
        status = R.check_stop(pi, pc, qpos, qvel) if ok else L.ST_UNSTABLE
        if status == L.ST_UNSTABLE:          # restore the last state; zero whatever was already non-finite
            for i in range(nq):
                qpos[i] = ps[PS_BAK_Q + i] if math.isfinite(ps[PS_BAK_Q + i]) else 0.0
                qvel[i] = ps[PS_BAK_V + i] if math.isfinite(ps[PS_BAK_V + i]) else 0.0
            for k in range(12):
                v = ps[PS_CONTACT + C.CS_PLATES + k]
                if not math.isfinite(v):
                    ps[PS_CONTACT + C.CS_PLATES + k] = 0.0
        if status != L.ST_OK:
            break
    R.read_sensors(pi, pc, qpos, qvel, ps[PS_TIME], ps[PS_CONTACT + C.CS_PLATES:PS_CONTACT + C.CS_PLATES + 12],
                   sensors)
    return status


def _passive_table(model: mujoco.MjModel) -> np.ndarray:
    """Per-dof (stiffness, spring reference, damping), each padded to NQ_MAX, for ``_passive_force``.

    Raises:
        ValueError: the model has passive forces ``_passive_force`` does not reproduce (gravity compensation,
            fluid forces, tendons, multi-dof joints), so the frozen-inertia integrator would be wrong for it.
    """
    if model.nq != model.nv or np.any(model.jnt_type < int(mujoco.mjtJoint.mjJNT_SLIDE)):
        raise ValueError("integrator 'rk4_frozen' needs a model of hinge and slide joints only")
    if (model.ntendon or np.any(model.body_gravcomp != 0) or model.opt.density > 0 or model.opt.viscosity > 0
            or np.any(model.dof_frictionloss != 0)):
        raise ValueError("integrator 'rk4_frozen' supports joint springs and dampers as the only passive forces")
    out = np.zeros(3 * NQ_MAX)
    for j in range(model.njnt):
        d, q = int(model.jnt_dofadr[j]), int(model.jnt_qposadr[j])
        if d != q:
            raise ValueError("integrator 'rk4_frozen' needs qpos and qvel indices to coincide")
        out[d] = model.jnt_stiffness[j]
        out[NQ_MAX + d] = model.qpos_spring[q]
        out[2 * NQ_MAX + d] = model.dof_damping[d]
    return out


# ---------------------------------------------------------------------------------------------- Python object
class Physics:
    """COMAN in MuJoCo with the paper's contact and actuators; owns the model, data and the kernel arrays.

    Args:
        fidelity: ``"paper"`` or ``"fast"``: default contact/actuators/integrator/timestep (``PROFILES``).
        contact: ``"paper"`` (penalty law, docs/model.md#feet), ``"soft"`` (same law, ``SOFT_CONTACT``),
            ``"mujoco"`` (MuJoCo's own contacts; plate sensors give only Fz), ``"none"`` (no ground, diagnostics).
        actuators: ``"sea"`` (series-elastic motors + PI) or ``"ideal"`` (τ = τ_ref + noise).
        integrator: ``"euler"``, ``"implicitfast"``, ``"symplectic"``, ``"rk2"``, ``"rk4"`` or ``"rk4_frozen"``
            (module docstring; the paper default is ``"rk4_frozen"``, full ``"rk4"`` its accuracy reference).
        timestep: physics step [s]; must divide the 1 ms controller period (paper profile: 62.5 µs; the original's
            125 µs is under-resolved in our integration, see ``PROFILES``).
        weld_waist: weld WaistSag (torso rigid on the waist) instead of holding it by its SEA loop.
        weld_held: weld WaistYaw and the shoulder roll/yaw joints at their hold angles instead of holding them by
            their SEA loops (default: SEA-held, as in the original (docs/model.md#joints), for steps up to
            ``WELD_HELD_ABOVE_DT``; welded for longer steps such as the fast profile's 1 ms, where the stiff
            shoulder-yaw SEA is unstable).
        stiction_quirk: contact stiction quirk as coded (default) or the physical k_t variant (False).
        friction_sign: ``"code"`` (default, as coded) or ``"dissipative"`` joint Coulomb friction.
        init_quirk: reproduce the left-knee motor-velocity init quirk (default) or not.
        model_path: MJCF file (default: shipped ``assets/scene.xml``).
        inertia_refresh: ``"rk4_frozen"`` only: physics steps between forward evaluations that refresh the mass
            matrix and the bias forces (default: the profile's 0.5 ms in steps of ``timestep``, i.e. 8 at 62.5 µs
            and 4 at 125 µs; 1 = every step).

    Raises:
        ValueError: unknown option values, a bad timestep, or a missing/malformed model file.
    """

    def __init__(self, fidelity: str = "paper", *, contact: str | None = None, actuators: str | None = None,
                 integrator: str | None = None, timestep: float | None = None, weld_waist: bool = False,
                 weld_held: bool | None = None,
                 stiction_quirk: bool = True, friction_sign: str = "code", init_quirk: bool = True,
                 model_path: str | None = None, inertia_refresh: int | None = None) -> None:
        if fidelity not in PROFILES:
            raise ValueError(f"fidelity must be one of {FIDELITIES}, got {fidelity!r}")
        prof = PROFILES[fidelity]
        contact = prof["contact"] if contact is None else contact
        actuators = prof["actuators"] if actuators is None else actuators
        integrator = prof["integrator"] if integrator is None else integrator
        timestep = prof["timestep"] if timestep is None else timestep
        if contact not in CONTACTS:
            raise ValueError(f"contact must be one of {CONTACTS}, got {contact!r}")
        if actuators not in ACTUATORS:
            raise ValueError(f"actuators must be one of {ACTUATORS}, got {actuators!r}")
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
        if integrator == "rk4_frozen" and contact == "mujoco":
            raise ValueError("integrator 'rk4_frozen' needs the penalty contact (MuJoCo's contacts change within a "
                             "step): use integrator='rk4' with contact='mujoco'")
        if friction_sign not in A.FRICTION_SIGNS:
            raise ValueError(f"friction_sign must be one of {tuple(A.FRICTION_SIGNS)}, got {friction_sign!r}")
        timestep = check_timestep(timestep)
        nsub = round(CONTROLLER_PERIOD / timestep)
        if inertia_refresh is None:     # the profile's refresh interval [s] in steps of this timestep (>= 1)
            inertia_refresh = max(1, round(prof.get("inertia_refresh_interval", 0.0) / timestep))
        if isinstance(inertia_refresh, bool) or not isinstance(inertia_refresh, (int, np.integer)) \
                or inertia_refresh < 1:
            raise ValueError(f"inertia_refresh must be an integer >= 1, got {inertia_refresh!r}")
        self.settings: dict[str, Any] = {
            "fidelity": fidelity, "contact": contact, "actuators": actuators, "integrator": integrator,
            "timestep": timestep, "substeps": nsub, "weld_waist": bool(weld_waist),
            "stiction_quirk": bool(stiction_quirk), "friction_sign": friction_sign, "init_quirk": bool(init_quirk),
        }
        if integrator == "rk4_frozen":
            self.settings["inertia_refresh"] = int(inertia_refresh)
        weld_held = (timestep > WELD_HELD_ABOVE_DT) if weld_held is None else bool(weld_held)
        self.settings["weld_held"] = weld_held
        self.model: mujoco.MjModel = R.load_model(model_path, weld_waist=weld_waist, weld_held=weld_held,
                                                  mujoco_contact=(contact == "mujoco"))
        self.model.opt.timestep = timestep
        self.model.opt.integrator = (mujoco.mjtIntegrator.mjINT_IMPLICITFAST if integrator == "implicitfast"
                                     else mujoco.mjtIntegrator.mjINT_EULER)
        self.data: mujoco.MjData = mujoco.MjData(self.model)
        self.index = R.RobotIndex.from_model(self.model)
        if self.index.nq > NQ_MAX:
            raise ValueError(f"model has {self.index.nq} dofs, kernel supports at most {NQ_MAX}")
        self._init_quirk = bool(init_quirk)

        pi = np.zeros(N_PI, dtype=np.int64)
        pi[:R.N_PI_ROBOT] = R.robot_pi(self.index)
        pi[PI_FN_STEP], pi[PI_FN_FORWARD] = mjcapi.MJ_STEP, mjcapi.MJ_FORWARD
        pi[PI_MODEL], pi[PI_DATA] = mjcapi.model_address(self.model), mjcapi.data_address(self.data)
        pi[PI_NSUB] = nsub
        pi[PI_INTEG] = {"rk4": INTEG_RK4, "rk2": INTEG_RK2, "symplectic": INTEG_SYMPLECTIC,
                        "rk4_frozen": INTEG_RK4_FROZEN}.get(integrator, INTEG_MJSTEP)
        pi[PI_FN_SOLVE] = mjcapi.MJ_SOLVEM
        pi[PI_REFRESH] = int(inertia_refresh)
        pi[PI_CONTACT] = {"none": CONTACT_NONE, "paper": CONTACT_PENALTY, "soft": CONTACT_PENALTY,
                          "mujoco": CONTACT_MUJOCO}[contact]
        pi[PI_ACT] = ACT_IDEAL if actuators == "ideal" else ACT_SEA
        if contact == "mujoco":
            pi[PI_SENSOR_ADDR] = mjcapi.array_address(self.data.sensordata)
            pi[PI_NSENSOR] = int(self.model.nsensordata)
        fwd = (mjcapi.MJ_FORWARD,) if contact == "mujoco" else mjcapi.LEAN_FORWARD
        pi[PI_NFWD] = len(fwd)
        pi[PI_FWD:PI_FWD + len(fwd)] = fwd
        pc = np.zeros(N_PC)
        pc[:R.N_PC_ROBOT] = R.robot_pc(self.model)
        params = SOFT_CONTACT if contact == "soft" else C.PAPER_CONTACT
        pc[PC_CONTACT:PC_CONTACT + C.N_CP] = C.contact_pc(params, dt=timestep, stiction_quirk=stiction_quirk)
        pc[PC_ACT:PC_ACT + A.N_AP] = A.actuator_pc(friction_sign=friction_sign)
        pc[PC_DT] = timestep
        if integrator == "rk4_frozen":
            pc[PC_STIFF:PC_DAMP + NQ_MAX] = _passive_table(self.model)
        self.pi, self.pc = pi, pc
        self.ps = np.zeros(N_PS)
        self.sensors = np.zeros(L.N_SENSORS)
        # MjData views, created once (they alias MuJoCo memory)
        self._qpos, self._qvel = self.data.qpos, self.data.qvel
        self._qacc, self._qfrc = self.data.qacc, self.data.qfrc_applied
        self.reset()

    # -- kernel interface ------------------------------------------------------------------------------------------
    def kernel_args(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                   np.ndarray]:
        """(pc, ps, pi, qpos, qvel, qacc, qfrc_applied), ready for :func:`physics_tick`."""
        return self.pc, self.ps, self.pi, self._qpos, self._qvel, self._qacc, self._qfrc

    def reset(self, init: Mapping[str, float] | None = None) -> None:
        """Table I state (docs/parameter_sets.md#initial-state; ``init`` overrides layout.INIT_FIELDS entries), motors
        at the
        joint state (with the left-knee quirk unless disabled), PI states and u zero, all contact points sliding,
        time 0, sensors refreshed. ValueError on unknown or non-finite fields."""
        q, dq = R.initial_qpos_qvel(self.index, init)
        self.set_state(q, dq)

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Start a run from an arbitrary joint state (motors at the joint state, contacts sliding, time 0)."""
        qpos = np.asarray(qpos, dtype=np.float64)
        qvel = np.asarray(qvel, dtype=np.float64)
        if qpos.shape != (self.model.nq,) or qvel.shape != (self.model.nv,):
            raise ValueError(f"state must have shapes ({self.model.nq},), got {qpos.shape}, {qvel.shape}")
        mujoco.mj_resetData(self.model, self.data)
        self._qpos[:] = qpos
        self._qvel[:] = qvel
        self.ps[:] = 0.0
        C.reset_contact_state(self.ps[PS_CONTACT:PS_CONTACT + C.N_CS])
        qa = np.zeros(A.N_ACT)
        dqa = np.zeros(A.N_ACT)
        for a in range(A.N_ACT):
            if a < L.N_JOINTS:
                j = self.index.joints[a]
            elif a == A.A_WAIST:
                j = self.index.waist
            else:
                j = self.index.held[a - A.A_HELD0]
            if j >= 0:
                qa[a], dqa[a] = qpos[j], qvel[j]
        A.reset_actuator_state(self.ps[PS_ACT:PS_ACT + A.N_AS], qa, dqa, init_quirk=self._init_quirk)
        mujoco.mj_forward(self.model, self.data)
        R.read_sensors(self.pi, self.pc, self._qpos, self._qvel, 0.0,
                       self.ps[PS_CONTACT + C.CS_PLATES:PS_CONTACT + C.CS_PLATES + 12], self.sensors)

    def tick(self, tau_ref: np.ndarray, noise: np.ndarray, do_pi: bool = True) -> int:
        """One :func:`physics_tick` (1 ms); returns its layout.ST_* status."""
        tau_ref = np.ascontiguousarray(tau_ref, dtype=np.float64)
        noise = np.ascontiguousarray(noise, dtype=np.float64)
        if tau_ref.shape != (L.N_JOINTS,) or noise.shape != (A.N_NOISY,):
            raise ValueError(f"tau_ref must be float64[{L.N_JOINTS}] and noise float64[{A.N_NOISY}]")
        return int(physics_tick(self.pc, self.ps, self.pi, self._qpos, self._qvel, self._qacc, self._qfrc, tau_ref,
                                noise, bool(do_pi), self.sensors))

    @property
    def time(self) -> float:
        """Simulated time since reset [s]."""
        return float(self.ps[PS_TIME])

    # -- diagnostics -------------------------------------------------------------------------------------------------
    @property
    def plate_forces(self) -> np.ndarray:
        """(Fx, Fz, My) of the last step's ground wrench on sole R, toe R, sole L, toe L: float64[4, 3] (copy)."""
        return self.ps[PS_CONTACT + C.CS_PLATES:PS_CONTACT + C.CS_PLATES + 12].reshape(4, 3).copy()

    @property
    def peak_plate_forces(self) -> np.ndarray:
        """Peak normal force of each plate (sole R, toe R, sole L, toe L) over all physics steps since reset [N]."""
        return self.ps[PS_FZ_PEAK:PS_FZ_PEAK + 4].copy()

    @property
    def tick_mean_plate_forces(self) -> np.ndarray:
        """Plate normal forces (sole R, toe R, sole L, toe L) averaged over the last tick's physics steps [N]."""
        return self.ps[PS_FZ_MEAN:PS_FZ_MEAN + 4].copy()

    @property
    def motor_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q_m, q̇_m) of the motors (actuator order: JOINT_NAMES, WaistSag, held joints), copies."""
        as_ = self.ps[PS_ACT:PS_ACT + A.N_AS]
        return as_[A.AS_QM:A.AS_QM + A.N_ACT].copy(), as_[A.AS_QDM:A.AS_QDM + A.N_ACT].copy()

    @property
    def joint_torques(self) -> np.ndarray:
        """Last applied actuator torques [N·m] (actuator order), copy."""
        return self.ps[PS_ACT + A.AS_TAU:PS_ACT + A.AS_TAU + A.N_ACT].copy()

    def contact_rows(self) -> np.ndarray:
        """Per-row contact state: float64[14, 5] (mode, anchor, filtered Fn, filtered T, filtered v), copy."""
        return self.ps[PS_CONTACT:PS_CONTACT + C.CS_PLATES].reshape(C.N_ROWS, C.CS_STRIDE).copy()


# ---------------------------------------------------------------------------------------------- diagnostic driver
@njit(cache=True)
def pd_hold_kernel(pc: np.ndarray, ps: np.ndarray, pi: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
                   qacc: np.ndarray, qfrc: np.ndarray, sensors: np.ndarray, q_target: np.ndarray, kp: np.ndarray,
                   kd: np.ndarray, nodes: np.ndarray, n_ticks: int, log_q: np.ndarray, log_f: np.ndarray) -> int:
    """Run ``n_ticks`` ticks with τ_ref = kp·(q_target − q) − kd·q̇ from the sensors (a stand-in controller for
    tests and benchmarks), torque noise from ``nodes`` (:func:`actuators.noise_at`; zeros for no noise).

    Logs qpos (``log_q[k, :nq]``) and the 4 plate normal forces averaged over the tick (``log_f[k]``) after each
    tick. Returns the number
    of ticks completed (< n_ticks if a stop condition fired; ``ps`` then holds nothing else about it).
    """
    tau = np.zeros(L.N_JOINTS)
    noise = np.zeros(A.N_NOISY)
    nq = pi[R.PI_NQ]
    for k in range(n_ticks):
        for j in range(L.N_JOINTS):
            tau[j] = kp[j] * (q_target[j] - sensors[L.S_Q + j]) - kd[j] * sensors[L.S_DQ + j]
        A.noise_at(nodes, ps[PS_TIME], noise)
        st = physics_tick(pc, ps, pi, qpos, qvel, qacc, qfrc, tau, noise, k > 0, sensors)
        for i in range(nq):
            log_q[k, i] = qpos[i]
        for p in range(4):
            log_f[k, p] = ps[PS_FZ_MEAN + p]
        if st != L.ST_OK:
            return k
    return n_ticks
