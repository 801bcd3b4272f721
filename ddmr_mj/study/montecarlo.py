"""Monte Carlo robustness study: ``python -m ddmr_mj.montecarlo SCENARIO --runs N``.

Run i uses seed ``S + i``: the same perturbation (mass, inertia, wheel radius), disturbance
torque and sensor noise as ``python -m ddmr_mj.run SCENARIO --perturb --seed S+i``, and the
same figures, bit for bit (tested). An estimator with a batched implementation in its
registry (``ekf``, ``ukf``, ``odometry``, ``truth``) runs as one ``mujoco.batch.Batch`` of
N robots with a thread pool; one without runs its N robots one after another.

Outputs in ``--out``: ``runs.csv`` (one row per run and estimator, with its ``status``),
``summary.json`` (median, mean, p95 and max of every figure per estimator over the robots
that did not diverge, and the average NEES of the pose estimate with its 95% chi-square
bounds), ``rms.png`` (the distribution of RMS tracking error per estimator), ``paths.png``
(every true path over the reference), and with ``--rrd`` one recording with the paths of
every run.

The outputs are one set, published as a transaction: the study writes them into a hidden
staging directory beside ``--out`` and renames it into place only when every estimator has
finished and every file is written (signals held during the swap). An interrupted study
(Ctrl-C, SIGTERM) leaves the previous complete set untouched, or with ``--keep-partial``
what was finished in ``<out>.partial/``, and exits 130 (143). A robot that diverged is kept
out of the statistics, marked in ``runs.csv`` and listed in ``summary.json``, and the
study exits 1 unless ``--allow-diverged`` is given. The JSON never holds a bare NaN.
"""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import sys
import tempfile
import time
from pathlib import Path

from ddmr_mj.core import exits, report
from ddmr_mj.study import consistency

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()


from ddmr_mj.control.trajectories import builtin
from ddmr_mj.core.options import (
    MAX_LAPS,
    MAX_RUNS,
    OneLineParser,
    UsageError,
    checked_physics_dt,
    int_at_least,
    positive_float,
    prog_name,
)
from ddmr_mj.core.progress import progress_bar
from ddmr_mj.core.provenance import environment
from ddmr_mj.model.robot import floor_note
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.options import (
    add_gate_option,
    add_imu_options,
    add_physics_dt_option,
    add_robot_options,
    add_uncertainty_option,
    estimator_list,
    gates_with,
    ranges_with,
    sensors_with,
)
from ddmr_mj.sim.size import control_steps
from ddmr_mj.study.executors import (
    StudyInterrupted,
    chunked,
    one_batch,
    run_robots,
    study_engine,
)
from ddmr_mj.study.outputs import (  # noqa: F401 -- FIGURES, summarise: where callers look
    FIGURES,
    STUDY_KIND,
    OutputLock,
    _ok,
    check_out,
    publish_dir,
    rows_of,
    summarise,
    write_set,
)

SCENARIOS = ("square", "eight", "flower")
#: Robots per task of a chunked study when --chunk is not given.
DEFAULT_CHUNK = 32


