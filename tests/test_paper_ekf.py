"""The paper's 3-state EKF (``ekf-paper``): its Jacobians, its update, its batch."""

import dataclasses

import numpy as np
import pytest

from ddmr_mj.control.trajectories import eight
from ddmr_mj.core.numbers import ScalarOps, VectorOps
from ddmr_mj.estimation import ESTIMATORS, PaperEKF
from ddmr_mj.sensing.sensors import SensorConfig
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.setup import prepare
from ddmr_mj.sim.simulation import run, run_batch


@pytest.fixture(scope="module")
def nav():
    return prepare(eight(), RunConfig(estimator="ekf-paper")).nav


def _motion(pose, u, half_track):
    """Eq. (24) read with the mid-period heading (the module's reading)."""
    dd, dth = 0.5 * (u[0] + u[1]), (u[0] - u[1]) / (2 * half_track)
    mid = pose[2] + 0.5 * dth
    return np.array([pose[0] + dd * np.cos(mid), pose[1] + dd * np.sin(mid), pose[2] + dth])


def test_the_prediction_is_eq_24_and_its_covariance_uses_the_exact_jacobians(nav):
    # With an infinitely uncertain gyro the update does nothing, so one step is eq. (24) and
    # eq. (28); compare with central differences of eq. (24). P is small and the
    # disturbance's slip is on (the nominal run has none), so that every term of Q shows.
    nav = dataclasses.replace(nav, gyro_var=1e30, dist_along_var=2e-9)
    pose0 = np.array([[0.3, -0.2, 0.7]])
    f = PaperEKF(nav, pose0, VectorOps)
    p0 = np.diag([1e-8, 2e-8, 3e-7])
    f.p[:] = p0
    u = np.array([0.004, 0.0025])
    pose, p = f.step(u[0], u[1], 0.0, 0.0, None)
    np.testing.assert_allclose(pose[0], _motion(pose0[0], u, nav.half_track), rtol=0,
                               atol=1e-15)
    h = 1e-7
    jx = np.column_stack([(_motion(pose0[0] + h * e, u, nav.half_track)
                           - _motion(pose0[0] - h * e, u, nav.half_track)) / (2 * h)
                          for e in np.eye(3)])
    ju = np.column_stack([(_motion(pose0[0], u + h * e, nav.half_track)
                           - _motion(pose0[0], u - h * e, nav.half_track)) / (2 * h)
                          for e in np.eye(2)])
    dth = (u[0] - u[1]) / (2 * nav.half_track)
    side = (nav.enc_var + 0.5 * (nav.half_track * (nav.slip_rel * abs(dth) + nav.slip_floor))
            ** 2 + nav.dist_along_var)
    expected = jx @ p0 @ jx.T + side * ju @ ju.T
    np.testing.assert_allclose(p[0], expected, rtol=1e-6, atol=1e-18)


def test_a_near_perfect_gyro_pins_the_heading_to_its_integral(nav):
    nav = dataclasses.replace(nav, gyro_var=1e-16, p0_diag=(1e-6, 1e-6, 1e-6, 1e-2, 0.0,
                                                            1e-3, 1e-3), bias_walk_var=0.0)
    f = PaperEKF(nav, np.array([[0.0, 0.0, 0.2]]), VectorOps)
    gyro = 0.3
    for _ in range(50):
        pose, p = f.step(0.003, 0.001, gyro, 0.0, None)
    assert pose[0, 2] == pytest.approx(0.2 + 50 * nav.ts * gyro, abs=1e-6)
    assert p[0, 2, 2] < 1e-10


