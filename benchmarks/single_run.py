"""Speed of one closed-loop run against bare MuJoCo physics, measured in the same process.

    python benchmarks/single_run.py [--duration 120] [--reps 5]

Times the closed-loop eight (EKF feedback, 120 simulated seconds of a three-lap eight, so
the robot drives the whole time) with recording off, and with the .rrd recording on
(written to a temporary directory), against a bare loop over the same model and the same
number of physics steps: ``mj_step(model, data, nstep=10)`` per low-level period, as the
closed loop calls it, with constant voltages (``bare.TURN_VOLTS``: the robot circles at
the eight's speed and RMS yaw rate, its tyres sliding as on the eight). Prints the median
of ``--reps`` repetitions of each, both numbers of each ratio, and exits 0. The bare loop
rolling straight is printed for reference.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
from bare import ROLL_VOLTS, TURN_VOLTS, planar_speeds, timed_steps

from ddmr_mj.control.trajectories import eight
from ddmr_mj.model.robot import RobotIndex, load_model
from ddmr_mj.outputs import recording
from ddmr_mj.sim import plant
from ddmr_mj.sim.config import LOW_LEVEL_PERIOD, RunConfig
from ddmr_mj.sim.plant import initial_qpos, profiler_off
from ddmr_mj.sim.simulation import run

LAP = eight().duration  # one lap of the eight, s


def bare(duration: float, volts: np.ndarray) -> tuple[float, tuple[float, float]]:
    model = load_model()
    data = mujoco.MjData(model)
    idx = RobotIndex.from_model(model)
    data.qpos[:] = initial_qpos(model.qpos0[None], idx, np.zeros((1, 3)))[0]
    mujoco.mj_forward(model, data)
    data.ctrl[:] = volts
    per = round(LOW_LEVEL_PERIOD / model.opt.timestep)
    n = round(duration / LOW_LEVEL_PERIOD)
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(model, data, nstep=per)
    return time.perf_counter() - t0, planar_speeds(data.qvel, idx.root_dofadr)


def closed(duration: float, record: bool) -> float:
    t0 = time.perf_counter()
    traj = eight(laps=max(1, math.ceil(duration / LAP)))
    res = run(traj, RunConfig(estimator="ekf", duration=duration))
    if record:
        with tempfile.TemporaryDirectory() as d:
            res.scenario = "eight"
            out = recording.Output(Path(d) / "bench.rrd")
            recording.Recorder(out.rec, res.model, res.setup.params,
                               recording.metadata_for(res)).send(
                res.trace, 0, len(res.trace.t_hl) - 1)
            out.close()
    return time.perf_counter() - t0


def physics_share(duration: float) -> tuple[float, float]:
    """(total, time inside mj_step) of one closed-loop run, timing the plant's steps."""
    with timed_steps(plant.SinglePlant) as spent:
        total = closed(duration, False)
    return total, spent[0]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=120.0)
    p.add_argument("--reps", type=int, default=5)
    args = p.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"Python {platform.python_version()}, MuJoCo {mujoco.__version__}")
    closed(5.0, False)  # warm-up: imports, caches
    # Interleaved repetitions, so that a drift in the machine's speed hits all alike.
    turn, roll, off, on = [], [], [], []
    for _ in range(args.reps):
        turn.append(bare(args.duration, TURN_VOLTS))
        off.append(closed(args.duration, False))
        on.append(closed(args.duration, True))
        roll.append(bare(args.duration, ROLL_VOLTS))
    t_bare = statistics.median(t for t, _ in turn)
    t_roll = statistics.median(t for t, _ in roll)
    t_off, t_on = statistics.median(off), statistics.median(on)
    total, physics = physics_share(args.duration)
    steps = round(args.duration / load_model().opt.timestep)
    (v, w), (v_roll, _) = turn[0][1], roll[0][1]
    print(f"{steps} physics steps ({args.duration:g} s simulated), median of {args.reps}")
    print(f"bare mj_step, turning  {t_bare:8.3f} s  ({1e6 * t_bare / steps:.2f} us/step; "
          f"{v:.3f} m/s, {w:.3f} rad/s)")
    print(f"bare mj_step, rolling  {t_roll:8.3f} s  ({1e6 * t_roll / steps:.2f} us/step; "
          f"{v_roll:.3f} m/s straight; reference only)")
    print(f"closed loop, no rrd    {t_off:8.3f} s  ratio {t_off / t_bare:5.2f}  (target 1.5)")
    print(f"closed loop, with rrd  {t_on:8.3f} s  ratio {t_on / t_bare:5.2f}  (target 1.8)")
    print(f"one more closed loop (no rrd), its mj_step calls timed: {total:.3f} s, of which "
          f"physics {physics:.3f} s ({physics / t_bare:.2f} x bare turning), the rest "
          f"{total - physics:.3f} s ({1e6 * (total - physics) / (steps / 20):.0f} us per "
          f"20 ms control step)")


if __name__ == "__main__":
    with profiler_off():  # bare MuJoCo as the loop runs it: no timers (plant.py)
        main()
