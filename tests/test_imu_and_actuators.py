"""The IMU error model in the loop, the actuator and asymmetry perturbations, --physics-dt
with its own calibration, and UMBmark (issue 11)."""

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from ddmr_mj.control.trajectories import eight
from ddmr_mj.model.perturbation import PerturbationFactors, PerturbationRanges, SeedStreams, perturb
from ddmr_mj.model.robot import RobotIndex, load_model
from ddmr_mj.sensing.sensors import IMU_PROFILES, ImuNoise, SensorConfig
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.robots import Streams
from ddmr_mj.sim.setup import prepare
from ddmr_mj.sim.simulation import run, run_batch

QUIET = SensorConfig.noiseless()
TS = RunConfig().high_level_period


def _run(sensors, seed=3, estimator="truth", duration=4.0):
    # The truth estimator ignores the IMU: every run below drives the same path, bit for bit.
    return run(eight(), RunConfig(estimator=estimator, sensors=sensors, seed=seed,
                                  duration=duration)).trace


@pytest.fixture(scope="module")
def ideal_trace():
    return _run(QUIET)


def test_a_gyro_scale_error_s_makes_the_integrated_heading_1_plus_s_times_the_true_one(
        ideal_trace):
    s = 0.03
    tr = _run(dataclasses.replace(QUIET, gyro_scale_error=s))
    assert np.array_equal(tr.true_pose, ideal_trace.true_pose)  # the same path
    assert np.array_equal(tr.gyro[0, 1:], (1.0 + s) * ideal_trace.gyro[0, 1:])
    true_turn = np.diff(np.unwrap(tr.true_pose[0, :, 2])).sum()
    gyro_turn = tr.gyro[0, 1:].sum() * TS
    assert abs(true_turn) > 0.2  # the eight's first 4 s turn by 0.23 rad
    assert gyro_turn == pytest.approx((1.0 + s) * true_turn, rel=1e-12)


def test_misalignment_leaks_the_drawn_fractions_of_the_roll_and_pitch_rates(ideal_trace):
    cfg = RunConfig(estimator="truth", seed=3, duration=4.0,
                    sensors=dataclasses.replace(QUIET, gyro_misalignment_std=0.05))
    res = run(eight(), cfg)
    tr = res.trace
    m = Streams.draw(res.setup, cfg, [3]).gyro_misalignment[0]
    idx = RobotIndex.from_model(res.model)
    q = tr.qpos[0, :: res.setup.per_hl, idx.root_qposadr + 3: idx.root_qposadr + 7]
    qw, qx, qy, qz = q.T
    tilt = np.stack([2 * (qw * qx + qy * qz), 2 * (qw * qy - qz * qx)], axis=1)
    rates = np.diff(tilt, axis=0) / TS  # mean roll and pitch rates per period
    leak = tr.gyro[0, 1:] - ideal_trace.gyro[0, 1:]
    # the chassis does pitch and roll: the largest leak is 3.5e-6 rad/s on the explicit
    # tyre (MuJoCo's contact, which hops: over 1e-5); bound a third of it
    assert np.max(np.abs(leak)) > 3.5e-6 / 3
    np.testing.assert_allclose(leak, rates @ m, rtol=0, atol=1e-15)
    fitted = np.linalg.lstsq(rates, leak, rcond=None)[0]
    # The fit recovers both fractions; its error on the smaller one is the fit's own
    # rounding (2.6e-13 on MuJoCo 4.2), so the tolerance is relative to the larger.
    np.testing.assert_allclose(fitted, m, rtol=0, atol=1e-9 * np.abs(m).max())


def test_the_mpu6050_outputs_are_whole_multiples_of_their_resolution():
    tr = _run(SensorConfig.profile("mpu6050"), estimator="ekf")
    for values, quantum in ((tr.gyro[0], IMU_PROFILES["mpu6050"]["gyro_quantum"]),
                            (tr.accel_y[0], IMU_PROFILES["mpu6050"]["accel_quantum"])):
        lsb = values[1:] / quantum
        np.testing.assert_allclose(lsb, np.round(lsb), rtol=0, atol=1e-6)
        assert len(np.unique(np.round(lsb))) > 10


