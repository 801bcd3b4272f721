"""Reproduce the paper's uncertainty study (section V, Figs. 9-19) in MuJoCo.

    ddmr-mj reproduce [--out experiments/figures/paper] [--seed median|S]
                      [--study experiments/figures/montecarlo] [--model PATH]

(also ``python -m ddmr_mj.reproduce`` and ``python experiments/reproduce_paper.py``)

Cases (each a full lap):

* square, nominal robot, EKF: the path (Fig. 9), the belief (Fig. 10), the speed (Fig. 11);
* eight and flower, each in four cases: certain robot without correction (``odometry``,
  Figs. 12 and 16), uncertain robot without correction (Figs. 13 and 17), uncertain robot
  with the EKF (Figs. 14 and 18), and the EKF's belief ellipses (Figs. 15 and 19).

"Uncertain" is the seeded perturbation of one robot (mass, inertia, wheel radius) plus the
disturbance torque; sensor noise is on in every case. By default (``--seed median``) that
robot is, per scenario, the Monte Carlo study's median robot (:func:`median_robot`): the
seed of ``STUDY/<scenario>/runs.csv`` whose odometry and EKF RMS percentiles are both
nearest the 50th, so that the figures show the typical robot rather than one draw; the
default study is the HBE-RoboCar's, so pass ``--study`` or ``--seed`` with ``--model``.
``--seed S`` takes seed S for both scenarios. Writes one PNG per figure, one
``.rrd`` per case, and ``results.md`` / ``results.json`` with one row per case: RMS, max and
final position error, RMS heading error, mean and min belief.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

import numpy as np

from ddmr_mj.control.trajectories import BUILTIN
from ddmr_mj.core.kinematics import wrap_angle
from ddmr_mj.core.options import (
    OneLineParser,
    UsageError,
    atomic_write_text,
    check_out_dir,
    int_at_least,
    prog_name,
)
from ddmr_mj.outputs import plotting, recording
from ddmr_mj.sim.simulation import RunConfig, run
from ddmr_mj.study.metrics import tracking_metrics

C = plotting.COLORS


def median_robot(runs_csv: Path, estimators: tuple[str, ...] = ("odometry", "ekf")) -> dict:
    """The most typical robot of a Monte Carlo ``runs.csv`` under every one of
    ``estimators``: the seed whose RMS percentiles are all closest to the 50th (the
    smallest largest distance; ties to the lower seed). Robots that did not finish are left
    out. Returns the seed and its percentile under each estimator of the file."""
    import csv

    try:
        with open(runs_csv, newline="") as fh:
            rows = [r for r in csv.DictReader(fh) if r["status"] == "ok"]
    except (OSError, KeyError, csv.Error) as exc:
        raise UsageError(f"cannot read the Monte Carlo study {runs_csv}: {exc}; run "
                         "ddmr-mj montecarlo, or pass --seed S") from None
    by_est: dict[str, dict[int, float]] = {}
    for r in rows:
        by_est.setdefault(r["estimator"], {})[int(r["seed"])] = float(
            r["rms_position_error_m"])
    missing = [e for e in estimators if not by_est.get(e)]
    if missing:
        raise UsageError(f"{runs_csv} has no finished {', '.join(missing)} robots; "
                         "pass --seed S")
    common = set.intersection(*(set(by_est[e]) for e in estimators))

    def percentile(values: dict[int, float], s: int) -> float:
        below = sum(v < values[s] for v in values.values())
        return 100.0 * (below + 0.5) / len(values)

    seed = min(sorted(common), key=lambda s: max(abs(percentile(by_est[e], s) - 50.0)
                                                 for e in estimators))
    return {"seed": seed, "robots": len(common), "chosen_on": list(estimators),
            "percentile": {e: percentile(v, seed) for e, v in by_est.items() if seed in v},
            "rms_m": {e: v[seed] for e, v in by_est.items() if seed in v}}


def _seed_arg(text: str):
    if text == "median":
        return text
    return int_at_least("--seed", 0)(text)


def _record(res, scenario: str, path: Path) -> None:
    res.scenario = scenario
    out = recording.Output(path, layout=recording.blueprint(
        recording.path_bounds(res.trace.ref_pose[0, :, :2])))
    recording.Recorder(out.rec, res.model, res.setup.params, recording.metadata_for(res)).send(
        res.trace, 0, len(res.trace.t_hl) - 1)
    out.close()


def _paths(ax, tr, title, est=True):
    ax.plot(tr.ref_pose[0, :, 0], tr.ref_pose[0, :, 1], "--", color=C["desired"], lw=1.2,
            label="desired")
    ax.plot(tr.true_pose[0, :, 0], tr.true_pose[0, :, 1], color=C["true"], lw=1.4,
            label="true (MuJoCo)")
    if est:
        ax.plot(tr.est_pose[0, :, 0], tr.est_pose[0, :, 1], color=C["estimated"], lw=1.0,
                alpha=0.85, label="estimated")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    plotting.legend_below(ax)


def _errors(ax, tr):
    """Tracking and estimation error against time: centimetres are invisible on the map."""
    track = 100 * np.hypot(*(tr.true_pose[0, :, :2] - tr.ref_pose[0, :, :2]).T)
    est = 100 * np.hypot(*(tr.est_pose[0, :, :2] - tr.true_pose[0, :, :2]).T)
    ax.plot(tr.t_hl, track, color=C["true"], label="tracking |true - desired|")
    ax.plot(tr.t_hl, est, color=C["estimated"], lw=1.0, label="estimation |est. - true|")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position error (cm)")
    head = np.degrees(np.abs(wrap_angle(tr.true_pose[0, :, 2] - tr.ref_pose[0, :, 2])))
    ax.set_title(f"RMS {np.sqrt(np.mean(track ** 2)):.2f} cm, final {track[-1]:.2f} cm; "
                 f"heading RMS {np.sqrt(np.mean(head ** 2)):.2f} deg")
    plotting.legend_below(ax, ncol=1)


def _speed_figure(tr, ref_v, path: Path):
    """Fig. 11: the true speed of point A (m/s, from its positions over time) against the
    desired ``ref_v`` at the trace's instants; returns the figure's axes."""
    fig, ax = plotting.figure(figsize=(6.5, 3.2))
    speed = np.hypot(*np.gradient(tr.true_pose[0, :, :2], tr.t_hl, axis=0).T)
    ax.plot(tr.t_hl, ref_v, "--", color=C["desired"], lw=1.2, label="desired")
    ax.plot(tr.t_hl, speed, color=C["true"], lw=1, label="true (MuJoCo)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("speed of point A (m/s)")
    ax.set_title("Fig. 11: speed, square (peak 0.14 m/s)")
    plotting.legend_outside(ax)
    plotting.save(fig, path)
    return ax


def _path_figure(tr, title, path: Path, est=True) -> None:
    fig, (ax1, ax2) = plotting.figure(1, 2, figsize=(7.5, 4.2),
                                      gridspec_kw={"width_ratios": [1.2, 1]})
    fig.suptitle(title, fontsize=10)
    _paths(ax1, tr, "", est)
    _errors(ax2, tr)
    plotting.save(fig, path)


def _belief(ax, tr, title):
    one_minus = np.sqrt(np.maximum(np.linalg.det(tr.p_pose[0]), 0.0))
    ax.semilogy(tr.t_hl, np.maximum(one_minus, 1e-16), color="#2aa198",
                label="1 - bel = sqrt(det P)  (eq. 31)")
    ax.semilogy(tr.t_hl, recording.position_sigma(tr.p_pose[0]), color=C["estimated"],
                label="position sigma, major axis (m)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("1 - bel;  sigma (m)")
    ax.set_title(title)
    plotting.legend_below(ax, ncol=1)


def _ellipses(ax, tr, title):
    _paths(ax, tr, title)
    every = max(1, round(recording.ELLIPSE_EVERY_S / (tr.t_hl[1] - tr.t_hl[0])))
    for j in range(every, len(tr.t_hl), every):
        e = recording.ellipse(tr.est_pose[0, j, :2], tr.p_pose[0, j, :2, :2])
        ax.plot(e[:, 0], e[:, 1], color=C["ellipse"], lw=0.6)
    ax.plot([], [], color=C["ellipse"], lw=0.6,
            label=f"3-sigma position ellipse, every {recording.ELLIPSE_EVERY_S:g} s")
    plotting.legend_below(ax, ncol=2)


def _main(argv: list[str] | None = None) -> None:
    p = OneLineParser(prog=prog_name("reproduce", "python -m ddmr_mj.reproduce"),
                      description=__doc__.splitlines()[0])
    p.add_argument("--out", metavar="DIR", type=Path,
                   default=Path("experiments/figures/paper"),
                   help="output directory (default experiments/figures/paper)")
    p.add_argument("--seed", metavar="median|S", type=_seed_arg, default="median",
                   help="the uncertain robot: the median robot of the Monte Carlo study "
                        "(default), or seed S")
    p.add_argument("--study", metavar="DIR", type=Path,
                   default=Path("experiments/figures/montecarlo"),
                   help="the Monte Carlo studies that --seed median reads, DIR/<scenario>/"
                        "runs.csv (default experiments/figures/montecarlo)")
    p.add_argument("--model", metavar="PATH", default=None,
                   help="the robot (an MJCF path or a shipped robot; default hbe_robocar)")
    args = p.parse_args(argv)
    numbers = {"eight": (12, 13, 14, 15), "flower": (16, 17, 18, 19)}
    chosen = {sc: (median_robot(args.study / sc / "runs.csv") if args.seed == "median"
                   else {"seed": args.seed}) for sc in numbers}
    check_out_dir(args.out)  # before the work, not after it
    args.out.mkdir(exist_ok=True)
    rows = []

    def case(name, scenario, cfg):
        cfg = dataclasses.replace(cfg, model=args.model)
        res = run(BUILTIN[scenario](), cfg)
        m = {k: float(v[0]) for k, v in tracking_metrics(res.trace).items()}
        rows.append({"case": name, "scenario": scenario, "estimator": cfg.estimator,
                     "perturbed": cfg.perturb, "seed": cfg.seed if cfg.perturb else None,
                     **res.factors.as_row(), **m})
        _record(res, scenario, args.out / f"{name}.rrd")
        return res.trace

    # Square (Figs. 9-11).
    tr = case("square-certain-ekf", "square", RunConfig(estimator="ekf"))
    _path_figure(tr, "Fig. 9: square, EKF feedback (nominal robot)",
                 args.out / "fig09_square_path.png")
    fig, ax = plotting.figure(figsize=(6.5, 3.4))
    _belief(ax, tr, "Fig. 10: degree of belief, square")
    plotting.save(fig, args.out / "fig10_square_belief.png")
    _speed_figure(tr, BUILTIN["square"]().sample(tr.t_hl).v,
                  args.out / "fig11_square_speed.png")

    for scenario, (fa, fb, fc, fd) in numbers.items():
        pick = chosen[scenario]
        seed = pick["seed"]
        who = (f"the median robot of {pick['robots']} (seed {seed}: p"
               + ", p".join(f"{pick['percentile'][e]:.0f} {e}" for e in pick["chosen_on"])
               + ")" if "robots" in pick else f"seed {seed}")
        certain = case(f"{scenario}-certain-odometry", scenario,
                       RunConfig(estimator="odometry"))
        uncert_odo = case(f"{scenario}-uncertain-odometry", scenario,
                          RunConfig(estimator="odometry", perturb=True, seed=seed))
        uncert_ekf = case(f"{scenario}-uncertain-ekf", scenario,
                          RunConfig(estimator="ekf", perturb=True, seed=seed))
        for num, trace, title, slug in (
                (fa, certain, "certain robot, no correction (odometry)", "certain_robot"),
                (fb, uncert_odo, f"uncertain robot, no correction (odometry)\n{who}",
                 "uncertain_robot"),
                (fc, uncert_ekf, f"uncertain robot, EKF correction\n{who}",
                 "uncertain_robot_ekf")):
            _path_figure(trace, f"Fig. {num}: {scenario}, {title}",
                         args.out / f"fig{num}_{scenario}_{slug}.png")
        fig, (ax1, ax2) = plotting.figure(1, 2, figsize=(7.5, 4.2),
                                          gridspec_kw={"width_ratios": [1.3, 1]})
        fig.suptitle(f"Fig. {fd}: {scenario}, EKF belief, uncertain robot: {who}",
                     fontsize=10)
        _ellipses(ax1, uncert_ekf, "belief ellipses")
        _belief(ax2, uncert_ekf, "degree of belief")
        plotting.save(fig, args.out / f"fig{fd}_{scenario}_belief.png")

    atomic_write_text(args.out / "results.json", json.dumps(
        {"uncertain_robot": chosen, "cases": rows}, indent=2) + "\n")
    lines = ["| case | RMS pos (cm) | max pos (cm) | final pos (cm) | RMS heading (mrad) | "
             "mean bel | min bel |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(
            f"| {r['case']} | {100 * r['rms_position_error_m']:.2f} | "
            f"{100 * r['max_position_error_m']:.2f} | {100 * r['final_position_error_m']:.2f} "
            f"| {1000 * r['rms_heading_error_rad']:.1f} | {r['mean_belief']:.9f} | "
            f"{r['min_belief']:.9f} |")
    atomic_write_text(args.out / "results.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"wrote {args.out}/")


def main(argv: list[str] | None = None) -> int:
    """``ddmr-mj reproduce``; returns the exit status (see :mod:`ddmr_mj.core.exits`)."""
    return exits.run_main(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
