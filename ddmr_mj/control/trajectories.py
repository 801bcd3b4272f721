"""Guidance: desired trajectories (x_d, y_d, theta_d, v_d, omega_d) as functions of time.

Every trajectory implements :class:`Trajectory`: a ``name``, a ``duration`` (one lap) and
``sample(t) -> Reference``. The five quantities are consistent by construction: theta_d is
the direction of travel, omega_d = d(theta_d)/dt, and v_d = ds/dt along the path, so
integrating (v_d, omega_d) through eq. (14) reproduces the path (tests check it).

Built in:

* ``square``: 1 m side, 0.14 m/s top speed (the paper's Figs. 9-11); raised-cosine speed
  ramps of 2 s (peak acceleration 0.11 m/s^2), a stop and a 90 deg turn in place at each
  corner (raised-cosine yaw-rate profile, 4 s, peak 0.79 rad/s).
* ``eight``: a 6 m figure-eight (2.25 m x 0.83 m) whose heading is a cosine of arclength,
  driven at 0.14 m/s; minimum turning radius 0.40 m, smooth curvature.
* ``flower``: the four-petal curve ``r = R0 + a cos(4u)``, R0 = 0.5 m, a = 0.12 m, driven at
  0.10 m/s; minimum turning radius 0.094 m, 4.2 times the eight's peak curvature.
* ``waypoints``: a natural cubic spline through a user CSV (header ``x,y``), at ``speed``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from ddmr_mj.control.waypoints import WAYPOINT_MIN_GAP_M, WaypointError, read_waypoints

SQUARE_SPEED = 0.14
RAMP_TIME = 2.0


@dataclasses.dataclass(frozen=True)
class Reference:
    """A sampled reference; every field has the shape of ``t``."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    v: np.ndarray
    omega: np.ndarray

    @property
    def pose(self) -> np.ndarray:
        return np.stack([self.x, self.y, self.theta], axis=-1)


@runtime_checkable
class Trajectory(Protocol):
    """What the controller needs from a trajectory (pass your own object with these)."""

    name: str
    duration: float

    def sample(self, t: np.ndarray) -> Reference: ...


def _ramp(tau, t_ramp, vmax):
    """Raised-cosine ramp from 0 to vmax over t_ramp: (speed, distance) at tau."""
    tau = np.clip(tau, 0.0, t_ramp)
    speed = 0.5 * vmax * (1.0 - np.cos(np.pi * tau / t_ramp))
    dist = 0.5 * vmax * (tau - t_ramp / np.pi * np.sin(np.pi * tau / t_ramp))
    return speed, dist


@dataclasses.dataclass(frozen=True)
class SpeedProfile:
    """Arclength s(t): raised-cosine ramp up, cruise at ``vmax``, ramp down, stop."""

    length: float
    vmax: float
    t_ramp: float = RAMP_TIME

    def __post_init__(self) -> None:
        if not (self.vmax > 0 and math.isfinite(self.vmax)):
            raise ValueError(f"speed must be positive and finite, got {self.vmax}")
        if self.length < self.vmax * self.t_ramp:
            raise ValueError(
                f"path of {self.length:.3f} m is too short for a {self.t_ramp} s ramp at "
                f"{self.vmax} m/s"
            )

    @property
    def cruise_time(self) -> float:
        return (self.length - self.vmax * self.t_ramp) / self.vmax

    @property
    def duration(self) -> float:
        return 2.0 * self.t_ramp + self.cruise_time

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        tr, tc = self.t_ramp, self.cruise_time
        v_up, s_up = _ramp(t, tr, self.vmax)
        v_dn, s_dn = _ramp(self.duration - t, tr, self.vmax)
        ramp_len = 0.5 * self.vmax * tr
        s = np.where(
            t < tr, s_up,
            np.where(t < tr + tc, ramp_len + self.vmax * (t - tr), self.length - s_dn),
        )
        v = np.where(t < tr, v_up, np.where(t < tr + tc, self.vmax, v_dn))
        s = np.where(t >= self.duration, self.length, np.where(t <= 0, 0.0, s))
        v = np.where((t >= self.duration) | (t <= 0), 0.0, v)
        return s, v


CurveFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


