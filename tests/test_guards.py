"""Behaviours users rely on that a hand-written bug once slipped past (docs/mutation.md,
"Hand-written bugs"), each stated as the physics or the contract, and the class of bug
behind each:

* a filter's state is its state: the same (x, P) and the same reading give the same
  step, whatever came before (a filter that skips or caches a repeated reading fails);
* every angle residual across +-pi: each filter is equivariant under a rotation of the
  world, and each metric of a heading is the same a full turn away;
* every random draw independent of every other, over 1000 seeds, with its sampling bound;
* every period and rate the loop uses is the config's;
* a study's statistics are a recomputation from the robots they summarise, with
  diverged robots present, batched and one robot at a time;
* the start pose of an asymmetric robot rests its wheels on the floor;
* the realistic gyro's error model, term by term;
* waypoint columns found by their header, whatever the order, extra columns or case.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ddmr_mj.control.controllers import HIGH_LEVEL, LOW_LEVEL
from ddmr_mj.control.trajectories import eight
from ddmr_mj.control.waypoints import WaypointError, read_waypoints
from ddmr_mj.core.kinematics import wrap_angle
from ddmr_mj.core.numbers import ScalarOps, VectorOps
from ddmr_mj.core.trace import Trace
from ddmr_mj.estimation import ESTIMATORS, PaperEKF
from ddmr_mj.model.disturbance import DisturbanceConfig
from ddmr_mj.model.perturbation import (
    MAX_WHEELS,
    PerturbationFactors,
    PerturbationRanges,
    SeedStreams,
    perturb,
)
from ddmr_mj.model.robot import CHASSIS, RobotIndex
from ddmr_mj.sensing.sensors import ImuNoise, SensorConfig
from ddmr_mj.sim.plant import SinglePlant, initial_qpos
from ddmr_mj.sim.robots import Streams
from ddmr_mj.sim.setup import prepare
from ddmr_mj.sim.simulation import RunConfig, closed_loop
from ddmr_mj.study import metrics

#: The registered filters whose whole state is ``x`` and ``p`` (the paper's keeps its gyro
#: integral beside them); filterpy's wrappers keep theirs inside filterpy.
FILTERS = ("ekf", "ukf", "ekf-paper", "odometry", "ekf-scale-state",
           "ekf-without-accelerometer")


@pytest.fixture(scope="module")
def nav():
    return prepare(eight(), RunConfig(duration=1.0)).nav


def _circle(nav, steps: int, v: float = 0.2, w: float = 0.5):
    """A stream of exactly repeated readings: a circle at v, w with the IMU reading the
    same every period (one gyro value, one lateral force, the same encoder increments)."""
    ts, half = nav.ts, nav.half_track
    dr, dl = (v + w * half) * ts, (v - w * half) * ts
    return [(dr, dl, w + 1e-3, v * w)] * steps


def _state(f):
    s = {"x": f.x.copy(), "p": f.p.copy()}
    if isinstance(f, PaperEKF):
        s.update(gyro_sum=f.gyro_sum.copy(), k=f.k, theta0=f.theta0.copy())
    return s


def _build(name, nav, pose0, batched):
    ops = VectorOps if batched else ScalarOps
    return ESTIMATORS[name].build(batched)(nav, np.atleast_2d(pose0), ops)


def _step(f, reading, batched, n=1):
    dr, dl, g, a = reading
    if batched:
        dr, dl, g, a = (np.full(n, v) for v in (dr, dl, g, a))
    pose, p = f.step(dr, dl, g, a, np.zeros((n, 3)))
    return np.array(pose, copy=True), np.array(p, copy=True)


@pytest.mark.parametrize("batched", [False, True], ids=["single", "batch"])
@pytest.mark.parametrize("name", FILTERS)
def test_a_filters_step_depends_on_its_state_and_reading_only(name, batched, nav):
    """Bug: the update skipped when the gyro and accelerometer read exactly what they read
    the period before. A filter's (x, P) is all it carries: a fresh filter given the state
    of one that has run, and the same reading, computes the same step bit for bit, on a
    stream whose every reading repeats the last (a robot on a circle)."""
    stream = _circle(nav, 12)
    ran = _build(name, nav, [0.1, -0.2, 0.3], batched)
    for k, reading in enumerate(stream):
        before = _state(ran)
        pose, p = _step(ran, reading, batched)
        fresh = _build(name, nav, [0.1, -0.2, 0.3], batched)
        for attr, value in before.items():
            setattr(fresh, attr, value)
        fresh_pose, fresh_p = _step(fresh, reading, batched)
        np.testing.assert_array_equal(pose, fresh_pose, err_msg=f"step {k}")
        np.testing.assert_array_equal(p, fresh_p, err_msg=f"step {k}")
        if hasattr(ran, "nis"):
            np.testing.assert_array_equal(np.asarray(ran.nis), np.asarray(fresh.nis))
            assert np.isfinite(np.asarray(ran.nis, dtype=float).ravel()[0])  # gyro updated


@pytest.mark.parametrize("name", ["ekf", "ukf", "ekf-paper", "odometry", "ekf-scale-state"])
def test_every_update_of_a_filter_takes_information_from_the_repeated_reading(name, nav):
    """The same bug seen from the covariance: with the update on, each period's P is below
    dead reckoning's prediction from the same state (trace strictly smaller), on readings
    that repeat exactly; odometry, which has no update, is its own prediction."""
    f = _build(name, nav, [0.0, 0.0, 0.0], True)
    for reading in _circle(nav, 10):
        odo = _build("odometry", nav, [0.0, 0.0, 0.0], True)
        if isinstance(f, PaperEKF):  # its state is the pose alone
            odo.x[:, :3], odo.p[:, :3, :3] = f.x, f.p
            odo.p[:, 3:, :] = odo.p[:, :, 3:] = 0.0
        else:
            odo.x, odo.p = f.x.copy(), f.p.copy()
        _, p_prior = _step(odo, reading, True)
        _, p_post = _step(f, reading, True)
        if name == "odometry":
            np.testing.assert_array_equal(p_post, p_prior)
        else:
            assert np.trace(p_post[0]) < np.trace(p_prior[0]) * (1 - 1e-6)


def _rotated(pose, alpha):
    c, s = math.cos(alpha), math.sin(alpha)
    return np.array([c * pose[0] - s * pose[1], s * pose[0] + c * pose[1],
                     wrap_angle(pose[2] + alpha)])


@pytest.mark.parametrize("batched", [False, True], ids=["single", "batch"])
@pytest.mark.parametrize("name", [*FILTERS, "ukf-scale-state"])
def test_every_filter_is_the_same_in_a_rotated_world_across_plus_minus_pi(name, batched, nav):
    """Bug: an angle residual not wrapped (the UKF's sigma-point residual or its mean, a
    cross-covariance, the paper's heading innovation, the state's heading). The readings
    are in the body frame, so a world turned by alpha turns every estimate by alpha and
    nothing else. One robot starts at heading 0, the other at pi - 0.05, and the circle
    carries it across +pi; the estimates agree to rounding, headings stay in (-pi, pi]."""
    if batched and ESTIMATORS[name].batched is None:
        pytest.skip("no batched implementation")
    alpha = math.pi - 0.05
    start = np.array([0.3, -0.4, 0.0])
    a = _build(name, nav, start, batched)
    b = _build(name, nav, _rotated(start, alpha), batched)
    rot = np.eye(3)
    rot[:2, :2] = [[math.cos(alpha), -math.sin(alpha)], [math.sin(alpha), math.cos(alpha)]]
    crossed = False
    for k, reading in enumerate(_circle(nav, 20)):
        pa, ca = _step(a, reading, batched)
        pb, cb = _step(b, reading, batched)
        crossed |= bool(pb[0, 2] < 0)
        assert -math.pi < pb[0, 2] <= math.pi and -math.pi < pa[0, 2] <= math.pi
        np.testing.assert_allclose(pb[0, :2], _rotated(pa[0], alpha)[:2], rtol=0,
                                   atol=1e-12, err_msg=f"step {k}")
        assert abs(wrap_angle(pb[0, 2] - _rotated(pa[0], alpha)[2])) < 1e-12, k
        np.testing.assert_allclose(cb[0], rot @ ca[0] @ rot.T, rtol=1e-9,
                                   atol=1e-9 * np.abs(ca[0]).max(), err_msg=f"step {k}")
    assert crossed  # the rotated robot's heading went past +pi


def _trace_of(est, true, p):
    n = len(est)
    tr = Trace.empty(1, n - 1, 1, 0.02, 0.02, np.zeros((n, 3)),
                     {"true_pose": (3,), "est_pose": (3,), "p_pose": (3, 3), "voltage": (4,)},
                     None)
    tr.est_pose[0], tr.true_pose[0], tr.p_pose[0] = est, true, p
    return tr


def test_every_heading_metric_is_the_same_a_full_turn_away():
    """Bug: the heading NEES component (or the pose NEES, or the tracking heading error)
    not wrapped. Estimates and truths straddle +-pi: pi - 0.01 against -pi + 0.01 is an
    error of 0.02 rad, not 2 pi - 0.02; the same numbers with every heading a turn away,
    or at 0.01 and -0.01, give the same NEES, components and heading errors."""
    p = np.broadcast_to(np.diag([1e-4, 4e-4, 1e-4]), (3, 3, 3)).copy()
    est = np.array([[0.0, 0.0, 0.0], [0.01, -0.02, math.pi - 0.01], [0.0, 0.0, -math.pi + 0.005]])
    true = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -math.pi + 0.01], [0.0, 0.0, math.pi - 0.005]])
    near = _trace_of(est, true, p)
    moved = est.copy()
    moved[:, 2] = wrap_angle(moved[:, 2] + math.pi)
    moved_true = true.copy()
    moved_true[:, 2] = wrap_angle(true[:, 2] + math.pi)
    far = _trace_of(moved, moved_true, p)  # the same errors, about heading 0
    expected_head = np.array([(-0.02) ** 2 / 1e-4, 0.01 ** 2 / 1e-4])
    pos, head = metrics.nees_components(near)
    np.testing.assert_allclose(head[0], expected_head, rtol=1e-9)
    np.testing.assert_allclose(pos[0], [0.01**2 / 1e-4 + 0.02**2 / 4e-4, 0.0], rtol=1e-9,
                               atol=1e-12)
    np.testing.assert_allclose(metrics.nees(near)[0], pos[0] + head[0], rtol=1e-9)
    np.testing.assert_allclose(metrics.nees(far), metrics.nees(near), rtol=1e-9)
    np.testing.assert_allclose(metrics.nees_components(far)[1], head, rtol=1e-9)
    # The tracking heading error: true minus reference, wrapped.
    near.ref_pose[:] = est
    rms = metrics.tracking_metrics(near)["rms_heading_error_rad"][0]
    assert rms == pytest.approx(math.sqrt((0.02**2 + 0.01**2) / 3), rel=1e-9)


def test_the_high_level_heading_error_is_wrapped_across_plus_minus_pi(nav):
    """The controller's heading residual: a reference at pi - 0.01 and a robot at
    -pi + 0.01 are 0.02 rad apart, so the command equals the one at 0.01 and -0.01."""
    from ddmr_mj.control import highlevel

    gain = np.arange(6.0).reshape(2, 3) * 0.1
    for ops in (ScalarOps, VectorOps):
        across = highlevel.command(ops, [1.0, 2.0, math.pi - 0.01], [0.2, 0.1], gain.tolist(),
                                   (1.01, 1.98, -math.pi + 0.01))
        plain = highlevel.command(ops, [1.0, 2.0, -0.01], [0.2, 0.1], gain.tolist(),
                                  (1.01, 1.98, 0.01))
        np.testing.assert_allclose(np.ravel(across), np.ravel(plain), rtol=1e-12)


# ---------------------------------------------------------------- independent draws

#: Seeds of the independence test; the sampling std of a correlation is 1/sqrt(N).
DRAW_SEEDS = 1000


def _draws(seed: int) -> dict[str, float]:
    """Every random quantity one seed draws, one scalar each (the whole vector for the
    perturbation and the IMU unit, the first samples for the noise and the torque)."""
    from ddmr_mj.model import ground

    streams = SeedStreams.from_seed(seed)
    ranges = PerturbationRanges.ground()  # every factor, the ground's too, on tile
    f = ranges.draw_ground(streams.perturbation,
                           ground.on("tile", ranges.draw(streams.perturbation)))
    # the longitudinal slip ratio is not a draw of its own: the cornering slip's factor
    # scales it (a brush tyre's two stiffnesses alike), so it is left out here
    assert f.longitudinal_slip == pytest.approx(f.cornering_slip, rel=1e-12)  # tile's: equal
    out = {k: v for k, v in f.as_dict().items()
           if k not in ("tyre_friction", "wheel_friction", "com_offset", "longitudinal_slip")}
    out.update({f"wheel_friction_{i}": w for i, w in enumerate(f.wheel_friction)})
    out.update({f"com_{a}": c for a, c in zip("xyz", f.com_offset, strict=True)})
    imu = ImuNoise.draw(SensorConfig(), streams.sensors, 3, 0.02, streams.imu)
    out.update(gyro_bias0=imu.gyro_bias[0], gyro_walk1=imu.gyro_bias[1] - imu.gyro_bias[0],
               gyro_white1=imu.gyro_white[1], accel_white_x=imu.accel_white[1, 0],
               accel_white_y=imu.accel_white[1, 1], gyro_scale=imu.gyro_scale,
               misalignment_roll=imu.gyro_misalignment[0],
               misalignment_pitch=imu.gyro_misalignment[1],
               accel_bias_x=imu.accel_bias[0], accel_bias_y=imu.accel_bias[1],
               accel_scale_x=imu.accel_scale[0], accel_scale_y=imu.accel_scale[1])
    tq = DisturbanceConfig().sample(streams.disturbance, 2, 0.01, 4)
    out.update({f"torque_{w}": tq[0, w] for w in range(4)})
    return out


def test_every_random_draw_is_independent_of_every_other():
    """Bug: the wheel radius drawn from the mass's sample (or one stream used for two
    purposes: the IMU unit from the sensor stream's first draws). Over 1000 seeds, every
    pair of the 38 quantities a seed draws (the ground's too) has a sample correlation
    within 4.5 / sqrt(N) = 0.142 (its sampling std under independence is 1/sqrt(N) =
    0.032; the largest of the 703 pairs measured here is 0.098), and each varies."""
    rows = [_draws(s) for s in range(DRAW_SEEDS)]
    names = list(rows[0])
    x = np.array([[r[k] for k in names] for r in rows])
    still = [n for n, s in zip(names, x.std(axis=0), strict=True) if s == 0]
    assert not still, still
    r = np.corrcoef(x, rowvar=False)
    bound = 4.5 / math.sqrt(DRAW_SEEDS)
    off = np.abs(r - np.eye(len(names)))
    i, j = np.unravel_index(np.argmax(off), off.shape)
    assert off.max() < bound, f"{names[i]} and {names[j]} correlate: r = {r[i, j]:.3f}"


def test_each_perturbation_factor_is_uniform_over_its_own_range():
    """The draw's marginals: each factor spans its documented half-width around 1 and its
    mean is 1 within 4 sampling stds (a factor drawn on the wrong range fails)."""
    ranges = PerturbationRanges()
    half = {"mass_scale": ranges.mass, "inertia_scale": ranges.inertia,
            "wheel_radius_scale": ranges.wheel_radius,
            "motor_constant_right_scale": ranges.motor_constant,
            "motor_constant_left_scale": ranges.motor_constant,
            "resistance_right_scale": ranges.resistance,
            "resistance_left_scale": ranges.resistance}
    draws = [ranges.draw(SeedStreams.from_seed(s).perturbation) for s in range(DRAW_SEEDS)]
    for name, h in half.items():
        v = np.array([getattr(f, name) for f in draws]) - 1.0
        assert np.abs(v).max() <= h and np.abs(v).max() > 0.98 * h, name
        assert abs(v.mean()) < 4 * h / math.sqrt(3 * DRAW_SEEDS), name
    a = np.array([f.wheel_radius_asymmetry for f in draws])
    assert np.abs(a).max() <= ranges.wheel_radius_asymmetry
    assert np.abs(a).max() > 0.98 * ranges.wheel_radius_asymmetry


# ---------------------------------------------------------------- the start pose


@pytest.mark.parametrize("asymmetry", [0.08, -0.05])
def test_an_asymmetric_robot_starts_on_the_mean_of_its_two_sides_radii(asymmetry):
    """Bug: the chassis height from the full asymmetry instead of half (0.1 mm at 0.5%).
    The axles sit at the chassis origin's height, the right wheels' radius is (1 + a)
    times the left's: the chassis starts at the nominal height plus the mean of the two
    sides' radii minus the nominal radius, and every tyre is the radius it was drawn."""
    factors = PerturbationFactors(wheel_radius_scale=1.03, wheel_radius_asymmetry=asymmetry)
    nominal = perturb(PerturbationFactors()).model
    robot = perturb(factors).model
    idx = RobotIndex.from_model(robot)
    r0 = float(nominal.geom(f"wheel_{idx.wheels[0]}_tyre").size[0])
    right = {idx.wheels[i] for i in idx.right}
    radii = {}
    for w in idx.wheels:
        r = float(robot.geom(f"wheel_{w}_tyre").size[0])
        expected = r0 * 1.03 * ((1 + asymmetry) if w in right else 1.0)
        assert r == pytest.approx(expected, rel=1e-12), w
        radii[w] = r
    mean_r = 0.5 * (radii[idx.wheels[idx.right[0]]] + radii[idx.wheels[idx.left[0]]])
    z0 = float(nominal.body(CHASSIS).pos[2])
    z = float(robot.body(CHASSIS).pos[2])
    assert z - z0 == pytest.approx(mean_r - r0, rel=1e-9, abs=1e-12)
    # and the loop's start pose keeps that height
    plant = SinglePlant(robot)
    q = initial_qpos(plant.qpos0, idx, np.array([[0.5, -0.2, 0.3]]))
    assert float(np.ravel(q)[idx.root_qposadr + 2]) == pytest.approx(z, rel=1e-12)


# ---------------------------------------------------------------- the realistic gyro


def test_the_realistic_gyro_scales_the_rate_only_and_adds_leak_bias_and_noise():
    """Bug: the scale error applied to the bias and the white noise as well as the rate.
    On the MPU-6050 profile (ADC off, a 5% scale error to make the terms large), every
    period's reading is (1 + s) times the mean true yaw rate, plus the roll and pitch
    rates' leak, plus the pre-drawn bias and noise unscaled; the noise is 1e-3 rad/s, so
    a scaled one is 5e-5 off where this holds to 1e-12."""
    sensors = dataclasses.replace(SensorConfig(), gyro_quantum=0.0, gyro_scale_error=0.05)
    cfg = RunConfig(estimator="truth", duration=3.0, seed=4, sensors=sensors)
    setup = prepare(eight(), cfg)
    streams = Streams.draw(setup, cfg, [cfg.seed])
    model = perturb(PerturbationFactors()).model
    tr = closed_loop(setup, cfg, SinglePlant(model), streams)
    idx = RobotIndex.from_model(model)
    q = tr.qpos[0, :: setup.per_hl, idx.root_qposadr + 3: idx.root_qposadr + 7]
    qw, qx, qy, qz = q.T
    tilt = np.stack([2 * (qw * qx + qy * qz), 2 * (qw * qy - qz * qx)], axis=1)
    rate = np.angle(np.exp(1j * np.diff(tr.true_pose[0, :, 2]))) / setup.ts
    leak = np.diff(tilt, axis=0) / setup.ts @ streams.gyro_misalignment[0]
    expected = (1 + streams.gyro_scale[0]) * rate + leak + streams.gyro_noise[0, 1:]
    assert streams.gyro_scale[0] == 0.05
    assert np.std(streams.gyro_noise[0]) > 5e-4
    np.testing.assert_allclose(tr.gyro[0, 1:], expected, rtol=0, atol=1e-12)


# ---------------------------------------------------------------- periods and rates


@pytest.mark.parametrize("low,high", [(0.01, 0.02), (0.005, 0.03)])
def test_every_period_the_loop_uses_is_the_configs(low, high, monkeypatch):
    """Bug: the low-level controller given the high-level period (its integrators then
    gain T_hl (v - v*) a period). Each part's own period is the config's: the setup's
    two periods and its physics steps per low-level period, the filter's and the
    gain schedule's period, the low-level integrators' step, the physics per period, and
    the low-level periods per high-level one; and the integrating gyro divides by the
    high-level period."""
    cfg = RunConfig(estimator="ekf", duration=0.6, seed=2, low_level_period=low,
                    high_level_period=high, sensors=SensorConfig.ideal())
    setup = prepare(eight(), cfg)
    model = perturb(PerturbationFactors()).model
    assert setup.ts == high and setup.t_ll == low and setup.nav.ts == high
    assert setup.per_hl == round(high / low)
    assert setup.per_ll * model.opt.timestep == pytest.approx(low, rel=1e-12)
    low_ctl = LOW_LEVEL[cfg.low_level_controller].build(False)(setup, cfg, 1, ScalarOps)
    low_ctl.step_sides(0.0, 0.0, 1.0, 1.0)
    assert low_ctl.xi_r == pytest.approx(-low, rel=1e-12)  # xi += T_ll (v - v*)
    from ddmr_mj.control import highlevel

    high_ctl = HIGH_LEVEL[cfg.controller].build(False)(setup, cfg, 1, ScalarOps)
    np.testing.assert_array_equal(high_ctl.gains, highlevel.gain_schedule(
        setup.ref.theta, setup.u_d, high, setup.params.d, cfg.highlevel))
    steps = []
    orig = SinglePlant.step

    def counted(self, nstep):
        steps.append(nstep)
        orig(self, nstep)

    monkeypatch.setattr(SinglePlant, "step", counted)
    streams = Streams.draw(setup, cfg, [cfg.seed])
    tr = closed_loop(setup, cfg, SinglePlant(model), streams, compiled=False)
    assert set(steps) == {setup.per_ll}
    assert len(steps) == setup.n_hl * setup.per_hl == round(0.6 / low)
    rate = np.angle(np.exp(1j * np.diff(tr.true_pose[0, :, 2]))) / high
    np.testing.assert_allclose(tr.gyro[0, 1:] - rate, streams.gyro_noise[0, 1:], rtol=0,
                               atol=1e-12)


# ---------------------------------------------------------------- waypoint headers


def _write(tmp_path, text, name="w.csv"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_waypoint_columns_are_found_by_their_header(tmp_path):
    """Bug: the columns read by position, the header ignored. ``y,x`` swaps them."""
    pts = read_waypoints(_write(tmp_path, "y,x\n0,1\n2,3\n4,6\n"))
    np.testing.assert_array_equal(pts, [[1, 0], [3, 2], [6, 4]])


def test_waypoints_are_read_as_csv_with_quoted_fields(tmp_path):
    """A spreadsheet's export quotes its fields, and a name column may hold a comma inside
    its quotes: the file is CSV (RFC 4180), not lines split at commas."""
    text = '"name","x","y"\n"dock, east",0,1\n"a",2,3\n"b","4","6"\n'
    np.testing.assert_array_equal(read_waypoints(_write(tmp_path, text)),
                                  [[0, 1], [2, 3], [4, 6]])


@pytest.mark.parametrize("header", ["x,y,x", "x,y,Y", "x, x ,y"])
def test_a_waypoint_header_naming_a_column_twice_is_refused(tmp_path, header):
    with pytest.raises(WaypointError, match="names column"):
        read_waypoints(_write(tmp_path, f"{header}\n0,1,2\n2,3,4\n4,6,7\n"))


_COORD = st.floats(min_value=-100, max_value=100, allow_nan=False).map(lambda v: round(v, 3))


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(points=st.lists(st.tuples(_COORD, _COORD), min_size=3, max_size=12,
                       unique=True),
       extra=st.lists(st.sampled_from(["z", "t", "name", "speed"]), unique=True, max_size=3),
       order=st.randoms(use_true_random=False),
       upper=st.booleans())
def test_waypoints_read_the_same_whatever_the_column_order_extras_or_case(
        tmp_path, points, extra, order, upper):
    """Property: permuting the columns, adding others and changing the header's case
    never changes the points read."""
    cols = ["x", "y", *extra]
    order.shuffle(cols)
    head = [c.upper() if upper else c for c in cols]
    lines = [",".join(head)]
    for k, (x, y) in enumerate(points):
        values = {"x": repr(x), "y": repr(y), "z": "0", "t": str(k), "name": f"p{k}",
                  "speed": "0.2"}
        lines.append(",".join(values[c] for c in cols))
    pts = read_waypoints(_write(tmp_path, "\n".join(lines) + "\n"))
    np.testing.assert_array_equal(pts, np.array(points, dtype=float))


# ---------------------------------------------------------------- TOML configs


_RUN_KEYS = {"seed": st.integers(0, 10**6), "low_level_pole": st.floats(10.0, 40.0),
             "perturb": st.booleans(),
             "estimator": st.sampled_from(["ekf", "ukf", "odometry", "truth"])}
_SENSOR_KEYS = {"gyro_noise_density": st.floats(0, 1e-3), "accel_bias_std": st.floats(0, 0.1),
                "gyro_bias_tau": st.floats(1.0, 1e3)}


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    return repr(v)


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(run=st.fixed_dictionaries({}, optional=_RUN_KEYS),
       sensors=st.fixed_dictionaries({}, optional=_SENSOR_KEYS),
       order=st.randoms(use_true_random=False), sensors_first=st.booleans())
def test_a_config_file_means_the_same_whatever_the_order_of_its_tables_and_keys(
        tmp_path, run, sensors, order, sensors_first):
    """Property: the order of the tables and of the keys in them never changes the
    config; each key given is the value read, each left out keeps its default."""
    from ddmr_mj.sim.config import from_toml

    def table(name, values):
        keys = list(values)
        order.shuffle(keys)
        return [f"[{name}]", *(f"{k} = {_toml_value(values[k])}" for k in keys)]

    parts = [table("run", run), table("sensors", sensors)]
    if sensors_first:
        parts.reverse()
    path = _write(tmp_path, "\n".join(parts[0] + parts[1]) + "\n", "c.toml")
    cfg = from_toml(path)
    for k, v in run.items():
        assert getattr(cfg, k) == v, k
    for k, v in sensors.items():
        assert getattr(cfg.sensors, k) == v, k
    default = RunConfig()
    for k in set(_RUN_KEYS) - set(run):
        assert getattr(cfg, k) == getattr(default, k), k
    for k in set(_SENSOR_KEYS) - set(sensors):
        assert getattr(cfg.sensors, k) == getattr(default.sensors, k), k


@settings(max_examples=60, deadline=None)
@given(text=st.text(st.characters(blacklist_categories=("Cs",)), max_size=30))
def test_every_string_of_a_configuration_round_trips_through_its_toml(text):
    """Property: the TOML a configuration is written as (summary.json's, the recording's
    and `config --show`'s) reads back as the same strings, backslashes, quotes and
    control characters included (a model path ``C:\\robots\\"a".xml``)."""
    import tomllib

    from ddmr_mj.sim.config import to_toml

    doc = {"model": text, "estimator": 'a\\"b', "sensors": {"name": text + '"\\'}}
    try:
        back = tomllib.loads(to_toml(doc))
    except tomllib.TOMLDecodeError:
        assert any(ord(c) < 32 or ord(c) == 127 for c in text), text  # TOML has no raw
        return  # control characters in a basic string: refused, never misread
    assert back["run"] == {"model": text, "estimator": 'a\\"b'}
    assert back["sensors"] == {"name": text + '"\\'}


@pytest.mark.parametrize("text,where", [
    ("[run]\nseed = 1\nseed = 2\n", "line 3"),
    ("[run]\nseed = 1\n[run]\nperturb = true\n", "run"),
    ("[run]\nsede = 1\n", "sede"),
    ("[sensors]\ngyro_noise_density = 1e-4\n[sensor]\nx = 1\n", "sensor"),
])
def test_a_config_file_with_a_repeated_or_unknown_key_or_table_is_refused(tmp_path, text,
                                                                          where):
    from ddmr_mj.core.exits import UsageError
    from ddmr_mj.sim.config import from_toml

    path = _write(tmp_path, text, "c.toml")
    with pytest.raises((UsageError, ValueError)) as info:
        from_toml(path)
    assert where in str(info.value) and str(path) in str(info.value)


# ---------------------------------------------------------------- a study's statistics


def _nan_into_single_run(monkeypatch, run_index: int, call: int):
    """The ``run_index``-th single-robot run (0-based) gets a NaN after its ``call``-th
    physics step."""
    orig_init, orig_step = SinglePlant.__init__, SinglePlant.step
    count = {"plants": -1}

    def init(self, model):
        orig_init(self, model)
        count["plants"] += 1
        self._which, self._calls = count["plants"], 0

    def step(self, nstep):
        orig_step(self, nstep)
        self._calls += 1
        if self._which == run_index and self._calls == call:
            self.data.qpos[0] = float("nan")

    monkeypatch.setattr(SinglePlant, "__init__", init)
    monkeypatch.setattr(SinglePlant, "step", step)
    monkeypatch.setenv("DDMR_MJ_COMPILED", "0")  # the Python loop, which calls step


@pytest.fixture
def unbatched_ekf():
    """The EKF registered without its batched twin: a study runs it robot by robot."""
    from ddmr_mj.estimation import EKF

    ESTIMATORS.register("ekf-one-at-a-time", lambda nav, pose0, ops: EKF(
        nav.considered(7), pose0, ops), nees=True, description="test")
    yield "ekf-one-at-a-time"
    ESTIMATORS.unregister("ekf-one-at-a-time")


@pytest.mark.parametrize("batched", [True, False], ids=["batch", "one-at-a-time"])
def test_a_studys_statistics_are_recomputed_from_the_robots_that_did_not_diverge(
        batched, nan_into_robot, monkeypatch, unbatched_ekf):
    """Bug: the median (or any statistic) taken over every robot, the diverged ones too.
    Robot 1 of 4 diverges at 0.6 s; every statistic of the summary is the same one
    recomputed here from the other three robots' traces (their rows' figures, their NEES,
    its components and each sensor's NIS), the diverged robot's figures are NaN in its
    row, and the summary counts it."""
    from ddmr_mj.study.montecarlo import FIGURES, study, summarise

    est = "ekf" if batched else unbatched_ekf
    if batched:
        nan_into_robot(1, 60)
    else:
        _nan_into_single_run(monkeypatch, 1, 60)
    rows, traces, _ = study("eight", 4, [est], duration=2.0)
    mine = [r for r in rows if r["estimator"] == est]
    assert [r["status"] == "ok" for r in mine] == [True, False, True, True]
    assert all(math.isnan(mine[1][k]) for k in FIGURES)
    out = summarise(rows, traces)[est]
    assert out["runs"] == 4 and out["diverged"] == 1
    kept = traces[est].robots([0, 2, 3])
    fig = metrics.tracking_metrics(kept)
    for k in FIGURES:
        v = fig[k]
        np.testing.assert_array_equal([mine[i][k] for i in (0, 2, 3)], v, err_msg=k)
        expected = {"median": np.median(v), "mean": np.mean(v),
                    "p95": np.percentile(v, 95), "max": np.max(v)}
        for stat, value in expected.items():
            assert out["figures"][k][stat] == pytest.approx(value, rel=1e-12, abs=1e-300), \
                (k, stat)
    assert out["nees"]["average_nees"] == pytest.approx(
        metrics.nees(kept).mean(), rel=1e-12)
    pos, head = metrics.nees_components(kept)
    assert out["nees_position"]["average_nees"] == pytest.approx(pos.mean(), rel=1e-12)
    assert out["nees_heading"]["average_nees"] == pytest.approx(head.mean(), rel=1e-12)
    for i, sensor in enumerate(("gyro", "accel")):
        assert out[f"nis_{sensor}"]["average_nees"] == pytest.approx(
            kept.nis[:, 1:, i].mean(), rel=1e-12)
        assert out[f"nis_{sensor}"]["runs"] == 3
    # Each robot's consistency columns, and the summary's count of overconfident robots.
    from ddmr_mj.study.consistency import COLUMNS, per_robot

    cons = per_robot(kept)
    for k in COLUMNS:
        np.testing.assert_array_equal([mine[i][k] for i in (0, 2, 3)], cons[k], err_msg=k)
        assert math.isnan(mine[1][k]), k
    assert out["overconfident"] == int(cons["overconfident"].sum())
    # The whiteness test, from the kept robots' rows and innovations: each lag's ensemble
    # autocorrelation and band, and the robots outside their own band.
    for i, sensor in enumerate(("gyro", "accel")):
        z = kept.innovation[:, 1:, i]
        lag1 = out["innovation_whiteness"][sensor]["1"]
        rho = np.array([mine[r][f"innovation_rho1_{sensor}"] for r in (0, 2, 3)])
        pairs = z.shape[1] - 1
        assert lag1["robots"] == 3
        assert lag1["robots_outside_band"] == int(np.sum(np.abs(rho) > 1.96 / math.sqrt(pairs)))
        assert lag1["band"] == pytest.approx(1.96 / math.sqrt(3 * pairs), rel=1e-4)
        a, b = z[:, :-1], z[:, 1:]
        assert lag1["ensemble"] == pytest.approx(
            (a * b).sum() / math.sqrt((a * a).sum() * (b * b).sum()), rel=1e-12)


def test_the_gain_recursion_stays_bounded_over_many_laps():
    """Bug: the Riccati recursion's cost matrix left unsymmetrised (its rounding then
    grows: 5577 off on a two-lap eight, a singular matrix on three). The gains of three
    laps of the eight are finite and as large as one lap's: 44.10 against 44.07 measured;
    bound 1.5 times one lap's."""
    from ddmr_mj.control import highlevel

    def largest(laps):
        setup = prepare(eight(laps=laps), RunConfig())
        return np.abs(highlevel.gain_schedule(setup.ref.theta, setup.u_d, setup.ts,
                                              setup.params.d)).max()

    assert largest(3) < 1.5 * largest(1)


# ---------------------------------------------------------------- survivors of the first set
# (docs/mutation.md, "Hand-written bugs": each test below was written after its bug survived)


def test_the_nees_band_fraction_is_over_steps_of_the_robot_average():
    """Survivor H16: the NEES averaged over time per robot instead of over the robots per
    step. Two robots, four steps: per step the averages are 3, 3, 30, 30 (robot 0 at 1, 1,
    30, 30; robot 1 at 5, 5, 30, 30), so half the steps are inside the 3-dof band for two
    runs, whereas the robots' time averages (15.5, 17.5) are both outside."""
    values = np.array([[1.0, 1.0, 30.0, 30.0], [5.0, 5.0, 30.0, 30.0]])
    out = metrics.nees_summary(values, dof=3)
    lo, hi = out["bounds_95"]
    assert lo < 3.0 < hi < 15.5
    assert out["fraction_of_time_within_bounds"] == 0.5
    assert out["average_nees"] == pytest.approx(16.5, rel=1e-12) and out["runs"] == 2


def test_a_config_file_may_give_a_float_key_as_a_whole_number(tmp_path):
    """Survivor H23: an integer refused for a float key (``gyro_bias_tau = 100``,
    ``duration = 30``): TOML writes whole numbers so, and the value is the float."""
    from ddmr_mj.sim.config import from_toml

    path = _write(tmp_path, "[run]\nduration = 30\nlow_level_pole = 20\n[sensors]\n"
                            "gyro_bias_tau = 100\n", "c.toml")
    cfg = from_toml(path)
    assert (cfg.duration, cfg.low_level_pole, cfg.sensors.gyro_bias_tau) == (30.0, 20.0, 100.0)
    assert isinstance(cfg.duration, float) and isinstance(cfg.sensors.gyro_bias_tau, float)


def test_a_config_file_over_a_base_keeps_the_bases_other_settings(tmp_path):
    """Survivor H24: a table built from the defaults, not from the base: ``from_toml(path,
    base)`` must change only the keys the file gives."""
    from ddmr_mj.sim.config import from_toml

    base = dataclasses.replace(RunConfig(), seed=7, low_level_pole=22.0,
                               sensors=dataclasses.replace(SensorConfig(), gyro_bias_tau=50.0,
                                                           accel_bias_std=0.02))
    path = _write(tmp_path, "[run]\nperturb = true\n[sensors]\naccel_bias_std = 0.03\n",
                  "c.toml")
    cfg = from_toml(path, base)
    assert cfg.perturb and cfg.seed == 7 and cfg.low_level_pole == 22.0
    assert cfg.sensors.accel_bias_std == 0.03 and cfg.sensors.gyro_bias_tau == 50.0


def test_the_loops_disturbance_torque_has_its_corner_frequency_at_the_low_level_rate():
    """Survivor H26: the disturbance sampled at the high-level period, not the low-level
    one (its corner then at 2 Hz, not 1). The pre-drawn torques of a run, one row per
    10 ms tick, have the lag-one autocorrelation exp(-2 pi f_c T_ll) = 0.939 (0.882 with
    the bug; the estimate's sampling std over 120 s and four wheels is 0.002: bound 0.01)
    and the stationary std of the config."""
    cfg = RunConfig(duration=120.0, perturb=True, seed=3)
    setup = prepare(eight(), cfg)
    tq = Streams.draw(setup, cfg, [cfg.seed]).torque[0]
    assert tq.shape == (setup.n_hl * setup.per_hl, 4)
    x = tq - tq.mean(axis=0)
    rho = np.sum(x[1:] * x[:-1]) / np.sum(x * x)
    a = math.exp(-2 * math.pi * cfg.disturbance_config.cutoff_hz * setup.t_ll)
    assert abs(rho - a) < 0.01, (rho, a)
    assert np.std(tq) == pytest.approx(cfg.disturbance_config.std_nm, rel=0.2)


def test_a_remembered_gain_schedule_is_keyed_by_its_period():
    """Survivor H33: the remembered schedule keyed without the period. The same reference
    arrays at two periods are two error models (F_u scales with Ts): each call returns the
    schedule of its own period."""
    from ddmr_mj.control import highlevel
    from ddmr_mj.control.trajectories import sample_schedule

    ref, u_d = sample_schedule(eight(), 0.02, 200)
    cfg = highlevel.HighLevelConfig()
    a = highlevel.cached_gain_schedule(ref.theta, u_d, 0.02, 0.0, cfg)
    b = highlevel.cached_gain_schedule(ref.theta, u_d, 0.04, 0.0, cfg)
    np.testing.assert_array_equal(b, highlevel.gain_schedule(ref.theta, u_d, 0.04, 0.0, cfg))
    assert not np.array_equal(a, b)


def test_the_position_nees_uses_the_position_block_alone_when_heading_correlates():
    """Survivor S12 (second set): the position component taken from the full pose block's
    inverse, which differs from the position block's own inverse as soon as the heading
    correlates with the position (always, once a robot has turned). Hand-built: P with a
    0.9 correlation between y and theta."""
    p = np.array([[1e-4, 0.0, 0.0], [0.0, 4e-4, 0.9 * 2e-2 * 1e-2], [0.0, 0.9 * 2e-2 * 1e-2,
                                                                       1e-4]])
    e = np.array([0.01, 0.02, 0.005])
    tr = _trace_of(np.stack([np.zeros(3), e]), np.zeros((2, 3)), np.stack([np.eye(3), p]))
    pos, head = metrics.nees_components(tr)
    assert pos[0, 0] == pytest.approx(0.01**2 / 1e-4 + 0.02**2 / 4e-4, rel=1e-12)
    assert head[0, 0] == pytest.approx(0.005**2 / 1e-4, rel=1e-12)
    full = e @ np.linalg.solve(p, e)
    assert metrics.nees(tr)[0, 0] == pytest.approx(full, rel=1e-12) and full != pos + head


def test_the_mean_and_least_belief_are_over_every_sample_of_the_run():
    """Survivor S14 (second set): the mean belief over the samples after the first. The
    figures are over the whole run, its start included (bel = 0.2 at t = 0 here)."""
    tr = _trace_of(np.zeros((3, 3)), np.zeros((3, 3)), np.broadcast_to(np.eye(3), (3, 3, 3)))
    tr.belief = np.array([[0.2, 0.8, 0.8]])
    fig = metrics.tracking_metrics(tr)
    assert fig["mean_belief"][0] == pytest.approx(0.6, rel=1e-12)
    assert fig["min_belief"][0] == 0.2


def test_every_per_robot_figure_is_its_definition_on_a_hand_built_run():
    """Survivors S11, S12, S14 (second set) showed that the summary was checked against
    tracking_metrics, the very function that makes the rows, and tracking_metrics itself
    only through the runs it scores. Here each figure of a hand-built two-robot run is
    computed from its definition, independently: RMS, maximum and final distance to the
    reference, the RMS heading error across +-pi, the RMS estimation error, the mean and
    least belief, the largest |voltage|."""
    n = 6
    t = np.arange(n)
    ref = np.stack([0.1 * t, np.zeros(n), np.full(n, math.pi - 0.01)], axis=1)
    true = np.stack([ref, ref], axis=0).copy()
    true[0, :, 1] = [0.0, 0.01, 0.03, 0.02, 0.0, 0.005]  # off the reference in y
    true[1, :, 1] = [0.0, 0.0, 0.0, 0.05, 0.0, 0.0]  # its maximum mid-run, not at the end
    true[:, :, 2] = wrap_angle(ref[:, 2] + 0.02)  # 0.02 rad past +pi
    est = true.copy()
    est[:, :, 0] += 0.004
    tr = Trace.empty(2, n - 1, 1, 0.02, 0.02, ref, {"true_pose": (3,), "est_pose": (3,),
                                                     "p_pose": (3, 3), "voltage": (4,)}, None)
    tr.true_pose[:], tr.est_pose[:] = true, est
    tr.p_pose[:] = np.eye(3) * 1e-4
    tr.belief = np.array([[0.2, 0.9, 0.9, 0.9, 0.9, 0.9], [1.0] * n])
    tr.voltage = np.zeros((2, n - 1, 4))
    tr.voltage[0, 2, 1], tr.voltage[1, 4, 3] = -11.5, 3.0
    fig = metrics.tracking_metrics(tr)
    for i in range(2):
        dy = true[i, :, 1]
        assert fig["rms_position_error_m"][i] == pytest.approx(math.sqrt(np.mean(dy**2)),
                                                               rel=1e-12)
        assert fig["max_position_error_m"][i] == pytest.approx(max(dy), rel=1e-12)
        assert fig["final_position_error_m"][i] == pytest.approx(dy[-1], rel=1e-12, abs=0)
        assert fig["rms_heading_error_rad"][i] == pytest.approx(0.02, rel=1e-9)
        assert fig["rms_estimation_error_m"][i] == pytest.approx(0.004, rel=1e-9)
    assert fig["mean_belief"].tolist() == pytest.approx([(0.2 + 5 * 0.9) / 6, 1.0], rel=1e-12)
    assert fig["min_belief"].tolist() == [0.2, 1.0]
    assert fig["max_abs_voltage_v"].tolist() == [11.5, 3.0]


def test_a_waypoint_beyond_the_limit_in_either_coordinate_is_refused(tmp_path):
    """Survivor S16 (second set): the +-10 km limit checked on x only."""
    for row in ("20000,0", "0,20000", "0,-20000"):
        with pytest.raises(WaypointError, match="lies beyond the 10000 m limit"):
            read_waypoints(_write(tmp_path, f"x,y\n0,0\n1,0\n{row}\n"))


def test_the_nees_band_holds_the_central_95_percent_of_a_consistent_average():
    """Survivor T10 (third set): the band's lower bound at the 5th percentile. For n runs
    of a consistent filter the average NEES over the runs is chi-square(n dof) / n: over
    20000 draws, 2.5% fall below the band and 2.5% above it (each within 0.5%, 4.5
    sampling stds)."""
    rng = np.random.default_rng(7)
    for n, dof in ((4, 3), (16, 1), (64, 2)):
        lo, hi = metrics.nees_summary(np.ones((n, 1)) * dof, dof)["bounds_95"]
        avg = rng.chisquare(dof, size=(20000, n)).mean(axis=1)
        assert abs(np.mean(avg < lo) - 0.025) < 0.005 and abs(np.mean(avg > hi) - 0.025) < 0.005


def test_one_non_finite_entry_anywhere_marks_its_robot_diverged():
    """Survivor T26 (third set): a robot counted diverged from its value's first entry
    only. A NaN or an infinity in any entry of a robot's pose or covariance marks that
    robot, and only it."""
    from ddmr_mj.core.divergence import not_finite

    pose, p = np.zeros((3, 3)), np.zeros((3, 3, 3))
    pose[1, 2] = np.nan
    p[2, 2, 1] = np.inf
    assert not_finite(3, pose, p).tolist() == [False, True, True]
    assert not_finite(1, 0.1, float("nan")).tolist() == [True]
    assert not_finite(2, np.array([0.0, 1.0])).tolist() == [False, False]


def test_the_baseline_ratio_is_of_the_medians():
    """Survivor T12 (third set): the baseline-over-EKF ratio of the means, not the
    medians. Hand-built rows whose means and medians differ (one poor robot each)."""
    from ddmr_mj.study.montecarlo import FIGURES, summarise

    widths = {"true_pose": (3,), "est_pose": (3,), "p_pose": (3, 3), "nis": (2,)}
    tr = Trace.empty(3, 2, 1, 0.02, 0.02, np.zeros((3, 3)), widths, None)
    tr.p_pose[:] = np.eye(3)
    rows = []
    for est, rms in (("odometry", (0.10, 0.12, 0.50)), ("ekf", (0.03, 0.04, 0.30))):
        for r in rms:
            rows.append({"estimator": est, "status": "ok", **dict.fromkeys(FIGURES, 0.0),
                         "rms_position_error_m": r})
    out = summarise(rows, {"odometry": tr, "ekf": tr})
    assert out["odometry_over_ekf_median_rms"] == pytest.approx(0.12 / 0.04, rel=1e-12)


def test_a_digit_group_underscore_is_refused_in_either_coordinate(tmp_path):
    """Survivor F22 (fourth set): the underscore check on x only, so that y = 1_0 was read
    as 10 (float() accepts it; a CSV writer never writes it)."""
    for row in ("1_0,0", "0,1_0", "0,-2_5.0"):
        with pytest.raises(WaypointError, match="line 4: non-numeric value"):
            read_waypoints(_write(tmp_path, f"x,y\n0,0\n1,0\n{row}\n"))


def test_the_gyro_bias_starts_at_its_turn_on_value_and_walks_from_there():
    """Survivor F08 (fourth set): the random walk's first step kept, so that sample 0's
    bias was not the turn-on bias. From the stream's own draws, in their order: the
    turn-on bias is the first normal times its std and the bias at sample 0; each later
    sample adds one step of std walk * sqrt(dt)."""
    cfg = SensorConfig.ideal(gyro_bias_init_std=1e-3, gyro_bias_walk=2e-5)
    dt, n = 0.02, 500
    noise = ImuNoise.draw(cfg, np.random.default_rng(11), n, dt)
    again = np.random.default_rng(11)
    b0 = again.standard_normal() * cfg.gyro_bias_init_std
    steps = again.standard_normal(n) * (cfg.gyro_bias_walk * math.sqrt(dt))
    assert noise.gyro_bias[0] == b0
    np.testing.assert_allclose(np.diff(noise.gyro_bias), steps[1:], rtol=1e-9, atol=1e-15)
    # And the rest of the stream, in the documented order: the gyro's white noise, then the
    # accelerometer's three axes, each at its density over sqrt(dt).
    np.testing.assert_array_equal(noise.gyro_white, again.standard_normal(n) * cfg.gyro_std(dt))
    np.testing.assert_array_equal(noise.accel_white,
                                  again.standard_normal((n, 3)) * cfg.accel_std(dt))


def test_umbmarks_measures_are_borenstein_and_fengs_on_hand_built_clusters():
    """Survivors F11 and F12 (fourth set): r_cg as the mean distance of a direction's
    errors, and E_max,syst as the mean of the two directions'. Borenstein and Feng: r_cg
    is the distance of the cluster's centre of gravity (errors that cancel have none), and
    E_max,syst the larger of the two directions' r_cg."""
    from ddmr_mj.study.umbmark import Direction, e_max_syst

    cw = Direction("cw", np.array([[0.3, 0.4], [-0.3, -0.4], [0.6, 0.8]]), np.zeros((3, 2)))
    ccw = Direction("ccw", np.array([[0.0, -1.0], [0.0, -2.0]]), np.zeros((2, 2)))
    np.testing.assert_allclose(cw.centre, [0.2, 0.8 / 3], rtol=1e-12)
    assert cw.r_cg == pytest.approx(np.hypot(0.2, 0.8 / 3), rel=1e-12)  # not 2/3
    assert ccw.r_cg == pytest.approx(1.5, rel=1e-12)
    assert e_max_syst({"cw": cw, "ccw": ccw}) == pytest.approx(1.5, rel=1e-12)
    assert Direction("x", np.array([[1.0, 0.0], [-1.0, 0.0]]), np.zeros((2, 2))).r_cg == 0.0


def _number_keys():
    """Every number key of the config file: (table, key, signed), signed where a negative
    value means something (an offset, a signed error)."""
    import typing

    from ddmr_mj.sim.config import _nested

    signed = {("run", "initial_offset"), ("sensors", "gyro_scale_error"),
              ("factors", "wheel_radius_asymmetry")}
    tables = {"run": RunConfig, **_nested(RunConfig)}
    out = []
    for table, cls in tables.items():
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if table == "run" and f.name in tables:
                continue
            text = str(hints[f.name])
            if ("float" in text or "int" in text) and "str" not in text:
                out.append((table, f.name, (table, f.name) in signed))
    return out


@pytest.mark.parametrize("table,key,signed", _number_keys(),
                         ids=[f"{t}.{k}" for t, k, _ in _number_keys()])
def test_every_number_key_of_the_config_file_refuses_nonsense(tmp_path, table, key, signed):
    """The class of H23, S18 and F22: a validation written for some keys or some values
    only. Every number key of every table refuses NaN, both infinities, a boolean and a
    string (and a negative number where none means anything), each with one message
    naming the file's table and key."""
    from ddmr_mj.core.exits import UsageError
    from ddmr_mj.sim.config import from_toml

    tuple_key = key == "initial_offset"
    bad = ["nan", "inf", "-inf", "true", '"1"'] + ([] if signed else ["-1.0"])
    for value in bad:
        text = f"[{table}]\n{key} = " + (f"[{value}, 0.0, 0.0]" if tuple_key else value) + "\n"
        path = tmp_path / "c.toml"
        path.write_text(text)
        with pytest.raises(UsageError) as err:
            from_toml(path)
        assert f"[{table}]" in str(err.value) and key in str(err.value), (value, err.value)


def test_a_robots_factors_are_its_streams_draws_in_the_documented_order():
    """The class of N3, H09, S06 and T05: a factor drawn from another's sample. From the
    perturbation stream, in order: three uniforms on [-1, 1] for mass, inertia and wheel
    radius, then five for the asymmetry, the right and left motor constants and the right
    and left resistances, each scaled by its range's half-width around 1."""
    ranges = PerturbationRanges(mass=0.2, inertia=0.15, wheel_radius=0.05,
                                wheel_radius_asymmetry=0.004, motor_constant=0.1,
                                resistance=0.08)
    rng = np.random.default_rng(21)
    got = ranges.draw(rng)
    again = np.random.default_rng(21)
    u, v = again.uniform(-1.0, 1.0, size=3), again.uniform(-1.0, 1.0, size=5)
    model_ground = {"tyre_friction": None, "friction_scale": 1.0, "wheel_friction": (),
                    "lateral_friction": 1.0, "cornering_slip": 0.0,
                    "com_offset": (0.0, 0.0, 0.0), "longitudinal_slip": 0.0}
    assert got.as_dict() == {
        "mass_scale": 1 + 0.2 * u[0], "inertia_scale": 1 + 0.15 * u[1],
        "wheel_radius_scale": 1 + 0.05 * u[2], "wheel_radius_asymmetry": 0.004 * v[0],
        "motor_constant_right_scale": 1 + 0.1 * v[1], "motor_constant_left_scale": 1 + 0.1 * v[2],
        "resistance_right_scale": 1 + 0.08 * v[3], "resistance_left_scale": 1 + 0.08 * v[4],
        **model_ground}
    # With no ground range the ground draws nothing (the stream is left where it was);
    # with them, after the others: six uniforms (friction, lateral ratio, cornering slip,
    # centre of mass x, y, z) and one per wheel up to MAX_WHEELS.
    assert ranges.draw_ground(rng, got) is got
    assert rng.uniform() == again.uniform()
    g = dataclasses.replace(ranges, friction=0.2, wheel_friction=0.05, lateral_friction=0.1,
                            cornering_slip=0.3, com_xy=0.1, com_z=0.2)
    base = dataclasses.replace(got, lateral_friction=0.9, cornering_slip=0.1,
                               longitudinal_slip=0.05)
    rng, again = np.random.default_rng(4), np.random.default_rng(4)
    drawn = g.draw_ground(rng, base)
    a, w = again.uniform(-1.0, 1.0, size=6), again.uniform(-1.0, 1.0, size=MAX_WHEELS)
    assert drawn.friction_scale == 1 + 0.2 * a[0]
    assert drawn.lateral_friction == 0.9 * (1 + 0.1 * a[1])
    assert drawn.cornering_slip == 0.1 * (1 + 0.3 * a[2])
    # the longitudinal slip ratio by the cornering slip's factor (a brush tyre's, alike)
    assert drawn.longitudinal_slip == 0.05 * (1 + 0.3 * a[2])
    assert drawn.com_offset == (0.1 * a[3], 0.1 * a[4], 0.2 * a[5])
    assert drawn.wheel_friction == tuple(1 + 0.05 * w)


def test_the_step_figures_are_their_definitions_on_a_first_order_response():
    """Survivor F13 (fourth set): the 10-90% rise time measured from the step instead of
    from the 10% crossing. A hand-built first-order response to two steps, y = start +
    delta (1 - exp(-t / tau)) sampled at 10 ms, read raw: its 10-90% rise time is
    tau ln 9, its 2% settling time tau ln 50, no overshoot, and its steady-state error the
    residual exp(-T / tau) delta averaged over the last 0.5 s (each within one sample)."""
    from ddmr_mj.study.stepresponse import StepTrace

    tau, dt = 0.2, 0.01
    schedule = ((0.0, (0.1, 0.2)), (3.0, (0.3, 0.0)))
    t = np.arange(600) * dt
    tm = t + 0.5 * dt  # each period's response is stamped at its midpoint
    y = np.zeros((600, 2))
    for side in range(2):
        first, second = schedule[0][1][side], schedule[1][1][side]
        a = tm < 3.0
        y[a, side] = first * (1 - np.exp(-tm[a] / tau))
        start = first * (1 - np.exp(-3.0 / tau))
        y[~a, side] = start + (second - start) * (1 - np.exp(-(tm[~a] - 3.0) / tau))
    st = StepTrace(t, np.zeros((600, 2)), y, y, np.zeros((600, 4)), schedule, None)
    out = metrics.step_metrics_of(st, y, 0.02, 1)
    for m in out:
        assert m["rise_time_s"] == pytest.approx(tau * np.log(9), abs=dt), m
        assert m["settling_time_s"] == pytest.approx(tau * np.log(50), abs=dt), m
        assert m["overshoot_percent"] == 0.0
        # The settling time is the first sample from which the response stays in the band:
        # that sample is inside it, the one before it outside.
        t0 = 0.0 if m["step"] == 0 else 3.0
        side = 0 if m["side"] == "right" else 1
        sel = (tm >= t0) & (tm < t0 + 3.0)
        rel = (y[sel, side] - m["from_mps"]) / (m["to_mps"] - m["from_mps"])
        k = int(round((m["settling_time_s"] - 0.5 * dt) / dt))
        assert np.all(np.abs(rel[k:] - 1) <= 0.02) and abs(rel[k - 1] - 1) > 0.02, m
    first = out[0]  # the right side's first step, from rest to 0.1 m/s
    tail = (tm >= tm[299] - 0.5) & (tm < 3.0)
    assert first["steady_state_error_mps"] == pytest.approx(
        abs(np.mean(y[tail, 0]) - 0.1), rel=1e-9)
    assert first["steady_state_error_percent"] == pytest.approx(
        100 * first["steady_state_error_mps"] / 0.1, rel=1e-12)


def test_the_step_figures_read_each_period_at_its_midpoint():
    """Survivor S18 (eleventh set): the step figures' samples stamped at their period's
    start. Each 10 ms period's response is its mean over the period, stamped at the
    period's middle: on a first-order response the settling time is exactly the stamp
    (t0 + 5 ms + k 10 ms, minus the step's instant) of the first sample that stays in the
    2% band."""
    from ddmr_mj.study.stepresponse import StepTrace

    tau, dt = 0.2, 0.01
    schedule = ((0.0, (0.1, 0.1)), (3.0, (0.2, 0.2)))
    t = np.arange(600) * dt
    tm = t + 0.5 * dt
    y = np.where(tm < 3.0, 0.1 * (1 - np.exp(-tm / tau)),
                 0.1 * (1 - np.exp(-3.0 / tau)) + 0.1 * (1 - np.exp(-(tm - 3.0) / tau)))
    y = np.column_stack([y, y])
    st = StepTrace(t, np.zeros((600, 2)), y, y, np.zeros((600, 4)), schedule, None)
    first = metrics.step_metrics_of(st, y, 0.02, 1)[0]
    rel = y[:300, 0] / 0.1
    k = 1 + int(np.flatnonzero(np.abs(rel - 1.0) > 0.02)[-1])
    assert first["settling_time_s"] == pytest.approx(tm[k], abs=1e-12)
    assert abs(tm[k] - t[k]) == pytest.approx(0.005)


def test_the_step_figures_moving_mean_is_centred_and_shrinks_at_the_ends():
    """Survivor S19 (eleventh set): the shrunk end windows divided by the full window's
    length. By hand, a 3-sample and a 5-sample mean of (1, 2, 3, 4, 10): each sample's mean
    over the samples within k // 2 of it that exist."""
    y = np.array([1.0, 2.0, 3.0, 4.0, 10.0])
    np.testing.assert_allclose(metrics.centred_mean(y, 3), [1.5, 2.0, 3.0, 17 / 3, 7.0],
                               rtol=1e-15)
    np.testing.assert_allclose(metrics.centred_mean(y, 5), [2.0, 2.5, 4.0, 19 / 4, 17 / 3],
                               rtol=1e-15)
    np.testing.assert_array_equal(metrics.centred_mean(y, 1), y)


def test_a_steps_overshoot_is_a_share_of_the_step_not_of_its_target():
    """Fig. 8's overshoot is how far the response passes its target, as a share of the
    step. A second-order response that passes its target by 5% of the step, on steps up
    from rest (to 0.1 and 0.14 m/s), then 0.1 up to 0.24 and 0.14 down to 0.04 m/s: 5% each
    (within 0.1%), where a share of the target would give 2.9% on the second step up and
    nothing on the step down."""
    from ddmr_mj.study.stepresponse import StepTrace

    dt, zeta = 0.01, 0.69  # exp(-pi zeta / sqrt(1 - zeta^2)) = 0.050: a 5% overshoot
    wn = 20.0
    schedule = ((0.0, (0.1, 0.14)), (3.0, (0.24, 0.04)))
    t = np.arange(600) * dt
    tm = t + 0.5 * dt
    wd = wn * np.sqrt(1 - zeta**2)

    def unit(s):  # the unit step response of the second-order system
        return 1 - np.exp(-zeta * wn * s) * (np.cos(wd * s) + zeta * wn / wd * np.sin(wd * s))

    y = np.zeros((600, 2))
    for side in range(2):
        first, second = schedule[0][1][side], schedule[1][1][side]
        a = tm < 3.0
        y[a, side] = first * unit(tm[a])
        y[~a, side] = first + (second - first) * unit(tm[~a] - 3.0)
    peak = np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2))
    assert peak == pytest.approx(0.05, abs=5e-4)
    st = StepTrace(t, np.zeros((600, 2)), y, y, np.zeros((600, 4)), schedule, None)
    for m in metrics.step_metrics_of(st, y, 0.02, 1):
        assert m["overshoot_percent"] == pytest.approx(100 * peak, abs=0.1), m


