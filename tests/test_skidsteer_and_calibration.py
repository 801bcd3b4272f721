"""Skid-steer behaviour of the MJCF, and the committed calibration file."""

import json

import numpy as np
import pytest

from ddmr_mj.model.robot import calibration_path, model_sha256
from ddmr_mj.study import calibrate


def _arcs(doc):
    return [r for r in doc["manoeuvres"] if r["manoeuvre"].startswith("arc")]


@pytest.mark.xdist_group("identification")
def test_effective_track_ratio_over_the_arc_grid(identification, params):
    arcs = _arcs(identification)
    assert len(arcs) >= 12
    speeds = sorted({round((a["v_right_cmd"] + a["v_left_cmd"]) / 2, 6) for a in arcs})
    assert speeds[0] == pytest.approx(0.05) and speeds[-1] == pytest.approx(0.30)
    ratios = np.array([a["effective_track_ratio"] for a in arcs])
    # Published: 1.31-1.44 (Pioneer P3-AT), 1.5 (Jackal), 1.875 (Husky); the band.
    assert np.all((ratios >= 1.2) & (ratios <= 2.0)), ratios
    med = np.median(ratios)
    # Measured: the arcs' chi lies within 0.066% of the median on the explicit tyre (7.6% on
    # MuJoCo's contact, whose wheels hop; bound 1.5 x).
    assert np.max(np.abs(ratios / med - 1.0)) <= 1.5 * 0.00066, ratios / med
    # Steady arcs: the chassis really moves at the commanded forward speed.
    for a in arcs:
        v_cmd = 0.5 * (a["v_right_cmd"] + a["v_left_cmd"])
        assert a["forward_speed"] == pytest.approx(v_cmd, rel=0.05)


@pytest.mark.xdist_group("identification")
def test_pure_rotation_in_place(identification):
    spins = [r for r in identification["manoeuvres"] if r["manoeuvre"].startswith("spin")]
    assert spins
    for s in spins:
        assert s["omega"] > 0.3  # turns (V_R > 0 > V_L: counter-clockwise)
        assert abs(s["forward_speed"]) < 2e-3  # without translating
        assert 1.2 <= s["effective_track_ratio"] <= 2.0