def test_the_adc_moves_each_reading_to_its_nearest_multiple_of_the_resolution():
    # The same robot and path (truth estimator) with and without the output quantisation:
    # each quantised sample is the multiple of the LSB nearest the unquantised one, so the
    # two differ by at most half an LSB (and the rounding is to nearest, not down or up).
    mpu = SensorConfig.profile("mpu6050")
    raw = _run(dataclasses.replace(mpu, gyro_quantum=0.0, accel_quantum=0.0), duration=2.0)
    adc = _run(mpu, duration=2.0)
    for name, quantum in (("gyro", mpu.gyro_quantum), ("accel_y", mpu.accel_quantum)):
        before, after = getattr(raw, name)[0, 1:], getattr(adc, name)[0, 1:]
        np.testing.assert_allclose(after, np.round(before / quantum) * quantum, rtol=0,
                                   atol=1e-12 * quantum)
        assert np.max(np.abs(after - before)) <= 0.5 * quantum * (1 + 1e-9)


def test_quantise_rounds_to_the_nearest_multiple_on_both_backends():
    from ddmr_mj.core.numbers import ScalarOps, VectorOps
    from ddmr_mj.sensing.sensors import quantise
    values = np.array([-1.26, -0.74, -0.24, 0.0, 0.24, 0.26, 0.74, 1.2])
    expected = np.array([-1.5, -0.5, 0.0, 0.0, 0.0, 0.5, 0.5, 1.0])
    np.testing.assert_array_equal(quantise(VectorOps, values, 0.5), expected)
    assert [quantise(ScalarOps, float(v), 0.5) for v in values] == list(expected)


def test_the_accelerometer_reads_its_drawn_scale_and_bias(ideal_trace):
    cfg = RunConfig(estimator="truth", seed=3, duration=4.0,
                    sensors=dataclasses.replace(QUIET, accel_bias_std=0.01,
                                                accel_scale_std=0.02))
    res = run(eight(), cfg)
    streams = Streams.draw(res.setup, cfg, [3])
    scale, bias = streams.accel_scale[0], streams.accel_bias[0]
    assert abs(scale) > 1e-4 and abs(bias) > 1e-4
    np.testing.assert_allclose(res.trace.accel_y[0, 1:],
                               (1 + scale) * ideal_trace.accel_y[0, 1:] + bias,
                               rtol=0, atol=1e-15)


def test_each_robot_draws_its_own_imu_errors_and_batched_equals_single():
    cfg = RunConfig(estimator="ekf", sensors=SensorConfig.profile("mpu6050"), perturb=True,
                    duration=2.0)
    batch = run_batch(eight(), cfg, [5, 6])
    streams = Streams.draw(prepare(eight(), cfg), cfg, [5, 6])
    assert streams.gyro_scale[0] != streams.gyro_scale[1]
    for i, seed in enumerate((5, 6)):
        single = run(eight(), dataclasses.replace(cfg, seed=seed)).trace
        for name in ("gyro", "accel_y", "est_pose", "true_pose", "p_pose"):
            assert np.array_equal(getattr(batch.trace, name)[i], getattr(single, name)[0]), name


def test_a_seed_has_the_same_white_noise_under_every_profile():
    n, dt = 500, 0.02
    ideal = ImuNoise.draw(SensorConfig.ideal(), SeedStreams.from_seed(9).sensors, n, dt)
    real = ImuNoise.draw(SensorConfig.profile("mpu6050"), SeedStreams.from_seed(9).sensors, n, dt)
    assert np.array_equal(ideal.gyro_white, real.gyro_white)
    assert np.array_equal(ideal.accel_white, real.accel_white)
    assert not np.array_equal(ideal.gyro_bias, real.gyro_bias)  # the instability term
    assert ideal.gyro_scale == 0.0 and real.gyro_scale != 0.0


def test_a_seeds_imu_unit_is_the_same_however_long_it_runs():
    # The constants come from the seed's own IMU stream (0.6): before, seed 0 drew a gyro
    # scale error of -0.52% on the eight's lap and -1.99% on the square's.
    cfg = RunConfig(estimator="truth")
    setups = [prepare(eight(), dataclasses.replace(cfg, duration=d)) for d in (2.0, 7.0)]
    short, long_ = (Streams.draw(s, cfg, [0, 1]) for s in setups)
    assert short.gyro_noise.shape[1] < long_.gyro_noise.shape[1]
    for name in ("gyro_scale", "gyro_misalignment", "accel_scale", "accel_bias"):
        assert np.array_equal(getattr(short, name), getattr(long_, name)), name
    assert short.gyro_scale[0] != short.gyro_scale[1]