def test_a_subset_of_a_batch_keeps_its_own_robots_marks_and_arrays():
    """Survivor F31 (fourth set): ``Trace.robots`` leaving the fields without a time axis
    (where each robot diverged, and why) at the whole batch's. Every per-robot field of a
    subset is the picked robots' own, in the order asked."""
    tr = Trace.empty(3, 4, 2, 0.02, 0.01, np.zeros((5, 3)), {"true_pose": (3,)}, None)
    tr.true_pose[:] = np.arange(3)[:, None, None]
    tr.diverged_at[:] = [-1, 2, 3]
    tr.diverged_why[:] = ["", "a", "b"]
    sub = tr.robots([2, 1])
    np.testing.assert_array_equal(sub.diverged_at, [3, 2])
    assert list(sub.diverged_why) == ["b", "a"]
    np.testing.assert_array_equal(sub.true_pose[:, 0, 0], [2.0, 1.0])
    for f in Trace.arrays():
        value = getattr(sub, f.name)
        if f.metadata["per_robot"] and value is not None:
            assert len(value) == 2, f.name
    np.testing.assert_array_equal(sub.t_hl, tr.t_hl)


def test_the_paths_figure_draws_the_quantile_robots_and_the_median_one():
    """Survivor E24 (fifth set): the figure's "median-RMS robot" drawn from the worst.
    Over 41 hand-built RMS values the panel draws 17 robots at evenly spaced quantiles,
    the best and the worst among them, and the robot whose RMS is the median."""
    from ddmr_mj.study.outputs import PATHS_SHOWN, paths_shown

    rms = np.random.default_rng(3).permutation(np.arange(41.0))
    shown, median = paths_shown(rms)
    assert rms[median] == 20.0  # the median of 0..40
    assert len(shown) == PATHS_SHOWN == 17
    assert rms[shown].min() == 0.0 and rms[shown].max() == 40.0
    np.testing.assert_allclose(np.sort(rms[shown]), np.round(np.linspace(0, 40, 17)))
    few, mid = paths_shown(np.array([3.0, 1.0, 2.0]))
    assert sorted(few.tolist()) == [0, 1, 2] and mid == 2


