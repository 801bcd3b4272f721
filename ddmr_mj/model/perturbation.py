"""Uncertainty: perturbation factors applied through MjSpec, seeded streams, disturbance.

The controllers and estimators keep the nominal parameters; the simulated robot is
perturbed. Every draw comes from an explicit ``numpy.random.Generator`` of
:class:`SeedStreams`, so a seed gives the same robot and the same noise, single or batched.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from ddmr_mj.model.robot import (
    CHASSIS,
    RobotIndex,
    load_model,
    load_spec,
    robot_bodies,
    spec_maker,
)

MAX_ASYMMETRY = 0.1  #: the largest left/right wheel-radius asymmetry (a fraction) accepted
#: Sane bounds for any perturbation factor; beyond them the robot is a different robot.
FACTOR_BOUNDS = (0.5, 2.0)
#: The multiplicative factors of PerturbationFactors.
SCALES = ("mass_scale", "inertia_scale", "wheel_radius_scale", "motor_constant_right_scale",
          "motor_constant_left_scale", "resistance_right_scale", "resistance_left_scale")


@dataclasses.dataclass(frozen=True)
class PerturbationFactors:
    """Multiplicative factors applied to the simulated robot (the controllers keep nominal).

    mass_scale scales every robot body's mass, inertia_scale every robot body's principal
    inertia, and wheel_radius_scale the wheel radius (collision and visual geoms), with the
    chassis start height moved so that the wheels touch the floor.
    wheel_radius_asymmetry a makes the right wheels' radius (1 + a) times the left ones'
    (Borenstein and Feng's E_d = D_R / D_L = 1 + a); the left side keeps its radius.
    The motor factors scale each side's dcmotor constant K (torque and back-EMF alike) and
    terminal resistance R (``actuator_gainprm`` columns 1 and 0).

    The ground (docs/ground_truth.md, "The ground"): ``tyre_friction`` is the tyres'
    sliding friction (None: the MJCF's), scaled by ``friction_scale`` (the surface's
    variation) and per wheel by ``wheel_friction`` (one factor per wheel in the model's
    wheel order; empty: none); ``lateral_friction``, ``cornering_slip`` and
    ``longitudinal_slip`` are the explicit tyre's anisotropy (the ratio of its lateral to
    its longitudinal friction, the slip angle in rad below which its lateral force is
    linear, and the slip ratio below which its longitudinal force is; 1, 0 and 0:
    isotropic, the plugin's law as it always was); ``com_offset`` moves the chassis's
    centre of mass in its frame by (x, y, z) shares of the half wheelbase, the half track
    and the wheel radius, so that the tyres carry unequal loads.
    """

    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    wheel_radius_scale: float = 1.0
    wheel_radius_asymmetry: float = 0.0
    motor_constant_right_scale: float = 1.0
    motor_constant_left_scale: float = 1.0
    resistance_right_scale: float = 1.0
    resistance_left_scale: float = 1.0
    tyre_friction: float | None = None
    friction_scale: float = 1.0
    wheel_friction: tuple[float, ...] = ()
    lateral_friction: float = 1.0
    cornering_slip: float = 0.0
    com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    longitudinal_slip: float = 0.0

    def __post_init__(self) -> None:
        lo, hi = FACTOR_BOUNDS
        for name in SCALES + ("friction_scale",):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise ValueError(f"{name} must be a number, got {value!r}")
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
            if not lo <= value <= hi:
                raise ValueError(f"{name}={value} is outside the sane range [{lo}, {hi}]")
        a = self.wheel_radius_asymmetry
        if isinstance(a, bool) or not isinstance(a, (int, float, np.floating)) \
                or not math.isfinite(a) or abs(a) > MAX_ASYMMETRY:
            raise ValueError(f"wheel_radius_asymmetry must be a fraction within "
                             f"+-{MAX_ASYMMETRY} (0.01 for 1%), got {a!r}")
        _check_ground(self)

    @property
    def is_nominal(self) -> bool:
        return self.wheel_radius_asymmetry == 0.0 and all(
            getattr(self, n) == 1.0 for n in SCALES) and self.on_the_models_ground

    @property
    def on_the_models_ground(self) -> bool:
        """True if the ground is the MJCF's own: its friction, isotropic, its loads."""
        return (self.tyre_friction is None and self.friction_scale == 1.0
                and all(w == 1.0 for w in self.wheel_friction)
                and self.lateral_friction == 1.0 and self.cornering_slip == 0.0
                and self.longitudinal_slip == 0.0 and all(v == 0.0 for v in self.com_offset))

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)

    def as_row(self) -> dict[str, float | str]:
        """One flat table row: the centre-of-mass offset as three columns, the wheels'
        friction factors as one space-separated cell (empty: none)."""
        row = {k: v for k, v in self.as_dict().items() if k not in ("wheel_friction",
                                                                    "com_offset")}
        row["wheel_friction"] = " ".join(repr(float(w)) for w in self.wheel_friction)
        row.update({f"com_offset_{a}": float(v)
                    for a, v in zip("xyz", self.com_offset, strict=True)})
        return row


