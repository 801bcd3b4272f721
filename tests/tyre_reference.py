"""A prototype: the HBE-RoboCar on an explicit tyre model instead of MuJoCo's contact, and
whether odometry's figures on the eight then converge in the physics step.

    python tests/tyre_reference.py [--runs 64] [--steps 0.001,0.0005]
        [--estimator odometry|ekf] [--noise own|committed] [--imu mpu6050|ideal]
        [--out DIR]

Issue 11, item 1 (docs/ground_truth.md, "Why nothing in the MJCF converged: the robot
hops"). ``experiments/archive/contact_hop.py`` shows the wheels leaving the floor in every turn,
because MuJoCo's convex contact can only slide by separating. This replaces the tyres'
MuJoCo contacts (their ``contype`` and ``conaffinity`` set to 0 in a copy of the MJCF) by
forces computed each physics step in a ``mjcb_passive`` callback, for each tyre sphere of
radius r and centre height z over the floor plane z = 0:

- normal: a spring-damper on the penetration ``delta = r - z``,
  ``N = max(K delta - C dz/dt, 0)``, with ``K`` giving ``STATIC_DEFLECTION_M`` under the
  wheel's share of the weight and ``C`` critical for that share of the mass;
- tangential: regularised Coulomb friction at the contact point,
  ``F = -mu N v / sqrt(|v|^2 + eps^2)``, v the point's velocity in the floor plane,
  mu the tyre geom's friction, eps ``SLIP_EPS``.

Each step is calibrated beside the copy (``ddmr-mj calibrate`` in this process, with the
callback installed), then ``--runs`` perturbed robots (seeds 0...) drive the eight with
the odometry estimator (or ``--estimator``), one ``run`` each (``mujoco.batch.Batch``
cannot call Python). Prints and writes ``explicit_tyre_ESTIMATOR.json`` and ``.md``: chi, the
wheels' share off the floor on the eight, and the median RMS and final errors with
their change between the first two steps and each robot's change. A prototype: the
callback is Python and the physics costs several times as much. The same force law in C,
the ``ddmr_mj.tyre`` engine plugin, is the robot ``hbe_robocar`` (``ddmr-mj tyre``),
which ``mujoco.batch`` runs; this callback stays as the independent implementation that
tests/test_tyre.py compares the plugin with, bit for bit.
"""

from __future__ import annotations

import functools
import json
import math
import sys
import tempfile
from pathlib import Path

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

import mujoco
import numpy as np

from ddmr_mj.core.options import OneLineParser, UsageError, atomic_write_text, check_writable
from ddmr_mj.core.options import checked_physics_dt as checked_step
from ddmr_mj.model.robot import RobotIndex
from ddmr_mj.model.tyre import SLIP_EPS, STATIC_DEFLECTION_M

REPO = Path(__file__).resolve().parent.parent
MJCF = REPO / "models" / "hbe_robocar.xml"
#: A robot whose RMS error exceeds this (m) is counted as lost in the report.
LOST_M = 0.5


@functools.cache
def _nominal() -> mujoco.MjModel:
    """The HBE-RoboCar as its MJCF has it (its mass and its own physics step)."""
    return mujoco.MjModel.from_xml_path(str(MJCF))


_BODY = mujoco.mjtObj.mjOBJ_BODY