def test_a_zero_given_on_the_command_line_is_taken_not_dropped():
    """Survivor E11 (fifth set): ``--gyro-scale-error 0`` ignored (a zero taken for no
    value), so that every robot drew its IMU's scale error after all. Each option that
    takes a number keeps a zero, or a zero is refused."""
    from ddmr_mj import run as run_cli

    parse = run_cli.build_parser().parse_args
    cfg = run_cli.run_config(parse(["eight", "--gyro-scale-error", "0"]), None)
    assert cfg.sensors.gyro_scale_error == 0.0
    cfg = run_cli.run_config(parse(["eight", "--seed", "0", "--imu", "mpu6050"]), None)
    assert cfg.seed == 0 and cfg.sensors.imu_profile == "mpu6050"


def test_each_side_factor_on_the_command_line_goes_to_its_side():
    """Survivor S02 (eleventh set): ``--motor-constant-scale R,L`` (and
    ``--resistance-scale``) given to the left and right motors the wrong way round; the
    parser's tuple was checked, never where it went. Each factor reaches its own side's
    field, and that side's motor in the perturbed model."""
    from ddmr_mj import run as run_cli

    parse = run_cli.build_parser().parse_args
    from ddmr_mj.sim.options import factors_from_args

    args = parse(["eight", "--motor-constant-scale", "1.1,0.9", "--resistance-scale",
                  "1.2,0.8"])
    f = run_cli.run_config(args, factors_from_args(args)).factors
    assert (f.motor_constant_right_scale, f.motor_constant_left_scale) == (1.1, 0.9)
    assert (f.resistance_right_scale, f.resistance_left_scale) == (1.2, 0.8)
    nominal, robot = perturb(PerturbationFactors()).model, perturb(f).model
    idx = RobotIndex.from_model(nominal)
    for side, k, r in ((idx.right, 1.1, 1.2), (idx.left, 0.9, 0.8)):
        for w in side:  # a dcmotor's gainprm: resistance, then motor constant
            a = idx.actuator[w]
            np.testing.assert_allclose(robot.actuator_gainprm[a, :2]
                                       / nominal.actuator_gainprm[a, :2], (r, k), rtol=1e-12)


