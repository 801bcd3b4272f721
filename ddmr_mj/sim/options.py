"""The command-line options of the commands that run robots, in one place: each ``add_*``
adds a group of options to a parser, each ``*_with`` (and :func:`factors_from_args`) turns
their parsed values into the run's configuration (:class:`~ddmr_mj.sim.config.RunConfig`).
The argument types they use (fractions, positive numbers, the physics step) are in
:mod:`ddmr_mj.core.options`."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from ddmr_mj.core.exits import UsageError
from ddmr_mj.core.options import fraction, positive_float, side_factors
from ddmr_mj.estimation.gates import GateConfig, threshold_for
from ddmr_mj.model.ground import SURFACES
from ddmr_mj.model.perturbation import MAX_ASYMMETRY, PerturbationFactors, PerturbationRanges
from ddmr_mj.sensing.sensors import DEFAULT_IMU, IMU_PROFILES


def add_robot_options(parser: argparse.ArgumentParser, shipped, config_help: str | None = None,
                      plugins: bool = True) -> None:
    """The options that choose the robot (``--model``), the settings file (``--config``, if
    ``config_help`` is given) and plugins (``--plugin``), the same on every command."""
    parser.add_argument("--model", metavar="PATH", default=None,
                        help="the robot: an MJCF following docs/robots.md, or a shipped "
                             "robot (" + ", ".join(shipped) + "); default hbe_robocar")
    if config_help is not None:
        parser.add_argument("--config", metavar="FILE", type=Path, default=None,
                            help=config_help)
    if plugins:
        parser.add_argument("--plugin", metavar="MODULE", action="append", default=[],
                            help="import a module or .py file that registers estimators "
                                 "or controllers (repeatable)")

def add_physics_dt_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--physics-dt", metavar="S", type=positive_float("--physics-dt"),
                        default=None,
                        help="physics step in seconds instead of the MJCF's (e.g. 0.0005); "
                             "a whole fraction of 10 ms, with its own calibration file")

def add_actuator_options(parser: argparse.ArgumentParser) -> None:
    """Explicit left/right asymmetry and motor factors of one run (like ``--mass-scale``)."""
    parser.add_argument("--wheel-radius-asymmetry", metavar="A", default=None,
                        type=fraction("--wheel-radius-asymmetry", MAX_ASYMMETRY),
                        help="right wheels' radius (1 + A) times the left ones', |A| < "
                             f"{MAX_ASYMMETRY:g} (0.01 for 1%%)")
    parser.add_argument("--motor-constant-scale", metavar="F[,L]", default=None,
                        type=side_factors("--motor-constant-scale"),
                        help="explicit dcmotor K factor: both sides, or right,left")
    parser.add_argument("--resistance-scale", metavar="F[,L]", default=None,
                        type=side_factors("--resistance-scale"),
                        help="explicit dcmotor resistance factor: both sides, or right,left")


def factors_from_args(args) -> PerturbationFactors | None:
    """The explicit perturbation factors given as options (``--mass-scale`` ...), or None."""
    given = {"mass_scale": args.mass_scale, "inertia_scale": args.inertia_scale,
             "wheel_radius_scale": args.wheel_radius_scale,
             "wheel_radius_asymmetry": args.wheel_radius_asymmetry}
    for option, name in ((args.motor_constant_scale, "motor_constant"),
                         (args.resistance_scale, "resistance")):
        if option is not None:
            given[f"{name}_right_scale"], given[f"{name}_left_scale"] = option
    given = {k: v for k, v in given.items() if v is not None}
    if not given:
        return None
    try:
        return PerturbationFactors(**given)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def add_imu_options(parser) -> None:
    """``--imu`` and ``--gyro-scale-error``, for every command that runs robots."""
    parser.add_argument("--imu", choices=tuple(IMU_PROFILES), default=None,
                        help=f"IMU error model (default {DEFAULT_IMU}; ideal: white noise "
                             "and bias only)")
    parser.add_argument("--gyro-scale-error", metavar="F", type=fraction("--gyro-scale-error"),
                        default=None,
                        help="the gyro's scale-factor error for every robot, a fraction "
                             "(0.01 for +1%%), in place of the profile's draw")
    parser.add_argument("--gyro-calibration", action="store_true", default=None,
                        help="calibrate each robot's gyro scale by a spin in place both ways "
                             "before its run (about 1 s of computing per robot)")


def sensors_with(sensors, imu: str | None, gyro_scale_error: float | None):
    """``sensors`` (a SensorConfig) with the ``--imu`` profile's error terms and the
    ``--gyro-scale-error`` override applied (each only if given)."""
    over = dict(IMU_PROFILES[imu]) if imu is not None else {}  # every error field
    if gyro_scale_error is not None:
        over["gyro_scale_error"] = gyro_scale_error
    return dataclasses.replace(sensors, **over) if over else sensors


def estimator_list(text: str) -> list[str]:
    """``--estimators``' argument type: registered names, comma-separated, each once."""
    from ddmr_mj.estimation import ESTIMATORS

    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise argparse.ArgumentTypeError("--estimators needs at least one name")
    bad = [n for n in names if n not in ESTIMATORS]
    if bad:
        raise argparse.ArgumentTypeError(
            f"unknown estimator {bad[0]!r} in --estimators; `ddmr-mj estimators` lists "
            f"the {len(ESTIMATORS.names())} there are")
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError("--estimators lists a name twice")
    return names