def test_the_bias_instability_is_a_gauss_markov_process_of_the_stated_std_and_time():
    sigma, tau, dt, n = 1e-3, 0.2, 0.02, 200_000
    cfg = dataclasses.replace(SensorConfig.noiseless(), gyro_bias_instability=sigma,
                              gyro_bias_tau=tau)
    b = ImuNoise.draw(cfg, SeedStreams.from_seed(2).sensors, n, dt).gyro_bias
    independent = n * dt / (2 * tau)  # effective samples of a correlated series
    assert np.std(b) == pytest.approx(sigma, rel=5 / math.sqrt(2 * independent))
    rho = np.corrcoef(b[:-1], b[1:])[0, 1]
    assert rho == pytest.approx(math.exp(-dt / tau), abs=5 / math.sqrt(independent))
    # Stationary from the first sample, as a bias that has run since power-up.
    rng = SeedStreams.from_seed(4).sensors
    starts = np.array([ImuNoise.draw(cfg, rng, 2, dt).gyro_bias[0] for _ in range(4000)])
    assert np.std(starts) == pytest.approx(sigma, rel=5 / math.sqrt(2 * 4000))
    # ... and from its first step on: over a correlation time of one step (a = 1/e), the
    # first two samples of 4000 robots correlate by a (a drive shared by both would give 1).
    fast = dataclasses.replace(cfg, gyro_bias_tau=dt)
    pairs = np.array([ImuNoise.draw(fast, rng, 2, dt).gyro_bias for _ in range(4000)])
    assert np.corrcoef(pairs.T)[0, 1] == pytest.approx(math.exp(-1.0), abs=5 / math.sqrt(4000))


def test_each_robots_constant_imu_errors_are_independent_with_the_stated_stds():
    # The seven constants of an IMU (gyro scale, two misalignments, two accelerometer biases
    # and scales) over 2000 robots: each of its configured std, no two correlated, and the
    # bias random walk moving from the first step on, by gyro_bias_walk sqrt(dt).
    cfg, dt, robots = SensorConfig.profile("mpu6050"), 0.02, 2000
    rng = SeedStreams.from_seed(11).sensors
    draws = [ImuNoise.draw(cfg, rng, 3, dt) for _ in range(robots)]
    assert {d.dt for d in draws} == {dt}
    c = np.array([(d.gyro_scale, *d.gyro_misalignment, *d.accel_bias, *d.accel_scale)
                  for d in draws])
    stds = [cfg.gyro_scale_std] + [cfg.gyro_misalignment_std] * 2 + [cfg.accel_bias_std] * 2 \
        + [cfg.accel_scale_std] * 2
    assert all(s > 0 for s in stds)
    np.testing.assert_allclose(c.std(axis=0), stds, rtol=5 / math.sqrt(2 * robots))
    corr = np.corrcoef(c.T) - np.eye(7)
    assert np.abs(corr).max() < 5 / math.sqrt(robots), corr.round(2)
    walk = dataclasses.replace(cfg, gyro_bias_instability=0.0)
    first = np.array([np.diff(ImuNoise.draw(walk, rng, 3, dt).gyro_bias)
                      for _ in range(robots)])
    np.testing.assert_allclose(first.std(axis=0), cfg.gyro_bias_walk * math.sqrt(dt),
                               rtol=5 / math.sqrt(2 * robots))


@pytest.mark.parametrize("field,value", [("gyro_scale_std", -0.01), ("gyro_quantum", -1.0),
                                         ("accel_bias_std", math.nan),
                                         ("gyro_scale_error", 0.6), ("gyro_bias_tau", 0.0),
                                         # a bool is an int to Python, a string no number
                                         ("gyro_quantum", True), ("accel_scale_std", "0.01"),
                                         ("gyro_scale_error", True),
                                         ("gyro_scale_error", "0.01"),
                                         ("gyro_scale_error", 0.5), ("gyro_scale_error", -0.5)])
def test_a_negative_or_absurd_imu_error_is_rejected(field, value):
    with pytest.raises(ValueError, match=field):
        SensorConfig(**{field: value})


def test_an_unknown_imu_profile_is_rejected():
    with pytest.raises(ValueError) as err:
        SensorConfig.profile("bmi088")
    assert str(err.value) == ("unknown IMU profile 'bmi088'; choose from "
                              + ", ".join(IMU_PROFILES))
    assert set(IMU_PROFILES) == {"ideal", "mpu6050"}


