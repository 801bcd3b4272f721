"""The multi-rate closed loop around ``mj_step``; returns a :class:`~ddmr_mj.core.trace.Trace`.

Order at every high-level instant ``t_j = j Ts`` (sense, estimate, control, actuate, step):

1. sense: encoder counts (:meth:`ddmr_mj.sensing.sensors.Encoders.counts` of the ``jointpos``
   sensors) and the integrating IMU (:func:`ddmr_mj.sensing.sensors.integrating_imu`) over the
   last period, plus the pre-drawn noise;
2. estimate: the estimator turns the encoder increments over Ts and the IMU into a pose;
3. high-level control: ``(v, omega)`` from the estimate, and wheel-speed commands (eq. 23);
4. at each low-level instant inside ``[t_j, t_j+1)``: encoder side speeds over the low-level
   period, the low-level controller, the wheels' voltages and the disturbance torques;
5. ``mj_step`` for the low-level period.

The loop runs ``n`` robots at once on a plant (:mod:`ddmr_mj.sim.plant`): one ``MjData`` or a
``mujoco.batch.Batch``. Its arithmetic is written per component and runs on the plant's
backend ``ops`` (:mod:`ddmr_mj.core.numbers`), which it hands to the estimator and to both
controllers: (n,) arrays for a batch, so that the batch has no Python loop over robots, and
Python floats for one robot, where NumPy's per-call overhead would cost more than the
physics. Nothing here plots, prints or logs: :mod:`ddmr_mj.outputs.recording` reads the Trace
afterwards (or in chunks, through ``progress``).
"""

from __future__ import annotations

import dataclasses
import math
import operator
import os
from collections.abc import Callable, Sequence

import mujoco
import numpy as np

from ddmr_mj.control.controllers import HIGH_LEVEL, LOW_LEVEL
from ddmr_mj.control.trajectories import Trajectory
from ddmr_mj.core.divergence import check_shapes, guarded, not_finite
from ddmr_mj.core.exits import interrupt_word
from ddmr_mj.core.kinematics import tilt_sines, wheel_speeds
from ddmr_mj.core.trace import Trace
from ddmr_mj.estimation import ESTIMATORS, belief
from ddmr_mj.model.perturbation import PerturbationFactors, perturb, perturb_many
from ddmr_mj.model.robot import RobotIndex
from ddmr_mj.sensing.sensors import Encoders, counts_per_wheel_rev, integrating_imu, quantise
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.plant import BatchPlant, SinglePlant, initial_qpos, profiler_off
from ddmr_mj.sim.robots import RobotVariant, Streams, robot_configs
from ddmr_mj.sim.setup import Setup, prepare


def side_means(idx: RobotIndex) -> Callable:
    """``f(now, before, scale) -> (R, L)``: each side's mean of the per-wheel increments
    ``now - before``, times ``scale`` (values in wheel order: floats or (n,) arrays)."""
    if len(idx.right) == 2:
        (r0, r1), (l0, l1) = idx.right, idx.left
        return lambda now, before, scale: (
            0.5 * ((now[r0] - before[r0]) + (now[r1] - before[r1])) * scale,
            0.5 * ((now[l0] - before[l0]) + (now[l1] - before[l1])) * scale)
    (r0,), (l0,) = idx.right, idx.left
    return lambda now, before, scale: ((now[r0] - before[r0]) * scale,
                                       (now[l0] - before[l0]) * scale)


