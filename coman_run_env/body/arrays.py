"""The physics kernel's flat arrays: the int64 configuration ``pi``, the float64 constants ``pc`` and state ``ps``.

Each array is a :class:`~coman_run_env.layout.Block` whose offsets become the module constants ``PI_*``, ``PC_*``,
``PS_*`` (and ``RK_*``, ``FRZ_*``, ``LS_*`` for the segments inside ``ps``), compile-time constants for numba. The
robot, contact and actuator modules own their own segments (``robot.PI_*``/``PC_*``, ``contact.CP_*``/``CS_*``,
``actuators.AP_*``/``AS_*``); the blocks here place those segments and add what the integrators need.
"""

from __future__ import annotations

from coman_run_env.body import actuators as A
from coman_run_env.body import contact as C
from coman_run_env.body import robot as R
from coman_run_env.layout import Block, Field

NQ_MAX = 24                         # largest model nq (= nv) the kernel arrays hold
N_FWD_MAX = 8                       # most C stages that compute qacc

# ---------------------------------------------------------------------------------------------- pi (int64)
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
    Field("last_stage", 1, "-", "1: contact states, sensors, PI loop and stop checks on the last RK4 stage state "
                                "(contact_state='last_stage'); 0: on the accepted state"),
))
(_PI_ROBOT, PI_FN_STEP, PI_FN_FORWARD, PI_MODEL, PI_DATA, PI_NSUB, PI_INTEG, PI_CONTACT, PI_ACT, PI_SENSOR_ADDR,
 PI_NSENSOR, PI_NFWD, PI_FWD, PI_FN_SOLVE, PI_REFRESH, PI_LAST_STAGE) = INDICES.offsets()
N_PI = INDICES.size
INDICES.export(globals(), "PI_", "N_PI")

INTEG_MJSTEP = 0
INTEG_RK4 = 1
INTEG_RK4_FROZEN = 4
CONTACT_NONE = 0
CONTACT_PENALTY = 1
CONTACT_MUJOCO = 2
ACT_SEA = 0
ACT_IDEAL = 1

# ---------------------------------------------------------------------------------------------- pc (float64)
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

# ---------------------------------------------------------------------------------------------- ps (float64)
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

LAST_STAGE = Block("the last RK4 stage's evaluation point (relative to PS_LS)", (
    Field("q", NQ_MAX, "rad or m", "positions y_{n−1} + Δt·k₃ (q part); y_0 after a reset"),
    Field("v", NQ_MAX, "rad/s or m/s", "velocities of that point"),
    Field("qm", A.N_ACT, "rad", "motor positions of that point"),
    Field("qdm", A.N_ACT, "rad/s", "motor rates of that point"),
))
LS_Q, LS_V, LS_QM, LS_QDM = LAST_STAGE.offsets()
N_LS = LAST_STAGE.size
LAST_STAGE.export(globals(), "LS_", "N_LS")

STATE = Block("physics state ps", (
    Field("time", 1, "s", "simulation time"),
    Field("nstep", 1, "-", "physics steps done"),
    Field("fz_peak", 4, "N", "peak plate normal force since reset, per step (diagnostics)"),
    Field("fz_mean", 4, "N", "plate normal force averaged over the last tick's steps"),
    Field("contact", C.N_CS, "phys.", "contact state (body.contact CS_*)"),
    Field("act", A.N_AS, "phys.", "actuator state (body.actuators)"),
    Field("kin", 2 * R.K_N, "phys.", "foot kinematics, 2 legs × body.robot.K_N"),
    Field("bak_q", NQ_MAX, "phys.", "positions at the step's start (restored if the step ends non-finite)"),
    Field("bak_v", NQ_MAX, "phys.", "velocities at the step's start"),
    Field("rk", N_RK, "phys.", "RK4 scratch (RK4_SCRATCH)"),
    Field("frz", N_FRZ, "phys.", "'rk4_frozen' state (FROZEN)"),
    Field("ls", N_LS, "phys.", "the last stage state (LAST_STAGE)"),
    Field("row_steps", 2, "-", "contact-row physics steps since reset: on the ground, in stiction (diagnostics)"),
))
(PS_TIME, PS_NSTEP, PS_FZ_PEAK, PS_FZ_MEAN, PS_CONTACT, PS_ACT, PS_KIN, PS_BAK_Q, PS_BAK_V, PS_RK,
 PS_FRZ, PS_LS, PS_ROW_STEPS) = STATE.offsets()
N_PS = STATE.size
STATE.export(globals(), "PS_", "N_PS")