# ------------------------------------------------------------ actuators and asymmetry


def _changed(a, b):
    return {name for name in dir(a) if not name.startswith("_")
            and isinstance(getattr(a, name), np.ndarray)
            and not np.array_equal(getattr(a, name), getattr(b, name))}


@pytest.mark.parametrize("field,column,side", [
    ("motor_constant_right_scale", 1, "right"), ("motor_constant_left_scale", 1, "left"),
    ("resistance_right_scale", 0, "right"), ("resistance_left_scale", 0, "left")])
def test_a_motor_factor_scales_its_sides_dcmotor_parameter_and_nothing_else(field, column, side):
    nominal = load_model()
    idx = RobotIndex.from_model(nominal)
    m = perturb(PerturbationFactors(**{field: 1.1})).model
    assert _changed(nominal, m) == {"actuator_gainprm"}
    acts = idx.actuator[list(getattr(idx, side))]
    others = idx.actuator[list(idx.left if side == "right" else idx.right)]
    np.testing.assert_allclose(m.actuator_gainprm[acts, column],
                               1.1 * nominal.actuator_gainprm[acts, column], rtol=1e-15)
    gain = m.actuator_gainprm.copy()
    gain[acts, column] = nominal.actuator_gainprm[acts, column]
    assert np.array_equal(gain, nominal.actuator_gainprm)  # one column of one side only
    assert np.array_equal(m.actuator_gainprm[others], nominal.actuator_gainprm[others])


def test_the_asymmetry_enlarges_the_right_wheels_only():
    nominal = load_model()
    idx = RobotIndex.from_model(nominal)
    m = perturb(PerturbationFactors(wheel_radius_asymmetry=0.01)).model
    for i, w in enumerate(idx.wheels):
        for suffix in ("tyre", "visual"):
            g = nominal.geom(f"wheel_{w}_{suffix}").id
            factor = 1.01 if i in idx.right else 1.0
            assert m.geom_size[g, 0] == pytest.approx(factor * nominal.geom_size[g, 0],
                                                      rel=1e-15)
            assert m.geom_size[g, 1] == nominal.geom_size[g, 1]


def test_the_new_factors_are_drawn_after_the_old_ones_each_within_its_range():
    ranges = PerturbationRanges.extended()
    old = PerturbationRanges.paper()
    for seed in range(20):
        f = ranges.draw(SeedStreams.from_seed(seed).perturbation)
        g = old.draw(SeedStreams.from_seed(seed).perturbation)
        assert (f.mass_scale, f.inertia_scale, f.wheel_radius_scale) == (
            g.mass_scale, g.inertia_scale, g.wheel_radius_scale)
        assert abs(f.wheel_radius_asymmetry) <= ranges.wheel_radius_asymmetry
        for name in ("motor_constant_right_scale", "motor_constant_left_scale"):
            assert abs(getattr(f, name) - 1) <= ranges.motor_constant
        assert f.motor_constant_right_scale != f.motor_constant_left_scale


def test_the_defaults_are_the_mpu6050_and_the_extended_uncertainty(tmp_path):
    """The defaults (issue 11, item 2): a run's sensors are the MPU-6050 profile and its
    perturbation the extended ranges; ``--imu ideal`` and ``--uncertainty paper`` give the
    ideal IMU and the paper's three ranges, whose perturbed robots have the extended
    factors exactly 1 (config.IDEAL_IMU_PAPER_RANGES)."""
    from ddmr_mj import run as run_cli
    from ddmr_mj.sim.config import IDEAL_IMU_PAPER_RANGES

    cfg = RunConfig()
    assert cfg.sensors.imu_profile == "mpu6050" and cfg.sensors.gyro_scale_std == 0.01
    assert cfg.ranges == PerturbationRanges.extended()
    assert cfg.ranges.wheel_radius_asymmetry == 0.005 and cfg.ranges.resistance == 0.10
    paper = PerturbationRanges.paper()
    assert (paper.mass, paper.inertia, paper.wheel_radius) == (0.20, 0.20, 0.05)
    assert (paper.wheel_radius_asymmetry, paper.motor_constant, paper.resistance) == (0, 0, 0)
    assert IDEAL_IMU_PAPER_RANGES["sensors"].imu_profile == "ideal"
    assert IDEAL_IMU_PAPER_RANGES["ranges"] == paper
    f = paper.draw(SeedStreams.from_seed(3).perturbation)
    assert f.wheel_radius_asymmetry == 0.0 and f.resistance_left_scale == 1.0
    for extra, imu, unc in (([], "mpu6050", PerturbationRanges.extended()),
                            (["--imu", "ideal", "--uncertainty", "paper"], "ideal", paper)):
        out = tmp_path / f"{imu}.json"
        assert run_cli.main(["eight", "--perturb", "--duration", "0.4", "--no-rrd", "--quiet",
                             "--summary-json", str(out), *extra]) == 0
        summary = json.loads(out.read_text())
        assert summary["imu"] == imu
        assert summary["config"]["ranges"] == dataclasses.asdict(unc)
        # The summary names the robot's own IMU errors: the draw of its seed (0), from
        # the seed's IMU stream.
        streams = SeedStreams.from_seed(0)
        drawn = ImuNoise.draw(SensorConfig.profile(imu), streams.sensors, 21, 0.02,
                              streams.imu)
        assert summary["gyro_scale_error"] == drawn.gyro_scale
        assert summary["gyro_misalignment_pitch"] == drawn.gyro_misalignment[1]
        assert summary["accel_bias_mps2"] == drawn.accel_bias[1]
        assert (summary["gyro_scale_error"] != 0.0) == (imu == "mpu6050")


