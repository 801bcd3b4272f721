"""The compiled stages of :mod:`ddmr_mj.sim.compiled_loop` (numba): one robot's high-level
step, low-level step and the records after the physics, a chunk of a single run with
``mj_step`` called through MuJoCo's C library, and each stage over a batch's robots. Each
writes what the Python loop of :func:`ddmr_mj.sim.simulation.closed_loop` writes, in its
order; the module doc of :mod:`~ddmr_mj.sim.compiled_loop` says what is covered."""

from __future__ import annotations

import collections
import ctypes
import math

import llvmlite.binding
import numba
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic, overload

from ddmr_mj.core.blas import doubles as _doubles
from ddmr_mj.estimation.compiled import DONE, ekf_step, wrap
from ddmr_mj.estimation.compiled_ukf import ukf_step
from ddmr_mj.sim.plant import libmujoco

OK, ANOMALY = 0, 1

# The float parameters, by index (``params``).
(TS, T_LL, L_EFF, COUNTS_SCALE, SPEED_SCALE, TRUE_SCALE, INV_RES, G_Q, A_Q, LIMIT, HOLD,
 PERIOD, NPARAM) = range(13)
# The int flags (``flags``).
(IMU_ERRORS, G_FIX, DISTURBED, RECORD_QPOS, UPDATE, NHL, PER_HL, PER_LL, ROOT_Q, ROOT_V,
 WARN0, NFLAG) = range(12)

#: A loop's filter work space (its posterior, its info, its scratch), whose type tells which
#: filter it runs (:func:`filter_step`), so that each compiled loop holds its own filter's
#: step only (the UKF's doubled the first run's compile time as a branch of every loop).
EkfWork = collections.namedtuple("EkfWork", "x p info ws")
UkfWork = collections.namedtuple("UkfWork", "x p info ws")


def filter_step(kind, k, consider, turn, x, p, dr, dl, gyro, accel_y, update, x_out, p_out,
                info, ws):
    """The EKF's or the UKF's step (``ekf_step``, ``ukf_step``) by the type of ``kind``, a
    loop's work space (:data:`EkfWork`, :data:`UkfWork`); compiled code only."""
    raise NotImplementedError("filter_step runs in compiled code")


@overload(filter_step)
def _filter_step(kind, k, consider, turn, x, p, dr, dl, gyro, accel_y, update, x_out, p_out,
                 info, ws):
    if isinstance(kind, types.NamedTuple) and kind.instance_class is UkfWork:
        def unscented(kind, k, consider, turn, x, p, dr, dl, gyro, accel_y, update, x_out,
                      p_out, info, ws):
            return ukf_step(k, consider, turn, x, p, dr, dl, gyro, accel_y, x_out, p_out,
                            info, ws)
        return unscented

    def extended(kind, k, consider, turn, x, p, dr, dl, gyro, accel_y, update, x_out, p_out,
                 info, ws):
        return ekf_step(k, consider, turn, x, p, dr, dl, gyro, accel_y, update, x_out,
                        p_out, info, ws)
    return extended


_LIB = libmujoco()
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


@intrinsic
def _ints(typingctx, address):
    """An integer address as an ``int *``."""
    sig = types.CPointer(types.int32)(types.intp)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.IntType(32).as_pointer())
    return sig, codegen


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
def _counts(qpos, enc_adr, inv_res, out):
    for w in range(enc_adr.shape[0]):
        out[w] = float(math.floor(qpos[enc_adr[w]] * inv_res))


@numba.njit(cache=True)
def _clip(a, limit):
    return min(max(a, -limit), limit)


@numba.njit(cache=True)
def high_level(i, j, params, flags, idx, k_ekf, consider, turns, imu, g_fix, gyro_noise,
               accel_noise, refs, u_d, gains, qpos, qvel, warn, unstable, carry, x, p,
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
        _counts(qpos[i], enc_adr, params[INV_RES], counts)
    vx, vy = qvel[i, flags[ROOT_V]], qvel[i, flags[ROOT_V] + 1]
    tr_true[i, j, 0], tr_true[i, j, 1], tr_true[i, j, 2] = rx, ry, th
    total = 0
    for w in range(unstable.shape[0]):
        total += warn[i, unstable[w]]
    if not (math.isfinite(rx) and math.isfinite(ry) and math.isfinite(th)) or (
            total > flags[WARN0]):
        return ANOMALY
    if j > 0:
        dth = wrap(th - prev_true[2])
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
        x_out, p_out, info = work.x[i], work.p[i], work.info[i]  # each robot's own
        update = flags[UPDATE] != 0
        if filter_step(work, k_ekf, consider, turns[i], x[i], p[i], d_r, d_l, gyro,
                       acc_y, update, x_out, p_out, info, work.ws[i]) != DONE:
            return ANOMALY
        # Every entry, not the pose alone as the Python loop checks: a NaN elsewhere makes
        # scipy's inverse raise there, so that is the Python loop's to meet.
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
    e0, e1, e2 = rx_d - x[i, 0], ry_d - x[i, 1], wrap(rth - x[i, 2])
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
def low_level(i, ll_k, params, flags, idx, kl, torque, qpos, ctrl, qfrc, carry,
              tr_qpos):
    """Robot ``i``'s low-level step ``ll_k`` up to the physics: encoder speeds, the
    integral LQR, the wheels' voltages and torques. Returns OK or ANOMALY."""
    right, left, enc_adr, act, side, dof = idx[0], idx[1], idx[2], idx[3], idx[4], idx[5]
    counts, last_ll = carry.counts[i], carry.last_ll[i]
    if ll_k:
        _counts(qpos[i], enc_adr, params[INV_RES], counts)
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
    prev, wheel = carry.prev_wheel[i], carry.wheel[i]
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
                 qvel, ctrl, qfrc, warn, unstable, carry, x, p, work, tr):
    """Control steps ``j0 .. j1 - 1`` of one robot, ``mj_step`` included: ``(status, the
    last step done, ll_k)``."""
    model, data = _pointer(m_addr), _pointer(d_addr)
    for j in range(j0, j1):
        if high_level(0, j, params, flags, idx, k_ekf, consider, turns, imu, g_fix,
                      gyro_noise, accel_noise, refs, u_d, gains, qpos, qvel, warn,
                      unstable, carry, x, p, work, tr[0], tr[1], tr[2], tr[3], tr[4], tr[5],
                      tr[6], tr[7], tr[8], tr[9]) != OK:
            return ANOMALY, j, ll_k
        if j == flags[NHL]:
            return OK, j, ll_k
        for _ in range(flags[PER_HL]):
            if low_level(0, ll_k, params, flags, idx, kl, torque, qpos, ctrl, qfrc,
                         carry, tr[10]) != OK:
                return ANOMALY, j, ll_k
            for _ in range(flags[PER_LL]):
                _mj_step(model, data)
            after_physics(0, ll_k, params, idx, qpos, carry, tr[11], tr[12], tr[13], tr[14])
            ll_k += 1
    return OK, j1 - 1, ll_k


