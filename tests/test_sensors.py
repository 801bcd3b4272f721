"""Sensor noise: statistics against the configuration, quantisation, determinism."""

import math

import numpy as np
import pytest

from ddmr_mj.perturbation import SeedStreams
from ddmr_mj.sensors import Encoders, ImuNoise, SensorConfig


def test_imu_noise_statistics_match_the_configuration():
    cfg = SensorConfig()
    dt, n = 0.02, 200_000
    imu = ImuNoise.draw(cfg, SeedStreams.from_seed(11).sensors, n, dt)
    # White parts: zero mean and the configured std, within 5 standard errors.
    sg = cfg.gyro_std(dt)
    assert abs(np.mean(imu.gyro_white)) < 5 * sg / math.sqrt(n)
    assert np.std(imu.gyro_white) == pytest.approx(sg, rel=5 / math.sqrt(2 * n))
    sa = cfg.accel_std(dt)
    assert np.all(np.abs(np.mean(imu.accel_white, axis=0)) < 5 * sa / math.sqrt(n))
    assert np.std(imu.accel_white, axis=0) == pytest.approx(np.full(3, sa),
                                                            rel=5 / math.sqrt(2 * n))
    # Bias random walk: increments have variance walk^2 dt.
    inc = np.diff(imu.gyro_bias)
    assert np.var(inc) == pytest.approx(cfg.gyro_bias_walk**2 * dt, rel=5 * math.sqrt(2 / n))


def test_bias_drift_grows_as_a_random_walk():
    cfg = SensorConfig()
    dt, n, runs = 0.02, 500, 2000
    rng = SeedStreams.from_seed(5).sensors
    ends = np.array([ImuNoise.draw(cfg, rng, n, dt).gyro_bias for _ in range(runs)])
    drift = ends[:, -1] - ends[:, 0]
    expected = cfg.gyro_bias_walk * math.sqrt((n - 1) * dt)
    assert np.std(drift) == pytest.approx(expected, rel=5 / math.sqrt(2 * runs))
    assert np.std(ends[:, 0]) == pytest.approx(cfg.gyro_bias_init_std,
                                               rel=5 / math.sqrt(2 * runs))


def test_encoders_quantise_at_650_counts_per_motor_revolution():
    enc = Encoders(650 * 30)
    res = 2 * math.pi / 19500
    angles = np.array([0.0, 0.5 * res, 0.999 * res, res * 1.0000001, -0.1 * res, 7.3])
    counts = enc.counts(angles)
    np.testing.assert_array_equal(counts[:5], [0, 0, 0, 1, -1])
    assert abs(enc.angle(counts[5]) - 7.3) < res


def test_same_seed_gives_bit_identical_streams():
    cfg = SensorConfig()
    a = ImuNoise.draw(cfg, SeedStreams.from_seed(42).sensors, 1000, 0.02)
    b = ImuNoise.draw(cfg, SeedStreams.from_seed(42).sensors, 1000, 0.02)
    c = ImuNoise.draw(cfg, SeedStreams.from_seed(43).sensors, 1000, 0.02)
    for f in ("gyro_bias", "gyro_white", "accel_white"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
        assert not np.array_equal(getattr(a, f), getattr(c, f))


def test_bad_sensor_config_is_rejected():
    with pytest.raises(ValueError, match="gyro_noise_density"):
        SensorConfig(gyro_noise_density=-1.0)
    with pytest.raises(ValueError, match="seed"):
        SeedStreams.from_seed(-3)
