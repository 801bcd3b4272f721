"""The gyro's scale factor calibrated as a user would before a run: spin in place, both ways.

``--gyro-calibration`` (``RunConfig.gyro_calibration``): before its run, each robot turns
in place counter-clockwise and then clockwise for :data:`SPIN_S` seconds each, its wheels
held at :data:`SPIN_RIM_SPEED` by the manoeuvres' PI loop (:class:`~ddmr_mj.model.manoeuvres.
SidePI`), on its own perturbed body. Its gyro reads through its own IMU unit (the same
scale error and roll/pitch leaks as in the run; white noise, bias and bias walk from the
calibration's own stream, ``SeedSequence((GYRO_CALIBRATION_ENTROPY, seed))``, which no
scored draw uses), and a reference heading (a motion-capture system, or a turntable's
encoder) reads the chassis's true heading at each spin's start and end with an error of
:data:`REFERENCE_STD_RAD`. The integrated readings of the two spins,

    G_ccw = (1 + s) dtheta_ccw + b T,    G_cw = (1 + s) dtheta_cw + b T,

give the scale error ``s`` with the turn-on bias ``b`` cancelled. The run then divides
every gyro reading by ``1 + s_hat`` (the sensor driver's correction), and the filter's
prior on the gyro's scale state is the calibration's residual, :data:`RESIDUAL_STD`,
instead of the IMU profile's spread.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from ddmr_mj.core.kinematics import tilt_sines, wrap_angle, yaw_from_quat
from ddmr_mj.model.manoeuvres import CONTROL_PERIOD_S, IMU_TICKS, SidePI

#: The gyro calibration's seed-sequence entropy: its draws are no scored robot's.
GYRO_CALIBRATION_ENTROPY = 0x6C1B
#: The spin: each side's rim speed (m/s), the settling and the measured time per direction.
SPIN_RIM_SPEED = 0.15
SETTLE_S = 1.0
SPIN_S = 10.0
#: The reference heading's error at each reading (rad): a motion-capture system's or a
#: turntable encoder's order (0.06 degree).
REFERENCE_STD_RAD = 1e-3
#: The prior std the filter keeps on the calibrated gyro's scale error: the calibration's
#: residual. Measured on 64 robots no study scores (``python experiments/gyro_calibration.py
#: --runs 64``: seeds 900000..900063, MPU-6050 profile, extended uncertainty): RMS of
#: s_hat - s 1.0e-4, largest 2.5e-4, most of it the reference heading's error; 2e-4 is the
#: RMS with a factor 2 of margin.
RESIDUAL_STD = 2e-4


@dataclasses.dataclass(frozen=True)
class GyroCalibration:
    """One robot's result: ``scale`` the identified scale error s_hat (a fraction),
    ``bias`` the turn-on bias it fitted beside it (rad/s), ``turned_rad`` the reference
    heading's change of each spin (ccw, cw)."""

    scale: float
    bias: float
    turned_rad: tuple[float, float]

    @property
    def correction(self) -> float:
        """The factor every gyro reading is multiplied by: 1 / (1 + s_hat)."""
        return 1.0 / (1.0 + self.scale)


