"""Closed loops in MuJoCo: low-level steps, and tracking with true-pose feedback."""

import numpy as np
import pytest

from ddmr_mj.highlevel import HighLevelConfig
from ddmr_mj.robot import PerturbationFactors
from ddmr_mj.simulation import RunConfig, run, step_metrics, step_response, tracking_metrics
from ddmr_mj.trajectories import BUILTIN


@pytest.fixture(scope="module")
def nominal_step():
    return step_metrics(step_response())


@pytest.mark.parametrize("which", ["straight", "turning"])
def test_steps_on_the_floor(nominal_step, which):
    """Both sides 0 -> 0.14 m/s, then the turning step R -> 0.24, L -> 0.04 m/s."""
    steps = nominal_step[:2] if which == "straight" else nominal_step[2:]
    assert len(steps) == 2
    for m in steps:
        assert m["overshoot_percent"] <= 2.0
        assert m["settling_time_s"] <= 0.5
        assert m["steady_state_error_percent"] < 1.0
        assert m["max_abs_voltage_v"] <= 12.0


def test_integral_action_on_a_perturbed_robot():
    st = step_response(PerturbationFactors(mass_scale=1.2, wheel_radius_scale=0.95))
    for m in step_metrics(st):
        assert m["steady_state_error_percent"] < 1.0


@pytest.mark.parametrize("name, bound", [("eight", 0.010), ("flower", 0.010),
                                         ("square", 0.020)])
def test_tracking_with_true_pose_feedback(name, bound):
    res = run(BUILTIN[name](), RunConfig(estimator="truth"))
    m = tracking_metrics(res.trace)
    assert res.trace.stopped is None
    assert m["rms_position_error_m"][0] <= bound
    assert m["max_abs_voltage_v"][0] <= 12.0


@pytest.mark.parametrize("name, bound", [("eight", 0.010), ("square", 0.020)])
def test_the_papers_per_step_form_tracks_too(name, bound):
    """HighLevelConfig(method="frozen"): a DARE per step, regularised at standstill."""
    cfg = RunConfig(estimator="truth", highlevel=HighLevelConfig(method="frozen"))
    m = tracking_metrics(run(BUILTIN[name](), cfg).trace)
    assert m["rms_position_error_m"][0] <= bound


def test_recovery_from_an_initial_offset():
    cfg = RunConfig(estimator="truth", initial_offset=(0.1, 0.0, np.deg2rad(10.0)))
    res = run(BUILTIN["eight"](), cfg)
    tr = res.trace
    err = np.hypot(*(tr.true_pose[0, :, :2] - tr.ref_pose[:, :2]).T)
    assert err[0] == pytest.approx(0.1, abs=1e-3)
    within = np.flatnonzero(err > 0.01)
    t_recover = tr.t_hl[within[-1] + 1]
    assert t_recover < 10.0, t_recover


def test_same_seed_same_run():
    cfg = RunConfig(estimator="ekf", perturb=True, seed=3, duration=5.0)
    a = run(BUILTIN["eight"](), cfg).trace
    b = run(BUILTIN["eight"](), cfg).trace
    np.testing.assert_array_equal(a.qpos, b.qpos)
    np.testing.assert_array_equal(a.est_pose, b.est_pose)
