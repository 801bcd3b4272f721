"""A diverging simulation stops with the simulated time, and still writes what it has."""

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from ddmr_mj.control.trajectories import BUILTIN
from ddmr_mj.model.robot import load_model
from ddmr_mj.sim import simulation
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.plant import SinglePlant
from ddmr_mj.sim.robots import Streams
from ddmr_mj.sim.setup import prepare


class _NanAfter(SinglePlant):
    def __init__(self, model, after):
        super().__init__(model)
        self.calls, self.after = 0, after

    def step(self, nstep):
        super().step(nstep)
        self.calls += 1
        if self.calls == self.after:
            self.data.qpos[0] = np.nan


def test_loop_stops_at_the_first_non_finite_state():
    cfg = RunConfig(estimator="truth", duration=5.0)
    setup = prepare(BUILTIN["eight"](), cfg)
    streams = Streams.draw(setup, cfg, [0])
    plant = _NanAfter(load_model(), after=101)  # 101 low-level ticks = 1.01 s
    trace = simulation.closed_loop(setup, cfg, plant, streams)
    # The NaN appears during the step ending at 1.01 s; the next high-level instant sees it.
    assert trace.stopped is not None and "diverged at t = 1.020 s" in trace.stopped
    cut = trace.truncated()
    assert cut.t_hl[-1] == 1.02 and np.all(np.isfinite(cut.true_pose[:, :-1]))
    # Every field cut to the 51 high-level and 102 low-level samples that were done.
    assert cut.true_pose.shape[1] == cut.est_pose.shape[1] == cut.gyro.shape[1] == 52
    assert cut.command.shape[1] == 51
    assert len(cut.t_ll) == cut.voltage.shape[1] == cut.v_meas.shape[1] == 102
    assert cut.qpos.shape[1] == 103


def test_cli_reports_divergence_and_writes_the_recording(tmp_path):
    script = textwrap.dedent("""
        import sys, numpy as np
        from ddmr_mj import run
        from ddmr_mj.sim import simulation
        class P(simulation.SinglePlant):
            n = 0
            def step(self, k):
                super().step(k); P.n += 1
                if P.n == 300: self.data.qpos[1] = np.nan
        simulation.SinglePlant = P
        sys.exit(run.main(["eight", "--rrd", "d.rrd", "--summary-json", "d.json",
                           "--quiet"]))
    """)
    p = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 1, p.stderr
    lines = p.stderr.strip().splitlines()
    mujoco_warning = [ln for ln in lines if ln.startswith("WARNING: Nan")]
    ours = [ln for ln in lines if ln.startswith("error: ")]
    assert len(ours) == 1 and len(lines) == len(ours) + len(mujoco_warning)
    assert "simulation diverged at t = 3.0" in ours[0] and "d.rrd" in ours[0]
    verify = subprocess.run([str(Path(sys.executable).with_name("rerun")), "rrd", "verify",
                             str(tmp_path / "d.rrd")], capture_output=True, text=True,
                            timeout=120)
    assert verify.returncode == 0, verify.stdout + verify.stderr

    def bare(constant):
        raise AssertionError(f"bare {constant} in d.json")

    summary = json.loads((tmp_path / "d.json").read_text(), parse_constant=bare)
    assert summary["stopped"].startswith("simulation diverged at t = 3.0")
    assert "seed 0" in ours[0]  # the message names the robot's seed


@pytest.mark.parametrize("estimator", ["truth", "ekf"])
def test_a_diverged_robot_of_a_batch_disturbs_none_of_the_others_whatever_the_estimator(
        estimator, nan_into_robot):
    # Robot 1 of 3 gets a NaN after 0.60 s; from then on the loop feeds it zeros (its
    # sensors, its true pose, its voltages). With truth feedback, the one estimator that
    # reads the true pose, and with the EKF, the other robots are their single runs, bit for
    # bit, over the whole 2 s; the diverged robot is marked where it diverged.
    nan_into_robot(1, 60)
    cfg = RunConfig(estimator=estimator, perturb=True, duration=2.0)
    tr = simulation.run_batch(BUILTIN["eight"](), cfg, [0, 1, 2], nthread=1).trace
    assert tr.stopped is None and tr.diverged_at.tolist() == [-1, 30, -1]
    for i in (0, 2):
        single = simulation.run(BUILTIN["eight"](), RunConfig(
            estimator=estimator, perturb=True, duration=2.0, seed=i)).trace
        for name in ("true_pose", "est_pose", "p_pose", "voltage", "command", "nis"):
            np.testing.assert_array_equal(getattr(tr, name)[i], getattr(single, name)[0],
                                          err_msg=f"robot {i} {name}")
    # What it is fed is zeros from the period it was found diverged in: its voltages, its
    # sensors and (the truth estimator's input) its true pose.
    assert np.all(tr.voltage[1, 60:] == 0.0) and np.any(tr.voltage[1, :60] != 0.0)
    for name in ("gyro", "accel_y", "enc_disp"):
        fed = getattr(tr, name)[1]
        assert np.all(fed[30:] == 0.0) and np.any(fed[:30] != 0.0), name
    if estimator == "truth":
        assert np.all(tr.est_pose[1, 30:] == 0.0)


@pytest.mark.parametrize("n", [1, 3])
@pytest.mark.parametrize("which", ["pose", "covariance"])
def test_a_plugins_output_of_the_right_size_but_the_wrong_shape_is_refused(n, which):
    """A pose (3, n) is the (n, 3) one transposed, and a covariance (3, 3, n) or (n, 9)
    holds as many numbers as the (n, 3, 3) one: the loop would read them in the wrong
    order, so each is refused by its shape, with the shape the loop needs."""
    from ddmr_mj.core.divergence import check_shapes
    from ddmr_mj.core.exits import PluginError

    good_pose, good_p = np.zeros((n, 3)), np.zeros((n, 3, 3))
    check_shapes("mine", object(), n, good_pose, good_p)  # the right shapes pass
    good = good_pose if which == "pose" else good_p
    bad = ([np.zeros((3, n)), np.zeros(3 * n)] if which == "pose" else
           [np.zeros((3, 3, n)), np.zeros((n, 9))])
    for value in bad:
        if value.shape == good.shape:
            continue  # for three robots (3, n) is (n, 3) itself, and (3, 3, n) (n, 3, 3)
        args = (value, good_p) if which == "pose" else (good_pose, value)
        with pytest.raises(PluginError, match=rf"returned a {which} of shape .*needs "
                                              rf"\({n}, 3"):
            check_shapes("mine", object(), n, *args)