#: The largest centre-of-mass offset, a share of the half wheelbase, half track, wheel radius.
MAX_COM_OFFSET = 0.5
#: The most wheels a drawn ground varies one by one.
MAX_WHEELS = 8
#: The ground's ranges (PerturbationRanges fields), drawn after the others.
GROUND_RANGES = ("friction", "wheel_friction", "lateral_friction", "cornering_slip",
                 "com_xy", "com_z")


def _number(v) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, float, np.floating)) \
        and math.isfinite(v)


def _check_ground(f: PerturbationFactors) -> None:
    lo, hi = FACTOR_BOUNDS
    for name in ("wheel_friction", "com_offset"):  # a JSON round trip gives lists
        if isinstance(getattr(f, name), list):
            object.__setattr__(f, name, tuple(getattr(f, name)))
    if f.tyre_friction is not None and not (_number(f.tyre_friction)
                                            and 0 < f.tyre_friction <= 3):
        raise ValueError(f"tyre_friction must be a friction coefficient in (0, 3], "
                         f"got {f.tyre_friction!r}")
    if not isinstance(f.wheel_friction, tuple) or not all(
            _number(w) and lo <= w <= hi for w in f.wheel_friction):
        raise ValueError(f"wheel_friction must be a tuple of factors in [{lo}, {hi}], got "
                         f"{f.wheel_friction!r}")
    if not (_number(f.lateral_friction) and 0.2 <= f.lateral_friction <= 1.5):
        raise ValueError(f"lateral_friction must be a ratio in [0.2, 1.5], "
                         f"got {f.lateral_friction!r}")
    if not (_number(f.cornering_slip) and 0 <= f.cornering_slip <= 1):
        raise ValueError(f"cornering_slip must be a slip angle in [0, 1] rad, "
                         f"got {f.cornering_slip!r}")
    if not (_number(f.longitudinal_slip) and 0 <= f.longitudinal_slip <= 1):
        raise ValueError(f"longitudinal_slip must be a slip ratio in [0, 1], "
                         f"got {f.longitudinal_slip!r}")
    if not (isinstance(f.com_offset, tuple) and len(f.com_offset) == 3 and all(
            _number(v) and abs(v) <= MAX_COM_OFFSET for v in f.com_offset)):
        raise ValueError(f"com_offset must be three shares (of the half wheelbase, half "
                         f"track, wheel radius) within +-{MAX_COM_OFFSET}, "
                         f"got {f.com_offset!r}")


