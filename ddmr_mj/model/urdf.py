"""URDF robots through ``--model``: a ROS robot description, compiled by MuJoCo, made a robot.

MuJoCo compiles plain URDF with a fixed base and its visuals discarded. For a ``.urdf``,
``.urdf.xacro`` or ``.xacro`` file this module, before MuJoCo reads it:

* expands xacro (a ``.xacro`` file, or a ``.urdf`` that uses the xacro namespace) with the
  ``xacro`` package when it is installed (``pip install 'ddmr_mj[urdf]'``), ``$(find
  PKG)`` resolved against ``ROS_PACKAGE_PATH`` and the file's own ancestors (no ROS
  needed); without the package, one line says how to expand it;
* drops every ``<visual>`` (MuJoCo discards them; their meshes need not exist), and keeps
  each ``<collision>`` primitive; a collision mesh is found (``package://PKG/...`` like
  ``$(find)``, ``file://``, or relative to the file) or, if it cannot be found or is in a
  format MuJoCo does not read (it reads STL, OBJ and MSH), dropped; one line says how many
  were dropped and from which links (a link keeps its ``<inertial>``, so its mass stays);
* keeps every link a body, named as in the URDF (``fusestatic`` off), so that the robot
  file's ``[rename]`` names them as the URDF does; a link without ``<inertial>`` has no
  mass, as in ROS (MuJoCo would give it its geoms' at the density of water).

Then the root link gets a free joint ``root`` (a URDF's base is fixed to the world), the
physics step is :data:`URDF_TIMESTEP`, and the robot is raised or lowered so that its
lowest collision geom touches the floor z = 0.
"""

from __future__ import annotations

import os
import sys
import types
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np

from ddmr_mj.core.exits import UsageError
from ddmr_mj.core.files import read_input_text
from ddmr_mj.core.naming import ROOT

#: File names read as URDF (anything else is MJCF).
SUFFIXES = (".urdf", ".urdf.xacro", ".xacro")
#: A URDF has no physics step; it gets the package's (the HBE-RoboCar's): MuJoCo's default
#: 2 ms does not resolve a heavy robot's tyre (the Husky's chi 1.91 at 2 ms, 2.05 at 1 ms).
URDF_TIMESTEP = 1e-3
#: The mesh formats MuJoCo reads.
MESH_FORMATS = (".stl", ".obj", ".msh")


def is_urdf(path: Path | str) -> bool:
    """True if ``path`` names a URDF (or xacro) file by its suffix."""
    return str(path).lower().endswith(SUFFIXES)


