"""The compiled loop and EKF step: the Python loop's bits, and the Python loop where they
hand back (ddmr_mj.sim.compiled_loop, ddmr_mj.estimation.compiled)."""

import dataclasses

import numba
import numpy as np
import pytest
import scipy.linalg

from ddmr_mj.control.trajectories import eight, square
from ddmr_mj.core import blas, exits
from ddmr_mj.estimation.gates import GateConfig
from ddmr_mj.model.perturbation import perturb
from ddmr_mj.sensing.sensors import SensorConfig
from ddmr_mj.sim import compiled_loop
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.plant import SinglePlant
from ddmr_mj.sim.robots import Streams
from ddmr_mj.sim.setup import prepare
from ddmr_mj.sim.simulation import closed_loop, run

_FIELDS = ("true_pose", "est_pose", "p_pose", "enc_disp", "nis", "innovation", "gated",
           "command", "v_meas", "v_cmd", "voltage", "v_true", "gyro", "accel_y", "qpos",
           "belief")


def _both(cfg, traj=None, spy=None):
    """The trace of ``cfg``'s run by the compiled loop and by the Python loop."""
    traj = traj or eight()
    setup = prepare(traj, cfg)
    robot = perturb(cfg.robot_factors(), cfg.model, cfg.physics_dt)
    out = []
    for flag in (True, False):
        streams = Streams.draw(setup, cfg, [cfg.seed])
        out.append(closed_loop(setup, cfg, SinglePlant(robot.model), streams,
                               compiled=flag))
    return out


@pytest.fixture
def taken(monkeypatch):
    """What each ``compiled_loop.run`` returned, in order (None: handed back)."""
    out, real = [], compiled_loop.run
    monkeypatch.setattr(compiled_loop, "run", lambda *a: out.append(real(*a)) or out[-1])
    return out


def _same_bits(a, b):
    assert a.n_done == b.n_done and a.stopped == b.stopped
    for name in _FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert x.tobytes() == y.tobytes(), name


@pytest.mark.parametrize("cfg", [
    RunConfig(estimator="ekf", perturb=True, seed=0, duration=4.0),  # the first command's
    RunConfig(estimator="odometry", perturb=True, seed=1, duration=4.0),
    RunConfig(estimator="ekf", seed=2, duration=3.0, sensors=SensorConfig.ideal()),
    RunConfig(estimator="ekf", perturb=True, seed=3, duration=4.0,
              gates=GateConfig(gyro_nis=2.0, accel_nis=2.0)),
    RunConfig(estimator="ekf-without-asymmetry", perturb=True, seed=4, duration=3.0),
    RunConfig(estimator="ekf-scale-state", perturb=True, seed=5, duration=3.0,
              low_level_period=0.005, high_level_period=0.03),
    RunConfig(estimator="ekf", perturb=True, seed=6, duration=3.0, gyro_calibration=True),
    RunConfig(estimator="ekf", perturb=True, seed=7, duration=3.0, model="ddmr_caster"),
    RunConfig(estimator="ekf-yaw-lag", perturb=True, seed=8, duration=4.0),
], ids=["ekf", "odometry", "ideal-imu", "gated", "ablation", "periods", "gyro-calibrated",
        "two-wheel", "yaw-lag"])
def test_the_compiled_loop_gives_the_python_loops_bits(cfg, taken):
    fast, slow = _both(cfg)
    assert len(taken) == 1 and taken[0] is not None  # the compiled loop ran it, whole
    _same_bits(fast, slow)
    if cfg.estimator != "odometry":
        assert np.isfinite(fast.nis[0, 1:]).all() and fast.gated.any() == (
            cfg.gates.gyro_nis == 2.0)


def test_the_compiled_loop_follows_a_turn_in_place_and_a_stop():
    # UMBmark's square: a 4 m leg, a stop, a turn in place (at rest the encoders'
    # increments are zero and the innovation covariance diagonal: scipy's diagonal path).
    cfg = RunConfig(estimator="ekf", seed=8, duration=16.0)
    fast, slow = _both(cfg, square())
    _same_bits(fast, slow)
    turn = np.abs(np.angle(np.exp(1j * np.diff(fast.true_pose[0, :, 2]))))
    assert turn.max() > 0.01 and (fast.enc_disp[0, 1:] == 0.0).all(axis=1).any()


