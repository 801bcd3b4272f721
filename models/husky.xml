<!--
  A Clearpath Husky A200-class four-wheel skid-steer, for ddmr_mj.

  Geometry and masses from Clearpath's published description, husky/husky 0.6.10
  (github.com/husky/husky, husky_description/urdf/husky.urdf.xacro and wheel.urdf.xacro):
  wheelbase 0.512 m, track 0.5708 m, wheel radius 0.1651 m, wheel width 0.1143 m, base
  0.9874 x 0.5709 x 0.2475 m, base mass 46.034 kg with Izz 2.0296 kg m^2, each wheel 2.637 kg
  with inertia (0.02467, 0.04411, 0.02467) kg m^2 about (x, axle, z).
  Its ROS driver (husky_control/config/control.yaml) ships wheel_separation_multiplier 1.875,
  the effective-track ratio chi that ddmr_mj identifies (compare the calibration file).

  Frame: x forward, y left, z up; the chassis body frame sits at the wheel axle height,
  centred between the four wheels (the paper's point A). Everything not cited above is
  "assumed:", with its reasoning.
-->
<mujoco model="husky">
  <!-- The HBE-RoboCar's solver settings (see hbe_robocar.xml for the reasoning). -->
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10"
          gravity="0 0 -9.81"/>
  <compiler angle="radian" autolimits="true"/>

  <custom>
    <!-- assumed: a 256-line quadrature encoder (1024 counts) on each motor shaft, which
         with the assumed gear gives 1024 x 79 / (2 pi 0.1651) = 78,000 counts per metre. -->
    <numeric name="encoder_counts_per_motor_rev" data="1024"/>
  </custom>

  <default>
    <default class="wheel_collision">
      <!-- One contact point per wheel (a sphere), as for the HBE-RoboCar; assumed friction
           0.9, an outdoor rubber tyre on a hard floor. -->
      <geom type="sphere" condim="3" friction="0.9 0.005 0.0001" solref="0.004 1"
            solimp="0.95 0.99 0.001" rgba="0.1 0.1 0.1 1" group="3"/>
    </default>
    <default class="wheel_visual">
      <geom type="cylinder" contype="0" conaffinity="0" rgba="0.15 0.15 0.15 1" group="1"
            euler="1.5707963267948966 0 0"/>
    </default>
    <default class="wheel_joint">
      <!-- assumed: 0.05 N m s of bearing and gearbox viscous friction at the wheel. -->
      <joint type="hinge" axis="0 1 0" damping="0.05"/>
    </default>
    <default class="drive">
      <!-- assumed motor: a 24 V brushed DC gearmotor (the Husky runs on a 24 V battery).
           gear 79: assumed, of the order of the planetary reductions fitted to robots of
             this class.
           motorconst 0.0334 V s/rad: chosen so that the no-load rim speed at 24 V is
             24 / (0.0334 x 79) x 0.1651 = 1.50 m/s, 1.5 times the driver's 1.0 m/s limit.
           resistance 1.6 Ohm: a stall torque at the wheel of 79 x 0.0334 x 24 / 1.6 =
             39.6 N m, twice the friction-limited 0.9 x 56.6 kg x 9.81 x 0.1651 / 4 = 20.6 N m.
           armature 5e-5 kg m^2: assumed rotor inertia, reflected to 0.31 kg m^2 at the wheel.
           ctrlrange -24 24 V. -->
      <dcmotor gear="79" resistance="1.6" motorconst="0.0334 0.0334" armature="5e-5"
               ctrlrange="-24 24"/>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.82 0.82" rgb2="0.7 0.7 0.7"
             width="512" height="512"/>
    <material name="floor_mat" texture="grid" texrepeat="8 8" texuniform="true"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="10 10 0.05" material="floor_mat" condim="3"
          friction="0.9 0.005 0.0001"/>
    <body name="chassis" pos="0 0 0.1651">
      <freejoint name="root"/>
      <!-- The published base inertia, diagonal part, at the chassis origin (assumed: the
           URDF's 8.5 cm lateral centre-of-mass offset and products of inertia dropped, so
           that the robot is symmetric and d = 0, as for the HBE-RoboCar). -->
      <inertial pos="0 0 0" mass="46.034" diaginertia="0.6022 1.7386 2.0296"/>
      <geom name="chassis_deck" type="box" size="0.4937 0.19 0.12375" pos="0 0 0.09"
            contype="0" conaffinity="0" rgba="0.95 0.75 0.1 1" group="1"/>
      <site name="imu" pos="0 0 0" size="0.02" rgba="1 0.2 0.2 1"/>
      <site name="point_A" pos="0 0 0" size="0.012" rgba="1 1 0 1"/>
      <body name="wheel_fl" pos="0.256 0.2854 0">
        <joint name="wheel_fl_joint" class="wheel_joint"/>
        <inertial pos="0 0 0" mass="2.637" diaginertia="0.02467 0.04411 0.02467"/>
        <geom name="wheel_fl_tyre" class="wheel_collision" size="0.1651"/>
        <geom name="wheel_fl_visual" class="wheel_visual" size="0.1651 0.05715"/>
      </body>
      <body name="wheel_fr" pos="0.256 -0.2854 0">
        <joint name="wheel_fr_joint" class="wheel_joint"/>
        <inertial pos="0 0 0" mass="2.637" diaginertia="0.02467 0.04411 0.02467"/>
        <geom name="wheel_fr_tyre" class="wheel_collision" size="0.1651"/>
        <geom name="wheel_fr_visual" class="wheel_visual" size="0.1651 0.05715"/>
      </body>
      <body name="wheel_rl" pos="-0.256 0.2854 0">
        <joint name="wheel_rl_joint" class="wheel_joint"/>
        <inertial pos="0 0 0" mass="2.637" diaginertia="0.02467 0.04411 0.02467"/>
        <geom name="wheel_rl_tyre" class="wheel_collision" size="0.1651"/>
        <geom name="wheel_rl_visual" class="wheel_visual" size="0.1651 0.05715"/>
      </body>
      <body name="wheel_rr" pos="-0.256 -0.2854 0">
        <joint name="wheel_rr_joint" class="wheel_joint"/>
        <inertial pos="0 0 0" mass="2.637" diaginertia="0.02467 0.04411 0.02467"/>
        <geom name="wheel_rr_tyre" class="wheel_collision" size="0.1651"/>
        <geom name="wheel_rr_visual" class="wheel_visual" size="0.1651 0.05715"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <dcmotor name="motor_fl" class="drive" joint="wheel_fl_joint"/>
    <dcmotor name="motor_fr" class="drive" joint="wheel_fr_joint"/>
    <dcmotor name="motor_rl" class="drive" joint="wheel_rl_joint"/>
    <dcmotor name="motor_rr" class="drive" joint="wheel_rr_joint"/>
  </actuator>

  <sensor>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
    <jointpos name="enc_fl" joint="wheel_fl_joint"/>
    <jointpos name="enc_fr" joint="wheel_fr_joint"/>
    <jointpos name="enc_rl" joint="wheel_rl_joint"/>
    <jointpos name="enc_rr" joint="wheel_rr_joint"/>
  </sensor>
</mujoco>
