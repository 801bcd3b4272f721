"""The explicit tyre (``ddmr_mj/tyre.c``, a MuJoCo engine plugin): robots on it, and its command.

    python -m ddmr_mj.tyre [--model hbe_robocar] [--out PATH] [--check]
        [--deflection M] [--slip-eps V]

MuJoCo's convex contact can only slide by moving apart along the normal, so a skid-steer,
which slides its wheels sideways in every turn, hops on it, and its figures do not
converge in the physics step (docs/ground_truth.md, "The explicit tyre"). The plugin
replaces the tyres' MuJoCo contacts by a spring-damper normal force and a regularised
Coulomb friction on the floor plane z = 0; its force law is in the C source's header.

:func:`explicit` turns any robot's ``MjSpec`` (tyres named by the convention,
docs/robots.md) into one on the explicit tyre. The command writes that robot as an MJCF
beside the original, ``<stem>_tyre.xml`` (for the HBE-RoboCar ``models/hbe_robocar_tyre.xml``,
shipped as the robot ``hbe_robocar_tyre``), with a header naming its source and the
source's SHA-256; ``--check`` exits 4 if the committed file is not what the source gives
now. The generated file is never edited: the source stays the one place of every number.

The plugin is C, so that ``mujoco.batch.Batch`` runs it in its own threads; it is built
and registered by :mod:`ddmr_mj.tyre_plugin`, which the robot loader calls for a model
that declares it (a model without it needs no C compiler). The force law and its
constants are in docs/ground_truth.md, "The explicit tyre".
"""

from __future__ import annotations

import hashlib
import math
import sys
from pathlib import Path

import mujoco

from ddmr_mj import exits
from ddmr_mj.exits import UsageError
from ddmr_mj.tyre_plugin import PLUGIN, ensure_loaded

#: assumed: a small solid rubber tyre deflects about half a millimetre under its share of
#: the nominal robot's weight (the tyre's stiffness follows from it).
STATIC_DEFLECTION_M = 5e-4
#: assumed: slip speeds under about 2 cm/s are resisted in proportion (the tyre's creep);
#: with the wheels' reflected rotor inertia this keeps the explicit friction stable at a
#: 2 ms step.
SLIP_EPS = 0.02
#: The suffix of a generated model's file stem (``hbe_robocar`` -> ``hbe_robocar_tyre``).
SUFFIX = "_tyre"


def constants(model: mujoco.MjModel, deflection_m: float = STATIC_DEFLECTION_M
              ) -> tuple[float, float]:
    """The tyre's stiffness (N/m) and damping (N s/m) for the nominal ``model``: the
    stiffness that gives ``deflection_m`` under a tyre's share of the robot's weight, and
    critical damping of that share of its mass."""
    from ddmr_mj.robot import NominalParameters, RobotIndex

    share = NominalParameters.from_model(model).mass / len(RobotIndex.from_model(model).wheels)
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
    from ddmr_mj.robot import RobotIndex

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
    names = [f"wheel_{w}_tyre" for w in RobotIndex.from_model(nominal).wheels]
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


def generated_path(source_path: Path) -> Path:
    return source_path.with_name(source_path.stem + SUFFIX + ".xml")


def generate(source_path: Path, deflection_m: float = STATIC_DEFLECTION_M,
             slip_eps: float = SLIP_EPS, implicit: float | None = None) -> str:
    """The MJCF text of the robot at ``source_path`` on the explicit tyre, with a header
    naming the source and its SHA-256 (so that a stale file is seen)."""
    from ddmr_mj.robot import CONTACT_MODEL, SHIPPED, load_spec, models_dir

    shipped = {models_dir() / f: name for name, f in SHIPPED.items()}
    name = shipped.get(source_path.resolve())
    command = " ".join(["ddmr-mj tyre"]
                       + ([] if name == CONTACT_MODEL else ["--model", name or source_path.name])
                       + ([] if deflection_m == STATIC_DEFLECTION_M
                          else ["--deflection", f"{deflection_m:g}"])
                       + ([] if slip_eps == SLIP_EPS else ["--slip-eps", f"{slip_eps:g}"])
                       + ([] if implicit is None else ["--implicit", f"{implicit:g}"]))
    spec = explicit(load_spec(source_path), deflection_m, slip_eps, implicit)
    spec.modelname = (spec.modelname or source_path.stem) + SUFFIX
    sha = hashlib.sha256(source_path.read_bytes()).hexdigest()
    header = (
        f"<!--\n  Generated by `{command}` from\n"
        f"  {source_path.name} (SHA-256 {sha}).\n"
        "  Do not edit: every number is the source's, whose comments give the reasoning;\n"
        "  edit the source and regenerate. What differs: the tyres' MuJoCo contacts are off\n"
        "  and the ddmr_mj.tyre plugin (ddmr_mj/tyre.c) applies the tyre forces, with a\n"
        f"  static deflection of {deflection_m:g} m under each tyre's share of the weight,\n"
        f"  critical damping, and a slip regularisation of {slip_eps:g} m/s"
        + ("" if implicit is None else
           f",\n  its forces integrated by the linearised theta-method, theta {implicit:g}")
        + "\n"
        "  (docs/ground_truth.md, \"The explicit tyre\").\n-->\n")
    return header + spec.to_xml()