class PathTrajectory:
    """A planar curve ``p(u)``, u in [0, u_end], driven along its arclength.

    ``curve(u)`` returns ``(p, dp, ddp)``, each ``(len(u), 2)``: the point and its first two
    derivatives in u. ``dp`` must not vanish. The curve is tabulated on a dense grid to
    invert arclength; theta_d and omega_d = kappa v_d come from the analytic derivatives.

    ``laps > 1`` drives a closed curve (same point and tangent at both ends) that many times
    in one speed profile: one ramp up, ``laps`` laps, one ramp down. The heading keeps
    counting across laps (the flower winds by 2 pi per lap, the eight by 0).
    """

    def __init__(self, name: str, curve: CurveFn, u_end: float, speed: float,
                 t_ramp: float = RAMP_TIME, n_table: int = 40001, laps: int = 1):
        self.name = name
        self._curve = curve
        self.laps = _check_laps(laps)
        u = np.linspace(0.0, u_end, n_table)
        p, dp, _ = curve(u)
        speed_u = np.hypot(dp[:, 0], dp[:, 1])
        if np.min(speed_u) <= 1e-9 * np.max(speed_u):
            raise ValueError(f"{name}: the curve has a cusp (zero tangent)")
        s = np.concatenate([[0.0], np.cumsum(0.5 * (speed_u[1:] + speed_u[:-1]) * np.diff(u))])
        self._u, self._s = u, s
        self._theta_table = np.unwrap(np.arctan2(dp[:, 1], dp[:, 0]))
        self.lap_length = float(s[-1])
        self._winding = float(self._theta_table[-1] - self._theta_table[0])  # per lap
        if self.laps > 1:
            gap = float(np.hypot(*(p[-1] - p[0])))
            twist = abs(self._winding - 2 * np.pi * round(self._winding / (2 * np.pi)))
            if gap > 1e-6 * self.lap_length or twist > 1e-6:
                raise ValueError(f"{name}: laps > 1 needs a closed curve; its ends are "
                                 f"{gap:.3g} m and {twist:.3g} rad apart")
        self.profile = SpeedProfile(self.laps * self.lap_length, speed, t_ramp)
        self.duration = self.profile.duration
        self.length = self.profile.length
        self.speed = speed

    def sample(self, t) -> Reference:
        t = np.asarray(t, dtype=float)
        s, v = self.profile(t)
        lap = np.clip(np.floor(s / self.lap_length), 0, self.laps - 1)
        u = np.interp(s - lap * self.lap_length, self._s, self._u)
        p, dp, ddp = self._curve(np.atleast_1d(u).ravel())
        p, dp, ddp = (a.reshape(np.shape(u) + (2,)) for a in (p, dp, ddp))
        theta_exact = np.arctan2(dp[..., 1], dp[..., 0])
        theta_near = np.interp(u, self._u, self._theta_table) + lap * self._winding
        theta = theta_exact + 2.0 * np.pi * np.round((theta_near - theta_exact) / (2 * np.pi))
        n2 = dp[..., 0] ** 2 + dp[..., 1] ** 2
        kappa = (dp[..., 0] * ddp[..., 1] - dp[..., 1] * ddp[..., 0]) / n2**1.5
        return Reference(t, p[..., 0], p[..., 1], theta, v, kappa * v)


def _check_laps(laps) -> int:
    if isinstance(laps, bool) or not isinstance(laps, (int, np.integer)) or laps < 1:
        raise ValueError(f"laps must be a whole number >= 1, got {laps!r}")
    return int(laps)


