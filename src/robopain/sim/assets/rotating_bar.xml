<!--
Rotating Bar scene (thesis 1.5, fig. 1.2): the fixed parts only. The arms, the bar
and the targets are added in code by robopain.sim.rotating_bar_scene from the
environment's parameters (link lengths, bar size and height, number of arms).

Units: metres, kilograms, seconds. World frame: the (first) arm's base is at the
origin, +x points from the arm into its workspace (where the bar turns), +z is up.
-->
<mujoco model="rotating_bar">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast"/>

  <statistic extent="2" center="0.4 0 0.3"/>

  <visual>
    <map znear="0.01" zfar="20"/>
    <!-- Fast offscreen rendering on llvmpipe: no shadows, no multisampling, and an
         offscreen buffer no larger than the largest image rendered (set in code).
         Coarse capsule/sphere tessellation (12 slices, 6 stacks): the default 28 x 16
         made the 64x64 camera render 3x slower. -->
    <quality shadowsize="0" offsamples="0" numslices="12" numstacks="6"/>
    <global offwidth="64" offheight="64"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="64" height="64"
             rgb1="0.55 0.57 0.6" rgb2="0.42 0.44 0.47"/>
    <material name="floor" texture="grid" texrepeat="8 8" reflectance="0"/>
    <material name="pedestal" rgba="0.3 0.3 0.35 1"/>
    <material name="arm" rgba="0.15 0.45 0.2 1"/>
    <material name="joint" rgba="0.08 0.08 0.08 1"/>
    <material name="hand" rgba="0.95 0.85 0.1 1"/>
    <material name="bar" rgba="0.9 0.1 0.1 1"/>
    <material name="post" rgba="0.6 0.5 0.35 1"/>
    <material name="target" rgba="0.1 0.3 0.95 0.8"/>
    <material name="sky" rgba="0.55 0.7 0.9 1" specular="0"/>
  </asset>

  <default>
    <geom solref="0.01 1" solimp="0.9 0.95 0.001"/>
    <default class="visual">
      <geom contype="0" conaffinity="0" mass="0" group="1"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" directional="true" pos="0 0 5" dir="0.2 0.3 -1" diffuse="0.6 0.6 0.6" castshadow="false"/>
    <!-- A plane's third size is its rendering grid spacing: keep it coarse. -->
    <geom name="floor" type="plane" size="4 4 1" material="floor"/>
    <!-- Sky-coloured backdrop walls (cheaper to render than a skybox). -->
    <geom name="backdrop_front" class="visual" type="box" size="10 0.05 8" pos="0 4 0" material="sky"/>
    <geom name="backdrop_back" class="visual" type="box" size="10 0.05 8" pos="0 -4 0" material="sky"/>
    <geom name="backdrop_right" class="visual" type="box" size="0.05 10 8" pos="4 0 0" material="sky"/>
    <geom name="backdrop_left" class="visual" type="box" size="0.05 10 8" pos="-4 0 0" material="sky"/>

    <!-- The observation camera: above and behind the arm's base, looking over it into
         the workspace (the bar's sweep, the targets and the whole arm are in view). -->
    <camera name="workspace" pos="-0.45 0 1.2" xyaxes="0 -1 0 0.74 0 0.67" fovy="65"/>
    <!-- Third-person view for videos, from the side. -->
    <camera name="overview" pos="0.4 -2.0 1.0" xyaxes="1 0 0 0 0.42 0.91" fovy="55"/>
  </worldbody>
</mujoco>
