"""A robot's ``MjSpec`` on the explicit tyre (the ``ddmr_mj.tyre`` engine plugin, ``tyre.c``).

:func:`explicit` turns any robot's spec (tyres named by the convention, docs/robots.md)
into one on the explicit tyre: its tyres' MuJoCo contacts off and one plugin instance
applying the tyre forces, with a stiffness from a static deflection under each tyre's
share of the weight and critical damping. :func:`put_on_tyre` is a robot file's ``[tyre]``
section (:mod:`ddmr_mj.model.adapt`). The command that writes such a robot as an MJCF is
:mod:`ddmr_mj.model.tyre`.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from ddmr_mj.core.exits import UsageError, note_once
from ddmr_mj.core.naming import CHASSIS, WHEEL_JOINT, robot_bodies
from ddmr_mj.model.tyre_plugin import PLUGIN, ensure_loaded


def wheels_of(model: mujoco.MjModel) -> list[str]:
    """The wheel ids ``<w>`` of the ``wheel_<w>_joint`` hinges, in joint order."""
    return [m.group(1) for j in range(model.njnt)
            if (m := WHEEL_JOINT.match(model.joint(j).name))]


def robot_mass(model: mujoco.MjModel) -> float:
    """The chassis's and every body's below it, summed in body order (kg)."""
    return float(sum(model.body_mass[model.body(n).id] for n in robot_bodies(model)))


#: assumed: a small solid rubber tyre deflects about half a millimetre under its share of
#: the nominal robot's weight (the tyre's stiffness follows from it).
STATIC_DEFLECTION_M = 5e-4
#: assumed: slip speeds under about 2 cm/s are resisted in proportion (the tyre's creep);
#: with the wheels' reflected rotor inertia this keeps the explicit friction stable at a
#: 2 ms step.
SLIP_EPS = 0.02


def constants(model: mujoco.MjModel, deflection_m: float = STATIC_DEFLECTION_M
              ) -> tuple[float, float]:
    """The tyre's stiffness (N/m) and damping (N s/m) for the nominal ``model``: the
    stiffness that gives ``deflection_m`` under a tyre's share of the robot's weight, and
    critical damping of that share of its mass."""
    share = robot_mass(model) / len(wheels_of(model))
    k = share * -float(model.opt.gravity[2]) / deflection_m
    return k, 2.0 * math.sqrt(k * share)


#: The tyre shapes the plugin takes: a sphere touches the floor at one point; a cylinder at
#: the lowest points of its two rims, a capsule below its two ends, each with half the force.
TYRE_SHAPES = (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_CYLINDER,
               mujoco.mjtGeom.mjGEOM_CAPSULE)

#: The largest static deflection accepted, as a share of the tyre's radius (a car tyre
#: deflects about 10% of its section height, a small robot's rubber tyre far less).
MAX_DEFLECTION_SHARE = 0.2


def explicit(spec: mujoco.MjSpec, deflection_m: float = STATIC_DEFLECTION_M,
             slip_eps: float = SLIP_EPS, implicit: float | None = None) -> mujoco.MjSpec:
    """``spec`` (changed in place, and returned) with its tyres on the explicit tyre: each
    ``wheel_<w>_tyre`` geom's MuJoCo contacts off (``contype = conaffinity = 0``) and one
    ``ddmr_mj.tyre`` instance, ``tyres``, acting on all of them; with ``implicit`` (theta in
    (0, 1]) its forces are integrated by the linearised theta-method (tyre.c)."""
    if not (deflection_m > 0 and math.isfinite(deflection_m)):
        raise UsageError(f"--deflection must be a positive number of metres, not {deflection_m}")
    if not (slip_eps > 0 and math.isfinite(slip_eps)):
        raise UsageError(f"--slip-eps must be a positive speed in m/s, not {slip_eps}")
    if implicit is not None and not (0 < implicit <= 1):
        raise UsageError(f"--implicit must be a theta in (0, 1] (the trapezoid is 0.5, "
                         f"backward Euler 1), not {implicit}")
    if any(p.plugin_name == PLUGIN for p in spec.plugins):
        raise UsageError("the model is already on the explicit tyre")
    nominal = spec.compile()
    k, c = constants(nominal, deflection_m)
    names = [f"wheel_{w}_tyre" for w in wheels_of(nominal)]
    missing = [n for n in names if spec.geom(n) is None]
    if not names or missing or spec.body(CHASSIS) is None:
        raise UsageError("the explicit tyre needs a robot that follows the naming convention "
                         f"(docs/robots.md): {missing[0] if missing else 'no wheel joints'}"
                         if not names or missing else f"no body {CHASSIS!r}")
    for name in names:
        geom = spec.geom(name)
        if geom.type not in TYRE_SHAPES:
            raise UsageError(f"the explicit tyre needs sphere, cylinder or capsule tyres; "
                             f"{name} is none of them")
        if deflection_m > MAX_DEFLECTION_SHARE * float(geom.size[0]):
            raise UsageError(f"--deflection {deflection_m:g} m is more than "
                             f"{MAX_DEFLECTION_SHARE:.0%} of {name}'s radius "
                             f"({float(geom.size[0]):g} m): a tyre, not a spring")
        geom.contype, geom.conaffinity = 0, 0
    ensure_loaded()
    spec.activate_plugin(PLUGIN)
    plugin = spec.add_plugin(name="tyres", plugin_name=PLUGIN, active=True)
    plugin.config = {"tyres": " ".join(names), "stiffness": repr(k), "damping": repr(c),
                     "slip_eps": repr(float(slip_eps)),
                     **({} if implicit is None else {"implicit": repr(float(implicit))})}
    return spec


TYRE_KEYS = ("explicit", "deflection_m", "slip_eps")


def put_on_tyre(spec: mujoco.MjSpec, table, where: Path) -> None:
    """``[tyre]``: with ``explicit = true``, the robot on the explicit tyre, an ellipsoid or
    mesh tyre first replaced by its bounding cylinder (one line says which)."""
    if not isinstance(table, dict) or set(table) - set(TYRE_KEYS) or \
            not isinstance(table.get("explicit", False), bool):
        raise UsageError(f"robot file {where}: [tyre] takes explicit = true or false, and "
                         "optionally deflection_m and slip_eps (numbers)")
    if not table.get("explicit"):
        return
    opts = {}
    for key in ("deflection_m", "slip_eps"):
        value = table.get(key)
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise UsageError(f"robot file {where}: [tyre] {key} must be a number, got "
                             f"{value!r}")
        opts[key] = float(value)
    _cylinder_tyres(spec, where)
    if spec.option.timestep > TYRE_TIMESTEP:
        note_once(f"note: robot file {where}: the physics step is {TYRE_TIMESTEP * 1e3:g} "
                  f"ms, not the model's {spec.option.timestep * 1e3:g} ms: the explicit "
                  "tyre's fast modes need it")
        spec.option.timestep = TYRE_TIMESTEP
    explicit(spec, **opts)


#: The longest physics step a robot file's explicit tyre runs at (the tyre's yaw-slip mode
#: is about 1.1 ms on the HBE-RoboCar; docs/ground_truth.md).
TYRE_TIMESTEP = 1e-3


def _cylinder_tyres(spec: mujoco.MjSpec, where: Path) -> None:
    """Each ``wheel_<w>_tyre`` that is an ellipsoid or a mesh, replaced by the cylinder
    about its hinge's axis that bounds it; one line on stderr names them."""
    model = spec.compile()
    changed = []
    for w in wheels_of(model):
        geom = spec.geom(f"wheel_{w}_tyre")
        if geom is None or geom.type not in (mujoco.mjtGeom.mjGEOM_ELLIPSOID,
                                             mujoco.mjtGeom.mjGEOM_MESH):
            continue
        g, j = model.geom(geom.name), model.joint(f"wheel_{w}_joint")
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, g.quat)
        axis = rot.reshape(3, 3).T @ j.axis  # the hinge's axis in the geom's frame
        aabb = model.geom_aabb[g.id]  # a mesh's box about its centre, in the geom's frame
        half = g.size if geom.type == mujoco.mjtGeom.mjGEOM_ELLIPSOID else aabb[3:]
        k = int(np.argmax(np.abs(axis)))
        radius = float(max(half[i] for i in range(3) if i != k))
        centre = np.zeros(3) if geom.type == mujoco.mjtGeom.mjGEOM_ELLIPSOID else aabb[:3]
        turn = {0: [0.7071067811865476, 0.0, 0.7071067811865476, 0.0],
                1: [0.7071067811865476, -0.7071067811865476, 0.0, 0.0], 2: [1.0, 0, 0, 0]}[k]
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, g.quat, np.array(turn))
        pos = g.pos + rot.reshape(3, 3) @ centre
        geom.type, geom.size = mujoco.mjtGeom.mjGEOM_CYLINDER, [radius, float(half[k]), 0.0]
        geom.pos, geom.quat, geom.meshname = pos.tolist(), quat.tolist(), ""
        changed.append(f"{geom.name} (radius {radius:.4g} m)")
    if changed:
        note_once(f"note: robot file {where}: the explicit tyre takes {', '.join(changed)} "
                  "as the cylinder that bounds it")
