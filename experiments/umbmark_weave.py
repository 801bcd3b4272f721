"""The weave on UMBmark's square: how far each estimator's feedback makes the robot sway.

    python experiments/umbmark_weave.py [--out experiments/figures/umbmark_weave] [--runs 10]
        [--estimators truth,odometry,ekf,ekf-without-s,ekf-without-accelerometer]
        [--gyro-calibration] [--imu mpu6050|ideal] [--pos-error M]

UMBmark's 4 m square (experiments/umbmark.py), both ways, ``--runs`` seeds each on the
nominal HBE-RoboCar with the disturbance torque on, followed by feedback from each
estimator. For every run it measures the weave: the standard deviation of the true heading
about the reference within each straight leg (the first 2 s after each turn left out), for
the first leg and for the three after it (their root mean square), and whether the run was
lost (its estimate ever more than 0.5 m from the truth). Writes umbmark_weave.json (every
run's figures), umbmark_weave.md (the medians and the lost counts) and umbmark_weave.png
(the second leg of one run: the true and the estimated cross-track positions, and the true
heading about the reference, for each estimator), and prints the table. ``--pos-error``
sets the high-level controller's largest acceptable position error, its Bryson weight
(default the controller's own).
"""

from __future__ import annotations

import statistics
import sys

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

import numpy as np

from ddmr_mj.control.highlevel import HighLevelConfig
from ddmr_mj.control.trajectories import SquareTrajectory
from ddmr_mj.core.kinematics import wrap_angle
from ddmr_mj.core.options import positive_float
from ddmr_mj.outputs import plotting
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.options import add_imu_options, estimator_list, sensors_with
from ddmr_mj.sim.simulation import run_batch
from ddmr_mj.study.script import StudyScript, markdown_table
from ddmr_mj.study.umbmark import LOST_M, SETTLE_S, SIDE_M, weave, worst_distance

STUDY = StudyScript("umbmark_weave", __doc__, runs=10, runs_min=1)
ESTIMATORS = "truth,odometry,ekf,ekf-without-s,ekf-without-accelerometer"
#: The run drawn in the figure (seed, direction).
SHOWN = (2, "ccw")


def figures(traj: SquareTrajectory, tr) -> dict[str, np.ndarray]:
    """Each robot's weave on the first leg and on the three after it (the root mean square
    of their three; deg), and the largest distance of its estimate from the truth (m)."""
    legs = weave(traj, tr)
    return {"first_leg_deg": legs[:, 0],
            "later_legs_deg": np.sqrt(np.mean(np.square(legs[:, 1:]), axis=1)),
            "worst_m": worst_distance(tr)}


def _main(argv: list[str] | None = None) -> None:
    parser = STUDY.parser()
    parser.add_argument("--estimators", type=estimator_list, default=ESTIMATORS,
                        help=f"comma-separated estimators (default {ESTIMATORS})")
    add_imu_options(parser)
    parser.add_argument("--pos-error", metavar="M", type=positive_float("--pos-error"),
                        default=HighLevelConfig().pos_error,
                        help="the high-level controller's largest acceptable position error, "
                             f"m (its Bryson weight; default {HighLevelConfig().pos_error:g})")
    args = parser.parse_args(argv)
    STUDY.check(args)
    sensors = sensors_with(RunConfig().sensors, args.imu, args.gyro_scale_error)
    seeds = list(range(args.runs))
    doc = {"side_m": SIDE_M, "runs": args.runs, "imu": sensors.imu_profile,
           "gyro_calibration": bool(args.gyro_calibration), "settle_s": SETTLE_S,
           "pos_error_m": args.pos_error,
           "results": []}
    rows, shown = [], {}
    for est in args.estimators:
        cfg = RunConfig(estimator=est, sensors=sensors, disturbance=True,
                        gyro_calibration=bool(args.gyro_calibration),
                        highlevel=HighLevelConfig(pos_error=args.pos_error))
        entry, pooled = {"estimator": est}, {}
        for name, clockwise in (("cw", True), ("ccw", False)):
            traj = SquareTrajectory(side=SIDE_M, clockwise=clockwise)
            tr = run_batch(traj, cfg, seeds, nthread=args.threads).trace
            if tr.stopped is not None:
                raise RuntimeError(f"{est} {name}: {tr.stopped}")
            w = figures(traj, tr)
            entry[name] = {k: v.tolist() for k, v in w.items()}
            for k, v in w.items():
                pooled.setdefault(k, []).extend(v.tolist())
            if name == SHOWN[1] and SHOWN[0] in seeds:
                shown[est] = (traj, tr, seeds.index(SHOWN[0]))
        doc["results"].append(entry)
        lost = sum(v > LOST_M for v in pooled["worst_m"])
        rows.append([f"`{est}`", f"{statistics.median(pooled['first_leg_deg']):.2f}",
                     f"{statistics.median(pooled['later_legs_deg']):.2f}",
                     f"{max(pooled['later_legs_deg']):.2f}", f"{lost} of {2 * args.runs}"])
    table = (f"UMBmark's {SIDE_M:g} m square, nominal robot, {args.runs} runs each way, IMU "
             f"{sensors.imu_profile}{', gyro calibrated' if args.gyro_calibration else ''}, "
             f"the controller's position weight {100 * args.pos_error:g} cm: "
             f"the weave, the true heading's std about the reference within a straight leg "
             f"(the first {SETTLE_S:g} s after each turn left out; legs 2-4: the root mean "
             f"square of their three), median of the runs; lost: the "
             f"estimate ever more than {LOST_M:g} m from the truth.\n\n"
             + markdown_table(["estimator", "first leg (deg)", "legs 2-4 (deg)",
                               "legs 2-4, worst run (deg)", "lost"], rows))

    def plot(png):
        fig, (ax_x, ax_h) = plotting.figure(2, 1, figsize=(10, 7), sharex=True)
        for est, (traj, tr, i) in shown.items():
            period = traj.leg_time + traj.turn_time
            t = tr.t_hl
            m = (t >= period) & (t < period + traj.leg_time)  # the second leg: x = 4 m
            (line,) = ax_x.plot(t[m], 1e3 * (tr.true_pose[i, m, 0] - SIDE_M), lw=1.2,
                                label=f"{est}: true")
            ax_x.plot(t[m], 1e3 * (tr.est_pose[i, m, 0] - SIDE_M), lw=0.8, ls="--",
                      color=line.get_color(), label=f"{est}: estimated")
            ref = tr.ref_pose if tr.ref_pose.ndim == 2 else tr.ref_pose[0]
            ax_h.plot(t[m], np.degrees(wrap_angle(tr.true_pose[i, m, 2] - ref[m, 2])),
                      lw=1.0, color=line.get_color(), label=est)
        ax_x.set_ylabel("cross-track x - 4 m (mm)")
        ax_x.set_title(f"UMBmark, seed {SHOWN[0]} {SHOWN[1]}, the second leg")
        ax_h.set_ylabel("true heading - reference (deg)")
        ax_h.set_xlabel("t (s)")
        plotting.legend_outside(ax_x)
        plotting.save(fig, png)

    STUDY.publish(args, doc, table, plot if shown else None)


if __name__ == "__main__":
    sys.exit(exits.run_main(lambda: _main(None)))
