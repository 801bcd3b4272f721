"""What the loop checks at every step besides the physics: values that are not finite
(a divergence, whichever part produced it) and the errors of a user's plugin components.

A plugin's component (a class defined outside this package) is called through
:func:`guarded`, which turns anything it raises into a
:class:`~ddmr_mj.core.exits.PluginError` (one line, exit 2) naming the plugin, its class, the
call, the time and the plugin's own line; the package's own components are called as
they are (no wrapper, no cost).
"""

from __future__ import annotations

import traceback
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ddmr_mj.core.exits import PluginError


def guarded(component, method: str, kind: str, name: str, clock: Callable[[], float]):
    """``component.method``, or, for a plugin's component (a class from outside the
    package), the same call with any exception it raises turned into a
    :class:`~ddmr_mj.core.exits.PluginError` naming the plugin, its class, the call, the time and
    the plugin's own line. Ctrl-C and SIGTERM pass through as they are."""
    call = getattr(component, method)
    cls = type(component)
    if cls.__module__.split(".")[0] == "ddmr_mj":
        return call

    def guarded(*args):
        try:
            return call(*args)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:
            raise PluginError(f"{kind} {name!r} ({plugin_name(cls)}).{method} raised "
                              f"{type(exc).__name__}: {exc} at t = {clock():.3f} s"
                              f"{plugin_frame(exc)}") from None

    return guarded


def plugin_name(cls) -> str:
    """``module.Class`` of a plugin's class, without the prefix a plugin file's module gets
    (:func:`ddmr_mj.core.registry.load_plugin`)."""
    module = cls.__module__.removeprefix("ddmr_mj_plugin_")
    return f"{module}.{cls.__qualname__}"


def plugin_frame(exc: BaseException) -> str:
    """``" (file:line in function)"``: the innermost frame of ``exc`` outside this package
    (the plugin's own line), or "" if there is none."""
    package = str(Path(__file__).resolve().parents[1])  # the whole package
    frame = ""
    for fs in traceback.extract_tb(exc.__traceback__):
        if not str(Path(fs.filename).resolve()).startswith(package):
            frame = f" ({fs.filename}:{fs.lineno} in {fs.name})"
    return frame


def check_shapes(name: str, estimator, n: int, pose, p_pose) -> None:
    """A plugin estimator's first output: ``pose (n, 3)`` and ``P (n, 3, 3)``, or a
    PluginError saying what it returned."""
    for what, value, shape in (("pose", pose, (n, 3)), ("covariance", p_pose, (n, 3, 3))):
        got = np.shape(value)
        if got != shape:
            raise PluginError(f"estimator {name!r} ({plugin_name(type(estimator))}).step "
                              f"returned a {what} of shape {got}; the loop needs {shape} "
                              f"(see ddmr_mj.estimation.Estimator)")


def not_finite(n: int, *values) -> np.ndarray:
    """(n,) True for each robot any of whose ``values`` (floats, or arrays with a leading
    robot axis) is not finite."""
    bad = np.zeros(n, dtype=bool)
    for v in values:
        a = np.asarray(v, dtype=float)
        bad |= ~np.isfinite(a.reshape(n, -1) if a.ndim else np.full((n, 1), a)).all(axis=1)
    return bad
