"""Estimators: Jacobians, filterpy against numpy, belief, wrap-around, baselines."""

import dataclasses

import numpy as np
import pytest

from ddmr_mj.control.trajectories import BUILTIN, waypoints
from ddmr_mj.core.kinematics import wrap_angle
from ddmr_mj.core.numbers import ScalarOps, VectorOps
from ddmr_mj.estimation import (
    ABLATIONS,
    EKF,
    NX,
    BatchEKF,
    FilterpyEKF,
    FilterpyUKF,
    NavModel,
    OdometryEstimator,
    belief,
)
from ddmr_mj.sensing.sensors import SensorConfig
from ddmr_mj.sim.simulation import RunConfig, run
from ddmr_mj.study.metrics import tracking_metrics


@pytest.fixture(scope="module")
def nav(params, calib):
    return NavModel.build(params, calib, SensorConfig(), 0.02)


@pytest.fixture(scope="module")
def run_nav(params, calib):
    """The navigation model of a perturbed, disturbed run (the stream's)."""
    cfg = RunConfig(estimator="ekf", perturb=True, seed=2)
    return NavModel.build(params, calib, cfg.sensors, 0.02, cfg.ranges,
                          disturbance_std=cfg.disturbance_config.std_nm)


def test_every_noise_level_is_derived_as_the_model_documents(params, calib):
    # NavModel's docstring, each line: the sensors' densities as white noise at the period,
    # the bias walk over it, the calibration's vibration and disturbance slip scaled to
    # it, the priors from the sensor, the perturbation range and the known start. abs=0:
    # these variances are far below pytest.approx's default absolute tolerance (1e-12).
    from ddmr_mj.model.perturbation import PerturbationRanges

    sensors, ranges = SensorConfig(), PerturbationRanges(wheel_radius=0.05)
    exact = dict(rel=1e-12, abs=0)
    for ts in (0.02, 0.01):
        nav = NavModel.build(params, calib, sensors, ts, ranges)
        assert nav.gyro_var == pytest.approx(sensors.gyro_noise_density**2 / ts, **exact)
        assert nav.accel_var == pytest.approx(
            sensors.accel_noise_density**2 / ts
            + calib.accel_vibration_std**2 * calib.accel_vibration_period / ts, **exact)
        assert nav.bias_walk_var == pytest.approx(sensors.gyro_bias_walk**2 * ts, **exact)
        assert nav.p0_diag[:4] == pytest.approx((1e-3**2, 1e-3**2, 1e-3**2, 0.1**2), **exact)
        assert nav.p0_diag[4] == pytest.approx(sensors.gyro_bias_init_std**2, **exact)
        # A uniform +-5% wheel radius has std 0.05 / sqrt(3).
        assert nav.p0_diag[5] == pytest.approx(0.05**2 / 3, **exact)
        # The yaw-rate scale's: the larger of chi's largest relative deviation (0.054% on
        # the explicit tyre, 7.6% on MuJoCo's contact) and the wheel-radius range's std
        # (2.9% here, 11.5% at +-20%, 0.0058% at +-0.01%): each side of the max once.
        dev = calib.track_ratio_max_rel_dev
        for half_range in (0.2, 0.05, 1e-4):
            nav_r = NavModel.build(params, calib, sensors, ts,
                                   PerturbationRanges(wheel_radius=half_range))
            assert nav_r.p0_diag[6] == pytest.approx(max(dev**2, half_range**2 / 3), **exact)
        assert 1e-4**2 / 3 < dev**2 < 0.05**2 / 3 or 0.05**2 / 3 < dev**2 < 0.2**2 / 3
        # The yaw lag's (ekf-yaw-lag only): the calibration's tau0 and tau1, and its
        # relative std from the weaves' largest deviation and the mass and inertia ranges
        # (uniform: std range / sqrt 3), in quadrature; off in every other filter.
        nav_m = NavModel.build(params, calib, sensors, ts,
                               PerturbationRanges(mass=0.1, inertia=0.3))
        assert nav_m.yaw_lag == (0.0, 0.0, 0.0)
        t0, t1, lag_dev = nav_m.with_yaw_lag().yaw_lag
        assert (t0, t1) == (calib.yaw_lag, calib.yaw_lag_per_rate) and t1 > 0
        assert lag_dev == pytest.approx(np.sqrt(calib.yaw_lag_max_rel_dev**2 + 0.1**2 / 3
                                                + 0.3**2 / 3), **exact)
        # The gyro scale error's: the sensors' tolerance (1% for the MPU-6050), and a
        # floor for the ideal IMU (a UKF needs a positive definite P).
        assert sensors.gyro_scale_std > 0
        assert nav.p0_diag[7] == pytest.approx(sensors.gyro_scale_std**2, **exact)
        ideal = NavModel.build(params, calib, SensorConfig.ideal(), ts, ranges)
        assert ideal.p0_diag[7] == 1e-10
        # The asymmetry's: the range's (uniform +-0.5%: std 0.005 / sqrt(3)), and the floor
        # for ranges without one (the paper's).
        assert nav.p0_diag[8] == pytest.approx(0.005**2 / 3, **exact)
        paper = NavModel.build(params, calib, sensors, ts, PerturbationRanges.paper())
        assert paper.p0_diag[8] == 1e-10
        # The accelerometer's bias and scale error: the sensors' (1 mg, 1%), and floors.
        assert nav.p0_diag[9:] == pytest.approx((sensors.accel_bias_std**2,
                                                 sensors.accel_scale_std**2), **exact)
        assert ideal.p0_diag[9:] == (1e-10, 1e-10)
        assert nav.dist_along_var == nav.dist_lateral_var == 0.0  # no disturbance
        # The calibration's own disturbance at its own period is its measurement; twice
        # the torque is four times the variance; white noise scales with the period.
        for torque in (1.0, 2.0):
            d = NavModel.build(params, calib, sensors, ts, ranges,
                               disturbance_std=torque * calib.disturbance_std)
            scale = torque**2 * ts / calib.disturbance_period
            assert d.dist_along_var == pytest.approx(
                scale * calib.disturbance_along**2, **exact)
            assert d.dist_lateral_var == pytest.approx(
                scale * calib.disturbance_lateral**2, **exact)


