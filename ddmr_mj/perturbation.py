"""Uncertainty: perturbation factors applied through MjSpec, seeded streams, disturbance.

The controllers and estimators keep the nominal parameters; the simulated robot is
perturbed. Every draw comes from an explicit ``numpy.random.Generator`` of
:class:`SeedStreams`, so a seed gives the same robot and the same noise, single or batched.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import mujoco
import numpy as np

from ddmr_mj.robot import CHASSIS, RobotIndex, load_model, load_spec, robot_bodies

#: Sane bounds for any perturbation factor; beyond them the robot is a different robot.
FACTOR_BOUNDS = (0.5, 2.0)


@dataclasses.dataclass(frozen=True)
class PerturbationFactors:
    """Multiplicative factors applied to the simulated robot (the controllers keep nominal).

    mass_scale scales every robot body's mass, inertia_scale every robot body's principal
    inertia, and wheel_radius_scale the wheel radius (collision and visual geoms), with the
    chassis start height moved so that the wheels touch the floor.
    """

    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    wheel_radius_scale: float = 1.0

    def __post_init__(self) -> None:
        lo, hi = FACTOR_BOUNDS
        for name in ("mass_scale", "inertia_scale", "wheel_radius_scale"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise ValueError(f"{name} must be a number, got {value!r}")
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
            if not lo <= value <= hi:
                raise ValueError(f"{name}={value} is outside the sane range [{lo}, {hi}]")

    @property
    def is_nominal(self) -> bool:
        return self.mass_scale == self.inertia_scale == self.wheel_radius_scale == 1.0

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class PerturbationRanges:
    """Half-widths of the uniform draw of each factor around 1 (documented defaults).

    Defaults: mass and inertia +-20%, wheel radius +-5% (the issue's ranges: a payload of a
    few hundred grams on a 1.4 kg robot, and tyre wear or pressure on a 65 mm wheel).
    """

    mass: float = 0.20
    inertia: float = 0.20
    wheel_radius: float = 0.05

    def draw(self, rng: np.random.Generator) -> PerturbationFactors:
        u = rng.uniform(-1.0, 1.0, size=3)
        return PerturbationFactors(
            mass_scale=float(1.0 + self.mass * u[0]),
            inertia_scale=float(1.0 + self.inertia * u[1]),
            wheel_radius_scale=float(1.0 + self.wheel_radius * u[2]),
        )


@dataclasses.dataclass(frozen=True)
class PerturbedRobot:
    model: mujoco.MjModel
    factors: PerturbationFactors


def perturbed_spec(factors: PerturbationFactors, model: Path | str | None = None
                   ) -> mujoco.MjSpec:
    """An MjSpec of the robot with ``factors`` applied (see :class:`PerturbationFactors`)."""
    spec = load_spec(model)
    nominal = load_model(model)
    idx = RobotIndex.from_model(nominal)
    for name in robot_bodies(nominal):
        body = spec.body(name)
        body.mass = body.mass * factors.mass_scale
        body.inertia = np.asarray(body.inertia) * factors.inertia_scale
    chassis = spec.body(CHASSIS)
    r0 = None
    for w in idx.wheels:
        for suffix in ("tyre", "visual"):
            geom = spec.geom(f"wheel_{w}_{suffix}")
            if geom is None:  # the visual geom is optional
                continue
            size = np.array(geom.size)
            if suffix == "tyre":
                r0 = float(size[0])
            size[0] *= factors.wheel_radius_scale
            geom.size = size
    # The wheel axles sit at the chassis origin height, so the chassis must start at the
    # (scaled) wheel radius for the tyres to touch the floor, neither floating nor buried.
    pos = np.array(chassis.pos)
    pos[2] = pos[2] - r0 + r0 * factors.wheel_radius_scale
    chassis.pos = pos
    return spec


def perturb(factors: PerturbationFactors, model: Path | str | None = None) -> PerturbedRobot:
    """Compile the robot (``model``: its MJCF, default the HBE-RoboCar) with ``factors``
    applied; returns the model with its factors."""
    if not isinstance(factors, PerturbationFactors):
        raise TypeError("factors must be a PerturbationFactors")
    if factors.is_nominal:
        return PerturbedRobot(load_model(model), factors)
    return PerturbedRobot(perturbed_spec(factors, model).compile(), factors)


# ------------------------------------------------------------------- seeded random streams


@dataclasses.dataclass(frozen=True)
class SeedStreams:
    """Independent generators for one run, all derived from one seed.

    ``numpy.random.SeedSequence(seed).spawn(3)`` gives the perturbation, disturbance and
    sensor streams, so that switching one off does not shift the others.
    """

    perturbation: np.random.Generator
    disturbance: np.random.Generator
    sensors: np.random.Generator

    @classmethod
    def from_seed(cls, seed: int) -> SeedStreams:
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        children = np.random.SeedSequence(int(seed)).spawn(3)
        return cls(*(np.random.Generator(np.random.PCG64(c)) for c in children))


# -------------------------------------------------------------------- disturbance torque


@dataclasses.dataclass(frozen=True)
class DisturbanceConfig:
    """The paper's random disturbance torque tau_d, applied at each wheel joint.

    A first-order low-pass filtered white noise, independent per wheel, with stationary
    standard deviation ``std_nm`` and corner frequency ``cutoff_hz``, held constant over
    each low-level period. Defaults: 0.01 N m (about 10% of the friction-limited wheel
    torque mu m g r / 4 = 0.9 x 1.4 x 9.81 x 0.0325 / 4 = 0.10 N m) and 1 Hz (slow floor
    and gearbox irregularities, well inside the low-level bandwidth).
    """

    std_nm: float = 0.01
    cutoff_hz: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.std_nm) and self.std_nm >= 0):
            raise ValueError(f"disturbance std_nm must be >= 0, got {self.std_nm}")
        if not (math.isfinite(self.cutoff_hz) and self.cutoff_hz > 0):
            raise ValueError(f"disturbance cutoff_hz must be > 0, got {self.cutoff_hz}")

    def sample(self, rng: np.random.Generator, n: int, dt: float, wheels: int = 4
               ) -> np.ndarray:
        """``(n, wheels)`` torques (N m), one row per period ``dt``, stationary from the
        start."""
        a = math.exp(-2.0 * math.pi * self.cutoff_hz * dt)
        w = rng.standard_normal((n, wheels)) * (self.std_nm * math.sqrt(1.0 - a * a))
        out = np.empty((n, wheels))
        state = rng.standard_normal(wheels) * self.std_nm
        for k in range(n):
            state = a * state + w[k]
            out[k] = state
        return out
