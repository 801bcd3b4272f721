"""Closed loops in MuJoCo: low-level steps, and tracking with true-pose feedback."""

import numpy as np
import pytest

from ddmr_mj.control.highlevel import HighLevelConfig
from ddmr_mj.control.trajectories import BUILTIN
from ddmr_mj.model.perturbation import PerturbationFactors
from ddmr_mj.sim.simulation import RunConfig, run
from ddmr_mj.study.metrics import step_metrics, tracking_metrics
from ddmr_mj.study.stepresponse import step_response


@pytest.fixture(scope="module")
def nominal_step():
    return step_metrics(step_response())


#: Margin over the measured value of every closed-loop bound below.
MARGIN = 1.5


@pytest.mark.parametrize("which", ["straight", "turning"])
def test_steps_on_the_floor(nominal_step, params, calib, which):
    """Both sides 0 -> 0.14 m/s, then the turning step R -> 0.24, L -> 0.04 m/s.

    Measured on the default robot, the explicit tyre (50 ms mean): overshoot 0.012%
    (straight), 0.040% (R) and 0.030% (L) on the turning step (MuJoCo's contact: 0.94% and
    1.12%, its hopping); settling 0.345 s and 0.515 s; steady-state error 0.00025%, then
    0.0010% (R) and 0.0010% (L). Bounds: 1.5 x those; the settling time, read on a 5 ms
    grid, measured + 0.05 s."""
    steps = nominal_step[:2] if which == "straight" else nominal_step[2:]
    assert len(steps) == 2
    measured = {"straight": {"right": (0.0119, 0.00025), "left": (0.0119, 0.00025)},
                "turning": {"right": (0.0395, 0.00101), "left": (0.0300, 0.00101)}}[which]
    settling = {"straight": 0.345, "turning": 0.515}[which]
    for m in steps:
        overshoot, sse = measured[m["side"]]
        assert m["overshoot_percent"] <= MARGIN * overshoot
        assert m["settling_time_s"] <= settling + 0.05
        assert m["steady_state_error_percent"] <= MARGIN * sse
        # The voltage that holds the speed is at least the back-EMF of the faster side
        # (Ke N v / r) and at most 5% over the measured 1.557 V / 3.894 V, far from 12 V.
        v_fast = max(m["to_mps"] for m in steps)
        back_emf = params.emf_constant * params.gear * v_fast / calib.effective_wheel_radius
        assert back_emf <= m["max_abs_voltage_v"] <= 1.05 * {"straight": 1.557,
                                                              "turning": 3.894}[which]


def test_integral_action_on_a_perturbed_robot():
    """Mass +20%, wheel radius -5%: the integrators still remove the error (measured at
    most 0.0031% on the explicit tyre; bound 1.5 x)."""
    st = step_response(PerturbationFactors(mass_scale=1.2, wheel_radius_scale=0.95))
    for m in step_metrics(st):
        assert m["steady_state_error_percent"] <= MARGIN * 0.0031


#: RMS tracking error with true-pose feedback over one lap (m), measured on the default
#: robot, the explicit tyre, with the default controller (its 5 cm position weight).
TRUTH_RMS = {"eight": 0.00227, "flower": 0.00436, "square": 0.00408}


@pytest.mark.parametrize("name", ["eight", "flower", "square"])
def test_tracking_with_true_pose_feedback(name):
    res = run(BUILTIN[name](), RunConfig(estimator="truth"))
    m = tracking_metrics(res.trace)
    assert res.trace.stopped is None
    assert m["rms_position_error_m"][0] <= MARGIN * TRUTH_RMS[name]


@pytest.mark.slow
@pytest.mark.parametrize("name, measured", [("eight", 0.00227), ("square", 0.00417)])
def test_the_papers_per_step_form_tracks_too(name, measured):
    """HighLevelConfig(method="frozen"): a DARE per step, regularised at standstill; it
    tracks as well as the default recursion (measured RMS above; bound 1.5 x)."""
    cfg = RunConfig(estimator="truth", highlevel=HighLevelConfig(method="frozen"))
    m = tracking_metrics(run(BUILTIN[name](), cfg).trace)
    assert m["rms_position_error_m"][0] <= MARGIN * measured


def test_recovery_from_an_initial_offset():
    """10 cm and 10 degrees off the eight: within 1 cm after 5.0 s (measured on the explicit
    tyre with the default controller, whose 5 cm position weight corrects an offset half as
    fast as a 2 cm one would; bound 1.5 x)."""
    cfg = RunConfig(estimator="truth", initial_offset=(0.1, 0.0, np.deg2rad(10.0)))
    res = run(BUILTIN["eight"](), cfg)
    tr = res.trace
    err = np.hypot(*(tr.true_pose[0, :, :2] - tr.ref_pose[0, :, :2]).T)
    assert err[0] == pytest.approx(0.1, abs=1e-3)
    within = np.flatnonzero(err > 0.01)
    t_recover = tr.t_hl[within[-1] + 1]
    assert t_recover <= MARGIN * 5.0, t_recover


def test_same_seed_same_run():
    cfg = RunConfig(estimator="ekf", perturb=True, seed=3, duration=5.0)
    a = run(BUILTIN["eight"](), cfg).trace
    b = run(BUILTIN["eight"](), cfg).trace
    np.testing.assert_array_equal(a.qpos, b.qpos)
    np.testing.assert_array_equal(a.est_pose, b.est_pose)


def test_the_loop_runs_mujoco_without_its_profiler_and_restores_it():
    # The Python bindings install a timer callback at import; each mj_step then reads the
    # clock for MjData.timer (a fifth of a step on the default robot). The loop turns it
    # off for its run, the physics is the same bit for bit, and the callback is back after.
    import mujoco

    from ddmr_mj.control.trajectories import eight
    from ddmr_mj.model.robot import load_model
    from ddmr_mj.sim.plant import SinglePlant, _time_callback, profiler_off
    from ddmr_mj.sim.robots import Streams
    from ddmr_mj.sim.setup import prepare
    from ddmr_mj.sim.simulation import closed_loop

    step = mujoco.mjtTimer.mjTIMER_STEP
    pointer = _time_callback()
    assert pointer is not None and pointer.value  # the bindings' timer is installed
    before = pointer.value
    cfg = RunConfig(duration=0.2)
    setup = prepare(eight(), cfg)
    model = load_model(cfg.model)
    poses = []
    for compiled in (True, False):
        plant = SinglePlant(model)
        tr = closed_loop(setup, cfg, plant, Streams.draw(setup, cfg, [cfg.seed]),
                         compiled=compiled)
        assert plant.data.timer[step].number > 0, compiled
        assert plant.data.timer[step].duration == 0.0, compiled
        assert pointer.value == before
        poses.append(tr.true_pose)
    np.testing.assert_array_equal(*poses)
    with profiler_off():
        assert pointer.value is None
        with profiler_off():  # nested: the outer block keeps it off
            pass
        assert pointer.value is None
    assert pointer.value == before
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=5)
    assert data.timer[step].duration > 0.0  # and on outside the loop
