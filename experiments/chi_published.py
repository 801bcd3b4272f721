"""chi against turning radius beside the published Pioneer P3-AT measurements.

    python experiments/chi_published.py [--sweep experiments/figures/ground/chi_sweep.json]
        [--out experiments/figures/ground/published]

Issue 32, items 4 and the first acceptance point (docs/ground_truth.md, "The ground"). Reads
the sweep of ``experiments/chi_sweep.py`` (nothing is simulated here) and sets each robot's,
floor's and speed's trend of chi over the turning radius beside the P3-AT's of Wang et al.
2015 (Sensors 15:9681). What is compared, and why only that:

* **Their Table 3**, as the article's HTML at mdpi.com gives it: chi for eight test paths
  numbered 0 to 7, tightest first (``P3AT_TABLE3``; the order as a public study of the
  article reads it; the radii of the paths are not in the excerpt read here). So the
  comparable figures are the trend's direction and its size over the tests: chi on the
  tightest path over chi on the widest, 1.4662 / 1.4115 = 1.039.
* **Their empirical function** (Eq. 45), chi = 1 + 0.4728 / (1 + 0.0538 lambda), lambda
  the path's radius variable, 0 for the turn in place (as that study transcribes it; not
  read in the article here, and lambda's unit is not read either): monotone, chi falls as
  the path widens, 1.4728 in place.

Ours, per robot, floor and speed (each a share of the robot's top speed): chi in place over
chi on the widest arc (32 half tracks), and chi on the tightest arc (2 half tracks) over it,
each against the P3-AT's 1.039. A ratio above 1 is the P3-AT's direction (chi falls as
the path widens). Writes ``chi_published.json``, ``chi_published.md`` and
``chi_published.png``/``.svg``.
"""

from __future__ import annotations

import sys

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

from pathlib import Path

import numpy as np

from ddmr_mj.core.options import read_saved_json
from ddmr_mj.study.script import StudyScript

#: Wang et al. 2015, Table 3: the P3-AT's chi on eight test paths, tightest first.
P3AT_TABLE3 = (1.4662, 1.4480, 1.4394, 1.4341, 1.4215, 1.4232, 1.4165, 1.4115)
#: Their Eq. 45 (as transcribed; see the docstring): chi = 1 + A / (1 + B lambda).
P3AT_EQ45 = (0.4728, 0.0538)
#: The sweep's widest and tightest commanded arcs, in half tracks.
WIDEST, TIGHTEST = 32.0, 2.0


def p3at_eq45(lam):
    a, b = P3AT_EQ45
    return 1.0 + a / (1.0 + b * np.asarray(lam, dtype=float))


def p3at_ratio() -> float:
    """The P3-AT's chi on its tightest test path over its widest (Table 3)."""
    return P3AT_TABLE3[0] / P3AT_TABLE3[-1]


KEYS = ("robot", "surface", "speed_share", "radius_cmd_half_tracks", "chi")


def read_sweep(path: Path) -> list[dict]:
    """chi_sweep.py's rows; a file that is not one: one line (UsageError)."""
    try:
        rows = read_saved_json(path)
    except exits.UsageError:
        rows = None
    if not (isinstance(rows, list) and rows
            and all(isinstance(r, dict) and all(k in r for k in KEYS) for r in rows)):
        raise exits.UsageError(f"{path} is not chi_sweep.py's output (a list of rows with "
                               f"{', '.join(KEYS)}): run python experiments/chi_sweep.py")
    return rows


def trends(rows: list[dict]) -> list[dict]:
    """Per robot, floor and speed: chi in place and on the tightest arc, each over chi on
    the widest arc, and whether each is the P3-AT's direction (above 1)."""
    groups: dict[tuple, dict[float, float]] = {}
    for r in rows:
        key = (r["robot"], r["surface"], r["speed_share"])
        groups.setdefault(key, {})[float(r["radius_cmd_half_tracks"])] = float(r["chi"])
    out = []
    for (name, floor, share), chi in groups.items():
        missing = {0.0, TIGHTEST, WIDEST} - set(chi)
        if missing:
            raise exits.UsageError(f"the sweep has no {sorted(missing)} half-track point for "
                                   f"{name} on {floor} at {share:g}: run chi_sweep.py whole "
                                   "(not --quick)")
        wide = chi[WIDEST]
        out.append({"robot": name, "surface": floor, "speed_share": share,
                    "chi_in_place": chi[0.0], "chi_tightest_arc": chi[TIGHTEST],
                    "chi_widest_arc": wide,
                    "in_place_over_widest": chi[0.0] / wide,
                    "tightest_over_widest": chi[TIGHTEST] / wide})
    return out


