"""The ground: the floors a robot can run on (``--surface``), each a tyre friction and an
anisotropy, and how a robot's ground factors reach its MJCF (:func:`apply`).

A surface is the ground under the simulated robot only: the controllers and the filter
keep the calibration of the robot's own MJCF (its "model" ground), so that a run on
another surface is a run on a floor the filter was not tuned on. Each number is an
assumption with its source in docs/ground_truth.md, "The ground":

- the friction is rubber's dynamic friction on the floor, within the ranges handbooks and
  robot teams report (concrete 0.6-0.8 for rubber; FRC robots' measured wheel friction
  on carpet 1.3-1.8 for high-grip treads and 0.2 for hard ones, so carpet is the least
  certain);
- ``lateral_friction`` is the ratio of a tyre's friction across its heading to along it:
  the FRC team 1640's incline tests measured 0.73 for one tread on polycarbonate and 0.97
  on carpet (DEWBOT VIII, 2011);
- ``cornering_slip`` is the slip angle below which the lateral force is linear (the brush
  tyre's linear region): a passenger tyre's cornering coefficient of about 0.15 per
  degree at a friction of 0.9 gives 0.1 rad; a carpet's pile is more compliant;
- ``longitudinal_slip`` is the slip ratio below which the longitudinal force is linear:
  the cornering slip's value, since a brush tyre's longitudinal stiffness (per unit slip
  ratio) equals its cornering stiffness (per radian; Pacejka, *Tire and Vehicle
  Dynamics*, the brush model), so that both slips scale with the wheel's speed and the
  steady skid does not depend on it.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from ddmr_mj.core.exits import UsageError


@dataclasses.dataclass(frozen=True)
class Surface:
    friction: float | None  # None: the MJCF's own
    lateral_friction: float = 1.0
    cornering_slip: float = 0.0
    longitudinal_slip: float = 0.0
    about: str = ""


#: The floors, "model" (the MJCF's own ground, isotropic) first: the default.
SURFACES = {
    "model": Surface(None, about="the robot's MJCF: its tyre friction, isotropic"),
    "tile": Surface(0.6, 0.85, 0.10, 0.10, "glazed tile: lower friction, a stiff tyre"),
    "concrete": Surface(0.75, 0.9, 0.10, 0.10, "sealed concrete"),
    "carpet": Surface(1.0, 0.97, 0.25, 0.25,
                      "low-pile carpet: high friction, a compliant pile"),
}
DEFAULT = "model"


def surface(name: str) -> Surface:
    try:
        return SURFACES[name]
    except KeyError:
        raise UsageError(f"unknown surface {name!r}; known: {', '.join(SURFACES)}") from None


def on(name: str, factors):
    """``factors`` (a PerturbationFactors) on the surface ``name``: its friction,
    anisotropy, cornering and longitudinal slip replace the factors' base ones."""
    s = surface(name)
    if name == DEFAULT:
        return factors
    return dataclasses.replace(factors, tyre_friction=s.friction,
                               lateral_friction=s.lateral_friction,
                               cornering_slip=s.cornering_slip,
                               longitudinal_slip=s.longitudinal_slip)


def apply(spec: mujoco.MjSpec, nominal: mujoco.MjModel, idx, f) -> None:
    """The ground of ``f`` (a PerturbationFactors) applied to ``spec``: the tyres'
    friction, the explicit tyre's anisotropy, the chassis's centre of mass; ``nominal`` and
    ``idx`` (a RobotIndex) are the unperturbed robot's."""
    from ddmr_mj.model.robot import CHASSIS
    from ddmr_mj.model.tyre_plugin import PLUGIN

    if f.wheel_friction and len(f.wheel_friction) < len(idx.wheels):
        raise UsageError(f"wheel_friction has {len(f.wheel_friction)} factors for "
                         f"{len(idx.wheels)} wheels")
    for i, w in enumerate(idx.wheels):
        geom = spec.geom(f"wheel_{w}_tyre")
        friction = np.array(geom.friction)
        mu = friction[0] if f.tyre_friction is None else f.tyre_friction
        friction[0] = mu * f.friction_scale * (f.wheel_friction[i] if f.wheel_friction
                                               else 1.0)
        geom.friction = friction
    if f.lateral_friction != 1.0 or f.cornering_slip != 0.0 or f.longitudinal_slip != 0.0:
        plugins = [p for p in spec.plugins if p.plugin_name == PLUGIN]
        if not plugins:
            raise UsageError("an anisotropic floor (a --surface other than model, or "
                             "lateral_friction, cornering_slip, longitudinal_slip) needs the "
                             "explicit tyre; "
                             "the robot is on MuJoCo's contact: choose the shipped robot's "
                             "name without _contact, or make one with ddmr-mj tyre")
        config = dict(plugins[0].config)
        if f.lateral_friction != 1.0:
            config["lateral_friction"] = repr(float(f.lateral_friction))
        if f.cornering_slip != 0.0:
            config["cornering_slip"] = repr(float(f.cornering_slip))
        if f.longitudinal_slip != 0.0:
            config["longitudinal_slip"] = repr(float(f.longitudinal_slip))
        plugins[0].config = config
    if any(f.com_offset):
        xy = np.abs(nominal.body_pos[[nominal.body(f"wheel_{w}").id for w in idx.wheels]])
        scale = (xy[:, 0].max() or xy[:, 1].max(), xy[:, 1].max(),
                 float(nominal.geom(f"wheel_{idx.wheels[0]}_tyre").size[0]))
        chassis = spec.body(CHASSIS)
        chassis.ipos = np.asarray(chassis.ipos) + np.multiply(f.com_offset, scale)
