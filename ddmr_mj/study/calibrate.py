"""Identify the skid-steer effective track width of the nominal MuJoCo robot.

``ddmr-mj calibrate [--model PATH] [--out PATH] [--check]`` (or ``python -m
ddmr_mj.study.calibrate``) drives the nominal robot through steady
arcs and turns in place, each held by a simple PI loop on the encoder side speeds (not the
LQR, which is designed from this file's result), and fits

    omega_true = (V_R - V_L) / (2 chi L)

by least squares through the origin over all arcs and spins. ``chi`` is the effective-track
ratio and ``L_eff = chi L`` the half track that the odometry, the EKF, the high-level
controller's eq. (23) and the low-level design model use. Straight drives identify the
effective rolling radius (the soft contact lets the tyre sink by tens of microns, so the
robot travels slightly less than ``r`` times the wheel angle); the encoders are converted
to distance with it. The arcs also identify the sideslip coefficient ``beta``: in a steady
arc the chassis drifts outward at ``-beta v omega``. The same manoeuvres, driven again under
the documented disturbance torque, measure the slip it causes (the EKF's disturbance-slip
noise); no trajectory the studies evaluate is used. The file records its provenance:
the MJCF's SHA-256, MuJoCo version, date, every manoeuvre and the fit residuals.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import sys
from pathlib import Path

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

import mujoco
import numpy as np

from ddmr_mj.core.options import (
    OneLineParser,
    UsageError,
    atomic_write_text,
    check_writable,
    checked_physics_dt,
    prog_name,
)
from ddmr_mj.core.provenance import environment
from ddmr_mj.core.resources import in_checkout, missing_hint
from ddmr_mj.model import yawlag
from ddmr_mj.model.calibration import Calibration, check_sane
from ddmr_mj.model.manoeuvres import (
    CONTROL_PERIOD_S,
    IMU_TICKS,
    MEASURE_S,
    SETTLE_S,
    SPEED_MARGIN,
    drive_steady,
    manoeuvres,
)
from ddmr_mj.model.robot import (
    SHIPPED,
    NominalParameters,
    RobotIndex,
    calibration_path,
    floor_note,
    load_model,
    model_path,
    model_sha256,
    robot_file,
)
from ddmr_mj.sensing.sensors import Encoders
from ddmr_mj.sim.options import add_physics_dt_option, add_robot_options

#: Seeds of the disturbance torques under which every manoeuvre is driven again to measure
#: the slip that tau_d causes, and how long each is held and measured (simulated seconds).
DISTURBANCE_SEEDS = (0, 1, 2)
DISTURBANCE_SETTLE_S = 3.0
DISTURBANCE_MEASURE_S = 10.0
#: Window (periods) over which slip increments are summed: tau_d is band-limited at 1 Hz,
#: so its slips are correlated over about a second; a window's variance / its length is
#: the white-noise-equivalent variance per period.
DISTURBANCE_WINDOW = 50


def disturbance_slip(calib_partial, model: str | None = None,
                     timestep: float | None = None) -> dict:
    """Longitudinal and lateral slip per period caused by the documented disturbance.

    Measured on the calibration's own manoeuvres (the arcs, turns in place and straight
    drives, each held by the PI loop), never on a trajectory the study evaluates: each is
    driven without the disturbance and then under tau_d from each of
    ``DISTURBANCE_SEEDS`` of the calibration's own streams (``SeedStreams.for_calibration``,
    disjoint from every scored robot's). Every 20 ms the true displacement is compared with
    the odometry model's prediction from the encoder increments, in the robot's frame; the
    residuals are summed over windows of ``DISTURBANCE_WINDOW`` periods and each
    manoeuvre's own mean (its steady slip, which is not noise) is removed. Returns
    white-equivalent standard deviations per period: the disturbance's share, and the
    undisturbed baseline.
    """
    from ddmr_mj.estimation import NX, NavModel
    from ddmr_mj.model.disturbance import DisturbanceConfig
    from ddmr_mj.model.perturbation import SeedStreams
    from ddmr_mj.sensing.sensors import SensorConfig

    mj = load_model(model, timestep)
    params = NominalParameters.from_model(mj)
    idx = RobotIndex.from_model(mj)
    ts = IMU_TICKS * CONTROL_PERIOD_S
    nav = NavModel.build(params, calib_partial, SensorConfig(), ts)
    scale = Encoders(params.encoder_counts_per_wheel_rev).resolution \
        * calib_partial.effective_wheel_radius
    right, left = list(idx.right), list(idx.left)
    cfg = DisturbanceConfig()
    n_total = round((DISTURBANCE_SETTLE_S + DISTURBANCE_MEASURE_S) / CONTROL_PERIOD_S)
    limit = SPEED_MARGIN * params.no_load_wheel_speed * params.wheel_radius
    runs = [(label, vr, vl, seed) for label, vr, vl in manoeuvres(params.half_track, limit)
            for seed in (None, *DISTURBANCE_SEEDS)]
    dev = {False: ([], []), True: ([], [])}
    turn = {}  # label -> (mean yaw rate squared, [undisturbed, disturbed...] variances)
    for label, vr, vl, seed in runs:
        torque = None if seed is None else cfg.sample(
            SeedStreams.for_calibration(seed).disturbance, n_total, CONTROL_PERIOD_S,
            len(idx.wheels))
        rows, lateral = [], []
        drive_steady(mj, vr, vl, DISTURBANCE_SETTLE_S, DISTURBANCE_MEASURE_S, torque, rows,
                     lateral)
        a = np.array(rows)
        inc = (a[1:, 3:] - a[:-1, 3:]) * scale
        # The accelerometer's model, v_enc omega, against the noise-free lateral reading.
        v_enc = 0.5 * (inc[:, right].mean(axis=1) + inc[:, left].mean(axis=1)) / ts
        omega = np.diff(np.unwrap(a[:, 2])) / ts
        _, var = turn.setdefault(label, (float(np.mean(omega ** 2)), []))
        var.append(float(np.var(np.array(lateral) - v_enc * omega)))
        x = np.zeros((len(a) - 1, NX))  # the heading unwrapped, as measured
        x[:, :3] = a[:-1, :3]
        x[:, 5:7] = 1.0
        pred = nav.motion(x, inc[:, right].mean(axis=1), inc[:, left].mean(axis=1))
        d = a[1:, :2] - pred[:, :2]
        th = a[1:, 2]
        m = len(d) // DISTURBANCE_WINDOW
        for out, val in zip(dev[seed is not None],
                            (d[:, 0] * np.cos(th) + d[:, 1] * np.sin(th),
                             -d[:, 0] * np.sin(th) + d[:, 1] * np.cos(th)), strict=True):
            sums = val[: m * DISTURBANCE_WINDOW].reshape(m, -1).sum(axis=1)
            out.extend(sums - sums.mean())
    std = {k: [float(np.sqrt(np.mean(np.square(v)) / DISTURBANCE_WINDOW)) for v in vals]
           for k, vals in dev.items()}
    # The disturbance's own share: variances add.
    extra = [math.sqrt(max(std[True][i] ** 2 - std[False][i] ** 2, 0.0)) for i in range(2)]
    # The accelerometer's extra variance under the disturbance (the disturbed runs' mean
    # less the undisturbed run's), fitted as (c omega)^2 through the origin.
    w2 = np.array([t[0] for t in turn.values()])
    more = np.array([max(float(np.mean(t[1][1:])) - t[1][0], 0.0) for t in turn.values()])
    accel_turn = math.sqrt(float(more @ w2) / float(w2 @ w2)) if w2 @ w2 > 0 else 0.0
    return {"along_m": round(extra[0], 12), "lateral_m": round(extra[1], 12),
            "accel_turn_mps2_per_radps": round(accel_turn, 12),
            "undisturbed_along_m": round(std[False][0], 12),
            "undisturbed_lateral_m": round(std[False][1], 12),
            "period_s": ts, "window_periods": DISTURBANCE_WINDOW,
            "disturbance_std_nm": cfg.std_nm, "disturbance_cutoff_hz": cfg.cutoff_hz,
            "seeds": list(DISTURBANCE_SEEDS), "seed_stream": "calibration",
            "settle_s": DISTURBANCE_SETTLE_S,
            "measure_s": DISTURBANCE_MEASURE_S,
            "manoeuvres": "every calibration manoeuvre (arcs, turns in place, straight "
                          "drives), PI-held, once undisturbed and once per seed"}


#: A robot that tilts more than this in a calibration manoeuvre has fallen over (degrees).
MAX_TILT_DEG = 30.0


def posture_fault(tilt_deg: float, rise_m: float, radius: float) -> str | None:
    """What a manoeuvre's largest tilt and its chassis's height change say of the robot:
    "fell" (tilted over :data:`MAX_TILT_DEG`, or sunk more than a wheel radius), "left the
    floor" (risen more than a wheel radius), or None."""
    if tilt_deg > MAX_TILT_DEG or rise_m < -radius:
        return "fell"
    return "left the floor" if rise_m > radius else None


