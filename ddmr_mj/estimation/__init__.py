"""Estimators: a protocol, a registry, and the degree of belief.

An estimator turns each period's sensor readings into a pose estimate and its covariance.
The loop builds it as ``factory(nav, pose0, ops)`` (``nav``: the :class:`NavModel` of the
run, with its period ``nav.ts`` and calibrated half track; ``pose0 (n, 3)``: the start
poses; ``ops``: the backend, :mod:`ddmr_mj.core.numbers`) and calls, at every high-level
instant after the first, ``step(dr, dl, gyro, accel_y, true_pose)``:

* ``dr, dl``: right and left encoder rim displacements over the period (m);
* ``gyro``: the integrating gyro's mean yaw rate (rad/s), bias and noise included;
* ``accel_y``: the mean lateral specific force (m/s^2, positive left);
* ``true_pose (n, 3)``: the truth, for the ``truth`` reference only;

each a float for one robot (``ScalarOps``) or an (n,) array for a batch (``VectorOps``). It
returns ``(pose (n, 3), P_pose (n, 3, 3))``. The state behind them is the estimator's own
business (ours have 11 states, :mod:`ddmr_mj.estimation.navmodel`). An estimator that
updates from the IMU may also keep ``nis``, the step's normalised innovation squared of
the gyro and of the accelerometer, ``(y_i^2 / S_ii)`` (floats, or (n,) arrays; NaN for a
sensor it does not use): the loop records it and the Monte Carlo checks it against its
chi-square band; and ``innovation``, the same innovations normalised and signed,
``y_i / sqrt(S_ii)``, whose whiteness the Monte Carlo tests.

:data:`ESTIMATORS` maps each name to its single and (optional) batched implementation and
its capabilities; the command lines, the Monte Carlo and the NEES figures read it. See
``examples/complementary_filter.py`` for one registered from outside the package.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ddmr_mj.core.registry import Registry
from ddmr_mj.estimation.filters import (
    EKF,
    BatchEKF,
    FilterpyEKF,
    NavFilter,
    OdometryEstimator,
    TruthEstimator,
)
from ddmr_mj.estimation.navmodel import (
    ABLATIONS,
    GYRO_SCALE,
    NX,
    NZ,
    NavModel,
    initial_state,
    predict,
)
from ddmr_mj.estimation.paper import PaperEKF
from ddmr_mj.estimation.ukf import BatchUKF, FilterpyUKF

__all__ = ["ABLATIONS", "EKF", "ESTIMATORS", "GYRO_SCALE", "NX", "NZ", "BatchEKF", "BatchUKF",
           "Estimator",
           "FilterpyEKF", "FilterpyUKF", "NavFilter", "NavModel", "OdometryEstimator",
           "PaperEKF", "TruthEstimator", "belief", "initial_state", "make_estimator",
           "predict"]

#: The dead-reckoning baseline that the other estimators' figures are compared against.
BASELINE = "odometry"


class Estimator(Protocol):
    """What the loop needs from an estimator (see the module doc)."""

    @property
    def pose(self) -> np.ndarray:
        """``(n, 3)`` current pose estimates (x m, y m, theta rad)."""

    @property
    def p_pose(self) -> np.ndarray:
        """``(n, 3, 3)`` their covariance (zeros if the estimator keeps none)."""

    def step(self, dr, dl, gyro, accel_y, true_pose) -> tuple[np.ndarray, np.ndarray]: ...


#: Capability ``nees``: a filter whose P is a covariance to be checked for consistency
#: (the Monte Carlo reports its NEES, and its error against the baseline's).
ESTIMATORS = Registry("estimator")


def _considering(cls, states: tuple[int, ...] = (GYRO_SCALE,)):
    """``cls`` on the run's model with ``states`` as Schmidt-Kalman consider states."""
    def build(nav: NavModel, pose0: np.ndarray, ops):
        return cls(nav.considered(*states), pose0, ops)
    return build


#: The EKF and the UKF carry the gyro's scale error as a consider state (kept in P, never
#: updated: docs/ground_truth.md, "The explicit tyre"); the filters that update it are
#: ``ekf-scale-state`` and ``ukf-scale-state``. filterpy's UKF has no consider
#: states, so a single ``ukf`` run uses the batched UKF on one robot.
ESTIMATORS.register("ekf", _considering(EKF), batched=_considering(BatchEKF), nees=True,
                    gates=True,
                    description="11-state EKF, odometry + gyro + accelerometer, the gyro "
                                "scale a consider state")



ESTIMATORS.register("ekf-paper", PaperEKF, batched=PaperEKF, nees=True,
                    description="the paper's 3-state EKF, eqs. 24-30, gyro heading update")
ESTIMATORS.register("ukf", _considering(BatchUKF), batched=_considering(BatchUKF), nees=True,
                    gates=True,
                    description="the same models in a UKF")
ESTIMATORS.register("odometry", OdometryEstimator, batched=OdometryEstimator,
                    description="dead reckoning, the EKF's prediction alone")
ESTIMATORS.register("truth", TruthEstimator, batched=TruthEstimator,
                    description="the true pose (a reference)")
ESTIMATORS.register("ekf-scale-state", EKF, batched=BatchEKF, nees=True, gates=True,
                    description="the EKF updating the gyro scale state (lost on "
                                "the explicit tyre)")
ESTIMATORS.register("ukf-scale-state", FilterpyUKF, batched=BatchUKF, nees=True,
                    description="the UKF updating the gyro scale (filterpy's, single)")


def _lagged(cls):
    """``cls`` considering the gyro scale, on the run's model with the calibration's yaw
    lag in its prediction (:meth:`NavModel.with_yaw_lag`)."""
    def build(nav: NavModel, pose0: np.ndarray, ops):
        return cls(nav.with_yaw_lag().considered(GYRO_SCALE), pose0, ops)
    return build


ESTIMATORS.register("ekf-yaw-lag", _lagged(EKF), batched=_lagged(BatchEKF), nees=True,
                    gates=True,
                    description="the EKF with the chassis's calibrated yaw lag behind its "
                                "wheels in its prediction (more consistent, less accurate: "
                                "docs/ground_truth.md)")


def _ablated(cls, names: tuple[str, ...]):
    def build(nav: NavModel, pose0: np.ndarray, ops):
        return cls(nav.considered(GYRO_SCALE).ablated(*names), pose0, ops)
    return build


#: The ablation (experiments/ablation.py): the EKF with one of its additions over the
#: paper's filter removed, and with all of them removed.
for _name, _what in (*ABLATIONS.items(), ("all", "every addition removed: pose and rate, "
                                                  "gyro only")):
    ESTIMATORS.register(f"ekf-without-{_name}", _ablated(EKF, (_name,)),
                        batched=_ablated(BatchEKF, (_name,)), nees=True, gates=True,
                        ablation=_name,
                        description=f"the EKF, {_what}")
del _name, _what


def make_estimator(name: str, model: NavModel, pose0: np.ndarray, ops) -> Estimator:
    """Build the registered estimator ``name`` for ``len(pose0)`` robots on ``ops``."""
    return ESTIMATORS[name].build(ops.batched)(model, pose0, ops)


def belief(p_pose: np.ndarray) -> np.ndarray:
    """Degree of belief, eq. (31): ``bel = 1 - sqrt(det P)`` of the 3x3 pose covariance."""
    return 1.0 - np.sqrt(np.maximum(np.linalg.det(p_pose), 0.0))
