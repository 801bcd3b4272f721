"""Innovation gates and the consistency warning (issue 33, items 1 and 3).

A gate drops a reading whose NIS exceeds its threshold; a filter whose averages of NIS
or NEES exceed 1.5 times their degrees of freedom says so. Each test states the contract,
and each was seen to fail against a broken version (tools/hand_bugs_gates.toml)."""

import dataclasses
import json

import numpy as np
import pytest

from ddmr_mj.control.trajectories import BUILTIN
from ddmr_mj.core.numbers import VectorOps
from ddmr_mj.core.trace import Trace
from ddmr_mj.estimation import EKF, BatchEKF, BatchUKF, NavModel
from ddmr_mj.estimation.gates import GateConfig, threshold_for
from ddmr_mj.sensing.sensors import SensorConfig
from ddmr_mj.sim.config import RunConfig, from_toml
from ddmr_mj.sim.options import gates_with
from ddmr_mj.sim.simulation import run, run_batch
from ddmr_mj.study import consistency
from ddmr_mj.study.metrics import tracking_metrics

GATE = threshold_for(0.999)  # 10.83


@pytest.fixture(scope="module")
def nav(params, calib):
    return NavModel.build(params, calib, SensorConfig(), 0.02)


@pytest.fixture(scope="module")
def stream():
    """10 s of a perturbed eight's sensor stream, with a gyro outlier at step 150, an
    accelerometer outlier at 200 and both at 250."""
    tr = run(BUILTIN["eight"](), RunConfig(estimator="ekf", perturb=True, seed=2,
                                           duration=10.0)).trace
    gyro, acc = tr.gyro[0, 1:].copy(), tr.accel_y[0, 1:].copy()
    gyro[[150, 250]] += 0.3  # about 250 sigma of the gyro's innovation
    acc[[200, 250]] += 0.5
    return tr.true_pose[0, 0], tr.enc_disp[0, 1:], gyro, acc


def _steps(est, stream, upto=None, robots=1):
    _, disp, gyro, acc = stream
    out = []
    for k in range(len(disp) if upto is None else upto):
        args = [np.repeat(a[k], robots) for a in (disp[:, 0], disp[:, 1], gyro, acc)]
        est.step(*args, None)
        out.append((est.x.copy(), est.p.copy(), np.array(est.gated).reshape(robots, 2),
                    np.array(est.nis, dtype=float).reshape(robots, 2)))
    return out


