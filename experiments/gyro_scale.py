"""The EKF against odometry as the gyro's scale-factor error grows (issue 11, item 5).

    python experiments/gyro_scale.py [--runs 64] [--out experiments/figures/gyro_scale]

Perturbed robots (seeds 0..runs-1) on the eight with the defaults (the MPU-6050 profile,
the extended uncertainty), but for one gyro scale error s applied to every robot in place
of the profile's draw, s = 0, 0.5, 1, 2 and 3% (the MPU-6050's tolerance is +-3%).
Odometry does not read the gyro: its row is one run. Writes gyro_scale.json, gyro_scale.md
and gyro_scale.png (median and p95 RMS tracking error against s) and prints the table.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

import numpy as np

from ddmr_mj.control.trajectories import eight
from ddmr_mj.outputs import plotting
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.simulation import run_batch
from ddmr_mj.study.metrics import tracking_metrics
from ddmr_mj.study.script import StudyScript, markdown_table

SCALES = (0.0, 0.005, 0.01, 0.02, 0.03)


def _rms(estimator: str, scale: float, runs: int) -> np.ndarray:
    base = RunConfig(estimator=estimator, perturb=True)
    cfg = dataclasses.replace(base, sensors=dataclasses.replace(base.sensors,
                                                                gyro_scale_error=scale))
    trace = run_batch(eight(), cfg, list(range(runs))).trace
    return tracking_metrics(trace)["rms_position_error_m"]


STUDY = StudyScript("gyro_scale", __doc__, runs=64, runs_min=1, threads=False)


def _plot(rows: list[dict], runs: int, path: Path) -> None:
    fig, ax = plotting.figure(figsize=(7, 4.5))
    pct = [100 * r["gyro_scale_error"] for r in rows]
    for key, label, color in (("ekf", "EKF", "#268bd2"), ("odometry", "odometry", "#cb4b16")):
        ax.plot(pct, [100 * r[f"{key}_median_m"] for r in rows], "o-", color=color,
                label=f"{label}, median")
        ax.plot(pct, [100 * r[f"{key}_p95_m"] for r in rows], "s--", color=color,
                label=f"{label}, p95")
    ax.set_xlabel("gyro scale-factor error (%)")
    ax.set_ylabel("RMS tracking error (cm)")
    ax.set_title(f"Eight, {runs} perturbed robots: the EKF trusts its gyro's scale")
    plotting.legend_outside(ax)
    plotting.save(fig, path)


def _table(rows: list[dict]) -> str:
    return markdown_table(
        ["gyro scale error (%)", "EKF median (cm)", "EKF p95 (cm)", "odometry median (cm)",
         "odometry p95 (cm)"],
        [[f"{100 * r['gyro_scale_error']:.1f}",
          *(f"{100 * r[k]:.2f}" for k in ("ekf_median_m", "ekf_p95_m", "odometry_median_m",
                                          "odometry_p95_m"))] for r in rows])


def _main(argv: list[str] | None = None) -> None:
    args = STUDY.parser().parse_args(argv)
    STUDY.check(args)
    odo = _rms("odometry", 0.0, args.runs)
    rows = []
    for s in SCALES:
        ekf = _rms("ekf", s, args.runs)
        rows.append({"gyro_scale_error": s, "ekf_median_m": float(np.median(ekf)),
                     "ekf_p95_m": float(np.percentile(ekf, 95)),
                     "odometry_median_m": float(np.median(odo)),
                     "odometry_p95_m": float(np.percentile(odo, 95))})
    STUDY.publish(args, {"runs": args.runs, "rows": rows}, _table(rows),
                  lambda png: _plot(rows, args.runs, png))


if __name__ == "__main__":
    sys.exit(exits.run_main(lambda: _main(None)))
