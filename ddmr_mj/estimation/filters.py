"""The filters: truth, odometry, and the EKF (one robot, a batched twin, and filterpy's own
as the reference); the UKF is in :mod:`ddmr_mj.estimation.ukf`.

Each is built as ``cls(nav, pose0, ops)`` for ``len(pose0)`` robots on the backend ``ops``
and stepped with ``step(dr, dl, gyro, accel_y, true_pose) -> (pose (n, 3), P_pose (n, 3,
3))`` (floats for one robot, (n,) arrays for a batch; see :class:`ddmr_mj.estimation.
Estimator`). ``odometry`` runs the EKF's prediction with no update (the paper's "no
correction technique"), so with its updates switched off the EKF is odometry, exactly.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import scipy.linalg

from ddmr_mj.core.kinematics import wrap_angle
from ddmr_mj.core.numbers import ScalarOps
from ddmr_mj.estimation.navmodel import NX, NZ, NavModel, initial_state, predict


def innovation_nis(y: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``y_i^2 / S_ii`` of each measurement, ``(..., 2)`` (NaN past the ones given): the
    normalised innovation squared of the gyro and the accelerometer, 1 dof each."""
    y = np.asarray(y, dtype=float)
    out = np.full(y.shape[:-1] + (NZ,), np.nan)
    for i in range(y.shape[-1]):
        out[..., i] = y[..., i] * y[..., i] / s[..., i, i]
    return out


