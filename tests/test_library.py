"""The package as a library: your own robot, estimator, controller and settings."""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from ddmr_mj import run as run_cli
from ddmr_mj.control.controllers import HIGH_LEVEL
from ddmr_mj.control.trajectories import eight
from ddmr_mj.core import exits, registry
from ddmr_mj.core.trace import Trace
from ddmr_mj.estimation import ESTIMATORS
from ddmr_mj.model.calibration import Calibration
from ddmr_mj.model.robot import (
    SHIPPED,
    NominalParameters,
    RobotIndex,
    calibration_path,
    load_model,
    load_spec,
    model_path,
)
from ddmr_mj.sensing.sensors import SensorConfig
from ddmr_mj.sim import config as cfg_mod
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.plant import SinglePlant
from ddmr_mj.sim.simulation import run, run_batch
from ddmr_mj.study.metrics import tracking_metrics

REPO = Path(__file__).resolve().parent.parent
EXAMPLES = REPO / "examples"


def _error_line(err: str) -> str:
    lines = [ln for ln in err.strip().splitlines() if ln]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


# ------------------------------------------------------------------------------ robots


def test_actuators_are_matched_to_wheels_by_name_not_by_order(tmp_path):
    """A model that declares its motors in another order than its wheel joints still gets
    each wheel's voltage on that wheel's motor (the hand-written source, one line a motor)."""
    text = model_path("hbe_robocar_contact").read_text()
    block = text[text.index("  <actuator>"):text.index("  </actuator>")]
    lines = [ln for ln in block.splitlines() if "<dcmotor name=" in ln]
    shuffled = block.replace("\n".join(lines), "\n".join(lines[::-1]))
    path = tmp_path / "shuffled.xml"
    path.write_text(text.replace(block, shuffled))
    model = load_model(path)
    idx = RobotIndex.from_model(model)
    assert [model.actuator(int(a)).name for a in idx.actuator] == \
        [f"motor_{w}" for w in idx.wheels]
    assert idx.actuator.tolist() == [3, 2, 1, 0]
    plant = SinglePlant(model)
    plant.set_wheel_ctrl((1.0, 2.0, 3.0, 4.0))  # in wheel order: fl, fr, rl, rr
    assert [plant.data.ctrl[model.actuator(f"motor_{w}").id] for w in idx.wheels] == \
        [1.0, 2.0, 3.0, 4.0]


@pytest.mark.parametrize("name, wheels, per_side", [("hbe_robocar", 4, 2),
                                                     ("hbe_robocar_contact", 4, 2),
                                                     ("husky_contact", 4, 2),
                                                     ("ddmr_caster_contact", 2, 1),
                                                     ("husky", 4, 2),
                                                     ("ddmr_caster", 2, 1)])
def test_each_shipped_robot_compiles_and_follows_the_convention(name, wheels, per_side):
    model = load_model(name)
    idx = RobotIndex.from_model(model)
    assert len(idx.wheels) == wheels and len(idx.right) == len(idx.left) == per_side
    assert all(model.actuator_dyntype == mujoco.mjtDyn.mjDYN_DCMOTOR)
    for i, w in enumerate(idx.wheels):  # right wheels at y < 0, left at y > 0
        y = model.body(f"wheel_{w}").pos[1]
        assert (y < 0) == (i in idx.right)
    assert NominalParameters.from_model(model).wheels_per_side == per_side
    Calibration.load(model=name).check_for(name)  # its calibration is of this model


def test_the_published_servo_model_is_adapted_through_mjspec_not_edited():
    """ddmr_caster.xml drives its wheels with velocity servos under its own names; its robot
    file renames them and puts dcmotors of the stated parameters in their place."""
    text = model_path("ddmr_caster_contact").read_text()
    assert "<velocity" in text and "<dcmotor" not in text and 'name="chassis"' not in text
    model = load_model("ddmr_caster_contact")
    assert model.nu == 2
    for w in ("l", "r"):
        a = model.actuator(f"motor_{w}")
        assert model.actuator_dyntype[a.id] == mujoco.mjtDyn.mjDYN_DCMOTOR
        assert a.gear[0] == 30.0 and model.actuator_gainprm[a.id, 0] == 7.5
        assert model.actuator_gainprm[a.id, 1] == 0.0116
        assert model.actuator_armature[a.id] == 1e-6
        np.testing.assert_array_equal(model.actuator_ctrlrange[a.id], [-12.0, 12.0])
        assert model.joint(int(model.actuator_trnid[a.id, 0])).name == f"wheel_{w}_joint"
    assert NominalParameters.from_model(model).encoder_counts_per_wheel_rev == 650 * 30


@pytest.mark.parametrize("name, measured", [("hbe_robocar", 2.27e-3),
                                            ("hbe_robocar_contact", 3.88e-3),
                                            ("husky_contact", 6.59e-3),
                                            ("ddmr_caster_contact", 2.09e-3), ("husky", 6.00e-3),
                                            ("ddmr_caster", 2.13e-3)])
def test_each_shipped_robot_tracks_the_eight_with_truth_feedback(name, measured):
    """The issue's bar: within 1 cm RMS. Measured (nominal robot, 1 lap, the default
    controller): 2.27 mm on the explicit tyre, 3.88 on MuJoCo's contact, 6.59 and 2.09 mm;
    the Husky and the two-wheel robot on the explicit tyre 6.00 and 2.13 mm; the bound is
    the measurement x 1.5 (the Husky's, 9.9 mm, just inside 1 cm)."""
    res = run(eight(), RunConfig(estimator="truth", model=name))
    rms = tracking_metrics(res.trace)["rms_position_error_m"][0]
    assert rms <= 1.5 * measured < 0.01


def test_husky_chi_is_compared_with_its_ros_driver():
    """Identified chi of the Husky model against the wheel_separation_multiplier of 1.875
    in its ROS driver: the recorded number, and the sign of the difference, in the docs."""
    chi = Calibration.load(model="husky_contact").effective_track_ratio
    assert 2.0 < chi < 2.8  # measured 2.43: the one-point tyres skid more than a Husky's
    ddmr = Calibration.load(model="ddmr_caster_contact").effective_track_ratio
    assert ddmr == pytest.approx(1.0, abs=0.01)  # a differential drive does not skid
    # On the explicit tyre (issue 32): measured 1.8079, 3.6% under the driver's 1.875;
    # the bound is the 10%. The two-wheel robot measured 1.0080.
    tyre = Calibration.load(model="husky").effective_track_ratio
    assert tyre == pytest.approx(1.875, rel=0.10) and tyre == pytest.approx(1.8079, abs=1e-3)
    assert Calibration.load(model="ddmr_caster").effective_track_ratio == \
        pytest.approx(1.0, abs=0.01)


