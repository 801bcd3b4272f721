"""The study runner every experiments/ script uses: one set of options, one output set."""

import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from ddmr_mj.core import exits
from ddmr_mj.core.options import UsageError
from ddmr_mj.study.script import StudyScript, markdown_table

REPO = Path(__file__).resolve().parent.parent


def test_the_shared_options_and_their_defaults():
    s = StudyScript("demo", "A demo study.\n\nMore.", runs=8, resume="the points",
                    engine="", replot=True)
    args = s.parser().parse_args([])
    assert args.out == Path("experiments/figures/demo") and args.runs == 8
    assert (args.threads, args.engine, args.workers, args.scheduler, args.chunk) == \
        (2, None, 2, None, 16)
    assert not (args.resume or args.quiet or args.replot)
    assert not s.chunked(args) and s.make_engine(args) is None
    assert s.chunked(s.parser().parse_args(["--resume"]))
    assert s.chunked(s.parser().parse_args(["--engine", "local"]))
    with pytest.raises(UsageError, match="--runs must be >= 2"):
        s.parser().parse_args(["--runs", "1"])  # a median of one robot is not a study
    with pytest.raises(UsageError, match="--scheduler is for --engine dask"):
        s.check(s.parser().parse_args(["--scheduler", "tcp://127.0.0.1:1"]))
    bare = StudyScript("bare", "Bare.", threads=False, out="elsewhere").parser()
    args = bare.parse_args([])
    assert args.out == Path("elsewhere") and not hasattr(args, "runs") \
        and not hasattr(args, "threads") and not hasattr(args, "resume")


def test_publish_writes_the_output_set_and_replot_reads_it_back(tmp_path, capsys):
    s = StudyScript("demo", "A demo study.", replot=True)
    args = s.parser().parse_args(["--out", str(tmp_path / "out")])
    table = markdown_table(["a", "b"], [["1", "2.50"], ["x", "y"]])
    assert table == "| a | b |\n| --- | --- |\n| 1 | 2.50 |\n| x | y |\n"
    drawn = []
    s.publish(args, {"rows": [1, 2]}, table, lambda png: (drawn.append(png),
                                                           png.write_bytes(b"png")))
    out = tmp_path / "out"
    assert sorted(p.name for p in out.iterdir()) == ["demo.json", "demo.md", "demo.png"]
    assert json.loads((out / "demo.json").read_text()) == {"rows": [1, 2]}
    assert (out / "demo.md").read_text() == table and capsys.readouterr().out == table
    assert drawn == [out / "demo.png"]
    assert s.saved(args) is None  # no --replot: run the study
    again = s.parser().parse_args(["--out", str(out), "--replot"])
    assert s.saved(again) == {"rows": [1, 2]}
    (out / "demo.md").unlink()
    s.republish(again, table)
    assert (out / "demo.md").read_text() == table


def _study_scripts():
    for path in sorted((REPO / "experiments").glob("*.py")):
        if re.search(r"^STUDY = StudyScript\(", path.read_text(), re.M):
            yield path.stem


#: Scripts that take an output directory of their own making: the README's picture (a
#: PNG path), and two studies over physics steps whose outputs are per step.
OWN_OUTPUT = {"viewer_screenshot", "step_nees", "convergence"}


def test_every_study_with_an_output_directory_takes_it_from_the_runner():
    """A study script that writes into --out declares itself a StudyScript (its options
    the shared ones); the exceptions are named, each with its reason above."""
    own = {p.stem for p in (REPO / "experiments").glob("*.py")
           if 'add_argument("--out"' in p.read_text()}
    assert own == OWN_OUTPUT, own ^ OWN_OUTPUT
    assert len(list(_study_scripts())) >= 8


@pytest.mark.parametrize("name", list(_study_scripts()))
def test_each_studys_help_has_the_shared_options(name, capsys):
    spec = importlib.util.spec_from_file_location(name, REPO / "experiments" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    with pytest.raises(SystemExit) as exc:
        module.STUDY.parser().parse_args(["--help"])
    assert exc.value.code == exits.OK
    text = " ".join(capsys.readouterr().out.split())
    default = module.STUDY.out or f"experiments/figures/{module.STUDY.name}"
    assert f"--out OUT the output directory (default {default})" in text
    assert "--quiet no progress bars" in text


@pytest.mark.parametrize("name", ["umbmark", "umbmark_weave"])
@pytest.mark.parametrize("bad", ["nope", "ekf, nope", "ekf,ekf", ","])
def test_a_bad_estimators_list_is_one_line_and_exit_2(name, bad, tmp_path):
    """Every study that takes --estimators reads it with the Monte Carlo's own check: an
    unknown, repeated or missing name is one line and exit 2 before any work (it was a
    traceback and exit 3 from inside the first run), and nothing is written."""
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, str(REPO / "experiments" / f"{name}.py"),
                           "--estimators", bad, "--runs", "1", "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == exits.USAGE, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
    assert "--estimators" in proc.stderr
    assert not out.exists()
