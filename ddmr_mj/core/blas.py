"""Small dense products compiled with numba, with NumPy's bits: each entry of ``a @ b``
summed in the order OpenBLAS sums it, and LAPACK's 2 x 2 solve.

NumPy sends ``np.dot`` of two matrices to BLAS and ``np.linalg.solve`` to LAPACK (here
OpenBLAS 0.3.31, its Haswell kernels, which it also runs on AMD Zen). To give NumPy's bits
from compiled code, :func:`gemm` and :func:`solve2` make the same IEEE operations in the
same order, found by measurement on this machine: for a product, fused multiply-adds in
order of the inner index, except the last row of a matrix with an odd number of rows,
whose first ``8 (n // 8)`` columns OpenBLAS sums in four lanes when the inner dimension is
8 or more (the inner index modulo 4 over whole blocks of four, the rest into the first
lane, then ``(l0 + l1) + (l2 + l3)``); for the solve, LU with partial pivoting, scaled by
reciprocals, without fused operations. Tests compare both with NumPy on random matrices
of every shape used; on a machine whose BLAS sums otherwise they differ in the last bits
and the tests say so.

:func:`gemm11` makes the same operations in vector registers for the filter's products with
11 columns (the covariance's 11 x 11 ones, four a step, and three smaller): a vector
fused multiply-add is eight (or four) scalar ones side by side, each entry still summed one
term at a time in order of the inner index, so only the speed differs (0.064 against 0.28
µs for an 11 x 11 product here: ``python benchmarks/ekf_step.py``).
"""

from __future__ import annotations

import numba
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic, overload

from ddmr_mj.core import jitcache

jitcache.refresh()  # before any function of the package compiles or loads from the cache


