"""The plant: one robot on an ``MjData``, or many on a ``mujoco.batch.Batch``, behind one
protocol.

The closed loop (:mod:`ddmr_mj.sim.simulation`) talks to a plant only through :class:`Plant`;
the plant names the backend its numbers come in (``ops``: Python floats for one robot,
(n,) arrays for a batch; :mod:`ddmr_mj.core.numbers`). Each simulation of a batch runs its own
(perturbed) ``MjModel`` (``Batch.set_models``).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import operator
import threading
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Protocol

import mujoco
import numpy as np

from ddmr_mj.core.numbers import ScalarOps, VectorOps
from ddmr_mj.model.robot import RobotIndex

#: MuJoCo warnings that mean the simulation blew up; MuJoCo resets the state after them.
UNSTABLE = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
            mujoco.mjtWarning.mjWARN_BADQACC)


def libmujoco() -> str | None:
    """The path of the MuJoCo library the Python bindings loaded (None if not found)."""
    found = sorted(Path(mujoco.__file__).parent.glob("libmujoco.so*"))
    return str(found[0]) if found else None


@functools.cache
def mujoco_cdll() -> ctypes.CDLL | None:
    """That library through ctypes, loaded once (None if it cannot be found or loaded)."""
    lib = libmujoco()
    try:
        return None if lib is None else ctypes.CDLL(lib)
    except OSError:
        return None


def _time_callback() -> ctypes.c_void_p | None:
    """MuJoCo's ``mjcb_time`` pointer, in the library the Python bindings loaded."""
    lib = mujoco_cdll()
    try:
        return None if lib is None else ctypes.c_void_p.in_dll(lib, "mjcb_time")
    except ValueError:
        return None


_PROFILER = {"lock": threading.Lock(), "depth": 0, "saved": None, "pointer": None}


@contextlib.contextmanager
def profiler_off() -> Iterator[None]:
    """MuJoCo's built-in profiler off inside the block, and as it was after it.

    The Python bindings install a timer callback (``mjcb_time``) when ``mujoco`` is imported,
    so every ``mj_step`` reads the clock for each of its ``MjData.timer`` entries: a fifth
    of a step's cost on the default robot (docs/speed.md). The loop reads no timer, and the
    physics is the same bit for bit without them. Nested and concurrent blocks restore the
    callback when the last one ends; where the library cannot be found this does nothing.
    """
    st = _PROFILER
    with st["lock"]:
        if st["depth"] == 0:
            if st["pointer"] is None:
                st["pointer"] = _time_callback()
            if st["pointer"] is not None:
                st["saved"], st["pointer"].value = st["pointer"].value, None
        st["depth"] += 1
    try:
        yield
    finally:
        with st["lock"]:
            st["depth"] -= 1
            if st["depth"] == 0 and st["pointer"] is not None:
                st["pointer"].value = st["saved"]


class Plant(Protocol):
    """What the loop needs from the physics (n robots; arrays are (n, ...))."""

    model: mujoco.MjModel  # the first (or only) robot's model
    index: RobotIndex  # its names and addresses, looked up once
    nsim: int
    ops: type  # ScalarOps or VectorOps

    def reader(self, field: str, adr) -> Callable[[], Sequence]:
        """A function reading ``field`` ("qpos" or "qvel") at ``adr``: one
        value per address, each a float or an (n,) array."""

    def set_qpos(self, qpos: np.ndarray) -> None:
        """Set the state ``(n, nq)`` at rest and run ``mj_forward``."""

    def set_wheel_ctrl(self, volts: Sequence) -> None:
        """Wheel inputs in the index's wheel order (each a float or an (n,) array)."""

    def set_wheel_torque(self, tau: np.ndarray) -> None:
        """Disturbance torques ``(n, wheels)`` at the wheel joints."""

    def step(self, nstep: int) -> None: ...

    def warnings(self) -> int:
        """Total count of MuJoCo's instability warnings so far."""

    def unstable(self) -> np.ndarray:
        """The same count per robot, ``(n,)``."""


def initial_qpos(qpos0: np.ndarray, idx: RobotIndex, poses: np.ndarray) -> np.ndarray:
    """qpos rows with the chassis at ``poses (n, 3)``, wheels at zero, on the floor.

    ``qpos0`` is (n, nq): each model's reference pose (its start height follows its wheel
    radius).
    """
    q = np.array(qpos0, dtype=float, copy=True)
    a = idx.root_qposadr
    q[:, a] = poses[:, 0]
    q[:, a + 1] = poses[:, 1]
    half = 0.5 * poses[:, 2]
    q[:, a + 3] = np.cos(half)
    q[:, a + 4] = 0.0
    q[:, a + 5] = 0.0
    q[:, a + 6] = np.sin(half)
    return q