@profiler_off()
def closed_loop(setup: Setup, config: RunConfig, plant, streams: Streams,
                record_qpos: bool = True,
                progress: Callable[[int, Trace], None] | None = None,
                progress_every: int = 50, compiled: bool | None = None) -> Trace:
    """Run the loop on ``plant`` (n robots) and return the full-length Trace.

    With ``compiled`` (the default, unless the environment sets ``DDMR_MJ_COMPILED=0``) the
    stages :mod:`ddmr_mj.sim.compiled_loop` covers run compiled, with the same bits; False
    runs the Python loop whatever the stages.

    If the simulation diverges or is interrupted (KeyboardInterrupt) the loop stops and the
    returned Trace says so in ``stopped``; call ``trace.truncated()`` for the part done.
    ``progress(j, trace)`` is called every ``progress_every`` high-level steps with the
    trace filled up to sample ``j`` (for progress bars and live streaming).
    """
    model, ops, n = plant.model, plant.ops, plant.nsim
    idx = plant.index
    enc = Encoders(counts_per_wheel_rev(config.sensors, setup.params))
    r_enc = setup.calib.effective_wheel_radius  # encoder angle -> rim distance
    ts, t_ll = setup.ts, setup.t_ll
    n_hl, per_hl, per_ll = setup.n_hl, setup.per_hl, setup.per_ll
    l_eff = setup.calib.effective_half_track

    ref_pose = setup.ref.pose
    off = np.asarray(config.initial_offset, dtype=float)
    pose0 = np.tile(ref_pose[0] + off, (n, 1))
    plant.set_qpos(initial_qpos(plant.qpos0, idx, pose0))
    batched = ops.batched
    entry = ESTIMATORS[config.estimator]
    nav = setup.nav if entry.capabilities.get("gates") else dataclasses.replace(
        setup.nav, gates=(math.inf, math.inf))  # a filter without gates ignores them
    estimator = entry.build(batched)(nav, pose0, ops)
    high = HIGH_LEVEL[config.controller].build(batched)(setup, config, n, ops)
    low = LOW_LEVEL[config.low_level_controller].build(batched)(setup, config, n, ops)

    wheels = len(idx.wheels)
    tr = Trace.empty(n, n_hl, per_hl, ts, t_ll, ref_pose,
                     {"true_pose": (3,), "est_pose": (3,), "p_pose": (3, 3),
                      "enc_disp": (2,), "nis": (2,), "innovation": (2,), "gated": (2,),
                      "command": (2,), "v_meas": (2,), "v_cmd": (2,), "voltage": (wheels,),
                      "v_true": (2,)},
                     model.nq if record_qpos else None)
    put = ops.put
    has_nis = hasattr(estimator, "nis")  # the optional innovation check (Estimator doc)
    tr.nis[:] = 0.0 if has_nis else np.nan
    tr.nis[:, 0] = np.nan  # no update at the start
    has_innovation = hasattr(estimator, "innovation")
    tr.innovation[:] = np.nan
    has_gates = hasattr(estimator, "gated")
    gyro_noise = ops.over_time(streams.gyro_noise)  # per step: floats, or (n,) rows
    accel_noise = ops.over_time(streams.accel_noise)
    sensors = config.sensors
    # Each robot's constant IMU errors, if any robot has one (a batch's robots may differ).
    imu_errors = sensors.imu_errors or streams.has_imu_errors
    if imu_errors:  # each robot's constant IMU errors (floats, or (n,) rows)
        g_gain, a_gain, a_bias, m_roll, m_pitch = ops.inputs(
            1.0 + streams.gyro_scale, 1.0 + streams.accel_scale, streams.accel_bias,
            *streams.gyro_misalignment.T)
        g_q, a_q = sensors.gyro_quantum, sensors.accel_quantum
    # The spin calibration's correction of each robot's gyro readings (gyrocal), if made.
    g_fix = None if streams.gyro_correction is None else ops.inputs(streams.gyro_correction)[0]
    root_q = idx.root_qposadr + np.arange(7)  # x, y, z, quaternion w, x, y, z
    root_v = idx.root_dofadr + np.arange(2)  # vx, vy
    counts_scale = enc.resolution * r_enc  # metres of rim per count
    speed_scale = counts_scale / t_ll
    true_scale = r_enc / t_ll
    means = side_means(idx)
    to_wheels = operator.itemgetter(*idx.side_of_wheel)  # (u_R, u_L) -> each wheel's input
    disturbed = bool(np.any(streams.torque))  # else qfrc_applied stays at zero

    read_encoders = plant.reader("qpos", idx.encoder_qposadr)
    read_root = plant.reader("qpos", root_q)
    read_vel = plant.reader("qvel", root_v)
    read_wheels = plant.reader("qpos", idx.wheel_qposadr)

    def read_counts():
        return enc.counts_each(read_encoders(), ops)

    def pose_of(root):
        x, y, _, qw, qx, qy, qz = root
        return x, y, ops.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))

    def tilt_of(root):  # the sines of roll and pitch, to first order in the tilt
        return tilt_sines(*root[3:7])

    counts = read_counts()
    last_ll = last_hl = counts
    prev_wheel = read_wheels()
    p_pose = estimator.p_pose
    est = estimator.pose.copy()
    ll_k = 0
    root = read_root()
    prev_true = pose_of(root)
    prev_vel = read_vel()
    prev_tilt = tilt_of(root)
    warn0 = plant.warnings()
    unstable0 = plant.unstable()
    dead = np.zeros(n, dtype=bool)  # robots found diverged
    any_dead = False

    def clock():
        return tr.n_done * ts

    estimate = guarded(estimator, "step", "estimator", config.estimator, clock)
    steer = guarded(high, "command", "high-level controller", config.controller, clock)
    drive = guarded(low, "step_sides", "low-level controller", config.low_level_controller,
                     clock)
    plugin_estimator = estimate != estimator.step  # guarded: a plugin's, wrapped

    def diverge(j: int, what: str, *values) -> bool:
        """Mark the robots whose ``values`` are not finite as diverged at step ``j``
        (``what`` says which quantity); True if no robot is left."""
        nonlocal any_dead
        bad = not_finite(n, *values) & ~dead
        tr.diverged_at[bad] = j
        tr.diverged_why[bad] = what
        dead[:] |= bad
        any_dead = True
        if dead.all():
            tr.n_done = j
            tr.stopped = f"diverged at t = {j * ts:.3f} s ({what})"
            return True
        return False

    steps = range(n_hl + 1)  # the Python loop's, unless the compiled loop runs them
    if compiled is None:
        compiled = os.environ.get("DDMR_MJ_COMPILED", "1") != "0"
    if compiled:
        from ddmr_mj.sim import compiled_loop  # numba: imported by a run that uses it
    if compiled and compiled_loop.supports(estimator, high, low, plant, plugin_estimator):
        done = compiled_loop.run(tr, plant, setup, config, streams, estimator, high, low,
                                 progress, progress_every)
        if done is None:  # handed back: the Python loop, from the start on a fresh plant
            return closed_loop(setup, config, plant.fresh(), streams, record_qpos, progress,
                               progress_every, compiled=False)
        ll_k, steps = done, range(0)
    try:
        for j in steps:
            root = read_root()
            true = pose_of(root)
            counts = read_counts() if j else counts
            vel = read_vel()
            put(tr.true_pose, j, true)
            if any_dead or not ops.finite(*true) or plant.warnings() > warn0:
                nonfinite = ~np.isfinite(tr.true_pose[:, j]).all(axis=1)
                bad = nonfinite | (plant.unstable() > unstable0)
                tr.diverged_at[bad & ~dead] = j
                dead |= bad
                any_dead = bool(dead.any())
                if dead.all():
                    tr.n_done = j
                    why = ("non-finite state" if nonfinite.any() else
                           "MuJoCo found NaN or huge values in the state and reset it")
                    tr.stopped = f"simulation diverged at t = {j * ts:.3f} s ({why})"
                    break
            if j > 0:
                rate, lateral = integrating_imu(ops, ts, prev_true[2], true[2], prev_vel, vel)
                if imu_errors:  # scale, misalignment (roll/pitch rates leak in), bias, ADC
                    tilt = tilt_of(root)
                    gyro = (g_gain * rate + (m_roll * (tilt[0] - prev_tilt[0])
                                             + m_pitch * (tilt[1] - prev_tilt[1])) / ts
                            + gyro_noise[j])
                    acc_y = a_gain * lateral + a_bias + accel_noise[j]
                    prev_tilt = tilt
                    if g_q:
                        gyro = quantise(ops, gyro, g_q)
                    if a_q:
                        acc_y = quantise(ops, acc_y, a_q)
                else:
                    gyro = rate + gyro_noise[j]
                    acc_y = lateral + accel_noise[j]
                if g_fix is not None:
                    gyro = gyro * g_fix
                d_r, d_l = means(counts, last_hl, counts_scale)
                pose_in = tr.true_pose[:, j]
                if any_dead:  # a diverged robot of a batch is fed zeros: it disturbs nothing
                    gyro, acc_y, d_r, d_l = (np.where(dead, 0.0, a)
                                             for a in (gyro, acc_y, d_r, d_l))
                    pose_in = np.where(dead[:, None], 0.0, pose_in)
                est, p_pose = estimate(d_r, d_l, gyro, acc_y, pose_in)
                if plugin_estimator and j == 1:
                    check_shapes(config.estimator, estimator, n, est, p_pose)
                if not (np.isfinite(est).all() and np.isfinite(p_pose).all()) and diverge(
                        j, f"the estimator {config.estimator}'s pose or covariance is not "
                           "finite", est, p_pose):
                    break
                put(tr.enc_disp, j, (d_r, d_l))
                if has_nis:
                    put(tr.nis, j, estimator.nis)
                if has_innovation:
                    put(tr.innovation, j, estimator.innovation)
                if has_gates:
                    put(tr.gated, j, estimator.gated)
            else:
                gyro, acc_y = gyro_noise[0], accel_noise[0]
            prev_true, prev_vel = true, vel
            last_hl = counts
            tr.est_pose[:, j] = est
            tr.p_pose[:, j] = p_pose
            put(tr.gyro, j, gyro)
            put(tr.accel_y, j, acc_y)
            tr.n_done = j
            if j == n_hl:
                break
            v, w = steer(j, ops.unpack(est))
            if not ops.finite(v, w) and diverge(
                    j, f"the high-level controller {config.controller}'s command is not "
                       "finite", v, w):
                break
            put(tr.command, j, (v, w))
            c_r, c_l = wheel_speeds(v, w, l_eff)
            for _ in range(per_hl):
                if ll_k:
                    counts = read_counts()
                v_r, v_l = means(counts, last_ll, speed_scale)
                last_ll = counts
                u_r, u_l = drive(v_r, v_l, c_r, c_l)
                if not ops.finite(u_r, u_l) and diverge(
                        j, f"the low-level controller {config.low_level_controller}'s "
                           "voltage is not finite", u_r, u_l):
                    break
                if any_dead:
                    u_r, u_l = np.where(dead, 0.0, u_r), np.where(dead, 0.0, u_l)
                volts = to_wheels((u_r, u_l))
                plant.set_wheel_ctrl(volts)
                if disturbed:
                    plant.set_wheel_torque(streams.torque[:, ll_k])
                if tr.qpos is not None:
                    tr.qpos[:, ll_k] = plant.qpos
                plant.step(per_ll)
                wheel = read_wheels()
                put(tr.v_true, ll_k, means(wheel, prev_wheel, true_scale))
                prev_wheel = wheel
                put(tr.v_meas, ll_k, (v_r, v_l))
                put(tr.v_cmd, ll_k, (c_r, c_l))
                put(tr.voltage, ll_k, volts)
                ll_k += 1
            if tr.stopped is not None:  # every robot diverged in the low-level loop
                break
            if progress is not None and j % progress_every == 0:
                progress(j, tr)
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (exits.Terminated)
        tr.stopped = f"{interrupt_word(exc)} at t = {tr.n_done * ts:.3f} s"
        tr.interrupt = exc
    if tr.qpos is not None and tr.stopped is None:
        tr.qpos[:, ll_k] = plant.qpos
    tr.belief[:] = belief(tr.p_pose)
    return tr


