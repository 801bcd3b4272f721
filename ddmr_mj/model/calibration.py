"""Identified quantities of a robot, from the calibration file stored beside its MJCF.

``python -m ddmr_mj.calibrate [--model PATH]`` writes ``<model>.calibration.json``; it
records the MJCF's SHA-256, so that a calibration is never silently used with another
model (:meth:`Calibration.check_for`).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

from ddmr_mj.core.exits import UsageError
from ddmr_mj.core.files import read_input_text
from ddmr_mj.model.robot import calibration_path, load_model, model_path, model_sha256

#: The fields the filters use as process and measurement noise (the rest is geometry).
NOISE_TERMS = ("track_ratio_rel_std", "yaw_rate_residual_rms", "track_ratio_max_rel_dev",
               "accel_vibration_std", "disturbance_along", "disturbance_lateral",
               "sideslip_max_dev", "accel_turn")


#: The range of the effective track ratio a skid-steer or differential-drive robot has on a
#: floor (1 for rolling wheels; published skid-steers 1.3 to 1.9, MuJoCo's contact up to 2.4).
SANE_TRACK_RATIO = (1.0 - 1e-3, 5.0)
#: How far the rolling radius may differ from the wheels' geometric radius (a fraction).
SANE_ROLLING_RADIUS = 0.10


def check_sane(identified: dict, where: str) -> None:
    """A UsageError naming the quantity and its likely cause if ``identified`` (a
    calibration's ``identified`` block) is not a robot driving on a floor."""
    for key, value in identified.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise UsageError(f"{where}: the calibration's {key} is {value}: the manoeuvres "
                             "did not drive the robot as asked (too weak or too slow motors, "
                             "or a robot that does not roll?)")
    chi = float(identified["effective_track_ratio"])
    lo, hi = SANE_TRACK_RATIO
    if not lo <= chi <= hi or not float(identified["effective_half_track_m"]) > 0:
        raise UsageError(f"{where}: the effective track ratio chi = {chi:.6g} is outside "
                         f"[1, {hi:g}] (L_eff = {identified['effective_half_track_m']:.6g} m)"
                         ": no floor under the robot, or its wheels do not touch it?")
    ratio = float(identified["rolling_radius_ratio"])
    if not abs(ratio - 1.0) <= SANE_ROLLING_RADIUS:
        raise UsageError(f"{where}: the rolling radius is {ratio:.4g} times the wheels' "
                         f"geometric radius (more than {100 * SANE_ROLLING_RADIUS:g}% off): "
                         "the wheels slip or do not touch the floor (no floor under the "
                         "robot?)")


@dataclasses.dataclass(frozen=True)
class Calibration:
    """Identified quantities, loaded from the committed calibration file.

    Attributes
    ----------
    effective_track_ratio : chi = (V_R - V_L) / (2 L omega) in steady state (dimensionless).
    effective_half_track : L_eff = chi * L (m); use it wherever the paper writes L in a
        kinematic relation (eqs. 3, 23, 24, 26).
    track_ratio_rel_std : relative spread of chi over the identification grid; the EKF uses
        it as the yaw-rate slip noise of the odometry model.
    yaw_rate_residual_rms : RMS residual of the chi fit (rad/s); the EKF's slip floor.
    track_ratio_max_rel_dev : largest |chi_i / chi - 1| over the manoeuvres; the EKF's
        relative yaw slip (odometry yaw rate is only this good).
    accel_vibration_std : std of the integrating accelerometer's lateral reading about its
        steady value (m/s^2), measured at ``accel_vibration_period``: chassis vibration from
        the wheel contacts, which the EKF adds to the sensor's own noise.
    effective_wheel_radius : rolling radius (m) identified on straight drives; encoder
        angles are turned into rim distance with it.
    sideslip : beta (s): steady lateral (leftward) chassis speed is ``-beta v omega``, an
        outward drift in turns; ``sideslip_max_dev`` its largest deviation over the arcs.
    disturbance_along, disturbance_lateral : white-equivalent standard deviation (m) per
        ``disturbance_period`` of the longitudinal and lateral slip that the disturbance
        torque of std ``disturbance_std`` (N m) causes, measured on the calibration's
        own manoeuvres under that torque.
    accel_turn : the accelerometer's extra noise under that torque, std (m/s^2) per rad/s
        of yaw rate: the lateral reading less its model ``v_enc omega`` spreads in
        proportion to the turn (the wheels' slip times the yaw rate), measured on the same
        manoeuvres (0 in a file without it).
    yaw_lag, yaw_lag_per_rate, yaw_lag_max_rel_dev : the chassis's yaw lag behind its wheels,
        ``tau0 + tau1 |omega|`` (s, s per rad/s), identified on weaves, and its largest
        relative deviation over them (:mod:`ddmr_mj.model.yawlag`; 0 in a file without it).
    """

    effective_track_ratio: float
    effective_half_track: float
    track_ratio_rel_std: float
    yaw_rate_residual_rms: float
    track_ratio_max_rel_dev: float
    accel_vibration_std: float
    accel_vibration_period: float
    effective_wheel_radius: float
    sideslip: float
    sideslip_max_dev: float
    disturbance_along: float
    disturbance_lateral: float
    disturbance_std: float
    disturbance_period: float
    model_sha256: str
    accel_turn: float = 0.0
    yaw_lag: float = 0.0
    yaw_lag_per_rate: float = 0.0
    yaw_lag_max_rel_dev: float = 0.0

    @classmethod
    def from_identified(cls, ident: dict, sha256: str, residual_rms: float) -> Calibration:
        """Build from the ``identified`` block of the file (and two provenance values).

        Without a ``disturbance_slip`` block (as while the calibration is still running)
        the filters get no disturbance slip noise.
        """
        slip = ident.get("disturbance_slip", {"along_m": 0.0, "lateral_m": 0.0,
                                              "disturbance_std_nm": 1.0, "period_s": 0.02})
        lag = ident.get("yaw_lag", {})
        return cls(
            effective_track_ratio=float(ident["effective_track_ratio"]),
            effective_half_track=float(ident["effective_half_track_m"]),
            track_ratio_rel_std=float(ident["track_ratio_rel_std"]),
            yaw_rate_residual_rms=float(residual_rms),
            track_ratio_max_rel_dev=float(ident["track_ratio_max_rel_dev"]),
            accel_vibration_std=float(ident["accel_vibration_std_mps2"]),
            accel_vibration_period=float(ident["accel_vibration_period_s"]),
            effective_wheel_radius=float(ident["effective_wheel_radius_m"]),
            sideslip=float(ident["sideslip_coefficient_s"]),
            sideslip_max_dev=float(ident["sideslip_coefficient_max_dev_s"]),
            disturbance_along=float(slip["along_m"]),
            disturbance_lateral=float(slip["lateral_m"]),
            disturbance_std=float(slip["disturbance_std_nm"]),
            disturbance_period=float(slip["period_s"]),
            model_sha256=sha256,
            accel_turn=float(slip.get("accel_turn_mps2_per_radps", 0.0)),
            yaw_lag=float(lag.get("tau_s", 0.0)),
            yaw_lag_per_rate=float(lag.get("tau_per_radps_s", 0.0)),
            yaw_lag_max_rel_dev=float(lag.get("max_rel_dev", 0.0)),
        )

    @classmethod
    def load(cls, path: Path | None = None, model: Path | str | None = None,
             check_model: bool = False, timestep: float | None = None) -> Calibration:
        """Read the calibration file ``path`` (default: the one beside ``model``'s MJCF for
        the physics step ``timestep``, None for the MJCF's own).

        A calibration is made at one physics step and is never used at another: a file
        that records another step is a UsageError, and so is a missing one (with the
        command that makes it). With ``check_model``, a file whose recorded model hash is
        not the MJCF's is a UsageError: the calibration belongs to another version of the
        robot.
        """
        def own() -> float:  # the MJCF's step, compiled only when a step is in question
            return float(load_model(model).opt.timestep)

        path = path or calibration_path(model, timestep)
        if not path.exists() and not path.is_symlink():
            dt = "" if timestep is None else f" --physics-dt {timestep:g}"
            raise UsageError(
                f"calibration file {path} is missing; run `ddmr-mj calibrate"
                f"{'' if model is None else ' --model ' + str(model)}{dt}`")
        try:
            raw = json.loads(read_input_text(path, "calibration file"))
            made = raw["provenance"].get("timestep_s")  # older files: the MJCF's own step
            if made is not None or timestep is not None:
                step = own() if timestep is None else float(timestep)
                made_at = own() if made is None else float(made)
                if made_at != step:
                    raise UsageError(f"calibration file {path} was made at a physics step "
                                     f"of {made_at * 1e3:g} ms, not {step * 1e3:g} ms")
            check_sane(raw["identified"], f"calibration file {path}")
            return cls.from_identified(raw["identified"], str(raw["provenance"]["model_sha256"]),
                                       float(raw["provenance"]["fit"]["residual_rms_rad_s"]))
        except FileNotFoundError:
            dt = "" if timestep is None else f" --physics-dt {timestep:g}"
            raise UsageError(
                f"calibration file {path} is missing; run `ddmr-mj calibrate"
                f"{'' if model is None else ' --model ' + str(model)}{dt}`") from None
        except OSError as exc:
            raise UsageError(f"calibration file {path} cannot be read: {exc.strerror}") \
                from None
        except (KeyError, ValueError, TypeError) as exc:
            raise UsageError(f"calibration file {path} is malformed: {exc}") from None

    def with_noise_of(self, other: Calibration) -> Calibration:
        """This calibration with ``other``'s noise terms (:data:`NOISE_TERMS`)."""
        return dataclasses.replace(self, **{k: getattr(other, k) for k in NOISE_TERMS})

    def accel_turn_at(self, disturbance_std: float) -> float:
        """The accelerometer's turn term (std per rad/s) under a disturbance of std
        ``disturbance_std`` (N m): the measured one scaled by the ratio of the stds."""
        return self.accel_turn * (disturbance_std / self.disturbance_std)

    def check_for(self, model: Path | str | None = None) -> Calibration:
        """This calibration, if it was made from ``model``'s MJCF as it is now; else a
        UsageError saying to recalibrate (a calibration is keyed by the model's hash)."""
        sha = model_sha256(model_path(model))
        if self.model_sha256 != sha:
            raise UsageError(
                f"the calibration of {model_path(model)} was made from another version of "
                f"the model (hash {self.model_sha256[:12]}, the file is {sha[:12]}); run "
                f"`ddmr-mj calibrate{'' if model is None else ' --model ' + str(model)}`")
        return self
