"""Low-level and high-level controller designs against analytic results."""

import dataclasses

import control
import numpy as np
import pytest
import scipy.linalg

from ddmr_mj.control import highlevel, lowlevel
from ddmr_mj.control.trajectories import BUILTIN, sample_schedule
from ddmr_mj.core.kinematics import guidance_jacobians, guidance_step


@pytest.fixture(scope="module")
def design(params, calib):
    return lowlevel.design(params, calib)


def test_eq10_constants_are_the_papers_for_massless_wheels(params, calib):
    # Without wheel and rotor inertia, eliminating the traction forces of eq. (8) from w
    # wheels a side gives eq. (10) per side torque: A = (w/2)(1/(M r) + L L_eff/(J r)),
    # B = (w/2)(1/(M r) - L L_eff/(J r)) (L^2 in the paper, where L_eff = L).
    p0 = dataclasses.replace(params, wheel_inertia=0.0, rotor_inertia=0.0)
    _, _, a, b = lowlevel.design_model(p0, calib)
    m, j, r, w = p0.mass, p0.yaw_inertia, p0.wheel_radius, p0.wheels_per_side
    turn = p0.half_track * calib.effective_half_track / (j * r)
    assert a == pytest.approx(w / 2 * (1 / (m * r) + turn), rel=1e-12)
    assert b == pytest.approx(w / 2 * (1 / (m * r) - turn), rel=1e-12)
    # The design reports the robot's own (its wheels' inertia lowers both).
    d = lowlevel.design(params, calib)
    assert (d.paper_A, d.paper_B) == lowlevel.design_model(params, calib)[2:]
    assert 0 < d.paper_A < a and abs(d.paper_B) < abs(b)


def test_riccati_residual_of_eq13(design):
    a, b, q, r, p = design.a_aug, design.b_aug, design.q, design.r, design.p
    res = a.T @ p + p @ a - p @ b @ np.linalg.solve(r, b.T) @ p + q
    assert np.linalg.norm(res) / np.linalg.norm(q) < 1e-9
    np.testing.assert_allclose(design.k, np.linalg.solve(r, b.T @ p), rtol=1e-10)


def test_closed_loop_is_real_stable_and_critically_damped(design):
    ev = np.linalg.eigvals(design.a_aug - design.b_aug @ design.k)
    # A double root is split by rounding into +-O(sqrt(eps)) |lambda|: allow 1e-5 relative.
    assert np.all(np.abs(ev.imag) < 1e-5 * np.abs(ev))
    assert np.all(ev.real < 0)
    np.testing.assert_allclose(np.sort(ev.real), -design.pole, rtol=1e-6)
    # The design reports those closed-loop eigenvalues, and the default is the documented
    # double pole at -15 rad/s in both modes.
    np.testing.assert_allclose(np.sort_complex(design.eigenvalues), np.sort_complex(ev),
                               rtol=1e-6)
    assert design.pole == 15.0


def test_a_pole_too_slow_or_not_positive_is_refused_with_the_reason(params, calib):
    # zeta = 1 needs 2 p^2 >= alpha^2 in each mode (alpha the open-loop rate of the mode):
    # a pole just above alpha / sqrt(2) is designed, one just below is refused, by name.
    a_c, _, _, _ = lowlevel.design_model(params, calib)
    t = np.array([[1.0, 1.0], [1.0, -1.0]]) / np.sqrt(2.0)
    alpha = max(-(t @ a_c @ t)[i, i] for i in range(2))
    ok = lowlevel.design(params, calib, pole=alpha / np.sqrt(2.0) * (1 + 1e-6))
    assert np.all(np.linalg.eigvals(ok.a_aug - ok.b_aug @ ok.k).real < 0)
    with pytest.raises(ValueError) as err:
        lowlevel.design(params, calib, pole=alpha / np.sqrt(2.0) * (1 - 1e-3))
    assert str(err.value).endswith(
        f"rad/s is slower than the open-loop mode ({alpha:.2f} rad/s) allows with zeta = 1;"
        " choose pole >= alpha / sqrt(2)")
    assert alpha / np.sqrt(2.0) > 1.0  # so a pole of 0.5 rad/s is positive but too slow
    with pytest.raises(ValueError, match=r"^pole 0.5 rad/s is slower than the open-loop"):
        lowlevel.design(params, calib, pole=0.5)
    for bad in (0.0, -15.0, float("nan"), float("inf")):
        with pytest.raises(ValueError) as err:
            lowlevel.design(params, calib, pole=bad)
        assert str(err.value) == f"pole must be positive, got {bad}"


