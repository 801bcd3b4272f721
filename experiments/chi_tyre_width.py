"""chi against turning radius with the HBE-RoboCar's tyres as spheres and as cylinders.

    python experiments/chi_tyre_width.py [--out experiments/figures/ground/tyre_width]

Issue 32, the first acceptance point (docs/ground_truth.md, "The ground"): what a tyre's
width does to chi's trend over the radius. The shipped robots' tyres are spheres, one
contact point each; a cylinder of the wheel's own visual size (radius 32.5 mm, width 26 mm)
touches at its two rims, whose different slips resist the wheel's spin about the vertical
(a turning-slip moment), which a point contact has no way to make. Each robot is the
hand-written source (``hbe_robocar_contact``) with its tyre geoms made spheres or
cylinders, put on the explicit tyre (``ddmr_mj.model.tyre_spec.explicit``), on the MJCF's
floor and on tile (``ddmr_mj.model.ground``); the same steady manoeuvres as
``chi_sweep.py`` (the turn in place, arcs of 2, 8 and 32 half tracks, at 15% and 30% of
top speed). Writes ``chi_tyre_width.json`` and ``chi_tyre_width.md``. About 20 s.
"""

from __future__ import annotations

import sys

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

import mujoco
import numpy as np

from ddmr_mj.model import ground, tyre_spec
from ddmr_mj.model.manoeuvres import CHI_GUESS, drive_steady
from ddmr_mj.model.perturbation import PerturbationFactors
from ddmr_mj.model.robot import NominalParameters, RobotIndex, load_spec
from ddmr_mj.model.tyre_plugin import PLUGIN
from ddmr_mj.study.script import StudyScript

RADII = (0.0, 2.0, 8.0, 32.0)  # half tracks; 0: the turn in place
SPEEDS = (0.15, 0.3)
SHAPES = ("sphere", "cylinder")
FLOORS = ("model", "tile")


def robot(shape: str, floor: str) -> mujoco.MjModel:
    spec = load_spec("hbe_robocar_contact")
    f = ground.on(floor, PerturbationFactors())
    for w in RobotIndex.from_model(spec.compile()).wheels:
        tyre, visual = spec.geom(f"wheel_{w}_tyre"), spec.geom(f"wheel_{w}_visual")
        if shape == "cylinder":  # the visual disc's size and orientation
            tyre.type = mujoco.mjtGeom.mjGEOM_CYLINDER
            tyre.size = np.array(visual.size)
            tyre.quat, tyre.alt = visual.quat, visual.alt
        if f.tyre_friction is not None:
            friction = np.array(tyre.friction)
            friction[0] = f.tyre_friction
            tyre.friction = friction
    tyre_spec.explicit(spec)
    plugin = next(p for p in spec.plugins if p.plugin_name == PLUGIN)
    config = dict(plugin.config)
    for key in ("lateral_friction", "cornering_slip", "longitudinal_slip"):
        if getattr(f, key) != getattr(PerturbationFactors(), key):
            config[key] = repr(float(getattr(f, key)))
    plugin.config = config
    return spec.compile()


def sweep(shape: str, floor: str) -> list[dict]:
    model = robot(shape, floor)
    p = NominalParameters.from_model(model)
    vmax = p.voltage_limit / (p.emf_constant * p.gear) * p.wheel_radius
    rows = []
    for share in SPEEDS:
        v = share * vmax
        for k in RADII:
            dv = v * CHI_GUESS / k if k else 0.0
            right, left = (v, -v) if k == 0 else (v + dv, v - dv)
            rows.append({"shape": shape, "surface": floor, "speed_share": share,
                         "radius_cmd_half_tracks": k,
                         "chi": drive_steady(model, right, left).ratio(p.half_track)})
    return rows


def table(rows: list[dict]) -> str:
    lines = ["| tyre | floor | speed (share of top) | chi in place | 2 / 8 / 32 half tracks | "
             "in place / widest | tightest / widest |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for shape in SHAPES:
        for floor in FLOORS:
            for share in SPEEDS:
                chi = {r["radius_cmd_half_tracks"]: r["chi"] for r in rows
                       if (r["shape"], r["surface"], r["speed_share"]) == (shape, floor, share)}
                lines.append(f"| {shape} | {floor} | {share:g} | {chi[0.0]:.4f} | "
                             f"{chi[2.0]:.4f} / {chi[8.0]:.4f} / {chi[32.0]:.4f} | "
                             f"{100 * (chi[0.0] / chi[32.0] - 1):+.2f}% | "
                             f"{100 * (chi[2.0] / chi[32.0] - 1):+.2f}% |")
    return "\n".join(lines) + "\n"


STUDY = StudyScript("chi_tyre_width", __doc__, threads=False,
                    out="experiments/figures/ground/tyre_width")


def main(argv=None) -> int:
    args = STUDY.parser().parse_args(argv)
    STUDY.check(args)
    rows = [r for shape in SHAPES for floor in FLOORS for r in sweep(shape, floor)]
    with exits.deferred():
        STUDY.publish(args, rows, table(rows), indent=1)
    return exits.OK


if __name__ == "__main__":
    sys.exit(exits.run_main(lambda: main(sys.argv[1:])))
