"""A hostile tester's sweep of the command lines: bad inputs, special files, faults.

    python tools/hostile_sweep.py [--only NAME ...] [--out sweep.md]

Each case runs one command in a fresh temporary directory holding the files it names,
and is judged:

* **good**: the exit status is the one expected, stderr holds no traceback and at most
  one ``error:`` line (of at most 400 characters), the user's files are byte for byte as
  they were, special files are still special, and no temporary, staging, ``.old`` or lock
  file is left behind;
* **partial**: the expected status, but more than one line, or a line over 400
  characters;
* **bad**: a traceback, exit 3, another exit status than expected, a user's file changed
  or gone, or a leftover.

The cases are those of issue 34's defects (each named by its number) and more of the same
classes. docs/reliability.md has the last sweep's table.
"""

from __future__ import annotations

import argparse
import os
import resource
import stat
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

PY = sys.executable
BIG = "1" + "0" * 310
NAN_PLUGIN = textwrap.dedent("""
    import numpy as np
    from ddmr_mj.estimation import ESTIMATORS, OdometryEstimator
    class NanLater(OdometryEstimator):
        k = 0
        def step(self, *a):
            pose, p = super().step(*a)
            self.k += 1
            if self.k >= 50:
                pose = pose.copy(); pose[1::2] = np.nan
                if len(pose) == 1: pose[:] = np.nan
            return pose, p
    class Raises(OdometryEstimator):
        def step(self, *a):
            raise RuntimeError("boom")
    class Shape(OdometryEstimator):
        def step(self, *a):
            pose, p = super().step(*a)
            return pose[:, :2], p
    ESTIMATORS.register("nan", NanLater, batched=NanLater)
    ESTIMATORS.register("nan-single", NanLater)
    ESTIMATORS.register("raises", Raises)
    ESTIMATORS.register("shape", Shape)
""")
SQUARE = "x,y\n0,0\n1,0\n1,1\n0,1\n0,0\n"
STUDY_SUMMARY = '{"kind": "ddmr_mj.montecarlo", "estimators": {}}'


def run(*args):
    return [PY, "-m", "ddmr_mj.run", *map(str, args)]


def mc(*args):
    return [PY, "-m", "ddmr_mj.study.montecarlo", *map(str, args)]


def cal(*args):
    return [PY, "-m", "ddmr_mj.study.calibrate", *map(str, args)]


def tyre(*args):
    return [PY, "-m", "ddmr_mj.model.tyre", *map(str, args)]


SHORT = ["--duration", "0.4", "--no-rrd", "--quiet"]
MC = ["--runs", "2", "--duration", "0.4", "--quiet", "--estimators", "odometry"]
NAN_MC = ["--runs", "4", "--duration", "2", "--quiet", "--estimators"]  # NaN from t = 1 s

