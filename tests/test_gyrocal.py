"""The gyro's spin calibration (issue 33, item 4): it identifies the scale error, cancels
the turn-on bias, draws from streams no scored robot has, and the run applies it."""

import dataclasses

import numpy as np
import pytest

from ddmr_mj.control.trajectories import eight
from ddmr_mj.model import gyrocal
from ddmr_mj.model.perturbation import SeedStreams
from ddmr_mj.sensing.sensors import ImuNoise, SensorConfig
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.simulation import run, run_batch


def _true_scale(cfg: RunConfig) -> float:
    s = SeedStreams.from_seed(cfg.seed)
    return ImuNoise.draw(cfg.sensors, s.sensors, 2, 0.02, s.imu).gyro_scale


def test_the_spin_identifies_a_given_scale_error_whatever_the_turn_on_bias():
    """A gyro 2% fast is found to 5e-4 (experiments/gyro_calibration.py measured an RMS
    error of 1.0e-4 over 64 robots, largest 2.5e-4: the bound is twice the largest), and a
    turn-on bias 20 times the profile's (0.02 rad/s, 0.2 rad over a 10 s spin, 2% of the
    turn) moves it by less than 1e-4: the two directions cancel it. The fitted bias is the
    unit's turn-on bias to 2e-4 rad/s."""
    cfg = RunConfig(perturb=True, seed=11,
                    sensors=SensorConfig(gyro_scale_error=0.02))
    got = gyrocal.calibrate_gyro(cfg)
    assert got.scale == pytest.approx(0.02, abs=5e-4)
    biased = dataclasses.replace(cfg, sensors=dataclasses.replace(cfg.sensors,
                                                                  gyro_bias_init_std=0.02))
    b = gyrocal.calibrate_gyro(biased)
    assert b.scale == pytest.approx(got.scale, abs=1e-4)
    own = SeedStreams._of(np.random.SeedSequence([gyrocal.GYRO_CALIBRATION_ENTROPY, 11]))
    turn_on = own.sensors.standard_normal() * 0.02  # ImuNoise.draw's first draw
    assert b.bias == pytest.approx(turn_on, abs=2e-4)
    assert abs(turn_on) > 5e-3  # a bias that would matter, were it not cancelled
    assert b.turned_rad[0] > 10.0 and b.turned_rad[1] < -10.0  # both ways, over 1.5 turns


def test_each_robots_calibration_is_its_own_unit_and_body():
    """Two robots' calibrations find their own units' scale errors (to 5e-4), which differ
    by more than that."""
    cfgs = [RunConfig(perturb=True, seed=s) for s in (2, 5)]
    found = [gyrocal.calibrate_gyro(c).scale for c in cfgs]
    true = [_true_scale(c) for c in cfgs]
    np.testing.assert_allclose(found, true, atol=5e-4)
    assert abs(true[0] - true[1]) > 2e-3


def test_the_calibrations_draws_are_no_scored_robots():
    """The spin's noise and reference errors come from SeedSequence((0x6C1B, seed)): their
    first draws are none of a study seed's 4 streams' (seeds 0..4095), nor the weight
    calibration's."""
    for k in range(8):
        own = SeedStreams._of(np.random.SeedSequence([gyrocal.GYRO_CALIBRATION_ENTROPY, k]))
        mine = {tuple(g.random(4)) for g in (own.perturbation, own.disturbance, own.sensors,
                                             own.imu)}
        others = [SeedStreams.from_seed(s) for s in range(4096)]
        others += [SeedStreams.for_calibration(s) for s in range(8)]
        for st in others:
            for g in (st.perturbation, st.disturbance, st.sensors, st.imu):
                assert tuple(g.random(4)) not in mine


def test_the_run_divides_each_reading_by_the_calibrated_gain_and_the_filter_trusts_it():
    """With --gyro-calibration the loop's first gyro reading (before any feedback can make
    the two runs differ) is the uncalibrated one times 1 / (1 + s_hat), bit for bit, in a
    single run and in a batch; the filter's prior std on the gyro's scale is the
    calibration's residual; the run reports s_hat; without it nothing changes."""
    traj = eight()
    base = RunConfig(perturb=True, seed=4, duration=0.2)
    cal = dataclasses.replace(base, gyro_calibration=True)
    raw, fixed = run(traj, base), run(traj, cal)
    s_hat = gyrocal.calibrate_gyro(cal).scale
    assert fixed.trace.gyro[0, 1] == raw.trace.gyro[0, 1] * (1.0 / (1.0 + s_hat))
    assert fixed.imu["gyro_scale_identified"] == pytest.approx(s_hat, rel=1e-12)
    assert "gyro_scale_identified" not in raw.imu
    assert fixed.setup.nav.p0_diag[7] == gyrocal.RESIDUAL_STD ** 2
    assert raw.setup.nav.p0_diag[7] == base.sensors.gyro_scale_std ** 2
    batch = run_batch(traj, cal, [4, 7]).trace
    assert batch.gyro[0, 1] == fixed.trace.gyro[0, 1]
    other = run(traj, dataclasses.replace(cal, seed=7)).trace
    np.testing.assert_array_equal(batch.gyro[1], other.gyro[0])


def test_the_option_reaches_the_run_and_the_study(tmp_path):
    from ddmr_mj import run as run_cli

    args = run_cli.build_parser().parse_args(["eight", "--gyro-calibration"])
    assert run_cli.run_config(args, None).gyro_calibration
    args = run_cli.build_parser().parse_args(["eight"])
    assert not run_cli.run_config(args, None).gyro_calibration
    cfg = tmp_path / "c.toml"
    cfg.write_text("[run]\ngyro_calibration = true\n")
    from ddmr_mj.sim.config import from_toml

    assert from_toml(cfg).gyro_calibration


