"""MjData made by MuJoCo's C library without the Python bindings' wrapper, for a batch's
compiled loop, which needs only their addresses.

``mujoco.MjData(model)`` costs about 0.4 ms here, nearly all of it the wrapper's NumPy views
of every field; ``mj_makeData`` alone costs about 0.01 ms. A batch makes one per robot:
through the wrapper, about 0.7% of a batch of 64 robots' time (docs/speed.md). The pointers
the loop needs are read from each ``mjData`` struct at the offsets they have in one wrapped
``MjData`` of the same library (:func:`_slots`), so no struct layout is written here.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence

import mujoco
import numpy as np

from ddmr_mj.sim.plant import mujoco_cdll

#: The fields whose pointers :class:`RawDatas` reads, in this order.
FIELDS = ("qpos", "qvel", "ctrl", "qfrc_applied")


def _lib() -> ctypes.CDLL:
    """MuJoCo's library (:func:`~ddmr_mj.sim.plant.mujoco_cdll`) with the signatures of
    the three functions used here."""
    lib = mujoco_cdll()
    lib.mj_makeData.restype = ctypes.c_void_p
    lib.mj_makeData.argtypes = [ctypes.c_void_p]
    lib.mj_deleteData.argtypes = [ctypes.c_void_p]
    lib.mj_forward.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    return lib


def _slots(model: mujoco.MjModel) -> tuple[list[int], int, int]:
    """The byte offsets, in ``mjData``, of each of :data:`FIELDS`'s pointers and of the
    inline ``warning`` array, and that array's length, found in a wrapped MjData: each
    pointer's value is searched for after the warning array (the struct's inline statistics
    come before its pointers), 64 words at a time, so nothing past the last pointer's own
    block of words is read."""
    probe = mujoco.MjData(model)
    base, warn = probe._address, probe.warning.lastinfo.ctypes.data
    if probe.warning.number.ctypes.data != warn + 4 or probe.warning.number.strides != (8,):
        raise RuntimeError("mjData's warning array is not {int lastinfo, number} pairs")
    wanted = {getattr(probe, f).ctypes.data: f for f in FIELDS}
    found: dict[str, int] = {}
    start = warn
    while len(found) < len(FIELDS):
        words = np.ctypeslib.as_array((ctypes.c_uint64 * 64).from_address(start))
        for k, w in enumerate(words.tolist()):
            if w in wanted and wanted[w] not in found:
                found[wanted[w]] = start + 8 * k - base
        start += 8 * 64
        if start - warn > 1 << 20:
            raise RuntimeError("mjData's field pointers were not found")
    return [found[f] for f in FIELDS], warn - base, len(probe.warning.number)


class RawDatas:
    """One ``mjData`` per model, each set to ``qpos``, ``qvel`` (rows) and ``mj_forward``
    run on it, as ``SinglePlant.set_qpos`` leaves one; :meth:`close` frees them."""

    def __init__(self, models: Sequence[mujoco.MjModel], qpos: np.ndarray, qvel: np.ndarray):
        lib = _lib()
        self.models = list(models)  # alive while the datas are
        self.addresses = np.zeros(len(models), dtype=np.int64)
        slots, warn, self._nwarn = _slots(models[0])
        #: each robot's pointer to each of FIELDS, and to its warning array
        self.pointers = np.zeros((len(models), len(FIELDS) + 1), dtype=np.int64)
        try:
            for i, m in enumerate(self.models):
                d = lib.mj_makeData(m._address)
                if not d:
                    raise MemoryError("mj_makeData failed")
                self.addresses[i] = d
                for c, s in enumerate(slots):
                    self.pointers[i, c] = ctypes.c_uint64.from_address(d + s).value
                self.pointers[i, -1] = d + warn
                self.field(i, "qpos")[:], self.field(i, "qvel")[:] = qpos[i], qvel[i]
                lib.mj_forward(m._address, d)
        except BaseException:
            self.close()
            raise

    def field(self, i: int, name: str) -> np.ndarray:
        """Robot ``i``'s field ``name`` (one of :data:`FIELDS`), a view of its mjData."""
        m = self.models[i]
        size = {"qpos": m.nq, "qvel": m.nv, "ctrl": m.nu, "qfrc_applied": m.nv}[name]
        ptr = int(self.pointers[i, FIELDS.index(name)])
        return np.ctypeslib.as_array((ctypes.c_double * size).from_address(ptr))

    def warnings(self, i: int) -> np.ndarray:
        """Robot ``i``'s warning counts (``MjData.warning.number``), a copy."""
        pairs = np.ctypeslib.as_array((ctypes.c_int32 * (2 * self._nwarn)).from_address(
            int(self.pointers[i, -1])))
        return pairs[1::2].astype(np.int64)

    def close(self) -> None:
        lib = _lib()
        for i, d in enumerate(self.addresses.tolist()):
            if d:
                lib.mj_deleteData(d)
                self.addresses[i] = 0

    def __del__(self):
        self.close()