def test_a_step_it_does_not_handle_hands_the_run_to_the_python_loop(monkeypatch, taken):
    # A NaN in the physics after the second chunk: the compiled loop hands back, and the
    # Python loop runs the robot from the start on a fresh plant (here the NaN is gone,
    # so it runs to the end), giving exactly its own bits.
    chunk, calls = compiled_loop.single_chunk, []

    def poisoned(*args):
        out = chunk(*args)
        calls.append(out)
        if len(calls) == 2:
            args[20][0, 0] = np.nan  # qpos
        return out

    monkeypatch.setattr(compiled_loop, "single_chunk", poisoned)
    cfg = RunConfig(estimator="ekf", perturb=True, seed=0, duration=3.0)
    fast, slow = _both(cfg)
    assert taken == [None] and calls[2][0] == compiled_loop.ANOMALY and calls[2][1] == 51
    _same_bits(fast, slow)


@pytest.mark.parametrize("kind", ["BADQPOS", "BADQVEL", "BADQACC"])
def test_each_of_mujocos_instability_warnings_hands_the_run_to_the_python_loop(monkeypatch,
                                                                              taken, kind):
    """Survivor X15 (fifteenth set): the compiled step counting the last of MuJoCo's
    instability warnings alone (``total = `` for ``total += ``), so that a bad qpos or qvel
    that MuJoCo reset went on unseen. One warning of each kind after the second chunk (its
    count in the MjData the compiled loop reads): the next chunk meets it and hands back,
    and the Python loop, on a fresh plant that never warned, gives its own bits."""
    import mujoco

    chunk, calls = compiled_loop.single_chunk, []

    def warned(*args):
        out = chunk(*args)
        calls.append(out)
        if len(calls) == 2:
            args[24][0, int(getattr(mujoco.mjtWarning, f"mjWARN_{kind}"))] += 1  # warn
        return out

    monkeypatch.setattr(compiled_loop, "single_chunk", warned)
    fast, slow = _both(RunConfig(estimator="ekf", perturb=True, seed=0, duration=2.0))
    assert taken == [None] and calls[2][0] == compiled_loop.ANOMALY
    _same_bits(fast, slow)


def test_other_stages_run_the_python_loop(monkeypatch):
    calls = []
    monkeypatch.setattr(compiled_loop, "run", lambda *a: calls.append(a))
    for name in ("ukf-scale-state", "truth", "ekf-paper", "ekf-without-accelerometer"):
        cfg = RunConfig(estimator=name, duration=0.2)
        fast, slow = _both(cfg)
        _same_bits(fast, slow)
    monkeypatch.setenv("DDMR_MJ_COMPILED", "0")
    run(eight(), RunConfig(duration=0.2))
    assert calls == []


def test_an_ekf_without_its_updates_runs_the_python_loop_and_is_odometry(taken):
    """Survivor Y03 (sixteenth set): the compiled loop taking an EKF whose updates are off
    (it updates every EKF it runs). Built as a user's plugin would build it, the EKF with
    ``update=False`` is not the compiled loop's to run, and it gives odometry's estimate
    exactly (the module doc of ddmr_mj.estimation.filters)."""
    from ddmr_mj.estimation import ESTIMATORS
    from ddmr_mj.estimation.filters import EKF, BatchEKF

    ESTIMATORS.register("ekf-no-update", lambda nav, pose0, ops: EKF(nav, pose0, ops,
                                                                    update=False),
                        batched=lambda nav, pose0, ops: BatchEKF(nav, pose0, ops,
                                                                 update=False))
    try:
        cfg = RunConfig(estimator="ekf-no-update", perturb=True, seed=1, duration=2.0)
        fast, slow = _both(cfg)
        assert taken == []  # the compiled loop was not asked to run it
        odo, _ = _both(dataclasses.replace(cfg, estimator="odometry"))
    finally:
        ESTIMATORS.unregister("ekf-no-update")
    _same_bits(fast, slow)
    assert fast.est_pose.tobytes() == odo.est_pose.tobytes()