def test_the_spins_readings_are_the_loops_gyro_model_by_hand():
    """The calibration's gyro reads as the loop's does: (1 + s) times the mean yaw rate
    over each sample, plus the roll and pitch leaks as rates (each misalignment times the
    change of the sine of its angle over the period), plus the noise; here by hand, with
    a leak 25 times larger than a reading's noise."""
    ts = 0.02
    yaw = np.array([0.0, 0.02, 0.05, 0.06])
    tilt = np.array([[0.0, 0.0], [0.001, 0.002], [0.003, 0.001], [0.004, 0.004]])
    imu = ImuNoise(dt=ts, gyro_bias=np.zeros(3), gyro_white=np.zeros(3),
                   accel_white=np.zeros((3, 3)), gyro_scale=0.01,
                   gyro_misalignment=(0.1, -0.05))
    noise = np.array([2e-4, -1e-4, 3e-4])
    expected = (1.01 * np.diff(yaw) / ts
                + (0.1 * np.diff(tilt[:, 0]) - 0.05 * np.diff(tilt[:, 1])) / ts + noise)
    np.testing.assert_allclose(gyrocal.readings(yaw, tilt, imu, noise, ts, 0.0), expected,
                               rtol=1e-12, atol=0)


def test_the_calibration_is_its_definition_computed_by_hand(monkeypatch):
    """Survivors S14, S15 and S36 (eleventh set): both spins reading the first spin's
    noise samples, the reference heading's errors drawn from the scored robot's own
    perturbation stream, and the measuring time counted over m + 1 samples. The module
    doc's fit, by hand: the unit's 2 m noise samples from the calibration's own sensor
    stream, the first m on the counter-clockwise spin and the next m on the clockwise one;
    the four reference errors from the calibration's own perturbation stream; G_i = the
    readings' sum times Ts; T = m Ts; then (1 + s, b) solves G_i = (1 + s) dtheta_i + b T."""
    from ddmr_mj.model.perturbation import perturb

    cfg = RunConfig(perturb=True, seed=6, sensors=SensorConfig.profile("mpu6050"))
    model = perturb(cfg.robot_factors(), cfg.model, cfg.physics_dt).model
    spins = {s: gyrocal.spin(model, s) for s in (1.0, -1.0)}
    monkeypatch.setattr(gyrocal, "spin", lambda model, sign: spins[sign])
    got = gyrocal.calibrate_gyro(cfg)

    ts = gyrocal.IMU_TICKS * gyrocal.CONTROL_PERIOD_S
    m = len(spins[1.0][0]) - 1
    own = SeedStreams._of(np.random.SeedSequence([gyrocal.GYRO_CALIBRATION_ENTROPY, 6]))
    unit = ImuNoise.draw(cfg.sensors, own.sensors, 2 * m, ts, SeedStreams.from_seed(6).imu)
    noise = unit.gyro_bias + unit.gyro_white
    ref = own.perturbation.standard_normal(4) * gyrocal.REFERENCE_STD_RAD
    rows, sums = [], []
    for i, sign in enumerate((1.0, -1.0)):
        yaw, tilt = spins[sign]
        g = gyrocal.readings(yaw, tilt, unit, noise[i * m:(i + 1) * m], ts,
                             cfg.sensors.gyro_quantum)
        sums.append(g.sum() * ts)
        rows.append([(yaw[-1] + ref[2 * i + 1]) - (yaw[0] + ref[2 * i]), m * ts])
    gain, bias = np.linalg.solve(np.array(rows), np.array(sums))
    assert got.scale == pytest.approx(gain - 1.0, rel=1e-12, abs=1e-15)
    assert got.bias == pytest.approx(bias, rel=1e-12, abs=1e-15)
    assert got.turned_rad == pytest.approx((rows[0][0], rows[1][0]), rel=1e-15)
    # What the hand computation can tell apart: the spins' noise differs, and so do the
    # calibration's and the scored robot's perturbation draws.
    assert not np.allclose(noise[:m], noise[m:2 * m])
    assert SeedStreams.from_seed(6).perturbation.standard_normal() != ref[0] / \
        gyrocal.REFERENCE_STD_RAD


def test_a_spin_settles_and_measures_for_the_times_it_is_given(monkeypatch):
    """The spin steps the physics in control periods (10 ms, 10 steps at 1 ms): 0.2 s of
    settling and 0.4 s of measuring are 60 periods, the headings read at every IMU sample
    (20 ms) of the measuring time (21 of them), from the end of the settling on."""
    from ddmr_mj.model.robot import load_model

    model = load_model()
    calls = []
    real = gyrocal.mujoco.mj_step
    monkeypatch.setattr(gyrocal.mujoco, "mj_step",
                        lambda m, d, n: (calls.append((n, d.time)), real(m, d, n)))
    yaw, tilt = gyrocal.spin(model, 1.0, settle=0.2, measure=0.4)
    nsub = round(gyrocal.CONTROL_PERIOD_S / model.opt.timestep)
    assert gyrocal.CONTROL_PERIOD_S == 0.01 and nsub == 10
    assert [n for n, _ in calls] == [nsub] * 60
    assert len(yaw) == len(tilt) == 0.4 / (gyrocal.IMU_TICKS * gyrocal.CONTROL_PERIOD_S) + 1
    assert calls[20][1] == pytest.approx(0.2, abs=1e-9)  # the first heading read here
