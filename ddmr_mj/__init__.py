"""ddmr_mj: a MuJoCo reproduction of an adaptive-LQR + EKF study of a skid-steer robot.

The package is an ordinary package (not a namespace package), so that a source checkout and
an installed copy are never mixed: ``python -m ddmr_mj.run`` in a checkout reads the
checkout's ``models/``, an installed copy its own package data
(:func:`ddmr_mj.model.robot.model_path`).

``import ddmr_mj as dm`` gives the Python API (:mod:`ddmr_mj.api`): ``dm.run``,
``dm.run_batch``, ``dm.RunConfig``, ``dm.example``, ``dm.read_config``, loaded on first
use (the command lines import the package before NumPy).
"""

__version__ = "0.15.0"

_API = ("run", "run_batch", "Result", "RunConfig", "example", "read_config")


def __getattr__(name: str):
    # Loaded by name, on first use: the package's root is below every stage (a stage that
    # reads ``__version__`` does not import the API above it).
    import importlib

    if name == "run":  # the command line's module, which is callable as the API's run
        return importlib.import_module("ddmr_mj.run")
    if name in _API:
        return getattr(importlib.import_module("ddmr_mj.api"), name)
    raise AttributeError(f"module 'ddmr_mj' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_API])
