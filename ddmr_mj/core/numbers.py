"""The loop's backend: one robot on Python floats, or n robots on (n,) arrays, same bits.

``x @ m.T`` on an (n, k) array goes to BLAS, whose kernel (and so the rounding) depends on
n: robot i of a batch would not compute exactly what the same robot computes alone, and the
closed loop (encoder quantisation, contacts) amplifies a last-bit difference into a visible
one. The control kernels therefore write their small products out per component, in a fixed
order, and take their other operations from :class:`VectorOps` (arrays) or
:class:`ScalarOps` (floats). (Stacked 3-D ``matmul`` and ``inv`` are per-slice and already
consistent.)

The backend is the one mechanism for "floats for one robot, arrays for a batch": the plant
names its backend (``plant.ops``) and the loop passes it explicitly to every stage that
computes in the loop (the estimators, both controllers, the sensors). Nothing branches on
the type or shape of a value.
"""

from __future__ import annotations

import math

import numpy as np

from ddmr_mj.core.kinematics import c_arctan2, wrap_angle


class VectorOps:
    """The few non-arithmetic operations of the control kernels, on arrays of n robots.

    The kernels (the controllers, the estimators, :mod:`ddmr_mj.sim.simulation`) are written
    once, per component, in plain ``+ - * /``; they run on arrays of shape (n,) for a batch
    and on Python floats for one robot (:class:`ScalarOps`), with the same result bit for
    bit: IEEE arithmetic does not care which it is given, and every function here gives the
    same bits on a float as on an array element (``floor`` and ``clip`` are exact, Python's
    ``%`` is numpy's ``mod`` algorithm, ``sin`` and ``cos`` are numpy's own ufuncs in both,
    and ``arctan2`` is C's in both, :func:`c_arctan2`). The test suite checks the two paths
    against each other, bit for bit.
    """

    batched = True
    floor = staticmethod(np.floor)
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    arctan2 = staticmethod(c_arctan2)
    wrap = staticmethod(wrap_angle)

    @staticmethod
    def floor_each(values, scale: float) -> list:
        """``[floor(v * scale) for v in values]``."""
        return [np.floor(v * scale) for v in values]

    @staticmethod
    def zeros(n: int):
        return np.zeros(n)

    @staticmethod
    def columns(x: np.ndarray, *inputs):
        """The components of ``x (n, k)`` as (n,) rows, then ``inputs`` broadcast to (n,)."""
        xs = x.T
        if not inputs:
            return xs
        return (xs, *(np.broadcast_to(u, x.shape[:-1]) for u in inputs))

    @staticmethod
    def fill(template: np.ndarray, entries, values, n: int) -> np.ndarray:
        """``(n, R, C)`` copies of ``template (R, C)`` with ``values[m]`` (a float or an
        (n,) row) at ``entries[m] = (i, j)``."""
        out = np.repeat(template[None], n, axis=0)
        for (i, j), value in zip(entries, values, strict=True):
            out[:, i, j] = value
        return out

    @staticmethod
    def vector(values, n: int) -> np.ndarray:
        """``(n, k)`` from k entries, each a float or an (n,) row."""
        out = np.empty((n, len(values)))
        for j, value in enumerate(values):
            out[:, j] = value
        return out

    @staticmethod
    def inputs(*values):
        """The loop's inputs as they are: (n,) arrays."""
        return values

    @staticmethod
    def over_time(a: np.ndarray):
        """``(n, T)`` per-robot series -> a sequence over time of (n,) rows."""
        return a.T

    @staticmethod
    def put(arr: np.ndarray, k: int, values) -> None:
        """Write one step's ``values`` (a value or a tuple of components) at ``arr[:, k]``."""
        if isinstance(values, (tuple, list)):
            for c, v in enumerate(values):
                arr[:, k, c] = v
        else:
            arr[:, k] = values

    @staticmethod
    def unpack(pose: np.ndarray):
        """``(n, 3)`` poses -> their (x, y, theta) components."""
        return pose.T

    @staticmethod
    def clip(a, limit: float):
        return np.minimum(np.maximum(a, -limit), limit)  # np.clip, without its overhead

    @staticmethod
    def any(mask) -> bool:
        return bool(mask.any())

    @staticmethod
    def where(mask, a, b):
        return np.where(mask, a, b)

    @staticmethod
    def finite(*values) -> bool:
        return all(bool(np.isfinite(v).all()) for v in values)


