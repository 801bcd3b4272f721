"""The EKF's step compiled with numba: the same arithmetic as :class:`~ddmr_mj.estimation.
filters.EKF`, in the same order, without NumPy's per-call cost on 11 x 11 arrays.

:class:`~ddmr_mj.estimation.filters.EKF` spends about 70 µs a step, almost all of it
NumPy's overhead on tiny arrays (docs/speed.md, "The loop's profile"). Here the prediction
(``NavModel.linearise`` and ``F P F' + Q``) and the update run as one compiled function per
robot, and a batch runs the same function on each robot, so that robot i of a batch computes
exactly what it computes alone.

**The same bits as NumPy.** Every scalar expression is the Python one, term for term (numba,
without fast-math, neither fuses nor reorders IEEE operations, and its ``sin``, ``cos`` and
``sqrt`` are the C library's, as NumPy's are here). The matrix products are where NumPy
calls BLAS: :func:`ddmr_mj.core.blas.gemm` sums each entry in OpenBLAS's order (the
11-column products in vector registers, :func:`~ddmr_mj.core.blas.gemm11`), and a
product with a two-element vector, ``a0 x0 + a1 x1``, is OpenBLAS's ``fma(a0, x0, a1 x1)``.
A test compares the compiled filter with the NumPy one on a whole stream. The innovation
covariance's inverse is scipy's bits (:func:`inv2_into`: its diagonal and triangular
paths, Cholesky, LU); where scipy would factor a symmetric matrix that is not positive
definite, the step reports it and the caller runs the NumPy filter.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ddmr_mj.core.blas import _transposed, fma, gemm, gemm11, work_view

#: Indices into the constants vector :func:`constants` builds.
(TS, HALF_TRACK, SIDESLIP, SIDESLIP_DEV, SLIP_REL, SLIP_FLOOR, ENC_VAR, DIST_LAT, DIST_ALONG,
 BIAS_WALK, GYRO_VAR, ACCEL_VAR, GATE_GYRO, GATE_ACCEL, LAG0, LAG1, LAG_DEV) = range(17)
NCONST = 17
#: What :func:`ekf_step` returns: done, or the inverse needs scipy's other path.
DONE, NEEDS_SCIPY = 0, 1
#: Floats of work space :func:`ekf_step` takes.
WORKSPACE = 1015


@numba.njit(cache=True)
def inv2_into(a, b, c, d, out):
    """``scipy.linalg.inv([[a, b], [c, d]])`` into ``out``, its bits (:func:`~ddmr_mj.
    estimation.filters.inv2`): the diagonal and triangular paths, Cholesky for a symmetric
    positive definite matrix, LU with partial pivoting for any other; False where scipy
    would find a symmetric matrix not positive definite (``out`` then unused)."""
    if b == 0.0 or c == 0.0:  # scipy: diagonal, or triangular (LAPACK trtri)
        i11, i22 = 1.0 / a, 1.0 / d
        out[0, 0], out[1, 1] = i11, i22
        out[0, 1] = (i11 * b) * (-i22) if b != 0.0 else 0.0
        out[1, 0] = (i22 * c) * (-i11) if c != 0.0 else 0.0
        return True
    if b == c:
        if not a > 0.0:
            return False
        u11 = math.sqrt(a)
        u12 = b * (1.0 / u11)
        rest = d - u12 * u12
        if not rest > 0.0:
            return False
        i11, i22 = 1.0 / u11, 1.0 / math.sqrt(rest)
        i12 = (i11 * u12) * (-i22)
        off = i12 * i22
        out[0, 0], out[0, 1], out[1, 0], out[1, 1] = i11 * i11 + i12 * i12, off, off, i22 * i22
        return True
    swap = abs(c) > abs(a)
    if swap:
        a, b, c, d = c, d, a, b
    lower = c * (1.0 / a)
    i11, i22 = 1.0 / a, 1.0 / (d - lower * b)
    i12 = (i11 * b) * (-i22)
    m11, m21 = i11 - i12 * lower, -(i22 * lower)
    if swap:
        out[0, 0], out[0, 1], out[1, 0], out[1, 1] = i12, m11, i22, m21
    else:
        out[0, 0], out[0, 1], out[1, 0], out[1, 1] = m11, i12, m21, i22
    return True


@numba.njit(cache=True)
def wrap(a):
    """``wrap_angle`` of one angle, its bits (Python's ``%`` is numpy's ``mod``)."""
    return math.pi - (math.pi - a) % (2.0 * math.pi)


@numba.njit(cache=True)
def lag(k, x, u):
    """NavModel._lag: ``(c, b, d3)`` of the yaw lag on the wheels' heading increment u."""
    w = x[3]
    tau = k[LAG0] + k[LAG1] * abs(w)
    rel = w - u / k[TS]
    return tau * rel, 1.0 - tau / k[TS], tau + k[LAG1] * np.sign(w) * rel


