"""Sensor models: quantised wheel encoders, an integrating IMU, and their noise.

MuJoCo adds no sensor noise (the MJCF ``noise`` attribute is metadata only), so this module
adds it. Every noise sample is drawn up front from an explicit ``numpy.random.Generator``
into arrays, which keeps the control loop free of random draws and makes a run, and every
simulation of a batch, reproducible bit for bit.

The encoder quantiser (:meth:`Encoders.counts`) and the integrating IMU
(:func:`integrating_imu`) are the only ones in the package: the closed loop, the step
response and the calibration all read their sensors through them.

The IMU integrates over its sample period Ts, as strapdown IMUs that output delta-theta and
delta-v do: gyro = mean yaw rate, accelerometer = mean lateral specific force. (The
instantaneous MuJoCo ``accelerometer`` carries the rigid-contact impulses of the wheels,
0.75 m/s^2 RMS on the eight against a 0.034 m/s^2 centripetal signal; a real IMU's low-pass
filter removes them, and so does this average.)
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ddmr_mj.core.numbers import VectorOps, first_order

#: The largest value each noise or error term may take: a hundred times the worst consumer
#: MEMS part's, or its full scale (an ADC step above it reads nothing but zero). The
#: MPU-6050 (the defaults): 1.75e-4 rad/s/sqrt(Hz), 2e-5 rad/s/sqrt(s), 1e-3 rad/s,
#: 3.9e-3 m/s^2/sqrt(Hz); its full scales 4.4 rad/s and 19.6 m/s^2.
SENSOR_LIMITS = {"gyro_noise_density": 0.1, "gyro_bias_walk": 0.01, "gyro_bias_init_std": 0.5,
                 "accel_noise_density": 1.0, "gyro_scale_std": 0.2,
                 "gyro_misalignment_std": 0.2, "gyro_bias_instability": 0.5,
                 "gyro_quantum": 0.1, "accel_bias_std": 2.0, "accel_scale_std": 0.2,
                 "accel_quantum": 1.0}


@dataclasses.dataclass(frozen=True)
class SensorConfig:
    """Noise levels of the robot's sensors (all noise sources in one place).

    Attributes
    ----------
    encoder_counts_per_motor_rev : None (default) for the robot's own, read from its MJCF
        (650 for the HBE-RoboCar, from its public example code); a number overrides it.
        Counts per wheel revolution are this times the gear ratio.
    gyro_noise_density : z-rate white noise, rad/s/sqrt(Hz). Default 1.75e-4 (0.01 deg/s/
        sqrt(Hz)), twice the MPU-6050 datasheet's 0.005 deg/s/sqrt(Hz), for a cheap IMU on
        a vibrating chassis. Per-sample std at period dt is density / sqrt(dt).
    gyro_bias_walk : bias random walk, rad/s/sqrt(s). Default 2e-5 (about 4 deg/h after one
        hour; MEMS consumer gyros list 5 to 20 deg/h bias instability).
    gyro_bias_init_std : std of the turn-on bias left after a standstill calibration, rad/s.
        Default 1e-3 (0.06 deg/s).
    accel_noise_density : white noise on each axis, m/s^2/sqrt(Hz). Default 3.9e-3
        (400 ug/sqrt(Hz), the MPU-6050 datasheet value).

    The error terms below default to the ``mpu6050`` profile (datasheet-based values,
    docs/assumptions.md lists the reasoning) and are all zero in the
    ``ideal`` profile (the white noise and bias above only): ``SensorConfig.profile("ideal")``.
    Every robot draws its unit's constant errors from its seed's own IMU stream (so that
    they do not depend on the run's length) and the bias instability from its sensor
    stream after the noise above, so that a seed's white noise and bias are the same
    under every profile.

    gyro_scale_std : std of the gyro's scale-factor error (a fraction; the gyro reads
        ``(1 + s)`` times the true rate).
    gyro_scale_error : a fixed scale-factor error for every robot (sweeps), in place of
        the draw; None (default) draws it.
    gyro_misalignment_std : std of each of the two fractions of the roll and pitch rates
        that leak into the z gyro (sensor axis misalignment and cross-axis sensitivity).
    gyro_bias_instability : stationary std (rad/s) of a first-order Gauss-Markov bias
        term, correlation time ``gyro_bias_tau`` (s), added to the random-walk bias.
    gyro_quantum : output resolution (rad/s per LSB); 0 for none.
    accel_bias_std, accel_scale_std : residual bias (m/s^2) and scale-factor error std
        of each horizontal axis.
    accel_quantum : output resolution (m/s^2 per LSB); 0 for none.
    """

    encoder_counts_per_motor_rev: int | None = None
    gyro_noise_density: float = 1.75e-4
    gyro_bias_walk: float = 2e-5
    gyro_bias_init_std: float = 1e-3
    accel_noise_density: float = 3.9e-3
    # The mpu6050 profile (IMU_PROFILES below explains each value).
    gyro_scale_std: float = 0.01
    gyro_scale_error: float | None = None
    gyro_misalignment_std: float = 0.01
    gyro_bias_instability: float = math.radians(10.0) / 3600.0
    gyro_bias_tau: float = 100.0
    gyro_quantum: float = math.radians(1.0) / 131.0
    accel_bias_std: float = 9.80665e-3
    accel_scale_std: float = 0.01
    accel_quantum: float = 9.80665 / 16384.0

    def __post_init__(self) -> None:
        counts = self.encoder_counts_per_motor_rev
        if counts is not None and (isinstance(counts, bool) or not isinstance(counts, int)
                                   or counts <= 0):
            raise ValueError(f"encoder_counts_per_motor_rev must be a positive integer, "
                             f"got {counts!r}")
        for name in ("gyro_noise_density", "gyro_bias_walk", "gyro_bias_init_std",
                     "accel_noise_density", "gyro_scale_std", "gyro_misalignment_std",
                     "gyro_bias_instability", "gyro_quantum", "accel_bias_std",
                     "accel_scale_std", "accel_quantum"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {value}")
        for name, limit in SENSOR_LIMITS.items():
            if getattr(self, name) > limit:
                raise ValueError(f"{name} = {getattr(self, name):g} is beyond {limit:g}, the "
                                 f"largest a working sensor could have")
        if not (math.isfinite(self.gyro_bias_tau) and self.gyro_bias_tau > 0):
            raise ValueError(f"gyro_bias_tau must be > 0 s, got {self.gyro_bias_tau}")
        scale = self.gyro_scale_error
        if scale is not None and (isinstance(scale, bool) or not isinstance(scale, (int, float))
                                  or not math.isfinite(scale) or abs(scale) >= 0.5):
            raise ValueError(f"gyro_scale_error must be a fraction with |s| < 0.5 "
                             f"(0.01 for 1%), got {scale!r}")

    @classmethod
    def profile(cls, name: str, **overrides) -> SensorConfig:
        """The sensors of an IMU profile (see :data:`IMU_PROFILES`), with ``overrides``."""
        try:
            values = IMU_PROFILES[name]
        except KeyError:
            raise ValueError(f"unknown IMU profile {name!r}; choose from "
                             f"{', '.join(IMU_PROFILES)}") from None
        return cls(**{**values, **overrides})

    @property
    def imu_profile(self) -> str:
        """The name of the IMU profile whose error terms these are, or ``custom``."""
        for name, values in IMU_PROFILES.items():
            if all(getattr(self, k) == v for k, v in values.items()):
                return name
        return "custom"

    @property
    def imu_errors(self) -> bool:
        """True if any error beyond white noise and bias is modelled."""
        return bool(self.gyro_scale_std or self.gyro_scale_error or self.gyro_misalignment_std
                    or self.gyro_quantum or self.accel_bias_std or self.accel_scale_std
                    or self.accel_quantum)

    @classmethod
    def noiseless(cls) -> SensorConfig:
        """Quantised encoders, and a perfect IMU."""
        return cls(gyro_noise_density=0.0, gyro_bias_walk=0.0, gyro_bias_init_std=0.0,
                   accel_noise_density=0.0, **IMU_PROFILES["ideal"])

    @classmethod
    def ideal(cls, **overrides) -> SensorConfig:
        """The ``ideal`` profile: white noise and bias only, no scale, misalignment,
        instability or quantisation."""
        return cls.profile("ideal", **overrides)

    def gyro_std(self, dt: float) -> float:
        return self.gyro_noise_density / math.sqrt(dt)

    def accel_std(self, dt: float) -> float:
        return self.accel_noise_density / math.sqrt(dt)


#: IMU profiles for ``--imu`` (values of :class:`SensorConfig`'s error fields).
#: ``mpu6050`` (the default): SensorConfig's own defaults, the InvenSense MPU-6050
#: datasheet's (PS-MPU-6000A-00 rev. 3.4) tolerances read as below (docs/assumptions.md):
#: gyro scale +-3% (sensitivity scale factor tolerance) as 3 sigma; cross-axis
#: sensitivity +-2% as 2 sigma; bias instability 10 deg/h (Allan-deviation measurements of
#: the part report 5 to 20 deg/h; the datasheet gives none), correlation time 100 s;
#: output 131 LSB/(deg/s) at +-250 deg/s full scale; accelerometer 16384 LSB/g at +-2 g,
#: scale +-3% as 3 sigma, and a residual zero-g bias of 1 mg per axis after a level
#: standstill calibration (the datasheet's +-35 mg over 0 to 70 C, for a drift of 2 C).
#: ``ideal``: white noise, turn-on bias and bias random walk only (every error zero).
_ERROR_FIELDS = ("gyro_scale_error", "gyro_scale_std", "gyro_misalignment_std",
                 "gyro_bias_instability", "gyro_bias_tau", "gyro_quantum", "accel_bias_std",
                 "accel_scale_std", "accel_quantum")
IMU_PROFILES: dict[str, dict] = {
    "ideal": {"gyro_scale_error": None, "gyro_scale_std": 0.0, "gyro_misalignment_std": 0.0,
              "gyro_bias_instability": 0.0, "gyro_bias_tau": 100.0, "gyro_quantum": 0.0,
              "accel_bias_std": 0.0, "accel_scale_std": 0.0, "accel_quantum": 0.0},
    "mpu6050": {f.name: f.default for f in dataclasses.fields(SensorConfig)
                if f.name in _ERROR_FIELDS},
}
#: The profile of SensorConfig's defaults (the studies measured with the ideal IMU say so).
DEFAULT_IMU = "mpu6050"


@dataclasses.dataclass(frozen=True)
class ImuNoise:
    """Pre-drawn IMU noise and errors for ``n`` samples at period ``dt``.

    ``gyro_bias[k]`` is the bias at sample k (turn-on, random walk and Gauss-Markov
    instability), ``gyro_white[k]`` the white noise, and ``accel_white[k]`` the (x, y, z)
    accelerometer white noise. The constant errors of this robot's IMU: ``gyro_scale``
    (fraction), ``gyro_misalignment`` (the roll- and pitch-rate fractions that leak into
    z), ``accel_bias`` and ``accel_scale`` (x, y).
    """

    dt: float
    gyro_bias: np.ndarray
    gyro_white: np.ndarray
    accel_white: np.ndarray
    gyro_scale: float = 0.0
    gyro_misalignment: tuple[float, float] = (0.0, 0.0)
    accel_bias: tuple[float, float] = (0.0, 0.0)
    accel_scale: tuple[float, float] = (0.0, 0.0)

    @classmethod
    def draw(cls, config: SensorConfig, rng: np.random.Generator, n: int, dt: float,
             unit: np.random.Generator | None = None) -> ImuNoise:
        """``n`` samples of noise from ``rng`` (the seed's sensor stream) and the unit's
        constant errors from ``unit`` (the seed's IMU stream, :class:`~ddmr_mj.
        perturbation.SeedStreams`), so that they do not depend on ``n``; ``unit=None``
        draws them from ``rng`` after the noise (statistical tests of one stream)."""
        b0 = rng.standard_normal() * config.gyro_bias_init_std
        steps = rng.standard_normal(n) * (config.gyro_bias_walk * math.sqrt(dt))
        steps[0] = 0.0
        bias = b0 + np.cumsum(steps)
        white = rng.standard_normal(n) * config.gyro_std(dt)
        accel = rng.standard_normal((n, 3)) * config.accel_std(dt)
        # The errors beyond the ideal profile, drawn after it (so its draws are unchanged),
        # and drawn whatever their size (so a seed's noise is the same under every profile).
        u = (rng if unit is None else unit).standard_normal(7)
        gm = rng.standard_normal(n)
        if config.gyro_bias_instability:
            a = math.exp(-dt / config.gyro_bias_tau)
            sigma = config.gyro_bias_instability
            drive = gm * (sigma * math.sqrt(1.0 - a * a))
            drive[0] = gm[0] * sigma  # stationary from the start
            bias = bias + first_order(a, drive)
        scale = (config.gyro_scale_error if config.gyro_scale_error is not None
                 else u[0] * config.gyro_scale_std)
        m = config.gyro_misalignment_std
        return cls(dt=dt, gyro_bias=bias, gyro_white=white, accel_white=accel,
                   gyro_scale=float(scale),
                   gyro_misalignment=(float(u[1] * m), float(u[2] * m)),
                   accel_bias=(float(u[3] * config.accel_bias_std),
                               float(u[4] * config.accel_bias_std)),
                   accel_scale=(float(u[5] * config.accel_scale_std),
                                float(u[6] * config.accel_scale_std)))


class Encoders:
    """Incremental encoders quantised to ``counts_per_wheel_rev`` counts per wheel turn.

    ``counts(angle)`` returns the integer count (floor, as an incremental counter that
    started at zero reads), and ``angle(counts)`` its angle in rad.
    """

    def __init__(self, counts_per_wheel_rev: int):
        if counts_per_wheel_rev <= 0:
            raise ValueError("counts_per_wheel_rev must be positive")
        self.counts_per_wheel_rev = int(counts_per_wheel_rev)
        self.resolution = 2.0 * math.pi / self.counts_per_wheel_rev  # rad per count
        self.inv_resolution = 1.0 / self.resolution

    def counts(self, angle, ops=VectorOps):
        """``floor(angle / q)`` with q the resolution (rad), on ``ops``: any array shape
        (:class:`~ddmr_mj.core.numbers.VectorOps`), or one float (``ScalarOps``)."""
        return ops.floor(angle * self.inv_resolution)

    def counts_each(self, angles, ops=VectorOps) -> list:
        """:meth:`counts` of each angle of a sequence (the loop's encoders, in one call)."""
        return ops.floor_each(angles, self.inv_resolution)

    def angle(self, counts: np.ndarray) -> np.ndarray:
        return np.asarray(counts) * self.resolution


def integrating_imu(ops, ts: float, prev_yaw, yaw, prev_vel, vel):
    """Noise-free integrating IMU over one period ``ts`` (s): ``(gyro, accel_y)``.

    ``gyro`` is the mean yaw rate, the wrapped heading change over the period divided by
    ``ts`` (rad/s); ``accel_y`` the mean lateral specific force, the change of the world
    velocity ``(vx, vy)`` over the period, rotated into the chassis frame at the mid-period
    heading, divided by ``ts`` (m/s^2, positive to the left). Floats or (n,) arrays, on
    ``ops``.
    """
    dth = ops.wrap(yaw - prev_yaw)
    mid = prev_yaw + 0.5 * dth
    return dth / ts, ((-ops.sin(mid) * (vel[0] - prev_vel[0])
                       + ops.cos(mid) * (vel[1] - prev_vel[1])) / ts)


def quantise(ops, value, quantum: float):
    """``value`` rounded to the nearest multiple of ``quantum`` (an ADC's output)."""
    return ops.floor(value / quantum + 0.5) * quantum


def counts_per_wheel_rev(config: SensorConfig, params) -> int:
    """Encoder counts per wheel turn: the robot's (``params``, a NominalParameters), or the
    config's override times the gear ratio."""
    if config.encoder_counts_per_motor_rev is None:
        return params.encoder_counts_per_wheel_rev
    return int(round(config.encoder_counts_per_motor_rev * params.gear))
