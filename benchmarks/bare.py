"""The bare-physics baselines shared by the benchmarks: constant voltages, no controller.

``TURN_VOLTS`` drive the nominal robot round a circle at 0.134 m/s and 0.246 rad/s: the
eight's cruise speed (0.14 m/s) and its RMS yaw rate (0.35 rad/s peak / sqrt 2). The tyres
then slide sideways as they do on the eight, and MuJoCo's Newton solver needs about four
iterations a step for that, as on the eight. ``ROLL_VOLTS`` roll the robot straight, where
one iteration a step suffices; it is timed for reference only, since the eight never rolls
straight for long.
"""

from __future__ import annotations

import contextlib
import time

import numpy as np

#: Wheel voltages in WHEELS order (fl, fr, rl, rr): left -0.3 V, right 3.2 V.
TURN_VOLTS = np.array([-0.3, 3.2, -0.3, 3.2])
#: 2 V on every wheel: straight rolling at 0.25 m/s.
ROLL_VOLTS = np.array([2.0, 2.0, 2.0, 2.0])


def planar_speeds(qvel: np.ndarray, dofadr: int) -> tuple[float, float]:
    """(speed, yaw rate) of the chassis from one robot's qvel (to show what bare did)."""
    return float(np.hypot(qvel[dofadr], qvel[dofadr + 1])), float(qvel[dofadr + 5])


@contextlib.contextmanager
def timed_steps(plant_class):
    """Within the block, time every ``plant_class.step`` call; yields a list whose one item
    is the seconds spent in them so far (the closed loop's own physics)."""
    spent = [0.0]
    step = plant_class.step

    def timed(self, nstep):
        t0 = time.perf_counter()
        step(self, nstep)
        spent[0] += time.perf_counter() - t0

    plant_class.step = timed
    try:
        yield spent
    finally:
        plant_class.step = step