@pytest.mark.parametrize("pole", [11.0, 15.0, 40.0])
def test_the_integral_lqr_is_python_controls_lqr_bit_for_bit(params, calib, pole):
    # The design solves the CARE with SciPy as python-control's lqr does without slycot;
    # python-control is the oracle (its gain, Riccati solution and closed-loop poles).
    d = lowlevel.design(params, calib, pole=pole)
    k, x, e = control.lqr(d.a_aug, d.b_aug, d.q, d.r)
    assert d.k.tobytes() == np.asarray(k).tobytes()
    assert d.p.tobytes() == np.asarray(x).tobytes()
    assert d.eigenvalues.tobytes() == np.asarray(e).tobytes()


def test_discrete_implementation_matches_the_continuous_design(design):
    """ZOH plant at the low-level period, sampled speed, forward-Euler integrator."""
    period = lowlevel.LOW_LEVEL_PERIOD if hasattr(lowlevel, "LOW_LEVEL_PERIOD") else 0.01
    cl = control.ss(design.a_aug - design.b_aug @ design.k,
                    np.vstack([np.zeros((2, 2)), -np.eye(2)]), np.eye(4)[:2], 0)
    t = np.arange(0, 1.5, period)
    step = np.array([0.14, 0.08])
    yc = control.forced_response(cl, t, np.tile(step[:, None], (1, len(t)))).outputs.T
    ad = scipy.linalg.expm(design.a_c * period)
    bd = np.linalg.solve(design.a_c, (ad - np.eye(2)) @ design.b_c)
    ctl = lowlevel.IntegralLqr(design, period, 1)
    v = np.zeros(2)
    yd = []
    for _ in t:
        yd.append(v.copy())
        u = ctl.step(v[None], step[None])[0]
        v = ad @ v + bd @ u
    yd = np.array(yd)
    # Sampling adds a delay of about one period to a loop of bandwidth p = 15 rad/s, so the
    # responses differ by about p T / e of the step (the peak slope times T): 6%.
    err = np.max(np.abs(yd - yc), axis=0) / step
    assert np.all(err < 0.06), err
    assert np.all(np.abs(yd[-1] - step) < 1e-3 * step)


def test_anti_windup_holds_the_integrators(design):
    ctl = lowlevel.IntegralLqr(design, 0.01, 1)
    for _ in range(500):  # an unreachable command with the wheels held still
        u = ctl.step(np.zeros((1, 2)), np.array([[5.0, 5.0]]))
    np.testing.assert_allclose(u, 12.0, rtol=1e-12)
    # The integrator sits where it reproduces 12 V, not at 500 * 0.01 * 5 = 25 m.
    np.testing.assert_allclose(-(ctl.xi @ design.k_xi.T), [[12.0, 12.0]], rtol=1e-12)


def test_one_saturated_side_holds_its_own_integrator(design):
    # From rest, one period of a right-side error that alone would ask the right side for
    # 20 V (and, through the coupling gain, the left for 20 k_xi[1,0] / k_xi[0,0] = 1.7 V):
    # the integrators are held where the right asks exactly +12 V and the left what it
    # asked, not wound up to 20 V.
    ctl = lowlevel.IntegralLqr(design, 0.01)
    assert ctl.design is design and ctl.xi.shape == (1, 2)  # one robot by default
    ki = design.k_xi
    c_r = 20.0 / (0.01 * ki[0, 0])  # the commanded speed whose one-period error asks 20 V
    ctl.step(np.zeros((1, 2)), np.array([[c_r, 0.0]]))
    ask = -(ctl.xi @ ki.T)[0]  # what the held integrators ask at v = 0
    assert ask[0] == pytest.approx(12.0, rel=1e-12)
    assert ask[1] == pytest.approx(20.0 * ki[1, 0] / ki[0, 0], rel=1e-12)
    assert abs(ask[1]) < 12.0


def test_rates_must_be_whole_multiples_of_the_timestep():
    assert lowlevel.check_period(0.01, 0.001, "low-level") == 10
    assert lowlevel.check_period(0.001, 0.001, "low-level") == 1  # one step a period
    # Rounding in the period is accepted up to 1e-9 of it, not beyond.
    assert lowlevel.check_period(0.01 * (1 + 1e-10), 0.001, "low-level") == 10
    with pytest.raises(ValueError, match="whole multiple"):
        lowlevel.check_period(0.01 * (1 + 1e-8), 0.001, "low-level")
    with pytest.raises(ValueError, match="whole multiple"):
        lowlevel.check_period(0.0105, 0.001, "low-level")
    with pytest.raises(ValueError, match="positive"):
        lowlevel.check_period(0.0, 0.001, "low-level")


