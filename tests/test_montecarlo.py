"""The batched Monte Carlo study: equivalence with single runs, outputs, bad input."""

import csv
import dataclasses
import hashlib
import json
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from ddmr_mj.control.trajectories import BUILTIN
from ddmr_mj.sim.simulation import RunConfig, run, run_batch
from ddmr_mj.study.metrics import tracking_metrics
from ddmr_mj.study.montecarlo import FIGURES

FIELDS = ("true_pose", "est_pose", "p_pose", "belief", "gyro", "accel_y", "enc_disp",
          "command", "v_meas", "v_cmd", "voltage", "v_true")


@pytest.mark.parametrize("estimator", ["ekf", "odometry"])
def test_batch_robot_i_is_the_single_run_with_seed_i(estimator):
    """Also the check that the single robot's path (Python floats, filterpy's EKF) and the
    batch's (arrays of n, the numpy EKF) compute the same bits."""
    seeds = [3, 0, 11, 7]
    cfg = RunConfig(estimator=estimator, perturb=True, duration=8.0)
    batch = run_batch(BUILTIN["eight"](), cfg, seeds, nthread=2)
    bm = tracking_metrics(batch.trace)
    for i, seed in enumerate(seeds):
        single = run(BUILTIN["eight"](), dataclasses.replace(cfg, seed=seed))
        assert batch.factors[i] == single.factors
        for f in FIELDS:  # bit for bit
            np.testing.assert_array_equal(getattr(batch.trace, f)[i],
                                          getattr(single.trace, f)[0], err_msg=f)
        sm = tracking_metrics(single.trace)
        for k in FIGURES:
            assert bm[k][i] == sm[k][0], k


@pytest.mark.parametrize("compiled", ["1", "0"])
def test_each_robot_of_a_batch_runs_on_its_own_drawn_ground(compiled, monkeypatch):
    """Bug: a batch's robots all ran on the first robot's tyre config. The explicit tyre
    reads its config (the drawn lateral friction and cornering slip) into plugin data
    outside MuJoCo's state, which a mujoco.batch.Batch shares among the robots a thread
    runs, so the Python loop's batch (DDMR_MJ_COMPILED=0, or a plugin's stages) drove every
    robot on one robot's ground (seed 1's odometry RMS over 20 s 2.5 against 6.8 cm alone,
    seen). Under the ground uncertainty each robot of the batch has its single run's bits."""
    from ddmr_mj.model.perturbation import PerturbationRanges
    monkeypatch.setenv("DDMR_MJ_COMPILED", compiled)
    seeds = [0, 1]
    cfg = RunConfig(estimator="odometry", perturb=True, duration=3.0,
                    ranges=PerturbationRanges.ground())
    batch = run_batch(BUILTIN["eight"](), cfg, seeds, nthread=1)
    lateral = [f.lateral_friction for f in batch.factors]
    assert lateral[0] != lateral[1], lateral  # the two robots' grounds differ
    for i, seed in enumerate(seeds):
        single = run(BUILTIN["eight"](), dataclasses.replace(cfg, seed=seed))
        for f in ("true_pose", "enc_disp", "voltage"):
            np.testing.assert_array_equal(getattr(batch.trace, f)[i],
                                          getattr(single.trace, f)[0], err_msg=f)