@intrinsic
def fma(typingctx, a, b, c):
    """``a b + c`` rounded once (LLVM's fma: the CPU's instruction, or its exact emulation)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)
    return sig, codegen


@intrinsic
def doubles(typingctx, address):
    """An integer address as a ``double *`` (for ``numba.carray``: an array without a
    reference count)."""
    sig = types.CPointer(types.float64)(types.intp)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.DoubleType().as_pointer())
    return sig, codegen


@numba.njit(cache=True)
def work_view(ws, offset, rows, cols):
    """``rows x cols`` floats of the 1-D C-contiguous work space ``ws`` from float
    ``offset`` on, as a C array without a reference count (``numba.carray`` over its
    address): numba counts the references of every view it makes, and a filter's step
    makes twenty. ``ws`` must outlive the view."""
    return numba.carray(doubles(ws.ctypes.data + 8 * offset), (rows, cols))


@numba.njit(cache=True)
def _lanes(a, b, out, i, lane_cols):
    """Row ``i``'s first ``lane_cols`` entries, in OpenBLAS's four lanes (:func:`gemm`)."""
    kk = a.shape[1]
    for j in range(lane_cols):
        s0 = s1 = s2 = s3 = 0.0
        q = 0
        while q + 4 <= kk:
            s0 = fma(a[i, q], b[q, j], s0)
            s1 = fma(a[i, q + 1], b[q + 1, j], s1)
            s2 = fma(a[i, q + 2], b[q + 2, j], s2)
            s3 = fma(a[i, q + 3], b[q + 3, j], s3)
            q += 4
        while q < kk:
            s0 = fma(a[i, q], b[q, j], s0)
            q += 1
        out[i, j] = (s0 + s1) + (s2 + s3)


@numba.njit(cache=True)
def _rows(a, b, out, i0, i1, first):
    """Rows ``i0 .. i1 - 1`` from column ``first`` on, each entry summed in order of the
    inner index (fused), two rows and four columns side by side."""
    kk, n = a.shape[1], b.shape[1]
    i = i0
    while i + 2 <= i1:
        j = first
        while j + 4 <= n:
            c0 = c1 = c2 = c3 = d0 = d1 = d2 = d3 = 0.0
            for q in range(kk):
                ai, ak = a[i, q], a[i + 1, q]
                b0, b1, b2, b3 = b[q, j], b[q, j + 1], b[q, j + 2], b[q, j + 3]
                c0, c1, c2, c3 = fma(ai, b0, c0), fma(ai, b1, c1), fma(ai, b2, c2), fma(ai, b3, c3)
                d0, d1, d2, d3 = fma(ak, b0, d0), fma(ak, b1, d1), fma(ak, b2, d2), fma(ak, b3, d3)
            out[i, j], out[i, j + 1], out[i, j + 2], out[i, j + 3] = c0, c1, c2, c3
            out[i + 1, j], out[i + 1, j + 1], out[i + 1, j + 2], out[i + 1, j + 3] = d0, d1, d2, d3
            j += 4
        while j < n:
            c0 = d0 = 0.0
            for q in range(kk):
                c0, d0 = fma(a[i, q], b[q, j], c0), fma(a[i + 1, q], b[q, j], d0)
            out[i, j], out[i + 1, j] = c0, d0
            j += 1
        i += 2
    if i < i1:
        for j in range(first, n):
            acc = 0.0
            for q in range(kk):
                acc = fma(a[i, q], b[q, j], acc)
            out[i, j] = acc


@numba.njit(cache=True)
def gemm(a, b, out):
    """``out = a @ b``, each entry summed as OpenBLAS sums it (the module doc), for the
    shapes the filter uses: both sides 2 or more, the inner dimension 11 or less (others,
    a vector above all, OpenBLAS sums otherwise). ``b`` C-contiguous is the fast case."""
    m, kk = a.shape
    n = b.shape[1]
    if m % 2 == 1 and kk >= 8:  # the last row: its first 8 (n // 8) entries in lanes
        _rows(a, b, out, 0, m - 1, 0)
        _lanes(a, b, out, m - 1, 8 * (n // 8))
        _rows(a, b, out, m - 1, m, 8 * (n // 8))
    else:
        _rows(a, b, out, 0, m, 0)


@numba.njit(cache=True)
def _transposed(a, out):
    """``a.T`` into ``out`` (C-contiguous), for :func:`gemm`'s fast case."""
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            out[j, i] = a[i, j]
    return out


@numba.njit(cache=True)
def solve2(a, b, out):
    """``np.linalg.solve(a, b)`` for a 2 x 2 ``a`` and ``b`` (2, m) into ``out``: LAPACK's
    getrf and getrs as OpenBLAS runs them (the first row kept on a tie of the pivots)."""
    a00, a01, a10, a11 = a[0, 0], a[0, 1], a[1, 0], a[1, 1]
    top, bottom = 0, 1
    if abs(a10) > abs(a00):
        a00, a01, a10, a11 = a10, a11, a00, a01
        top, bottom = 1, 0
    inv00 = 1.0 / a00
    lower = a10 * inv00
    u11 = a11 - lower * a01
    inv11 = 1.0 / u11
    for j in range(b.shape[1]):
        y0 = b[top, j]
        x1 = (b[bottom, j] - lower * y0) * inv11
        out[0, j] = (y0 - a01 * x1) * inv00
        out[1, j] = x1


def _splat(builder, x, vt):
    undef = ir.Constant(vt, ir.Undefined)
    one = builder.insert_element(undef, x, ir.Constant(ir.IntType(32), 0))
    return builder.shuffle_vector(one, undef, ir.Constant(ir.VectorType(ir.IntType(32),
                                                                          vt.count), None))