def test_a_gyro_scale_error_given_beside_an_imu_profile_is_the_one_taken():
    """Survivor S31 (eleventh set): ``--gyro-scale-error`` overridden by the ``--imu``
    profile's own entry when both are given. The explicit value wins over the profile,
    whose other error terms stay; every robot then has that scale error."""
    from ddmr_mj import run as run_cli
    from ddmr_mj.sensing.sensors import IMU_PROFILES

    parse = run_cli.build_parser().parse_args
    cfg = run_cli.run_config(parse(["eight", "--imu", "mpu6050", "--gyro-scale-error",
                                    "0.0125"]), None)
    assert cfg.sensors.gyro_scale_error == 0.0125
    profile = IMU_PROFILES["mpu6050"]
    assert profile["gyro_scale_error"] != 0.0125 and profile["gyro_misalignment_std"] > 0
    assert cfg.sensors.gyro_misalignment_std == profile["gyro_misalignment_std"]


def _flat(d: dict) -> dict:
    """A nested dict as {dotted key: value}."""
    from ddmr_mj.study.calibrate import flatten

    return dict(flatten(d))


@pytest.mark.parametrize("argv, changed", [
    (["--estimator", "ukf"], {"estimator": "ukf"}),
    (["--model", "hbe_robocar_contact"], {"model": "hbe_robocar_contact"}),
    (["--duration", "7.5"], {"duration": 7.5}),
    (["--seed", "9"], {"seed": 9}),
    (["--surface", "tile"], {"surface": "tile"}),
    (["--gyro-calibration"], {"gyro_calibration": True}),
    (["--highlevel", "frozen"], {"highlevel.method": "frozen"}),
    (["--gyro-scale-error", "0.0125"], {"sensors.gyro_scale_error": 0.0125}),
    (["--gate", "0.999"], {"gates.gyro_nis": pytest.approx(10.828, abs=1e-3),
                           "gates.accel_nis": pytest.approx(10.828, abs=1e-3)}),
    (["--uncertainty", "paper"], {"ranges.wheel_radius_asymmetry": 0.0,
                                  "ranges.motor_constant": 0.0, "ranges.resistance": 0.0}),
    (["--physics-dt", "0.0005"], {"physics_dt": 0.0005}),
    (["--perturb"], {"perturb": True, "disturbance": True}),
    (["--mass-scale", "1.1"], {"perturb": True, "factors.mass_scale": 1.1}),
    (["--inertia-scale", "0.9"], {"perturb": True, "factors.inertia_scale": 0.9}),
    (["--wheel-radius-scale", "1.02"], {"perturb": True, "factors.wheel_radius_scale": 1.02}),
    (["--wheel-radius-asymmetry", "0.01"], {"perturb": True,
                                            "factors.wheel_radius_asymmetry": 0.01}),
])
def test_each_run_option_sets_its_own_setting_and_no_other(argv, changed):
    """Every option of ``run`` that sets a number, a name or a switch lands in its own
    field of the run's configuration, with the value given, and changes nothing else
    (the class of survivor S02, eleventh set: an option's value sent to the wrong field)."""
    from ddmr_mj import run as run_cli
    from ddmr_mj.sim.config import as_dict
    from ddmr_mj.sim.options import factors_from_args

    parse = run_cli.build_parser().parse_args

    def config(extra):
        args = parse(["eight", *extra])
        return _flat(as_dict(run_cli.run_config(args, factors_from_args(args))))

    base, got = config([]), config(argv)
    if any(k.startswith("factors.") for k in changed):
        nominal = run_cli.run_config(parse(["eight"]), None)
        base = _flat(as_dict(dataclasses.replace(nominal, factors=PerturbationFactors())))
        base["perturb"] = False
    diff = {k: got.get(k) for k in set(base) | set(got) if got.get(k) != base.get(k)}
    assert diff == changed