def build_parser() -> argparse.ArgumentParser:
    from ddmr_mj import __version__

    p = OneLineParser(prog=prog_name("montecarlo", "python -m ddmr_mj.montecarlo"),
                      description="Monte Carlo study over seeded perturbed robots.",
                      epilog="example:\n  python -m ddmr_mj.montecarlo eight --runs 256 "
                             "--estimators ekf,ukf,odometry --out out/mc-eight\n")
    p.add_argument("--version", action="version", version=f"ddmr_mj {__version__}")
    p.add_argument("scenario", choices=SCENARIOS, metavar="SCENARIO",
                   help="one of: " + ", ".join(SCENARIOS))
    from ddmr_mj.model.robot import SHIPPED

    add_robot_options(p, SHIPPED, "TOML file of run settings (every robot's; the estimator "
                                  "and the perturbation come from this command)")
    add_imu_options(p)
    add_gate_option(p)
    add_uncertainty_option(p)
    add_physics_dt_option(p)
    p.add_argument("--runs", metavar="N", type=int_at_least("--runs", 1, MAX_RUNS), required=True,
                   help="perturbed robots per estimator")
    p.add_argument("--estimators", metavar="LIST", type=estimator_list, default=["ekf", "odometry"],
                   help="comma-separated estimator names (default ekf,odometry; "
                        "`ddmr-mj estimators` lists them)")
    p.add_argument("--seed", metavar="S", type=int_at_least("--seed", 0), default=0,
                   help="run i uses seed SEED + i (default 0)")
    p.add_argument("--out", metavar="DIR", type=Path, default=None,
                   help="output directory (default out/mc-<scenario>)")
    p.add_argument("--threads", metavar="T", type=int_at_least("--threads", 0), default=0,
                   help="batch threads (default: one per CPU)")
    p.add_argument("--duration", metavar="S", type=positive_float("--duration"), default=None,
                   help="simulated seconds, a whole number of 20 ms control periods "
                        "(default: every lap, to the stop)")
    p.add_argument("--laps", metavar="N", type=int_at_least("--laps", 1, MAX_LAPS), default=1,
                   help="laps of the trajectory in one run (1)")
    p.add_argument("--speed", metavar="V", type=positive_float("--speed"), default=None,
                   help="cruise speed, m/s (default the path's own: square and eight 0.14, "
                        "flower 0.10; a slower robot needs a slower path)")
    p.add_argument("--engine", choices=("local", "dask"), default="local",
                   help="where the robots run: local (this process, default) or dask (a "
                        "LocalCluster on 127.0.0.1, or --scheduler)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="an existing Dask scheduler, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--workers", metavar="W", type=int_at_least("--workers", 1), default=2,
                   help="workers of the LocalCluster (default 2)")
    p.add_argument("--chunk", metavar="N", type=int_at_least("--chunk", 1), default=None,
                   help=f"robots per task (default: all at once locally, {DEFAULT_CHUNK} "
                        "with dask); each finished chunk is kept in OUT.chunks/")
    p.add_argument("--resume", action="store_true",
                   help="finish an interrupted chunked study from OUT.chunks/ (the same "
                        "options, or a one-line refusal)")
    p.add_argument("--rrd", action="store_true", help="also write paths.rrd with every path")
    p.add_argument("--allow-diverged", action="store_true",
                   help="exit 0 even if some robots diverged (they stay marked in runs.csv "
                        "and out of the statistics)")
    p.add_argument("--keep-partial", action="store_true",
                   help="if interrupted, keep what was finished in OUT.partial/ (the "
                        "previous complete set in OUT is never touched)")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    return p


def study(scenario: str, runs: int, estimators: list[str], seed: int = 0, threads: int = 0,
          duration: float | None = None, quiet: bool = True, laps: int = 1,
          base: RunConfig = RunConfig(), engine=None, chunk: int | None = None,
          store=None, speed: float | None = None):
    """Run every estimator; returns rows, per-estimator traces, and wall times.

    A robot that diverges is kept, with ``status`` saying when, and NaN figures. An
    interrupt raises :class:`StudyInterrupted` with the rows and traces that finished
    (the single-run path keeps the robots it completed). ``base`` holds every other
    setting (the robot, the controllers, the noise; from ``--config``). With an ``engine``
    (:mod:`ddmr_mj.study.executors`) the robots run in chunks of ``chunk``, finished chunks kept
    in ``store``; the results are the same bits.
    """

    traj = builtin(scenario, laps, speed)
    seeds = list(range(seed, seed + runs))
    rows, traces, walls = [], {}, {}
    for est in estimators:
        cfg = dataclasses.replace(base, estimator=est, perturb=True, duration=duration)
        t0 = time.perf_counter()
        if engine is not None:
            trace, factors = chunked(est, cfg, seeds, scenario, laps, threads, engine,
                                      store, chunk or runs, quiet, (rows, traces, walls),
                                      speed=speed)
        else:
            batch = one_batch(cfg)
            bar = (progress_bar(control_steps(traj, cfg) * cfg.high_level_period, quiet,
                                f"{est}: {runs} robots at once", "s simulated") if batch else
                   progress_bar(runs, quiet, f"{est}: one robot after another", "runs"))
            try:
                got = run_robots(traj, cfg, seeds, nthread=threads,
                                 step=None if bar is None else bar.update_to)
            finally:
                if bar is not None:
                    bar.close()
            if got.stopped is not None:
                if got.trace is not None:  # keep the robots that finished
                    rows += rows_of(est, seeds[:len(got.factors)], got.factors, got.trace)
                    traces[est] = got.trace
                raise StudyInterrupted(got.interrupt, f"{est}, {got.where}", rows, traces,
                                       walls)
            trace, factors = got.trace, got.factors
        walls[est] = time.perf_counter() - t0
        rows.extend(rows_of(est, seeds, factors, trace))
        traces[est] = trace
    return rows, traces, walls




