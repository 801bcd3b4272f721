"""Hand-written bugs against the suite: apply each, run the tests, restore, tell the verdict.

    python tools/hand_mutation.py tools/hand_bugs.toml [--only ID ...] [--full] [--out F]

Each bug of the TOML file (``[[bug]]`` tables) names the ``file`` it edits, the exact text
``old`` that it replaces by ``new`` (``old`` must occur exactly once), its ``kind`` and
what it does (``what``), and optionally ``tests``, the pytest node ids or files run first.
For each bug the tool applies the edit to the working tree, runs ``pytest -x`` on the bug's
tests in a fresh process, and restores the file whatever happens. A bug that fails a test
is **killed** (the first failing test is named); one that passes its tests is run again
against the whole suite (``--full``, or always when ``tests`` is empty) and is a
**survivor** only if the whole suite passes (a run that times out gives no verdict:
**timeout**, to be run again). A bug whose ``old`` text is missing is
reported as **stale** (the code moved on; rewrite the bug), one whose edited Python
file does not compile as **invalid** (it would fail every test: rewrite it). The verdicts
go to stdout as a Markdown table and, with ``--out``, to a JSON file.

Run it on a clean work tree: it refuses one with uncommitted changes to the files it edits.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _pytest(args: list[str], timeout: float) -> tuple[bool | None, str]:
    """(passed, first failing test or the tail of the output); passed is None when the
    run timed out (no verdict: a slow machine is no kill)."""
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *args]
    try:
        # This tree's package first, even where another checkout is installed editable.
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout,
                           env=env)
    except subprocess.TimeoutExpired:
        return None, f"timeout after {timeout:.0f} s"
    if p.returncode == 0:
        return True, ""
    failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", p.stdout, flags=re.M)
    tail = (p.stdout.strip() or p.stderr.strip() or f"exit {p.returncode}").splitlines()[-1]
    return False, failed[0] if failed else tail


def run_bug(bug: dict, full: bool, timeout: float) -> dict:
    path = ROOT / bug["file"]
    text = path.read_text(encoding="utf-8")
    verdict = {"id": bug["id"], "file": bug["file"], "kind": bug["kind"], "what": bug["what"]}
    if text.count(bug["old"]) != 1:
        return {**verdict, "verdict": "stale", "by": f"old text found {text.count(bug['old'])}"
                                                     " times"}
    mutated = text.replace(bug["old"], bug["new"])
    if path.suffix == ".py":
        try:  # a bug that does not compile fails every test: a void kill, not a verdict
            compile(mutated, str(path), "exec")
        except SyntaxError as exc:
            return {**verdict, "verdict": "invalid", "by": f"does not compile: {exc}"}
    tests = list(bug.get("tests", []))
    try:
        path.write_text(mutated, encoding="utf-8")
        if tests:
            passed, by = _pytest(tests, timeout)
            if passed is None:
                return {**verdict, "verdict": "timeout", "by": by}
            if not passed:
                return {**verdict, "verdict": "killed", "by": by}
        if tests and not full:
            return {**verdict, "verdict": "survived its tests", "by": " ".join(tests)}
        passed, by = _pytest(["-n", "2"], timeout * 4)
        if passed is None:
            return {**verdict, "verdict": "timeout", "by": by}
        return {**verdict, "verdict": "survived" if passed else "killed", "by": by}
    finally:
        path.write_text(text, encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("bugs", type=Path, help="the TOML file of [[bug]] tables")
    ap.add_argument("--only", nargs="+", default=None, metavar="ID", help="these bugs only")
    ap.add_argument("--full", action="store_true",
                    help="a bug that passes its own tests is run against the whole suite")
    ap.add_argument("--timeout", type=float, default=600.0, help="s per pytest run")
    ap.add_argument("--out", type=Path, default=None, help="write the verdicts as JSON")
    args = ap.parse_args(argv)
    bugs = tomllib.loads(args.bugs.read_text(encoding="utf-8"))["bug"]
    if args.only:
        bugs = [b for b in bugs if b["id"] in set(args.only)]
    files = sorted({b["file"] for b in bugs})
    dirty = subprocess.run(["git", "status", "--porcelain", "--", *files], cwd=ROOT,
                           capture_output=True, text=True).stdout.strip()
    if dirty:
        print(f"error: uncommitted changes in {dirty.split()[-1]}; commit or stash first",
              file=sys.stderr)
        return 2
    verdicts = []
    print("| id | file | kind | verdict | by |\n| --- | --- | --- | --- | --- |", flush=True)
    for bug in bugs:
        v = run_bug(bug, args.full, args.timeout)
        verdicts.append(v)
        print(f"| {v['id']} | {v['file']} | {v['kind']} | {v['verdict']} | `{v['by']}` |",
              flush=True)
    killed = sum(v["verdict"] == "killed" for v in verdicts)
    print(f"\n{killed} of {len(verdicts)} killed")
    if args.out:
        args.out.write_text(json.dumps(verdicts, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