@pytest.fixture(scope="module")
def stream():
    """Sensor streams recorded from a perturbed, disturbed closed-loop eight."""
    res = run(BUILTIN["eight"](), RunConfig(estimator="ekf", perturb=True, seed=2))
    tr = res.trace
    return tr.true_pose[0, 0], tr.enc_disp[0, 1:], tr.gyro[0, 1:], tr.accel_y[0, 1:]


@pytest.mark.parametrize("lagged", [False, True], ids=["ekf", "ekf-yaw-lag"])
def test_filter_jacobians_match_finite_differences(nav, lagged):
    nav = nav.with_yaw_lag() if lagged else nav
    assert nav.lagged == lagged  # with the lag, its entries too
    rng = np.random.default_rng(1)
    h = 1e-7
    for _ in range(50):
        x = np.concatenate([rng.normal(size=3) * [1, 1, 3], rng.normal(size=2) * 0.1,
                            1 + 0.05 * rng.normal(size=2), 0.03 * rng.normal(size=1),
                            0.01 * rng.normal(size=1), 0.02 * rng.normal(size=2)])
        dr, dl = rng.normal(size=2) * 0.003
        f, g = nav.jacobians(ScalarOps, x, dr, dl)
        nf = np.column_stack([(nav.motion(x + h * e, dr, dl) - nav.motion(x - h * e, dr, dl))
                              / (2 * h) for e in np.eye(NX)])
        ng = np.column_stack([
            (nav.motion(x, dr + h, dl) - nav.motion(x, dr - h, dl)) / (2 * h),
            (nav.motion(x, dr, dl + h) - nav.motion(x, dr, dl - h)) / (2 * h),
            (nav.motion(x, dr, dl, h) - nav.motion(x, dr, dl, -h)) / (2 * h),
            (nav.motion(x, dr, dl, 0.0, h) - nav.motion(x, dr, dl, 0.0, -h)) / (2 * h),
            (nav.motion(x, dr, dl, 0.0, 0.0, h) - nav.motion(x, dr, dl, 0.0, 0.0, -h)) / (2 * h),
        ])
        np.testing.assert_allclose(f, nf, atol=1e-7)
        np.testing.assert_allclose(g, ng, atol=1e-6)
        v = (dr + dl) / 0.04
        hj = nav.h_jacobian(x, v)
        nh = np.column_stack([(nav.hx(x + h * e, v) - nav.hx(x - h * e, v)) / (2 * h)
                              for e in np.eye(NX)])
        np.testing.assert_allclose(hj, nh, atol=1e-7)


