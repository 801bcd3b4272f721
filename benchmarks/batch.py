"""Speed of the batched Monte Carlo against bare ``mujoco.batch`` physics, same process.

    python benchmarks/batch.py [--runs 256] [--threads 2] [--duration LAP] [--reps 5]

Times ``run_batch`` of the perturbed eight (EKF, N robots, one lap by default) against bare
``Batch.step`` of the same N perturbed models, the same number of physics steps (``nstep``
= one low-level period per call, as the closed loop calls it) and the same threads, with
constant voltages (right 3 V, left 1 V). Prints the median of ``--reps`` repetitions of
each, both numbers, the ratio, and exits 0.
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import statistics
import time

import mujoco
import numpy as np

from ddmr_mj.batch import BatchPlant, run_batch
from ddmr_mj.robot import RobotIndex, perturb
from ddmr_mj.simulation import LOW_LEVEL_PERIOD, RunConfig, initial_qpos
from ddmr_mj.trajectories import eight

BARE_VOLTS = np.array([1.0, 3.0, 1.0, 3.0])


def models(cfg: RunConfig, seeds):
    return [perturb(dataclasses.replace(cfg, seed=s).robot_factors()).model for s in seeds]


def bare(ms, duration: float, threads: int) -> float:
    plant = BatchPlant(ms, nthread=threads)
    plant.set_qpos(initial_qpos(plant.qpos0, RobotIndex.from_model(ms[0]),
                                np.zeros((len(ms), 3))))
    plant.set_ctrl(np.tile(BARE_VOLTS, (len(ms), 1)))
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
    t_bare = statistics.median(bare(ms, duration, args.threads) for _ in range(args.reps))
    t_mc = statistics.median(closed(cfg, seeds, args.threads) for _ in range(args.reps))
    steps = round(duration / ms[0].opt.timestep)
    print(f"{args.runs} robots x {steps} physics steps ({duration:g} s), {args.threads} "
          f"threads, median of {args.reps}")
    print(f"bare Batch.step      {t_bare:8.3f} s")
    print(f"Monte Carlo (ekf)    {t_mc:8.3f} s  ratio {t_mc / t_bare:5.2f}  (target 1.25)")


if __name__ == "__main__":
    main()
