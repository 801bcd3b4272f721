"""Arithmetic that gives the same bits for one robot as for robot i of a batch.

``x @ m.T`` on an (n, k) array goes to BLAS, whose kernel (and so the rounding) depends on
n: robot i of a batch would not compute exactly what the same robot computes alone, and the
closed loop (encoder quantisation, contacts) amplifies a last-bit difference into a visible
one. The control kernels therefore write their small products out per component, in a fixed
order, and take their other operations from :class:`VectorOps` (arrays) or
:class:`ScalarOps` (floats). (Stacked 3-D ``matmul`` and ``inv`` are per-slice and already
consistent.)
"""

from __future__ import annotations

import math

import numpy as np

from ddmr_mj.kinematics import wrap_angle


class VectorOps:
    """The few non-arithmetic operations of the control kernels, on arrays of n robots.

    The kernels (:mod:`ddmr_mj.lowlevel`, :mod:`ddmr_mj.simulation`) are written once, per
    component, in plain ``+ - * /``; they run on arrays of shape (n,) for a batch and on
    Python floats for one robot (:class:`ScalarOps`), with the same result bit for bit:
    IEEE arithmetic does not care which it is given, and every function here gives the
    same bits on a float as on an array element (``floor`` and ``clip`` are exact, Python's
    ``%`` is numpy's ``mod`` algorithm, and the transcendental functions are numpy's own
    ufuncs in both). The test suite checks the two paths against each other, bit for bit.
    """

    floor = staticmethod(np.floor)
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    arctan2 = staticmethod(np.arctan2)
    wrap = staticmethod(wrap_angle)

    @staticmethod
    def zeros(n: int):
        return np.zeros(n)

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

    @staticmethod
    def zeros(n: int):
        return 0.0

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

    # NumPy's, not math's: the same bits as the batch (math.atan2 differs in the last bit).
    @staticmethod
    def sin(a):
        return float(np.sin(a))

    @staticmethod
    def cos(a):
        return float(np.cos(a))

    @staticmethod
    def arctan2(y, x):
        return float(np.arctan2(y, x))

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
