"""Flat-array layouts shared by the compiled simulation kernels.

Every hot-path component (physics, controller, metrics) exchanges data through flat ``float64`` arrays so that the
whole 1 ms tick can run inside one numba-compiled loop. This module is the single source of truth for those layouts:
the index constants below are plain ``int`` module constants, which numba treats as compile-time constants.

Conventions (COMAN_MODEL.md §1): angles in rad, rates in rad/s, positions in m, forces in N, torques in N·m.
Hip + = extension, knee + = flexion, ankle + = plantar-flexion, torso/waist pitch + = forward lean,
shoulder pitch + = arm backward, elbow + = forearm backward (the nominal −0.25 rad is a flexion).

Per-tick data flow inside ``Simulation.advance`` (all compiled)::

    physics_tick(..., cout[TAU_REF], torque_noise, sensors)   # advances 1 ms, refreshes ``sensors``
    controller_tick(..., sensors, v_ref, stim_noise, cout)     # writes torque references and diagnostics
    metrics_update(..., sensors, cout, v_cmd)                  # fitness accumulators
"""

from __future__ import annotations

# --- The 10 torque-controlled joints, in the order used by every joint-indexed array -------------------------------
JOINT_NAMES: tuple[str, ...] = (
    "hip_r", "knee_r", "ankle_r",
    "hip_l", "knee_l", "ankle_l",
    "shoulder_r", "elbow_r",
    "shoulder_l", "elbow_l",
)
N_JOINTS = 10
J_HIP_R, J_KNEE_R, J_ANKLE_R, J_HIP_L, J_KNEE_L, J_ANKLE_L, J_SH_R, J_ELB_R, J_SH_L, J_ELB_L = range(10)

# --- Sensors: what the controller (and the metrics) read each 1 ms tick ------------------------------------------
# All values are noise-free and taken from the true model state after the physics tick.
S_T = 0                 # simulation time [s]
S_Q = 1                 # 10 joint angles [rad], JOINT_NAMES order
S_DQ = 11               # 10 joint rates [rad/s]
S_TORSO_PITCH = 21      # world pitch of the torso body (DWYTorso) = waist pitch + WaistSag angle [rad], + forward lean
S_TORSO_RATE = 22       # its rate [rad/s]
S_WAIST_PITCH = 23      # floating-base (waist) pitch [rad], + forward lean
S_WAIST_RATE = 24       # [rad/s]
S_WAIST_X = 25          # waist origin (hip-axis level, between the hips) world x [m]
S_WAIST_Z = 26          # world z [m]
S_WAIST_VX = 27         # [m/s]
S_WAIST_VZ = 28         # [m/s]
S_WAISTSAG_Q = 29       # WaistSag joint angle [rad] (held at 0 by its SEA loop)
S_WAISTSAG_DQ = 30      # [rad/s]
S_F_SOLE_R = 31         # vertical ground force on the right sole plate [N], >= 0 (sum of its contact points)
S_F_TOE_R = 32          # right toe plate [N]
S_F_SOLE_L = 33
S_F_TOE_L = 34
S_Q_TOE_R = 35          # passive toe angles [rad], + = toe plate rotated down relative to the sole
S_Q_TOE_L = 36
S_SOLE_X_R = 37         # world x of the right sole point under the ankle (foot frame (0, 0, -0.1)) [m]
S_SOLE_Z_R = 38         # its world z [m]
S_SOLE_X_L = 39
S_SOLE_Z_L = 40
S_FX_SOLE_R = 41        # horizontal ground force on the right sole plate [N] (diagnostics)
S_FX_TOE_R = 42
S_FX_SOLE_L = 43
S_FX_TOE_L = 44
N_SENSORS = 45

