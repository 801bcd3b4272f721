"""The command line, run as a user would (offline, headless)."""

import json
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

KEYS = ["scenario", "estimator", "seed", "perturbed", "mass_scale", "inertia_scale",
        "wheel_radius_scale", "duration_s", "physics_dt_s", "control_dt_s",
        "rms_position_error_m", "max_position_error_m", "final_position_error_m",
        "rms_heading_error_rad", "rms_estimation_error_m", "mean_belief", "min_belief",
        "max_abs_voltage_v", "wall_time_s"]


def _run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "ddmr_mj.run", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_perturbed_eight_writes_every_key_and_is_deterministic(tmp_path):
    outs = []
    for name in ("a.json", "b.json"):
        p = _run("eight", "--perturb", "--seed", "1", "--duration", "8", "--quiet",
                 "--summary-json", str(tmp_path / name))
        assert p.returncode == 0, p.stderr
        outs.append(json.loads((tmp_path / name).read_text()))
    for key in KEYS:
        assert key in outs[0], key
    assert outs[0]["environment"]["mujoco"] == mujoco.__version__
    assert outs[0]["perturbed"] is True and outs[0]["mass_scale"] != 1.0
    a = {k: v for k, v in outs[0].items() if k != "wall_time_s"}
    b = {k: v for k, v in outs[1].items() if k != "wall_time_s"}
    assert a == b


def test_every_descriptive_field_of_a_runs_summary_is_its_own_source(tmp_path):
    """The summary's fields that describe the run, each against where it comes from:
    the physics step and the control period (not the low-level one) of the run's own
    config at a non-default step, the duration the trace reached, the robot's file, the
    calibration's chi, the IMU profile's name, its unit's drawn errors and the factors."""
    from ddmr_mj.control.trajectories import eight
    from ddmr_mj.sim.config import RunConfig
    from ddmr_mj.sim.simulation import run

    out = tmp_path / "s.json"
    p = _run("eight", "--perturb", "--seed", "3", "--duration", "0.5", "--physics-dt",
             "0.0005", "--imu", "ideal", "--no-rrd", "--quiet", "--summary-json", str(out))
    assert p.returncode == 0, p.stderr
    s = json.loads(out.read_text())
    from ddmr_mj.sensing.sensors import SensorConfig

    cfg = RunConfig(perturb=True, seed=3, duration=0.5, physics_dt=0.0005,
                    sensors=SensorConfig.ideal())
    res = run(eight(), cfg)
    assert s["physics_dt_s"] == 0.0005 and s["control_dt_s"] == cfg.high_level_period
    assert cfg.high_level_period != cfg.low_level_period
    assert s["duration_s"] == float(res.trace.t_hl[-1]) == 0.5
    assert s["model"] == res.setup.model_file.name
    assert s["identified_chi"] == res.setup.calib.effective_track_ratio
    assert s["imu"] == "ideal" and s["seed"] == 3 and s["estimator"] == cfg.estimator
    assert {k: s[k] for k in res.factors.as_dict()} == json.loads(
        json.dumps(res.factors.as_dict()))
    assert {k: s[k] for k in res.imu} == res.imu
    assert s["rms_position_error_m"] == pytest.approx(
        float(np.sqrt(np.mean(np.sum((res.trace.true_pose[0, :, :2]
                                      - res.trace.ref_pose[0, :, :2]) ** 2, axis=1)))),
        rel=1e-12)


def test_help_lists_options_and_examples():
    p = _run("--help")
    assert p.returncode == 0
    for opt in ("--perturb", "--mass-scale", "--seed", "--estimator", "--highlevel",
                "--duration", "--laps",
                "--speed", "--waypoints", "--summary-json", "--quiet"):
        assert opt in p.stdout
    assert p.stdout.count("python -m ddmr_mj.run ") >= 3


@pytest.mark.parametrize("args", [
    ["circle"],
    ["eight", "--duration", "0"],
    ["eight", "--duration", "-3"],
    ["eight", "--duration", "abc"],
    ["eight", "--mass-scale", "9"],
    ["eight", "--wheel-radius-scale", "nan"],
    ["eight", "--seed", "-1"],
    ["eight", "--laps", "0"],
    ["eight", "--laps", "1.5"],
    ["step", "--laps", "2"],
    ["waypoints"],
    ["waypoints", "--waypoints", "missing.csv"],
    ["waypoints", "--waypoints", "bad.csv"],
    ["eight", "--summary-json", "no/such/dir/s.json"],
    ["eight", "--serve", "--port", "0"],  # no such port (0 would be "any free one")
    ["eight", "--serve", "--port", "65536"],
])
def test_bad_input_gives_one_line_and_exit_2(tmp_path, args):
    (tmp_path / "bad.csv").write_text("x,y\n0,0\n1,oops\n2,0\n")
    before = set(tmp_path.rglob("*"))
    extra = [] if "--summary-json" in args else ["--summary-json", "s.json"]
    p = _run(*args, *extra, cwd=tmp_path)
    assert p.returncode == 2, (p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), p.stderr
    assert "Traceback" not in p.stderr
    assert set(tmp_path.rglob("*")) == before


