"""experiments/chi_published.py: chi's trend over the turning radius beside the P3-AT's."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "experiments" / "chi_published.py"
_spec = importlib.util.spec_from_file_location("chi_published", SCRIPT)
pub = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(pub)


def _rows(chi_by_radius, robot="r", surface="tile", share=0.3):
    return [{"robot": robot, "surface": surface, "speed_share": share,
             "radius_cmd_half_tracks": k, "chi": c} for k, c in chi_by_radius.items()]


def test_the_published_p3at_figures_are_the_articles():
    """Table 3's tightest over widest path, and Eq. 45 (falling with lambda, 1.4728 in
    place), by hand."""
    assert pub.p3at_ratio() == pytest.approx(1.4662 / 1.4115, rel=1e-12)
    assert float(pub.p3at_eq45(0.0)) == pytest.approx(1.4728, abs=1e-12)
    assert float(pub.p3at_eq45(2.0)) == pytest.approx(1 + 0.4728 / 1.1076, rel=1e-12)
    lam = [0.0, 0.5, 1.0, 2.0, 3.0]
    values = list(pub.p3at_eq45(lam))
    assert values == sorted(values, reverse=True)


def test_each_trend_is_its_ratio_and_its_direction_the_p3ats_when_chi_falls_as_the_path_widens():
    rows = (_rows({0.0: 1.50, 2.0: 1.40, 8.0: 1.44, 32.0: 1.45})
            + _rows({0.0: 1.45, 2.0: 1.45 * 1.002, 32.0: 1.45}, surface="model"))
    got = pub.trends(rows)
    assert [(g["surface"], g["speed_share"]) for g in got] == [("tile", 0.3), ("model", 0.3)]
    tile, model = got
    assert tile["in_place_over_widest"] == pytest.approx(1.50 / 1.45, rel=1e-12)
    assert tile["tightest_over_widest"] == pytest.approx(1.40 / 1.45, rel=1e-12)
    assert model["in_place_over_widest"] == 1.0
    text = pub.table(got)
    ref = pub.p3at_ratio() - 1
    line = next(x for x in text.splitlines() if "| tile |" in x)
    assert (f"+{100 * (1.50 / 1.45 - 1):.1f}% (P3-AT's direction, "
            f"{(1.50 / 1.45 - 1) / ref:.1f}x its size)") in line
    assert (f"{100 * (1.40 / 1.45 - 1):.1f}% (opposite, "
            f"{(1 - 1.40 / 1.45) / ref:.1f}x its size)") in line
    line = next(x for x in text.splitlines() if "| model |" in x)
    assert "+0.0% (flat)" in line and "+0.2% (flat)" in line


@pytest.mark.parametrize("content, says", [
    ("not json", "is not chi_sweep.py's output"),
    ('{"rows": []}', "is not chi_sweep.py's output"),
    (json.dumps([{"robot": "r", "chi": 1.5}]), "is not chi_sweep.py's output"),
    (json.dumps(_rows({0.0: 1.5, 2.0: 1.4, 8.0: 1.45})), "no [32.0] half-track point"),
])
def test_a_file_that_is_not_a_whole_sweep_is_one_line_and_exit_2(tmp_path, content, says):
    sweep, out = tmp_path / "sweep.json", tmp_path / "out"
    sweep.write_text(content)
    done = subprocess.run([sys.executable, str(SCRIPT), "--sweep", str(sweep), "--out",
                           str(out), "--quiet"], capture_output=True, text=True, cwd=REPO)
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and says in done.stderr, done.stderr
    assert not out.exists()


def test_the_committed_comparison_is_the_committed_sweeps():
    committed = json.loads((REPO / "experiments/figures/ground/published/"
                            "chi_published.json").read_text())
    sweep = json.loads((REPO / "experiments/figures/ground/chi_sweep.json").read_text())
    assert committed == pub.trends(sweep)


def test_a_cylinder_tyres_width_lifts_chi_in_place_above_the_widest_arc():
    """experiments/chi_tyre_width.py: a cylinder tyre's two rims resist the wheel's spin
    about the vertical, so chi in place is above chi on the widest arc (the P3-AT's
    direction: measured +0.34% on tile at 15% of top speed), where a sphere's single point
    is not (−0.01%). Bounds: above +0.15% for the cylinder, within 0.05% for the sphere."""
    spec = importlib.util.spec_from_file_location(
        "chi_tyre_width", REPO / "experiments" / "chi_tyre_width.py")
    width = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(width)

    def ratio(shape):
        chi = {r["radius_cmd_half_tracks"]: r["chi"] for r in width.sweep(shape, "tile")
               if r["speed_share"] == 0.15}
        return chi[0.0] / chi[32.0] - 1

    assert ratio("cylinder") > 0.0015
    assert abs(ratio("sphere")) < 0.0005
