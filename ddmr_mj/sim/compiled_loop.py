"""The closed loop compiled with numba, for the default stages: the same steps as
:func:`ddmr_mj.sim.simulation.closed_loop`, in the same order, with the same bits.

The Python loop costs about 160 µs a control step around 80 µs of physics (docs/speed.md,
"The loop's profile"), nearly all of it the interpreter and NumPy's per-call overhead.
Here each stage of a control step is compiled (:mod:`numba`) for the stages most runs use:
the EKF family with its accelerometer, or odometry (:mod:`ddmr_mj.estimation.compiled`),
the adaptive LQR's gain schedule and the integral LQR. One robot runs whole chunks of
control steps in one call, ``mj_step`` included (called from the compiled code through
MuJoCo's C library); a batch runs each stage on every robot between its
``mujoco.batch.Batch`` steps. Any other estimator or controller, a plugin, or a
configuration this module does not cover runs the Python loop (:func:`supports`).

**What it does not handle, it hands back.** The first time a step meets anything unusual
(a non-finite pose, estimate, command or voltage, a MuJoCo instability warning, an
innovation covariance whose inverse scipy would take by another path), the compiled
run stops and :func:`ddmr_mj.sim.simulation.closed_loop` runs the Python loop from the
start on a fresh plant: every robot's draws are fixed before the loop, so that gives
exactly what the Python loop alone gives, diverged robots and all.
"""

from __future__ import annotations

import collections
import ctypes
import glob
import math
import os

import llvmlite.binding
import mujoco
import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

from ddmr_mj.estimation.compiled import DONE, ekf_step

OK, ANOMALY = 0, 1

# The float parameters, by index (``params``).
(TS, T_LL, L_EFF, COUNTS_SCALE, SPEED_SCALE, TRUE_SCALE, INV_RES, G_Q, A_Q, LIMIT, HOLD,
 PERIOD, NPARAM) = range(13)
# The int flags (``flags``).
(IMU_ERRORS, G_FIX, DISTURBED, RECORD_QPOS, UPDATE, NHL, PER_HL, PER_LL, ROOT_Q, ROOT_V,
 WARN0, NFLAG) = range(12)


def _libmujoco() -> str | None:
    found = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
    return found[0] if found else None


_LIB = _libmujoco()
if _LIB is not None:  # mj_step by its symbol, so that the compiled code can be cached
    ctypes.CDLL(_LIB, mode=ctypes.RTLD_GLOBAL)
    llvmlite.binding.load_library_permanently(_LIB)
_mj_step = types.ExternalFunction("mj_step", types.void(types.voidptr, types.voidptr))


@intrinsic
def _pointer(typingctx, address):
    """An integer address as a ``void *``."""
    sig = types.voidptr(types.intp)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.IntType(8).as_pointer())
    return sig, codegen


@numba.njit(cache=True)
def _wrap(a):
    return math.pi - (math.pi - a) % (2.0 * math.pi)


@numba.njit(cache=True)
def _means(now, before, right, left, scale):
    """simulation.side_means: each side's mean increment times ``scale``."""
    if right.shape[0] == 2:
        r0, r1, l0, l1 = right[0], right[1], left[0], left[1]
        return (0.5 * ((now[r0] - before[r0]) + (now[r1] - before[r1])) * scale,
                0.5 * ((now[l0] - before[l0]) + (now[l1] - before[l1])) * scale)
    r0, l0 = right[0], left[0]
    return (now[r0] - before[r0]) * scale, (now[l0] - before[l0]) * scale


@numba.njit(cache=True)
def _counts(sens, enc_adr, inv_res, out):
    for w in range(enc_adr.shape[0]):
        out[w] = float(math.floor(sens[enc_adr[w]] * inv_res))


@numba.njit(cache=True)
def _clip(a, limit):
    return min(max(a, -limit), limit)


