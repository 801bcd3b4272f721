"""The documentation site builds strictly with every link resolved, the public API is
documented (numpydoc Parameters and Returns), and the quickstart notebook runs."""

import html.parser
import inspect
import os
import re
import subprocess
import sys
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

ROOT = Path(__file__).resolve().parent.parent


class _Links(html.parser.HTMLParser):
    """Every local href and src of one page."""

    def __init__(self):
        super().__init__()
        self.found: list[str] = []

    def handle_starttag(self, tag, attrs):
        for name, value in attrs:
            if name in ("href", "src") and value and not urlsplit(value).scheme \
                    and not value.startswith(("#", "/", "mailto:")):
                self.found.append(value)


@pytest.mark.slow
def test_the_site_builds_strictly_and_every_local_link_resolves(tmp_path):
    site = tmp_path / "site"
    p = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d",
                        str(site)], cwd=ROOT, capture_output=True, text=True,
                       env={**os.environ, "NO_MKDOCS_2_WARNING": "1"}, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    pages = [p for p in site.rglob("*.html") if p.name != "404.html"]  # root-absolute
    assert len(pages) > 20
    broken = []
    for page in pages:
        parser = _Links()
        parser.feed(page.read_text(encoding="utf-8"))
        for link in parser.found:
            target = (page.parent / unquote(urlsplit(link).path)).resolve()
            if target.is_dir():
                target = target / "index.html"
            if not target.exists():
                broken.append(f"{page.relative_to(site)}: {link}")
    assert not broken, broken[:10]
    # The docs' links into the repository reach the study's figures and the CHANGELOG.
    assert (site / "repo/CHANGELOG/index.html").exists()
    assert any(site.joinpath("repo/experiments/figures").rglob("*.png"))
    api = (site / "api/index.html").read_text(encoding="utf-8")
    for name in ("ddmr_mj.api.run", "ddmr_mj.api.run_batch", "ddmr_mj.api.Result"):
        assert name in api


def _public_callables():
    from ddmr_mj import api

    for name in api.__all__:
        obj = getattr(api, name)
        if inspect.isfunction(obj):
            yield name, obj
    for name in ("metrics", "plot"):
        attr = inspect.getattr_static(api.Result, name)
        yield f"Result.{name}", getattr(attr, "func", attr)


def _section(doc: str, title: str) -> str | None:
    m = re.search(rf"^{title}\n-{{{len(title)}}}\n(.*?)(?=^\S[^\n]*\n-+\n|\Z)", doc, re.M | re.S)
    return m.group(1) if m else None


@pytest.mark.parametrize("name", [n for n, _ in _public_callables()])
def test_every_public_function_has_numpydoc_parameters_and_returns(name):
    func = dict(_public_callables())[name]
    doc = inspect.cleandoc(func.__doc__ or "")
    assert _section(doc, "Returns"), f"{name}: no Returns section"
    params = [p for p in inspect.signature(func).parameters.values() if p.name != "self"]
    if not params:
        return
    section = _section(doc, "Parameters")
    assert section, f"{name}: no Parameters section"
    for p in params:
        label = ("**" if p.kind is p.VAR_KEYWORD else "*" if p.kind is p.VAR_POSITIONAL
                 else "") + p.name
        assert re.search(rf"^{re.escape(label)}(\s*:|\s*$)", section, re.M), \
            f"{name}: parameter {label} not documented"


@pytest.mark.slow
def test_the_quickstart_notebook_runs_from_another_directory(tmp_path, monkeypatch):
    import jupytext
    from nbclient import NotebookClient

    monkeypatch.delenv("MPLBACKEND", raising=False)  # the kernel's own: inline figures
    nb = jupytext.read(ROOT / "examples" / "quickstart.py")
    assert sum(c.cell_type == "code" for c in nb.cells) >= 5
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    out = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                  for o in c.get("outputs", []))
    # Seed 3's lap with the EKF (5.96 cm tracking, 5.79 cm estimation RMS when written),
    # within a factor 1.5 either way; four robots of the batch.
    m = re.search(r"tracking RMS ([\d.]+) cm \(true against desired\), estimation RMS "
                  r"([\d.]+) cm", out)
    assert m and 3.97 < float(m.group(1)) < 8.94 and 3.86 < float(m.group(2)) < 8.69, out
    assert len(re.findall(r"^seed \d: tracking RMS", out, re.M)) == 4
    figures = [o for c in nb.cells for o in c.get("outputs", [])
               if "image/png" in o.get("data", {})]
    assert figures, "the plot cell showed no figure"
    tables = [o for c in nb.cells for o in c.get("outputs", [])
              if "text/html" in o.get("data", {})]
    assert tables and "nis_gyro" in tables[-1]["data"]["text/html"]
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # it wrote nothing


def test_the_readme_picture_shows_the_first_command(tmp_path):
    import hashlib
    import importlib.util
    import json

    from ddmr_mj import run as run_cli

    spec = importlib.util.spec_from_file_location(
        "viewer_screenshot", ROOT / "experiments" / "viewer_screenshot.py")
    shot = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(shot)
    side = json.loads((ROOT / "docs" / "viewer.json").read_text())
    png = (ROOT / "docs" / "viewer.png").read_bytes()
    assert hashlib.sha256(png).hexdigest() == side["png_sha256"], \
        "docs/viewer.png is not the picture docs/viewer.json describes"
    readme = (ROOT / "README.md").read_text()
    assert side["command"] in readme.split("```")[1]  # the README's first command
    out = tmp_path / "summary.json"
    assert run_cli.main([*shot.PICTURE_COMMAND, "--no-rrd", "--quiet", "--summary-json",
                         str(out)]) == 0
    now = shot.picture_run(json.loads(out.read_text()))
    assert now == side["run"], ("the README's picture shows another run than its first "
                                "command: python experiments/viewer_screenshot.py")
