"""Adapt a published MJCF to the naming convention, through ``MjSpec``, from its robot file.

A robot file ``<model>.robot.toml`` beside the MJCF (see :mod:`ddmr_mj.names`) may hold:

``[rename]``
    ``"name in the file" = "name in the convention"``, for any body, joint, geom, site,
    actuator or sensor (e.g. ``base_link = "chassis"``, ``left_wheel = "wheel_l_joint"``).
``[dcmotor]``
    ``gear``, ``resistance`` (ohm), ``motorconst`` (N m/A = V s/rad), ``armature`` (motor-side
    rotor inertia, kg m^2) and ``voltage`` (the symmetric ctrlrange, V): every actuator on
    a wheel joint is deleted and a ``<dcmotor>`` with these parameters, named
    ``motor_<w>``, drives the wheel instead (a velocity servo or a plain motor would not
    take the low-level LQR's voltages).
``[encoder]``
    ``counts_per_motor_rev``: the encoder resolution, if the MJCF has no such numeric.
``[source]``
    free text: where the numbers come from (not read by the code).

Missing ``point_A`` and ``imu`` sites (at the chassis origin), IMU sensors and wheel
encoders are added. The result is only ever built in memory; the file is never edited.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco

from ddmr_mj.exits import UsageError
from ddmr_mj.names import ACCEL, CHASSIS, ENCODER_NUMERIC, GYRO, IMU_SITE, POINT_A, WHEEL_JOINT

DCMOTOR_KEYS = ("gear", "resistance", "motorconst", "armature", "voltage")


def _finder(spec: mujoco.MjSpec):
    kinds = ("body", "joint", "geom", "site", "actuator", "sensor")
    return lambda name: next((el for kind in kinds if (el := getattr(spec, kind)(name))
                              is not None), None)


def adapt_spec(spec: mujoco.MjSpec, doc: dict, where: Path) -> None:
    """Apply a robot file's ``doc`` to ``spec`` in place; a bad entry is a UsageError."""
    find = _finder(spec)
    for old, new in doc.get("rename", {}).items():
        el = find(old)
        if el is None:
            raise UsageError(f"robot file {where}: [rename] {old!r} is not an element of "
                             f"the model")
        el.name = str(new)
    renamed = {str(k): str(v) for k, v in doc.get("rename", {}).items()}
    for act in spec.actuators:  # references by name follow the rename
        act.target = renamed.get(act.target, act.target)
    for sensor in spec.sensors:
        sensor.objname = renamed.get(sensor.objname, sensor.objname)
    chassis = spec.body(CHASSIS)
    if chassis is None:
        raise UsageError(f"robot file {where}: the model has no body {CHASSIS!r}; add it "
                         f"to [rename]")
    for site in (POINT_A, IMU_SITE):
        if spec.site(site) is None:
            chassis.add_site(name=site, pos=[0.0, 0.0, 0.0], size=[0.005, 0.005, 0.005])
    wheels = [m.group(1) for j in spec.joints if (m := WHEEL_JOINT.match(j.name))]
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
    counts = doc.get("encoder", {}).get("counts_per_motor_rev")
    if counts is not None:
        if spec.numeric(ENCODER_NUMERIC) is not None:
            raise UsageError(f"robot file {where}: [encoder] counts_per_motor_rev is also "
                             f"in the MJCF; keep one")
        if isinstance(counts, bool) or not isinstance(counts, int) or counts <= 0:
            raise UsageError(f"robot file {where}: [encoder] counts_per_motor_rev must be "
                             f"a positive integer, got {counts!r}")
        spec.add_numeric(name=ENCODER_NUMERIC, data=[float(counts)])


def _replace_actuators(spec: mujoco.MjSpec, motor: dict, wheels: list[str], where) -> None:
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
