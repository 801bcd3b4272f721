"""The explicit tyre (ddmr_mj/model/tyre.c; issue 11, item 1): the C plugin against
an independent Python implementation of the same force law, the generated model against
its source, the plugin in mujoco.batch, and its bad configurations."""

import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from ddmr_mj.model import tyre, tyre_plugin
from ddmr_mj.model.robot import load_model, model_path

REPO = Path(__file__).resolve().parents[1]


def _experiment(name: str):
    """The module of a study script (experiments/, experiments/archive/) or of the tyre's
    reference (tests/tyre_reference.py), loaded from its file."""
    path = next(p for d in ("experiments", "experiments/archive", "tests")
                if (p := REPO / d / f"{name}.py").exists())
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _drive(model, callback=None, steps=3000):
    """A turn one way, then a sharper turn the other way; the free joint's final state."""
    data = mujoco.MjData(model)
    if callback is not None:
        mujoco.set_mjcb_passive(callback)
    try:
        for i in range(steps):
            data.ctrl[:] = [6, 3, 6, 3] if i < steps // 2 else [-4, 5, -4, 5]
            mujoco.mj_step(model, data)
    finally:
        mujoco.set_mjcb_passive(None)
    return np.concatenate([data.qpos[:7], data.qvel[:6]])


def test_the_plugin_applies_the_same_forces_as_the_python_reference_bit_for_bit(tmp_path):
    """tests/tyre_reference.py's ``mjcb_passive`` callback is a second, independent
    implementation of the force law (numpy and mj_applyFT from Python). Driven through the
    same 3 s of voltages, the plugin's robot and the callback's end in the same state, to
    the bit (measured: equal). The voltages move the robot 1 m and turn it by 1.9 rad."""
    mod = _experiment("tyre_reference")
    mod._nominal()  # the callback reads the nominal mass; not while it runs
    k, _ = tyre.constants(mod._nominal())
    assert k == pytest.approx(mujoco.mj_getTotalmass(mod._nominal()) / 4 * 9.81 / 5e-4,
                              rel=1e-12)
    reference = _drive(mujoco.MjModel.from_xml_path(str(mod.frictionless_copy(tmp_path))),
                       mod._Callback())
    plugin = _drive(load_model("hbe_robocar"))
    assert np.array_equal(plugin, reference)
    assert np.hypot(*plugin[:2]) > 0.5 and abs(plugin[6] - 1.0) < 0.99  # it went somewhere


def test_the_plugin_holds_the_robot_at_its_static_deflection_and_carries_its_weight():
    """At rest the chassis settles at wheel radius minus the 0.5 mm deflection (measured:
    3e-17 m away; bound 1e-6 m), with no MuJoCo contact; turning in place, where MuJoCo's
    contact lifts a wheel at 77% of the steps (tests/test_imu_and_actuators.py), no tyre
    leaves the floor."""
    from ddmr_mj.model.manoeuvres import SidePI

    model = load_model("hbe_robocar")
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, 2000)
    assert data.ncon == 0
    radius = model.geom("wheel_fl_tyre").size[0]
    assert data.qpos[2] == pytest.approx(radius - tyre.STATIC_DEFLECTION_M, abs=1e-6)
    tyres = [model.geom(f"wheel_{w}_tyre").id for w in ("fl", "fr", "rl", "rr")]
    pi = SidePI(model, data)
    off = 0
    for k in range(300):
        pi.apply(data, np.array([0.08, -0.08]))
        for _ in range(10):
            mujoco.mj_step(model, data)
            if k >= 100:
                off += int(np.sum(data.geom_xpos[tyres, 2] >= model.geom_size[tyres, 0]))
    assert off == 0
    assert abs(data.qvel[5]) > 0.3  # it is turning (measured: 0.568 rad/s)