@dataclasses.dataclass(frozen=True)
class PerturbationRanges:
    """Half-widths of the uniform draw of each factor around 1 (documented defaults).

    Defaults (the ``extended`` uncertainty): mass and inertia
    +-20%, wheel radius +-5% (a payload of a few hundred grams on a 1.4 kg robot, and tyre
    wear or pressure on a 65 mm wheel), the paper's three; and the actuators and the
    classic odometry error, +-0.5% left/right radius asymmetry (assumed: Borenstein and
    Feng's uncalibrated robots had E_d of 1.001 to 1.01) and +-10% per side for the motor
    constant K and resistance R (assumed: the winding tolerance of small brushed
    gearmotors, and the copper's +0.39%/K over a 20 K warm-up). :meth:`paper` keeps the
    paper's three only. The asymmetry and motor factors are drawn after the first three,
    so that a seed's mass, inertia and radius are the same whatever the other ranges.
    """

    mass: float = 0.20
    inertia: float = 0.20
    wheel_radius: float = 0.05
    wheel_radius_asymmetry: float = 0.005
    motor_constant: float = 0.10
    resistance: float = 0.10
    friction: float = 0.0
    wheel_friction: float = 0.0
    lateral_friction: float = 0.0
    cornering_slip: float = 0.0
    com_xy: float = 0.0
    com_z: float = 0.0

    @classmethod
    def extended(cls) -> PerturbationRanges:
        """The defaults: the paper's three plus asymmetry (+-0.5%) and per-side motor K and
        R (+-10%)."""
        return cls()

    @classmethod
    def ground(cls) -> PerturbationRanges:
        """The extended ranges and the ground's (docs/ground_truth.md, "The ground"): the
        surface's friction +-20% and each wheel's +-5% about it, the lateral-to-
        longitudinal friction ratio and the cornering slip angle +-15% and +-30% of the
        surface's, and the centre of mass moved by up to 10% of the half wheelbase and
        half track and 20% of the wheel radius up or down."""
        return cls(friction=0.20, wheel_friction=0.05, lateral_friction=0.15,
                   cornering_slip=0.30, com_xy=0.10, com_z=0.20)

    @property
    def varies_the_ground(self) -> bool:
        return any(getattr(self, n) != 0.0 for n in GROUND_RANGES)

    @classmethod
    def paper(cls) -> PerturbationRanges:
        """Mass, inertia (+-20%) and wheel radius (+-5%) only: the paper's uncertainty."""
        return cls(wheel_radius_asymmetry=0.0, motor_constant=0.0, resistance=0.0)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and 0 <= value < 0.5):
                raise ValueError(f"range {f.name} must be a half-width in [0, 0.5), "
                                 f"got {value!r}")

    def draw(self, rng: np.random.Generator) -> PerturbationFactors:
        u = rng.uniform(-1.0, 1.0, size=3)
        v = rng.uniform(-1.0, 1.0, size=5)
        return PerturbationFactors(
            mass_scale=float(1.0 + self.mass * u[0]),
            inertia_scale=float(1.0 + self.inertia * u[1]),
            wheel_radius_scale=float(1.0 + self.wheel_radius * u[2]),
            wheel_radius_asymmetry=float(self.wheel_radius_asymmetry * v[0]),
            motor_constant_right_scale=float(1.0 + self.motor_constant * v[1]),
            motor_constant_left_scale=float(1.0 + self.motor_constant * v[2]),
            resistance_right_scale=float(1.0 + self.resistance * v[3]),
            resistance_left_scale=float(1.0 + self.resistance * v[4]),
        )

    def draw_ground(self, rng: np.random.Generator, base: PerturbationFactors
                    ) -> PerturbationFactors:
        """``base`` (a draw, and the surface's ground) with the ground's variation drawn
        from ``rng`` after it; ``base`` itself if no ground range is set, so that the
        stream's other users see the same draws as before the ground existed."""
        if not self.varies_the_ground:
            return base
        u = rng.uniform(-1.0, 1.0, size=6)
        w = rng.uniform(-1.0, 1.0, size=MAX_WHEELS)
        return dataclasses.replace(
            base, friction_scale=float(base.friction_scale * (1.0 + self.friction * u[0])),
            wheel_friction=tuple(float(1.0 + self.wheel_friction * x) for x in w),
            lateral_friction=float(min(1.5, base.lateral_friction
                                       * (1.0 + self.lateral_friction * u[1]))),
            cornering_slip=float(base.cornering_slip * (1.0 + self.cornering_slip * u[2])),
            longitudinal_slip=float(base.longitudinal_slip  # a brush tyre's: as the above
                                    * (1.0 + self.cornering_slip * u[2])),
            com_offset=(float(self.com_xy * u[3]), float(self.com_xy * u[4]),
                        float(self.com_z * u[5])))


@dataclasses.dataclass(frozen=True)
class PerturbedRobot:
    model: mujoco.MjModel
    factors: PerturbationFactors


def perturbed_spec(factors: PerturbationFactors, model: Path | str | None = None,
                   timestep: float | None = None) -> mujoco.MjSpec:
    """An MjSpec of the robot with ``factors`` applied (see :class:`PerturbationFactors`),
    at physics step ``timestep`` (None: the MJCF's)."""
    return _applied(factors, load_spec(model, timestep), load_model(model))


def _applied(factors: PerturbationFactors, spec: mujoco.MjSpec,
             nominal: mujoco.MjModel, idx: RobotIndex | None = None,
             bodies: Sequence[str] | None = None) -> mujoco.MjSpec:
    """``spec`` (the robot's) with ``factors`` applied; ``nominal``: its compiled model,
    ``idx`` and ``bodies`` its index and :func:`robot_bodies` (None: found here)."""
    idx = RobotIndex.from_model(nominal) if idx is None else idx
    for name in robot_bodies(nominal) if bodies is None else bodies:
        body = spec.body(name)
        body.mass = body.mass * factors.mass_scale
        body.inertia = np.asarray(body.inertia) * factors.inertia_scale
    chassis = spec.body(CHASSIS)
    r0 = None
    right = {idx.wheels[i] for i in idx.right}
    for w in idx.wheels:
        scale = factors.wheel_radius_scale * ((1.0 + factors.wheel_radius_asymmetry)
                                              if w in right else 1.0)
        for suffix in ("tyre", "visual"):
            geom = spec.geom(f"wheel_{w}_{suffix}")
            if geom is None:  # the visual geom is optional
                continue
            size = np.array(geom.size)
            if suffix == "tyre":
                r0 = float(size[0])
            size[0] *= scale
            geom.size = size
    # The wheel axles sit at the chassis origin height, so the chassis must start at the
    # (scaled) wheel radius for the tyres to touch the floor, neither floating nor buried;
    # with an asymmetry, at the mean of the two sides' radii.
    pos = np.array(chassis.pos)
    pos[2] = pos[2] - r0 + r0 * factors.wheel_radius_scale * (
        1.0 + 0.5 * factors.wheel_radius_asymmetry)
    chassis.pos = pos
    _scale_motors(spec, nominal, idx, factors)
    if not factors.on_the_models_ground:
        from ddmr_mj.model.ground import apply

        apply(spec, nominal, idx, factors)
    return spec


