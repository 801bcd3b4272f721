"""Faults that once lost a user's data or let a wrong figure out with exit 0 (issue 34;
docs/reliability.md states each guarantee and names its test here). Each test was seen to
fail against the code before its fix."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

PLUGIN = textwrap.dedent('''
    import sys

    import numpy as np

    from ddmr_mj.estimators import ESTIMATORS, OdometryEstimator


    class NanAfterOneSecond(OdometryEstimator):
        """Odometry whose odd robots (every robot, run alone) read NaN from t = 1 s."""

        k = 0

        def step(self, dr, dl, gyro, accel_y, true_pose):
            pose, p = super().step(dr, dl, gyro, accel_y, true_pose)
            self.k += 1
            if self.k >= 50:
                pose = pose.copy()
                pose[1::2] = np.nan
                if len(pose) == 1:
                    pose[:] = np.nan
            return pose, p


    class Raises(OdometryEstimator):
        def step(self, dr, dl, gyro, accel_y, true_pose):
            raise ValueError("my filter is broken")


    class WrongShape(OdometryEstimator):
        def step(self, dr, dl, gyro, accel_y, true_pose):
            pose, p = super().step(dr, dl, gyro, accel_y, true_pose)
            return pose[:, :2], p


    class Exits(OdometryEstimator):
        def step(self, dr, dl, gyro, accel_y, true_pose):
            sys.exit(0)


    class NanCommand:
        """A high-level controller whose command is NaN from t = 0.5 s."""

        def __init__(self, setup, config, n, ops):
            self.n = n

        def command(self, j, pose):
            v = 0.1 if j < 25 else float("nan")
            return (v, 0.0) if self.n == 1 else (np.full(self.n, v), np.zeros(self.n))


    from ddmr_mj.controllers import HIGH_LEVEL

    HIGH_LEVEL.register("nan-command", NanCommand, batched=NanCommand)
    ESTIMATORS.register("nan-after-1s", NanAfterOneSecond, batched=NanAfterOneSecond)
    ESTIMATORS.register("nan-after-1s-alone", NanAfterOneSecond)
    ESTIMATORS.register("raises", Raises)
    ESTIMATORS.register("wrong-shape", WrongShape)
    ESTIMATORS.register("exits", Exits)
''')


@pytest.fixture
def plugin(tmp_path):
    path = tmp_path / "faulty.py"
    path.write_text(PLUGIN, encoding="utf-8")
    return path


def _cli(module, *args, cwd, timeout=300):
    return subprocess.run([sys.executable, "-m", module, *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("estimator,lost", [("nan-after-1s", [1, 3]),
                                            ("nan-after-1s-alone", [0, 1, 2, 3])],
                         ids=["batch", "one-at-a-time"])
def test_a_nan_estimate_is_a_divergence_in_a_study(plugin, tmp_path, estimator, lost):
    """Bug: divergence checked on the true pose only; a NaN estimate stalled the robots,
    which stayed ``ok`` and went into the median, exit 0. Now each robot whose estimate is
    not finite is marked diverged, saying so, kept out of the statistics, and the study
    exits 1."""
    p = _cli("ddmr_mj.montecarlo", "eight", "--runs", 4, "--duration", 2.0, "--estimators",
             estimator, "--plugin", plugin, "--out", tmp_path / "mc", "--quiet",
             cwd=tmp_path)
    assert p.returncode == 1, p.stderr
    assert "diverged" in p.stderr and "not finite" in p.stderr
    summary = json.loads((tmp_path / "mc" / "summary.json").read_text())
    assert sorted(d["seed"] for d in summary["diverged"]) == lost
    assert all(f"the estimator {estimator}'s pose or covariance is not finite" in d["status"]
               and "t = 1.000 s" in d["status"] for d in summary["diverged"])
    entry = summary["estimators"][estimator]
    assert entry["diverged"] == len(lost)
    if len(lost) < 4:
        rms = entry["figures"]["rms_position_error_m"]
        assert rms["median"] is not None and rms["max"] < 0.05
        assert entry["figures"]["rms_estimation_error_m"]["median"] is not None


def test_a_nan_estimate_stops_a_run_with_exit_1(plugin, tmp_path):
    p = _cli("ddmr_mj.run", "eight", "--estimator", "nan-after-1s", "--plugin", plugin,
             "--duration", 2.0, "--no-rrd", "--summary-json", "s.json", "--quiet",
             cwd=tmp_path)
    assert p.returncode == 1, p.stderr
    assert p.stderr.strip().splitlines()[-1].startswith("error: robot with seed 0: diverged "
                                                        "at t = 1.000 s (the estimator")
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["duration_s"] == 1.0 and "not finite" in summary["stopped"]


@pytest.mark.parametrize("estimator,says", [
    ("raises", "estimator 'raises' (faulty.Raises).step raised ValueError: my filter is "
               "broken at t = 0.000 s ("),
    ("wrong-shape", "estimator 'wrong-shape' (faulty.WrongShape).step returned a pose of "
                    "shape (1, 2); the loop needs (1, 3)"),
    ("exits", "estimator 'exits' (faulty.Exits).step raised SystemExit: 0 at t = 0.000 s"),
])
def test_a_plugins_error_is_the_users_one_line_and_exit_2(plugin, tmp_path, estimator, says):
    """Bug: a plugin that raised, returned the wrong shape or called sys.exit got "this is
    a bug in ddmr_mj" (exit 3), or ran nothing and said nothing (exit 0). Now one line
    naming the plugin, its class and the call (and the plugin's own line), exit 2."""
    p = _cli("ddmr_mj.run", "eight", "--estimator", estimator, "--plugin", plugin,
             "--duration", 1.0, "--no-rrd", "--quiet", cwd=tmp_path)
    assert p.returncode == 2, p.stdout + p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0], p.stderr
    if estimator == "raises":
        assert f"{plugin}:" in lines[0] and "in step)" in lines[0]


def test_a_plugin_that_exits_while_imported_is_one_line_and_exit_2(tmp_path):
    path = tmp_path / "leaves.py"
    path.write_text("import sys\nsys.exit(0)\n", encoding="utf-8")
    p = _cli("ddmr_mj.run", "eight", "--plugin", path, "--duration", 1.0, "--no-rrd",
             cwd=tmp_path)
    assert p.returncode == 2
    assert p.stderr.strip() == (f"error: plugin {path} called sys.exit(0) while it was "
                                "imported; a plugin registers components and returns")


def test_a_nan_command_from_a_controller_plugin_is_a_divergence(plugin, tmp_path):
    p = _cli("ddmr_mj.run", "eight", "--controller", "nan-command", "--plugin", plugin,
             "--duration", 2.0, "--no-rrd", "--quiet", cwd=tmp_path)
    assert p.returncode == 1, p.stderr
    assert p.stderr.strip().endswith("diverged at t = 0.500 s (the high-level controller "
                                     "nan-command's command is not finite)")