def eight(length: float = 6.0, speed: float = SQUARE_SPEED, laps: int = 1) -> PathTrajectory:
    """A figure-eight whose heading is a cosine of arclength, ``laps`` laps.

    ``theta(s) = theta_a cos(2 pi s / S) - pi/2``: with ``theta_a`` the first zero of the
    Bessel function J0 (2.4048 rad) the curve closes on itself after one period, and
    curvature ``kappa(s) = -theta_a (2 pi / S) sin(2 pi s / S)`` varies smoothly, so a
    constant speed needs a smooth yaw rate. With S = 6 m: 2.25 m x 0.83 m, crossing at the
    origin, minimum turning radius S / (2 pi theta_a) = 0.40 m.
    """
    from scipy.integrate import cumulative_simpson
    from scipy.special import jn_zeros

    theta_a = float(jn_zeros(0, 1)[0])
    k = 2.0 * np.pi / length
    grid = np.linspace(0.0, length, 60001)
    th = theta_a * np.cos(k * grid) - np.pi / 2
    px = cumulative_simpson(np.cos(th), x=grid, initial=0.0)
    py = cumulative_simpson(np.sin(th), x=grid, initial=0.0)

    def curve(u):
        heading = theta_a * np.cos(k * u) - np.pi / 2
        kappa = -theta_a * k * np.sin(k * u)
        c, s = np.cos(heading), np.sin(heading)
        p = np.stack([np.interp(u, grid, px), np.interp(u, grid, py)], -1)
        return p, np.stack([c, s], -1), np.stack([-kappa * s, kappa * c], -1)

    return PathTrajectory("eight", curve, length, speed, laps=laps)


def flower(r0: float = 0.5, amplitude: float = 0.12, petals: int = 4,
           speed: float = 0.10, laps: int = 1) -> PathTrajectory:
    """The petal curve ``r = r0 + a cos(k u)`` in polar form, ``laps`` laps."""
    k = petals

    def curve(u):
        r = r0 + amplitude * np.cos(k * u)
        dr = -amplitude * k * np.sin(k * u)
        ddr = -amplitude * k * k * np.cos(k * u)
        c, s = np.cos(u), np.sin(u)
        p = np.stack([r * c, r * s], -1)
        dp = np.stack([dr * c - r * s, dr * s + r * c], -1)
        ddp = np.stack([ddr * c - 2 * dr * s - r * c, ddr * s + 2 * dr * c - r * s], -1)
        return p, dp, ddp

    return PathTrajectory("flower", curve, 2 * np.pi, speed, laps=laps)


