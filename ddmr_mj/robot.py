"""A robot's MJCF: where it is, the names the code relies on, and its nominal parameters.

This module is the single source of truth for a robot's physical numbers. Nominal
parameters are read from the compiled :class:`mujoco.MjModel` (never typed in again);
identified quantities come from the calibration file beside the MJCF
(:mod:`ddmr_mj.calibration`). The default robot is the HBE-RoboCar,
``models/hbe_robocar.xml``; any other is given by the path of its MJCF (``--model PATH``,
``RunConfig.model``).

Naming convention (docs/robots.md), looked up once per model by :class:`RobotIndex`:

* body ``chassis`` with a free joint ``root``, a site ``point_A`` (the paper's point A)
  and a site ``imu`` carrying the sensors ``imu_gyro`` and ``imu_accel``;
* per driven wheel ``<w>``: body ``wheel_<w>``, hinge ``wheel_<w>_joint``, collision geom
  ``wheel_<w>_tyre`` (its ``size[0]`` is the radius), optional ``wheel_<w>_visual``,
  actuator ``motor_<w>`` (a ``<dcmotor>``) and encoder ``enc_<w>`` (``jointpos``);
* two wheels (a differential drive) or four (a skid-steer); a wheel's side is the sign of
  its body's y (left positive). Other bodies (casters) may hang from the chassis.

A model that does not follow the convention can be adapted without editing it, by a robot
file ``<model>.robot.toml`` beside it: ``[rename]`` maps its names to the convention's,
missing sites and sensors are added, and ``[dcmotor]`` replaces its wheel actuators (velocity
servos, plain motors) with ``<dcmotor>``s of stated parameters, all through ``MjSpec``.
The encoder resolution is the MJCF's ``<numeric name="encoder_counts_per_motor_rev">`` or
the robot file's ``[encoder] counts_per_motor_rev``.

Side vectors are ordered ``(R, L)`` as in the paper's ``x = [V_R, V_L]``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import tomllib
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from ddmr_mj.exits import UsageError
from ddmr_mj.names import (
    ACCEL,
    CHASSIS,
    ENCODER_NUMERIC,
    GYRO,
    POINT_A,
    ROOT,
    WHEEL_JOINT,
)

DEFAULT_MODEL_FILE = "hbe_robocar.xml"
#: The source checkout's model directory, if this module runs from a checkout.
CHECKOUT_MODELS = Path(__file__).resolve().parent.parent / "models"
#: Robots shipped with the package: name -> MJCF file in ``models/``.
SHIPPED = {"hbe_robocar": "hbe_robocar.xml", "husky": "husky.xml",
           "ddmr_caster": "ddmr_caster.xml",
           # generated from hbe_robocar.xml by `ddmr-mj tyre` (ddmr_mj.tyre): the explicit tyre
           "hbe_robocar_tyre": "hbe_robocar_tyre.xml"}


def in_checkout() -> bool:
    """True when the package runs from a source checkout (its ``models/`` beside it)."""
    return (CHECKOUT_MODELS / DEFAULT_MODEL_FILE).is_file() and \
        (CHECKOUT_MODELS.parent / "pyproject.toml").is_file()


def models_dir() -> Path:
    """The checkout's ``models/`` when run from one (so that an edit to a model is never
    silently ignored), else the installed package data ``ddmr_mj.models``."""
    if in_checkout():
        return CHECKOUT_MODELS
    return Path(str(resources.files("ddmr_mj.models")))


def model_path(model: Path | str | None = None) -> Path:
    """The MJCF of ``model``: None for the HBE-RoboCar, a shipped robot's name, or a path."""
    if model is None:
        return models_dir() / DEFAULT_MODEL_FILE
    if str(model) in SHIPPED:
        return models_dir() / SHIPPED[str(model)]
    return Path(model)