def _feed(est, pose0_stream, nis=None):
    _, disp, gyro, acc = pose0_stream
    xs, ps = [], []
    for k in range(len(disp)):
        est.step(disp[k:k + 1, 0], disp[k:k + 1, 1], gyro[k:k + 1], acc[k:k + 1], None)
        xs.append(est.x[0].copy())
        ps.append(est.p[0].copy())
        if nis is not None:
            nis.append(np.reshape(est.nis, -1).copy())
    return np.array(xs), np.array(ps)


def test_filterpy_wrapper_equals_the_numpy_implementation(nav, stream):
    pose0 = stream[0][None]
    x1, p1 = _feed(FilterpyEKF(nav, pose0), stream)
    x2, p2 = _feed(BatchEKF(nav, pose0, VectorOps), stream)
    assert len(x1) > 2000
    scale_x = np.maximum(np.abs(x1), 1.0)
    assert np.max(np.abs(x1 - x2) / scale_x) < 1e-9
    assert np.max(np.abs(p1 - p2)) < 1e-9 * np.max(np.abs(p1))


def test_the_loops_ekf_is_filterpys_bit_for_bit(nav, stream):
    # EKF does filterpy's operations without filterpy's bookkeeping; the same stream must
    # give the same bits, state and covariance, at every one of its 2000-odd steps.
    pose0 = stream[0][None]
    nis1, nis2 = [], []
    x1, p1 = _feed(FilterpyEKF(nav, pose0), stream, nis1)
    x2, p2 = _feed(EKF(nav, pose0), stream, nis2)
    np.testing.assert_array_equal(x2, x1)
    np.testing.assert_array_equal(p2, p1)
    np.testing.assert_array_equal(np.array(nis2), np.array(nis1))  # filterpy's kf.y, kf.S
    x3, p3 = _feed(EKF(nav, pose0, update=False), stream)
    x4, p4 = _feed(FilterpyEKF(nav, pose0, update=False), stream)
    np.testing.assert_array_equal(x3, x4)
    np.testing.assert_array_equal(p3, p4)
    with pytest.raises(ValueError) as err:
        EKF(nav, np.zeros((2, 3)))
    assert str(err.value) == "EKF runs one robot; use BatchEKF for many"


def test_nis_is_each_innovations_square_over_its_variance():
    from ddmr_mj.estimation.filters import innovation_nis

    y = np.array([[0.3, -2.0], [1.0, 0.5]])
    s = np.array([[[0.09, 0.01], [0.01, 4.0]], [[4.0, -1.0], [-1.0, 0.25]]])
    np.testing.assert_allclose(innovation_nis(y, s), [[1.0, 1.0], [0.25, 1.0]])
    one = innovation_nis(np.array([2.0]), np.array([[8.0]]))
    assert one[0] == 0.5 and np.isnan(one[1])  # no accelerometer: NaN, not zero