class SinglePlant:
    """One robot on one ``MjData``; arrays are (1, ...) views, ``reader`` gives floats."""

    ops = ScalarOps

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self.data = mujoco.MjData(model)
        self.nsim = 1
        self.index = RobotIndex.from_model(model)
        act = self.index.actuator
        # Actuator ids in wheel order: a slice when they are 0..k-1 in that order (the
        # common case, and the fastest), else an index array.
        self._act = (slice(None) if np.array_equal(act, np.arange(model.nu)) else act)
        self._unstable = [int(w) for w in UNSTABLE]
        self._warning = self.data.warning

    def fresh(self) -> SinglePlant:
        """The same robot on a new ``MjData``, as this plant was made."""
        return SinglePlant(self.model)

    def reader(self, field: str, adr) -> Callable[[], tuple]:
        values, pick = getattr(self.data, field), operator.itemgetter(*adr)
        return lambda: pick(values.tolist())

    @property
    def qpos0(self) -> np.ndarray:
        return self.model.qpos0[None]

    @property
    def qpos(self):
        return self.data.qpos[None]

    @property
    def qvel(self):
        return self.data.qvel[None]

    def set_qpos(self, qpos: np.ndarray) -> None:
        self.data.qpos[:] = qpos[0]
        self.data.qvel[:] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def set_wheel_ctrl(self, volts) -> None:
        self.data.ctrl[self._act] = volts

    def set_wheel_torque(self, tau: np.ndarray) -> None:
        self.data.qfrc_applied[self.index.wheel_dofadr] = tau[0]

    def step(self, nstep: int) -> None:
        mujoco.mj_step(self.model, self.data, nstep=nstep)

    def warnings(self) -> int:
        counts = self._warning.number.tolist()
        return sum(counts[w] for w in self._unstable)

    def unstable(self) -> np.ndarray:
        return np.array([self.warnings()])


class BatchPlant:
    """n robots on one ``mujoco.batch.Batch``; every array is (n, ...)."""

    ops = VectorOps

    def __init__(self, models: Sequence[mujoco.MjModel], nthread: int = 0):
        import mujoco.batch

        self.models = list(models)
        self.model = self.models[0]
        self.nsim = len(self.models)
        self.index = RobotIndex.from_model(self.model)
        self.batch = mujoco.batch.Batch(self.model, nsim=self.nsim, nthread=nthread)
        self.batch.set_models(self.models)
        b = self.batch
        self._qpos, self._qvel = b.bind("qpos"), b.bind("qvel")
        self._ctrl, self._qfrc = b.bind("ctrl"), b.bind("qfrc_applied")
        self._act = self.index.actuator.tolist()
        self.nthread = nthread

    def fresh(self) -> BatchPlant:
        """The same robots on a new batch, as this plant was made."""
        return BatchPlant(self.models, nthread=self.nthread)

    @property
    def qpos0(self) -> np.ndarray:
        return np.array([m.qpos0 for m in self.models])

    @property
    def qpos(self) -> np.ndarray:
        return self._qpos

    @property
    def qvel(self) -> np.ndarray:
        return self._qvel

    def reader(self, field: str, adr) -> Callable[[], list[np.ndarray]]:
        values = getattr(self, "_" + field)
        adr = np.asarray(adr)
        return lambda: list(values[:, adr].T)

    def set_qpos(self, qpos: np.ndarray) -> None:
        self._qpos[:] = qpos
        self._qvel[:] = 0.0
        self.batch.forward()

    def set_wheel_ctrl(self, volts) -> None:
        for a, v in zip(self._act, volts, strict=True):
            self._ctrl[:, a] = v

    def set_wheel_torque(self, tau: np.ndarray) -> None:
        self._qfrc[:, self.index.wheel_dofadr] = tau

    def step(self, nstep: int) -> None:
        self.batch.step(nstep=nstep)

    def warnings(self) -> int:
        return int(self.unstable().sum())

    def unstable(self) -> np.ndarray:
        return self.batch.warning[:, [int(w) for w in UNSTABLE], 1].sum(axis=1)
