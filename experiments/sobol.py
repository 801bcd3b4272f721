"""Global Sobol sensitivity of the tracking error to every uncertainty (issue 12, item 5).

    python experiments/sobol.py [--n 128] [--out experiments/figures/sobol] [--threads 2]
                                [--engine local|dask] [--workers 2] [--scheduler ADDRESS]
                                [--chunk 72] [--resume] [--quiet] [--replot]

The eight, one lap, each robot's own MPU-6050 (the default) but for the gyro scale error,
which is drawn here. Seven inputs, drawn jointly and uniformly (the ranges of the
one-at-a-time sweeps): mass and inertia scale 0.8 to 1.2, wheel-radius scale 0.95 to 1.05,
right/left radius asymmetry -0.5% to +0.5%, both motors' constant K 0.9 to 1.1, the
disturbance level tau_d 0 to 4 times the default 0.01 N m (the filters expect the default;
the level's slip noise changes only their P, not their estimate) and the gyro's scale error
-3% to +3% (the MPU-6050's tolerance; odometry does not read the gyro). SALib's Saltelli
design of N base samples gives N (7 + 2) robots per estimator (``ddmr_mj.study.sobol``: each base
sample's rows share its noise seed), run batched on the study engine, each finished chunk
kept in OUT.chunks/ so that ``--resume`` finishes an interrupted run. Writes sobol.json
(every robot's inputs and RMS, and the indices), sobol.md (the table) and sobol.png
(first-order and total indices with their bootstrap 95% intervals, odometry and EKF), and
prints the table.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

import numpy as np

from ddmr_mj.core.options import UsageError, int_at_least
from ddmr_mj.model.disturbance import DisturbanceConfig
from ddmr_mj.model.perturbation import PerturbationFactors
from ddmr_mj.outputs import plotting
from ddmr_mj.sim.config import RunConfig, as_dict
from ddmr_mj.sim.robots import RobotVariant
from ddmr_mj.study import sobol
from ddmr_mj.study.chunks import ChunkStore, manifest, remove_stores
from ddmr_mj.study.executors import StudyInterrupted, chunked
from ddmr_mj.study.metrics import tracking_metrics
from ddmr_mj.study.script import StudyScript

SCENARIO = "eight"
ESTIMATORS_RUN = ("odometry", "ekf")
NOMINAL_TAU = DisturbanceConfig().std_nm
#: name -> (label, low, high)
INPUTS = {
    "mass": ("mass scale", 0.8, 1.2),
    "inertia": ("inertia scale", 0.8, 1.2),
    "wheel_radius": ("wheel-radius scale", 0.95, 1.05),
    "asymmetry": ("right/left radius - 1", -0.005, 0.005),
    "motor_constant": ("motor constant K scale, both sides", 0.9, 1.1),
    "disturbance": ("tau_d level / default", 0.0, 4.0),
    "gyro_scale": ("gyro scale error", -0.03, 0.03),
}


def variant(row) -> RobotVariant:
    """The robot of one design row (values in the order of INPUTS)."""
    m, j, r, a, k, tau, g = (float(v) for v in row)
    return RobotVariant(PerturbationFactors(mass_scale=m, inertia_scale=j,
                                            wheel_radius_scale=r, wheel_radius_asymmetry=a,
                                            motor_constant_right_scale=k,
                                            motor_constant_left_scale=k),
                        gyro_scale_error=g, disturbance_std_nm=tau * NOMINAL_TAU)


def _base(estimator: str) -> RunConfig:
    return RunConfig(estimator=estimator, perturb=True, disturbance=True)


def _table(indices: dict, spread: dict) -> str:
    lines = ["| input | odometry S1 | odometry ST | ekf S1 | ekf ST |",
             "| --- | --- | --- | --- | --- |"]
    for name, (label, lo, hi) in INPUTS.items():
        cells = [f"{indices[e][name][k]:.3f} ± {indices[e][name][k + '_conf']:.3f}"
                 for e in ESTIMATORS_RUN for k in ("S1", "ST")]
        lines.append(f"| {label} ({lo:g} to {hi:g}) | " + " | ".join(cells) + " |")
    lines.append("| sum of S1 (the rest: interactions and the noise seeds) | "
                 + " | ".join(f"{sum(v['S1'] for v in indices[e].values()):.3f} | —"
                              for e in ESTIMATORS_RUN) + " |")
    lines.append("")
    lines += [f"RMS over the design's independent robots (rows A and B): {e} median "
              f"{spread[e]['median_cm']:.2f} cm, p95 {spread[e]['p95_cm']:.2f} cm"
              for e in ESTIMATORS_RUN]
    return "\n".join(lines) + "\n"


def _plot(indices: dict, n: int, path: Path) -> None:
    fig, axes = plotting.figure(1, 2, figsize=(13, 4.8), sharey=True)
    names = list(INPUTS)
    pos = np.arange(len(names))
    for ax, est in zip(axes, ESTIMATORS_RUN, strict=True):
        for shift, key, color in ((-0.2, "S1", "#268bd2"), (0.2, "ST", "#cb4b16")):
            vals = [indices[est][k][key] for k in names]
            errs = [indices[est][k][key + "_conf"] for k in names]
            ax.bar(pos + shift, vals, 0.4, yerr=errs, color=color, capsize=3,
                   label={"S1": "first order S1", "ST": "total ST"}[key])
        ax.set_xticks(pos, [INPUTS[k][0].replace(", both sides", "") for k in names],
                        rotation=30, ha="right", fontsize=8)
        ax.set_title(f"{est}: RMS position error")
        ax.axhline(0.0, color="k", lw=0.8)
    axes[0].set_ylabel("Sobol index (bars: bootstrap 95%)")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Sobol indices, the eight, Saltelli design N = {n} "
                 f"({n * (len(names) + 2)} robots per estimator), joint uniform ranges")
    plotting.save(fig, path)


def _run(args, prob: dict, x: np.ndarray, seeds: list[int]) -> dict[str, np.ndarray]:
    """Each estimator's RMS position error (m) per design row, on the study engine."""
    width = len(INPUTS) + 2
    chunk = args.chunk
    if chunk % width:
        raise UsageError(f"--chunk must be a multiple of {width} (one base sample's rows)")
    variants = [variant(row) for row in x]
    store = ChunkStore(args.out.with_name(args.out.name + ".chunks"), {
        **manifest(SCENARIO, 1, _base("ekf"), list(ESTIMATORS_RUN), seeds, chunk),
        "design": {"n": args.n, "inputs": prob, "scramble_seed": args.design_seed}},
        resume=args.resume)
    engine = STUDY.make_engine(args)
    out = {}
    try:
        for est in ESTIMATORS_RUN:
            try:
                trace, _ = chunked(est, _base(est), seeds, SCENARIO, 1, args.threads, engine,
                                   store, chunk, args.quiet, ([], {}, {}), variants)
            except StudyInterrupted as exc:
                raise exc.interrupt from None
            if (trace.diverged_at >= 0).any():
                raise UsageError(f"{est}: {int((trace.diverged_at >= 0).sum())} robot(s) "
                                 "diverged; a Sobol index needs every robot")
            out[est] = tracking_metrics(trace)["rms_position_error_m"]
    finally:
        engine.close()
    remove_stores([store])  # the set is whole
    return out


