"""Skid-steer behaviour of the MJCF, and the committed calibration file."""

import json

import numpy as np
import pytest

from ddmr_mj import calibrate
from ddmr_mj.robot import calibration_path, model_sha256


def _arcs(doc):
    return [r for r in doc["manoeuvres"] if r["manoeuvre"].startswith("arc")]


def test_effective_track_ratio_over_the_arc_grid(identification, params):
    arcs = _arcs(identification)
    assert len(arcs) >= 12
    speeds = sorted({round((a["v_right_cmd"] + a["v_left_cmd"]) / 2, 6) for a in arcs})
    assert speeds[0] == pytest.approx(0.05) and speeds[-1] == pytest.approx(0.30)
    ratios = np.array([a["effective_track_ratio"] for a in arcs])
    # Published: 1.31-1.44 (Pioneer P3-AT), 1.5 (Jackal), 1.875 (Husky); the band.
    assert np.all((ratios >= 1.2) & (ratios <= 2.0)), ratios
    med = np.median(ratios)
    # Measured: the arcs' chi lies within 7.6% of the median (bound 1.5 x).
    assert np.max(np.abs(ratios / med - 1.0)) <= 1.5 * 0.076, ratios / med
    # Steady arcs: the chassis really moves at the commanded forward speed.
    for a in arcs:
        v_cmd = 0.5 * (a["v_right_cmd"] + a["v_left_cmd"])
        assert a["forward_speed"] == pytest.approx(v_cmd, rel=0.05)


def test_pure_rotation_in_place(identification):
    spins = [r for r in identification["manoeuvres"] if r["manoeuvre"].startswith("spin")]
    assert spins
    for s in spins:
        assert s["omega"] > 0.3  # turns (V_R > 0 > V_L: counter-clockwise)
        assert abs(s["forward_speed"]) < 2e-3  # without translating
        assert 1.2 <= s["effective_track_ratio"] <= 2.0


def test_recalibration_reproduces_the_committed_file(identification):
    committed = json.loads(calibration_path().read_text())
    # The simulation is deterministic; 1e-6 relative leaves room for libm differences
    # between machines, and is far below anything the controllers could notice.
    fresh = dict(calibrate.flatten(identification["identified"]))
    for key, value in calibrate.flatten(committed["identified"]):
        assert fresh[key] == pytest.approx(value, rel=1e-6), key
    prov = committed["provenance"]
    assert prov["model_sha256"] == model_sha256(), "MJCF changed: rerun the calibration"
    for key in ("command", "mujoco_version", "date", "method", "fit"):
        assert key in prov
    assert prov["fit"]["residual_rms_rad_s"] < 0.02


def test_calibrate_check_mode_passes(capsys, monkeypatch, identification):
    monkeypatch.setattr(calibrate, "identify", lambda model=None, timestep=None: identification)
    assert calibrate.main(["--check"]) == 0
    assert "largest relative difference" in capsys.readouterr().out
