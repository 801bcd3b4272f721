<!--
  A two-wheel differential-drive robot with a rear ball caster: the paper's "DDMR", shaped
  as a ROBOTIS TurtleBot3 Burger and written the way a published model is: its own names and
  velocity-servo actuators. ddmr_caster.robot.toml beside it maps the names to ddmr_mj's
  convention and replaces the servos with DC motors, through MjSpec; this file is not
  edited for ddmr_mj.

  Geometry and masses from ROBOTIS's published description (github.com/ROBOTIS-GIT/turtlebot3,
  turtlebot3_description/urdf/turtlebot3_burger.urdf): wheels at y = +-0.080 m, radius
  0.033 m, width 0.018 m, 0.0285 kg each with spin inertia 2.07e-5 kg m^2; base 0.826 kg
  with inertia (2.21e-3, 2.12e-3, 2.01e-3) kg m^2; caster at x = -0.081 m; base box
  0.140 x 0.140 x 0.143 m centred 0.032 m behind the axle.

  Frame: x forward, y left, z up; the base frame sits on the wheel axle, midway between the
  wheels (the differential drive's kinematic centre, the paper's point A).
-->
<mujoco model="ddmr_caster">
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10"
          gravity="0 0 -9.81"/>
  <compiler angle="radian" autolimits="true"/>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.82 0.82" rgb2="0.7 0.7 0.7"
             width="512" height="512"/>
    <material name="floor_mat" texture="grid" texrepeat="8 8" texuniform="true"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="5 5 0.05" material="floor_mat" condim="3"
          friction="0.9 0.005 0.0001"/>
    <body name="base_link" pos="0 0 0.033">
      <freejoint name="base_free"/>
      <!-- assumed: the centre of mass under the base box's centre, 0.032 m behind the axle
           (the URDF places its inertial at the link origin, which would leave the caster
           unloaded); height from the URDF. -->
      <inertial pos="-0.032 0 -0.023" mass="0.826" diaginertia="2.2124e-3 2.1194e-3 2.0064e-3"/>
      <geom name="base_box" type="box" size="0.07 0.07 0.0715" pos="-0.032 0 0.047"
            contype="0" conaffinity="0" rgba="0.25 0.25 0.3 1"/>
      <body name="wheel_left_link" pos="0 0.08 0">
        <joint name="wheel_left_joint" type="hinge" axis="0 1 0" damping="1e-4"/>
        <inertial pos="0 0 0" mass="0.0285" diaginertia="1.1176e-5 2.0713e-5 1.1192e-5"/>
        <!-- One contact point per wheel, as for the skid-steer robots; assumed friction 0.9. -->
        <geom name="wheel_left_tire" type="sphere" size="0.033" condim="3"
              friction="0.9 0.005 0.0001" solref="0.004 1" solimp="0.95 0.99 0.001"
              group="3"/>
        <geom name="wheel_left_disc" type="cylinder" size="0.033 0.009" contype="0"
              conaffinity="0" euler="1.5707963267948966 0 0" rgba="0.1 0.1 0.1 1"/>
      </body>
      <body name="wheel_right_link" pos="0 -0.08 0">
        <joint name="wheel_right_joint" type="hinge" axis="0 1 0" damping="1e-4"/>
        <inertial pos="0 0 0" mass="0.0285" diaginertia="1.1176e-5 2.0713e-5 1.1192e-5"/>
        <geom name="wheel_right_tire" type="sphere" size="0.033" condim="3"
              friction="0.9 0.005 0.0001" solref="0.004 1" solimp="0.95 0.99 0.001"
              group="3"/>
        <geom name="wheel_right_disc" type="cylinder" size="0.033 0.009" contype="0"
              conaffinity="0" euler="1.5707963267948966 0 0" rgba="0.1 0.1 0.1 1"/>
      </body>
      <body name="caster_back_link" pos="-0.081 0 -0.027">
        <inertial pos="0 0 0" mass="0.005" diaginertia="1e-7 1e-7 1e-7"/>
        <!-- assumed: a ball caster, frictionless (condim 1): it carries load and resists
             nothing in the plane. priority 1, so that its condim, not the floor's 3, is the
             contact's (MuJoCo takes the larger condim of two geoms of equal priority). -->
        <geom name="caster_ball" type="sphere" size="0.006" condim="1" priority="1"
              solref="0.004 1"
              solimp="0.95 0.99 0.001" rgba="0.6 0.6 0.6 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- As published: velocity servos (the Burger's Dynamixel XL430s). -->
    <velocity name="wheel_left_servo" joint="wheel_left_joint" kv="0.5" ctrlrange="-6.4 6.4"/>
    <velocity name="wheel_right_servo" joint="wheel_right_joint" kv="0.5"
              ctrlrange="-6.4 6.4"/>
  </actuator>
</mujoco>
