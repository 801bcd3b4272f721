import pytest

from ddmr_mj import calibrate
from ddmr_mj.robot import Calibration, NominalParameters, load_model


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