@pytest.mark.xdist_group("identification")
def test_recalibration_reproduces_the_committed_file(identification):
    committed = json.loads(calibration_path().read_text())
    # The simulation is deterministic; 1e-6 relative leaves room for libm differences
    # between machines, and is far below anything the controllers could notice.
    fresh = dict(calibrate.flatten(identification["identified"]))
    for key, value in calibrate.flatten(committed["identified"]):
        if isinstance(value, str):  # what was measured, in words
            assert fresh[key] == value, key
        else:
            assert fresh[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
    prov = committed["provenance"]
    assert prov["model_sha256"] == model_sha256(), "MJCF changed: rerun the calibration"
    for key in ("command", "mujoco_version", "date", "method", "fit"):
        assert key in prov
    assert prov["fit"]["residual_rms_rad_s"] < 0.02


@pytest.mark.xdist_group("identification")
def test_calibrate_check_mode_passes(capsys, monkeypatch, identification):
    monkeypatch.setattr(calibrate, "identify", lambda model=None, timestep=None: identification)
    assert calibrate.main(["--check"]) == 0
    out = capsys.readouterr().out
    assert "largest relative difference" in out
    lag = identification["identified"]["yaw_lag"]  # the lag it identified, as printed
    assert (f"yaw lag behind the wheels {1e3 * lag['tau_s']:.2f} ms + "
            f"{1e3 * lag['tau_per_radps_s']:.2f} ms per rad/s") in out


def test_the_disturbance_slip_is_measured_on_calibration_manoeuvres_only(monkeypatch):
    """Issue 12: noise is identified on the calibration manoeuvres, never on a trajectory
    the study evaluates. Every closed-loop run and every built-in trajectory is made to
    fail; the (shortened) measurement still completes, and tau_d's slip stands well above
    the undisturbed baseline."""
    from ddmr_mj.control import trajectories
    from ddmr_mj.model.calibration import Calibration
    from ddmr_mj.sim import simulation

    def refuse(*_a, **_k):
        raise AssertionError("the disturbance slip ran a trajectory of the study")

    monkeypatch.setattr(simulation, "run", refuse)
    monkeypatch.setattr(simulation, "closed_loop", refuse)
    for name in list(trajectories.BUILTIN):
        monkeypatch.setitem(trajectories.BUILTIN, name, refuse)
    monkeypatch.setattr(calibrate, "DISTURBANCE_SEEDS", (0,))
    monkeypatch.setattr(calibrate, "DISTURBANCE_SETTLE_S", 1.0)
    monkeypatch.setattr(calibrate, "DISTURBANCE_MEASURE_S", 4.0)  # 3 windows of 1 s each
    got = calibrate.disturbance_slip(Calibration.load())
    assert "every calibration manoeuvre" in got["manoeuvres"] and got["seeds"] == [0]
    assert got["along_m"] > 2 * got["undisturbed_along_m"] > 0
    assert got["lateral_m"] > 5 * got["undisturbed_lateral_m"] > 0


#: Measured ratios eight / calibration of the disturbance's slip, seeds 0, 1, 2:
#: (along, lateral) ranges over the seeds.
SLIP_RATIOS = {"hbe_robocar_contact": ((0.709, 1.124), (0.820, 0.919)),
               "hbe_robocar": ((0.331, 0.527), (0.247, 0.333))}


@pytest.mark.parametrize("model", sorted(SLIP_RATIOS))
def test_the_manoeuvres_slip_predicts_the_slip_on_an_eight(model):
    """Validation on a path the identification never saw: the disturbance's slip per period
    on a 60 s eight under true-pose feedback (seed 0, the windowed residual of the odometry
    model, as the calibration computes it) against the committed calibration's. Measured
    ratios eight / calibration over seeds 0, 1, 2 (``SLIP_RATIOS``): on MuJoCo's contact
    0.71 to 1.12 along and 0.82 to 0.92 lateral, the calibration predicts the eight's; on
    the explicit tyre only 0.33 to 0.53 and 0.25 to 0.33: its calibration manoeuvres (turns
    in place, tight arcs) slip under the disturbance 2 to 4 times more than the eight does,
    so the filters expect too much slip there (docs/ground_truth.md). Bound: seed 0 within
    the seeds' range widened 1.5x either way (a slip measured on the wrong quantity, or not
    at all, is off by far more)."""
    from ddmr_mj.control.trajectories import eight
    from ddmr_mj.estimation import NX, NavModel
    from ddmr_mj.model.calibration import Calibration
    from ddmr_mj.sim.config import RunConfig
    from ddmr_mj.sim.simulation import run

    calib = Calibration.load(model=model)
    w = calibrate.DISTURBANCE_WINDOW
    var = {}
    for disturbed in (False, True):
        res = run(eight(), RunConfig(estimator="truth", disturbance=disturbed, seed=0,
                                     duration=60.0, model=model))
        tr = res.trace
        nav = NavModel.build(res.setup.params, calib, RunConfig().sensors, res.setup.ts)
        x = np.zeros((len(tr.t_hl) - 1, NX))  # the heading unwrapped, as measured
        x[:, :3] = tr.true_pose[0, :-1]
        x[:, 5:7] = 1.0
        pred = nav.motion(x, tr.enc_disp[0, 1:, 0], tr.enc_disp[0, 1:, 1])
        d = tr.true_pose[0, 1:, :2] - pred[:, :2]
        th = tr.true_pose[0, 1:, 2]
        out = []
        for val in (d[:, 0] * np.cos(th) + d[:, 1] * np.sin(th),
                    -d[:, 0] * np.sin(th) + d[:, 1] * np.cos(th)):
            m = len(val) // w
            sums = val[: m * w].reshape(m, -1).sum(axis=1)
            out.append(np.var(sums) / w)
        var[disturbed] = out
    along, lateral = (np.sqrt(var[True][i] - var[False][i]) for i in range(2))
    (a_lo, a_hi), (l_lo, l_hi) = SLIP_RATIOS[model]
    assert a_lo / 1.5 < along / calib.disturbance_along < 1.5 * a_hi
    assert l_lo / 1.5 < lateral / calib.disturbance_lateral < 1.5 * l_hi


def test_the_calibrations_fits_are_their_definitions_on_made_up_manoeuvres(monkeypatch):
    """Survivor U28 (twelfth set): the rolling radius fitted as the mean of the straight
    drives' speed ratios, not by least squares; the HBE-RoboCar's ratios agree to 2e-7,
    where the two differ by 2e-8, inside the recalibration test's tolerance. On made-up
    steady states whose ratios differ (0.97, 0.99, 0.95 at 0.05, 0.1, 0.2 m/s) the
    rolling radius is the least-squares slope through the origin of the forward speed on
    the rim speed, chi that of the yaw rate on (V_R - V_L) / 2L, and the sideslip that of
    the lateral speed on -v omega; chi's spread is its std over its median (U05), the
    largest deviations are absolute (U29: one arc drifts less than the rest), and the
    vibration is the RMS of the manoeuvres' own."""
    from ddmr_mj.model.manoeuvres import SteadyState
    from ddmr_mj.model.robot import NominalParameters, load_model

    ratio = {0.05: 0.97, 0.1: 0.99, 0.2: 0.95}
    params = NominalParameters.from_model(load_model())
    half = params.half_track

    def fake(model, vr, vl, posture=None, **kw):
        posture.extend([0.0, 0.0])
        if vr == vl:
            return SteadyState(vr, vl, vr, vl, 0.0, ratio[round(vr, 6)] * vr, 0.0, 1e-3)
        w = (vr - vl) / (2 * half * 1.6) * (1 + 0.01 * vr)  # chi 1.6, a little off per run
        v = 0.5 * (vr + vl) * 0.98
        drift = 0.5 if vr < 0.2 else 1.0  # one slow arc drifts half as much as the rest
        return SteadyState(vr, vl, vr, vl, w, v, -0.05 * v * w * drift, 2e-3 + 1e-3 * vr)

    monkeypatch.setattr(calibrate, "drive_steady", fake)
    monkeypatch.setattr(calibrate, "disturbance_slip", lambda *a, **k: {})
    doc = calibrate.identify()
    got = doc["identified"]
    rim = np.array(sorted(ratio))
    fwd = np.array([ratio[v] * v for v in rim])
    ls = float(rim @ fwd / (rim @ rim))
    assert got["rolling_radius_ratio"] == pytest.approx(ls, rel=1e-11)
    assert abs(ls - np.mean(fwd / rim)) > 1e-3
    limit = calibrate.SPEED_MARGIN * params.no_load_wheel_speed * params.wheel_radius
    states = [fake(None, vr, vl, []) for _, vr, vl in calibrate.manoeuvres(half, limit)]
    turns = [s for s in states if s.v_right != s.v_left]
    x = np.array([(s.v_right - s.v_left) / (2 * half) for s in turns])
    y = np.array([s.omega for s in turns])
    assert got["effective_track_ratio"] == pytest.approx(float(x @ x / (x @ y)), rel=1e-11)
    arcs = [s for s in turns if abs(s.v_right + s.v_left) > 1e-12]
    vw = np.array([s.forward_speed * s.omega for s in arcs])
    lat = np.array([s.lateral_speed for s in arcs])
    beta = float(-(vw @ lat) / (vw @ vw))
    assert got["sideslip_coefficient_s"] == pytest.approx(beta, rel=1e-11)
    dev = -lat / vw - beta
    assert got["sideslip_coefficient_max_dev_s"] == pytest.approx(np.max(np.abs(dev)),
                                                                  rel=1e-9)
    assert np.max(np.abs(dev)) > 2 * np.max(dev)  # the largest deviation is downward
    chi = float(x @ x / (x @ y))
    ratios = x / y
    assert got["track_ratio_rel_std"] == pytest.approx(np.std(ratios) / np.median(ratios),
                                                       rel=1e-9)
    assert abs(np.median(ratios) / np.mean(ratios) - 1) > 1e-5
    assert got["track_ratio_max_rel_dev"] == pytest.approx(np.max(np.abs(ratios / chi - 1)),
                                                           rel=1e-9)
    assert got["effective_half_track_m"] == pytest.approx(chi * half, rel=1e-11)
    vib = np.array([s.accel_vibration for s in states])
    assert got["accel_vibration_std_mps2"] == pytest.approx(np.sqrt(np.mean(vib ** 2)),
                                                            rel=1e-9)
    # Survivor W28 (fourteenth set): each manoeuvre's row holds its own figures (its
    # rolling-radius or track ratio), not another manoeuvre's.
    rows = doc["manoeuvres"]
    assert len(rows) == len(states)
    for row, s in zip(rows, states, strict=True):
        if row["manoeuvre"].startswith("straight"):
            assert row["rolling_radius_ratio"] == pytest.approx(ratio[round(s.v_right, 6)],
                                                                rel=1e-9), row["manoeuvre"]
        else:
            assert row["effective_track_ratio"] == pytest.approx(
                (s.v_right - s.v_left) / (2 * half * s.omega), rel=1e-9), row["manoeuvre"]
    fit = doc["provenance"]["fit"]
    arc = [r["effective_track_ratio"] for r in rows if r["manoeuvre"].startswith("arc")]
    assert (fit["arc_ratio_min"], fit["arc_ratio_max"]) == pytest.approx(
        (min(arc), max(arc)), rel=1e-9)
    assert fit["arc_ratio_median"] == pytest.approx(float(np.median(arc)), rel=1e-9)
    resid = y - x / chi
    assert fit["residual_rms_rad_s"] == pytest.approx(float(np.sqrt(np.mean(resid ** 2))),
                                                      rel=1e-9)


def test_the_disturbance_slip_is_its_definition_on_made_up_manoeuvres(monkeypatch):
    """The disturbance calibration's figures against their definitions, on made-up
    manoeuvres whose every deviation is known: each 20 ms period the robot moves as the
    odometry model predicts from its encoder counts, plus a drawn slip along and across
    its heading at the period's end (undisturbed, and larger under each disturbance
    seed), and the accelerometer reads v omega plus drawn noise. The slip figures are
    each group's windowed sums (each run's mean removed) as a white std per period, the
    disturbance's share the root of the variances' difference (not the stds'); the
    along and lateral slips differ 20- to 30-fold, so that resolving them at the
    period's start heading (which a turn in place moves by 0.02 rad a period) leaks
    enough of the along slip into the lateral to show; the
    accelerometer's turn term is the least-squares fit through the origin of each
    manoeuvre's extra variance (its seeds' mean less its undisturbed run's) on its
    mean squared yaw rate."""
    from ddmr_mj.estimation import NX, NavModel
    from ddmr_mj.model.calibration import Calibration
    from ddmr_mj.model.robot import NominalParameters, RobotIndex, load_model
    from ddmr_mj.sensing.sensors import Encoders, SensorConfig

    model = load_model()
    params, idx = NominalParameters.from_model(model), RobotIndex.from_model(model)
    calib = Calibration.load()
    ts = calibrate.IMU_TICKS * calibrate.CONTROL_PERIOD_S
    nav = NavModel.build(params, calib, SensorConfig(), ts)
    scale = Encoders(params.encoder_counts_per_wheel_rev).resolution \
        * calib.effective_wheel_radius
    window = calibrate.DISTURBANCE_WINDOW
    periods = 4 * window
    slips = {False: ([], []), True: ([], [])}  # disturbed? -> (along, lateral) of each run
    accel: dict = {}  # (V_R, V_L) -> (mean omega^2, [undisturbed, seeds...] noise variances)

    def fake(mj, vr, vl, settle, measure, torque, samples, lateral_out):
        disturbed = torque is not None
        key = 0 if torque is None else int(abs(torque[0, 0]) * 1e12) % 2**32
        rng = np.random.default_rng([round(1e6 * abs(vr)), round(1e6 * abs(vl)),
                                     int(vr < 0), key])
        c_r, c_l = round(vr * ts / scale), round(vl * ts / scale)  # counts per period
        along = rng.normal(0.0, 3e-5 if disturbed else 1e-5, periods)
        across = rng.normal(0.0, 1e-6 if disturbed else 5e-7, periods)
        pose, counts = np.zeros(3), np.zeros(len(idx.wheels))
        rows = [[*pose, *counts]]
        for k in range(periods):
            counts = counts.copy()
            counts[list(idx.right)] += c_r
            counts[list(idx.left)] += c_l
            x = np.zeros((1, NX))
            x[0, :3], x[0, 5:7] = pose, 1.0
            pred = nav.motion(x, np.array([c_r * scale]), np.array([c_l * scale]))[0]
            c, s = np.cos(pred[2]), np.sin(pred[2])
            pose = np.array([pred[0] + along[k] * c - across[k] * s,
                             pred[1] + along[k] * s + across[k] * c, pred[2]])
            rows.append([*pose, *counts])
        samples.extend(rows)
        omega = np.diff(np.array(rows)[:, 2]) / ts
        v_enc = 0.5 * (c_r + c_l) * scale / ts
        noise = rng.normal(0.0, (2e-3 if disturbed else 1e-3) * (1.0 + abs(vr - vl)), periods)
        lateral_out.extend(v_enc * omega + noise)
        slips[disturbed][0].append(along)
        slips[disturbed][1].append(across)
        accel.setdefault((vr, vl), (float(np.mean(omega ** 2)), []))[1].append(np.var(noise))

    monkeypatch.setattr(calibrate, "drive_steady", fake)
    got = calibrate.disturbance_slip(calib)
    std = {}
    for disturbed, parts in slips.items():
        std[disturbed] = []
        for runs in parts:
            dev = []
            for v in runs:
                sums = v.reshape(-1, window).sum(axis=1)
                dev.extend(sums - sums.mean())
            std[disturbed].append(np.sqrt(np.mean(np.square(dev)) / window))
    assert got["undisturbed_along_m"] == pytest.approx(std[False][0], rel=1e-9, abs=1e-12)
    assert got["undisturbed_lateral_m"] == pytest.approx(std[False][1], rel=1e-9, abs=1e-12)
    for i, name in enumerate(("along_m", "lateral_m")):
        share = np.sqrt(std[True][i] ** 2 - std[False][i] ** 2)
        assert got[name] == pytest.approx(share, rel=1e-9, abs=1e-12), name
        assert abs(share - (std[True][i] - std[False][i])) > 0.1 * share
    w2 = np.array([w for w, _ in accel.values()])
    more = np.array([max(np.mean(v[1:]) - v[0], 0.0) for _, v in accel.values()])
    assert all(len(v) == 1 + len(calibrate.DISTURBANCE_SEEDS) for _, v in accel.values())
    assert got["accel_turn_mps2_per_radps"] == pytest.approx(
        np.sqrt(more @ w2 / (w2 @ w2)), rel=1e-9, abs=1e-12)
    assert np.sqrt(w2.max()) * ts > 0.02  # the turns in place turn


def test_a_manoeuvres_vibration_is_the_std_of_its_accelerometer_readings(monkeypatch):
    """Survivor W04 (fourteenth set): a steady manoeuvre's accelerometer vibration taken
    as the RMS of its 20 ms readings, the steady centripetal mean in it (a turn's v omega
    read as noise). Readings made up to alternate about a mean of 0.5 m/s^2 by +-0.1:
    the vibration is their standard deviation (about 0.1), not their RMS (about 0.51)."""
    from ddmr_mj.model import manoeuvres
    from ddmr_mj.model.robot import load_model

    count = {"k": 0}

    def reading(ops, ts, prev_yaw, yaw, prev_v, vel):
        count["k"] += 1
        return 0.0, 0.5 + (0.1 if count["k"] % 2 else -0.1)

    monkeypatch.setattr(manoeuvres, "integrating_imu", reading)
    state = manoeuvres.drive_steady(load_model(), 0.1, 0.1, settle=0.2, measure=0.4)
    # One reading per 20 ms period between the measuring time's 20 samples.
    assert count["k"] == 19
    made = np.array([0.5 + (0.1 if k % 2 else -0.1) for k in range(1, 20)])
    assert state.accel_vibration == pytest.approx(float(np.std(made)), rel=1e-12)
    assert abs(np.sqrt(np.mean(made ** 2)) - np.std(made)) > 0.3


def test_each_value_of_a_calibration_file_reaches_its_own_field_in_its_own_unit():
    """The file's names carry their units (``_s``, ``_m``, ``_mps2``); each is read into
    the field of that meaning unchanged (a period in seconds stays seconds), none into
    another's. Every value is distinct, so that a swap or a rescaling shows."""
    from ddmr_mj.model.calibration import Calibration

    ident = {"effective_track_ratio": 1.61, "effective_half_track_m": 0.103,
             "track_ratio_rel_std": 0.0107, "track_ratio_max_rel_dev": 0.0109,
             "accel_vibration_std_mps2": 0.0113, "accel_vibration_period_s": 0.0127,
             "effective_wheel_radius_m": 0.0331, "sideslip_coefficient_s": 0.0137,
             "sideslip_coefficient_max_dev_s": 0.0139,
             "disturbance_slip": {"along_m": 0.0149, "lateral_m": 0.0151,
                                  "disturbance_std_nm": 0.0157, "period_s": 0.0163,
                                  "accel_turn_mps2_per_radps": 0.0167},
             "yaw_lag": {"tau_s": 0.0173, "tau_per_radps_s": 0.0179, "max_rel_dev": 0.0181}}
    c = Calibration.from_identified(ident, "abc", 0.0191)
    expected = {
        "effective_track_ratio": 1.61, "effective_half_track": 0.103,
        "track_ratio_rel_std": 0.0107, "track_ratio_max_rel_dev": 0.0109,
        "accel_vibration_std": 0.0113, "accel_vibration_period": 0.0127,
        "effective_wheel_radius": 0.0331, "sideslip": 0.0137, "sideslip_max_dev": 0.0139,
        "disturbance_along": 0.0149, "disturbance_lateral": 0.0151,
        "disturbance_std": 0.0157, "disturbance_period": 0.0163, "accel_turn": 0.0167,
        "yaw_lag": 0.0173, "yaw_lag_per_rate": 0.0179, "yaw_lag_max_rel_dev": 0.0181,
        "yaw_rate_residual_rms": 0.0191, "model_sha256": "abc"}
    assert {f: getattr(c, f) for f in expected} == expected
