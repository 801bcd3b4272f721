"""Estimators: odometry, EKF (filterpy), UKF (filterpy), truth, and the degree of belief.

State (one robot): ``X = [x, y, theta, omega, b_g, s, k]``: the pose of point A, the yaw
rate over the last period, the gyro bias, the wheel-radius scale (true radius / nominal),
and the yaw-rate scale ``k`` (true yaw rate / the wheels' kinematic yaw rate). ``k`` is
there because a perturbed robot's effective track differs from the calibrated one: without
it, that systematic yaw-rate error is absorbed into the gyro bias, which then turns into
heading error wherever the yaw rate changes sign (the eight).

Motion model (prediction, paper eqs. 24 and 27): with the encoder rim displacements
``dR, dL`` over the period Ts (nominal radius), the true displacements are ``s dR, s dL``
and :func:`ddmr_mj.kinematics.chord_step` moves the pose with the calibrated effective
half track ``L_eff``: ``dD = s (dR + dL)/2``, ``dtheta = k (dR - dL)/(2 L_eff)``,
``omega = dtheta / Ts``, and the calibrated sideslip moves it ``-beta v omega Ts`` to its
left; ``b_g`` is a random walk, ``s`` and ``k`` are constants. Covariance (eq. 28):
``P = J_x P J_x' + J_u Q_u J_u' + Q_w``, where the inputs are ``(dR, dL, w, w_lat,
w_along)``: encoder quantisation noise on dR, dL, a yaw slip ``w``, and lateral and
longitudinal slips, all of which skid-steering adds.

Measurement model (eqs. 29-30): ``z = [gyro_z, accel_y]``,
``h(X) = [omega + b_g, s v_enc omega]``: the gyro measures the yaw rate plus its bias, the
lateral accelerometer the centripetal acceleration ``v omega`` at the IMU (at point A, so
d = 0 adds no tangential term). The centripetal term makes the wheel-radius scale
observable whenever the robot turns.

Every noise level is derived, not tuned per trajectory:

* encoder displacement: each count difference has two uniform quantisation errors, so a
  side mean of two wheels has variance ``(r q)^2 / 12`` for resolution q rad;
* yaw slip: standard deviation ``max_rel_dev |dtheta| + residual_rms Ts``, from the
  calibration's largest relative deviation of chi and its fit residual;
* lateral slip: standard deviation ``beta_max_dev |dD dtheta| / Ts``, the calibration's
  largest deviation of the sideslip coefficient;
* disturbance slip: when the run has the disturbance torque tau_d, longitudinal and
  lateral slip per period as the calibration measured them under the documented
  disturbance (unequal front and rear wheel torques push the chassis sideways), scaled by
  the disturbance level squared;
* gyro: white ``density / sqrt(Ts)``, bias walk ``walk sqrt(Ts)``, prior ``init_std``;
* accelerometer: white ``density / sqrt(Ts)`` plus the chassis vibration the calibration
  measured, scaled to Ts as white noise;
* wheel-radius scale: prior std from the perturbation range (uniform +-5% has std
  0.05 / sqrt 3), no walk;
* yaw-rate scale: prior std the calibration's largest relative deviation of chi.

``odometry`` runs the same prediction with no update (the paper's "no correction
technique"), so with its updates switched off the EKF is odometry, exactly.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.linalg
from filterpy.kalman import ExtendedKalmanFilter, MerweScaledSigmaPoints, UnscentedKalmanFilter

from ddmr_mj.arrays import ScalarOps
from ddmr_mj.kinematics import chord_step, wrap_angle
from ddmr_mj.robot import Calibration, NominalParameters, PerturbationRanges
from ddmr_mj.sensors import SensorConfig, counts_per_wheel_rev

NX = 7
NZ = 2
#: F's and G's constant entries; the others, at (_F_ROWS, _F_COLS) and (_G_ROWS, _G_COLS)
#: in the order NavModel._jacobians lists them, depend on the state and the input.
_F_TEMPLATE = np.diag([1.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0])
_F_ROWS, _F_COLS = np.array([(0, 2), (1, 2), (0, 5), (1, 5), (0, 6), (1, 6), (2, 6),
                             (3, 6)]).T
_G_TEMPLATE = np.zeros((NX, 5))
_G_TEMPLATE[2, 2] = 1.0
_G_ROWS, _G_COLS = np.array([(0, 0), (1, 0), (2, 0), (3, 0), (0, 1), (1, 1), (2, 1), (3, 1),
                             (0, 2), (1, 2), (0, 3), (1, 3), (0, 4), (1, 4)]).T

_H_TEMPLATE = np.zeros((NZ, NX))
_H_TEMPLATE[0, 3] = _H_TEMPLATE[0, 4] = 1.0  # the gyro sees omega + b_g


ESTIMATORS = ("ekf", "ukf", "odometry", "truth")


def _components(x: np.ndarray, *inputs):
    """The 7 state components: floats for one state ``(7,)``, (n,) rows for ``(n, 7)``;
    followed by ``inputs`` broadcast to match (floats, or (n,) arrays)."""
    if x.ndim == 1:
        xs = x.tolist()
        return (xs, *(float(u) for u in inputs)) if inputs else xs
    xs = x.T
    return (xs, *(np.broadcast_to(u, x.shape[:-1]) for u in inputs)) if inputs else xs


def belief(p_pose: np.ndarray) -> np.ndarray:
    """Degree of belief, eq. (31): ``bel = 1 - sqrt(det P)`` of the 3x3 pose covariance."""
    return 1.0 - np.sqrt(np.maximum(np.linalg.det(p_pose), 0.0))


@dataclasses.dataclass(frozen=True)
class NavModel:
    """The motion and measurement models with their noise, shared by every estimator."""

    ts: float
    half_track: float  # L_eff
    enc_var: float  # variance of a side-mean rim displacement (m^2)
    slip_rel: float
    slip_floor: float  # rad per period
    sideslip: float  # beta, s
    sideslip_dev: float  # largest deviation of beta, s
    dist_along_var: float  # disturbance-driven longitudinal slip, m^2 per period
    dist_lateral_var: float  # disturbance-driven lateral slip, m^2 per period
    bias_walk_var: float  # per period
    gyro_var: float
    accel_var: float
    p0_diag: tuple[float, ...]

    @classmethod
    def build(cls, params: NominalParameters, calib: Calibration, sensors: SensorConfig,
              ts: float, ranges: PerturbationRanges = PerturbationRanges(),
              disturbance_std: float = 0.0) -> NavModel:
        """``disturbance_std`` (N m) is the wheel disturbance the filter should expect (0 if
        none); its slip noise scales from the calibration's measurement, as std squared,
        and as white noise from the calibration's period to ``ts``."""
        q = 2 * math.pi / counts_per_wheel_rev(sensors, params.gear)
        d = (disturbance_std / calib.disturbance_std) ** 2 * ts / calib.disturbance_period
        return cls(
            ts=ts,
            half_track=calib.effective_half_track,
            enc_var=(calib.effective_wheel_radius * q) ** 2 / 12.0,
            slip_rel=calib.track_ratio_max_rel_dev,
            slip_floor=calib.yaw_rate_residual_rms * ts,
            sideslip=calib.sideslip,
            sideslip_dev=calib.sideslip_max_dev,
            dist_along_var=d * calib.disturbance_along**2,
            dist_lateral_var=d * calib.disturbance_lateral**2,
            bias_walk_var=(sensors.gyro_bias_walk**2) * ts,
            gyro_var=max(sensors.gyro_std(ts) ** 2, 1e-12),
            accel_var=max(sensors.accel_std(ts) ** 2
                          + calib.accel_vibration_std**2 * calib.accel_vibration_period / ts,
                          1e-10),
            p0_diag=(1e-6, 1e-6, 1e-6, 1e-2,
                     max(sensors.gyro_bias_init_std**2, 1e-10),
                     max((ranges.wheel_radius / math.sqrt(3.0)) ** 2, 1e-8),
                     calib.track_ratio_max_rel_dev**2),
        )

    @property
    def r(self) -> np.ndarray:
        return np.diag([self.gyro_var, self.accel_var])

    def p0(self) -> np.ndarray:
        return np.diag(self.p0_diag)

    # -- prediction --------------------------------------------------------------------
    def _increments(self, xs, dr, dl, slip, along=0.0):
        """(dD, dtheta, lateral) of one period: distance, heading change, sideslip; ``xs``
        are the state's components (:func:`_components`)."""
        dd = xs[5] * (0.5 * (dr + dl)) + along
        dth = xs[6] * ((dr - dl) / (2.0 * self.half_track)) + slip
        lat = -self.sideslip * (dd * dth) / self.ts
        return dd, dth, lat

    def motion(self, x, dr, dl, slip=0.0, lateral_slip=0.0, along_slip=0.0):
        """Eq. (24)/(27) on a batch ``x (..., 7)``; dr, dl ``(...)``.

        The distance is scaled by ``s``, the heading increment by ``k``; the calibrated
        sideslip moves the robot ``-beta v omega Ts`` to its left. ``slip``,
        ``lateral_slip`` and ``along_slip`` are the process-noise inputs (zero in the
        filters' prediction).
        """
        x = np.asarray(x, dtype=float)
        dd, dth, lat = self._increments(_components(x), dr, dl, slip, along_slip)
        out = x.copy()
        out[..., :3] = chord_step(x[..., :3], dd, dth, lat + lateral_slip)
        out[..., 3] = dth / self.ts
        return out

    def linearise(self, x, dr, dl):
        """``(f(x, u), F, Q)`` of eqs. (27)-(28), from one set of intermediates.

        ``f(x, u)`` equals :meth:`motion` without the noise inputs, ``F`` and ``Q`` equal
        :meth:`jacobians` and :meth:`process_noise`, bit for bit (a test checks it). The
        arithmetic runs per component: on floats for one robot's ``x (7,)`` (filterpy's
        state), on (n,) arrays for a batch.
        """
        x = np.asarray(x, dtype=float)
        xs, dr, dl = _components(x, dr, dl)
        parts = self._parts(xs, dr, dl)
        dd, dth, lat, c, sn = parts
        out = x.copy()
        out[..., 0] = xs[0] + (dd * c - lat * sn)  # kinematics.chord_step
        out[..., 1] = xs[1] + (dd * sn + lat * c)
        out[..., 2] = xs[2] + dth
        out[..., 3] = dth / self.ts
        f, g = self._jacobians(x.shape[:-1], xs, dr, dl, parts)
        return out, f, self._process_noise(dd, dth, g)

    def jacobians(self, x, dr, dl):
        """``F = df/dX (..., 7, 7)`` and ``G = df/d(dR, dL, w, w_lat, w_along) (..., 7, 5)``.

        ``w`` is the yaw slip added to the heading increment, ``w_lat`` the lateral and
        ``w_along`` the longitudinal slip.
        Each column follows from the derivatives of (dD, dtheta, lateral) by the chain rule.
        """
        x = np.asarray(x, dtype=float)
        xs, dr, dl = _components(x, dr, dl)
        return self._jacobians(x.shape[:-1], xs, dr, dl, self._parts(xs, dr, dl))

    def _parts(self, xs, dr, dl):
        """The intermediates of one prediction, shared by the state, F, G and Q."""
        dd, dth, lat = self._increments(xs, dr, dl, 0.0)
        mid = xs[2] + 0.5 * dth
        c, sn = np.cos(mid), np.sin(mid)
        if type(mid) is float:  # one robot: Python floats are cheaper than numpy scalars
            c, sn = float(c), float(sn)
        return dd, dth, lat, c, sn

    def _jacobians(self, shape, xs, dr, dl, parts):
        dd, dth, lat, c, sn = parts
        s, kk = xs[5], xs[6]
        l2 = 2.0 * self.half_track
        beta_t = self.sideslip / self.ts
        d_enc = 0.5 * (dr + dl)
        th_enc = (dr - dl) / l2

        def column(d_dd, d_mid, d_lat):
            return (d_dd * c - dd * sn * d_mid - d_lat * sn - lat * c * d_mid,
                    d_dd * sn + dd * c * d_mid + d_lat * c - lat * sn * d_mid)

        f_val = [*column(0.0, 1.0, 0.0), *column(d_enc, 0.0, -beta_t * d_enc * dth),
                 *column(0.0, 0.5 * th_enc, -beta_t * dd * th_enc), th_enc,
                 th_enc / self.ts]
        g_val = []
        for sign in (1.0, -1.0):
            d_dth = sign * kk / l2  # d(dtheta)/d(dR), d(dtheta)/d(dL)
            g_val += [*column(0.5 * s, 0.5 * d_dth, -beta_t * (0.5 * s * dth + dd * d_dth)),
                      d_dth, d_dth / self.ts]
        g_val += [*column(0.0, 0.5, -beta_t * dd), -sn, c,
                  *column(1.0, 0.0, -beta_t * dth)]
        if not shape:  # one robot: the values are floats
            f, g = _F_TEMPLATE.copy(), _G_TEMPLATE.copy()
            f[_F_ROWS, _F_COLS] = f_val
            g[_G_ROWS, _G_COLS] = g_val
        else:
            f = np.broadcast_to(_F_TEMPLATE, shape + (NX, NX)).copy()
            f[..., _F_ROWS, _F_COLS] = np.array(f_val).T
            g = np.broadcast_to(_G_TEMPLATE, shape + (NX, 5)).copy()
            g[..., _G_ROWS, _G_COLS] = np.array(g_val).T
        g[..., 3, 2] = 1.0 / self.ts
        return f, g

    def process_noise(self, x, dr, dl, g):
        """``G diag(enc, enc, slip^2, lat^2 + q_lat, q_along) G' + bias walk`` (eq. 28)."""
        xs, dr, dl = _components(np.asarray(x, dtype=float), dr, dl)
        dd, dth, _ = self._increments(xs, dr, dl, 0.0)
        return self._process_noise(dd, dth, g)

    def _process_noise(self, dd, dth, g):
        adth = abs(dth)
        slip = self.slip_rel * adth + self.slip_floor
        lat = self.sideslip_dev * (abs(dd) * adth) / self.ts
        # The diagonal of Q_u. slip * slip, not ** 2: numpy scalars square through pow().
        if type(dth) is float:
            qu = np.array([self.enc_var, self.enc_var, slip * slip,
                           lat * lat + self.dist_lateral_var, self.dist_along_var])
        else:
            qu = np.empty(np.shape(dth) + (5,))
            qu[..., 0] = qu[..., 1] = self.enc_var
            qu[..., 2] = slip * slip
            qu[..., 3] = lat * lat + self.dist_lateral_var
            qu[..., 4] = self.dist_along_var
        # G diag(qu) G': scaling G's columns is G @ diag(qu), exactly (the other terms are 0).
        q = (g * qu[..., None, :]) @ np.swapaxes(g, -1, -2)
        q[..., 4, 4] += self.bias_walk_var
        return q

    # -- measurement -------------------------------------------------------------------
    def hx(self, x, v_enc):
        x = np.asarray(x)
        z = np.empty(x.shape[:-1] + (NZ,))
        z[..., 0] = x[..., 3] + x[..., 4]
        z[..., 1] = x[..., 5] * v_enc * x[..., 3]
        return z

    def h_jacobian(self, x, v_enc):
        x = np.asarray(x)
        h = np.empty(x.shape[:-1] + (NZ, NX))
        h[...] = _H_TEMPLATE
        h[..., 1, 3] = x[..., 5] * v_enc
        h[..., 1, 5] = v_enc * x[..., 3]
        return h


