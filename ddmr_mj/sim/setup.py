"""Everything that precedes the loop: the run's size, its reference, its shared models and
its pre-drawn random inputs.

:func:`prepare` turns a trajectory and a :class:`~ddmr_mj.sim.config.RunConfig` into a
:class:`Setup` shared by every robot of a run or a batch: the nominal robot and its
calibration, the reference and feedforward at the high-level instants (checked against
what 12 V can deliver), and the navigation model of the estimators. :class:`Streams` holds
each robot's IMU noise and disturbance torques, drawn from its seed before the loop starts.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import mujoco
import numpy as np

from ddmr_mj.control import lowlevel
from ddmr_mj.control.trajectories import Trajectory, max_wheel_speed_needed, sample_schedule
from ddmr_mj.core.exits import UsageError
from ddmr_mj.estimation import NavModel
from ddmr_mj.model import gyrocal
from ddmr_mj.model.calibration import Calibration
from ddmr_mj.model.gyrocal import believed_sensors
from ddmr_mj.model.perturbation import PerturbationFactors, SeedStreams
from ddmr_mj.model.robot import NominalParameters, RobotIndex, load_model, model_path
from ddmr_mj.sensing.sensors import ImuNoise
from ddmr_mj.sim.config import RunConfig

#: Fraction of the voltage limit's no-load wheel speed a reference may ask for; the rest is left for
#: friction torque and for the feedback's corrections.
WHEEL_SPEED_MARGIN = 0.7


def reference_check(ref, calib: Calibration, params: NominalParameters) -> None:
    """Reject a reference whose wheel speeds exceed what the voltage limit can deliver
    (with margin)."""
    need, when = max_wheel_speed_needed(ref, calib.effective_half_track)
    limit = WHEEL_SPEED_MARGIN * params.no_load_wheel_speed * params.wheel_radius
    if need > limit:
        raise ValueError(
            f"reference needs a wheel speed of {need:.3f} m/s at t = {when:.2f} s; "
            f"{params.voltage_limit:g} V delivers {limit:.3f} m/s with the "
            f"{WHEEL_SPEED_MARGIN:.0%} margin (a slower path: --speed)"
        )


@dataclasses.dataclass
class Setup:
    """What the loop needs, precomputed before it starts (shared by all robots)."""

    params: NominalParameters
    calib: Calibration
    nav: NavModel
    ref: object  # trajectories.Reference at the n_hl + 1 high-level instants
    u_d: np.ndarray  # (n_hl, 2)
    n_hl: int
    per_hl: int  # low-level ticks per high-level tick
    per_ll: int  # physics steps per low-level tick
    ts: float
    t_ll: float
    model: mujoco.MjModel  # the nominal robot
    model_file: Path  # its MJCF

    @property
    def index(self) -> RobotIndex:
        return RobotIndex.from_model(self.model)


#: Share of this machine's available memory that one run (or one batch) may plan to use.
MEMORY_SHARE = 0.5
#: float64 values kept per high-level step: shared by all robots (reference, feedforward,
#: gains, the Riccati recursion), and per robot (the Trace's high-level fields, the
#: pre-drawn IMU noise); per low-level step and robot (the Trace's low-level fields and the
#: disturbance torques; plus qpos when recorded). Over-counted a little, never under.
_SHARED_PER_HL, _ROBOT_PER_HL, _ROBOT_PER_LL = 48, 32, 14


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux ``MemAvailable``), or None."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def planned_bytes(n_hl: int, per_hl: int, robots: int, nq: int = 0,
                  extra_per_hl: int = 0) -> int:
    """Bytes a run of ``n_hl`` high-level steps of ``robots`` robots allocates (``nq``: the
    qpos width when the state is recorded, else 0; ``extra_per_hl``: bytes per step and
    robot that the caller keeps besides, such as a recording encoded in memory)."""
    n_ll = n_hl * per_hl
    return (8 * (n_hl * (_SHARED_PER_HL + robots * _ROBOT_PER_HL)
                 + n_ll * robots * (_ROBOT_PER_LL + nq))
            + n_hl * robots * extra_per_hl)


def check_size(n_hl: int, per_hl: int, robots: int, nq: int = 0, extra_per_hl: int = 0,
               what: str = "the run") -> None:
    """Raise UsageError, before anything is allocated, if a run would not fit in memory."""
    need = planned_bytes(n_hl, per_hl, robots, nq, extra_per_hl)
    avail = available_memory()
    if avail is not None and need > MEMORY_SHARE * avail:
        raise UsageError(
            f"{what} ({n_hl:.3g} control steps x {robots} robot(s)) needs about "
            f"{need / 2**30:.3g} GiB; this machine has {avail / 2**30:.3g} GiB available "
            f"and a run may plan to use {MEMORY_SHARE:.0%} of it: shorten it or use fewer "
            f"robots")


#: More control steps than this (a 20 ms period: 230 days) is no run any machine holds;
#: refused before the count is formed (an infinite or 1e300-step count would overflow).
MAX_CONTROL_STEPS = 10**9


def control_steps(traj: Trajectory, config: RunConfig) -> int:
    """High-level steps of a run: its duration (or the trajectory's) over the period; a
    UsageError if there would be more than :data:`MAX_CONTROL_STEPS`."""
    duration = traj.duration if config.duration is None else config.duration
    steps = duration / config.high_level_period
    if not steps <= MAX_CONTROL_STEPS:
        raise UsageError(f"the run would last {duration:.3g} s, {steps:.3g} control steps of "
                         f"{config.high_level_period * 1e3:g} ms; at most "
                         f"{MAX_CONTROL_STEPS:.0e} steps: shorten it (duration, laps, speed)")
    return max(1, round(steps))


def past_the_end(traj: Trajectory, config: RunConfig) -> str | None:
    """One line if the run's duration goes past the trajectory's end (the robot then stands
    at the goal, and every average of the run is over that time too), else None."""
    # Compared in control steps: a path's duration is seldom a whole number of periods,
    # and a run of its own length (its steps rounded) is not past its end.
    if config.duration is None or round(config.duration / config.high_level_period) <= \
            round(traj.duration / config.high_level_period):
        return None
    return (f"warning: the run lasts {config.duration:g} s, {config.duration - traj.duration:.1f}"
            f" s past the end of {traj.name} ({traj.duration:.2f} s): the robot stands still "
            "for the rest, and the run's averages (the RMS errors) include that time")


def prepare(traj: Trajectory, config: RunConfig, calib: Calibration | None = None,
            robots: int = 1, record_qpos: bool = True, extra_per_hl: int = 0) -> Setup:
    """The nominal robot, its calibration, the reference schedule and the navigation
    model: everything that precedes the loop and is shared by all robots.

    The run's memory is checked first (:func:`check_size`) for ``robots`` robots, so that an
    oversized run is refused before anything large is allocated. ``calib`` overrides the
    calibration file beside the model (the calibration itself uses this).
    """
    nominal = load_model(config.model, config.physics_dt)
    params = NominalParameters.from_model(nominal)
    per_ll = lowlevel.check_period(config.low_level_period, params.timestep, "low-level")
    per_hl_steps = lowlevel.check_period(config.high_level_period, params.timestep,
                                         "high-level")
    if per_hl_steps % per_ll:
        raise ValueError("the high-level period must be a whole multiple of the low-level "
                         "period")
    ts = config.high_level_period
    n_hl = control_steps(traj, config)
    check_size(n_hl, per_hl_steps // per_ll, robots, nominal.nq if record_qpos else 0,
               extra_per_hl)
    calib = calib or Calibration.load(model=config.model, timestep=config.physics_dt
                                      ).check_for(config.model)
    ref, u_d = sample_schedule(traj, ts, n_hl)
    reference_check(ref, calib, params)
    return Setup(
        params=params, calib=calib,
        nav=NavModel.build(params, calib, believed_sensors(config), ts, config.ranges,
                           disturbance_std=(config.disturbance_config.std_nm
                                            if config.disturbed else 0.0),
                           gates=config.gates),
        ref=ref, u_d=u_d, n_hl=n_hl, per_hl=per_hl_steps // per_ll,
        per_ll=per_ll, ts=ts, t_ll=config.low_level_period,
        model=nominal, model_file=model_path(config.model),
    )


@dataclasses.dataclass(frozen=True)
class RobotVariant:
    """How one robot of a batch differs from the batch's config beyond its seed (global
    sensitivity studies draw every robot's uncertainties jointly).

    ``factors`` replaces the perturbation the seed would draw; ``gyro_scale_error`` the
    config's gyro scale error (a fraction); ``disturbance_std_nm`` the level of the
    disturbance torque tau_d (the batch's config must have the disturbance on). None keeps
    the config's. The robot's truth and estimate are then bit for bit those of the single
    run of :meth:`config`; its covariance is that of the batch's filter, which expects the
    batch config's disturbance level in its slip noise (the position block of Q only, so it
    changes P, never the estimate) and the robot's own in its accelerometer's turn noise.
    """

    factors: PerturbationFactors | None = None
    gyro_scale_error: float | None = None
    disturbance_std_nm: float | None = None

    def config(self, base: RunConfig, seed: int) -> RunConfig:
        """The single run this robot equals."""
        changes: dict = {"seed": int(seed)}
        if self.factors is not None:
            changes["factors"] = self.factors
        if self.gyro_scale_error is not None:
            changes["sensors"] = dataclasses.replace(base.sensors,
                                                     gyro_scale_error=self.gyro_scale_error)
        if self.disturbance_std_nm is not None:
            if not base.disturbed:
                raise ValueError("a robot's disturbance level needs the batch's "
                                 "disturbance on")
            changes["disturbance_config"] = dataclasses.replace(
                base.disturbance_config, std_nm=self.disturbance_std_nm)
        return dataclasses.replace(base, **changes)


def robot_configs(config: RunConfig, seeds: list[int],
                  variants: list[RobotVariant] | None = None) -> list[RunConfig]:
    """The single run each robot of a batch equals: ``config`` with robot i's seed, and
    its :class:`RobotVariant` applied if ``variants``."""
    if variants is None:
        return [dataclasses.replace(config, seed=int(s)) for s in seeds]
    if len(variants) != len(seeds):
        raise ValueError(f"run_batch got {len(variants)} variants for {len(seeds)} seeds")
    return [v.config(config, s) for v, s in zip(variants, seeds, strict=True)]


@dataclasses.dataclass(frozen=True)
class Streams:
    """Pre-drawn random inputs of ``n`` robots: IMU noise and disturbance torques."""

    gyro_noise: np.ndarray  # (n, n_hl + 1) bias + white
    accel_noise: np.ndarray  # (n, n_hl + 1)
    torque: np.ndarray  # (n, n_ll, wheels)
    # Each robot's constant IMU errors (zeros in the ideal profile): (n,), (n, 2), (n,), (n,)
    gyro_scale: np.ndarray | None = None
    gyro_misalignment: np.ndarray | None = None
    accel_scale: np.ndarray | None = None
    accel_bias: np.ndarray | None = None
    # Each robot's gyro correction 1 / (1 + s_hat) from its spin calibration (gyrocal).
    gyro_correction: np.ndarray | None = None

    def imu_errors(self, i: int = 0) -> dict[str, float]:
        """Robot ``i``'s constant IMU errors, by name (all zero in the ideal profile): the
        gyro's scale error and roll/pitch leaks, the lateral accelerometer's scale and
        bias."""
        def at(a, *k):
            return 0.0 if a is None else float(a[(i, *k)])

        found = ({} if self.gyro_correction is None else  # the spin calibration's s_hat
                 {"gyro_scale_identified": 1.0 / float(self.gyro_correction[i]) - 1.0})
        return {"gyro_scale_error": at(self.gyro_scale), **found,
                "gyro_misalignment_roll": at(self.gyro_misalignment, 0),
                "gyro_misalignment_pitch": at(self.gyro_misalignment, 1),
                "accel_scale_error": at(self.accel_scale),
                "accel_bias_mps2": at(self.accel_bias)}

    @property
    def has_imu_errors(self) -> bool:
        """True if any robot has a constant IMU error (scale, misalignment, bias)."""
        return any(e is not None and bool(np.any(e)) for e in (
            self.gyro_scale, self.gyro_misalignment, self.accel_scale, self.accel_bias))

    @classmethod
    def draw(cls, setup: Setup, config: RunConfig, seeds: list[int],
             configs: list[RunConfig] | None = None) -> Streams:
        """Each robot's inputs from its seed, under ``config`` or, if given, its own entry
        of ``configs`` (:func:`robot_configs`: a batch whose robots differ)."""
        n_ll = setup.n_hl * setup.per_hl
        wheels = len(setup.index.wheels)
        g, a, tq, imus = [], [], [], []
        for i, seed in enumerate(seeds):
            cfg = config if configs is None else configs[i]
            streams = SeedStreams.from_seed(seed)
            imu = ImuNoise.draw(cfg.sensors, streams.sensors, setup.n_hl + 1, setup.ts,
                                streams.imu)
            imus.append(imu)
            g.append(imu.gyro_bias + imu.gyro_white)
            a.append(imu.accel_white[:, 1])
            if cfg.disturbed:
                tq.append(cfg.disturbance_config.sample(streams.disturbance, n_ll,
                                                        setup.t_ll, wheels))
            else:
                tq.append(np.zeros((n_ll, wheels)))
        calibrated = [config if configs is None else configs[i] for i in range(len(seeds))]
        fixes = (gyrocal.corrections([dataclasses.replace(c, seed=s) for c, s in
                                      zip(calibrated, seeds, strict=True)])
                 if any(c.gyro_calibration for c in calibrated) else None)
        return cls(np.array(g), np.array(a), np.array(tq), gyro_correction=fixes,
                   gyro_scale=np.array([i.gyro_scale for i in imus]),
                   gyro_misalignment=np.array([i.gyro_misalignment for i in imus]),
                   accel_scale=np.array([i.accel_scale[1] for i in imus]),
                   accel_bias=np.array([i.accel_bias[1] for i in imus]))