def _summary(args, rows, traces, walls, complete: bool = True, where: str | None = None):
    doc = {"kind": STUDY_KIND, "complete": complete, "scenario": args.scenario,
           "laps": args.laps, **({} if args.speed is None else {"speed_mps": args.speed}),
           "runs": args.runs, "seed": args.seed,
           "seeds": f"{args.seed}..{args.seed + args.runs - 1}",
           "duration_s": args.duration,
           "diverged": [{"estimator": r["estimator"], "seed": r["seed"], "status": r["status"]}
                        for r in rows if r["status"] != "ok"],
           "estimators": summarise(rows, traces),
           "environment": environment()}
    if getattr(args, "base", None) is not None:
        from ddmr_mj.model.robot import model_path
        from ddmr_mj.sim.config import as_dict
        from ddmr_mj.study.outputs import calibration_set

        doc["model"] = model_path(args.base.model).name
        doc["calibration"] = calibration_set(args.base.model, args.base.physics_dt)
        doc["config"] = as_dict(args.base)  # every robot's, before its seed and estimator
    if where is not None:
        doc["interrupted"] = where
    return doc


def _main(argv: list[str] | None) -> int:
    from ddmr_mj.core.registry import load_plugins, plugin_args

    argv = sys.argv[1:] if argv is None else list(argv)
    load_plugins(plugin_args(argv))  # before the parser: plugins add choices to it
    args = build_parser().parse_args(argv)
    out = args.out or Path("out") / f"mc-{args.scenario}"
    if out.name in ("", ".", ".."):
        raise UsageError(f"--out {out} names no directory of its own: a study replaces its "
                         "--out as a whole; name a new directory, for example --out mc")
    check_out(out, explicit=args.out is not None)
    with OutputLock(out):
        return _study(args, out)


def base_config(args) -> RunConfig:
    """Every robot's configuration before its seed: the ``--config`` file's (or the
    defaults), with the options given on top."""
    from ddmr_mj.sim.config import from_toml

    base = from_toml(args.config) if args.config is not None else RunConfig()
    if args.model is not None:
        base = dataclasses.replace(base, model=args.model)
    base = dataclasses.replace(base, sensors=sensors_with(base.sensors, args.imu,
                                                          args.gyro_scale_error),
                               ranges=ranges_with(base.ranges, args.uncertainty),
                               surface=args.surface or base.surface,
                               gyro_calibration=bool(args.gyro_calibration
                                                     or base.gyro_calibration),
                               gates=gates_with(base.gates, args.gate))
    if args.physics_dt is not None:
        base = dataclasses.replace(base, physics_dt=checked_physics_dt(args.physics_dt))
    return base


