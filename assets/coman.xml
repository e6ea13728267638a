<!--
  COMAN humanoid, version spring_toe_short_feet, sagittal plane (coman-run).

  Written from the reference pack: COMAN_MODEL.md §2 (tree, anchors, masses, COMs, full inertia tensors of all 26
  bodies, verbatim from raw/coman_spring_toe_short_feet.mbs), §4 (degrees of freedom), §7.1 (feet), §9/§10 (settings).
  Units SI (m, kg, kg m^2, rad). Every body frame is world-aligned at q = 0; body pos = joint anchor in the parent frame.

  Degrees of freedom (21): root_x, root_z (slides, qpos = world position of the waist origin), root_pitch (+ = forward
  lean); 10 torque-controlled sagittal hinges (axis +y; hip + = extension, knee + = flexion, ankle + = plantar-flexion,
  shoulder + = arm backward, elbow + = forearm backward); WaistSag (held at 0 by its SEA position loop, implemented in
  coman_run_env/body/actuators.py, not here); two passive toe hinges (spring/damper below); the compliant held joints
  WaistYaw (SEA K_s 395 N m/rad), RShLat/LShLat (K_s 120), RShYaw/LShYaw (K_s 8400), held by their SEA position loops
  (references 0, -0.09/+0.09, -0.14/+0.14 rad) and starting at 0 like all held joints (OPTIMIZED_PARAMS.md §5).
  The torso yaw compliance matters: the anti-phase arm swing turns the torso about z, and welding it makes the
  shoulder torque references drift from the original's (REFERENCE_RESULTS.md §4: -1.34 vs -1.21 N m at 20 ms).
  The 7 other out-of-plane held joints (hip roll/yaw, ankle roll, waist roll; all K_s 8400, reference 0) are welded
  at 0; welded bodies are kept as jointless children (fused by the compiler, fusestatic). Physics(weld_held=True)
  welds the five hinges above at their references (used for steps > 0.25 ms).
  No joint limits: the stop ranges of COMAN_MODEL.md §5/§6 are terminations, checked by the physics kernel.
  Geoms are visual only (contype = conaffinity = 0, no mass); the paper's foot contact is computed by
  coman_run_env/body/contact.py. The *_col boxes are the plates used only when contact="mujoco" (enabled at load).
  MuJoCo collisions and the constraint solver are disabled here (the paper contact needs neither; disabling the
  constraint stage roughly halves mj_step cost).
