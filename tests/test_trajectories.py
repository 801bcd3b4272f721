"""Guidance: consistency of (x, y, theta, v, omega), the square, waypoint files."""

import numpy as np
import pytest

from ddmr_mj.control.trajectories import (
    BUILTIN,
    Trajectory,
    WaypointError,
    builtin,
    sample_schedule,
    waypoints,
)
from ddmr_mj.core.kinematics import guidance_step, wrap_angle

ALL = ["square", "eight", "flower"]


def _make(name, tmp_path=None):
    if name == "waypoints":
        return waypoints(np.array([[0, 0], [1, 0.3], [1.5, 1.2], [0.6, 1.6], [0.0, 1.0]]), 0.1)
    if name.endswith("x3"):
        return BUILTIN[name[:-2]](laps=3)
    return BUILTIN[name]()


@pytest.mark.parametrize("name", [*ALL, "waypoints", "eightx3", "flowerx3", "squarex3"])
def test_integrating_eq14_reproduces_the_path(name):
    traj = _make(name)
    assert isinstance(traj, Trajectory)
    ts = 0.02
    n = round(traj.duration / ts)
    ref, u_d = sample_schedule(traj, ts, n)
    pose = ref.pose[0].copy()
    worst_step = worst = 0.0
    for j in range(n):
        one = guidance_step(ref.pose[j], u_d[j], ts, 0.0)
        worst_step = max(worst_step, np.hypot(*(one[:2] - ref.pose[j + 1, :2])))
        pose = guidance_step(pose, u_d[j], ts, 0.0)
        worst = max(worst, np.hypot(*(pose[:2] - ref.pose[j + 1, :2])))
    # Eq. (14) from the previous heading with midpoint inputs: one-step error
    # v Ts * (omega Ts / 2) <= 0.14 * 0.02 * 0.8 * 0.01 = 2.2e-5 m; over a lap the drift of
    # this first-order scheme stays below 3 cm. The heading is the midpoint rule applied to
    # omega: error (duration Ts^2 / 24) max|d2 omega/dt2|, about 1e-6 rad here (the natural
    # spline's curvature has kinks at its knots, so allow 1e-5).
    assert worst_step < 2.5e-5
    assert worst < 0.03
    assert abs(wrap_angle(pose[2] - ref.theta[-1])) < 1e-5


@pytest.mark.parametrize("name", [*ALL, "waypoints"])
def test_numerical_derivatives_agree(name):
    traj = _make(name)
    t = np.linspace(0.0, traj.duration, 200_001)
    r = traj.sample(t)
    dt = t[1] - t[0]
    vx, vy = np.gradient(r.x, dt), np.gradient(r.y, dt)
    np.testing.assert_allclose(np.hypot(vx, vy)[1:-1], r.v[1:-1], atol=2e-5)
    moving = r.v > 0.02
    heading = np.arctan2(vy, vx)
    assert np.max(np.abs(wrap_angle(heading - r.theta))[moving][1:-1]) < 1e-3
    np.testing.assert_allclose(np.gradient(np.unwrap(r.theta), dt)[1:-1], r.omega[1:-1],
                               atol=2e-3)


def test_square_is_the_papers():
    sq = BUILTIN["square"]()
    r = sq.sample(np.linspace(0, sq.duration, 100_001))
    assert r.v.max() == pytest.approx(0.14, abs=1e-9)
    corners = [(0, 0), (1, 0), (1, 1), (0, 1)]
    for cx, cy in corners:
        assert np.min(np.hypot(r.x - cx, r.y - cy)) < 1e-9
    turning = r.omega > 1e-6
    assert np.all(r.v[turning] == 0.0)  # turns in place
    assert r.theta[-1] == pytest.approx(2 * np.pi)


def test_the_clockwise_square_is_the_mirror_image_and_turns_at_its_own_rate():
    """Survivor S22 (eleventh set): the clockwise square's yaw rate left counter-clockwise.
    UMBmark's clockwise square is the counter-clockwise one mirrored in x: y, the heading
    and the yaw rate change sign, and its yaw rate is its heading's derivative."""
    from ddmr_mj.control.trajectories import SquareTrajectory

    ccw, cw = SquareTrajectory(side=4.0), SquareTrajectory(side=4.0, clockwise=True)
    t = np.linspace(0, cw.duration, 40_001)
    a, b = ccw.sample(t), cw.sample(t)
    np.testing.assert_array_equal(b.x, a.x)
    np.testing.assert_array_equal(b.y, -a.y)
    np.testing.assert_array_equal(b.theta, -a.theta)
    np.testing.assert_array_equal(b.v, a.v)
    np.testing.assert_array_equal(b.omega, -a.omega)
    assert b.omega.min() < -0.1 and b.theta[-1] == pytest.approx(-2 * np.pi)
    dt = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(b.theta, dt)[1:-1], b.omega[1:-1], atol=2e-3)


def test_flower_is_more_demanding_than_the_eight():
    def peak_curvature(t):
        r = t.sample(np.linspace(0, t.duration, 50_001))
        m = r.v > 0.5 * r.v.max()
        return np.max(np.abs(r.omega[m] / r.v[m]))

    assert peak_curvature(BUILTIN["flower"]()) > 2 * peak_curvature(BUILTIN["eight"]())


def _csv(tmp_path, text):
    p = tmp_path / "w.csv"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, words", [
    ("a,b\n0,0\n1,0\n1,1\n", "header must name columns x and y"),
    ("x,y\n0,0\n1,nan\n1,1\n", "NaN"),
    ("x,y\n0,0\n1,0\n", "at least 3 points"),
    ("x,y\n0,0\n1,0\n0,0\n", "at least 3 distinct points"),
    ("x,y\n0,0\n1,0\n1,0\n2,1\n", "repeats line 3"),
    ("x,y\n0,0\n1,zero\n1,1\n", "non-numeric"),
    ("x,y\n0,0\n1\n1,1\n", "missing a column"),
    ("", "empty"),
])
def test_bad_waypoint_files(tmp_path, text, words):
    with pytest.raises(WaypointError, match=words):
        waypoints(_csv(tmp_path, text))