def test_inv2_is_scipys_inverse_bit_for_bit():
    # scipy inverts a symmetric positive definite 2 x 2 matrix by Cholesky and any other by
    # LU; inv2 writes both out. Thousands of matrices of each kind, over ten decades, the
    # same bits (the sign of zero too); the special structures go to scipy itself.
    import scipy.linalg

    from ddmr_mj.estimation.filters import inv2
    rng = np.random.default_rng(7)
    n = 4000
    a = rng.normal(size=(n, 2, 2))
    spd = (a @ a.transpose(0, 2, 1) + 1e-3 * np.eye(2)) * 10.0 ** rng.uniform(-8, 2, (n, 1, 1))
    general = rng.normal(size=(n, 2, 2)) * 10.0 ** rng.uniform(-4, 4, (n, 1, 1))
    indefinite = general.copy()
    indefinite[:, 1, 0] = indefinite[:, 0, 1]
    upper = general.copy()
    upper[:, 1, 0] = 0.0
    diagonal = upper.copy()
    diagonal[:, 0, 1] = 0.0
    lower = general.copy()
    lower[:, 0, 1] = 0.0
    tied = general.copy()  # |c| == |a|: LAPACK's pivot search keeps the first row on a tie
    tied[:, 1, 0] = np.where(rng.uniform(size=n) < 0.5, -1.0, 1.0) * tied[:, 0, 0]
    zero_corner = indefinite.copy()  # symmetric, a = 0: not positive definite
    zero_corner[:, 0, 0] = 0.0
    for kind in (spd, general, indefinite, upper, diagonal, lower, tied, zero_corner):
        ref = scipy.linalg.inv(kind)
        ours = np.array([inv2(m) for m in kind])
        np.testing.assert_array_equal(ours.view(np.int64), ref.view(np.int64))
    singular = np.array([[1.0, 1.0], [1.0, 1.0]])  # symmetric, its Cholesky's rest exactly 0
    with pytest.raises(np.linalg.LinAlgError):
        scipy.linalg.inv(singular)
    with pytest.raises(np.linalg.LinAlgError):
        inv2(singular)


@pytest.mark.parametrize("removed", ["accelerometer", "k", "s", "bias", "sideslip",
                                     "disturbance-slip", "gyro-scale", "asymmetry",
                                     "accel-bias", "accel-scale", "all"])
def test_an_ablated_ekf_removes_exactly_its_addition(run_nav, stream, removed):
    """experiments/ablation.py's variants: a removed state stays at its start value with
    zero variance at every step, a removed model term is zero, the accelerometer's update
    is gone; the rest of the model is untouched; one robot and the batch agree bit for
    bit; and the variant's estimate differs from the full EKF's (but for the slip noise,
    which changes only P)."""
    nav = run_nav  # with the disturbance-slip noise of a perturbed run
    assert nav.dist_lateral_var > 0 and nav.dist_along_var > 0 and nav.sideslip > 0
    pose0 = stream[0][None]
    cut = nav.ablated(removed)
    gone = set(ABLATIONS) if removed == "all" else {removed}
    frozen = {"bias": (4, 0.0), "s": (5, 1.0), "k": (6, 1.0), "gyro-scale": (7, 0.0),
              "asymmetry": (8, 0.0), "accel-bias": (9, 0.0), "accel-scale": (10, 0.0)}
    x1, p1 = _feed(EKF(cut, pose0), stream)
    x2, p2 = _feed(BatchEKF(cut, pose0, VectorOps), stream)
    np.testing.assert_array_equal(x1, x2)
    np.testing.assert_array_equal(p1, p2)
    for name, (i, start) in frozen.items():
        if name in gone:
            assert np.all(x1[:, i] == start) and not p1[:, i].any() and not p1[:, :, i].any()
        elif name in ("s", "accel-bias", "accel-scale") and "accelerometer" in gone:
            assert np.all(x1[:, i] == start) and p1[-1, i, i] > 0  # only the accelerometer
            # sees s, b_a and a (the centripetal term): without it, they keep their priors
        else:
            assert np.ptp(x1[:, i]) > 0, name  # still estimated
    assert cut.accel == ("accelerometer" not in gone)
    assert (cut.sideslip == 0.0 and cut.sideslip_dev == 0.0) == ("sideslip" in gone)
    assert (cut.dist_lateral_var == 0.0 and cut.dist_along_var == 0.0) == (
        "disturbance-slip" in gone)
    assert (cut.bias_walk_var == 0.0) == ("bias" in gone)
    assert cut.r.shape == ((1, 1) if "accelerometer" in gone else (2, 2))
    x_full, p_full = _feed(EKF(nav, pose0), stream)
    if removed == "disturbance-slip":
        # Position noise enters only P's position block, which feeds nothing back (x and
        # y are observed by no sensor): the estimate is the same bits, P is smaller.
        np.testing.assert_array_equal(x1, x_full)
        assert np.all(p1[1:, 0, 0] < p_full[1:, 0, 0]) and np.all(p1[1:, 1, 1] < p_full[1:, 1, 1])
    else:
        assert not np.array_equal(x1[:, :3], x_full[:, :3])


