"""chi against turning radius with the HBE-RoboCar's tyres as spheres and as cylinders.

    python experiments/chi_tyre_width.py [--out experiments/figures/ground/tyre_width]

Issue 32, the first acceptance point (docs/ground_truth.md, "The ground"): what a tyre's
width does to chi's trend over the radius. The shipped robots' tyres are spheres, one
contact point each; a cylinder of the wheel's own visual size (radius 32.5 mm, width 26 mm)
touches at its two rims, whose different slips resist the wheel's spin about the vertical
(a turning-slip moment), which a point contact has no way to make. Each robot is the
hand-written source (``hbe_robocar_contact``) with its tyre geoms made spheres or
cylinders, put on the explicit tyre (``ddmr_mj.model.tyre_spec.explicit``), on the MJCF's
floor and on tile (``ddmr_mj.model.ground``); ``chi_sweep.py``'s own manoeuvres on its
``--quick`` grid (the turn in place, arcs of 2, 8 and 32 half tracks, at 15% and 30% of
top speed). Writes ``chi_tyre_width.json`` and ``chi_tyre_width.md``. About 20 s.
"""

from __future__ import annotations

import sys

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

import importlib.util
from pathlib import Path

import mujoco
import numpy as np

from ddmr_mj.model import ground, tyre_spec
from ddmr_mj.model.perturbation import PerturbationFactors
from ddmr_mj.model.robot import RobotIndex, load_spec
from ddmr_mj.study.script import StudyScript

# the sweep's grid and manoeuvres (experiments/chi_sweep.py), loaded beside this file
_spec = importlib.util.spec_from_file_location("chi_sweep", Path(__file__).with_name(
    "chi_sweep.py"))
CHI_SWEEP = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(CHI_SWEEP)
SPEEDS = CHI_SWEEP.SPEEDS[:2]

SHAPES = ("sphere", "cylinder")
FLOORS = ("model", "tile")


def robot(shape: str, floor: str) -> mujoco.MjModel:
    spec = load_spec("hbe_robocar_contact")
    nominal = spec.compile()
    idx = RobotIndex.from_model(nominal)
    if shape == "cylinder":
        for w in idx.wheels:  # the visual disc's size and orientation
            tyre, visual = spec.geom(f"wheel_{w}_tyre"), spec.geom(f"wheel_{w}_visual")
            tyre.type = mujoco.mjtGeom.mjGEOM_CYLINDER
            tyre.size = np.array(visual.size)
            tyre.quat, tyre.alt = visual.quat, visual.alt
    tyre_spec.explicit(spec)
    ground.apply(spec, nominal, idx, ground.on(floor, PerturbationFactors()))  # the floor
    return spec.compile()


def sweep(shape: str, floor: str) -> list[dict]:
    """``chi_sweep.py``'s grid of two speeds and three radii (its ``--quick`` one) on the
    HBE-RoboCar with ``shape`` tyres on ``floor``."""
    rows = CHI_SWEEP.sweep("hbe_robocar", floor, quick=True, model=robot(shape, floor))
    return [{**r, "shape": shape} for r in rows]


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
