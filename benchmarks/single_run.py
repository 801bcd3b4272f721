"""Speed of one closed-loop run against bare MuJoCo physics, measured in the same process.

    python benchmarks/single_run.py [--duration 120] [--reps 5]

Times the closed-loop eight (EKF feedback, 120 simulated seconds) with recording off, and
with the .rrd recording on (written to a temporary directory), against a bare loop over
the same model and the same number of physics steps: ``mj_step(model, data, nstep=10)``
per low-level period, as the closed loop calls it, with constant voltages (right side
3 V, left 1 V: the robot turns on sliding contacts, as on the eight). Prints the median of
``--reps`` repetitions of each, both numbers of each ratio, and exits 0.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from ddmr_mj import recording
from ddmr_mj.robot import load_model
from ddmr_mj.simulation import LOW_LEVEL_PERIOD, RunConfig, initial_qpos, run
from ddmr_mj.trajectories import eight

BARE_VOLTS = np.array([1.0, 3.0, 1.0, 3.0])  # fl, fr, rl, rr


def bare(duration: float) -> float:
    model = load_model()
    data = mujoco.MjData(model)
    from ddmr_mj.robot import RobotIndex

    data.qpos[:] = initial_qpos(model.qpos0[None], RobotIndex.from_model(model),
                                np.zeros((1, 3)))[0]
    mujoco.mj_forward(model, data)
    data.ctrl[:] = BARE_VOLTS
    per = round(LOW_LEVEL_PERIOD / model.opt.timestep)
    n = round(duration / LOW_LEVEL_PERIOD)
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(model, data, nstep=per)
    return time.perf_counter() - t0


def closed(duration: float, record: bool) -> float:
    cfg = RunConfig(estimator="ekf", duration=duration)
    t0 = time.perf_counter()
    res = run(eight(), cfg)
    if record:
        with tempfile.TemporaryDirectory() as d:
            path = Path(d) / "bench.rrd"
            res.scenario = "eight"
            out = recording.Output(path)
            recording.Recorder(out.rec, res.model, res.setup.params,
                               recording.metadata_for(res)).send(
                res.trace, 0, len(res.trace.t_hl) - 1)
            out.close()
    return time.perf_counter() - t0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=120.0)
    p.add_argument("--reps", type=int, default=5)
    args = p.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, "
          f"{__import__('os').cpu_count()} CPUs, Python {platform.python_version()}, "
          f"MuJoCo {mujoco.__version__}")
    closed(5.0, False)  # warm-up: imports, caches
    t_bare = statistics.median(bare(args.duration) for _ in range(args.reps))
    t_off = statistics.median(closed(args.duration, False) for _ in range(args.reps))
    t_on = statistics.median(closed(args.duration, True) for _ in range(args.reps))
    steps = round(args.duration / load_model().opt.timestep)
    print(f"{steps} physics steps ({args.duration:g} s simulated), median of {args.reps}")
    print(f"bare mj_step loop      {t_bare:8.3f} s  ({1e6 * t_bare / steps:.2f} us/step)")
    print(f"closed loop, no rrd    {t_off:8.3f} s  ratio {t_off / t_bare:5.2f}  (target 1.5)")
    print(f"closed loop, with rrd  {t_on:8.3f} s  ratio {t_on / t_bare:5.2f}  (target 1.8)")


if __name__ == "__main__":
    main()