def test_an_unknown_ablation_is_named_in_the_error(nav):
    with pytest.raises(ValueError, match="unknown ablation gps, wheels; choose from "
                                         "accelerometer, k, s"):
        nav.ablated("wheels", "gps")
    from ddmr_mj.estimation.ukf import BatchUKF
    for ukf in (FilterpyUKF, BatchUKF):
        with pytest.raises(ValueError) as err:
            ukf(nav.ablated("accelerometer"), np.zeros((1, 3)))
        assert str(err.value) == ("the UKF is built for the gyro and the accelerometer; "
                                  "NavModel.ablated('accelerometer') is for the EKF")


def test_ekf_without_updates_is_odometry_exactly(nav, stream):
    pose0 = stream[0][None]
    x1, p1 = _feed(FilterpyEKF(nav, pose0, update=False), stream)
    x2, p2 = _feed(OdometryEstimator(nav, pose0, ScalarOps), stream)
    np.testing.assert_array_equal(x1[:, :3], x2[:, :3])  # the pose, bit for bit
    np.testing.assert_allclose(p1, p2, rtol=1e-12, atol=1e-18)
    x3, _ = _feed(BatchEKF(nav, pose0, VectorOps, update=False), stream)
    np.testing.assert_array_equal(x3[:, :3], x2[:, :3])


def test_belief_is_one_minus_sqrt_det_p():
    res = run(BUILTIN["eight"](), RunConfig(estimator="ekf", perturb=True, seed=0,
                                            duration=10.0))
    tr = res.trace
    expected = 1.0 - np.sqrt(np.linalg.det(tr.p_pose[0]))
    np.testing.assert_allclose(tr.belief[0], expected, rtol=0, atol=1e-15)
    assert np.all(np.diff(tr.belief[0][:50]) <= 0)  # uncertainty grows from the start
    assert belief(np.zeros((1, 3, 3)))[0] == 1.0


@pytest.mark.slow
@pytest.mark.parametrize("estimator", ["ekf", "ukf"])
def test_heading_wrap_around_does_not_disturb_the_estimate(estimator):
    # The eight's heading sweeps from 0.83 rad down to -3.97 rad, crossing -pi twice. The
    # ideal IMU: the largest heading error is then 0.012 rad (the EKF and the UKF),
    # where a wrap's glitch is 2 pi; with seed 0's MPU-6050 (gyro scale -1.04%) it is 0.053.
    res = run(BUILTIN["eight"](), RunConfig(estimator=estimator, sensors=SensorConfig.ideal()))
    tr = res.trace
    true_unwrapped = np.unwrap(tr.true_pose[0, :, 2])
    assert true_unwrapped.min() < -np.pi - 0.5
    est = tr.est_pose[0]
    assert np.all(est[:, 2] <= np.pi) and np.all(est[:, 2] > -np.pi)
    err = wrap_angle(est[:, 2] - tr.true_pose[0, :, 2])
    assert np.max(np.abs(err)) < 0.05
    steps = np.hypot(*np.diff(est[:, :2], axis=0).T)
    assert steps.max() < 0.01  # no jump in position where the heading wraps


def test_ukf_mean_across_pi(nav):
    """Sigma points straddling +-pi average on the circle, not to zero."""
    pose0 = np.array([[0.0, 0.0, np.pi - 0.001]])
    ukf, ekf = FilterpyUKF(nav, pose0), BatchEKF(nav, pose0, VectorOps)
    for _ in range(20):  # turning left in place through +pi
        for f in (ukf, ekf):
            f.step(np.array([0.002]), np.array([-0.002]), np.array([0.64]), np.array([0.0]),
                   None)
    assert abs(wrap_angle(ukf.x[0, 2] - ekf.x[0, 2])) < 1e-3
    assert abs(ukf.x[0, 2]) > 2.5


def test_noise_free_straight_drive_stays_within_1_mm():
    line = waypoints(np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]]), speed=0.1)
    for estimator in ("ekf", "odometry"):
        cfg = RunConfig(estimator=estimator, sensors=SensorConfig.noiseless())
        tr = run(line, cfg).trace
        err = np.hypot(*(tr.est_pose[0, :, :2] - tr.true_pose[0, :, :2]).T)
        assert np.max(err) < 1e-3, (estimator, np.max(err))
        assert tr.true_pose[0, -1, 0] == pytest.approx(1.0, abs=0.01)