@pytest.mark.parametrize("argv, changed", [
    (["--model", "hbe_robocar_contact"], {"model": "hbe_robocar_contact"}),
    (["--surface", "carpet"], {"surface": "carpet"}),
    (["--gyro-calibration"], {"gyro_calibration": True}),
    (["--imu", "mpu6050", "--gyro-scale-error", "-0.02"], {"sensors.gyro_scale_error": -0.02}),
    (["--gate", "0.99"], {"gates.gyro_nis": pytest.approx(6.635, abs=1e-3),
                          "gates.accel_nis": pytest.approx(6.635, abs=1e-3)}),
    (["--uncertainty", "paper"], {"ranges.wheel_radius_asymmetry": 0.0,
                                  "ranges.motor_constant": 0.0, "ranges.resistance": 0.0}),
    (["--physics-dt", "0.0005"], {"physics_dt": 0.0005}),
])
def test_each_study_option_sets_its_own_setting_and_no_other(argv, changed):
    """The same for ``montecarlo``: each option of every robot's configuration lands in
    its own field and changes nothing else."""
    from ddmr_mj.sim.config import as_dict
    from ddmr_mj.study import montecarlo

    parse = montecarlo.build_parser().parse_args

    def config(extra):
        return _flat(as_dict(montecarlo.base_config(parse(["eight", "--runs", "2",
                                                           *extra]))))

    base, got = config([]), config(argv)
    diff = {k: got.get(k) for k in set(base) | set(got) if got.get(k) != base.get(k)}
    assert diff == changed