class SquareTrajectory:
    """Square of side ``side`` (m) starting at the origin heading +x, counter-clockwise
    (``clockwise``: its mirror image in the x axis, turning right at every corner).

    Each side: raised-cosine ramp up, cruise at ``speed``, ramp down to rest; then a 90 deg
    turn in place (v_d = 0) with a raised-cosine yaw-rate profile of ``turn_time`` s.
    ``laps`` repeats the square, the heading counting on by 2 pi per lap.
    """

    name = "square"

    def __init__(self, side: float = 1.0, speed: float = SQUARE_SPEED,
                 t_ramp: float = RAMP_TIME, turn_time: float = 4.0, laps: int = 1,
                 clockwise: bool = False):
        self.side, self.speed, self.turn_time = side, speed, turn_time
        self.clockwise = bool(clockwise)
        self.laps = _check_laps(laps)
        self.profile = SpeedProfile(side, speed, t_ramp)
        self.leg_time = self.profile.duration
        self.omega_max = (np.pi / 2) * 2.0 / turn_time
        self.duration = 4 * self.laps * (self.leg_time + turn_time)

    def sample(self, t) -> Reference:
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        period = self.leg_time + self.turn_time
        n_leg = np.minimum((t // period).astype(int), 4 * self.laps - 1)
        tau = t - n_leg * period
        leg = n_leg % 4
        corners = np.array([[0.0, 0.0], [self.side, 0.0], [self.side, self.side],
                            [0.0, self.side], [0.0, 0.0]])
        heading0 = n_leg * (np.pi / 2)
        moving = tau < self.leg_time
        s, v = self.profile(np.minimum(tau, self.leg_time))
        tt = np.clip(tau - self.leg_time, 0.0, self.turn_time)
        w = 0.5 * self.omega_max * (1.0 - np.cos(2 * np.pi * tt / self.turn_time))
        dth = 0.5 * self.omega_max * (tt - self.turn_time / (2 * np.pi)
                                      * np.sin(2 * np.pi * tt / self.turn_time))
        start = corners[leg]
        x = start[..., 0] + s * np.cos(heading0)
        y = start[..., 1] + s * np.sin(heading0)
        theta = heading0 + np.where(moving, 0.0, dth)
        v = np.where(moving, v, 0.0)
        omega = np.where(moving, 0.0, w)
        at_end = t >= self.duration
        omega = np.where(at_end, 0.0, omega)
        if self.clockwise:
            return Reference(t, x, -y, -theta, v, -omega)
        return Reference(t, x, y, theta, v, omega)


def waypoints(points_or_path, speed: float = 0.1, closed: bool = False,
              laps: int = 1) -> PathTrajectory:
    """A cubic spline through the points, parameterised by chord length.

    Open paths use a natural spline. A closed loop (``closed=True``, or a last point equal
    to the first) uses a periodic spline, so the path closes with a continuous tangent and
    curvature, and may be driven ``laps`` times. Any problem is a :class:`WaypointError`.
    """
    from scipy.interpolate import CubicSpline

    pts = (read_waypoints(points_or_path) if isinstance(points_or_path, (str, Path))
           else np.asarray(points_or_path, dtype=float))
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3:
        raise WaypointError(f"waypoints must be at least 3 (x, y) points, got shape "
                            f"{pts.shape}")
    if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed > 0):
        raise WaypointError(f"speed must be a positive number, got {speed!r}")
    looped = bool(np.all(pts[-1] == pts[0]))
    if closed and not looped:
        pts = np.vstack([pts, pts[:1]])
    closed = closed or looped
    if laps != 1 and not closed:
        raise WaypointError("laps > 1 needs a closed path: repeat the first point at the "
                            "end, or pass --closed")
    gaps = np.hypot(*np.diff(pts, axis=0).T)
    k = int(np.argmin(gaps))
    if gaps[k] < WAYPOINT_MIN_GAP_M:
        raise WaypointError(f"waypoints {k + 1} and {k + 2} are {gaps[k]:.3g} m apart; "
                            f"consecutive points must be at least {WAYPOINT_MIN_GAP_M} m apart")
    chord = np.concatenate([[0.0], np.cumsum(gaps)])
    spline = CubicSpline(chord, pts, bc_type="periodic" if closed else "natural")
    d1, d2 = spline.derivative(1), spline.derivative(2)

    def curve(u):
        return spline(u), d1(u), d2(u)

    try:
        return PathTrajectory("waypoints", curve, float(chord[-1]), speed, laps=laps)
    except ValueError as exc:
        raise WaypointError(str(exc)) from None


def square(laps: int = 1, speed: float = SQUARE_SPEED) -> SquareTrajectory:
    return SquareTrajectory(laps=laps, speed=speed)


BUILTIN: dict[str, Callable[..., Trajectory]] = {
    "square": square,
    "eight": eight,
    "flower": flower,
}


def builtin(name: str, laps: int = 1, speed: float | None = None) -> Trajectory:
    """The built-in scenario ``name``, ``laps`` laps, cruising at ``speed`` (m/s; None: its
    own, for the HBE-RoboCar: a slower robot drives the same path slower)."""
    return BUILTIN[name](laps=laps, **({} if speed is None else {"speed": float(speed)}))


def scenario_list(text: str, option: str = "--scenarios") -> list[str]:
    """Built-in scenario names from a comma-separated option; ValueError naming the
    unknown ones (the study scripts turn it into one line and exit 2)."""
    names = [s for s in text.split(",") if s]
    bad = [s for s in names if s not in BUILTIN]
    if bad or not names:
        raise ValueError(f"{option}: unknown {', '.join(bad) or '(none)'}; choose from "
                         f"{', '.join(BUILTIN)}")
    return names


def sample_schedule(traj: Trajectory, ts: float, n: int) -> tuple[Reference, np.ndarray]:
    """Reference at the control instants t_j = j Ts, j = 0..n, and the feedforward inputs.

    Returns the reference at ``t_j`` (n+1 samples) and ``u_d`` of shape ``(n, 2)``: the
    (v_d, omega_d) applied over ``[t_j, t_j+1]``, taken at the interval's midpoint so that
    eq. (14) advances the reference to second order in Ts.
    """
    t = np.arange(n + 1) * ts
    ref = traj.sample(t)
    mid = traj.sample(t[:-1] + 0.5 * ts)
    return ref, np.stack([mid.v, mid.omega], axis=-1)


def max_wheel_speed_needed(ref: Reference, half_track_eff: float) -> tuple[float, float]:
    """Largest |V_R| or |V_L| the reference asks for (m/s), and when."""
    need = np.abs(ref.v) + half_track_eff * np.abs(ref.omega)
    k = int(np.argmax(need))
    return float(need[k]), float(ref.t[k])