@numba.njit(cache=True)
def parts(k, x, dr, dl):
    """NavModel._increments (no slip) and _parts of one state: ``(dD, dtheta, lateral,
    cos, sin)`` of the mid-period heading; ``k``: :func:`constants`."""
    drr = dr + x[8] * dr
    dd = x[5] * (0.5 * (drr + dl)) + 0.0
    dth = x[6] * ((drr - dl) / (2.0 * k[HALF_TRACK]))
    if k[LAG0] != 0.0 or k[LAG1] != 0.0:
        dth = dth + lag(k, x, dth)[0]
    dth = dth + 0.0
    lat = -k[SIDESLIP] * (dd * dth) / k[TS]
    mid = x[2] + 0.5 * dth
    return dd, dth, lat, math.cos(mid), math.sin(mid)


@numba.njit(cache=True)
def _column(d_dd, d_mid, d_lat, dd, lat, c, sn):
    """NavModel._jacobians' ``column``: (d x, d y) of the chord step."""
    return (d_dd * c - dd * sn * d_mid - d_lat * sn - lat * c * d_mid,
            d_dd * sn + dd * c * d_mid + d_lat * c - lat * sn * d_mid)


@numba.njit(cache=True)
def linearise(k, x, dr, dl, x_out, f, q, g, gq, t5):
    """:meth:`NavModel.linearise` of one robot: ``f(x, u)`` into ``x_out``, F into ``f``,
    Q into ``q`` (``g``, ``gq``, ``t5``: (11, 5) work arrays). ``k``: :func:`constants`."""
    ts, l_eff, sideslip = k[TS], k[HALF_TRACK], k[SIDESLIP]
    dd, dth, lat, c, sn = parts(k, x, dr, dl)
    for i in range(11):
        x_out[i] = x[i]
    x_out[0] = x[0] + (dd * c - lat * sn)
    x_out[1] = x[1] + (dd * sn + lat * c)
    x_out[2] = x[2] + dth
    x_out[3] = dth / ts
    # NavModel._jacobians
    s, kk, e = x[5], x[6], x[8]
    l2 = 2.0 * l_eff
    beta_t = sideslip / ts
    drr = dr + e * dr
    d_enc = 0.5 * (drr + dl)
    th_enc = (drr - dl) / l2
    x_th, y_th = _column(0.0, 1.0, 0.0, dd, lat, c, sn)
    x_s, y_s = _column(d_enc, 0.0, -beta_t * d_enc * dth, dd, lat, c, sn)
    x_k, y_k = _column(0.0, 0.5 * th_enc, -beta_t * dd * th_enc, dd, lat, c, sn)
    lagged = k[LAG0] != 0.0 or k[LAG1] != 0.0
    b = d3 = c_lag = 0.0
    if lagged:
        c_lag, b, d3 = lag(k, x, kk * th_enc)
        th_enc = b * th_enc
        x_k, y_k = _column(0.0, 0.5 * th_enc, -beta_t * dd * th_enc, dd, lat, c, sn)
    dth_r, dth_l = kk / l2, -1.0 * kk / l2
    if lagged:
        dth_r, dth_l = b * dth_r, b * dth_l
    x_r, y_r = _column(0.5 * s, 0.5 * dth_r, -beta_t * (0.5 * s * dth + dd * dth_r), dd, lat,
                       c, sn)
    f[:, :] = 0.0
    for i in range(11):
        f[i, i] = 1.0
    f[3, 3] = 0.0
    f[0, 2], f[0, 5], f[0, 6] = x_th, x_s, x_k
    f[1, 2], f[1, 5], f[1, 6] = y_th, y_s, y_k
    f[2, 6], f[3, 6] = th_enc, th_enc / ts
    f[0, 8], f[1, 8], f[2, 8], f[3, 8] = dr * x_r, dr * y_r, dr * dth_r, dr * dth_r / ts
    if lagged:
        x_3, y_3 = _column(0.0, 0.5 * d3, -beta_t * dd * d3, dd, lat, c, sn)
        f[0, 3], f[1, 3], f[2, 3], f[3, 3] = x_3, y_3, d3, d3 / ts
    er = 1.0 + e
    x_l, y_l = _column(0.5 * s, 0.5 * dth_l, -beta_t * (0.5 * s * dth + dd * dth_l), dd, lat,
                       c, sn)
    x_w, y_w = _column(0.0, 0.5, -beta_t * dd, dd, lat, c, sn)
    x_a, y_a = _column(1.0, 0.0, -beta_t * dth, dd, lat, c, sn)
    g[:, :] = 0.0
    g[0, 0], g[0, 1], g[0, 2], g[0, 3], g[0, 4] = er * x_r, x_l, x_w, -sn, x_a
    g[1, 0], g[1, 1], g[1, 2], g[1, 3], g[1, 4] = er * y_r, y_l, y_w, c, y_a
    g[2, 0], g[2, 1], g[2, 2] = er * dth_r, dth_l, 1.0
    g[3, 0], g[3, 1], g[3, 2] = er * (dth_r / ts), dth_l / ts, 1.0 / ts
    # NavModel._process_noise: (G diag(qu)) G' + the bias walk
    adth = abs(dth)
    slip = k[SLIP_REL] * adth + k[SLIP_FLOOR]
    if lagged:
        slip = slip + k[LAG_DEV] * abs(c_lag)
    lat_n = k[SIDESLIP_DEV] * (abs(dd) * adth) / ts
    qu = (k[ENC_VAR], k[ENC_VAR], slip * slip, lat_n * lat_n + k[DIST_LAT], k[DIST_ALONG])
    for i in range(11):
        for j in range(5):
            gq[i, j] = g[i, j] * qu[j]
    gemm11(gq, _transposed(g, t5.reshape((5, 11))), q)
    q[4, 4] += k[BIAS_WALK]


