"""A complementary filter, registered from outside the package as estimator "complementary".

    ddmr-mj run eight --plugin examples/complementary_filter.py --estimator complementary

Heading: the gyro's increment, blended with the encoders' (weight ALPHA on the gyro), so
that the gyro's low noise is kept and its bias is pulled back by the encoders. Position:
the encoders' distance along the mid-period heading. No covariance is kept (P = 0), so the
Monte Carlo reports its errors but no NEES.
"""

import numpy as np

from ddmr_mj.core.kinematics import wrap_angle
from ddmr_mj.estimation import ESTIMATORS

#: Weight of the gyro in the heading increment (the encoders get 1 - ALPHA).
ALPHA = 0.98


class ComplementaryFilter:
    """Pose from encoders and gyro: ``dtheta = ALPHA gyro Ts + (1 - ALPHA) dtheta_enc``."""

    def __init__(self, nav, pose0, ops):
        self.ts, self.half_track = nav.ts, nav.half_track  # period, calibrated L_eff
        self.pose = np.array(pose0, dtype=float)  # (n, 3)
        self.p_pose = np.zeros((len(self.pose), 3, 3))

    def step(self, dr, dl, gyro, accel_y, true_pose):
        x, y, th = self.pose.T
        dist = 0.5 * (np.asarray(dr) + dl)
        d_enc = (np.asarray(dr) - dl) / (2.0 * self.half_track)
        dth = ALPHA * (np.asarray(gyro) * self.ts) + (1.0 - ALPHA) * d_enc
        mid = th + 0.5 * dth
        self.pose = np.stack([x + dist * np.cos(mid), y + dist * np.sin(mid),
                              wrap_angle(th + dth)], axis=-1)
        return self.pose, self.p_pose


ESTIMATORS.register("complementary", ComplementaryFilter, batched=ComplementaryFilter,
                    description="encoders + gyro, complementary heading (an example)")
