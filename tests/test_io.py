"""The command lines' helpers, in process: argument types, output checks, atomic writes."""

import argparse
import math
import os
import stat
import sys

import numpy as np
import pytest

from ddmr_mj.core import files
from ddmr_mj.core import options as io
from ddmr_mj.core.exits import UsageError
from ddmr_mj.sim import options as run_options


@pytest.mark.parametrize("text, value", [("0.5", 0.5), ("1e-3", 1e-3), ("7", 7.0)])
def test_positive_float_accepts_finite_positive_numbers(text, value):
    got = io.positive_float("--x")(text)
    assert got == value and type(got) is float


@pytest.mark.parametrize("text, words", [("abc", "--x must be a number, got 'abc'"),
                                         ("0", "--x must be positive, got '0'"),
                                         ("-1", "--x must be positive, got '-1'"),
                                         ("inf", "--x must be positive, got 'inf'"),
                                         ("nan", "--x must be positive, got 'nan'")])
def test_positive_float_names_the_option_in_its_error(text, words):
    with pytest.raises(argparse.ArgumentTypeError) as info:
        io.positive_float("--x")(text)
    assert str(info.value) == words


def test_int_at_least_accepts_the_minimum_and_names_the_option():
    parse = io.int_at_least("--runs", 1)
    assert parse("1") == 1 and parse("12") == 12 and type(parse("3")) is int
    with pytest.raises(argparse.ArgumentTypeError) as info:
        parse("0")
    assert str(info.value) == "--runs must be >= 1, got '0'"
    with pytest.raises(argparse.ArgumentTypeError) as info:
        parse("1.5")
    assert str(info.value) == "--runs must be a whole number, got '1.5'"
    assert io.int_at_least("--seed", 0)("0") == 0


def test_the_parser_raises_one_line_and_ends_its_help_with_the_exit_codes():
    p = io.OneLineParser(prog="x", epilog="example: x 1")
    p.add_argument("n", type=int)
    with pytest.raises(UsageError, match="invalid int value"):
        p.parse_args(["one"])
    text = p.format_help()
    assert "example: x 1\n" in text and text.rstrip().endswith(io.EXIT_HELP.rstrip())
    assert io.OneLineParser(prog="y").epilog == io.EXIT_HELP
    # The raw formatter keeps a description's own line breaks.
    assert "a\n  x" in io.OneLineParser(prog="y", description="a\n  x").format_help()


def test_prog_name_follows_the_console_script(monkeypatch):
    monkeypatch.setattr(sys, "argv", ["/usr/bin/ddmr-mj", "run"])
    assert io.prog_name("run", "python -m ddmr_mj.run") == "ddmr-mj run"
    monkeypatch.setattr(sys, "argv", ["/x/ddmr_mj/run.py"])
    assert io.prog_name("run", "python -m ddmr_mj.run") == "python -m ddmr_mj.run"


def test_check_writable_leaves_nothing_and_names_each_problem(tmp_path):
    io.check_writable(tmp_path / "a.json")
    assert os.listdir(tmp_path) == []
    (tmp_path / "file").write_text("")
    with pytest.raises(UsageError) as info:
        io.check_writable(tmp_path / "file" / "a.json")
    assert str(info.value) == (f"output path {tmp_path / 'file' / 'a.json'}: "
                               f"{tmp_path / 'file'} exists and is not a directory")
    with pytest.raises(UsageError) as info:
        io.check_writable(tmp_path)
    assert str(info.value) == f"output path {tmp_path} is a directory"
    with pytest.raises(UsageError) as info:
        io.check_writable(tmp_path / "no" / "a.json")
    assert str(info.value) == (f"output path {tmp_path / 'no' / 'a.json'}: directory "
                               f"{tmp_path / 'no'} does not exist")


