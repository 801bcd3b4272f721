"""The UKF: filterpy's ``UnscentedKalmanFilter`` on the shared models, and its batched twin.

Merwe scaled sigma points (alpha 0.3, beta 2, kappa 0, filterpy's ``scipy.linalg.cholesky``
square root); the heading is averaged on the circle and its residuals wrapped. The
additive process noise is the same linearised ``J_u Q_u J_u'`` as the EKF's, so the two
differ only in how they propagate the mean and covariance through the nonlinear models.

The means (of the state and of the measurement) are weighted sums written out over the
sigma points, in order, and the measurement residual is a plain difference passed as a
function, so that filterpy takes its per-point covariance loop: every step of
:class:`FilterpyUKF` is then elementwise arithmetic, one Cholesky factor per robot, and
small products that numpy computes per slice, which :class:`BatchUKF` repeats for n robots
at once with the same bits (a test checks it). (filterpy's defaults, ``np.dot`` of the
weights with all the points, go through BLAS, whose summation order depends on the array
shapes.)
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from ddmr_mj.core.kinematics import c_arctan2, wrap_angle
from ddmr_mj.core.numbers import ScalarOps, VectorOps
from ddmr_mj.estimation.filters import (
    NavFilter,
    gate,
    innovation_nis,
    innovation_z,
    no_gates,
    turn_noise,
    turn_noise_one,
)
from ddmr_mj.estimation.navmodel import NX, NZ, NavModel

ALPHA, BETA, KAPPA = 0.3, 2.0, 0.0


def weighted_sum(weights, sigmas):
    """``sum_k w_k sigma_k`` over the first axis of ``sigmas`` (k, ...), in order."""
    out = weights[0] * sigmas[0]
    for k in range(1, len(weights)):
        out = out + weights[k] * sigmas[k]
    return out


def state_mean(sigmas, weights):
    """The weighted mean of sigma points (k, ..., 8); the heading on the circle."""
    x = weighted_sum(weights, sigmas)
    x[..., 2] = c_arctan2(weighted_sum(weights, np.sin(sigmas[..., 2])),
                          weighted_sum(weights, np.cos(sigmas[..., 2])))
    return x


def state_residual(a, b):
    y = np.subtract(a, b)
    y[..., 2] = wrap_angle(y[..., 2])
    return y


def measurement_mean(sigmas, weights):
    return weighted_sum(weights, sigmas)


def measurement_residual(a, b):
    return np.subtract(a, b)


def _needs_accelerometer(model: NavModel) -> None:
    if not model.accel:
        raise ValueError("the UKF is built for the gyro and the accelerometer; "
                         "NavModel.ablated('accelerometer') is for the EKF")


class FilterpyUKF(NavFilter):
    """filterpy's ``UnscentedKalmanFilter`` on the shared models (one robot)."""

    def __init__(self, model: NavModel, pose0: np.ndarray, ops=ScalarOps):
        super().__init__(model, pose0, ops)
        _needs_accelerometer(model)
        if model.consider:
            raise ValueError("filterpy's UKF update has no consider states; use BatchUKF")
        no_gates(model, "filterpy's UKF")
        self.nis = self.innovation = (math.nan, math.nan)
        if len(self.x) != 1:
            raise ValueError("FilterpyUKF runs one robot; use BatchUKF for many")
        from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter  # 1.5 s

        points = MerweScaledSigmaPoints(NX, alpha=ALPHA, beta=BETA, kappa=KAPPA,
                                        subtract=state_residual)
        self.kf = UnscentedKalmanFilter(
            dim_x=NX, dim_z=NZ, dt=model.ts, points=points,
            fx=lambda x, dt, dr, dl: model.motion(x, dr, dl, ops=ScalarOps),
            hx=lambda x, v_enc: model.hx(x, v_enc),
            x_mean_fn=state_mean, residual_x=state_residual,
            z_mean_fn=measurement_mean, residual_z=measurement_residual,
        )
        self.kf.x = self.x[0].copy()
        self.kf.P = self.p[0].copy()
        self.kf.R = model.r

    def step(self, dr, dl, gyro, accel_y, true_pose):
        m, kf = self.model, self.kf
        dr, dl, gyro, accel_y = ScalarOps.inputs(dr, dl, gyro, accel_y)
        _, g = m.jacobians(ScalarOps, kf.x, dr, dl)
        kf.Q = m.process_noise(ScalarOps, kf.x, dr, dl, g)
        kf.predict(dr=dr, dl=dl)
        kf.R = turn_noise_one(m, m.r, kf.x[3])
        kf.update(np.array([gyro, accel_y]), v_enc=0.5 * (dr + dl) / m.ts)
        self.nis = tuple(innovation_nis(kf.y, kf.S).tolist())
        self.innovation = tuple(innovation_z(kf.y, kf.S).tolist())
        kf.x[2] = wrap_angle(kf.x[2])
        self.x[0], self.p[0] = kf.x, kf.P
        return self.pose, self.p_pose


