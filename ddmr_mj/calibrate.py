"""Identify the skid-steer effective track width of the nominal MuJoCo robot.

``ddmr-mj calibrate [--model PATH] [--out PATH] [--check]`` (or ``python -m
ddmr_mj.calibrate``) drives the nominal robot through steady
arcs and turns in place, each held by a simple PI loop on the encoder side speeds (not the
LQR, which is designed from this file's result), and fits

    omega_true = (V_R - V_L) / (2 chi L)

by least squares through the origin over all arcs and spins. ``chi`` is the effective-track
ratio and ``L_eff = chi L`` the half track that the odometry, the EKF, the high-level
controller's eq. (23) and the low-level design model use. Straight drives identify the
effective rolling radius (the soft contact lets the tyre sink by tens of microns, so the
robot travels slightly less than ``r`` times the wheel angle); the encoders are converted
to distance with it. The arcs also identify the sideslip coefficient ``beta``: in a steady
arc the chassis drifts outward at ``-beta v omega``. The file records its provenance:
the MJCF's SHA-256, MuJoCo version, date, every manoeuvre and the fit residuals.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import sys
from pathlib import Path

from ddmr_mj import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

import mujoco
import numpy as np

from ddmr_mj.backend import ScalarOps
from ddmr_mj.calibration import Calibration
from ddmr_mj.io import (
    OneLineParser,
    UsageError,
    add_physics_dt_option,
    add_robot_options,
    atomic_write_text,
    check_writable,
    checked_physics_dt,
    prog_name,
)
from ddmr_mj.kinematics import yaw_from_quat
from ddmr_mj.robot import (
    SHIPPED,
    NominalParameters,
    RobotIndex,
    calibration_path,
    in_checkout,
    load_model,
    model_path,
    model_sha256,
)
from ddmr_mj.sensors import Encoders, integrating_imu

#: Forward speeds (m/s) and commanded turn radii (m) of the arc grid: 6 x 2 = 12 arcs.
ARC_SPEEDS = (0.05, 0.10, 0.15, 0.20, 0.25, 0.30)
ARC_RADII = (0.5, 1.0)
#: Wheel rim speeds (m/s) of the turns in place.
SPIN_SPEEDS = (0.08, 0.15)
#: Speeds (m/s) of the straight drives that identify the effective rolling radius.
STRAIGHT_SPEEDS = (0.05, 0.10, 0.20)
#: Guess of chi used only to turn (v, R) into wheel commands; the fit does not depend on it.
CHI_GUESS = 1.6
SETTLE_S = 3.0
MEASURE_S = 3.0
CONTROL_PERIOD_S = 0.01
#: The accelerometer vibration is measured at this sample period (20 ms, the EKF's).
IMU_TICKS = 2


@dataclasses.dataclass(frozen=True)
class SteadyState:
    v_right_cmd: float
    v_left_cmd: float
    v_right: float  # side-mean rim speed r * wheel joint velocity, m/s
    v_left: float
    omega: float  # true chassis yaw rate, rad/s
    forward_speed: float  # true chassis speed along its heading, m/s
    lateral_speed: float  # true chassis speed to its left (sideslip), m/s
    accel_vibration: float  # std of the 20 ms mean lateral specific force, m/s^2

    def ratio(self, half_track: float) -> float:
        """Effective-track ratio (V_R - V_L) / (2 L omega)."""
        return (self.v_right - self.v_left) / (2.0 * half_track * self.omega)


def drive_steady(model: mujoco.MjModel, v_right: float, v_left: float,
                 settle: float = SETTLE_S, measure: float = MEASURE_S) -> SteadyState:
    """Hold side rim speeds with a PI loop on encoder speeds; average the steady state."""
    params = NominalParameters.from_model(model)
    idx = RobotIndex.from_model(model)
    right, left, to_wheels = list(idx.right), list(idx.left), list(idx.side_of_wheel)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    enc = Encoders(params.encoder_counts_per_wheel_rev)
    nsub = round(CONTROL_PERIOD_S / model.opt.timestep)
    target = np.array([v_right, v_left])
    # Feedforward: the no-load voltage for the target speed; PI on the side speed error.
    k_ff = params.emf_constant * params.gear / params.wheel_radius
    kp, ki = 20.0, 200.0
    integ = np.zeros(2)
    last = enc.counts(data.qpos[idx.wheel_qposadr])
    n_settle = round(settle / CONTROL_PERIOD_S)
    n_total = n_settle + round(measure / CONTROL_PERIOD_S)
    acc = np.zeros(6)
    lateral = []
    prev_v = prev_yaw = None
    for k in range(n_total):
        counts = enc.counts(data.qpos[idx.wheel_qposadr])
        rim = enc.angle(counts - last) * params.wheel_radius / CONTROL_PERIOD_S
        last = counts
        meas = np.array([rim[right].mean(), rim[left].mean()])
        err = target - meas
        integ += err * CONTROL_PERIOD_S
        side_u = np.clip(k_ff * target + kp * err + ki * integ, -params.voltage_limit,
                         params.voltage_limit)
        data.ctrl[idx.actuator] = side_u[to_wheels]
        for _ in range(nsub):
            mujoco.mj_step(model, data)
            if k >= n_settle:
                wv = data.qvel[idx.wheel_dofadr] * params.wheel_radius
                yaw = float(yaw_from_quat(data.qpos[idx.root_qposadr + 3: idx.root_qposadr + 7]))
                vx, vy = data.qvel[idx.root_dofadr: idx.root_dofadr + 2]
                acc += (wv[right].mean(), wv[left].mean(),
                        data.qvel[idx.root_dofadr + 5],
                        vx * math.cos(yaw) + vy * math.sin(yaw),
                        -vx * math.sin(yaw) + vy * math.cos(yaw), 1.0)
        if k >= n_settle and k % IMU_TICKS == 0:
            # The loop's integrating IMU: mean lateral specific force over 20 ms.
            yaw = float(yaw_from_quat(data.qpos[idx.root_qposadr + 3: idx.root_qposadr + 7]))
            vel = data.qvel[idx.root_dofadr: idx.root_dofadr + 2].tolist()
            if prev_v is not None:
                lateral.append(integrating_imu(ScalarOps, IMU_TICKS * CONTROL_PERIOD_S,
                                               prev_yaw, yaw, prev_v, vel)[1])
            prev_v, prev_yaw = vel, yaw
    mean = acc[:5] / acc[5]
    return SteadyState(v_right, v_left, *map(float, mean), float(np.std(lateral)))


#: Share of the robot's no-load rim speed a manoeuvre may ask of a wheel (the loop's rule).
SPEED_MARGIN = 0.7


def manoeuvres(half_track: float, max_rim_speed: float = math.inf
               ) -> list[tuple[str, float, float]]:
    """(label, V_R, V_L) commands: the arcs, the turns in place and the straight drives,
    leaving out any that asks a wheel for more than ``max_rim_speed`` (m/s)."""
    out = []
    for v in ARC_SPEEDS:
        for radius in ARC_RADII:
            dv = v / radius * half_track * CHI_GUESS
            out.append((f"arc v={v} R={radius}", v + dv, v - dv))
    for s in SPIN_SPEEDS:
        out.append((f"spin {s}", s, -s))
    for v in STRAIGHT_SPEEDS:
        out.append((f"straight {v}", v, v))
    return [m for m in out if max(abs(m[1]), abs(m[2])) <= max_rim_speed]


#: Disturbed eights (seeds, simulated seconds) that measure the disturbance's slip.
DISTURBANCE_SEEDS = (0, 1, 2)
DISTURBANCE_DURATION_S = 60.0
#: Window (periods) over which slip increments are summed: tau_d is band-limited at 1 Hz,
#: so its slips are correlated over about a second; a window's variance / its length is
#: the white-noise-equivalent variance per period.
DISTURBANCE_WINDOW = 50


def disturbance_slip(calib_partial, model: str | None = None,
                     timestep: float | None = None) -> dict:
    """Longitudinal and lateral slip per period caused by the documented disturbance.

    The nominal robot drives the eight under true-pose feedback with the disturbance on;
    each period's true displacement is compared with the odometry model's prediction from
    the encoder increments (in the robot's frame), with the disturbance off as the
    baseline. Returns white-equivalent standard deviations per period.
    """
    from ddmr_mj.config import RunConfig
    from ddmr_mj.estimators import NavModel
    from ddmr_mj.perturbation import DisturbanceConfig
    from ddmr_mj.simulation import run
    from ddmr_mj.trajectories import eight

    out = {}
    for disturbed in (False, True):
        along, lateral = [], []
        for seed in DISTURBANCE_SEEDS:
            cfg = RunConfig(estimator="truth", disturbance=disturbed, seed=seed,
                            duration=DISTURBANCE_DURATION_S, model=model,
                            physics_dt=timestep)
            res = run(eight(), cfg, calib=calib_partial)
            tr, nav = res.trace, NavModel.build(res.setup.params, calib_partial,
                                                cfg.sensors, res.setup.ts)
            x = np.zeros((len(tr.t_hl) - 1, 7))
            x[:, :3] = tr.true_pose[0, :-1]
            x[:, 5:] = 1.0
            pred = nav.motion(x, tr.enc_disp[0, 1:, 0], tr.enc_disp[0, 1:, 1])[:, :3]
            d = tr.true_pose[0, 1:, :2] - pred[:, :2]
            th = tr.true_pose[0, 1:, 2]
            for arr, val in ((along, d[:, 0] * np.cos(th) + d[:, 1] * np.sin(th)),
                             (lateral, -d[:, 0] * np.sin(th) + d[:, 1] * np.cos(th))):
                m = len(val) // DISTURBANCE_WINDOW
                sums = val[: m * DISTURBANCE_WINDOW].reshape(m, -1).sum(axis=1)
                arr.extend(sums)
        out[disturbed] = (np.std(along) / np.sqrt(DISTURBANCE_WINDOW),
                          np.std(lateral) / np.sqrt(DISTURBANCE_WINDOW))
    # The disturbance's own share: variances add.
    extra = [np.sqrt(max(out[True][i] ** 2 - out[False][i] ** 2, 0.0)) for i in range(2)]
    return {"along_m": round(float(extra[0]), 12), "lateral_m": round(float(extra[1]), 12),
            "undisturbed_along_m": round(float(out[False][0]), 12),
            "undisturbed_lateral_m": round(float(out[False][1]), 12),
            "period_s": 0.02, "window_periods": DISTURBANCE_WINDOW,
            "disturbance_std_nm": DisturbanceConfig().std_nm,
            "disturbance_cutoff_hz": DisturbanceConfig().cutoff_hz,
            "seeds": list(DISTURBANCE_SEEDS), "duration_s": DISTURBANCE_DURATION_S}


def identify(model_file: str | None = None, timestep: float | None = None) -> dict:
    """Run every manoeuvre on the robot ``model_file`` (None: the HBE-RoboCar) at physics
    step ``timestep`` (None: the MJCF's) and fit chi; returns the calibration document."""
    model = load_model(model_file, timestep)
    params = NominalParameters.from_model(model)
    sha = model_sha256(model_file)
    rows, x, y, rim, fwd = [], [], [], [], []
    limit = SPEED_MARGIN * params.no_load_wheel_speed * params.wheel_radius
    for label, vr, vl in manoeuvres(params.half_track, limit):
        ss = drive_steady(model, vr, vl)
        row = {"manoeuvre": label, **{k: round(v, 12) for k, v in
                                      dataclasses.asdict(ss).items()}}
        if label.startswith("straight"):
            rim.append(0.5 * (ss.v_right + ss.v_left))
            fwd.append(ss.forward_speed)
            row["rolling_radius_ratio"] = round(fwd[-1] / rim[-1], 12)
        else:
            row["effective_track_ratio"] = round(ss.ratio(params.half_track), 12)
            x.append((ss.v_right - ss.v_left) / (2.0 * params.half_track))
            y.append(ss.omega)
        rows.append(row)
    x, y = np.array(x), np.array(y)
    rim, fwd = np.array(rim), np.array(fwd)
    rolling = float(rim @ fwd / (rim @ rim))
    # Sideslip: in a steady arc the chassis drifts outward, lateral = -beta v omega.
    arcs_only = [r for r in rows if r["manoeuvre"].startswith("arc")]
    vw = np.array([r["forward_speed"] * r["omega"] for r in arcs_only])
    lat = np.array([r["lateral_speed"] for r in arcs_only])
    beta = float(-(vw @ lat) / (vw @ vw))
    beta_dev = float(np.max(np.abs(-lat / vw - beta)))
    inv_chi = float(x @ y / (x @ x))
    chi = 1.0 / inv_chi
    resid = y - inv_chi * x
    ratios = np.array([r["effective_track_ratio"] for r in rows
                       if "effective_track_ratio" in r])
    arcs = np.array([r["effective_track_ratio"] for r in arcs_only])
    identified = {
            "effective_track_ratio": round(chi, 12),
            "effective_half_track_m": round(chi * params.half_track, 12),
            "track_ratio_rel_std": round(float(np.std(ratios) / np.median(ratios)), 12),
            "track_ratio_max_rel_dev": round(float(np.max(np.abs(ratios / chi - 1))), 12),
            "accel_vibration_std_mps2": round(float(np.sqrt(np.mean(
                [r["accel_vibration"] ** 2 for r in rows]))), 12),
            "accel_vibration_period_s": IMU_TICKS * CONTROL_PERIOD_S,
            "rolling_radius_ratio": round(rolling, 12),
            "effective_wheel_radius_m": round(rolling * params.wheel_radius, 12),
            "sideslip_coefficient_s": round(beta, 12),
            "sideslip_coefficient_max_dev_s": round(beta_dev, 12),
    }
    partial = Calibration.from_identified(identified, sha, float(np.sqrt(np.mean(resid**2))))
    identified["disturbance_slip"] = disturbance_slip(partial, model_file, timestep)
    path = model_path(model_file)
    return {
        "identified": identified,
        "provenance": {
            "command": "ddmr-mj calibrate" + ("" if model_file is None
                                              else f" --model {model_file}")
                       + ("" if timestep is None else f" --physics-dt {timestep:g}"),
            "model_file": path.name,
            "model_sha256": sha,
            "mujoco_version": mujoco.__version__,
            "timestep_s": float(model.opt.timestep),
            "date": _dt.date.today().isoformat(),
            "method": ("chi: least squares through the origin of omega_true on "
                       "(V_R - V_L)/(2L) over the arcs and spins; rolling radius: least "
                       "squares of the true forward speed on the mean rim speed over the "
                       "straight drives; V from the true wheel joint "
                       "speeds times the nominal radius; each manoeuvre held by a PI loop "
                       f"on encoder side speeds for {SETTLE_S} s, then averaged over "
                       f"{MEASURE_S} s"),
            "fit": {
                "residual_rms_rad_s": round(float(np.sqrt(np.mean(resid**2))), 12),
                "residual_max_rad_s": round(float(np.max(np.abs(resid))), 12),
                "arc_ratio_min": round(float(arcs.min()), 12),
                "arc_ratio_median": round(float(np.median(arcs)), 12),
                "arc_ratio_max": round(float(arcs.max()), 12),
            },
            "geometric_half_track_m": params.half_track,
        },
        "manoeuvres": rows,
    }


def flatten(d: dict, prefix: str = ""):
    """(dotted key, value) pairs of a nested dict."""
    for k, v in d.items():
        if isinstance(v, dict):
            yield from flatten(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def _main(argv: list[str] | None) -> int:
    from ddmr_mj import __version__

    parser = OneLineParser(
        prog=prog_name("calibrate", "python -m ddmr_mj.calibrate"),
        description="Identify the effective track width, rolling radius, sideslip and "
                    "slip noise of a robot's nominal MuJoCo model and write its "
                    "calibration file.",
        epilog="The default --out is <model>.calibration.json beside the MJCF: for the\n"
               "shipped robots that needs a source checkout (an installed copy needs\n"
               "--out); for --model PATH it is beside PATH.\n",
    )
    parser.add_argument("--version", action="version", version=f"ddmr_mj {__version__}")
    add_robot_options(parser, SHIPPED, plugins=False)
    parser.add_argument("--out", metavar="PATH", type=Path, default=None,
                        help="where to write the JSON (default, in a checkout: the "
                             "committed file next to the MJCF)")
    add_physics_dt_option(parser)
    parser.add_argument("--check", action="store_true",
                        help="compare against the committed file instead of writing "
                             "(exit 4 if they differ by more than 1e-6 relative)")
    args = parser.parse_args(argv)
    if args.check and args.out is not None:
        raise UsageError("--check compares with the committed file and writes nothing; "
                         "drop --out")
    out, model = args.out, args.model
    shipped = model is None or model in SHIPPED
    if not shipped and not model_path(model).is_file():
        raise UsageError(f"model {model} not found")
    load_model(model)  # a model that does not follow the convention: one line, now
    step = checked_physics_dt(args.physics_dt)
    cal_path = calibration_path(model, step)
    if not args.check:
        if out is None:
            if shipped and not in_checkout():
                raise UsageError("the model is an installed copy, not a source checkout: "
                                 "pass --out PATH (the installed package is not written to)")
            out = cal_path
        check_writable(out)  # before the work, not after
    committed = None
    if args.check:
        try:
            committed = dict(flatten(json.loads(cal_path.read_text())["identified"]))
        except (OSError, ValueError, KeyError) as exc:
            raise UsageError(f"calibration file {cal_path} cannot be read: {exc}") from None
    doc = identify(model, step)
    ident = doc["identified"]
    print(f"effective track ratio chi = {ident['effective_track_ratio']:.4f}, "
          f"L_eff = {ident['effective_half_track_m']:.4f} m, "
          f"spread {100 * ident['track_ratio_rel_std']:.1f}% "
          f"(fit residual {doc['provenance']['fit']['residual_rms_rad_s']:.2e} rad/s)")
    if committed is not None:
        fresh = dict(flatten(ident))
        worst = max(abs(v - fresh[k]) / max(abs(v), 1e-300) for k, v in committed.items()
                    if isinstance(v, float))
        print(f"largest relative difference to the committed file: {worst:.2e}")
        return exits.OK if worst < 1e-6 else exits.STALE
    with exits.deferred():
        atomic_write_text(out, json.dumps(doc, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m ddmr_mj.calibrate``; returns the exit status (see :mod:`ddmr_mj.exits`)."""
    return exits.run_main(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
