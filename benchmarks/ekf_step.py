"""The compiled EKF's step alone, and one 11 x 11 product two ways.

    python benchmarks/ekf_step.py [--steps 20000] [--reps 7]

Times, in one compiled loop each: ``ekf_step`` (the default robot's filter, with the
accelerometer, predict and update, on a fixed prior so that every repetition does the same
work), its predict alone, ``NavModel.linearise`` alone, and an 11 x 11 product with
``core.blas.gemm`` (scalar) and ``core.blas.gemm11`` (vector registers; the same bits).
Prints the fastest of ``--reps`` repetitions of each in microseconds, interleaved so that
a drift of the machine's speed hits all alike, and the machine; exits 0.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numba
import numpy as np

from ddmr_mj.control.trajectories import eight
from ddmr_mj.core.blas import gemm, gemm11
from ddmr_mj.estimation import compiled
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.setup import prepare


@numba.njit
def _steps(n, update, k, consider, turn, x, p, ws, x_out, p_out, info):
    for _ in range(n):
        compiled.ekf_step(k, consider, turn, x, p, 0.01, 0.0101, 0.01, 0.001, update, x_out,
                          p_out, info, ws)


@numba.njit
def _linearise(n, k, x, ws, x_out):
    f, q = ws[0:121].reshape((11, 11)), ws[121:242].reshape((11, 11))
    g, gq = ws[726:781].reshape((11, 5)), ws[781:836].reshape((11, 5))
    t5 = ws[836:891].reshape((11, 5))
    for _ in range(n):
        compiled.linearise(k, x, 0.01, 0.0101, x_out, f, q, g, gq, t5)


@numba.njit
def _gemm(n, a, b, out):
    for _ in range(n):
        gemm(a, b, out)


@numba.njit
def _gemm11(n, a, b, out):
    for _ in range(n):
        gemm11(a, b, out)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=20000, help="calls a repetition (20000)")
    p.add_argument("--reps", type=int, default=7)
    args = p.parse_args()
    kern = compiled.Kernel(prepare(eight(), RunConfig(estimator="ekf")).nav)
    x = np.zeros(11)
    x[5] = x[6] = 1.0
    rng = np.random.default_rng(0)
    a = rng.standard_normal((11, 11)) * 1e-3
    prior = a @ a.T + 1e-4 * np.eye(11)
    filt = (kern.constants, kern.consider, kern.turns[0], x, prior, kern.ws, kern.x,
            kern.p, kern.info)
    b, out = rng.standard_normal((11, 11)), np.empty((11, 11))
    parts = {
        "ekf_step, predict and update": lambda n: _steps(n, True, *filt),
        "ekf_step, predict only": lambda n: _steps(n, False, *filt),
        "NavModel.linearise": lambda n: _linearise(n, kern.constants, x, kern.ws, kern.x),
        "11 x 11 product, gemm (scalar)": lambda n: _gemm(n, a, b, out),
        "11 x 11 product, gemm11 (vector)": lambda n: _gemm11(n, a, b, out),
    }
    for fn in parts.values():
        fn(10)  # compiled before timing
    best = dict.fromkeys(parts, float("inf"))
    for _ in range(args.reps):
        for name, fn in parts.items():
            t0 = time.perf_counter()
            fn(args.steps)
            best[name] = min(best[name], (time.perf_counter() - t0) / args.steps)
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"numba {numba.__version__}; the fastest of {args.reps} x {args.steps} calls")
    for name, seconds in best.items():
        print(f"  {name:34s} {1e6 * seconds:6.3f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
