"""Pure pursuit, registered from outside the package as high-level controller "pursuit".

    ddmr-mj run eight --plugin examples/pure_pursuit.py --controller pursuit

Steers point A towards the reference a fixed time LOOKAHEAD_S ahead: ``omega = 2 v
sin(alpha) / l`` (Coulter 1992), with ``alpha`` the bearing of that point from the
heading and ``l`` its distance; ``v`` is the reference's speed plus a proportional
correction of the error along the heading, so the robot keeps its place in time.
"""

import numpy as np

from ddmr_mj.control.controllers import HIGH_LEVEL
from ddmr_mj.core.kinematics import wrap_angle

LOOKAHEAD_S = 1.0  # s of reference ahead of the present instant
SPEED_GAIN = 1.0  # 1/s, on the along-heading error


class PurePursuit:
    """``(v, omega)`` towards the reference point LOOKAHEAD_S ahead."""

    def __init__(self, setup, config, n, ops):
        self.ref, self.u_d = setup.ref.pose, setup.u_d  # (n_hl + 1, 3), (n_hl, 2)
        self.ahead = round(LOOKAHEAD_S / setup.ts)
        self.scalar = not ops.batched

    def command(self, j, pose):
        x, y, th = (np.asarray(c, dtype=float) for c in pose)
        gx, gy = self.ref[min(j + self.ahead, len(self.ref) - 1), :2]
        rx, ry = self.ref[j, :2]
        v = self.u_d[j, 0] + SPEED_GAIN * ((rx - x) * np.cos(th) + (ry - y) * np.sin(th))
        alpha = wrap_angle(np.arctan2(gy - y, gx - x) - th)
        dist = np.maximum(np.hypot(gx - x, gy - y), 1e-3)
        w = 2.0 * v * np.sin(alpha) / dist
        return (float(v), float(w)) if self.scalar else (v, w)


HIGH_LEVEL.register("pursuit", PurePursuit, batched=PurePursuit,
                    description="pure pursuit of the reference 1 s ahead (an example)")