@pytest.mark.parametrize("scale", [0.95, 1.05])
def test_a_perturbed_wheel_radius_is_the_radius_the_tyre_rests_on(scale):
    """The plugin reads each tyre's radius from the compiled (perturbed) model: the chassis
    rests at the scaled radius minus the static deflection (measured: within 3e-17 m; bound
    1e-6 m; the nominal radius would be 1.6 mm off), with no MuJoCo contact."""
    from ddmr_mj.model.perturbation import PerturbationFactors, perturb

    m = perturb(PerturbationFactors(wheel_radius_scale=scale)).model
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, 2000)
    assert d.ncon == 0
    nominal = load_model("hbe_robocar").geom("wheel_fl_tyre").size[0]
    assert m.geom("wheel_fl_tyre").size[0] == pytest.approx(scale * nominal, rel=1e-12)
    assert d.qpos[2] == pytest.approx(scale * nominal - tyre.STATIC_DEFLECTION_M, abs=1e-6)


def test_the_generated_model_is_its_source_with_the_tyre_and_goes_stale_with_it(tmp_path):
    """models/hbe_robocar_tyre.xml is what ``ddmr-mj tyre`` makes of hbe_robocar.xml now
    (exit 0), and compiles to the source's numbers but for the tyres' contacts and the
    plugin; a copy of the source with one mass changed makes it stale (exit 4)."""
    source, generated = model_path("hbe_robocar_contact"), model_path("hbe_robocar")
    assert generated.read_text() == tyre.generate(source)
    a, b = load_model("hbe_robocar_contact"), load_model("hbe_robocar")
    for field in ("body_mass", "body_inertia", "geom_size", "geom_friction", "dof_armature",
                  "actuator_gear", "actuator_gainprm", "actuator_biasprm", "dof_damping"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    tyres = [a.geom(f"wheel_{w}_tyre").id for w in ("fl", "fr", "rl", "rr")]
    assert a.geom_contype[tyres].all() and not b.geom_contype[tyres].any()
    assert a.nplugin == 0 and b.nplugin == 1
    src = tmp_path / "robot.xml"
    src.write_text(source.read_text())
    (tmp_path / "robot_tyre.xml").write_text(tyre.generate(src))
    cmd = [sys.executable, "-m", "ddmr_mj.model.tyre", "--model", str(src), "--check"]
    assert subprocess.run(cmd, capture_output=True).returncode == 0
    src.write_text(source.read_text().replace('mass="1.2"', 'mass="1.3"'))
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 4 and "stale" in done.stdout


def test_a_batch_runs_the_plugin_and_gives_each_robot_its_single_run():
    """mujoco.batch.Batch calls the C plugin in its threads: two perturbed robots on the
    tyre, run together, give the bits of their single runs, and they differ (the plugin
    reads each robot's own model)."""
    from ddmr_mj.control.trajectories import eight
    from ddmr_mj.sim.config import RunConfig
    from ddmr_mj.sim.simulation import run, run_batch

    cfg = RunConfig(model="hbe_robocar", estimator="odometry", perturb=True,
                    duration=2.0)
    batch = run_batch(eight(), cfg, [0, 1], nthread=2).trace
    for i, seed in enumerate((0, 1)):
        one = run(eight(), RunConfig(**{**cfg.__dict__, "seed": seed})).trace
        assert np.array_equal(batch.true_pose[i], one.true_pose[0])
    assert not np.array_equal(batch.true_pose[0], batch.true_pose[1])


@pytest.mark.parametrize("key, value, says", [
    ("stiffness", "-5", "'stiffness' must be a positive number"),
    ("damping", "fast", "'damping' must be a positive number"),
    ("tyres", "chassis_deck", "'chassis_deck' is not a sphere, cylinder or capsule geom"),
    ("tyres", "no_such_geom", "'no_such_geom' is not a sphere, cylinder or capsule geom"),
])
def test_a_bad_tyre_configuration_is_one_line_naming_it(tmp_path, key, value, says):
    text = model_path("hbe_robocar").read_text()
    start = text.index(f'<config key="{key}" value="')
    end = text.index('"/>', start)
    path = tmp_path / "bad.xml"
    path.write_text(text[:start] + f'<config key="{key}" value="{value}' + text[end:])
    done = subprocess.run([sys.executable, "-m", "ddmr_mj.study.calibrate", "--model", str(path),
                           "--out", str(tmp_path / "c.json")], capture_output=True, text=True)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert says in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "c.json").exists()


