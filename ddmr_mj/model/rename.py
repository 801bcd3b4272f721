"""A robot file's ``[rename]``: elements renamed to the naming convention, in an ``MjSpec``,
and every reference to them by name following (:mod:`ddmr_mj.model.adapt` applies the rest).

A name under plain ``[rename]`` is looked up among bodies, joints, geoms, sites, actuators
and sensors; one two kinds share is renamed under ``[rename.<kind>]``. References follow:
actuators' targets and sites, sensors' objects, lights' and cameras' target bodies,
contact excludes and pairs, equality constraints, and tendons' wraps and their side sites
(a wrap's target name cannot be changed in an ``MjSpec``, so such a tendon is made
again). A robot inside a scene file, whose chassis is not named, is the one body with a
free joint.
"""

from __future__ import annotations

from pathlib import Path

import mujoco

from ddmr_mj.core.exits import UsageError
from ddmr_mj.core.naming import CHASSIS

KINDS = ("body", "joint", "geom", "site", "actuator", "sensor")
_OBJ = {mujoco.mjtObj.mjOBJ_BODY: "body", mujoco.mjtObj.mjOBJ_XBODY: "body",
        mujoco.mjtObj.mjOBJ_JOINT: "joint", mujoco.mjtObj.mjOBJ_GEOM: "geom",
        mujoco.mjtObj.mjOBJ_SITE: "site", mujoco.mjtObj.mjOBJ_ACTUATOR: "actuator"}
_TRN = {mujoco.mjtTrn.mjTRN_JOINT: "joint", mujoco.mjtTrn.mjTRN_JOINTINPARENT: "joint",
        mujoco.mjtTrn.mjTRN_SITE: "site", mujoco.mjtTrn.mjTRN_BODY: "body",
        mujoco.mjtTrn.mjTRN_SLIDERCRANK: "site"}
_EQ = {mujoco.mjtEq.mjEQ_JOINT: "joint", mujoco.mjtEq.mjEQ_CONNECT: "body",
       mujoco.mjtEq.mjEQ_WELD: "body"}


def renames(spec: mujoco.MjSpec, table, where: Path) -> dict[str, dict[str, str]]:
    """Apply ``[rename]``; returns each kind's ``{old: new}``."""
    if not isinstance(table, dict):
        raise UsageError(f"robot file {where}: [rename] must be a table")
    done: dict[str, dict[str, str]] = {k: {} for k in KINDS}
    for key, value in table.items():
        if isinstance(value, dict):
            if key not in KINDS:
                raise UsageError(f"robot file {where}: [rename.{key}] is not a kind; "
                                 f"choose from {', '.join(KINDS)}")
            pairs = [(key, old, new) for old, new in value.items()]
        else:
            found = [k for k in KINDS if getattr(spec, k)(key) is not None]
            if len(found) > 1:
                raise UsageError(f"robot file {where}: [rename] {key!r} names a "
                                 f"{found[0]} and a {found[1]}; rename it under "
                                 f"[rename.{found[0]}] or [rename.{found[1]}]")
            pairs = [(found[0] if found else None, key, value)]
        for kind, old, new in pairs:
            el = getattr(spec, kind)(old) if kind else None
            if el is None or not isinstance(new, str) or not new:
                what = f"a {kind}" if kind else "an element"
                raise UsageError(f"robot file {where}: [rename] {old!r} is not {what} of "
                                 f"the model" if el is None else f"robot file {where}: "
                                 f"[rename] {old!r} must be renamed to a name, got {new!r}")
            el.name = new
            done[kind][old] = new
    if spec.body(CHASSIS) is None:  # a robot in a scene: the one body with a free joint
        free = [b for b in spec.bodies
                if any(j.type == mujoco.mjtJoint.mjJNT_FREE for j in b.joints)]
        if len(free) != 1:
            names = ", ".join(repr(b.name) for b in free) or "none"
            raise UsageError(f"robot file {where}: the model has no body {CHASSIS!r} and "
                             f"{len(free)} free bodies ({names}); name the robot's in "
                             "[rename]")
        if free[0].name:
            done["body"][free[0].name] = CHASSIS
        free[0].name = CHASSIS
    return done


