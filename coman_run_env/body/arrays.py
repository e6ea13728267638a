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
from coman_run_env.layout import block

NQ_MAX = 24                         # largest model nq (= nv) the kernel arrays hold
N_FWD_MAX = 8                       # most C stages that compute qacc

# ---------------------------------------------------------------------------------------------- pi (int64)
INDICES = block("physics_indices", n_pi_robot=R.N_PI_ROBOT, n_fwd_max=N_FWD_MAX)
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
CONSTANTS = block("physics_constants", n_pc_robot=R.N_PC_ROBOT, n_cp=C.N_CP, n_ap=A.N_AP, nq_max=NQ_MAX)
_PC_ROBOT, PC_CONTACT, PC_ACT, PC_DT, PC_STIFF, PC_SPRINGREF, PC_DAMP = CONSTANTS.offsets()
N_PC = CONSTANTS.size
CONSTANTS.export(globals(), "PC_", "N_PC")

# ---------------------------------------------------------------------------------------------- ps (float64)
RK4_SCRATCH = block("physics_rk4_scratch", nq_max=NQ_MAX, n_act=A.N_ACT)
(RK_Q0, RK_V0, RK_SQ, RK_SV, RK_KV, RK_KA, RK_QM0, RK_QDM0, RK_SQM, RK_SQDM, RK_QM,
 RK_QDM) = RK4_SCRATCH.offsets()
N_RK = RK4_SCRATCH.size
RK4_SCRATCH.export(globals(), "RK_", "N_RK")

FROZEN = block("physics_rk4_frozen", nq_max=NQ_MAX)
FRZ_BASE, FRZ_F0, FRZ_RHS, FRZ_DACC = FROZEN.offsets()
N_FRZ = FROZEN.size
FROZEN.export(globals(), "FRZ_", "N_FRZ")

LAST_STAGE = block("physics_last_stage", nq_max=NQ_MAX, n_act=A.N_ACT)
LS_Q, LS_V, LS_QM, LS_QDM = LAST_STAGE.offsets()
N_LS = LAST_STAGE.size
LAST_STAGE.export(globals(), "LS_", "N_LS")

STATE = block("physics_state", n_cs=C.N_CS, n_as=A.N_AS, k_n=R.K_N, nq_max=NQ_MAX, n_rk=N_RK, n_frz=N_FRZ, n_ls=N_LS)
(PS_TIME, PS_NSTEP, PS_FZ_PEAK, PS_FZ_MEAN, PS_CONTACT, PS_ACT, PS_KIN, PS_BAK_Q, PS_BAK_V, PS_RK,
 PS_FRZ, PS_LS, PS_ROW_STEPS) = STATE.offsets()
N_PS = STATE.size
STATE.export(globals(), "PS_", "N_PS")