_SHAPES = [((11, 11), (11, 11)), ((11, 5), (5, 11)), ((11, 11), (11, 2)), ((2, 11), (11, 2)),
           ((11, 2), (2, 2)), ((11, 2), (2, 11))]


@pytest.mark.parametrize("sa,sb", _SHAPES)
def test_each_product_is_numpys_bit_for_bit(sa, sb):
    # The EKF's products, with NumPy's BLAS (OpenBLAS's Haswell kernels here): a failure
    # on another machine says its BLAS sums in another order (the compiled filter then
    # differs from the NumPy one in the last bits).
    rng = np.random.default_rng(0)
    out = np.empty((sa[0], sb[1]))
    for _ in range(300):
        a, b = rng.standard_normal(sa), rng.standard_normal(sb)
        blas.gemm(a, b, out)
        assert out.tobytes() == np.dot(a, b).tobytes()
        bt = np.ascontiguousarray(b.T)
        blas.gemm(a, bt.T, out)  # a transposed operand, as F P F' passes F'
        assert out.tobytes() == np.dot(a, bt.T).tobytes()


@pytest.mark.parametrize("inner", [11, 5, 2])
def test_each_vector_product_is_numpys_bit_for_bit(inner):
    # gemm11, the filter's 11-column products in vector registers, against NumPy (and so
    # against gemm): C-contiguous operands take the vector code, others gemm's; zeros of
    # either sign, infinities and NaNs (a diverging filter's) included.
    @numba.njit
    def product(a, b, out):
        blas.gemm11(a, b, out)

    rng = np.random.default_rng(inner)
    out = np.empty((11, 11))
    for trial in range(300):
        a, b = rng.standard_normal((11, inner)), rng.standard_normal((inner, 11))
        a[rng.random(a.shape) < 0.2] = 0.0
        b[rng.random(b.shape) < 0.1] = -0.0
        if trial % 25 == 0:
            a[trial % 11, 0], b[0, trial % 11] = np.inf, np.nan
        with np.errstate(invalid="ignore"):
            want = np.dot(a, b)
        product(a, b, out)
        assert out.tobytes() == want.tobytes(), trial
        bt = np.ascontiguousarray(b.T)
        product(a, bt.T, out)
        assert out.tobytes() == want.tobytes(), trial


@pytest.fixture(scope="module")
def stream():
    """Sensor streams of a perturbed, disturbed closed-loop eight, and its filter model."""
    cfg = RunConfig(estimator="ekf", perturb=True, seed=2, duration=20.0)
    setup = prepare(eight(), cfg)
    tr = closed_loop(setup, cfg, SinglePlant(perturb(cfg.robot_factors()).model),
                     Streams.draw(setup, cfg, [2]))
    return setup.nav, tr.true_pose[0, 0], tr.enc_disp[0, 1:], tr.gyro[0, 1:], tr.accel_y[0, 1:]


@pytest.mark.parametrize("lagged", [False, True], ids=["ekf", "ekf-yaw-lag"])
def test_the_compiled_step_is_the_numpy_step_on_a_stream(stream, lagged):
    # The EKF's compiled step against its NumPy step, both fed one stream, with the gates
    # and a consider state (and the yaw lag); the NumPy path is the filter's own fallback,
    # and filterpy's EKF is the reference both are checked against (test_estimation.py).
    from ddmr_mj.estimation.filters import EKF

    nav, pose0, enc, gyros, accs = stream
    nav = nav.with_yaw_lag() if lagged else nav
    assert nav.lagged == lagged
    model = dataclasses.replace(nav.considered(7), gates=(3.0, 3.0), accel_turn=0.05)
    a, b = EKF(model, pose0[None]), EKF(model, pose0[None])
    gated = 0
    for (dr, dl), gyro, acc in zip(enc, gyros, accs, strict=True):
        a.step(dr, dl, gyro, acc, None)
        b._step_numpy(float(dr), float(dl), float(gyro), float(acc))
        assert a.x.tobytes() == b.x.tobytes() and a.p.tobytes() == b.p.tobytes()
        assert (a.nis, a.innovation, a.gated) == (b.nis, b.innovation, b.gated)
        gated += any(a.gated)
    assert len(enc) == 1000 and 10 < gated < 900


