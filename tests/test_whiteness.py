"""The innovations' whiteness test: each filter's normalised, signed innovations in the
Trace, their autocorrelation against known sequences, and the study's summary of it."""

import math

import numpy as np
import pytest

from ddmr_mj.control.trajectories import eight
from ddmr_mj.estimation import ESTIMATORS
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.setup import prepare
from ddmr_mj.sim.simulation import run, run_batch
from ddmr_mj.study import consistency
from ddmr_mj.study.consistency import Z95, autocorrelation, whiteness


def test_white_noise_is_white_and_five_percent_of_its_robots_fall_outside():
    """256 robots of 2000 independent N(0, 1) samples: the ensemble autocorrelation at each
    lag lies within its 95% band, and the robots outside their own band are 5% of 256
    (binomial: 12.8 expected, std 3.5; bound 12.8 +- 4 std)."""
    z = np.random.default_rng(7).standard_normal((256, 2000))
    for lag in (1, 2, 5):
        rho = autocorrelation(z, lag)
        band = Z95 / math.sqrt(2000 - lag)
        outside = int(np.sum(np.abs(rho) > band))
        assert abs(outside - 12.8) <= 4 * math.sqrt(256 * 0.05 * 0.95), (lag, outside)
        assert abs(np.sum(z[:, :-lag] * z[:, lag:])
                   / math.sqrt(np.sum(z[:, :-lag] ** 2) * np.sum(z[:, lag:] ** 2))) \
            < Z95 / math.sqrt(256 * (2000 - lag))


def test_a_correlated_sequence_shows_its_correlation_at_each_lag():
    """An AR(1) sequence z_t = phi z_{t-1} + e_t has autocorrelation phi^k at lag k
    (phi = 0.6: 0.6, 0.36, 0.078); 64 robots of 4000 steps: each robot's within 5 of its
    1/sqrt(N) spread (the AR's own spread is smaller). An alternating one gives -1."""
    rng = np.random.default_rng(3)
    e = rng.standard_normal((64, 4000))
    z = np.empty_like(e)
    z[:, 0] = e[:, 0]
    for t in range(1, e.shape[1]):
        z[:, t] = 0.6 * z[:, t - 1] + e[:, t]
    for lag in (1, 2, 5):
        rho = autocorrelation(z, lag)
        assert np.all(np.abs(rho - 0.6 ** lag) < 5 / math.sqrt(4000)), lag
    alternating = np.tile([1.0, -1.0], (2, 50))
    np.testing.assert_allclose(autocorrelation(alternating, 1), -1.0, rtol=0, atol=1e-15)


def test_the_pairs_are_those_finite_at_both_ends():
    """A step without an update (NaN) takes its two pairs out; fewer than two pairs is NaN;
    a lag outside the sequence is refused."""
    z = np.array([[1.0, 2.0, np.nan, 3.0, 4.0, 5.0]])
    expected = (3 * 4 + 4 * 5 + 1 * 2) / math.sqrt((3**2 + 4**2 + 1) * (4**2 + 5**2 + 2**2))
    assert autocorrelation(z, 1)[0] == pytest.approx(expected, rel=1e-15)
    assert math.isnan(autocorrelation(np.array([[1.0, 2.0, np.nan, np.nan]]), 1)[0])
    for lag in (0, 6):
        with pytest.raises(ValueError, match="lag"):
            autocorrelation(z, lag)


def test_a_studys_bands_count_the_pairs_finite_at_both_ends():
    """Innovations with steps missing here and there (a filter that skipped its update:
    NaN): the ensemble's band is 1.96 over the root of the pairs finite at both ends, and
    each robot is judged against the band of its own such pairs (counted here by hand:
    with 10% of the steps missing, about a fifth of the pairs go)."""
    from types import SimpleNamespace

    rng = np.random.default_rng(4)
    z = rng.standard_normal((8, 201, 2)) + 0.3 * rng.standard_normal((8, 1, 2))
    z[rng.random(z.shape) < 0.1] = np.nan
    out = whiteness(SimpleNamespace(innovation=z))
    for i, sensor in enumerate(("gyro", "accel")):
        for lag in consistency.WHITENESS_LAGS:
            s = z[:, 1:, i]
            both = np.isfinite(s[:, :-lag]) & np.isfinite(s[:, lag:])
            pairs = both.sum(axis=1)
            assert pairs.sum() < 0.9 * 8 * (200 - lag)  # the gaps matter
            got = out[sensor][str(lag)]
            assert got["band"] == pytest.approx(Z95 / math.sqrt(pairs.sum()), rel=1e-12)
            rho = autocorrelation(s, lag)
            assert got["robots_outside_band"] == int(np.sum(np.abs(rho) > Z95 / np.sqrt(pairs)))


