"""Monte Carlo robustness study: ``python -m ddmr_mj.montecarlo SCENARIO --runs N``.

Run i uses seed ``S + i``: the same perturbation (mass, inertia, wheel radius), disturbance
torque and sensor noise as ``python -m ddmr_mj.run SCENARIO --perturb --seed S+i``, and the
same figures, bit for bit (tested). ``ekf``, ``odometry`` and ``truth`` run as one
``mujoco.batch.Batch`` of N robots with a thread pool; ``ukf`` has no batched filter yet, so
its N runs go one after another.

Outputs in ``--out`` (each written atomically): ``runs.csv`` (one row per run and
estimator), ``summary.json`` (median, mean, p95 and max of every figure per estimator, and
the average NEES of the pose estimate with its 95% chi-square bounds), ``rms.png`` (the
distribution of RMS tracking error per estimator), ``paths.png`` (every true path over the
reference), and with ``--rrd`` one recording with the paths of every run.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np
from scipy import stats

from ddmr_mj.estimation import ESTIMATORS
from ddmr_mj.io import (
    OneLineParser,
    UsageError,
    atomic_write_bytes,
    atomic_write_text,
    check_writable,
    fail,
    int_at_least,
    positive_float,
)
from ddmr_mj.kinematics import wrap_angle
from ddmr_mj.simulation import RunConfig, Trace, run, tracking_metrics
from ddmr_mj.trajectories import BUILTIN

FIGURES = ("rms_position_error_m", "max_position_error_m", "final_position_error_m",
           "rms_heading_error_rad", "rms_estimation_error_m", "mean_belief", "min_belief",
           "max_abs_voltage_v")
BATCHED = ("ekf", "odometry", "truth")


def _estimators(text: str) -> list[str]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise argparse.ArgumentTypeError("--estimators needs at least one name")
    bad = [n for n in names if n not in ESTIMATORS]
    if bad:
        raise argparse.ArgumentTypeError(
            f"unknown estimator {bad[0]!r} in --estimators; choose from {', '.join(ESTIMATORS)}")
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError("--estimators lists a name twice")
    return names


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="python -m ddmr_mj.montecarlo",
                description="Monte Carlo study over seeded perturbed robots.",
                epilog="example:\n  python -m ddmr_mj.montecarlo eight --runs 256 "
                       "--estimators ekf,ukf,odometry --out out/mc-eight",
                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", choices=tuple(BUILTIN), metavar="SCENARIO",
                   help="one of: " + ", ".join(BUILTIN))
    p.add_argument("--runs", type=int_at_least("--runs", 1), required=True,
                   help="perturbed robots per estimator")
    p.add_argument("--estimators", type=_estimators, default=["ekf", "odometry"],
                   help="comma-separated, from: " + ", ".join(ESTIMATORS) +
                        " (default ekf,odometry)")
    p.add_argument("--seed", type=int_at_least("--seed", 0), default=0,
                   help="run i uses seed SEED + i (default 0)")
    p.add_argument("--out", type=Path, default=None,
                   help="output directory (default out/mc-<scenario>)")
    p.add_argument("--threads", type=int_at_least("--threads", 0), default=0,
                   help="batch threads (default: one per CPU)")
    p.add_argument("--duration", type=positive_float("--duration"), default=None,
                   help="simulated seconds (default: every lap, to the stop)")
    p.add_argument("--laps", type=int_at_least("--laps", 1), default=1,
                   help="laps of the trajectory in one run (1)")
    p.add_argument("--rrd", action="store_true", help="also write paths.rrd with every path")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    return p


def nees(trace: Trace) -> np.ndarray:
    """Normalised estimation error squared of the pose, ``(n, n_hl)`` (samples 1..n_hl)."""
    e = trace.est_pose[:, 1:] - trace.true_pose[:, 1:]
    e[..., 2] = wrap_angle(e[..., 2])
    p = trace.p_pose[:, 1:]
    sol = np.linalg.solve(p, e[..., None])[..., 0]
    return np.einsum("...i,...i->...", e, sol)


def nees_summary(values: np.ndarray) -> dict:
    """Average NEES over runs and time with 95% chi-square bounds for ``n`` runs, 3 dof."""
    n = values.shape[0]
    per_time = values.mean(axis=0)
    lo, hi = stats.chi2.ppf([0.025, 0.975], 3 * n) / n
    return {"average_nees": float(per_time.mean()), "dof": 3, "runs": n,
            "bounds_95": [float(lo), float(hi)],
            "fraction_of_time_within_bounds": float(np.mean((per_time >= lo) &
                                                            (per_time <= hi)))}


def _bar(total, quiet, desc):
    if quiet or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    size = shutil.get_terminal_size()  # a 0 x 0 pty would get no bar at all
    return tqdm(total=total, desc=desc, unit="step", file=sys.stderr, leave=False,
                ncols=size.columns, nrows=size.lines)


def study(scenario: str, runs: int, estimators: list[str], seed: int = 0, threads: int = 0,
          duration: float | None = None, quiet: bool = True, laps: int = 1):
    """Run every estimator; returns rows, per-estimator traces and NEES, and wall times."""
    from ddmr_mj.batch import run_batch

    traj = BUILTIN[scenario](laps=laps)
    seeds = list(range(seed, seed + runs))
    rows, traces, walls = [], {}, {}
    for est in estimators:
        cfg = RunConfig(estimator=est, perturb=True, duration=duration)
        t0 = time.perf_counter()
        if est in BATCHED:
            n_hl = round((duration or traj.duration) / cfg.high_level_period)
            bar = _bar(n_hl, quiet, f"{est}: {runs} robots")

            def advance(j, _trace, bar=bar):
                bar.update(j - bar.n)

            try:
                res = run_batch(traj, cfg, seeds, nthread=threads,
                                progress=advance if bar is not None else None)
            finally:
                if bar is not None:
                    bar.close()
            trace, factors = res.trace, res.factors
        else:
            bar = _bar(runs, quiet, f"{est}: runs")
            singles = []
            for s in seeds:
                singles.append(run(traj, dataclasses.replace(cfg, seed=s)))
                if bar is not None:
                    bar.update(1)
            if bar is not None:
                bar.close()
            trace = _stack([r.trace for r in singles])
            factors = [r.factors for r in singles]
        walls[est] = time.perf_counter() - t0
        m = tracking_metrics(trace)
        for i, s in enumerate(seeds):
            rows.append({"seed": s, "estimator": est, **factors[i].as_dict(),
                         **{k: float(m[k][i]) for k in FIGURES}})
        traces[est] = trace
    return rows, traces, walls


def _stack(traces: list[Trace]) -> Trace:
    first = traces[0]
    out = {}
    for f in dataclasses.fields(first):
        v = getattr(first, f.name)
        if f.name in ("t_hl", "t_ll", "ref_pose") or not isinstance(v, np.ndarray):
            out[f.name] = v
        else:
            out[f.name] = np.concatenate([getattr(t, f.name) for t in traces])
    out["qpos"] = None
    return Trace(**out)


def summarise(rows: list[dict], traces: dict) -> dict:
    out = {}
    for est, trace in traces.items():
        mine = [r for r in rows if r["estimator"] == est]
        fig = {}
        for k in FIGURES:
            v = np.array([r[k] for r in mine])
            fig[k] = {"median": float(np.median(v)), "mean": float(np.mean(v)),
                      "p95": float(np.percentile(v, 95)), "max": float(np.max(v))}
        entry = {"runs": len(mine), "figures": fig}
        if est in ("ekf", "ukf"):
            entry["nees"] = nees_summary(nees(trace))
        out[est] = entry
    if "ekf" in out and "odometry" in out:
        out["odometry_over_ekf_median_rms"] = (out["odometry"]["figures"]
                                               ["rms_position_error_m"]["median"] /
                                               out["ekf"]["figures"]["rms_position_error_m"]
                                               ["median"])
    if "ukf" in out and "odometry" in out:
        out["odometry_over_ukf_median_rms"] = (out["odometry"]["figures"]
                                               ["rms_position_error_m"]["median"] /
                                               out["ukf"]["figures"]["rms_position_error_m"]
                                               ["median"])
    return out


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=100)
    return buf.getvalue()


def figures(scenario: str, rows: list[dict], traces: dict) -> dict[str, bytes]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(traces)
    fig, ax = plt.subplots(figsize=(7, 4))
    data = [[100 * r["rms_position_error_m"] for r in rows if r["estimator"] == e]
            for e in names]
    ax.boxplot(data, showfliers=True)
    ax.set_xticks(range(1, len(names) + 1), names)
    ax.set_ylabel("RMS position error (cm)")
    ax.set_title(f"{scenario}: {len(data[0])} perturbed robots per estimator")
    ax.grid(alpha=0.3)
    rms = _png(fig)
    plt.close(fig)
    fig, axes = plt.subplots(1, len(names), figsize=(5 * len(names), 4.5), squeeze=False)
    for ax, e in zip(axes[0], names, strict=True):
        tr = traces[e]
        for i in range(tr.true_pose.shape[0]):
            ax.plot(tr.true_pose[i, :, 0], tr.true_pose[i, :, 1], lw=0.4, alpha=0.3,
                    color="tab:red")
        ax.plot(tr.ref_pose[:, 0], tr.ref_pose[:, 1], "k--", lw=1.2, label="reference")
        ax.set_title(f"{e}: true paths")
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    paths = _png(fig)
    plt.close(fig)
    return {"rms.png": rms, "paths.png": paths}


def write_rrd(path: Path, traces: dict) -> None:
    import rerun as rr

    from ddmr_mj.recording import Output

    out = Output(path, application_id="ddmr_mj_montecarlo")
    rec = out.rec
    for e, tr in traces.items():
        rec.log(f"map/{e}/reference", rr.LineStrips2D([tr.ref_pose[:, :2]],
                                                      colors=[(40, 40, 40)]), static=True)
        strips = [tr.true_pose[i, :, :2] for i in range(tr.true_pose.shape[0])]
        rec.log(f"map/{e}/true", rr.LineStrips2D(strips, radii=0.002), static=True)
    out.close()


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    out = args.out or Path("out") / f"mc-{args.scenario}"
    try:
        if out.exists() and not out.is_dir():
            raise UsageError(f"--out {out} exists and is not a directory")
        probe = out if out.exists() else out.parent
        if args.out is None:  # the default out/mc-<scenario> is made as needed
            while not probe.exists() and probe != probe.parent:
                probe = probe.parent
        elif str(probe) and not probe.exists():
            raise UsageError(f"--out {out}: directory {probe} does not exist")
        check_writable(probe / "runs.csv")
    except UsageError as exc:
        fail(str(exc))
    t0 = time.perf_counter()
    try:
        rows, traces, walls = study(args.scenario, args.runs, args.estimators, args.seed,
                                    args.threads, args.duration, args.quiet, args.laps)
    except KeyboardInterrupt:
        print("error: interrupted; nothing written", file=sys.stderr)
        return 130
    summary = {"scenario": args.scenario, "laps": args.laps, "runs": args.runs,
               "seed": args.seed,
               "seeds": f"{args.seed}..{args.seed + args.runs - 1}",
               "wall_time_s": {k: round(v, 3) for k, v in walls.items()},
               "estimators": summarise(rows, traces)}
    out.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(out / "runs.csv", buf.getvalue())
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    for name, data in figures(args.scenario, rows, traces).items():
        atomic_write_bytes(out / name, data)
    if args.rrd:
        write_rrd(out / "paths.rrd", traces)
    if not args.quiet:
        print(f"{'estimator':>10} {'median RMS cm':>14} {'p95 cm':>8} {'max cm':>8} "
              f"{'ANEES':>8}  bounds")
        for e, s in summary["estimators"].items():
            if not isinstance(s, dict):
                continue
            f = s["figures"]["rms_position_error_m"]
            n = s.get("nees")
            tail = (f"{n['average_nees']:8.2f}  [{n['bounds_95'][0]:.2f}, "
                    f"{n['bounds_95'][1]:.2f}]") if n else ""
            print(f"{e:>10} {100 * f['median']:14.2f} {100 * f['p95']:8.2f} "
                  f"{100 * f['max']:8.2f} {tail}")
        print(f"wrote {out}/ in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
