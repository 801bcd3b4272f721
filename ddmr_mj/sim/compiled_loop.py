"""The closed loop compiled with numba, for the default stages: the same steps as
:func:`ddmr_mj.sim.simulation.closed_loop`, in the same order, with the same bits.

In the Python loop the interpreter and NumPy's per-call overhead cost more than the physics
they drive (docs/speed.md).
Here each stage of a control step is compiled (:mod:`numba`) for the stages most runs use:
the EKF family with its accelerometer, or odometry (:mod:`ddmr_mj.estimation.compiled`),
the adaptive LQR's gain schedule and the integral LQR. One robot runs whole chunks of
control steps in one call, ``mj_step`` included (called from the compiled code through
MuJoCo's C library); a batch runs the same chunks robot by robot, each on an ``MjData`` of
its own with the state its ``mujoco.batch.Batch`` row holds, the robots shared out over
numba's threads (as many as the batch's), and hands the final states back to the batch.
Any other estimator or controller, a plugin, or a configuration this module does not cover
runs the Python loop (:func:`supports`).

**What it does not handle, it hands back.** The first time a step meets anything unusual
(a non-finite pose, estimate, command or voltage, a MuJoCo instability warning, an
innovation covariance whose inverse scipy would take by another path), the compiled
run stops and :func:`ddmr_mj.sim.simulation.closed_loop` runs the Python loop from the
start on a fresh plant: every robot's draws are fixed before the loop, so that gives
exactly what the Python loop alone gives, diverged robots and all.
"""

from __future__ import annotations

import collections

import numpy as np

from ddmr_mj.estimation.compiled import WORKSPACE
from ddmr_mj.sim.loop_kernels import (
    _LIB,
    A_Q,
    ANOMALY,
    COUNTS_SCALE,
    CTRL,
    DISTURBED,
    G_FIX,
    G_Q,
    HOLD,
    IMU_ERRORS,
    INV_RES,
    L_EFF,
    LIMIT,
    NFIELD,
    NFLAG,
    NHL,
    NPARAM,
    OK,
    PER_HL,
    PER_LL,
    PERIOD,
    QFRC,
    QPOS,
    QVEL,
    RECORD_QPOS,
    ROOT_Q,
    ROOT_V,
    SPEED_SCALE,
    T_LL,
    TRUE_SCALE,
    TS,
    UPDATE,
    WARN,
    WARN0,
    EkfWork,
    UkfWork,
    batch_chunk,
    single_chunk,
)
from ddmr_mj.sim.raw_data import FIELDS, RawDatas

__all__ = ["ANOMALY", "OK", "batch_chunk", "run", "single_chunk", "supports"]

Carry = collections.namedtuple("Carry", "counts last_ll last_hl prev_wheel wheel prev_true "
                                        "prev_vel prev_tilt xi cmd v_meas volts")
_TRACE = ("true_pose", "est_pose", "p_pose", "enc_disp", "nis", "innovation", "gated",
          "gyro", "accel_y", "command", "qpos", "v_true", "v_meas", "v_cmd", "voltage")


def supports(estimator, high, low, plant, plugin_estimator: bool) -> bool:
    """Whether :func:`run` runs this loop (else the Python loop does)."""
    from ddmr_mj.control.highlevel import AdaptiveLqr
    from ddmr_mj.control.lowlevel import IntegralLqr
    from ddmr_mj.estimation.filters import EKF, BatchEKF, OdometryEstimator
    from ddmr_mj.estimation.ukf import BatchUKF
    from ddmr_mj.sim.plant import BatchPlant, SinglePlant

    if plugin_estimator or type(high) is not AdaptiveLqr or type(low) is not IntegralLqr:
        return False
    if type(estimator) in (EKF, BatchEKF):
        if not (estimator.model.accel and estimator.update_enabled):
            return False
    elif type(estimator) not in (OdometryEstimator, BatchUKF):
        return False
    return _LIB is not None and type(plant) in (SinglePlant, BatchPlant)