@numba.njit(cache=True)
def high_level(i, j, params, flags, idx, k_ekf, consider, turns, imu, g_fix, gyro_noise,
               accel_noise, refs, u_d, gains, qpos, qvel, sens, warn, unstable, carry, x, p,
               work, tr_true, tr_est, tr_p, tr_enc, tr_nis, tr_innov, tr_gated, tr_gyro,
               tr_accel, tr_command):
    """Robot ``i``'s sensing, estimate and high-level command at step ``j`` (the Python
    loop's body before its low-level loop). Returns OK or ANOMALY."""
    right, left, enc_adr = idx[0], idx[1], idx[2]
    ts = params[TS]
    a = flags[ROOT_Q]
    rx, ry = qpos[i, a], qpos[i, a + 1]
    qw, qx, qy, qz = qpos[i, a + 3], qpos[i, a + 4], qpos[i, a + 5], qpos[i, a + 6]
    th = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    counts, last_hl, prev_true = carry.counts[i], carry.last_hl[i], carry.prev_true[i]
    if j:
        _counts(sens[i], enc_adr, params[INV_RES], counts)
    vx, vy = qvel[i, flags[ROOT_V]], qvel[i, flags[ROOT_V] + 1]
    tr_true[i, j, 0], tr_true[i, j, 1], tr_true[i, j, 2] = rx, ry, th
    total = 0
    for w in range(unstable.shape[0]):
        total += warn[i, unstable[w]]
    if not (math.isfinite(rx) and math.isfinite(ry) and math.isfinite(th)) or (
            total > flags[WARN0]):
        return ANOMALY
    if j > 0:
        dth = _wrap(th - prev_true[2])
        mid = prev_true[2] + 0.5 * dth
        pv = carry.prev_vel[i]
        rate = dth / ts
        lateral = (-math.sin(mid) * (vx - pv[0]) + math.cos(mid) * (vy - pv[1])) / ts
        if flags[IMU_ERRORS]:
            t0, t1 = 2.0 * (qw * qx + qy * qz), 2.0 * (qw * qy - qz * qx)
            pt = carry.prev_tilt[i]
            gyro = (imu[i, 0] * rate + (imu[i, 3] * (t0 - pt[0]) + imu[i, 4] * (t1 - pt[1]))
                    / ts + gyro_noise[i, j])
            acc_y = imu[i, 1] * lateral + imu[i, 2] + accel_noise[i, j]
            pt[0], pt[1] = t0, t1
            if params[G_Q]:
                gyro = float(math.floor(gyro / params[G_Q] + 0.5)) * params[G_Q]
            if params[A_Q]:
                acc_y = float(math.floor(acc_y / params[A_Q] + 0.5)) * params[A_Q]
        else:
            gyro = rate + gyro_noise[i, j]
            acc_y = lateral + accel_noise[i, j]
        if flags[G_FIX]:
            gyro = gyro * g_fix[i]
        d_r, d_l = _means(counts, last_hl, right, left, params[COUNTS_SCALE])
        x_out, p_out, info = work.x[i], work.p[i], work.info[i]
        update = flags[UPDATE] != 0
        if ekf_step(k_ekf, consider, turns[i], x[i], p[i], d_r, d_l, gyro, acc_y, update,
                    x_out, p_out, info) != DONE:
            return ANOMALY
        for m in range(11):
            if not math.isfinite(x_out[m]):
                return ANOMALY
            for n in range(11):
                if not math.isfinite(p_out[m, n]):
                    return ANOMALY
        x[i, :] = x_out
        p[i, :, :] = p_out
        tr_enc[i, j, 0], tr_enc[i, j, 1] = d_r, d_l
        if update:
            tr_nis[i, j, 0], tr_nis[i, j, 1] = info[0], info[1]
            tr_innov[i, j, 0], tr_innov[i, j, 1] = info[2], info[3]
            tr_gated[i, j, 0], tr_gated[i, j, 1] = info[4] > 0, info[5] > 0
    else:
        gyro, acc_y = gyro_noise[i, 0], accel_noise[i, 0]
    prev_true[0], prev_true[1], prev_true[2] = rx, ry, th
    carry.prev_vel[i, 0], carry.prev_vel[i, 1] = vx, vy
    last_hl[:] = counts
    for m in range(3):
        tr_est[i, j, m] = x[i, m]
        for n in range(3):
            tr_p[i, j, m, n] = p[i, m, n]
    tr_gyro[i, j] = gyro
    tr_accel[i, j] = acc_y
    if j == flags[NHL]:
        return OK
    (rx_d, ry_d, rth), (vd, wd) = (refs[j, 0], refs[j, 1], refs[j, 2]), (u_d[j, 0], u_d[j, 1])
    e0, e1, e2 = rx_d - x[i, 0], ry_d - x[i, 1], _wrap(rth - x[i, 2])
    k0, k1 = gains[j, 0], gains[j, 1]
    v = vd + (e0 * k0[0] + e1 * k0[1] + e2 * k0[2])
    w = wd + (e0 * k1[0] + e1 * k1[1] + e2 * k1[2])
    if not (math.isfinite(v) and math.isfinite(w)):
        return ANOMALY
    tr_command[i, j, 0], tr_command[i, j, 1] = v, w
    carry.cmd[i, 0] = v + params[L_EFF] * w
    carry.cmd[i, 1] = v - params[L_EFF] * w
    return OK


