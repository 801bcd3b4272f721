"""The weave on UMBmark's square (docs/gates.md, "Why the EKF weaves"): after a long
straight leg the cross-track estimate is tied to the wheel-radius scale, which the
accelerometer's updates then move; a controller that chases each correction turns, and
the turning makes the next update larger."""

from __future__ import annotations

import types

import numpy as np

from ddmr_mj.control.highlevel import HighLevelConfig
from ddmr_mj.control.trajectories import SquareTrajectory
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.simulation import run_batch
from ddmr_mj.study.umbmark import SETTLE_S, leg_masks, weave


def test_a_legs_weave_is_its_headings_std_without_its_offset():
    """A hand-built trace: on the second leg the heading sways 2 deg about an offset of 5
    deg (a turn's error, not a weave) from ``SETTLE_S`` on; the first leg is exact. The
    weave is the sway's std (2 / sqrt 2 deg) and nothing of the offset; a settling
    transient before ``SETTLE_S`` is left out."""
    traj = SquareTrajectory(side=4.0, clockwise=False)
    t = np.arange(0.0, 2 * (traj.leg_time + traj.turn_time), 0.02)
    ref = traj.sample(t)
    theta = ref.theta.copy()
    period = traj.leg_time + traj.turn_time
    second = leg_masks(traj, t)[1]
    start = np.flatnonzero(second)[0]
    assert abs(t[start] - (period + SETTLE_S)) < 0.02 + 1e-9
    tau = t[second] - t[start]
    theta[second] += np.radians(5.0 + 2.0 * np.sin(2 * np.pi * tau / 3.4))
    transient = (t >= period) & (t < period + SETTLE_S)
    theta[transient] += np.radians(30.0)  # the turn's transient: not counted
    pose = ref.pose
    true = pose.copy()
    true[:, 2] = theta
    trace = types.SimpleNamespace(t_hl=t, ref_pose=pose, true_pose=true[None])
    w = weave(traj, trace)
    assert w.shape == (1, 4)
    assert w[0, 0] == 0.0
    # the sampled sine's std over its whole periods and the part period left
    expected = np.degrees(np.radians(2.0 * np.sin(2 * np.pi * tau / 3.4)).std())
    np.testing.assert_allclose(w[0, 1], expected, rtol=1e-9)
    assert abs(expected - 2.0 / np.sqrt(2.0)) < 0.05
    assert np.isnan(w[0, 2]) and np.isnan(w[0, 3])  # legs the trace does not reach


def test_the_ekf_fed_robot_does_not_weave_on_the_leg_after_a_long_one():
    """UMBmark's square counter-clockwise, its first two legs, 8 robots with the
    disturbance on, each followed by feedback from its EKF. Measured with the default
    controller (Bryson's e_pos = 5 cm): the second leg's weave 0.37 to 0.56 deg (the
    truth-fed robot's 0.15 to 0.22); with e_pos = 2 cm, whose 24 rad/s per metre of
    cross-track error chases the scale's corrections, 1.11 to 3.11 deg. The bound is the
    largest measured plus 40%: 0.8 deg. The first leg, before the cross-track estimate
    depends on the scale, weaves no more than the truth-fed robot's plus the same margin."""
    assert HighLevelConfig().pos_error == 0.05
    traj = SquareTrajectory(side=4.0, clockwise=False)
    duration = round(2 * (traj.leg_time + traj.turn_time) / 0.02) * 0.02
    seeds = list(range(8))
    cfg = RunConfig(estimator="ekf", disturbance=True, duration=duration)
    w = weave(traj, run_batch(traj, cfg, seeds, nthread=2).trace)
    assert np.all(w[:, 1] < 0.8), w[:, 1]
    assert np.all(w[:, 0] < 0.35), w[:, 0]  # measured 0.17 to 0.23