@pytest.mark.parametrize("quantum", ["gyro_quantum", "accel_quantum"])
def test_an_imu_with_one_error_term_alone_has_that_term_applied(quantum):
    """Survivor E12 (fifth set): an IMU whose only error is the accelerometer's quantum
    taken as error-free, so that its readings were not quantised. With each quantum as the
    only error term, the loop's readings of that sensor are whole multiples of it."""
    step = 0.05 if quantum == "accel_quantum" else 0.01
    cfg = RunConfig(sensors=SensorConfig.ideal(**{quantum: step}), duration=2.0)
    assert cfg.sensors.imu_errors
    from ddmr_mj.sim.simulation import run

    tr = run(eight(), cfg).trace
    read = (tr.accel_y if quantum == "accel_quantum" else tr.gyro)[0, 1:]
    assert np.ptp(read) > 2 * step  # it moved
    np.testing.assert_allclose(read / step, np.round(read / step), rtol=0, atol=1e-9)


def test_a_studys_file_made_a_link_is_no_longer_the_studys(tmp_path):
    """Survivor E25 (fifth set): a study's own file replaced by a link to a copy of it
    counted as the study's own (its bytes hash the same), so that a new study would
    replace the link and the file behind it stays the user's. Any link is foreign."""
    import hashlib
    import json

    from ddmr_mj.study.outputs import MANIFEST, STUDY_KIND, foreign_entry

    out = tmp_path / "study"
    out.mkdir()
    files = {}
    for name, text in (("summary.json", json.dumps({"kind": STUDY_KIND})), ("runs.csv", "a\n")):
        (out / name).write_text(text)
        files[name] = hashlib.sha256(text.encode()).hexdigest()
    (out / MANIFEST).write_text(json.dumps({"kind": STUDY_KIND, "files": files}))
    assert foreign_entry(out) is None
    copy = tmp_path / "mine.csv"
    copy.write_text("a\n")
    (out / "runs.csv").unlink()
    (out / "runs.csv").symlink_to(copy)
    assert foreign_entry(out) == "runs.csv"