def test_the_tyre_command_refuses_bad_input_with_one_line(tmp_path):
    for args, says in ((["--deflection", "-1"], "--deflection must be a positive"),
                       (["--slip-eps", "nan"], "--slip-eps must be a positive"),
                       (["--implicit", "2"], "--implicit must be a theta in (0, 1]"),
                       (["--model", str(model_path("hbe_robocar"))], "already a generated"),
                       (["--model", str(tmp_path / "none.xml")], "not found"),
                       # survivor Y28 (sixteenth set): --check compares with the file
                       # beside the MJCF, so a --out it would ignore is refused
                       (["--check", "--out", str(tmp_path / "x.xml")], "drop --out")):
        done = subprocess.run([sys.executable, "-m", "ddmr_mj.model.tyre", *args],
                              capture_output=True, text=True)
        assert done.returncode == 2, args
        assert says in done.stderr and len(done.stderr.strip().splitlines()) == 1, args
    assert not list(tmp_path.iterdir())  # nothing written


def test_the_plugin_is_built_once_per_source_and_mujoco_and_a_missing_compiler_is_one_line(
        tmp_path, monkeypatch):
    """The library's name carries MuJoCo's version and the source's hash; building with no
    compiler is a UsageError naming it, and leaves no file."""
    path = tyre_plugin.library_path()
    assert mujoco.__version__ in path.name and path.is_file()
    text = tyre_plugin.source()
    monkeypatch.setattr(tyre_plugin, "source", lambda: text + b"\n// changed\n")
    assert tyre_plugin.library_path() != path  # an edited source is built anew, not reused
    monkeypatch.setattr(tyre_plugin, "source", lambda: text)
    monkeypatch.setenv("CC", "no-such-compiler-xyz")
    target = tmp_path / "t.so"
    with pytest.raises(tyre_plugin.UsageError, match="no-such-compiler-xyz"):
        tyre_plugin.build(target)
    assert not target.exists() and list(tmp_path.iterdir()) == []


def test_the_constants_give_the_static_deflection_and_critical_damping():
    model = load_model()
    k, c = tyre.constants(model, 1e-3)
    share = mujoco.mj_getTotalmass(model) / 4
    assert k * 1e-3 == pytest.approx(share * 9.81, rel=1e-12)
    assert c / (2 * math.sqrt(k * share)) == pytest.approx(1.0, rel=1e-12)