def _batch_models(cfg, seeds):
    """Each seed's perturbed robot of ``cfg``, as a batch runs them."""
    return [perturb(dataclasses.replace(cfg, seed=s).robot_factors(), cfg.model).model
            for s in seeds]


def _batch_both(cfg, seeds, nthread=1, streams_of=None, **loop):
    """The compiled and the Python loop's batch of ``seeds`` on ``nthread`` threads, each
    on the streams ``streams_of(streams)`` gives (None: as drawn), ``loop``: closed_loop's
    other arguments (each a function of nothing, made anew for each loop)."""
    from ddmr_mj.sim.plant import BatchPlant

    setup = prepare(eight(), cfg, robots=len(seeds))
    models = _batch_models(cfg, seeds)
    out = []
    for flag in (True, False):
        streams = Streams.draw(setup, cfg, seeds)
        streams = streams if streams_of is None else streams_of(streams)
        out.append(closed_loop(setup, cfg, BatchPlant(models, nthread=nthread), streams,
                               record_qpos=False, compiled=flag,
                               **{k: v() for k, v in loop.items()}))
    return out


def test_a_compiled_batch_gives_the_python_loops_bits_and_each_robot_its_own(taken):
    cfg = RunConfig(estimator="ekf", perturb=True, duration=3.0)
    fast, slow = _batch_both(cfg, [0, 1, 2])
    assert len(taken) == 1 and taken[0] is not None
    for name in _FIELDS:
        if name != "qpos":
            assert getattr(fast, name).tobytes() == getattr(slow, name).tobytes(), name
    alone = _both(RunConfig(**{**cfg.__dict__, "seed": 1}))[0]
    assert fast.est_pose[1].tobytes() == alone.est_pose[0].tobytes()


def _reports():
    """A progress callback, and the steps it was called at."""
    steps = []
    return steps, lambda j, tr: steps.append((j, tr.true_pose[:, j].tobytes()))


@pytest.mark.parametrize("seeds", [[0, 1, 2], [3, 4]], ids=["3-robots", "2-robots"])
def test_a_batch_on_two_threads_has_the_bits_and_the_progress_of_the_python_loop(seeds,
                                                                                   taken):
    # Chunks of 10 control steps (the progress interval), each robot's on whichever of two
    # threads is free (with 3 robots one thread runs two of a chunk's robots, and which
    # changes from chunk to chunk): the Python loop's bits, and its progress reports: the
    # same steps, each with that step's sample written.
    cfg = RunConfig(estimator="ekf", perturb=True, duration=3.0)
    fast_steps, fast_cb = _reports()
    slow_steps, slow_cb = _reports()
    callbacks = iter((fast_cb, slow_cb))
    fast, slow = _batch_both(cfg, seeds, nthread=2, progress=lambda: next(callbacks),
                             progress_every=lambda: 10)
    assert len(taken) == 1 and taken[0] is not None
    for name in _FIELDS:
        if name != "qpos":
            assert getattr(fast, name).tobytes() == getattr(slow, name).tobytes(), name
    assert [j for j, _ in fast_steps] == [j for j, _ in slow_steps] == list(range(0, 150, 10))
    assert fast_steps == slow_steps


@pytest.mark.parametrize("exc,word", [(KeyboardInterrupt, "interrupted"),
                                      (exits.Terminated, "terminated")])
