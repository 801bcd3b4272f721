"""The software a result was computed with.

A seed gives the same bits only with the same MuJoCo and numerical libraries: the closed
loop is so sensitive to its state that a change in the last bit of one step (a new MuJoCo
release, another BLAS kernel) moves a single run's figures by tens of percent, although the
statistics over many robots stay. Every study, run summary and calibration therefore
records :func:`environment`, and a chunked study refuses to resume under another one.
"""

from __future__ import annotations

import platform
from importlib import metadata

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