def initial_state(pose0: np.ndarray) -> np.ndarray:
    pose0 = np.atleast_2d(np.asarray(pose0, dtype=float))
    x = np.zeros((len(pose0), NX))
    x[:, :3] = pose0
    x[:, 2] = wrap_angle(x[:, 2])
    x[:, 5] = 1.0
    x[:, 6] = 1.0
    return x


class Estimator:
    """Interface: ``step(dr, dl, gyro, accel_y, true_pose) -> (pose (n,3), P_pose (n,3,3))``.

    ``dr, dl`` are encoder rim displacements over the period (n,), ``gyro`` the measured
    z-rate (n,), ``accel_y`` the measured lateral specific force (n,), ``true_pose`` (n,3)
    is used by ``truth`` only.
    """

    name = "base"

    def __init__(self, model: NavModel, pose0: np.ndarray):
        self.model = model
        self.x = initial_state(pose0)
        self.p = np.broadcast_to(model.p0(), (len(self.x), NX, NX)).copy()

    @property
    def pose(self) -> np.ndarray:
        return self.x[:, :3]

    @property
    def p_pose(self) -> np.ndarray:
        return self.p[:, :3, :3]

    def step(self, dr, dl, gyro, accel_y, true_pose):
        raise NotImplementedError


def predict(model: NavModel, x: np.ndarray, p: np.ndarray, dr, dl):
    """Eqs. (27)-(28) for a batch: ``(x, P) -> (f(x, u), J_x P J_x' + J_u Q J_u')``.

    The one prediction shared by ``odometry`` and the batched EKF (filterpy's EKF makes
    the same products in the same order), so that the EKF without updates is odometry.
    """
    x_next, f, q = model.linearise(x, dr, dl)
    return x_next, f @ p @ np.swapaxes(f, -1, -2) + q


