"""Progress of long work on stderr: a bar on a terminal, plain lines elsewhere.

On a terminal, a tqdm bar that names its unit ("s simulated", "run"); elsewhere (a log
file, ``nohup``, CI) one line at every 10% of the work, so that a long study is never
silent. Either appears only once the work has lasted ``delay`` seconds: short runs print
nothing.
"""

from __future__ import annotations

import shutil
import sys
import time


class Progress:
    """``update_to(done)`` with ``done`` in the unit of ``total``; ``close()`` at the end."""

    def __init__(self, total: float, unit: str, desc: str, delay: float = 2.0,
                 stream=None):
        self.total, self.unit, self.desc, self.delay = float(total), unit, desc, delay
        self.stream = stream or sys.stderr
        self.t0 = time.monotonic()
        self.bar = None
        self.next_tenth = 1
        if self.stream.isatty():
            from tqdm import tqdm

            # Size from shutil: a terminal that reports 0 x 0 (a pty nobody sized) makes
            # tqdm draw nothing; shutil falls back to 80 x 24.
            size = shutil.get_terminal_size()
            self.bar = tqdm(total=total, unit=unit, delay=delay, desc=desc, leave=False,
                            file=self.stream, ncols=size.columns, nrows=size.lines,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.4g}/{total:.4g} "
                                       "{unit} [{elapsed}<{remaining}]")

    def update_to(self, done: float) -> None:
        if self.bar is not None:
            self.bar.update(done - self.bar.n)
            return
        if self.total <= 0:
            return
        tenth = int(10 * done / self.total)
        if tenth < self.next_tenth:
            return
        self.next_tenth = tenth + 1
        elapsed = time.monotonic() - self.t0
        if elapsed >= self.delay:
            print(f"{self.desc}: {10 * tenth}% ({done:.4g} of {self.total:.4g} {self.unit}, "
                  f"{elapsed:.0f} s elapsed)", file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def progress_bar(total, quiet: bool, desc: str, unit: str):
    """A :class:`Progress` shown at once, or None when ``quiet``."""
    if quiet:
        return None
    return Progress(total, unit, desc, delay=0.0)
