"""Phase 2 of the mutation run (docs/testing.md): each survivor of ``mutmut run``, in a
fresh process, against the tests the fast selection leaves out.

    python tools/mutation_phase2.py MUTMUT_DIR NAMES OUT.tsv [--tests FILE] [--stats JSON]

``MUTMUT_DIR`` is the directory ``mutmut run`` ran in (its ``mutants/`` holds the
verdicts); ``NAMES`` a file of mutant names, one a line (``mutmut results``' output, whose
lines are ``NAME: status``, will do); ``OUT.tsv`` gets, per mutant,
``NAME<TAB>VERDICT<TAB>the first failing test``, the verdict one of killed, survived,
not-applied, no-tests; a rerun skips the names it already holds. Each mutant is taken as
``mutmut show`` prints it and applied to a clean copy of HEAD (``git archive``, made in a
temporary directory; commit the new tests first), as a replacement of the shown lines
(class methods are shown dedented, so their lines are tried indented once more). Then
``pytest -x`` runs, with the copy first on ``PYTHONPATH``:

- the tests named in ``--tests`` (one node id a line: tests written after the run started);
- the tests marked ``slow`` that cover the mutant's function, per ``--stats`` (a
  ``mutants/mutmut-stats.json`` from a run whose selection included them), fastest first;
- for the loop (``ddmr_mj.sim.simulation``), the divergence and reliability tests.

The copy is restored after every mutant, also on Ctrl-C. A maintenance tool, not part of CI.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

LOOP_TESTS = [
    "tests/test_divergence.py::test_loop_stops_at_the_first_non_finite_state",
    "tests/test_divergence.py::test_cli_reports_divergence_and_writes_the_recording",
    "tests/test_reliability.py::"
    "test_a_diverged_robot_is_marked_the_others_are_whole_and_the_study_exits_1",
]


def shown(mutmut_dir: Path, name: str) -> tuple[str, str, str]:
    """The mutated file's path and the shown lines before and after the mutation."""
    out = subprocess.run([sys.executable, "-m", "mutmut", "show", name], cwd=mutmut_dir,
                         capture_output=True, text=True, check=True).stdout.splitlines()
    path = next(line[4:].strip() for line in out if line.startswith("--- "))
    body = [line for line in out
            if line[:1] in "-+ " and not line.startswith(("---", "+++"))]
    old = "\n".join(line[1:] for line in body if line[:1] in "- ")
    new = "\n".join(line[1:] for line in body if line[:1] in "+ ")
    return path, old, new


def indent(text: str) -> str:
    return "\n".join(("    " + line) if line.strip() else line for line in text.split("\n"))


def slow_tests(stats: dict | None, function: str, slow: set[str]) -> list[str]:
    if stats is None:
        return []
    covering = stats["tests_by_mangled_function_name"].get(function, [])
    durations = stats["duration_by_test"]
    return sorted({t for t in covering if t in slow}, key=lambda t: durations.get(t, 0.0))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("mutmut_dir", type=Path)
    ap.add_argument("names", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--tests", type=Path, help="extra test node ids, one a line")
    ap.add_argument("--stats", type=Path, help="mutmut-stats.json of a run with the slow tests")
    args = ap.parse_args(argv)
    # One name a line; `mutmut results`' own lines ("  NAME: survived") are taken too.
    names = [line.split("\t")[0].split(":")[0].strip()
             for line in args.names.read_text().splitlines() if line.strip()]
    done = ({line.split("\t")[0] for line in args.out.read_text().splitlines()}
            if args.out.exists() else set())
    extra = ([line.strip() for line in args.tests.read_text().splitlines() if line.strip()]
             if args.tests else [])
    stats = json.loads(args.stats.read_text()) if args.stats else None
    repo = Path(__file__).resolve().parent.parent
    slow = set(subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "--collect-only", "-m", "slow"], cwd=repo,
        capture_output=True, text=True).stdout.split())
    work = Path(tempfile.mkdtemp(prefix="mutation-phase2-"))
    try:
        archive = subprocess.run(["git", "archive", "HEAD"], cwd=repo, capture_output=True,
                                 check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(work)], input=archive, check=True)
        env = dict(os.environ, PYTHONPATH=str(work))
        with args.out.open("a") as out:
            for name in names:
                if name in done:
                    continue
                path, old, new = shown(args.mutmut_dir, name)
                target = work / path
                text = target.read_text()
                if text.count(old) != 1:
                    old, new = indent(old), indent(new)
                if text.count(old) != 1:
                    out.write(f"{name}\tnot-applied\t{text.count(old)} matches\n")
                    out.flush()
                    continue
                function = name.rsplit("__mutmut_", 1)[0]
                tests = extra + slow_tests(stats, function, slow)
                if ".simulation." in name:
                    tests += LOOP_TESTS
                if not tests:  # pytest would run the whole suite
                    out.write(f"{name}\tno-tests\t\n")
                    out.flush()
                    continue
                target.write_text(text.replace(old, new, 1))
                try:
                    run = subprocess.run(
                        [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
                         *dict.fromkeys(tests)], cwd=work, capture_output=True, text=True,
                        env=env)
                    failed = [line for line in run.stdout.splitlines()
                              if line.startswith(("FAILED", "ERROR"))]
                    verdict = "killed" if run.returncode else "survived"
                    out.write(f"{name}\t{verdict}\t{failed[0][:200] if failed else ''}\n")
                    out.flush()
                finally:
                    target.write_text(text)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
