"""The gain schedule's backward Riccati recursion compiled (numba), with NumPy's bits.

:func:`ddmr_mj.control.highlevel.gain_schedule`'s loop, step for step: the products in
OpenBLAS's order (:func:`ddmr_mj.core.blas.gemm`), LAPACK's 2 x 2 solve
(:func:`ddmr_mj.core.blas.solve2`) and the same elementwise sums. A 120 s reference is
6,000 steps: 0.002 s compiled, 0.08 s in NumPy calls; a test compares the two bit for bit
on the shipped paths.
"""

from __future__ import annotations

import numba
import numpy as np

from ddmr_mj.core.blas import _transposed, gemm, solve2


@numba.njit(cache=True)
def recursion(fx, fu, q, r, p, gains):
    """``gains[k] = K_k`` for k = n-1 .. 0 from ``P_n = p`` (overwritten): ``K = (R + B' P
    B)^-1 B' P A``, ``P = Q + A' P (A - B K)``, symmetrised, with ``A, B = fx[k], fu[k]``."""
    pb, m2 = np.empty((3, 2)), np.empty((2, 2))
    rhs, kk, bt, pbt = np.empty((2, 3)), np.empty((2, 3)), np.empty((2, 3)), np.empty((2, 3))
    at, ap, bk, p2 = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    for k in range(fx.shape[0] - 1, -1, -1):
        a, b = fx[k], fu[k]
        gemm(p, b, pb)  # pb = P B
        gemm(_transposed(b, bt), pb, m2)
        for i in range(2):
            for j in range(2):
                m2[i, j] = r[i, j] + m2[i, j]
        gemm(_transposed(pb, pbt), a, rhs)
        solve2(m2, rhs, kk)
        gemm(_transposed(a, at), p, ap)
        gemm(b, kk, bk)
        for i in range(3):
            for j in range(3):
                bk[i, j] = a[i, j] - bk[i, j]
        gemm(ap, bk, p2)
        for i in range(3):
            for j in range(3):
                p2[i, j] = q[i, j] + p2[i, j]
        for i in range(3):
            for j in range(3):
                p[i, j] = 0.5 * (p2[i, j] + p2[j, i])
        gains[k, :, :] = kk
