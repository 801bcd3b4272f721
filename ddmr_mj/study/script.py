"""What every study script in ``experiments/`` shares: its command line and its outputs.

A study declares itself once, ``STUDY = StudyScript("growth", __doc__, runs=32, ...)``,
and holds only its own logic. :meth:`StudyScript.parser` gives the shared options, the
same words and defaults in every study:

* ``--out DIR`` (default ``experiments/figures/NAME``), checked before any work;
* ``--runs N`` (perturbed robots, seeds 0..N-1), ``--threads N``, ``--quiet``;
* ``--resume``: finish an interrupted study from its chunk store (``OUT.chunks/``, or one
  store per scenario, ``OUT.<scenario>.chunks/``), which is removed once the study is
  whole;
* ``--engine local|dask``, ``--workers``, ``--scheduler``, ``--chunk``: the robots run in
  chunks on an engine (:mod:`ddmr_mj.study.executors`);
* ``--replot``: the figure and the table again from ``OUT/NAME.json``, nothing re-run.

:meth:`StudyScript.publish` writes the output set, ``NAME.json``, ``NAME.md`` (the table)
and ``NAME.png``, each atomically, and prints the table.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

from ddmr_mj.core.options import (
    OneLineParser,
    UsageError,
    atomic_write_text,
    check_out_dir,
    int_at_least,
    read_saved_json,
)


@dataclasses.dataclass(frozen=True)
class StudyScript:
    """One study's name and the shared options it takes (None: the option is not taken).

    ``out`` is the output directory's default (None: ``experiments/figures/NAME``);
    ``resume`` says what a resumed study does not run again ("the lap counts"); ``engine``
    is the ``--engine`` default (None: no engine options; "" : chunks only with
    ``--engine`` or ``--resume``); ``replot`` says what ``--replot`` redraws.
    """

    name: str
    doc: str
    runs: int | None = None
    runs_min: int = 2
    threads: bool = True
    resume: str | None = None
    engine: str | None = None
    chunk: int = 16
    replot: bool = False
    out: str | None = None

    def parser(self, usage: str | None = None) -> OneLineParser:
        """The study's parser with the shared options; the study adds its own."""
        p = OneLineParser(description=self.doc.strip().splitlines()[0], usage=usage)
        out = self.out or f"experiments/figures/{self.name}"
        p.add_argument("--out", type=Path, default=Path(out),
                       help=f"the output directory (default {out})")
        if self.runs is not None:
            p.add_argument("--runs", type=int_at_least("--runs", self.runs_min),
                           default=self.runs,
                           help=f"perturbed robots, seeds 0..N-1 (default {self.runs})")
        if self.threads:
            p.add_argument("--threads", type=int_at_least("--threads", 0), default=2,
                           help="physics threads of a batch (default 2)")
        if self.engine is not None:
            p.add_argument("--engine", choices=("local", "dask"), default=self.engine or None,
                           help="run the robots in chunks on this engine"
                                + ("" if self.engine else " (default: one batch per "
                                   "estimator in this process)"))
            p.add_argument("--workers", type=int_at_least("--workers", 1), default=2,
                           help="Dask workers to start (default 2)")
            p.add_argument("--scheduler", default=None, help="an existing Dask scheduler")
            p.add_argument("--chunk", type=int_at_least("--chunk", 1), default=self.chunk,
                           help=f"robots per chunk (default {self.chunk})")
        if self.resume is not None:
            p.add_argument("--resume", action="store_true",
                           help=f"finish an interrupted study: {self.resume} kept in its "
                                "chunk store are not run again")
        p.add_argument("--quiet", action="store_true", help="no progress bars")
        if self.replot:
            p.add_argument("--replot", action="store_true",
                           help=f"redraw {self.name}.png and {self.name}.md from "
                                f"OUT/{self.name}.json (nothing is run)")
        return p

    def path(self, args, suffix: str) -> Path:
        """``OUT/NAME.suffix``."""
        return args.out / f"{self.name}.{suffix}"

    def saved(self, args) -> dict | None:
        """With ``--replot``, the study's ``NAME.json``; else None (run the study)."""
        return read_saved_json(self.path(args, "json")) if getattr(args, "replot", False) \
            else None

    def check(self, args) -> None:
        """Refuse, before any work, an output directory that cannot be written and an
        engine option without its engine."""
        if getattr(args, "scheduler", None) is not None and args.engine != "dask":
            raise UsageError("--scheduler is for --engine dask")
        check_out_dir(args.out)

    def chunked(self, args) -> bool:
        """Whether the robots run in chunks (an engine asked for, or a resume)."""
        return getattr(args, "engine", None) is not None or getattr(args, "resume", False)

    def make_engine(self, args):
        """The engine of a chunked study (local without ``--engine``), else None."""
        if not self.chunked(args):
            return None
        from ddmr_mj.study.executors import make_engine

        return make_engine(getattr(args, "engine", None) or "local",
                           getattr(args, "scheduler", None), getattr(args, "workers", 1))

    def publish(self, args, doc: dict, table: str,
                plot: Callable[[Path], None] | None = None, indent: int = 2) -> None:
        """The output set: ``NAME.json`` (``doc``), ``NAME.png`` (``plot(path)``) and
        ``NAME.md`` (``table``), each written atomically; the table printed."""
        args.out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.path(args, "json"), json.dumps(doc, indent=indent) + "\n")
        self.republish(args, table, plot)

    def publish_figure(self, args, doc, table: str, figure: Callable[[], object],
                       indent: int = 2) -> None:
        """:meth:`publish` with the figure ``figure()`` makes (a matplotlib Figure), the
        whole set written before an interrupt is honoured."""
        from ddmr_mj.core import exits
        from ddmr_mj.outputs import plotting

        with exits.deferred():
            self.publish(args, doc, table, lambda png: plotting.save(figure(), png), indent)

    def republish(self, args, table: str, plot: Callable[[Path], None] | None = None) -> None:
        """The figure and the table (``--replot``: again, from what ``NAME.json`` holds)."""
        if plot is not None:
            plot(self.path(args, "png"))
        atomic_write_text(self.path(args, "md"), table)
        print(table, end="")


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table of ``rows`` (each cell as ``str`` gives it) under ``header``."""
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(map(str, r)) + " |" for r in rows]
    return "\n".join(lines) + "\n"