def run(tr, plant, setup, config, streams, estimator, high, low, progress,
        progress_every: int) -> int | None:
    """Fill ``tr`` as the Python loop would and return the low-level steps done; None if a
    step met what this loop hands back (the module doc), and then ``tr`` and the plant are
    spent."""
    from ddmr_mj.core.exits import interrupt_word
    from ddmr_mj.core.kinematics import tilt_sines, yaw_from_quat
    from ddmr_mj.estimation import compiled_ukf
    from ddmr_mj.estimation.compiled import Kernel
    from ddmr_mj.estimation.filters import OdometryEstimator
    from ddmr_mj.estimation.ukf import BatchUKF
    from ddmr_mj.sensing.sensors import Encoders, counts_per_wheel_rev
    from ddmr_mj.sim.plant import UNSTABLE

    idx, n = plant.index, plant.nsim
    single = plant.ops.batched is False
    enc = Encoders(counts_per_wheel_rev(config.sensors, setup.params))
    r_enc = setup.calib.effective_wheel_radius
    params = np.zeros(NPARAM)
    params[TS], params[T_LL] = setup.ts, setup.t_ll
    params[L_EFF] = setup.calib.effective_half_track
    params[COUNTS_SCALE] = counts_scale = enc.resolution * r_enc
    params[SPEED_SCALE], params[TRUE_SCALE] = counts_scale / setup.t_ll, r_enc / setup.t_ll
    params[INV_RES] = enc.inv_resolution
    params[LIMIT], params[HOLD], params[PERIOD] = low.limit, low._hold, low.period
    sensors = config.sensors
    imu_errors = bool(sensors.imu_errors or streams.has_imu_errors)
    imu = np.zeros((n, 5))
    if imu_errors:
        for c, v in enumerate((1.0 + streams.gyro_scale, 1.0 + streams.accel_scale,
                               streams.accel_bias, *streams.gyro_misalignment.T)):
            imu[:, c] = v
        params[G_Q], params[A_Q] = sensors.gyro_quantum or 0.0, sensors.accel_quantum or 0.0
    g_fix = (np.ones(n) if streams.gyro_correction is None
             else np.asarray(streams.gyro_correction, dtype=float).reshape(n))
    flags = np.zeros(NFLAG, dtype=np.int64)
    flags[IMU_ERRORS], flags[G_FIX] = imu_errors, streams.gyro_correction is not None
    flags[DISTURBED], flags[RECORD_QPOS] = bool(np.any(streams.torque)), tr.qpos is not None
    flags[UPDATE] = type(estimator) is not OdometryEstimator
    flags[NHL], flags[PER_HL], flags[PER_LL] = setup.n_hl, setup.per_hl, setup.per_ll
    flags[ROOT_Q], flags[ROOT_V] = idx.root_qposadr, idx.root_dofadr
    flags[WARN0] = plant.warnings()
    ints = [np.asarray(a, dtype=np.int64) for a in (
        idx.right, idx.left, idx.encoder_qposadr, idx.actuator, idx.side_of_wheel,
        idx.wheel_dofadr, idx.wheel_qposadr)]
    ekf = Kernel(estimator.model, n)  # its constants, consider states and turn terms
    unscented = type(estimator) is BatchUKF
    constants = (compiled_ukf.constants(ekf.constants, estimator.wm, estimator.wc,
                                        estimator.scale) if unscented else ekf.constants)
    kl = np.array(low._kv + low._kx + low._ki, dtype=float)
    if single:
        data = plant.data
        qpos, qvel = data.qpos[None], data.qvel[None]
        ctrl, qfrc = data.ctrl[None], data.qfrc_applied[None]
        warn = data.warning.number[None]
    else:  # each robot on its own MjData; the stages see (n, ...) mirrors of its fields
        datas = RawDatas(plant.models, plant.qpos, plant.qvel)  # as each row holds
        qpos, qvel, ctrl, qfrc = (np.array([datas.field(i, f) for i in range(n)])
                                  for f in FIELDS)
        warn = np.array([datas.warnings(i) for i in range(n)], dtype=np.int64)
    unstable = np.array([int(w) for w in UNSTABLE], dtype=np.int64)
    a = idx.root_qposadr
    counts = np.floor(qpos[:, ints[2]] * enc.inv_resolution)
    carry = Carry(counts=counts, last_ll=counts.copy(), last_hl=counts.copy(),
                  prev_wheel=qpos[:, ints[6]].copy(), wheel=np.empty((n, len(ints[6]))),
                  prev_true=np.stack([qpos[:, a], qpos[:, a + 1],
                                      yaw_from_quat(qpos[:, a + 3:a + 7])], axis=1),
                  prev_vel=qvel[:, idx.root_dofadr:idx.root_dofadr + 2].copy(),
                  prev_tilt=np.stack(tilt_sines(*qpos[:, a + 3:a + 7].T), axis=1),
                  xi=np.zeros((n, 2)), cmd=np.zeros((n, 2)), v_meas=np.zeros((n, 2)),
                  volts=np.zeros((n, 2)))
    work = (UkfWork if unscented else EkfWork)(
        np.empty((n, 11)), np.empty((n, 11, 11)), np.zeros((n, 6)),
        np.empty((n, compiled_ukf.WORKSPACE if unscented else WORKSPACE)))
    arrays = tuple(np.zeros((n, 1, plant.model.nq)) if name == "qpos" and tr.qpos is None
                   else getattr(tr, name) for name in _TRACE)
    fixed = (params, flags, tuple(ints), constants, ekf.consider, ekf.turns, imu, g_fix,
             np.ascontiguousarray(streams.gyro_noise), np.ascontiguousarray(
                 streams.accel_noise), np.ascontiguousarray(setup.ref.pose),
             np.ascontiguousarray(setup.u_d), np.ascontiguousarray(high.gains), kl,
             np.ascontiguousarray(streams.torque, dtype=float), qpos, qvel, ctrl, qfrc,
             warn, unstable, carry, estimator.x, estimator.p, work, arrays)
    # Control steps a call: between calls a Ctrl-C is seen and progress reported; a
    # batch's threads wait for each other at the end of each call.
    every = progress_every if progress is not None else (50 if single else 250)
    if single:
        chunk = _single(plant.model._address, data._address, fixed)
    else:
        chunk = _batch(plant, datas, setup.per_hl, fixed)
    j, ll_k, n_hl = 0, 0, setup.n_hl
    try:
        while True:
            stop = min(j if j % every == 0 else (j // every + 1) * every, n_hl)
            status, done, ll_k = chunk(j, stop + 1, ll_k)
            if status != OK:
                return None
            tr.n_done = done
            if done == n_hl:
                break
            if progress is not None and done % progress_every == 0:
                progress(done, tr)
            j = done + 1
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM, between two chunks
        tr.stopped = f"{interrupt_word(exc)} at t = {tr.n_done * setup.ts:.3f} s"
        tr.interrupt = exc
    finally:
        if not single:  # the chunks are over: their MjData can go
            datas.close()
    if not single:  # the batch's rows hold the final states, as after the Python loop
        plant.qpos[:] = qpos
        plant.qvel[:] = qvel
    return ll_k


def _single(m_addr, d_addr, fixed):
    def chunk(j0, j1, ll_k):
        return single_chunk(j0, j1, ll_k, m_addr, d_addr, *fixed)
    return chunk


def _batch(plant, datas, per_hl, fixed):
    """A chunk of control steps of every robot, on ``min(robots, the batch's threads)`` of
    numba's threads; ANOMALY if any robot met one."""
    import numba

    n = len(datas.models)
    m_addr = np.array([m._address for m in plant.models], dtype=np.int64)
    d_addr = datas.addresses
    fields = np.zeros((n, NFIELD), dtype=np.int64)
    for c, column in zip((QPOS, QVEL, CTRL, QFRC, WARN), datas.pointers.T, strict=True):
        fields[:, c] = column
    status = np.zeros(n, dtype=np.int64)
    threads = min(n, plant.nthread or numba.config.NUMBA_NUM_THREADS)

    def chunk(j0, j1, ll_k):
        before = numba.get_num_threads()
        numba.set_num_threads(threads)
        size = numba.set_parallel_chunksize(1)  # each thread takes the next robot
        try:
            batch_chunk(j0, j1, ll_k, m_addr, d_addr, fields, status, *fixed)
        finally:
            numba.set_num_threads(before)
            numba.set_parallel_chunksize(size)
        n_hl = int(fixed[1][NHL])  # steps j0 .. j1 - 1 done, each but the last (n_hl)
        return int(status.max()), min(j1 - 1, n_hl), min(j1, n_hl) * per_hl  # per_hl ticks
    return chunk
