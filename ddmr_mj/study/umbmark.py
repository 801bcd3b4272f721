"""Borenstein and Feng's UMBmark: the bidirectional square test of systematic odometry error.

J. Borenstein, L. Feng, "Measurement and correction of systematic odometry errors in mobile
robots", IEEE Trans. Robotics and Automation 12(6), 1996. The robot drives a square of side
4 m clockwise and counter-clockwise, ``runs`` times each, and returns to its start. For each
run the return-position error is ``eps = true - calculated``: the true final position minus
the one its estimator (in the paper, its odometry) computed. Each direction's errors form a
cluster with centre of gravity ``(x_cg, y_cg)``, ``r_cg = hypot(x_cg, y_cg)``, and the
measure of systematic odometry error is ``E_max,syst = max(r_cg,cw, r_cg,ccw)``.

Here the runs of one direction are the same robot with different seeds: each has its own
disturbance torque (the paper's tau_d, on for every run, standing in for the floor's
irregularities) and its own sensor noise. The robot is followed by feedback from its
estimator, as a real robot is, so the estimator is also what it believes it has done.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ddmr_mj.control.trajectories import SquareTrajectory
from ddmr_mj.core.kinematics import wrap_angle
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.simulation import run_batch

#: Borenstein and Feng's square side (m) and runs per direction.
SIDE_M = 4.0
RUNS = 5
#: A run is lost when its estimate strays this far from the truth (m), at any time.
LOST_M = 0.5
#: Seconds after each turn left out of a leg's weave (the turn's own transient).
SETTLE_S = 2.0


@dataclasses.dataclass(frozen=True)
class Direction:
    """One direction's runs: ``eps`` (runs, 2) true minus estimated final position (m),
    ``returned`` (runs, 2) true final minus start position (m), ``worst`` (runs,) each
    run's largest distance between its estimate and the truth (m)."""

    name: str
    eps: np.ndarray
    returned: np.ndarray
    worst: np.ndarray | None = None

    def lost(self, limit: float = LOST_M) -> int:
        """How many runs' estimate was ever farther than ``limit`` (m) from the truth."""
        return int(np.sum(self.worst > limit)) if self.worst is not None else 0

    @property
    def centre(self) -> np.ndarray:
        return self.eps.mean(axis=0)

    @property
    def r_cg(self) -> float:
        return float(np.hypot(*self.centre))


def bidirectional_square(config: RunConfig = RunConfig(estimator="odometry"),
                         runs: int = RUNS, side: float = SIDE_M, seed: int = 0,
                         nthread: int = 0) -> dict[str, Direction]:
    """Drive the square both ways, ``runs`` robots each (seeds ``seed .. seed+runs-1``),
    with ``config``'s robot and estimator and the disturbance torque on."""
    if runs < 1:
        raise ValueError(f"runs must be at least 1, got {runs}")
    cfg = dataclasses.replace(config, disturbance=True)
    out = {}
    for name, clockwise in (("cw", True), ("ccw", False)):
        traj = SquareTrajectory(side=side, clockwise=clockwise)
        tr = run_batch(traj, cfg, list(range(seed, seed + runs)), nthread=nthread).trace
        if tr.stopped is not None:
            raise RuntimeError(f"UMBmark {name}: {tr.stopped}")
        true_end, est_end = tr.true_pose[:, -1, :2], tr.est_pose[:, -1, :2]
        out[name] = Direction(name, true_end - est_end, true_end - tr.true_pose[:, 0, :2],
                              worst_distance(tr))
    return out


def e_max_syst(result: dict[str, Direction]) -> float:
    """Borenstein and Feng's measure of systematic odometry error (m)."""
    return max(d.r_cg for d in result.values())


def worst_distance(trace) -> np.ndarray:
    """``(robots,)``: each robot's largest distance between its estimate and the truth (m)."""
    return np.max(np.hypot(*(trace.est_pose[..., :2] - trace.true_pose[..., :2]).transpose(
        2, 0, 1)), axis=1)


def leg_masks(traj: SquareTrajectory, t: np.ndarray) -> list[np.ndarray]:
    """A boolean mask over the control steps ``t`` for each leg of the square's first lap:
    the first from its start, the others from ``SETTLE_S`` after their start, each to its
    end."""
    period = traj.leg_time + traj.turn_time
    n = np.minimum(t // period, 3).astype(int)
    tau = t - n * period
    on_leg = tau < traj.leg_time
    return [on_leg & (n == leg) & (tau >= (SETTLE_S if leg else 0.0)) for leg in range(4)]


def weave(traj: SquareTrajectory, trace) -> np.ndarray:
    """``(robots, 4)``: each robot's weave on each leg of ``trace`` (deg), the std of its
    true heading about the reference within the leg (a leg's constant offset, which a
    turn's error leaves, is not a weave); NaN for a leg the trace does not reach."""
    ref = trace.ref_pose if trace.ref_pose.ndim == 2 else trace.ref_pose[0]
    dev = np.degrees(wrap_angle(trace.true_pose[:, :, 2] - ref[None, :, 2]))
    legs = [dev[:, m].std(axis=1) if m.sum() > 1 else np.full(len(dev), np.nan)
            for m in leg_masks(traj, trace.t_hl)]
    return np.stack(legs, axis=1)