@pytest.mark.parametrize("d", [0.0, 0.05])
def test_eq19_jacobians_match_finite_differences(d):
    rng = np.random.default_rng(0)
    ts = 0.02
    for _ in range(20):
        pose = rng.normal(size=3)
        u = rng.normal(size=2) * [0.2, 1.0]
        fx, fu = guidance_jacobians(pose[2], u[0], u[1], ts, d)
        h = 1e-6
        nfx = np.column_stack([(guidance_step(pose + h * e, u, ts, d)
                                - guidance_step(pose - h * e, u, ts, d)) / (2 * h)
                               for e in np.eye(3)])
        nfu = np.column_stack([(guidance_step(pose, u + h * e, ts, d)
                                - guidance_step(pose, u - h * e, ts, d)) / (2 * h)
                               for e in np.eye(2)])
        np.testing.assert_allclose(fx, nfx, atol=1e-9)
        np.testing.assert_allclose(fu, nfu, atol=1e-9)


def _schedule(name, method="tvlqr"):
    traj = BUILTIN[name]()
    ts = 0.02
    n = round(traj.duration / ts)
    ref, u_d = sample_schedule(traj, ts, n)
    cfg = highlevel.HighLevelConfig(method=method)
    return ref, u_d, highlevel.gain_schedule(ref.theta, u_d, ts, 0.0, cfg)


@pytest.mark.parametrize("method", highlevel.METHODS)
@pytest.mark.parametrize("name", ["square", "eight", "flower"])
def test_gains_are_finite_and_smooth_everywhere(name, method):
    _, _, k = _schedule(name, method)
    assert np.all(np.isfinite(k))
    # No jump in the command: for a 1 cm / 0.02 rad error the correction changes by less
    # than 5 mm/s and 0.05 rad/s from one step to the next, corners included.
    e = np.array([0.01, 0.01, 0.02])
    du = np.abs(np.diff(k @ e, axis=0))
    assert np.max(du[:, 0]) < 5e-3 and np.max(du[:, 1]) < 0.05, np.max(du, axis=0)


