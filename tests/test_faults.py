"""Faults that once lost a user's data or let a wrong figure out with exit 0 (issue 34;
docs/reliability.md states each guarantee and names its test here). Each test was seen to
fail against the code before its fix."""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
import textwrap

import pytest

PLUGIN = textwrap.dedent('''
    import sys

    import numpy as np

    from ddmr_mj.estimation import ESTIMATORS, OdometryEstimator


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


    from ddmr_mj.control.controllers import HIGH_LEVEL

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
    p = _cli("ddmr_mj.study.montecarlo", "eight", "--runs", 4, "--duration", 2.0, "--estimators",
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
    """The stopped run's summary is its rows' figures: the RMS tracking error over the
    samples done (read back from its recording), not over the zeros of the rest."""
    import numpy as np
    import rerun.chunk as rrc

    p = _cli("ddmr_mj.run", "eight", "--estimator", "nan-after-1s", "--plugin", plugin,
             "--duration", 2.0, "--rrd", "r.rrd", "--summary-json", "s.json", "--quiet",
             cwd=tmp_path)
    assert p.returncode == 1, p.stderr
    assert p.stderr.strip().splitlines()[-1].startswith("error: robot with seed 0: diverged "
                                                        "at t = 1.000 s (the estimator")
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["duration_s"] == 1.0 and "not finite" in summary["stopped"]
    rows = []
    for c in rrc.RrdReader(str(tmp_path / "r.rrd")).stream():
        if c.entity_path == "/plots/error/position/tracking_cm" and not c.is_static:
            rb = c.to_record_batch()
            rows += list(zip(rb.column("sim_time").cast("int64").to_pylist(),
                             rb.column("Scalars:scalars").to_pylist(), strict=True))
    err = np.ravel([v for _, v in sorted(rows)]) / 100
    assert len(err) == 51  # t = 0 to 1.00 s
    assert summary["rms_position_error_m"] == pytest.approx(np.sqrt(np.mean(err**2)),
                                                            rel=1e-12)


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


# ----------------------------------------------------------------- a study's outputs


def _mc(out, *extra):
    from ddmr_mj.study import montecarlo

    return montecarlo.main(["eight", "--runs", "2", "--estimators", "odometry", "--duration",
                            "1", "--threads", "1", "--quiet", "--out", str(out), *extra])


def _tree(d):
    return {str(p.relative_to(d)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(d.rglob("*"))}


@pytest.fixture(scope="module")
def a_study(tmp_path_factory):
    """A real study's directory, made once (copied by each test that changes it)."""
    d = tmp_path_factory.mktemp("study") / "mc"
    assert _mc(d) == 0
    return d


def test_a_directory_with_a_studys_summary_beside_a_users_file_is_never_replaced(
        tmp_path, capsys):
    """Bug: any summary.json with an "estimators" key made a directory a study: thesis.tex
    beside it was deleted, exit 0."""
    out = tmp_path / "mine"
    out.mkdir()
    (out / "summary.json").write_text('{"estimators": {}, "kind": "ddmr_mj.montecarlo"}')
    (out / "thesis.tex").write_text("\\\\documentclass{article}")
    before = _tree(out)
    assert _mc(out) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"error: --out {out} holds thesis.tex, which is not a Monte Carlo study's "
                   "own file; choose a new or empty directory, or move it out")
    assert _tree(out) == before


@pytest.mark.parametrize("added", ["NOTES.md", "analysis/fit.py", "runs.csv"])
def test_a_study_to_which_the_user_added_or_edited_a_file_is_never_replaced(
        a_study, tmp_path, capsys, added):
    """Bug: a real study's directory lost the NOTES.md and analysis/ the user added. Its
    manifest lists what it wrote, with each file's hash: anything else, or a file of its
    own that the user edited, refuses the run, exit 2, and nothing is touched."""
    out = tmp_path / "mc"
    shutil.copytree(a_study, out)
    (out / added).parent.mkdir(exist_ok=True)
    (out / added).write_text("mine")
    before = _tree(out)
    assert _mc(out) == 2
    assert f"holds {added.split('/')[0]}, which is not" in capsys.readouterr().err
    assert _tree(out) == before


def test_an_unchanged_study_is_replaced_and_a_study_without_a_manifest_too(a_study, tmp_path):
    out = tmp_path / "mc"
    shutil.copytree(a_study, out)
    assert _mc(out, "--seed", "5") == 0
    assert json.loads((out / "summary.json").read_text())["seed"] == 5
    (out / "files.json").unlink()  # as the studies written before the manifest are
    assert _mc(out, "--seed", "6") == 0
    assert json.loads((out / "summary.json").read_text())["seed"] == 6
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~umask  # not mkdtemp's 0700


def test_a_second_writer_of_the_same_output_is_refused_naming_the_first(tmp_path, capsys):
    """Bug: two studies on one --out both said they succeeded; the first set was lost."""
    from ddmr_mj.study.outputs import OutputLock

    out = tmp_path / "mc"
    with OutputLock(out):
        assert _mc(out) == 2
    assert capsys.readouterr().err.strip() == (
        f"error: {out} is being written by process {os.getpid()}; wait for it to finish, "
        "or choose another --out")
    assert not out.exists()
    assert _mc(out) == 0  # released: the next run writes it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mc"]  # no lock file left


def test_a_dead_writers_leftovers_are_cleaned_and_a_half_swapped_set_put_back(a_study,
                                                                               tmp_path):
    """Bug: kill -9 left .OUT.*.staging (and a swap cut between its renames, the old set in
    .OUT.*.old) that nothing cleaned. The next writer puts the old set back and removes
    both; another output's leftovers (``mc.2``) are not its own and stay."""
    from ddmr_mj.study.outputs import OutputLock

    out = tmp_path / "mc"
    (tmp_path / ".mc.abcd1234.staging").mkdir()
    (tmp_path / ".mc.abcd1234.staging" / "summary.json").write_text("{}")
    (tmp_path / ".mc.zz_00000.old").mkdir()
    shutil.copytree(a_study, tmp_path / ".mc.zz_00000.old" / "mc")
    (tmp_path / ".mc.2.abcd1234.staging").mkdir()
    with OutputLock(out):
        assert _tree(out) == _tree(a_study)
    assert sorted(p.name for p in tmp_path.iterdir()) == [".mc.2.abcd1234.staging", "mc"]


def test_a_signal_during_the_swap_completes_it_and_says_so(a_study, tmp_path, monkeypatch,
                                                           capsys):
    """Bug: SIGINT during the output swap published the new set, yet said "interrupted"
    and left .OUT.*.old behind. Now the swap completes, the old set is removed, and the
    message says the study was written."""
    import signal

    from ddmr_mj.study import outputs as study_outputs

    out = tmp_path / "mc"
    shutil.copytree(a_study, out)

    class Os:  # study_outputs' os, whose first rename (the old set aside) gets a SIGINT
        sent = False

        def __getattr__(self, name):
            return getattr(os, name)

        def replace(self, src, dst):
            if not Os.sent:
                Os.sent = True
                os.kill(os.getpid(), signal.SIGINT)
            os.replace(src, dst)

    monkeypatch.setattr(study_outputs, "os", Os())
    assert _mc(out, "--seed", "3") == 130
    assert capsys.readouterr().err.strip() == (
        f"error: interrupted after the study was written; wrote {out}/ (complete)")
    assert json.loads((out / "summary.json").read_text())["seed"] == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mc"]


@pytest.mark.parametrize("out", [".", "..", "/"])
def test_an_out_that_names_no_directory_of_its_own_is_refused(tmp_path, capsys, out,
                                                              monkeypatch):
    """Bug: ``montecarlo --out .`` traced back (exit 3)."""
    monkeypatch.chdir(tmp_path)
    assert _mc(out) == 2
    assert "names no directory of its own" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("sig,code", [("SIGINT", 130), ("SIGTERM", 143)])
def test_a_signal_while_the_console_script_imports_its_subcommand_is_one_line(tmp_path, sig,
                                                                               code):
    """Bug: Ctrl-C or SIGTERM in the first 0.3 s of ``ddmr-mj`` (while the subcommand's
    modules import) printed an 18-29 line KeyboardInterrupt traceback, or died by the
    signal. The signal is sent as the subcommand's import starts."""
    script = textwrap.dedent(f"""
        import importlib, os, signal, sys
        from ddmr_mj import cli
        real = importlib.import_module
        def import_module(name, *a):
            os.kill(os.getpid(), signal.{sig})
            return real(name, *a)
        cli.importlib.import_module = import_module
        sys.exit(cli.main(["run", "eight", "--duration", "1", "--no-rrd"]))
    """)
    p = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == code
    assert p.stderr == "error: interrupted while starting; nothing was done\n"
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------- special files


def _run(*args):
    from ddmr_mj import run

    return run.main(["eight", "--duration", "0.2", "--no-rrd", "--quiet", *map(str, args)])


def test_a_link_named_as_an_output_stays_a_link_and_its_file_gets_the_output(tmp_path):
    """Bug: the atomic rename replaced the link itself with a regular file."""
    target = tmp_path / "real.json"
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    assert _run("--summary-json", link) == 0
    assert link.is_symlink() and json.loads(target.read_text())["duration_s"] == 0.2


def test_a_device_named_as_an_output_is_written_in_place_never_replaced(tmp_path, capsys):
    """Bug: --summary-json /dev/null (or a link to it) replaced the node by a regular file,
    and /dev/full "succeeded" because it was never written. Links here, so that the old
    behaviour would replace the links, never the machine's devices."""
    null, full = tmp_path / "null", tmp_path / "full"
    null.symlink_to("/dev/null")
    full.symlink_to("/dev/full")
    assert _run("--summary-json", null) == 0
    assert null.is_symlink() and stat.S_ISCHR(os.stat("/dev/null").st_mode)
    capsys.readouterr()
    assert _run("--summary-json", full) == 2
    assert capsys.readouterr().err.strip() == (f"error: cannot write {full}: No space left on "
                                               "device")
    assert full.is_symlink()


def test_standard_output_named_as_an_output_gets_the_output(tmp_path):
    """Bug: output meant for stdout (/dev/stdout, a link to /proc/self/fd/1) vanished into
    a file that replaced the link."""
    link = tmp_path / "stdout"
    link.symlink_to("/proc/self/fd/1")
    p = _cli("ddmr_mj.run", "eight", "--duration", 0.2, "--no-rrd", "--quiet",
             "--summary-json", link, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["duration_s"] == 0.2 and link.is_symlink()


def test_a_fifo_output_is_written_to_its_reader_or_refused_without_one(tmp_path, capsys):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    assert _run("--summary-json", fifo) == 2  # no reader: refused at once, never a hang
    assert capsys.readouterr().err.strip() == (f"error: cannot write {fifo}: it is a FIFO "
                                               "that no process reads")
    reader = subprocess.Popen(["cat", str(fifo)], stdout=subprocess.PIPE, text=True)
    try:
        assert _run("--summary-json", fifo) == 0
        assert json.loads(reader.communicate(timeout=60)[0])["duration_s"] == 0.2
    finally:
        reader.kill()
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


# ----------------------------------------------------------------- bounded reads


@pytest.mark.parametrize("option", ["--waypoints", "--config", "--model"])
@pytest.mark.parametrize("kind", ["fifo", "device", "directory", "sparse"])
def test_an_input_that_is_not_a_file_or_too_large_is_refused_before_it_is_read(
        tmp_path, option, kind):
    """Bug: the 64 MiB check used st_size, 0 for a device: --waypoints /dev/zero was read
    until the kernel killed it at 23.7 GB, a FIFO hung for ever, a 2 GB sparse MJCF was
    read whole and then called empty, a directory was "not found". Each is refused in one
    line, before anything is read (a FIFO with no writer would hang an open())."""
    path = tmp_path / "input"
    if kind == "fifo":
        os.mkfifo(path)
        says = "is a FIFO, not a file"
    elif kind == "device":
        path.symlink_to("/dev/zero")
        says = "is a character device, not a file"
    elif kind == "directory":
        path.mkdir()
        says = "is a directory, not a file"
    else:
        with open(path, "wb") as fh:
            fh.truncate(2 * 2**30)
        says = "is 2048 MiB; the limit is 64 MiB"
    args = ["waypoints", "--waypoints", path] if option == "--waypoints" else \
        ["eight", option, path]
    # A hang guard (a FIFO read would block for ever), not a speed bound: 30 s timed out
    # under the load of two suites beside it.
    p = _cli("ddmr_mj.run", *args, "--duration", 0.2, "--no-rrd", cwd=tmp_path, timeout=180)
    assert p.returncode == 2
    line = p.stderr.strip()
    assert "\n" not in line and says in line and str(path) in line, line


# ----------------------------------------------------------------- resume


RESUMED = ["eight", "--runs", "4", "--duration", "1", "--quiet", "--estimators",
           "ekf-plugin", "--chunk", "2"]


@pytest.fixture
def ekf_plugin(tmp_path):
    path = tmp_path / "myfilter.py"
    path.write_text(textwrap.dedent('''
        from ddmr_mj.estimation import ESTIMATORS, OdometryEstimator
        GAIN = 1.0
        class Mine(OdometryEstimator):
            def step(self, dr, dl, gyro, accel_y, true_pose):
                return super().step(GAIN * dr, GAIN * dl, gyro, accel_y, true_pose)
        ESTIMATORS.register("ekf-plugin", Mine, batched=Mine)
    '''), encoding="utf-8")
    from ddmr_mj.core import registry

    registry.load_plugin(str(path))
    yield path
    registry._loaded.discard(str(path))
    from ddmr_mj.estimation import ESTIMATORS

    ESTIMATORS.unregister("ekf-plugin")


def test_a_resume_after_the_plugin_changed_is_refused_never_mixed(
        tmp_path, capsys, ekf_plugin, interrupt_after_chunks):
    """Bug: kill a chunked study, edit the plugin estimator, --resume: chunks of two
    versions of the estimator in one study (54 mm apart), exit 0. The manifest records
    each plugin's source hash (and the package's), and a resume under other code is
    refused, naming what changed."""
    from ddmr_mj.study import montecarlo

    out = tmp_path / "mc"
    args = [*RESUMED, "--plugin", str(ekf_plugin), "--out", str(out)]
    interrupt_after_chunks()
    assert montecarlo.main(args) == 130
    interrupt_after_chunks.restore()
    manifest = json.loads((tmp_path / "mc.chunks" / "manifest.json").read_text())
    assert set(manifest["plugins_sha256"]) == {str(ekf_plugin)}
    assert len(manifest["code_sha256"]) == 64 and "git_commit" in manifest
    ekf_plugin.write_text(ekf_plugin.read_text().replace("GAIN = 1.0", "GAIN = 1.01"))
    capsys.readouterr()
    assert montecarlo.main([*args, "--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: cannot resume from") and "plugins_sha256" in err
    assert not out.exists()


def test_a_corrupt_chunk_is_computed_again_on_resume(tmp_path, ekf_plugin,
                                                     interrupt_after_chunks):
    """Bug: a corrupted chunk .npz on --resume was a BadZipFile traceback, and the chunk
    was not recomputed. The resumed study is the bytes of one run straight through."""
    from ddmr_mj.study import montecarlo

    straight = tmp_path / "straight"
    args = [*RESUMED, "--plugin", str(ekf_plugin)]
    assert montecarlo.main([*args, "--out", str(straight)]) == 0
    out = tmp_path / "mc"
    interrupt_after_chunks()
    assert montecarlo.main([*args, "--out", str(out)]) == 130
    interrupt_after_chunks.restore()
    chunk = tmp_path / "mc.chunks" / "ekf-plugin-0-1.npz"
    chunk.write_bytes(chunk.read_bytes()[: len(chunk.read_bytes()) // 2])  # cut short
    assert montecarlo.main([*args, "--out", str(out), "--resume"]) == 0
    for name in ("runs.csv", "summary.json"):
        assert (out / name).read_bytes() == (straight / name).read_bytes(), name


# ----------------------------------------------------------------- bad input, one line

_BIG = "1" + "0" * 310
_LONG_OFFSET = "[run]\ninitial_offset = [" + ",".join(["0.0"] * 200000) + "]\n"
_DEEP = "[run]\nseed = " + "[" * 100000 + "]" * 100000 + "\n"


@pytest.mark.parametrize("command,args,files,says", [
    # 6: overflow where a number becomes a count, and a parse that recursed
    ("run", ["eight", "--duration", "1e308"], {}, "far beyond any run"),
    ("run", ["eight", "--laps", _BIG], {}, "--laps must be at most 1e+06"),
    ("montecarlo", ["eight", "--laps", _BIG, "--runs", "1"], {}, "--laps must be at most"),
    ("montecarlo", ["eight", "--runs", _BIG], {}, "--runs must be at most 1e+07"),
    ("run", ["waypoints", "--waypoints", "w.csv", "--speed", "1e-300", "--laps", "1000000"],
     {"w.csv": "x,y\n0,0\n1,0\n1,1\n0,0\n"}, "at most 1e+09 steps: shorten it"),
    ("run", ["eight", "--config", "deep.toml"], {"deep.toml": _DEEP}, "nested too deeply"),
    # 8: messages that name the file, table and key, and stay short
    ("run", ["eight", "--config", "c.toml"], {"c.toml": "[run]\nhigh_level_period = nan\n"},
     "c.toml [run]: high_level_period must be a positive number of seconds, got nan"),
    ("run", ["eight", "--config", "c.toml"], {"c.toml": "[run]\nlow_level_period = 0\n"},
     "c.toml [run]: low_level_period must be a positive number of seconds, got 0.0"),
    ("run", ["eight", "--config", "c.toml"], {"c.toml": "[run]\nlow_level_period = -0.02\n"},
     "c.toml [run]: low_level_period must be"),
    ("run", ["eight", "--config", "c.toml"], {"c.toml": _LONG_OFFSET}, "(200000 entries)"),
    ("run", ["eight", "--model", "."], {}, "is a directory, not a file"),
    ("calibrate", ["--physics-dt", "1e-9"], {}, "--physics-dt 1e-09 s is below 1e-05 s"),
    ("run", ["eight", "--wheel-radius-asymmetry", "0.3"], {}, "|F| < 0.1"),
    ("run", ["eight", "--estimator", "nope"], {}, "more; `ddmr-mj estimators` lists them all)"),
    # 9: nonsense accepted
    ("run", ["eight", "--config", "c.toml"], {"c.toml": "[sensors]\ngyro_quantum = 1e300\n"},
     "gyro_quantum = 1e+300 is beyond 0.1"),
    ("tyre", ["--model", "hbe_robocar_contact", "--deflection", "1e9", "--check"], {},
     "is more than 20% of wheel_fl_tyre's radius"),
    ("run", ["waypoints", "--waypoints", "w.csv"], {"w.csv": "x,y,x\n0,0,0\n1,0,0\n1,1,0\n"},
     "the header names column x 2 times"),
    ("run", ["eight", "--seed", "1_0"], {}, "--seed must be a whole number, got '1_0'"),
    ("run", ["waypoints", "--waypoints", "w.csv"], {"w.csv": "x,y\n0,0\n1_0,0\n1,1\n"},
     "line 3: non-numeric value"),
])
def test_bad_input_is_one_short_line_naming_it_and_exit_2(tmp_path, monkeypatch, capsys,
                                                          command, args, files, says):
    """Bugs: overflow tracebacks (exit 3), messages that named no file or key or ran to
    10 MB, and nonsense accepted (exit 0). Each is now one line of at most 400 characters
    that says what is wrong, exit 2."""
    import importlib

    monkeypatch.chdir(tmp_path)
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    main = importlib.import_module(f"ddmr_mj.{command}").main
    assert main([*args, *(["--no-rrd"] if command == "run" else [])]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and len(lines[0]) <= 400 and says in lines[0], err[:500]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(files)


def test_a_closed_waypoint_file_is_a_loop_that_can_be_lapped(tmp_path, capsys):
    """Bug: a file whose last point is its first (the README's closed loop) was refused
    with --laps 3 unless --closed was passed too."""
    from ddmr_mj import run

    path = tmp_path / "loop.csv"
    path.write_text("x,y\n0,0\n0.5,0\n0.5,0.5\n0,0.5\n0,0\n")
    assert run.main(["waypoints", "--waypoints", str(path), "--laps", "3", "--duration",
                     "0.2", "--no-rrd", "--quiet"]) == 0


def test_a_too_small_address_space_is_one_line_before_any_library_loads(tmp_path):
    """Bug: under ulimit -v of 500 MB the command line segfaulted, at 700-900 MB it gave
    an ImportError traceback. Each command form now checks the limit first."""
    import resource

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (500 * 2**20, resource.RLIM_INFINITY))

    for cmd in ([sys.executable, "-m", "ddmr_mj.run", "eight"],
                [sys.executable, "-m", "ddmr_mj.study.montecarlo", "eight", "--runs", "1"],
                [sys.executable, "-c", "import sys; from ddmr_mj import cli; "
                                       "sys.exit(cli.main(['run', 'eight']))"]):
        p = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=60,
                           preexec_fn=limit)
        assert p.returncode == 2, p.stderr[-500:]
        assert p.stderr.startswith("error: the address-space limit (ulimit -v) is 0.49 GiB")
        assert len(p.stderr.strip().splitlines()) == 1


def test_a_viewer_url_without_a_port_takes_its_schemes_default():
    """``--connect rerun+http://HOST/proxy``: Rerun's gRPC port 9876; ``rerun+https``:
    443; a given port is kept; anything else is one line, exit 2."""
    from ddmr_mj.core.exits import UsageError
    from ddmr_mj.outputs.viewer import check_viewer_url

    assert check_viewer_url("rerun+http://127.0.0.1/proxy") == ("127.0.0.1", 9876)
    assert check_viewer_url("rerun+https://viewer.example/proxy") == ("viewer.example", 443)
    assert check_viewer_url("rerun+http://localhost:9000/proxy") == ("localhost", 9000)
    for bad in ("http://127.0.0.1:9876/proxy", "rerun+http://127.0.0.1:99999/proxy"):
        with pytest.raises(UsageError):
            check_viewer_url(bad)