# The fields of a robot's MjData a batch's chunk mirrors, by column of its ``fields``.
QPOS, QVEL, CTRL, QFRC, WARN, NFIELD = range(6)


@numba.njit(cache=True)
def _copy(src, dst, n):
    for k in range(n):
        dst[k] = src[k]


@numba.njit(cache=True)
def _robot_steps(i, j0, j1, ll_k, m_addr, d_addr, fields, params, flags, idx, k_ekf,
                 consider, turns, imu, g_fix, gyro_noise, accel_noise, refs, u_d, gains, kl,
                 torque, qpos, qvel, ctrl, qfrc, warn, unstable, carry, x, p, work, tr):
    """Control steps ``j0 .. j1 - 1`` of robot ``i`` of a batch, on its own ``MjData``
    (``d_addr``): the stages read and write the (n, ...) mirrors of its fields, which are
    copied in before and out after each ``mj_step``. Returns OK or ANOMALY."""
    model, data = _pointer(m_addr), _pointer(d_addr)
    nq, nv, nu = qpos.shape[1], qvel.shape[1], ctrl.shape[1]
    f = fields[i]
    d_qpos, d_qvel = numba.carray(_doubles(f[QPOS]), nq), numba.carray(_doubles(f[QVEL]), nv)
    d_ctrl = numba.carray(_doubles(f[CTRL]), nu)
    d_qfrc = numba.carray(_doubles(f[QFRC]), nv)
    d_warn = numba.carray(_ints(f[WARN]), 2 * warn.shape[1])  # {lastinfo, number} each
    for j in range(j0, j1):
        if high_level(i, j, params, flags, idx, k_ekf, consider, turns, imu, g_fix,
                      gyro_noise, accel_noise, refs, u_d, gains, qpos, qvel, warn,
                      unstable, carry, x, p, work, tr[0], tr[1], tr[2], tr[3], tr[4], tr[5],
                      tr[6], tr[7], tr[8], tr[9]) != OK:
            return ANOMALY
        if j == flags[NHL]:
            return OK
        for _ in range(flags[PER_HL]):
            if low_level(i, ll_k, params, flags, idx, kl, torque, qpos, ctrl, qfrc,
                         carry, tr[10]) != OK:
                return ANOMALY
            _copy(ctrl[i], d_ctrl, nu)
            _copy(qfrc[i], d_qfrc, nv)
            for _ in range(flags[PER_LL]):
                _mj_step(model, data)
            _copy(d_qpos, qpos[i], nq)
            _copy(d_qvel, qvel[i], nv)
            for w in range(warn.shape[1]):
                warn[i, w] = d_warn[2 * w + 1]
            after_physics(i, ll_k, params, idx, qpos, carry, tr[11], tr[12], tr[13], tr[14])
            ll_k += 1
    return OK


@numba.njit(cache=True, parallel=True)
def batch_chunk(j0, j1, ll_k, m_addr, d_addr, fields, status, params, flags, idx, k_ekf,
                consider, turns, imu, g_fix, gyro_noise, accel_noise, refs, u_d, gains, kl,
                torque, qpos, qvel, ctrl, qfrc, warn, unstable, carry, x, p, work, tr):
    """Control steps ``j0 .. j1 - 1`` of every robot of a batch, each on its own
    ``MjData``, the robots shared out over numba's threads; ``status[i]`` OK or ANOMALY."""
    for i in numba.prange(qpos.shape[0]):
        status[i] = _robot_steps(i, j0, j1, ll_k, m_addr[i], d_addr[i], fields, params,
                                 flags, idx, k_ekf, consider, turns, imu, g_fix, gyro_noise,
                                 accel_noise, refs, u_d, gains, kl, torque, qpos, qvel,
                                 ctrl, qfrc, warn, unstable, carry, x, p, work, tr)
