"""Sensor noise: statistics against the configuration, quantisation, determinism."""

import math

import numpy as np
import pytest

from ddmr_mj.model.perturbation import SeedStreams
from ddmr_mj.sensing.sensors import Encoders, ImuNoise, SensorConfig


def test_imu_noise_statistics_match_the_configuration():
    cfg = SensorConfig.ideal()  # white noise and random walk only (no instability term)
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
    # (abs=0: pytest.approx's default absolute tolerance, 1e-12, exceeds this 8e-12.)
    assert np.var(inc) == pytest.approx(cfg.gyro_bias_walk**2 * dt, rel=5 * math.sqrt(2 / n),
                                        abs=0)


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
    # The loop reads its encoders in one call, on floats or on rows: the same counts.
    from ddmr_mj.core.numbers import ScalarOps, VectorOps

    assert enc.counts_each(angles.tolist(), ScalarOps) == counts.tolist()
    rows = enc.counts_each([angles, -angles], VectorOps)
    np.testing.assert_array_equal(rows[0], counts)
    np.testing.assert_array_equal(rows[1], enc.counts(-angles))


def test_an_encoder_needs_at_least_one_count_per_turn():
    # One count per turn is a (coarse) encoder: its resolution is the whole turn.
    assert Encoders(1).resolution == 2 * math.pi
    for bad in (0, -650):
        with pytest.raises(ValueError) as err:
            Encoders(bad)
        assert str(err.value) == "counts_per_wheel_rev must be positive"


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


@pytest.mark.parametrize("counts", [0, -650, True, 650.0, "650"])
def test_an_encoder_resolution_that_is_not_a_positive_integer_is_rejected(counts):
    with pytest.raises(ValueError) as info:
        SensorConfig(encoder_counts_per_motor_rev=counts)
    assert str(info.value) == ("encoder_counts_per_motor_rev must be a positive integer, "
                               f"got {counts!r}")
    for ok in (1, 650):  # any positive integer, down to one count a turn
        assert SensorConfig(encoder_counts_per_motor_rev=ok).encoder_counts_per_motor_rev == ok


@pytest.mark.parametrize("name", ["gyro_noise_density", "gyro_bias_walk", "gyro_bias_init_std",
                                  "accel_noise_density"])
@pytest.mark.parametrize("value", [-1e-9, math.inf, math.nan])
def test_every_noise_level_must_be_finite_and_non_negative(name, value):
    with pytest.raises(ValueError) as info:
        SensorConfig(**{name: value})
    assert str(info.value) == f"{name} must be finite and >= 0, got {value}"
    SensorConfig(**{name: 0.0})  # zero is allowed: a perfect sensor


def test_noiseless_sensors_are_exactly_zero_noise_with_the_robots_encoders():
    quiet = SensorConfig.noiseless()
    assert (quiet.gyro_noise_density, quiet.gyro_bias_walk, quiet.gyro_bias_init_std,
            quiet.accel_noise_density) == (0.0, 0.0, 0.0, 0.0)
    assert quiet.encoder_counts_per_motor_rev is None  # the robot's own resolution
    imu = ImuNoise.draw(quiet, SeedStreams.from_seed(1).sensors, 100, 0.02)
    assert not np.any(imu.gyro_bias) and not np.any(imu.gyro_white)
    assert not np.any(imu.accel_white)


def test_the_encoder_override_multiplies_by_the_gear(params):
    from ddmr_mj.sensing.sensors import counts_per_wheel_rev

    assert counts_per_wheel_rev(SensorConfig(), params) == 650 * 30
    assert counts_per_wheel_rev(SensorConfig(encoder_counts_per_motor_rev=100), params) == 3000