def test_a_stored_chunk_is_taken_only_for_the_very_seeds_it_holds(tmp_path):
    """Survivor E26 (fifth set): a stored chunk of other seeds taken when its robot count
    matched (a chunk is filed by its first and last seed, which two seed lists share).
    The store gives back a chunk for its own seeds only, and the trace it stored."""
    from ddmr_mj.model.perturbation import PerturbationFactors
    from ddmr_mj.study.chunks import ChunkResult, ChunkStore

    store = ChunkStore(tmp_path / "c", {"kind": "test"}, resume=False)
    tr = Trace.empty(3, 2, 1, 0.02, 0.02, np.zeros((3, 3)), {"true_pose": (3,)}, None)
    tr.true_pose[:] = 7.0
    store.save(ChunkResult("ekf", [0, 2, 3], tr, [PerturbationFactors()] * 3, 1.0))
    assert store.load("ekf", [0, 1, 3]) is None
    got = store.load("ekf", [0, 2, 3])
    assert got.seeds == [0, 2, 3]
    np.testing.assert_array_equal(got.trace.true_pose, tr.true_pose)


def test_a_stored_chunk_reads_back_every_field_it_was_saved_with(tmp_path):
    """A chunk's trace through the store is the trace saved: each array, the steps done,
    and whether it stopped (None for a finished chunk, its words for a stopped one), its
    robots' factors and wall time."""
    from ddmr_mj.model.perturbation import PerturbationFactors
    from ddmr_mj.study.chunks import ChunkResult, ChunkStore

    store = ChunkStore(tmp_path / "c", {"kind": "test"}, resume=False)
    rng = np.random.default_rng(3)
    factors = [PerturbationFactors(mass_scale=1.1), PerturbationFactors(com_offset=(0.1, 0, 0))]
    for seeds, stopped in (([0, 1], None), ([2, 3], "interrupted at t = 0.020 s")):
        tr = Trace.empty(2, 2, 1, 0.02, 0.02, np.zeros((3, 3)),
                         {"true_pose": (3,), "nis": (2,)}, None)
        tr.true_pose[:] = rng.standard_normal(tr.true_pose.shape)
        tr.nis[:] = np.nan
        tr.n_done, tr.stopped = 1 if stopped else 2, stopped
        store.save(ChunkResult("ekf", seeds, tr, factors, 1.5))
        got = store.load("ekf", seeds)
        assert got.trace.stopped == stopped and got.trace.n_done == tr.n_done
        for f in Trace.arrays():
            a, b = getattr(got.trace, f.name), getattr(tr, f.name)
            assert (a is None) == (b is None), f.name
            if a is not None:
                np.testing.assert_array_equal(a, b, err_msg=f.name)
        assert got.factors == factors and got.wall_s == 1.5


# ------------------------------------------------ the seventh hand-written set's survivors


def test_the_spins_reference_heading_errs_independently_at_each_reading():
    """Survivor L01 (seventh set): the reference heading's error at a spin's start reused
    at its end, so that the two cancel and the calibration looks ten times better than a
    reference of 1 mrad allows. Each spin's measured turn is the true one plus the end's
    error less the start's, four independent draws of the calibration's own stream."""
    from ddmr_mj.model import gyrocal
    from ddmr_mj.model.perturbation import SeedStreams, perturb

    cfg = RunConfig(perturb=True, seed=7, gyro_calibration=True)
    got = gyrocal.calibrate_gyro(cfg)
    model = perturb(cfg.robot_factors(), cfg.model, cfg.physics_dt).model
    own = SeedStreams._of(np.random.SeedSequence([gyrocal.GYRO_CALIBRATION_ENTROPY, 7]))
    ref = own.perturbation.standard_normal(4) * gyrocal.REFERENCE_STD_RAD
    for i, sign in enumerate((1.0, -1.0)):
        yaw, _ = gyrocal.spin(model, sign)
        assert got.turned_rad[i] == pytest.approx(
            (yaw[-1] + ref[2 * i + 1]) - (yaw[0] + ref[2 * i]), rel=0, abs=1e-12)
        assert abs(ref[2 * i + 1] - ref[2 * i]) > 1e-5  # the two errors do not cancel


def _umbmark_with(monkeypatch, true_xy, est_xy, calls=None, **kwargs):
    """UMBmark's measures on a faked batch: each run's true and estimated paths given;
    ``calls``, if a list, receives each batch's (side, clockwise, disturbance, seeds)."""
    from ddmr_mj.study import umbmark

    class FakeTrace:
        stopped = None

        def __init__(self, true, est):
            n, m = true.shape[:2]
            self.true_pose = np.concatenate([true, np.zeros((n, m, 1))], axis=-1)
            self.est_pose = np.concatenate([est, np.zeros((n, m, 1))], axis=-1)

    class FakeResult:
        def __init__(self, trace):
            self.trace = trace

    def fake(traj, cfg, seeds, nthread=0):
        if calls is not None:
            calls.append((traj.side, traj.clockwise, cfg.disturbance, list(seeds)))
        return FakeResult(FakeTrace(np.asarray(true_xy, float), np.asarray(est_xy, float)))

    monkeypatch.setattr(umbmark, "run_batch", fake)
    return umbmark.bidirectional_square(**{"runs": 2, **kwargs})


def test_umbmarks_return_error_is_true_minus_calculated_and_its_worst_is_a_distance(
        monkeypatch):
    """Survivors L10 and L11 (seventh set): the return error taken as estimated minus true
    (its centre of gravity mirrored, Borenstein and Feng's eps = true - calculated), and a
    run's worst estimation error over x alone (a run lost sideways never counted lost)."""
    true = [[[0.0, 0.0], [0.0, 0.0], [0.10, 0.02]], [[0.0, 0.0], [0.0, 0.0], [0.30, 0.04]]]
    est = [[[0.0, 0.0], [0.0, 0.7], [0.0, 0.0]], [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]]
    out = _umbmark_with(monkeypatch, true, est)
    for d in out.values():
        np.testing.assert_allclose(d.eps, [[0.10, 0.02], [0.30, 0.04]], rtol=0, atol=1e-15)
        np.testing.assert_allclose(d.centre, [0.20, 0.03], rtol=1e-12)
        np.testing.assert_allclose(d.worst, [0.7, np.hypot(0.30, 0.04)], rtol=1e-12)
        assert d.lost() == 1


def test_umbmark_runs_the_robots_it_is_given_both_ways(monkeypatch):
    """Survivor S13 (eleventh set): UMBmark's robots seeds 0..runs-1 whatever its
    ``seed``. Each direction runs the robots seed..seed+runs-1, on a square of the side
    asked, clockwise first, with the disturbance on."""
    calls = []
    still = np.zeros((3, 2, 2))
    _umbmark_with(monkeypatch, still, still, calls, runs=3, side=2.0, seed=7)
    assert calls == [(2.0, True, True, [7, 8, 9]), (2.0, False, True, [7, 8, 9])]


def test_a_plugins_error_names_its_innermost_line_outside_the_package(tmp_path):
    """Survivor L13 (seventh set): the plugin's error named at the outermost frame outside
    the package (the caller's), not the innermost (the line that raised, in a helper of the
    plugin)."""
    import importlib.util

    from ddmr_mj.core.divergence import plugin_frame

    src = tmp_path / "myplugin.py"
    src.write_text("def step():\n    return helper()\n\n\ndef helper():\n"
                   "    raise ValueError('broken')\n")
    spec = importlib.util.spec_from_file_location("myplugin", src)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    with pytest.raises(ValueError) as info:
        mod.step()
    assert plugin_frame(info.value) == f" ({src}:6 in helper)"


