"""Speed of the batched Monte Carlo against bare ``mujoco.batch`` physics, same process.

    python benchmarks/batch.py [--runs 256] [--threads 2] [--duration LAP] [--reps 5]

Times ``run_batch`` of the perturbed eight (EKF, N robots, one lap by default) against bare
``Batch.step`` of the same N perturbed models, the same number of physics steps (``nstep``
= one low-level period per call, as the closed loop calls it) and the same threads, with
constant voltages (``bare.TURN_VOLTS``: every robot circles at about the eight's speed and
RMS yaw rate, its tyres sliding as on the eight). Prints the median of ``--reps``
repetitions of each, both numbers, the ratio, and exits 0. The bare batch rolling
straight (one run) is printed for reference.
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import statistics
import time

import mujoco
import numpy as np
from bare import ROLL_VOLTS, TURN_VOLTS, timed_steps

from ddmr_mj.control.trajectories import eight
from ddmr_mj.model.perturbation import perturb
from ddmr_mj.model.robot import RobotIndex
from ddmr_mj.sim.config import LOW_LEVEL_PERIOD, RunConfig
from ddmr_mj.sim.plant import BatchPlant, initial_qpos, profiler_off
from ddmr_mj.sim.simulation import run_batch


def models(cfg: RunConfig, seeds):
    return [perturb(dataclasses.replace(cfg, seed=s).robot_factors()).model for s in seeds]


def bare(ms, duration: float, threads: int, volts: np.ndarray) -> float:
    plant = BatchPlant(ms, nthread=threads)
    plant.set_qpos(initial_qpos(plant.qpos0, RobotIndex.from_model(ms[0]),
                                np.zeros((len(ms), 3))))
    plant.set_wheel_ctrl(list(np.asarray(volts, dtype=float)))
    per = round(LOW_LEVEL_PERIOD / ms[0].opt.timestep)
    n = round(duration / LOW_LEVEL_PERIOD)
    t0 = time.perf_counter()
    for _ in range(n):
        plant.step(per)
    return time.perf_counter() - t0


def closed(cfg, seeds, threads: int) -> float:
    t0 = time.perf_counter()
    run_batch(eight(), cfg, seeds, nthread=threads)
    return time.perf_counter() - t0


def physics_share(cfg, seeds, threads: int) -> tuple[float, float]:
    """(total, time inside Batch.step) of one Monte Carlo run, timing the plant's steps."""
    with timed_steps(BatchPlant) as spent:
        total = closed(cfg, seeds, threads)
    return total, spent[0]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=256)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--duration", type=float, default=None, help="default: one lap")
    p.add_argument("--reps", type=int, default=5)
    args = p.parse_args()
    duration = args.duration or eight().duration
    duration = round(duration / 0.02) * 0.02
    cfg = RunConfig(estimator="ekf", perturb=True, duration=duration)
    seeds = list(range(args.runs))
    print(f"machine: {platform.processor() or platform.machine()}, "
          f"{__import__('os').cpu_count()} CPUs, Python {platform.python_version()}, "
          f"MuJoCo {mujoco.__version__}")
    ms = models(cfg, seeds)
    t_bare = statistics.median(bare(ms, duration, args.threads, TURN_VOLTS)
                               for _ in range(args.reps))
    t_roll = bare(ms, duration, args.threads, ROLL_VOLTS)  # once: a reference only
    t_mc = statistics.median(closed(cfg, seeds, args.threads) for _ in range(args.reps))
    total, physics = physics_share(cfg, seeds, args.threads)
    steps = round(duration / ms[0].opt.timestep)
    print(f"{args.runs} robots x {steps} physics steps ({duration:g} s), {args.threads} "
          f"threads, median of {args.reps}")
    print(f"bare Batch.step, turning  {t_bare:8.3f} s")
    print(f"bare Batch.step, rolling  {t_roll:8.3f} s  (one run, reference only)")
    print(f"Monte Carlo (ekf)         {t_mc:8.3f} s  ratio {t_mc / t_bare:5.2f}  (target 1.25)")
    print(f"one more Monte Carlo, its Batch.step calls timed: {total:.3f} s, of which physics "
          f"{physics:.3f} s ({physics / t_bare:.2f} x bare turning), the rest "
          f"{total - physics:.3f} s")


if __name__ == "__main__":
    with profiler_off():  # bare MuJoCo as the loop runs it: no timers (plant.py)
        main()
