"""The effective-track ratio chi in the turning regimes of the calibration and of the eight.

    python experiments/archive/chi_regimes.py [--steps 0.002,0.001,0.0005,0.00025] [--out DIR]

Issue 11, item 1 (docs/ground_truth.md, "A calibration matched to the trajectories'
turning"). Odometry's error on the eight is the gap between the chi the eight turns at and
the calibrated one, so this measures, at each physics step:

- the committed calibration's chi (steady arcs and turns in place, fitted together);
- chi on slaloms: a yaw rate commanded as ``w sin(2 pi t / T)`` at forward speed ``v``,
  held by the calibration's PI loop (``manoeuvres.SidePI``), for every v in
  ``SPEEDS``, w in ``AMPLITUDES`` and T in ``PERIODS``; and their joint fit;
- chi on the nominal eight itself, driven by truth feedback (a diagnostic of the gap,
  never a calibration: the study does not fit anything on a trajectory it evaluates).

Each chi is the least-squares fit through the origin of the true yaw increment on
``(dR - dL) / (2 L)`` per control period (10 ms on the slaloms, with the rim displacements
of the true joint angles; the EKF's 20 ms on the eight, with the encoders'). Writes
``chi_regimes.md`` and ``chi_regimes.json`` in ``--out`` (default
``experiments/figures/convergence``). Under 2 minutes for the four steps.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

import mujoco
import numpy as np

from ddmr_mj.core.kinematics import wrap_angle, yaw_from_quat
from ddmr_mj.core.options import OneLineParser, UsageError, atomic_write_text, check_writable
from ddmr_mj.core.options import checked_physics_dt as checked_step
from ddmr_mj.model.calibration import Calibration
from ddmr_mj.model.manoeuvres import CHI_GUESS, CONTROL_PERIOD_S, SETTLE_S, SidePI
from ddmr_mj.model.robot import CONTACT_MODEL, NominalParameters, RobotIndex, load_model

#: The robot this study is about: the HBE-RoboCar on MuJoCo's contact (the default before
#: 0.7; the default since, the explicit tyre, does not hop).
MODEL = CONTACT_MODEL

REPO = Path(__file__).resolve().parents[2]
SPEEDS = (0.10, 0.14)  # m/s: the flower's and the eight's
AMPLITUDES = (0.2, 0.35, 0.6)  # rad/s: the eight's peak yaw rate is 0.35
PERIODS = (10.0, 20.0)  # s
CYCLES = 2


def fit(x: np.ndarray, y: np.ndarray) -> float:
    """chi of ``y = x / chi``, least squares through the origin."""
    return float((x @ x) / (x @ y))


def slalom(model: mujoco.MjModel, v: float, w: float, period: float,
           cycles: int = CYCLES) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) per control period of a slalom after ``SETTLE_S`` s of driving straight."""
    params, idx = NominalParameters.from_model(model), RobotIndex.from_model(model)
    right, left = list(idx.right), list(idx.left)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    pi = SidePI(model, data)
    nsub = round(CONTROL_PERIOD_S / model.opt.timestep)
    half = params.half_track
    n_settle = round(SETTLE_S / CONTROL_PERIOD_S)
    n = n_settle + round(cycles * period / CONTROL_PERIOD_S)
    quat = slice(idx.root_qposadr + 3, idx.root_qposadr + 7)
    xs, ys = np.empty(n - n_settle), np.empty(n - n_settle)
    for k in range(n):
        rate = w * math.sin(2 * math.pi * max(k - n_settle, 0) * CONTROL_PERIOD_S / period)
        pi.apply(data, np.array([v + CHI_GUESS * half * rate, v - CHI_GUESS * half * rate]))
        q0, yaw0 = data.qpos[idx.wheel_qposadr].copy(), float(yaw_from_quat(data.qpos[quat]))
        mujoco.mj_step(model, data, nsub)
        if k >= n_settle:
            d = (data.qpos[idx.wheel_qposadr] - q0) * params.wheel_radius
            xs[k - n_settle] = (d[right].mean() - d[left].mean()) / (2 * half)
            ys[k - n_settle] = float(wrap_angle(float(yaw_from_quat(data.qpos[quat])) - yaw0))
    return xs, ys