class TruthEstimator(Estimator):
    """The reference case: the true pose, with zero covariance (bel = 1)."""

    name = "truth"

    def __init__(self, model: NavModel, pose0: np.ndarray):
        super().__init__(model, pose0)
        self.p[:] = 0.0

    def step(self, dr, dl, gyro, accel_y, true_pose):
        self.x[:, :3] = true_pose
        return self.pose, self.p_pose


class OdometryEstimator(Estimator):
    """Dead reckoning: the shared prediction only, with its covariance (eq. 28)."""

    name = "odometry"

    def step(self, dr, dl, gyro, accel_y, true_pose):
        if len(self.x) == 1:  # one robot: the float path, the same bits
            dr, dl = _floats(dr, dl)
            x, p = predict(self.model, self.x[0], self.p[0], dr, dl)
            x[2] = ScalarOps.wrap(float(x[2]))
            self.x[0], self.p[0] = x, p
        else:
            self.x, self.p = predict(self.model, self.x, self.p, dr, dl)
            self.x[:, 2] = wrap_angle(self.x[:, 2])
        return self.pose, self.p_pose


class BatchEKF(Estimator):
    """Eqs. (27)-(30) in plain numpy, vectorised over robots (used by the batch runner).

    It performs filterpy's operations in filterpy's order (``scipy.linalg.inv`` for the
    innovation covariance, the same products and association), so that robot i of a batch
    computes the same bits as :class:`FilterpyEKF` on robot i alone.

    Eq. (30)'s covariance update is written in Joseph form,
    ``P = (I - KH) P (I - KH)' + K R K'``, algebraically equal to ``(I - KH) P`` for the
    optimal gain and symmetric positive by construction (filterpy uses the same form).
    """

    name = "ekf"

    def __init__(self, model: NavModel, pose0: np.ndarray, update: bool = True):
        super().__init__(model, pose0)
        self.update_enabled = update
        self._eye = np.eye(NX)
        self._r = model.r

    def step(self, dr, dl, gyro, accel_y, true_pose):
        m = self.model
        x, p = predict(m, self.x, self.p, dr, dl)
        if self.update_enabled:
            v_enc = 0.5 * (dr + dl) / m.ts
            h = m.h_jacobian(x, v_enc)
            ht = np.swapaxes(h, -1, -2)
            pht = p @ ht
            s = h @ pht + self._r
            k = pht @ scipy.linalg.inv(s)  # filterpy's inverse, batched per slice
            y = np.stack([gyro, accel_y], axis=-1) - m.hx(x, v_enc)
            x = x + (k @ y[..., None])[..., 0]
            ikh = self._eye - k @ h
            p = ikh @ p @ np.swapaxes(ikh, -1, -2) + k @ self._r @ np.swapaxes(k, -1, -2)
        x[:, 2] = wrap_angle(x[:, 2])
        self.x, self.p = x, p
        return self.pose, self.p_pose


