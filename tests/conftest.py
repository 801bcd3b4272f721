import os

# One BLAS thread per test process, set before numpy is first imported. The suite runs on
# two pytest-xdist workers on two cores; with OpenBLAS's default of a thread per core the
# workers' BLAS threads compete for the cores, and the small LAPACK calls the controllers
# make slow down five-fold (scipy's 3x3 DARE: 16.5 ms a call against 3.2 ms, measured
# with a Monte Carlo study beside it). The matrices are far below OpenBLAS's threading
# thresholds, so the results are the same bits.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from ddmr_mj.model.calibration import Calibration  # noqa: E402
from ddmr_mj.model.robot import NominalParameters, load_model  # noqa: E402
from ddmr_mj.study import calibrate  # noqa: E402


def pytest_sessionstart(session):
    """numba's cache of a compiled function is kept while its own file is unchanged, even
    when a kernel it calls in another module changed (ddmr_mj.core.blas under the EKF and
    the gain recursion): a stale cache would test old code. The package's cache is cleared
    once, before the workers start, so that the suite compiles what is there."""
    if hasattr(session.config, "workerinput"):  # an xdist worker: the controller did it
        return
    import pathlib

    import ddmr_mj

    for pattern in ("*.nbi", "*.nbc"):
        for path in pathlib.Path(ddmr_mj.__file__).parent.rglob(pattern):
            path.unlink(missing_ok=True)


_approx = pytest.approx


def _checked_approx(expected, rel=None, abs=None, nan_ok=False):
    """``pytest.approx``, refusing a non-zero expected value under 1e-9 without an explicit
    ``abs``: pytest's default absolute tolerance (1e-12) would then outweigh ``rel`` and let
    the comparison pass whatever it compares (it once hid an 8% error in a 9e-12 variance)."""
    if abs is None:
        try:
            values = np.abs(np.asarray(expected, dtype=float))
        except (TypeError, ValueError):
            values = np.zeros(0)
        tiny = values[(values > 0) & (values < 1e-9)]
        if tiny.size:
            raise ValueError(f"pytest.approx of {tiny[0]:.3g} needs an explicit abs= "
                             "(the default 1e-12 would decide the comparison)")
    return _approx(expected, rel=rel, abs=abs, nan_ok=nan_ok)


pytest.approx = _checked_approx


@pytest.fixture(scope="session")
def model():
    return load_model()


@pytest.fixture(scope="session")
def params(model):
    return NominalParameters.from_model(model)


@pytest.fixture(scope="session")
def calib():
    return Calibration.load()


@pytest.fixture(scope="session")
def identification():
    """One fresh run of the calibration manoeuvres (about 30 s on an idle core). Every test
    that uses it is in the xdist group ``identification`` (one worker runs them all, so the
    manoeuvres are driven once a session, not once a worker)."""
    return calibrate.identify()


@pytest.fixture
def failing_writes(monkeypatch):
    """``install(write, after=0)``: every file ``ddmr_mj.core.files`` writes after the first
    ``after`` calls ``write(fh, data)`` instead of writing (to fail as a full disk, or to be
    cut off half-way)."""

    def install(write, after: int = 0) -> None:
        from ddmr_mj.core import files as ddmr_files

        orig, count = os.fdopen, {"n": 0}

        class Failing:
            def __init__(self, fh):
                self.fh = fh

            def __enter__(self):
                return self

            def __exit__(self, *exc):
                self.fh.close()

            def write(self, data):
                write(self.fh, data)

        def fdopen(fd, *a, **k):
            count["n"] += 1
            fh = orig(fd, *a, **k)
            return fh if count["n"] <= after else Failing(fh)

        monkeypatch.setattr(ddmr_files.os, "fdopen", fdopen)

    return install


@pytest.fixture
def raise_at_call(monkeypatch):
    """``install(cls, call, exc=KeyboardInterrupt)``: ``cls.step`` raises ``exc()`` on its
    ``call``-th call, counted over all plants of that class (a Ctrl-C or SIGTERM in the
    middle of the physics). Runs not asked for the compiled loop run the Python loop, which
    calls ``step``."""

    def install(cls, call: int, exc=KeyboardInterrupt) -> None:
        monkeypatch.setenv("DDMR_MJ_COMPILED", "0")
        orig, count = cls.step, {"n": 0}

        def step(self, nstep):
            count["n"] += 1
            if count["n"] == call:
                raise exc()
            orig(self, nstep)

        monkeypatch.setattr(cls, "step", step)

    return install


@pytest.fixture
def nan_into_robot(monkeypatch):
    """``install(robot_index, call)``: after its ``call``-th step, each ``BatchPlant`` puts
    a NaN into robot ``robot_index``'s state (that one robot diverges; a fresh plant, as the
    compiled loop's hand-back makes, diverges at the same step, as real physics would). The
    Python loop, which calls ``step``, runs every batch not asked for the compiled loop."""

    def install(robot_index: int, call: int) -> None:
        from ddmr_mj.sim.plant import BatchPlant

        monkeypatch.setenv("DDMR_MJ_COMPILED", "0")

        orig = BatchPlant.step

        def step(self, nstep):
            orig(self, nstep)
            count = self.__dict__.setdefault("_nan_calls", [0])
            count[0] += 1
            if count[0] == call:
                self._qpos[robot_index, 0] = float("nan")

        monkeypatch.setattr(BatchPlant, "step", step)

    return install


@pytest.fixture
def interrupt_after_chunks(monkeypatch):
    """``install(done=1)``: ``engines.run_chunk`` raises KeyboardInterrupt when asked for
    chunk ``done + 1`` (the first ``done`` finish, as before a Ctrl-C); returns the list of
    the seeds each call was given. ``install.restore()`` puts the real one back."""
    from ddmr_mj.study import executors as engines

    real, calls = engines.run_chunk, []

    def install(done: int = 1) -> list:
        def cut(*task):
            calls.append(task[3])
            if len(calls) == done + 1:
                raise KeyboardInterrupt
            return real(*task)

        monkeypatch.setattr(engines, "run_chunk", cut)
        return calls

    install.restore = lambda: monkeypatch.setattr(engines, "run_chunk", real)
    return install
