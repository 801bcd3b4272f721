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

from ddmr_mj.backend import VectorOps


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
    """

    encoder_counts_per_motor_rev: int | None = None
    gyro_noise_density: float = 1.75e-4
    gyro_bias_walk: float = 2e-5
    gyro_bias_init_std: float = 1e-3
    accel_noise_density: float = 3.9e-3

    def __post_init__(self) -> None:
        counts = self.encoder_counts_per_motor_rev
        if counts is not None and (isinstance(counts, bool) or not isinstance(counts, int)
                                   or counts <= 0):
            raise ValueError(f"encoder_counts_per_motor_rev must be a positive integer, "
                             f"got {counts!r}")
        for name in ("gyro_noise_density", "gyro_bias_walk", "gyro_bias_init_std",
                     "accel_noise_density"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {value}")

    @classmethod
    def noiseless(cls) -> SensorConfig:
        """Quantised encoders, and a perfect IMU."""
        return cls(gyro_noise_density=0.0, gyro_bias_walk=0.0, gyro_bias_init_std=0.0,
                   accel_noise_density=0.0)

    def gyro_std(self, dt: float) -> float:
        return self.gyro_noise_density / math.sqrt(dt)

    def accel_std(self, dt: float) -> float:
        return self.accel_noise_density / math.sqrt(dt)


@dataclasses.dataclass(frozen=True)
class ImuNoise:
    """Pre-drawn IMU noise for ``n`` samples at period ``dt``.

    ``gyro_bias[k]`` is the bias at sample k, ``gyro_white[k]`` the white noise, and
    ``accel_white[k]`` the (x, y, z) accelerometer white noise.
    """

    dt: float
    gyro_bias: np.ndarray
    gyro_white: np.ndarray
    accel_white: np.ndarray

    @classmethod
    def draw(cls, config: SensorConfig, rng: np.random.Generator, n: int, dt: float) -> ImuNoise:
        b0 = rng.standard_normal() * config.gyro_bias_init_std
        steps = rng.standard_normal(n) * (config.gyro_bias_walk * math.sqrt(dt))
        steps[0] = 0.0
        bias = b0 + np.cumsum(steps)
        white = rng.standard_normal(n) * config.gyro_std(dt)
        accel = rng.standard_normal((n, 3)) * config.accel_std(dt)
        return cls(dt=dt, gyro_bias=bias, gyro_white=white, accel_white=accel)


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
        (:class:`~ddmr_mj.backend.VectorOps`), or one float (``ScalarOps``)."""
        return ops.floor(angle * self.inv_resolution)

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


def counts_per_wheel_rev(config: SensorConfig, params) -> int:
    """Encoder counts per wheel turn: the robot's (``params``, a NominalParameters), or the
    config's override times the gear ratio."""
    if config.encoder_counts_per_motor_rev is None:
        return params.encoder_counts_per_wheel_rev
    return int(round(config.encoder_counts_per_motor_rev * params.gear))
