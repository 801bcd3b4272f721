"""A filter's per-step consistency when the physics step is halved, robot by robot.

    python experiments/step_nees.py [--scenario flower] [--runs 256] [--estimator ekf]
        [--steps 0.001,0.0005] [--resamples 4000] [--model NAME]
        [--out experiments/figures/tyre/step_nees]

Issue 11, item 1 (docs/ground_truth.md, "0.7"). The same perturbed robots (seeds
0..runs-1, the defaults) at two physics steps, each with its own calibration: the pose,
position and heading NEES and the gyro's NIS averaged over the robots and the lap, the
change of each with a 95% bootstrap interval over the robots (``--resamples``, numpy
Generator seeded 0), the median robot's change of its own heading NEES, and the heading
NEES over each tenth of the lap. A Monte Carlo's summary gives only the averages; this
says whether their change is sampling noise and where in the lap it sits. Writes
step_nees.md and step_nees.json into ``--out`` and prints the table.
"""

from __future__ import annotations

import json
import sys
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
    check_writable,
    checked_physics_dt,
    int_at_least,
)
from ddmr_mj.model.calibration import Calibration
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.simulation import run_batch
from ddmr_mj.study.metrics import nees, nees_components

TENTHS = 10


def measure(scenario: str, runs: int, estimator: str, step: float,
            model: str | None = None) -> dict[str, np.ndarray]:
    """Per robot and high-level step: the pose, position and heading NEES and gyro NIS."""
    cfg = RunConfig(estimator=estimator, perturb=True, physics_dt=step, model=model)
    tr = run_batch(BUILTIN[scenario](), cfg, list(range(runs)), nthread=2).trace
    position, heading = nees_components(tr)
    return {"pose": nees(tr), "position": position, "heading": heading,
            "gyro NIS": np.asarray(tr.nis[..., 0], dtype=float)[:, 1:]}


def compare(a: dict, b: dict, resamples: int) -> dict:
    """The change of each average from ``a`` to ``b`` (paired robots), its bootstrap
    interval, the median per-robot change, and the heading NEES per tenth of the lap."""
    rng = np.random.default_rng(0)
    n = len(a["pose"])
    idx = rng.integers(0, n, (resamples, n))
    out = {}
    for key in a:
        ra, rb = np.nanmean(a[key], axis=1), np.nanmean(b[key], axis=1)
        boot = rb[idx].mean(axis=1) / ra[idx].mean(axis=1) - 1.0
        out[key] = {"at": float(ra.mean()), "half": float(rb.mean()),
                    "change": float(rb.mean() / ra.mean() - 1.0),
                    "interval_95": [float(np.percentile(boot, 2.5)),
                                    float(np.percentile(boot, 97.5))],
                    "median_robot_change": float(np.median(rb / ra) - 1.0)}
    steps = a["heading"].shape[1]
    out["heading_by_tenth"] = [
        [float(x["heading"][:, k * steps // TENTHS:(k + 1) * steps // TENTHS].mean())
         for x in (a, b)] for k in range(TENTHS)]
    return out


def table(doc: dict) -> str:
    at, half = (f"{1e3 * s:g} ms" for s in doc["steps"])
    lines = [f"{doc['scenario']}, `{doc['estimator']}`, {doc['runs']} robots: averages over "
             f"the robots and the lap at {at} and {half}. `python experiments/step_nees.py "
             f"--scenario {doc['scenario']} --runs {doc['runs']} --estimator "
             f"{doc['estimator']}`.", "",
             f"| figure | {at} | {half} | change [95% interval] | median robot's change |",
             "| --- | --- | --- | --- | --- |"]
    for key, r in doc["figures"].items():
        if key == "heading_by_tenth":
            continue
        lo, hi = r["interval_95"]
        lines.append(f"| {key} | {r['at']:.3f} | {r['half']:.3f} | {100 * r['change']:+.1f}% "
                     f"[{100 * lo:+.1f}, {100 * hi:+.1f}] | "
                     f"{100 * r['median_robot_change']:+.1f}% |")
    lines += ["", f"| tenth of the lap | heading NEES, {at} | {half} | change |",
              "| --- | --- | --- | --- |"]
    for k, (x, y) in enumerate(doc["figures"]["heading_by_tenth"]):
        lines.append(f"| {k + 1} | {x:.3f} | {y:.3f} | {100 * (y / x - 1):+.1f}% |")
    return "\n".join(lines) + "\n"


def _main(argv: list[str] | None = None) -> None:
    from ddmr_mj.estimation import ESTIMATORS

    p = OneLineParser(prog="python experiments/step_nees.py",
                      description=__doc__.splitlines()[0])
    p.add_argument("--scenario", choices=("eight", "flower", "square"), default="flower")
    p.add_argument("--runs", type=int_at_least("--runs", 2), default=256)
    p.add_argument("--estimator", default="ekf")
    p.add_argument("--steps", default="0.001,0.0005",
                   help="the default step and the halved one, seconds (0.001,0.0005)")
    p.add_argument("--resamples", type=int_at_least("--resamples", 100), default=4000)
    p.add_argument("--model", default=None, metavar="NAME",
                   help="the robot (default the default robot), calibrated at both steps")
    p.add_argument("--out", type=Path, default=Path("experiments/figures/tyre/step_nees"))
    args = p.parse_args(argv)
    if args.estimator not in ESTIMATORS.having("nees"):
        raise UsageError(f"--estimator {args.estimator}: not a filter with a covariance; "
                         f"choose from {', '.join(ESTIMATORS.having('nees'))}")
    try:
        steps = [checked_physics_dt(float(s)) for s in args.steps.split(",")]
    except ValueError:
        raise UsageError(f"--steps: two steps in seconds, as 0.001,0.0005, not "
                         f"{args.steps!r}") from None
    if len(steps) != 2:
        raise UsageError(f"--steps: two steps, not {len(steps)}")
    for s in steps:
        Calibration.load(model=args.model, timestep=s)  # a missing one: one line, now
    check_out_dir(args.out)
    if args.out.is_dir():
        for name in ("step_nees.md", "step_nees.json"):
            check_writable(args.out / name)
    a, b = (measure(args.scenario, args.runs, args.estimator, s, args.model) for s in steps)
    doc = {"scenario": args.scenario, "runs": args.runs, "estimator": args.estimator,
           "model": args.model,
           "steps": steps, "figures": compare(a, b, args.resamples)}
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "step_nees.json", json.dumps(doc, indent=2) + "\n")
    text = table(doc)
    atomic_write_text(args.out / "step_nees.md", text)
    print(text, end="")


def main(argv: list[str] | None = None) -> int:
    return exits.run_main(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