@dataclasses.dataclass
class RunResult:
    trace: Trace  # single robot (leading axis 1), truncated to what was done
    setup: Setup
    config: RunConfig
    factors: PerturbationFactors
    model: mujoco.MjModel
    imu: dict = dataclasses.field(default_factory=dict)  # Streams.imu_errors: its IMU's


def run(traj: Trajectory, config: RunConfig = RunConfig(),
        progress: Callable[[int, Trace], None] | None = None,
        calib=None, setup: Setup | None = None, truncate: bool = True) -> RunResult:
    """One closed-loop run of one robot (perturbed as the config says).

    ``calib`` overrides the calibration file (the calibration itself uses this);
    ``setup`` is ``prepare(traj, config)`` when the caller has already made it. A run that
    stops early is cut to what was done, unless ``truncate`` is False (full length, the
    rest zeros, for stacking with other runs).
    """
    factors = config.robot_factors()
    robot = perturb(factors, config.model, config.physics_dt)
    setup = setup or prepare(traj, config, calib=calib)
    streams = Streams.draw(setup, config, [config.seed])
    trace = closed_loop(setup, config, SinglePlant(robot.model), streams, progress=progress)
    if trace.stopped is not None and truncate:
        trace = trace.truncated()
    return RunResult(trace, setup, config, factors, robot.model, streams.imu_errors(0))


