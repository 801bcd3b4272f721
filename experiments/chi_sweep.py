"""The effective-track ratio chi against turning radius and speed, on each ground.

    python experiments/chi_sweep.py [--out experiments/figures/ground] [--quick]
        [--longitudinal-slip K] [--cornering-slip A]

Issue 32, item 4 (docs/ground_truth.md, "The ground"). For the HBE-RoboCar and the
Husky-class robot, both on the explicit tyre, and for each floor of ``ddmr_mj.model.ground``
(the MJCF's own isotropic ground, and tile, concrete and carpet with their anisotropic
tyres), a grid of steady arcs is held by the calibration's PI loop on the encoder side
speeds (``manoeuvres.drive_steady``: 3 s to settle, 3 s measured): commanded radii
``RADII`` times each robot's half track, at forward speeds ``SPEEDS`` times its top
speed, and the turn in place. Each point's chi is (V_R - V_L) / (2 L omega) with the true
rim speeds and yaw rate; its radius is the true forward speed over the yaw rate. Writes
``chi_sweep.json``, ``chi_sweep.md`` (the table) and ``chi_sweep.png``/``.svg`` (chi
against radius, one line per speed, a panel per robot and floor). About 2 minutes.
``--longitudinal-slip K`` gives every floor's tyres the longitudinal slip ratio K below
which their longitudinal force is linear (the explicit tyre's ``longitudinal_slip``; default:
each floor's own, ``ddmr_mj.model.ground``; 0: the longitudinal slip regularised by a fixed
2 cm/s), ``--cornering-slip A`` the slip angle A (rad) below which their lateral force is
(``cornering_slip``; default each floor's own; 0: the lateral slip regularised by 2 cm/s).
"""

from __future__ import annotations

import sys

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

import dataclasses

import numpy as np

from ddmr_mj.model import ground
from ddmr_mj.model.manoeuvres import CHI_GUESS, drive_steady
from ddmr_mj.model.perturbation import PerturbationFactors, perturb
from ddmr_mj.model.robot import NominalParameters
from ddmr_mj.study.script import StudyScript

#: Commanded turn radii, in half tracks (the turn in place is added).
RADII = (2.0, 4.0, 8.0, 16.0, 32.0)
#: Forward speeds as shares of each robot's top rim speed at 12 V with no load.
SPEEDS = (0.15, 0.3, 0.45)
ROBOTS = ("hbe_robocar", "husky")  # each on the explicit tyre


def factors(surface: str, tyre: dict | None = None) -> PerturbationFactors:
    """The factors of ``surface``, with the tyre's ``tyre`` fields (``longitudinal_slip``,
    ``cornering_slip``) instead of the surface's where given."""
    return dataclasses.replace(ground.on(surface, PerturbationFactors()), **(tyre or {}))


def robot(name: str, surface: str, tyre: dict | None = None):
    """The robot on the explicit tyre, on ``surface`` (``factors``)."""
    return perturb(factors(surface, tyre), name).model


def top_speed(model) -> float:
    p = NominalParameters.from_model(model)
    return p.voltage_limit / (p.emf_constant * p.gear) * p.wheel_radius


def sweep(name: str, surface: str, quick: bool = False, tyre: dict | None = None,
          model=None) -> list[dict]:
    """The grid on ``name`` on ``surface`` (``model``: that robot already built, as
    ``chi_tyre_width.py`` builds its own)."""
    model = robot(name, surface, tyre) if model is None else model
    f = factors(surface, tyre)
    p = NominalParameters.from_model(model)
    half = p.half_track
    vmax = top_speed(model)
    rows = []
    speeds = SPEEDS[:2] if quick else SPEEDS
    radii = RADII[::2] if quick else RADII
    for share in speeds:
        v = share * vmax
        for k in radii:
            dv = v / (k * half) * half * CHI_GUESS
            rows.append((share, k, v + dv, v - dv))
        rows.append((share, 0.0, v, -v))  # in place at the same rim speed
    out = []
    for share, k, vr, vl in rows:
        s = drive_steady(model, vr, vl)
        radius = abs(s.forward_speed / s.omega) if s.omega else float("inf")
        out.append({"robot": name, "surface": surface, "speed_share": share,
                    "longitudinal_slip": f.longitudinal_slip,
                    "cornering_slip": f.cornering_slip,
                    "radius_cmd_half_tracks": k, "v_right": vr, "v_left": vl,
                    "chi": s.ratio(half), "radius_m": radius,
                    "forward_speed": s.forward_speed, "yaw_rate": s.omega,
                    "geometry_chi": 1 + (p.half_wheelbase / half) ** 2})
    return out