class BatchUKF(NavFilter):
    """filterpy's UKF step for n robots at once, the same operations in the same order.

    Sigma points ``(2 NX + 1, n, NX)``: each robot's Cholesky factor from
    ``scipy.linalg.cholesky`` (filterpy's square root), then elementwise arithmetic,
    the motion model on all points at once, the unscented transforms as filterpy's
    per-point loops, and the gain's products per slice.
    """

    def __init__(self, model: NavModel, pose0: np.ndarray, ops=VectorOps):
        super().__init__(model, pose0, ops)
        _needs_accelerometer(model)
        self.nis = np.full((len(self.x), NZ), np.nan)
        self.innovation = np.full((len(self.x), NZ), np.nan)
        self.gated = np.zeros((len(self.x), NZ), dtype=bool)
        self._gating = bool(np.isfinite(model.gates).any())  # else gated stays False
        from filterpy.kalman import MerweScaledSigmaPoints  # 1.5 s to import: on first use

        points = MerweScaledSigmaPoints(NX, alpha=ALPHA, beta=BETA, kappa=KAPPA)
        self.wm, self.wc = points.Wm, points.Wc
        self.scale = (ALPHA**2 * (NX + KAPPA) - NX) + NX  # lambda + n, as filterpy rounds it
        self._r = model.r

    def _sigmas(self, x, p):
        n = len(x)
        u = np.stack([scipy.linalg.cholesky(self.scale * p[i]) for i in range(n)])
        sig = np.empty((2 * NX + 1, n, NX))
        sig[0] = x
        for k in range(NX):
            sig[k + 1] = state_residual(x, -u[:, k])
            sig[NX + k + 1] = state_residual(x, u[:, k])
        return sig

    def _covariance(self, sigmas, mean, residual, noise):
        p = np.zeros(mean.shape + mean.shape[-1:])
        for k in range(len(self.wc)):
            y = residual(sigmas[k], mean)
            p += self.wc[k] * (y[..., :, None] * y[..., None, :])  # np.outer, per robot
        return p + noise

    def step(self, dr, dl, gyro, accel_y, true_pose):
        m, n = self.model, len(self.x)
        dr, dl = np.broadcast_to(dr, (n,)), np.broadcast_to(dl, (n,))
        _, g = m.jacobians(VectorOps, self.x, dr, dl)
        q = m.process_noise(VectorOps, self.x, dr, dl, g)
        # predict
        sig = self._sigmas(self.x, self.p)
        flat = m.motion(sig.reshape(-1, NX), np.tile(dr, 2 * NX + 1),
                        np.tile(dl, 2 * NX + 1), ops=VectorOps)
        sig_f = flat.reshape(sig.shape)
        x = state_mean(sig_f, self.wm)
        p = self._covariance(sig_f, x, state_residual, q)
        sig_f = self._sigmas(x, p)
        # update
        v_enc = 0.5 * (dr + dl) / m.ts
        sig_h = m.hx(sig_f, v_enc)  # (2 NX + 1, n, NZ)
        zp = measurement_mean(sig_h, self.wm)
        s = self._covariance(sig_h, zp, measurement_residual, turn_noise(m, self._r, x))
        pxz = np.zeros((n, NX, NZ))
        for k in range(len(self.wc)):
            dx = state_residual(sig_f[k], x)
            dz = measurement_residual(sig_h[k], zp)
            pxz += self.wc[k] * (dx[..., :, None] * dz[..., None, :])
        y = np.stack([gyro, accel_y], axis=-1) - zp
        self.nis, self.innovation = innovation_nis(y, s), innovation_z(y, s)
        if self._gating:
            self.gated = gate(self.nis, m)
        if self._gating and self.gated.any():  # a rejected reading: zero cross-terms and gain
            out = self.gated
            cross = (out[:, :, None] | out[:, None, :]) & ~np.eye(NZ, dtype=bool)
            s = np.where(cross, 0.0, s)
            pxz = np.where(out[:, None, :], 0.0, pxz)
            y = np.where(out, 0.0, y)
        k_gain = pxz @ np.linalg.inv(s)
        if m.consider:  # Schmidt-Kalman: consider states keep a zero gain
            k_gain[:, list(m.consider), :] = 0.0
            kt = np.swapaxes(k_gain, -1, -2)
            # P - K Pxz' - Pxz K' + K S K', valid for any gain (filterpy's form is not)
            p = p - k_gain @ np.swapaxes(pxz, -1, -2) - pxz @ kt + k_gain @ (s @ kt)
        else:
            p = p - k_gain @ (s @ np.swapaxes(k_gain, -1, -2))
        x = x + (k_gain @ y[..., None])[..., 0]
        x[:, 2] = wrap_angle(x[:, 2])
        self.x, self.p = x, p
        return self.pose, self.p_pose


__all__ = ["BatchUKF", "FilterpyUKF"]