@pytest.mark.slow
def test_nominal_tracking_with_the_ekf():
    """The nominal robot with the ideal IMU (with the default MPU-6050, seed 0's own gyro
    scale error alone costs the eight 4 cm, docs/results.md): RMS position error measured
    1.024, 1.044 and 0.413 cm (eight, flower, square); bound 1.25 x that."""
    for name, measured in (("eight", 0.01024), ("flower", 0.01044), ("square", 0.00413)):
        m = tracking_metrics(run(BUILTIN[name](), RunConfig(
            estimator="ekf", sensors=SensorConfig.ideal())).trace)
        assert m["rms_position_error_m"][0] <= 1.25 * measured, name


def test_linearise_is_motion_jacobians_and_process_noise_bit_for_bit(nav):
    """The EKFs' one-pass prediction against the separate functions the tests above check,
    for one state (floats, filterpy's path) and for a batch (arrays)."""
    rng = np.random.default_rng(5)
    xs = np.column_stack([rng.normal(size=(16, 3)) * [1, 1, 3], rng.normal(size=(16, 2)) * 0.1,
                          1 + 0.05 * rng.normal(size=(16, 2)), 0.01 * rng.normal(size=(16, 4))])
    dr, dl = rng.normal(size=(2, 16)) * 0.003
    dr[0] = dl[0] = 0.0  # standstill
    x_b, f_b, q_b = nav.linearise(VectorOps, xs, dr, dl)
    for i in range(len(xs)):
        x1, f1, q1 = nav.linearise(ScalarOps, xs[i], float(dr[i]), float(dl[i]))
        f, g = nav.jacobians(ScalarOps, xs[i], float(dr[i]), float(dl[i]))
        q = nav.process_noise(ScalarOps, xs[i], float(dr[i]), float(dl[i]), g)
        for got, want in ((x1, nav.motion(xs[i], dr[i], dl[i], ops=ScalarOps)), (f1, f),
                          (q1, q),
                          (x_b[i], x1), (f_b[i], f1), (q_b[i], q1)):
            assert np.array_equal(got, want)


def test_the_filterpy_wrappers_run_one_robot_and_say_so(nav):
    from ddmr_mj.core.numbers import ScalarOps

    two = np.zeros((2, 3))
    with pytest.raises(ValueError) as info:
        FilterpyUKF(nav, two)
    assert str(info.value) == "FilterpyUKF runs one robot; use BatchUKF for many"
    with pytest.raises(ValueError) as info:
        FilterpyEKF(nav, two, ScalarOps)
    assert str(info.value) == "FilterpyEKF runs one robot; use BatchEKF for many"


def test_the_truth_reference_claims_no_uncertainty():
    res = run(BUILTIN["eight"](), RunConfig(estimator="truth", duration=2.0))
    tr = res.trace
    assert not np.any(tr.p_pose) and np.all(tr.belief == 1.0)
    np.testing.assert_array_equal(tr.est_pose[0, 1:], tr.true_pose[0, 1:])


def test_the_initial_state_wraps_the_heading_and_starts_at_rest_with_unit_scales():
    from ddmr_mj.estimation import initial_state

    x = initial_state(np.array([[1.0, 2.0, 4.0], [0, 0, -3.5]]))
    np.testing.assert_allclose(x[:, 2], [4.0 - 2 * np.pi, -3.5 + 2 * np.pi], rtol=0,
                               atol=1e-15)
    np.testing.assert_array_equal(x[:, [0, 1]], [[1.0, 2.0], [0.0, 0.0]])
    np.testing.assert_array_equal(x[:, 3:], [[0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0]] * 2)
    assert x.dtype == float


