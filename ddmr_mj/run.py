"""Command line: ``ddmr-mj run SCENARIO [options]`` (also ``python -m ddmr_mj.run``).

Runs one closed-loop scenario on a MuJoCo robot (the HBE-RoboCar unless ``--model``),
prints a summary table, and optionally writes the figures as JSON. Settings come from
``--config FILE`` (TOML, :mod:`ddmr_mj.sim.config`) and the options, which override it. Bad input
gives a one-line error and exit status 2.
"""

from __future__ import annotations

# Only light modules at import: a Ctrl-C while NumPy and MuJoCo load is one line too.
import argparse
import json
import sys
import time
from pathlib import Path

from ddmr_mj.core import exits, report

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()
from ddmr_mj.core.options import (
    MAX_LAPS,
    OneLineParser,
    UsageError,
    atomic_write_text,
    check_distinct,
    check_writable,
    checked_physics_dt,
    int_at_least,
    json_safe,
    positive_float,
    prog_name,
)
from ddmr_mj.core.provenance import environment
from ddmr_mj.outputs.destination import Destination, add_viewer_options, serve

SCENARIOS = ("square", "eight", "flower", "waypoints", "step")

EXAMPLES = """examples:
  python -m ddmr_mj.run eight --perturb
  python -m ddmr_mj.run eight --model husky --estimator odometry
  python -m ddmr_mj.run eight --config run.toml --plugin examples/pure_pursuit.py
  python -m ddmr_mj.run flower --estimator odometry --perturb --seed 4 --summary-json s.json
  python -m ddmr_mj.run waypoints --waypoints path.csv --speed 0.1 --estimator truth
  python -m ddmr_mj.run waypoints --waypoints loop.csv --laps 3   (its last point its first)
"""
#: Cruise speed of the waypoints scenario when --speed is not given (m/s).
DEFAULT_SPEED = 0.1


def build_parser() -> argparse.ArgumentParser:
    from ddmr_mj import __version__
    from ddmr_mj.control.controllers import HIGH_LEVEL, LOW_LEVEL
    from ddmr_mj.control.highlevel import METHODS
    from ddmr_mj.estimation import ESTIMATORS
    from ddmr_mj.model.robot import SHIPPED
    from ddmr_mj.sim import options as opts

    # `ddmr-mj run --help` says ddmr-mj run, `python -m ddmr_mj.run --help` says that.
    prog = prog_name("run", "python -m ddmr_mj.run")
    p = OneLineParser(
        prog=prog,
        description="Run one scenario of the adaptive-LQR + EKF study on a MuJoCo robot "
                    "and print its figures.",
        epilog=EXAMPLES.replace("python -m ddmr_mj.run", prog),
    )
    p.add_argument("--version", action="version", version=f"ddmr_mj {__version__}")
    p.add_argument("scenario", choices=SCENARIOS, metavar="SCENARIO",
                   help="one of: " + ", ".join(SCENARIOS))
    opts.add_robot_options(p, SHIPPED, "TOML file of run settings (the shipped run.toml lists "
                                  "every key: ddmr-mj examples); the options here override it")
    p.add_argument("--perturb", action="store_true",
                   help="seeded random mass/inertia/wheel-radius factors plus the "
                        "disturbance torque")
    p.add_argument("--mass-scale", metavar="F", type=positive_float("--mass-scale"), default=None,
                   help="explicit mass factor (implies a perturbed robot)")
    p.add_argument("--inertia-scale", metavar="F", type=positive_float("--inertia-scale"),
                   default=None,
                   help="explicit inertia factor")
    p.add_argument("--wheel-radius-scale", metavar="F", type=positive_float("--wheel-radius-scale"),
                   default=None, help="explicit wheel-radius factor")
    opts.add_actuator_options(p)
    opts.add_imu_options(p)
    opts.add_gate_option(p)
    opts.add_uncertainty_option(p)
    opts.add_physics_dt_option(p)
    p.add_argument("--seed", metavar="N", type=int_at_least("--seed", 0), default=None,
                   help="seed of every random draw (0)")
    p.add_argument("--estimator", metavar="NAME", choices=ESTIMATORS.names(), default=None,
                   help="pose fed back to the controller (default ekf; `ddmr-mj "
                        "estimators` lists them)")
    p.add_argument("--controller", metavar="NAME", choices=HIGH_LEVEL.names(), default=None,
                   help="high-level controller (default lqr; `ddmr-mj controllers`)")
    p.add_argument("--low-level", metavar="NAME", choices=LOW_LEVEL.names(), default=None,
                   help="low-level controller (default lqr; `ddmr-mj controllers`)")
    p.add_argument("--highlevel", choices=METHODS, default=None,
                   help="lqr's gains: tvlqr (backward Riccati recursion, default) or "
                        "frozen (the paper's per-step DARE)")
    p.add_argument("--duration", metavar="S", type=positive_float("--duration"), default=None,
                   help="simulated seconds, a whole number of 20 ms control periods "
                        "(default: every lap, to the stop)")
    p.add_argument("--laps", metavar="N", type=int_at_least("--laps", 1, MAX_LAPS), default=1,
                   help="laps of the square, eight or flower in one run (1)")
    p.add_argument("--waypoints", metavar="FILE", type=Path, default=None,
                   help="CSV with header x,y (metres), for the waypoints scenario")
    p.add_argument("--speed", metavar="V", type=positive_float("--speed"), default=None,
                   help=f"cruise speed, m/s (waypoints {DEFAULT_SPEED}; a built-in path's own: "
                        "square and eight 0.14, flower 0.10)")
    p.add_argument("--closed", action="store_true",
                   help="the waypoints form a closed loop (as when the last point repeats "
                        "the first); allows --laps")
    p.add_argument("--rrd", metavar="PATH", type=Path, default=None,
                   help="Rerun recording path (default recordings/<scenario>-<estimator>-"
                        "<seed>.rrd)")
    p.add_argument("--no-rrd", action="store_true", help="do not write a recording")
    add_viewer_options(p)
    p.add_argument("--summary-json", metavar="PATH", type=Path, default=None,
                   help="write the figures as JSON to this path")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    return p


