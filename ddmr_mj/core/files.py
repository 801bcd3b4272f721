"""Reading and writing the files a user names: inputs read within a bound, outputs written
atomically, special files (devices, FIFOs, links) never replaced.

Every output is written to a temporary file beside its destination and renamed into place,
so that a reader never sees half a file; a write that fails (a full disk, a read-only
directory) removes its temporary file and raises :class:`UsageError` naming the path.
"""

from __future__ import annotations

import errno
import os
import stat
import tempfile
from pathlib import Path

from ddmr_mj.core.exits import UsageError


def check_writable(path: Path) -> None:
    """Raise UsageError unless a file can be created at ``path`` (leaves nothing behind).

    The parent directory must exist; writability is probed by creating and removing a
    temporary file there (``os.access`` says yes to root for read-only mounts).
    """
    path = Path(path)
    try:
        mode = os.stat(path).st_mode
    except OSError:
        mode = None
    if mode is not None and (stat.S_ISCHR(mode) or stat.S_ISFIFO(mode)):
        if not os.access(path, os.W_OK):  # written in place (atomic_write_bytes)
            raise UsageError(f"output path {path} is not writable")
        return
    if mode is not None and (stat.S_ISSOCK(mode) or stat.S_ISBLK(mode)):
        raise UsageError(f"output path {path} is {_kind(mode)}")
    if path.is_symlink():
        path = Path(os.path.realpath(path))  # the link's file is what is replaced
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


#: Inputs (configs, models, robot files, calibrations, saved results) larger than this are
#: refused; what is read is bounded by the bytes actually read, not by the size reported.
INPUT_LIMIT_BYTES = 64 * 2**20


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device")):
        if test(mode):
            return name
    return "not a regular file"


def read_input(path: Path | str, what: str, limit: int = INPUT_LIMIT_BYTES,
               missing: str = "does not exist") -> bytes:
    """The bytes of the input file ``path``, or a UsageError naming ``what`` and ``path``:
    missing, not a regular file (a directory, a FIFO, a device: refused before anything is
    read, so a FIFO never hangs and /dev/zero is never read), or larger than ``limit``
    (checked on the bytes actually read, so a file that grows or lies about its size is
    still cut off)."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise UsageError(f"{what} {path} {missing}") from None
    except IsADirectoryError:
        raise UsageError(f"{what} {path} is a directory, not a file") from None
    except OSError as exc:
        raise UsageError(f"{what} {path} cannot be read: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise UsageError(f"{what} {path} is {_kind(st.st_mode)}, not a file")
        if st.st_size > limit:
            raise UsageError(f"{what} {path} is {st.st_size / 2**20:.0f} MiB; the limit is "
                             f"{limit / 2**20:.0f} MiB")
        parts, left = [], limit + 1
        while left > 0:
            block = os.read(fd, min(left, 1 << 20))
            if not block:
                break
            parts.append(block)
            left -= len(block)
    except OSError as exc:
        raise UsageError(f"{what} {path} cannot be read: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    data = b"".join(parts)
    if len(data) > limit:
        raise UsageError(f"{what} {path} is larger than the {limit / 2**20:.0f} MiB limit")
    return data


def read_input_text(path: Path | str, what: str, limit: int = INPUT_LIMIT_BYTES,
                    missing: str = "does not exist", encoding: str = "utf-8") -> str:
    """:func:`read_input`, decoded (a UsageError if it is not text in ``encoding``)."""
    data = read_input(path, what, limit, missing)
    if b"\0" in data:
        raise UsageError(f"{what} {path} is not text (it holds NUL bytes)")
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as exc:
        raise UsageError(f"{what} {path} cannot be read: {exc}") from None


def _write_through(path: Path, data: bytes, mode: int) -> None:
    """Write ``data`` into the special file ``path`` in place (a character device such as
    /dev/null or a terminal, or a FIFO with a reader): renaming a file over it would
    replace the device node. Sockets, block devices and directories are refused."""
    if not (stat.S_ISCHR(mode) or stat.S_ISFIFO(mode)):
        raise UsageError(f"cannot write {path}: it is {_kind(mode)}")
    try:
        fd = os.open(path, os.O_WRONLY | (os.O_NONBLOCK if stat.S_ISFIFO(mode) else 0))
    except OSError as exc:
        if exc.errno == errno.ENXIO:
            raise UsageError(f"cannot write {path}: it is a FIFO that no process reads") \
                from None
        raise UsageError(f"cannot write {path}: {exc.strerror or exc}") from None
    try:
        os.set_blocking(fd, True)
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
    except OSError as exc:
        raise UsageError(f"cannot write {path}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, then rename it into place.

    On any failure the temporary file is removed and the destination is untouched; an
    OSError (a full disk, a read-only directory) becomes a UsageError naming ``path``.
    A symbolic link stays a link: the file it points to is replaced. A character device
    or a FIFO (/dev/null, /dev/stdout, a terminal) is written in place, never replaced;
    a socket or a block device is refused.
    """
    path = Path(path)
    try:
        mode = os.stat(path).st_mode  # through links
    except FileNotFoundError:
        mode = None
    except OSError as exc:
        raise UsageError(f"cannot write {path}: {exc.strerror or exc}") from None
    if mode is not None and not stat.S_ISREG(mode):
        _write_through(path, data, mode)
        return
    if path.is_symlink():
        path = Path(os.path.realpath(path))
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


def mjcf_files(path: Path) -> list[Path]:
    """The files an MJCF reads besides itself: ``<include file>`` (recursively) and the
    ``file`` of meshes, textures, height fields and skins (with the compiler's
    ``meshdir``, ``texturedir`` or ``assetdir``), in the order they appear."""
    import xml.etree.ElementTree as ET

    out: list[Path] = []

    def walk(f: Path, seen: frozenset) -> None:
        try:
            root = ET.fromstring(f.read_bytes())
        except (OSError, ET.ParseError):
            return  # the compiler says what is wrong with it
        comp = root.find("compiler")
        dirs = {} if comp is None else comp.attrib
        base = f.parent
        for el in root.iter():
            name = el.get("file")
            if not name:
                continue
            sub = {"mesh": "meshdir", "skin": "meshdir", "texture": "texturedir",
                   "hfield": "assetdir"}.get(el.tag)
            folder = dirs.get(sub) or dirs.get("assetdir") or "" if sub else ""
            target = (base / folder / name) if el.tag != "include" else base / name
            if target in seen or target in out:
                continue
            out.append(target)
            if el.tag == "include" and target.is_file():
                walk(target, seen | {target})

    walk(path, frozenset({path}))
    return out
