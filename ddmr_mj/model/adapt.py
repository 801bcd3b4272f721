"""Adapt a published MJCF to the naming convention, through ``MjSpec``, from its robot file.

A robot file ``<model>.robot.toml`` beside the MJCF (see :mod:`ddmr_mj.core.naming`) may hold:

``[rename]``
    ``"name in the file" = "name in the convention"``, for any body, joint, geom, site,
    actuator or sensor (e.g. ``base_link = "chassis"``, ``left_wheel = "wheel_l_joint"``);
    a name two elements share (a joint and its geom, as published models often have) is
    renamed by kind, in ``[rename.joint]``, ``[rename.geom]``, ``[rename.body]``,
    ``[rename.site]``, ``[rename.actuator]`` or ``[rename.sensor]``. Every reference by
    name follows: actuators, sensors, lights, cameras, contact pairs and excludes,
    equality constraints, tendons' wraps. The chassis's free joint, if it has no name, is
    named ``root``.
``[dcmotor]``
    ``gear``, ``resistance`` (ohm), ``motorconst`` (N m/A = V s/rad), ``armature`` (motor-side
    rotor inertia, kg m^2) and ``voltage`` (the symmetric ctrlrange, V): every actuator on
    a wheel joint is deleted and a ``<dcmotor>`` with these parameters, named
    ``motor_<w>``, drives the wheel instead (a velocity servo or a plain motor would not
    take the low-level LQR's voltages). Or, from a gearmotor's datasheet (:func:`derive`):
    ``gear``, ``voltage``, ``no_load_speed_rpm`` and ``stall_torque_nm`` (both at the
    output shaft, at ``voltage``), and ``armature`` or ``mechanical_time_constant_s``; or
    from the robot's brochure (:func:`from_top_speed`): ``top_speed_mps`` and
    ``payload_kg`` in place of the speed and torque.
``[encoder]``
    ``counts_per_motor_rev``, or ``counts_per_wheel_rev`` (an encoder on the output shaft):
    the encoder resolution, if the MJCF has no such numeric.
``[caster]``
    ``bodies``: the bodies whose geoms touch the floor without friction (a ball or swivel
    caster, or a skid a URDF models as a box): ``condim = 1``, winning over the floor's.
``[tyre]``
    ``explicit = true`` puts the tyres on the explicit tyre
    (:func:`ddmr_mj.model.tyre_spec.explicit`) when the model is loaded, with
    ``deflection_m`` and ``slip_eps`` if given; a wheel's ellipsoid or mesh tyre is first
    replaced by its bounding cylinder, and said so.
``[source]``
    free text: where the numbers come from (not read by the code).

The chassis's frame is moved to the middle of its wheels if it is not there (the
package's point A), missing ``point_A`` and ``imu`` sites (at the chassis origin), IMU
sensors and wheel encoders are added; a wheel body without a
``wheel_<w>_tyre`` geom whose one colliding geom is unnamed (as a URDF's are) has it named
so. The result is only ever built in memory; the file is never edited.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco

from ddmr_mj.core.exits import UsageError, note_once
from ddmr_mj.core.naming import (
    ACCEL,
    CHASSIS,
    ENCODER_NUMERIC,
    GYRO,
    IMU_SITE,
    POINT_A,
    ROOT,
    WHEEL_JOINT,
)
from ddmr_mj.model.rename import follow, renames, tendon_wraps

DCMOTOR_KEYS = ("gear", "resistance", "motorconst", "armature", "voltage")
DATASHEET_KEYS = ("gear", "voltage", "no_load_speed_rpm", "stall_torque_nm")


#: The sections a robot file may have.
SECTIONS = ("rename", "dcmotor", "encoder", "tyre", "caster", "source")


def read_robot_file(path: Path) -> dict:
    """The robot file at ``path`` ({} if there is none); malformed: a UsageError."""
    import tomllib

    from ddmr_mj.core.files import read_input_text

    if not path.is_file():
        return {}
    try:
        doc = tomllib.loads(read_input_text(path, "robot file"))
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        raise UsageError(f"robot file {path} cannot be read: {exc}") from None
    unknown = set(doc) - set(SECTIONS)
    if unknown:
        raise UsageError(f"robot file {path}: unknown section [{sorted(unknown)[0]}]; "
                         f"known: {', '.join(SECTIONS)}")
    return doc


def derive(motor: dict) -> tuple[dict, str]:
    """``[dcmotor]`` from a datasheet: ``(the five DCMOTOR_KEYS, what was derived)``.

    An ideal DC motor behind a lossless gear of ratio N at voltage V: its no-load speed
    ``w0 N`` (motor side, rad/s) is ``V / K``, so ``K = V / (N w0)``; its stall current is
    ``tau_s / (N K)``, so ``R = V N K / tau_s``; its rotor inertia is ``armature``, or from
    the mechanical time constant ``tau_m = R J / K^2``, ``J = tau_m K^2 / R``. A real
    gearbox's losses make the derived K a little high and R a little low; the
    calibration measures the robot as it then is."""
    if "resistance" in motor or "motorconst" in motor:
        return motor, ""
    extra = set(motor) - {*DATASHEET_KEYS, "armature", "mechanical_time_constant_s"}
    missing = set(DATASHEET_KEYS) - set(motor)
    if extra or missing or ("armature" in motor) == ("mechanical_time_constant_s" in motor):
        what = (f"unknown {sorted(extra)[0]}" if extra else f"missing {sorted(missing)[0]}"
                if missing else "one of armature or mechanical_time_constant_s")
        raise ValueError(f"[dcmotor] from a datasheet needs {', '.join(DATASHEET_KEYS)} and "
                         f"armature or mechanical_time_constant_s ({what})")
    for key, value in motor.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                math.isfinite(value) and value > 0):
            raise ValueError(f"[dcmotor] {key} must be a positive number, got {value!r}")
    n, v = float(motor["gear"]), float(motor["voltage"])
    k = v / (n * float(motor["no_load_speed_rpm"]) * math.pi / 30.0)
    r = v * n * k / float(motor["stall_torque_nm"])
    tau_m = motor.get("mechanical_time_constant_s")
    j = float(motor["armature"]) if tau_m is None else float(tau_m) * k * k / r
    note = (f"from the datasheet: motorconst {k:.6g} V s/rad, resistance {r:.6g} ohm, "
            f"armature {j:.3g} kg m^2"
            + ("" if tau_m is None else f" (mechanical time constant {tau_m:g} s)"))
    return {"gear": n, "resistance": r, "motorconst": k, "armature": j, "voltage": v}, note


TOP_SPEED_KEYS = ("top_speed_mps", "payload_kg")


def from_top_speed(motor: dict, mass: float, radius: float, wheels: int,
                   gravity: float = 9.81) -> dict:
    """``[dcmotor]`` from the robot's brochure, as the datasheet :func:`derive` takes: the
    top speed ``top_speed_mps`` at ``voltage`` is the wheels' no-load speed, and each
    motor's stall torque skids its wheel under its share of the loaded robot (``mass`` kg
    plus ``payload_kg``) on a floor of friction 1, ``(M + payload) g r / wheels`` (assumed:
    a skid-steer's motors are sized to turn it in place loaded)."""
    for key in TOP_SPEED_KEYS:
        value = motor.get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                math.isfinite(value) and value >= (0 if key == "payload_kg" else 1e-9)):
            kind = "number >= 0" if key == "payload_kg" else "positive number"
            raise ValueError(f"[dcmotor] {key} must be a {kind}, got {value!r}")
    rest = {k: v for k, v in motor.items() if k not in TOP_SPEED_KEYS}
    load = (mass + float(motor["payload_kg"])) * gravity
    return {**rest, "no_load_speed_rpm": float(motor["top_speed_mps"]) / radius * 30 / math.pi,
            "stall_torque_nm": load * radius / wheels}