def package_dirs(path: Path) -> list[Path]:
    """Where ``package://PKG`` and ``$(find PKG)`` look, in order: each entry of
    ``ROS_PACKAGE_PATH``, then the URDF's own directory and its ancestors."""
    roots = [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    return roots + [path.resolve().parent, *path.resolve().parents]


def find_package(name: str, path: Path) -> Path | None:
    """The directory of ROS package ``name`` for the URDF at ``path``: ``ROOT/name`` under a
    search root, or a search root itself named ``name``; None if there is none."""
    for root in package_dirs(path):
        for cand in (root / name, root):
            if cand.name == name and cand.is_dir():
                return cand
    return None


def _with_find(path: Path, stubs: Path, missing: list[str]):
    """A stand-in for ``ament_index_python.packages`` (what xacro's ``$(find)`` calls),
    resolving packages by :func:`find_package`, and a package that is not there to a
    directory under ``stubs`` (its name added to ``missing``) whose files read as empty;
    returns what it replaced, to restore."""
    class PackageNotFoundError(KeyError):
        pass

    def get_package_share_directory(name: str) -> str:
        found = find_package(name, path)
        if found is None:
            if name not in missing:
                missing.append(name)
            return str(stubs / name)
        return str(found)

    pkgs = types.ModuleType("ament_index_python.packages")
    pkgs.get_package_share_directory = get_package_share_directory
    pkgs.PackageNotFoundError = PackageNotFoundError
    top = types.ModuleType("ament_index_python")
    top.packages = pkgs
    names = ("ament_index_python", "ament_index_python.packages")
    saved = {n: sys.modules.get(n) for n in names}
    sys.modules.update(dict(zip(names, (top, pkgs), strict=True)))
    return saved


def expand(path: Path, text: str, read: list[Path] | None = None,
           notes: list[str] | None = None) -> str:
    """The URDF text of ``path``: xacro expanded if it is xacro, else ``text`` itself; the
    files xacro included are appended to ``read``. A ROS package that is not there (an
    accessory's macros, included whether it is fitted or not) reads as empty, and a line
    in ``notes`` names it: a macro of it that is used is still an error."""
    if not (path.name.lower().endswith(".xacro") or "ros.org/wiki/xacro" in text):
        return text
    try:
        import xacro
    except ImportError:
        raise UsageError(f"model {path} is xacro; install the xacro package (pip install "
                         f"'ddmr_mj[urdf]') or expand it first: xacro {path.name} > "
                         f"{path.name.removesuffix('.xacro').removesuffix('.urdf')}.urdf"
                         ) from None
    import tempfile

    missing: list[str] = []
    stubs = Path(tempfile.mkdtemp(prefix="ddmr_mj_xacro_"))
    saved = _with_find(path, stubs, missing)
    includes = xacro.get_include_files

    def include_files(spec, symbols):  # a stub package's file: an empty robot
        for name in includes(spec, symbols):
            f = Path(name)
            if f.is_relative_to(stubs) and not f.exists():
                f.parent.mkdir(parents=True, exist_ok=True)
                f.write_text('<robot xmlns:xacro="http://ros.org/wiki/xacro"/>')
            yield name

    xacro.get_include_files = include_files
    try:
        xacro.all_includes.clear()
        out = xacro.process_file(str(path)).toxml()
        if read is not None:
            read.extend(Path(f) for f in xacro.all_includes if not Path(f).is_relative_to(stubs))
        if missing and notes is not None:
            notes.append(f"note: {path.name}: ROS package(s) {', '.join(missing)} not found "
                         "(ROS_PACKAGE_PATH); their includes read as empty")
        return out
    except Exception as exc:  # xacro raises its own and the XML parser's errors
        raise UsageError(f"model {path}: xacro cannot expand it: "
                         f"{' '.join(str(exc).split())}") from None
    finally:
        xacro.get_include_files = includes
        import shutil

        shutil.rmtree(stubs, ignore_errors=True)
        for name, mod in saved.items():
            if mod is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = mod


def resolve_mesh(filename: str, path: Path) -> Path | None:
    """The file a URDF mesh ``filename`` names, or None if it cannot be found."""
    if filename.startswith("package://"):
        pkg, _, rest = filename.removeprefix("package://").partition("/")
        base = find_package(pkg, path)
        target = None if base is None else base / rest
    elif filename.startswith("file://"):
        target = Path(filename.removeprefix("file://"))
    else:
        target = path.parent / filename
    return target if target is not None and target.is_file() else None


def prepare(path: Path, read: list[Path] | None = None) -> tuple[str, list[str]]:
    """The URDF text MuJoCo is given for ``path``, and the loader's notes (one line each);
    every other file it reads (xacro includes, collision meshes) is appended to ``read``."""
    notes: list[str] = []
    text = expand(path, read_input_text(path, "model", missing="not found"), read, notes)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise UsageError(f"model {path} cannot be loaded: {exc}") from None
    if root.tag != "robot":
        raise UsageError(f"model {path} is not a URDF: its root element is <{root.tag}>, "
                         "not <robot>")
    dropped: dict[str, int] = {}
    unseen = 0  # visual meshes that cannot be found (every visual is dropped: MuJoCo's rule)
    for link in root.iter("link"):
        for visual in link.findall("visual"):
            mesh = visual.find("geometry/mesh")
            unseen += mesh is not None and resolve_mesh(mesh.get("filename", ""), path) is None
            link.remove(visual)
        for col in link.findall("collision"):
            mesh = col.find("geometry/mesh")
            if mesh is None:
                continue
            found = resolve_mesh(mesh.get("filename", ""), path)
            if found is None or found.suffix.lower() not in MESH_FORMATS:
                link.remove(col)
                name = link.get("name", "?")
                dropped[name] = dropped.get(name, 0) + 1
            else:
                mesh.set("filename", str(found.resolve()))
                if read is not None:
                    read.append(found)
    ext = root.find("mujoco")
    if ext is None:
        ext = ET.SubElement(root, "mujoco")
    comp = ext.find("compiler")
    if comp is None:
        comp = ET.SubElement(ext, "compiler")
    comp.set("fusestatic", "false")
    comp.set("strippath", "false")
    comp.set("discardvisual", "false")  # the tyres stop colliding
    comp.set("inertiafromgeom", "false")  # a link without <inertial> has no mass (ROS's)
    if unseen:
        notes.append(f"note: {path.name}: {unseen} visual mesh(es) not found; visuals are not "
                     "simulated (MuJoCo drops them), so nothing changes")
    if dropped:
        links = ", ".join(f"{k} ({v})" if v > 1 else k for k, v in dropped.items())
        notes.append(f"note: {path.name}: {sum(dropped.values())} collision mesh(es) not "
                     f"found or not STL/OBJ were dropped, from {links} (their links keep "
                     "their inertials)")
    return ET.tostring(root, encoding="unicode"), notes


def lowest_point(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> float:
    """The lowest world z of geom ``g`` (a plane: +inf), from its shape and orientation."""
    t, size = model.geom_type[g], model.geom_size[g]
    z, rot = data.geom_xpos[g][2], data.geom_xmat[g].reshape(3, 3)
    up = rot[2]  # the world z axis in the geom's frame
    if t == mujoco.mjtGeom.mjGEOM_PLANE:
        return np.inf
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return z - size[0]
    if t == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return z - abs(up[2]) * size[1] - size[0]
    if t == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return z - abs(up[2]) * size[1] - size[0] * np.sqrt(max(1.0 - up[2] ** 2, 0.0))
    if t == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return z - float(np.sqrt(np.sum((up * size) ** 2)))
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        return z - float(np.sum(np.abs(up) * size))
    centre, half = model.geom_aabb[g][:3], model.geom_aabb[g][3:]  # a mesh: its box
    return z + float(up @ centre) - float(np.sum(np.abs(up) * half))


def load(path: Path) -> tuple[mujoco.MjSpec, list[str]]:
    """The MjSpec of the URDF robot at ``path``, free and on the floor, and the notes."""
    text, notes = prepare(path)
    try:
        spec = mujoco.MjSpec.from_string(text)
    except ValueError as exc:
        raise UsageError(f"model {path} cannot be loaded: {' '.join(str(exc).split())}") \
            from None
    base = spec.worldbody.first_body()
    if base is None:
        raise UsageError(f"model {path} has no link")
    if not base.joints:
        base.add_freejoint(name=ROOT)
    spec.option.timestep = URDF_TIMESTEP
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    solid = [g for g in range(model.ngeom) if model.geom_contype[g] or model.geom_conaffinity[g]]
    low = min((lowest_point(model, data, g) for g in solid), default=np.inf)
    if np.isfinite(low):
        base.pos[2] = float(base.pos[2]) - low
    return spec, notes


def files_read(path: Path) -> list[Path]:
    """Every file the URDF at ``path`` reads besides itself (the calibration's key)."""
    read: list[Path] = []
    prepare(path, read)
    return read


def notes(path: Path) -> list[str]:
    """The loader's notes for the URDF at ``path`` ([] for an MJCF)."""
    return prepare(path)[1] if is_urdf(path) else []