# ------------------------------------------------------------------ --physics-dt


def test_a_run_at_half_a_millisecond_uses_the_half_millisecond_calibration():
    from ddmr_mj.model.calibration import Calibration
    from ddmr_mj.model.robot import calibration_path

    path = calibration_path(None, 0.0005)
    doc = json.loads(path.read_text())
    assert doc["provenance"]["timestep_s"] == 0.0005
    setup = prepare(eight(), RunConfig(physics_dt=0.0005))
    assert setup.params.timestep == 0.0005 and setup.per_ll == 20
    assert setup.calib.effective_track_ratio == doc["identified"]["effective_track_ratio"]
    assert setup.calib.effective_track_ratio != Calibration.load().effective_track_ratio


def test_a_batch_at_another_physics_step_is_each_robots_single_run_there():
    # Every batched model takes the step too (the loop's per_ll counts the step's periods).
    cfg = RunConfig(estimator="ekf", perturb=True, physics_dt=0.0005, duration=1.0)
    batch = run_batch(eight(), cfg, [4, 5])
    for i, seed in enumerate((4, 5)):
        single = run(eight(), dataclasses.replace(cfg, seed=seed)).trace
        for name in ("true_pose", "est_pose", "voltage"):
            assert np.array_equal(getattr(batch.trace, name)[i], getattr(single, name)[0]), name
    at_1ms = run(eight(), dataclasses.replace(cfg, seed=4, physics_dt=None)).trace
    assert not np.array_equal(at_1ms.true_pose[0], batch.trace.true_pose[0])


def test_a_calibration_made_at_another_step_is_refused(tmp_path):
    from ddmr_mj.core.exits import UsageError
    from ddmr_mj.model.calibration import Calibration
    from ddmr_mj.model.robot import calibration_path

    doc = json.loads(calibration_path().read_text())
    doc["provenance"]["timestep_s"] = 0.0005
    bad = tmp_path / "c.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(UsageError, match=r"made at a physics step of 0\.5 ms, not 1 ms"):
        Calibration.load(bad)


@pytest.mark.slow
@pytest.mark.parametrize("argv,message", [
    (["--physics-dt", "0.0003"], "not a whole fraction of the 10 ms"),
    (["--physics-dt", "0.0025"], "calibrate --physics-dt 0.0025"),
    (["--imu", "bmi088"], "invalid choice: 'bmi088'"),
    (["--gyro-scale-error", "-0.7"], "--gyro-scale-error must be a fraction"),
    (["--motor-constant-scale", "1,2,3"], "takes F or RIGHT,LEFT"),
    (["--resistance-scale", "-1"], "--resistance-scale must be positive"),
    (["--wheel-radius-asymmetry", "0.2"], "|F| < 0.1"),
])
def test_bad_imu_dt_and_actuator_options_get_one_line_and_exit_2(argv, message):
    p = subprocess.run([sys.executable, "-m", "ddmr_mj.run", "eight", "--no-rrd",
                        "--duration", "0.2", *argv], capture_output=True, text=True)
    assert p.returncode == 2, p.stderr
    assert message in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr


# ------------------------------------------------------------------------ UMBmark