def calibration_path(model: Path | str | None = None, timestep: float | None = None) -> Path:
    """The calibration file beside the MJCF: ``<stem>.calibration.json`` at the MJCF's own
    physics step (``timestep`` None, or equal to it), ``<stem>.dt<T>ms.calibration.json`` at
    another."""
    p = model_path(model)
    if timestep is None or timestep == load_model(model).opt.timestep:
        return p.with_name(p.stem + ".calibration.json")
    return p.with_name(f"{p.stem}.dt{timestep * 1e3:g}ms.calibration.json")


def robot_file_path(model: Path | str | None = None) -> Path:
    """The optional robot file beside the MJCF: ``<stem>.robot.toml``."""
    p = model_path(model)
    return p.with_name(p.stem + ".robot.toml")


def model_sha256(path: Path | str | None = None) -> str:
    """SHA-256 of the MJCF text (and of its robot file, if any): the calibration's key."""
    p = model_path(path)
    h = hashlib.sha256(p.read_bytes())
    extra = robot_file_path(p)
    if extra.is_file():
        h.update(b"\0robot.toml\0" + extra.read_bytes())
    return h.hexdigest()


def robot_file(model: Path | str | None = None) -> dict:
    """The robot file's contents ({} if there is none); malformed: a UsageError."""
    path = robot_file_path(model)
    if not path.is_file():
        return {}
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise UsageError(f"robot file {path} cannot be read: {exc}") from None
    unknown = set(doc) - {"rename", "dcmotor", "encoder", "source"}
    if unknown:
        raise UsageError(f"robot file {path}: unknown section [{sorted(unknown)[0]}]; "
                         f"known: rename, dcmotor, encoder, source")
    return doc


def _plugins_for(path: Path) -> None:
    """Register the engine plugins of ours that the MJCF at ``path`` declares (the
    explicit tyre, :mod:`ddmr_mj.tyre`); a model without them needs no C compiler."""
    from ddmr_mj import tyre_plugin

    if tyre_plugin.PLUGIN.encode() in path.read_bytes():
        tyre_plugin.ensure_loaded()


def load_spec(model: Path | str | None = None, timestep: float | None = None) -> mujoco.MjSpec:
    """The robot's MjSpec, adapted to the naming convention by its robot file; with
    ``timestep``, at that physics step (s) instead of the MJCF's."""
    path = model_path(model)
    if not path.is_file():
        raise UsageError(f"model {path} not found")
    _plugins_for(path)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        raise UsageError(f"model {path} cannot be loaded: {exc}") from None
    doc = robot_file(path)
    if doc:
        from ddmr_mj.adapt import adapt_spec

        adapt_spec(spec, doc, robot_file_path(path))
    if timestep is not None:
        spec.option.timestep = timestep
    return spec


def load_model(model: Path | str | None = None, timestep: float | None = None
               ) -> mujoco.MjModel:
    """Compile the nominal robot (at ``timestep``, if given, instead of the MJCF's step);
    a missing or malformed MJCF is a UsageError naming it."""
    path = model_path(model)
    if not path.is_file():
        raise UsageError(f"model {path} not found")
    _plugins_for(path)
    if robot_file_path(path).is_file() or timestep is not None:
        compiled = load_spec(path, timestep).compile()
    else:
        try:
            compiled = mujoco.MjModel.from_xml_path(str(path))
        except ValueError as exc:
            raise UsageError(f"model {path} cannot be loaded: {exc}") from None
    RobotIndex.from_model(compiled, path)  # the convention holds, or one clear line
    return compiled


def robot_bodies(model: mujoco.MjModel) -> list[str]:
    """Names of the chassis and every body below it, in body order (what a mass or inertia
    perturbation scales, and what the robot's mass and inertia sum over)."""
    root = model.body(CHASSIS).id
    return [model.body(b).name for b in range(model.nbody)
            if b == root or _descends(model, b, root)]


def _descends(model: mujoco.MjModel, b: int, root: int) -> bool:
    while b > 0:
        b = int(model.body_parentid[b])
        if b == root:
            return True
    return False


