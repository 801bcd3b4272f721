"""How a chunked study scales with Dask workers on this machine.

    python benchmarks/engines.py [--runs 64] [--chunk 16] [--duration 20]

Runs the same EKF study of the eight (``--runs`` perturbed robots, ``--duration`` simulated
seconds) four ways: one local batch (the default), local chunks, and Dask LocalClusters of
1 and 2 worker processes with the same chunks (one MuJoCo thread per task). Prints each
wall time and its ratio to the local batch, checks that every way wrote the same bytes,
and exits 0.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

from ddmr_mj.study import montecarlo


def study(out: Path, args, extra: list[str]) -> float:
    t0 = time.perf_counter()
    code = montecarlo.main(["eight", "--runs", str(args.runs), "--duration", str(args.duration),
                            "--estimators", "ekf", "--quiet", "--threads", "1", "--out",
                            str(out), *extra])
    if code != 0:
        raise SystemExit(f"the study failed with exit {code}")
    return time.perf_counter() - t0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=64)
    p.add_argument("--chunk", type=int, default=16)
    p.add_argument("--duration", type=float, default=20.0)
    args = p.parse_args()
    ways = {"local, one batch": [],
            f"local, chunks of {args.chunk}": ["--chunk", str(args.chunk)],
            "dask, 1 worker": ["--engine", "dask", "--workers", "1", "--chunk", str(args.chunk)],
            "dask, 2 workers": ["--engine", "dask", "--workers", "2", "--chunk",
                                str(args.chunk)]}
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
          f"{args.runs} robots x {args.duration:g} s of the eight, EKF")
    with tempfile.TemporaryDirectory() as tmp:
        walls, files = {}, {}
        for i, (name, extra) in enumerate(ways.items()):
            out = Path(tmp) / f"mc{i}"
            walls[name] = study(out, args, extra)
            files[name] = [(out / f).read_bytes() for f in ("runs.csv", "summary.json")]
        base = walls["local, one batch"]
        for name, wall in walls.items():
            print(f"  {name:<22} {wall:7.1f} s   x{wall / base:.2f}")
        same = all(f == files["local, one batch"] for f in files.values())
        print(f"  runs.csv and summary.json identical in all four: {same}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
