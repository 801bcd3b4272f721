"""Small helpers for the command lines: argument types, output checks and atomic writes.

Every output is written to a temporary file beside its destination and renamed into place,
so that a reader never sees half a file; a write that fails (a full disk, a read-only
directory) removes its temporary file and raises :class:`UsageError` naming the path.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from pathlib import Path

from ddmr_mj.exits import HELP as EXIT_HELP
from ddmr_mj.exits import UsageError

__all__ = ["EXIT_HELP", "OneLineParser", "UsageError", "atomic_write_bytes",
           "atomic_write_text", "check_distinct", "check_out_dir", "check_writable",
           "int_at_least", "json_safe", "positive_float"]


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and exit status 2 (no usage dump), and the
    help ends with the exit codes (:mod:`ddmr_mj.exits`)."""

    def __init__(self, *args, epilog: str | None = None, **kwargs):
        kwargs.setdefault("formatter_class", argparse.RawDescriptionHelpFormatter)
        super().__init__(*args, epilog=(epilog + "\n" if epilog else "") + EXIT_HELP,
                         **kwargs)

    def error(self, message: str):
        raise UsageError(message)


def add_robot_options(parser: argparse.ArgumentParser, shipped, config_help: str | None = None,
                      plugins: bool = True) -> None:
    """The options that choose the robot (``--model``), the settings file (``--config``, if
    ``config_help`` is given) and plugins (``--plugin``), the same on every command."""
    parser.add_argument("--model", metavar="PATH", default=None,
                        help="the robot: an MJCF following docs/robots.md, or a shipped "
                             "robot (" + ", ".join(shipped) + "); default hbe_robocar_tyre")
    if config_help is not None:
        parser.add_argument("--config", metavar="FILE", type=Path, default=None,
                            help=config_help)
    if plugins:
        parser.add_argument("--plugin", metavar="MODULE", action="append", default=[],
                            help="import a module or .py file that registers estimators "
                                 "or controllers (repeatable)")


#: The periods a physics step must divide: the low-level (and so the high-level) period.
BASE_PERIOD_S = 0.01


def add_physics_dt_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--physics-dt", metavar="S", type=positive_float("--physics-dt"),
                        default=None,
                        help="physics step in seconds instead of the MJCF's (e.g. 0.0005); "
                             "a whole fraction of 10 ms, with its own calibration file")


def checked_physics_dt(value: float | None) -> float | None:
    """``--physics-dt``: the step (None if not given); a UsageError if it is not a whole
    fraction of the 10 ms low-level period. (The MJCF's own step, given explicitly, reads
    its usual calibration file: :func:`ddmr_mj.robot.calibration_path`.)"""
    if value is None:
        return None
    ratio = BASE_PERIOD_S / value
    if value > BASE_PERIOD_S or abs(ratio - round(ratio)) > 1e-9 * ratio:
        raise UsageError(f"--physics-dt {value:g} s is not a whole fraction of the "
                         f"{BASE_PERIOD_S * 1e3:g} ms control period")
    return value


def add_actuator_options(parser: argparse.ArgumentParser) -> None:
    """Explicit left/right asymmetry and motor factors of one run (like ``--mass-scale``)."""
    parser.add_argument("--wheel-radius-asymmetry", metavar="A", default=None,
                        type=fraction("--wheel-radius-asymmetry"),
                        help="right wheels' radius (1 + A) times the left ones' (0.01 for 1%%)")
    parser.add_argument("--motor-constant-scale", metavar="F[,L]", default=None,
                        type=side_factors("--motor-constant-scale"),
                        help="explicit dcmotor K factor: both sides, or right,left")
    parser.add_argument("--resistance-scale", metavar="F[,L]", default=None,
                        type=side_factors("--resistance-scale"),
                        help="explicit dcmotor resistance factor: both sides, or right,left")


def side_factors(name: str):
    """An argparse ``type`` for ``F`` (both sides) or ``R,L``: positive factors."""
    one = positive_float(name)

    def parse(text: str) -> tuple[float, float]:
        parts = text.split(",")
        if len(parts) not in (1, 2):
            raise argparse.ArgumentTypeError(f"{name} takes F or RIGHT,LEFT, got {text!r}")
        values = [one(p.strip()) for p in parts]
        return (values[0], values[-1])

    return parse