class Tyres:
    """The explicit tyre forces of one model's wheels, added to ``qfrc_passive``."""

    def __init__(self, model: mujoco.MjModel):
        wheels = RobotIndex.from_model(model).wheels
        self.geoms = [model.geom(f"wheel_{w}_tyre").id for w in wheels]
        self.bodies = [int(model.geom_bodyid[g]) for g in self.geoms]
        # The tyre's stiffness and damping are the nominal robot's, whatever a perturbed
        # robot's mass: its share of the nominal weight (read from the MJCF).
        # (tyre.constants' arithmetic, without the mj_forward of NominalParameters, which
        # would call this callback again from inside it.)
        share = mujoco.mj_getTotalmass(_nominal()) / len(self.geoms)
        self.k = share * -model.opt.gravity[2] / STATIC_DEFLECTION_M
        self.c = 2.0 * math.sqrt(self.k * share)
        self._v6, self._force, self._point, self._zero = (np.zeros(6), np.zeros(3),
                                                          np.zeros(3), np.zeros(3))
        # (geom, body, radius, friction) per tyre: fixed for a compiled model.
        self.wheels = [(g, b, float(model.geom_size[g, 0]), float(model.geom_friction[g, 0]))
                       for g, b in zip(self.geoms, self.bodies, strict=True)]
        self.off = 0  # wheel-steps with a tyre off the floor
        self.steps = 0

    def add(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        # Plain floats, not small numpy arrays: this runs at every physics step.
        xpos, v6, force, point = data.geom_xpos, self._v6, self._force, self._point
        k, c, eps2 = self.k, self.c, SLIP_EPS * SLIP_EPS
        for g, b, radius, mu in self.wheels:
            cx, cy, cz = xpos[g].tolist()
            depth = radius - cz
            self.steps += 1
            if depth <= 0.0:
                self.off += 1
                continue
            # The tyre sphere is centred on its wheel body's origin: the velocity there,
            # then at the contact point (cx, cy, 0), cz below the centre.
            mujoco.mj_objectVelocity(model, data, _BODY, b, v6, 0)
            wx, wy, _, vx, vy, vz = v6.tolist()
            sx, sy = vx - wy * cz, vy + wx * cz
            normal = max(k * depth - c * vz, 0.0)
            scale = -mu * normal / math.sqrt(sx * sx + sy * sy + eps2)
            force[0], force[1], force[2] = scale * sx, scale * sy, normal
            point[0], point[1] = cx, cy
            mujoco.mj_applyFT(model, data, force, self._zero, point, b, data.qfrc_passive)


class _Callback:
    """``mjcb_passive``: one :class:`Tyres` per model it is called with."""

    def __init__(self):
        self.tyres: dict[int, tuple[mujoco.MjModel, Tyres]] = {}
        self.last: Tyres | None = None

    def __call__(self, model, data) -> None:
        key = id(model)
        entry = self.tyres.get(key)
        if entry is None or entry[0] is not model:
            entry = (model, Tyres(model))
            self.tyres[key] = entry
        self.last = entry[1]
        entry[1].add(model, data)


class installed:
    """``mjcb_passive`` set to ``callback`` in the block, but not while a model compiles
    (MuJoCo's Python bindings cannot hand a model under compilation to a callback)."""

    def __init__(self, callback):
        self.callback = callback

    def __enter__(self):
        self.saved = (mujoco.MjSpec.compile, mujoco.MjModel.from_xml_path,
                      mujoco.MjModel.from_xml_string)
        cb = self.callback

        def bare(fn):
            def call(*a, **k):
                mujoco.set_mjcb_passive(None)
                try:
                    return fn(*a, **k)
                finally:
                    mujoco.set_mjcb_passive(cb)
            return call

        mujoco.MjSpec.compile = bare(self.saved[0])
        mujoco.MjModel.from_xml_path = staticmethod(bare(self.saved[1]))
        mujoco.MjModel.from_xml_string = staticmethod(bare(self.saved[2]))
        mujoco.set_mjcb_passive(cb)
        return self

    def __exit__(self, *exc):
        mujoco.set_mjcb_passive(None)
        mujoco.MjSpec.compile = self.saved[0]
        mujoco.MjModel.from_xml_path = staticmethod(self.saved[1])
        mujoco.MjModel.from_xml_string = staticmethod(self.saved[2])


def frictionless_copy(directory: Path) -> Path:
    """The MJCF with its tyres' MuJoCo contacts turned off, written in ``directory``."""
    spec = mujoco.MjSpec.from_file(str(MJCF))
    for w in RobotIndex.from_model(_nominal()).wheels:
        tyre = spec.geom(f"wheel_{w}_tyre")
        tyre.contype, tyre.conaffinity = 0, 0
    path = directory / "hbe_robocar_explicit_tyre.xml"
    path.write_text(spec.to_xml())
    return path


def study_in_process(path: Path, step: float, runs: int, estimator: str,
                     noise: str = "own", imu: str | None = None) -> dict:
    """:func:`study` with its own callback (one process per step)."""
    callback = _Callback()
    with installed(callback):
        return study(path, step, runs, callback, estimator, noise, imu)


def study(path: Path, step: float, runs: int, callback: _Callback,
          estimator: str = "odometry", noise: str = "own", imu: str | None = None) -> dict:
    from ddmr_mj.control.trajectories import eight
    from ddmr_mj.model.calibration import Calibration
    from ddmr_mj.sim.config import RunConfig, SensorConfig
    from ddmr_mj.sim.options import sensors_with
    from ddmr_mj.sim.simulation import run
    from ddmr_mj.study import calibrate
    from ddmr_mj.study.metrics import tracking_metrics

    dt = None if abs(step - _nominal().opt.timestep) < 1e-12 else step
    args = ["--model", str(path)]
    if dt is not None:
        args += ["--physics-dt", str(dt)]
    if calibrate.main(args):
        raise UsageError(f"the calibration at {step:g} s failed")
    cal = Calibration.load(model=path, timestep=dt)
    if noise == "committed":
        # The MJCF's own step's (1 ms) at every step, so that only the physics step
        # differs between the steps' filters.
        cal = cal.with_noise_of(Calibration.load(model=MJCF))  # MuJoCo's contact's
        Calibration.load = classmethod(lambda cls, *a, **k: cal)  # what prepare() reads
    rms, final = [], []
    sensors = sensors_with(SensorConfig(), imu, None)
    nominal = run(eight(), RunConfig(estimator=estimator, model=str(path), physics_dt=dt,
                                     sensors=sensors))
    off = callback.last.off / max(callback.last.steps, 1)
    for seed in range(runs):
        res = run(eight(), RunConfig(estimator=estimator, model=str(path), physics_dt=dt,
                                     perturb=True, seed=seed, sensors=sensors))
        s = {k: float(v[0]) for k, v in tracking_metrics(res.trace).items()}
        rms.append(s["rms_position_error_m"]), final.append(s["final_position_error_m"])
        print(f"  {step * 1e3:g} ms robot {seed}: rms {rms[-1] * 100:.2f} cm", flush=True)
    ns = {k: float(v[0]) for k, v in tracking_metrics(nominal.trace).items()}
    return {"step_ms": step * 1e3, "estimator": estimator, "noise": noise,
            "imu": imu or "default",
            "chi": cal.effective_track_ratio,
            "nominal_rms_m": ns["rms_position_error_m"],
            "nominal_wheel_steps_off_floor": off, "rms_m": rms, "final_m": final}


def _main(argv: list[str] | None = None) -> None:
    p = OneLineParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=64)
    p.add_argument("--steps", default="0.001,0.0005")
    p.add_argument("--estimator", choices=("odometry", "ekf"), default="odometry")
    p.add_argument("--noise", choices=("own", "committed"), default="own",
                   help="the filter's noise terms: the tyre calibration's (own) or the "
                        "committed calibration's on MuJoCo's contact")
    p.add_argument("--imu", choices=("mpu6050", "ideal"), default=None,
                   help="the IMU error model (default: the package's, mpu6050)")
    p.add_argument("--jobs", type=int, default=2, help="processes, one step each (2)")
    p.add_argument("--out", type=Path, default=REPO / "experiments/figures/convergence")
    args = p.parse_args(argv)
    if args.jobs < 1:
        raise UsageError(f"--jobs must be at least 1, not {args.jobs}")
    if args.runs < 2:
        raise UsageError(f"--runs must be at least 2, not {args.runs}")
    try:
        steps = [checked_step(float(s)) for s in args.steps.split(",")]
    except ValueError:
        raise UsageError(f"--steps: not a list of numbers: {args.steps!r}") from None
    stem = (f"explicit_tyre_{args.estimator}"
            + ("" if args.noise == "own" else f"_{args.noise}_noise")
            + ("" if args.imu is None else f"_{args.imu}_imu"))
    for name in (f"{stem}.json", f"{stem}.md"):
        check_writable(args.out / name)
    from concurrent.futures import ProcessPoolExecutor

    with tempfile.TemporaryDirectory() as tmp:
        path = frictionless_copy(Path(tmp))
        # One process per step, each calibrating its own file beside the copy.
        with ProcessPoolExecutor(max_workers=min(len(steps), args.jobs)) as pool:
            own = float(_nominal().opt.timestep)
            rows = list(pool.map(study_in_process, [path] * len(steps),
                                 [s or own for s in steps], [args.runs] * len(steps),
                                 [args.estimator] * len(steps), [args.noise] * len(steps),
                                 [args.imu] * len(steps)))
    atomic_write_text(args.out / f"{stem}.json", json.dumps(rows, indent=1) + "\n")
    atomic_write_text(args.out / f"{stem}.md", report(rows))
    print(report(rows))


