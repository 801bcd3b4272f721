"""Build and load the explicit tyre's MuJoCo engine plugin (``ddmr_mj/model/tyre.c``).

The source is compiled once per MuJoCo version and source text, with the C compiler
``$CC`` (default ``cc``), against the headers and library in the installed ``mujoco``
wheel, into ``$DDMR_MJ_CACHE`` (default ``~/.cache/ddmr_mj``); the file is written
atomically, so processes started together build it once each at worst, never half.
:func:`ensure_loaded` registers the plugin with MuJoCo once per process; the robot loader
(:mod:`ddmr_mj.model.robot`) calls it for a model that declares the plugin, and
:mod:`ddmr_mj.model.tyre` has the force law, the model transform and its command.
"""

from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import subprocess
import tempfile
from importlib import resources
from pathlib import Path

import mujoco

from ddmr_mj.core.exits import UsageError

#: The plugin's registered name, as a model's ``<extension><plugin plugin=...>`` gives it.
PLUGIN = "ddmr_mj.tyre"

_loaded: Path | None = None


def source() -> bytes:
    """The plugin's C source, as shipped with the package."""
    return (resources.files("ddmr_mj.model") / "tyre.c").read_bytes()


def cache_dir() -> Path:
    return Path(os.environ.get("DDMR_MJ_CACHE") or Path.home() / ".cache" / "ddmr_mj")


def _mujoco_library() -> Path:
    here = Path(mujoco.__file__).resolve().parent
    found = sorted(here.glob("libmujoco.so*")) + sorted(here.glob("libmujoco*.dylib"))
    if not found:
        raise UsageError(f"the tyre plugin needs MuJoCo's shared library; none is in {here}")
    return found[0]


def library_path() -> Path:
    """Where the built plugin for this MuJoCo and this source is (or will be) kept."""
    key = hashlib.sha256(source() + mujoco.__version__.encode()).hexdigest()[:16]
    return cache_dir() / f"ddmr_mj_tyre-{mujoco.__version__}-{key}.so"


def build(target: Path | None = None) -> Path:
    """Compile the plugin to ``target`` (default :func:`library_path`), atomically."""
    target = target or library_path()
    here = Path(mujoco.__file__).resolve().parent
    lib = _mujoco_library()
    compiler = shlex.split(os.environ.get("CC") or "cc")
    if shutil.which(compiler[0]) is None:
        raise UsageError(f"the tyre plugin is C and needs a compiler: '{compiler[0]}' is not "
                         "on PATH (install one, e.g. apt-get install gcc, or set CC)")
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        src = Path(tmp) / "tyre.c"
        src.write_bytes(source())
        out = Path(tmp) / target.name
        cmd = [*compiler, "-O2", "-std=c99", "-shared", "-fPIC", "-I", str(here / "include"),
               str(src), "-o", str(out), str(lib), f"-Wl,-rpath,{here}", "-lm"]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode:
            first = (done.stderr.strip().splitlines() or ["no message"])[0]
            raise UsageError(f"building the tyre plugin failed: {first}")
        os.replace(out, target)
    return target


def ensure_loaded() -> Path:
    """Register the ``ddmr_mj.tyre`` plugin with MuJoCo (once per process); its library."""
    global _loaded
    if _loaded is not None:
        return _loaded
    path = library_path()
    if not path.is_file():
        build(path)
    mujoco.mj_loadPluginLibrary(str(path))
    _loaded = path
    return path
