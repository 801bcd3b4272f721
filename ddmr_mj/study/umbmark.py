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
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.simulation import run_batch

#: Borenstein and Feng's square side (m) and runs per direction.
SIDE_M = 4.0
RUNS = 5
#: A run is lost when its estimate strays this far from the truth (m), at any time.
LOST_M = 0.5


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
        worst = np.max(np.hypot(*(tr.est_pose[..., :2] - tr.true_pose[..., :2]).transpose(
            2, 0, 1)), axis=1)
        out[name] = Direction(name, true_end - est_end, true_end - tr.true_pose[:, 0, :2],
                              worst)
    return out


def e_max_syst(result: dict[str, Direction]) -> float:
    """Borenstein and Feng's measure of systematic odometry error (m)."""
    return max(d.r_cg for d in result.values())