class ScalarOps:
    """:class:`VectorOps` for one robot, on Python floats."""

    batched = False

    @staticmethod
    def zeros(n: int):
        return 0.0

    @staticmethod
    def columns(x: np.ndarray, *inputs):
        """The components of one state ``x (k,)`` as floats, then ``inputs`` as floats."""
        xs = x.tolist()
        return (xs, *(float(u) for u in inputs)) if inputs else xs

    @staticmethod
    def fill(template: np.ndarray, entries, values, n: int = 1) -> np.ndarray:
        """A copy of ``template (R, C)`` with the float ``values[m]`` at ``entries[m]``."""
        out = template.copy()
        for ij, value in zip(entries, values, strict=True):
            out[ij] = value
        return out

    @staticmethod
    def vector(values, n: int = 1) -> np.ndarray:
        return np.array(values, dtype=float)

    @staticmethod
    def inputs(*values):
        """One robot's inputs as floats, given as floats or as arrays of one element."""
        return [v if type(v) is float else float(np.reshape(v, -1)[0]) for v in values]

    @staticmethod
    def over_time(a: np.ndarray):
        return a[0].tolist()

    @staticmethod
    def put(arr: np.ndarray, k: int, values) -> None:
        arr[0, k] = values

    @staticmethod
    def unpack(pose: np.ndarray):
        return pose[0].tolist()

    @staticmethod
    def floor(a):
        return float(math.floor(a))

    @staticmethod
    def floor_each(values, scale: float) -> list:
        """``[floor(v * scale) for v in values]``, as floats."""
        floor = math.floor
        return [float(floor(v * scale)) for v in values]

    # NumPy's sin and cos (the batch's); C's atan2, as the batch's (c_arctan2).
    @staticmethod
    def sin(a):
        return float(np.sin(a))

    @staticmethod
    def cos(a):
        return float(np.cos(a))

    arctan2 = staticmethod(math.atan2)

    @staticmethod
    def clip(a, limit: float):
        return min(max(a, -limit), limit)

    @staticmethod
    def wrap(a):
        return math.pi - (math.pi - a) % (2.0 * math.pi)

    @staticmethod
    def any(mask) -> bool:
        return bool(mask)

    @staticmethod
    def where(mask, a, b):
        return a if mask else b

    @staticmethod
    def finite(*values) -> bool:
        return all(math.isfinite(v) for v in values)



def _first_order(a, w, start, out):
    for k in range(w.shape[0]):
        for c in range(w.shape[1]):
            start[c] = a * start[c] + w[k, c]
            out[k, c] = start[c]


_FIRST_ORDER = []


def first_order(a: float, w: np.ndarray, start: np.ndarray | float = 0.0) -> np.ndarray:
    """``y[k] = a y[k-1] + w[k]`` from ``y[-1] = start``, down the first axis of ``w``
    (each column on its own): ``scipy.signal.lfilter([1], [1, -a], w, axis=0, zi=a start)``
    bit for bit (the same IEEE operations; a test holds it), compiled on first use, without
    the 0.6 s that importing ``scipy.signal`` costs."""
    if not _FIRST_ORDER:
        import numba

        from ddmr_mj.core import jitcache

        jitcache.refresh()
        _FIRST_ORDER.append(numba.njit(cache=True)(_first_order))
    w = np.asarray(w, dtype=float)
    cols = np.ascontiguousarray(w.reshape(len(w), -1))
    state = np.array(np.broadcast_to(np.asarray(start, dtype=float), cols.shape[1:]))
    out = np.empty_like(cols)
    _FIRST_ORDER[0](float(a), cols, state, out)
    return out.reshape(w.shape)


def chi2_ppf(q, dof):
    """The chi-square quantile ``scipy.stats.chi2.ppf(q, dof)`` bit for bit (SciPy computes
    it as ``2 gammaincinv(dof / 2, q)``; a test holds the two equal), without the 0.3 s that
    importing ``scipy.stats`` costs."""
    from scipy.special import gammaincinv

    return 2.0 * gammaincinv(np.asarray(dof, dtype=float) / 2.0, q)