def test_a_file_an_included_file_includes_is_in_the_calibrations_key(tmp_path):
    """Survivor L16 (seventh set): an include of an include not followed, so that an edit
    to it left the old calibration accepted."""
    from ddmr_mj.core.files import mjcf_files
    from ddmr_mj.model.robot import model_sha256

    (tmp_path / "top.xml").write_text('<mujoco><include file="mid.xml"/></mujoco>')
    (tmp_path / "mid.xml").write_text('<mujoco><include file="leaf.xml"/></mujoco>')
    (tmp_path / "leaf.xml").write_text('<mujoco><include file="deep.xml"/></mujoco>')
    (tmp_path / "deep.xml").write_text('<mujoco><option timestep="0.001"/></mujoco>')
    assert mjcf_files(tmp_path / "top.xml") == [tmp_path / f for f in
                                                 ("mid.xml", "leaf.xml", "deep.xml")]
    before = model_sha256(tmp_path / "top.xml")
    (tmp_path / "deep.xml").write_text('<mujoco><option timestep="0.002"/></mujoco>')
    assert model_sha256(tmp_path / "top.xml") != before


def test_an_input_that_reports_no_size_is_still_cut_off_past_its_limit():
    """Survivor L17 (seventh set): an input read up to its limit, not one byte past it, so
    that a file reporting a size of 0 (as /proc's do) but holding more than the limit was
    read cut short, silently, instead of refused."""
    from ddmr_mj.core.exits import UsageError
    from ddmr_mj.core.files import read_input

    path = "/proc/self/maps"
    assert Path(path).stat().st_size == 0 and len(Path(path).read_bytes()) > 64
    with pytest.raises(UsageError, match="larger than"):
        read_input(path, "input", limit=64)
    assert len(read_input(path, "input", limit=1 << 20)) > 64


def test_a_contact_exclude_follows_both_of_its_renamed_bodies(tmp_path):
    """Survivor L20 (seventh set): a contact exclude's second body left at its old name
    after a rename (the model then fails to compile, or excludes the wrong pair)."""
    from test_urdf import CAR, CAR_FILE

    from ddmr_mj.model.robot import load_model

    text = CAR.replace("  <tendon>", '  <contact><exclude body1="car" body2="left wheel"/>'
                                      '</contact>\n  <tendon>')
    (tmp_path / "car.xml").write_text(text)
    (tmp_path / "car.robot.toml").write_text(CAR_FILE)
    model = load_model(tmp_path / "car.xml")
    pair = (model.body("chassis").id << 16) + model.body("wheel_l").id
    assert pair in set(model.exclude_signature.tolist())



def test_the_paths_panels_median_robot_is_the_upper_middle_for_an_even_count():
    """Survivor L32 (seventh set): the lower of the two middle robots taken for an even
    count, where the docstring (and the panel's caption) say the upper."""
    from ddmr_mj.study.outputs import paths_shown

    shown, median = paths_shown(np.array([4.0, 1.0, 3.0, 2.0]))
    assert median == 2  # RMS 3.0, the upper of the middle pair (2.0, 3.0)
    assert paths_shown(np.array([5.0, 1.0, 3.0]))[1] == 2  # odd: the middle one
    assert set(shown.tolist()) == {0, 1, 2, 3}


def test_a_runs_control_steps_are_its_duration_rounded_and_its_end_warned_of_past_the_path():
    """Survivors N36 and N37 (eighth set): 0.58 s is 29 control steps of 20 ms (0.58 / 0.02
    is 28.999999999999996 in floating point: truncating loses one); a run exactly as long
    as its path is not warned of, one period longer is."""
    from ddmr_mj.control.trajectories import eight
    from ddmr_mj.sim.size import control_steps, past_the_end

    assert 0.58 / 0.02 < 29
    assert control_steps(eight(), RunConfig(duration=0.58)) == 29
    traj = eight()
    n = round(traj.duration / 0.02)
    assert past_the_end(traj, RunConfig(duration=n * 0.02)) is None
    assert past_the_end(traj, RunConfig(duration=(n + 1) * 0.02)).startswith(
        "warning: the run lasts")


def test_the_rms_estimation_error_and_the_nees_average_weigh_what_they_say():
    """The RMS estimation error is over every sample, the start's included (an error of
    3 mm at t = 0, 4 mm after it: RMS sqrt((9 + 5 x 16) / 6) mm), and the NEES averaged per
    step over the robots is their mean (three robots 1, 2, 9: 4, where the median is 2)."""
    n = 6
    ref = np.zeros((n, 3))
    tr = Trace.empty(1, n - 1, 1, 0.02, 0.02, ref, {"true_pose": (3,), "est_pose": (3,),
                                                    "p_pose": (3, 3), "voltage": (4,)}, None)
    tr.est_pose[0, :, 0] = [0.003, 0.004, 0.004, 0.004, 0.004, 0.004]
    tr.p_pose[:] = np.eye(3)
    fig = metrics.tracking_metrics(tr)
    assert fig["rms_estimation_error_m"][0] == pytest.approx(
        1e-3 * math.sqrt((9 + 5 * 16) / 6), rel=1e-12)
    out = metrics.nees_summary(np.array([[1.0, 1.0], [2.0, 2.0], [9.0, 9.0]]), dof=3)
    assert out["average_nees"] == pytest.approx(4.0, rel=1e-12)
    lo, hi = out["bounds_95"]
    assert out["fraction_of_time_within_bounds"] == float(lo <= 4.0 <= hi) and lo < 2.0 < hi


def test_a_diverged_robots_status_names_the_time_of_its_step():
    """A robot found diverged at high-level step 7 of a 20 ms run is diverged at
    t = 0.140 s (its step's instant, not a low-level tick's), with the reason."""
    from ddmr_mj.study.outputs import status_of

    tr = Trace.empty(2, 10, 2, 0.02, 0.01, np.zeros((11, 3)), {"true_pose": (3,)}, None)
    tr.diverged_at[:] = [-1, 7]
    tr.diverged_why[:] = ["", "the estimator's pose is not finite"]
    assert status_of(tr, 0) == "ok"
    assert status_of(tr, 1) == "diverged at t = 0.140 s (the estimator's pose is not finite)"


def test_the_desired_paths_dashes_are_their_length_and_their_gaps_apart():
    """A straight 1 m path as dashes of 5 cm every 9 cm (4 cm gaps): 12 dashes, each 5 cm
    long on the line (the last cut at the end), starting at 0, 0.09, 0.18, ... m."""
    from ddmr_mj.outputs.blueprint import DASH_M, GAP_M, dashes

    xy = np.column_stack([np.linspace(0.0, 1.0, 101), np.zeros(101)])
    got = dashes(xy)
    starts = [d[0, 0] for d in got]
    np.testing.assert_allclose(starts, np.arange(0.0, 1.0, DASH_M + GAP_M), atol=1e-12)
    assert len(got) == 12 and (DASH_M, GAP_M) == (0.05, 0.04)
    for d in got[:-1]:
        assert d[-1, 0] - d[0, 0] == pytest.approx(DASH_M, abs=1e-12)
        assert np.all(d[:, 1] == 0.0) and np.all(np.diff(d[:, 0]) > 0)


def test_the_dashes_are_each_dash_cut_from_the_path_on_its_own():
    """The vectorised dashes against the definition, one dash at a time: its two ends and
    the path's samples strictly between them, on a wandering path that stops (repeated
    samples, so equal arc lengths) and on one shorter than a dash."""
    from ddmr_mj.outputs.blueprint import DASH_M, GAP_M, dashes

    def one_at_a_time(xy):
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
        out = []
        for a in np.arange(0.0, s[-1], DASH_M + GAP_M):
            b = min(a + DASH_M, s[-1])
            at = np.concatenate([[a], s[(s > a) & (s < b)], [b]])
            out.append(np.column_stack([np.interp(at, s, xy[:, 0]), np.interp(at, s, xy[:, 1])]))
        return out

    rng = np.random.default_rng(5)
    wander = np.repeat(np.cumsum(rng.normal(scale=0.02, size=(400, 2)), axis=0), 2, axis=0)
    for xy in (wander, np.array([[0.0, 0.0], [0.03, 0.01]])):
        got, want = dashes(xy), one_at_a_time(xy)
        assert len(got) == len(want) > 0
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(g, w)


def test_the_strips_handed_to_rerun_are_the_column_it_makes_of_them():
    """The recording's Arrow strips against Rerun's own conversion of the same strips, a
    list of arrays (strips of 2, 3 and 5 points; and one strip)."""
    from rerun.components import LineStrip3DBatch

    from ddmr_mj.outputs.blueprint import strip_array

    pts = np.random.default_rng(1).normal(size=(10, 3))
    for counts in ([2, 3, 5], [10]):
        cut = np.split(pts, np.cumsum(counts)[:-1])
        assert strip_array(pts, np.array(counts)).equals(
            LineStrip3DBatch(cut).as_arrow_array())


def test_progress_off_a_terminal_is_one_line_at_each_tenth_of_the_work():
    """Off a terminal (a log file, CI) a long job prints one line at 10%, 20%, ... 100%
    of its work, however finely it reports."""
    import io

    from ddmr_mj.core.progress import Progress

    class Log(io.StringIO):
        def isatty(self):
            return False

    log = Log()
    bar = Progress(200.0, "s simulated", "eight", delay=0.0, stream=log)
    for done in np.linspace(0.0, 200.0, 801):
        bar.update_to(float(done))
    bar.close()
    lines = log.getvalue().splitlines()
    assert [ln.split(": ", 1)[1].split("%")[0] for ln in lines] == [
        str(10 * k) for k in range(1, 11)]
    assert lines[0].startswith("eight: 10% (20 of 200 s simulated")


def test_a_calibrated_gyros_filter_trusts_its_scale_to_the_calibrations_residual():
    """With ``gyro_calibration`` the filter's prior std of the gyro scale is the spin
    calibration's residual, 2e-4 (its variance 4e-8 in P), not the IMU profile's 1%."""
    from ddmr_mj.estimation import GYRO_SCALE
    from ddmr_mj.model import gyrocal
    from ddmr_mj.sim.setup import prepare

    cfg = RunConfig(gyro_calibration=True, duration=1.0)
    assert gyrocal.believed_sensors(cfg).gyro_scale_std == gyrocal.RESIDUAL_STD == 2e-4
    nav = prepare(eight(), cfg).nav
    assert nav.p0_diag[GYRO_SCALE] == pytest.approx(4e-8, rel=1e-12)
    plain = prepare(eight(), RunConfig(duration=1.0)).nav
    assert plain.p0_diag[GYRO_SCALE] == pytest.approx(1e-4, rel=1e-12)


def test_the_disturbance_is_its_documented_first_order_recursion_on_its_stream():
    """The disturbance torque of period dt: the stream's (n, wheels) white draws w, then
    the start state x_-1 ~ N(0, std) per wheel; row k = a x_(k-1) + w_k sqrt(1 - a^2) std
    with a = exp(-2 pi f_c dt): row 0 is already one step of the filter past the start."""
    cfg = DisturbanceConfig()
    dt, n = 0.01, 50
    got = cfg.sample(np.random.default_rng(4), n, dt, wheels=4)
    rng = np.random.default_rng(4)
    a = math.exp(-2 * math.pi * cfg.cutoff_hz * dt)
    w = rng.standard_normal((n, 4)) * (cfg.std_nm * math.sqrt(1 - a * a))
    x = rng.standard_normal(4) * cfg.std_nm
    for k in range(n):
        x = a * x + w[k]
        np.testing.assert_allclose(got[k], x, rtol=1e-15, atol=0)