def follow(spec: mujoco.MjSpec, done: dict[str, dict[str, str]],
            wraps: dict[str, list[tuple]] | None = None) -> None:
    """Every reference by name to a renamed element, renamed too (``wraps``: the tendons'
    wraps as they were before, :func:`tendon_wraps`)."""
    def to(kind, name):
        return done.get(kind, {}).get(name, name) if kind else name

    for act in spec.actuators:
        act.target = to(_TRN.get(act.trntype), act.target)
        act.refsite, act.slidersite = to("site", act.refsite), to("site", act.slidersite)
    for s in spec.sensors:
        s.objname, s.refname = to(_OBJ.get(s.objtype), s.objname), to(_OBJ.get(s.reftype),
                                                                       s.refname)
    for el in (*spec.lights, *spec.cameras):
        el.targetbody = to("body", el.targetbody)
    for ex in spec.excludes:
        ex.bodyname1, ex.bodyname2 = to("body", ex.bodyname1), to("body", ex.bodyname2)
    for pair in spec.pairs:
        pair.geomname1, pair.geomname2 = to("geom", pair.geomname1), to("geom",
                                                                        pair.geomname2)
    for eq in spec.equalities:
        kind = _OBJ.get(eq.objtype) or _EQ.get(eq.type)
        eq.name1, eq.name2 = to(kind, eq.name1), to(kind, eq.name2)
    for name, path in (wraps or {}).items():
        kinds = {mujoco.mjtWrap.mjWRAP_JOINT: "joint", mujoco.mjtWrap.mjWRAP_SITE: "site",
                 mujoco.mjtWrap.mjWRAP_SPHERE: "geom", mujoco.mjtWrap.mjWRAP_CYLINDER: "geom"}
        new = [(k, to(kinds.get(k), n), coef, div, to("site", side) if side else side)
               for k, n, coef, div, side in path]
        if new != path:  # a wrap's target or a geom wrap's side site was renamed
            _rebuild_tendon(spec, spec.tendon(name), new)


#: A tendon's attributes, copied when it is rebuilt (its wraps keep their targets' old
#: names, which MjSpec gives no way to change).
_TENDON_ATTRS = ("actfrclimited", "actfrcrange", "armature", "damping", "frictionloss",
                 "group", "limited", "margin", "material", "range", "rgba", "solimp_friction",
                 "solimp_limit", "solref_friction", "solref_limit", "springlength",
                 "stiffness", "width")


def tendon_wraps(spec: mujoco.MjSpec) -> dict[str, list[tuple]]:
    """Each named tendon's wraps as ``(type, target name, coef, divisor, side site name)``,
    read before any rename (a wrap's target is not readable by name after one)."""
    return {t.name: [(w.type, w.target.name if w.target is not None else "", w.coef,
                      w.divisor, w.sidesite.name if w.sidesite is not None else "")
                     for w in t.path] for t in spec.tendons if t.name}


def _rebuild_tendon(spec: mujoco.MjSpec, old, wraps: list[tuple]) -> None:
    """``old`` deleted and made again with the same name and attributes, and ``wraps``
    (:func:`tendon_wraps`, with their targets' new names)."""
    attrs = {a: getattr(old, a) for a in _TENDON_ATTRS if hasattr(old, a)}
    name = old.name
    spec.delete(old)
    new = spec.add_tendon(name=name)
    for a, v in attrs.items():
        setattr(new, a, v)
    for kind, target, coef, divisor, side in wraps:
        if kind == mujoco.mjtWrap.mjWRAP_JOINT:
            new.wrap_joint(target, coef)
        elif kind == mujoco.mjtWrap.mjWRAP_SITE:
            new.wrap_site(target)
        elif kind == mujoco.mjtWrap.mjWRAP_PULLEY:
            new.wrap_pulley(divisor)
        else:
            new.wrap_geom(target, side)
