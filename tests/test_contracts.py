"""Contracts of the loop, the filters and the writers, each stated physically.

Each test names the bug it is there to catch; each was seen to fail with that bug put in.
"""

import dataclasses
import importlib.util
import math
import types
from pathlib import Path

import numpy as np
import pytest

from ddmr_mj.control import lowlevel
from ddmr_mj.control.trajectories import eight
from ddmr_mj.core import exits
from ddmr_mj.core import options as ddmr_io
from ddmr_mj.core.numbers import ScalarOps
from ddmr_mj.estimation import make_estimator
from ddmr_mj.model.calibration import Calibration
from ddmr_mj.model.perturbation import PerturbationFactors
from ddmr_mj.outputs import recording
from ddmr_mj.sensing.sensors import Encoders, SensorConfig, counts_per_wheel_rev
from ddmr_mj.sim.plant import SinglePlant
from ddmr_mj.sim.robots import Streams
from ddmr_mj.sim.setup import prepare
from ddmr_mj.sim.simulation import RunConfig, closed_loop, run
from ddmr_mj.study.metrics import nees


def test_the_loops_gyro_is_the_true_yaw_rate_plus_the_pre_drawn_noise(model):
    """Bug: gyro noise and bias never added in the loop (the sensor tests see only the
    generator). The ideal IMU: white noise and bias only (the MPU-6050's scale,
    misalignment and ADC have their own tests, in test_imu_and_actuators)."""
    cfg = RunConfig(estimator="truth", duration=4.0, seed=5, sensors=SensorConfig.ideal())
    setup = prepare(eight(), cfg)
    streams = Streams.draw(setup, cfg, [cfg.seed])
    tr = closed_loop(setup, cfg, SinglePlant(model), streams)
    yaw = tr.true_pose[0, :, 2]
    rate = np.angle(np.exp(1j * np.diff(yaw))) / setup.ts  # mean true yaw rate per period
    np.testing.assert_allclose(tr.gyro[0, 1:] - rate, streams.gyro_noise[0, 1:], rtol=0,
                               atol=1e-12)
    assert np.std(streams.gyro_noise[0]) > 1e-4  # the stream is not zero
    # At the start, before any motion, the IMU reads its own first noise samples alone.
    assert tr.gyro[0, 0] == streams.gyro_noise[0, 0]
    assert tr.accel_y[0, 0] == streams.accel_noise[0, 0]