def report(rows: list[dict]) -> str:
    lines = [f"The eight, {rows[0]['estimator']}, {len(rows[0]['rms_m'])} perturbed robots "
             "(seeds 0...); `python tests/tyre_reference.py`.", "",
             "| step | chi | nominal RMS | tyre-steps off the floor (nominal) | "
             f"median RMS | median final | robots over {LOST_M:g} m RMS |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['step_ms']:g} ms | {r['chi']:.4f} | {r['nominal_rms_m'] * 100:.2f} cm"
                     f" | {r['nominal_wheel_steps_off_floor']:.1%} | "
                     f"{np.median(r['rms_m']) * 100:.2f} cm | "
                     f"{np.median(r['final_m']) * 100:.2f} cm | "
                     f"{int(np.sum(np.array(r['rms_m']) > LOST_M))} |")
    if len(rows) >= 2:
        a, b = rows[0], rows[1]
        for key, name in (("rms_m", "RMS"), ("final_m", "final error")):
            x, y = np.array(a[key]), np.array(b[key])
            lines.append("")
            rel = np.abs(y - x) / x
            lines.append(f"{name}, {a['step_ms']:g} -> {b['step_ms']:g} ms: median "
                         f"{np.median(x) * 100:.2f} -> {np.median(y) * 100:.2f} cm "
                         f"({np.median(y) / np.median(x) - 1:+.3%}); robot by robot the "
                         f"|change| is {np.median(rel):.3%} in median and {rel.max():.2%} at "
                         f"most, correlation {np.corrcoef(x, y)[0, 1]:.6f}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    return exits.run_main(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
