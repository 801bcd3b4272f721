"""Never a wrong result with exit 0: exit codes, interrupts, divergence, full disks, sizes.

One test (or a few) per class of defect. Interrupts are injected at an observable point (a
plant step that raises, or a line the child prints), never after a sleep.
"""

import contextlib
import csv
import errno
import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from ddmr_mj import run as run_cli
from ddmr_mj.control.trajectories import BUILTIN, WaypointError, read_waypoints, waypoints
from ddmr_mj.core import exits
from ddmr_mj.model import robot
from ddmr_mj.model.robot import calibration_path
from ddmr_mj.sim.plant import BatchPlant, SinglePlant
from ddmr_mj.sim.simulation import RunConfig, run
from ddmr_mj.study import calibrate, montecarlo
from ddmr_mj.study import outputs as study_outputs
from ddmr_mj.study.metrics import tracking_metrics

REPO = Path(__file__).resolve().parent.parent
RERUN = str(Path(sys.executable).with_name("rerun"))


def _error_line(err: str) -> str:
    """The one line a failing command prints; no traceback."""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    return lines[0]


def _strict_json(path: Path):
    def bare(constant):
        raise AssertionError(f"bare {constant} in {path}")

    return json.loads(path.read_text(), parse_constant=bare)


def _verify(path: Path) -> None:
    p = subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr


