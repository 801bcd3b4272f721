"""How precisely a Monte Carlo measures the change of its figures when the step is halved.

    python experiments/archive/step_bootstrap.py [--at DIR] [--half DIR] [--resamples 4000]
                                         [--seed 0] [--robots N]

Reads two ``ddmr-mj montecarlo`` studies of the same robots (``runs.csv``; default: the 0.6
headline on MuJoCo's contact at 1 ms and its 0.5 ms re-run, experiments/figures/contact; for
the explicit tyre see experiments/archive/tyre_convergence.py), pairs their rows by
estimator and seed, and prints for each estimator and figure (median RMS and median final
position error) the change of the median and its 95% interval over ``--resamples`` bootstrap
resamples of the robots (numpy Generator seeded by ``--seed``), with the median
robot-by-robot difference and the median and largest robot-by-robot relative change.
``--robots N`` keeps the N lowest seeds. Issue 11, item 1 (docs/ground_truth.md).
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

import numpy as np

from ddmr_mj.core.options import OneLineParser, UsageError, int_at_least

FIGURES = (("rms_position_error_m", "median RMS"), ("final_position_error_m", "median final"))
REPO = Path(__file__).resolve().parents[2]


def _runs(path: Path) -> dict[tuple[str, int], dict]:
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror}") from None
    try:
        return {(r["estimator"], int(r["seed"])): r for r in rows if r["status"] == "ok"}
    except (KeyError, ValueError):
        raise UsageError(f"{path} is not a montecarlo runs.csv") from None


def change(a: np.ndarray, b: np.ndarray, resamples: int, rng: np.random.Generator):
    """The relative change of the median from ``a`` to ``b`` (paired arrays) and its 95%
    bootstrap interval."""
    idx = rng.integers(0, len(a), (resamples, len(a)))
    boot = np.median(b[idx], axis=1) / np.median(a[idx], axis=1) - 1.0
    return (float(np.median(b) / np.median(a) - 1.0),
            float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5)))


def _main(argv: list[str] | None = None) -> None:
    p = OneLineParser(prog="python experiments/archive/step_bootstrap.py",
                      description=__doc__.splitlines()[0])
    p.add_argument("--at", type=Path, default=REPO / "experiments/figures/contact/1ms",
                   help="the study (a directory of SCENARIO/runs.csv) at the default step "
                        "(default: 0.6's headline, on MuJoCo's contact)")
    p.add_argument("--half", type=Path, default=REPO / "experiments/figures/contact/0.5ms",
                   help="the same study at half the step")
    p.add_argument("--resamples", type=int_at_least("--resamples", 100), default=4000)
    p.add_argument("--seed", type=int_at_least("--seed", 0), default=0)
    p.add_argument("--robots", type=int_at_least("--robots", 2), default=None,
                   help="only the N lowest seeds (default: every robot of both studies)")
    args = p.parse_args(argv)
    scenarios = sorted(d.name for d in args.half.iterdir() if (d / "runs.csv").is_file()) \
        if args.half.is_dir() else []
    if not scenarios:
        raise UsageError(f"{args.half} holds no SCENARIO/runs.csv")
    print("| scenario | estimator | figure | default step | half step | change "
          "[95% interval] | median per-robot difference | per-robot relative change, "
          "median · largest |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    rng = np.random.default_rng(args.seed)
    for sc in scenarios:
        at, half = _runs(args.at / sc / "runs.csv"), _runs(args.half / sc / "runs.csv")
        for est in sorted({e for e, _ in half}):
            seeds = sorted(s for e, s in half if e == est and (e, s) in at)[:args.robots]
            if len(seeds) < 2:
                continue
            for key, label in FIGURES:
                try:
                    a = np.array([float(at[est, s][key]) for s in seeds])
                    b = np.array([float(half[est, s][key]) for s in seeds])
                except (KeyError, ValueError):
                    raise UsageError(f"{sc}/runs.csv: no numeric {key} column") from None
                c, lo, hi = change(a, b, args.resamples, rng)
                print(f"| {sc} | {est} | {label} ({len(seeds)} robots) | "
                      f"{100 * np.median(a):.2f} cm | {100 * np.median(b):.2f} cm | "
                      f"{100 * c:+.2f}% [{100 * lo:+.2f}, {100 * hi:+.2f}] | "
                      f"{100 * np.median(b - a):+.2f} cm | "
                      f"{100 * np.median(np.abs(b / a - 1)):.2g}% · "
                      f"{100 * np.max(np.abs(b / a - 1)):.2g}% |")


def main(argv: list[str] | None = None) -> int:
    return exits.run_main(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