def identify(model_file: str | None = None, timestep: float | None = None) -> dict:
    """Run every manoeuvre on the robot ``model_file`` (None: the HBE-RoboCar) at physics
    step ``timestep`` (None: the MJCF's) and fit chi; returns the calibration document."""
    model = load_model(model_file, timestep)
    params = NominalParameters.from_model(model)
    sha = model_sha256(model_file)
    rows, x, y, rim, fwd = [], [], [], [], []
    limit = SPEED_MARGIN * params.no_load_wheel_speed * params.wheel_radius
    for label, vr, vl in manoeuvres(params.half_track, limit):
        posture: list[float] = []
        ss = drive_steady(model, vr, vl, posture=posture)
        if what := posture_fault(*posture, params.wheel_radius):
            raise UsageError(f"model {model_path(model_file)}: the robot {what} during the "
                             f"manoeuvre '{label}' (tilted {posture[0]:.0f} degrees, its "
                             f"chassis {100 * posture[1]:+.1f} cm from its start height): "
                             "no caster under a two-wheel robot, or a floor it falls through?")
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
    check_sane(identified, f"model {model_path(model_file)}")  # before the slow part
    weaves = [w for w in yawlag.WEAVES
              if w[0] + w[1] * identified["effective_half_track_m"] <= limit]
    if len(weaves) >= 2:
        lag = yawlag.identify(model, identified["effective_half_track_m"], weaves)
        identified["yaw_lag"] = {k: (round(v, 12) if isinstance(v, float) else v)
                                 for k, v in lag.items()}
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
            "environment": environment(),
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
    """(dotted key, value) pairs of a nested dict (a list's items keyed by their index)."""
    for k, v in d.items():
        if isinstance(v, list) and all(isinstance(item, dict) for item in v):
            v = {str(i): item for i, item in enumerate(v)}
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
        raise UsageError(f"model {model} not found{missing_hint(model)}")
    load_model(model)  # a model that does not follow the convention: one line, now
    if note := floor_note(model):
        print(note, file=sys.stderr)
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
    motor = robot_file(model).get("dcmotor")
    if motor and "resistance" not in motor:  # derived from a datasheet or a brochure
        p = NominalParameters.from_model(load_model(model))
        print(f"motors from the {'brochure' if 'top_speed_mps' in motor else 'datasheet'}: "
              f"motorconst {p.torque_constant:.6g} V s/rad, resistance {p.resistance:.6g} "
              f"ohm, armature {p.rotor_inertia:.3g} kg m^2, gear {p.gear:g}")
    doc = identify(model, step)
    ident = doc["identified"]
    print(f"effective track ratio chi = {ident['effective_track_ratio']:.4f}, "
          f"L_eff = {ident['effective_half_track_m']:.4f} m, "
          f"spread {100 * ident['track_ratio_rel_std']:.1f}% "
          f"(fit residual {doc['provenance']['fit']['residual_rms_rad_s']:.2e} rad/s)")
    if lag := ident.get("yaw_lag"):
        print(f"yaw lag behind the wheels {1e3 * lag['tau_s']:.2f} ms + "
              f"{1e3 * lag['tau_per_radps_s']:.2f} ms per rad/s of yaw rate, each weave "
              f"within {100 * lag['max_rel_dev']:.1f}% (the ekf-yaw-lag filter's)")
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
    """``python -m ddmr_mj.calibrate``; returns the exit status (see :mod:`ddmr_mj.core.exits`)."""
    return exits.run_main(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