@pytest.mark.slow
def test_umbmark_with_perfect_estimates_finds_no_error_and_odometry_finds_its_drift():
    from ddmr_mj.study.umbmark import bidirectional_square, e_max_syst

    # One robot each way (the method's five are the experiment's): a truth estimate has no
    # error to find, and odometry's drift shows in a single run.
    truth = bidirectional_square(RunConfig(estimator="truth", sensors=QUIET), runs=1, side=1.0)
    assert e_max_syst(truth) < 1e-3
    for d in truth.values():
        assert np.all(np.abs(d.eps) < 1e-3)
    odo = bidirectional_square(RunConfig(estimator="odometry", sensors=QUIET), runs=1, side=1.0)
    # Measured: 0.071 m (seed 0; clockwise 0.071, counter-clockwise 0.044; the explicit tyre);
    # bound: half.
    assert e_max_syst(odo) > 0.035


def _experiment(name: str):
    """The module of a study script (experiments/, experiments/archive/) or of the tyre's
    reference (tests/tyre_reference.py), loaded from its file."""
    import importlib.util
    from pathlib import Path

    root = Path(__file__).parents[1]
    path = next(p for d in ("experiments", "experiments/archive", "tests")
                if (p := root / d / f"{name}.py").exists())
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_step_consistency_experiment_swaps_the_noise_terms_only(monkeypatch):
    """experiments/archive/step_consistency.py's third column: the 0.5 ms calibration with the
    1 ms calibration's noise terms, and nothing else of it; the loader restored after."""
    from ddmr_mj.model.calibration import NOISE_TERMS, Calibration

    mod = _experiment("step_consistency")
    seen = {}

    def study(scenario, runs, estimators, threads, base):
        seen["calib"], seen["base"] = Calibration.load(timestep=base.physics_dt), base
        return [], {}, {}

    figures = {key: {"average_nees": 1.0} for key, _ in mod.ROWS}
    monkeypatch.setattr(mod.montecarlo, "study", study)
    monkeypatch.setattr(mod.montecarlo, "summarise", lambda rows, traces: {"ekf": {
        **figures, "figures": {"rms_position_error_m": {"median": 0.01}}}})
    # the study's robot: MuJoCo's contact (mod.MODEL)
    one = Calibration.load(model="hbe_robocar_contact")
    half = Calibration.load(model="hbe_robocar_contact", timestep=0.0005)
    mod.column("flower", 2, 1, 0.0005, noise_from=one)
    got = seen["calib"]
    assert set(NOISE_TERMS) < {f.name for f in dataclasses.fields(Calibration)}
    for f in dataclasses.fields(Calibration):
        want = getattr(one if f.name in NOISE_TERMS else half, f.name)
        assert getattr(got, f.name) == want, f.name
    assert got.track_ratio_max_rel_dev != half.track_ratio_max_rel_dev  # the swap happened
    assert seen["base"].physics_dt == 0.0005 and seen["base"].sensors.imu_profile == "ideal"
    assert seen["base"].model == "hbe_robocar_contact"
    assert Calibration.load(model="hbe_robocar_contact", timestep=0.0005) == half  # loader restored