@pytest.mark.parametrize("name", ["square", "eight", "flower"])
def test_linear_error_model_contracts(name):
    ref, u_d, k = _schedule(name)
    fx, fu = highlevel.error_model(ref.theta, u_d, 0.02, 0.0)
    rng = np.random.default_rng(1)
    e0 = rng.normal(size=(64, 3)) * [0.1, 0.1, 0.17]
    e = e0.copy()
    n = len(u_d)
    for j in range(n):
        e = e @ (fx[j] - fu[j] @ k[j]).T
    assert np.all(np.linalg.norm(e, axis=1) < 1e-3 * np.linalg.norm(e0, axis=1))
    # Half way through the standstill-and-turn of the square too: no growth anywhere.
    e = e0.copy()
    for j in range(n // 2):
        e = e @ (fx[j] - fu[j] @ k[j]).T
    assert np.all(np.linalg.norm(e, axis=1) < np.linalg.norm(e0, axis=1))


def test_scalar_and_vector_paths_give_the_same_bits(design):
    """The low-level law on one robot's floats equals the vectorised law, bit for bit, through
    saturation and anti-windup; so do the other operations of the two backends."""
    from ddmr_mj.core.numbers import ScalarOps, VectorOps

    rng = np.random.default_rng(3)
    n = 8
    vec = lowlevel.IntegralLqr(design, 0.01, n)
    one = [lowlevel.IntegralLqr(design, 0.01, ops=ScalarOps) for _ in range(n)]
    saturated = 0
    for _ in range(400):
        v = rng.normal(0.1, 0.3, size=(n, 2))
        c = rng.normal(0.1, 0.6, size=(n, 2))
        u_r, u_l = vec.step_sides(v[:, 0], v[:, 1], c[:, 0], c[:, 1])
        for i, ctl in enumerate(one):
            assert ctl.step_sides(*v[i], *c[i]) == (u_r[i], u_l[i])
        saturated += int(np.sum(np.abs(u_r) == 12.0))
    assert saturated > 50  # the clip and the anti-windup were exercised
    a = rng.uniform(-30, 30, 10000)
    for name in ("floor", "wrap", "sin", "cos"):
        got = np.array([getattr(ScalarOps, name)(float(v)) for v in a])
        assert np.array_equal(got, getattr(VectorOps, name)(a)), name
    assert np.array_equal([ScalarOps.clip(float(v), 12.0) for v in a], VectorOps.clip(a, 12.0))
    b = rng.uniform(-1, 1, 10000)
    got = [ScalarOps.arctan2(float(y), float(x)) for y, x in zip(b, a, strict=True)]
    assert np.array_equal(got, VectorOps.arctan2(b, a))


@pytest.mark.parametrize("name", ["pos_error", "heading_error", "speed_correction",
                                  "rate_correction", "v_reg"])
@pytest.mark.parametrize("value", [0.0, -0.1])
def test_every_high_level_weight_must_be_positive(name, value):
    with pytest.raises(ValueError) as info:
        highlevel.HighLevelConfig(**{name: value})
    assert str(info.value) == f"{name} must be a positive finite number, got {value!r}"


def test_near_standstill_the_design_model_is_taken_at_plus_or_minus_v_reg():
    # The error model is uncontrollable at v = 0 (eq. 19's F_u loses its lateral column);
    # below v_reg the gains are designed at v_reg with the speed's own sign (reversing
    # stays reversing), and above it at the speed itself.
    v_reg, ts, d, theta, w = highlevel.HighLevelConfig().v_reg, 0.02, 0.01, 0.4, 0.2
    for v, at in ((0.3 * v_reg, v_reg), (-0.3 * v_reg, -v_reg), (0.0, v_reg),
                  (-2 * v_reg, -2 * v_reg), (2 * v_reg, 2 * v_reg)):
        got = highlevel._regularised(theta, v, w, ts, d, v_reg)
        want = guidance_jacobians(theta, at, w, ts, d)
        for g, e in zip(got, want, strict=True):
            np.testing.assert_array_equal(g, e)


def _random_reference(n, seed=3):
    rng = np.random.default_rng(seed)
    return rng.uniform(-3, 3, n), np.column_stack([rng.uniform(0.1, 0.3, n),
                                                    rng.uniform(-0.5, 0.5, n)])


def test_each_dare_gain_is_python_controls_dlqr():
    # The infinite-horizon gain of one step's error model, against python-control's
    # dlqr (its own DARE and gain): the frozen method's gain at every step, and the
    # terminal cost that starts the time-varying recursion.
    cfg, ts, d = highlevel.HighLevelConfig(method="frozen"), 0.02, 0.01
    theta, u_d = _random_reference(6)
    gains = highlevel.gain_schedule(theta, u_d, ts, d, cfg)
    for k in range(6):
        fx, fu = guidance_jacobians(theta[k], u_d[k, 0], u_d[k, 1], ts, d)
        k_ref, p_ref, _ = control.dlqr(fx, fu, cfg.q, cfg.r)
        np.testing.assert_allclose(gains[k], k_ref, rtol=1e-8, atol=1e-12)
        k_ours, p_ours = highlevel._dare_gain(fx, fu, cfg.q, cfg.r)
        np.testing.assert_allclose(k_ours, k_ref, rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(p_ours, p_ref, rtol=1e-8)
    tv = highlevel.gain_schedule(theta, u_d, ts, d, highlevel.HighLevelConfig())
    assert not np.allclose(tv, gains, rtol=1e-3)  # the recursion is another schedule


def test_the_recursion_starts_from_the_last_steps_own_infinite_horizon_cost():
    # K_{n-1} = (R + B'P B)^-1 B'P A with A, B the last step's model and P its DARE
    # solution (the speeds of a random reference differ at every step, so a neighbour's
    # would show).
    cfg, ts, d = highlevel.HighLevelConfig(), 0.02, 0.01
    theta, u_d = _random_reference(40)
    gains = highlevel.gain_schedule(theta, u_d, ts, d, cfg)
    a, b = guidance_jacobians(theta[-1], u_d[-1, 0], u_d[-1, 1], ts, d)
    _, p, _ = control.dlqr(a, b, cfg.q, cfg.r)
    want = np.linalg.solve(cfg.r + b.T @ p @ b, b.T @ p @ a)
    np.testing.assert_allclose(gains[-1], want, rtol=1e-8, atol=1e-12)


def test_a_reference_that_poisons_the_recursion_is_refused_by_name():
    theta, u_d = _random_reference(20)
    theta[7] = np.nan
    with pytest.raises(np.linalg.LinAlgError) as err:
        highlevel.gain_schedule(theta, u_d, 0.02, 0.01)
    assert str(err.value) == "the gain recursion met a singular matrix"


def test_the_command_is_the_feed_forward_plus_the_gain_times_the_wrapped_error():
    # (v, w) = u_d + K e, e = (x_r - x, y_r - y, wrap(th_r - th)), with a full random gain
    # (the eight's gains are small in some entries, so a sign there barely shows in a run).
    from ddmr_mj.core.numbers import ScalarOps, VectorOps
    rng = np.random.default_rng(5)
    gain = rng.normal(size=(2, 3))
    ref, u_d = (0.4, -0.2, 3.0), (0.2, 0.1)
    poses = np.array([[0.1, 0.3, -3.0], [0.5, -0.1, 2.5], [0.0, 0.0, 0.0]])
    errors = np.array(ref) - poses
    errors[:, 2] = (errors[:, 2] + np.pi) % (2 * np.pi) - np.pi  # 6.0 rad wraps to -0.28
    want = np.array(u_d) + errors @ gain.T
    batch = highlevel.command(VectorOps, ref, u_d, gain, tuple(poses.T))
    np.testing.assert_allclose(np.column_stack(batch), want, rtol=1e-12)
    for pose, w in zip(poses, want, strict=True):
        np.testing.assert_allclose(highlevel.command(ScalarOps, ref, u_d, gain, tuple(pose)),
                                   w, rtol=1e-12)


def test_the_recursions_terminal_weight_is_the_last_control_steps_frozen_dare():
    """Bug: the terminal weight linearised at the reference's last sample (n) with the
    last control step's feedforward (n - 1), a pair that is no step's error model. On a
    reference cut while the robot turns (the eight's first 5 s), the last gain is the
    one-step LQR gain of step n - 1 against the DARE solution of that step's own frozen
    pair, (F_x(n-1), F_u(n-1)) at theta_d(t_{n-1}), computed here from its definition."""
    from ddmr_mj.sim.config import RunConfig
    from ddmr_mj.sim.setup import prepare

    setup = prepare(BUILTIN["eight"](), RunConfig(duration=5.0))
    theta, u_d, ts, d = setup.ref.theta, setup.u_d, setup.ts, setup.params.d
    cfg = highlevel.HighLevelConfig()
    n = len(u_d)
    assert abs(theta[n] - theta[n - 1]) > 1e-3  # it turns at the cut
    assert abs(u_d[-1, 0]) > cfg.v_reg  # no regularisation at the cut
    fx, fu = guidance_jacobians(theta[n - 1], u_d[-1, 0], u_d[-1, 1], ts, d)
    p = scipy.linalg.solve_discrete_are(fx, fu, cfg.q, cfg.r)
    k_last = np.linalg.solve(cfg.r + fu.T @ p @ fu, fu.T @ p @ fx)
    gains = highlevel.gain_schedule(theta, u_d, ts, d, cfg)
    np.testing.assert_allclose(gains[-1], k_last, rtol=1e-9, atol=1e-12)


def test_the_step_experiments_poses_are_each_periods_start_and_the_end():
    """Survivor W12 (fourteenth set): the step experiment's recorded poses taken after
    each period's physics, so that its start pose is never recorded (and its last is
    recorded twice). ``qpos[k]`` is the state at the start of period k: the first the
    robot at rest at the origin, its wheels at zero; the last, ``qpos[n]``, the end."""
    from ddmr_mj.model.robot import RobotIndex, load_model
    from ddmr_mj.study.stepresponse import step_response

    st = step_response(duration=0.2)
    idx = RobotIndex.from_model(load_model())
    a = idx.root_qposadr
    assert st.qpos.shape[0] == len(st.t) + 1
    np.testing.assert_array_equal(st.qpos[0, a: a + 2], [0.0, 0.0])
    np.testing.assert_array_equal(st.qpos[0, idx.wheel_qposadr], 0.0)
    moved = np.abs(np.diff(st.qpos[:, idx.wheel_qposadr], axis=0)).min(axis=1)
    assert (moved[1:] > 0).all()  # each later period's start differs from the one before
    assert not np.array_equal(st.qpos[-1], st.qpos[-2])
