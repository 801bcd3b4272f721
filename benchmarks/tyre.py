"""The physics cost of the explicit tyre (the ``ddmr_mj.tyre`` plugin) against MuJoCo's
own tyre contact, as a ratio measured in one run.

    python benchmarks/tyre.py [--reps 5] [--duration 45]

For each plant (``hbe_robocar_contact``, MuJoCo's contact; ``hbe_robocar``, the explicit
tyre) the closed loop drives the eight once (EKF, perturbed seed 0), and a bare
``mj_step`` replays the very voltages and disturbance torques it applied from the same
start (benchmarks/replay.py; the replay ends at the loop's final pose, bit for bit:
checked). Prints the median microseconds per physics step of each replay over ``--reps``
and their ratio, and exits 0. The tyre needs no contact solve for its four spheres, so it
is expected to cost less, not more.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics

import mujoco
import numpy as np
from replay import replay_single

from ddmr_mj.control.trajectories import eight
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.plant import profiler_off
from ddmr_mj.sim.simulation import run


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--duration", type=float, default=None,
                   help="simulated seconds (default: the whole eight)")
    args = p.parse_args()
    cost = {}
    for model in ("hbe_robocar_contact", "hbe_robocar"):
        res = run(eight(), RunConfig(estimator="ekf", perturb=True, seed=0, model=model,
                                     duration=args.duration))
        steps = len(res.trace.voltage[0]) * res.setup.per_ll
        walls = []
        for _ in range(args.reps):
            wall, qpos = replay_single(res)
            walls.append(wall)
        assert np.array_equal(qpos, res.trace.qpos[0, -1]), f"{model}: the replay is not the loop"
        cost[model] = statistics.median(walls) / steps
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"MuJoCo {mujoco.__version__}; medians of {args.reps}; the eight, EKF, seed 0")
    for model, c in cost.items():
        print(f"  {model:<17} replay {1e6 * c:.2f} us/step")
    ratio = cost['hbe_robocar'] / cost['hbe_robocar_contact']
    print(f"  explicit tyre / MuJoCo contact: {ratio:.2f}")
    return 0


if __name__ == "__main__":
    with profiler_off():  # bare MuJoCo as the loop runs it: no timers (plant.py)
        raise SystemExit(main())