#: Seconds a run must last before its progress appears (short runs show none).
PROGRESS_DELAY = 2.0


def _progress(duration_s: float, quiet: bool):
    """Progress in seconds simulated (a bar or lines), or None."""
    if quiet:
        return None
    from ddmr_mj.core.progress import Progress

    return Progress(duration_s, "s simulated", "simulating", delay=PROGRESS_DELAY)


def run_config(args, factors):
    """The run's RunConfig: the --config file's (or the defaults), with the options given
    on the command line on top."""
    import dataclasses

    from ddmr_mj.sim import config as cfg
    from ddmr_mj.sim import options

    base = cfg.from_toml(args.config) if args.config is not None else cfg.RunConfig()
    over = {k: v for k, v in (("estimator", args.estimator), ("controller", args.controller),
                              ("low_level_controller", args.low_level),
                              ("model", args.model), ("duration", args.duration),
                              ("seed", args.seed), ("surface", args.surface),
                              ("gyro_calibration", args.gyro_calibration))
            if v is not None}
    if args.highlevel is not None:
        over["highlevel"] = dataclasses.replace(base.highlevel, method=args.highlevel)
    over["sensors"] = options.sensors_with(base.sensors, args.imu, args.gyro_scale_error)
    over["gates"] = options.gates_with(base.gates, args.gate)
    over["ranges"] = options.ranges_with(base.ranges, args.uncertainty)
    if args.physics_dt is not None:
        over["physics_dt"] = checked_physics_dt(args.physics_dt)
    if args.perturb:
        over["perturb"] = over["disturbance"] = True
    if factors is not None:
        over["factors"], over["perturb"] = factors, True
    try:
        return dataclasses.replace(base, **over)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _step(args, config, stream: Destination) -> dict:
    from ddmr_mj.model.perturbation import PerturbationFactors, perturb
    from ddmr_mj.model.robot import NominalParameters, load_model
    from ddmr_mj.outputs import recording
    from ddmr_mj.sim.options import factors_from_args
    from ddmr_mj.study.metrics import step_metrics
    from ddmr_mj.study.stepresponse import step_response

    factors = factors_from_args(args) or PerturbationFactors()
    t0 = time.perf_counter()
    st = step_response(factors, pole=config.low_level_pole, model=config.model,
                       timestep=config.physics_dt)
    metrics = step_metrics(st)
    worst = {
        "overshoot_percent": max(m["overshoot_percent"] for m in metrics),
        "rise_time_s": max(m["rise_time_s"] for m in metrics),
        "settling_time_s": max(m["settling_time_s"] for m in metrics),
        "steady_state_error_mps": max(m["steady_state_error_mps"] for m in metrics),
        "max_abs_voltage_v": max(m["max_abs_voltage_v"] for m in metrics),
    }
    out = {"scenario": "step", **factors.as_dict(), **worst, "steps": metrics,
           "wall_time_s": time.perf_counter() - t0}

    def record():
        rec = stream.open(layout=recording.step_blueprint())
        recorder = recording.Recorder(rec, perturb(factors, config.model).model,
                                      NominalParameters.from_model(load_model(config.model)),
                                      {"scenario": "step", **factors.as_dict()})
        recorder.send_step(st)
        return stream.finish()

    return out, (record if stream.wanted else None)