def innovation_z(y: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``y_i / sqrt(S_ii)`` of each measurement, ``(..., 2)`` (NaN past the ones given): the
    normalised innovations, white and of unit variance for a consistent filter (the
    whiteness test of :mod:`ddmr_mj.study.consistency` reads them)."""
    y = np.asarray(y, dtype=float)
    out = np.full(y.shape[:-1] + (NZ,), np.nan)
    for i in range(y.shape[-1]):
        out[..., i] = y[..., i] / np.sqrt(s[..., i, i])
    return out


def gate(nis: np.ndarray, model: NavModel) -> np.ndarray:
    """``(..., 2)`` True where a reading's NIS exceeds its gate
    (:mod:`ddmr_mj.estimation.gates`)."""
    return np.asarray(nis) > np.asarray(model.gates)


def turn_noise(m: NavModel, r: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``r`` (nz x nz) for the robots of ``x (n, NX)``: ``(n, nz, nz)`` with each robot's
    accelerometer variance at its predicted yaw rate (``NavModel.accel_var_at``), or ``r``
    itself when the model has no turn term."""
    if not (m.accel and np.any(m.accel_turn)):
        return r
    out = np.broadcast_to(r, (len(x), *r.shape)).copy()
    out[:, 1, 1] = m.accel_var_at(x[:, 3])
    return out


def turn_noise_one(m: NavModel, r: np.ndarray, omega: float) -> np.ndarray:
    """:func:`turn_noise` for one robot of prior yaw rate ``omega``: ``(nz, nz)``."""
    if not (m.accel and m.accel_turn):
        return r
    out = r.copy()
    out[1, 1] = m.accel_var_at(omega)
    return out


def no_gates(model: NavModel, what: str) -> None:
    if np.isfinite(model.gates).any():
        raise ValueError(f"{what} has no innovation gates; use the EKF or the batched UKF")


class NavFilter:
    """Common state of the filters on the 11-state :class:`NavModel`: ``x (n, 11)``, ``p
    (n, 11, 11)``, and the pose views the loop reads."""

    def __init__(self, model: NavModel, pose0: np.ndarray, ops):
        self.model, self.ops = model, ops
        self.x = initial_state(pose0)
        self.p = np.broadcast_to(model.p0(), (len(self.x), NX, NX)).copy()

    @property
    def pose(self) -> np.ndarray:
        return self.x[:, :3]

    @property
    def p_pose(self) -> np.ndarray:
        return self.p[:, :3, :3]


class TruthEstimator(NavFilter):
    """The reference case: the true pose, with zero covariance (bel = 1)."""

    def __init__(self, model: NavModel, pose0: np.ndarray, ops):
        super().__init__(model, pose0, ops)
        self.p[:] = 0.0

    def step(self, dr, dl, gyro, accel_y, true_pose):
        self.x[:, :3] = true_pose
        return self.pose, self.p_pose


class OdometryEstimator(NavFilter):
    """Dead reckoning: the shared prediction only, with its covariance (eq. 28)."""

    def step(self, dr, dl, gyro, accel_y, true_pose):
        ops = self.ops
        if ops.batched:
            self.x, self.p = predict(ops, self.model, self.x, self.p, dr, dl)
            self.x[:, 2] = ops.wrap(self.x[:, 2])
        else:
            dr, dl = ops.inputs(dr, dl)
            x, p = predict(ops, self.model, self.x[0], self.p[0], dr, dl)
            x[2] = ops.wrap(float(x[2]))
            self.x[0], self.p[0] = x, p
        return self.pose, self.p_pose


class BatchEKF(NavFilter):
    """Eqs. (27)-(30) in plain numpy, vectorised over robots (used by the batch runner).

    It performs filterpy's operations in filterpy's order (``scipy.linalg.inv`` for the
    innovation covariance, the same products and association), so that robot i of a batch
    computes the same bits as :class:`FilterpyEKF` on robot i alone.

    Eq. (30)'s covariance update is written in Joseph form,
    ``P = (I - KH) P (I - KH)' + K R K'``, algebraically equal to ``(I - KH) P`` for the
    optimal gain and symmetric positive by construction (filterpy uses the same form).
    """

    def __init__(self, model: NavModel, pose0: np.ndarray, ops, update: bool = True):
        super().__init__(model, pose0, ops)
        self.update_enabled = update
        self._eye = np.eye(NX)
        self._r = model.r
        if update:
            self.nis = np.full((len(self.x), NZ), np.nan)
            self.innovation = np.full((len(self.x), NZ), np.nan)
            self.gated = np.zeros((len(self.x), NZ), dtype=bool)
            self._gating = bool(np.isfinite(model.gates).any())  # else gated stays False
        self._kernel = _kernel(model, len(self.x)) if model.accel else None

    def step(self, dr, dl, gyro, accel_y, true_pose):
        kernel = self._kernel
        if kernel is not None and kernel.batch(self.x, self.p, dr, dl, gyro, accel_y,
                                               self.update_enabled):
            self.x, self.p = kernel.xs.copy(), kernel.ps.copy()
            if self.update_enabled:
                info = kernel.infos
                self.nis, self.innovation = info[:, 0:2].copy(), info[:, 2:4].copy()
                self.gated = info[:, 4:6] > 0
            return self.pose, self.p_pose
        return self._step_numpy(dr, dl, gyro, accel_y)

    def _step_numpy(self, dr, dl, gyro, accel_y):
        """The step in NumPy (see :meth:`EKF._step_numpy`)."""
        m = self.model
        x, p = predict(self.ops, m, self.x, self.p, dr, dl)
        if self.update_enabled:
            v_enc = 0.5 * (dr + dl) / m.ts
            h = m.h_jacobian(x, v_enc)
            pht = p @ np.swapaxes(h, -1, -2)
            r = turn_noise(m, self._r, x)  # each robot's accelerometer noise at its turn
            s = h @ pht + r
            y = np.stack([gyro, accel_y], axis=-1)[..., :m.nz] - m.hx(x, v_enc)
            self.nis, self.innovation = innovation_nis(y, s), innovation_z(y, s)
            if self._gating:
                self.gated = gate(self.nis, m)
            if self._gating and self.gated.any():  # a rejected reading's row of H is zeroed
                out = self.gated[:, :m.nz]
                h = np.where(out[..., None], 0.0, h)
                y = np.where(out, 0.0, y)
                pht = p @ np.swapaxes(h, -1, -2)
                s = h @ pht + r
            k = pht @ scipy.linalg.inv(s)  # filterpy's inverse, batched per slice
            if m.consider:
                k[:, list(m.consider), :] = 0.0  # consider states are never updated
            x = x + (k @ y[..., None])[..., 0]
            ikh = self._eye - k @ h
            p = ikh @ p @ np.swapaxes(ikh, -1, -2) + k @ r @ np.swapaxes(k, -1, -2)
        x[:, 2] = wrap_angle(x[:, 2])
        self.x, self.p = x, p
        return self.pose, self.p_pose


@functools.cache
def _nav_ekf_class():
    """The class, made on first use: filterpy (with scipy.stats) takes about 1.5 s to import,
    which a command that fails on its arguments, or never runs filterpy's EKF, should not
    pay."""
    from filterpy.kalman import ExtendedKalmanFilter

    class _NavEKF(ExtendedKalmanFilter):
        """filterpy's EKF with the nonlinear prediction of eq. (27).

        filterpy's ``predict`` calls ``predict_x`` for the state and then forms
        ``F P F' + Q``; the wrapper sets ``prediction``, ``F`` and ``Q`` together from one
        :meth:`NavModel.linearise` before calling it.
        """

        def __init__(self):
            super().__init__(dim_x=NX, dim_z=NZ)
            self.prediction = None  # f(x, u), computed with F and Q by NavModel.linearise

        def predict_x(self, u=0):
            self.x = self.prediction

    return _NavEKF


class FilterpyEKF(NavFilter):
    """filterpy's ``ExtendedKalmanFilter``, wrapped thinly (one robot)."""

    def __init__(self, model: NavModel, pose0: np.ndarray, ops=ScalarOps, update: bool = True):
        super().__init__(model, pose0, ops)
        if len(self.x) != 1:
            raise ValueError("FilterpyEKF runs one robot; use BatchEKF for many")
        if model.consider:
            raise ValueError("filterpy's update has no consider states; use EKF")
        no_gates(model, "filterpy's EKF")
        self.kf = _nav_ekf_class()()
        self.kf.x = self.x[0].copy()
        self.kf.P = self.p[0].copy()
        self.kf.R = model.r
        self.update_enabled = update
        if update:
            self.nis = self.innovation = (math.nan, math.nan)

    def step(self, dr, dl, gyro, accel_y, true_pose):
        m, kf = self.model, self.kf
        dr, dl, gyro, accel_y = ScalarOps.inputs(dr, dl, gyro, accel_y)
        kf.prediction, kf.F, kf.Q = m.linearise(ScalarOps, kf.x, dr, dl)
        kf.predict()
        if self.update_enabled:
            v_enc = 0.5 * (dr + dl) / m.ts
            kf.R = turn_noise_one(m, m.r, kf.x[3])
            kf.update(np.array([gyro, accel_y][:m.nz]), m.h_jacobian, m.hx,
                      args=(v_enc,), hx_args=(v_enc,))
            self.nis = tuple(innovation_nis(kf.y, kf.S).tolist())
            self.innovation = tuple(innovation_z(kf.y, kf.S).tolist())
        kf.x[2] = ScalarOps.wrap(float(kf.x[2]))
        self.x[0], self.p[0] = kf.x, kf.P
        return self.pose, self.p_pose


def _kernel(model: NavModel, n: int):
    """The compiled EKF step for ``n`` robots (numba: imported by the EKF's first use)."""
    from ddmr_mj.estimation.compiled import Kernel

    return Kernel(model, n)


def inv2(s: np.ndarray) -> np.ndarray:
    """``scipy.linalg.inv(s)`` of one 2 x 2 matrix, the same bits, in a tenth of the time.

    scipy (1.15 and later) inverts a symmetric positive definite matrix by Cholesky
    (LAPACK potrf, potri), any other by LU with partial pivoting (getrf, getri), a diagonal
    or triangular one by its own path; for a 2 x 2 matrix each is a handful of IEEE
    operations, written out in LAPACK's order by
    :func:`ddmr_mj.estimation.compiled.inv2_into` (OpenBLAS scales by a reciprocal where it
    divides). A test checks the bits against scipy on thousands of matrices of every kind.
    A symmetric matrix that is not positive definite goes to scipy itself.
    """
    from ddmr_mj.estimation.compiled import inv2_into  # numba: imported on first use

    (a, b), (c, d) = s.tolist()
    out = np.empty((2, 2))
    return out if inv2_into(a, b, c, d, out) else scipy.linalg.inv(s)


class EKF(NavFilter):
    """The EKF of one robot: filterpy's ``ExtendedKalmanFilter`` operations, in its order
    and with its products (``numpy.dot``), without its bookkeeping.

    filterpy's predict and update cost about 60 µs a step, most of it copies of the prior
    and the posterior, argument checks and ``scipy.linalg.inv``'s dispatch for a 2 x 2
    matrix (:func:`inv2` does it in floats, with the same bits). This class computes what
    :class:`FilterpyEKF` computes, bit for bit (a test feeds both the same stream), and so
    what robot i of :class:`BatchEKF` computes. It is what ``--estimator ekf`` runs for one
    robot; :class:`FilterpyEKF` stays as the reference.
    """

    def __init__(self, model: NavModel, pose0: np.ndarray, ops=ScalarOps, update: bool = True):
        super().__init__(model, pose0, ops)
        if len(self.x) != 1:
            raise ValueError("EKF runs one robot; use BatchEKF for many")
        self._r = model.r
        self._eye = np.eye(NX)
        self._h = np.zeros((NZ, NX))
        self._h[0, 4] = self._h[1, 9] = 1.0  # the constant entries of NavModel.h_jacobian
        self.update_enabled = update
        if update:
            self.nis = self.innovation = (math.nan, math.nan)
            self.gated = (False, False)
        self._kernel = _kernel(model, 1) if model.accel else None

    def step(self, dr, dl, gyro, accel_y, true_pose):
        dr, dl, gyro, accel_y = ScalarOps.inputs(dr, dl, gyro, accel_y)
        kernel = self._kernel
        if kernel is not None and kernel.step(0, self.x[0], self.p[0], dr, dl, gyro, accel_y,
                                              self.update_enabled):
            self.x[0], self.p[0] = kernel.x, kernel.p
            if self.update_enabled:
                nis0, nis1, z0, z1, g0, g1 = kernel.info.tolist()
                self.nis, self.innovation, self.gated = (nis0, nis1), (z0, z1), (g0 > 0,
                                                                                 g1 > 0)
            return self.pose, self.p_pose
        return self._step_numpy(dr, dl, gyro, accel_y)

    def _step_numpy(self, dr, dl, gyro, accel_y):
        """The step in NumPy: what the compiled kernel computes, and what runs where it
        does not (the gyro alone; an innovation covariance scipy inverts otherwise)."""
        m = self.model
        x, f, q = m.linearise(ScalarOps, self.x[0], dr, dl)
        p = np.dot(f, self.p[0]).dot(f.T) + q  # filterpy's predict
        if self.update_enabled:  # filterpy's update, with h and hx written out
            v_enc = 0.5 * (dr + dl) / m.ts
            xs = x.tolist()
            y = [gyro - ((1.0 + xs[7]) * xs[3] + xs[4])]  # NavModel.hx
            h = self._h.copy() if m.accel else self._h[:1].copy()  # NavModel.h_jacobian
            h[0, 3] = 1.0 + xs[7]
            h[0, 7] = xs[3]
            if m.accel:
                ka = 1.0 + xs[10]
                h[1, 3] = ka * xs[5] * v_enc
                h[1, 5] = ka * v_enc * xs[3]
                h[1, 10] = xs[5] * v_enc * xs[3]
                y.append(accel_y - (ka * xs[5] * v_enc * xs[3] + xs[9]))
            pht = np.dot(p, h.T)
            r = turn_noise_one(m, self._r, xs[3])  # the accelerometer's noise at this turn
            s = np.dot(h, pht) + r
            var = s.diagonal().tolist()
            self.nis = (y[0] * y[0] / var[0], y[1] * y[1] / var[1] if m.accel else math.nan)
            self.innovation = (y[0] / math.sqrt(var[0]),
                               y[1] / math.sqrt(var[1]) if m.accel else math.nan)
            g_gyro, g_accel = m.gates
            self.gated = (self.nis[0] > g_gyro, self.nis[1] > g_accel)
            if self.gated[0] or self.gated[1]:  # a rejected reading's row of H is zeroed
                for i in range(len(y)):
                    if self.gated[i]:
                        h[i], y[i] = 0.0, 0.0
                pht = np.dot(p, h.T)
                s = np.dot(h, pht) + r
            k = pht.dot(inv2(s) if m.accel else scipy.linalg.inv(s))
            if m.consider:
                k[list(m.consider), :] = 0.0  # consider states are never updated
            x = x + np.dot(k, np.array(y))
            ikh = self._eye - np.dot(k, h)
            p = np.dot(ikh, p).dot(ikh.T) + np.dot(k, r).dot(k.T)
        x[2] = ScalarOps.wrap(float(x[2]))
        self.x[0], self.p[0] = x, p
        return self.pose, self.p_pose
