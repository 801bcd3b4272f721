"""The navigation model shared by every filter: motion, measurement, Jacobians, noise.

State (one robot): ``X = [x, y, theta, omega, b_g, s, k, g, e, b_a, a]``: the pose of
point A, the yaw rate over the last period, the gyro bias, the wheel-radius scale (true
radius / nominal), the yaw-rate scale ``k`` (true yaw rate / the wheels' kinematic one),
and the gyro's scale-factor error ``g``, the left/right wheel-radius asymmetry
``e`` (right radius = ``1 + e`` times the left, Borenstein and Feng's ``E_d - 1``), and the
lateral accelerometer's bias ``b_a`` and scale error ``a``. ``k`` keeps a perturbed
robot's yaw-rate error out of the gyro bias (which would turn it into heading error where
the yaw rate changes sign). ``g`` and ``a`` are not observable (only ``(1 + g) k`` and
``(1 + a) s`` are): they carry the datasheet tolerances into P, without which the heading
variance is 40 times too small (ANEES 47). ``e`` turns the robot in proportion to
the distance driven, which no other term describes; ``b_a``, observable as ``v omega``
changes, keeps a residual bias from being read as a wheel-radius error.
docs/ground_truth.md measures each (the ``ekf-without-X`` ablations).

Motion model (prediction, paper eqs. 24 and 27): with the encoder rim displacements
``dR, dL`` over the period Ts (nominal radius), the true displacements are ``s dR', s dL``
with ``dR' = (1 + e) dR``, and :func:`ddmr_mj.core.kinematics.chord_step` moves the pose with
the calibrated effective half track ``L_eff``: ``dD = s (dR' + dL)/2``, ``dtheta = k (dR'
- dL)/(2 L_eff)``, in ``ekf-yaw-lag``'s model (:meth:`NavModel.with_yaw_lag`) plus ``tau
(omega_prev - k (dR' - dL)/(2 L_eff Ts))``, the chassis's yaw lag behind its wheels where
the yaw rate changes, with ``tau = tau0 + tau1 |omega_prev|`` at the prior's yaw rate
(calibrated on weaves, :mod:`ddmr_mj.model.yawlag`); ``omega = dtheta / Ts``, and the
calibrated sideslip moves it ``-beta v omega Ts`` to its left; ``b_g`` is a random walk,
the rest constants. Covariance (eq. 28):
``P = J_x P J_x' + J_u Q_u J_u' + Q_w``, where the inputs are ``(dR, dL, w, w_lat,
w_along)``: encoder quantisation noise on dR, dL, a yaw slip ``w``, and lateral and
longitudinal slips, all of which skid-steering adds.

Measurement model (eqs. 29-30): ``z = [gyro_z, accel_y]``, ``h(X) = [(1 + g) omega + b_g,
(1 + a) s v_enc omega + b_a]``: the gyro measures the yaw rate, the lateral accelerometer
the centripetal acceleration ``v omega`` at the IMU (at point A, so d = 0 adds no
tangential term), each scaled by its error, plus its bias; the centripetal term makes the
wheel-radius scale observable whenever the robot turns.

Every noise level is derived, not tuned per trajectory:

* encoder displacement: each count difference has two uniform quantisation errors, so a
  side mean of two wheels has variance ``(r q)^2 / 12`` for resolution q rad;
* yaw slip: standard deviation ``max_rel_dev |dtheta| + residual_rms Ts``, from the
  calibration's largest relative deviation of chi and its fit residual, and with the yaw
  lag ``+ lag_dev |c|``, its correction ``c`` times its relative uncertainty: the weaves'
  largest deviation of the lag and the inertia and mass ranges' stds, in quadrature (the
  lag grows with the yaw inertia and shrinks with the mass: 20% more of either moves it
  by +14% and -12%);
* lateral slip: standard deviation ``beta_max_dev |dD dtheta| / Ts``, the calibration's
  largest deviation of the sideslip coefficient;
* disturbance slip: under the disturbance torque tau_d, longitudinal and lateral slip per
  period as the calibration measured them on its manoeuvres under it, scaled by the
  disturbance level squared;
* gyro: white ``density / sqrt(Ts)``, bias walk ``walk sqrt(Ts)``, prior ``init_std``;
* accelerometer: white ``density / sqrt(Ts)`` plus the chassis vibration the calibration
  measured, scaled to Ts as white noise, plus ``(c omega)^2`` at the prior's yaw rate: the
  calibration's turn term under the disturbance (:meth:`NavModel.accel_var_at`);
* gyro scale, accelerometer bias and scale: prior std the sensors' ``gyro_scale_std``,
  ``accel_bias_std``, ``accel_scale_std`` (1%, 1 mg, 1% for the MPU-6050); asymmetry: the
  range's (uniform +-0.5%: std 0.005 / sqrt 3); each a constant, floored at std 1e-5 (the
  ideal IMU, the paper's ranges) so that the UKF's Cholesky factor exists;
* wheel-radius scale: prior std the range's (uniform +-5%: 0.05 / sqrt 3), no walk; the
  pose known to 1 mm and 1 mrad (std; the run starts there), the yaw rate to 0.1 rad/s;
* yaw-rate scale: prior std the larger of the calibration's largest relative deviation of
  chi and the wheel-radius range's std: a wider or narrower wheel scales the yaw rate as
  it scales the distance (on a skid-steer the first is the larger; on the two-wheel
  robot, which does not skid, the second).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ddmr_mj.core.kinematics import chord_step, wrap_angle
from ddmr_mj.core.numbers import VectorOps
from ddmr_mj.estimation import navjacobian
from ddmr_mj.estimation.gates import GateConfig
from ddmr_mj.model.calibration import Calibration
from ddmr_mj.model.perturbation import PerturbationRanges
from ddmr_mj.model.robot import NominalParameters
from ddmr_mj.sensing.sensors import SensorConfig, counts_per_wheel_rev

NX = 11
NZ = 2
#: The EKF's additions over the paper's 3-state filter, each of which
#: :meth:`NavModel.ablated` can remove (experiments/ablation.py).
ABLATIONS = {
    "accelerometer": "no accelerometer update (the gyro's alone)",
    "k": "yaw-rate scale k frozen at 1",
    "s": "wheel-radius scale s frozen at 1",
    "bias": "gyro bias frozen at 0 (no bias state)",
    "sideslip": "no calibrated sideslip beta (nor its deviation's noise)",
    "disturbance-slip": "no disturbance-driven slip noise",
    "gyro-scale": "gyro scale error frozen at 0 (the gyro the heading's scale reference)",
    "asymmetry": "wheel-radius asymmetry frozen at 0",
    "accel-bias": "accelerometer bias frozen at 0",
    "accel-scale": "accelerometer scale error frozen at 0",
}
GYRO_SCALE = 7  # g's index in X; the ablations that freeze a state: its index in X
_FROZEN = {"s": 5, "k": 6, "gyro-scale": GYRO_SCALE, "asymmetry": 8, "accel-bias": 9,
           "accel-scale": 10}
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
    accel: bool = True  # the accelerometer update (False: the gyro's alone, z = [gyro_z])
    consider: tuple[int, ...] = ()  # Schmidt-Kalman consider states: their rows of K are 0
    gates: tuple[float, float] = (math.inf, math.inf)  # (gyro, accel) NIS gates; inf: none
    accel_turn: float = 0.0  # accelerometer std per rad/s of yaw rate (accel_var_at)
    #: The chassis's yaw lag (tau0 s, tau1 s per rad/s, its relative std): (0, 0, 0) off,
    #: as in every filter but ``ekf-yaw-lag``.
    yaw_lag: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: The calibration's identified lag, which :meth:`with_yaw_lag` turns on.
    yaw_lag_identified: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def build(cls, params: NominalParameters, calib: Calibration, sensors: SensorConfig,
              ts: float, ranges: PerturbationRanges = PerturbationRanges(),
              disturbance_std: float = 0.0, gates: GateConfig = GateConfig()) -> NavModel:
        """``disturbance_std`` (N m): the wheel disturbance to expect (0: none); its slip
        noise scales as std squared and as white noise to ``ts``; ``gates``: NIS gates."""
        q = 2 * math.pi / counts_per_wheel_rev(sensors, params)
        d = (disturbance_std / calib.disturbance_std) ** 2 * ts / calib.disturbance_period
        return cls(
            ts=ts, gates=gates.thresholds,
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
            accel_turn=calib.accel_turn_at(disturbance_std),
            yaw_lag_identified=(calib.yaw_lag, calib.yaw_lag_per_rate,
                     math.hypot(calib.yaw_lag_max_rel_dev, ranges.inertia / math.sqrt(3.0),
                                ranges.mass / math.sqrt(3.0))),
            accel_var=max(sensors.accel_std(ts) ** 2
                          + calib.accel_vibration_std**2 * calib.accel_vibration_period / ts,
                          1e-10),
            p0_diag=(1e-6, 1e-6, 1e-6, 1e-2,
                     max(sensors.gyro_bias_init_std**2, 1e-10),
                     max((ranges.wheel_radius / math.sqrt(3.0)) ** 2, 1e-8),
                     max(calib.track_ratio_max_rel_dev**2,
                         (ranges.wheel_radius / math.sqrt(3.0)) ** 2),
                     max(sensors.gyro_scale_std**2, 1e-10),
                     max((ranges.wheel_radius_asymmetry / math.sqrt(3.0)) ** 2, 1e-10),
                     max(sensors.accel_bias_std**2, 1e-10),
                     max(sensors.accel_scale_std**2, 1e-10)),
        )

    @property
    def r(self) -> np.ndarray:
        return np.diag([self.gyro_var, self.accel_var][:self.nz])

    def accel_var_at(self, omega):
        """``accel_var + (accel_turn omega)^2`` at the yaw rate ``omega`` (float or (n,))."""
        turn = self.accel_turn * omega
        return self.accel_var + turn * turn

    @property
    def nz(self) -> int:
        """Measurements per period: gyro and accelerometer, or the gyro alone."""
        return NZ if self.accel else 1

    def ablated(self, *names: str) -> NavModel:
        """This model without the named additions over the paper's filter (:data:`ABLATIONS`;
        ``"all"``): a state frozen at its start (zero prior variance and walk: its row and
        column of P stay zero), the accelerometer update dropped, or a term set to zero."""
        if "all" in names:
            names = tuple(ABLATIONS)
        unknown = sorted(set(names) - set(ABLATIONS))
        if unknown:
            raise ValueError(f"unknown ablation {', '.join(unknown)}; choose from "
                             f"{', '.join(ABLATIONS)} or all")
        p0 = list(self.p0_diag)
        changes: dict = {}
        if "accelerometer" in names:
            changes["accel"] = False
        if "bias" in names:
            p0[4] = 0.0
            changes["bias_walk_var"] = 0.0
        for name in set(names) & set(_FROZEN):
            p0[_FROZEN[name]] = 0.0
        if "sideslip" in names:
            changes.update(sideslip=0.0, sideslip_dev=0.0)
        if "disturbance-slip" in names:
            changes.update(dist_along_var=0.0, dist_lateral_var=0.0)
        return dataclasses.replace(self, p0_diag=tuple(p0), **changes)

    def with_yaw_lag(self) -> NavModel:
        """This model with the calibration's yaw lag in its prediction (unchanged for a
        calibration without one)."""
        return dataclasses.replace(self, yaw_lag=self.yaw_lag_identified)

    def considered(self, *states: int) -> NavModel:
        """``states`` (indices into X) as consider states: kept in P, never moved."""
        bad = [i for i in states if not 0 <= i < NX]
        if bad:
            raise ValueError(f"consider state {bad[0]} is not an index of the {NX}-state X")
        return dataclasses.replace(self, consider=tuple(sorted(set(self.consider) | set(states))))

    def p0(self) -> np.ndarray:
        return np.diag(self.p0_diag)

    # -- prediction --------------------------------------------------------------------
    def _increments(self, xs, dr, dl, slip, along=0.0):
        """(dD, dtheta, lateral, the yaw lag's correction in dtheta) of one period from the
        state's components ``xs`` (the correction 0.0 without the lag)."""
        drr = dr + xs[8] * dr  # the right rim's, at the asymmetry e
        dd = xs[5] * (0.5 * (drr + dl)) + along
        dth = xs[6] * ((drr - dl) / (2.0 * self.half_track))
        lag = 0.0
        if self.lagged:
            lag = self._lag(xs, dth)[0]
            dth = dth + lag
        dth = dth + slip
        lat = -self.sideslip * (dd * dth) / self.ts
        return dd, dth, lat, lag

    def _lag(self, xs, u):
        """``(c, b, d3)`` of the chassis's yaw lag on the wheels' heading increment ``u``:
        the correction ``c = tau (omega - u / Ts)`` with ``tau = tau0 + tau1 |omega|`` at
        the prior's yaw rate ``omega``, ``b = d(u + c)/du`` and ``d3 = dc/d omega``."""
        w = xs[3]
        tau = self.yaw_lag[0] + self.yaw_lag[1] * abs(w)
        rel = w - u / self.ts
        return tau * rel, 1.0 - tau / self.ts, tau + self.yaw_lag[1] * np.sign(w) * rel

    @property
    def lagged(self) -> bool:
        return self.yaw_lag[0] != 0.0 or self.yaw_lag[1] != 0.0

    def motion(self, x, dr, dl, slip=0.0, lateral_slip=0.0, along_slip=0.0, ops=VectorOps):
        """Eq. (24)/(27) on a batch ``x (..., 11)``; dr, dl ``(...)`` (or, with ``ops`` =
        ``ScalarOps``, on one state ``x (11,)`` and floats).

        The distance is scaled by ``s``, the heading increment by ``k``; the calibrated
        sideslip moves the robot ``-beta v omega Ts`` to its left. ``slip``,
        ``lateral_slip`` and ``along_slip`` are the process-noise inputs (zero in the
        filters' prediction).
        """
        x = np.asarray(x, dtype=float)
        dd, dth, lat, _ = self._increments(ops.columns(x), dr, dl, slip, along_slip)
        out = x.copy()
        out[..., :3] = chord_step(x[..., :3], dd, dth, lat + lateral_slip)
        out[..., 3] = dth / self.ts
        return out

    def linearise(self, ops, x, dr, dl):
        """``(f(x, u), F, Q)`` of eqs. (27)-(28), from one set of intermediates.

        ``f(x, u)`` equals :meth:`motion` without the noise inputs, ``F`` and ``Q`` equal
        :meth:`jacobians` and :meth:`process_noise`, bit for bit (a test checks it). The
        arithmetic runs per component on the backend ``ops``: on floats for one robot's
        ``x (11,)`` (``ScalarOps``; filterpy's state), on (n,) arrays for a batch ``x
        (n, 11)`` (``VectorOps``).
        """
        x = np.asarray(x, dtype=float)
        xs, dr, dl = ops.columns(x, dr, dl)
        parts = self._parts(ops, xs, dr, dl)
        dd, dth, lat, c, sn, lag = parts
        out = x.copy()
        out[..., 0] = xs[0] + (dd * c - lat * sn)  # kinematics.chord_step
        out[..., 1] = xs[1] + (dd * sn + lat * c)
        out[..., 2] = xs[2] + dth
        out[..., 3] = dth / self.ts
        f, g = self._jacobians(ops, len(x), xs, dr, dl, parts)
        return out, f, self._process_noise(ops, len(x), dd, dth, g, lag)

    def jacobians(self, ops, x, dr, dl):
        """``F = df/dX (..., 11, 11)`` and ``G = df/d(dR, dL, w, w_lat, w_along) (..., 11, 5)``.

        ``w`` is the yaw slip added to the heading increment, ``w_lat`` the lateral and
        ``w_along`` the longitudinal slip.
        Each column follows from the derivatives of (dD, dtheta, lateral) by the chain rule.
        """
        x = np.asarray(x, dtype=float)
        xs, dr, dl = ops.columns(x, dr, dl)
        return self._jacobians(ops, len(x), xs, dr, dl,
                               self._parts(ops, xs, dr, dl))

    def _parts(self, ops, xs, dr, dl):
        """The intermediates of one prediction, shared by the state, F, G and Q."""
        dd, dth, lat, lag = self._increments(xs, dr, dl, 0.0)
        mid = xs[2] + 0.5 * dth
        return dd, dth, lat, ops.cos(mid), ops.sin(mid), lag

    def _jacobians(self, ops, n, xs, dr, dl, parts):
        return navjacobian.jacobians(self, ops, n, xs, dr, dl, parts)


    def process_noise(self, ops, x, dr, dl, g):
        """``G diag(enc, enc, slip^2, lat^2 + q_lat, q_along) G' + bias walk`` (eq. 28)."""
        x = np.asarray(x, dtype=float)
        xs, dr, dl = ops.columns(x, dr, dl)
        dd, dth, _, lag = self._increments(xs, dr, dl, 0.0)
        return self._process_noise(ops, len(x), dd, dth, g, lag)

    def _process_noise(self, ops, n, dd, dth, g, lag=0.0):
        adth = abs(dth)
        slip = self.slip_rel * adth + self.slip_floor
        if self.lagged:  # the lag's own uncertainty: relative to its correction ``lag``
            slip = slip + self.yaw_lag[2] * abs(lag)
        lat = self.sideslip_dev * (abs(dd) * adth) / self.ts
        # The diagonal of Q_u. slip * slip, not ** 2: numpy scalars square through pow().
        qu = ops.vector([self.enc_var, self.enc_var, slip * slip,
                         lat * lat + self.dist_lateral_var, self.dist_along_var], n)
        # G diag(qu) G': scaling G's columns is G @ diag(qu), exactly (the other terms are 0).
        q = (g * qu[..., None, :]) @ g.swapaxes(-1, -2)
        if ops.batched:
            q[:, 4, 4] += self.bias_walk_var
        else:  # one 11 x 11 matrix: plain indexing, three times faster than q[..., 4, 4]
            q[4, 4] += self.bias_walk_var
        return q

    # -- measurement -------------------------------------------------------------------
    def hx(self, x, v_enc):
        x = np.asarray(x)
        z = np.empty(x.shape[:-1] + (self.nz,))
        z[..., 0] = (1.0 + x[..., 7]) * x[..., 3] + x[..., 4]
        if self.accel:
            z[..., 1] = (1.0 + x[..., 10]) * x[..., 5] * v_enc * x[..., 3] + x[..., 9]
        return z

    def h_jacobian(self, x, v_enc):
        x = np.asarray(x)
        h = np.zeros(x.shape[:-1] + (self.nz, NX))
        h[..., 0, 3] = 1.0 + x[..., 7]  # the gyro sees (1 + g) omega + b_g
        h[..., 0, 4] = 1.0
        h[..., 0, 7] = x[..., 3]
        if self.accel:
            ka = 1.0 + x[..., 10]  # the accelerometer (1 + a) s v omega + b_a
            h[..., 1, 3] = ka * x[..., 5] * v_enc
            h[..., 1, 5] = ka * v_enc * x[..., 3]
            h[..., 1, 9] = 1.0
            h[..., 1, 10] = x[..., 5] * v_enc * x[..., 3]
        return h


def initial_state(pose0: np.ndarray) -> np.ndarray:
    """``(n, 11)`` states at the poses ``(n, 3)``: zero rate, biases, scale errors and
    asymmetry, unit scales."""
    pose0 = np.atleast_2d(np.asarray(pose0, dtype=float))
    x = np.zeros((len(pose0), NX))
    x[:, :3] = pose0
    x[:, 2] = wrap_angle(x[:, 2])
    x[:, 5] = 1.0
    x[:, 6] = 1.0
    return x


def predict(ops, model: NavModel, x: np.ndarray, p: np.ndarray, dr, dl):
    """Eqs. (27)-(28): ``(x, P) -> (f(x, u), J_x P J_x' + J_u Q J_u')``, on ``ops``.

    The one prediction shared by ``odometry`` and the batched EKF (filterpy's EKF makes
    the same products in the same order), so that the EKF without updates is odometry.
    """
    x_next, f, q = model.linearise(ops, x, dr, dl)
    return x_next, f @ p @ np.swapaxes(f, -1, -2) + q