def eight_chi(step: float | None) -> float:
    """chi on the nominal eight under truth feedback (encoder increments, true yaw)."""
    from ddmr_mj.control.trajectories import eight
    from ddmr_mj.sim.config import RunConfig
    from ddmr_mj.sim.simulation import run

    res = run(eight(), RunConfig(estimator="truth", model=MODEL, physics_dt=step))
    enc, pose = res.trace.enc_disp[0], res.trace.true_pose[0]  # the one robot's
    x = (enc[1:, 0] - enc[1:, 1]) / (2 * res.setup.params.half_track)
    return fit(x, wrap_angle(np.diff(pose[:, 2])))


def measure(step: float | None) -> dict:
    model = load_model(MODEL, step)
    row = {"step_ms": model.opt.timestep * 1e3,
           "calibration": Calibration.load(model=MODEL, timestep=step).effective_track_ratio,
           "eight": eight_chi(step), "slaloms": {}}
    xs, ys = [], []
    for v in SPEEDS:
        for w in AMPLITUDES:
            for period in PERIODS:
                x, y = slalom(model, v, w, period)
                row["slaloms"][f"v={v} w={w} T={period:g}"] = fit(x, y)
                xs.append(x), ys.append(y)
    row["slalom_fit"] = fit(np.concatenate(xs), np.concatenate(ys))
    print(f"{row['step_ms']:g} ms: calibration {row['calibration']:.4f}, slaloms "
          f"{row['slalom_fit']:.4f}, eight {row['eight']:.4f}", flush=True)
    return row


def table(rows: list[dict]) -> str:
    out = ["| chi | " + " | ".join(f"{r['step_ms']:g} ms" for r in rows) + " |",
           "| --- |" + " --- |" * len(rows)]

    def line(label, values):
        out.append(f"| {label} | " + " | ".join(values) + " |")

    line("calibration (arcs and spins)", [f"{r['calibration']:.4f}" for r in rows])
    line("slaloms, joint fit", [f"{r['slalom_fit']:.4f}" for r in rows])
    for key in rows[0]["slaloms"]:
        line(f"slalom {key}", [f"{r['slaloms'][key]:.4f}" for r in rows])
    line("**the eight** (truth feedback)", [f"{r['eight']:.4f}" for r in rows])
    line("gap eight / calibration", [f"{100 * (r['eight'] / r['calibration'] - 1):+.2f}%"
                                     for r in rows])
    line("gap eight / slaloms", [f"{100 * (r['eight'] / r['slalom_fit'] - 1):+.2f}%"
                                 for r in rows])
    return "\n".join(out) + "\n"


def _main(argv: list[str] | None = None) -> None:
    p = OneLineParser(prog="python experiments/archive/chi_regimes.py",
                      description=__doc__.splitlines()[0])
    p.add_argument("--steps", default="0.002,0.001,0.0005,0.00025",
                   help="physics steps in seconds, comma-separated (each needs its "
                        "committed calibration)")
    p.add_argument("--out", type=Path, default=REPO / "experiments/figures/convergence")
    args = p.parse_args(argv)
    try:
        steps = [float(s) for s in args.steps.split(",")]
    except ValueError:
        steps = []
    if not steps or not all(s > 0 for s in steps):
        raise UsageError(f"--steps takes positive seconds, comma-separated, got "
                         f"{args.steps!r}")
    steps = [checked_step(s) for s in steps]
    for name in ("chi_regimes.md", "chi_regimes.json"):
        check_writable(args.out / name)
    for s in steps:
        Calibration.load(model=MODEL, timestep=s)  # missing: one line, before the work
    rows = [measure(s) for s in steps]
    atomic_write_text(args.out / "chi_regimes.json", json.dumps(rows, indent=2) + "\n")
    atomic_write_text(args.out / "chi_regimes.md", table(rows))
    print(table(rows))


def main(argv: list[str] | None = None) -> int:
    return exits.run_main(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