def _mc(*args, cwd):
    return subprocess.run([sys.executable, "-m", "ddmr_mj.study.montecarlo", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_default_output_directory_is_made_on_a_fresh_checkout(tmp_path):
    p = _mc("eight", "--runs", "1", "--estimators", "odometry", "--duration", "1",
            "--threads", "1", "--quiet", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "out" / "mc-eight" / "runs.csv").exists()
    # An explicit --out must name an existing parent: a typo is not silently created.
    p = _mc("eight", "--runs", "1", "--out", "no/such/mc", "--quiet", cwd=tmp_path)
    assert p.returncode == 2 and "does not exist" in p.stderr


@pytest.mark.slow
def test_csv_and_summary_for_a_small_study(tmp_path):
    p = _mc("eight", "--runs", "3", "--estimators", "ekf,odometry", "--seed", "5",
            "--duration", "6", "--out", "mc", "--threads", "2", "--rrd", "--quiet",
            cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    out = tmp_path / "mc"
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert len(rows) == 6
    assert {r["seed"] for r in rows} == {"5", "6", "7"}
    assert {r["estimator"] for r in rows} == {"ekf", "odometry"}
    for key in ("mass_scale", "inertia_scale", "wheel_radius_scale", *FIGURES):
        assert key in rows[0]
    # Each row is the single run of its seed.
    single = run(BUILTIN["eight"](), RunConfig(estimator="ekf", perturb=True, seed=6,
                                               duration=6.0))
    row = next(r for r in rows if r["seed"] == "6" and r["estimator"] == "ekf")
    assert float(row["rms_position_error_m"]) == pytest.approx(
        tracking_metrics(single.trace)["rms_position_error_m"][0], rel=1e-15)
    assert float(row["mass_scale"]) == single.factors.mass_scale
    summary = json.loads((out / "summary.json").read_text())
    # Hand-written bug K11 (tools/hand_bugs_6.toml): the seed range one past its last seed.
    # The summary's range is the rows' first and last seed, and its count their number.
    seeds = sorted({int(r["seed"]) for r in rows})
    assert summary["seeds"] == f"{seeds[0]}..{seeds[-1]}" == "5..7"
    assert summary["runs"] == len(seeds) and summary["seed"] == seeds[0]
    # The software whose bits these are (a seed's figures move with MuJoCo and numpy).
    assert summary["environment"]["mujoco"] == mujoco.__version__
    assert summary["environment"]["numpy"] == np.__version__
    ekf = summary["estimators"]["ekf"]
    values = [float(r["rms_position_error_m"]) for r in rows if r["estimator"] == "ekf"]
    stats = ekf["figures"]["rms_position_error_m"]
    assert stats["median"] == pytest.approx(np.median(values))
    assert stats["max"] == pytest.approx(max(values))
    assert stats["p95"] == pytest.approx(np.percentile(values, 95))
    # Every statistic of every figure of every estimator, from the rows it summarises.
    for est in ("ekf", "odometry"):
        for key in FIGURES:
            v = np.array([float(r[key]) for r in rows if r["estimator"] == est])
            want = {"median": np.median(v), "mean": np.mean(v), "p95": np.percentile(v, 95),
                    "max": np.max(v)}
            got = summary["estimators"][est]["figures"][key]
            assert got == pytest.approx(want, rel=1e-12, abs=1e-300), (est, key)
    nees = ekf["nees"]
    assert nees["dof"] == 3 and nees["runs"] == 3
    lo, hi = nees["bounds_95"]
    assert 0 < lo < 3 < hi
    assert (ekf["nees_position"]["dof"], ekf["nees_heading"]["dof"]) == (2, 1)
    assert ekf["nees_position"]["bounds_95"][0] < 2 < ekf["nees_position"]["bounds_95"][1]
    assert "nees" not in summary["estimators"]["odometry"]
    # NIS of each IMU innovation, 1 dof: the mean over robots and steps of the single
    # run's y^2 / S for robot 6, checked through the single run's own trace.
    for i, sensor in enumerate(("gyro", "accel")):
        nis = ekf[f"nis_{sensor}"]
        assert nis["dof"] == 1 and nis["runs"] == 3 and nis["bounds_95"][0] < 1
        assert 0 < nis["average_nees"] < 3
        assert np.isnan(single.trace.nis[0, 0, i]) and np.isfinite(single.trace.nis[0, 1:, i]).all()
    assert not {"nis_gyro", "nis_accel"} & set(summary["estimators"]["odometry"])
    for png in ("rms.png", "paths.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert (out / png).with_suffix(".svg").read_text().lstrip().startswith("<?xml")
    # The optional recording holds every run's true path, per estimator.
    import rerun.chunk as rrc

    chunks = list(rrc.RrdReader(str(out / "paths.rrd")).stream())
    strips = [c for c in chunks if c.entity_path == "/map/ekf/true"]
    rb = strips[-1].to_record_batch()
    col = next(n for n in rb.schema.names if n.endswith("LineStrips2D:strips"))
    assert len(rb.column(col).to_pylist()[0]) == 3
    assert sorted(p.name for p in out.iterdir()) == ["files.json", "paths.png", "paths.rrd",
                                                     "paths.svg", "rms.png", "rms.svg",
                                                     "runs.csv", "summary.json", "timing.json"]
    # The manifest lists every other file with its SHA-256.
    listed = json.loads((out / "files.json").read_text())["files"]
    assert {k: hashlib.sha256((out / k).read_bytes()).hexdigest() for k in listed} == listed
    assert set(listed) == {p.name for p in out.iterdir()} - {"files.json"}
    # The command lists what it wrote: every file but the .svg twins, each with a note.
    from ddmr_mj.core.report import study_files

    shown = [ln.split()[0] for ln in study_files(out).splitlines()]
    assert sorted(shown) == sorted(p.name for p in out.iterdir() if p.suffix != ".svg")
    # Results only in summary.json (the same bytes anywhere); the wall times beside it.
    assert "wall_time_s" not in json.loads((out / "summary.json").read_text())
    timing = json.loads((out / "timing.json").read_text())
    assert set(timing["wall_time_s"]) == {"ekf", "odometry"} and timing["engine"] == "local"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mc"]  # no staging left


@pytest.mark.parametrize("args", [
    ["eight", "--runs", "0"],
    ["eight", "--runs", "-4"],
    ["eight", "--runs", "2.5"],
    ["eight", "--runs", "ten"],
    ["eight", "--runs", "2", "--estimators", "ekf,kalman"],
    ["eight", "--runs", "2", "--estimators", ""],
    ["eight", "--runs", "2", "--estimators", "ekf,ekf"],
    ["circle", "--runs", "2"],
    ["eight", "--runs", "2", "--laps", "0"],
    ["eight"],
])
def test_bad_arguments_give_exit_2_and_one_line(tmp_path, args):
    p = _mc(*args, cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in p.stderr
    assert not list(tmp_path.iterdir())


@pytest.mark.slow
def test_batch_equals_single_over_a_whole_lap():
    """The 8 s check above, over the eight's whole 44.86 s lap for one seed (in a batch of
    two, so that the batch's array kernels really run on n > 1)."""
    cfg = RunConfig(estimator="ekf", perturb=True)
    batch = run_batch(BUILTIN["eight"](), cfg, [7, 2], nthread=2)
    single = run(BUILTIN["eight"](), dataclasses.replace(cfg, seed=7))
    assert len(single.trace.t_hl) == 2244
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(batch.trace, f)[0],
                                      getattr(single.trace, f)[0], err_msg=f)


def test_a_robot_variant_is_the_single_run_of_its_own_config():
    """Robots that differ in their factors, gyro scale error and disturbance level (as a
    Sobol sample's do) each equal the single run of their own config: truth and estimate
    bit for bit; P too where the level is the batch's (the filter expects that level)."""
    from ddmr_mj.model.perturbation import PerturbationFactors
    from ddmr_mj.sim.robots import RobotVariant

    cfg = RunConfig(estimator="ekf", perturb=True, duration=4.0)
    variants = [RobotVariant(PerturbationFactors(mass_scale=1.15, wheel_radius_asymmetry=0.004),
                             gyro_scale_error=0.02),
                RobotVariant(gyro_scale_error=0.0, disturbance_std_nm=0.03),
                RobotVariant(PerturbationFactors(motor_constant_left_scale=0.92)),
                RobotVariant()]
    seeds = [5, 1, 2, 9]
    batch = run_batch(BUILTIN["eight"](), cfg, seeds, nthread=2, variants=variants)
    for i, (v, seed) in enumerate(zip(variants, seeds, strict=True)):
        single = run(BUILTIN["eight"](), v.config(cfg, seed))
        assert batch.factors[i] == single.factors
        fields = [f for f in FIELDS if v.disturbance_std_nm is None or f not in
                  ("p_pose", "belief")]
        for f in fields:
            np.testing.assert_array_equal(getattr(batch.trace, f)[i],
                                          getattr(single.trace, f)[0], err_msg=f"{i} {f}")
    # each variant changed its robot: robot 0's gyro reads 1.02 times robot 3-like rates
    assert batch.factors[0].mass_scale == 1.15 and batch.factors[3] == \
        dataclasses.replace(cfg, seed=9).robot_factors()
    with pytest.raises(ValueError, match="2 variants for 4 seeds"):
        run_batch(BUILTIN["eight"](), cfg, seeds, variants=variants[:2])
    with pytest.raises(ValueError, match="needs the batch's disturbance on"):
        run_batch(BUILTIN["eight"](), dataclasses.replace(cfg, disturbance=False), seeds,
                  variants=variants)


@pytest.mark.slow
def test_the_batched_ukf_is_the_single_ukf_bit_for_bit():
    """Four seeds, 8 s of the perturbed eight: robot i of the batched UKF equals filterpy's
    UKF on seed i alone, in the estimate, its covariance and the physics it steered."""
    cfg = RunConfig(estimator="ukf", perturb=True, duration=8.0)
    batch = run_batch(BUILTIN["eight"](), cfg, [0, 1, 2, 3])
    for i in range(4):
        single = run(BUILTIN["eight"](), dataclasses.replace(cfg, seed=i)).trace
        for f in ("est_pose", "p_pose", "true_pose", "voltage", "gyro"):
            np.testing.assert_array_equal(getattr(batch.trace, f)[i], getattr(single, f)[0])


def test_run_batch_checks_its_seeds_and_passes_its_options_on(monkeypatch):
    from ddmr_mj.sim import simulation

    with pytest.raises(ValueError) as info:
        run_batch(BUILTIN["eight"](), RunConfig(duration=1.0), [])
    assert str(info.value) == "run_batch needs at least one seed"
    made, prepared, seen = [], [], []

    class Spy(simulation.BatchPlant):
        def __init__(self, models, nthread=0):
            made.append((nthread, models[0].nu))
            super().__init__(models, nthread=nthread)

    real_prepare = simulation.prepare

    def spy_prepare(traj, config, **kw):
        prepared.append(kw)
        return real_prepare(traj, config, **kw)

    monkeypatch.setattr(simulation, "BatchPlant", Spy)
    monkeypatch.setattr(simulation, "prepare", spy_prepare)
    cfg = RunConfig(estimator="odometry", perturb=True, duration=0.4)
    res = run_batch(BUILTIN["eight"](), cfg, [2, 5], nthread=1, record_qpos=True,
                    progress=lambda j, tr: seen.append(j))
    assert made == [(1, 4)] and seen == [0]  # progress every 50 steps: at 0 of 20
    assert prepared == [{"robots": 2, "record_qpos": True}]  # sized for the whole batch
    assert res.trace.qpos.shape == (2, 41, res.setup.model.nq)  # 40 ticks and the end
    assert res.seeds == [2, 5] and res.config == cfg
    np.testing.assert_array_equal(res.trace.qpos[:, 0, :2], np.zeros((2, 2)))
    two_wheels = run_batch(BUILTIN["eight"](),
                           dataclasses.replace(cfg, model="ddmr_caster_contact"), [2])
    assert made[-1] == (0, 2)  # the default: one thread per CPU; the robot of the config
    assert two_wheels.trace.qpos is None and two_wheels.trace.voltage.shape[-1] == 2


def test_the_summary_reports_each_sensors_nis_over_the_robots_that_did_not_diverge():
    """Hand-built: the gyro's NIS 2 and the accelerometer's 0.5 on the robots that did not
    diverge (a diverged robot's 99 must not count); a filter without an accelerometer
    (NaN) gets no accelerometer entry; the band is chi-square's for 1 dof."""
    from ddmr_mj.core.trace import Trace
    from ddmr_mj.study.montecarlo import summarise

    widths = {"true_pose": (3,), "est_pose": (3,), "p_pose": (3, 3), "nis": (2,)}
    tr = Trace.empty(3, 4, 1, 0.02, 0.02, np.zeros((5, 3)), widths, None)
    tr.p_pose[:] = np.eye(3)
    tr.nis[:, 1:, 0], tr.nis[:, 1:, 1] = 2.0, 0.5
    tr.nis[2] = 99.0
    rows = [{"estimator": "ekf", "status": "ok" if i < 2 else "diverged at t = 0.04 s",
             **dict.fromkeys(FIGURES, 0.01)} for i in range(3)]
    out = summarise(rows, {"ekf": tr})["ekf"]
    assert out["nis_gyro"]["average_nees"] == 2.0 and out["nis_accel"]["average_nees"] == 0.5
    assert out["nis_gyro"]["runs"] == 2 and out["nis_gyro"]["dof"] == 1
    lo, hi = out["nis_gyro"]["bounds_95"]
    assert out["nis_gyro"]["fraction_of_time_within_bounds"] == (1.0 if lo <= 2 <= hi else 0.0)
    tr.nis[:, :, 1] = np.nan
    assert "nis_accel" not in summarise(rows, {"ekf": tr})["ekf"]


def _fake_run(n_hl: int = 200, per: int = 2, ts: float = 0.02):
    """One robot's made-up trace (the fields the paper figures read): the truth at
    headings about +pi, the reference just across, at about -pi."""
    from types import SimpleNamespace

    t = np.arange(n_hl + 1) * ts
    ref = np.zeros((1, n_hl + 1, 3))
    ref[0, :, 0] = t
    ref[0, :, 2] = -np.pi + 0.01
    true = ref.copy()
    true[0, :, 1] = 0.03
    true[0, :, 2] = np.pi - 0.01  # 0.02 rad (1.15 deg) from the reference, across +-pi
    p = np.tile(np.diag([1e-4, 4e-4, 1e-3]), (1, n_hl + 1, 1, 1))
    return SimpleNamespace(t_hl=t, t_ll=np.arange(n_hl * per) * ts / per, ref_pose=ref,
                           true_pose=true, est_pose=true.copy(), p_pose=p)


def test_the_paper_figures_figures_are_the_runs_own(tmp_path):
    """Survivors S16 and S21 (eleventh set): the figure's heading RMS from heading errors
    not wrapped (a robot 0.02 rad off across +-pi shown 360 degrees off), and its belief
    ellipses spaced in low-level periods (every 0.5 s where the legend says 1 s). On a
    made-up run: the errors panel's title gives RMS 3.00 cm and heading RMS 1.15 deg; the
    ellipses panel draws one ellipse per second after the start."""
    import matplotlib.pyplot as plt

    from ddmr_mj.outputs import plotting
    from ddmr_mj.study import reproduce

    tr = _fake_run()
    fig, ax = plotting.figure()
    reproduce._errors(ax, tr)
    assert ax.get_title() == "RMS 3.00 cm, final 3.00 cm; heading RMS 1.15 deg"
    plt.close(fig)
    fig, ax = plotting.figure()
    reproduce._ellipses(ax, tr, "x")
    plt.close(fig)
    green = [ln for ln in ax.get_lines() if ln.get_color() == plotting.COLORS["ellipse"]
             and len(ln.get_xdata())]
    assert len(green) == 4  # at 1, 2, 3 and 4 s of the 4 s run
    np.testing.assert_allclose(sorted(0.5 * (max(ln.get_xdata()) + min(ln.get_xdata()))
                                      for ln in green),
                               [1.0, 2.0, 3.0, 4.0], atol=1e-9)


def test_the_paper_figures_rms_are_roots_of_mean_squares_not_means():
    """Bug: the figure's heading RMS taken as the mean of the absolute errors (equal on a
    run whose error is constant). Errors that alternate, 1 and 5 cm off the path and
    0.01 and 0.03 rad off its heading (across +-pi): the title gives the RMS, 3.61 cm and
    1.28 deg, not the means, 3.00 cm and 1.15 deg; the final error is the last sample's."""
    import matplotlib.pyplot as plt

    from ddmr_mj.outputs import plotting
    from ddmr_mj.study import reproduce

    tr = _fake_run(n_hl=199)
    odd = np.arange(tr.true_pose.shape[1]) % 2 == 1
    tr.true_pose[0, :, 1] = np.where(odd, 0.05, 0.01)
    tr.true_pose[0, :, 2] = np.where(odd, np.pi - 0.02, -np.pi + 0.02)  # 0.03 and 0.01 rad
    fig, ax = plotting.figure()
    reproduce._errors(ax, tr)
    plt.close(fig)
    rms_cm = 100 * np.sqrt((0.01 ** 2 + 0.05 ** 2) / 2)
    rms_deg = np.degrees(np.sqrt((0.01 ** 2 + 0.03 ** 2) / 2))
    assert ax.get_title() == (f"RMS {rms_cm:.2f} cm, final 5.00 cm; "
                              f"heading RMS {rms_deg:.2f} deg")
    assert f"{rms_cm:.2f}" == "3.61" and f"{rms_deg:.2f}" == "1.28"


def test_the_paper_reproduction_runs_its_cases_and_tables_their_figures(tmp_path,
                                                                       monkeypatch):
    """``ddmr-mj reproduce --seed 3`` (each case cut to 2 s): the square with the EKF on the
    nominal robot; per scenario the certain robot with odometry, and seed 3's perturbed
    robot with odometry and with the EKF. Each results.json row is its case's own single
    run's figures; results.md shows them in cm, mrad and as beliefs; one figure per
    paper figure and one recording per case."""
    from ddmr_mj.study import reproduce

    real = reproduce.run
    monkeypatch.setattr(reproduce, "run", lambda traj, cfg: real(
        traj, dataclasses.replace(cfg, duration=2.0)))
    out = tmp_path / "paper"
    assert reproduce.main(["--seed", "3", "--out", str(out)]) == 0
    doc = json.loads((out / "results.json").read_text())
    assert doc["uncertain_robot"] == {"eight": {"seed": 3}, "flower": {"seed": 3}}
    cases = {r["case"]: r for r in doc["cases"]}
    want = {"square-certain-ekf": ("square", "ekf", False, None)}
    for sc in ("eight", "flower"):
        want[f"{sc}-certain-odometry"] = (sc, "odometry", False, None)
        want[f"{sc}-uncertain-odometry"] = (sc, "odometry", True, 3)
        want[f"{sc}-uncertain-ekf"] = (sc, "ekf", True, 3)
    assert {k: (r["scenario"], r["estimator"], r["perturbed"], r["seed"])
            for k, r in cases.items()} == want
    single = run(BUILTIN["flower"](), RunConfig(estimator="ekf", perturb=True, seed=3,
                                                duration=2.0))
    m = tracking_metrics(single.trace)
    row = cases["flower-uncertain-ekf"]
    for key in ("rms_position_error_m", "final_position_error_m", "rms_heading_error_rad",
                "mean_belief", "min_belief"):
        assert row[key] == m[key][0], key
    assert row["mass_scale"] == single.factors.mass_scale != 1.0
    line = next(ln for ln in (out / "results.md").read_text().splitlines()
                if ln.startswith("| flower-uncertain-ekf |"))
    assert line == (f"| flower-uncertain-ekf | {100 * row['rms_position_error_m']:.2f} | "
                    f"{100 * row['max_position_error_m']:.2f} | "
                    f"{100 * row['final_position_error_m']:.2f} | "
                    f"{1000 * row['rms_heading_error_rad']:.1f} | {row['mean_belief']:.9f} | "
                    f"{row['min_belief']:.9f} |")
    figs = sorted(int(p.name[3:5]) for p in out.glob("fig*.png"))
    assert figs == list(range(9, 20))
    assert sorted(p.stem for p in out.glob("*.rrd")) == sorted(want)


def test_the_median_robot_is_the_one_whose_farther_percentile_is_nearest_50(tmp_path):
    """Survivor S24 (eleventh set): the robot chosen on the sum of its two percentiles'
    distances from 50, not the larger one. Ten robots (percentiles 5, 15, ..., 95): seed
    7 sits at (35, 65), 15 from 50 both ways; seed 2 at (45, 75), 5 and 25 away, the same
    sum (30) and a lower seed; every other robot is 25 or more away under one estimator.
    The farther distance picks seed 7; the sum would pick seed 2."""
    from ddmr_mj.study.reproduce import median_robot

    below = {7: (3, 6), 2: (4, 7), 0: (5, 0), 1: (6, 9), 3: (0, 4), 4: (1, 5), 5: (2, 3),
             6: (7, 2), 8: (8, 1), 9: (9, 8)}  # seed: robots below it (odometry, ekf)
    lines = ["seed,estimator,status,rms_position_error_m"]
    for e, (est, unit) in enumerate((("odometry", 0.01), ("ekf", 0.001))):
        lines += [f"{s},{est},ok,{unit * (b[e] + 1)}" for s, b in below.items()]
    path = tmp_path / "runs.csv"
    path.write_text("\n".join(lines) + "\n")
    got = median_robot(path)
    assert got["seed"] == 7
    assert got["percentile"] == {"odometry": 35.0, "ekf": 65.0}


def test_the_paper_figures_median_robot_is_typical_under_both_estimators(tmp_path):
    """``ddmr-mj reproduce --seed median``: by hand, five robots. Their percentiles
    (odometry, ekf): seed 0 (30, 70), 1 (10, 50), 2 (50, 10), 3 (70, 90), 4 (90, 30).
    Seed 0 is the one whose farther percentile is nearest 50 (20 away; every other is 40
    away), though seed 2 is odometry's median and seeds 1 and 2 each sit at one median. A
    robot that did not finish is left out."""
    from ddmr_mj.core.exits import UsageError
    from ddmr_mj.study.reproduce import median_robot

    odo = {0: 0.02, 1: 0.01, 2: 0.03, 3: 0.04, 4: 0.05, 5: 0.035}
    ekf = {0: 0.004, 1: 0.003, 2: 0.001, 3: 0.005, 4: 0.002, 5: 0.0001}
    lines = ["seed,estimator,status,rms_position_error_m"]
    for est, vals in (("odometry", odo), ("ekf", ekf)):
        lines += [f"{s},{est},{'diverged at 3 s' if s == 5 else 'ok'},{v}"
                  for s, v in vals.items()]
    path = tmp_path / "runs.csv"
    path.write_text("\n".join(lines) + "\n")
    got = median_robot(path)
    assert got["seed"] == 0 and got["robots"] == 5
    assert got["percentile"] == {"odometry": 30.0, "ekf": 70.0}
    assert got["rms_m"] == {"odometry": 0.02, "ekf": 0.004}
    assert median_robot(path, ("odometry",))["seed"] == 2
    with pytest.raises(UsageError, match="no finished ukf robots"):
        median_robot(path, ("odometry", "ukf"))
    with pytest.raises(UsageError, match="cannot read the Monte Carlo study"):
        median_robot(tmp_path / "none.csv")


def test_a_studys_figures_draw_the_rows_and_traces_they_are_given(monkeypatch):
    """rms.png and paths.png of a made-up study (two estimators, five robots, one
    diverged): the box of each estimator is over its finished robots' RMS (in cm), the
    title counts them; the black path is the median-RMS robot's; the error band is the 5
    to 95% of the finished robots' tracking error, its line their median, the dotted one
    their worst (in cm, against the trace's instants)."""
    from ddmr_mj.core.trace import Trace
    from ddmr_mj.outputs import plotting
    from ddmr_mj.study import outputs

    drawn = []
    monkeypatch.setattr(plotting, "encode", lambda fig: drawn.append(fig) or {"png": b""})
    rng = np.random.default_rng(2)
    traces, rows = {}, []
    for e in ("ekf", "odometry"):
        tr = Trace.empty(5, 20, 2, 0.02, 0.01, np.zeros((21, 3)),
                         {"true_pose": (3,), "est_pose": (3,), "p_pose": (3, 3)}, None)
        tr.true_pose[...] = rng.standard_normal(tr.true_pose.shape)
        traces[e] = tr
        rms = rng.random(5)
        rows += [{"estimator": e, "status": "diverged" if i == 1 else "ok",
                  "rms_position_error_m": float(rms[i])} for i in range(5)]
    outputs.figures("eight", rows, traces)
    rms_fig, paths_fig = drawn
    ax = rms_fig.axes[0]
    assert ax.get_title() == "eight: 4 perturbed robots per estimator (seeded)"
    medians = [ln.get_ydata()[0] for ln in ax.get_lines() if ln.get_color() == "k"]
    for k, e in enumerate(traces):
        ok = [100 * r["rms_position_error_m"] for r in rows
              if r["estimator"] == e and r["status"] == "ok"]
        assert medians[k] == pytest.approx(np.median(ok), rel=1e-12)
    axes = np.array(paths_fig.axes[:4]).reshape(2, 2)
    for k, e in enumerate(traces):
        ok = [i for i in range(5) if i != 1]
        true = traces[e].true_pose[ok]
        rms = np.array([r["rms_position_error_m"] for r in rows if r["estimator"] == e])[ok]
        median = ok[int(np.argsort(rms, kind="stable")[len(ok) // 2])]
        black = [ln for ln in axes[0, k].get_lines() if ln.get_color() == "k"]
        np.testing.assert_array_equal(np.column_stack(black[0].get_data()),
                                      traces[e].true_pose[median, :, :2])
        err = 100 * np.hypot(*(true[..., :2] - traces[e].ref_pose[0, None, :, :2])
                             .transpose(2, 0, 1))
        mid, worst = axes[1, k].get_lines()[:2]
        np.testing.assert_allclose(mid.get_ydata(), np.median(err, axis=0), rtol=1e-12)
        np.testing.assert_allclose(worst.get_ydata(), err.max(axis=0), rtol=1e-12)
        np.testing.assert_array_equal(mid.get_xdata(), traces[e].t_hl)
        band = axes[1, k].collections[0].get_paths()[0].vertices
        lo, hi = np.percentile(err, [5, 95], axis=0)
        assert band[:, 1].min() == pytest.approx(lo.min()) and \
            band[:, 1].max() == pytest.approx(hi.max())
    import matplotlib.pyplot as plt

    plt.close("all")


def _made_up_study(robots=4, diverged=1):
    """Traces and rows of a made-up study of the EKF whose robot ``diverged`` is marked
    diverged at step 5 while its poses stay finite (its estimate was what failed)."""
    from ddmr_mj.core.trace import Trace
    from ddmr_mj.model.perturbation import PerturbationFactors
    from ddmr_mj.study import outputs

    rng = np.random.default_rng(5)
    s = np.linspace(0.0, 1.0, 21)
    tr = Trace.empty(robots, 20, 2, 0.02, 0.01, np.column_stack([s, 0.5 * s ** 2, s]),
                     {"true_pose": (3,), "est_pose": (3,), "p_pose": (3, 3), "nis": (2,),
                      "innovation": (2,), "gated": (2,), "voltage": (4,)}, None)
    tr.true_pose[...] = rng.standard_normal(tr.true_pose.shape)
    tr.est_pose[...] = tr.true_pose + 0.01 * rng.standard_normal(tr.true_pose.shape)
    tr.p_pose[...] = np.eye(3) * 1e-4
    tr.nis[...], tr.innovation[...] = 1.0, 0.5
    tr.nis[:, 0] = tr.innovation[:, 0] = np.nan
    tr.diverged_at[diverged] = 5
    tr.diverged_why[diverged] = "the estimator's pose is not finite"
    rows = outputs.rows_of("ekf", list(range(robots)), [PerturbationFactors()] * robots, tr)
    return tr, rows


def test_a_diverged_robots_row_holds_no_figure_even_where_its_poses_are_finite():
    """Bug: a diverged robot's figures kept in its row when they happen to be finite (an
    estimator that failed while the physics went on). Its status names the step, and
    every figure and consistency column is NaN (empty in runs.csv); the others' are
    finite."""
    from ddmr_mj.study.consistency import COLUMNS
    from ddmr_mj.study.outputs import FIGURES as ALL

    _, rows = _made_up_study()
    assert rows[1]["status"].startswith("diverged at t = 0.100 s")
    for k in (*ALL, *COLUMNS):
        assert np.isnan(rows[1][k]), k
        assert all(np.isfinite(rows[i][k]) for i in (0, 2, 3)), k


def test_the_studys_recording_draws_the_paths_of_the_robots_that_did_not_diverge(tmp_path):
    """Bug: paths.rrd drew the diverged robots' paths too. The recording's true paths
    of an estimator are those of its finished robots, each its trace's, in order, over
    the reference path."""
    import rerun.chunk as rrc

    from ddmr_mj.study.outputs import rrd_bytes

    tr, rows = _made_up_study()
    path = tmp_path / "p.rrd"
    path.write_bytes(rrd_bytes({"ekf": tr}, rows))
    chunks = list(rrc.RrdReader(str(path)).stream())
    rb = next(c for c in chunks if c.entity_path == "/map/ekf/true").to_record_batch()
    col = next(n for n in rb.schema.names if n.endswith("LineStrips2D:strips"))
    strips = rb.column(col).to_pylist()[0]
    assert len(strips) == 3
    for got, i in zip(strips, (0, 2, 3), strict=True):
        np.testing.assert_allclose(np.array(got), tr.true_pose[i, :, :2], rtol=1e-6, atol=1e-6)
    rb = next(c for c in chunks if c.entity_path == "/map/ekf/reference").to_record_batch()
    col = next(n for n in rb.schema.names if n.endswith("LineStrips2D:strips"))
    (ref,) = rb.column(col).to_pylist()[0]
    np.testing.assert_allclose(np.array(ref), tr.ref_pose[0, :, :2], rtol=1e-6, atol=1e-6)
    assert np.ptp(tr.ref_pose[0, :, 1]) > 0.1


def test_the_estimators_list_reads_names_with_spaces_around_them():
    """``--estimators "ekf, odometry"`` (as one types a list) is the two names; an empty
    name is skipped, an unknown or repeated one refused."""
    import argparse

    from ddmr_mj.sim.options import estimator_list as _estimators

    assert _estimators(" ekf , odometry,") == ["ekf", "odometry"]
    for bad in ("ekf, ekf", "ekf, kalman", " , "):
        with pytest.raises(argparse.ArgumentTypeError):
            _estimators(bad)


def test_the_paper_speed_figure_is_the_true_speed_in_metres_per_second(tmp_path):
    """Fig. 11's true speed from the positions over time (m/s): a made-up robot moving
    at 0.1 m/s along x and 0.05 along y reads 0.112 m/s at every instant, beside the
    desired speed given (not its displacement per 20 ms sample)."""
    from ddmr_mj.study import reproduce

    tr = _fake_run(n_hl=50)
    tr.true_pose[0, :, 0] = 0.1 * tr.t_hl
    tr.true_pose[0, :, 1] = 0.05 * tr.t_hl
    ref_v = np.full(len(tr.t_hl), 0.14)
    ax = reproduce._speed_figure(tr, ref_v, tmp_path / "f.png")
    desired, true = ax.get_lines()[:2]
    np.testing.assert_allclose(true.get_ydata(), np.hypot(0.1, 0.05), rtol=1e-9)
    np.testing.assert_array_equal(true.get_xdata(), tr.t_hl)
    np.testing.assert_array_equal(desired.get_ydata(), ref_v)
    assert (tmp_path / "f.png").exists() and (tmp_path / "f.svg").exists()