@numba.njit(cache=True)
def low_level(i, ll_k, params, flags, idx, kl, torque, qpos, sens, ctrl, qfrc, carry,
              tr_qpos):
    """Robot ``i``'s low-level step ``ll_k`` up to the physics: encoder speeds, the
    integral LQR, the wheels' voltages and torques. Returns OK or ANOMALY."""
    right, left, enc_adr, act, side, dof = idx[0], idx[1], idx[2], idx[3], idx[4], idx[5]
    counts, last_ll = carry.counts[i], carry.last_ll[i]
    if ll_k:
        _counts(sens[i], enc_adr, params[INV_RES], counts)
    v_r, v_l = _means(counts, last_ll, right, left, params[SPEED_SCALE])
    last_ll[:] = counts
    c_r, c_l = carry.cmd[i, 0], carry.cmd[i, 1]
    # IntegralLqr.step_sides
    lim, hold = params[LIMIT], params[HOLD]
    fb_r = v_r * kl[0] + v_l * kl[1]
    fb_l = v_r * kl[2] + v_l * kl[3]
    xr, xl = carry.xi[i, 0], carry.xi[i, 1]
    u_r = _clip(-fb_r - (xr * kl[4] + xl * kl[5]), lim)
    u_l = _clip(-fb_l - (xr * kl[6] + xl * kl[7]), lim)
    xr = xr + params[PERIOD] * (v_r - c_r)
    xl = xl + params[PERIOD] * (v_l - c_l)
    n_r = -fb_r - (xr * kl[4] + xl * kl[5])
    n_l = -fb_l - (xr * kl[6] + xl * kl[7])
    if (abs(n_r) > hold) | (abs(n_l) > hold):
        h_r = _clip(n_r, lim) + fb_r
        h_l = _clip(n_l, lim) + fb_l
        xr = -(h_r * kl[8] + h_l * kl[9])
        xl = -(h_r * kl[10] + h_l * kl[11])
    carry.xi[i, 0], carry.xi[i, 1] = xr, xl
    if not (math.isfinite(u_r) and math.isfinite(u_l)):
        return ANOMALY
    for w in range(act.shape[0]):
        ctrl[i, act[w]] = u_r if side[w] == 0 else u_l
    if flags[DISTURBED]:
        for w in range(dof.shape[0]):
            qfrc[i, dof[w]] = torque[i, ll_k, w]
    if flags[RECORD_QPOS]:
        tr_qpos[i, ll_k, :] = qpos[i]
    carry.v_meas[i, 0], carry.v_meas[i, 1] = v_r, v_l
    carry.volts[i, 0], carry.volts[i, 1] = u_r, u_l
    return OK