def adapt_spec(spec: mujoco.MjSpec, doc: dict, where: Path) -> None:
    """Apply a robot file's ``doc`` to ``spec`` in place; a bad entry is a UsageError."""
    _drop_missing_meshes(spec, where)
    wraps = tendon_wraps(spec)
    follow(spec, renames(spec, doc.get("rename", {}), where), wraps)
    chassis = spec.body(CHASSIS)
    if chassis is None:
        raise UsageError(f"robot file {where}: the model has no body {CHASSIS!r}; add it "
                         f"to [rename]")
    free = [j for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_FREE
            and j.parent.name == CHASSIS]
    if free and not free[0].name and spec.joint(ROOT) is None:
        free[0].name = ROOT  # published models often leave it unnamed
    wheels = [m.group(1) for j in spec.joints if (m := WHEEL_JOINT.match(j.name))]
    _centre_chassis(spec, chassis, wheels, where)
    for site in (POINT_A, IMU_SITE):
        if spec.site(site) is None:
            chassis.add_site(name=site, pos=[0.0, 0.0, 0.0], size=[0.005, 0.005, 0.005])
    for w in wheels:
        body = spec.body(f"wheel_{w}")
        solid = [g for g in (body.geoms if body is not None else [])
                 if g.contype or g.conaffinity]
        if spec.geom(f"wheel_{w}_tyre") is None and len(solid) == 1 and not solid[0].name:
            solid[0].name = f"wheel_{w}_tyre"
    _casters(spec, doc.get("caster", {}), where)
    if "dcmotor" in doc:
        _replace_actuators(spec, doc["dcmotor"], wheels, where)
    if spec.sensor(GYRO) is None:
        spec.add_sensor(name=GYRO, type=mujoco.mjtSensor.mjSENS_GYRO,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=IMU_SITE)
    if spec.sensor(ACCEL) is None:
        spec.add_sensor(name=ACCEL, type=mujoco.mjtSensor.mjSENS_ACCELEROMETER,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=IMU_SITE)
    for w in wheels:
        if spec.sensor(f"enc_{w}") is None:
            spec.add_sensor(name=f"enc_{w}", type=mujoco.mjtSensor.mjSENS_JOINTPOS,
                            objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=f"wheel_{w}_joint")
    _encoder(spec, doc.get("encoder", {}), wheels, where)