def _snapshot(d: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


def _mc_args(out: Path, *extra: str) -> list[str]:
    return ["eight", "--runs", "3", "--estimators", "odometry", "--duration", "2",
            "--threads", "1", "--quiet", "--out", str(out), *extra]


# ----------------------------------------------------------- 1, 5: interrupted studies


def test_interrupted_batch_study_keeps_the_previous_set_and_exits_130(tmp_path, raise_at_call,
                                                                      capsys):
    out = tmp_path / "mc"
    assert montecarlo.main(_mc_args(out)) == 0
    before = _snapshot(out)
    capsys.readouterr()
    # 2 s of odometry = 200 low-level steps; Ctrl-C lands in the middle of the batch.
    raise_at_call(BatchPlant, 120)
    assert montecarlo.main(_mc_args(out, "--seed", "9")) == exits.INTERRUPTED
    line = _error_line(capsys.readouterr().err)
    assert "interrupted" in line and "was not changed" in line
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mc"]  # no staging left


def test_sigterm_in_a_study_exits_143_and_keep_partial_keeps_what_finished(
        tmp_path, raise_at_call, capsys):
    out = tmp_path / "mc"
    # ekf (200 steps) finishes; odometry is cut by SIGTERM (exits.Terminated) at its 50th.
    raise_at_call(BatchPlant, 250, exits.Terminated)
    args = _mc_args(out, "--keep-partial")
    args[args.index("odometry")] = "ekf,odometry"
    assert montecarlo.main(args) == exits.TERMINATED
    assert "terminated" in _error_line(capsys.readouterr().err)
    assert not out.exists()
    partial = tmp_path / "mc.partial"
    summary = _strict_json(partial / "summary.json")
    assert summary["complete"] is False and summary["interrupted"].startswith("odometry")
    rows = list(csv.DictReader((partial / "runs.csv").open()))
    assert [r["estimator"] for r in rows] == ["ekf"] * 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mc.partial"]


@pytest.fixture
def one_by_one():
    """An estimator registered without a batched implementation: the UKF, one robot at a
    time (the study's single-run path)."""
    from ddmr_mj.estimation import ESTIMATORS, FilterpyUKF

    ESTIMATORS.register("one-by-one", FilterpyUKF, nees=True)
    yield "one-by-one"
    ESTIMATORS.unregister("one-by-one")


def test_interrupted_single_run_study_keeps_the_robots_it_finished(tmp_path, raise_at_call,
                                                                   capsys, one_by_one):
    out = tmp_path / "mc"
    raise_at_call(SinglePlant, 300)  # the second robot, 100 steps in
    args = _mc_args(out, "--keep-partial")
    args[args.index("odometry")] = one_by_one
    assert montecarlo.main(args) == exits.INTERRUPTED
    assert f"{one_by_one}, seed 1" in _error_line(capsys.readouterr().err)
    rows = list(csv.DictReader((tmp_path / "mc.partial" / "runs.csv").open()))
    assert [(r["estimator"], r["seed"], r["status"]) for r in rows] == \
        [(one_by_one, "0", "ok")]


def test_an_interrupted_chunk_of_single_runs_stops_there_and_is_not_stored(
        tmp_path, raise_at_call, capsys, one_by_one):
    """A Ctrl-C in the second robot of a chunk run one robot after another: the study
    stops at once (the third robot never starts) and the chunk is not stored as finished
    (a --resume runs it again)."""
    out = tmp_path / "mc"
    raise_at_call(SinglePlant, 300)  # the second robot, 100 steps in
    steps = {"n": 0}
    orig = SinglePlant.step

    def counted(self, nstep):
        steps["n"] += 1
        orig(self, nstep)

    SinglePlant.step = counted
    try:
        args = _mc_args(out, "--engine", "local", "--chunk", "3")
        args[args.index("odometry")] = one_by_one
        assert montecarlo.main(args) == exits.INTERRUPTED
    finally:
        SinglePlant.step = orig
    assert f"{one_by_one}, seed 1" in _error_line(capsys.readouterr().err)
    assert steps["n"] == 300  # 200 of robot 0, 100 of robot 1, none of robot 2
    stored = sorted(p.name for p in (tmp_path / "mc.chunks").iterdir())
    assert stored == ["manifest.json"], stored


@pytest.mark.parametrize("fault", ["interrupt", "full disk"])
def test_a_fault_while_the_outputs_are_written_leaves_the_previous_set(
        tmp_path, monkeypatch, capsys, failing_writes, fault):
    out = tmp_path / "mc"
    assert montecarlo.main(_mc_args(out)) == 0
    before = _snapshot(out)
    capsys.readouterr()
    if fault == "interrupt":
        def figures(*_a, **_k):
            raise KeyboardInterrupt

        monkeypatch.setattr(study_outputs, "figures", figures)
        expected = exits.INTERRUPTED
    else:
        failing_writes(_disk_full, after=1)  # summary.json is written, then the disk is full
        expected = exits.USAGE
    assert montecarlo.main(_mc_args(out, "--seed", "4")) == expected
    line = _error_line(capsys.readouterr().err)
    if fault == "full disk":
        assert "No space left on device" in line and f"{out} was not changed" in line
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mc"]


def test_a_directory_that_is_not_a_study_is_never_replaced(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    assert montecarlo.main(_mc_args(out)) == exits.USAGE
    assert "not a Monte Carlo study" in _error_line(capsys.readouterr().err)
    assert _snapshot(out) == {"notes.txt": b"keep me"}


# ----------------------------------------------------------------- 2: divergence


@pytest.mark.filterwarnings("ignore")
def test_a_diverged_robot_is_marked_the_others_are_whole_and_the_study_exits_1(
        tmp_path, nan_into_robot, capsys):
    out = tmp_path / "mc"
    nan_into_robot(1, 60)  # robot 1 (seed 1) after 0.60 s
    assert montecarlo.main(_mc_args(out)) == exits.DIVERGED
    line = _error_line(capsys.readouterr().err)
    assert "1 robot(s) diverged: odometry seed 1 diverged at t = 0.600 s" in line
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert [r["status"] for r in rows] == ["ok", "diverged at t = 0.600 s", "ok"]
    assert rows[1]["rms_position_error_m"] == ""
    # The other robots ran the whole 2 s, bit for bit as alone (not cut at the divergence).
    for r in (rows[0], rows[2]):
        single = run(BUILTIN["eight"](), RunConfig(estimator="odometry", perturb=True,
                                                   seed=int(r["seed"]), duration=2.0))
        assert float(r["rms_position_error_m"]) == \
            tracking_metrics(single.trace)["rms_position_error_m"][0]
    summary = _strict_json(out / "summary.json")  # no bare NaN
    assert summary["diverged"] == [{"estimator": "odometry", "seed": 1,
                                    "status": "diverged at t = 0.600 s"}]
    stats = summary["estimators"]["odometry"]
    assert stats["runs"] == 3 and stats["diverged"] == 1
    ok = [float(rows[i]["rms_position_error_m"]) for i in (0, 2)]
    assert stats["figures"]["rms_position_error_m"]["max"] == max(ok)


@pytest.mark.filterwarnings("ignore")
def test_allow_diverged_exits_0_with_a_warning(tmp_path, nan_into_robot, capsys):
    nan_into_robot(0, 60)
    assert montecarlo.main(_mc_args(tmp_path / "mc", "--allow-diverged")) == exits.OK
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("warning: 1 robot(s) diverged")


# ------------------------------------------------------- 3, 4: a single run's signals


def _child(script: str, cwd: Path, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", textwrap.dedent(script)], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


#: A child that runs the command line and prints "stepping" once the loop has made 100
#: low-level steps (or the compiled loop 3 of its chunks): the parent signals it then,
#: not after a guessed sleep.
_ANNOUNCE = """
    import sys
    from ddmr_mj.sim import compiled_loop, plant
    from ddmr_mj import {module} as cli
    cls = {plant}
    orig, chunk, batch = cls.step, compiled_loop.single_chunk, compiled_loop.batch_chunk
    count = [0]
    def step(self, nstep):
        orig(self, nstep)
        count[0] += 1
        if count[0] == 100:
            print("stepping", flush=True)
    def chunked(*args):
        out = chunk(*args)
        count[0] += 40
        if count[0] == 120:
            print("stepping", flush=True)
        return out
    def batched(*args):
        batch(*args)
        count[0] += 40
        if count[0] == 120:
            print("stepping", flush=True)
    cls.step = step
    compiled_loop.single_chunk = chunked
    compiled_loop.batch_chunk = batched
    sys.exit(cli.main({args!r}))
"""


@pytest.mark.parametrize("sig, code, word", [(signal.SIGTERM, 143, "terminated"),
                                             (signal.SIGINT, 130, "interrupted")])
def test_a_signalled_run_writes_what_was_done_as_a_valid_file(tmp_path, sig, code, word):
    p = _child(_ANNOUNCE.format(module="run", plant="plant.SinglePlant",
                                args=["eight", "--laps", "20", "--rrd", "int.rrd",
                                      "--quiet"]), tmp_path)
    assert p.stdout.readline().strip() == "stepping"
    p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    assert p.returncode == code, err
    assert f"{word} at t = " in _error_line(err) and "int.rrd" in err
    _verify(tmp_path / "int.rrd")
    assert sorted(os.listdir(tmp_path)) == ["int.rrd"]  # no hidden temporary file


def test_sigterm_to_a_study_removes_its_staging_and_exits_143(tmp_path):
    p = _child(_ANNOUNCE.format(module="montecarlo", plant="plant.BatchPlant",
                                args=["eight", "--runs", "2", "--estimators", "odometry",
                                      "--duration", "60", "--out", "mc", "--quiet"]),
               tmp_path)
    assert p.stdout.readline().strip() == "stepping"
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 143, err
    assert "terminated" in _error_line(err)
    assert os.listdir(tmp_path) == []


def test_ctrl_c_while_the_outputs_are_written_finishes_them_then_exits_130(tmp_path):
    script = """
        import os, signal, sys
        from ddmr_mj import run
        from ddmr_mj.outputs import recording
        orig = recording.Recorder.send
        def send(self, *a, **k):
            os.kill(os.getpid(), signal.SIGINT)  # arrives while the recording is made
            return orig(self, *a, **k)
        recording.Recorder.send = send
        sys.exit(run.main(["eight", "--duration", "2", "--rrd", "r.rrd",
                           "--summary-json", "s.json", "--quiet"]))
    """
    p = _child(script, tmp_path)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "interrupted after the run finished; wrote r.rrd and s.json" in _error_line(err)
    _verify(tmp_path / "r.rrd")
    assert _strict_json(tmp_path / "s.json")["duration_s"] == 2.0


def test_a_signal_while_starting_is_one_line():
    p = subprocess.run([sys.executable, "-c", textwrap.dedent("""
        import os, signal, time
        from ddmr_mj.core import exits
        exits.quit_on_signal_while_starting()
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(30)
    """)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 130
    assert "interrupted while starting" in _error_line(p.stderr)


def test_the_command_modules_import_no_numpy_before_their_handlers():
    p = subprocess.run([sys.executable, "-c", "import sys, ddmr_mj.run, ddmr_mj.core.exits, "
                        "ddmr_mj.core.options; print([m for m in ('numpy', 'mujoco', 'scipy') "
                        "if m in sys.modules])"], capture_output=True, text=True, timeout=60)
    assert p.stdout.strip() == "[]", p.stderr


def test_a_closed_stdout_is_not_a_traceback(tmp_path):
    p = subprocess.Popen([sys.executable, "-m", "ddmr_mj.run", "eight", "--duration", "1",
                          "--no-rrd"], cwd=tmp_path, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    p.stdout.close()  # as `| head -0` does: the table has nowhere to go
    err = p.stderr.read().decode()
    p.wait(timeout=120)
    assert p.returncode == 0 and "Traceback" not in err, err


@pytest.mark.parametrize("args", [["--help"], ["--version"]])
def test_the_console_scripts_own_output_to_a_closed_stdout_is_not_a_traceback(args):
    """``ddmr-mj --help | head -1`` printed a BrokenPipeError traceback (until 2026-12-17)."""
    p = subprocess.Popen([sys.executable, "-m", "ddmr_mj.cli", *args],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()
    err = p.stderr.read().decode()
    p.wait(timeout=60)
    assert p.returncode == 0 and err == "", err


# ------------------------------------------------------------------- 6: full disks


def _disk_full(fh, data):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


@contextlib.contextmanager
def _small_tmpfs(path: Path, size: str):
    path.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs",
                              str(path)], capture_output=True).returncode == 0
    try:
        yield mounted
    finally:
        if mounted:
            subprocess.run(["umount", str(path)], check=False)


@pytest.mark.parametrize("output", ["--rrd", "--summary-json"])
def test_a_full_disk_is_exit_2_naming_the_path_and_leaves_no_file(tmp_path, capsys,
                                                                  failing_writes, output):
    disk = tmp_path / "disk"
    name = "r.rrd" if output == "--rrd" else "s.json"
    with _small_tmpfs(disk, "64k" if output == "--rrd" else "4k") as real:
        if not real:  # not root here: the write itself fails as on a full disk
            failing_writes(_disk_full)
        elif output == "--summary-json":
            (disk / "filler").write_bytes(b"x" * 4096)  # the 4 KiB disk is now full
        before = set(disk.iterdir())
        args = ["eight", "--duration", "2", "--quiet", output, str(disk / name)]
        if output == "--summary-json":
            args.append("--no-rrd")
        assert run_cli.main(args) == exits.USAGE
        line = _error_line(capsys.readouterr().err)
        assert f"cannot write {disk / name}: No space left on device" in line
        assert set(disk.iterdir()) == before


# ------------------------------------------------------------ 7: sizes, before allocation


@pytest.mark.parametrize("args,says", [
    (["eight", "--duration", "1e9"], "control steps of 20 ms; at most 1e+09 steps"),
    (["eight", "--duration", "1e300"], "far beyond any run"),
    (["eight", "--duration", "1e6"], "this machine has"),  # within the count, not memory
    (["eight", "--laps", "1000000000"], "--laps must be at most 1e+06"),
    (["waypoints", "--waypoints", "w.csv", "--speed", "1e-9"], "at most 1e+09 steps"),
])
def test_oversized_runs_are_refused_before_allocation(tmp_path, monkeypatch, capsys, args,
                                                      says):
    monkeypatch.chdir(tmp_path)
    Path("w.csv").write_text("x,y\n0,0\n1,0.5\n2,0\n")
    assert run_cli.main([*args, "--no-rrd", "--quiet"]) == exits.USAGE
    assert says in _error_line(capsys.readouterr().err)


def test_an_oversized_study_is_refused_before_allocation(tmp_path, capsys):
    assert montecarlo.main(["eight", "--runs", "1000000", "--out",
                            str(tmp_path / "mc")]) == exits.USAGE
    assert "GiB" in _error_line(capsys.readouterr().err)
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------- 8: waypoints


def test_waypoints_with_a_bom_and_blank_lines_report_true_line_numbers(tmp_path):
    f = tmp_path / "w.csv"
    f.write_bytes("\ufeffx,y\n\n0,0\n\n1,0\n2,oops\n".encode())
    with pytest.raises(WaypointError, match="line 6: non-numeric"):
        read_waypoints(f)
    f.write_bytes("\ufeffx,y\n0,0\n\n1,0\n2,1\n\n1,0\n".encode())
    with pytest.raises(WaypointError, match=r"line 7: point .* repeats line 4"):
        read_waypoints(f)


def test_a_line_of_only_spaces_or_empty_cells_is_blank(tmp_path):
    """Hand-written bug K24 (tools/hand_bugs_6.toml): a line of spaces (or of empty cells,
    ``,``) read as a row and refused as non-numeric. Blank in any of these forms, it is
    skipped like an empty line, and the errors after it still name the file's own lines."""
    f = tmp_path / "w.csv"
    f.write_text("x,y\n0,0\n   \n1,0\n , \n2,1\n\t\n")
    np.testing.assert_array_equal(read_waypoints(f), [[0, 0], [1, 0], [2, 1]])
    f.write_text("x,y\n0,0\n   \n1,0\n2,oops\n")
    with pytest.raises(WaypointError, match="line 5: non-numeric"):
        read_waypoints(f)


def test_a_closed_loop_by_repeated_point_or_flag_can_be_lapped(tmp_path):
    square = [(0, 0), (1, 0), (1, 1), (0, 1)]
    f = tmp_path / "loop.csv"
    f.write_text("x,y\n" + "".join(f"{x},{y}\n" for x, y in [*square, square[0]]))
    by_point = waypoints(f, laps=2)
    by_flag = waypoints(np.array(square, dtype=float), closed=True, laps=2)
    for traj in (by_point, by_flag):
        ref = traj.sample(np.linspace(0, traj.duration, 2001))
        assert np.hypot(ref.x[-1], ref.y[-1]) < 1e-9  # back at the start after two laps
    with pytest.raises(WaypointError, match="needs a closed path"):
        waypoints(np.array(square, dtype=float), laps=2)


@pytest.mark.parametrize("rows, match", [
    ("0,0\n1.5,0\n3,0\n", "too short"),  # --speed 5 on a 3 m path
    ("0,0\n1e-9,0\n2e-9,1e-9\n", "at least 0.001 m apart"),
    ("0,0\n1e300,0\n2e300,1\n", "beyond the 10000 m limit"),
])
def test_unusable_waypoint_paths_are_waypoint_errors(tmp_path, rows, match):
    f = tmp_path / "w.csv"
    f.write_text("x,y\n" + rows)
    with pytest.raises(WaypointError, match=match):
        waypoints(f, speed=5.0)


def test_an_oversized_waypoint_file_is_refused_before_it_is_read(tmp_path, monkeypatch):
    from ddmr_mj.control import waypoints as waypoint_files

    f = tmp_path / "w.csv"
    f.write_text("x,y\n0,0\n1,0.5\n2,0\n")
    monkeypatch.setattr(waypoint_files, "WAYPOINT_FILE_LIMIT_BYTES", 10)
    monkeypatch.setattr(Path, "read_text", lambda *a, **k: pytest.fail("read it"))
    with pytest.raises(WaypointError, match="the limit is"):
        read_waypoints(f)


def test_a_1e5_row_waypoint_file_loads_in_linear_time(tmp_path):
    """Linear, not quadratic: ten times the rows take about ten times as long (measured
    here 9 to 11x; the quadratic reader took 100x: 252 s for 1e5 rows). The bound, 30x,
    lies between the two on a log scale, and being a ratio of two timings made in the same
    run it holds on a loaded machine too (a wall-clock bound did not: it failed with two
    other test runs beside it). Best of three of each."""
    import time

    def load(n):
        a = np.linspace(0, n * np.pi / 1000, n)
        f = tmp_path / f"w{n}.csv"
        np.savetxt(f, np.c_[a, np.sin(a)], delimiter=",", header="x,y", comments="")
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            traj = waypoints(f)
            best = min(best, time.perf_counter() - t0)
        return best, traj

    small, _ = load(10_000)
    big, traj = load(100_000)
    assert big < 30 * small, (big, small)
    assert traj.length > 300


# ------------------------------------------ 9-12: bad inputs and environments, exit 2


@pytest.mark.parametrize("args, match", [
    (["eight", "--rrd", "x.rrd", "--summary-json", "x.rrd"], "name the same file"),
    (["eight", "--rrd", "./x.rrd", "--summary-json", "x.rrd"], "name the same file"),
    (["eight", "--speed", "2"], "with the 70% margin (a slower path: --speed)"),
    (["eight", "--waypoints", "w.csv"], "--waypoints applies only"),
    (["flower", "--closed"], "--closed applies only"),
    (["waypoints", "--waypoints", "w.csv", "--laps", "2"], "needs a closed path"),
    (["waypoints", "--waypoints", "w.csv", "--speed", "5"], "too short"),
    (["eight", "--connect", "not-a-url", "--no-rrd"], "not a Rerun viewer URL"),
    (["eight", "--connect", "rerun+http://127.0.0.1:9/proxy", "--no-rrd"], "no viewer"),
    (["eight", "--duration", "8.005"], "not a whole number of 20 ms"),
])
def test_bad_or_ignored_options_are_exit_2(tmp_path, monkeypatch, capsys, args, match):
    monkeypatch.chdir(tmp_path)
    Path("w.csv").write_text("x,y\n0,0\n1.5,0.5\n3,0\n")
    assert run_cli.main([*args, "--quiet"]) == exits.USAGE
    assert match in _error_line(capsys.readouterr().err)
    assert sorted(os.listdir(tmp_path)) == ["w.csv"]


@pytest.mark.parametrize("broken", ["missing calibration", "malformed calibration",
                                    "missing model", "malformed model"])
@pytest.mark.parametrize("command", ["run", "montecarlo"])
def test_a_broken_model_or_calibration_is_one_line_naming_the_file(
        tmp_path, monkeypatch, capsys, broken, command):
    model = tmp_path / "bot.xml"  # a user's robot, given by --model
    if "calibration" in broken:
        shutil.copy(robot.model_path(), model)
        bad = tmp_path / "bot.calibration.json"
        if broken.startswith("malformed"):
            bad.write_text("{")
    else:
        bad = model
        if broken.startswith("malformed"):
            bad.write_text("<mujoco><body></mujoco>")
    monkeypatch.chdir(tmp_path)
    if command == "run":
        code = run_cli.main(["eight", "--duration", "1", "--no-rrd", "--quiet", "--model",
                             str(model)])
    else:
        code = montecarlo.main(["eight", "--runs", "1", "--duration", "1", "--quiet",
                                "--out", "mc", "--model", str(model)])
    assert code == exits.USAGE
    assert str(bad) in _error_line(capsys.readouterr().err)
    assert not (tmp_path / "mc").exists()


def test_a_file_named_recordings_is_reported_as_such(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    Path("recordings").write_text("")
    assert run_cli.main(["eight", "--duration", "1", "--quiet"]) == exits.USAGE
    assert "recordings exists and is not a directory" in _error_line(capsys.readouterr().err)


def test_calibrate_checks_its_output_before_the_work(tmp_path, monkeypatch, capsys):
    def identify():
        raise AssertionError("the manoeuvres ran before --out was checked")

    monkeypatch.setattr(calibrate, "identify", identify)
    assert calibrate.main(["--out", str(tmp_path / "no" / "c.json")]) == exits.USAGE
    assert "does not exist" in _error_line(capsys.readouterr().err)
    # An installed copy (not a checkout) is never written into: --out is required.
    monkeypatch.setattr(calibrate, "in_checkout", lambda: False)
    assert calibrate.main([]) == exits.USAGE
    assert "pass --out" in _error_line(capsys.readouterr().err)
    assert calibrate.main(["--bogus"]) == exits.USAGE
    _error_line(capsys.readouterr().err)


def test_calibrate_check_of_a_stale_file_is_exit_4(monkeypatch):
    """A fresh identification 0.1% away from the committed file in one figure is stale.
    (The committed file stands in for the fresh run, which test_skidsteer_and_calibration
    drives; that it passes --check is tested there.)"""
    stale = json.loads(calibration_path().read_text())
    stale["identified"]["effective_track_ratio"] *= 1.001
    monkeypatch.setattr(calibrate, "identify", lambda model=None, timestep=None: stale)
    assert calibrate.main(["--check"]) == exits.STALE


@pytest.mark.parametrize("script, out", [("step_response", "no/such/dir"),
                                         ("reproduce_paper", "README.md"),
                                         ("viewer_screenshot", "no/such/dir/x.png"),
                                         ("ablation", "no/such/dir"),
                                         ("consistency", "no/such/dir"),
                                         ("sensitivity", "no/such/dir"),
                                         ("sobol", "no/such/dir"),
                                         ("saturation", "no/such/dir"),
                                         ("growth", "no/such/dir"),
                                         ("paper_tuning", "no/such/dir"),
                                         ("archive/chi_regimes", "no/such/dir"),
                                         ("archive/contact_hop", "no/such/dir"),
                                         ("../tests/tyre_reference", "no/such/dir"),
                                         ("archive/tyre_convergence", "no/such/dir"),
                                         ("step_nees", "no/such/dir")])
def test_experiments_check_their_output_before_the_work(monkeypatch, capsys, script, out):
    spec = importlib.util.spec_from_file_location(Path(script).name,
                                                  REPO / "experiments" / f"{script}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    monkeypatch.chdir(REPO)
    for work in ("run", "study", "run_batch", "measure", "collect"):
        monkeypatch.setattr(module, work, lambda *a, **k: pytest.fail("ran first"),
                            raising=False)
    assert module.main(["--out", out]) == exits.USAGE
    _error_line(capsys.readouterr().err)


@pytest.mark.parametrize("script", ["ablation", "consistency"])
def test_a_study_script_names_an_unknown_scenario_in_one_line(capsys, script):
    spec = importlib.util.spec_from_file_location(script, REPO / "experiments" / f"{script}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--scenarios", "eight,circle"]) == exits.USAGE
    assert "unknown circle; choose from" in _error_line(capsys.readouterr().err)


# ------------------------------------------------------------- 13: one source of truth


def test_the_checkout_is_the_source_and_the_package_has_a_version():
    import importlib.metadata

    import ddmr_mj

    # Run from the checkout (as `python -m ddmr_mj.run` there does), the package reads the
    # checkout's models/ even when a copy is installed: edits are never silently ignored.
    p = subprocess.run([sys.executable, "-c", "from ddmr_mj.model import robot; "
                        "print(robot.model_path()); print(robot.calibration_path())"],
                       cwd=REPO, capture_output=True, text=True, timeout=60)
    assert p.stdout.split() == [str(REPO / "models" / "hbe_robocar_tyre.xml"),
                                str(REPO / "models" / "hbe_robocar_tyre.calibration.json")], \
        p.stderr
    assert ddmr_mj.__version__ == importlib.metadata.version("ddmr_mj")
    assert ddmr_mj.__file__ is not None  # an ordinary package, not a namespace one


def test_every_help_lists_the_exit_codes():
    for main in (run_cli.main, montecarlo.main, calibrate.main):
        with contextlib.redirect_stdout(__import__("io").StringIO()) as buf:
            assert main(["--help"]) == 0
        text = buf.getvalue()
        assert "exit status:" in text and "143  terminated" in text and "130" in text


def test_the_diverged_list_groups_its_robots_and_counts_those_not_shown():
    """The stderr line's list of diverged robots: one group per estimator and status, at
    most six seeds each and 'and N more' for the rest (N not counting those shown), at
    most three groups and a count of the others."""
    from ddmr_mj.study.montecarlo import _diverged_list

    bad = [{"estimator": "ekf", "status": "diverged at t = 1.000 s", "seed": s}
           for s in range(8)]
    bad += [{"estimator": "ukf", "status": "diverged at t = 2.000 s", "seed": 3}]
    bad += [{"estimator": e, "status": "x", "seed": 1} for e in ("a", "b")]
    assert _diverged_list(bad) == (
        "ekf seeds 0, 1, 2, 3, 4, 5 and 2 more diverged at t = 1.000 s; "
        "ukf seed 3 diverged at t = 2.000 s; a seed 1 x; and 1 other group(s) in runs.csv")
