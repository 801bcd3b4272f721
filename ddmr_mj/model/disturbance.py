"""The paper's random disturbance torque at the wheels: its configuration and its draw."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ddmr_mj.core.numbers import first_order


@dataclasses.dataclass(frozen=True)
class DisturbanceConfig:
    """The paper's random disturbance torque tau_d, applied at each wheel joint.

    A first-order low-pass filtered white noise, independent per wheel, with stationary
    standard deviation ``std_nm`` and corner frequency ``cutoff_hz``, held constant over
    each low-level period. Defaults: 0.01 N m (about 10% of the friction-limited wheel
    torque mu m g r / 4 = 0.9 x 1.4 x 9.81 x 0.0325 / 4 = 0.10 N m) and 1 Hz (slow floor
    and gearbox irregularities, well inside the low-level bandwidth).
    """

    std_nm: float = 0.01
    cutoff_hz: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.std_nm) and self.std_nm >= 0):
            raise ValueError(f"disturbance std_nm must be >= 0, got {self.std_nm}")
        if not (math.isfinite(self.cutoff_hz) and self.cutoff_hz > 0):
            raise ValueError(f"disturbance cutoff_hz must be > 0, got {self.cutoff_hz}")

    def sample(self, rng: np.random.Generator, n: int, dt: float, wheels: int = 4
               ) -> np.ndarray:
        """``(n, wheels)`` torques (N m), one row per period ``dt``, stationary from the
        start."""
        a = math.exp(-2.0 * math.pi * self.cutoff_hz * dt)
        w = rng.standard_normal((n, wheels)) * (self.std_nm * math.sqrt(1.0 - a * a))
        state = rng.standard_normal(wheels) * self.std_nm
        return first_order(a, w, state)  # out[k] = a out[k-1] + w[k], out[-1] = state