def _main(argv: list[str] | None) -> int:
    from ddmr_mj import __version__
    from ddmr_mj.io import OneLineParser, atomic_write_text, check_writable, prog_name
    from ddmr_mj.robot import CONTACT_MODEL, SHIPPED, in_checkout, model_path

    parser = OneLineParser(
        prog=prog_name("tyre", "python -m ddmr_mj.tyre"),
        description="Write a robot's MJCF on the explicit tyre (the ddmr_mj.tyre plugin in "
                    "place of MuJoCo's tyre contacts), beside it as <stem>_tyre.xml.")
    parser.add_argument("--version", action="version", version=f"ddmr_mj {__version__}")
    parser.add_argument("--model", default=None, metavar="PATH",
                        help="the robot: an MJCF following docs/robots.md, or a shipped "
                             f"robot ({', '.join(SHIPPED)}); default hbe_robocar, the "
                             "default robot's source")
    parser.add_argument("--out", type=Path, default=None, metavar="PATH",
                        help="where to write it (default: <stem>_tyre.xml beside the MJCF)")
    parser.add_argument("--deflection", type=float, default=STATIC_DEFLECTION_M,
                        metavar="M", help="static deflection of a tyre under its share of "
                                          f"the weight, m (default {STATIC_DEFLECTION_M:g})")
    parser.add_argument("--slip-eps", type=float, default=SLIP_EPS, metavar="V",
                        help=f"slip speed regularisation, m/s (default {SLIP_EPS:g})")
    parser.add_argument("--implicit", type=float, default=None, metavar="THETA",
                        help="integrate the tyre's forces by the linearised theta-method "
                             "(0.5 the trapezoid, 1 backward Euler; default: explicit)")
    parser.add_argument("--check", action="store_true",
                        help="compare with the file already there instead of writing "
                             "(exit 4 if it is not what the source gives now)")
    args = parser.parse_args(argv)
    source = model_path(args.model or CONTACT_MODEL)  # the default robot's source
    if not source.is_file():
        raise UsageError(f"model {source} not found")
    if source.stem.endswith(SUFFIX):
        raise UsageError(f"{source.name} is already a generated explicit-tyre model")
    out = args.out or generated_path(source)
    if args.check and args.out is not None:
        raise UsageError("--check compares with the file beside the MJCF and writes nothing; "
                         "drop --out")
    if not args.check:
        if args.out is None and (args.model is None or args.model in SHIPPED) \
                and not in_checkout():
            raise UsageError("the model is an installed copy, not a source checkout: pass "
                             "--out PATH (the installed package is not written to)")
        check_writable(out)
    text = generate(source, args.deflection, args.slip_eps, args.implicit)
    if args.check:
        try:
            same = out.read_text(encoding="utf-8") == text
        except OSError as exc:
            raise UsageError(f"{out} cannot be read: {exc}") from None
        print(f"{out}: {'up to date' if same else 'stale: regenerate it'}")
        return exits.OK if same else exits.STALE
    with exits.deferred():
        atomic_write_text(out, text)
    print(f"wrote {out}")
    return exits.OK


def main(argv: list[str] | None = None) -> int:
    """``python -m ddmr_mj.tyre``; returns the exit status (see :mod:`ddmr_mj.exits`)."""
    return exits.run_main(lambda: _main(argv))


if __name__ == "__main__":
    # The package's own module, not this __main__ copy, so that the plugin is loaded once.
    from ddmr_mj.tyre import main as _package_main

    sys.exit(_package_main())