def test_an_interrupted_batch_stops_every_robot_after_the_same_step(exc, word):
    # Ctrl-C or SIGTERM (here raised in the progress report of step 40) during a batch on
    # two threads: every robot stops after step 40, the trace says so, what was done is
    # the whole run's, and the batch's rows hold each robot's state after that step.
    from ddmr_mj.sim.plant import BatchPlant

    cfg = RunConfig(estimator="ekf", perturb=True, duration=3.0)
    seeds = [0, 1, 2]
    setup = prepare(eight(), cfg, robots=len(seeds))
    models = _batch_models(cfg, seeds)

    def stop(j, tr):
        if j == 40:
            raise exc()
    plants = [BatchPlant(models, nthread=2) for _ in range(2)]
    cut, whole = (closed_loop(setup, cfg, plant, Streams.draw(setup, cfg, seeds),
                              record_qpos=False, progress=progress, progress_every=10)
                  for plant, progress in zip(plants, (stop, None), strict=True))
    assert type(cut.interrupt) is exc and cut.stopped == f"{word} at t = 0.800 s"
    part, n = cut.truncated(), cut.n_done
    assert n == 40
    for name, length in (("true_pose", n + 1), ("est_pose", n + 1), ("p_pose", n + 1),
                         ("nis", n + 1), ("command", n), ("voltage", 2 * n)):
        x = getattr(part, name)
        assert x.shape[1] == length and x.tobytes() == getattr(
            whole, name)[:, :length].tobytes(), name
    assert whole.stopped is None and whole.n_done == setup.n_hl
    # step 40's physics done: each row is at sample 41's pose
    np.testing.assert_array_equal(plants[0].qpos[:, :2], whole.true_pose[:, n + 1, :2])


def test_a_compiled_batch_leaves_each_robots_final_state_in_its_batch():
    """Survivor Y04 (sixteenth set): a compiled batch handing back its robots' final
    positions but not their velocities (each robot runs on an MjData of its own; the
    batch's rows are what a caller reads after the loop). After a whole run the compiled
    loop's batch holds, bit for bit, the state the Python loop's batch holds, positions
    and velocities, and the robots are still moving."""
    from ddmr_mj.sim.plant import BatchPlant

    cfg = RunConfig(estimator="ekf", perturb=True, duration=1.0)
    seeds = [0, 1, 2]
    setup = prepare(eight(), cfg, robots=len(seeds))
    models = _batch_models(cfg, seeds)
    plants = [BatchPlant(models, nthread=1) for _ in range(2)]
    for plant, flag in zip(plants, (True, False), strict=True):
        closed_loop(setup, cfg, plant, Streams.draw(setup, cfg, seeds), record_qpos=False,
                    compiled=flag)
    for field in ("qpos", "qvel"):
        assert getattr(plants[0], field).tobytes() == getattr(plants[1], field).tobytes()
    assert np.all(np.abs(plants[1].qvel[:, 0]) > 1e-3)  # each robot still driving


def test_a_batch_robot_that_diverges_hands_the_batch_to_the_python_loop(nan_into_robot,
                                                                         monkeypatch, taken):
    # Robot 1's state NaN after 0.6 s in the Python loop's batch, and after the compiled
    # batch's first chunk in its (the compiled batch steps each robot's own MjData): the
    # compiled batch hands back, and the Python loop (on a fresh batch, where the same thing
    # happens) marks it and runs the others whole.
    calls, chunk = [], compiled_loop.batch_chunk

    def poisoned(*args):
        chunk(*args)
        calls.append(int(args[6].max()))  # status
        if len(calls) == 1:
            args[22][1, 0] = np.nan  # robot 1's qpos
    monkeypatch.setattr(compiled_loop, "batch_chunk", poisoned)
    nan_into_robot(1, 60)
    cfg = RunConfig(estimator="ekf", perturb=True, duration=2.0)
    fast, slow = _batch_both(cfg, [0, 1, 2])
    assert taken == [None] and calls == [compiled_loop.OK, compiled_loop.ANOMALY]
    assert fast.diverged_at.tolist() == slow.diverged_at.tolist() == [-1, 30, -1]
    for name in ("true_pose", "est_pose", "voltage", "nis"):
        assert getattr(fast, name).tobytes() == getattr(slow, name).tobytes(), name


def test_the_2x2_solve_is_lapacks_bit_for_bit():
    rng = np.random.default_rng(3)
    out = np.empty((2, 3))
    a = rng.standard_normal((3000, 2, 2)) * 10.0 ** rng.uniform(-4, 4, (3000, 1, 1))
    a[::7, 1, 0] = a[::7, 0, 0]  # a tie of the pivots keeps the first row
    a[::11, 1, 0] = -a[::11, 0, 0]
    for m in a:
        b = rng.standard_normal((2, 3))
        blas.solve2(m, b, out)
        assert out.tobytes() == np.linalg.solve(m, b).tobytes()


