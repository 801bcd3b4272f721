"""Small helpers for the command lines: atomic writes and one-line errors."""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import NoReturn


class UsageError(Exception):
    """Bad input; the command line prints the message on one line and exits 2."""


def fail(message: str) -> NoReturn:
    """Print ``error: message`` on one line to stderr and exit with status 2."""
    print(f"error: {' '.join(str(message).split())}", file=sys.stderr)
    sys.exit(2)


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and exit status 2 (no usage dump)."""

    def error(self, message: str):
        fail(message)


def positive_float(name: str):
    """An argparse ``type`` for a finite number > 0, naming ``name`` in its error."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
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


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, then rename it into place."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        publish(Path(tmp), path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())
