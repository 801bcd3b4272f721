"""Innovation gates: a chi-square test of each measurement before the filter takes it.

A consistent filter's normalised innovation squared of one scalar measurement, ``NIS =
y^2 / S``, is chi-square with 1 degree of freedom. A gate rejects a reading whose NIS
exceeds its threshold: the filter then skips that sensor's update for the step (its row of
the measurement model is dropped) and counts the rejection. This is Bar-Shalom's
validation gate, and what ROS robot_localization's ``*_rejection_threshold`` does (there
as a Mahalanobis distance, the square root of the NIS).

The gyro and the accelerometer each have their own gate (``[gates]`` in the config file;
:class:`GateConfig`). The encoders are not gated: they drive the filter's prediction, and
a slipping wheel shows as the gyro's innovation. Threshold ``None`` is no gate.
"""

from __future__ import annotations

import dataclasses
import math

from ddmr_mj.core.numbers import chi2_ppf

#: The readings a gate can reject, in the order of the filters' measurement vector.
GATED_SENSORS = ("gyro", "accel")


def threshold_for(probability: float, dof: int = 1) -> float:
    """The NIS below which a consistent filter's innovation lies with ``probability``."""
    if not 0.0 < probability < 1.0:
        raise ValueError(f"a gate's probability must be in (0, 1), got {probability!r}")
    return float(chi2_ppf(probability, dof))


@dataclasses.dataclass(frozen=True)
class GateConfig:
    """The NIS thresholds of the gyro's and the accelerometer's gates (1 dof each).

    ``None`` (the default) is no gate. 10.83 rejects a consistent filter's reading with
    probability 0.001 (:func:`threshold_for`); a Mahalanobis threshold of 3 to 5 (the form
    robot_localization's rejection thresholds take) is an NIS of 9 to 25.
    """

    gyro_nis: float | None = None
    accel_nis: float | None = None

    def __post_init__(self) -> None:
        for name in ("gyro_nis", "accel_nis"):
            value = getattr(self, name)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and value > 0):
                raise ValueError(f"gates {name} must be a positive NIS threshold (10.83 "
                                 f"rejects 1 consistent reading in 1000), got {value!r}")

    @property
    def active(self) -> bool:
        """True if any sensor is gated."""
        return self.gyro_nis is not None or self.accel_nis is not None

    @property
    def thresholds(self) -> tuple[float, float]:
        """(gyro, accel) thresholds, ``inf`` where there is no gate."""
        return tuple(math.inf if v is None else float(v)
                     for v in (self.gyro_nis, self.accel_nis))