def test_the_compiled_2x2_inverse_is_scipys_bit_for_bit():
    """The compiled EKF's innovation covariance inverse (``inv2_into``) is
    ``scipy.linalg.inv``'s bits on every path: a general matrix (LU, either pivot row and
    a tie), a triangular or diagonal one, and a symmetric positive definite one (Cholesky);
    a symmetric one that is not positive definite is handed back (False)."""
    from ddmr_mj.estimation.compiled import inv2_into

    rng = np.random.default_rng(11)
    n = 3000
    general = rng.standard_normal((n, 2, 2)) * 10.0 ** rng.uniform(-4, 4, (n, 1, 1))
    general[::7, 1, 0] = general[::7, 0, 0]  # |c| == |a|: the first row kept
    general[::11, 1, 0] = -general[::11, 0, 0]
    upper, lower = general.copy(), general.copy()
    upper[:, 1, 0], lower[:, 0, 1] = 0.0, 0.0
    diagonal = upper.copy()
    diagonal[:, 0, 1] = 0.0
    a = rng.standard_normal((n, 2, 2))
    spd = (a @ a.transpose(0, 2, 1) + 1e-3 * np.eye(2)) * 10.0 ** rng.uniform(-8, 2, (n, 1, 1))
    out = np.empty((2, 2))
    for kind in (general, upper, lower, diagonal, spd):
        for m in kind:
            assert inv2_into(m[0, 0], m[0, 1], m[1, 0], m[1, 1], out)
            assert out.tobytes() == scipy.linalg.inv(m).tobytes(), m
    assert not inv2_into(1.0, 2.0, 2.0, 1.0, out)  # symmetric, eigenvalues 3 and -1


@pytest.mark.parametrize("path", ["eight", "flower", "square"])
def test_the_compiled_gain_recursion_is_numpys_bit_for_bit(path):
    # The NumPy recursion gain_schedule ran before it was compiled, as the reference.
    from ddmr_mj.control import highlevel
    from ddmr_mj.control.trajectories import BUILTIN

    cfg = RunConfig(duration=40.0)
    setup = prepare(BUILTIN[path](), cfg)
    conf, ts, d = cfg.highlevel, setup.ts, setup.params.d
    got = highlevel.gain_schedule(setup.ref.theta, setup.u_d, ts, d, conf)
    q, r, n = conf.q, conf.r, len(setup.u_d)
    fx, fu = highlevel.error_model(setup.ref.theta, setup.u_d, ts, d)
    _, p = highlevel._dare_gain(*highlevel._regularised(
        setup.ref.theta[n - 1], setup.u_d[-1, 0], setup.u_d[-1, 1], ts, d, conf.v_reg), q, r)
    want = np.empty((n, 2, 3))
    for k in range(n - 1, -1, -1):
        a, b = fx[k], fu[k]
        pb = np.dot(p, b)
        kk = np.linalg.solve(r + np.dot(b.T, pb), np.dot(pb.T, a))
        p = q + np.dot(np.dot(a.T, p), a - np.dot(b, kk))
        p = 0.5 * (p + p.T)
        want[k] = kk
    assert n == 2000 and got.tobytes() == want.tobytes()


