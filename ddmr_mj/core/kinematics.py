"""Navigation and guidance equations of the paper, with their Jacobians.

Conventions: pose ``(x, y, theta)`` in the world frame, theta measured from +x, counter-
clockwise positive. ``v`` is forward speed (m/s) and ``omega`` yaw rate (rad/s) of the
paper's point A. Every function accepts arrays with any number of leading (batch) axes;
the last axis holds the components.
"""

from __future__ import annotations

import math

import numpy as np


def wrap_angle(a):
    """Wrap angles to (-pi, pi]. The one helper used for every heading residual."""
    return np.pi - np.mod(np.pi - np.asarray(a), 2.0 * np.pi)


def yaw_from_quat(q: np.ndarray) -> np.ndarray:
    """Heading (rad) of unit quaternions ``(..., 4)`` in MuJoCo's (w, x, y, z) order."""
    w, x, y, z = (q[..., i] for i in range(4))
    return c_arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def tilt_sines(qw, qx, qy, qz):
    """The sines of roll and pitch of a unit quaternion (w, x, y, z), to first order in
    the tilt: the world z axis's components along the body y and x axes (``R[2, 1]`` and
    ``-R[2, 0]`` of its rotation matrix). Floats or arrays."""
    return 2.0 * (qw * qx + qy * qz), 2.0 * (qw * qy - qz * qx)


# ------------------------------------------------------------------ guidance (eqs. 7, 14, 19)


def guidance_step(pose, u, ts: float, d: float):
    """Paper eq. (14): discrete kinematics of the centre of mass C, backward-Euler.

    ``x_k = x_{k-1} + (v_k cos th_{k-1} - d w_k sin th_{k-1}) Ts``,
    ``y_k = y_{k-1} + (v_k sin th_{k-1} + d w_k cos th_{k-1}) Ts``,
    ``th_k = th_{k-1} + w_k Ts``.

    ``pose`` is ``(..., 3)`` (x_{k-1}), ``u`` is ``(..., 2)`` = (v_k, w_k).
    """
    pose = np.asarray(pose, dtype=float)
    u = np.asarray(u, dtype=float)
    th = pose[..., 2]
    v, w = u[..., 0], u[..., 1]
    c, s = np.cos(th), np.sin(th)
    out = np.empty(np.broadcast_shapes(pose.shape, u.shape[:-1] + (3,)))
    out[..., 0] = pose[..., 0] + (v * c - d * w * s) * ts
    out[..., 1] = pose[..., 1] + (v * s + d * w * c) * ts
    out[..., 2] = th + w * ts
    return out


def guidance_jacobians(theta, v, w, ts: float, d: float):
    """Paper eq. (19): F_x = df/dx_{k-1} and F_u = df/du_k of eq. (14).

    Evaluated at heading ``theta`` (the previous desired heading) and inputs ``(v, w)``.
    Returns ``F_x`` with shape ``(..., 3, 3)`` and ``F_u`` with shape ``(..., 3, 2)``.
    """
    theta, v, w = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (theta, v, w)))
    c, s = np.cos(theta), np.sin(theta)
    fx = np.zeros(theta.shape + (3, 3))
    fx[..., 0, 0] = fx[..., 1, 1] = fx[..., 2, 2] = 1.0
    fx[..., 0, 2] = (-v * s - d * w * c) * ts
    fx[..., 1, 2] = (v * c - d * w * s) * ts
    fu = np.zeros(theta.shape + (3, 2))
    fu[..., 0, 0] = ts * c
    fu[..., 0, 1] = -d * ts * s
    fu[..., 1, 0] = ts * s
    fu[..., 1, 1] = d * ts * c
    fu[..., 2, 1] = ts
    return fx, fu


# ----------------------------------------------------------- navigation (eqs. 5, 24, 26)


def chord_step(pose, dD, dth, lateral):
    """Move ``pose (..., 3)`` a distance ``dD`` along the chord at the mid-step heading, and
    ``lateral`` to its left (sideslip; zero in the paper's eq. 5)."""
    pose = np.asarray(pose, dtype=float)
    mid = pose[..., 2] + 0.5 * dth
    c, s = np.cos(mid), np.sin(mid)
    out = np.empty(np.broadcast_shapes(pose.shape, np.shape(dD) + (3,)))
    out[..., 0] = pose[..., 0] + (dD * c - lateral * s)
    out[..., 1] = pose[..., 1] + (dD * s + lateral * c)
    out[..., 2] = pose[..., 2] + dth
    return out


def wheel_speeds(v, w, half_track: float):
    """Paper eq. (23) without corrections: ``V_R = v + L w``, ``V_L = v - L w``."""
    return v + half_track * w, v - half_track * w


def _atan2(y, x):
    return math.atan2(y, x)


_C_ATAN2 = []


def c_arctan2(y, x):
    """C's ``atan2`` (the C library's, as ``math.atan2`` and numba's), element by element.

    Not ``np.arctan2``: on a CPU with AVX-512, NumPy computes it with its own vector code,
    which differs from C's in the last bit for about 7% of arguments (measured on an AMD EPYC
    with AVX-512F, NumPy 2.4), so a run's headings would depend on the CPU and differ from
    the compiled loop's (:mod:`ddmr_mj.sim.loop_kernels`), which calls C's.
    """
    if not _C_ATAN2:  # compiled on first use (cached)
        import numba

        from ddmr_mj.core import jitcache

        jitcache.refresh()
        _C_ATAN2.append(numba.vectorize(["float64(float64, float64)"], cache=True)(_atan2))
    return _C_ATAN2[0](y, x)
