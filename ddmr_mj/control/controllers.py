"""Controller protocols and registries: the high level (pose -> (v, omega)) and the low level
(side speeds -> side voltages).

A high-level controller is built once per run as ``factory(setup, config, n, ops)`` (the
run's :class:`~ddmr_mj.sim.setup.Setup`, with the reference ``setup.ref`` at the high-level
instants, the feedforward ``setup.u_d``, the period ``setup.ts``, the nominal
``setup.params`` and the calibration ``setup.calib``; ``n`` robots on the backend ``ops``)
and asked at each high-level instant ``j`` for ``command(j, pose) -> (v, omega)``, where
``pose = (x, y, theta)`` is the estimate (each a float, or an (n,) array).

A low-level controller is built as ``factory(setup, config, n, ops)`` too and called at
each low-level tick with ``step_sides(v_r, v_l, c_r, c_l) -> (u_r, u_l)``: the measured
and commanded rim speeds of each side (m/s) to each side's voltage (V), which the loop
applies to every wheel of that side.

The paper's controllers are registered as ``lqr`` in both (:mod:`ddmr_mj.control.highlevel`,
:mod:`ddmr_mj.control.lowlevel`); ``examples/pure_pursuit.py`` registers another from outside
the package.
"""

from __future__ import annotations

from typing import Protocol

from ddmr_mj.control import highlevel, lowlevel
from ddmr_mj.core.registry import Registry


class HighLevelController(Protocol):
    def command(self, j: int, pose) -> tuple: ...


class LowLevelController(Protocol):
    def step_sides(self, v_r, v_l, c_r, c_l) -> tuple: ...


def integral_lqr(setup, config, n: int, ops) -> lowlevel.IntegralLqr:
    """The paper's integral LQR of the side speeds (eqs. 8-13), clipped, with anti-windup;
    designed from the nominal parameters with a double pole at ``config.low_level_pole``."""
    pole = lowlevel.feasible_pole(setup.params, setup.calib, config.low_level_pole)
    design = lowlevel.design(setup.params, setup.calib, pole=pole)
    return lowlevel.IntegralLqr(design, setup.t_ll, n, ops=ops)


HIGH_LEVEL = Registry("high-level controller")
HIGH_LEVEL.register("lqr", highlevel.AdaptiveLqr, batched=highlevel.AdaptiveLqr,
                    description="the paper's adaptive discrete LQR on the error model")
LOW_LEVEL = Registry("low-level controller")
LOW_LEVEL.register("lqr", integral_lqr, batched=integral_lqr,
                   description="the paper's integral LQR of the side speeds, +-12 V")