def _floats(*values) -> list[float]:
    """One robot's inputs as floats, given as floats or as arrays of one element."""
    return [float(v) if isinstance(v, float) else float(np.reshape(v, -1)[0]) for v in values]


class _NavEKF(ExtendedKalmanFilter):
    """filterpy's EKF with the nonlinear prediction of eq. (27).

    filterpy's ``predict`` calls ``predict_x`` for the state and then forms
    ``F P F' + Q``; the wrapper sets ``prediction``, ``F`` and ``Q`` together from one
    :meth:`NavModel.linearise` before calling it.
    """

    def __init__(self, model: NavModel):
        super().__init__(dim_x=NX, dim_z=NZ)
        self.nav = model
        self.prediction = None  # f(x, u), computed with F and Q by NavModel.linearise

    def predict_x(self, u=0):
        self.x = self.prediction


class FilterpyEKF(Estimator):
    """filterpy's ``ExtendedKalmanFilter``, wrapped thinly (one robot)."""

    name = "ekf"

    def __init__(self, model: NavModel, pose0: np.ndarray, update: bool = True):
        super().__init__(model, pose0)
        if len(self.x) != 1:
            raise ValueError("FilterpyEKF runs one robot; use BatchEKF for many")
        self.kf = _NavEKF(model)
        self.kf.x = self.x[0].copy()
        self.kf.P = self.p[0].copy()
        self.kf.R = model.r
        self.update_enabled = update

    def step(self, dr, dl, gyro, accel_y, true_pose):
        m, kf = self.model, self.kf
        dr, dl, gyro, accel_y = _floats(dr, dl, gyro, accel_y)
        kf.prediction, kf.F, kf.Q = m.linearise(kf.x, dr, dl)
        kf.predict()
        if self.update_enabled:
            v_enc = 0.5 * (dr + dl) / m.ts
            kf.update(np.array([gyro, accel_y]), m.h_jacobian, m.hx,
                      args=(v_enc,), hx_args=(v_enc,))
        kf.x[2] = ScalarOps.wrap(float(kf.x[2]))
        self.x[0], self.p[0] = kf.x, kf.P
        return self.pose, self.p_pose