#: Imported only where used: together about 4 s of a refused command's 6.8 s (measured
#: under load; 1.6 s once they were deferred).
HEAVY = ("filterpy", "control", "matplotlib", "scipy.signal", "scipy.stats")


@pytest.mark.parametrize("module", ["run", "montecarlo", "calibrate"])
def test_a_refused_command_does_not_wait_for_the_heavy_imports(module):
    code = (f"import sys; from ddmr_mj import {module} as m; code = m.main(['--bogus']); "
            f"print(sorted(set({HEAVY!r}) & set(sys.modules))); sys.exit(code)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 2, p.stderr
    assert p.stdout.strip() == "[]", p.stdout


@pytest.mark.parametrize("extra", [["--perturb"], ["--imu", "mpu6050"]])
def test_a_run_imports_none_of_the_heavy_modules(tmp_path, extra):
    # The run's LQR designs, its noise filters and its chi-square bands come from SciPy's
    # core and numba (about 2.5 s of a 5.4 s command when python-control, scipy.signal and
    # scipy.stats were imported for them); filterpy only for the filterpy EKF.
    code = ("import sys; from ddmr_mj import run as m; code = m.main(['eight', '--duration', "
            f"'0.5', '--no-rrd', '--quiet', *{extra!r}]); "
            f"print(sorted(set({HEAVY!r}) & set(sys.modules))); sys.exit(code)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=300, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().splitlines()[-1] == "[]", p.stdout


@pytest.mark.parametrize("args", [
    ["eight", "--rrd", "no/such/dir/r.rrd"],
    ["eight", "--rrd", "r.txt"],
    ["eight", "--rrd", "r.rrd", "--no-rrd"],
])
def test_bad_recording_paths(tmp_path, args):
    before = set(tmp_path.rglob("*"))
    p = _run(*args, cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    assert set(tmp_path.rglob("*")) == before


def test_infeasible_reference_is_rejected(tmp_path):
    (tmp_path / "w.csv").write_text("x,y\n0,0\n1,0.5\n2,0\n3,0.5\n")
    p = _run("waypoints", "--waypoints", "w.csv", "--speed", "1.0", cwd=tmp_path)
    assert p.returncode == 2
    assert "wheel speed" in p.stderr and "12 V" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


def test_step_scenario_writes_figures_and_a_recording(tmp_path):
    p = _run("step", "--rrd", "st.rrd", "--summary-json", "st.json", "--quiet", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    s = json.loads((tmp_path / "st.json").read_text())
    for key in ("overshoot_percent", "rise_time_s", "settling_time_s",
                "steady_state_error_mps", "max_abs_voltage_v"):
        assert key in s
    # The command line reports the library's own figures (the worst step and side).
    from ddmr_mj.study.metrics import step_metrics
    from ddmr_mj.study.stepresponse import step_response

    worst = step_metrics(step_response())
    for key in ("overshoot_percent", "settling_time_s", "max_abs_voltage_v"):
        assert s[key] == max(m[key] for m in worst), key
    assert (tmp_path / "st.rrd").stat().st_size > 10_000


#: Runs the command line with the bar's delay set to 0, so that whether a bar shows does not
#: depend on how fast this machine finishes the run.
_NO_DELAY = ("import sys; import ddmr_mj.run as r; r.PROGRESS_DELAY = 0.0; "
             "sys.exit(r.main(sys.argv[1:]))")


def _on_a_terminal(args, cwd, no_delay=True):
    """Run with stdout and stderr on a pseudo-terminal; return everything printed."""
    import os
    import pty

    pid, fd = pty.fork()
    if pid == 0:  # child
        os.chdir(cwd)
        entry = ["-c", _NO_DELAY] if no_delay else ["-m", "ddmr_mj.run"]
        os.execv(sys.executable, [sys.executable, *entry, *args])
    out = b""
    while True:
        try:
            chunk = os.read(fd, 4096)
        except OSError:
            break
        if not chunk:
            break
        out += chunk
    os.waitpid(pid, 0)
    return out.decode(errors="replace")


def test_progress_on_a_terminal_is_a_bar_and_elsewhere_lines(tmp_path):
    args = ["eight", "--duration", "10", "--no-rrd"]
    shown = _on_a_terminal(args, tmp_path)
    assert "simulating" in shown and "s simulated" in shown and "\r" in shown
    # ...not with --quiet; and off a terminal, one plain line per 10% of the run.
    assert "simulating" not in _on_a_terminal([*args, "--quiet"], tmp_path)
    p = subprocess.run([sys.executable, "-c", _NO_DELAY, *args], cwd=tmp_path,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0
    lines = [ln for ln in p.stderr.splitlines() if ln.startswith("simulating:")]
    assert [ln.split()[1] for ln in lines] == [f"{10 * k}%" for k in range(1, 11)]
    assert "of 10 s simulated" in lines[0] and "\r" not in p.stderr


def test_short_runs_show_no_bar(tmp_path):
    # With the default delay of 2 s, a 1 s run (some 30 ms of stepping) shows no bar. A
    # first run, quiet, fills the compiled loop's cache: in a fresh clone the first run
    # compiles it, which alone can last over 2 s (seen once under CI's parallel tests).
    args = ["eight", "--duration", "1", "--no-rrd"]
    _on_a_terminal([*args, "--quiet"], tmp_path, no_delay=False)
    shown = _on_a_terminal(args, tmp_path, no_delay=False)
    assert "rms_position_error_m" in shown and "simulating" not in shown


def _help(module) -> str:
    if hasattr(module, "build_parser"):
        return module.build_parser().format_help()
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        module.main(["--help"])
    return buf.getvalue()


def test_the_documented_synopsis_matches_the_help():
    """Every option of docs/cli.md's synopses exists in --help with the same metavar."""
    import re
    from pathlib import Path

    from ddmr_mj import run
    from ddmr_mj.model import tyre
    from ddmr_mj.study import calibrate, montecarlo, reproduce

    doc = (Path(__file__).resolve().parent.parent / "docs" / "cli.md").read_text()
    blocks = re.findall(r"\nddmr-mj (\w+) (.*?)(?=\nddmr-mj |```)", doc, re.S)
    assert [name for name, _ in blocks] == ["run", "montecarlo", "calibrate", "reproduce",
                                            "tyre"]
    for name, text in blocks:
        module = {"run": run, "montecarlo": montecarlo, "calibrate": calibrate,
                  "reproduce": reproduce, "tyre": tyre}[name]
        helptext = " ".join(_help(module).split())
        for option, metavar in re.findall(r"(--[a-z-]+)(?: ([A-Z]+|\{[a-z0-9,-]+\}))?", text):
            assert option in helptext, (name, option)
            if metavar:
                assert f"{option} {metavar}" in helptext, (name, option, metavar)


def test_the_list_subcommands_name_every_registered_choice(capsys):
    """Issue 37, item 8: the 18 estimator names swamped run --help and its invalid-choice
    error. ``ddmr-mj estimators``, ``controllers`` and ``robots`` list every name the
    options take, one line each with its description (a plugin's too), and run's usage
    names none of them."""
    from ddmr_mj import cli
    from ddmr_mj.control.controllers import HIGH_LEVEL, LOW_LEVEL
    from ddmr_mj.estimation import ESTIMATORS
    from ddmr_mj.model.robot import SHIPPED

    for what, names in (("estimators", ESTIMATORS.names()),
                        ("controllers", (*HIGH_LEVEL.names(), *LOW_LEVEL.names())),
                        ("robots", tuple(SHIPPED))):
        assert cli.main([what]) == 0
        lines = capsys.readouterr().out.splitlines()
        listed = [ln.split()[0] for ln in lines if ln.startswith("  ")]
        assert listed == list(names), what
    import os

    # A spec of its own (relative), so that another test's loading of it is not disturbed.
    plugin = os.path.relpath(Path(__file__).parent.parent / "examples" /
                             "complementary_filter.py")
    assert cli.main(["estimators", "--plugin", plugin]) == 0
    assert "  complementary " in capsys.readouterr().out
    from ddmr_mj.core import registry

    ESTIMATORS.unregister("complementary")
    registry._loaded.discard(plugin)  # a study's manifest lists every plugin loaded
    p = _run("--help")
    usage = p.stdout.split("\n\n")[0]
    assert "ekf-paper" not in usage and "--estimator NAME" in usage


def test_the_runs_progress_bar_counts_simulated_seconds(monkeypatch):
    """A run's progress bar advances in simulated seconds: the control steps done times
    the control period (not the low-level one), ending at the run's duration."""
    from ddmr_mj import run as run_cli

    seen = []

    class Bar:
        def update_to(self, done):
            seen.append(done)

        def close(self):
            pass

    monkeypatch.setattr(run_cli, "_progress", lambda total, quiet: Bar())
    assert run_cli.main(["eight", "--duration", "2", "--no-rrd", "--quiet"]) == 0
    assert seen == pytest.approx([0.0, 1.0, 2.0], abs=1e-12)


def test_ddmr_mj_with_no_subcommand_prints_its_usage_and_exits_2(capsys):
    """Issue 35's sixteenth set, Y32: a bare ``ddmr-mj`` exiting 0. Without a subcommand
    nothing was asked for: the usage goes to stdout, as ``--help``'s does, and the exit is
    2 (bad input), where ``--help`` and ``--version`` exit 0."""
    from ddmr_mj import cli

    assert cli.main([]) == 2
    bare = capsys.readouterr().out
    assert bare.startswith("usage: ddmr-mj") and "subcommands:" in bare
    assert cli.main(["--help"]) == 0 and capsys.readouterr().out == bare
    assert cli.main(["--version"]) == 0 and capsys.readouterr().out.startswith("ddmr_mj ")