def test_the_compiled_ukf_step_is_the_numpy_step_to_1e_12_of_each_std(stream):
    # BatchUKF's step against the compiled one, each step from the NumPy filter's prior
    # (so each step's own difference, not their sum): the state and the covariance to
    # 1e-12 of the posterior's std (measured: 4.5e-13; the sigma points' Cholesky factor is
    # the textbook recursion, scipy's LAPACK differs in the last bits), the gate's verdicts
    # equal, the NIS and innovations to 1e-9. With the gates, a consider state and the
    # accelerometer's turn term, and without them.
    from ddmr_mj.estimation import compiled, compiled_ukf
    from ddmr_mj.estimation.ukf import BatchUKF

    nav, pose0, enc, gyros, accs = stream
    for model in (nav, dataclasses.replace(nav.considered(7), gates=(3.0, 3.0),
                                           accel_turn=0.05)):
        ref, ker = BatchUKF(model, pose0[None]), compiled.Kernel(model, 1)
        k = compiled_ukf.constants(ker.constants, ref.wm, ref.wc, ref.scale)
        x, p = np.empty(11), np.empty((11, 11))
        info, ws = np.zeros(6), np.empty(compiled_ukf.WORKSPACE)
        gated = 0
        for (dr, dl), gyro, acc in zip(enc, gyros, accs, strict=True):
            x0, p0 = ref.x[0].copy(), ref.p[0].copy()
            ref.step(np.array([dr]), np.array([dl]), np.array([gyro]), np.array([acc]), None)
            assert compiled_ukf.ukf_step(k, ker.consider, ker.turns[0], x0, p0, float(dr),
                                         float(dl), float(gyro), float(acc), x, p, info,
                                         ws) == compiled.DONE
            sd = np.sqrt(np.diag(ref.p[0]))
            assert np.all(np.abs(x - ref.x[0]) <= 1e-12 * sd)
            assert np.all(np.abs(p - ref.p[0]) <= 1e-12 * np.outer(sd, sd))
            np.testing.assert_allclose(info[:4], [*ref.nis[0], *ref.innovation[0]],
                                       rtol=1e-9, atol=1e-12)
            assert (info[4] > 0, info[5] > 0) == tuple(ref.gated[0])
            gated += bool(ref.gated[0].any())
        assert (gated > 10) == np.isfinite(model.gates).all()


def test_the_compiled_ukf_cholesky_is_scipys_factor():
    # Upper triangular, U'U = A to 1e-15 of A's largest entry (measured 3.2e-16), and
    # scipy's U to 1e-11 of each column's largest entry (measured 1.7e-12 on these
    # matrices, whose eigenvalues spread over eight decades).
    from ddmr_mj.estimation.compiled_ukf import cholesky_upper

    rng = np.random.default_rng(1)
    u = np.empty((11, 11))
    for _ in range(200):
        b = rng.standard_normal((11, 11)) * 10.0 ** rng.uniform(-4, 0, 11)
        a = b @ b.T + np.diag(10.0 ** rng.uniform(-8, -2, 11))
        assert cholesky_upper(a, u)
        ref = scipy.linalg.cholesky(a)
        assert np.array_equal(np.triu(u), u)
        assert np.abs(u.T @ u - a).max() <= 1e-15 * np.abs(a).max()
        assert np.all(np.abs(u - ref) <= 1e-11 * np.abs(ref).max(axis=0))
    a[3, 3] = -1.0  # not positive definite: scipy raises, this says so
    assert not cholesky_upper(a, u)


def test_a_compiled_ukf_batch_robot_is_its_single_run_and_near_the_python_loop(taken):
    # Robot i of a compiled UKF batch is its compiled single run, bit for bit; the compiled
    # loop is the Python loop's to within the tolerance the step's differences make (over
    # 3 s of a perturbed eight, measured 1e-8 m on the true pose: the encoders' counts and
    # the contacts amplify a 1e-13 difference of the estimate).
    cfg = RunConfig(estimator="ukf", perturb=True, duration=3.0)
    fast, slow = _batch_both(cfg, [0, 1, 2])
    alone = _both(RunConfig(**{**cfg.__dict__, "seed": 1}))
    assert len(taken) == 2 and None not in taken  # the batch and the single run, compiled
    for name in _FIELDS:
        if name != "qpos":
            assert getattr(fast, name)[1].tobytes() == getattr(alone[0], name)[0].tobytes(), \
                name
    np.testing.assert_allclose(fast.est_pose, slow.est_pose, rtol=0, atol=1e-7)
    np.testing.assert_allclose(fast.true_pose, slow.true_pose, rtol=0, atol=1e-7)
    np.testing.assert_allclose(fast.p_pose, slow.p_pose, rtol=1e-6, atol=0)