def add_gate_option(parser) -> None:
    """``--gate P``: both innovation gates at the chi-square probability P."""
    parser.add_argument("--gate", metavar="P", type=fraction("--gate", 1.0), default=None,
                        help="reject a gyro or accelerometer reading whose NIS a consistent "
                             "filter would exceed with probability 1 - P (0.999: NIS 10.83); "
                             "default: the config file's [gates], else none")


def gates_with(gates: GateConfig, probability: float | None) -> GateConfig:
    """``gates``, or both gates at ``probability`` (``--gate``) if given."""
    if probability is None:
        return gates
    if not probability > 0:
        raise UsageError(f"--gate must be a probability in (0, 1), got {probability:g}")
    nis = threshold_for(probability)
    return GateConfig(gyro_nis=nis, accel_nis=nis)


#: ``--uncertainty``: the perturbation ranges of a perturbed robot.
UNCERTAINTIES = {"extended": PerturbationRanges.extended, "paper": PerturbationRanges.paper,
                 "ground": PerturbationRanges.ground}


def add_surface_option(parser) -> None:
    """``--surface``, for every command that runs robots."""
    parser.add_argument("--surface", choices=tuple(SURFACES), default=None, metavar="NAME",
                        help="the floor under the simulated robot: "
                             + "; ".join(f"{k} ({v.about})" for k, v in SURFACES.items())
                             + " (default model; the filter keeps the model's calibration)")


def add_uncertainty_option(parser) -> None:
    """``--uncertainty``, for every command that perturbs robots."""
    parser.add_argument("--uncertainty", choices=tuple(UNCERTAINTIES), default=None,
                        help="what a perturbed robot's draw varies (default extended: "
                             "mass, inertia +-20%%, wheel radius +-5%%, left/right radius "
                             "asymmetry +-0.5%%, motor constant and resistance +-10%% per "
                             "side; paper: the first three only; ground: extended and the "
                             "floor's friction +-20%%, each wheel's +-5%%, its anisotropy and "
                             "the centre of mass, docs/ground_truth.md)")
    add_surface_option(parser)


def ranges_with(ranges, uncertainty: str | None):
    """``ranges`` (a PerturbationRanges), or the ``--uncertainty`` preset if given."""
    return ranges if uncertainty is None else UNCERTAINTIES[uncertainty]()
