"""The software a result was computed with.

A seed gives the same bits only with the same MuJoCo and numerical libraries: the closed
loop is so sensitive to its state that a change in the last bit of one step (a new MuJoCo
release, another BLAS kernel) moves a single run's figures by tens of percent, although the
statistics over many robots stay. Every study, run summary and calibration therefore
records :func:`environment`, and a chunked study refuses to resume under another one.
"""

from __future__ import annotations

import platform
import subprocess
from importlib import metadata
from pathlib import Path

#: The distributions whose versions decide the bits of a result.
PACKAGES = ("mujoco", "numpy", "scipy", "control", "filterpy")


def environment() -> dict[str, str]:
    """``{"python": ..., "ddmr_mj": ..., "mujoco": ..., ...}``: the versions in use."""
    from ddmr_mj import __version__

    out = {"python": platform.python_version(), "ddmr_mj": __version__}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:  # pragma: no cover - a dependency
            out[name] = "missing"
    return out


def git_commit() -> str | None:
    """The commit of the source checkout the package runs from (with ``+dirty`` if it has
    uncommitted changes), or None for an installed copy or where git is missing."""
    root = Path(__file__).resolve().parents[2]
    if not (root / ".git").exists():
        return None
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"],
                              capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--",
                                "ddmr_mj"], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    if head.returncode != 0:
        return None
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