def test_a_consider_state_keeps_its_prior_and_never_moves_and_batches_bit_for_bit(
        monkeypatch):
    """``ekf`` (NavModel.considered): the gyro scale state stays at its start value and
    its variance at its prior, exactly, through a run in which the EKF that updates it
    (``ekf-scale-state``) moves both; the other states are still updated; a batch of two
    gives each robot its single run's bits."""
    from ddmr_mj.control.trajectories import eight
    from ddmr_mj.estimation import GYRO_SCALE, filters
    from ddmr_mj.sim.config import RunConfig
    from ddmr_mj.sim.setup import prepare
    from ddmr_mj.sim.simulation import run, run_batch

    seen = {}
    for cls in (filters.EKF, filters.BatchEKF):
        def spy(self, *a, _step=cls.step, _name=cls.__name__, **k):
            out = _step(self, *a, **k)
            seen.setdefault((_name, self.model.consider), []).append(
                (self.x[:, GYRO_SCALE].copy(), self.p[:, GYRO_SCALE, GYRO_SCALE].copy(),
                 self.x[:, 9].copy()))
            return out
        monkeypatch.setattr(cls, "step", spy)
    monkeypatch.setenv("DDMR_MJ_COMPILED", "0")  # the Python loop, which calls step
    cfg = RunConfig(estimator="ekf", perturb=True, duration=6.0)
    single = [run(eight(), RunConfig(**{**cfg.__dict__, "seed": s})).trace for s in (0, 1)]
    batch = run_batch(eight(), cfg, [0, 1], nthread=1).trace
    run(eight(), RunConfig(**{**cfg.__dict__, "estimator": "ekf-scale-state"}))
    for i in (0, 1):
        assert np.array_equal(batch.est_pose[i], single[i].est_pose[0])
    for name in ("EKF", "BatchEKF"):
        g, pg, ba = (np.concatenate(v) for v in zip(*seen[(name, (GYRO_SCALE,))],
                                                    strict=True))
        assert np.all(g == 0.0) and np.all(pg == pg[0]) and pg[0] > 0, name
        assert np.ptp(ba) > 1e-4, name  # the accelerometer's bias is still learnt
    g0, pg0, _ = (np.concatenate(v) for v in zip(*seen[("EKF", ())], strict=True))
    assert np.ptp(g0) > 1e-4 and pg0[-1] < pg0[0]  # the plain EKF moves it
    nav = prepare(eight(), RunConfig(duration=1.0)).nav
    with pytest.raises(ValueError, match="not an index"):
        nav.considered(11)
    with pytest.raises(ValueError, match="no consider states"):
        filters.FilterpyEKF(nav.considered(GYRO_SCALE), np.zeros((1, 3)))
    from ddmr_mj.estimation.ukf import FilterpyUKF

    with pytest.raises(ValueError, match="no consider states"):
        FilterpyUKF(nav.considered(GYRO_SCALE), np.zeros((1, 3)))


def test_the_convergence_table_pairs_robots_by_seed_and_counts_the_lost(tmp_path):
    """experiments/archive/tyre_convergence.py: robots paired by estimator and seed whatever the
    row order, seeds missing from the half-step study left out, the change of the median
    and one robot's change computed on the pairs, a robot over 0.5 m RMS counted lost."""
    mod = _experiment("tyre_convergence")
    head = "estimator,seed,status,rms_position_error_m,final_position_error_m\n"
    (tmp_path / "a.csv").write_text(head + "odometry,0,ok,0.1,0.2\nodometry,1,ok,0.6,0.4\n"
                                    "odometry,2,ok,0.3,0.1\nodometry,3,diverged,,\n")
    (tmp_path / "b.csv").write_text(head + "odometry,1,ok,0.6,0.44\nodometry,0,ok,0.1,0.2\n")
    got = mod.figures(mod.runs(tmp_path / "a.csv"), mod.runs(tmp_path / "b.csv"), "odometry")
    assert got["robots"] == 2 and got["1ms"]["lost"] == 1 and got["0.5ms"]["lost"] == 1
    assert got["1ms"]["final_m"] == [0.2, 0.4] and got["0.5ms"]["final_m"] == [0.2, 0.44]
    assert got["change"]["median_final_m"] == pytest.approx(0.32 / 0.3 - 1, rel=1e-12)
    assert got["per_robot_final_change_median"] == pytest.approx(0.05, rel=1e-9)