@numba.njit(cache=True)
def ekf_step(k, consider, accel_turn, x, p, dr, dl, gyro, accel_y, update, x_out, p_out,
             info, ws):
    """One step of :class:`filters.EKF` (with the accelerometer) for one robot.

    ``k``: :func:`constants`; ``consider``: (11,) True for a consider state; ``accel_turn``:
    the accelerometer's turn term; ``x (11,)``, ``p (11, 11)`` the prior. Writes the
    posterior into ``x_out``, ``p_out`` and ``(nis_gyro, nis_accel, z_gyro, z_accel,
    gated_gyro, gated_accel)`` into ``info`` (``ws``: :data:`WORKSPACE` floats of work
    space); returns :data:`DONE`, or :data:`NEEDS_SCIPY` (nothing usable written: run the
    NumPy filter instead).
    """
    ts = k[TS]
    if ws.shape[0] < WORKSPACE or ws.strides[0] != 8:  # its views need it whole, in a row
        return NEEDS_SCIPY
    f, q = work_view(ws, 0, 11, 11), work_view(ws, 121, 11, 11)
    w, pp = work_view(ws, 242, 11, 11), work_view(ws, 363, 11, 11)
    t11, kh = work_view(ws, 484, 11, 11), work_view(ws, 605, 11, 11)
    g, gq, t5 = work_view(ws, 726, 11, 5), work_view(ws, 781, 11, 5), work_view(ws, 836, 11, 5)
    h, ht = work_view(ws, 891, 2, 11), work_view(ws, 913, 11, 2)
    pht, gain = work_view(ws, 935, 11, 2), work_view(ws, 957, 11, 2)
    kr, s = work_view(ws, 979, 11, 2), work_view(ws, 1001, 2, 2)
    s_inv, r = work_view(ws, 1005, 2, 2), work_view(ws, 1009, 2, 2)
    y = work_view(ws, 1013, 1, 2)[0]
    linearise(k, x, dr, dl, x_out, f, q, g, gq, t5)
    gemm11(f, p, w)  # filterpy's predict: (F P) F' + Q
    gemm11(w, _transposed(f, t11), pp)
    for i in range(11):
        for j in range(11):
            pp[i, j] += q[i, j]
    if not update:
        x_out[2] = wrap(x_out[2])
        p_out[:, :] = pp
        return DONE
    v_enc = 0.5 * (dr + dl) / ts
    y[0] = gyro - ((1.0 + x_out[7]) * x_out[3] + x_out[4])
    h[:, :] = 0.0
    h[0, 4] = h[1, 9] = 1.0
    h[0, 3] = 1.0 + x_out[7]
    h[0, 7] = x_out[3]
    ka = 1.0 + x_out[10]
    h[1, 3] = ka * x_out[5] * v_enc
    h[1, 5] = ka * v_enc * x_out[3]
    h[1, 10] = x_out[5] * v_enc * x_out[3]
    y[1] = accel_y - (ka * x_out[5] * v_enc * x_out[3] + x_out[9])
    r[:, :] = 0.0
    r[0, 0], r[1, 1] = k[GYRO_VAR], k[ACCEL_VAR]
    if accel_turn:
        turn = accel_turn * x_out[3]
        r[1, 1] = k[ACCEL_VAR] + turn * turn
    gemm(pp, _transposed(h, ht), pht)
    gemm(h, pht, s)
    for i in range(2):
        for j in range(2):
            s[i, j] += r[i, j]
    var0, var1 = s[0, 0], s[1, 1]
    info[0], info[1] = y[0] * y[0] / var0, y[1] * y[1] / var1
    info[2], info[3] = y[0] / math.sqrt(var0), y[1] / math.sqrt(var1)
    gated0, gated1 = info[0] > k[GATE_GYRO], info[1] > k[GATE_ACCEL]
    info[4], info[5] = gated0, gated1
    if gated0 or gated1:  # a rejected reading's row of H is zeroed
        if gated0:
            h[0, :] = 0.0
            y[0] = 0.0
        if gated1:
            h[1, :] = 0.0
            y[1] = 0.0
        gemm(pp, _transposed(h, ht), pht)
        gemm(h, pht, s)
        for i in range(2):
            for j in range(2):
                s[i, j] += r[i, j]
    if not inv2_into(s[0, 0], s[0, 1], s[1, 0], s[1, 1], s_inv):
        return NEEDS_SCIPY
    gemm(pht, s_inv, gain)
    for i in range(11):
        if consider[i]:
            gain[i, 0] = gain[i, 1] = 0.0
    for i in range(11):  # x + K y: OpenBLAS's gemv sums the two products as fma(k0, y0, k1 y1)
        x_out[i] = x_out[i] + fma(gain[i, 0], y[0], gain[i, 1] * y[1])
    gemm11(gain, h, kh)
    for i in range(11):
        for j in range(11):
            kh[i, j] = (1.0 if i == j else 0.0) - kh[i, j]  # I - K H
    gemm11(kh, pp, w)
    gemm11(w, _transposed(kh, t11), p_out)
    gemm(gain, r, kr)
    gemm11(kr, _transposed(gain, h), w)
    for i in range(11):
        for j in range(11):
            p_out[i, j] += w[i, j]
    x_out[2] = wrap(x_out[2])
    return DONE