@pytest.mark.parametrize("poison", [False, True], ids=["whole", "handed-back"])
def test_a_batch_frees_each_robots_mjdata_when_its_chunks_are_over(poison, monkeypatch):
    # The compiled batch makes one mjData a robot through MuJoCo's C library (about 15 MB
    # of arena each, virtual): each is freed once when the run ends, whole or handed back
    # to the Python loop (robot 1's torque NaN from t = 0.6 s), so a study's batches do
    # not accumulate them.
    from ddmr_mj.sim import raw_data

    lib, freed = raw_data._lib(), []
    real = lib.mj_deleteData
    monkeypatch.setattr(lib, "mj_deleteData", lambda d: freed.append(d) or real(d))

    def poisoned(streams):
        torque = np.array(streams.torque, dtype=float)
        torque[1, 60:] = np.nan
        return dataclasses.replace(streams, torque=torque)
    made = []
    monkeypatch.setattr(raw_data.RawDatas, "__init__", lambda self, *a, real_init=(
        raw_data.RawDatas.__init__): real_init(self, *a) or made.extend(self.addresses))
    cfg = RunConfig(estimator="ekf", perturb=True, duration=1.0)
    _batch_both(cfg, [0, 1, 2], streams_of=poisoned if poison else None)
    assert len(made) == 3 and sorted(freed) == sorted(made)


def test_a_raw_mjdatas_warning_counts_are_mujocos_own():
    """Survivor X34 (fifteenth set): a batch robot's warning counts read from the warning
    array's ``lastinfo`` words, not its ``number`` words (so a reset MuJoCo reported went
    unseen, or a warning that never came was seen). A raw MjData and a wrapped one, stepped
    once from the same huge velocity: MuJoCo warns of a bad qvel in both, and the raw one's
    counts are the wrapped one's, every kind."""
    import ctypes

    import mujoco

    from ddmr_mj.model.robot import load_model
    from ddmr_mj.sim import raw_data

    model = load_model()
    wrapped = mujoco.MjData(model)
    mujoco.mj_forward(model, wrapped)
    datas = raw_data.RawDatas([model], wrapped.qpos[None].copy(), wrapped.qvel[None].copy())
    try:
        lib = raw_data._lib()
        lib.mj_step.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
        wrapped.qvel[3] = datas.field(0, "qvel")[3] = 1e30
        mujoco.mj_step(model, wrapped)
        lib.mj_step(model._address, int(datas.addresses[0]))
        bad = int(mujoco.mjtWarning.mjWARN_BADQVEL)
        assert wrapped.warning.number[bad] == 1 != wrapped.warning.lastinfo[bad]
        np.testing.assert_array_equal(datas.warnings(0), wrapped.warning.number)
    finally:
        datas.close()


def test_an_edited_compiled_module_drops_every_cached_function(tmp_path):
    """numba keys a cached function on its own file only: a cached caller of an edited
    callee in another file would run the old callee. jitcache drops the package's whole
    cache when any compiled module's source changes, and keeps it otherwise."""
    from ddmr_mj.core import jitcache

    mods = ("a/one.py", "b/two.py")
    for m in mods:
        (tmp_path / m).parent.mkdir()
        (tmp_path / m).write_text("x = 1\n")

    def cache_files():
        files = [tmp_path / d / "__pycache__" / f"{n}.f-1.py311.{e}"
                 for d, n in (("a", "one"), ("b", "two")) for e in ("nbi", "nbc")]
        for f in files:
            f.parent.mkdir(exist_ok=True)
            f.write_bytes(b"cached")
        return files

    def refresh():
        jitcache._done.discard(tmp_path)  # a new process
        return jitcache.refresh(tmp_path, mods)

    files = cache_files()
    assert refresh() and not any(f.exists() for f in files)  # no stamp: dropped
    files = cache_files()
    assert not refresh() and all(f.exists() for f in files)  # the same sources: kept
    (tmp_path / "b/two.py").write_text("x = 2\n")  # the callee's file edited
    assert refresh() and not any(f.exists() for f in files)
    files = cache_files()
    assert not refresh() and all(f.exists() for f in files)


def test_the_cache_guard_hashes_every_module_that_compiles_with_a_cache():
    from ddmr_mj.core import jitcache

    cached = {p.relative_to(jitcache.ROOT).as_posix()
              for p in jitcache.ROOT.rglob("*.py") if "cache=True" in p.read_text()}
    assert cached == set(jitcache.MODULES)