# --- Muscles: the 24 sagittal muscles, MUSCLE_NAMES order ----------------------------------------------------------
LEG_MUSCLES: tuple[str, ...] = ("SOL", "TA", "GAS", "VAS", "HAM", "GLU", "HFL", "RF")
ARM_MUSCLES: tuple[str, ...] = ("SFL", "SET", "EFL", "EET")
MUSCLE_NAMES: tuple[str, ...] = (
    tuple(m + "_r" for m in LEG_MUSCLES) + tuple(m + "_l" for m in LEG_MUSCLES)
    + tuple(m + "_r" for m in ARM_MUSCLES) + tuple(m + "_l" for m in ARM_MUSCLES)
)
N_MUSCLES = 24
M_LEG_R = 0             # first right-leg muscle; leg muscle k of side s is at M_LEG_R + 8*s + k
M_LEG_L = 8
M_ARM_R = 16            # first right-arm muscle; arm muscle k of side s is at M_ARM_R + 4*s + k
M_ARM_L = 20
SOL, TA, GAS, VAS, HAM, GLU, HFL, RF = range(8)     # offsets inside a leg block
SFL, SET, EFL, EET = range(4)                       # offsets inside an arm block

# --- The 8 speed-modulated parameters (CONTROLLER.md §11), in this order everywhere ---------------------------------
SPEED_LAW_NAMES: tuple[str, ...] = ("tau", "k_HFL1", "k_HFL2", "k_HAM", "G_VAS", "G_GAS", "G_SOL", "G_ST")
N_LAWS = 8

# --- Controller outputs: written by controller_tick every tick -----------------------------------------------------
C_TAU_REF = 0                       # 10 torque references [N·m], JOINT_NAMES order (muscle torques + soft limits)
C_STIM = 10                         # 24 stimulations after clamping (and noise) [-]
C_ACT = 34                          # 24 activations [-]
C_LCE = 58                          # 24 contractile lengths [m]
C_VCE = 82                          # 24 contractile velocities [m/s], < 0 = shortening
C_FM = 106                          # 24 muscle (= series-element) forces F_m [N]
C_FCE = 130                         # 24 contractile-element forces [N] (energy only)
C_STANCE_R = 154                    # 1.0 if the controller's contact-based state machine says stance, else 0.0
C_STANCE_L = 155
C_STRIKE_R = 156                    # 1.0 on the tick a right strike is detected, else 0.0
C_STRIKE_L = 157
C_TAKEOFF_R = 158                   # 1.0 on the tick a right take-off is detected
C_TAKEOFF_L = 159
C_N_STRIKES = 160                   # strike counter n_s
C_FLIGHT = 161                      # 1.0 if both legs are in (controller) swing
C_SUPPORT_R = 162                   # support flag s_R
C_CPG_X = 163                       # 6 Matsuoka firing states x1..x6
C_PRED_ERR_MEAN = 169               # running mean of the strike-prediction error ē [s] (CONTROLLER.md §8.4)
C_PRED_ERR_COUNT = 170              # number of closed prediction events
C_TORSO_PITCH_EST = 171             # controller's (non-delayed) torso pitch estimate [rad]
C_V_REF_EFF = 172                   # target speed fed to the speed laws this tick [m/s] (v_c before the 6th strike)
C_LAWS = 173                        # 8 current speed-law values, SPEED_LAW_NAMES order
C_D_TILDE_R = 181                   # COM–foot distance d~ (CONTROLLER.md §3) [-]
C_D_TILDE_L = 182
C_CPG_PHASE_R = 183                 # CPG phase 1..4 of the right leg (CONTROLLER.md §8.5), 0 if none
C_CPG_PHASE_L = 184
N_COUT = 185

# --- Physics status codes returned by physics_tick ------------------------------------------------------------------
ST_OK = 0
ST_FELL_HEIGHT = 1      # waist-to-lowest-sole height <= 0.15 m (FITNESS.md §4.1)
ST_JOINT_LIMIT = 2      # a joint left its stop range (FITNESS.md §4.2)
ST_UNSTABLE = 3         # NaN/inf or absurd state (FITNESS.md §4.3)

# --- Initial-state fields (Table I, OPTIMIZED_PARAMS.md §5); ControllerParams carries them under these names ----------
INIT_FIELDS: tuple[str, ...] = (
    "vx_w", "z_w", "vz_w", "theta_w", "dtheta_w",
    "q_hip_r", "dq_hip_r", "q_knee_r", "dq_knee_r", "q_ankle_r", "dq_ankle_r",
    "q_hip_l", "dq_hip_l", "q_knee_l", "dq_knee_l", "q_ankle_l", "dq_ankle_l",
)