def constants(model) -> np.ndarray:
    """A :class:`~ddmr_mj.estimation.navmodel.NavModel`'s constants, as :func:`ekf_step`
    reads them."""
    out = np.empty(NCONST)
    out[TS], out[HALF_TRACK], out[SIDESLIP] = model.ts, model.half_track, model.sideslip
    out[SIDESLIP_DEV], out[SLIP_REL] = model.sideslip_dev, model.slip_rel
    out[SLIP_FLOOR], out[ENC_VAR] = model.slip_floor, model.enc_var
    out[DIST_LAT], out[DIST_ALONG] = model.dist_lateral_var, model.dist_along_var
    out[BIAS_WALK], out[GYRO_VAR], out[ACCEL_VAR] = (model.bias_walk_var, model.gyro_var,
                                                     model.accel_var)
    out[GATE_GYRO], out[GATE_ACCEL] = model.gates
    out[LAG0], out[LAG1], out[LAG_DEV] = model.yaw_lag
    return out


@numba.njit(cache=True)
def ekf_batch(k, consider, accel_turn, x, p, dr, dl, gyro, accel_y, update, x_out, p_out,
              info, ws):
    """:func:`ekf_step` on each robot of ``x (n, 11)``, ``p (n, 11, 11)`` (inputs and
    ``accel_turn`` (n,)); returns :data:`NEEDS_SCIPY` if any robot does (then nothing
    written is to be used)."""
    for i in range(x.shape[0]):
        if ekf_step(k, consider, accel_turn[i], x[i], p[i], dr[i], dl[i], gyro[i],
                    accel_y[i], update, x_out[i], p_out[i], info[i], ws) != DONE:
            return NEEDS_SCIPY
    return DONE