def test_the_process_noise_is_the_documented_sum(nav):
    nav = nav.with_yaw_lag()  # every term, the yaw lag's too (0 without it)
    """Eq. (28)'s Q by hand: G diag(enc, enc, slip^2, lat^2 + q_lat, q_along) G' plus the
    bias walk, with slip = max_rel_dev |dth| + floor + lag_dev |c| and lat = beta_dev |dD
    dth| / Ts, where dth is the wheels' increment u plus the yaw lag's c."""
    from ddmr_mj.core.numbers import ScalarOps

    x = np.array([0.1, -0.2, 0.7, 0.3, 1e-3, 1.02, 0.98, 0.01, 0.004, 0.01, -0.01])
    dr, dl = 0.004, 0.0015
    _, g = nav.jacobians(ScalarOps, x, dr, dl)
    q = nav.process_noise(ScalarOps, x, dr, dl, g)
    dd = x[5] * 0.5 * ((1 + x[8]) * dr + dl)
    u = x[6] * ((1 + x[8]) * dr - dl) / (2 * nav.half_track)
    tau0, tau1, lag_dev = nav.yaw_lag
    c = (tau0 + tau1 * abs(x[3])) * (x[3] - u / nav.ts)
    dth = u + c
    slip = nav.slip_rel * abs(dth) + nav.slip_floor + lag_dev * abs(c)
    assert abs(c) > 1e-5 and lag_dev > 0  # the lag's term is there to be checked
    lat = nav.sideslip_dev * abs(dd * dth) / nav.ts
    qu = np.diag([nav.enc_var, nav.enc_var, slip**2, lat**2 + nav.dist_lateral_var,
                  nav.dist_along_var])
    want = g @ qu @ g.T
    want[4, 4] += nav.bias_walk_var
    np.testing.assert_allclose(q, want, rtol=1e-12, atol=1e-30)
    assert lat > 0 and nav.sideslip_dev > 0  # the lateral term is there to be checked


@pytest.mark.parametrize("name,batched", [
    (name, batched) for name in ("ekf", "ekf-paper", "ukf", "ekf-without-accelerometer")
    for batched in (False, True)] + [("filterpy-ekf", False), ("filterpy-ukf", False)])
def test_an_estimators_nis_is_nan_until_its_first_update(nav, name, batched):
    # The Estimator protocol: NaN for a sensor not (yet) used. The loop writes NaN at the
    # first sample itself, so only a direct check sees what a filter holds before a step.
    from ddmr_mj.estimation import ESTIMATORS
    if name.startswith("filterpy"):  # the reference wrappers, one robot only
        factory = FilterpyEKF if name == "filterpy-ekf" else FilterpyUKF
    else:
        factory = ESTIMATORS[name].build(batched)
    ops = VectorOps if batched else ScalarOps
    n = 3 if batched else 1
    est = factory(nav, np.zeros((n, 3)), ops)
    if isinstance(est.nis, np.ndarray):
        assert est.nis.dtype == np.float64
    nis = np.asarray(est.nis, dtype=float)  # None would fail
    assert nis.size == 2 * n  # (gyro, accel) per robot
    assert np.isnan(nis).all()
    one = 0.0 if not batched else np.zeros(n)
    est.step(one + 0.002, one + 0.001, one + 0.01, one + 0.0, np.zeros((n, 3)))
    assert np.isfinite(np.asarray(est.nis, dtype=float)[..., 0]).all()


#: The UKF's and the EKF's positions on those 1000 steps differ by at most 5.2e-4 m (measured
#: on the explicit tyre's stream; 6.2e-4 on MuJoCo's contact's): they
#: linearise differently at second order only, most in the gyro's bilinear ``(1 + g) omega``
#: (2.0e-5 m with the gyro scale frozen, 1.0e-5 m with the asymmetry frozen too).
#: Bound: the measurement x 3.
GAP_UKF_EKF_M = 1.6e-3


def test_the_batched_ukf_is_filterpys_ukf_bit_for_bit_on_a_stream_across_pi(nav, stream):
    # The sensor stream of a perturbed eight, whose heading crosses -pi: the vectorised
    # UKF does filterpy's operations (Merwe points, the circular heading mean, wrapped
    # residuals), so every step is the same bits; and it tracks the EKF on the same stream.
    from ddmr_mj.estimation.ukf import BatchUKF
    pose0 = stream[0][None]
    stream = (stream[0],) + tuple(a[:1000] for a in stream[1:])  # to 4 s past the crossing
    assert np.min(np.unwrap(stream[2].cumsum() * nav.ts + pose0[0, 2])) < -np.pi - 0.1
    nis1, nis2 = [], []
    x1, p1 = _feed(FilterpyUKF(nav, pose0), stream, nis1)
    x2, p2 = _feed(BatchUKF(nav, pose0, VectorOps), stream, nis2)
    np.testing.assert_array_equal(x2, x1)
    np.testing.assert_array_equal(p2, p1)
    np.testing.assert_array_equal(np.array(nis2), np.array(nis1))
    assert np.all(np.abs(x1[:, 2]) <= np.pi)
    xe, _ = _feed(EKF(nav, pose0), stream)
    gap = np.max(np.hypot(*(x1[:, :2] - xe[:, :2]).T))
    assert gap < GAP_UKF_EKF_M, gap