@numba.njit(cache=True)
def after_physics(i, ll_k, params, idx, qpos, carry, tr_v_true, tr_v_meas, tr_v_cmd,
                  tr_voltage):
    """Robot ``i``'s records of low-level step ``ll_k`` after the physics."""
    right, left, side, wq = idx[0], idx[1], idx[4], idx[6]
    prev = carry.prev_wheel[i]
    wheel = np.empty(wq.shape[0])
    for w in range(wq.shape[0]):
        wheel[w] = qpos[i, wq[w]]
    tr_v_true[i, ll_k, 0], tr_v_true[i, ll_k, 1] = _means(wheel, prev, right, left,
                                                         params[TRUE_SCALE])
    prev[:] = wheel
    tr_v_meas[i, ll_k, 0], tr_v_meas[i, ll_k, 1] = carry.v_meas[i, 0], carry.v_meas[i, 1]
    tr_v_cmd[i, ll_k, 0], tr_v_cmd[i, ll_k, 1] = carry.cmd[i, 0], carry.cmd[i, 1]
    for w in range(side.shape[0]):
        tr_voltage[i, ll_k, w] = carry.volts[i, side[w]]


@numba.njit(cache=True)
def single_chunk(j0, j1, ll_k, m_addr, d_addr, params, flags, idx, k_ekf, consider, turns,
                 imu, g_fix, gyro_noise, accel_noise, refs, u_d, gains, kl, torque, qpos,
                 qvel, sens, ctrl, qfrc, warn, unstable, carry, x, p, work, tr):
    """Control steps ``j0 .. j1 - 1`` of one robot, ``mj_step`` included: ``(status, the
    last step done, ll_k)``."""
    model, data = _pointer(m_addr), _pointer(d_addr)
    for j in range(j0, j1):
        if high_level(0, j, params, flags, idx, k_ekf, consider, turns, imu, g_fix,
                      gyro_noise, accel_noise, refs, u_d, gains, qpos, qvel, sens, warn,
                      unstable, carry, x, p, work, tr[0], tr[1], tr[2], tr[3], tr[4], tr[5],
                      tr[6], tr[7], tr[8], tr[9]) != OK:
            return ANOMALY, j, ll_k
        if j == flags[NHL]:
            return OK, j, ll_k
        for _ in range(flags[PER_HL]):
            if low_level(0, ll_k, params, flags, idx, kl, torque, qpos, sens, ctrl, qfrc,
                         carry, tr[10]) != OK:
                return ANOMALY, j, ll_k
            for _ in range(flags[PER_LL]):
                _mj_step(model, data)
            after_physics(0, ll_k, params, idx, qpos, carry, tr[11], tr[12], tr[13], tr[14])
            ll_k += 1
    return OK, j1 - 1, ll_k


Carry = collections.namedtuple("Carry", "counts last_ll last_hl prev_wheel prev_true "
                                        "prev_vel prev_tilt xi cmd v_meas volts")
Work = collections.namedtuple("Work", "x p info")
_TRACE = ("true_pose", "est_pose", "p_pose", "enc_disp", "nis", "innovation", "gated",
          "gyro", "accel_y", "command", "qpos", "v_true", "v_meas", "v_cmd", "voltage")


def supports(estimator, high, low, plant, plugin_estimator: bool) -> bool:
    """Whether :func:`run` runs this loop (else the Python loop does)."""
    from ddmr_mj.control.highlevel import AdaptiveLqr
    from ddmr_mj.control.lowlevel import IntegralLqr
    from ddmr_mj.estimation.filters import EKF, BatchEKF, OdometryEstimator
    from ddmr_mj.sim.plant import SinglePlant

    if plugin_estimator or type(high) is not AdaptiveLqr or type(low) is not IntegralLqr:
        return False
    if type(estimator) in (EKF, BatchEKF):
        if not (estimator.model.accel and estimator.update_enabled):
            return False
    elif type(estimator) is not OdometryEstimator:
        return False
    return type(plant) is SinglePlant and _LIB is not None