class Kernel:
    """The compiled EKF step with its work arrays."""

    def __init__(self, model, n: int = 1):
        self.constants = constants(model)
        self.consider = np.zeros(11, dtype=np.bool_)
        self.consider[list(model.consider)] = True
        self.turns = np.broadcast_to(np.asarray(model.accel_turn, dtype=float), (n,)).copy()
        self.x, self.p, self.info = np.empty(11), np.empty((11, 11)), np.zeros(6)
        self.xs, self.ps = np.empty((n, 11)), np.empty((n, 11, 11))
        self.infos = np.zeros((n, 6))
        self.ws = np.empty(WORKSPACE)

    def batch(self, x, p, dr, dl, gyro, accel_y, update) -> bool:
        """Every robot's step into ``self.xs``, ``self.ps``, ``self.infos``; False if the
        NumPy filter must make it."""
        n = len(self.xs)
        dr, dl, gyro, accel_y = (np.ascontiguousarray(np.broadcast_to(np.asarray(
            v, dtype=float), (n,))) for v in (dr, dl, gyro, accel_y))
        return ekf_batch(
            self.constants, self.consider, self.turns, np.ascontiguousarray(x),
            np.ascontiguousarray(p), dr, dl, gyro, accel_y, update, self.xs, self.ps,
            self.infos, self.ws) == DONE

    def step(self, i, x, p, dr, dl, gyro, accel_y, update) -> bool:
        """Robot ``i``'s step into ``self.x``, ``self.p``, ``self.info``; False if the NumPy
        filter must make it (:data:`NEEDS_SCIPY`)."""
        return ekf_step(self.constants, self.consider, self.turns[i], x, p, dr, dl, gyro,
                        accel_y, update, self.x, self.p, self.info, self.ws) == DONE
