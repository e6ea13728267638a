"""The physics steppers: one physics step of the joint state (q, q̇) and the 23 motor states (q_m, q̇_m).

* ``_step_rk4``: classical RK4 with the contact modes and anchors frozen within the step
  (docs/model.md#integration-and-the-physics-step). ``integrator="rk4"`` evaluates every stage with a MuJoCo forward
  evaluation (the accuracy reference at a given step); ``"rk4_frozen"`` (the paper default) re-evaluates the fast
  forces (contact, SEA, joint springs and dampers) at every stage while the mass matrix and the bias forces come from a
  forward evaluation every ``pi[PI_REFRESH]`` steps.
* ``_step_mj``: MuJoCo's own integrator through ``mj_step`` (``integrator="implicitfast"``, the fast profile), the
  forces from the step-start state, the motors by semi-implicit Euler.

Where the contact state machine runs (``pi[PI_LAST_STAGE]``, docs/model.md#the-originals-order-of-work-inside-one-step):
each RK4 step first runs it on one state, then evaluates all four stages with the modes frozen. With
``contact_state="accepted"`` that state is the accepted y_n; with ``"last_stage"`` (RK4 only) it is the stored last
stage state of the previous step (``ps[PS_LS:]``, the stage-4 evaluation point y_{n−1} + Δt·k₃; y_0 after a reset),
as the original does. (The rows are independent, so running the machine on y_n before the stages gives the same
numbers as updating each row inside the first stage's force evaluation; keeping the stage loop free of a state update
lets the compiler specialise it.) ``_step_mj`` updates it inside its one force evaluation. Each step also adds its
contact rows to the stiction diagnostics ``ps[PS_ROW_STEPS:]``.
"""

from __future__ import annotations

import mujoco
import numpy as np

from coman_run_env.body import actuators as A
from coman_run_env.body import arrays as K
from coman_run_env.body import contact as C
from coman_run_env.body import mjcapi
from coman_run_env.body import robot as R
from coman_run_env.compiled import kernel

_RK_C = (0.0, 0.5, 0.5, 1.0)                           # classical RK4 (stage s starts from y0 + c_s·Δt·k_{s−1})
_RK_B = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)


@kernel
def eval_forces(pc: np.ndarray, ps: np.ndarray, pi: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
                qfrc: np.ndarray, qm: np.ndarray, qdm: np.ndarray, update: bool, kin_done: bool) -> None:
    """Generalized contact + actuator forces at the state in (qpos, qvel, qm, qdm) into ``qfrc`` (overwritten);
    ``update`` runs the contact state machine at this state first (``step_mj``; the RK4 step runs it before its
    stages); ``kin_done``: ``ps[PS_KIN:]`` already holds both legs' kinematics at this state (the RK4 step's first
    stage with accepted states, whose state machine just computed them), so they are not computed again."""
    nq = pi[R.PI_NQ]
    for i in range(nq):
        qfrc[i] = 0.0
    if pi[K.PI_CONTACT] == K.CONTACT_PENALTY:
        cp = pc[K.PC_CONTACT:K.PC_CONTACT + C.N_CP]
        cs = ps[K.PS_CONTACT:K.PS_CONTACT + C.N_CS]
        for side in range(2):
            kin = ps[K.PS_KIN + side * R.K_N:K.PS_KIN + (side + 1) * R.K_N]
            if not kin_done:
                R.leg_kinematics(qpos, qvel, pi, pc, side, kin)
            C.leg_contact(qfrc, pi, pc, cp, cs, kin, side, update)
        if update:
            _count_rows(ps)
    A.actuator_forces(qfrc, pc[K.PC_ACT:K.PC_ACT + A.N_AP], ps[K.PS_ACT:K.PS_ACT + A.N_AS], pi, qpos, qvel, qm, qdm,
                      pi[K.PI_ACT] == K.ACT_IDEAL)


@kernel
def _count_rows(ps: np.ndarray) -> None:
    on, stuck = C.count_rows(ps[K.PS_CONTACT:K.PS_CONTACT + C.N_CS])
    ps[K.PS_ROW_STEPS] += on
    ps[K.PS_ROW_STEPS + 1] += stuck


