"""Small helpers for the command lines: atomic writes and one-line errors."""

from __future__ import annotations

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