def _centre_chassis(spec: mujoco.MjSpec, chassis, wheels: list[str], where: Path) -> None:
    """The chassis's frame moved, in the plane, to the middle of its wheels, every element
    on it moved back by as much (the physics is the same), with one line on stderr: the
    package takes the chassis origin as the paper's point A, the kinematic centre, where
    the manoeuvres, the filters and the truth all measure the robot."""
    import numpy as np

    bodies = [f"wheel_{w}" for w in wheels if spec.body(f"wheel_{w}") is not None]
    if not bodies:
        return
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    c = model.body(CHASSIS).id
    rel = np.mean([data.xpos[model.body(b).id] for b in bodies], axis=0) - data.xpos[c]
    delta = data.xmat[c].reshape(3, 3).T @ rel
    delta[2] = 0.0
    if np.hypot(*delta[:2]) < 1e-9:
        return
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, model.body_quat[c])
    chassis.pos = (np.asarray(chassis.pos) + rot.reshape(3, 3) @ delta).tolist()
    for el in [*chassis.geoms, *chassis.sites, *chassis.bodies, *chassis.lights,
               *chassis.cameras, *chassis.frames, *chassis.joints]:
        if getattr(el, "frame", None) is None:
            el.pos = (np.asarray(el.pos) - delta).tolist()
    if chassis.explicitinertial:
        chassis.ipos = (np.asarray(chassis.ipos) - delta).tolist()
    note_once(f"note: robot file {where}: the chassis's frame is moved "
              f"{100 * np.hypot(*delta[:2]):.1f} cm, to the middle of its wheels (the "
              "package's point A, where the robot is measured); the physics is the same")


def _drop_missing_meshes(spec: mujoco.MjSpec, where: Path) -> None:
    """Each mesh whose file is not there (a collection's binary meshes, not fetched) taken
    out: a geom of it with a stated mass becomes a point of that mass (its own inertia
    lost), one without (its mass from the mesh's volume) is dropped; one line says so."""
    base = Path(spec.modelfiledir or where.parent) / (spec.meshdir or "")
    missing = {m.name or Path(m.file).stem: m for m in spec.meshes
               if m.file and not (base / m.file).is_file()}
    if not missing:
        return
    kept, dropped = 0.0, 0
    for g in list(spec.geoms):
        if g.type != mujoco.mjtGeom.mjGEOM_MESH or g.meshname not in missing:
            continue
        if g.mass == g.mass and g.mass > 0:  # a stated mass: kept at the geom's place
            g.type, g.meshname, g.size = mujoco.mjtGeom.mjGEOM_SPHERE, "", [1e-3, 0, 0]
            g.contype, g.conaffinity = 0, 0
            kept += g.mass
        else:
            spec.delete(g)
            dropped += 1
    for m in missing.values():
        spec.delete(m)
    note_once(f"note: robot file {where}: {len(missing)} mesh file(s) not found; {dropped} "
              f"geom(s) of them dropped with their mass, {kept:.3g} kg of stated masses kept "
              "as points")