@kernel
def contact_states_at(pc: np.ndarray, ps: np.ndarray, pi: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
    """The contact state machine of both legs at the state (qpos, qvel) (contact_state="last_stage": the stored last
    stage state); forces are evaluated elsewhere, with these modes frozen."""
    if pi[K.PI_CONTACT] != K.CONTACT_PENALTY:
        return
    cp = pc[K.PC_CONTACT:K.PC_CONTACT + C.N_CP]
    cs = ps[K.PS_CONTACT:K.PS_CONTACT + C.N_CS]
    for side in range(2):
        kin = ps[K.PS_KIN + side * R.K_N:K.PS_KIN + (side + 1) * R.K_N]
        R.leg_kinematics(qpos, qvel, pi, pc, side, kin)
        C.leg_contact_states(cp, cs, kin, side)
    _count_rows(ps)


@kernel
def store_stage_state(ps: np.ndarray, nq: int, qpos: np.ndarray, qvel: np.ndarray, qm: np.ndarray,
                      qdm: np.ndarray) -> None:
    """Keep (q, q̇, q_m, q̇_m) as the last stage state ``ps[PS_LS:]`` (LAST_STAGE)."""
    ls = ps[K.PS_LS:K.PS_LS + K.N_LS]
    for i in range(nq):
        ls[i] = qpos[i]
        ls[K.LS_V + i] = qvel[i]
    for a in range(A.N_ACT):
        ls[K.LS_QM + a] = qm[a]
        ls[K.LS_QDM + a] = qdm[a]


@kernel
def forward(pi: np.ndarray) -> None:
    """qacc for the state in mjData: ``mj_forward`` or its lean stage sequence (mjcapi.LEAN_FORWARD)."""
    for k in range(pi[K.PI_NFWD]):
        mjcapi.call_model_data(pi[K.PI_FWD + k], pi[K.PI_MODEL], pi[K.PI_DATA])


@kernel
def finite_forces(qfrc: np.ndarray, nq: int) -> bool:
    """All |generalized forces| below 1e9 (and not NaN)."""
    for i in range(nq):
        if not abs(qfrc[i]) < 1e9:
            return False
    return True


@kernel
def step_mj(pc: np.ndarray, ps: np.ndarray, pi: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
            qfrc: np.ndarray) -> bool:
    """One physics step through ``mj_step`` (MuJoCo's integrator); motors by semi-implicit Euler. False if the
    forces were not finite (nothing integrated)."""
    dt = pc[K.PC_DT]
    as_ = ps[K.PS_ACT:K.PS_ACT + A.N_AS]
    qm = as_[A.AS_QM:A.AS_QM + A.N_ACT]
    qdm = as_[A.AS_QDM:A.AS_QDM + A.N_ACT]
    eval_forces(pc, ps, pi, qpos, qvel, qfrc, qm, qdm, True, False)
    if not finite_forces(qfrc, pi[R.PI_NQ]):
        return False
    mjcapi.call_model_data(pi[K.PI_FN_STEP], pi[K.PI_MODEL], pi[K.PI_DATA])
    for a in range(A.N_ACT):
        qdm[a] += dt * as_[A.AS_MACC + a]
        qm[a] += dt * qdm[a]
    return True


@kernel
def _passive_force(pc: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, i: int) -> float:
    """Joint spring and damper force of dof ``i`` (MuJoCo's qfrc_passive for this model): −k·(q − q_ref) − c·q̇."""
    return -pc[K.PC_STIFF + i] * (qpos[i] - pc[K.PC_SPRINGREF + i]) - pc[K.PC_DAMP + i] * qvel[i]


@kernel
def _stage_acceleration(pc: np.ndarray, ps: np.ndarray, pi: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
                        qacc: np.ndarray, qfrc: np.ndarray, first: bool, refresh: bool) -> None:
    """q̈ of one stage into ``qacc`` from the forces in ``qfrc``: a forward evaluation (full RK4, or a refresh of
    'rk4_frozen' at the step's first stage), else q̈_r + M_r⁻¹·(f − f_r) with the frozen M_r and q̈_r."""
    nq = pi[R.PI_NQ]
    fr = ps[K.PS_FRZ:K.PS_FRZ + K.N_FRZ]
    if pi[K.PI_INTEG] != K.INTEG_RK4_FROZEN:
        forward(pi)
    elif first and refresh:
        forward(pi)                                 # q̈_r, and M factorised at this state for mj_solveM
        for i in range(nq):
            fr[K.FRZ_BASE + i] = qacc[i]
            fr[K.FRZ_F0 + i] = qfrc[i] + _passive_force(pc, qpos, qvel, i)
    else:
        rhs = fr[K.FRZ_RHS:K.FRZ_RHS + K.NQ_MAX]
        dacc = fr[K.FRZ_DACC:K.FRZ_DACC + K.NQ_MAX]
        for i in range(nq):
            rhs[i] = qfrc[i] + _passive_force(pc, qpos, qvel, i) - fr[K.FRZ_F0 + i]
        mjcapi.call_solve(pi[K.PI_FN_SOLVE], pi[K.PI_MODEL], pi[K.PI_DATA], dacc, rhs)
        for i in range(nq):
            qacc[i] = fr[K.FRZ_BASE + i] + dacc[i]


@kernel
def step_rk4(pc: np.ndarray, ps: np.ndarray, pi: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
             qacc: np.ndarray, qfrc: np.ndarray) -> bool:
    """One classical RK4 step over (q, q̇, q_m, q̇_m) with the contact modes frozen (module docstring); the stage-4
    evaluation point is kept as the last stage state. False if a stage's forces were not finite (state restored).

    With 'rk4_frozen' the stage acceleration is q̈_s = q̈_r + M_r⁻¹·(f_s − f_r), q̈_r = M_r⁻¹·(f_r − bias_r) from
    the last refresh (every ``pi[PI_REFRESH]`` steps): one ``mj_solveM`` per stage instead of a forward evaluation.
    """
    refresh = pi[K.PI_INTEG] != K.INTEG_RK4_FROZEN or int(ps[K.PS_NSTEP] + 0.5) % pi[K.PI_REFRESH] == 0
    last_stage = pi[K.PI_LAST_STAGE] != 0
    dt = pc[K.PC_DT]
    nq = pi[R.PI_NQ]
    rk = ps[K.PS_RK:K.PS_RK + K.N_RK]
    as_ = ps[K.PS_ACT:K.PS_ACT + A.N_AS]
    qm = as_[A.AS_QM:A.AS_QM + A.N_ACT]
    qdm = as_[A.AS_QDM:A.AS_QDM + A.N_ACT]
    sqm = rk[K.RK_QM:K.RK_QM + A.N_ACT]
    sqdm = rk[K.RK_QDM:K.RK_QDM + A.N_ACT]
    if last_stage:
        contact_states_at(pc, ps, pi, ps[K.PS_LS:K.PS_LS + K.NQ_MAX], ps[K.PS_LS + K.LS_V:K.PS_LS + K.LS_V + K.NQ_MAX])
    else:
        contact_states_at(pc, ps, pi, qpos, qvel)
    for i in range(nq):
        rk[K.RK_Q0 + i] = qpos[i]
        rk[K.RK_V0 + i] = qvel[i]
        rk[K.RK_SQ + i] = 0.0
        rk[K.RK_SV + i] = 0.0
    for a in range(A.N_ACT):
        rk[K.RK_QM0 + a] = qm[a]
        rk[K.RK_QDM0 + a] = qdm[a]
        rk[K.RK_SQM + a] = 0.0
        rk[K.RK_SQDM + a] = 0.0
        sqm[a] = qm[a]
        sqdm[a] = qdm[a]
    for s in range(4):
        c = _RK_C[s] * dt
        if s > 0:
            for i in range(nq):
                qpos[i] = rk[K.RK_Q0 + i] + c * rk[K.RK_KV + i]
                qvel[i] = rk[K.RK_V0 + i] + c * rk[K.RK_KA + i]
            for a in range(A.N_ACT):
                kqm = sqdm[a]                       # previous stage motor rate
                sqm[a] = rk[K.RK_QM0 + a] + c * kqm
                sqdm[a] = rk[K.RK_QDM0 + a] + c * as_[A.AS_MACC + a]
        eval_forces(pc, ps, pi, qpos, qvel, qfrc, sqm, sqdm, False, s == 0 and not last_stage)
        if not finite_forces(qfrc, nq):
            for i in range(nq):
                qpos[i] = rk[K.RK_Q0 + i]
                qvel[i] = rk[K.RK_V0 + i]
            return False
        _stage_acceleration(pc, ps, pi, qpos, qvel, qacc, qfrc, s == 0, refresh)
        b = _RK_B[s] * dt
        for i in range(nq):
            rk[K.RK_KV + i] = qvel[i]
            rk[K.RK_KA + i] = qacc[i]
            rk[K.RK_SQ + i] += b * qvel[i]
            rk[K.RK_SV + i] += b * qacc[i]
        for a in range(A.N_ACT):
            rk[K.RK_SQM + a] += b * sqdm[a]
            rk[K.RK_SQDM + a] += b * as_[A.AS_MACC + a]
    store_stage_state(ps, nq, qpos, qvel, sqm, sqdm)
    for i in range(nq):
        qpos[i] = rk[K.RK_Q0 + i] + rk[K.RK_SQ + i]
        qvel[i] = rk[K.RK_V0 + i] + rk[K.RK_SV + i]
    for a in range(A.N_ACT):
        qm[a] = rk[K.RK_QM0 + a] + rk[K.RK_SQM + a]
        qdm[a] = rk[K.RK_QDM0 + a] + rk[K.RK_SQDM + a]
    return True


def passive_table(model: mujoco.MjModel) -> np.ndarray:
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
    out = np.zeros(3 * K.NQ_MAX)
    for j in range(model.njnt):
        d, q = int(model.jnt_dofadr[j]), int(model.jnt_qposadr[j])
        if d != q:
            raise ValueError("integrator 'rk4_frozen' needs qpos and qvel indices to coincide")
        out[d] = model.jnt_stiffness[j]
        out[K.NQ_MAX + d] = model.qpos_spring[q]
        out[2 * K.NQ_MAX + d] = model.dof_damping[d]
    return out