@pytest.mark.parametrize("cls", ["ekf", "ukf"])
def test_a_gate_drops_its_readings_row_and_nothing_else(nav, stream, cls):
    """Bugs: a rejected reading still moving the state, or the gate dropping the other
    sensor's row too. A gated reading's update equals the update with that sensor's noise
    variance made enormous (its gain then vanishes); with both gated, the prediction alone.
    The NIS kept is the reading's own, before the gate."""
    gated_nav = dataclasses.replace(nav, gates=(GATE, GATE))

    def make(model, pose0):
        if cls == "ekf":
            return EKF(model, pose0[None])
        return BatchUKF(model, pose0[None], VectorOps)

    pose0 = stream[0]
    steps = _steps(make(gated_nav, pose0), stream, 260)
    flags = np.array([s[2][0] for s in steps])
    np.testing.assert_array_equal(np.flatnonzero(flags[:, 0]), [150, 250])
    np.testing.assert_array_equal(np.flatnonzero(flags[:, 1]), [200, 250])
    for k in (150, 200, 250):
        assert np.all(steps[k][3][0][flags[k]] > GATE)
    for k, blind in ((150, {"gyro_var": 1e30}), (200, {"accel_var": 1e30}),
                     (250, {"gyro_var": 1e30, "accel_var": 1e30})):
        ref = make(dataclasses.replace(nav, **blind), pose0)
        ref.x[:], ref.p[:] = steps[k - 1][0], steps[k - 1][1]
        sub = [a[k:k + 1] for a in stream[1:]]
        (x_ref, p_ref, _, _), = _steps(ref, (pose0, *sub))
        np.testing.assert_allclose(steps[k][0], x_ref, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(steps[k][1], p_ref, rtol=1e-9,
                                   atol=1e-9 * np.abs(p_ref).max())
    # A reading that passes its gate is taken as the ungated filter takes it: the same bits.
    plain = _steps(make(nav, pose0), stream, 150)
    np.testing.assert_array_equal(steps[149][0], plain[149][0])
    np.testing.assert_array_equal(steps[149][1], plain[149][1])


def test_the_batched_ekf_gates_each_robot_as_the_single_one(nav, stream):
    """Bug: a batch gating every robot when one robot's reading fails (or none). Robot 1
    of the batch reads the clean stream, robot 0 the outliers; each is the single EKF's
    run on its own stream, bit for bit, rejections included."""
    gated_nav = dataclasses.replace(nav, gates=(GATE, GATE))
    pose0, disp, gyro, acc = stream
    clean = (pose0, disp, gyro.copy(), acc.copy())
    for k in (150, 250):
        clean[2][k] -= 0.3
    for k in (200, 250):
        clean[3][k] -= 0.5
    batch = BatchEKF(gated_nav, np.stack([pose0, pose0]), VectorOps)
    for k in range(260):
        batch.step(disp[k, 0], disp[k, 1], np.array([gyro[k], clean[2][k]]),
                   np.array([acc[k], clean[3][k]]), None)
    for i, s in enumerate((stream, clean)):
        single = _steps(EKF(gated_nav, pose0[None]), s, 260)
        np.testing.assert_array_equal(batch.x[i], single[-1][0][0])
        np.testing.assert_array_equal(batch.p[i], single[-1][1][0])
    assert not _steps(EKF(gated_nav, pose0[None]), clean, 260)[-1][2].any()


@pytest.fixture(scope="module")
def gated_runs():
    cfg = RunConfig(perturb=True, seed=3, duration=20.0, gates=GateConfig(3.0, 4.0))
    return {est: (run(BUILTIN["eight"](), dataclasses.replace(cfg, estimator=est)).trace,
                  run_batch(BUILTIN["eight"](), dataclasses.replace(cfg, estimator=est),
                            [3, 4]).trace)
            for est in ("ekf", "ukf")}


@pytest.mark.parametrize("est", ["ekf", "ukf"])
def test_the_loop_records_each_rejection_and_a_run_counts_them(gated_runs, est):
    """Bugs: a rejection not recorded, recorded one step late, or counted from the other
    sensor. The trace's gated flags are exactly the readings whose NIS exceeded the
    threshold, the run's figures count them per sensor, and one robot alone gates as
    robot 0 of a batch does (bit for bit)."""
    single, batch = gated_runs[est]
    nis = single.nis[:, 1:]
    np.testing.assert_array_equal(single.gated[:, 1:], nis > [3.0, 4.0])
    assert not single.gated[:, 0].any()
    m = tracking_metrics(single)
    assert m["gated_gyro_steps"][0] == np.sum(nis[0, :, 0] > 3.0) > 0
    assert m["gated_accel_steps"][0] == np.sum(nis[0, :, 1] > 4.0) > 0
    for name in ("est_pose", "p_pose", "gated", "nis"):
        np.testing.assert_array_equal(getattr(batch, name)[0], getattr(single, name)[0])


def test_a_filter_without_gates_ignores_them():
    """Bug: odometry (no updates) or a study of several estimators refused, or an ungated
    filter marked as rejecting. Estimators without the capability run as if ungated."""
    cfg = RunConfig(estimator="odometry", perturb=True, seed=3, duration=2.0,
                    gates=GateConfig(1e-3, 1e-3))
    tr = run(BUILTIN["eight"](), cfg).trace
    assert not tr.gated.any()


def test_the_gates_come_from_the_config_file_and_the_command_line(tmp_path):
    path = tmp_path / "g.toml"
    path.write_text("[gates]\naccel_nis = 9\n")
    cfg = from_toml(path)
    assert cfg.gates == GateConfig(gyro_nis=None, accel_nis=9.0)
    assert cfg.gates.thresholds == (np.inf, 9.0)
    both = gates_with(cfg.gates, 0.999)
    assert both.gyro_nis == both.accel_nis == pytest.approx(10.8276, abs=1e-4)
    assert gates_with(cfg.gates, None) is cfg.gates


@pytest.mark.parametrize("text,says", [
    ("[gates]\ngyro_nis = 0\n", "gyro_nis must be a positive NIS threshold"),
    ("[gates]\naccel_nis = -1.0\n", "accel_nis must be a positive NIS threshold"),
    ("[gates]\naccel_nis = nan\n", "accel_nis must be a positive NIS threshold"),
    ("[gates]\ngyro_nis = true\n", "expected a number"),
    ("[gates]\nchi = 3\n", "unknown key 'chi'"),
])
def test_a_bad_gate_in_the_config_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys,
                                                         text, says):
    from ddmr_mj import run as cli

    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.toml").write_text(text)
    assert cli.main(["eight", "--config", "c.toml", "--no-rrd"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and says in lines[0], lines


@pytest.mark.parametrize("value", ["0", "1", "1.5", "-0.1", "x", "nan"])
def test_a_bad_gate_probability_is_one_line_and_exit_2(capsys, value):
    from ddmr_mj import run as cli

    assert cli.main(["eight", "--gate", value, "--no-rrd"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "--gate" in lines[0], lines


# ------------------------------------------------------------------------- consistency

def _trace(nees_pose=None, nis=(1.0, 1.0), steps=400, heading=0.0):
    """A hand-built one-robot trace: a diagonal P of unit variances, pose errors whose
    NEES per step is ``nees_pose`` (split 2:1 between position and heading), heading
    angles at ``heading``, and constant NIS."""
    tr = Trace.empty(1, steps, 1, 0.02, 0.02, np.zeros((steps + 1, 3)), {
        "true_pose": (3,), "est_pose": (3,), "p_pose": (3, 3), "nis": (2,), "gated": (2,)},
        None)
    tr.p_pose[:] = np.eye(3)
    tr.true_pose[..., 2] = heading
    if nees_pose is not None:
        e = np.sqrt(nees_pose / 3.0)
        tr.est_pose[..., 0] = tr.est_pose[..., 1] = e
        tr.est_pose[..., 2] = heading + e
    else:
        tr.est_pose[..., 2] = heading
    tr.nis[:] = nis
    return tr


def test_a_robot_is_overconfident_when_an_average_exceeds_its_limit():
    """Bugs: the limit per dof wrong, a sensor's NIS read from the other's column, or the
    averages over the wrong samples. Exact averages of hand-built traces, and the flag
    against 1.5 times each figure's degrees of freedom."""
    ok = consistency.per_robot(_trace(nees_pose=3.0))
    assert ok["mean_nees"][0] == pytest.approx(3.0, rel=1e-12)
    assert ok["mean_nees_position"][0] == pytest.approx(2.0, rel=1e-12)
    assert ok["mean_nees_heading"][0] == pytest.approx(1.0, rel=1e-12)
    assert ok["overconfident"][0] == 0.0
    assert consistency.warning("ekf", {k: float(v[0]) for k, v in ok.items()}, 400) is None
    over = consistency.per_robot(_trace(nees_pose=3.0, nis=(1.0, 1.6)))
    assert over["mean_nis_gyro"][0] == 1.0 and over["mean_nis_accel"][0] == 1.6
    assert over["overconfident"][0] == 1.0
    line = consistency.warning("ekf", {k: float(v[0]) for k, v in over.items()}, 400)
    assert line.startswith("warning: the ekf filter is overconfident") and "nis accel 1.60" \
        in line and "nis gyro" not in line
    assert consistency.per_robot(_trace(nees_pose=4.6))["overconfident"][0] == 1.0
    # 4.0 for 3 dof (position 2.67 for 2, heading 1.33 for 1) is within 1.5 times each,
    # on a run long enough that chance allows less (the 99.9% band of 4000 steps: 3.13).
    long = consistency.per_robot(_trace(nees_pose=4.0, steps=4000))
    assert long["mean_nees"][0] == pytest.approx(4.0, rel=1e-12)
    assert long["overconfident"][0] == 0.0
    assert consistency.per_robot(_trace(nees_pose=0.5))["overconfident"][0] == 0.0  # safe
    assert consistency.per_robot(_trace(nis=(1.49, 1.49)))["overconfident"][0] == 0.0


def test_a_short_run_is_judged_against_its_own_chance_spread():
    """Bug: a 20-step run warned about for a mean NIS of 2 that chance gives one run in
    fifty. Below about 60 steps the limit is the 99.9% band of that many steps' mean."""
    assert consistency.per_robot(_trace(nis=(2.0, 1.0), steps=20))["overconfident"][0] == 0
    assert consistency.per_robot(_trace(nis=(2.0, 1.0), steps=400))["overconfident"][0] == 1


def test_the_heading_error_is_wrapped_before_it_is_judged():
    """Bug: a heading error across +-pi read as nearly 2 pi (NEES 40 for 1 dof)."""
    tr = _trace(heading=np.pi - 0.005)
    tr.est_pose[..., 2] = -np.pi + 0.005  # 0.01 rad away, across the cut
    got = consistency.per_robot(tr)
    assert got["mean_nees_heading"][0] == pytest.approx(1e-4, rel=1e-6)
    assert got["overconfident"][0] == 0.0


def test_a_robot_made_overconfident_on_purpose_warns_and_says_so_in_its_summary(
        tmp_path, capsys):
    """A 30% gyro scale error against the filter's 1% prior: the heading NEES is far above
    its band. The run warns on one line (stderr) and the summary says so; the same robot
    with its gyro's own error (seed 2: average NEES 1.27, NIS 1.09 and 1.23) does not."""
    from ddmr_mj import run as cli

    out = tmp_path / "s.json"
    args = ["eight", "--perturb", "--seed", "2", "--no-rrd", "--quiet",
            "--summary-json", str(out)]
    assert cli.main([*args, "--gyro-scale-error", "0.3"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("warning: the ekf filter is overconfident")
    summary = json.loads(out.read_text())
    assert summary["overconfident"] == 1.0
    assert summary["mean_nees_heading"] > 1.5 and summary["consistency_warning"] == err[0]
    assert cli.main(args) == 0
    assert capsys.readouterr().err == ""
    summary = json.loads(out.read_text())
    assert summary["overconfident"] == 0.0 and "consistency_warning" not in summary


def test_a_study_marks_each_overconfident_robot_and_counts_them(tmp_path, capsys):
    """Bugs: the count over every robot (diverged too) or from another column. The
    summary's count is the sum of the rows' marks; the study warns on one line."""
    import csv

    from ddmr_mj.study import montecarlo

    out = tmp_path / "mc"
    assert montecarlo.main(["eight", "--runs", "3", "--estimators", "ekf,odometry",
                            "--duration", "10", "--gyro-scale-error", "0.3", "--quiet",
                            "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "runs.csv").open()))
    marks = [float(r["overconfident"]) for r in rows if r["estimator"] == "ekf"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["estimators"]["ekf"]["overconfident"] == sum(marks) == 3
    assert all(r["overconfident"] == "" for r in rows if r["estimator"] == "odometry")
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"warning: the ekf filter is overconfident on 3 of 3 robots (an average "
                   f"NIS or NEES above 1.5 times its degrees of freedom); the overconfident "
                   f"column of {out}/runs.csv marks them"]


def test_a_figure_the_filter_does_not_have_is_not_judged():
    """Survivor E28 (fifth set): a figure the filter lacks (NaN: the gyro-only EKF's
    accelerometer NIS, a zero covariance's NEES) counted as overconfident. It is reported
    as NaN and judges nothing."""
    tr = _trace(nees_pose=3.0, nis=(1.0, np.nan))
    got = consistency.per_robot(tr)
    assert np.isnan(got["mean_nis_accel"][0]) and got["mean_nis_gyro"][0] == 1.0
    assert got["overconfident"][0] == 0.0
    tr.p_pose[:, 5] = 0.0  # one step without a covariance
    got = consistency.per_robot(tr)
    assert np.isnan(got["mean_nees"][0]) and got["overconfident"][0] == 0.0


def test_a_step_whose_covariance_is_not_positive_definite_has_no_nees():
    """Survivor U18 (twelfth set): a covariance called positive definite by its largest
    eigenvalue. One step's P has eigenvalues -1, 1, 1 (indefinite: no covariance, and its
    NEES could be anything, negative included): the robot's NEES is not judged (NaN),
    never averaged with that step's value."""
    tr = _trace(nees_pose=3.0)
    tr.p_pose[0, 5] = np.diag([-1.0, 1.0, 1.0])
    assert np.linalg.eigvalsh(tr.p_pose[0, 5])[-1] > 0
    got = consistency.per_robot(tr)
    for name in ("mean_nees", "mean_nees_position", "mean_nees_heading"):
        assert np.isnan(got[name][0]), name
    assert got["overconfident"][0] == 0.0


def test_steps_without_a_reading_never_pull_a_robots_nis_average_down():
    """A robot whose filter skipped some readings (NaN NIS there) and whose NIS is 4
    where it read: its average is not judged (NaN), never the 2 that zeros in the gaps
    would give, which would pass a filter twice too confident."""
    tr = _trace(nees_pose=3.0, nis=(4.0, 1.0))
    tr.nis[0, ::2, 0] = np.nan
    got = consistency.per_robot(tr)
    assert np.isnan(got["mean_nis_gyro"][0]) and got["mean_nis_accel"][0] == 1.0


def test_each_figure_is_judged_against_its_own_degrees_of_freedom():
    """Hand-written bug K09 (tools/hand_bugs_6.toml): the heading NEES judged with 2 degrees
    of freedom. Each part of the pose NEES alone above 1.5 times its own dof and below 1.5
    times any other's: the heading at 1.8 for 1 dof (under 3, the limit of 2), the position
    at 3.3 for 2 (under 4.5), with the other part and the NIS consistent."""
    head = _trace(nees_pose=3.0)
    head.est_pose[..., 2] = np.sqrt(1.8)  # heading NEES 1.8, the position part stays 2.0
    got = consistency.per_robot(head)
    assert got["mean_nees_heading"][0] == pytest.approx(1.8, rel=1e-12)
    assert got["mean_nees"][0] == pytest.approx(3.8, rel=1e-12)  # under 4.5: not it
    assert got["overconfident"][0] == 1.0
    pos = _trace(nees_pose=3.0)
    pos.est_pose[..., 0] = pos.est_pose[..., 1] = np.sqrt(3.3 / 2)
    got = consistency.per_robot(pos)
    assert got["mean_nees_position"][0] == pytest.approx(3.3, rel=1e-12)
    assert got["mean_nees"][0] == pytest.approx(4.3, rel=1e-12)  # under 4.5
    assert got["overconfident"][0] == 1.0


def test_a_short_runs_warning_names_only_what_is_past_its_own_band():
    """Survivor N41 (eighth set): the warning's list is judged by the same limit as the
    flag. On a 20-step run the gyro's mean NIS of 2.0 is inside chance's spread (the 99.9%
    band's 2.27), the accelerometer's 5.0 is not: the line names the accelerometer alone."""
    fig = consistency.per_robot(_trace(nis=(2.0, 5.0), steps=20))
    line = consistency.warning("ekf", {k: float(v[0]) for k, v in fig.items()}, 20)
    assert fig["overconfident"][0] == 1.0
    assert "nis accel 5.00" in line and "nis gyro" not in line, line


def test_each_sensors_nis_is_averaged_over_the_readings_not_the_start():
    """Survivor N40 (eighth set, of its own tests): sample 0 is the start, before any
    reading; whatever it holds is not averaged in (the hand-built traces held the same NIS
    at every sample, so the start went unseen)."""
    tr = _trace(nis=(1.0, 1.2))
    tr.nis[:, 0, :] = 50.0
    fig = consistency.per_robot(tr)
    assert fig["mean_nis_gyro"][0] == pytest.approx(1.0, rel=1e-12)
    assert fig["mean_nis_accel"][0] == pytest.approx(1.2, rel=1e-12)


def test_the_studys_overconfidence_warning_counts_out_of_the_robots_that_did_not_diverge():
    """Bug: the warning's denominator counting the diverged robots too (2 of 5 for 2 of
    the 4 judged). The count is of the robots whose figures were judged; no count, no
    line."""
    from pathlib import Path

    from ddmr_mj.study import montecarlo

    entry = {"runs": 5, "diverged": 1, "overconfident": 2}
    line = montecarlo.overconfidence_warning("ekf", entry, Path("mc"))
    assert line.startswith("warning: the ekf filter is overconfident on 2 of 4 robots ")
    assert line.endswith("the overconfident column of mc/runs.csv marks them")
    assert montecarlo.overconfidence_warning("ekf", {**entry, "overconfident": 0},
                                             Path("mc")) is None
    assert montecarlo.overconfidence_warning("odometry", {"runs": 5, "diverged": 0},
                                             Path("mc")) is None


def test_a_short_runs_limit_is_the_upper_end_of_the_two_sided_999_band():
    """Bug: the limit at the 99.9% quantile (a one-sided band) where the docstring's
    two-sided 99.9% band ends at 99.95%. A 20-step run whose mean NIS lies between the
    two quantiles is inside its band: chance exceeds it more often than 1 in 2000."""
    from scipy import stats

    steps = 20
    q999, q9995 = (stats.chi2.ppf(p, steps) / steps for p in (0.999, 0.9995))
    assert q9995 > q999 > consistency.TOLERANCE  # the band, not the tolerance, decides
    between = 0.5 * (q999 + q9995)
    assert stats.chi2.sf(between * steps, steps) > 0.0005
    fig = consistency.per_robot(_trace(nis=(between, 1.0), steps=steps))
    assert fig["overconfident"][0] == 0.0
    fig = consistency.per_robot(_trace(nis=(1.001 * q9995, 1.0), steps=steps))
    assert fig["overconfident"][0] == 1.0


def test_the_chi_square_quantile_is_scipy_stats_bit_for_bit():
    # Gates, consistency bands and the NEES bounds take core.numbers.chi2_ppf instead of
    # scipy.stats (0.3 s to import); scipy.stats is the oracle, on floats and arrays.
    from scipy import stats

    from ddmr_mj.core.numbers import chi2_ppf

    rng = np.random.default_rng(3)
    for _ in range(2000):
        q, dof = float(rng.uniform(0.0, 1.0)), int(rng.integers(1, 200_000))
        assert chi2_ppf(q, dof) == stats.chi2.ppf(q, dof), (q, dof)
    q = np.array([0.025, 0.975, 0.999, 0.9995, 0.99])
    for dof in (1, 2, 3, 512, 256 * 3000):
        assert chi2_ppf(q, dof).tobytes() == stats.chi2.ppf(q, dof).tobytes(), dof