def _heading_nees(trace) -> float:
    err = wrap_angle(trace.est_pose[0, 1:, 2] - trace.true_pose[0, 1:, 2])
    return float(np.mean(err * err / trace.p_pose[0, 1:, 2, 2]))


@pytest.mark.slow
def test_the_gyro_scale_state_keeps_the_heading_consistent_under_a_scale_error():
    # A 2% gyro scale error (2 sigma of the filter's 1% prior), the IMU otherwise ideal, the
    # nominal robot: the heading NEES over the lap is 2.62 with the state as a consider
    # state (1.99 updating it, ekf-scale-state), 143 with it frozen (ekf-without-gyro-scale;
    # on MuJoCo's contact: 1.77 and 36.3). Bounds: 1.5 x the first; the second / 1.5.
    sensors = SensorConfig.ideal(gyro_scale_error=0.02, gyro_scale_std=0.01)
    nees = {e: _heading_nees(run(BUILTIN["eight"](), RunConfig(estimator=e,
                                                               sensors=sensors)).trace)
            for e in ("ekf", "ekf-without-gyro-scale")}
    assert nees["ekf"] < 1.5 * 2.62, nees
    assert nees["ekf-without-gyro-scale"] > 143 / 1.5, nees


@pytest.mark.slow
def test_the_asymmetry_state_learns_a_half_percent_radius_asymmetry():
    # The right wheels 0.5% larger, the ideal IMU, no disturbance: the EKF's estimation RMS
    # is 10.76 mm over the lap against 52.6 mm with the state frozen (the explicit tyre;
    # on MuJoCo's contact: 2.17 and 24.6 mm, its large yaw-slip noise making
    # the filter lean on the ideal gyro). Bounds: 1.5 x the first; the second / 1.5.
    from ddmr_mj.model.perturbation import PerturbationFactors

    base = RunConfig(sensors=SensorConfig.ideal(), perturb=True, disturbance=False,
                     factors=PerturbationFactors(wheel_radius_asymmetry=0.005))
    rms = {e: float(tracking_metrics(run(BUILTIN["eight"](), dataclasses.replace(
        base, estimator=e)).trace)["rms_estimation_error_m"][0])
        for e in ("ekf", "ekf-without-asymmetry")}
    assert rms["ekf"] < 1.5 * 10.76e-3, rms
    assert rms["ekf-without-asymmetry"] > 52.6e-3 / 1.5, rms


@pytest.mark.slow
def test_the_accelerometer_bias_state_keeps_the_wheel_radius_scale_honest():
    # The two-wheel robot, seed 0's MPU-6050 (a lateral accelerometer bias of 0.0247 m/s^2,
    # 2.5 mg) over 10 s: the EKF's estimation RMS is 0.62 cm; with the bias state
    # frozen the accelerometer's bias is read as a wheel-radius scale error and the
    # estimate is 11.4 cm off. Bounds: 1.5 x the first; the second at least 5 x that.
    base = RunConfig(model="ddmr_caster_contact", duration=10.0)
    res = {e: run(BUILTIN["eight"](), dataclasses.replace(base, estimator=e))
           for e in ("ekf", "ekf-without-accel-bias")}
    assert res["ekf"].imu["accel_bias_mps2"] == pytest.approx(0.0247, abs=1e-4)
    rms = {e: float(tracking_metrics(r.trace)["rms_estimation_error_m"][0])
           for e, r in res.items()}
    assert rms["ekf"] < 1.5 * 0.0062, rms
    assert rms["ekf-without-accel-bias"] > 5 * 1.5 * 0.0062, rms