def _vector_gemm(m: int, kk: int):
    """An intrinsic ``out = a @ b`` for C-contiguous (m, kk) and (kk, 11) float64 arrays:
    :func:`gemm`'s sums in vector registers, eight columns and three, each entry's fused
    multiply-adds still one at a time in order of the inner index (an odd product's last
    row's first eight in OpenBLAS's four lanes), so the same IEEE operations as
    :func:`gemm`'s scalar ones."""
    lanes_row = m - 1 if m % 2 == 1 and kk >= 8 else -1
    whole = 4 * (kk // 4)

    @intrinsic
    def product(typingctx, a, b, out):
        c2 = types.Array(types.float64, 2, "C")
        if not (a == c2 and b == c2 and out == c2):
            return None

        def codegen(context, builder, signature, args):
            pa, pb, po = (context.make_array(t)(context, builder, v).data
                          for t, v in zip(signature.args, args, strict=True))
            d, i32, i64 = ir.DoubleType(), ir.IntType(32), ir.IntType(64)
            v8, v4 = ir.VectorType(d, 8), ir.VectorType(d, 4)
            fma8, fma4 = (cgutils.get_or_insert_function(
                builder.module, ir.FunctionType(v, [v] * 3), f"llvm.fma.v{v.count}f64")
                for v in (v8, v4))

            def at(p, idx):
                return builder.gep(p, [ir.Constant(i64, idx)])

            def load3(p, idx):
                vec = ir.Constant(v4, [0.0] * 4)
                for lane in range(3):
                    vec = builder.insert_element(vec, builder.load(at(p, idx + lane)),
                                                 ir.Constant(i32, lane))
                return vec

            b8 = [builder.load(builder.bitcast(at(pb, 11 * k), v8.as_pointer()), align=8)
                  for k in range(kk)]
            b3 = [load3(pb, 11 * k + 8) for k in range(kk)]
            for i in range(m):
                aik = [builder.load(at(pa, kk * i + k)) for k in range(kk)]
                acc3, acc8 = ir.Constant(v4, [0.0] * 4), ir.Constant(v8, [0.0] * 8)
                lanes = [acc8] * 4
                for k in range(kk):
                    acc3 = builder.call(fma4, [_splat(builder, aik[k], v4), b3[k], acc3])
                    ln = (k % 4 if k < whole else 0) if i == lanes_row else 0
                    lanes[ln] = builder.call(fma8, [_splat(builder, aik[k], v8), b8[k],
                                                    lanes[ln]])
                acc8 = lanes[0] if i != lanes_row else builder.fadd(
                    builder.fadd(lanes[0], lanes[1]), builder.fadd(lanes[2], lanes[3]))
                builder.store(acc8, builder.bitcast(at(po, 11 * i), v8.as_pointer()),
                              align=8)
                for lane in range(3):
                    builder.store(builder.extract_element(acc3, ir.Constant(i32, lane)),
                                  at(po, 11 * i + 8 + lane))
            return context.get_dummy_value()
        return types.void(a, b, out), codegen
    return product


_gemm11, _gemm11x5, _gemm11x2 = (_vector_gemm(11, kk) for kk in (11, 5, 2))


def gemm11(a, b, out):
    """:func:`gemm` (the same bits), in vector registers where all three are C-contiguous,
    ``a`` has 11 rows and 11, 5 or 2 columns and ``b`` 11 columns: the filter's covariance
    products (``out`` apart from both); compiled code only."""
    raise NotImplementedError("gemm11 runs in compiled code")


@overload(gemm11)
def _gemm11_impl(a, b, out):
    c11 = types.Array(types.float64, 2, "C")
    if a == c11 and b == c11 and out == c11:
        def vector(a, b, out):
            kk = a.shape[1]
            if a.shape[0] != 11 or b.shape != (kk, 11) or out.shape != (11, 11):
                gemm(a, b, out)
            elif kk == 11:
                _gemm11(a, b, out)
            elif kk == 5:
                _gemm11x5(a, b, out)
            elif kk == 2:
                _gemm11x2(a, b, out)
            else:
                gemm(a, b, out)
        return vector

    def scalar(a, b, out):
        gemm(a, b, out)
    return scalar