def test_check_writable_probes_by_writing(tmp_path, monkeypatch):
    def refuse(*_a, **_k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(files.tempfile, "mkstemp", refuse)
    with pytest.raises(UsageError) as info:
        io.check_writable(tmp_path / "a.json")
    assert str(info.value) == f"output path {tmp_path / 'a.json'} is not writable: " \
                              "Permission denied"


def test_check_out_dir_accepts_a_new_or_existing_directory_and_leaves_nothing(tmp_path):
    io.check_out_dir(tmp_path / "new")
    assert not (tmp_path / "new").exists()
    (tmp_path / "old").mkdir()
    io.check_out_dir(tmp_path / "old")
    assert os.listdir(tmp_path / "old") == []
    (tmp_path / "f").write_text("")
    with pytest.raises(UsageError) as info:
        io.check_out_dir(tmp_path / "f", "--dir")
    assert str(info.value) == f"--dir {tmp_path / 'f'} exists and is not a directory"
    with pytest.raises(UsageError) as info:
        io.check_out_dir(tmp_path / "a" / "b")
    assert str(info.value) == f"--out {tmp_path / 'a' / 'b'}: directory {tmp_path / 'a'} " \
                              "does not exist"


def test_check_distinct_compares_resolved_paths(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    io.check_distinct(**{"--a": tmp_path / "x", "--b": tmp_path / "y", "--c": None})
    with pytest.raises(UsageError) as info:
        io.check_distinct(**{"--a": tmp_path / "x", "--c": None, "--b": "./x"})
    assert str(info.value) == "--a and --b name the same file ./x"


def test_json_safe_replaces_non_finite_floats_and_numpy_scalars():
    value = {"a": [1.0, math.nan, (math.inf, -math.inf)], "b": np.float64(2.5),
             "c": np.int64(3), "d": "nan", "e": b"x", "f": None, "g": True}
    out = io.json_safe(value)
    assert out == {"a": [1.0, None, [None, None]], "b": 2.5, "c": 3, "d": "nan", "e": b"x",
                   "f": None, "g": True}
    assert type(out["b"]) is float and type(out["c"]) is int
    assert io.json_safe(np.float64("nan")) is None


def test_an_atomic_write_replaces_the_file_whole_with_plain_permissions(tmp_path):
    path = tmp_path / "out.json"
    path.write_text("old")
    io.atomic_write_text(path, "new ü")
    assert path.read_bytes() == "new ü".encode()
    assert os.listdir(tmp_path) == ["out.json"]
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask


def test_a_failed_atomic_write_removes_its_temporary_and_names_the_path(tmp_path,
                                                                       monkeypatch):
    path = tmp_path / "out.json"
    path.write_text("old")

    def full(_fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(files.os, "fsync", full)
    with pytest.raises(UsageError) as info:
        io.atomic_write_bytes(path, b"new")
    assert str(info.value) == f"cannot write {path}: No space left on device"
    assert path.read_text() == "old" and os.listdir(tmp_path) == ["out.json"]


def test_an_interrupted_atomic_write_is_re_raised_as_it_was(tmp_path, monkeypatch):
    path = tmp_path / "out.json"

    def interrupt(_fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(files.os, "fsync", interrupt)
    with pytest.raises(KeyboardInterrupt):
        io.atomic_write_bytes(path, b"new")
    assert os.listdir(tmp_path) == []


def test_temporary_files_are_hidden_beside_their_destination(tmp_path, monkeypatch):
    """Probes and atomic writes create ``.NAME.*`` files in the destination's own directory
    (hidden, and on its file system, so the rename is atomic), never elsewhere."""
    made = []
    real = files.tempfile.mkstemp

    def spy(**kw):
        made.append(kw)
        return real(**kw)

    monkeypatch.setattr(files.tempfile, "mkstemp", spy)
    io.check_writable(tmp_path / "a.json")
    io.atomic_write_text(tmp_path / "b.json", "x")
    io.check_out_dir(tmp_path)
    assert made == [{"prefix": ".a.json.", "suffix": ".probe", "dir": tmp_path},
                    {"prefix": ".b.json.", "suffix": ".tmp", "dir": tmp_path},
                    {"prefix": "..probe.", "suffix": ".probe", "dir": tmp_path}]
    assert sorted(os.listdir(tmp_path)) == ["b.json"]


def test_the_parser_takes_argparses_positional_arguments():
    assert io.OneLineParser("tool").prog == "tool"


def test_a_saved_result_that_is_missing_or_not_json_is_one_line(tmp_path):
    from ddmr_mj.core.options import UsageError, read_saved_json

    with pytest.raises(UsageError, match=r"x.json: cannot read the saved result \(No such "
                                         r"file or directory\); run once without --replot"):
        read_saved_json(tmp_path / "x.json")
    (tmp_path / "x.json").write_text("{not json")
    with pytest.raises(UsageError, match="cannot read the saved result"):
        read_saved_json(tmp_path / "x.json")
    (tmp_path / "x.json").write_text('{"rows": [1]}')
    assert read_saved_json(tmp_path / "x.json") == {"rows": [1]}


def test_the_shared_options_parse_their_values_and_document_themselves():
    # The options every command shares, in process: defaults, parsed types, errors naming
    # the option, and the metavar and help a user reads in --help.
    from pathlib import Path
    p = io.OneLineParser(prog="x")
    run_options.add_robot_options(p, ["hbe_robocar", "husky"], config_help="a TOML settings file")
    run_options.add_physics_dt_option(p)
    run_options.add_actuator_options(p)
    assert vars(p.parse_args([])) == {
        "model": None, "config": None, "plugin": [], "physics_dt": None,
        "wheel_radius_asymmetry": None, "motor_constant_scale": None, "resistance_scale": None}
    got = vars(p.parse_args([
        "--model", "husky", "--config", "a.toml", "--plugin", "m1", "--plugin", "m2",
        "--physics-dt", "0.0005", "--wheel-radius-asymmetry", "-0.01",
        "--motor-constant-scale", "1.1,0.9", "--resistance-scale", "1.05"]))
    assert got == {
        "model": "husky", "config": Path("a.toml"), "plugin": ["m1", "m2"],
        "physics_dt": 0.0005, "wheel_radius_asymmetry": -0.01,
        "motor_constant_scale": (1.1, 0.9), "resistance_scale": (1.05, 1.05)}
    for bad in (["--wheel-radius-asymmetry", "0.5"], ["--wheel-radius-asymmetry", "abc"],
                ["--motor-constant-scale", "-1"],
                ["--resistance-scale", "1,2,3"], ["--physics-dt", "0"]):
        with pytest.raises(UsageError) as err:
            p.parse_args(bad)
        assert str(err.value).split(": ", 1)[1].startswith(bad[0] + " "), str(err.value)
    # The options section as a user reads it, each option's metavar then its help, in order
    # (whitespace normalised: the wrapping follows the terminal's width).
    text = " ".join(p.format_help().split())
    assert (
        "--model PATH the robot: an MJCF following docs/robots.md, or a shipped robot "
        "(hbe_robocar, husky); default hbe_robocar --config FILE a TOML settings file "
        "--plugin MODULE import a module or .py file that registers estimators or "
        "controllers (repeatable) --physics-dt S physics step in seconds instead of the "
        "MJCF's (e.g. 0.0005); a whole fraction of 10 ms, with its own calibration file "
        "--wheel-radius-asymmetry A right wheels' radius (1 + A) times the left ones', |A| "
        "< 0.1 (0.01 for 1%) --motor-constant-scale F[,L] explicit dcmotor K factor: both "
        "sides, or right,left --resistance-scale F[,L] explicit dcmotor resistance factor: both "
        "sides, or right,left exit status:") in text
    bare = io.OneLineParser(prog="y")
    run_options.add_robot_options(bare, ["a"], plugins=False)  # no --config, no --plugin
    assert vars(bare.parse_args([])) == {"model": None}


def test_a_physics_step_must_be_a_whole_fraction_of_the_10_ms_period():
    assert io.checked_physics_dt(None) is None  # the MJCF's own step
    for ok in (0.01, 0.005, 0.0025, 0.002, 0.001, 0.0005, 0.00025, 0.01 / 3,
               0.01 / (3 + 1e-9)):  # within the relative 1e-9 of a whole fraction
        assert io.checked_physics_dt(ok) == ok
    for bad in (0.0003, 0.004, 0.003, 0.02, 0.015, 1e12, 0.01 / (3 + 1e-8)):
        with pytest.raises(UsageError) as err:
            io.checked_physics_dt(bad)
        assert str(err.value) == (f"--physics-dt {bad:g} s is not a whole fraction of the "
                                  "10 ms control period")


def test_the_commit_is_dirty_for_a_change_to_the_package_and_no_other(tmp_path, monkeypatch):
    """Survivor Y17 (sixteenth set): the provenance's commit called dirty for any change
    in the checkout. A study writes its outputs into the checkout it runs from
    (``experiments/figures``), and those are not the code: a commit is ``+dirty`` when a
    file of the package differs from it, and only then. A throwaway repository laid out as
    a checkout (``ddmr_mj/core/provenance.py`` two levels below its root)."""
    import subprocess

    from ddmr_mj.core import provenance

    root = tmp_path / "checkout"
    (root / "ddmr_mj" / "core").mkdir(parents=True)
    (root / "ddmr_mj" / "core" / "provenance.py").write_text("# the code\n")

    def git(*args):
        subprocess.run(["git", "-C", str(root), *args], check=True, capture_output=True)
    git("init", "-q")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "code")
    monkeypatch.setattr(provenance, "__file__", str(root / "ddmr_mj/core/provenance.py"))
    head = provenance.git_commit()
    assert len(head) == 40 and "+" not in head
    (root / "experiments").mkdir()
    (root / "experiments" / "study.json").write_text("{}\n")  # a study's output
    assert provenance.git_commit() == head
    (root / "ddmr_mj" / "core" / "provenance.py").write_text("# edited\n")
    assert provenance.git_commit() == head + "+dirty"