def _study(args, out: Path) -> int:
    """The study of ``_main``, with ``out`` locked for this process."""
    from ddmr_mj.sim.size import check_size

    check_out(out, explicit=args.out is not None)  # again, now that no other run writes it
    try:
        base = base_config(args)
        if args.duration is None and base.duration is not None:
            args.duration = base.duration
        cfg = dataclasses.replace(base, perturb=True, duration=args.duration)
        args.base = base
        traj = builtin(args.scenario, args.laps, args.speed)
        if note := floor_note(base.model):
            print(note, file=sys.stderr)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    # Every estimator's traces are kept until the outputs are written.
    check_size(control_steps(traj, cfg), round(cfg.high_level_period / cfg.low_level_period),
               args.runs * len(args.estimators), what="the study")
    t0 = time.perf_counter()
    out.parent.mkdir(parents=True, exist_ok=True)
    engine, chunk, store = study_engine(args, out, base, DEFAULT_CHUNK)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".staging",
                                    dir=out.parent))
    try:
        try:
            rows, traces, walls = study(args.scenario, args.runs, args.estimators, args.seed,
                                        args.threads, args.duration, args.quiet, args.laps,
                                        base, engine, chunk, store, args.speed)
        except StudyInterrupted as stop:
            word = exits.interrupt_word(stop.interrupt)
            kept = ""
            if args.keep_partial:
                partial = out.with_name(out.name + ".partial")
                write_set(staging, _summary(args, stop.rows, stop.traces, stop.walls,
                                            complete=False, where=stop.where),
                          stop.rows, stop.traces, args.scenario, args.rrd)
                publish_dir(staging, partial)
                kept = f"; what was finished is in {partial}/"
            print(f"error: {word} ({stop.where}); {out} was not changed{kept}",
                  file=sys.stderr)
            return exits.interrupt_code(stop.interrupt)
        summary = _summary(args, rows, traces, walls)
        timing = {"wall_time_s": {k: round(v, 3) for k, v in walls.items()},
                  "engine": args.engine, "chunk": args.chunk}
        try:
            write_set(staging, summary, rows, traces, args.scenario, args.rrd, timing=timing)
        except UsageError as exc:  # a full disk: name the destination, not the staging
            raise UsageError(f"{exc}; the study was not written and {out} was not "
                             "changed") from None
        try:
            publish_dir(staging, out)
        except KeyboardInterrupt as exc:
            if not getattr(exc, "held", False):
                raise
            print(f"error: {exits.interrupt_word(exc)} after the study was written; wrote "
                  f"{out}/ (complete)", file=sys.stderr)
            return exits.interrupt_code(exc)
        finally:
            if store is not None and out.exists() and not staging.exists():
                shutil.rmtree(store.root, ignore_errors=True)  # the set is whole
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        if engine is not None:
            engine.close()
    if not args.quiet:
        report.study_table(summary)
        print(f"wrote {out}/ in {time.perf_counter() - t0:.1f} s:\n{report.study_files(out)}")
    for est, entry in summary["estimators"].items():
        if line := overconfidence_warning(est, entry, out):
            print(line, file=sys.stderr)
    bad = summary["diverged"]
    if bad:
        listed, more = _diverged_list(bad), ""
        if args.allow_diverged:
            print(f"warning: {len(bad)} robot(s) diverged ({listed}{more}); they are marked "
                  f"in {out}/runs.csv and left out of the statistics", file=sys.stderr)
        else:
            print(f"error: {len(bad)} robot(s) diverged: {listed}{more}; marked in "
                  f"{out}/runs.csv and left out of the statistics (--allow-diverged to "
                  f"accept)", file=sys.stderr)
            return exits.DIVERGED
    return exits.OK


def overconfidence_warning(est: str, entry, out: Path) -> str | None:
    """The warning line for an estimator whose summary ``entry`` counts overconfident
    robots, out of the robots that did not diverge; None if it counts none."""
    if not (isinstance(entry, dict) and entry.get("overconfident")):
        return None
    return (f"warning: the {est} filter is overconfident on {entry['overconfident']} of "
            f"{entry['runs'] - entry['diverged']} robots (an average NIS or NEES above "
            f"{consistency.TOLERANCE:g} times its degrees of freedom); the "
            f"overconfident column of {out}/runs.csv marks them")


def _diverged_list(bad: list[dict], groups: int = 3, seeds: int = 6) -> str:
    """The diverged robots, one group per estimator and status: ``ekf seeds 1, 3 diverged
    at t = 1.000 s (why)``, at most ``groups`` groups of ``seeds`` seeds each."""
    grouped: dict[tuple[str, str], list[int]] = {}
    for b in bad:
        grouped.setdefault((b["estimator"], b["status"]), []).append(b["seed"])
    parts = []
    for (est, status), ss in list(grouped.items())[:groups]:
        shown = ", ".join(map(str, ss[:seeds])) + (f" and {len(ss) - seeds} more"
                                                    if len(ss) > seeds else "")
        parts.append(f"{est} seed{'s' if len(ss) > 1 else ''} {shown} {status}")
    rest = len(grouped) - groups
    return "; ".join(parts) + (f"; and {rest} other group(s) in runs.csv" if rest > 0 else "")


def main(argv: list[str] | None = None) -> int:
    """``python -m ddmr_mj.montecarlo``; returns the exit status (see :mod:`ddmr_mj.core.exits`)."""
    return exits.run_main(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
