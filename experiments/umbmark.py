"""UMBmark (Borenstein and Feng, 1996): systematic odometry error of the simulated robot.

    python experiments/umbmark.py [--out experiments/figures/umbmark] [--runs 5]
        [--estimators odometry,ekf,truth] [--imu mpu6050|ideal] [--gate P]

A 4 m square, clockwise and counter-clockwise, ``--runs`` robots each (seeds 0..runs-1, the
disturbance torque on, each robot's own MPU-6050; ``--imu ideal`` for an error-free one),
for the nominal HBE-RoboCar and for one with a 1% left/right wheel radius asymmetry (right
wheels 1% larger), each followed by feedback from each estimator. Writes umbmark.json (every
run's return error, the centres of gravity, E_max,syst), umbmark.md (the table), umbmark.png
(the error clusters) and prints the table.
"""

from __future__ import annotations

import dataclasses
import sys

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

from ddmr_mj.model.perturbation import PerturbationFactors
from ddmr_mj.outputs import plotting
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.options import (
    add_gate_option,
    add_imu_options,
    estimator_list,
    gates_with,
    sensors_with,
)
from ddmr_mj.study.script import StudyScript, markdown_table
from ddmr_mj.study.umbmark import LOST_M, RUNS, SIDE_M, bidirectional_square, e_max_syst

ROBOTS = {"nominal": PerturbationFactors(),
          "asymmetry 1%": PerturbationFactors(wheel_radius_asymmetry=0.01)}


STUDY = StudyScript("umbmark", __doc__, runs=RUNS, runs_min=1, threads=False)


def _main(argv: list[str] | None = None) -> None:
    parser = STUDY.parser()
    parser.add_argument("--estimators", type=estimator_list, default="odometry,ekf,truth",
                        help="comma-separated estimators (default odometry,ekf,truth)")
    add_imu_options(parser)
    add_gate_option(parser)
    args = parser.parse_args(argv)
    STUDY.check(args)  # before the work, not after it
    sensors = sensors_with(RunConfig().sensors, args.imu, args.gyro_scale_error)
    rows, doc = [], {"side_m": SIDE_M, "runs": args.runs, "imu": sensors.imu_profile,
                     "results": []}
    fig, axes = plotting.figure(1, len(ROBOTS), figsize=(11, 5))
    colors = {"odometry": "#cb4b16", "ekf": "#268bd2", "ukf": "#6c71c4", "truth": "#2aa198"}
    for ax, (robot, factors) in zip(axes, ROBOTS.items(), strict=True):
        for est in args.estimators:
            cfg = RunConfig(estimator=est, factors=factors, perturb=not factors.is_nominal,
                            sensors=sensors, gates=gates_with(RunConfig().gates, args.gate),
                            gyro_calibration=bool(args.gyro_calibration))
            res = bidirectional_square(cfg, runs=args.runs)
            e_max = e_max_syst(res)
            entry = {"robot": robot, "estimator": est, "e_max_syst_m": e_max,
                     **dataclasses.asdict(factors)}
            for d in res.values():
                entry[d.name] = {"eps_m": d.eps.tolist(), "centre_m": d.centre.tolist(),
                                 "r_cg_m": d.r_cg, "returned_m": d.returned.tolist(),
                                 "worst_m": d.worst.tolist(), "lost": d.lost()}
                marker = "o" if d.name == "cw" else "s"
                ax.scatter(*(1e3 * d.eps.T), marker=marker, facecolors="none",
                           edgecolors=colors.get(est, "k"), label=f"{est} {d.name}")
                ax.scatter(*(1e3 * d.centre), marker="+", s=120, color=colors.get(est, "k"))
            doc["results"].append(entry)
            rows.append((robot, est, 1e3 * res["cw"].r_cg, 1e3 * res["ccw"].r_cg, 1e3 * e_max,
                         sum(d.lost() for d in res.values())))
        ax.axhline(0, color="k", lw=0.5)
        ax.axvline(0, color="k", lw=0.5)
        ax.set_title(f"{robot}: return error, {args.runs} runs each way (+ = centre)")
        ax.set_xlabel("x error, true - estimated (mm)")
        ax.set_ylabel("y error (mm)")
        ax.set_aspect("equal", adjustable="datalim")
    plotting.legend_outside(axes[-1])
    table = (f"UMBmark, {SIDE_M:g} m square, {args.runs} runs each way, IMU "
             f"{sensors.imu_profile}; lost: runs whose estimate was ever more than "
             f"{LOST_M:g} m from the truth, of {2 * args.runs}.\n\n"
             + markdown_table(["robot", "estimator", "r_cg cw (mm)", "r_cg ccw (mm)",
                               "E_max,syst (mm)", "lost"],
                              [[robot, f"`{est}`", f"{cw:.1f}", f"{ccw:.1f}", f"{e:.1f}",
                                str(lost)] for robot, est, cw, ccw, e, lost in rows]))
    STUDY.publish(args, doc, table, lambda png: plotting.save(fig, png))


if __name__ == "__main__":
    sys.exit(exits.run_main(lambda: _main(None)))
