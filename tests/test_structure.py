"""The package's shape: module sizes, stages that import only those below them, no cycle."""

import ast
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "ddmr_mj"

#: The stages, bottom first: each a subpackage (the entry points at the top), whose
#: layering import-linter checks (pyproject.toml, [tool.importlinter]).
STAGES = ["core", "sensing", "model", "estimation | control", "sim", "outputs", "study",
          "entry points"]
ENTRY_POINTS = {"api", "run", "cli", "montecarlo", "calibrate", "reproduce", "tyre"}


def _modules() -> dict[str, set[str]]:
    """Every module of the package -> the package modules it imports (anywhere in it)."""
    files = {".".join(f.relative_to(PACKAGE).with_suffix("").parts).replace(".__init__", ""): f
             for f in sorted(PACKAGE.rglob("*.py"))}
    files.pop("__init__", None)
    out = {}
    for name, f in files.items():
        deps = set()
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and \
                    node.module.startswith("ddmr_mj"):
                base = node.module.removeprefix("ddmr_mj").removeprefix(".")
                for a in node.names:
                    sub = f"{base}.{a.name}" if base else a.name
                    if sub in files:
                        deps.add(sub)  # a module of a package: from ddmr_mj.core import exits
                    elif base:
                        deps.add(base)
            elif isinstance(node, ast.Import):
                deps |= {a.name.removeprefix("ddmr_mj.") for a in node.names
                         if a.name.startswith("ddmr_mj.")}
        out[name] = deps - {name}
    return out


def test_no_module_is_over_400_lines():
    sizes = {f.name: len(f.read_text().splitlines()) for f in PACKAGE.rglob("*.py")}
    assert max(sizes.values()) <= 400, {k: v for k, v in sizes.items() if v > 400}


def test_the_stages_are_layered_as_the_contracts_say():
    """``lint-imports`` (import-linter) keeps the stages' contract: each stage imports only
    those below it. Every module is in a stage's subpackage or is an entry point."""
    import subprocess
    import sys

    p = subprocess.run([str(Path(sys.executable).with_name("lint-imports"))], cwd=PACKAGE.parent,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and "1 kept, 0 broken" in p.stdout, p.stdout[-3000:]
    modules = _modules()
    tops = {m.split(".")[0] for m in modules}
    packages = {s.strip() for stage in STAGES[:-1] for s in stage.split("|")}
    assert tops == packages | ENTRY_POINTS, tops ^ (packages | ENTRY_POINTS)


def test_no_module_import_cycle():
    modules = _modules()

    def visit(m, path):
        assert m not in path, " -> ".join([*path, m])
        for d in modules[m]:
            visit(d, [*path, m])

    for m in modules:
        visit(m, [])


#: A mention of one of the package's versions in prose: "since 0.5", "0.6's filter",
#: "(0.6; before", a name like BEFORE_0_5. Numbers with a unit ("before 0.5 s") are not.
VERSION_NOTE = re.compile(
    r"(?i)\b(since|before|until|unlike|than|from|for) (version )?0\.\d+(\.\d+)?\b"
    r"(?! ?(s|ms|m|cm|mm|rad|kg|v|hz|n|%|gib|mb|deg|times|m/s)\b)"
    r"|\b0\.\d+(\.\d+)?'s\b|BEFORE_0_\d|\(0\.\d+(\.\d+)?[;)] ")


def test_no_module_tells_the_history_of_the_versions():
    """Issue 37, item 4: docstrings and messages describe what the code does now;
    version comparisons belong in CHANGELOG.md and docs/. Only ``__version__`` names one."""
    found = [f"{path.relative_to(PACKAGE.parent)}:{i}: {line.strip()[:80]}"
             for path in sorted(PACKAGE.rglob("*.py"))
             for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
             if "__version__" not in line and VERSION_NOTE.search(line)]
    assert not found, "\n".join(found)


#: In the tests and studies, whose code is full of numbers in parentheses: the prose forms,
#: and a version's number with a patch level ("0.7.0;", "(0.9.0)"; not a stand-in "0.0.0").
PROSE_NOTE = re.compile(VERSION_NOTE.pattern.rsplit("|", 1)[0])
VERSION_NUMBER = re.compile(r"\b0\.(?!0\.0\b)\d+\.\d+\b")


def test_no_test_study_or_tool_tells_the_history_of_the_versions():
    """The same rule for the tests, the studies, the benchmarks and the tools: a measured
    bound says what it was measured on, not in which version; history is CHANGELOG.md's
    (and experiments/archive/'s, the studies of earlier versions, which its README names)."""
    root = PACKAGE.parent
    found = [f"{path.relative_to(root)}:{i}: {line.strip()[:80]}"
             for folder in ("tests", "experiments", "benchmarks", "tools")
             for path in sorted((root / folder).glob("*.py"))
             if path.name != "test_structure.py"
             for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
             if "__version__" not in line and "127.0.0" not in line
             and (PROSE_NOTE.search(line) or VERSION_NUMBER.search(line))]
    assert not found, "\n".join(found)
