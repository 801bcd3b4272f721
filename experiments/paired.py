"""Two studies of the same robots compared: medians with bootstrap intervals, and the
paired difference.

    python experiments/paired.py A/runs.csv B/runs.csv [--estimator ekf] [--estimator-b E]
        [--figure rms_position_error_m] [--resamples 10000] [--seed 0]

The two studies must hold the same seeds (a study and its variant: another option, the
same robots; ``--estimator-b`` compares another estimator of B's, default the same). Prints
each study's median over its robots that did not diverge in either,
with its 95% percentile-bootstrap interval, and the median of the paired differences B - A
and of the ratios B / A, each with its interval (the robots resampled together, so the
interval is the paired one). Resampling draws from ``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from ddmr_mj.core import exits
from ddmr_mj.study.metrics import bootstrap_interval as interval


def _rows(path: Path, estimator: str, figure: str) -> dict[int, float]:
    try:
        with path.open(encoding="utf-8", newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as exc:
        raise exits.UsageError(f"{path}: {exc.strerror or exc}") from None
    mine = [r for r in rows if r.get("estimator") == estimator]
    if not mine:
        raise exits.UsageError(f"{path} has no rows of estimator {estimator!r}")
    if figure not in mine[0]:
        raise exits.UsageError(f"{path} has no column {figure!r}")
    return {int(r["seed"]): float(r[figure]) for r in mine if r["status"] == "ok"}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("a", type=Path)
    ap.add_argument("b", type=Path)
    ap.add_argument("--estimator", default="ekf")
    ap.add_argument("--estimator-b", default=None, help="B's estimator (default --estimator)")
    ap.add_argument("--figure", default="rms_position_error_m")
    ap.add_argument("--resamples", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.resamples < 100:
        raise exits.UsageError("--resamples must be at least 100")
    a = _rows(args.a, args.estimator, args.figure)
    b = _rows(args.b, args.estimator_b or args.estimator, args.figure)
    seeds = sorted(set(a) & set(b))
    if len(seeds) < 2:
        raise exits.UsageError("the two studies share fewer than 2 robots")
    va, vb = np.array([a[s] for s in seeds]), np.array([b[s] for s in seeds])
    rng = np.random.default_rng(args.seed)
    for name, v in ((args.a, va), (args.b, vb)):
        m, lo, hi = interval(v, rng, args.resamples)
        print(f"{name}: median {args.figure} {m:.6g} [{lo:.6g}, {hi:.6g}]")
    pairs = np.stack([va, vb], axis=1)
    m, lo, hi = interval(pairs, rng, args.resamples, lambda p: np.median(p[:, 1] - p[:, 0]))
    print(f"paired B - A: median {m:.6g} [{lo:.6g}, {hi:.6g}]")
    m, lo, hi = interval(pairs, rng, args.resamples, lambda p: np.median(p[:, 1] / p[:, 0]))
    print(f"paired B / A: median {m:.4f} [{lo:.4f}, {hi:.4f}]  ({len(seeds)} robots "
          f"in both; {len(set(a) ^ set(b))} in one only)")
    return exits.OK


if __name__ == "__main__":
    sys.exit(exits.run_main(lambda: main()))