def test_two_updates_by_hand_the_innovation_its_variance_the_nis_and_joseph_form(nav):
    # Eqs. (29)-(30) with H = [0 0 1] and the gyro heading as the measurement, written out
    # with numpy's matrices; k counts the updates from 1, so the first uses var(1).
    nav = dataclasses.replace(nav, dist_along_var=2e-9)
    pose0 = np.array([[0.1, 0.2, 3.1]])
    f = PaperEKF(nav, pose0, VectorOps)
    assert f.pose.dtype == np.float64 and f.nis.dtype == np.float64
    assert np.isnan(f.nis).all()  # no update yet
    # An integer start is a float state (a copy of integers would truncate the updates).
    assert PaperEKF(nav, np.zeros((1, 3), dtype=int), VectorOps).pose.dtype == np.float64
    x, p = pose0[0].copy(), f.p[0].copy()
    h = np.array([0.0, 0.0, 1.0])
    gyro_sum = 0.0
    for k, (dr, dl, gyro) in enumerate([(0.004, 0.001, 0.35), (0.003, 0.002, -0.2)], 1):
        pose, cov = f.step(dr, dl, gyro, 0.0, None)
        dth = (dr - dl) / (2 * nav.half_track)
        mid = x[2] + 0.5 * dth
        dd = 0.5 * (dr + dl)
        jx = np.array([[1, 0, -dd * np.sin(mid)], [0, 1, dd * np.cos(mid)], [0, 0, 1]])
        a = dd / (4 * nav.half_track)
        ju = np.array([[0.5 * np.cos(mid) - a * np.sin(mid), 0.5 * np.cos(mid) + a * np.sin(mid)],
                       [0.5 * np.sin(mid) + a * np.cos(mid), 0.5 * np.sin(mid) - a * np.cos(mid)],
                       [1 / (2 * nav.half_track), -1 / (2 * nav.half_track)]])
        side = (nav.enc_var + 0.5 * (nav.half_track * (nav.slip_rel * abs(dth) + nav.slip_floor))
                ** 2 + nav.dist_along_var)
        xp = x + np.array([dd * np.cos(mid), dd * np.sin(mid), dth])
        pp = jx @ p @ jx.T + side * ju @ ju.T
        gyro_sum += gyro * nav.ts
        r = f.gyro_heading_var(k)
        innov = (pose0[0, 2] + gyro_sum - xp[2] + np.pi) % (2 * np.pi) - np.pi
        s_in = h @ pp @ h + r
        gain = pp @ h / s_in
        assert f.nis[0, 0] == pytest.approx(innov**2 / s_in, rel=1e-9)
        assert np.isnan(f.nis[0, 1])  # no accelerometer update
        x = xp + gain * innov
        x[2] = (x[2] + np.pi) % (2 * np.pi) - np.pi
        ikh = np.eye(3) - np.outer(gain, h)
        p = ikh @ pp @ ikh.T + r * np.outer(gain, gain)
        np.testing.assert_allclose(pose[0], x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(cov[0], p, rtol=1e-9, atol=1e-20)
    assert f.k == 2


def test_the_gyro_heading_variance_grows_as_its_integral_does(nav):
    f = PaperEKF(nav, np.zeros((1, 3)), VectorOps)
    k, ts = 500, nav.ts
    t = k * ts
    expected = k * ts**2 * nav.gyro_var + nav.p0_diag[4] * t**2 + nav.bias_walk_var / ts * t**3 / 3
    assert f.gyro_heading_var(k) == pytest.approx(expected, rel=1e-12)


def test_ekf_paper_batched_equals_each_single_run_bit_for_bit():
    cfg = RunConfig(estimator="ekf-paper", perturb=True, duration=6.0)
    batch = run_batch(eight(), cfg, [0, 1, 2, 3])
    for i in range(4):
        single = run(eight(), dataclasses.replace(cfg, seed=i)).trace
        for name in ("est_pose", "p_pose", "true_pose"):
            assert np.array_equal(getattr(batch.trace, name)[i], getattr(single, name)[0]), name


def test_ekf_paper_is_registered_as_a_consistency_checked_batched_filter():
    entry = ESTIMATORS["ekf-paper"]
    assert entry.build(batched=True) is PaperEKF and entry.build(batched=False) is PaperEKF
    assert entry.capabilities.get("nees")
    # It runs one robot on floats too, as the single loop feeds it.
    f = PaperEKF(prepare(eight(), RunConfig()).nav, np.zeros((1, 3)), ScalarOps)
    pose, _ = f.step(0.001, 0.001, 0.0, 0.0, None)
    assert pose.shape == (1, 3)


def _estimation_rms(estimator, sensors):
    tr = run(eight(), RunConfig(estimator=estimator, sensors=sensors)).trace
    return float(np.sqrt(np.mean(np.sum((tr.est_pose[0, :, :2] - tr.true_pose[0, :, :2]) ** 2,
                                        axis=1))))


def test_the_gyro_update_is_what_makes_ekf_paper_better_than_odometry():
    # A noiseless gyro (turn-on bias and walk zero too) integrates the true heading, so the
    # paper's filter must beat dead reckoning; measured 0.14 cm against 8.01 cm (nominal
    # eight, the explicit tyre; MuJoCo's contact: 0.85 against 3.13), asserted with
    # a factor 2 of margin.
    quiet = SensorConfig.noiseless()
    assert _estimation_rms("ekf-paper", quiet) < 0.5 * _estimation_rms("odometry", quiet)


def test_the_belief_figures_of_a_hand_built_case():
    # Two samples after the first: P_pos = diag(4, 1) mm^2 rotated by nothing; errors of
    # (5.9, 0) mm (Mahalanobis 2.95, inside 3 sigma) and (0, 3.1) mm (3.1, outside).
    from types import SimpleNamespace

    from ddmr_mj.study.metrics import COVERAGE_3SIGMA_EXPECTED, position_belief

    mm = 1e-3
    p = np.zeros((1, 3, 3, 3))
    p[0, 1:, 0, 0], p[0, 1:, 1, 1] = 4 * mm**2, 1 * mm**2
    true = np.zeros((1, 3, 3))
    est = true.copy()
    est[0, 1, 0], est[0, 2, 1] = 5.9 * mm, 3.1 * mm
    out = position_belief(SimpleNamespace(est_pose=est, true_pose=true, p_pose=p))
    assert out["mean_position_std_mm"][0] == pytest.approx(2.0, rel=1e-12)
    assert out["coverage_3sigma"][0] == 0.5
    assert out["mean_one_minus_belief"][0] == 0.0  # the heading variance is zero here
    assert COVERAGE_3SIGMA_EXPECTED == pytest.approx(0.98889, abs=1e-5)
    # A zero covariance covers only a zero error (the truth estimator).
    zero = position_belief(SimpleNamespace(est_pose=true, true_pose=true, p_pose=0 * p))
    assert zero["coverage_3sigma"][0] == 1.0
    wrong = position_belief(SimpleNamespace(est_pose=est, true_pose=true, p_pose=0 * p))
    assert wrong["coverage_3sigma"][0] == 0.0


def test_the_mean_position_std_is_a_mean_of_the_stds_not_of_the_variances():
    """A covariance that grows over the run: the larger position std 1, 2, 3 and 6 mm at
    the four samples after the first. Its mean is 3 mm; the root of the mean variance
    would be 3.5, the filter seeming less sure than it is on average."""
    from types import SimpleNamespace

    from ddmr_mj.study.metrics import position_belief

    mm = 1e-3
    p = np.zeros((1, 5, 3, 3))
    p[0, 1:, 0, 0] = (np.array([1.0, 2.0, 3.0, 6.0]) * mm) ** 2
    p[0, 1:, 1, 1] = 0.25 * p[0, 1:, 0, 0]
    true = np.zeros((1, 5, 3))
    out = position_belief(SimpleNamespace(est_pose=true, true_pose=true, p_pose=p))
    assert out["mean_position_std_mm"][0] == pytest.approx(3.0, rel=1e-12)


def test_the_nees_components_of_a_hand_built_case_and_their_bands():
    # Block-diagonal P: the position and heading NEES add up to the pose NEES; a heading
    # error of 2 sigma is 4, a position error of (1, 1) sigma is 2.
    from types import SimpleNamespace

    from ddmr_mj.study.metrics import nees, nees_components, nees_summary

    p = np.zeros((2, 2, 3, 3))
    p[..., 0, 0], p[..., 1, 1], p[..., 2, 2] = 1e-4, 4e-4, 1e-2
    true = np.zeros((2, 2, 3))
    est = true.copy()
    est[:, 1] = [0.01, 0.02, 0.2]
    tr = SimpleNamespace(est_pose=est, true_pose=true, p_pose=p)
    pos, head = nees_components(tr)
    np.testing.assert_allclose(pos, 2.0, rtol=1e-12)
    np.testing.assert_allclose(head, 4.0, rtol=1e-12)
    np.testing.assert_allclose(pos + head, nees(tr), rtol=1e-12)
    s = nees_summary(head, 1)
    assert s["dof"] == 1 and s["average_nees"] == pytest.approx(4.0)
    from scipy import stats

    assert s["bounds_95"][1] == pytest.approx(stats.chi2.ppf(0.975, 2) / 2)
    assert s["fraction_of_time_within_bounds"] == 0.0  # 4 is above the 1-dof band for 2 runs


def test_the_tuning_terms_add_what_they_say_and_nothing_when_off(nav):
    """experiments/paper_tuning.py's terms. Off, the filter is ekf-paper bit for bit. An
    extra side std sigma adds sigma^2 to each side's displacement variance: with an
    infinitely uncertain gyro (no update), one step straight ahead at heading 0 adds
    sigma^2 / 2 to x's variance and 2 sigma^2 / (2 L)^2 to the heading's. The scale term adds
    (std Ts sum(gyro))^2 to the heading reading's variance, and reuse multiplies it by the
    number of readings: both show in the innovation's variance, y^2 / NIS (driving straight
    from heading 0, y is the gyro's integral k Ts gyro less the prior's heading)."""
    pose0 = np.array([[0.0, 0.0, 0.0]])
    u, gyro = (0.003, 0.003), 0.2

    def stepped(model, steps=1, **terms):
        f = PaperEKF(model, pose0, VectorOps, **terms)
        for _ in range(steps):
            f.heading_before = float(f.x[0, 2])  # the prior's heading: straight, dth = 0
            _, p = f.step(u[0], u[1], gyro, 0.0, None)
        return f, p[0]

    off, p_off = stepped(nav, 2)
    plain = PaperEKF(nav, pose0, VectorOps)
    for _ in range(2):
        _, p_plain = plain.step(u[0], u[1], gyro, 0.0, None)
    np.testing.assert_array_equal(p_off, p_plain[0])
    np.testing.assert_array_equal(off.x, plain.x)
    blind = dataclasses.replace(nav, gyro_var=1e30)
    sigma = 1e-3
    _, p0 = stepped(blind)
    _, p1 = stepped(blind, extra_side_std=sigma)
    assert p1[0, 0] - p0[0, 0] == pytest.approx(0.5 * sigma**2, rel=1e-6)
    assert p1[2, 2] - p0[2, 2] == pytest.approx(2 * sigma**2 / (2 * nav.half_track) ** 2,
                                                rel=1e-6)

    def s_in(f):
        return (f.k * nav.ts * gyro - f.heading_before) ** 2 / f.nis[0, 0]

    base, _ = stepped(nav)
    scaled, _ = stepped(nav, gyro_scale_std=0.01)
    assert s_in(scaled) - s_in(base) == pytest.approx((0.01 * gyro * nav.ts) ** 2, rel=1e-6)
    base2, _ = stepped(nav, 2)
    reused2, _ = stepped(nav, 2, reuse=True)
    r2 = base2.gyro_heading_var(2)
    assert s_in(reused2) - s_in(base2) == pytest.approx(r2, rel=1e-6)  # 2 r - r


def test_the_paper_filters_gyro_heading_starts_at_the_start_heading():
    """Survivor W19 (fourteenth set): the gyro-integrated heading that the paper's filter
    takes as its measurement integrated from zero, not from the start heading (the same on
    a run that starts at heading zero, as every built-in path does). A robot at rest at
    heading 1 rad whose gyro reads zero keeps its heading, and its innovation is zero."""
    setup = prepare(eight(), RunConfig(estimator="ekf-paper", duration=1.0))
    f = ESTIMATORS["ekf-paper"].build(True)(setup.nav, np.array([[0.5, -0.2, 1.0]]),
                                             VectorOps)
    for _ in range(5):
        pose, _ = f.step(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), None)
    np.testing.assert_allclose(pose[0], [0.5, -0.2, 1.0], rtol=0, atol=1e-12)
    assert f.innovation[0, 0] == 0.0
