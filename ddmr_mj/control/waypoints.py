"""Reading a user's waypoint file (CSV with a header naming ``x`` and ``y``, metres).

:func:`ddmr_mj.control.trajectories.waypoints` turns the points into a trajectory.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ddmr_mj.core.exits import UsageError
from ddmr_mj.core.files import read_input_text


class WaypointError(ValueError):
    """A waypoint file or path that cannot be used; the message names the problem."""


#: Waypoint coordinates beyond +-10 km are rejected (MuJoCo's float64 state still resolves
#: 10 nm there; beyond, a typo is likelier than a robot).
WAYPOINT_LIMIT_M = 1e4
#: Waypoint files larger than this are refused before they are read (10^5 rows take about
#: 3 MB; a million rows, 30 MB, still load in seconds).
WAYPOINT_FILE_LIMIT_BYTES = 64 * 2**20
#: Consecutive waypoints closer than 1 mm are rejected: the spline between them would turn
#: on the spot, which no wheel command can follow.
WAYPOINT_MIN_GAP_M = 1e-3


def read_waypoints(path: str | Path) -> np.ndarray:
    """Read a CSV with a header naming columns ``x`` and ``y`` (metres), in linear time.

    A UTF-8 byte-order mark is accepted and blank lines are skipped; errors name the file's
    own line numbers. At least 3 points; no point may repeat, except that the last may
    equal the first, which makes the path a closed loop (see :func:`waypoints`).
    """
    path = Path(path)
    try:
        text = read_input_text(path, "waypoint file", WAYPOINT_FILE_LIMIT_BYTES,
                               encoding="utf-8-sig")
    except UsageError as exc:
        raise WaypointError(str(exc)) from None
    lines = ((n, row) for n, row in enumerate(csv.reader(text.splitlines()), start=1)
             if any(c.strip() for c in row))
    first = next(lines, None)
    if first is None:
        raise WaypointError(f"waypoint file {path} is empty")
    header = [h.strip().lower() for h in first[1]]
    if "x" not in header or "y" not in header:
        raise WaypointError(f"waypoint file {path} line {first[0]}: header must name columns "
                            f"x and y, got {','.join(first[1])!r}")
    for name in ("x", "y"):
        if header.count(name) > 1:
            raise WaypointError(f"waypoint file {path} line {first[0]}: the header names "
                                f"column {name} {header.count(name)} times, got "
                                f"{','.join(first[1])!r}")
    ix, iy = header.index("x"), header.index("y")
    pts, where = [], []
    for lineno, row in lines:
        try:
            if "_" in row[ix] or "_" in row[iy]:  # float() reads 1_0 as 10; a CSV does not
                raise ValueError
            x, y = float(row[ix]), float(row[iy])
        except IndexError:
            raise WaypointError(f"waypoint file {path} line {lineno}: missing a column") from None
        except ValueError:
            raise WaypointError(
                f"waypoint file {path} line {lineno}: non-numeric value in {row!r}"
            ) from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise WaypointError(f"waypoint file {path} line {lineno}: NaN or infinite value")
        if max(abs(x), abs(y)) > WAYPOINT_LIMIT_M:
            raise WaypointError(f"waypoint file {path} line {lineno}: ({x}, {y}) lies beyond "
                                f"the {WAYPOINT_LIMIT_M:g} m limit")
        pts.append((x, y))
        where.append(lineno)
    if len(pts) < 3:
        raise WaypointError(f"waypoint file {path}: needs at least 3 points, got {len(pts)}")
    seen: dict[tuple[float, float], int] = {}
    last = len(pts) - 1
    for i, p in enumerate(pts):
        if p in seen and not (i == last and seen[p] == 0):
            raise WaypointError(f"waypoint file {path} line {where[i]}: point {p} repeats "
                                f"line {where[seen[p]]} (only the last point may repeat the "
                                f"first, which closes the loop)")
        seen.setdefault(p, i)
    if len(seen) < 3:
        raise WaypointError(f"waypoint file {path}: needs at least 3 distinct points, got "
                            f"{len(seen)} (its last point repeats the first)")
    return np.array(pts)
