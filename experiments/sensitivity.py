"""One-at-a-time sensitivity of the tracking error to each uncertainty (issue 12, item 5).

    python experiments/sensitivity.py [--runs 32] [--out experiments/figures/sensitivity]
                                      [--resume] [--replot]

The eight, one lap, each robot's own MPU-6050 (the default). At each point one dimension is
set to the same value for every robot and every other one is nominal; the robots (seeds
0..runs-1) differ in their sensor noise, their IMU unit's constant errors and their
disturbance streams only (on the gyro-scale dimension every unit has the point's scale
error). Dimensions and points: mass, inertia (0.8 to 1.2), wheel radius (0.95 to 1.05),
left/right wheel-radius asymmetry (-0.5 to +0.5%), both motors' constant K (0.9 to 1.1), the
disturbance level tau_d (0 to 4 times the default 0.01 N m; the filters are told the level)
and the gyro's scale error (0 to 3%; odometry does not read the gyro). Per point: the median
and p95 RMS position error of odometry and the EKF. Writes sensitivity.json, sensitivity.md
(the table) and sensitivity.png and prints the table; each finished point is kept in
OUT.chunks/ until the sweep is whole, and ``--resume`` finishes an interrupted sweep. The
global Sobol indices over the same dimensions: experiments/sobol.py.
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
from ddmr_mj.core.progress import progress_bar
from ddmr_mj.model.disturbance import DisturbanceConfig
from ddmr_mj.model.perturbation import PerturbationFactors
from ddmr_mj.outputs import plotting
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.simulation import run_batch
from ddmr_mj.study.chunks import ChunkStore, manifest, remove_stores
from ddmr_mj.study.metrics import tracking_metrics
from ddmr_mj.study.script import StudyScript, markdown_table

NOMINAL_TAU = DisturbanceConfig().std_nm

#: name -> (label, points, value -> the RunConfig fields it changes; None: the sensors')
DIMENSIONS = {
    "mass": ("mass scale", (0.8, 0.9, 1.0, 1.1, 1.2),
             lambda v: {"factors": PerturbationFactors(mass_scale=v)}),
    "inertia": ("inertia scale", (0.8, 0.9, 1.0, 1.1, 1.2),
                lambda v: {"factors": PerturbationFactors(inertia_scale=v)}),
    "wheel_radius": ("wheel-radius scale", (0.95, 0.975, 1.0, 1.025, 1.05),
                     lambda v: {"factors": PerturbationFactors(wheel_radius_scale=v)}),
    "asymmetry": ("right/left radius - 1 (%)", (-0.5, -0.25, 0.0, 0.25, 0.5),
                  lambda v: {"factors": PerturbationFactors(wheel_radius_asymmetry=v / 100)}),
    "motor_constant": ("motor constant K scale, both sides", (0.9, 0.95, 1.0, 1.05, 1.1),
                       lambda v: {"factors": PerturbationFactors(
                           motor_constant_right_scale=v, motor_constant_left_scale=v)}),
    "disturbance": ("tau_d level / default", (0.0, 0.5, 1.0, 2.0, 4.0),
                    lambda v: ({"disturbance": False} if v == 0 else
                               {"disturbance_config": DisturbanceConfig(
                                   std_nm=v * NOMINAL_TAU)})),
    "gyro_scale": ("gyro scale error (%)", (0.0, 0.5, 1.0, 2.0, 3.0), None),
}


def _config(estimator: str, dim: str, value: float) -> RunConfig:
    base = RunConfig(estimator=estimator, perturb=True, factors=PerturbationFactors())
    if dim == "gyro_scale":
        return dataclasses.replace(base, sensors=dataclasses.replace(
            base.sensors, gyro_scale_error=value / 100))
    return dataclasses.replace(base, **DIMENSIONS[dim][2](value))


def _point(estimator: str, dim: str, value: float, runs: int, threads: int) -> dict:
    trace = run_batch(eight(), _config(estimator, dim, value), list(range(runs)),
                      nthread=threads).trace
    rms = tracking_metrics(trace)["rms_position_error_m"]
    return {"median_cm": float(100 * np.median(rms)),
            "p95_cm": float(100 * np.percentile(rms, 95))}


def _plot(results: dict, runs: int, path: Path) -> None:
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    fig, axes = plotting.figure(2, 4, figsize=(15, 7))
    for ax, (dim, (label, points, _)) in zip(axes.flat, DIMENSIONS.items(), strict=False):
        for est, color in (("ekf", "#268bd2"), ("odometry", "#cb4b16")):
            rows = results[dim][est]
            ax.plot(points, [r["median_cm"] for r in rows], "o-", color=color,
                    label=f"{est}, median")
            ax.plot(points, [r["p95_cm"] for r in rows], "s--", color=color, lw=1,
                    label=f"{est}, p95")
        ax.set_xlabel(label)
        ax.set_yscale("log")
        ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.yaxis.set_major_formatter(ScalarFormatter())
        ax.yaxis.set_minor_formatter(NullFormatter())
    for ax in axes[:, 0]:
        ax.set_ylabel("RMS position error (cm)")
    axes.flat[-1].axis("off")
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(f"One at a time, the eight, {runs} robots per point (noise and disturbance "
                 "seeds), every other dimension nominal, each robot's MPU-6050")
    plotting.save(fig, path)


STUDY = StudyScript("sensitivity", __doc__, runs=32, resume="the points", replot=True)


def _table(results: dict) -> str:
    rows = [[dim, f"{v:g}", *(f"{results[dim][e][i][k]:.2f}" for e in ("ekf", "odometry")
                               for k in ("median_cm", "p95_cm"))]
            for dim, (_, points, _) in DIMENSIONS.items() for i, v in enumerate(points)]
    return markdown_table(["dimension", "value", "EKF median (cm)", "EKF p95 (cm)",
                           "odometry median (cm)", "odometry p95 (cm)"], rows)


def _main(argv: list[str] | None = None) -> None:
    args = STUDY.parser().parse_args(argv)
    if (saved := STUDY.saved(args)) is not None:
        results = {d: {e: saved["dimensions"][d][e] for e in ("ekf", "odometry")}
                   for d in DIMENSIONS}
        STUDY.republish(args, _table(results),
                        lambda png: _plot(saved["dimensions"], saved["runs"], png))
        return
    STUDY.check(args)
    store = ChunkStore(args.out.with_name(args.out.name + ".chunks"), {
        **manifest("eight", 1, _config("ekf", "mass", 1.0), ["ekf", "odometry"],
                   list(range(args.runs)), args.runs),
        "dimensions": {d: list(p) for d, (_, p, _) in DIMENSIONS.items()}},
        resume=args.resume)
    todo = [(dim, est, v) for dim, (_, points, _) in DIMENSIONS.items()
            for est in ("ekf", "odometry") for v in points]
    bar = progress_bar(len(todo), args.quiet, "sweep points", "points")
    results: dict = {dim: {"ekf": [], "odometry": []} for dim in DIMENSIONS}
    done: dict = {}
    try:
        for i, (dim, est, v) in enumerate(todo):
            # Odometry does not read the gyro, and the nominal point is one point.
            nominal = (_config(est, dim, v) == _config(est, "mass", 1.0)
                       or (est == "odometry" and dim == "gyro_scale"))
            key = (est, "nominal") if nominal else (est, dim, v)
            if key not in done:
                name = "-".join(map(str, key))
                done[key] = store.load_point(name)
                if done[key] is None:
                    done[key] = _point(est, dim, v, args.runs, args.threads)
                    store.save_point(name, done[key])
            results[dim][est].append(done[key])
            if bar is not None:
                bar.update_to(i + 1)
    finally:
        if bar is not None:
            bar.close()
    table = {dim: {"label": label, "points": list(points), **results[dim]}
             for dim, (label, points, _) in DIMENSIONS.items()}
    STUDY.publish(args, {"runs": args.runs, "dimensions": table}, _table(results),
                  lambda png: _plot(results, args.runs, png))
    remove_stores([store])  # the sweep is whole


def main(argv: list[str] | None = None) -> int:
    return exits.run_main(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
