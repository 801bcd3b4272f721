"""The Fig. 8 experiment: the low-level LQR alone drives the robot through wheel-speed steps.

Figures of the response are in :func:`ddmr_mj.study.metrics.step_metrics`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ddmr_mj.control import lowlevel
from ddmr_mj.model.calibration import Calibration
from ddmr_mj.model.perturbation import PerturbationFactors, perturb
from ddmr_mj.model.robot import NominalParameters, load_model
from ddmr_mj.sensing.sensors import Encoders
from ddmr_mj.sim.config import LOW_LEVEL_PERIOD
from ddmr_mj.sim.plant import SinglePlant, initial_qpos
from ddmr_mj.sim.simulation import side_means

#: The Fig. 8 experiment: both sides to 0.14 m/s, then a turning step of +-0.10 m/s about
#: the same mean speed. A 2% band must stand clear of the rim-speed noise that the sliding
#: contacts make in a turn (+-1 mm/s): for a +-0.10 m/s step the band is +-2 mm/s.
STEP_SCHEDULE = ((0.0, (0.14, 0.14)), (2.5, (0.24, 0.04)))
STEP_DURATION = 5.0


@dataclasses.dataclass
class StepTrace:
    t: np.ndarray  # (n,) low-level instants
    v_cmd: np.ndarray  # (n, 2) R, L
    v_true: np.ndarray  # (n, 2) side-mean true wheel speed x rolling radius, per period
    v_meas: np.ndarray  # (n, 2) encoder side speed
    voltage: np.ndarray  # (n, 4)
    schedule: tuple
    qpos: np.ndarray  # (n + 1, nq)


def step_response(factors: PerturbationFactors = PerturbationFactors(),
                  schedule=STEP_SCHEDULE, duration: float = STEP_DURATION,
                  period: float = LOW_LEVEL_PERIOD, pole: float = 15.0,
                  model: str | None = None, timestep: float | None = None,
                  anti_windup: bool = True) -> StepTrace:
    """Drive the robot on the floor with the low-level LQR alone through a step schedule.

    The same sensing as the closed loop: the encoder quantiser of :mod:`ddmr_mj.sensing.sensors`,
    read through the plant; voltages go to every wheel of a side. ``timestep``: the physics
    step (s), None for the MJCF's, with the calibration made at it. ``anti_windup=False``
    lets the integrators wind up at the voltage limit (to show what the hold does).
    """
    robot = perturb(factors, model, timestep)
    params = NominalParameters.from_model(load_model(model, timestep))
    calib = Calibration.load(model=model, timestep=timestep).check_for(model)
    per = lowlevel.check_period(period, params.timestep, "low-level")
    design = lowlevel.design(params, calib, pole=lowlevel.feasible_pole(params, calib, pole))
    ctl = lowlevel.IntegralLqr(design, period, 1, anti_windup=anti_windup)
    plant = SinglePlant(robot.model)
    idx = plant.index
    plant.set_qpos(initial_qpos(plant.qpos0, idx, np.zeros((1, 3))))
    enc = Encoders(params.encoder_counts_per_wheel_rev)
    r_enc = calib.effective_wheel_radius
    means = side_means(idx)
    n = round(duration / period)
    t = np.arange(n) * period
    times = np.array([s[0] for s in schedule])
    cmds = np.array([s[1] for s in schedule])
    v_cmd = cmds[np.searchsorted(times, t, side="right") - 1]
    wheels = list(idx.side_of_wheel)
    out = StepTrace(t, v_cmd, np.zeros((n, 2)), np.zeros((n, 2)),
                    np.zeros((n, len(wheels))), tuple(schedule),
                    np.zeros((n + 1, robot.model.nq)))
    last = enc.counts(plant.qpos[0, idx.encoder_qposadr])
    prev = plant.qpos[0, idx.wheel_qposadr].copy()
    scale = enc.resolution * r_enc / period
    for k in range(n):
        counts = enc.counts(plant.qpos[0, idx.encoder_qposadr])
        v_meas = np.array([means(counts, last, scale)])
        last = counts
        volts = ctl.step(v_meas, v_cmd[k][None])[0, wheels]
        plant.set_wheel_ctrl(volts)
        out.qpos[k] = plant.qpos[0]
        plant.step(per)
        wheel = plant.qpos[0, idx.wheel_qposadr].copy()
        out.v_true[k] = means(wheel, prev, r_enc / period)
        prev = wheel
        out.v_meas[k] = v_meas[0]
        out.voltage[k] = volts
    out.qpos[n] = plant.qpos[0]
    return out