def table(rows: list[dict]) -> str:
    lines = ["| robot | floor | speed (share of top) | commanded R / L | radius (m) | chi |",
             "| --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        k = "in place" if r["radius_cmd_half_tracks"] == 0 else f"{r['radius_cmd_half_tracks']:g}"
        lines.append(f"| {r['robot']} | {r['surface']} | {r['speed_share']:g} | {k} | "
                     f"{r['radius_m']:.3f} | {r['chi']:.4f} |")
    return "\n".join(lines) + "\n"


def figure(rows: list[dict]):
    import matplotlib.pyplot as plt

    robots = list(dict.fromkeys(r["robot"] for r in rows))
    floors = list(dict.fromkeys(r["surface"] for r in rows))
    fig, axes = plt.subplots(len(robots), 1, figsize=(7, 3.2 * len(robots)), squeeze=False)
    for ax, name in zip(axes[:, 0], robots, strict=True):
        for fi, floor in enumerate(floors):
            for si, share in enumerate(sorted({r["speed_share"] for r in rows})):
                pts = sorted((r["radius_m"], r["chi"]) for r in rows
                             if r["robot"] == name and r["surface"] == floor
                             and r["speed_share"] == share)
                if not pts:
                    continue
                x, y = zip(*pts, strict=True)
                ax.plot(np.maximum(x, 1e-3), y, marker="o", color=f"C{fi}",
                        alpha=0.4 + 0.3 * si, label=f"{floor}, {share:g} of top speed")
        ax.set_xscale("log")
        ax.set_xlabel("true turning radius (m; the turn in place at 1 mm)")
        ax.set_ylabel("chi = (V_R - V_L) / (2 L omega)")
        ax.set_title(name)
        ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    return fig


def _share(option: str, what: str):
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        if not 0 <= value <= 1:
            raise exits.UsageError(f"{option} must be {what} in [0, 1], not {text!r}")
        return value
    return parse


STUDY = StudyScript("chi_sweep", __doc__, threads=False, out="experiments/figures/ground")


def main(argv=None) -> int:
    parser = STUDY.parser()
    parser.add_argument("--quick", action="store_true",
                        help="two speeds and three radii (a test's grid)")
    parser.add_argument("--longitudinal-slip", type=_share("--longitudinal-slip", "a slip ratio"),
                        default=None, metavar="K",
                        help="every floor's longitudinal slip ratio (default: each floor's "
                             "own; 0: none)")
    parser.add_argument("--cornering-slip", type=_share("--cornering-slip", "a slip angle (rad)"),
                        default=None, metavar="A",
                        help="every floor's cornering slip angle, rad (default: each floor's "
                             "own; 0: none)")
    args = parser.parse_args(argv)
    STUDY.check(args)
    tyre = {k: v for k, v in (("longitudinal_slip", args.longitudinal_slip),
                              ("cornering_slip", args.cornering_slip)) if v is not None}
    rows = []
    for name in ROBOTS:
        for surface in ground.SURFACES:
            if not args.quiet:
                print(f"{name} on {surface} ...", file=sys.stderr, flush=True)
            rows += sweep(name, surface, args.quick, tyre)
    STUDY.publish_figure(args, rows, table(rows), lambda: figure(rows), indent=1)
    return exits.OK


if __name__ == "__main__":
    sys.exit(exits.run_main(lambda: main(sys.argv[1:])))