def encoder_counts_per_motor_rev(model: mujoco.MjModel) -> int:
    """The encoder resolution, from the MJCF's (or the robot file's) numeric."""
    try:
        return int(round(float(model.numeric(ENCODER_NUMERIC).data[0])))
    except KeyError:
        raise UsageError(f"the model has no <numeric name=\"{ENCODER_NUMERIC}\">, and its "
                         f"robot file gives no [encoder] counts_per_motor_rev") from None


@dataclasses.dataclass(frozen=True)
class RobotIndex:
    """MuJoCo ids and addresses, looked up by name once per model.

    ``wheels`` are the wheel ids ``<w>`` in joint order; ``right`` and ``left`` index into
    them; every per-wheel array is in ``wheels`` order.
    """

    wheels: tuple[str, ...]
    right: tuple[int, ...]
    left: tuple[int, ...]
    chassis_body: int
    root_qposadr: int
    root_dofadr: int
    wheel_qposadr: np.ndarray
    wheel_dofadr: np.ndarray
    actuator: np.ndarray  # actuator ids in wheel order
    gyro_adr: int
    accel_adr: int
    encoder_adr: np.ndarray  # sensordata addresses of the jointpos encoders

    @property
    def side_of_wheel(self) -> tuple[int, ...]:
        """Per wheel, 0 if it is on the right, 1 on the left: ``(u_R, u_L)[side]``."""
        return tuple(0 if i in self.right else 1 for i in range(len(self.wheels)))

    @classmethod
    def from_model(cls, model: mujoco.MjModel, path: Path | str | None = None) -> RobotIndex:
        where = f"model {path}" if path is not None else "the model"
        try:
            wheels = tuple(m.group(1) for j in range(model.njnt)
                           if (m := WHEEL_JOINT.match(model.joint(j).name)))
            joints = [model.joint(f"wheel_{w}_joint") for w in wheels]
            ys = [float(model.body(f"wheel_{w}").pos[1]) for w in wheels]
            root = model.joint(ROOT)
            idx = cls(
                wheels=wheels,
                right=tuple(i for i, y in enumerate(ys) if y < 0),
                left=tuple(i for i, y in enumerate(ys) if y > 0),
                chassis_body=model.body(CHASSIS).id,
                root_qposadr=int(root.qposadr[0]),
                root_dofadr=int(root.dofadr[0]),
                wheel_qposadr=np.array([int(j.qposadr[0]) for j in joints]),
                wheel_dofadr=np.array([int(j.dofadr[0]) for j in joints]),
                actuator=np.array([model.actuator(f"motor_{w}").id for w in wheels]),
                gyro_adr=int(model.sensor(GYRO).adr[0]),
                accel_adr=int(model.sensor(ACCEL).adr[0]),
                encoder_adr=np.array([int(model.sensor(f"enc_{w}").adr[0]) for w in wheels]),
            )
            model.site(POINT_A)
            for w in wheels:
                model.geom(f"wheel_{w}_tyre")
        except KeyError as exc:
            raise UsageError(f"{where} does not follow the naming convention "
                             f"(docs/robots.md): {exc}") from None
        if len(wheels) not in (2, 4) or len(idx.right) != len(idx.left):
            raise UsageError(f"{where} has {len(wheels)} wheel joints ({', '.join(wheels)}), "
                             f"{len(idx.right)} on the right (y < 0) and {len(idx.left)} on "
                             f"the left; it needs 2 or 4, half on each side")
        return idx