def fraction(name: str):
    """An argparse ``type`` for a signed fraction, |F| < 0.5, naming ``name``."""

    def parse(text: str) -> float:
        value = _number(name, text)
        if not math.isfinite(value) or abs(value) >= 0.5:
            raise argparse.ArgumentTypeError(f"{name} must be a fraction with |F| < 0.5 "
                                             f"(0.01 for 1%), got {text!r}")
        return value

    return parse


def prog_name(subcommand: str, module_form: str) -> str:
    """What ``--help`` calls the command: ``ddmr-mj SUBCOMMAND`` when run through the
    console script, else its ``python -m`` form."""
    return f"ddmr-mj {subcommand}" if Path(sys.argv[0]).name == "ddmr-mj" else module_form


def _number(name: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None


def positive_float(name: str):
    """An argparse ``type`` for a finite number > 0, naming ``name`` in its error."""

    def parse(text: str) -> float:
        value = _number(name, text)
        if not math.isfinite(value) or value <= 0:
            raise argparse.ArgumentTypeError(f"{name} must be positive, got {text!r}")
        return value

    return parse


def int_at_least(name: str, minimum: int):
    """An argparse ``type`` for a whole number >= ``minimum``, naming ``name``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{name} must be a whole number, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{name} must be >= {minimum}, got {text!r}")
        return value

    return parse


def check_writable(path: Path) -> None:
    """Raise UsageError unless a file can be created at ``path`` (leaves nothing behind).

    The parent directory must exist; writability is probed by creating and removing a
    temporary file there (``os.access`` says yes to root for read-only mounts).
    """
    path = Path(path)
    parent = path.parent
    if parent.exists() and not parent.is_dir():
        raise UsageError(f"output path {path}: {parent} exists and is not a directory")
    if path.is_dir():
        raise UsageError(f"output path {path} is a directory")
    if not parent.is_dir():
        raise UsageError(f"output path {path}: directory {parent} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".probe", dir=parent)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise UsageError(f"output path {path} is not writable: {exc.strerror}") from None


def publish(tmp: Path, path: Path) -> None:
    """Give ``tmp`` the permissions a plain ``open()`` would, then rename it to ``path``."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    os.replace(tmp, path)


def json_safe(value):
    """``value`` with every non-finite float (NaN, inf) replaced by None, recursively, and
    NumPy scalars made Python numbers: strict JSON has no NaN."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()  # NumPy scalar
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def check_out_dir(path: Path, option: str = "--out") -> None:
    """Raise UsageError unless ``path`` is, or can be made as, a writable directory.

    Its parent must exist (a typo is not silently created); nothing is left behind.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UsageError(f"{option} {path} exists and is not a directory")
    if not path.exists():
        if not path.parent.is_dir():
            raise UsageError(f"{option} {path}: directory {path.parent} does not exist")
        check_writable(path)
    else:
        check_writable(path / ".probe")


def check_distinct(**paths: Path | None) -> None:
    """Raise UsageError if two of the named output paths are the same file."""
    seen: dict[Path, str] = {}
    for option, path in paths.items():
        if path is None:
            continue
        key = Path(path).resolve()
        if key in seen:
            raise UsageError(f"{seen[key]} and {option} name the same file {path}")
        seen[key] = option


def read_saved_json(path: Path):
    """A result an earlier run saved (``--replot``); UsageError, one line, if it is missing
    or not JSON."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise UsageError(f"{path}: cannot read the saved result ({why}); run once without "
                         "--replot") from None


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, then rename it into place.

    On any failure the temporary file is removed and the destination is untouched; an
    OSError (a full disk, a read-only directory) becomes a UsageError naming ``path``.
    """
    path = Path(path)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        publish(Path(tmp), path)
    except BaseException as exc:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
        if isinstance(exc, OSError):
            raise UsageError(f"cannot write {path}: {exc.strerror or exc}") from None
        raise


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())
