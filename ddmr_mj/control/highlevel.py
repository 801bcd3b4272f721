"""High-level controller: the paper's "adaptive" discrete LQR on the error model (III-B).

Error model (eqs. 16-19): with ``delta_k = x_k - x_dk`` linearised about the desired
trajectory,

    delta_{k+1} = F_x(k) delta_k + F_u(k) (u_k - u_dk),

where ``F_x(k), F_u(k)`` are the Jacobians of eq. (14) at the reference heading
``theta_d(t_k)`` and the feedforward ``u_dk = (v_d, omega_d)`` over ``[t_k, t_k+1]``. With
``delta_u = -K_k delta`` the loop is ``F_x - F_u K`` (eq. 21). The correction is applied as

    (v, omega) = u_dk + K_k e_k,   e_k = x_dk - x_k (heading residual wrapped),

and eq. (23) turns it into wheel-speed commands with the calibrated effective half track:
``V_R* = v + L_eff omega``, ``V_L* = v - L_eff omega``. (Eq. 22's ``G^{-1}`` is not needed
because K maps world-frame errors straight to (v, omega) corrections.)

The gains depend only on the reference, so they are computed once, before the loop:

* ``method="tvlqr"`` (default): the finite-horizon LQR of the time-varying error model, by
  the backward Riccati recursion ``P_k = Q + F_x' P_{k+1} (F_x - F_u K_k)``,
  ``K_k = (R + F_u' P_{k+1} F_u)^{-1} F_u' P_{k+1} F_x`` from ``P_n = P_terminal``. It is
  well defined where the frozen pair is not stabilisable (standstill and turning in place,
  where the lateral error is momentarily uncontrollable): the recursion anticipates that the
  robot will move again, and the gains vary smoothly along the reference.
* ``method="frozen"``: the paper's per-step form, a discrete algebraic Riccati equation for
  the frozen pair ``(F_x(k), F_u(k))`` at every step. Where the frozen pair is not
  stabilisable the model is regularised by using ``v = v_reg`` (signed) in ``F_x``.

The terminal weight of the recursion is the frozen DARE solution of the last control
step's pair (its reference heading and feedforward), regularised in the same way.
"""

from __future__ import annotations

import collections
import dataclasses
import hashlib

import numpy as np
import scipy.linalg

from ddmr_mj.core.kinematics import guidance_jacobians

METHODS = ("tvlqr", "frozen")


@dataclasses.dataclass(frozen=True)
class HighLevelConfig:
    """Weights of the cost (20), by Bryson's rule, and the gain method.

    Q = diag(1/e_pos^2, 1/e_pos^2, 1/e_head^2), R = diag(1/dv^2, 1/dw^2) with the largest
    acceptable errors e_pos = 5 cm and e_head = 0.2 rad, and the largest corrections
    dv = 0.05 m/s and dw = 0.5 rad/s: corrections stay a fraction of the 0.14 m/s cruise.
    e_pos is about the position error the EKF itself leaves (4.3 cm median on held-out
    robots): a controller asked to hold the estimate closer chases the estimate's own
    corrections. With e_pos = 2 cm (24 rad/s of yaw rate per metre of cross-track error on
    the square's legs, against 9.7 at 5 cm) the accelerometer's updates of the wheel-radius
    scale, which move the cross-track estimate after a long straight leg, and the turning
    they command feed each other: the robot weaves, and on UMBmark's square and on the
    Husky the EKF is lost (docs/gates.md, "Why the EKF weaves").
    """

    pos_error: float = 0.05
    heading_error: float = 0.2
    speed_correction: float = 0.05
    rate_correction: float = 0.5
    method: str = "tvlqr"
    v_reg: float = 0.02

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        for name in ("pos_error", "heading_error", "speed_correction", "rate_correction",
                     "v_reg"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, (int, float))
                                               and np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")

    @property
    def q(self) -> np.ndarray:
        return np.diag([self.pos_error**-2, self.pos_error**-2, self.heading_error**-2])

    @property
    def r(self) -> np.ndarray:
        return np.diag([self.speed_correction**-2, self.rate_correction**-2])


def error_model(ref_theta: np.ndarray, u_d: np.ndarray, ts: float, d: float):
    """F_x(k), F_u(k) for k = 0..n-1 (eq. 19), shapes (n, 3, 3) and (n, 3, 2)."""
    return guidance_jacobians(ref_theta[: len(u_d)], u_d[:, 0], u_d[:, 1], ts, d)


def _regularised(theta, v, w, ts, d, v_reg):
    v = np.where(np.abs(v) < v_reg, np.where(v < 0, -v_reg, v_reg), v)
    return guidance_jacobians(theta, v, w, ts, d)


def _dare_gain(fx, fu, q, r):
    p = scipy.linalg.solve_discrete_are(fx, fu, q, r)
    k = np.linalg.solve(r + fu.T @ p @ fu, fu.T @ p @ fx)
    return k, p