def test_the_consider_ukf_keeps_the_gyro_scale_at_its_prior_and_batches_bit_for_bit(
        monkeypatch):
    """``ukf``: the gyro scale stays at 0 and its variance at the prior (to
    round-off: the sigma points' mean of an unmoved component; measured 0 and 2e-16
    relative), while the UKF that updates it (``ukf-scale-state``) moves it; one robot alone
    gives its batch's bits."""
    from ddmr_mj.control.trajectories import eight
    from ddmr_mj.estimation import GYRO_SCALE
    from ddmr_mj.estimation.ukf import BatchUKF
    from ddmr_mj.sim.config import RunConfig
    from ddmr_mj.sim.simulation import run, run_batch

    seen = {}

    def spy(self, *a, _step=BatchUKF.step, **k):
        out = _step(self, *a, **k)
        seen.setdefault(self.model.consider, []).append(
            (self.x[:, GYRO_SCALE].copy(), self.p[:, GYRO_SCALE, GYRO_SCALE].copy()))
        return out
    monkeypatch.setattr(BatchUKF, "step", spy)
    monkeypatch.setenv("DDMR_MJ_COMPILED", "0")  # the Python loop, which calls step
    cfg = RunConfig(estimator="ukf", perturb=True, duration=4.0)
    one = run(eight(), RunConfig(**{**cfg.__dict__, "seed": 1})).trace
    batch = run_batch(eight(), cfg, [0, 1], nthread=1).trace
    assert np.array_equal(batch.est_pose[1], one.est_pose[0])
    g, pg = (np.concatenate(v) for v in zip(*seen[(GYRO_SCALE,)], strict=True))
    assert np.max(np.abs(g)) < 1e-12 and np.max(np.abs(pg / pg[0] - 1)) < 1e-9
    seen.clear()
    run_batch(eight(), RunConfig(**{**cfg.__dict__, "estimator": "ukf-scale-state"}), [0],
              nthread=1)
    g0, pg0 = (np.concatenate(v) for v in zip(*seen[()], strict=True))
    assert np.ptp(g0) > 1e-4 and pg0[-1] < 0.99 * pg0[0]


def test_the_consider_ukfs_covariance_is_the_posterior_covariance_of_its_gain():
    """With a gain that is not the optimal one, P = P - K Pxz' - Pxz K' + K S K' (filterpy's
    P - K S K' holds only for the optimal gain). One turning step from the same prior: the
    plain UKF's prior, gain and S, from filterpy, give the expected consider covariance;
    BatchUKF's matches it to 1e-12 relative, and it differs from P - Kc S Kc' in the gyro
    scale's covariances with the other states."""
    from ddmr_mj.control.trajectories import eight
    from ddmr_mj.estimation import GYRO_SCALE
    from ddmr_mj.estimation.ukf import BatchUKF, FilterpyUKF
    from ddmr_mj.sim.config import RunConfig
    from ddmr_mj.sim.setup import prepare

    nav = prepare(eight(), RunConfig(duration=1.0)).nav
    pose0 = np.zeros((1, 3))
    plain, cons = FilterpyUKF(nav, pose0), BatchUKF(nav.considered(GYRO_SCALE), pose0)
    args = (0.003, 0.001, 0.25, 0.02, pose0[0])
    plain.step(*args)
    cons.step(np.array([0.003]), np.array([0.001]), np.array([0.25]), np.array([0.02]), pose0)
    kf = plain.kf
    k, s = kf.K, kf.S
    pxz = k @ s
    kc = k.copy()
    kc[GYRO_SCALE] = 0.0
    assert np.max(np.abs(k[GYRO_SCALE])) > 1e-6  # the plain gain moves the scale
    want = kf.P_prior - kc @ pxz.T - pxz @ kc.T + kc @ s @ kc.T
    got = cons.p[0]
    assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))
    wrong = kf.P_prior - kc @ s @ kc.T
    assert np.max(np.abs(wrong - want)) > 1e-6 * np.max(np.abs(want))


def test_the_convergence_experiment_refuses_an_unknown_filter_or_robot_in_one_line(tmp_path):
    for args, says in ((["--filter", "kalman"], "unknown estimator 'kalman'"),
                       (["--model", str(tmp_path / "none.xml")], "not found")):
        done = subprocess.run([sys.executable, str(REPO / "experiments" / "convergence.py"),
                               *args, "--out", str(tmp_path / "out")],
                              capture_output=True, text=True)
        assert done.returncode == 2 and says in done.stderr, (args, done.stderr)
        assert len(done.stderr.strip().splitlines()) == 1 and not (tmp_path / "out").exists()


