"""Does the calibration or the physics move the filters' consistency with the step?

    python experiments/archive/step_consistency.py [--scenario flower] [--runs 64] [--threads 2]

Issue 11, item 1: halving the physics step moves the EKF's ANEES by more than 10%. The
same perturbed robots (seeds 0..runs-1; the ideal IMU and the paper's three ranges, the
studies this was found in) under the EKF, three ways: at 1 ms with the 1 ms calibration,
at 0.5 ms with the 0.5 ms calibration, and at 0.5 ms with that calibration's noise terms
(``ddmr_mj.model.calibration.NOISE_TERMS``) replaced by the 1 ms calibration's. If the third
column stays where the second is, the physics moves the consistency; if it returns to the
first, the noise terms do. Prints the NEES per component and the NIS per sensor
(docs/ground_truth.md).
"""

from __future__ import annotations

import sys

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

from ddmr_mj.core.options import OneLineParser, int_at_least
from ddmr_mj.model.calibration import Calibration
from ddmr_mj.model.robot import CONTACT_MODEL
from ddmr_mj.sim.config import IDEAL_IMU_PAPER_RANGES, RunConfig
from ddmr_mj.study import montecarlo

#: The robot this study is about: the HBE-RoboCar on MuJoCo's contact (the default before
#: 0.7).
MODEL = CONTACT_MODEL

#: The calibration's terms that only set the filters' noise (not L_eff, r or beta).
ROWS = (("nees", "ANEES (3 dof)"), ("nees_position", "position NEES (2)"),
        ("nees_heading", "heading NEES (1)"), ("nis_gyro", "gyro NIS (1)"),
        ("nis_accel", "accelerometer NIS (1)"))


def column(scenario: str, runs: int, threads: int, step: float | None,
           noise_from: Calibration | None = None) -> dict:
    """The EKF's consistency figures at physics step ``step`` (None: the MJCF's), with the
    noise terms of ``noise_from`` if given."""
    cfg = RunConfig(model=MODEL, physics_dt=step, **IDEAL_IMU_PAPER_RANGES)
    calib = Calibration.load(model=MODEL, timestep=step)
    if noise_from is not None:
        calib = calib.with_noise_of(noise_from)
    real_load = Calibration.load
    Calibration.load = classmethod(lambda cls, *a, **k: calib)  # what prepare() reads
    try:
        rows, traces, _ = montecarlo.study(scenario, runs, ["ekf"], threads=threads,
                                           base=cfg)
    finally:
        Calibration.load = real_load
    s = montecarlo.summarise(rows, traces)["ekf"]
    out = {key: s[key]["average_nees"] for key, _ in ROWS}
    out["median RMS (cm)"] = 100 * s["figures"]["rms_position_error_m"]["median"]
    return out


def main(argv: list[str] | None = None) -> int:
    p = OneLineParser(prog="python experiments/archive/step_consistency.py", description=__doc__)
    p.add_argument("--scenario", choices=("eight", "flower", "square"), default="flower")
    p.add_argument("--runs", type=int_at_least("--runs", 2), default=64)
    p.add_argument("--threads", type=int_at_least("--threads", 0), default=0)
    args = p.parse_args(argv)
    one = Calibration.load(model=MODEL)
    cols = {"1 ms": column(args.scenario, args.runs, args.threads, None),
            "0.5 ms": column(args.scenario, args.runs, args.threads, 0.0005),
            "0.5 ms, 1 ms noise terms": column(args.scenario, args.runs, args.threads,
                                               0.0005, noise_from=one)}
    print(f"| {args.scenario}, ekf, {args.runs} robots | " + " | ".join(cols) + " |")
    print("| --- |" + " --- |" * len(cols))
    for key, label in (*ROWS, ("median RMS (cm)", "median RMS (cm)")):
        print(f"| {label} | " + " | ".join(f"{c[key]:.2f}" for c in cols.values()) + " |")
    return exits.OK


if __name__ == "__main__":
    sys.exit(exits.run_main(main))