-->
<mujoco model="coman_spring_toe_short_feet">
  <compiler angle="radian" inertiafromgeom="false" fusestatic="true" autolimits="true"/>
  <option timestep="0.000125" gravity="0 0 -9.81" integrator="Euler">
    <flag contact="disable" constraint="disable"/>
  </option>
  <size memory="1M"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.25 0.3 0.35" rgb2="0.35 0.4 0.45" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
  </asset>
  <default>
    <geom contype="0" conaffinity="0" group="1" rgba="0.55 0.6 0.7 1"/>
    <default class="vis">
      <geom contype="0" conaffinity="0" group="1"/>
    </default>
    <default class="col">
      <geom contype="0" conaffinity="0" group="3" rgba="1 0.2 0.2 0.3"/>
    </default>
    <site group="4" rgba="1 0 0 1"/>
  </default>
  <worldbody>
    <light name="sun" pos="0 -1 3" dir="0 0.3 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="0" conaffinity="0" group="0"/>
    <body name="Waist" pos="0 0 0">
      <joint name="root_x" type="slide" axis="1 0 0"/>  <!-- FJ_T1: qpos = world x of the waist origin -->
      <joint name="root_z" type="slide" axis="0 0 1"/>  <!-- FJ_T3: qpos = world z of the waist origin (0.5268 at home) -->
      <joint name="root_pitch" axis="0 1 0"/>  <!-- FJ_R2: + = forward lean -->
      <inertial pos="-0.026391145 -0.00058216364 0.052632312" mass="1.8008695" fullinertia="0.0051032982 0.006241636 0.0024517762 0 0.0016920543 1.7225949e-05"/>
      <geom class="vis" type="capsule" fromto="0 -0.09 0 0 0.09 0" size="0.04" rgba="0.3 0.3 0.35 1"/>
      <camera name="track" mode="trackcom" pos="0.3 -2.6 0.25" xyaxes="1 0 0 0 0 1"/>
      <body name="RHipmot" pos="0 -0.023 0">
        <joint name="RHipSag" axis="0 1 0"/>  <!-- torque-controlled; stop range [-120, 70] deg (termination, not a limit) -->
        <inertial pos="-0.0003269678 -0.023587321 -0.00026496509" mass="0.89258227" fullinertia="0.00047672294 0.0005458038 0.0005126859 0 0 0"/>
        <geom class="vis" type="capsule" fromto="0 -0.0496 0 0 -0.0496 -0.2258" size="0.035"/>
        <body name="RThighUpLeg" pos="0 -0.0496 0">
          <!-- RHipLat (R1) welded at its hold angle 0 rad -->
          <inertial pos="0.0012591632 -0.016896372 -0.058903336" mass="1.0246101" fullinertia="0.0009165719 0.0010484958 0.00068637197 0 0 2.5492874e-05"/>
          <body name="RThighLowLeg" pos="0 0 -0.1024">
            <!-- RHipYaw (R3) welded at its hold angle 0 rad -->
            <inertial pos="0.00098720058 0.00067037262 -0.075716843" mass="1.7001134" fullinertia="0.0038979546 0.0039360845 0.00090218711 1.7802399e-06 2.6403262e-05 4.522711e-05"/>
            <body name="RLowLeg" pos="0 0 -0.1234">
              <joint name="RKneeSag" axis="0 1 0"/>  <!-- torque-controlled; stop range [-15, 120] deg (termination, not a limit) -->
              <inertial pos="0.0024612666 -0.0053099614 -0.085989484" mass="1.4098179" fullinertia="0.0040604004 0.0040056528 0.0012414054 1.1227206e-05 1.2260973e-05 0.00051899176"/>
              <geom class="vis" type="capsule" fromto="0 0 0 0 0 -0.201" size="0.03"/>
              <body name="RFootmot" pos="0 0 -0.201">
                <!-- RAnkLat (R1) welded at its hold angle 0 rad -->
                <inertial pos="0.00088067281 -0.00092224881 0.00023038476" mass="0.72992131" fullinertia="0.00032034425 0.00036584358 0.00036065156 7.6346303e-06 2.5430158e-07 0"/>
                <body name="RFoot" pos="0 0 0">
                  <joint name="RAnkSag" axis="0 1 0"/>  <!-- torque-controlled; stop range [-90, 90] deg (termination, not a limit) -->
                  <inertial pos="-0.0075 0 -0.09" mass="0.7346" fullinertia="0.00052037 0.00069943 0.0012 0 0 0"/>
                  <geom name="sole_r_col" class="col" type="box" pos="-0.0075 0 -0.09" size="0.0525 0.045 0.01"/>
                  <geom name="sole_r_vis" class="vis" type="box" pos="-0.0075 0 -0.09" size="0.0525 0.045 0.01" rgba="0.2 0.2 0.2 1"/>
                  <site name="sole_r" pos="0 0 -0.1" size="0.005"/>  <!-- Point_RFoot_F: sole sensor point under the ankle -->
                  <body name="RFoot_distal" pos="0.045 0 -0.1">
                    <joint name="RToe" axis="0 1 0" stiffness="30" damping="1" springref="0"/>  <!-- passive toe spring 30 Nm/rad, 1 Nms/rad (§7.1); stop range +-45 deg -->
                    <inertial pos="0.0175 0 0.01" mass="0.2449" fullinertia="0.00017346 3.3161e-05 0.00019029 0 0 0"/>
                    <geom name="toe_r_col" class="col" type="box" pos="0.0175 0 0.01" size="0.0175 0.045 0.01"/>
                    <geom name="toe_r_vis" class="vis" type="box" pos="0.0175 0 0.01" size="0.0175 0.045 0.01" rgba="0.35 0.35 0.35 1"/>
                    <site name="toe_r" pos="0 0 0" size="0.005"/>  <!-- Point_RToe_F: toe sensor point = toe hinge -->
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="LHipmot" pos="0 0.023 0">
        <joint name="LHipSag" axis="0 1 0"/>  <!-- torque-controlled; stop range [-120, 70] deg (termination, not a limit) -->
        <inertial pos="-0.0003269678 0.023587321 -0.00026496509" mass="0.89258227" fullinertia="0.00047672294 0.0005458038 0.0005126859 3.9936567e-06 0 3.3389575e-06"/>
        <geom class="vis" type="capsule" fromto="0 0.0496 0 0 0.0496 -0.2258" size="0.035"/>
        <body name="LThighUpLeg" pos="0 0.0496 0">
          <!-- LHipLat (R1) welded at its hold angle 0 rad -->
          <inertial pos="0.0012591632 0.016896372 -0.058903336" mass="1.0246101" fullinertia="0.0009165719 0.0010484958 0.00068637197 1.4449904e-06 0 0"/>
          <body name="LThighLowLeg" pos="0 0 -0.1024">
            <!-- LHipYaw (R3) welded at its hold angle 0 rad -->
            <inertial pos="0.00098720058 -0.00067037262 -0.075716843" mass="1.7001134" fullinertia="0.0038979546 0.0039360845 0.00090218711 0 2.6403262e-05 0"/>
            <body name="LLowLeg" pos="0 0 -0.1234">
              <joint name="LKneeSag" axis="0 1 0"/>  <!-- torque-controlled; stop range [-15, 120] deg (termination, not a limit) -->
              <inertial pos="0.0024612666 0.0053099614 -0.085989484" mass="1.4098179" fullinertia="0.0040604004 0.0040056528 0.0012414054 0 1.2260973e-05 0"/>
              <geom class="vis" type="capsule" fromto="0 0 0 0 0 -0.201" size="0.03"/>
              <body name="LFootmot" pos="0 0 -0.201">
                <!-- LAnkLat (R1) welded at its hold angle 0 rad -->
                <inertial pos="0.00088067281 0.00092224881 0.00023038476" mass="0.72992131" fullinertia="0.00032034425 0.00036584358 0.00036065156 0 2.5430158e-07 3.6889276e-06"/>
                <body name="LFoot" pos="0 0 0">
                  <joint name="LAnkSag" axis="0 1 0"/>  <!-- torque-controlled; stop range [-90, 90] deg (termination, not a limit) -->
                  <inertial pos="-0.0075 0 -0.09" mass="0.7346" fullinertia="0.00052037 0.00069943 0.0012 0 0 0"/>
                  <geom name="sole_l_col" class="col" type="box" pos="-0.0075 0 -0.09" size="0.0525 0.045 0.01"/>
                  <geom name="sole_l_vis" class="vis" type="box" pos="-0.0075 0 -0.09" size="0.0525 0.045 0.01" rgba="0.2 0.2 0.2 1"/>
                  <site name="sole_l" pos="0 0 -0.1" size="0.005"/>  <!-- Point_LFoot_F -->
                  <body name="LFoot_distal" pos="0.045 0 -0.1">
                    <joint name="LToe" axis="0 1 0" stiffness="30" damping="1" springref="0"/>  <!-- passive toe spring 30 Nm/rad, 1 Nms/rad (§7.1); stop range +-45 deg -->
                    <inertial pos="0.0175 0 0.01" mass="0.2449" fullinertia="0.00017346 3.3161e-05 0.00019029 0 0 0"/>
                    <geom name="toe_l_col" class="col" type="box" pos="0.0175 0 0.01" size="0.0175 0.045 0.01"/>
                    <geom name="toe_l_vis" class="vis" type="box" pos="0.0175 0 0.01" size="0.0175 0.045 0.01" rgba="0.35 0.35 0.35 1"/>
                    <site name="toe_l" pos="0 0 0" size="0.005"/>  <!-- Point_LToe_f -->
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="DWL" pos="0.020281504 0 0.11912053">
        <!-- WaistLat (R1) welded at its hold angle 0 rad -->
        <inertial pos="-0.0021273416 0.0033575235 -0.0010076896" mass="0.75398402" fullinertia="0.00034093348 0.00039581916 0.00037449753 0 0 1.443019e-06"/>
        <body name="DWS" pos="0 0 0">
          <joint name="WaistSag" axis="0 1 0"/>  <!-- position-held by its SEA loop (COMAN_MODEL.md §5); stop range [-60, 90] deg -->
          <inertial pos="0.00042999707 -0.0097650317 0.033011157" mass="0.54588774" fullinertia="0.00097126578 0.00074686706 0.00062196235 0 1.1440119e-06 0"/>
          <body name="DWYTorso" pos="0 0 0.0475">
            <joint name="WaistYaw" axis="0 0 1"/>  <!-- position-held by its SEA loop (K_s 395.46), stop range [-90, 90] deg -->
            <inertial pos="-0.03585012 1.8286043e-05 0.117557148" mass="6.3617175" fullinertia="0.034089342 0.030117357 0.025296582 0 0 6.2443771e-06"/>
            <geom class="vis" type="box" pos="-0.02 0 0.12" size="0.06 0.1 0.115" rgba="0.75 0.75 0.8 1"/>
            <body name="RShp" pos="-0.015 -0.0825 0.1554">
              <joint name="RShSag" axis="0 1 0"/>  <!-- torque-controlled; stop range [-90, 90] deg (termination, not a limit) -->
              <inertial pos="0.0099500565 -0.038682024 0.00016446924" mass="0.56782202" fullinertia="0.00078337456 0.00063399921 0.001008054 0.00019035768 0 4.3840774e-06"/>
              <body name="RShr" pos="0 -0.071 0">
                <joint name="RShLat" axis="1 0 0"/>  <!-- position-held by its SEA loop (K_s 120), reference -0.09 rad, starts at 0 -->
                <inertial pos="-0.0038936743 2.2022151e-06 -0.0048616005" mass="0.77683752" fullinertia="0.00045812904 0.00043089204 0.00034174855 0 9.2521185e-06 0"/>
                <body name="RShy" pos="0 0 -0.0425">
                  <joint name="RShYaw" axis="0 0 1"/>  <!-- position-held by its SEA loop (K_s 8400), reference -0.14 rad, starts at 0 -->
                  <inertial pos="0.0022714213 -0.0071091517 -0.057455221" mass="1.0462304" fullinertia="0.0030934574 0.0029181573 0.00080830389 6.6702837e-05 0.00030222291 0"/>
                  <geom class="vis" type="capsule" fromto="0 0 0 0 0 -0.1375" size="0.025"/>
                  <body name="RElb" pos="0 0 -0.1375">
                    <joint name="RElb" axis="0 1 0"/>  <!-- torque-controlled; stop range [-120, 45] deg (termination, not a limit) -->
                    <inertial pos="-0.00065553403 -0.00093464748 -0.00093101289" mass="0.63306933" fullinertia="0.00022599075 0.00027781302 0.00021878992 0 0 0"/>
                    <geom class="vis" type="capsule" fromto="0 0 0 0 0 -0.15" size="0.022"/>
                  </body>
                </body>
              </body>
            </body>
            <body name="LShp" pos="-0.015 0.0825 0.1554">
              <joint name="LShSag" axis="0 1 0"/>  <!-- torque-controlled; stop range [-90, 90] deg (termination, not a limit) -->
              <inertial pos="0.0099500565 0.038682024 0.00016446924" mass="0.56782202" fullinertia="0.00078337456 0.00063399921 0.001008054 0 0 0"/>
              <body name="LShr" pos="0 0.071 0">
                <joint name="LShLat" axis="1 0 0"/>  <!-- position-held by its SEA loop (K_s 120), reference 0.09 rad, starts at 0 -->
                <inertial pos="-0.0038936743 -2.2022151e-06 -0.0048616005" mass="0.77683752" fullinertia="0.00045812904 0.00043089204 0.00034174855 2.4111086e-07 9.2521185e-06 4.721695e-07"/>
                <body name="LShy" pos="0 0 -0.0425">
                  <joint name="LShYaw" axis="0 0 1"/>  <!-- position-held by its SEA loop (K_s 8400), reference 0.14 rad, starts at 0 -->
                  <inertial pos="0.0022714213 0.0071091517 -0.057455221" mass="1.0462304" fullinertia="0.0030934574 0.0029181573 0.00080830389 0 0.00030222291 0.00052663661"/>
                  <geom class="vis" type="capsule" fromto="0 0 0 0 0 -0.1375" size="0.025"/>
                  <body name="LElb" pos="0 0 -0.1375">
                    <joint name="LElb" axis="0 1 0"/>  <!-- torque-controlled; stop range [-120, 45] deg (termination, not a limit) -->
                    <inertial pos="-0.00065553403 0.00093464748 -0.00093101289" mass="0.63306933" fullinertia="0.00022599075 0.00027781302 0.00021878992 2.637647e-07 0 2.0435288e-06"/>
                    <geom class="vis" type="capsule" fromto="0 0 0 0 0 -0.15" size="0.022"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

  </worldbody>
  <keyframe>
    <!-- home pose: all joints 0, soles on the ground (COMAN_MODEL.md §2: waist 0.5268 m above the soles) -->
    <key name="home" qpos="0 0.5268 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