def gain_schedule(ref_theta: np.ndarray, u_d: np.ndarray, ts: float, d: float,
                  config: HighLevelConfig = HighLevelConfig()) -> np.ndarray:
    """Gains ``K_k`` (n, 2, 3) for the n control steps of a reference."""
    q, r = config.q, config.r
    n = len(u_d)
    if config.method == "frozen":
        fx, fu = _regularised(ref_theta[:n], u_d[:, 0], u_d[:, 1], ts, d, config.v_reg)
        return np.stack([_dare_gain(fx[k], fu[k], q, r)[0] for k in range(n)])
    fx, fu = error_model(ref_theta, u_d, ts, d)
    fxt, fut = _regularised(ref_theta[n - 1], u_d[-1, 0], u_d[-1, 1], ts, d, config.v_reg)
    _, p = _dare_gain(fxt, fut, q, r)
    gains = np.empty((n, 2, 3))
    # The recursion is 6,000 small steps on a 120 s run: compiled, with NumPy's bits, in
    # 0.002 s (ddmr_mj.control.gain_kernel; numba imported by the first schedule made).
    from ddmr_mj.control.gain_kernel import recursion

    recursion(np.ascontiguousarray(fx, dtype=float), np.ascontiguousarray(fu, dtype=float),
              q, r, np.array(p, dtype=float), gains)
    if not np.isfinite(gains).all():
        raise np.linalg.LinAlgError("the gain recursion met a singular matrix")
    return gains


_SCHEDULES: collections.OrderedDict = collections.OrderedDict()
_SCHEDULES_KEPT = 8


def cached_gain_schedule(ref_theta: np.ndarray, u_d: np.ndarray, ts: float, d: float,
                         config: HighLevelConfig = HighLevelConfig()) -> np.ndarray:
    """:func:`gain_schedule`, remembered for the last few references in this process.

    The recursion is the largest cost of a run's set-up (0.12 s for a 120 s reference);
    a sweep, a calibration or a test suite runs many robots on one reference, and each
    then reuses the gains. The key is the reference's bytes, the period, d and the
    config; the array returned is read-only (a caller cannot alter another's gains).
    """
    ref_theta = np.ascontiguousarray(ref_theta, dtype=float)
    u_d = np.ascontiguousarray(u_d, dtype=float)
    digest = hashlib.blake2b(ref_theta.tobytes() + b"|" + u_d.tobytes(), digest_size=16)
    key = (digest.digest(), ref_theta.shape, u_d.shape, float(ts), float(d), config)
    gains = _SCHEDULES.get(key)
    if gains is None:
        gains = gain_schedule(ref_theta, u_d, ts, d, config)
        gains.flags.writeable = False
        _SCHEDULES[key] = gains
        while len(_SCHEDULES) > _SCHEDULES_KEPT:
            _SCHEDULES.popitem(last=False)
    else:
        _SCHEDULES.move_to_end(key)
    return gains


def command(ops, ref_pose, u_d, gain, pose):
    """``(v, omega) = u_d + K e``, with ``e = ref - pose`` and the heading error wrapped.

    ``ref_pose`` (3), ``u_d`` (2) and ``gain`` (2 x 3) are one control step's values, as
    sequences; ``pose`` is ``(x, y, theta)``, each a float (one robot, ``ops`` =
    ``ScalarOps``) or an (n,) array (``VectorOps``). Returns ``(v, omega)`` the same way.
    """
    (rx, ry, rth), (vd, wd), (k0, k1) = ref_pose, u_d, gain
    x, y, th = pose
    e0, e1, e2 = rx - x, ry - y, ops.wrap(rth - th)
    return (vd + (e0 * k0[0] + e1 * k0[1] + e2 * k0[2]),
            wd + (e0 * k1[0] + e1 * k1[1] + e2 * k1[2]))


class AdaptiveLqr:
    """The paper's "adaptive" discrete LQR on the error model (eqs. 14-23): gains from the
    reference, computed before the loop (``config.highlevel`` chooses tvlqr or frozen)."""

    def __init__(self, setup, config, n: int, ops):
        self.ops = ops
        self.gains = cached_gain_schedule(setup.ref.theta, setup.u_d, setup.ts,
                                          setup.params.d, config.highlevel)
        self._arrays = (setup.ref.pose, setup.u_d, self.gains)
        self._lists = None  # the schedule as lists of floats, made by the first command

    def command(self, j: int, pose) -> tuple:
        # Lists, since a step's values are indexed as floats faster than as arrays; made
        # on first use, since the compiled loop never calls this (about 1e5 floats for a
        # 120 s run, whose allocation could set off a collection of the whole heap).
        if self._lists is None:
            self._lists = tuple(a.tolist() for a in self._arrays)
        refs, u_d, k = self._lists
        return command(self.ops, refs[j], u_d[j], k[j], pose)