def spin(model: mujoco.MjModel, sign: float, settle: float = SETTLE_S,
         measure: float = SPIN_S) -> tuple[np.ndarray, np.ndarray]:
    """Turn in place (``sign`` +1 counter-clockwise, -1 clockwise) from rest: every 20 ms
    of the measuring time the chassis's heading (unwrapped, rad) and the sines of its
    roll and pitch, ``(m + 1,)`` and ``(m + 1, 2)``."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    pi = SidePI(model, data)
    root = pi.idx.root_qposadr
    nsub = round(CONTROL_PERIOD_S / model.opt.timestep)
    target = np.array([sign * SPIN_RIM_SPEED, -sign * SPIN_RIM_SPEED])
    n_settle = round(settle / CONTROL_PERIOD_S)
    n_total = n_settle + round(measure / CONTROL_PERIOD_S)
    yaw, tilt = [], []
    for k in range(n_total + 1):
        if k >= n_settle and (k - n_settle) % IMU_TICKS == 0:
            q = data.qpos[root + 3: root + 7]
            yaw.append(float(yaw_from_quat(q)))
            tilt.append(tilt_sines(*q))
        if k == n_total:
            break
        pi.apply(data, target)
        mujoco.mj_step(model, data, nsub)
    return np.unwrap(np.array(yaw)), np.array(tilt)


def readings(yaw: np.ndarray, tilt: np.ndarray, imu, noise: np.ndarray, ts: float,
             quantum: float) -> np.ndarray:
    """The gyro's readings over one spin's samples 1..m, as the loop forms them: the
    integrating gyro's mean rate times ``1 + s``, the roll and pitch leaks, ``noise`` (bias
    plus white, ``(m,)``) and the ADC's rounding to ``quantum`` (0: none)."""
    from ddmr_mj.core.numbers import VectorOps
    from ddmr_mj.sensing.sensors import quantise

    rate = wrap_angle(np.diff(yaw)) / ts
    m_roll, m_pitch = imu.gyro_misalignment
    g = ((1.0 + imu.gyro_scale) * rate
         + (m_roll * np.diff(tilt[:, 0]) + m_pitch * np.diff(tilt[:, 1])) / ts + noise)
    return quantise(VectorOps, g, quantum) if quantum else g


def calibrate_gyro(config, seed: int | None = None) -> GyroCalibration:
    """The spin calibration of robot ``seed`` (default ``config.seed``) of ``config`` (a
    RunConfig): its body (its perturbation draw, or the config's factors), its IMU unit."""
    from ddmr_mj.model.perturbation import SeedStreams, perturb
    from ddmr_mj.sensing.sensors import ImuNoise

    seed = config.seed if seed is None else int(seed)
    cfg = dataclasses.replace(config, seed=seed)
    model = perturb(cfg.robot_factors(), cfg.model, cfg.physics_dt).model
    ts = IMU_TICKS * CONTROL_PERIOD_S
    spins = [spin(model, s) for s in (1.0, -1.0)]
    m = len(spins[0][0]) - 1
    own = SeedStreams._of(np.random.SeedSequence([GYRO_CALIBRATION_ENTROPY, seed]))
    # The robot's own unit (its IMU stream: the run's scale and leaks); noise of its own.
    imu = ImuNoise.draw(cfg.sensors, own.sensors, 2 * m, ts, SeedStreams.from_seed(seed).imu)
    noise = imu.gyro_bias + imu.gyro_white
    ref = own.perturbation.standard_normal(4) * REFERENCE_STD_RAD
    g_sum, turned = [], []
    for i, (yaw, tilt) in enumerate(spins):
        g = readings(yaw, tilt, imu, noise[i * m:(i + 1) * m], ts, cfg.sensors.gyro_quantum)
        g_sum.append(float(np.sum(g)) * ts)
        turned.append(float((yaw[-1] + ref[2 * i + 1]) - (yaw[0] + ref[2 * i])))
    t = m * ts
    a = np.array([[turned[0], t], [turned[1], t]])
    gain, bias = np.linalg.solve(a, np.array(g_sum))
    return GyroCalibration(float(gain - 1.0), float(bias), (turned[0], turned[1]))


def corrections(configs: list) -> np.ndarray:
    """(n,) each robot's reading correction 1 / (1 + s_hat), from its own config (a
    RunConfig with its seed), or ones for a robot without the calibration."""
    return np.array([calibrate_gyro(c).correction if c.gyro_calibration else 1.0
                     for c in configs])


def believed_sensors(config):
    """The sensor model the filter is built with: the config's, with the gyro's scale
    spread the calibration's residual when the gyro is calibrated."""
    if not config.gyro_calibration:
        return config.sensors
    return dataclasses.replace(config.sensors, gyro_scale_std=RESIDUAL_STD)