def _cell(ratio: float, ref: float) -> str:
    change = 100 * (ratio - 1)
    if abs(change) < 0.5:
        return f"{change:+.1f}% (flat)"
    same = "P3-AT's direction" if ratio > 1 else "opposite"
    return f"{change:+.1f}% ({same}, {abs(ratio - 1) / (ref - 1):.1f}x its size)"


def table(rows: list[dict]) -> str:
    ref = p3at_ratio()
    lines = [f"P3-AT (Wang et al. 2015, Table 3): chi on its tightest path over its widest "
             f"{ref:.4f} ({100 * (ref - 1):+.1f}%); Eq. 45 in place {p3at_eq45(0):.4f}.",
             "",
             "| robot | floor | speed (share of top) | chi in place / widest arc | "
             "chi tightest arc (2 L) / widest (32 L) |",
             "| --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['robot']} | {r['surface']} | {r['speed_share']:g} | "
                     f"{_cell(r['in_place_over_widest'], ref)} | "
                     f"{_cell(r['tightest_over_widest'], ref)} |")
    return "\n".join(lines) + "\n"


def figure(rows: list[dict]):
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 6.5))
    tests = np.arange(len(P3AT_TABLE3))
    left.plot(tests, P3AT_TABLE3, "ko", label="Table 3 (test paths, tightest first)")
    lam = np.linspace(0, 3, 61)
    ax2 = left.twiny()
    ax2.plot(lam, p3at_eq45(lam), "k--", lw=1, label="Eq. 45 against lambda (top axis)")
    ax2.set_xlabel("lambda (Eq. 45's radius variable; unit not read)")
    left.set_xlabel("test path (Table 3, tightest first)\n\nPioneer P3-AT, Wang et al. 2015")
    left.set_ylabel("chi")
    h1, l1 = left.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    left.legend(h1 + h2, l1 + l2, fontsize=7, loc="upper right")
    labels = [f"{r['robot']}, {r['surface']}, {r['speed_share']:g} of top speed" for r in rows]
    y = np.arange(len(rows))[::-1]
    right.barh(y + 0.2, [100 * (r["in_place_over_widest"] - 1) for r in rows], 0.4,
               label="in place / widest arc (32 half tracks)")
    right.barh(y - 0.2, [100 * (r["tightest_over_widest"] - 1) for r in rows], 0.4,
               label="tightest arc (2 half tracks) / widest arc")
    right.axvline(100 * (p3at_ratio() - 1), color="k", ls="--", lw=1,
                  label="P3-AT: tightest / widest test path")
    right.axvline(0, color="grey", lw=0.5)
    right.set_yticks(y, labels, fontsize=6)
    right.set_xlabel("change of chi from the widest path (%); right of 0: the P3-AT's "
                     "direction\n\nhere: each robot, floor and speed (explicit tyre)")
    right.legend(fontsize=7, loc="lower center", bbox_to_anchor=(0.5, 1.0))
    fig.tight_layout()
    return fig


STUDY = StudyScript("chi_published", __doc__, threads=False,
                    out="experiments/figures/ground/published")


def main(argv=None) -> int:
    parser = STUDY.parser()
    parser.add_argument("--sweep", type=Path,
                        default=Path("experiments/figures/ground/chi_sweep.json"),
                        help="chi_sweep.py's output (default "
                             "experiments/figures/ground/chi_sweep.json)")
    args = parser.parse_args(argv)
    STUDY.check(args)
    rows = trends(read_sweep(args.sweep))
    STUDY.publish_figure(args, rows, table(rows), lambda: figure(rows), indent=1)
    return exits.OK


if __name__ == "__main__":
    sys.exit(exits.run_main(lambda: main(sys.argv[1:])))