def test_a_model_off_the_convention_is_one_line_naming_the_element(tmp_path, capsys):
    path = tmp_path / "odd.xml"
    path.write_text(model_path().read_text().replace('name="point_A"', 'name="pointA"'))
    assert run_cli.main(["eight", "--model", str(path), "--no-rrd", "--quiet"]) == exits.USAGE
    line = _error_line(capsys.readouterr().err)
    assert "naming convention" in line and "point_A" in line and str(path) in line


def test_a_calibration_of_another_model_is_refused(tmp_path, capsys):
    path = tmp_path / "bot.xml"
    path.write_text(model_path().read_text().replace('mass="1.2"', 'mass="1.3"'))
    (tmp_path / "bot.calibration.json").write_text(
        model_path().with_name("hbe_robocar.calibration.json").read_text())
    assert run_cli.main(["eight", "--model", str(path), "--no-rrd", "--quiet"]) == exits.USAGE
    assert "another version of the model" in _error_line(capsys.readouterr().err)


# --------------------------------------------------------------------- registries, plugins


@pytest.fixture
def plugins():
    yield
    ESTIMATORS.unregister("complementary")
    HIGH_LEVEL.unregister("pursuit")
    registry._loaded.clear()


def _git_status() -> str:
    return subprocess.run(["git", "status", "--porcelain", "ddmr_mj"], cwd=REPO,
                          capture_output=True, text=True).stdout


def test_the_examples_are_short_and_run_from_the_cli_without_touching_the_package(
        tmp_path, capsys, plugins):
    for f in ("complementary_filter.py", "pure_pursuit.py"):
        assert len((EXAMPLES / f).read_text().splitlines()) < 60
    before = _git_status()
    out = tmp_path / "s.json"
    code = run_cli.main(["eight", "--plugin", str(EXAMPLES / "complementary_filter.py"),
                         "--plugin", str(EXAMPLES / "pure_pursuit.py"),
                         "--estimator", "complementary", "--controller", "pursuit",
                         "--imu", "ideal", "--no-rrd", "--quiet", "--summary-json", str(out)])
    assert code == exits.OK, capsys.readouterr().err
    summary = json.loads(out.read_text())
    assert summary["config"]["estimator"] == "complementary"
    assert summary["config"]["controller"] == "pursuit"
    # Measured on the explicit tyre: 2.28 cm RMS tracking, 2.28 cm estimation (the
    # filter has no accelerometer and no slip model; MuJoCo's contact: 2.61); bound x 1.5.
    assert summary["rms_position_error_m"] < 1.5 * 0.0228
    assert _git_status() == before


def test_a_plugin_estimator_runs_in_the_monte_carlo_batched_equal_to_single(tmp_path,
                                                                            plugins):
    registry.load_plugin(str(EXAMPLES / "complementary_filter.py"))
    cfg = RunConfig(estimator="complementary", perturb=True, duration=6.0)
    batch = run_batch(eight(), cfg, [0, 3])
    for i, s in enumerate((0, 3)):
        single = run(eight(), dataclasses.replace(cfg, seed=s)).trace
        for f in ("true_pose", "est_pose", "voltage"):
            np.testing.assert_array_equal(getattr(batch.trace, f)[i], getattr(single, f)[0])
    from ddmr_mj.study import montecarlo

    out = tmp_path / "mc"
    assert montecarlo.main(["eight", "--runs", "2", "--duration", "4", "--quiet", "--out",
                            str(out), "--estimators", "complementary,odometry", "--plugin",
                            str(EXAMPLES / "complementary_filter.py")]) == exits.OK
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["estimators"]) >= {"complementary", "odometry"}
    assert "nees" not in summary["estimators"]["complementary"]  # no covariance claimed


def test_a_registry_derives_the_choices_and_rejects_unknown_names():
    ablated = ("ekf-without-accelerometer", "ekf-without-k", "ekf-without-s",
               "ekf-without-bias", "ekf-without-sideslip", "ekf-without-disturbance-slip",
               "ekf-without-gyro-scale", "ekf-without-asymmetry", "ekf-without-accel-bias",
               "ekf-without-accel-scale", "ekf-without-all")
    base = ("ekf", "ekf-paper", "ukf", "odometry", "truth", "ekf-scale-state",
            "ukf-scale-state", "ekf-yaw-lag")
    assert ESTIMATORS.names() == (*base, *ablated)
    assert ESTIMATORS.batched() == (*base, *ablated)
    assert ESTIMATORS.having("nees") == ("ekf", "ekf-paper", "ukf", "ekf-scale-state",
                                         "ukf-scale-state", "ekf-yaw-lag", *ablated)
    with pytest.raises(ValueError, match="unknown estimator 'kalman'; choose from ekf"):
        RunConfig(estimator="kalman")
    from ddmr_mj.estimation import FilterpyUKF

    ESTIMATORS.register("single-only", FilterpyUKF)
    try:
        with pytest.raises(ValueError, match="no batched implementation"):
            run_batch(eight(), RunConfig(estimator="single-only", duration=1.0), [0])
    finally:
        ESTIMATORS.unregister("single-only")
    with pytest.raises(ValueError, match="already registered"):
        ESTIMATORS.register("ekf", object)


@pytest.mark.parametrize("spec, words", [("no_such_module_x", "No module named"),
                                         ("missing.py", "not found")])
def test_a_bad_plugin_is_one_line_and_exit_2(capsys, spec, words):
    assert run_cli.main(["eight", "--plugin", spec, "--no-rrd"]) == exits.USAGE
    assert words in _error_line(capsys.readouterr().err)


def test_a_plugin_that_fails_to_import_is_named(tmp_path, capsys):
    bad = tmp_path / "broken_plugin.py"
    bad.write_text("raise RuntimeError('boom')\n")
    assert run_cli.main(["eight", "--plugin", str(bad), "--no-rrd"]) == exits.USAGE
    line = _error_line(capsys.readouterr().err)
    assert "broken_plugin.py failed to import: RuntimeError: boom" in line


def test_a_components_name_may_hold_letters_digits_hyphens_and_underscores():
    """Survivor Y09 (sixteenth set): a name with an underscore refused. The registry's
    rule, as its error says: letters, digits, - or _; anything else is refused."""
    from ddmr_mj.core.registry import Registry

    reg = Registry("estimator")
    for name in ("my_filter", "ekf-2", "UKF_v3-b"):
        reg.register(name, object)
    assert reg.names() == ("my_filter", "ekf-2", "UKF_v3-b")
    for bad in ("", "my filter", "ekf/2", "ekf.v2"):
        with pytest.raises(ValueError, match="letters, digits"):
            reg.register(bad, object)


def test_a_plugin_path_is_taken_whole_after_the_equals_sign():
    """Survivor Y07 (sixteenth set): ``--plugin=PATH`` cut at its last ``=``. Plugins are
    read from the argument list before the parser is built; a path may hold ``=``."""
    from ddmr_mj.core.registry import plugin_args

    argv = ["eight", "--plugin=runs/k=2/my_filter.py", "--plugin", "a=b", "--plugin"]
    assert plugin_args(argv) == ["runs/k=2/my_filter.py", "a=b"]


