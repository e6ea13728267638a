<!--
  COMAN humanoid, version spring_toe_short_feet, sagittal plane (coman-run). The robot only: assets/scene.xml adds the
  floor, the light and the sky, and is the file the code loads.

  Written from the Robotran model (coman_spring_toe_short_feet.mbs): the kinematic tree, anchors, masses, COMs and
  full inertia tensors of all 26 bodies, the degrees of freedom, the feet and the simulation settings. Units SI (m, kg, kg m^2,
  rad). Every body frame is world-aligned at q = 0; body pos = joint anchor in the parent frame.

  Naming: lower snake_case, the side (_r / _l) as the last word, the same names as the code (coman_run_env/layout.py
  JOINT_NAMES, body/actuators.py SEA_JOINTS). Joints: root_x, root_z, root_pitch; hip, knee, ankle, toe, shoulder,
  elbow (the sagittal hinges), waist (the waist pitch hinge), waist_yaw, shoulder_roll, shoulder_yaw (held hinges).
  Bodies: the planar segment they belong to (waist, torso, thigh, shank, foot, toe, upperarm, forearm); a Robotran
  sub-body that a roll/yaw/pitch joint adds to a segment carries that motion as a qualifier (thigh_roll_r,
  upperarm_yaw_r, ...). The Robotran name of each body is in the comment on its line. Geoms and sites: the part,
  then visual/collision for geoms, then the side.

  Degrees of freedom (21): root_x, root_z (slides, qpos = world position of the waist origin), root_pitch (+ = forward
  lean); 10 torque-controlled sagittal hinges (axis +y; hip + = extension, knee + = flexion, ankle + = plantar-flexion,
  shoulder + = arm backward, elbow + = forearm backward); waist (held at 0 by its SEA position loop, implemented in
  coman_run_env/body/actuators.py, not here); two passive toe hinges (spring/damper in class "toe"); the compliant
  held joints waist_yaw (SEA K_s 395 N m/rad), shoulder_roll_r/_l (K_s 120), shoulder_yaw_r/_l (K_s 8400), held by
  their SEA position loops (references 0, -0.09/+0.09, -0.14/+0.14 rad) and starting at 0 like all held joints.
  The torso yaw compliance matters: the anti-phase arm swing turns the torso about z, and welding it makes the
  shoulder torque references drift from the original's.
  The 7 other out-of-plane held joints (hip roll/yaw, ankle roll, waist roll; all K_s 8400, reference 0) are welded
  at 0; welded bodies are kept as jointless children (fused by the compiler, fusestatic). Physics(weld_held=True)
  welds the five held hinges at their references (used for steps > 0.25 ms).

  Stop ranges: the joint classes hip ... toe give each checked joint its stop range as `range` with
  limited="false". They are terminations (a joint outside its range ends the run, checked by the physics kernel,
  which reads them from this model), never limit forces.
  Geoms are visual only (contype = conaffinity = 0, no mass); the paper's foot contact is computed by
  coman_run_env/body/contact.py. The class "collision" boxes are the plates used only when contact="mujoco"
  (enabled at load). MuJoCo collisions and the constraint solver are disabled here (the paper contact needs neither;
  disabling the constraint stage roughly halves mj_step cost).
