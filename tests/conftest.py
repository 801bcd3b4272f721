import os

import pytest

from ddmr_mj import calibrate
from ddmr_mj.calibration import Calibration
from ddmr_mj.robot import NominalParameters, load_model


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
    """One fresh run of the calibration manoeuvres (about 2 s)."""
    return calibrate.identify()


@pytest.fixture
def failing_writes(monkeypatch):
    """``install(write, after=0)``: every file ``ddmr_mj.io`` writes after the first
    ``after`` calls ``write(fh, data)`` instead of writing (to fail as a full disk, or to be
    cut off half-way)."""

    def install(write, after: int = 0) -> None:
        from ddmr_mj import io as ddmr_io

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

        monkeypatch.setattr(ddmr_io.os, "fdopen", fdopen)

    return install
