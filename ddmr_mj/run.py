"""Command line: ``python -m ddmr_mj.run SCENARIO [options]`` (also ``ddmr-mj``).

Runs one closed-loop scenario on the MuJoCo HBE-RoboCar, prints a summary table, and
optionally writes the figures as JSON. Bad input gives a one-line error and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from ddmr_mj.estimation import ESTIMATORS
from ddmr_mj.highlevel import METHODS, HighLevelConfig
from ddmr_mj.io import (
    OneLineParser,
    UsageError,
    atomic_write_text,
    check_writable,
    fail,
    int_at_least,
    positive_float,
)
from ddmr_mj.robot import PerturbationFactors
from ddmr_mj.trajectories import BUILTIN, WaypointError, waypoints

SCENARIOS = ("square", "eight", "flower", "waypoints", "step")

EXAMPLES = """examples:
  python -m ddmr_mj.run eight --perturb
  python -m ddmr_mj.run flower --estimator odometry --perturb --seed 4 --summary-json s.json
  python -m ddmr_mj.run waypoints --waypoints path.csv --speed 0.1 --estimator truth
"""


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="python -m ddmr_mj.run",
        description="Run one scenario of the adaptive-LQR + EKF study on the MuJoCo "
                    "HBE-RoboCar and print its figures.",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scenario", choices=SCENARIOS, metavar="SCENARIO",
                   help="one of: " + ", ".join(SCENARIOS))
    p.add_argument("--perturb", action="store_true",
                   help="seeded random mass/inertia/wheel-radius factors plus the "
                        "disturbance torque")
    p.add_argument("--mass-scale", type=positive_float("--mass-scale"), default=None,
                   help="explicit mass factor (implies a perturbed robot)")
    p.add_argument("--inertia-scale", type=positive_float("--inertia-scale"), default=None,
                   help="explicit inertia factor")
    p.add_argument("--wheel-radius-scale", type=positive_float("--wheel-radius-scale"),
                   default=None, help="explicit wheel-radius factor")
    p.add_argument("--seed", type=int_at_least("--seed", 0), default=0,
                   help="seed of every random draw (0)")
    p.add_argument("--estimator", choices=ESTIMATORS, default="ekf",
                   help="pose fed back to the controller (default ekf)")
    p.add_argument("--highlevel", choices=METHODS, default="tvlqr",
                   help="high-level gains: tvlqr (backward Riccati recursion, default) or "
                        "frozen (the paper's per-step DARE)")
    p.add_argument("--duration", type=positive_float("--duration"), default=None,
                   help="simulated seconds (default: every lap, to the stop)")
    p.add_argument("--laps", type=int_at_least("--laps", 1), default=1,
                   help="laps of the square, eight or flower in one run (1)")
    p.add_argument("--waypoints", type=Path, default=None,
                   help="CSV with header x,y (metres), for the waypoints scenario")
    p.add_argument("--speed", type=positive_float("--speed"), default=0.1,
                   help="cruise speed for waypoints, m/s (0.1)")
    p.add_argument("--rrd", type=Path, default=None,
                   help="Rerun recording path (default recordings/<scenario>-<estimator>-"
                        "<seed>.rrd)")
    p.add_argument("--no-rrd", action="store_true", help="do not write a recording")
    p.add_argument("--spawn", action="store_true",
                   help="open the Rerun viewer, if one can be started")
    p.add_argument("--connect", metavar="URL", default=None,
                   help="stream live to a running viewer, e.g. "
                        "rerun+http://127.0.0.1:9876/proxy")
    p.add_argument("--summary-json", type=Path, default=None,
                   help="write the figures as JSON to this path")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    return p


def _factors(args) -> PerturbationFactors | None:
    given = [args.mass_scale, args.inertia_scale, args.wheel_radius_scale]
    if all(v is None for v in given):
        return None
    try:
        return PerturbationFactors(*(1.0 if v is None else v for v in given))
    except ValueError as exc:
        raise UsageError(str(exc)) from None


#: Seconds a run must last before its progress bar appears (short runs show none).
PROGRESS_DELAY = 2.0


def _progress(total_steps: int, quiet: bool):
    """A tqdm bar on a terminal, shown only once a run has lasted PROGRESS_DELAY."""
    if quiet or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    # Size from shutil: a terminal that reports 0 x 0 (a pty nobody sized) makes tqdm draw
    # nothing; shutil falls back to 80 x 24.
    size = shutil.get_terminal_size()
    return tqdm(total=total_steps, unit="step", delay=PROGRESS_DELAY, desc="simulating",
                leave=False, file=sys.stderr, ncols=size.columns, nrows=size.lines)


def _step(args, stream: _Stream) -> dict:
    from ddmr_mj import recording
    from ddmr_mj.robot import NominalParameters, load_model, perturb
    from ddmr_mj.simulation import step_metrics, step_response

    factors = _factors(args) or PerturbationFactors()
    t0 = time.perf_counter()
    st = step_response(factors)
    metrics = step_metrics(st)
    rec_path = None
    if stream.wanted:
        stream.output = recording.Output(stream.rrd, args.connect, args.spawn,
                                         layout=recording.step_blueprint())
        recorder = recording.Recorder(stream.output.rec, perturb(factors).model,
                                      NominalParameters.from_model(load_model()),
                                      {"scenario": "step", **factors.as_dict()})
        recorder.send_step(st)
        rec_path = stream.finish(args)
    worst = {
        "overshoot_percent": max(m["overshoot_percent"] for m in metrics),
        "rise_time_s": max(m["rise_time_s"] for m in metrics),
        "settling_time_s": max(m["settling_time_s"] for m in metrics),
        "steady_state_error_mps": max(m["steady_state_error_mps"] for m in metrics),
        "max_abs_voltage_v": max(m["max_abs_voltage_v"] for m in metrics),
    }
    out = {"scenario": "step", **factors.as_dict(), **worst, "steps": metrics,
           "wall_time_s": time.perf_counter() - t0}
    if rec_path is not None:
        out["recording"] = rec_path
    return out


class _Stream:
    """Where the recording goes; ``output`` holds the partial file to remove on failure."""

    def __init__(self, args):
        self.rrd = None if args.no_rrd else (
            args.rrd or Path("recordings") / f"{args.scenario}-{args.estimator}-{args.seed}.rrd")
        self.wanted = self.rrd is not None or args.connect is not None or args.spawn
        self.output = None
        self.default = args.rrd is None

    def check(self) -> None:
        if self.rrd is None:
            return
        if self.rrd.suffix != ".rrd":
            raise UsageError(f"recording path {self.rrd} must end in .rrd")
        if self.default and not self.rrd.parent.exists():
            # recordings/ is made when the run starts; it must be creatable here.
            check_writable(self.rrd.parent)
        else:
            check_writable(self.rrd)

    def finish(self, args) -> str:
        """Close the output, print its warnings; returns where the recording went."""
        self.output.close()
        for warning in self.output.warnings:
            print(f"warning: {' '.join(warning.split())}", file=sys.stderr)
        self.output = None
        return str(self.rrd) if self.rrd else (args.connect or "viewer")

    def discard(self) -> None:
        if self.output is not None:
            self.output.discard()
            self.output = None


def _closed_loop(args, stream: _Stream) -> dict:
    from ddmr_mj import recording
    from ddmr_mj.robot import perturb
    from ddmr_mj.simulation import RunConfig, prepare, run, tracking_metrics

    if args.scenario == "waypoints":
        if args.waypoints is None:
            raise UsageError("the waypoints scenario needs --waypoints FILE")
        try:
            traj = waypoints(args.waypoints, speed=args.speed)
        except WaypointError as exc:
            raise UsageError(str(exc)) from None
    else:
        traj = BUILTIN[args.scenario](laps=args.laps)
    factors = _factors(args)
    config = RunConfig(estimator=args.estimator, duration=args.duration,
                       perturb=args.perturb or factors is not None, factors=factors,
                       disturbance=args.perturb or None, seed=args.seed,
                       highlevel=HighLevelConfig(method=args.highlevel))
    try:
        setup = prepare(traj, config)  # validates the reference before any output
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    n_hl = round((config.duration or traj.duration) / config.high_level_period)
    bar = _progress(n_hl, args.quiet)
    live = {"recorder": None, "sent": 0}

    def progress(j, trace):
        if bar is not None:
            bar.update(j - bar.n)
        if live["recorder"] is not None and j > live["sent"]:
            live["recorder"].send(trace, live["sent"], j - 1)
            live["sent"] = j

    rec = None
    if stream.wanted:
        stream.output = recording.Output(stream.rrd, args.connect, args.spawn)
        rec = stream.output.rec
        if args.connect is not None or args.spawn:
            # Live viewer: the static parts and each chunk as the loop produces it, drawn
            # with the run's own (perturbed) robot.
            live["recorder"] = recording.Recorder(
                rec, perturb(config.robot_factors()).model, setup.params,
                {"scenario": args.scenario, "estimator": args.estimator, "seed": args.seed})
    t0 = time.perf_counter()
    try:
        res = run(traj, config, progress=progress, setup=setup)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    m = {k: float(v[0]) for k, v in tracking_metrics(res.trace).items()}
    summary = {
        "scenario": args.scenario, "estimator": args.estimator, "seed": args.seed,
        "perturbed": not res.factors.is_nominal or config.disturbed,
        **res.factors.as_dict(),
        "duration_s": float(res.trace.t_hl[-1]),
        "physics_dt_s": res.setup.params.timestep,
        "control_dt_s": res.setup.ts,
        **m,
        "wall_time_s": wall,
    }
    if res.trace.stopped:
        summary["stopped"] = res.trace.stopped
    if rec is not None:
        res.scenario = args.scenario
        recorder = live["recorder"] or recording.Recorder(
            rec, res.model, res.setup.params, recording.metadata_for(res))
        recorder.send(res.trace, live["sent"], len(res.trace.t_hl) - 1)
        summary["recording"] = stream.finish(args)
    return summary


def _table(summary: dict) -> str:
    rows = []
    for key, value in summary.items():
        if key == "steps":
            continue
        if isinstance(value, float):
            value = f"{value:.4g}"
        rows.append((key, str(value)))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.no_rrd and args.rrd is not None:
        fail("--rrd and --no-rrd contradict each other")
    stream = _Stream(args)
    try:
        if args.duration is not None and args.scenario == "step":
            raise UsageError("--duration does not apply to the step scenario")
        if args.laps != 1 and args.scenario in ("step", "waypoints"):
            raise UsageError(f"--laps does not apply to the {args.scenario} scenario")
        if args.summary_json is not None:
            check_writable(args.summary_json)
        stream.check()
        if args.scenario == "step":
            summary = _step(args, stream)
        else:
            summary = _closed_loop(args, stream)
    except UsageError as exc:
        stream.discard()
        fail(str(exc))
    except KeyboardInterrupt:
        stream.discard()
        print("error: interrupted before the run started; nothing written", file=sys.stderr)
        return 130
    except BaseException:
        stream.discard()
        raise
    if args.summary_json is not None:
        atomic_write_text(args.summary_json, json.dumps(summary, indent=2,
                                                        default=_json_default) + "\n")
    if not args.quiet:
        print(_table(summary))
    if "stopped" in summary:
        where = f"; wrote what was done to {summary['recording']}" if "recording" in \
            summary else ""
        print(f"error: {summary['stopped']}{where}", file=sys.stderr)
        return 130 if summary["stopped"].startswith("interrupted") else 1
    if not args.quiet and "recording" in summary and stream.rrd is not None:
        print(f"\nreview it: rerun {stream.rrd}")
    return 0


def _json_default(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    raise TypeError(type(value))


if __name__ == "__main__":
    sys.exit(main())