def _trajectory(args):
    from ddmr_mj.control.trajectories import WaypointError, builtin, waypoints

    if args.scenario != "waypoints":
        try:
            return builtin(args.scenario, args.laps, args.speed)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    if args.waypoints is None:
        raise UsageError("the waypoints scenario needs --waypoints FILE")
    try:
        return waypoints(args.waypoints, speed=args.speed or DEFAULT_SPEED,
                         closed=args.closed, laps=args.laps)
    except WaypointError as exc:
        raise UsageError(str(exc)) from None


def _closed_loop(args, config, stream: Destination):
    from ddmr_mj.estimation import ESTIMATORS
    from ddmr_mj.model.perturbation import perturb
    from ddmr_mj.model.robot import floor_note
    from ddmr_mj.outputs import recording
    from ddmr_mj.sim.config import as_dict
    from ddmr_mj.sim.setup import prepare
    from ddmr_mj.sim.simulation import run
    from ddmr_mj.sim.size import past_the_end
    from ddmr_mj.study import consistency
    from ddmr_mj.study.metrics import tracking_metrics

    traj = _trajectory(args)
    try:
        # Validates the reference and the run's size (its recording included) before output.
        setup = prepare(traj, config, extra_per_hl=recording.BYTES_PER_CONTROL_STEP
                        if stream.rrd is not None else 0)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    for line in filter(None, (past_the_end(traj, config), floor_note(config.model))):
        print(line, file=sys.stderr)
    bar = _progress(setup.n_hl * setup.ts, args.quiet)
    live = {"recorder": None, "sent": 0}
    layout = recording.blueprint(recording.path_bounds(setup.ref.pose[:, :2]))

    def progress(j, trace):
        if bar is not None:
            bar.update_to(j * setup.ts)
        if live["recorder"] is not None and j > live["sent"]:
            live["recorder"].send(trace, live["sent"], j - 1)
            live["sent"] = j

    if stream.connect is not None or stream.spawn:
        # Live viewer: each chunk as the loop makes it, drawn with the run's own robot.
        rec = stream.open(layout=layout)
        live["recorder"] = recording.Recorder(
            rec, perturb(config.robot_factors(), config.model, config.physics_dt).model,
            setup.params,
            {"scenario": args.scenario, "estimator": config.estimator, "seed": config.seed,
             "model": setup.model_file.name})
    t0 = time.perf_counter()
    try:
        res = run(traj, config, progress=progress, setup=setup)
        if bar is not None:
            bar.update_to(float(res.trace.t_hl[-1]))
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    m = {k: float(v[0]) for k, v in tracking_metrics(res.trace).items()}
    if ESTIMATORS[config.estimator].capabilities.get("nees"):  # a covariance to check
        m.update({k: float(v[0]) for k, v in consistency.per_robot(res.trace).items()})
    summary = {
        "scenario": args.scenario, "model": res.setup.model_file.name,
        "identified_chi": res.setup.calib.effective_track_ratio,
        "estimator": config.estimator, "seed": config.seed,
        "perturbed": not res.factors.is_nominal or config.disturbed,
        **res.factors.as_dict(),
        "duration_s": float(res.trace.t_hl[-1]),
        "physics_dt_s": res.setup.params.timestep,
        "imu": config.sensors.imu_profile,
        **res.imu,
        "control_dt_s": res.setup.ts,
        **m,
        "wall_time_s": wall,
        "config": as_dict(config),
    }
    if res.trace.stopped:
        summary["stopped"] = res.trace.stopped
    elif line := consistency.warning(config.estimator, m, len(res.trace.t_hl) - 1):
        summary["consistency_warning"] = line

    def record():
        if stream.output is None:
            stream.open(layout=layout)
        res.scenario = args.scenario
        recorder = live["recorder"] or recording.Recorder(
            stream.output.rec, res.model, res.setup.params, recording.metadata_for(res))
        recorder.send(res.trace, live["sent"], len(res.trace.t_hl) - 1)
        return stream.finish()

    return summary, (record if stream.wanted else None), res.trace


