<!--
Dodge Ball scene: floor, a lateral lane bounded by two end walls, a small
differential-drive robot (two driven wheels between a front and a rear caster,
so that it behaves alike driving left and right) whose camera faces
the launch area, and a visual-only launcher post.

Units: metres, kilograms, seconds. World frame: +x is the robot's right when it
looks at the launch area, +y points from the robot to the launch area, +z is up.
The robot drives along x (its heading); the balls are added in code by
robopain.sim.dodgeball, which also sets the lane width, the launcher position,
the friction values and the offscreen buffer size.
-->
<mujoco model="dodgeball">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast"/>

  <!-- Fixed extent: the camera clipping planes scale with it (znear = 0.005 * 4 m). -->
  <statistic extent="4" center="0 1.5 0.5"/>

  <visual>
    <map znear="0.005" zfar="30"/>
    <!-- Fast offscreen rendering on llvmpipe: no shadows, no multisampling, and an
         offscreen buffer no larger than the largest image rendered (set in code). -->
    <quality shadowsize="0" offsamples="0"/>
    <global offwidth="64" offheight="64"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="64" height="64"
             rgb1="0.55 0.57 0.6" rgb2="0.42 0.44 0.47"/>
    <material name="floor" texture="grid" texrepeat="32 32" reflectance="0"/>
    <material name="chassis" rgba="0.15 0.45 0.2 1"/>
    <material name="wheel" rgba="0.08 0.08 0.08 1"/>
    <material name="wall" rgba="0.6 0.5 0.35 1"/>
    <material name="launcher" rgba="0.3 0.3 0.35 1"/>
    <material name="sky" rgba="0.55 0.7 0.9 1" specular="0"/>
  </asset>

  <default>
    <geom solref="0.01 1" solimp="0.9 0.95 0.001"/>
    <default class="wheel">
      <!-- Collision shape: a sphere of the wheel's radius centred on the axle (one
           contact point with the floor, cheaper than a cylinder); the cylinder of
           class wheel_visual is what the cameras see. -->
      <geom type="sphere" size="0.035" material="wheel" mass="0.06" condim="3" group="3" solref="0.02 1"/>
      <joint type="hinge" axis="0 1 0" damping="0.0005" armature="0.0002"/>
      <default class="wheel_visual">
        <geom type="cylinder" size="0.035 0.012" euler="90 0 0" contype="0" conaffinity="0" mass="0" group="1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <light name="sun" directional="true" pos="0 0 5" dir="0.2 0.3 -1" diffuse="0.6 0.6 0.6" castshadow="false"/>
    <!-- A plane's third size is its rendering grid spacing: keep it coarse (a 0.1 m
         grid made the 64x64 camera render 2-3x slower on llvmpipe). -->
    <geom name="floor" type="plane" size="16 16 4" material="floor" friction="0.8 0.005 0.0001"/>
    <!-- Sky-coloured backdrop walls all around (a skybox costs ~2x the render time), so a
         robot turned by a hit still sees sky, not the black clear colour. -->
    <geom name="backdrop_front" type="box" size="40 0.05 30" pos="0 16 0" material="sky"
          contype="0" conaffinity="0" mass="0"/>
    <geom name="backdrop_back" type="box" size="40 0.05 30" pos="0 -16 0" material="sky"
          contype="0" conaffinity="0" mass="0"/>
    <geom name="backdrop_right" type="box" size="0.05 40 30" pos="16 0 0" material="sky"
          contype="0" conaffinity="0" mass="0"/>
    <geom name="backdrop_left" type="box" size="0.05 40 30" pos="-16 0 0" material="sky"
          contype="0" conaffinity="0" mass="0"/>

    <!-- Lane end walls; their x position is set from lane_half_width in code. -->
    <geom name="wall_right" type="box" pos="1.55 0 0.06" size="0.05 0.4 0.06" material="wall"/>
    <geom name="wall_left" type="box" pos="-1.55 0 0.06" size="0.05 0.4 0.06" material="wall"/>

    <!-- Visual-only launcher post; moved to the launch point in code. -->
    <geom name="launcher" type="cylinder" pos="0 4 0.3" size="0.08 0.3" material="launcher"
          contype="0" conaffinity="0" mass="0"/>

    <!-- Third-person view for videos: behind and above the robot, looking at the field. -->
    <camera name="overview" pos="0 -2.6 1.4" zaxis="0 -1 0.33" fovy="60"/>

    <!-- The robot: heading +x, camera looking +y. The body origin is at the wheel axle
         height so that the wheels (radius 0.035) and the casters touch the floor. -->
    <body name="robot" pos="0 0 0.035">
      <freejoint name="robot_root"/>
      <geom name="chassis" type="box" pos="0 0 0.01" size="0.1 0.06 0.02" material="chassis" mass="0.8"/>
      <geom name="camera_mount" type="box" pos="0.0 0.045 0.045" size="0.02 0.015 0.015" material="wheel" mass="0.01"/>
      <!-- Casters: frictionless, 1 mm above the floor and softly sprung (overdamped
           solref), so the wheels carry the weight and the casters only stop pitching. -->
      <geom name="caster_front" type="sphere" pos="0.08 0 -0.019" size="0.015" solref="0.05 2" rgba="0.7 0.7 0.7 1"
            mass="0.03" condim="1"/>
      <geom name="caster_rear" type="sphere" pos="-0.08 0 -0.019" size="0.015" solref="0.05 2" rgba="0.7 0.7 0.7 1"
            mass="0.03" condim="1"/>
      <!-- Looks along +y, tilted 15 degrees up so the balls' arcs stay in view. -->
      <camera name="robot_camera" pos="0.0 0.061 0.05" xyaxes="1 0 0 0 -0.2588 0.9659" fovy="80"/>
      <body name="wheel_left" pos="0 0.075 0">
        <joint name="wheel_left" class="wheel"/>
        <geom name="wheel_left" class="wheel"/>
        <geom name="wheel_left_visual" class="wheel_visual"/>
      </body>
      <body name="wheel_right" pos="0 -0.075 0">
        <joint name="wheel_right" class="wheel"/>
        <geom name="wheel_right" class="wheel"/>
        <geom name="wheel_right_visual" class="wheel_visual"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Wheel speed servos (rad/s targets); limited torque makes the wheels slip on
         hard accelerations. -->
    <velocity name="wheel_left" joint="wheel_left" kv="0.02" forcerange="-0.12 0.12"/>
    <velocity name="wheel_right" joint="wheel_right" kv="0.02" forcerange="-0.12 0.12"/>
  </actuator>
</mujoco>