-->
<mujoco model="coman">
  <compiler angle="radian" inertiafromgeom="false" fusestatic="true" autolimits="true"/>
  <!-- The default (paper) profile's step and the MuJoCo integrator closest to its own: Physics sets opt.timestep and
       opt.integrator from the fidelity profile at load (paper: 62.5 us, its own RK4 with the mass matrix refreshed
       every 0.5 ms; fast: implicitfast at 1 ms), so these values serve a plain MuJoCo viewer. -->
  <option timestep="0.0000625" gravity="0 0 -9.81" integrator="RK4">
    <flag contact="disable" constraint="disable"/>
  </option>
  <size memory="1M"/>

  <default>
    <default class="coman">
      <joint axis="0 1 0"/>
      <geom contype="0" conaffinity="0"/>
      <site group="4" rgba="1 0 0 1" size="0.005"/>
      <default class="visual">
        <geom group="2" rgba="0.55 0.6 0.7 1"/>
      </default>
      <default class="collision">
        <geom group="3" rgba="1 0.2 0.2 0.3"/>
      </default>
      <!-- stop ranges [rad]: hip [-120, 70] deg, knee [-15, 120], ankle [-90, 90], toe [-45, 45], shoulder [-90, 90],
           elbow [-120, 45], waist [-60, 90] -->
      <default class="hip">
        <joint range="-2.0943951023931953 1.2217304763960306" limited="false"/>
      </default>
      <default class="knee">
        <joint range="-0.2617993877991494 2.0943951023931953" limited="false"/>
      </default>
      <default class="ankle">
        <joint range="-1.5707963267948966 1.5707963267948966" limited="false"/>
      </default>
      <default class="toe">
        <!-- passive toe spring 30 N m/rad, damper 1 N m s/rad, rest at 0 -->
        <joint range="-0.7853981633974483 0.7853981633974483" limited="false" stiffness="30" damping="1"
          springref="0"/>
      </default>
      <default class="shoulder">
        <joint range="-1.5707963267948966 1.5707963267948966" limited="false"/>
      </default>
      <default class="elbow">
        <joint range="-2.0943951023931953 0.7853981633974483" limited="false"/>
      </default>
      <default class="waist">
        <joint range="-1.0471975511965976 1.5707963267948966" limited="false"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="waist" pos="0 0 0" childclass="coman">  <!-- Waist -->
      <joint name="root_x" type="slide" axis="1 0 0"/>  <!-- FJ_T1: qpos = world x of the waist origin -->
      <joint name="root_z" type="slide" axis="0 0 1"/>  <!-- FJ_T3: qpos = world z of the waist origin (0.5268 at home) -->
      <joint name="root_pitch"/>  <!-- FJ_R2: + = forward lean -->
      <inertial pos="-0.026391145 -0.00058216364 0.052632312" mass="1.8008695" fullinertia="0.0051032982 0.006241636 0.0024517762 0 0.0016920543 1.7225949e-05"/>
      <geom class="visual" type="capsule" fromto="0 -0.09 0 0 0.09 0" size="0.04" rgba="0.3 0.3 0.35 1"/>
      <camera name="track" mode="trackcom" pos="0.3 -2.6 0.25" xyaxes="1 0 0 0 0 1"/>
      <body name="thigh_r" pos="0 -0.023 0">  <!-- RHipmot -->
        <joint name="hip_r" class="hip"/>  <!-- RHipSag, torque-controlled -->
        <inertial pos="-0.0003269678 -0.023587321 -0.00026496509" mass="0.89258227" fullinertia="0.00047672294 0.0005458038 0.0005126859 0 0 0"/>
        <geom class="visual" type="capsule" fromto="0 -0.0496 0 0 -0.0496 -0.2258" size="0.035"/>
        <body name="thigh_roll_r" pos="0 -0.0496 0">  <!-- RThighUpLeg; RHipLat (R1) welded at its hold angle 0 rad -->
          <inertial pos="0.0012591632 -0.016896372 -0.058903336" mass="1.0246101" fullinertia="0.0009165719 0.0010484958 0.00068637197 0 0 2.5492874e-05"/>
          <body name="thigh_yaw_r" pos="0 0 -0.1024">  <!-- RThighLowLeg; RHipYaw (R3) welded at its hold angle 0 rad -->
            <inertial pos="0.00098720058 0.00067037262 -0.075716843" mass="1.7001134" fullinertia="0.0038979546 0.0039360845 0.00090218711 1.7802399e-06 2.6403262e-05 4.522711e-05"/>
            <body name="shank_r" pos="0 0 -0.1234">  <!-- RLowLeg -->
              <joint name="knee_r" class="knee"/>  <!-- RKneeSag, torque-controlled -->
              <inertial pos="0.0024612666 -0.0053099614 -0.085989484" mass="1.4098179" fullinertia="0.0040604004 0.0040056528 0.0012414054 1.1227206e-05 1.2260973e-05 0.00051899176"/>
              <geom class="visual" type="capsule" fromto="0 0 0 0 0 -0.201" size="0.03"/>
              <body name="shank_roll_r" pos="0 0 -0.201">  <!-- RFootmot; RAnkLat (R1) welded at its hold angle 0 rad -->
                <inertial pos="0.00088067281 -0.00092224881 0.00023038476" mass="0.72992131" fullinertia="0.00032034425 0.00036584358 0.00036065156 7.6346303e-06 2.5430158e-07 0"/>
                <body name="foot_r" pos="0 0 0">  <!-- RFoot -->
                  <joint name="ankle_r" class="ankle"/>  <!-- RAnkSag, torque-controlled -->
                  <inertial pos="-0.0075 0 -0.09" mass="0.7346" fullinertia="0.00052037 0.00069943 0.0012 0 0 0"/>
                  <geom name="sole_collision_r" class="collision" type="box" pos="-0.0075 0 -0.09" size="0.0525 0.045 0.01"/>
                  <geom name="sole_visual_r" class="visual" type="box" pos="-0.0075 0 -0.09" size="0.0525 0.045 0.01" rgba="0.2 0.2 0.2 1"/>
                  <site name="sole_r" pos="0 0 -0.1"/>  <!-- Point_RFoot_F: sole sensor point under the ankle -->
                  <body name="toe_r" pos="0.045 0 -0.1">  <!-- RFoot_distal -->
                    <joint name="toe_r" class="toe"/>  <!-- RToe, passive -->
                    <inertial pos="0.0175 0 0.01" mass="0.2449" fullinertia="0.00017346 3.3161e-05 0.00019029 0 0 0"/>
                    <geom name="toe_collision_r" class="collision" type="box" pos="0.0175 0 0.01" size="0.0175 0.045 0.01"/>
                    <geom name="toe_visual_r" class="visual" type="box" pos="0.0175 0 0.01" size="0.0175 0.045 0.01" rgba="0.35 0.35 0.35 1"/>
                    <site name="toe_r" pos="0 0 0"/>  <!-- Point_RToe_F: toe sensor point = toe hinge -->
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="thigh_l" pos="0 0.023 0">  <!-- LHipmot -->
        <joint name="hip_l" class="hip"/>  <!-- LHipSag, torque-controlled -->
        <inertial pos="-0.0003269678 0.023587321 -0.00026496509" mass="0.89258227" fullinertia="0.00047672294 0.0005458038 0.0005126859 3.9936567e-06 0 3.3389575e-06"/>
        <geom class="visual" type="capsule" fromto="0 0.0496 0 0 0.0496 -0.2258" size="0.035"/>
        <body name="thigh_roll_l" pos="0 0.0496 0">  <!-- LThighUpLeg; LHipLat (R1) welded at its hold angle 0 rad -->
          <inertial pos="0.0012591632 0.016896372 -0.058903336" mass="1.0246101" fullinertia="0.0009165719 0.0010484958 0.00068637197 1.4449904e-06 0 0"/>
          <body name="thigh_yaw_l" pos="0 0 -0.1024">  <!-- LThighLowLeg; LHipYaw (R3) welded at its hold angle 0 rad -->
            <inertial pos="0.00098720058 -0.00067037262 -0.075716843" mass="1.7001134" fullinertia="0.0038979546 0.0039360845 0.00090218711 0 2.6403262e-05 0"/>
            <body name="shank_l" pos="0 0 -0.1234">  <!-- LLowLeg -->
              <joint name="knee_l" class="knee"/>  <!-- LKneeSag, torque-controlled -->
              <inertial pos="0.0024612666 0.0053099614 -0.085989484" mass="1.4098179" fullinertia="0.0040604004 0.0040056528 0.0012414054 0 1.2260973e-05 0"/>
              <geom class="visual" type="capsule" fromto="0 0 0 0 0 -0.201" size="0.03"/>
              <body name="shank_roll_l" pos="0 0 -0.201">  <!-- LFootmot; LAnkLat (R1) welded at its hold angle 0 rad -->
                <inertial pos="0.00088067281 0.00092224881 0.00023038476" mass="0.72992131" fullinertia="0.00032034425 0.00036584358 0.00036065156 0 2.5430158e-07 3.6889276e-06"/>
                <body name="foot_l" pos="0 0 0">  <!-- LFoot -->
                  <joint name="ankle_l" class="ankle"/>  <!-- LAnkSag, torque-controlled -->
                  <inertial pos="-0.0075 0 -0.09" mass="0.7346" fullinertia="0.00052037 0.00069943 0.0012 0 0 0"/>
                  <geom name="sole_collision_l" class="collision" type="box" pos="-0.0075 0 -0.09" size="0.0525 0.045 0.01"/>
                  <geom name="sole_visual_l" class="visual" type="box" pos="-0.0075 0 -0.09" size="0.0525 0.045 0.01" rgba="0.2 0.2 0.2 1"/>
                  <site name="sole_l" pos="0 0 -0.1"/>  <!-- Point_LFoot_F -->
                  <body name="toe_l" pos="0.045 0 -0.1">  <!-- LFoot_distal -->
                    <joint name="toe_l" class="toe"/>  <!-- LToe, passive -->
                    <inertial pos="0.0175 0 0.01" mass="0.2449" fullinertia="0.00017346 3.3161e-05 0.00019029 0 0 0"/>
                    <geom name="toe_collision_l" class="collision" type="box" pos="0.0175 0 0.01" size="0.0175 0.045 0.01"/>
                    <geom name="toe_visual_l" class="visual" type="box" pos="0.0175 0 0.01" size="0.0175 0.045 0.01" rgba="0.35 0.35 0.35 1"/>
                    <site name="toe_l" pos="0 0 0"/>  <!-- Point_LToe_f -->
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="waist_roll" pos="0.020281504 0 0.11912053">  <!-- DWL; WaistLat (R1) welded at its hold angle 0 rad -->
        <inertial pos="-0.0021273416 0.0033575235 -0.0010076896" mass="0.75398402" fullinertia="0.00034093348 0.00039581916 0.00037449753 0 0 1.443019e-06"/>
        <body name="torso_pitch" pos="0 0 0">  <!-- DWS -->
          <joint name="waist" class="waist"/>  <!-- WaistSag, position-held by its SEA loop -->
          <inertial pos="0.00042999707 -0.0097650317 0.033011157" mass="0.54588774" fullinertia="0.00097126578 0.00074686706 0.00062196235 0 1.1440119e-06 0"/>
          <body name="torso" pos="0 0 0.0475">  <!-- DWYTorso -->
            <joint name="waist_yaw" axis="0 0 1"/>  <!-- WaistYaw, position-held by its SEA loop (K_s 395.46) -->
            <inertial pos="-0.03585012 1.8286043e-05 0.117557148" mass="6.3617175" fullinertia="0.034089342 0.030117357 0.025296582 0 0 6.2443771e-06"/>
            <geom class="visual" type="box" pos="-0.02 0 0.12" size="0.06 0.1 0.115" rgba="0.75 0.75 0.8 1"/>
            <body name="upperarm_r" pos="-0.015 -0.0825 0.1554">  <!-- RShp -->
              <joint name="shoulder_r" class="shoulder"/>  <!-- RShSag, torque-controlled -->
              <inertial pos="0.0099500565 -0.038682024 0.00016446924" mass="0.56782202" fullinertia="0.00078337456 0.00063399921 0.001008054 0.00019035768 0 4.3840774e-06"/>
              <body name="upperarm_roll_r" pos="0 -0.071 0">  <!-- RShr -->
                <joint name="shoulder_roll_r" axis="1 0 0"/>  <!-- RShLat, SEA-held (K_s 120), reference -0.09 rad, starts at 0 -->
                <inertial pos="-0.0038936743 2.2022151e-06 -0.0048616005" mass="0.77683752" fullinertia="0.00045812904 0.00043089204 0.00034174855 0 9.2521185e-06 0"/>
                <body name="upperarm_yaw_r" pos="0 0 -0.0425">  <!-- RShy -->
                  <joint name="shoulder_yaw_r" axis="0 0 1"/>  <!-- RShYaw, SEA-held (K_s 8400), reference -0.14 rad, starts at 0 -->
                  <inertial pos="0.0022714213 -0.0071091517 -0.057455221" mass="1.0462304" fullinertia="0.0030934574 0.0029181573 0.00080830389 6.6702837e-05 0.00030222291 0"/>
                  <geom class="visual" type="capsule" fromto="0 0 0 0 0 -0.1375" size="0.025"/>
                  <body name="forearm_r" pos="0 0 -0.1375">  <!-- RElb -->
                    <joint name="elbow_r" class="elbow"/>  <!-- RElb, torque-controlled -->
                    <inertial pos="-0.00065553403 -0.00093464748 -0.00093101289" mass="0.63306933" fullinertia="0.00022599075 0.00027781302 0.00021878992 0 0 0"/>
                    <geom class="visual" type="capsule" fromto="0 0 0 0 0 -0.15" size="0.022"/>
                  </body>
                </body>
              </body>
            </body>
            <body name="upperarm_l" pos="-0.015 0.0825 0.1554">  <!-- LShp -->
              <joint name="shoulder_l" class="shoulder"/>  <!-- LShSag, torque-controlled -->
              <inertial pos="0.0099500565 0.038682024 0.00016446924" mass="0.56782202" fullinertia="0.00078337456 0.00063399921 0.001008054 0 0 0"/>
              <body name="upperarm_roll_l" pos="0 0.071 0">  <!-- LShr -->
                <joint name="shoulder_roll_l" axis="1 0 0"/>  <!-- LShLat, SEA-held (K_s 120), reference 0.09 rad, starts at 0 -->
                <inertial pos="-0.0038936743 -2.2022151e-06 -0.0048616005" mass="0.77683752" fullinertia="0.00045812904 0.00043089204 0.00034174855 2.4111086e-07 9.2521185e-06 4.721695e-07"/>
                <body name="upperarm_yaw_l" pos="0 0 -0.0425">  <!-- LShy -->
                  <joint name="shoulder_yaw_l" axis="0 0 1"/>  <!-- LShYaw, SEA-held (K_s 8400), reference 0.14 rad, starts at 0 -->
                  <inertial pos="0.0022714213 0.0071091517 -0.057455221" mass="1.0462304" fullinertia="0.0030934574 0.0029181573 0.00080830389 0 0.00030222291 0.00052663661"/>
                  <geom class="visual" type="capsule" fromto="0 0 0 0 0 -0.1375" size="0.025"/>
                  <body name="forearm_l" pos="0 0 -0.1375">  <!-- LElb -->
                    <joint name="elbow_l" class="elbow"/>  <!-- LElb, torque-controlled -->
                    <inertial pos="-0.00065553403 0.00093464748 -0.00093101289" mass="0.63306933" fullinertia="0.00022599075 0.00027781302 0.00021878992 2.637647e-07 0 2.0435288e-06"/>
                    <geom class="visual" type="capsule" fromto="0 0 0 0 0 -0.15" size="0.022"/>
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
    <!-- home pose: all joints 0, soles on the ground (waist 0.5268 m above the soles) -->
    <key name="home" qpos="0 0.5268 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
