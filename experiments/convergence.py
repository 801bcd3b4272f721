"""Timestep convergence of the ground truth (issue 11, item 1).

    python experiments/convergence.py [--steps 0.002,0.001,0.0005,0.00025] [--robots 32]
        [--realisations 8] [--model NAME] [--filter ekf]
        [--out experiments/figures/tyre/convergence]

At each physics step, with the calibration made at that step (committed beside the MJCF,
``models/<robot>.dt<T>ms.calibration.json``; a missing one is one line naming the command
that makes it): the identified chi, rolling radius and sideslip; the Fig. 8 step figures;
and the RMS tracking error of truth, odometry and EKF feedback on the eight and the flower,
for the nominal robot and for ``--robots`` perturbed robots (seeds 0..robots-1), with the
defaults (each robot's own MPU-6050, the extended ranges).

The closed loop is sensitive to its initial state: moving the start by 1e-12 m changes
the nominal odometry figure by 9% and 1e-9 m by 140% (docs/ground_truth.md), because the
encoders quantise (a count that flips changes the speed feedback by a whole count). A
single nominal run is one sample of that spread, so the nominal figures here are the
median over ``--realisations`` starts, offset along x by k nanometres (k = 0 .. R-1), with
their range.

``--model`` takes another robot (default the explicit tyre; ``hbe_robocar_contact``:
MuJoCo's contact) and ``--filter`` the filter run as "ekf" (``ekf-scale-state``: the EKF
that updates its gyro scale). Writes convergence.json, convergence.md (the table) and
convergence.png, and prints the table.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

import numpy as np

from ddmr_mj.control.trajectories import BUILTIN
from ddmr_mj.core.options import (
    OneLineParser,
    UsageError,
    atomic_write_text,
    check_out_dir,
    int_at_least,
    read_saved_json,
)
from ddmr_mj.model.calibration import Calibration
from ddmr_mj.model.robot import DEFAULT_MODEL
from ddmr_mj.outputs import plotting
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.simulation import run, run_batch
from ddmr_mj.study.metrics import step_metrics, tracking_metrics
from ddmr_mj.study.stepresponse import step_response

SCENARIOS = ("eight", "flower")
ESTIMATORS = ("truth", "odometry", "ekf")
NANOMETRE = 1e-9


def _steps(text: str) -> list[float]:
    try:
        steps = [float(s) for s in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--steps must be comma-separated seconds, "
                                         f"got {text!r}") from None
    return steps


def measure(step: float, robots: int, realisations: int, model: str | None = None,
            ekf: str = "ekf") -> dict:
    """Every figure of one physics step (the EKF's rows run the estimator ``ekf``)."""
    calib = Calibration.load(model=model, timestep=step)
    st = step_metrics(step_response(model=model, timestep=step))
    out = {"physics_dt_s": step, "chi": calib.effective_track_ratio,
           "rolling_radius_m": calib.effective_wheel_radius, "sideslip_s": calib.sideslip,
           "step_overshoot_percent": max(m["overshoot_percent"] for m in st),
           "step_settling_time_s": max(m["settling_time_s"] for m in st),
           "step_rise_time_s": max(m["rise_time_s"] for m in st)}
    for scenario in SCENARIOS:
        traj = BUILTIN[scenario]()
        for est in ESTIMATORS:
            values = [float(tracking_metrics(run(traj, RunConfig(
                estimator=ekf if est == "ekf" else est, physics_dt=step, model=model,
                initial_offset=(k * NANOMETRE, 0.0, 0.0))
            ).trace)["rms_position_error_m"][0]) for k in range(realisations)]
            out[f"{scenario} nominal {est}"] = {"median_m": float(np.median(values)),
                                                "min_m": min(values), "max_m": max(values)}
        for est in ("odometry", "ekf"):
            trace = run_batch(traj, RunConfig(estimator=ekf if est == "ekf" else est,
                                              perturb=True, physics_dt=step, model=model),
                              list(range(robots))).trace
            rms = tracking_metrics(trace)["rms_position_error_m"]
            out[f"{scenario} perturbed {est}"] = {"median_m": float(np.median(rms)),
                                                  "p95_m": float(np.percentile(rms, 95))}
    return out


def table(rows: list[dict]) -> str:
    keys = [k for k in rows[0] if isinstance(rows[0][k], dict)]
    head = "| figure | " + " | ".join(f"{1e3 * r['physics_dt_s']:g} ms" for r in rows) + " |"
    lines = [head, "| --- |" + " --- |" * len(rows)]
    for name, unit, scale in (("chi", "", 1), ("rolling_radius_m", " (mm)", 1e3),
                              ("sideslip_s", " (s)", 1),
                              ("step_overshoot_percent", " (%)", 1),
                              ("step_settling_time_s", " (s)", 1)):
        lines.append(f"| {name}{unit} | " + " | ".join(f"{scale * r[name]:.4g}" for r in rows)
                     + " |")
    for k in keys:
        cells = []
        for r in rows:
            v = r[k]
            extra = (f" [{100 * v['min_m']:.2f}, {100 * v['max_m']:.2f}]" if "min_m" in v
                     else f" (p95 {100 * v['p95_m']:.2f})")
            cells.append(f"{100 * v['median_m']:.2f}{extra}")
        lines.append(f"| {k} RMS (cm) | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _main(argv: list[str] | None = None) -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=_steps, default=[0.002, 0.001, 0.0005, 0.00025])
    parser.add_argument("--robots", type=int_at_least("--robots", 1), default=32)
    parser.add_argument("--realisations", type=int_at_least("--realisations", 1), default=8)
    parser.add_argument("--out", type=Path, default=Path("experiments/figures/tyre/convergence"))
    parser.add_argument("--model", default=None,
                        help="the robot (default hbe_robocar, the explicit tyre; "
                             "hbe_robocar_contact: MuJoCo's contact)")
    parser.add_argument("--filter", default="ekf",
                        help="the estimator of the EKF rows (default ekf; e.g. ekf-scale-state)")
    parser.add_argument("--replot", action="store_true",
                        help="redraw the PNG and the table from OUT/convergence.json, "
                             "running nothing")
    args = parser.parse_args(argv)
    check_out_dir(args.out)
    if args.replot:
        write_figures(read_saved_json(args.out / "convergence.json"), args.out)
        return
    try:
        RunConfig(estimator=args.filter)  # an unknown filter: one line now
    except ValueError as exc:
        raise UsageError(f"--filter: {exc}") from None
    for step in args.steps:  # every calibration exists, or one line now, not after hours
        Calibration.load(model=args.model, timestep=step)
    rows, walls = [], []
    for step in args.steps:
        t0 = time.perf_counter()
        rows.append(measure(step, args.robots, args.realisations, args.model, args.filter))
        walls.append(time.perf_counter() - t0)
        print(f"{1e3 * step:g} ms done in {walls[-1]:.0f} s", file=sys.stderr, flush=True)
    doc = {"robots": args.robots, "realisations": args.realisations, "rows": rows,
           "wall_time_s": walls, "model": args.model or DEFAULT_MODEL, "filter": args.filter}
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "convergence.json", json.dumps(doc, indent=2) + "\n")
    write_figures(doc, args.out)


def write_figures(doc: dict, out: Path) -> None:
    """convergence.png and convergence.md from the JSON document; prints the table."""
    rows = doc["rows"]
    fig, axes = plotting.figure(1, 2, figsize=(13, 4.8))
    ms = [1e3 * r["physics_dt_s"] for r in rows]
    titles = {"nominal": f"nominal robot: median of {doc['realisations']} starts",
              "perturbed": f"{doc['robots']} perturbed robots: median"}
    for ax, kind in zip(axes, ("nominal", "perturbed"), strict=True):
        for key in rows[0]:
            if isinstance(rows[0][key], dict) and f" {kind} " in key:
                ax.plot(ms, [100 * r[key]["median_m"] for r in rows], "o-",
                        label=key.replace(f" {kind}", ""))
        ax.set_xscale("log")
        ax.set_xticks(ms, [f"{m:g}" for m in ms])
        ax.minorticks_off()
        ax.set_xlabel("physics step (ms), recalibrated at each")
        ax.set_ylabel("RMS tracking error (cm)")
        ax.set_title(titles[kind])
        ax.legend(fontsize=8, frameon=False)
    plotting.save(fig, out / "convergence.png")
    text = table(rows)
    atomic_write_text(out / "convergence.md", text)
    print(text, end="")


if __name__ == "__main__":
    sys.exit(exits.run_main(lambda: _main(None)))