@pytest.mark.parametrize("name", ["ekf", "ukf", "ekf-paper", "ekf-without-accelerometer"])
def test_each_filters_innovation_is_signed_and_squares_to_its_nis(name):
    """The recorded innovation of every step is the NIS's root with the innovation's sign:
    z^2 = NIS (to rounding), NaN where the filter reads no such sensor, and a batch robot's
    the same bits as its single run."""
    cfg = RunConfig(estimator=name, perturb=True, seed=2, duration=3.0)
    one = run(eight(), cfg).trace
    z, nis = one.innovation[0, 1:], one.nis[0, 1:]
    used = np.isfinite(nis).all(axis=0)
    assert used[0] and used[1] == (name not in ("ekf-paper", "ekf-without-accelerometer"))
    np.testing.assert_allclose(z[:, used] ** 2, nis[:, used], rtol=1e-12, atol=1e-300)
    assert np.isnan(z[:, ~used]).all() and np.isnan(one.innovation[0, 0]).all()
    assert (z[:, used] > 0).any() and (z[:, used] < 0).any()
    if ESTIMATORS[name].batched is not None:
        batch = run_batch(eight(), cfg, [5, 2]).trace
        np.testing.assert_array_equal(batch.innovation[1], one.innovation[0])


@pytest.mark.parametrize("batched", [False, True])
def test_a_gyro_reading_above_the_prediction_is_a_positive_innovation(batched):
    """Sign: from rest, a gyro reading of +0.05 rad/s (the filter predicts about 0) is a
    positive innovation of the gyro, -0.05 a negative one, equal in size (the prior is the
    same); the accelerometer's, fed 0 at rest, is about 0."""
    from ddmr_mj.core.numbers import ScalarOps, VectorOps

    setup = prepare(eight(), RunConfig(duration=1.0))
    entry = ESTIMATORS["ekf"]
    out = []
    for gyro in (0.05, -0.05):
        pose0 = np.zeros((1, 3))
        f = entry.build(batched)(setup.nav, pose0, VectorOps if batched else ScalarOps)
        args = (np.zeros(1), np.zeros(1), np.full(1, gyro), np.zeros(1)) if batched else \
            (0.0, 0.0, gyro, 0.0)
        f.step(*args, pose0)
        out.append(np.asarray(f.innovation, dtype=float).reshape(-1))
    assert out[0][0] > 1.0 and out[1][0] == pytest.approx(-out[0][0], rel=1e-12)
    assert abs(out[0][1]) < 1e-6


def test_the_study_summary_reports_the_whiteness_of_each_sensor_it_reads():
    """The summary's whiteness entry: every lag of WHITENESS_LAGS for both sensors of the
    EKF, the gyro alone for the paper's filter (whose cumulative-heading innovations are
    almost fully correlated, as the filter's independence assumption ignores: measured
    0.995 here, the EKF's -0.11; bound 0.9)."""
    from ddmr_mj.study.montecarlo import study, summarise

    rows, traces, _ = study("eight", 3, ["ekf", "ekf-paper"], duration=6.0)
    out = summarise(rows, traces)
    ekf, paper = out["ekf"]["innovation_whiteness"], out["ekf-paper"]["innovation_whiteness"]
    assert set(ekf) == {"gyro", "accel"} and set(paper) == {"gyro"}
    assert set(ekf["gyro"]) == {str(k) for k in consistency.WHITENESS_LAGS}
    assert paper["gyro"]["1"]["ensemble"] > 0.9 > abs(ekf["gyro"]["1"]["ensemble"])
    assert whiteness(traces["ekf"]) == ekf


def test_the_summarys_robot_median_is_the_median_of_the_robots_own():
    """Five robots, four white and one strongly correlated (an AR(1) of 0.9), and a sixth
    with a single reading (no pair: no autocorrelation): the robots' median stays near
    zero where their mean is pulled to about 0.18; the summary's robot_median is the
    median of the robots' own values, and its robot count the five that have one."""
    from types import SimpleNamespace

    rng = np.random.default_rng(8)
    z = rng.standard_normal((6, 2001, 2))
    for t in range(1, z.shape[1]):
        z[4, t] += 0.9 * z[4, t - 1]
    z[5, 2:] = np.nan
    out = whiteness(SimpleNamespace(innovation=z))
    for i, sensor in enumerate(("gyro", "accel")):
        own = autocorrelation(z[:, 1:, i], 1)
        assert np.isnan(own[5])
        own = own[:5]
        assert abs(np.median(own)) < 0.1 < np.mean(own)
        assert out[sensor]["1"]["robot_median"] == np.median(own)
        assert out[sensor]["1"]["robots"] == 5