def test_a_plugin_that_failed_to_import_is_imported_again_once_fixed(tmp_path):
    """Survivor Y10 (sixteenth set): a plugin marked loaded before its import, so that one
    that failed was skipped on the next try in the same process (a notebook: fix the
    file, run the cell again). The second import, of the fixed file, registers it."""
    from ddmr_mj.core.registry import load_plugin
    from ddmr_mj.estimation import ESTIMATORS

    path = tmp_path / "retried_plugin.py"
    path.write_text("raise RuntimeError('not yet')\n")
    with pytest.raises(exits.UsageError, match="not yet"):
        load_plugin(str(path))
    path.write_text("from ddmr_mj.estimation import ESTIMATORS\n"
                    "from ddmr_mj.estimation.filters import OdometryEstimator\n"
                    "ESTIMATORS.register('retried', OdometryEstimator)\n")
    try:
        load_plugin(str(path))
        assert "retried" in ESTIMATORS
    finally:
        ESTIMATORS.unregister("retried")


# ----------------------------------------------------------------------------- config


def test_the_example_config_lists_every_key_with_its_default():
    assert cfg_mod.from_toml(EXAMPLES / "run.toml") == RunConfig()
    text = (EXAMPLES / "run.toml").read_text()
    fields = cfg_mod.as_dict(RunConfig())
    for key, value in fields.items():
        if isinstance(value, dict):
            assert f"[{key}]" in text
            for sub in value:
                assert sub in text, (key, sub)
        else:
            assert key in text, key
    assert "[factors]" in text


def test_a_config_file_sets_nested_values_and_the_cli_overrides_it(tmp_path):
    path = tmp_path / "r.toml"
    path.write_text('[run]\nseed = 7\nestimator = "odometry"\nduration = 2.0\n'
                    '[sensors]\ngyro_noise_density = 3e-4\n[highlevel]\nmethod = "frozen"\n'
                    '[factors]\nmass_scale = 1.1\n')
    c = cfg_mod.from_toml(path)
    assert (c.seed, c.estimator, c.duration) == (7, "odometry", 2.0)
    assert c.sensors.gyro_noise_density == 3e-4 and c.highlevel.method == "frozen"
    assert c.factors.mass_scale == 1.1 and c.factors.inertia_scale == 1.0
    assert c.sensors.gyro_bias_walk == RunConfig().sensors.gyro_bias_walk
    args = run_cli.build_parser().parse_args(["eight", "--config", str(path), "--seed", "3"])
    merged = run_cli.run_config(args, None)
    assert merged.seed == 3 and merged.estimator == "odometry"
    assert cfg_mod.from_toml(tmp_path / "r.toml") == c  # a round trip through to_toml:
    again = tmp_path / "again.toml"
    again.write_text(cfg_mod.to_toml(cfg_mod.as_dict(c)))
    assert cfg_mod.from_toml(again) == c


@pytest.mark.parametrize("text, words", [
    ('[run]\nestimatr = "ekf"\n', "[run]: unknown key 'estimatr'; known: estimator"),
    ('[sensor]\ngyro_noise_density = 1e-4\n', "unknown table [sensor]"),
    ('[sensors]\ngyro_noise_density = -1.0\n', "gyro_noise_density must be finite and >= 0"),
    ('[sensors]\ngyro_noise_density = "big"\n', "gyro_noise_density: expected a number"),
    ('[run]\nseed = 1.5\n', "seed: expected an integer"),
    ('[run]\nperturb = 1\n', "perturb: expected true or false"),
    ('[run]\ninitial_offset = [0.0, 1.0]\n', "expected a list of 3 numbers"),
    ('[run]\nestimator = "nope"\n', "unknown estimator 'nope'"),
    ('[run]\nduration = 1.005\n', "not a whole number of 20 ms"),
    ('[highlevel]\nmethod = "lqg"\n', "method must be one of"),
    ('[ranges]\nmass = 0.2\nsize = 3\n', "[ranges]: unknown key 'size'"),
    ('[run\n', "is not valid TOML"),
])
def test_a_bad_config_file_is_one_line_and_exit_2(tmp_path, capsys, text, words):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert run_cli.main(["eight", "--config", str(path), "--no-rrd", "--quiet"]) == \
        exits.USAGE
    line = _error_line(capsys.readouterr().err)
    assert words in line and str(path) in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_the_effective_config_is_in_the_summary_and_the_recording(tmp_path):
    import rerun.chunk as rrc

    path = tmp_path / "r.toml"
    path.write_text('[sensors]\ngyro_noise_density = 3e-4\n')
    rrd, js = tmp_path / "r.rrd", tmp_path / "s.json"
    assert run_cli.main(["eight", "--config", str(path), "--duration", "1", "--rrd", str(rrd),
                         "--summary-json", str(js), "--quiet"]) == exits.OK
    summary = json.loads(js.read_text())
    assert summary["config"]["sensors"]["gyro_noise_density"] == 3e-4
    assert summary["config"]["duration"] == 1.0
    text = ""
    for chunk in rrc.RrdReader(str(rrd)).stream():
        if chunk.entity_path == "/meta":
            text += str(chunk.to_record_batch().to_pylist())
    assert "gyro_noise_density = 0.0003" in text and "[highlevel]" in text


# ------------------------------------------------------------------------------ trace


def test_every_trace_array_declares_its_time_axis_and_truncation_follows_it():
    res = run(eight(), RunConfig(estimator="odometry", duration=2.0), truncate=False)
    tr = res.trace
    assert {f.name for f in Trace.arrays()} >= {"true_pose", "voltage", "qpos", "command"}
    tr.n_done = 30
    cut = tr.truncated()
    per = tr.per
    for f in Trace.arrays():
        v = getattr(cut, f.name)
        if v is None or f.metadata["axis"] is None:
            continue
        n = {"hl": 31, "command": 30, "ll": 30 * per, "ll_end": 30 * per + 1}
        assert (v.shape[1] if f.metadata["per_robot"] else v.shape[0]) == \
            n[f.metadata["axis"]], f.name


