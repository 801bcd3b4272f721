"""The chassis's yaw lag behind its wheels, identified on weaves.

A skid-steer's chassis turns only as its tyres' longitudinal slip builds the yaw torque its
inertia asks, so when the wheels' differential speed changes the chassis's yaw rate lags
the wheels' kinematic one: over a period of ``Ts``, the heading change is the wheels'
``dtheta_w`` less ``tau (omega_w - omega_prev)`` for a lag ``tau`` (s) and the previous
period's yaw rate ``omega_prev``. On a steady arc the term vanishes (where the effective
track ratio chi is measured); on a path whose curvature changes (the flower's petal tips)
it is the largest unmodelled heading error. The lag grows with the yaw rate: on the
explicit tyre ``tau = tau0 + tau1 |omega|``, about 0.7 ms + 4.1 ms per rad/s.

:func:`identify` drives weaves on the nominal robot (a side-speed loop holding a forward
speed and a sinusoidal differential speed), samples the true heading and the wheel
joints' angles every 20 ms, and fits all the weaves' per-period yaw slip ``dtheta_true -
dtheta_enc`` at once against ``[dtheta_enc, -d omega, -|omega| d omega, 1]`` (the first
column takes up any scale of chi): ``tau0`` and ``tau1`` are the second and third
coefficients. It reports them and the largest relative deviation, over the weaves, of the
multiplier that fits each weave best with the lag so identified.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ddmr_mj.core.kinematics import yaw_from_quat
from ddmr_mj.model.manoeuvres import CONTROL_PERIOD_S, IMU_TICKS, SidePI
from ddmr_mj.model.robot import RobotIndex

#: (forward speed m/s, yaw-rate amplitude rad/s, frequency Hz) of the weaves: forward and
#: in place, slow and fast changes of curvature, within the arcs' wheel speeds.
WEAVES = ((0.10, 0.2, 0.5), (0.10, 0.4, 0.25), (0.10, 0.8, 0.5), (0.10, 1.2, 1.0),
          (0.05, 0.4, 1.0), (0.0, 0.6, 0.5), (0.0, 1.2, 0.5))
SETTLE_S = 2.0
MEASURE_S = 8.0


def weave_rows(model: mujoco.MjModel, v: float, rate: float, freq: float, half_track: float,
               settle: float = SETTLE_S, measure: float = MEASURE_S) -> np.ndarray:
    """Rows ``(true yaw, right rim displacement, left rim displacement)`` every 20 ms of
    the measuring time (the displacements since the previous row, from the wheel joints'
    angles at the MJCF's wheel radius: the encoders' quantisation, which the filters model
    apart, would swamp the lag), driving ``V = v``, ``omega = rate sin(2 pi freq t)``
    through the side-speed loop with the wheel commands ``V +- omega L_eff``."""
    idx = RobotIndex.from_model(model)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    pi = SidePI(model, data)
    nsub = round(CONTROL_PERIOD_S / model.opt.timestep)
    n_settle = round(settle / CONTROL_PERIOD_S)
    n_total = n_settle + round(measure / CONTROL_PERIOD_S)
    right, left = list(idx.right), list(idx.left)
    rows, prev = [], None
    for k in range(n_total):
        dv = rate * math.sin(2.0 * math.pi * freq * k * CONTROL_PERIOD_S) * half_track
        pi.apply(data, np.array([v + dv, v - dv]))
        if k >= n_settle and k % IMU_TICKS == 0:
            rim = data.qpos[idx.wheel_qposadr] * pi.params.wheel_radius
            side = np.array([rim[right].mean(), rim[left].mean()])
            yaw = float(yaw_from_quat(data.qpos[idx.root_qposadr + 3: idx.root_qposadr + 7]))
            if prev is not None:
                rows.append((yaw, *(side - prev)))
            prev = side
        mujoco.mj_step(model, data, nsub)
    return np.array(rows)


def _columns(rows: np.ndarray, half_track: float, ts: float):
    """``(slip, dtheta_enc, omega, d omega)`` per period of one weave's rows, from the
    second period on (the first has no previous rate)."""
    dth_true = np.diff(np.unwrap(rows[:, 0]))
    dth_enc = ((rows[:, 1] - rows[:, 2]) / (2.0 * half_track))[1:]
    omega = dth_enc / ts
    return (dth_true - dth_enc)[1:], dth_enc[1:], omega[1:], np.diff(omega)


def _fit(cols, extra: list) -> np.ndarray:
    slip, dth, _, _ = cols
    a = np.stack([dth, *extra, np.ones(len(slip))], axis=1)
    return np.linalg.lstsq(a, slip, rcond=None)[0]


def identify(model: mujoco.MjModel, half_track: float, weaves=WEAVES,
             ts: float = IMU_TICKS * CONTROL_PERIOD_S) -> dict:
    """``{"tau_s", "tau_per_radps_s", "max_rel_dev", "weaves"}`` over ``weaves`` (each ``(v,
    rate, freq)``) on ``model``, with the effective half track ``half_track`` (m).

    The lag is ``tau0 + tau1 |omega|`` (on the explicit tyre it grows with the yaw rate:
    1.2 ms at weaves of 0.2 rad/s, 3.0 ms at 1.2 rad/s, whatever their frequency): one
    least-squares fit over every weave's periods of the slip against ``[dtheta_enc,
    -(omega - omega_prev), -|omega| (omega - omega_prev), 1]``; ``max_rel_dev`` is the
    largest ``|m_i - 1|`` over the weaves of the multiplier ``m_i`` that fits weave i's
    slip best with the lag so identified.
    """
    cols = [_columns(weave_rows(model, v, rate, freq, half_track), half_track, ts)
            for v, rate, freq in weaves]
    pooled = tuple(np.concatenate(c) for c in zip(*cols, strict=True))
    _, _, w, dw = pooled
    coef = _fit(pooled, [-dw, -np.abs(w) * dw])
    tau0, tau1 = float(coef[1]), float(coef[2])
    mult = [float(_fit(c, [-(tau0 + tau1 * np.abs(c[2])) * c[3]])[1]) for c in cols]
    return {"tau_s": tau0, "tau_per_radps_s": tau1,
            "max_rel_dev": max(abs(m - 1.0) for m in mult),
            "weaves": [{"forward_speed_mps": v, "yaw_rate_amplitude_radps": rate,
                        "frequency_hz": freq, "lag_multiplier": m}
                       for (v, rate, freq), m in zip(weaves, mult, strict=True)]}