def test_the_step_nees_comparison_pairs_robots_and_locates_the_change():
    """experiments/step_nees.py: robot i's heading NEES (1 + 0.02 i) times larger at the
    halved step is a change of the robots' average, inside its bootstrap interval, and a
    median robot's change of +7%; a change in the second tenth of the lap only shows
    there; an estimator without a covariance, or a third step, is one line and exit 2."""
    mod = _experiment("step_nees")
    rng = np.random.default_rng(0)
    a = {k: rng.uniform(0.5, 2.0, (8, 50)) for k in ("pose", "position", "heading",
                                                       "gyro NIS")}
    b = {k: v.copy() for k, v in a.items()}
    b["heading"] *= (1.0 + 0.02 * np.arange(8))[:, None]
    b["heading"][:, 5:10] *= 3.0  # the second tenth of 50 steps
    got = mod.compare(a, b, resamples=400)
    h = got["heading"]
    assert h["change"] == pytest.approx(b["heading"].mean() / a["heading"].mean() - 1,
                                        rel=1e-12)
    assert h["interval_95"][0] < h["change"] < h["interval_95"][1]
    factors = b["heading"].mean(axis=1) / a["heading"].mean(axis=1) - 1
    assert h["median_robot_change"] == pytest.approx(np.median(factors), rel=1e-12)
    assert got["position"]["change"] == 0.0 and got["position"]["interval_95"] == [0, 0]
    tenths = np.array(got["heading_by_tenth"])
    assert tenths.shape == (10, 2)
    ratio = tenths[:, 1] / tenths[:, 0]
    assert ratio[1] > 2.5 and np.all(ratio[[0, *range(2, 10)]] < 1.2)
    for args in (["--estimator", "odometry"], ["--steps", "0.001,0.0005,0.00025"]):
        done = subprocess.run([sys.executable, str(REPO / "experiments" / "step_nees.py"),
                               *args], capture_output=True, text=True)
        assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done


def test_every_ablation_is_of_the_consider_filter_and_the_scale_state_filters_are_not():
    """``ekf-without-X`` removes X from the default ``ekf``, whose gyro scale is a consider
    state; ``ekf-scale-state`` and ``ukf-scale-state`` update that state instead."""
    from ddmr_mj.control.trajectories import eight
    from ddmr_mj.core.numbers import VectorOps
    from ddmr_mj.estimation import ESTIMATORS, GYRO_SCALE, make_estimator
    from ddmr_mj.sim.config import RunConfig
    from ddmr_mj.sim.setup import prepare

    nav = prepare(eight(), RunConfig(duration=1.0)).nav
    pose0 = np.zeros((1, 3))
    ablations = [n for n in ESTIMATORS if n.startswith("ekf-without-")]
    assert len(ablations) == 11
    for name in ("ekf", "ukf", "ekf-yaw-lag", *ablations):
        assert make_estimator(name, nav, pose0, VectorOps).model.consider == (GYRO_SCALE,), \
            name
    for name in ("ekf-scale-state", "ukf-scale-state"):
        assert make_estimator(name, nav, pose0, VectorOps).model.consider == (), name


@pytest.mark.parametrize("source, generated", [("husky_contact", "husky"),
                                               ("ddmr_caster_contact", "ddmr_caster")])
def test_the_other_robots_generated_copies_are_what_their_sources_give_now(source,
                                                                            generated):
    """models/husky_tyre.xml and ddmr_caster_tyre.xml are ``ddmr-mj tyre --model NAME``'s
    output for their sources today (the two-wheel robot's through its robot file)."""
    assert model_path(generated).read_text() == tyre.generate(model_path(source))
