"""One matplotlib style for every figure: print-size fonts, units on every axis, 200 dpi.

Figures are drawn at the size they are printed (at most 7.5 in wide), so that the 9 pt
minimum of the tick labels and legends is 9 pt on paper; each is saved as a 200 dpi PNG
and an SVG beside it, both atomically. Legends go outside the data (:func:`legend_outside`).
Figures are drawn off screen (Agg) unless ``MPLBACKEND`` names a backend, as a Jupyter
kernel's does: there ``Result.plot()`` shows its figure inline.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import matplotlib

if not os.environ.get("MPLBACKEND"):  # a notebook's kernel sets it (inline figures)
    matplotlib.use("Agg")
import matplotlib.pyplot as plt

from ddmr_mj.core.options import atomic_write_bytes

STYLE = {
    "font.size": 10, "axes.titlesize": 10, "axes.labelsize": 10, "legend.fontsize": 9,
    "xtick.labelsize": 9, "ytick.labelsize": 9, "figure.titlesize": 11,
    "axes.grid": True, "grid.alpha": 0.3, "lines.linewidth": 1.3,
    "axes.spines.top": False, "axes.spines.right": False,
    "figure.constrained_layout.use": True, "savefig.dpi": 200, "svg.fonttype": "none",
}
#: Colours shared with the Rerun recording: desired, true, estimated (and one per estimator).
COLORS = {"desired": "0.35", "true": "#dc322f", "estimated": "#268bd2", "ekf": "#268bd2",
          "ukf": "#6c71c4", "odometry": "#cb4b16", "truth": "#2aa198", "ellipse": "#859900"}


def figure(*args, **kwargs):
    """``plt.subplots`` under the house style."""
    plt.rcParams.update(STYLE)
    return plt.subplots(*args, **kwargs)


def legend_outside(ax, **kwargs) -> None:
    """A legend to the right of the axes, never over the data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
              frameon=False, **kwargs)


def legend_below(ax, ncol: int = 3, **kwargs) -> None:
    """A legend under the axes, never over the data."""
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=ncol, frameon=False,
              **kwargs)


def encode(fig) -> dict[str, bytes]:
    """The figure as ``{"png": ..., "svg": ...}`` bytes; closes it."""
    out = {}
    for fmt in ("png", "svg"):
        buf = io.BytesIO()
        fig.savefig(buf, format=fmt, bbox_inches="tight")
        out[fmt] = buf.getvalue()
    plt.close(fig)
    return out


def save(fig, path: Path) -> None:
    """Write ``path`` (a .png) and the same figure as .svg beside it, atomically."""
    path = Path(path)
    for fmt, data in encode(fig).items():
        atomic_write_bytes(path.with_suffix(f".{fmt}"), data)