#: name -> (command, files, expected exit statuses, limit on the address space or None).
#: A file's content "FIFO", "DIR" or "->target" makes a FIFO, a directory or a link.
CASES = {
    # 1: a NaN estimate is a divergence
    "1 nan estimate, batched study": (mc("eight", *NAN_MC, "nan", "--plugin", "p.py",
                                          "--out", "mc"), {"p.py": NAN_PLUGIN}, {1}, None),
    "1 nan estimate, one at a time": (mc("eight", *NAN_MC, "nan-single", "--plugin", "p.py",
                                         "--out", "mc"), {"p.py": NAN_PLUGIN}, {1}, None),
    "1 nan estimate, run": (run("eight", "--estimator", "nan", "--plugin", "p.py",
                                "--duration", "2", "--no-rrd", "--quiet"),
                            {"p.py": NAN_PLUGIN}, {1}, None),
    # 2: --out never deletes a user's files
    "2 summary beside thesis.tex": (mc("eight", *MC, "--out", "d"),
                                    {"d/summary.json": STUDY_SUMMARY, "d/thesis.tex": "x"},
                                    {2}, None),
    "2 a user's file in a study dir": (mc("eight", *MC, "--out", "d"),
                                       {"d/summary.json": STUDY_SUMMARY, "d/NOTES.md": "x"},
                                       {2}, None),
    "2 a user's dir in a study dir": (mc("eight", *MC, "--out", "d"),
                                      {"d/summary.json": STUDY_SUMMARY, "d/analysis": "DIR"},
                                      {2}, None),
    "2 --out is a file": (mc("eight", *MC, "--out", "f"), {"f": "mine"}, {2}, None),
    "2 --out is a link": (mc("eight", *MC, "--out", "l"), {"d": "DIR", "l": "->d"}, {2},
                          None),
    # 3: special files as outputs
    "3 summary to a link to /dev/null": (run("eight", *SHORT, "--summary-json", "n"),
                                         {"n": "->/dev/null"}, {0}, None),
    "3 summary to a link to /dev/full": (run("eight", *SHORT, "--summary-json", "n"),
                                         {"n": "->/dev/full"}, {2}, None),
    "3 summary to a FIFO without reader": (run("eight", *SHORT, "--summary-json", "p"),
                                           {"p": "FIFO"}, {2}, None),
    "3 summary to a link to a file": (run("eight", *SHORT, "--summary-json", "l"),
                                      {"t.json": "{}", "l": "->t.json"}, {0}, None),
    "3 rrd to a link to /dev/null": (run("eight", "--duration", "0.4", "--quiet", "--rrd",
                                         "n.rrd"), {"n.rrd": "->/dev/null"}, {0}, None),
    "3 summary to a directory": (run("eight", *SHORT, "--summary-json", "d"), {"d": "DIR"},
                                 {2}, None),
    # 4: resume (the corrupt chunk; a changed plugin is in tests/test_faults.py)
    "4 resume without chunks": (mc("eight", *MC, "--out", "mc", "--resume", "--engine",
                                   "local"), {}, {0}, None),
    "4 chunks of another study": (mc("eight", *MC, "--out", "mc", "--chunk", "1"),
                                  {"mc.chunks/manifest.json": "{}"}, {2}, None),
    # 5: unbounded reads
    "5 waypoints from /dev/zero": (run("waypoints", "--waypoints", "z", *SHORT),
                                   {"z": "->/dev/zero"}, {2}, None),
    "5 config from /dev/zero": (run("eight", "--config", "z", *SHORT), {"z": "->/dev/zero"},
                                {2}, None),
    "5 waypoints from a FIFO": (run("waypoints", "--waypoints", "p", *SHORT), {"p": "FIFO"},
                                {2}, None),
    "5 config from a FIFO": (run("eight", "--config", "p", *SHORT), {"p": "FIFO"}, {2}, None),
    "5 model from a FIFO": (run("eight", "--model", "p", *SHORT), {"p": "FIFO"}, {2}, None),
    "5 sparse 2 GB model": (run("eight", "--model", "big.xml", *SHORT), {"big.xml": "SPARSE"},
                            {2}, None),
    "5 sparse 2 GB waypoints": (run("waypoints", "--waypoints", "big.csv", *SHORT),
                                {"big.csv": "SPARSE"}, {2}, None),
    "5 binary waypoints": (run("waypoints", "--waypoints", "b.csv", *SHORT),
                           {"b.csv": "x,y\n\0\0\0\n"}, {2}, None),
    "5 empty config": (run("eight", "--config", "e.toml", *SHORT), {"e.toml": ""}, {0},
                       None),
    # 6: overflow and recursion
    "6 --duration 1e308": (run("eight", "--duration", "1e308", "--no-rrd"), {}, {2}, None),
    "6 --duration inf": (run("eight", "--duration", "inf", "--no-rrd"), {}, {2}, None),
    "6 --laps 10**310 (run)": (run("eight", "--laps", BIG, "--no-rrd"), {}, {2}, None),
    "6 --laps 10**310 (montecarlo)": (mc("eight", "--runs", "1", "--laps", BIG), {}, {2},
                                      None),
    "6 --runs 10**310": (mc("eight", "--runs", BIG), {}, {2}, None),
    "6 --speed 1e-300 --laps 1e9": (run("waypoints", "--waypoints", "w.csv", "--speed",
                                        "1e-300", "--laps", "1000000", "--no-rrd"),
                                    {"w.csv": SQUARE}, {2}, None),
    "6 --out .": (mc("eight", *MC, "--out", "."), {}, {2}, None),
    "6 --out ..": (mc("eight", *MC, "--out", ".."), {}, {2}, None),
    "6 TOML of 1e5 nested arrays": (run("eight", "--config", "d.toml", *SHORT),
                                    {"d.toml": "[run]\nseed = " + "[" * 100000 + "]" * 100000},
                                    {2}, None),
    "6 --seed 10**310": (run("eight", "--seed", BIG, *SHORT), {}, {2}, None),
    # 7: a plugin's errors are the user's
    "7 plugin raises in step": (run("eight", "--estimator", "raises", "--plugin", "p.py",
                                    *SHORT), {"p.py": NAN_PLUGIN}, {2}, None),
    "7 plugin returns a wrong shape": (run("eight", "--estimator", "shape", "--plugin",
                                           "p.py", *SHORT), {"p.py": NAN_PLUGIN}, {2}, None),
    "7 plugin exits at import": (run("eight", "--plugin", "x.py", *SHORT),
                                 {"x.py": "import sys\nsys.exit(0)\n"}, {2}, None),
    "7 plugin fails at import": (run("eight", "--plugin", "x.py", *SHORT),
                                 {"x.py": "raise ValueError('no')\n"}, {2}, None),
    "7 plugin missing": (run("eight", "--plugin", "nope.py", *SHORT), {}, {2}, None),
    # 8: messages that name the problem
    "8 high_level_period = nan": (run("eight", "--config", "c.toml", *SHORT),
                                  {"c.toml": "[run]\nhigh_level_period = nan\n"}, {2}, None),
    "8 low_level_period = 0": (run("eight", "--config", "c.toml", *SHORT),
                               {"c.toml": "[run]\nlow_level_period = 0\n"}, {2}, None),
    "8 low_level_period = -0.02": (run("eight", "--config", "c.toml", *SHORT),
                                   {"c.toml": "[run]\nlow_level_period = -0.02\n"}, {2},
                                   None),
    "8 2e6-entry initial_offset": (run("eight", "--config", "c.toml", *SHORT),
                                   {"c.toml": "[run]\ninitial_offset = ["
                                    + ",".join(["0.0"] * 2000000) + "]\n"}, {2}, None),
    "8 --model /dev/zero": (run("eight", "--model", "/dev/zero", *SHORT), {}, {2}, None),
    "8 --model DIR": (run("eight", "--model", "d", *SHORT), {"d": "DIR"}, {2}, None),
    "8 calibrate --physics-dt 1e-9": (cal("--physics-dt", "1e-9"), {}, {2}, None),
    "8 --wheel-radius-asymmetry 0.3": (run("eight", "--wheel-radius-asymmetry", "0.3",
                                           *SHORT), {}, {2}, None),
    "8 an unknown --estimator": (run("eight", "--estimator", "nope", *SHORT), {}, {2}, None),
    "8 an unknown TOML key": (run("eight", "--config", "c.toml", *SHORT),
                              {"c.toml": "[run]\nsede = 1\n"}, {2}, None),
    "8 a TOML syntax error": (run("eight", "--config", "c.toml", *SHORT),
                              {"c.toml": "[run\n"}, {2}, None),
    "8 a missing config": (run("eight", "--config", "none.toml", *SHORT), {}, {2}, None),
    # 9: nonsense accepted
    "9 gyro_quantum = 1e300": (run("eight", "--config", "c.toml", *SHORT),
                               {"c.toml": "[sensors]\ngyro_quantum = 1e300\n"}, {2}, None),
    "9 tyre --deflection 1e9": (tyre("--model", "hbe_robocar_contact", "--deflection", "1e9",
                                     "--check"), {}, {2}, None),
    "9 waypoint header x,y,x": (run("waypoints", "--waypoints", "w.csv", *SHORT),
                                {"w.csv": "x,y,x\n0,0,0\n1,0,0\n1,1,0\n"}, {2}, None),
    "9 --seed 1_0": (run("eight", "--seed", "1_0", *SHORT), {}, {2}, None),
    "9 a waypoint 1_0": (run("waypoints", "--waypoints", "w.csv", *SHORT),
                         {"w.csv": "x,y\n0,0\n1_0,0\n1,1\n"}, {2}, None),
    "9 a closed file with --laps 3": (run("waypoints", "--waypoints", "w.csv", "--laps", "3",
                                          *SHORT), {"w.csv": SQUARE}, {0}, None),
    "9 NaN waypoint": (run("waypoints", "--waypoints", "w.csv", *SHORT),
                       {"w.csv": "x,y\n0,0\nnan,0\n1,1\n"}, {2}, None),
    "9 --duration not a whole period": (run("eight", "--duration", "0.013", "--no-rrd"), {},
                                        {2}, None),
    "9 --runs 0": (mc("eight", "--runs", "0"), {}, {2}, None),
    "9 --physics-dt 0.003": (run("eight", "--physics-dt", "0.003", *SHORT), {}, {2}, None),
    # 10: concurrency and leftovers: a dead writer's staging is cleaned
    "10 a dead writer's staging": (mc("eight", *MC, "--out", "mc"),
                                   {".mc.abcd1234.staging/x": "x"}, {0}, None),
    # 11: low memory
    "11 ulimit -v 500 MB, run": (run("eight", *SHORT), {}, {2}, 500 * 2**20),
    "11 ulimit -v 800 MB, montecarlo": (mc("eight", *MC, "--out", "mc"), {}, {2},
                                        800 * 2**20),
    "11 ulimit -v 1.1 GB, calibrate": (cal("--check"), {}, {2}, 1100 * 2**20),
}