def run(tr, plant, setup, config, streams, estimator, high, low, progress,
        progress_every: int) -> int | None:
    """Fill ``tr`` as the Python loop would and return the low-level steps done; None if a
    step met what this loop hands back (the module doc), and then ``tr`` and the plant are
    spent."""
    from ddmr_mj.core.exits import interrupt_word
    from ddmr_mj.estimation.compiled import constants
    from ddmr_mj.estimation.filters import OdometryEstimator
    from ddmr_mj.sensing.sensors import Encoders, counts_per_wheel_rev
    from ddmr_mj.sim.plant import UNSTABLE

    idx, n, data = plant.index, plant.nsim, plant.data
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
        idx.right, idx.left, idx.encoder_adr, idx.actuator, idx.side_of_wheel,
        idx.wheel_dofadr, idx.wheel_qposadr)]
    model = estimator.model
    consider = np.zeros(11, dtype=np.bool_)
    consider[list(model.consider)] = True
    turns = np.broadcast_to(np.asarray(model.accel_turn, dtype=float), (n,)).copy()
    kl = np.array(low._kv + low._kx + low._ki, dtype=float)
    qpos, qvel = data.qpos[None], data.qvel[None]
    sens, ctrl, qfrc = data.sensordata[None], data.ctrl[None], data.qfrc_applied[None]
    warn = data.warning.number[None]
    unstable = np.array([int(w) for w in UNSTABLE], dtype=np.int64)
    a = idx.root_qposadr
    qw, qx, qy, qz = (qpos[:, a + c] for c in range(3, 7))
    counts = np.floor(sens[:, ints[2]] * enc.inv_resolution)
    carry = Carry(counts=counts, last_ll=counts.copy(), last_hl=counts.copy(),
                  prev_wheel=qpos[:, ints[6]].copy(),
                  prev_true=np.stack([qpos[:, a], qpos[:, a + 1], np.arctan2(
                      2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))], axis=1),
                  prev_vel=qvel[:, idx.root_dofadr:idx.root_dofadr + 2].copy(),
                  prev_tilt=np.stack([2.0 * (qw * qx + qy * qz), 2.0 * (qw * qy - qz * qx)],
                                     axis=1),
                  xi=np.zeros((n, 2)), cmd=np.zeros((n, 2)), v_meas=np.zeros((n, 2)),
                  volts=np.zeros((n, 2)))
    work = Work(np.empty((n, 11)), np.empty((n, 11, 11)), np.zeros((n, 6)))
    arrays = tuple(np.zeros((n, 1, plant.model.nq)) if name == "qpos" and tr.qpos is None
                   else getattr(tr, name) for name in _TRACE)
    fixed = (params, flags, tuple(ints), constants(model), consider, turns, imu, g_fix,
             np.ascontiguousarray(streams.gyro_noise), np.ascontiguousarray(
                 streams.accel_noise), np.ascontiguousarray(setup.ref.pose),
             np.ascontiguousarray(setup.u_d), np.ascontiguousarray(high.gains), kl,
             np.ascontiguousarray(streams.torque, dtype=float), qpos, qvel, sens, ctrl, qfrc,
             warn, unstable, carry, estimator.x, estimator.p, work, arrays)
    every = progress_every if progress is not None else 50
    m_addr, d_addr = plant.model._address, data._address
    j, ll_k, n_hl = 0, 0, setup.n_hl
    try:
        while True:
            stop = min(j if j % every == 0 else (j // every + 1) * every, n_hl)
            status, done, ll_k = single_chunk(j, stop + 1, ll_k, m_addr, d_addr, *fixed)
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
    return ll_k
