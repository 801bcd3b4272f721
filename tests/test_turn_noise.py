"""The accelerometer's noise that grows with the turn (issue 33, item 2): measured on the
calibration's manoeuvres, scaled with the disturbance, and used at the predicted yaw rate
by every filter."""

import dataclasses

import numpy as np
import pytest

from ddmr_mj.core.numbers import ScalarOps, VectorOps
from ddmr_mj.estimation import NavModel, initial_state
from ddmr_mj.estimation.filters import EKF, BatchEKF
from ddmr_mj.estimation.ukf import BatchUKF, FilterpyUKF
from ddmr_mj.model.calibration import Calibration
from ddmr_mj.model.disturbance import DisturbanceConfig
from ddmr_mj.model.manoeuvres import CONTROL_PERIOD_S, IMU_TICKS, drive_steady
from ddmr_mj.model.perturbation import SeedStreams
from ddmr_mj.model.robot import NominalParameters, RobotIndex, load_model
from ddmr_mj.sensing.sensors import Encoders, SensorConfig


def _residual_std(model, vr, vl, seed):
    """The noise-free lateral reading less the model v_enc omega, on a PI-held manoeuvre
    (3 s settling, 4 s measured), under the calibration's disturbance seed ``seed`` (None:
    undisturbed)."""
    params, idx = NominalParameters.from_model(model), RobotIndex.from_model(model)
    calib = Calibration.load()
    scale = Encoders(params.encoder_counts_per_wheel_rev).resolution \
        * calib.effective_wheel_radius
    n = round(7.0 / CONTROL_PERIOD_S)
    torque = None if seed is None else DisturbanceConfig().sample(
        SeedStreams.for_calibration(seed).disturbance, n, CONTROL_PERIOD_S, len(idx.wheels))
    rows, lateral = [], []
    drive_steady(model, vr, vl, 3.0, 4.0, torque, rows, lateral)
    a = np.array(rows)
    ts = IMU_TICKS * CONTROL_PERIOD_S
    inc = (a[1:, 3:] - a[:-1, 3:]) * scale
    v = 0.5 * (inc[:, list(idx.right)].mean(axis=1) + inc[:, list(idx.left)].mean(axis=1)) / ts
    w = np.diff(np.unwrap(a[:, 2])) / ts
    assert len(lateral) == len(w)  # one reading per period between two rows
    return float(np.std(np.array(lateral) - v * w))


def test_the_accelerometers_model_error_grows_with_the_turn_under_the_disturbance():
    """Turning in place under the disturbance torque, the lateral reading departs from
    v_enc omega by an amount that grows with the yaw rate (measured: 0.035 to 0.040 m/s^2
    at 0.57 rad/s, 0.049 to 0.057 at 1.07 rad/s, 1e-4 driving straight); undisturbed, the
    model holds to 3e-4. Bounds: the faster spin's at least 1.15 times the slower's, the
    slower's 50 times the straight drive's, the undisturbed below 1e-3."""
    model = load_model()
    slow, fast = (_residual_std(model, s, -s, 0) for s in (0.08, 0.15))
    straight = _residual_std(model, 0.1, 0.1, 0)
    assert fast > 1.15 * slow and slow > 50 * straight
    assert _residual_std(model, 0.15, -0.15, None) < 1e-3


def test_the_calibrated_turn_term_scales_with_the_disturbance_it_was_measured_under():
    """NavModel.accel_turn is the calibration's std per rad/s times the ratio of the
    expected disturbance's std to the calibration's (a std: the ratio, not its square);
    zero without a disturbance."""
    calib = Calibration.load()
    params = NominalParameters.from_model(load_model())
    assert calib.accel_turn > 0.01  # measured 0.0535 m/s^2 per rad/s
    std = calib.disturbance_std
    for level, want in ((0.0, 0.0), (std, calib.accel_turn), (2 * std, 2 * calib.accel_turn)):
        nav = NavModel.build(params, calib, SensorConfig(), 0.02, disturbance_std=level)
        assert nav.accel_turn == pytest.approx(want, rel=1e-12)


def _pair(turn=0.08):
    calib = Calibration.load()
    params = NominalParameters.from_model(load_model())
    nav = NavModel.build(params, calib, SensorConfig(), 0.02, disturbance_std=0.01)
    return dataclasses.replace(nav, accel_turn=turn)


@pytest.mark.parametrize("kind", ["ekf-single", "ekf-batch", "ukf-batch", "ukf-single"])
def test_every_filter_takes_the_accelerometers_variance_at_the_predicted_yaw_rate(kind):
    """One step of a turning robot: the filter with the turn term equals, to rounding, the
    same filter whose accelerometer variance is fixed at accel_var + (c omega)^2 for the
    prior's yaw rate omega (the inputs turn it at 0.93 rad/s); the term changes the step
    (it is not ignored)."""
    nav = _pair()
    pose0 = np.array([[0.3, -0.2, 0.4]])
    x0 = initial_state(pose0)
    dr, dl = 0.0024, -0.0014  # rim displacements of one period: a turn, slowly forward
    prior = nav.motion(x0, np.array([dr]), np.array([dl]))
    omega = float(prior[0, 3])
    assert abs(omega) > 0.5
    fixed = dataclasses.replace(nav, accel_turn=0.0,
                                accel_var=nav.accel_var + (nav.accel_turn * omega) ** 2)
    plain = dataclasses.replace(nav, accel_turn=0.0)

    def step(model):
        if kind == "ekf-single":
            f = EKF(model, pose0, ScalarOps)
        elif kind == "ekf-batch":
            f = BatchEKF(model, pose0, VectorOps)
        elif kind == "ukf-single":  # filterpy's UKF: the single-robot reference
            f = FilterpyUKF(model, pose0, ScalarOps)
        else:
            f = BatchUKF(model, pose0, VectorOps)
        f.step(dr, dl, omega + 0.01, 0.05, None)
        return f.x[0].copy(), f.p[0].copy()

    x_turn, p_turn = step(nav)
    x_fix, p_fix = step(fixed)
    x_plain, _ = step(plain)
    np.testing.assert_allclose(x_turn, x_fix, rtol=0, atol=1e-15)
    np.testing.assert_allclose(p_turn, p_fix, rtol=1e-12, atol=1e-18)
    assert not np.allclose(x_turn, x_plain, rtol=0, atol=1e-12)
