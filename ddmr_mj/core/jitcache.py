"""numba's on-disk cache, dropped whenever any compiled module's source changes.

numba keys a cached function on its own file's modification time and size only: a cached
``loop_kernels`` function that calls ``compiled.linearise`` keeps the old ``linearise``
inlined after ``compiled.py`` is edited, and runs it, silently (numba's documented
limitation for functions in other files). A source checkout is where that happens: a user
who changes the filter's model would get the old filter in the compiled loop and the new
one in the NumPy filter. :func:`refresh`, called by every module that compiles with
numba's ``cache`` option before its first compilation, hashes those modules' sources
together and, when the hash is not the one stamped beside the cache, deletes every
cached function of the package (numba recompiles them on first use, about 15 s) and
stamps the new hash.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: Every module of the package that compiles with numba's ``cache`` option (a test checks
#: the list).
MODULES = ("core/blas.py", "core/kinematics.py", "core/numbers.py",
           "control/gain_kernel.py", "estimation/compiled.py",
           "estimation/compiled_ukf.py", "sim/loop_kernels.py")
STAMP = "__pycache__/jit-sources.sha256"

_done: set[Path] = set()


def sources_hash(root: Path = ROOT, modules=MODULES) -> str:
    h = hashlib.sha256()
    for name in modules:
        h.update(name.encode())
        h.update((root / name).read_bytes())
    return h.hexdigest()


def refresh(root: Path = ROOT, modules=MODULES) -> bool:
    """Delete the package's cached compiled functions under ``root`` if the sources of
    ``modules`` are not those the stamp records; True if it deleted them. Once a process;
    a read-only install (nothing to write) is left alone."""
    if root in _done:
        return False
    _done.add(root)
    stamp = root / STAMP
    digest = sources_hash(root, modules)
    try:
        if stamp.read_text().strip() == digest:
            return False
    except OSError:
        pass
    try:
        for name in {str(Path(m).parent) for m in modules}:
            for f in (root / name / "__pycache__").glob("*.nb[ic]"):
                f.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        tmp = stamp.with_suffix(".tmp")
        tmp.write_text(digest + "\n")
        tmp.replace(stamp)
    except OSError:  # a read-only install: its sources do not change under it
        return False
    return True
