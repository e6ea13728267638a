<!--
  The COMAN running scene: the robot (coman.xml) on flat ground at z = 0, a directional light, a sky and the
  offscreen buffer the environment renders into. The robot's tracking camera "track" (trackcom) lives in coman.xml.
  The floor is visual only (contype = conaffinity = 0): the paper's foot contact is computed by
  coman_run_env/body/contact.py; contact="mujoco" turns the floor and the collision plates on at load.
-->
<mujoco model="coman scene">
  <include file="coman.xml"/>

  <visual>
    <global offwidth="640" offheight="480" azimuth="90" elevation="-10"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
  </visual>

  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="64" height="384"/>
    <texture name="groundplane" type="2d" builtin="checker" mark="edge" rgb1="0.25 0.3 0.35" rgb2="0.35 0.4 0.45"
      markrgb="0.8 0.8 0.8" width="256" height="256"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="8 8" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 -1 3" dir="0 0.3 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="groundplane" contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>