STUDY = StudyScript("sobol", __doc__, resume="the chunks", engine="local", chunk=72,
                    replot=True)


def _main(argv: list[str] | None = None) -> None:
    parser = STUDY.parser()
    parser.add_argument("--n", type=int_at_least("--n", 2), default=128,
                        help="Saltelli base sample size, a power of two (default 128: "
                             "1152 robots per estimator); --chunk a multiple of 9")
    parser.add_argument("--design-seed", type=int_at_least("--design-seed", 0), default=0,
                        help="the Sobol sequence's scramble seed")
    args = parser.parse_args(argv)
    names = list(INPUTS)
    prob = sobol.problem(names, [(lo, hi) for _, lo, hi in INPUTS.values()])
    if (saved := STUDY.saved(args)) is not None:  # the indices again from the saved RMS
        rms = {e: np.array([r[f"{e}_rms_m"] for r in saved["robots"]])
               for e in ESTIMATORS_RUN}
        _write(args, saved["n"], saved["design_seed"], prob,
               [r["seed"] for r in saved["robots"]],
               np.array([[r[k] for k in names] for r in saved["robots"]]), rms)
        return
    try:
        x, seeds = sobol.design(prob, args.n, args.design_seed)
    except ValueError as exc:
        raise UsageError(f"--n: {exc}") from None
    STUDY.check(args)
    rms = _run(args, prob, x, seeds)
    _write(args, args.n, args.design_seed, prob, seeds, x, rms)


def _write(args, n: int, design_seed: int, prob: dict, seeds: list[int],
           x: np.ndarray, rms: dict) -> None:
    """The indices of each estimator's RMS, the table, the figure and the JSON."""
    names = prob["names"]
    width = len(names) + 2
    independent = np.r_[0:len(x):width, width - 1:len(x):width]  # the rows A_j and B_j
    indices = {e: sobol.indices(prob, rms[e], seed=design_seed) for e in ESTIMATORS_RUN}
    spread = {e: {"median_cm": float(100 * np.median(rms[e][independent])),
                  "p95_cm": float(100 * np.percentile(rms[e][independent], 95))}
              for e in ESTIMATORS_RUN}
    STUDY.publish(args, {
        "n": n, "design_seed": design_seed, "scenario": SCENARIO,
        "inputs": {k: dict(zip(("label", "low", "high"), v, strict=True))
                   for k, v in INPUTS.items()},
        "indices": indices, "spread": spread,
        "robots": [{"seed": s, **dict(zip(names, map(float, row), strict=True)),
                    **{f"{e}_rms_m": float(rms[e][i]) for e in ESTIMATORS_RUN}}
                   for i, (s, row) in enumerate(zip(seeds, x, strict=True))],
        "base_config": as_dict(_base("ekf")),
    }, _table(indices, spread), lambda png: _plot(indices, n, png), indent=1)


def main(argv: list[str] | None = None) -> int:
    return exits.run_main(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