def _validate(args, stream: Destination) -> None:
    """Every check that needs no simulation, before any work starts."""
    if args.no_rrd and args.rrd is not None:
        raise UsageError("--rrd and --no-rrd contradict each other")
    if args.serve and args.no_rrd:
        raise UsageError("--serve hosts the recording file, and --no-rrd writes none")
    if args.port is not None and not args.serve:
        raise UsageError("--port is the web viewer's, for --serve")
    for given, option in ((args.duration is not None, "--duration"), (args.laps != 1, "--laps")):
        if given and args.scenario == "step":
            raise UsageError(f"{option} does not apply to the step scenario")
    if args.scenario != "waypoints":
        for given, option in ((args.waypoints is not None, "--waypoints"),
                              (args.closed, "--closed")):
            if given:
                raise UsageError(f"{option} applies only to the waypoints scenario")
    check_distinct(**{"--rrd": stream.rrd, "--summary-json": args.summary_json})
    if args.summary_json is not None:
        check_writable(args.summary_json)
    stream.check(other_outputs=args.summary_json is not None)


def _main(argv: list[str] | None) -> int:
    from ddmr_mj.core.registry import load_plugins, plugin_args

    argv = sys.argv[1:] if argv is None else list(argv)
    load_plugins(plugin_args(argv))  # before the parser: plugins add choices to it
    args = build_parser().parse_args(argv)
    from ddmr_mj.sim.options import factors_from_args

    config = run_config(args, factors_from_args(args))
    stream = Destination(args, config.estimator, config.seed)
    try:
        _validate(args, stream)
        if args.scenario == "step":
            (summary, record), trace = _step(args, config, stream), None
        else:
            summary, record, trace = _closed_loop(args, config, stream)
        # The outputs are one step: a signal is held until they are complete, then reported.
        late = None
        try:
            with exits.deferred():
                if record is not None:
                    summary["recording"] = record()
                if args.summary_json is not None:
                    doc = json_safe({**summary, "environment": environment()})
                    atomic_write_text(args.summary_json,
                                      json.dumps(doc, indent=2, allow_nan=False) + "\n")
        except KeyboardInterrupt as exc:
            if not getattr(exc, "held", False):
                raise  # a second signal cut the outputs short: nothing more is written
            late = exc
    finally:
        stream.discard()
    files = " and ".join(str(p) for p in (summary.get("recording"), args.summary_json) if p)
    if late is not None:
        done = f"; wrote {files} (complete)" if files else ""
        print(f"error: {exits.interrupt_word(late)} after the run finished{done}",
              file=sys.stderr)
        return exits.interrupt_code(late)
    if not args.quiet:
        print(report.table(summary))
    if "consistency_warning" in summary:
        print(summary["consistency_warning"], file=sys.stderr)
    partial = f"; wrote what was done to {files}" if files else ""
    if trace is not None and trace.interrupt is not None:
        print(f"error: {summary['stopped']}{partial}", file=sys.stderr)
        return exits.interrupt_code(trace.interrupt)
    if "stopped" in summary:
        print(f"error: robot with seed {config.seed}: {summary['stopped']}{partial}",
              file=sys.stderr)
        return exits.DIVERGED
    if args.serve:
        return serve(stream.rrd, args.port)
    if not args.quiet and "recording" in summary and stream.rrd is not None:
        print(f"\nreview it: rerun {stream.rrd}   (or in a browser: add --serve)")
    return exits.OK


def main(argv: list[str] | None = None) -> int:
    """``python -m ddmr_mj.run``; returns the exit status (see :mod:`ddmr_mj.core.exits`)."""
    return exits.run_main(lambda: _main(argv))


class _RunModule(type(sys)):
    """This module is also the API's :func:`ddmr_mj.api.run`: ``dm.run("eight")``."""

    def __call__(self, *args, **kwargs):
        return __import__("ddmr_mj.api", fromlist=["run"]).run(*args, **kwargs)


sys.modules[__name__].__class__ = _RunModule
if __name__ == "__main__":
    sys.exit(main())
