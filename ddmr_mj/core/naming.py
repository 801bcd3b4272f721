"""The naming convention of a robot's MJCF (docs/robots.md): the names the code relies on.

Per driven wheel ``<w>``: body ``wheel_<w>``, hinge ``wheel_<w>_joint``, geom
``wheel_<w>_tyre`` (optional ``wheel_<w>_visual``), actuator ``motor_<w>``, sensor
``enc_<w>``. Looked up once per model by :class:`ddmr_mj.model.robot.RobotIndex`.
"""

import re

CHASSIS = "chassis"  # the body with the free joint ROOT
ROOT = "root"
POINT_A = "point_A"  # site: the paper's point A, the kinematic centre
IMU_SITE = "imu"  # site of the IMU sensors
GYRO, ACCEL = "imu_gyro", "imu_accel"
#: <numeric> holding the encoder resolution, counts per motor revolution.
ENCODER_NUMERIC = "encoder_counts_per_motor_rev"
#: A wheel joint, and its wheel's id ``<w>``.
WHEEL_JOINT = re.compile(r"^wheel_(\w+?)_joint$")


def robot_bodies(model) -> list[str]:
    """Names of the chassis and every body below it in a compiled model, in body order
    (what a mass or inertia perturbation scales, and what the robot's mass sums over)."""
    root = model.body(CHASSIS).id

    def below(b: int) -> bool:
        while b > 0:
            b = int(model.body_parentid[b])
            if b == root:
                return True
        return False

    return [model.body(b).name for b in range(model.nbody) if b == root or below(b)]
