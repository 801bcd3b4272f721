"""Low-level controller: integral LQR of the side wheel velocities (paper section III-A).

Design model (paper eqs. 8-10 plus the DC motor)
------------------------------------------------
State ``V = [V_R, V_L]``, the rim speeds of the right and left wheels (both wheels of a
side get the same voltage ``u_R`` or ``u_L``). For one wheel, with the rotor inertia
reflected through the gear,

    J_w' dV/dt / r = tau - r F,    tau = (N Kt / R) u - (N^2 Kt Ke / R + b_w) V / r,

where ``J_w' = J_w + N^2 J_rotor``, ``F`` the traction force and ``b_w`` the bearing
damping. Eq. (8) with d = 0 and the kinematics ``v = (V_R + V_L)/2``,
``omega = (V_R - V_L)/(2 L_eff)`` give the traction forces per wheel, with ``w`` wheels on
each side (2 on a skid-steer, 1 on a differential drive),

    F_R + F_L = M (dV_R + dV_L) / (2 w),    F_R - F_L = J (dV_R - dV_L) / (2 w L L_eff),

(L is the geometric half track, the lever arm of the wheel forces; L_eff the calibrated
kinematic half track.) Eliminating F gives the paper's eq. (10),

    dV_R/dt = 2A tau_R + 2B tau_L - eta_1 + eta_2,
    dV_L/dt = 2B tau_R + 2A tau_L + eta_1 + eta_2,

with ``M_eq = (J_w'/r^2) I + [[a+b, a-b], [a-b, a+b]]``, ``a = M/(4w)``,
``b = J/(4w L L_eff)`` (``M/8`` and ``J/(8 L L_eff)`` on the four-wheel robots),
``[[2A, 2B], [2B, 2A]] = M_eq^{-1} / r``, and ``eta_1 = eta_2 = 0`` because d = 0 (they are
the ``M d omega^2`` and ``M d v omega`` couplings of eq. 8). Substituting the motor torque
gives the linear model ``dV/dt = A_c V + B_c u``.

Integral augmentation: ``xi = integral of (V - V*)``, state ``x = [V_R, V_L, xi_R, xi_L]``
(the paper's x(4x1), u(2x1)). The LQR ``u = -K x`` (eqs. 11-13) is computed with
``control.lqr`` on this continuous model. Because the set-point V* enters only through the
integrator, the closed loop from V* to V has no zero, so real closed-loop poles mean no
overshoot.

Choice of Q and R (critical damping)
------------------------------------
A_c and B_c are symmetric with equal diagonals, so the common mode ``(V_R + V_L)/sqrt 2``
and the differential mode ``(V_R - V_L)/sqrt 2`` decouple. Each mode is
``dy/dt = -alpha y + beta u``, augmented with its integrator. Its LQR closed-loop
polynomial is ``s^2 + c1 s + c0`` with ``c0 = beta sqrt(q_xi / rho)`` and
``c1^2 = 2 c0 + alpha^2 + beta^2 q_v / rho`` (return-difference identity). A double pole at
``-p`` (zeta = 1) therefore needs ``q_xi = rho p^4 / beta^2`` and
``q_v = rho (2 p^2 - alpha^2) / beta^2``. Q is built from these mode weights with the mode
transform, and R = rho I (rho only scales Q). The default p = 15 rad/s gives a 2% settling
time of 5.83 / p = 0.39 s and a 10-90% rise time of 3.36 / p = 0.22 s.

Discrete implementation
-----------------------
At the low-level period ``T`` (a whole multiple of the physics timestep): measure V from
encoder count differences over T, ``u = -K_V V - K_xi xi``, clip to +-12 V, then
``xi += T (V - V*)``. Anti-windup: if the updated integrators would ask for more than
+-12 V at the present speed, they are set to the value that reproduces the limit,
``xi = -K_xi^{-1} (clip(u_next) + K_V V)``, so they never store more than the actuators can
deliver (a test caught the first version, which clamped before integrating and so let one
period's worth of windup through every other step).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ddmr_mj.core.exits import note_once
from ddmr_mj.core.numbers import VectorOps
from ddmr_mj.model.calibration import Calibration
from ddmr_mj.model.robot import NominalParameters


def check_period(period: float, timestep: float, what: str) -> int:
    """Number of physics steps per ``period``; reject periods that are not whole multiples.

    Raises ``ValueError`` rather than rounding (dm_control's ``compute_n_steps`` rule).
    """
    if not (isinstance(period, (int, float)) and np.isfinite(period) and period > 0):
        raise ValueError(f"{what} period must be a positive number, got {period!r}")
    n = round(period / timestep)
    if n < 1 or abs(n * timestep - period) > 1e-9 * period:
        raise ValueError(
            f"{what} period {period} s is not a whole multiple of the physics timestep "
            f"{timestep} s"
        )
    return int(n)


@dataclasses.dataclass(frozen=True)
class LowLevelDesign:
    """The continuous design model, its LQR gain and the data behind them."""

    a_c: np.ndarray  # (2, 2) dV/dt = a_c V + b_c u
    b_c: np.ndarray  # (2, 2)
    a_aug: np.ndarray  # (4, 4)
    b_aug: np.ndarray  # (4, 2)
    q: np.ndarray  # (4, 4)
    r: np.ndarray  # (2, 2)
    k: np.ndarray  # (2, 4) u = -k x
    p: np.ndarray  # (4, 4) Riccati solution of eq. (13)
    eigenvalues: np.ndarray  # (4,) closed loop
    pole: float
    voltage_limit: float
    # Paper eq. (10) constants (torque -> acceleration), for the docstring's A and B.
    paper_A: float
    paper_B: float

    @property
    def k_v(self) -> np.ndarray:
        return self.k[:, :2]

    @property
    def k_xi(self) -> np.ndarray:
        return self.k[:, 2:]


def design_model(params: NominalParameters, calib: Calibration) -> tuple[np.ndarray, ...]:
    """The continuous side-velocity model ``dV/dt = a_c V + b_c u`` and eq. (10)'s A, B."""
    r, n = params.wheel_radius, params.gear
    jw = params.reflected_wheel_inertia
    w = params.wheels_per_side
    a = params.mass / (4.0 * w)
    b = params.yaw_inertia / ((4.0 * w) * params.half_track * calib.effective_half_track)
    m_eq = (jw / r**2) * np.eye(2) + np.array([[a + b, a - b], [a - b, a + b]])
    inv = np.linalg.inv(m_eq) / r  # (d V / d t) per unit wheel torque
    damping = (n * n * params.torque_constant * params.emf_constant / params.resistance
               + params.wheel_damping) / r
    gain = n * params.torque_constant / params.resistance
    a_c = -inv * damping
    b_c = inv * gain
    return a_c, b_c, float(inv[0, 0] / 2), float(inv[0, 1] / 2)


def slowest_pole(params: NominalParameters, calib: Calibration) -> float:
    """The slowest double pole (rad/s) a zeta = 1 design can place on this robot: its
    fastest open-loop mode's alpha over sqrt 2 (the LQR cannot slow a mode down)."""
    a_c = design_model(params, calib)[0]
    t = np.array([[1.0, 1.0], [1.0, -1.0]]) / np.sqrt(2.0)
    return float(max(-(t @ a_c @ t)[i, i] for i in range(2)) / math.sqrt(2.0))


def feasible_pole(params: NominalParameters, calib: Calibration, pole: float) -> float:
    """``pole``, or, for a robot whose motors are faster open loop than ``pole`` allows
    (a small robot on a high gear), the slowest feasible pole rounded up to a whole rad/s,
    with one note on stderr per robot and pole."""
    low = slowest_pole(params, calib)
    if pole >= low:
        return pole
    raised = float(math.ceil(low))
    note_once(f"note: the low-level pole is {raised:g} rad/s, not {pole:g}: this robot's "
              f"motors are faster open loop ({low * math.sqrt(2.0):.1f} rad/s) than a "
              f"critically damped {pole:g} rad/s design allows (low_level_pole in [run])")
    return raised


def design(params: NominalParameters, calib: Calibration, pole: float = 15.0,
           rho: float = 1.0) -> LowLevelDesign:
    """Integral LQR with a double closed-loop pole at ``-pole`` in both modes (zeta = 1)."""
    if not (np.isfinite(pole) and pole > 0):
        raise ValueError(f"pole must be positive, got {pole}")
    a_c, b_c, pa, pb = design_model(params, calib)
    a_aug = np.zeros((4, 4))
    a_aug[:2, :2] = a_c
    a_aug[2:, :2] = np.eye(2)
    b_aug = np.zeros((4, 2))
    b_aug[:2] = b_c
    t = np.array([[1.0, 1.0], [1.0, -1.0]]) / np.sqrt(2.0)
    q_v, q_xi = np.zeros(2), np.zeros(2)
    for i in range(2):
        alpha = -(t @ a_c @ t)[i, i]
        beta = (t @ b_c @ t)[i, i]
        if 2 * pole**2 < alpha**2:
            raise ValueError(
                f"pole {pole} rad/s is slower than the open-loop mode ({alpha:.2f} rad/s) "
                "allows with zeta = 1; choose pole >= alpha / sqrt(2)"
            )
        q_v[i] = rho * (2 * pole**2 - alpha**2) / beta**2
        q_xi[i] = rho * pole**4 / beta**2
    q = np.zeros((4, 4))
    q[:2, :2] = t @ np.diag(q_v) @ t
    q[2:, 2:] = t @ np.diag(q_xi) @ t
    r = rho * np.eye(2)
    import scipy.linalg

    # python-control's lqr as it runs without slycot (a test holds the two equal, bit for
    # bit), without the second that importing python-control (and matplotlib) costs.
    p = scipy.linalg.solve_continuous_are(a_aug, b_aug, q, r)
    k = np.linalg.solve(r, b_aug.T @ p)
    e, _ = np.linalg.eig(a_aug - b_aug @ k)
    return LowLevelDesign(a_c=a_c, b_c=b_c, a_aug=a_aug, b_aug=b_aug, q=q, r=r,
                          k=np.asarray(k), p=np.asarray(p), eigenvalues=np.asarray(e),
                          pole=pole, voltage_limit=params.voltage_limit,
                          paper_A=pa, paper_B=pb)


class IntegralLqr:
    """Discrete integral LQR over ``n`` robots at once.

    ``step(v_meas, v_cmd) -> u`` takes measured and commanded side speeds ``(n, 2)`` in
    (R, L) order and returns side voltages ``(n, 2)``, clipped to the voltage limit.
    :meth:`step_sides` is the same law per component, ``(V_R, V_L, V_R*, V_L*) -> (u_R,
    u_L)``, on arrays of shape (n,) or, with ``ops=ScalarOps``, on the floats of one robot
    (the closed loop's single-robot path; bit for bit the same numbers).
    """

    def __init__(self, design_: LowLevelDesign, period: float, n: int = 1, ops=VectorOps,
                 anti_windup: bool = True):
        self.design = design_
        self.period = float(period)
        self.k_v = design_.k_v.copy()
        self.k_xi = design_.k_xi.copy()
        self.k_xi_inv = np.linalg.inv(self.k_xi)
        self.limit = design_.voltage_limit
        # The integrators are held when they would ask for more than this (without
        # anti-windup, never: to show what the hold prevents).
        self._hold = self.limit if anti_windup else math.inf
        self.ops = ops
        self._kv, self._kx, self._ki = (tuple(m.ravel().tolist())
                                        for m in (self.k_v, self.k_xi, self.k_xi_inv))
        self.xi_r, self.xi_l = ops.zeros(n), ops.zeros(n)

    @property
    def xi(self) -> np.ndarray:
        """The integrator states ``(n, 2)`` in (R, L) order."""
        return np.stack(np.broadcast_arrays(self.xi_r, self.xi_l), axis=-1).reshape(-1, 2)

    def step(self, v_meas: np.ndarray, v_cmd: np.ndarray) -> np.ndarray:
        u_r, u_l = self.step_sides(v_meas[:, 0], v_meas[:, 1], v_cmd[:, 0], v_cmd[:, 1])
        return np.stack([u_r, u_l], axis=-1)

    def step_sides(self, v_r, v_l, c_r, c_l):
        """One period per component: ``u = -K_v v - K_xi xi``, clipped; then
        ``xi += T (v - v*)`` with anti-windup."""
        k00, k01, k10, k11 = self._kv
        x00, x01, x10, x11 = self._kx
        ops, lim = self.ops, self.limit
        fb_r = v_r * k00 + v_l * k01
        fb_l = v_r * k10 + v_l * k11
        xr, xl = self.xi_r, self.xi_l
        u_r = ops.clip(-fb_r - (xr * x00 + xl * x01), lim)
        u_l = ops.clip(-fb_l - (xr * x10 + xl * x11), lim)
        xr = xr + self.period * (v_r - c_r)
        xl = xl + self.period * (v_l - c_l)
        # Anti-windup: if the updated integrators would ask for more than the limit at the
        # present speed, hold them where they reproduce the limit instead.
        n_r = -fb_r - (xr * x00 + xl * x01)
        n_l = -fb_l - (xr * x10 + xl * x11)
        hold = self._hold
        over = (abs(n_r) > hold) | (abs(n_l) > hold)
        if ops.any(over):
            i00, i01, i10, i11 = self._ki
            h_r = ops.clip(n_r, lim) + fb_r
            h_l = ops.clip(n_l, lim) + fb_l
            xr = ops.where(over, -(h_r * i00 + h_l * i01), xr)
            xl = ops.where(over, -(h_r * i10 + h_l * i11), xl)
        self.xi_r, self.xi_l = xr, xl
        return u_r, u_l
