"""The spin calibration's accuracy (ddmr_mj.model.gyrocal): s_hat - s over robots no study scores.

    python experiments/gyro_calibration.py [--runs 64] [--first-seed 900000] [--imu mpu6050]

Each robot is drawn as the headline studies draw theirs (extended uncertainty, the IMU
profile), from seeds ``first_seed ..`` (no committed study uses them), and calibrated by
:func:`ddmr_mj.model.gyrocal.calibrate_gyro`; its true scale error is its IMU unit's own. Prints
the RMS and the largest |s_hat - s|, the figures ``gyrocal.RESIDUAL_STD`` is set from.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ddmr_mj.core import exits
from ddmr_mj.core.progress import progress_bar
from ddmr_mj.model.gyrocal import RESIDUAL_STD, calibrate_gyro
from ddmr_mj.model.perturbation import SeedStreams
from ddmr_mj.sensing.sensors import IMU_PROFILES, ImuNoise, SensorConfig
from ddmr_mj.sim.config import RunConfig


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=64)
    ap.add_argument("--first-seed", type=int, default=900000)
    ap.add_argument("--imu", choices=tuple(IMU_PROFILES), default="mpu6050")
    args = ap.parse_args(argv)
    if args.runs < 2 or args.first_seed < 0:
        raise exits.UsageError("--runs must be at least 2 and --first-seed non-negative")
    sensors = SensorConfig.profile(args.imu)
    err = []
    bar = progress_bar(args.runs, False, "spin calibrations", "robots")
    for s in range(args.first_seed, args.first_seed + args.runs):
        cfg = RunConfig(perturb=True, seed=s, sensors=sensors)
        true = ImuNoise.draw(sensors, SeedStreams.from_seed(s).sensors, 2, 0.02,
                             SeedStreams.from_seed(s).imu).gyro_scale
        err.append(calibrate_gyro(cfg).scale - true)
        if bar is not None:
            bar.update_to(len(err))
    if bar is not None:
        bar.close()
    err = np.array(err)
    print(f"{args.runs} robots (seeds {args.first_seed}..{args.first_seed + args.runs - 1}, "
          f"{args.imu}): s_hat - s RMS {np.sqrt(np.mean(err ** 2)):.2e}, mean {err.mean():.2e}, "
          f"largest |.| {np.abs(err).max():.2e}; the filter's prior RESIDUAL_STD "
          f"{RESIDUAL_STD:.1e}")
    return exits.OK


if __name__ == "__main__":
    sys.exit(exits.run_main(lambda: main()))