def _scale_motors(spec: mujoco.MjSpec, nominal: mujoco.MjModel, idx: RobotIndex,
                  factors: PerturbationFactors) -> None:
    sides = ((idx.right, factors.motor_constant_right_scale, factors.resistance_right_scale),
             (idx.left, factors.motor_constant_left_scale, factors.resistance_left_scale))
    for wheels, k_scale, r_scale in sides:
        if k_scale == 1.0 and r_scale == 1.0:
            continue
        for i in wheels:
            act = spec.actuator(nominal.actuator(int(idx.actuator[i])).name)
            if act.gaintype != mujoco.mjtGain.mjGAIN_DCMOTOR:
                raise ValueError(f"actuator {act.name} is not a dcmotor: the motor constant "
                                 f"and resistance factors need one")
            gain = np.array(act.gainprm)
            gain[0] *= r_scale  # dcmotor: R in gainprm[0], K in gainprm[1]
            gain[1] *= k_scale
            act.gainprm = gain


def perturb(factors: PerturbationFactors, model: Path | str | None = None,
            timestep: float | None = None) -> PerturbedRobot:
    """Compile the robot (``model``: its MJCF, default the HBE-RoboCar) with ``factors``
    applied, at physics step ``timestep`` (None: the MJCF's); returns the model with its
    factors."""
    if not isinstance(factors, PerturbationFactors):
        raise TypeError("factors must be a PerturbationFactors")
    if factors.is_nominal:
        return PerturbedRobot(load_model(model, timestep), factors)
    return PerturbedRobot(perturbed_spec(factors, model, timestep).compile(), factors)


def perturb_many(factors: Sequence[PerturbationFactors], model: Path | str | None = None,
                 timestep: float | None = None) -> list[PerturbedRobot]:
    """:func:`perturb` of each of ``factors`` (the same models), the nominal robot compiled
    once for all of them. (Each reads its own spec: ``MjSpec.copy`` drops an engine plugin's
    instance, the explicit tyre, in MuJoCo 4.2.)"""
    if not all(isinstance(f, PerturbationFactors) for f in factors):
        raise TypeError("factors must be PerturbationFactors")
    if all(f.is_nominal for f in factors):
        return [perturb(f, model, timestep) for f in factors]
    nominal = load_model(model)
    idx, bodies, make = RobotIndex.from_model(nominal), robot_bodies(nominal), spec_maker(
        model, timestep)
    return [perturb(f, model, timestep) if f.is_nominal else PerturbedRobot(
        _applied(f, make(), nominal, idx, bodies).compile(), f) for f in factors]


# ------------------------------------------------------------------- seeded random streams


@dataclasses.dataclass(frozen=True)
class SeedStreams:
    """Independent generators for one run, all derived from one seed.

    ``numpy.random.SeedSequence(seed).spawn(4)`` gives the perturbation, disturbance and
    sensor streams, and the stream of the IMU unit's constant errors (its scale factors,
    misalignment and residual biases), so that switching one off does not shift the
    others, and so that a robot's IMU is the same unit however long it runs (its constants
    do not come after the run's white noise in one stream). The first three children are
    those ``spawn(3)`` gives.
    """

    perturbation: np.random.Generator
    disturbance: np.random.Generator
    sensors: np.random.Generator
    imu: np.random.Generator

    @classmethod
    def from_seed(cls, seed: int) -> SeedStreams:
        return cls._of(np.random.SeedSequence(_checked_seed(seed)))

    @classmethod
    def for_calibration(cls, seed: int) -> SeedStreams:
        """The streams of the calibration's robot number ``seed``: a seed sequence whose
        entropy, ``(CALIBRATION_ENTROPY, seed)``, no study's robot has (a study's robot
        ``s`` has the entropy ``s``), so no calibration draw is any scored robot's."""
        return cls._of(np.random.SeedSequence([CALIBRATION_ENTROPY, _checked_seed(seed)]))

    @classmethod
    def _of(cls, seq: np.random.SeedSequence) -> SeedStreams:
        return cls(*(np.random.Generator(np.random.PCG64(c)) for c in seq.spawn(4)))


#: The first word of every calibration stream's entropy (``SeedStreams.for_calibration``).
CALIBRATION_ENTROPY = 0xCA1B


def _checked_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)