def test_ddmr_mj_console_script_has_the_subcommands():
    exe = Path(sys.executable).with_name("ddmr-mj")
    p = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0
    for sub in ("run", "montecarlo", "calibrate", "reproduce"):
        assert f"  {sub} " in p.stdout
    p = subprocess.run([str(exe), "frobnicate"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "unknown subcommand 'frobnicate'" in _error_line(p.stderr)
    p = subprocess.run([str(exe), "run", "--help"], capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 0 and p.stdout.startswith("usage: ddmr-mj run ")
    p = subprocess.run([str(exe), "--version"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and p.stdout.startswith("ddmr_mj ")


def test_shipped_robots_are_the_documented_three_each_on_the_explicit_tyre_by_default(capsys):
    """Each shipped robot's plain name is the robot on the explicit tyre (the plugin applies
    its tyre forces, its tyres' MuJoCo contacts are off); NAME_contact is its source on
    MuJoCo's contact; a generated file's stem is refused with one line naming the robot."""
    from ddmr_mj.model.tyre_plugin import PLUGIN

    assert set(SHIPPED) == {"hbe_robocar", "husky", "ddmr_caster", "hbe_robocar_contact",
                            "husky_contact", "ddmr_caster_contact"}
    assert model_path() == model_path("hbe_robocar")
    for name in ("hbe_robocar", "husky", "ddmr_caster"):
        tyre, contact = load_model(name), load_model(name + "_contact")
        assert model_path(name).name == model_path(name + "_contact").stem + "_tyre.xml"
        for m, on_tyre in ((tyre, True), (contact, False)):
            assert (m.nplugin == 1) == on_tyre, name
            tyres = [m.geom(f"wheel_{w}_tyre") for w in RobotIndex.from_model(m).wheels]
            # the explicit tyre switches the tyre geoms' MuJoCo contacts off
            assert all((g.contype[0] == 0 and g.conaffinity[0] == 0) == on_tyre
                       for g in tyres), name
        assert any(p.plugin_name == PLUGIN for p in load_spec(name).plugins), name
    for old, new in (("hbe_robocar_tyre", "hbe_robocar"), ("husky_tyre", "husky"),
                     ("ddmr_caster_tyre", "ddmr_caster")):
        assert run_cli.main(["eight", "--model", old, "--no-rrd", "--quiet"]) == exits.USAGE
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and f"tyre is {new}," in err, err


@pytest.mark.parametrize("name", ["hbe_robocar_contact", "husky_contact", "ddmr_caster_contact",
                                  "hbe_robocar", "husky", "ddmr_caster"])
def test_the_low_level_design_model_predicts_each_robots_voltage_step(name):
    """Physics, not the design's own inverse: from rest, a quarter of the voltage limit on
    every wheel; the design model's common mode (its mass share M / (4 w) with w wheels a
    side, the reflected inertia, the back-EMF) against MuJoCo's side speed over 0.5 s.
    Measured: at most 0.2% of the final speed on each robot (0.1% on the Husky); the
    two-wheel robot designed as if it had two wheels a side is 7.1% off. Bound 0.6%. On
    the explicit tyre 0.80%, bound 1.2% (1.5 times): its friction is regularised below
    2 cm/s of slip, so a wheel pulling the robot creeps, which the rolling design model
    leaves out; the Husky and the two-wheel robot on it 1.01% and 1.11%, bounds 1.5 and
    1.7% (1.5 times)."""
    import scipy.linalg

    from ddmr_mj.control.lowlevel import design_model
    from ddmr_mj.sim.plant import initial_qpos

    model = load_model(name)
    p, c = NominalParameters.from_model(model), Calibration.load(model=name)
    a_c, b_c, *_ = design_model(p, c)
    plant = SinglePlant(model)
    plant.set_qpos(initial_qpos(plant.qpos0, plant.index, np.zeros((1, 3))))
    u = 0.25 * p.voltage_limit
    plant.set_wheel_ctrl([u] * len(plant.index.wheels))
    t = 0.01 * np.arange(1, 51)
    measured = []
    for _ in t:
        plant.step(round(0.01 / model.opt.timestep))
        measured.append(np.mean(plant.data.qvel[plant.index.wheel_dofadr]) * p.wheel_radius)
    steady = np.linalg.solve(a_c, b_c @ [u, u])
    predicted = [((scipy.linalg.expm(a_c * tk) - np.eye(2)) @ steady)[0] for tk in t]
    err = np.max(np.abs(np.array(predicted) - measured)) / np.max(np.abs(measured))
    assert err < {"hbe_robocar": 0.012, "husky": 0.015,
                  "ddmr_caster": 0.017}.get(name, 0.006)


def test_an_installed_entry_point_plugin_is_loaded_at_startup(monkeypatch, tmp_path, capsys,
                                                              plugins):
    """A package that declares ``[project.entry-points."ddmr_mj.plugins"]`` registers its
    components when a command starts, with no --plugin."""
    import importlib.metadata

    monkeypatch.syspath_prepend(str(EXAMPLES))
    monkeypatch.delitem(sys.modules, "pure_pursuit", raising=False)  # imported afresh
    ep = importlib.metadata.EntryPoint(name="pursuit", value="pure_pursuit",
                                       group=registry.ENTRY_POINT_GROUP)
    monkeypatch.setattr(importlib.metadata, "entry_points",
                        lambda group=None: [ep] if group == registry.ENTRY_POINT_GROUP else [])
    assert "pursuit" not in HIGH_LEVEL
    assert run_cli.main(["eight", "--controller", "pursuit", "--estimator", "truth",
                         "--duration", "2", "--no-rrd", "--quiet"]) == exits.OK
    assert "pursuit" in HIGH_LEVEL


def test_the_two_wheel_robots_ekf_learns_a_perturbed_wheels_yaw_rate_scale():
    """A bug once (CHANGELOG): k's prior std was the calibration's chi deviation alone, 0.003% on a
    robot that does not skid, so a 4% larger wheel's yaw-rate error stayed unexplained
    (ANEES 6809). Measured: k = 1.0416 after one lap, for a rolling radius of 1.0384 x the
    nominal (1.0415). Bound: k within 1.5 x the measured 0.0032 of the truth. The
    ideal IMU: with a gyro scale error s the filter can learn only (1 + s) k (ekf-scale-state's
    gyro scale state says so; seed 0's MPU-6050, s = -1.04%, gives k = 1.0316)."""
    from ddmr_mj.core.numbers import ScalarOps
    from ddmr_mj.estimation import make_estimator
    from ddmr_mj.model.perturbation import PerturbationFactors

    res = run(eight(), RunConfig(model="ddmr_caster_contact", perturb=True, disturbance=False,
                                 sensors=SensorConfig.ideal(),
                                 factors=PerturbationFactors(wheel_radius_scale=1.04)))
    tr = res.trace
    est = make_estimator("ekf", res.setup.nav, res.setup.ref.pose[:1], ScalarOps)
    for j in range(1, len(tr.t_hl)):
        est.step(*tr.enc_disp[:, j].T, tr.gyro[:, j], tr.accel_y[:, j], tr.true_pose[:, j])
    rolling = 1.04 * Calibration.load(model="ddmr_caster_contact").effective_wheel_radius / \
        NominalParameters.from_model(load_model("ddmr_caster_contact")).wheel_radius
    assert abs(est.x[0, 6] - rolling) < 1.5 * 0.0032


#: One turn in place, one arc and one straight drive of each added robot: the three kinds
#: of manoeuvre the fit uses, driven again in about 2 s (the whole identification, about
#: 30 s a robot, is run afresh for the HBE-RoboCar in test_skidsteer_and_calibration).
_RECHECKED = ("spin 0.15", "arc v=0.2 R=0.5", "straight 0.1")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["husky_contact", "ddmr_caster_contact", "hbe_robocar", "husky",
                                  "ddmr_caster"])
def test_each_added_robot_reproduces_its_committed_calibration(name):
    """The committed file is this MJCF's (its hash) and this physics' output: three of its
    manoeuvres driven afresh give its rows to 1e-6 relative, and its chi and rolling radius
    are the least-squares fits of its own rows (the documented method, recomputed here)."""
    from ddmr_mj.model.manoeuvres import SteadyState, drive_steady
    from ddmr_mj.model.robot import calibration_path, model_sha256

    doc = json.loads(calibration_path(name).read_text())
    assert doc["provenance"]["model_sha256"] == model_sha256(name)
    rows = {r["manoeuvre"]: r for r in doc["manoeuvres"]}
    mj = load_model(name)
    fields = [f.name for f in dataclasses.fields(SteadyState)]
    for label in _RECHECKED:
        row = rows[label]
        fresh = drive_steady(mj, row["v_right_cmd"], row["v_left_cmd"])
        for f in fields:
            assert getattr(fresh, f) == pytest.approx(row[f], rel=1e-6, abs=1e-9), (label, f)
    half = NominalParameters.from_model(mj).half_track
    turns = [r for r in doc["manoeuvres"] if not r["manoeuvre"].startswith("straight")]
    x = np.array([(r["v_right"] - r["v_left"]) / (2 * half) for r in turns])
    y = np.array([r["omega"] for r in turns])
    ident = doc["identified"]
    assert ident["effective_track_ratio"] == pytest.approx((x @ x) / (x @ y), rel=1e-9)
    straight = [r for r in doc["manoeuvres"] if r["manoeuvre"].startswith("straight")]
    rim = np.array([0.5 * (r["v_right"] + r["v_left"]) for r in straight])
    fwd = np.array([r["forward_speed"] for r in straight])
    assert ident["rolling_radius_ratio"] == pytest.approx(rim @ fwd / (rim @ rim), rel=1e-9)


@pytest.mark.slow
def test_a_users_robot_is_calibrated_beside_it_and_then_runs(tmp_path, capsys, monkeypatch):
    """The whole path for a new MJCF: no calibration yet (a run says how to make one),
    ``calibrate --model`` writes it beside the model, keyed by its hash, then it runs.
    The identification is shortened to one manoeuvre of each kind and one disturbance seed
    (what it measures is tested on the shipped robots)."""
    from ddmr_mj.study import calibrate

    every = calibrate.manoeuvres
    monkeypatch.setattr(calibrate, "manoeuvres", lambda *a, **k: [
        m for m in every(*a, **k) if m[0] in _RECHECKED])
    monkeypatch.setattr(calibrate, "DISTURBANCE_SEEDS", (0,))
    monkeypatch.setattr(calibrate, "DISTURBANCE_MEASURE_S", 4.0)

    path = tmp_path / "bot.xml"
    path.write_text(model_path().read_text().replace("<mujoco model=", "<!-- mine -->\n"
                                                                       "<mujoco model="))
    assert run_cli.main(["eight", "--model", str(path), "--no-rrd", "--quiet"]) == exits.USAGE
    assert f"ddmr-mj calibrate --model {path}" in _error_line(capsys.readouterr().err)
    assert calibrate.main(["--model", str(path)]) == exits.OK
    doc = json.loads((tmp_path / "bot.calibration.json").read_text())
    from ddmr_mj.model.robot import model_sha256

    assert doc["provenance"]["model_sha256"] == model_sha256(path)
    assert doc["provenance"]["command"] == f"ddmr-mj calibrate --model {path}"
    assert sorted(r["manoeuvre"] for r in doc["manoeuvres"]) == sorted(_RECHECKED)
    assert run_cli.main(["eight", "--model", str(path), "--duration", "2", "--no-rrd",
                         "--quiet"]) == exits.OK


def _nan_after(monkeypatch, plant: str, steps: int) -> None:
    """Make the loop's ``plant`` class (SinglePlant or BatchPlant) set every robot's x to
    NaN after ``steps`` low-level steps."""
    from ddmr_mj.sim import plant as plants
    from ddmr_mj.sim import simulation

    base = getattr(plants, plant)

    class NanAfter(base):
        n = 0

        def step(self, nstep):
            super().step(nstep)
            NanAfter.n += 1
            if NanAfter.n == steps:
                self.qpos[:, 0] = np.nan

    monkeypatch.setattr(simulation, plant, NanAfter)


def test_a_run_that_diverges_is_cut_at_the_divergence(monkeypatch):
    """run() returns the part done (its default), not the zeros after it."""
    _nan_after(monkeypatch, "SinglePlant", 101)
    tr = run(eight(), RunConfig(estimator="truth", duration=4.0)).trace
    assert tr.stopped == ("simulation diverged at t = 1.020 s (MuJoCo found NaN or huge "
                          "values in the state and reset it)")  # at its next step
    assert len(tr.t_hl) == tr.true_pose.shape[1] == 52 and tr.voltage.shape[1] == 102


def test_a_state_mujoco_resets_is_a_divergence_and_says_so(monkeypatch):
    # A huge velocity: MuJoCo warns and resets the state at its next step, so the pose is
    # finite again (the start pose) and only its warning counter tells.
    from ddmr_mj.sim import plant as plants
    from ddmr_mj.sim import simulation

    class Blowup(plants.SinglePlant):
        n = 0

        def step(self, nstep):
            super().step(nstep)
            Blowup.n += 1
            if Blowup.n == 101:
                self.data.qvel[:] = 1e30

    monkeypatch.setattr(simulation, "SinglePlant", Blowup)
    tr = run(eight(), RunConfig(estimator="truth", duration=4.0)).trace
    assert tr.stopped == ("simulation diverged at t = 1.020 s (MuJoCo found NaN or huge "
                          "values in the state and reset it)")
    assert np.isfinite(tr.true_pose).all()


def test_a_batch_whose_every_robot_diverges_is_cut_there(monkeypatch):
    # NaN after the 102nd step, the last of a control period: the loop reads it before
    # MuJoCo steps (and resets) again, so the state it finds is non-finite.
    _nan_after(monkeypatch, "BatchPlant", 102)
    res = run_batch(eight(), RunConfig(estimator="odometry", duration=4.0), [0, 1])
    tr = res.trace
    assert tr.stopped == "simulation diverged at t = 1.020 s (non-finite state)"
    assert tr.true_pose.shape[:2] == (2, 52) and tr.voltage.shape[1] == 102
    np.testing.assert_array_equal(tr.diverged_at, [51, 51])


def test_a_floorless_robot_gets_a_floor_and_one_not_on_it_is_refused(
        tmp_path, capsys, monkeypatch):
    """Bug (issue 36): a model without a floor (collections keep it in a separate scene
    file) calibrated on a free-falling robot and exited 0 with chi = -17072.57 and
    L_eff = -3206 m. A model without a floor now gets the package's, and says so; a robot
    still not on its floor (a floor that collides with nothing) makes calibrate exit 2
    naming the quantity and the likely cause; and a calibration file with such values is
    refused when it is loaded."""
    import re

    from ddmr_mj.study import calibrate

    every = calibrate.manoeuvres
    monkeypatch.setattr(calibrate, "manoeuvres", lambda *a, **k: [
        m for m in every(*a, **k) if m[0] in _RECHECKED])
    monkeypatch.setattr(calibrate, "DISTURBANCE_SEEDS", (0,))
    monkeypatch.setattr(calibrate, "DISTURBANCE_MEASURE_S", 4.0)
    # On MuJoCo's contact: the explicit tyre's plugin is its own floor at z = 0.
    text = model_path("hbe_robocar_contact").read_text()
    floor = re.search(r'<geom name="floor"[^>]*/>', text).group(0)
    path = tmp_path / "floorless.xml"
    path.write_text(text.replace(floor, ""))
    assert calibrate.main(["--model", str(path)]) == exits.OK
    captured = capsys.readouterr()
    assert "note: floorless.xml has no floor; the package's" in captured.err
    chi = json.loads((tmp_path / "floorless.calibration.json").read_text())[
        "identified"]["effective_track_ratio"]
    assert 1.5 < chi < 2.2, chi  # the robot on a floor (1.84 on its own)
    ghost = tmp_path / "ghost.xml"
    ghost.write_text(text.replace(floor, floor.replace("<geom ", '<geom contype="0" '
                                                                 'conaffinity="0" ')))
    assert calibrate.main(["--model", str(ghost)]) == exits.USAGE
    line = _error_line(capsys.readouterr().err)
    # It falls through the floor that collides with nothing: the fall check sees it first.
    assert "the robot fell during the manoeuvre" in line and "a floor it falls through" in \
        line, line
    assert not (tmp_path / "ghost.calibration.json").exists()
    # A calibration file with nonsense in it (as an older version wrote): refused on load.
    doc = json.loads(calibration_path().read_text())
    doc["identified"]["effective_track_ratio"] = -17072.57
    bad = tmp_path / "bad.calibration.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(exits.UsageError, match="no floor under the robot"):
        Calibration.load(bad)
    doc["identified"]["effective_track_ratio"] = 1.6
    doc["identified"]["rolling_radius_ratio"] = 0.02
    bad.write_text(json.dumps(doc))
    with pytest.raises(exits.UsageError, match=r"rolling radius is 0\.02 times"):
        Calibration.load(bad)


def _published_style(tmp_path: Path) -> Path:
    """The HBE-RoboCar (on MuJoCo's contact) written as published models often are: the
    chassis ``base_link`` with an unnamed free joint, each wheel's joint and tyre geom
    sharing one name (``fl_wheel``), a light aimed at ``base_link``, and the floor in an
    included file. Its robot file renames it back into the convention."""
    import re

    text = model_path("hbe_robocar_contact").read_text()
    floor = re.search(r'<geom name="floor"[^>]*/>', text).group(0)
    text = text.replace(floor, '<light name="spot" mode="targetbody" target="base_link" '
                               'pos="0 0 2"/><camera name="chase" mode="targetbody" '
                               'target="base_link" pos="-1 0 1"/>')
    text = text.replace("</worldbody>", '</worldbody>\n  <include file="floor.xml"/>', 1)
    text = text.replace('<body name="chassis"', '<body name="base_link"')
    text = text.replace('<freejoint name="root"/>', "<freejoint/>")
    for w in ("fl", "fr", "rl", "rr"):
        text = text.replace(f"wheel_{w}_joint", f"{w}_wheel").replace(f"wheel_{w}_tyre",
                                                                     f"{w}_wheel")
    (tmp_path / "floor.xml").write_text(f"<mujoco><worldbody>{floor}</worldbody></mujoco>\n")
    path = tmp_path / "pub.xml"
    path.write_text(text)
    wheels = ("fl", "fr", "rl", "rr")
    (tmp_path / "pub.robot.toml").write_text(
        '[rename]\nbase_link = "chassis"\n[rename.joint]\n'
        + "".join(f'{w}_wheel = "wheel_{w}_joint"\n' for w in wheels) + "[rename.geom]\n"
        + "".join(f'{w}_wheel = "wheel_{w}_tyre"\n' for w in wheels))
    return path


def test_a_published_style_model_runs_with_only_its_robot_file(tmp_path):
    """Bugs (issue 36): a light aimed at a renamed body broke the rename (exit 3); an
    unnamed free joint had no way in; a joint and its geom sharing a name could not both
    be renamed (TOML cannot repeat a key); an edit to an included file left the old
    calibration accepted. Each on a stand-in model: it compiles with the robot file
    alone into the very robot it was made from (its parameters, its light and its camera
    aimed at the chassis), and an edit to its included floor changes its calibration key.
    (Survivor E31 of the fifth set: the camera's target left at the old name.)"""
    from ddmr_mj.model.robot import model_sha256

    path = _published_style(tmp_path)
    model, nominal = load_model(path), load_model("hbe_robocar_contact")
    assert model.joint("root").type == mujoco.mjtJoint.mjJNT_FREE
    assert model.light("spot").targetbodyid == model.body("chassis").id
    assert model.camera("chase").targetbodyid == model.body("chassis").id
    assert NominalParameters.from_model(model) == NominalParameters.from_model(nominal)
    for w in ("fl", "fr", "rl", "rr"):
        assert model.geom(f"wheel_{w}_tyre").bodyid == model.body(f"wheel_{w}").id
        assert model.actuator(f"motor_{w}").trnid[0] == model.joint(f"wheel_{w}_joint").id
    before = model_sha256(path)
    floor = tmp_path / "floor.xml"
    floor.write_text(floor.read_text().replace('friction="0.9', 'friction="0.5'))
    assert model_sha256(path) != before
    # A shared name under the plain [rename] is one line naming both kinds.
    (tmp_path / "pub.robot.toml").write_text('[rename]\nbase_link = "chassis"\n'
                                             'fl_wheel = "wheel_fl_joint"\n')
    with pytest.raises(exits.UsageError, match=r"names a joint and a geom; rename it under "
                                                r"\[rename\.joint\] or \[rename\.geom\]"):
        load_model(path)


def test_motors_from_a_datasheet_are_the_motors_it_describes(tmp_path, capsys):
    """Issue 36, item 3: a user has a gearmotor's datasheet, not a motor constant. The
    HBE-RoboCar's motor written as its datasheet would give it (output shaft at 12 V:
    no-load 12 / (0.0116 x 30) rad/s = 329.3 rpm, stall 30 x 0.0116 x 12 / 7.5 = 0.557 N m,
    gear 30, mechanical time constant R J / K^2 = 0.0557 s) derives the very motor of its
    MJCF (1e-9), and a datasheet missing a value is one line naming it; a table of the
    motor's own constants missing one is not a datasheet, and its line names that one."""
    import math

    from ddmr_mj.model.adapt import derive

    rpm = 12 / (0.0116 * 30) * 30 / math.pi
    tau_m = 7.5 * 1e-6 / 0.0116**2
    sheet = {"gear": 30, "voltage": 12, "no_load_speed_rpm": rpm,
             "stall_torque_nm": 30 * 0.0116 * 12 / 7.5, "mechanical_time_constant_s": tau_m}
    got, note = derive(sheet)
    assert got == pytest.approx({"gear": 30, "resistance": 7.5, "motorconst": 0.0116,
                                 "armature": 1e-6, "voltage": 12}, rel=1e-9, abs=0)
    assert note.startswith("from the datasheet: motorconst 0.0116 V s/rad, resistance 7.5")
    path = _published_style(tmp_path)
    toml = (tmp_path / "pub.robot.toml").read_text()
    (tmp_path / "pub.robot.toml").write_text(toml + "[dcmotor]\n" + "".join(
        f"{k} = {v!r}\n" for k, v in sheet.items()))
    params = NominalParameters.from_model(load_model(path))
    nominal = NominalParameters.from_model(load_model("hbe_robocar_contact"))
    for name in ("resistance", "torque_constant", "rotor_inertia", "gear", "voltage_limit"):
        assert getattr(params, name) == pytest.approx(getattr(nominal, name), rel=1e-9), name
    (tmp_path / "pub.robot.toml").write_text(toml + "[dcmotor]\ngear = 30\nvoltage = 12\n"
                                                    "no_load_speed_rpm = 329\narmature = 1e-6\n")
    with pytest.raises(exits.UsageError, match=r"needs gear, voltage, no_load_speed_rpm, "
                                               r"stall_torque_nm .*missing stall_torque_nm"):
        load_model(path)
    for given in ("resistance", "motorconst"):  # the motor's own constants, one left out
        own = {"gear": 30, "voltage": 12, "armature": 1e-6, given: 7.5}
        assert derive(own) == (own, "")  # not a datasheet: passed on as they are
        (tmp_path / "pub.robot.toml").write_text(toml + "[dcmotor]\n" + "".join(
            f"{k} = {v!r}\n" for k, v in own.items()))
        other = "motorconst" if given == "resistance" else "resistance"
        with pytest.raises(exits.UsageError, match=rf"\[dcmotor\] needs exactly .*"
                                                   rf"\(missing {other}\)"):
            load_model(path)


def test_a_robot_files_misspelt_section_is_refused_naming_the_known_ones(tmp_path):
    """A misspelt section ([dcmotr]) would leave the robot's motors as its MJCF has them,
    unseen: it is one line naming it and the sections there are."""
    from ddmr_mj.model.adapt import SECTIONS, read_robot_file

    path = tmp_path / "r.robot.toml"
    path.write_text("[dcmotr]\ngear = 30\n")
    with pytest.raises(exits.UsageError, match=r"unknown section \[dcmotr\]; known: "
                                               + ", ".join(SECTIONS)):
        read_robot_file(path)
    path.write_text("[dcmotor]\ngear = 30\n")
    assert read_robot_file(path) == {"dcmotor": {"gear": 30}}


@pytest.mark.parametrize("give", ["both", "neither"])
def test_a_datasheet_gives_the_rotor_inertia_one_way_only(give):
    """A datasheet gives the rotor's inertia as the armature or as the mechanical time
    constant: both (which may disagree) or neither is refused, naming the two, rather than
    one silently winning."""
    from ddmr_mj.model.adapt import derive

    sheet = {"gear": 30, "voltage": 12, "no_load_speed_rpm": 329.3, "stall_torque_nm": 0.557}
    if give == "both":
        sheet.update(armature=1e-6, mechanical_time_constant_s=0.0557)
    with pytest.raises(ValueError, match="one of armature or mechanical_time_constant_s"):
        derive(sheet)


def test_the_package_is_the_api_a_notebook_uses(tmp_path):
    """Issue 37, item 2: ``import ddmr_mj as dm`` exposed only ``__version__`` and a run
    needed eight imports. ``dm.run`` takes a scenario's name and RunConfig fields and
    gives the run's figures (those of the simulation's own trace), ``dm.run_batch`` each
    robot's, ``plot()`` a figure with labelled axes; a duration past the path's end warns
    in one line; the package does not load NumPy until the API is used; and it works
    from any directory."""
    import warnings

    import ddmr_mj as dm

    res = dm.run("eight", estimator="ukf", perturb=True, seed=3, duration=4.0)
    assert isinstance(res.metrics["rms_position_error_m"], float)
    direct = run(eight(), RunConfig(estimator="ukf", perturb=True, seed=3,
                                    duration=4.0)).trace
    assert res.metrics["rms_position_error_m"] == tracking_metrics(direct)[
        "rms_position_error_m"][0]
    assert res.metrics["overconfident"] in (0.0, 1.0)
    batch = dm.run_batch("eight", seeds=[3, 4], estimator="ukf", perturb=True, duration=4.0)
    assert batch.metrics["rms_position_error_m"][0] == res.metrics["rms_position_error_m"]
    fig = res.plot()
    labels = [(a.get_xlabel(), a.get_ylabel()) for a in fig.axes]
    assert labels == [("x (m)", "y (m)"), ("time (s)", "position error (cm)")]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        dm.run("eight", duration=46.0)
    assert len(caught) == 1 and "past the end of eight (44.86 s)" in str(caught[0].message)
    p = subprocess.run([sys.executable, "-c", "import sys, ddmr_mj as dm; "
                        "assert 'numpy' not in sys.modules; "
                        "print(dm.run('eight', seed=3, duration=2.0).metrics['rms_position_"
                        "error_m'])"], cwd=tmp_path, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0 and float(p.stdout) > 0, p.stderr


def test_every_per_robot_array_of_a_trace_leads_with_the_robot_axis():
    """One convention for the robot axis: every field the Trace declares per robot (the
    desired pose too) is (robots, ...) in a single run, a batch, a subset and a stack; only
    the shared time axes have none."""
    import ddmr_mj as dm

    one = dm.run("eight", seed=1, duration=1.0).trace
    batch = dm.run_batch("eight", seeds=[1, 2, 3], duration=1.0).trace
    picked, stacked = batch.robots([2, 0]), Trace.stack([one, one])
    for tr, n in ((one, 1), (batch, 3), (picked, 2), (stacked, 2)):
        m = len(tr.t_hl)
        assert tr.ref_pose.shape == tr.true_pose.shape == tr.est_pose.shape == (n, m, 3)
        for f in Trace.arrays():
            v = getattr(tr, f.name)
            if f.metadata["per_robot"] and v is not None:
                assert v.shape[0] == n, f.name
            elif not f.metadata["per_robot"]:
                assert v.ndim == 1, f.name  # t_hl, t_ll
    np.testing.assert_array_equal(batch.ref_pose[1], one.ref_pose[0])
    np.testing.assert_array_equal(picked.true_pose[0], batch.true_pose[2])


def test_a_trace_is_a_dataframe_of_its_own_samples():
    """Issue 37, item 2: ``res.trace.to_dataframe()``, one row per robot and instant,
    each column the trace's own array (robot 1's rows are robot 1's samples)."""
    import ddmr_mj as dm

    tr = dm.run_batch("eight", seeds=[1, 2], duration=1.0).trace
    df = tr.to_dataframe()
    m = len(tr.t_hl)
    assert len(df) == 2 * m and list(df["robot"].unique()) == [0, 1]
    one = df[df["robot"] == 1]
    np.testing.assert_array_equal(one["t"], tr.t_hl)
    np.testing.assert_array_equal(one[["est_x", "est_y", "est_theta"]], tr.est_pose[1])
    np.testing.assert_array_equal(one[["true_x", "true_y", "true_theta"]], tr.true_pose[1])
    np.testing.assert_array_equal(one[["ref_x", "ref_y", "ref_theta"]], tr.ref_pose[1])
    np.testing.assert_array_equal(one["nis_accel"], tr.nis[1, :, 1])
    np.testing.assert_array_equal(one["gated_gyro"], tr.gated[1, :, 0])
    np.testing.assert_array_equal(one["accel_y"], tr.accel_y[1])


def test_every_dataframe_column_is_its_own_array_of_a_made_up_trace():
    """Survivor S38 (eleventh set): the DataFrame's accelerometer gate column read from the
    gyro's; a run without gates has both all False, so its columns were the same. A trace
    whose every array holds its own distinct values: each column of each robot is its
    array's, and the time column its instants."""
    from ddmr_mj.core.trace import Trace

    n, n_hl = 3, 4
    tr = Trace.empty(n, n_hl, 2, 0.02, 0.01, np.zeros((n_hl + 1, 3)),
                     {"true_pose": (3,), "est_pose": (3,), "p_pose": (3, 3), "nis": (2,)},
                     None)
    rng = np.random.default_rng(11)
    for name in ("ref_pose", "true_pose", "est_pose", "belief", "gyro", "accel_y", "nis",
                 "innovation"):
        getattr(tr, name)[...] = rng.standard_normal(getattr(tr, name).shape)
    tr.gated[...] = rng.random(tr.gated.shape) < 0.5
    tr.gated[0, 0] = (True, False)  # the two sensors differ at least once
    df = tr.to_dataframe()
    for i in range(n):
        one = df[df["robot"] == i]
        np.testing.assert_array_equal(one["t"], tr.t_hl)
        for name, pose in (("ref", tr.ref_pose), ("true", tr.true_pose), ("est", tr.est_pose)):
            for c, col in enumerate(("x", "y", "theta")):
                np.testing.assert_array_equal(one[f"{name}_{col}"], pose[i, :, c])
        for name in ("belief", "gyro", "accel_y"):
            np.testing.assert_array_equal(one[name], getattr(tr, name)[i])
        for s, sensor in enumerate(("gyro", "accel")):
            np.testing.assert_array_equal(one[f"nis_{sensor}"], tr.nis[i, :, s])
            np.testing.assert_array_equal(one[f"innovation_{sensor}"], tr.innovation[i, :, s])
            np.testing.assert_array_equal(one[f"gated_{sensor}"], tr.gated[i, :, s])


def test_a_results_plot_draws_the_robot_asked_for_from_its_own_arrays():
    """``Result.plot(robot)`` of a made-up batch: each line is that robot's desired, true
    and estimated path, and its errors in cm against the trace's instants; the title names
    its seed."""
    from ddmr_mj.api import Result
    from ddmr_mj.core.trace import Trace
    from ddmr_mj.sim.config import RunConfig

    tr = Trace.empty(3, 5, 2, 0.02, 0.01, np.zeros((6, 3)),
                     {"true_pose": (3,), "est_pose": (3,), "p_pose": (3, 3)}, None)
    rng = np.random.default_rng(5)
    for name in ("ref_pose", "true_pose", "est_pose"):
        getattr(tr, name)[...] = rng.standard_normal(getattr(tr, name).shape)
    fig = Result(tr, RunConfig(estimator="odometry"), [4, 8, 15], single=False).plot(robot=1)
    paths, errors = fig.axes
    got = [np.column_stack(line.get_data()) for line in paths.get_lines()]
    for line, pose in zip(got, (tr.ref_pose, tr.true_pose, tr.est_pose), strict=True):
        np.testing.assert_array_equal(line, pose[1, :, :2])
    assert paths.get_title() == "seed 8: paths"
    track, est = (line.get_data() for line in errors.get_lines())
    import matplotlib.pyplot as plt

    plt.close(fig)
    np.testing.assert_array_equal(track[0], tr.t_hl)
    np.testing.assert_allclose(track[1], 100 * np.hypot(*(tr.true_pose[1, :, :2]
                                                           - tr.ref_pose[1, :, :2]).T))
    np.testing.assert_allclose(est[1], 100 * np.hypot(*(tr.est_pose[1, :, :2]
                                                         - tr.true_pose[1, :, :2]).T))


def test_an_unknown_keyword_names_the_setting_and_the_field_to_use():
    """``dm.run(..., imu="ideal")`` (a command-line option, not a RunConfig field) or a
    misspelt field: a TypeError that names it and says what to pass instead, before any
    simulation."""
    import ddmr_mj as dm

    for kw, hint in (({"imu": "ideal"}, "sensors=SensorConfig.profile('ideal')"),
                     ({"uncertainty": "ground"}, "ranges=PerturbationRanges.ground()"),
                     ({"estimater": "ukf"}, "did you mean estimator?"),
                     ({"zzz": 1}, "(controller, disturbance,")):
        with pytest.raises(TypeError) as info:
            dm.run("eight", duration=0.1, **kw)
        assert f"unknown setting {next(iter(kw))!r}" in str(info.value)
        assert hint in str(info.value)
    with pytest.raises(TypeError, match="unknown setting 'imu'"):
        dm.run_batch("eight", seeds=range(2), duration=0.1, imu="ideal")
