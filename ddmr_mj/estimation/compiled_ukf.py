"""The UKF's step compiled with numba: :class:`~ddmr_mj.estimation.ukf.BatchUKF`'s
arithmetic for one robot, in its order, without NumPy's per-call cost.

**Not its bits: within a stated tolerance.** Every elementwise expression is the NumPy
one, term for term (the weighted sums over the sigma points in order, the per-point
covariance loops, the motion and measurement models, C's ``sin``, ``cos`` and ``atan2``),
the 2 x 2 inverse is LAPACK's (:func:`ddmr_mj.core.blas.solve2` on the identity, NumPy's
``inv``), and the small products are OpenBLAS's order (:func:`ddmr_mj.core.blas.gemm`). The
Cholesky factor of the sigma points is not: scipy's comes from LAPACK's ``potrf`` as
OpenBLAS runs it, this one from the textbook recursion, and the two differ in the last
bits. A test holds a whole stream of steps against the NumPy filter to a relative 1e-12 of
each quantity's scale (docs/design.md), and robot i of a batch is its single run, bit for
bit (both run this step). ``DDMR_MJ_COMPILED=0`` runs the NumPy filter.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ddmr_mj.core.blas import fma, gemm, solve2, work_view
from ddmr_mj.estimation.compiled import (
    ACCEL_VAR,
    DONE,
    GATE_ACCEL,
    GATE_GYRO,
    GYRO_VAR,
    NEEDS_SCIPY,
    TS,
    linearise,
    parts,
    wrap,
)
from ddmr_mj.estimation.compiled import NCONST as NCONST_EKF

NX, NS = 11, 23
#: After :func:`~ddmr_mj.estimation.compiled.constants`' own: the sigma points' scale, then
#: the mean's and the covariance's weights.
SCALE, WM, WC, NCONST = (NCONST_EKF, NCONST_EKF + 1, NCONST_EKF + 1 + NS,
                         NCONST_EKF + 1 + 2 * NS)
#: Floats of work space :func:`ukf_step` takes.
WORKSPACE = 4 * 121 + 3 * 55 + 2 * NS * NX + NS * 2 + NX + 7 * 22 + 22 + NX


def constants(ekf_constants: np.ndarray, wm: np.ndarray, wc: np.ndarray,
              scale: float) -> np.ndarray:
    """The EKF's constants followed by the UKF's (:data:`SCALE`, :data:`WM`, :data:`WC`)."""
    out = np.empty(NCONST)
    out[:SCALE] = ekf_constants
    out[SCALE], out[WM:WC], out[WC:] = scale, wm, wc
    return out


@numba.njit(cache=True)
def cholesky_upper(a, u):
    """``u`` upper triangular with ``u' u = a`` (scipy.linalg.cholesky's factor, to the
    last bits); False if ``a`` is not positive definite (scipy raises)."""
    n = a.shape[0]
    u[:, :] = 0.0
    for j in range(n):
        s = a[j, j]
        for m in range(j):
            s -= u[m, j] * u[m, j]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        u[j, j] = d
        for i in range(j + 1, n):
            t = a[j, i]
            for m in range(j):
                t -= u[m, j] * u[m, i]
            u[j, i] = t / d
    return True


@numba.njit(cache=True)
def _sigmas(k, x, p, sig, work, u):
    """BatchUKF._sigmas: the 2 NX + 1 points of ``x``, ``p``; False without a factor."""
    scale = k[SCALE]
    for i in range(NX):
        for j in range(NX):
            work[i, j] = scale * p[i, j]
    if not cholesky_upper(work, u):
        return False
    sig[0, :] = x
    for m in range(NX):
        for i in range(NX):
            sig[m + 1, i] = x[i] - (-u[m, i])  # state_residual(x, -u[:, m])
            sig[NX + m + 1, i] = x[i] - u[m, i]
        sig[m + 1, 2] = wrap(sig[m + 1, 2])
        sig[NX + m + 1, 2] = wrap(sig[NX + m + 1, 2])
    return True


@numba.njit(cache=True)
def _motion(k, s, dr, dl, out):
    """NavModel.motion of one point (no noise inputs: the lateral slip's 0.0 added)."""
    dd, dth, lat, c, sn = parts(k, s, dr, dl)
    lat = lat + 0.0
    out[:] = s
    out[0] = s[0] + (dd * c - lat * sn)
    out[1] = s[1] + (dd * sn + lat * c)
    out[2] = s[2] + dth
    out[3] = dth / k[TS]


@numba.njit(cache=True)
def _mean(k, sig, out, circular):
    """weighted_sum over the points in order (state_mean: the heading on the circle)."""
    n = sig.shape[1]
    for i in range(n):
        acc = k[WM] * sig[0, i]
        for m in range(1, NS):
            acc = acc + k[WM + m] * sig[m, i]
        out[i] = acc
    if circular:
        sa, ca = k[WM] * math.sin(sig[0, 2]), k[WM] * math.cos(sig[0, 2])
        for m in range(1, NS):
            sa = sa + k[WM + m] * math.sin(sig[m, 2])
            ca = ca + k[WM + m] * math.cos(sig[m, 2])
        out[2] = math.atan2(sa, ca)


@numba.njit(cache=True)
def _cross(k, a, ma, b, mb, wrap_a, wrap_b, out, da, db):
    """sum_k wc_k (a_k - ma)(b_k - mb)' over the points, in order (out zeroed first)."""
    out[:, :] = 0.0
    for m in range(NS):
        for i in range(a.shape[1]):
            da[i] = a[m, i] - ma[i]
        for i in range(b.shape[1]):
            db[i] = b[m, i] - mb[i]
        if wrap_a:
            da[2] = wrap(da[2])
        if wrap_b:
            db[2] = wrap(db[2])
        w = k[WC + m]
        for i in range(a.shape[1]):
            for j in range(b.shape[1]):
                out[i, j] += w * (da[i] * db[j])


@numba.njit(cache=True)
def ukf_step(k, consider, accel_turn, x, p, dr, dl, gyro, accel_y, x_out, p_out, info, ws):
    """One step of :class:`~ddmr_mj.estimation.ukf.BatchUKF` for one robot (``k``:
    :func:`constants`); writes as :func:`~ddmr_mj.estimation.compiled.ekf_step` does and
    returns :data:`DONE`, or :data:`NEEDS_SCIPY` where scipy's Cholesky would raise."""
    if ws.shape[0] < WORKSPACE or ws.strides[0] != 8:  # its views need it whole, in a row
        return NEEDS_SCIPY
    f, q = work_view(ws, 0, NX, NX), work_view(ws, 121, NX, NX)
    work, u = work_view(ws, 242, NX, NX), work_view(ws, 363, NX, NX)
    g, gq, t5 = work_view(ws, 484, NX, 5), work_view(ws, 539, NX, 5), work_view(ws, 594, NX, 5)
    o = 649
    sig, sig_f = work_view(ws, o, NS, NX), work_view(ws, o + NS * NX, NS, NX)
    o += 2 * NS * NX
    sig_h = work_view(ws, o, NS, 2)
    o += NS * 2
    xp = work_view(ws, o, 1, NX)[0]
    o += NX
    pxz, kg = work_view(ws, o, NX, 2), work_view(ws, o + 22, NX, 2)
    kt, st = work_view(ws, o + 44, 2, NX), work_view(ws, o + 66, 2, NX)
    pxz_t, dx = work_view(ws, o + 88, 2, NX), work_view(ws, o + 110, 1, NX)[0]
    o += 7 * 22
    s, s_inv = work_view(ws, o, 2, 2), work_view(ws, o + 4, 2, 2)
    eye, r = work_view(ws, o + 8, 2, 2), work_view(ws, o + 12, 2, 2)
    zp, dz = work_view(ws, o + 16, 1, 2)[0], work_view(ws, o + 18, 1, 2)[0]
    y = work_view(ws, o + 20, 1, 2)[0]
    db = work_view(ws, o + 22, 1, NX)[0]
    ts = k[TS]
    linearise(k, x, dr, dl, xp, f, q, g, gq, t5)  # q: process_noise at the prior
    if not _sigmas(k, x, p, sig, work, u):
        return NEEDS_SCIPY
    for m in range(NS):
        _motion(k, sig[m], dr, dl, sig_f[m])
    _mean(k, sig_f, xp, True)
    _cross(k, sig_f, xp, sig_f, xp, True, True, p_out, dx, db)
    for i in range(NX):
        for j in range(NX):
            p_out[i, j] = p_out[i, j] + q[i, j]
    if not _sigmas(k, xp, p_out, sig_f, work, u):
        return NEEDS_SCIPY
    v_enc = 0.5 * (dr + dl) / ts
    for m in range(NS):
        sm = sig_f[m]
        sig_h[m, 0] = (1.0 + sm[7]) * sm[3] + sm[4]
        sig_h[m, 1] = (1.0 + sm[10]) * sm[5] * v_enc * sm[3] + sm[9]
    _mean(k, sig_h, zp, False)
    r[:, :] = 0.0
    r[0, 0], r[1, 1] = k[GYRO_VAR], k[ACCEL_VAR]
    if accel_turn:
        turn = accel_turn * xp[3]
        r[1, 1] = k[ACCEL_VAR] + turn * turn
    _cross(k, sig_h, zp, sig_h, zp, False, False, s, dz, db)
    for i in range(2):
        for j in range(2):
            s[i, j] = s[i, j] + r[i, j]
    _cross(k, sig_f, xp, sig_h, zp, True, False, pxz, dx, dz)
    y[0], y[1] = gyro - zp[0], accel_y - zp[1]
    info[0], info[1] = y[0] * y[0] / s[0, 0], y[1] * y[1] / s[1, 1]
    info[2], info[3] = y[0] / math.sqrt(s[0, 0]), y[1] / math.sqrt(s[1, 1])
    gating = math.isfinite(k[GATE_GYRO]) or math.isfinite(k[GATE_ACCEL])
    out0 = gating and info[0] > k[GATE_GYRO]
    out1 = gating and info[1] > k[GATE_ACCEL]
    info[4], info[5] = out0, out1
    if out0 or out1:  # a rejected reading: its cross-terms, its Pxz column and y zeroed
        s[0, 1] = s[1, 0] = 0.0
        for i in range(NX):
            if out0:
                pxz[i, 0] = 0.0
            if out1:
                pxz[i, 1] = 0.0
        if out0:
            y[0] = 0.0
        if out1:
            y[1] = 0.0
    eye[:, :] = 0.0
    eye[0, 0] = eye[1, 1] = 1.0
    solve2(s, eye, s_inv)  # np.linalg.inv: LAPACK's gesv on the identity
    gemm(pxz, s_inv, kg)
    any_consider = False
    for i in range(NX):
        if consider[i]:
            kg[i, 0] = kg[i, 1] = 0.0
            any_consider = True
    for i in range(NX):
        kt[0, i], kt[1, i] = kg[i, 0], kg[i, 1]
    gemm(s, kt, st)
    if any_consider:  # P - K Pxz' - Pxz K' + K (S K')
        for i in range(NX):
            pxz_t[0, i], pxz_t[1, i] = pxz[i, 0], pxz[i, 1]
        gemm(kg, pxz_t, work)
        gemm(pxz, kt, u)
        gemm(kg, st, f)
        for i in range(NX):
            for j in range(NX):
                p_out[i, j] = ((p_out[i, j] - work[i, j]) - u[i, j]) + f[i, j]
    else:
        gemm(kg, st, f)
        for i in range(NX):
            for j in range(NX):
                p_out[i, j] = p_out[i, j] - f[i, j]
    for i in range(NX):
        x_out[i] = xp[i] + fma(kg[i, 0], y[0], kg[i, 1] * y[1])
    x_out[2] = wrap(x_out[2])
    return DONE