def test_missing_waypoint_file(tmp_path):
    with pytest.raises(WaypointError, match="does not exist"):
        waypoints(tmp_path / "nope.csv")


def test_good_waypoint_file(tmp_path):
    traj = waypoints(_csv(tmp_path, "x,y\n0,0\n1,0.5\n2,0\n3,0.5\n"), speed=0.12)
    r = traj.sample(np.linspace(0, traj.duration, 1001))
    assert r.v.max() == pytest.approx(0.12)
    assert (r.x[-1], r.y[-1]) == pytest.approx((3.0, 0.5), abs=1e-6)


@pytest.mark.parametrize("name", ALL)
def test_laps_repeat_the_closed_path(name):
    one, three = BUILTIN[name](), BUILTIN[name](laps=3)
    ts = 0.02
    ref = three.sample(np.arange(round(three.duration / ts) + 1) * ts)
    # Continuous across the lap boundaries: no step longer than the top speed allows.
    step = np.hypot(np.diff(ref.x), np.diff(ref.y))
    assert np.max(step) <= 1.001 * np.max(ref.v) * ts
    # It ends where it started, heading on by a whole number of turns per lap.
    assert np.hypot(ref.x[-1] - ref.x[0], ref.y[-1] - ref.y[0]) < 1e-6
    winds = one.sample(np.array([one.duration])).theta[0] - one.sample(np.zeros(1)).theta[0]
    assert abs(ref.theta[-1] - ref.theta[0] - 3 * winds) < 1e-6
    # Before the first ramp down, the first lap is the one-lap reference.
    t = np.arange(0.0, one.duration - 2.5, 0.5)
    a, b = one.sample(t), three.sample(t)
    for field in ("x", "y", "theta", "v", "omega"):
        np.testing.assert_allclose(getattr(b, field), getattr(a, field), atol=1e-9)


@pytest.mark.parametrize("laps", [0, -1, 1.5, True, "2"])
def test_bad_laps_are_rejected(laps):
    with pytest.raises(ValueError, match="laps"):
        BUILTIN["eight"](laps=laps)


def test_laps_need_a_closed_curve():
    from ddmr_mj.control.trajectories import PathTrajectory

    open_curve = _make("waypoints")
    with pytest.raises(ValueError, match="closed curve"):
        PathTrajectory("open", open_curve._curve, open_curve._u[-1], 0.1, laps=2)


@pytest.mark.parametrize("name", ["eight", "flower"])
def test_a_paths_reference_heading_is_continuous_and_the_integral_of_its_yaw_rate(name):
    """The eight's tangent turns past -x (its heading runs between 0.83 and -3.98 rad)
    and the flower's winds a full turn (between 1.57 and 7.85): the reference heading never
    jumps (largest step 0.007 and 0.021 rad at 20 ms; bound 0.1, a 2 pi jump is 6.3) and
    its change since the start is the integral of omega_d (trapezoid at 1 ms: measured
    4.9e-9 and 4.1e-7 rad; bound 1e-5)."""
    from ddmr_mj.control.trajectories import BUILTIN

    traj = BUILTIN[name]()
    r = traj.sample(np.arange(0.0, traj.duration, 0.02))
    assert np.abs(np.diff(r.theta)).max() < 0.1
    assert np.ptp(r.theta) > np.pi  # the case matters: the heading leaves (-pi, pi]
    fine = traj.sample(np.arange(0.0, traj.duration, 0.001))
    turned = np.concatenate([[0.0], np.cumsum(0.5 * (fine.omega[1:] + fine.omega[:-1])
                                              * 0.001)])
    np.testing.assert_allclose(fine.theta - fine.theta[0], turned, rtol=0, atol=1e-5)


def test_the_fastest_wheel_speed_a_reference_asks_is_either_sides():
    """Survivor W02 (fourteenth set): the check of what 12 V can deliver took the right
    wheel's speed alone, v + L omega, so a right turn (omega < 0) asked the left wheel
    for more than it checked. The fastest wheel is the larger of |v + L w| and
    |v - L w|, and its time is the sample's."""
    from ddmr_mj.control.trajectories import Reference, max_wheel_speed_needed

    t = np.array([0.0, 1.0, 2.0])
    ref = Reference(t, np.zeros(3), np.zeros(3), np.zeros(3), np.array([0.1, 0.1, 0.05]),
                    np.array([0.5, -2.0, 0.0]))
    half = 0.08
    need, when = max_wheel_speed_needed(ref, half)
    assert need == pytest.approx(0.1 + half * 2.0, rel=1e-12) and when == 1.0
    assert abs(0.1 + half * -2.0) < need  # the right wheel's own is far less


@pytest.mark.parametrize("name", sorted(BUILTIN))
@pytest.mark.parametrize("speed", [0.07, 0.2])
def test_every_built_in_scenario_cruises_at_the_speed_asked(name, speed):
    """``--speed V`` (``builtin(name, speed=V)``) sets the top speed of the reference to V
    on every built-in path, and a slower one takes longer than the faster one does."""
    traj = builtin(name, speed=speed)
    ref = traj.sample(np.linspace(0.0, traj.duration, 20001))
    assert np.max(np.abs(ref.v)) == pytest.approx(speed, rel=1e-9)
    own = builtin(name)
    own_top = np.max(np.abs(own.sample(np.linspace(0.0, own.duration, 2001)).v))
    assert (traj.duration > own.duration) == (speed < own_top)