def test_the_recorded_commands_and_speeds_are_the_ones_the_loop_used():
    # Each low-level period's commanded side speeds are eq. 23 of that high-level step's
    # (v, omega); each measured side speed is a whole number of counts per wheel, averaged
    # over a side's two wheels, per period; and the progress callback gets the trace that
    # the run returns, filled up to its step.
    seen = {}

    def progress(j, trace):
        seen[j] = (trace, trace.true_pose[0, j].copy())

    res = run(eight(), RunConfig(estimator="ekf", duration=2.0, perturb=True, seed=3),
              progress=progress)
    tr, setup = res.trace, res.setup
    per, l_eff = setup.per_hl, setup.calib.effective_half_track
    steps = tr.v_cmd.shape[1] // per  # the high-level steps that drove the wheels
    v, w = (np.repeat(tr.command[0, :steps, i], per) for i in (0, 1))
    c_r, c_l = tr.v_cmd[0, :, 0], tr.v_cmd[0, :, 1]
    np.testing.assert_allclose((c_r + c_l) / 2, v, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose((c_r - c_l) / (2 * l_eff), w, rtol=1e-12, atol=1e-12)
    assert np.abs(tr.command[0, :steps, 0]).max() > 0.05
    enc = Encoders(counts_per_wheel_rev(res.config.sensors, setup.params))
    counts = tr.v_meas[0] * setup.t_ll / (enc.resolution * setup.calib.effective_wheel_radius)
    np.testing.assert_allclose(2 * counts, np.round(2 * counts), rtol=0, atol=1e-6)
    assert np.abs(counts).max() > 10
    assert sorted(seen) == [0, 50] and all(t is tr for t, _ in seen.values())
    for j, (_, pose) in seen.items():
        np.testing.assert_array_equal(pose, tr.true_pose[0, j])


def test_the_recorded_side_speeds_are_each_sides_own_and_what_the_low_level_law_read():
    """Bug: the trace's measured side speeds stored as (left, right). On a turning robot
    (the eight's start bends left) each side's measured speeds over a high-level step
    add up to that side's encoder displacement of the step (the speed over the low-level
    period ending at tick k is recorded at k, so step j's are ticks (j-1)per+1 .. j per);
    and the low-level law, fed the recorded measured and commanded speeds in order,
    gives the recorded voltages of the right and the left wheels."""
    from ddmr_mj.control.controllers import LOW_LEVEL

    cfg = RunConfig(estimator="ekf", duration=2.0, perturb=True, seed=3)
    res = run(eight(), cfg)
    tr, setup = res.trace, res.setup
    per, t_ll = setup.per_hl, setup.t_ll
    v_meas = tr.v_meas[0]
    n = tr.enc_disp.shape[1] - 1
    for j in range(1, n):
        np.testing.assert_allclose(v_meas[(j - 1) * per + 1: j * per + 1].sum(axis=0) * t_ll,
                                   tr.enc_disp[0, j], rtol=1e-9, atol=1e-12)
    assert np.abs(tr.enc_disp[0, 1:, 0] - tr.enc_disp[0, 1:, 1]).max() > 1e-4  # it turns
    low = LOW_LEVEL[cfg.low_level_controller].build(False)(setup, cfg, 1, ScalarOps)
    idx = setup.index
    for k in range(v_meas.shape[0]):
        u_r, u_l = low.step_sides(*v_meas[k], *tr.v_cmd[0, k])
        assert (u_r, u_l) == (tr.voltage[0, k, idx.right[0]], tr.voltage[0, k, idx.left[0]]), k


@pytest.mark.parametrize("exc,word", [(KeyboardInterrupt, "interrupted"),
                                      (exits.Terminated, "terminated")])
def test_an_interrupted_loop_says_when_and_keeps_the_exception(exc, word, raise_at_call, model):
    # Ctrl-C (KeyboardInterrupt) or SIGTERM (exits.Terminated) in the middle of the
    # physics: the trace says which and when (the last completed high-level step), keeps
    # the exception to re-raise, and cuts to exactly the steps done.
    cfg = RunConfig(estimator="ekf", duration=3.0)
    setup = prepare(eight(), cfg)
    raise_at_call(SinglePlant, 123, exc)
    tr = closed_loop(setup, cfg, SinglePlant(model), Streams.draw(setup, cfg, [0]),
                     compiled=False)
    # Call 123 is the 3rd low-level period of high-level step 61 (t = 1.22 s): step 61's
    # sample is recorded, its physics not done.
    assert tr.n_done == 61 and tr.stopped == f"{word} at t = 1.220 s"
    assert type(tr.interrupt) is exc
    cut = tr.truncated()
    assert cut.true_pose.shape[1] == 62 and cut.voltage.shape[1] == 122


@pytest.mark.parametrize("exc,word", [(KeyboardInterrupt, "interrupted"),
                                      (exits.Terminated, "terminated")])
def test_the_compiled_loop_is_interrupted_between_its_chunks(exc, word, model, monkeypatch):
    # The compiled loop runs 50 control steps a call (to the next progress point); Ctrl-C
    # or SIGTERM during one is raised when it returns: here after its third, which ends
    # at step 100 (t = 2 s), whose sample is recorded.
    from ddmr_mj.sim import compiled_loop

    chunk, calls = compiled_loop.single_chunk, []

    def interrupted(*args):
        out = chunk(*args)
        calls.append(out[1])
        if len(calls) == 3:
            raise exc()
        return out

    monkeypatch.setattr(compiled_loop, "single_chunk", interrupted)
    cfg = RunConfig(estimator="ekf", duration=3.0)
    setup = prepare(eight(), cfg)
    tr = closed_loop(setup, cfg, SinglePlant(model), Streams.draw(setup, cfg, [0]))
    assert calls == [0, 50, 100]
    assert tr.n_done == 50 and tr.stopped == f"{word} at t = 1.000 s"
    assert type(tr.interrupt) is exc
    cut = tr.truncated()
    assert cut.true_pose.shape[1] == 51 and cut.voltage.shape[1] == 100
    np.testing.assert_array_equal(cut.voltage[0, -1] != 0.0, True)


def test_a_run_given_a_calibration_uses_it():
    # calibrate() drives the robot with trial calibrations through run(calib=...).
    trial = dataclasses.replace(Calibration.load(), effective_half_track=0.3)
    res = run(eight(), RunConfig(estimator="truth", duration=0.2), calib=trial)
    assert res.setup.calib is trial and res.setup.nav.half_track == 0.3


def test_the_filters_encoder_variance_is_one_count_quantisation(params, calib):
    """Bug: the encoder variance computed without the gear ratio (a factor 900)."""
    setup = prepare(eight(), RunConfig(duration=1.0))
    counts_per_wheel_rev = 650 * params.gear  # the MJCF's 650 counts per motor turn x 30
    assert counts_per_wheel_rev == 19500 == params.encoder_counts_per_wheel_rev
    q = 2 * math.pi / counts_per_wheel_rev  # rad of wheel per count
    # abs=0: the variance is 9e-12 m^2, below pytest.approx's default absolute tolerance
    # (1e-12), which let a factor 12/13 pass before.
    assert setup.nav.enc_var == pytest.approx((calib.effective_wheel_radius * q) ** 2 / 12,
                                              rel=1e-12, abs=0)


def test_a_perturbed_wheel_radius_is_learnt_only_through_the_accelerometer():
    """Bug: the accelerometer update removed (R x 1e12). The wheel-radius scale s is
    observable only through the centripetal acceleration s v_enc omega.

    Measured on the default robot, the explicit tyre, a robot with a 4% larger
    wheel on the eight: the EKF's s reaches 1.0491 after one lap and 1.0403 after three
    (MuJoCo's contact: 1.0081 and 1.0126, its chassis vibration, 0.12 m/s^2, dwarfing the
    0.034 m/s^2 signal; the tyre's is 3e-4 m/s^2). Bounds: s moves by the measured 0.0491
    within a factor 1.5 either way; without the accelerometer it stays at the prior, 1,
    exactly."""
    factors = PerturbationFactors(wheel_radius_scale=1.04)
    res = run(eight(), RunConfig(estimator="ekf", factors=factors, perturb=True,
                                 disturbance=False))
    tr = res.trace

    def replay(accel_scale: float):
        nav = res.setup.nav
        if accel_scale != 1.0:
            nav = type(nav)(**{**vars(nav), "accel_var": nav.accel_var * accel_scale})
        # From the pose the loop starts the filter at: the reference's first, which the
        # pose read back from MuJoCo differs from by 1 ulp.
        est = make_estimator("ekf", nav, res.setup.ref.pose[:1], ScalarOps)
        for j in range(1, len(tr.t_hl)):
            pose, _ = est.step(*tr.enc_disp[:, j].T, tr.gyro[:, j], tr.accel_y[:, j],
                               tr.true_pose[:, j])
        return est, pose

    est, pose = replay(1.0)
    np.testing.assert_array_equal(pose, tr.est_pose[:, -1])  # the replay is the run
    assert 1.0 + 0.0491 / 1.5 < est.x[0, 5] < 1.0 + 1.5 * 0.0491
    deaf, _ = replay(1e12)
    assert abs(deaf.x[0, 5] - 1.0) < 1e-9


def test_nees_of_a_hand_built_case():
    """Bug: NEES with the inverse of P left out."""
    e = np.array([0.1, -0.2, 0.05])
    p = np.diag([0.01, 0.04, 0.0025])  # each error is one standard deviation
    trace = types.SimpleNamespace(
        est_pose=np.stack([np.zeros(3), e])[None], true_pose=np.zeros((1, 2, 3)),
        p_pose=np.stack([np.eye(3), p])[None])
    np.testing.assert_allclose(nees(trace), [[3.0]], rtol=1e-12)


def test_a_high_level_period_that_is_not_a_multiple_of_the_low_level_is_refused():
    """Bug: the check removed: 3 ms / 20 ms would then run silently at 18 ms."""
    with pytest.raises(ValueError, match="whole multiple of the low-level"):
        prepare(eight(), RunConfig(duration=1.0, low_level_period=0.003))


def test_anti_windup_holds_the_integrators_at_the_limit_while_the_wheel_moves(params,
                                                                              calib):
    """Bug: the hold with the feedback term's sign flipped. At standstill that term is
    zero, so the test drives at 0.2 m/s and asks for far more."""
    design = lowlevel.design(params, calib)
    ctl = lowlevel.IntegralLqr(design, 0.01, 1)
    v = np.array([[0.2, 0.2]])
    held = 0
    for _ in range(50):
        u = ctl.step(v, np.array([[1.0, 1.0]]))
        next_u = -(v @ ctl.k_v.T) - ctl.xi @ ctl.k_xi.T  # what the integrators now ask
        # At the limit to rounding: held integrators reproduce it within an ulp or two
        # (12 - 1.8e-15 V with numpy 2.4), not necessarily exactly.
        if np.allclose(np.abs(u), design.voltage_limit, rtol=1e-12, atol=0):
            held += 1
            # Held where they reproduce the limit at this speed, not beyond it.
            np.testing.assert_allclose(np.abs(next_u), design.voltage_limit, rtol=1e-12)
    assert held >= 30  # measured: 40 of the 50 periods saturate


def test_without_anti_windup_the_integrators_keep_every_periods_error(params, calib):
    """The comparison switch of experiments/saturation.py: with ``anti_windup=False`` the
    integrators add T (v - v*) every period even while the voltage is clipped."""
    design = lowlevel.design(params, calib)
    ctl = lowlevel.IntegralLqr(design, 0.01, 1, anti_windup=False)
    v = np.array([[0.2, 0.2]])
    for k in range(1, 51):
        u = ctl.step(v, np.array([[1.0, 1.0]]))
        np.testing.assert_allclose(ctl.xi, [[-0.8 * 0.01 * k] * 2], rtol=1e-12)
    assert np.all(u == design.voltage_limit)


def test_a_saturating_step_recovers_at_once_with_anti_windup_and_late_without():
    """experiments/saturation.py: 1.3 m/s asked for 2.5 s (beyond the 1.12 m/s no-load
    rim speed), then 0.3 m/s. Measured on the default robot, the explicit tyre:
    the wheels reach 1.0965 m/s; with the hold, the voltage leaves the limit after the
    period of the drop (10 ms; on MuJoCo's contact within it) and the speed settles
    to 2% in 0.39 s; without it, the voltage stays at the limit 0.63 s (the wound-up
    integrators unwinding) and settles in 1.02 s. Bounds: one period with the hold; 1.5x
    either way of the measurement without it."""
    spec = importlib.util.spec_from_file_location(
        "saturation", Path(__file__).parents[1] / "experiments" / "saturation.py")
    saturation = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(saturation)
    held, _ = saturation.measure(True)
    wound, _ = saturation.measure(False)
    assert held["speed_reached_mps"] == pytest.approx(1.0965, abs=0.005)  # the motors' reach
    assert held["time_at_limit_after_drop_s"] <= 0.01
    assert held["settling_time_after_drop_s"] <= 1.5 * 0.39
    assert 0.63 / 1.5 <= wound["time_at_limit_after_drop_s"] <= 0.63 * 1.5
    assert wound["settling_time_after_drop_s"] >= 1.02 / 1.5


@pytest.mark.parametrize("writer", ["json", "rrd"])
def test_a_write_cut_short_leaves_the_old_file(tmp_path, failing_writes, writer):
    """Bug: atomic writes replaced by direct writes (the "no .tmp left" assertions pass
    trivially then)."""
    path = tmp_path / ("s.json" if writer == "json" else "r.rrd")
    path.write_bytes(b"the previous, complete file")

    def cut(fh, data):
        fh.write(data[: len(data) // 2])
        raise KeyboardInterrupt  # cut off half-way

    failing_writes(cut)
    with pytest.raises(KeyboardInterrupt):
        if writer == "json":
            ddmr_io.atomic_write_text(path, '{"new": true}\n')
        else:
            out = recording.Output(path)
            out.rec.log("x", recording.rr.Points3D([[0, 0, 0]]))
            out.close()
    assert path.read_bytes() == b"the previous, complete file"
    assert [p.name for p in tmp_path.iterdir()] == [path.name]


# ------------------------------------------- bugs a snapshot of the output caught alone


def test_eq_23_wheel_speeds():
    """Bug: eq. 23 with 2 L omega. V_R = v + L w, V_L = v - L w: their mean is v and their
    difference over the track 2 L is the yaw rate w."""
    from ddmr_mj.core.kinematics import wheel_speeds

    v_r, v_l = wheel_speeds(0.1, 0.5, 0.15)
    assert (v_r + v_l) / 2 == pytest.approx(0.1, rel=1e-15)
    assert (v_r - v_l) / (2 * 0.15) == pytest.approx(0.5, rel=1e-15)


def test_the_default_disturbance_is_a_tenth_of_the_friction_limited_wheel_torque(model,
                                                                                 params):
    """Bug: the default disturbance level doubled. The documented default is 10% of
    mu m g r / 4, the torque at which one wheel of four slips; the sampled torque has it
    as its standard deviation (measured 0.01003 over 2e5 periods; bound 3%)."""
    from ddmr_mj.model.disturbance import DisturbanceConfig

    mu = float(model.geom("wheel_fl_tyre").friction[0])
    limit = mu * params.mass * 9.81 * params.wheel_radius / 4
    cfg = DisturbanceConfig()
    assert cfg.std_nm == pytest.approx(0.1 * limit, rel=0.01)
    tau = cfg.sample(np.random.default_rng(0), 200_000, 0.01)
    assert np.std(tau) == pytest.approx(cfg.std_nm, rel=0.03)


def test_the_disturbance_is_its_first_order_recursion_bit_for_bit():
    # tau_k = a tau_{k-1} + w_k, from a stationary start, as documented; the sampler
    # filters the whole sequence at once and must make exactly these operations.
    import math

    from ddmr_mj.model.disturbance import DisturbanceConfig

    cfg = DisturbanceConfig(std_nm=0.02, cutoff_hz=2.0)
    tau = cfg.sample(np.random.default_rng(5), 3000, 0.01, 4)
    rng = np.random.default_rng(5)
    a = math.exp(-2.0 * math.pi * 2.0 * 0.01)
    w = rng.standard_normal((3000, 4)) * (0.02 * math.sqrt(1.0 - a * a))
    state = rng.standard_normal(4) * 0.02
    for k in range(3000):
        state = a * state + w[k]
        assert tau[k].tobytes() == state.tobytes(), k


def test_the_first_order_recursion_is_scipys_lfilter_bit_for_bit():
    # The disturbance and the gyro's bias walk filter with core.numbers.first_order instead
    # of scipy.signal.lfilter (0.6 s to import); scipy is the oracle, in columns and alone,
    # from a start state and from rest (where a -0 first drive must come out +0 as lfilter's).
    import math

    import scipy.signal

    from ddmr_mj.core.numbers import first_order

    rng = np.random.default_rng(11)
    for trial in range(50):
        a = math.exp(-rng.uniform(1e-3, 3.0))
        w, start = rng.standard_normal((400, 4)), rng.standard_normal(4)
        ref = scipy.signal.lfilter([1.0], [1.0, -a], w, axis=0, zi=(a * start)[None])[0]
        assert first_order(a, w, start).tobytes() == ref.tobytes(), trial
        d = rng.standard_normal(300)
        d[0] = -0.0 if trial % 2 else d[0]
        assert (first_order(a, d).tobytes()
                == scipy.signal.lfilter([1.0], [1.0, -a], d).tobytes()), trial


def test_the_loop_applies_the_pre_drawn_torques_and_the_whole_physics_period(model):
    """Bugs: the loop applying 0.1 tau_d, and 9 ms of physics per 10 ms tick."""
    cfg = RunConfig(estimator="truth", duration=2.0, perturb=True, seed=2)
    setup = prepare(eight(), cfg)
    streams = Streams.draw(setup, cfg, [cfg.seed])
    applied = []

    class Spy(SinglePlant):
        def set_wheel_torque(self, tau):
            super().set_wheel_torque(tau)
            applied.append(self.data.qfrc_applied[self.index.wheel_dofadr].copy())

    plant = Spy(model)
    tr = closed_loop(setup, cfg, plant, streams)
    np.testing.assert_array_equal(np.array(applied), streams.torque[0])
    assert np.std(streams.torque) > 1e-3
    # Simulated time: every 10 ms tick advanced the physics by 10 ms.
    assert plant.data.time == pytest.approx(len(tr.t_ll) * setup.t_ll, abs=1e-9)


def test_the_loops_encoder_input_is_whole_counts(model):
    """Bug: encoder quantisation removed in the loop. Each side's rim displacement is the
    mean of two wheels' whole-count increments: a multiple of half a count's rim length."""
    res = run(eight(), RunConfig(estimator="odometry", duration=4.0))
    enc = res.setup.params.encoder_counts_per_wheel_rev
    half_count = 0.5 * (2 * math.pi / enc) * res.setup.calib.effective_wheel_radius
    k = res.trace.enc_disp[0, 1:] / half_count
    np.testing.assert_allclose(k, np.round(k), rtol=0, atol=1e-6)
    assert np.abs(k).max() > 10  # the robot moved


def test_the_feedforward_is_taken_at_the_middle_of_each_interval():
    """Bug: the feedforward sampled at the interval's start. Eq. (14) advances the
    reference to second order in Ts only with the midpoint inputs."""
    from ddmr_mj.control.trajectories import sample_schedule

    traj, ts = eight(), 0.02
    ref, u_d = sample_schedule(traj, ts, 100)
    mid = traj.sample(np.arange(100) * ts + ts / 2)
    np.testing.assert_array_equal(u_d, np.stack([mid.v, mid.omega], axis=-1))
    assert ref.t[1] == ts


def test_a_remembered_gain_schedule_is_the_computed_one_and_cannot_be_altered():
    """The loop takes its gains from cached_gain_schedule: the same bits as the recursion,
    a new reference (or design) computed anew, the array read-only, old ones dropped."""
    from ddmr_mj.control import highlevel
    from ddmr_mj.control.trajectories import sample_schedule

    cfg, ts = highlevel.HighLevelConfig(), 0.02
    ref, u_d = sample_schedule(eight(), ts, 200)
    highlevel._SCHEDULES.clear()
    first = highlevel.cached_gain_schedule(ref.theta, u_d, ts, 0.0, cfg)
    np.testing.assert_array_equal(first, highlevel.gain_schedule(ref.theta, u_d, ts, 0.0, cfg))
    assert highlevel.cached_gain_schedule(ref.theta, u_d, ts, 0.0, cfg) is first
    with pytest.raises(ValueError, match="read-only"):
        first[0, 0, 0] = 1.0
    shifted = u_d.copy()
    shifted[100, 0] += 1e-3  # one feedforward speed changed: other gains up to it
    other = highlevel.cached_gain_schedule(ref.theta, shifted, ts, 0.0, cfg)
    assert not np.array_equal(other[:100], first[:100])
    slower = dataclasses.replace(cfg, speed_correction=0.5 * cfg.speed_correction)
    assert not np.array_equal(highlevel.cached_gain_schedule(ref.theta, u_d, ts, 0.0, slower),
                              first)
    for k in range(highlevel._SCHEDULES_KEPT):  # fill the cache with other references
        highlevel.cached_gain_schedule(ref.theta + 1e-3 * (k + 1), u_d, ts, 0.0, cfg)
    assert len(highlevel._SCHEDULES) == highlevel._SCHEDULES_KEPT
    assert highlevel.cached_gain_schedule(ref.theta, u_d, ts, 0.0, cfg) is not first


def test_the_gain_schedule_is_optimal_for_its_own_cost():
    """Bug: a one-step lag in the gain recursion. For the time-varying error model
    x_{k+1} = F_x x_k + F_u u_k, u_k = -K_k x_k minimises sum(x'Qx + u'Ru) + x_n' P_n x_n:
    the cost is a quadratic in any gain K_k, and its minimum along any direction must lie
    at the schedule's own K_k (measured: within 1e-9 of a unit step; bound 1e-6)."""
    from ddmr_mj.control import highlevel
    from ddmr_mj.control.trajectories import sample_schedule

    cfg, ts, d = highlevel.HighLevelConfig(), 0.02, 0.0
    ref, u_d = sample_schedule(eight(), ts, 300)
    gains = highlevel.gain_schedule(ref.theta, u_d, ts, d, cfg)
    fx, fu = highlevel.error_model(ref.theta, u_d, ts, d)
    fxt, fut = highlevel._regularised(ref.theta[299], u_d[-1, 0], u_d[-1, 1], ts, d,
                                      cfg.v_reg)
    _, p_n = highlevel._dare_gain(fxt, fut, cfg.q, cfg.r)
    x0 = np.array([0.05, -0.03, 0.1])

    def cost(k_sched):
        x, j = x0.copy(), 0.0
        for k in range(len(k_sched)):
            u = -k_sched[k] @ x
            j += x @ cfg.q @ x + u @ cfg.r @ u
            x = fx[k] @ x + fu[k] @ u
        return j + x @ p_n @ x

    rng = np.random.default_rng(1)
    for k in (0, 57, 150, 299):
        direction = rng.standard_normal((2, 3)) * np.abs(gains[k]).max()
        j = []
        for eps in (-1.0, 0.0, 1.0):
            g = gains.copy()
            g[k] = g[k] + eps * direction
            j.append(cost(g))
        slope, curvature = (j[2] - j[0]) / 2, (j[2] + j[0] - 2 * j[1]) / 2
        assert curvature > 0
        assert abs(slope / (2 * curvature)) < 1e-6, k  # the minimum, eps*, is at 0


def test_the_design_model_reflects_yaw_inertia_through_the_effective_track(params, calib):
    """Bug: L_eff dropped from the design model. A differential wheel force F on each side
    turns the robot with moment 4 F L_eff (the slip moves the effective contact out to
    L_eff) while the wheels move at L omega each: the differential mode's inertia per wheel
    is jw / r^2 + J / (4 L L_eff), and its acceleration per unit torque is 1 / (r m)."""
    _, b_c, _, _ = lowlevel.design_model(params, calib)
    r = params.wheel_radius
    jw = params.reflected_wheel_inertia
    m_diff = jw / r**2 + params.yaw_inertia / (4 * params.half_track
                                               * calib.effective_half_track)
    m_common = jw / r**2 + params.mass / 4
    t = np.array([[1.0, 1.0], [1.0, -1.0]]) / np.sqrt(2.0)  # common and differential modes
    modes = t @ b_c @ t.T / (params.gear * params.torque_constant / params.resistance)
    np.testing.assert_allclose(np.diag(modes), [1 / (r * m_common), 1 / (r * m_diff)],
                               rtol=1e-12)
    assert abs(modes[0, 1]) < 1e-12 * abs(modes[0, 0])


def test_the_loop_starts_at_the_offset_pose_and_reports_progress_every_50_steps():
    """The robot starts at the reference's first pose plus ``initial_offset``; progress comes
    at high-level steps 0, 50, 100, ... (and not at the end, which the caller reports)."""
    seen = []
    off = (0.05, -0.02, 0.1)
    res = run(eight(), RunConfig(estimator="truth", duration=2.2, initial_offset=off),
              progress=lambda j, _tr: seen.append(j))
    np.testing.assert_allclose(res.trace.true_pose[0, 0],
                               res.trace.ref_pose[0, 0] + np.array(off), rtol=0, atol=1e-12)
    assert seen == [0, 50, 100]


def test_the_loop_builds_each_part_for_its_plant_and_records_the_nis_it_keeps():
    # The registry contract (docs/robots.md, ddmr_mj.core.registry): a batch of n robots builds
    # each part's batched factory with (n, VectorOps), one robot the single factory with
    # (1, ScalarOps); the NIS is recorded from every step after the first if the estimator
    # keeps one, and is NaN throughout if it does not (odometry).
    from ddmr_mj.control.controllers import HIGH_LEVEL, LOW_LEVEL
    from ddmr_mj.core.numbers import ScalarOps, VectorOps
    from ddmr_mj.estimation import ESTIMATORS
    from ddmr_mj.sim.simulation import run_batch

    seen = []

    def spy(registry, name, batched):
        real = registry[name].build(batched)

        def factory(*args):  # estimators (nav, pose0, ops); controllers (setup, config, n, ops)
            n = len(args[1]) if registry is ESTIMATORS else args[2]
            seen.append((registry.kind, batched, n, args[-1]))
            return real(*args)
        return factory

    regs = (ESTIMATORS, HIGH_LEVEL, LOW_LEVEL)
    for reg, name in zip(regs, ("ekf", "lqr", "lqr"), strict=True):
        reg.register("spy", spy(reg, name, False), batched=spy(reg, name, True))
    try:
        cfg = RunConfig(estimator="spy", controller="spy", low_level_controller="spy",
                        duration=0.5)
        single = run(eight(), cfg).trace
        assert sorted(seen, key=str) == sorted(((r.kind, False, 1, ScalarOps) for r in regs),
                                               key=str)
        seen.clear()
        batch = run_batch(eight(), cfg, [0, 1, 2]).trace
        assert sorted(seen, key=str) == sorted(((r.kind, True, 3, VectorOps) for r in regs),
                                               key=str)
    finally:
        for reg in regs:
            reg.unregister("spy")
    for tr in (single, batch):
        assert np.isnan(tr.nis[:, 0]).all() and np.isfinite(tr.nis[:, 1:]).all()
    odo = run(eight(), RunConfig(estimator="odometry", duration=0.5)).trace
    assert np.isnan(odo.nis).all()


def test_the_recorded_truth_is_the_physics_state_it_was_read_from():
    # Independent of the loop's own readers: the true pose at each high-level instant is
    # the root body's x, y and ZYX yaw in the qpos recorded there, and the true side speed
    # of each low-level period is its wheels' mean angle change times the rolling radius
    # over the period.
    from ddmr_mj.core.kinematics import yaw_from_quat
    res = run(eight(), RunConfig(estimator="ekf", duration=6.0, perturb=True, seed=6))
    tr, idx, setup = res.trace, res.setup.index, res.setup
    qpos = tr.qpos[0]
    root = qpos[:, idx.root_qposadr:idx.root_qposadr + 7]
    at_hl = root[::setup.per_hl][:tr.true_pose.shape[1]]
    np.testing.assert_array_equal(tr.true_pose[0, :len(at_hl), :2], at_hl[:, :2])
    np.testing.assert_allclose(tr.true_pose[0, :len(at_hl), 2], yaw_from_quat(at_hl[:, 3:]),
                               rtol=0, atol=1e-12)
    assert np.ptp(tr.true_pose[0, :, 2]) > 0.1  # it turned
    wheels = qpos[:, idx.wheel_qposadr]
    step = np.diff(wheels, axis=0) * (setup.calib.effective_wheel_radius / setup.t_ll)
    for side, column in ((idx.right, 0), (idx.left, 1)):
        want = step[:, list(side)].mean(axis=1)
        assert len(want) == tr.v_true.shape[1]
        np.testing.assert_allclose(tr.v_true[0, :, column], want, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("loop", ["python", "compiled", "compiled-batch"])
def test_the_encoders_read_the_wheel_angles_at_their_sample_instant(loop):
    """Bug: the encoders read from MuJoCo's ``sensordata``, which ``mj_step`` fills from the
    state before its step, so every reading is a physics step old. Independent of the
    loop's readers: each wheel's count at a sample instant is its angle in the qpos
    recorded there over the encoder's resolution, floored; each side's speed over a
    low-level period and displacement over a high-level step are the mean of its wheels'
    count changes, in rim metres."""
    from ddmr_mj.model.perturbation import perturb
    from ddmr_mj.sim.simulation import run_batch

    cfg = RunConfig(estimator="ekf", duration=3.0, perturb=True, seed=4)
    if loop == "compiled-batch":
        res = run_batch(eight(), cfg, [4, 9], nthread=1, record_qpos=True)
        tr, setup = res.trace, res.setup
    elif loop == "compiled":
        res = run(eight(), cfg)
        tr, setup = res.trace, res.setup
    else:
        setup = prepare(eight(), cfg)
        plant = SinglePlant(perturb(cfg.robot_factors(), cfg.model, cfg.physics_dt).model)
        tr = closed_loop(setup, cfg, plant, Streams.draw(setup, cfg, [cfg.seed]),
                         compiled=False)
    idx = setup.index
    enc = Encoders(counts_per_wheel_rev(cfg.sensors, setup.params))
    rim = enc.resolution * setup.calib.effective_wheel_radius

    def sides(counts):  # each side's mean count change between rows, in rim metres
        step = np.diff(counts, axis=0) * rim
        return np.stack([step[:, list(s)].mean(axis=1) for s in (idx.right, idx.left)], 1)

    n = tr.enc_disp.shape[1] - 1
    for i in range(tr.qpos.shape[0]):
        counts = np.floor(tr.qpos[i][:, idx.wheel_qposadr] * enc.inv_resolution)
        np.testing.assert_allclose(tr.v_meas[i, 1:] * setup.t_ll, sides(counts)[:-1],
                                   rtol=1e-12, atol=1e-15)
        want = sides(counts[::setup.per_hl])[:n]
        np.testing.assert_allclose(tr.enc_disp[i, 1:], want, rtol=1e-12, atol=1e-15)
        assert np.abs(want).max() > 2e-3  # it moved (3 mm a step at the end)