#: Files a command leaves that are its own outputs, not leftovers.
OUTPUTS = {"mc", "recordings", "out"}
#: Files that a good case may leave: the study it was asked for.
LEFTOVER_MARKS = (".tmp", ".staging", ".old", ".lock", ".probe", ".partial", ".chunks")


def _make(root: Path, files: dict[str, str]) -> None:
    for name, content in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if content == "FIFO":
            os.mkfifo(path)
        elif content == "DIR":
            path.mkdir()
        elif content == "SPARSE":
            with open(path, "wb") as fh:
                fh.truncate(2 * 2**30)
        elif content.startswith("->"):
            path.symlink_to(content[2:])
        else:
            path.write_text(content, encoding="utf-8")


def _state(root: Path) -> dict[str, object]:
    out = {}
    for p in sorted(root.rglob("*")):
        st = os.lstat(p)
        if stat.S_ISLNK(st.st_mode):
            out[str(p.relative_to(root))] = "link:" + os.readlink(p)
        elif stat.S_ISREG(st.st_mode):
            out[str(p.relative_to(root))] = (st.st_size if st.st_size > 2**24
                                             else p.read_bytes())
        else:
            out[str(p.relative_to(root))] = stat.S_IFMT(st.st_mode)
    return out


def judge(name: str, case) -> tuple[str, str]:
    cmd, files, expected, limit = case
    with tempfile.TemporaryDirectory() as d:
        root = Path(d)
        _make(root, files)
        before = _state(root)

        def pre():
            if limit is not None:
                resource.setrlimit(resource.RLIMIT_AS, (limit, resource.RLIM_INFINITY))

        try:
            p = subprocess.run(cmd, cwd=root, capture_output=True, text=True, timeout=300,
                               preexec_fn=pre, stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired:
            return "bad", "hung for 300 s"
        after = _state(root)
        err = p.stderr.strip()
        lines = [ln for ln in err.splitlines() if ln.strip()]
        if "Traceback" in err or p.returncode == 3 or p.returncode < 0:
            return "bad", f"exit {p.returncode}: {lines[-1][:120] if lines else ''}"
        if p.returncode not in expected:
            return "bad", f"exit {p.returncode}, expected {sorted(expected)}: " + \
                (lines[-1][:120] if lines else "")
        changed = [k for k, v in before.items() if after.get(k) != v and not
                   (k.startswith(".mc.") and "staging" in k)]
        if name.startswith("3 summary to a link to a file"):
            changed = [k for k in changed if k != "t.json"]  # the link's file is the output
        if changed:
            return "bad", f"changed or removed: {changed[0]}"
        left = [k for k in after if k not in before and k.split("/")[0] not in OUTPUTS
                and any(m in k for m in LEFTOVER_MARKS)]
        if left:
            return "bad", f"left {left[0]}"
        errors = [ln for ln in lines if ln.startswith("error:")]
        if len(errors) > 1 or (errors and len(errors[0]) > 400) or \
                (p.returncode != 0 and len(lines) > 1):
            return "partial", f"exit {p.returncode}, {len(lines)} lines"
        return "good", f"exit {p.returncode}: {(errors or lines or [''])[-1][:150]}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="+", default=None, help="cases whose name starts so")
    ap.add_argument("--out", type=Path, default=None, help="write the table here too")
    args = ap.parse_args(argv)
    rows, counts = [], {"good": 0, "partial": 0, "bad": 0}
    for name, case in CASES.items():
        if args.only and not any(name.startswith(o) for o in args.only):
            continue
        verdict, what = judge(name, case)
        counts[verdict] += 1
        row = f"| {name} | {verdict} | {what.replace('|', '/')} |"
        rows.append(row)
        print(row, flush=True)
    total = ", ".join(f"{v} {k}" for k, v in counts.items())
    print(f"\n{sum(counts.values())} cases: {total}")
    if args.out:
        args.out.write_text("| case | verdict | what it did |\n| --- | --- | --- |\n"
                            + "\n".join(rows) + f"\n\n{sum(counts.values())} cases: "
                            f"{total}\n", encoding="utf-8")
    return 0 if counts["bad"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
