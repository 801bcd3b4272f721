"""mkdocs hooks: the documentation's links into the repository become part of the site.

The pages in ``docs/`` link to the study's figures and tables (``../experiments/...``),
to CHANGELOG.md and to source files. A site holds only what its ``docs_dir`` holds, so
:func:`on_files` follows every relative link from the pages, breadth first, and adds each
repository file they reach under ``repo/`` (a Markdown table becomes a page, a figure or a
source file a file; a linked directory gets an index page listing its files), and
:func:`on_page_markdown` rewrites each link to where its target now is. A link to a file
that does not exist is left as it is, for ``mkdocs build --strict`` to refuse.
"""

from __future__ import annotations

import posixpath
import re
from pathlib import Path

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parent.parent
DOCS = "docs/"
PREFIX = "repo/"
#: A Markdown inline link or image, ``[text](target#fragment "title")``.
LINK = re.compile(r"(\]\()([^)\s#]+)((?:#[^)\s]*)?(?:\s+\"[^\"]*\")?\))")


def _repo_path(src_uri: str) -> str:
    """The repository path of a site file's ``src_uri``."""
    return src_uri[len(PREFIX):] if src_uri.startswith(PREFIX) else DOCS + src_uri


def _site_uri(repo_path: str) -> str:
    """The site's ``src_uri`` of repository path ``repo_path``."""
    return repo_path[len(DOCS):] if repo_path.startswith(DOCS) else PREFIX + repo_path


def _target(page_uri: str, link: str) -> str | None:
    """The repository path a relative ``link`` on page ``page_uri`` names, or None for an
    absolute link, a fragment or one that leaves the repository."""
    if "://" in link or link.startswith(("/", "mailto:", "#")):
        return None
    path = posixpath.normpath(posixpath.join(posixpath.dirname(_repo_path(page_uri)), link))
    return None if path.startswith("..") else path


def _index(repo_dir: str) -> str:
    """An index page of the repository directory ``repo_dir``: its files and folders."""
    entries = sorted(ROOT.joinpath(repo_dir).iterdir())
    lines = [f"# {repo_dir}/", "", f"The files of `{repo_dir}/` in the repository.", ""]
    for e in entries:
        if e.name.startswith("."):
            continue
        name = e.name + ("/" if e.is_dir() else "")
        lines.append(f"- [{name}]({name})")
    return "\n".join(lines) + "\n"


def _uri_of(path: str) -> str:
    """The site ``src_uri`` a link to repository path ``path`` points at."""
    return _site_uri(path) + ("/index.md" if ROOT.joinpath(path).is_dir() else "")


def on_files(files, config):
    """Add every repository file and directory the pages reach by relative links."""
    queue = [f for f in files.documentation_pages()]
    while queue:
        page = queue.pop(0)
        text = (page.content_string if page.generated_by else
                Path(page.abs_src_path).read_text(encoding="utf-8"))
        for m in LINK.finditer(text):
            path = _target(page.src_uri, m.group(2))
            if path is None or path.startswith(DOCS) or not ROOT.joinpath(path).exists():
                continue
            uri = _uri_of(path)
            if files.get_file_from_path(uri) is not None:
                continue
            if ROOT.joinpath(path).is_dir():
                new = File.generated(config, uri, content=_index(path))
            else:
                new = File.generated(config, uri, abs_src_path=str(ROOT / path))
            files.append(new)
            if new.is_documentation_page():
                queue.append(new)
    return files


def on_page_markdown(markdown, page, config, files):
    """Each relative link into the repository pointed at its copy in the site."""
    def fix(m: re.Match) -> str:
        path = _target(page.file.src_uri, m.group(2))
        if path is None or not ROOT.joinpath(path).exists():
            return m.group(0)
        rel = posixpath.relpath(_uri_of(path), posixpath.dirname(page.file.src_uri) or ".")
        return f"{m.group(1)}{rel}{m.group(3)}"

    return LINK.sub(fix, markdown)