def _encoder(spec: mujoco.MjSpec, table: dict, wheels: list[str], where: Path) -> None:
    """``[encoder]``: counts per motor turn, or per wheel turn (an output-shaft encoder, as
    a smart servo's), into the model's numeric (counts per motor turn, a float)."""
    given = {k: table[k] for k in ("counts_per_motor_rev", "counts_per_wheel_rev")
             if k in table}
    if not given:
        return
    if spec.numeric(ENCODER_NUMERIC) is not None or len(given) > 1:
        raise UsageError(f"robot file {where}: [encoder] gives the resolution "
                         f"{'twice' if len(given) > 1 else 'and the MJCF has it too'}; "
                         "keep one")
    (key, counts), = given.items()
    if isinstance(counts, bool) or not isinstance(counts, int) or counts <= 0:
        raise UsageError(f"robot file {where}: [encoder] {key} must be a positive integer, "
                         f"got {counts!r}")
    act = spec.actuator(f"motor_{wheels[0]}") if wheels else None
    if key == "counts_per_wheel_rev" and act is None:
        raise UsageError(f"robot file {where}: [encoder] counts_per_wheel_rev needs the "
                         "wheels' motors (their gear)")
    per_motor = counts if key == "counts_per_motor_rev" else counts / float(act.gear[0])
    spec.add_numeric(name=ENCODER_NUMERIC, data=[float(per_motor)])


def _replace_actuators(spec: mujoco.MjSpec, motor: dict, wheels: list[str], where) -> None:
    try:
        if set(TOP_SPEED_KEYS) & set(motor):
            from ddmr_mj.model.tyre_spec import robot_mass

            if not wheels or spec.geom(f"wheel_{wheels[0]}_tyre") is None:
                raise ValueError("[dcmotor] top_speed_mps needs the wheels' tyres (their "
                                 "radius)")
            model = spec.compile()
            motor = from_top_speed(motor, robot_mass(model),
                                   float(model.geom(f"wheel_{wheels[0]}_tyre").size[0]),
                                   len(wheels), -float(model.opt.gravity[2]))
        motor = derive(motor)[0]
    except ValueError as exc:
        raise UsageError(f"robot file {where}: {exc}") from None
    unknown = set(motor) - set(DCMOTOR_KEYS)
    missing = set(DCMOTOR_KEYS) - set(motor)
    if unknown or missing:
        what = f"unknown {sorted(unknown)[0]}" if unknown else f"missing {sorted(missing)[0]}"
        raise UsageError(f"robot file {where}: [dcmotor] needs exactly "
                         f"{', '.join(DCMOTOR_KEYS)} ({what})")
    for key in DCMOTOR_KEYS:
        value = motor[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or value <= 0:
            raise UsageError(f"robot file {where}: [dcmotor] {key} must be a positive "
                             f"number, got {value!r}")
    joints = {f"wheel_{w}_joint" for w in wheels}
    for act in list(spec.actuators):
        if act.target in joints:
            spec.delete(act)
    for w in wheels:
        act = spec.add_actuator(name=f"motor_{w}", target=f"wheel_{w}_joint",
                                trntype=mujoco.mjtTrn.mjTRN_JOINT)
        k = float(motor["motorconst"])
        act.set_to_dcmotor(motorconst=[k, k], resistance=float(motor["resistance"]))
        act.gear[0] = float(motor["gear"])
        act.armature = float(motor["armature"])
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-float(motor["voltage"]), float(motor["voltage"])]


def lacks_floor(spec: mujoco.MjSpec) -> bool:
    """True for a model with no plane and no engine plugin (the explicit tyre is its own
    ground): collections keep the floor in a scene file."""
    return not spec.plugins and not any(g.type == mujoco.mjtGeom.mjGEOM_PLANE
                                        for g in spec.geoms)


def add_floor(spec: mujoco.MjSpec) -> bool:
    """Give a model that :func:`lacks_floor` the package's floor, a plane of friction 0.9
    (the HBE-RoboCar's), and a light; True if it did."""
    if not lacks_floor(spec):
        return False
    spec.worldbody.add_geom(name="ddmr_mj_floor", type=mujoco.mjtGeom.mjGEOM_PLANE,
                            size=[20.0, 20.0, 0.05], friction=[0.9, 0.005, 0.0001])
    spec.worldbody.add_light(name="ddmr_mj_light", pos=[0.0, 0.0, 3.0], dir=[0.0, 0.0, -1.0],
                             type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    return True


FLOOR_NOTE = ("note: {} has no floor; the package's (a plane, friction 0.9) and a light were "
              "added (put the robot in a scene of its own to choose them)")


def _casters(spec: mujoco.MjSpec, table, where: Path) -> None:
    """``[caster] bodies``: their geoms frictionless on the floor (condim 1, priority 1)."""
    names = table.get("bodies", []) if isinstance(table, dict) else None
    if not isinstance(names, list) or set(table) - {"bodies"}:
        raise UsageError(f"robot file {where}: [caster] takes bodies = [names of bodies]")
    for name in names:
        body = spec.body(name) if isinstance(name, str) else None
        if body is None:
            raise UsageError(f"robot file {where}: [caster] {name!r} is not a body of the "
                             "model")
        for g in body.geoms:
            g.condim, g.priority = 1, 1