def _ukf_mean(sigmas, weights):
    x = np.dot(weights, sigmas)
    x[2] = math.atan2(np.dot(weights, np.sin(sigmas[:, 2])), np.dot(weights, np.cos(sigmas[:, 2])))
    return x


def _ukf_residual(a, b):
    y = np.subtract(a, b)
    y[2] = wrap_angle(y[2])
    return y


class FilterpyUKF(Estimator):
    """filterpy's ``UnscentedKalmanFilter`` on the same models (one robot).

    Merwe scaled sigma points (alpha 0.3, beta 2, kappa 0); the heading is averaged on the
    circle and its residuals wrapped. The additive process noise is the same linearised
    ``J_u Q_u J_u'`` as the EKF's, so the two differ only in how they propagate the mean
    and covariance through the nonlinear models.
    """

    name = "ukf"

    def __init__(self, model: NavModel, pose0: np.ndarray):
        super().__init__(model, pose0)
        if len(self.x) != 1:
            raise ValueError("FilterpyUKF runs one robot")
        points = MerweScaledSigmaPoints(NX, alpha=0.3, beta=2.0, kappa=0.0,
                                        subtract=_ukf_residual)
        self.kf = UnscentedKalmanFilter(
            dim_x=NX, dim_z=NZ, dt=model.ts, points=points,
            fx=lambda x, dt, dr, dl: model.motion(x, dr, dl),
            hx=lambda x, v_enc: model.hx(x, v_enc),
            x_mean_fn=_ukf_mean, residual_x=_ukf_residual,
        )
        self.kf.x = self.x[0].copy()
        self.kf.P = self.p[0].copy()
        self.kf.R = model.r

    def step(self, dr, dl, gyro, accel_y, true_pose):
        m, kf = self.model, self.kf
        dr, dl, gyro, accel_y = _floats(dr, dl, gyro, accel_y)
        _, g = m.jacobians(kf.x, dr, dl)
        kf.Q = m.process_noise(kf.x, dr, dl, g)
        kf.predict(dr=dr, dl=dl)
        kf.update(np.array([gyro, accel_y]), v_enc=0.5 * (dr + dl) / m.ts)
        kf.x[2] = wrap_angle(kf.x[2])
        self.x[0], self.p[0] = kf.x, kf.P
        return self.pose, self.p_pose


def make_estimator(name: str, model: NavModel, pose0: np.ndarray, batch: bool = False):
    """Build an estimator by name for ``len(pose0)`` robots."""
    if name not in ESTIMATORS:
        raise ValueError(f"unknown estimator {name!r}; choose from {', '.join(ESTIMATORS)}")
    if name == "truth":
        return TruthEstimator(model, pose0)
    if name == "odometry":
        return OdometryEstimator(model, pose0)
    if name == "ekf":
        return BatchEKF(model, pose0) if batch else FilterpyEKF(model, pose0)
    if batch:
        raise ValueError("the ukf has no batched implementation yet; run it single")
    return FilterpyUKF(model, pose0)