def test_the_step_bootstrap_pairs_robots_by_seed(tmp_path):
    """experiments/archive/step_bootstrap.py: robots paired by estimator and seed whatever the row
    order; a uniform +10% gives +10.0% with a zero-width interval; odometry's noisy shift
    gives an interval that holds the point change."""
    mod = _experiment("step_bootstrap")
    rng = np.random.default_rng(1)
    rms = rng.lognormal(-2.5, 0.5, 64)
    noisy = rms * rng.lognormal(0.0, 0.3, 64)
    head = "seed,estimator,status,rms_position_error_m,final_position_error_m\n"
    for name, scale, final in (("at", 1.0, rms), ("half", 1.1, noisy)):
        (tmp_path / name / "eight").mkdir(parents=True)
        order = range(64) if name == "at" else reversed(range(64))  # rows in another order
        (tmp_path / name / "eight" / "runs.csv").write_text(head + "".join(
            f"{s},ekf,ok,{float(scale * rms[s])!r},{float(final[s])!r}\n" for s in order))
    res = subprocess.run([sys.executable, mod.__file__, "--at", str(tmp_path / "at"),
                          "--half", str(tmp_path / "half")], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    rows = [r for r in res.stdout.splitlines() if r.startswith("| eight")]
    assert "+10.00% [+10.00, +10.00]" in rows[0] and "10% · 10% |" in rows[0]
    c, lo, hi = mod.change(rms, noisy, 4000, np.random.default_rng(0))
    assert c == pytest.approx(np.median(noisy) / np.median(rms) - 1.0, abs=1e-15)
    assert lo < c < hi and hi - lo > 0.05
    assert f"{100 * c:+.2f}%" in rows[1]


def test_a_slalom_turns_at_the_calibrated_chi_and_the_fit_recovers_chi():
    """experiments/archive/chi_regimes.py: chi on one slalom cycle at the eight's speed and peak yaw
    rate, against the calibration's chi from steady arcs and spins (another method).
    Measured: 1.849 against 1.838 (+0.6%); the 24 slaloms of two cycles at 1 and 0.5 ms
    lie within -0.7% and +3.7% of their calibration. Bound: 5%."""
    from ddmr_mj.model.calibration import Calibration
    from ddmr_mj.model.robot import load_model

    mod = _experiment("chi_regimes")
    x = np.array([0.01, -0.02, 0.03])
    assert mod.fit(x, x / 1.7) == pytest.approx(1.7, rel=1e-12)
    chi = mod.fit(*mod.slalom(load_model(), 0.14, 0.35, 10.0, cycles=1))
    assert chi == pytest.approx(Calibration.load().effective_track_ratio, rel=0.05)


def test_the_contact_log_sees_a_turning_robot_lift_its_wheels():
    """experiments/archive/contact_hop.py: driving straight, every tyre touches the floor at every
    physics step and the normal forces carry the weight; turning in place, the wheels leave
    the floor (MuJoCo's convex contact slides by separating). Measured over 1 s at 1 ms:
    36.9% of the wheel-steps off the floor, a wheel off at 77% of the steps, the normal
    forces still carrying the weight on average (1.0004). Bounds: 25% and 50%; 1%."""
    import mujoco

    from ddmr_mj.model.robot import load_model

    mod = _experiment("contact_hop")
    model = load_model("hbe_robocar_contact")  # MuJoCo's contact (the explicit tyre does not hop)
    weight = mujoco.mj_getTotalmass(model) * -model.opt.gravity[2]
    straight, normal = mod.manoeuvre(model, 0.1, 0.1, measure=1.0)
    assert straight["wheel_steps_off_floor"] == 0.0
    assert normal.sum(axis=1).mean() == pytest.approx(weight, rel=1e-9)
    spin, normal = mod.manoeuvre(model, 0.08, -0.08, measure=1.0)
    assert spin["wheel_steps_off_floor"] > 0.25 and spin["steps_with_a_wheel_off"] > 0.5
    assert normal.sum(axis=1).mean() == pytest.approx(weight, rel=0.01)


def test_the_explicit_tyre_holds_the_robot_and_keeps_its_wheels_down(tmp_path):
    """tests/tyre_reference.py: the copy has no MuJoCo tyre contacts; at rest the
    callback's tyres hold the chassis at the static deflection (measured: 3e-17 m away,
    bound 1e-6 m);
    turning in place, where MuJoCo's contact lifts a wheel at 77% of the steps (the test
    above), no tyre leaves the floor; and the callback is gone afterwards."""
    import mujoco

    from ddmr_mj.model.manoeuvres import SidePI

    mod = _experiment("tyre_reference")
    path = mod.frictionless_copy(tmp_path)
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    callback = mod._Callback()
    with mod.installed(callback):
        mujoco.mj_forward(model, data)
        mujoco.mj_step(model, data, 2000)
        assert data.ncon == 0
        radius = model.geom_size[callback.last.geoms[0], 0]
        assert data.qpos[2] == pytest.approx(radius - mod.STATIC_DEFLECTION_M, abs=1e-6)
        pi = SidePI(model, data)
        for k in range(300):
            if k == 100:
                tyres = callback.last
                tyres.off = tyres.steps = 0
            pi.apply(data, np.array([0.08, -0.08]))
            mujoco.mj_step(model, data, 10)
        assert tyres.steps == 4 * 200 * 10 and tyres.off == 0
        assert abs(data.qvel[5]) > 0.3  # it is turning (measured: 0.568 rad/s)
    assert mujoco.get_mjcb_passive() is None


def test_a_calibration_takes_another_ones_noise_terms_only():
    """Calibration.with_noise_of (tests/tyre_reference.py --noise committed,
    experiments/archive/step_consistency.py): the tyre calibration keeps its chi, radius and
    sideslip and takes every noise term of the other calibration."""
    from ddmr_mj.model.calibration import NOISE_TERMS, Calibration

    tyre = dataclasses.replace(Calibration.load(), effective_track_ratio=1.656,
                               **{k: 1e-9 for k in NOISE_TERMS})
    other = Calibration.load(timestep=0.0005)
    got = tyre.with_noise_of(other)
    for f in dataclasses.fields(Calibration):
        want = getattr(other if f.name in NOISE_TERMS else tyre, f.name)
        assert getattr(got, f.name) == want, f.name


def test_the_loop_reads_the_lateral_axis_of_each_robots_own_unit():
    """Survivors S10 and S11 (eleventh set): the lateral accelerometer's scale error and its
    white noise taken from the unit's forward axis. Both axes are drawn alike, so only
    which one the loop gets tells them apart: each robot's streams hold its unit's y axis
    (index 1) of the noise, the scale error and the bias, which differ from its x axis."""
    cfg = RunConfig(duration=1.0, sensors=SensorConfig.profile("mpu6050"))
    setup = prepare(eight(), cfg)
    seeds = [3, 4]
    streams = Streams.draw(setup, cfg, seeds)
    for i, seed in enumerate(seeds):
        s = SeedStreams.from_seed(seed)
        unit = ImuNoise.draw(cfg.sensors, s.sensors, setup.n_hl + 1, setup.ts, s.imu)
        np.testing.assert_array_equal(streams.accel_noise[i], unit.accel_white[:, 1])
        assert streams.accel_scale[i] == unit.accel_scale[1] != unit.accel_scale[0]
        assert streams.accel_bias[i] == unit.accel_bias[1] != unit.accel_bias[0]
        assert not np.array_equal(unit.accel_white[:, 0], unit.accel_white[:, 1])


def test_a_robots_reported_imu_errors_are_its_own_and_named_right():
    """What a run's summary reports of its IMU (``Streams.imu_errors``): robot i's own
    entries, each under its name; the calibrated scale as 1 / correction - 1; zeros where
    a profile draws none."""
    n = 3
    st = Streams(np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2, 4)),
                 gyro_scale=np.array([0.01, 0.02, 0.03]),
                 gyro_misalignment=np.array([[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]]),
                 accel_scale=np.array([-0.1, -0.2, -0.3]),
                 accel_bias=np.array([1e-3, 2e-3, 3e-3]),
                 gyro_correction=np.array([1 / 1.01, 1 / 1.0199, 1 / 1.03]))
    got = st.imu_errors(1)
    assert got == pytest.approx({"gyro_scale_error": 0.02, "gyro_scale_identified": 0.0199,
                                 "gyro_misalignment_roll": 0.3, "gyro_misalignment_pitch": 0.4,
                                 "accel_scale_error": -0.2, "accel_bias_mps2": 2e-3},
                                rel=1e-12)
    bare = Streams(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2, 4)))
    assert bare.imu_errors(0) == dict.fromkeys(
        ("gyro_scale_error", "gyro_misalignment_roll", "gyro_misalignment_pitch",
         "accel_scale_error", "accel_bias_mps2"), 0.0)
    assert not bare.has_imu_errors and st.has_imu_errors


def test_each_robots_disturbance_is_filtered_at_the_low_level_period_from_its_stream():
    """The twelfth set's U12, the disturbance's low-pass filter stepped at the high-level
    period (killed by the README picture's figures first, and by the loop's corner-frequency
    test): each robot's torques are exactly its seed's disturbance stream through the filter
    at the low-level period (10 ms), one row per low-level tick; at 20 ms the same draws
    give other torques."""
    cfg = RunConfig(perturb=True, duration=1.0)
    setup = prepare(eight(), cfg)
    streams = Streams.draw(setup, cfg, [5, 6])
    n_ll = setup.n_hl * setup.per_hl
    assert setup.t_ll == 0.01 and streams.torque.shape == (2, n_ll, 4)
    for i, seed in enumerate((5, 6)):
        want = cfg.disturbance_config.sample(SeedStreams.from_seed(seed).disturbance, n_ll,
                                             0.01, 4)
        np.testing.assert_array_equal(streams.torque[i], want)
        slow = cfg.disturbance_config.sample(SeedStreams.from_seed(seed).disturbance, n_ll,
                                             0.02, 4)
        assert not np.allclose(slow, want)
