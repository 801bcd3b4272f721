"""The calibration manoeuvres: steady arcs, turns in place and straight drives, each held
by a PI loop on the encoder side speeds (not the LQR, which is designed from the
calibration's result), and their steady state. :mod:`ddmr_mj.study.calibrate` fits the robot's
effective track, rolling radius and sideslip to them, and measures on them the slip that
the disturbance torque causes.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from ddmr_mj.core.kinematics import yaw_from_quat
from ddmr_mj.core.numbers import ScalarOps
from ddmr_mj.model.robot import NominalParameters, RobotIndex
from ddmr_mj.sensing.sensors import Encoders, integrating_imu

#: Forward speeds (m/s) and commanded turn radii (m) of the arc grid: 6 x 2 = 12 arcs.
ARC_SPEEDS = (0.05, 0.10, 0.15, 0.20, 0.25, 0.30)
ARC_RADII = (0.5, 1.0)
#: Wheel rim speeds (m/s) of the turns in place.
SPIN_SPEEDS = (0.08, 0.15)
#: Speeds (m/s) of the straight drives that identify the effective rolling radius.
STRAIGHT_SPEEDS = (0.05, 0.10, 0.20)
#: Guess of chi used only to turn (v, R) into wheel commands; the fit does not depend on it.
CHI_GUESS = 1.6
SETTLE_S = 3.0
MEASURE_S = 3.0
CONTROL_PERIOD_S = 0.01
#: The accelerometer vibration is measured at this sample period (20 ms, the EKF's).
IMU_TICKS = 2


@dataclasses.dataclass(frozen=True)
class SteadyState:
    v_right_cmd: float
    v_left_cmd: float
    v_right: float  # side-mean rim speed r * wheel joint velocity, m/s
    v_left: float
    omega: float  # true chassis yaw rate, rad/s
    forward_speed: float  # true chassis speed along its heading, m/s
    lateral_speed: float  # true chassis speed to its left (sideslip), m/s
    accel_vibration: float  # std of the 20 ms mean lateral specific force, m/s^2

    def ratio(self, half_track: float) -> float:
        """Effective-track ratio (V_R - V_L) / (2 L omega)."""
        return (self.v_right - self.v_left) / (2.0 * half_track * self.omega)


class SidePI:
    """The manoeuvres' speed loop (not the LQR, which is designed from the calibration's
    result): the no-load voltage for the target side rim speeds as feedforward, and PI on
    the encoder side speeds, once per control period."""

    KP, KI = 20.0, 200.0

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData):
        self.params, self.idx = NominalParameters.from_model(model), RobotIndex.from_model(model)
        self.enc = Encoders(self.params.encoder_counts_per_wheel_rev)
        self.k_ff = self.params.emf_constant * self.params.gear / self.params.wheel_radius
        self.integ = np.zeros(2)
        self.counts = self.enc.counts(data.qpos[self.idx.wheel_qposadr])

    def apply(self, data: mujoco.MjData, target: np.ndarray) -> np.ndarray:
        """Read the encoders and set ``data.ctrl`` to hold ``target`` (V_R, V_L, m/s);
        returns the encoder counts read."""
        p, idx = self.params, self.idx
        counts = self.enc.counts(data.qpos[idx.wheel_qposadr])
        rim = self.enc.angle(counts - self.counts) * p.wheel_radius / CONTROL_PERIOD_S
        self.counts = counts
        err = target - np.array([rim[list(idx.right)].mean(), rim[list(idx.left)].mean()])
        self.integ += err * CONTROL_PERIOD_S
        side_u = np.clip(self.k_ff * target + self.KP * err + self.KI * self.integ,
                         -p.voltage_limit, p.voltage_limit)
        data.ctrl[idx.actuator] = side_u[list(idx.side_of_wheel)]
        return counts


def drive_steady(model: mujoco.MjModel, v_right: float, v_left: float,
                 settle: float = SETTLE_S, measure: float = MEASURE_S,
                 torque: np.ndarray | None = None,
                 samples: list | None = None,
                 lateral_out: list | None = None,
                 posture: list | None = None) -> SteadyState | None:
    """Hold side rim speeds with a PI loop on encoder speeds; average the steady state.

    ``torque`` (one row of wheel torques per control period, N m) is applied at the wheel
    joints, as the loop applies tau_d. With ``samples`` (a list) nothing is averaged and
    None is returned; the list receives one row every 20 ms of the measuring time instead:
    the true ``x, y, yaw`` and each wheel's encoder count. ``lateral_out`` (a list, with
    ``samples``) receives the noise-free integrating accelerometer's lateral reading of each
    20 ms period between those rows (m/s^2). ``posture`` (a list) receives the chassis's
    largest tilt over the measuring time (degrees) and its lowest height less its start
    height (m): a robot that fell over or through the floor.
    """
    params = NominalParameters.from_model(model)
    idx = RobotIndex.from_model(model)
    right, left = list(idx.right), list(idx.left)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    pi = SidePI(model, data)
    nsub = round(CONTROL_PERIOD_S / model.opt.timestep)
    target = np.array([v_right, v_left])
    n_settle = round(settle / CONTROL_PERIOD_S)
    n_total = n_settle + round(measure / CONTROL_PERIOD_S)
    # Per physics step of the measuring time: the wheels' and the chassis' velocities
    # (the wheel joints, then vx, vy and the yaw rate) and the chassis quaternion.
    vel_cols = [*idx.wheel_dofadr, idx.root_dofadr, idx.root_dofadr + 1, idx.root_dofadr + 5]
    quat_cols = slice(idx.root_qposadr + 3, idx.root_qposadr + 7)
    n_meas = 0 if samples is not None else (n_total - n_settle) * nsub
    qvel, quat, n_kept = np.empty((n_meas, len(vel_cols))), np.empty((n_meas, 4)), 0
    lateral = []
    prev_v = prev_yaw = None
    for k in range(n_total):
        counts = pi.apply(data, target)
        if torque is not None:
            data.qfrc_applied[idx.wheel_dofadr] = torque[k]
        if samples is not None and k >= n_settle and k % IMU_TICKS == 0:
            yaw = float(yaw_from_quat(data.qpos[idx.root_qposadr + 3: idx.root_qposadr + 7]))
            samples.append((*data.qpos[idx.root_qposadr: idx.root_qposadr + 2], yaw,
                            *counts))
            if lateral_out is not None:  # the reading of the period since the last row
                vel = data.qvel[idx.root_dofadr: idx.root_dofadr + 2].tolist()
                if prev_v is not None:
                    lateral_out.append(integrating_imu(
                        ScalarOps, IMU_TICKS * CONTROL_PERIOD_S, prev_yaw, yaw, prev_v, vel)[1])
                prev_v, prev_yaw = vel, yaw
        if samples is not None or k < n_settle:
            mujoco.mj_step(model, data, nsub)
            if samples is not None:
                continue
        else:  # every physics step of the measuring time is kept, and averaged at the end
            for _ in range(nsub):
                mujoco.mj_step(model, data)
                qvel[n_kept], quat[n_kept] = data.qvel[vel_cols], data.qpos[quat_cols]
                n_kept += 1
        if k >= n_settle and k % IMU_TICKS == 0:
            # The loop's integrating IMU: mean lateral specific force over 20 ms.
            yaw = float(yaw_from_quat(data.qpos[idx.root_qposadr + 3: idx.root_qposadr + 7]))
            vel = data.qvel[idx.root_dofadr: idx.root_dofadr + 2].tolist()
            if prev_v is not None:
                lateral.append(integrating_imu(ScalarOps, IMU_TICKS * CONTROL_PERIOD_S,
                                               prev_yaw, yaw, prev_v, vel)[1])
            prev_v, prev_yaw = vel, yaw
    if samples is not None:
        return None
    if posture is not None:
        posture.extend([largest_tilt_deg(quat),
                        float(data.qpos[idx.root_qposadr + 2] - model.qpos0[idx.root_qposadr + 2])])
    nw = len(idx.wheel_dofadr)
    wv = qvel[:, :nw] * params.wheel_radius
    yaw = yaw_from_quat(quat)
    vx, vy = qvel[:, nw], qvel[:, nw + 1]
    mean = [wv[:, right].mean(), wv[:, left].mean(), qvel[:, nw + 2].mean(),
            (vx * np.cos(yaw) + vy * np.sin(yaw)).mean(),
            (-vx * np.sin(yaw) + vy * np.cos(yaw)).mean()]
    return SteadyState(v_right, v_left, *map(float, mean), float(np.std(lateral)))


def largest_tilt_deg(quat: np.ndarray) -> float:
    """The largest angle (degrees) between the chassis's z axis and the world's over the
    chassis quaternions ``quat`` (k, 4; w, x, y, z)."""
    up = 1.0 - 2.0 * (quat[:, 1] ** 2 + quat[:, 2] ** 2)  # the chassis z axis's world z
    return math.degrees(math.acos(float(np.clip(up.min(), -1.0, 1.0))))


#: Share of the robot's no-load rim speed a manoeuvre may ask of a wheel (the loop's rule).
SPEED_MARGIN = 0.7


def manoeuvres(half_track: float, max_rim_speed: float = math.inf
               ) -> list[tuple[str, float, float]]:
    """(label, V_R, V_L) commands: the arcs, the turns in place and the straight drives,
    leaving out any that asks a wheel for more than ``max_rim_speed`` (m/s)."""
    out = []
    for v in ARC_SPEEDS:
        for radius in ARC_RADII:
            dv = v / radius * half_track * CHI_GUESS
            out.append((f"arc v={v} R={radius}", v + dv, v - dv))
    for s in SPIN_SPEEDS:
        out.append((f"spin {s}", s, -s))
    for v in STRAIGHT_SPEEDS:
        out.append((f"straight {v}", v, v))
    return [m for m in out if max(abs(m[1]), abs(m[2])) <= max_rim_speed]