@dataclasses.dataclass
class BatchResult:
    trace: Trace  # leading axis: robots, in the order of ``seeds``
    setup: Setup
    config: RunConfig
    seeds: list[int]
    factors: list[PerturbationFactors]


def run_batch(traj: Trajectory, config: RunConfig, seeds: Sequence[int], nthread: int = 0,
              record_qpos: bool = False,
              progress: Callable[[int, Trace], None] | None = None,
              variants: Sequence[RobotVariant] | None = None) -> BatchResult:
    """Run ``len(seeds)`` robots of ``config`` together, on one ``mujoco.batch.Batch``.

    Robot ``i`` uses the perturbation and noise streams of seed ``seeds[i]``, exactly as
    ``run(traj, replace(config, seed=seeds[i]))`` does, and gives the same bits. With
    ``variants`` (one :class:`~ddmr_mj.sim.robots.RobotVariant` per seed) robot ``i`` is
    instead the single run of ``variants[i].config(config, seeds[i])``.
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("run_batch needs at least one seed")
    singles = robot_configs(config, seeds, None if variants is None else list(variants))
    for registry, name in ((ESTIMATORS, config.estimator), (HIGH_LEVEL, config.controller),
                           (LOW_LEVEL, config.low_level_controller)):
        registry[name].build(batched=True)  # ValueError if it cannot run batched
    setup = prepare(traj, config, robots=len(seeds), record_qpos=record_qpos)
    if variants is not None and setup.nav.accel_turn:  # each robot's own level, as alone
        turn = [setup.calib.accel_turn_at(c.disturbance_config.std_nm if c.disturbed else 0.0)
                for c in singles]
        setup = dataclasses.replace(setup, nav=dataclasses.replace(setup.nav,
                                                                   accel_turn=np.array(turn)))
    factors = [c.robot_factors() for c in singles]
    models = [r.model for r in perturb_many(factors, config.model, config.physics_dt)]
    streams = Streams.draw(setup, config, seeds, singles)
    plant = BatchPlant(models, nthread=nthread)
    trace = closed_loop(setup, config, plant, streams, record_qpos=record_qpos,
                        progress=progress)
    if trace.stopped is not None:
        trace = trace.truncated()
    return BatchResult(trace, setup, config, seeds, factors)