@dataclasses.dataclass(frozen=True)
class NominalParameters:
    """Nominal physical parameters, read from a compiled model (paper Table I).

    Attributes
    ----------
    mass : total robot mass M (kg): every body of the chassis subtree (wheels, casters).
    yaw_inertia : J, robot moment of inertia about the vertical axis through the centre of
        mass C (kg m^2), wheels included.
    wheel_radius : r (m).
    half_track : L (m), half the distance between the left and right wheel mid-planes.
    half_wheelbase : half the distance between front and rear axles (m).
    d : distance from the paper's point A to the centre of mass C (m), in the plane.
    gear : gear ratio N (wheel speed = motor speed / N).
    resistance : motor terminal resistance R (ohm).
    torque_constant : Kt (N m / A).
    emf_constant : Ke (V s / rad), motor side.
    rotor_inertia : motor-side rotor inertia (kg m^2); reflected to the wheel as N^2 times.
    wheel_inertia : wheel spin inertia about its axle (kg m^2), without the rotor.
    wheel_damping : viscous friction at the wheel joint (N m s / rad).
    voltage_limit : |u| bound (V), from the actuator ctrlrange.
    timestep : physics timestep (s).
    encoder_counts_per_wheel_rev : counts per motor revolution (the MJCF's numeric) x N.
    wheels_per_side : 2 for a skid-steer, 1 for a differential drive.
    """

    mass: float
    yaw_inertia: float
    wheel_radius: float
    half_track: float
    half_wheelbase: float
    d: float
    gear: float
    resistance: float
    torque_constant: float
    emf_constant: float
    rotor_inertia: float
    wheel_inertia: float
    wheel_damping: float
    voltage_limit: float
    timestep: float
    encoder_counts_per_wheel_rev: int
    wheels_per_side: int

    @property
    def reflected_wheel_inertia(self) -> float:
        """Wheel spin inertia plus rotor inertia reflected through the gear (kg m^2)."""
        return self.wheel_inertia + self.gear**2 * self.rotor_inertia

    @property
    def no_load_wheel_speed(self) -> float:
        """Wheel angular speed at the voltage limit with no load (rad/s)."""
        return self.voltage_limit / (self.emf_constant * self.gear)

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> NominalParameters:
        idx = RobotIndex.from_model(model)
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        bodies = [model.body(n).id for n in robot_bodies(model)]
        mass = float(sum(model.body_mass[b] for b in bodies))
        com = sum(model.body_mass[b] * data.xipos[b] for b in bodies) / mass
        # Yaw inertia about the vertical axis through the robot's centre of mass.
        jz = 0.0
        for b in bodies:
            rot = data.ximat[b].reshape(3, 3)
            inertia_world = rot @ np.diag(model.body_inertia[b]) @ rot.T
            dx, dy = data.xipos[b][:2] - com[:2]
            jz += inertia_world[2, 2] + model.body_mass[b] * (dx * dx + dy * dy)
        wheel_pos = np.array([model.body(f"wheel_{w}").pos for w in idx.wheels])
        tyre = model.geom(f"wheel_{idx.wheels[0]}_tyre")
        act = idx.actuator[0]
        gear = float(model.actuator_gear[act, 0])
        # dcmotor stores R in gainprm[0] and K in gainprm[1] (MuJoCo 4 XML reference,
        # actuator/dcmotor); with Kt == Ke the effective constant is K itself.
        resistance = float(model.actuator_gainprm[act, 0])
        k = float(model.actuator_gainprm[act, 1])
        wheel_body = model.body(f"wheel_{idx.wheels[0]}").id
        point_a = data.site_xpos[model.site(POINT_A).id]
        return cls(
            mass=mass,
            yaw_inertia=float(jz),
            wheel_radius=float(tyre.size[0]),
            half_track=float(np.mean(np.abs(wheel_pos[:, 1]))),
            half_wheelbase=float(np.mean(np.abs(wheel_pos[:, 0]))),
            d=float(np.hypot(*(com[:2] - point_a[:2]))),
            gear=gear,
            resistance=resistance,
            torque_constant=k,
            emf_constant=k,
            rotor_inertia=float(model.actuator_armature[act]),
            wheel_inertia=float(model.body_inertia[wheel_body][1]),
            wheel_damping=float(model.dof_damping[idx.wheel_dofadr[0]]),
            voltage_limit=float(model.actuator_ctrlrange[act, 1]),
            timestep=float(model.opt.timestep),
            encoder_counts_per_wheel_rev=int(round(encoder_counts_per_motor_rev(model) * gear)),
            wheels_per_side=len(idx.right),
        )


