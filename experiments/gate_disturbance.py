"""The EKF with and without innovation gates at two and four times the expected disturbance.

    python experiments/gate_disturbance.py [--runs 64] [--gate 0.999]

The eight, one lap, seeds 0..runs-1, each robot perturbed; the disturbance torque tau_d at
2 and 4 times its default 0.01 N m (the filters are told the level). For odometry, the EKF
and the EKF gated at ``--gate`` (docs/gates.md): the median, p95 and largest RMS position
error, and the robots lost (RMS over 0.5 m). Prints the table; writes nothing.
"""

from __future__ import annotations

import sys

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

import numpy as np

from ddmr_mj.control.trajectories import eight
from ddmr_mj.core.options import OneLineParser, fraction, int_at_least
from ddmr_mj.estimation.gates import GateConfig
from ddmr_mj.model.disturbance import DisturbanceConfig
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.options import gates_with
from ddmr_mj.sim.simulation import run_batch
from ddmr_mj.study.metrics import tracking_metrics

LOST_M = 0.5


def _main(argv: list[str] | None = None) -> int:
    p = OneLineParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int_at_least("--runs", 1, 4096), default=64)
    p.add_argument("--gate", type=fraction("--gate", 1.0), default=0.999)
    args = p.parse_args(argv)
    seeds = list(range(args.runs))
    print(f"{'level':>5} {'estimator':<22} {'median cm':>9} {'p95 cm':>8} {'max cm':>8} "
          f"{'lost':>5}")
    for level in (2, 4):
        for name, est, gate in (("odometry", "odometry", None), ("ekf", "ekf", None),
                                (f"ekf --gate {args.gate:g}", "ekf", args.gate)):
            cfg = RunConfig(estimator=est, perturb=True,
                            disturbance_config=DisturbanceConfig(std_nm=0.01 * level),
                            gates=gates_with(GateConfig(), gate))
            tr = run_batch(eight(), cfg, seeds).trace
            rms = tracking_metrics(tr)["rms_position_error_m"][tr.diverged_at < 0]
            print(f"{level:>4}x {name:<22} {100 * np.median(rms):9.2f} "
                  f"{100 * np.percentile(rms, 95):8.2f} {100 * rms.max():8.2f} "
                  f"{int(np.sum(rms > LOST_M)) + int(np.sum(tr.diverged_at >= 0)):5d}",
                  flush=True)
    return exits.OK


if __name__ == "__main__":
    sys.exit(exits.run_main(_main))
