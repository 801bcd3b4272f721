<!--
  HBE-RoboCar (Hanback Electronics), four-wheel skid-steer, as ground truth for ddmr_mj.

  Frame: x forward, y left, z up. The chassis body frame sits at the chassis centre of mass,
  which is also the paper's point A (the kinematic centre of the equivalent differential
  drive; for a symmetric skid-steer this is the centroid of the wheel contacts), so d = 0.

  No public specification gives the HBE-RoboCar's mass, wheel radius or motor data. Every
  number below that is not cited is marked "assumed:" with the reasoning. The README's
  assumptions table repeats them. Nominal parameters are read from the compiled model by
  ddmr_mj.robot.NominalParameters; do not copy them into Python.
-->
<mujoco model="hbe_robocar">
  <!-- timestep 1 ms: the fastest mechanical time constant (wheel + reflected rotor inertia
       against back-EMF damping) is about 50 ms, and contact transients need >= 10 steps. -->
  <!-- implicitfast: implicit in the velocity-dependent forces (back-EMF damping), cheap.
       cone elliptic, impratio 10: skid-steer turning keeps the tyres sliding sideways; the
       pyramidal cone's anisotropic friction made the side rim speeds chatter by +-1.4 mm/s
       in a turn, the elliptic cone with hard friction (impratio > 1, MuJoCo XML reference,
       option/impratio) by +-0.5 mm/s, at the same cost per step (7 us). -->
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10"
          gravity="0 0 -9.81"/>

  <compiler angle="radian" autolimits="true"/>

  <custom>
    <!-- The one published HBE-RoboCar number: 650 encoder counts per motor revolution
         (its public example code); ddmr_mj.robot reads it from here. -->
    <numeric name="encoder_counts_per_motor_rev" data="650"/>
  </custom>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <default>
    <default class="wheel_collision">
      <!-- A sphere gives one contact point per wheel, as the paper assumes (section II-B).
           condim 3: sliding friction only; skid-steer turning is resisted by lateral
           sliding of the wheels, not by torsional friction at a point contact. -->
      <!-- assumed: friction 0.9, rubber tyre on a laboratory floor (0.6 to 1.0 is typical). -->
      <geom type="sphere" condim="3" friction="0.9 0.005 0.0001" solref="0.004 1"
            solimp="0.95 0.99 0.001" rgba="0.1 0.1 0.1 1" group="3"/>
    </default>
    <default class="wheel_visual">
      <geom type="cylinder" contype="0" conaffinity="0" rgba="0.15 0.15 0.15 1" group="1"
            euler="1.5707963267948966 0 0"/>
    </default>
    <default class="wheel_joint">
      <!-- assumed: 1e-4 N m s of bearing viscous friction at the wheel; small against the
           back-EMF damping N^2 K^2 / R = 1.6e-2 N m s. -->
      <joint type="hinge" axis="0 1 0" damping="1e-4"/>
    </default>
    <default class="drive">
      <!-- assumed motor: a 12 V brushed DC gearmotor of the class fitted to small
           educational robots (Pololu/ Faulhaber-like 12 V micro gearmotor).
           gear 30: assumed; HBE-RoboCar example code gives 650 encoder counts per motor
             revolution, and the gear ratio is needed to turn that into counts per wheel
             revolution (650 x 30 = 19500).
           resistance 7.5 Ohm, motorconst Kt = Ke = 0.0116 V s/rad: assumed; gives a
             no-load output speed at 12 V of 12 / (0.0116 x 30) = 34.5 rad/s (329 rpm), i.e.
             1.12 m/s at the wheel rim, eight times the paper's 0.14 m/s, and a stall torque
             at the wheel of 30 x 0.0116 x 12 / 7.5 = 0.56 N m.
           armature 1e-6 kg m^2: assumed rotor inertia, reflected by gear^2 to 9e-4 kg m^2 at
             the wheel (see the brief: skid-steer needs it to settle).
           inductance: not modelled; L/R of such motors is about 0.5 ms, well below the
             mechanical time constant.
           ctrlrange -12 12 V: the paper's voltage limit (section V, Fig. 8). -->
      <dcmotor gear="30" resistance="7.5" motorconst="0.0116 0.0116" armature="1e-6"
               ctrlrange="-12 12"/>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.82 0.82" rgb2="0.7 0.7 0.7"
             width="512" height="512"/>
    <material name="floor_mat" texture="grid" texrepeat="8 8" texuniform="true"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="5 5 0.05" material="floor_mat" condim="3"
          friction="0.9 0.005 0.0001"/>

    <!-- Chassis origin height = wheel radius (0.0325) + axle drop (0, axles at the body origin
         height), so the wheels touch the floor at rest. ddmr_mj.robot keeps this true when
         it perturbs the wheel radius. -->
    <body name="chassis" pos="0 0 0.0325">
      <freejoint name="root"/>
      <!-- assumed: chassis mass 1.2 kg (aluminium deck, board, 4 motors, 8 x AA pack; small
           educational robots of this size weigh 1 to 2 kg). Inertia of a 0.20 x 0.13 x 0.06 m
           solid box of that mass: Ixx = m(b^2+c^2)/12, etc. -->
      <inertial pos="0 0 0" mass="1.2" diaginertia="0.002050 0.004360 0.005690"/>
      <!-- assumed size: 0.20 x 0.13 x 0.06 m deck, from photographs of the HBE-RoboCar. -->
      <geom name="chassis_deck" type="box" size="0.10 0.065 0.03" pos="0 0 0.035"
            contype="0" conaffinity="0" rgba="0.2 0.45 0.8 1" group="1"/>
      <site name="imu" pos="0 0 0" size="0.01" rgba="1 0.2 0.2 1"/>
      <site name="point_A" pos="0 0 0" size="0.006" rgba="1 1 0 1"/>

      <!-- assumed geometry: wheelbase 0.135 m (axles at x = +-0.0675), track 0.17 m between
           wheel mid-planes (2L, L = 0.085), wheel radius 0.0325 m (65 mm hobby wheel),
           width 0.026 m. Each wheel: assumed 0.05 kg, solid disc inertia. -->
      <body name="wheel_fl" pos="0.0675 0.085 0">
        <joint name="wheel_fl_joint" class="wheel_joint"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="1.6e-5 2.64e-5 1.6e-5"/>
        <geom name="wheel_fl_tyre" class="wheel_collision" size="0.0325"/>
        <geom name="wheel_fl_visual" class="wheel_visual" size="0.0325 0.013"/>
      </body>
      <body name="wheel_fr" pos="0.0675 -0.085 0">
        <joint name="wheel_fr_joint" class="wheel_joint"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="1.6e-5 2.64e-5 1.6e-5"/>
        <geom name="wheel_fr_tyre" class="wheel_collision" size="0.0325"/>
        <geom name="wheel_fr_visual" class="wheel_visual" size="0.0325 0.013"/>
      </body>
      <body name="wheel_rl" pos="-0.0675 0.085 0">
        <joint name="wheel_rl_joint" class="wheel_joint"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="1.6e-5 2.64e-5 1.6e-5"/>
        <geom name="wheel_rl_tyre" class="wheel_collision" size="0.0325"/>
        <geom name="wheel_rl_visual" class="wheel_visual" size="0.0325 0.013"/>
      </body>
      <body name="wheel_rr" pos="-0.0675 -0.085 0">
        <joint name="wheel_rr_joint" class="wheel_joint"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="1.6e-5 2.64e-5 1.6e-5"/>
        <geom name="wheel_rr_tyre" class="wheel_collision" size="0.0325"/>
        <geom name="wheel_rr_visual" class="wheel_visual" size="0.0325 0.013"/>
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
    <!-- Ideal MuJoCo sensors; ddmr_mj.sensors adds quantisation, noise and bias. -->
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
    <jointpos name="enc_fl" joint="wheel_fl_joint"/>
    <jointpos name="enc_fr" joint="wheel_fr_joint"/>
    <jointpos name="enc_rl" joint="wheel_rl_joint"/>
    <jointpos name="enc_rr" joint="wheel_rr_joint"/>
  </sensor>
</mujoco>
