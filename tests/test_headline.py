"""The README's results table is the committed studies it names, recomputed from their rows."""

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
STUDIES = ROOT / "experiments" / "figures" / "ground" / "held_out"
#: A row's label in the README -> (the study directory under STUDIES, its estimator).
ROWS = {"`ekf`": ("", "ekf"), "`ukf`": ("", "ukf"), "`odometry`": ("", "odometry"),
        "`ekf`, gyro calibrated": ("gyro_calibration", "ekf"),
        "`ekf-yaw-lag`, gyro calibrated": ("yaw_lag_gyro_calibration", "ekf-yaw-lag")}


def _readme_rows():
    text = (ROOT / "README.md").read_text()
    table = text[text.index("| scenario | estimator | median RMS"):]
    for line in table.splitlines()[2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        yield cells[0], cells[1], cells[2:]


def test_the_readme_table_is_the_held_out_studies_recomputed_from_their_rows():
    """Each cell: the median and 95th percentile RMS and the median final error of the
    study's robots that did not diverge, in cm to two decimals, and the average NEES with
    its band from the study's summary; the command the README gives is the studies' own
    (every robot drawn with the ground's uncertainty, 256 of them)."""
    rows = list(_readme_rows())
    assert len(rows) == 9
    for scenario, label, cells in rows:
        sub, estimator = ROWS[label]
        study = STUDIES / sub / scenario if sub else STUDIES / scenario
        runs = [r for r in csv.DictReader(open(study / "runs.csv"))
                if r["estimator"] == estimator and r["status"] == "ok"]
        assert len(runs) == 256, (scenario, label)
        summary = json.loads((study / "summary.json").read_text())
        assert summary["config"]["ranges"]["com_xy"] > 0  # the ground's draw
        rms = [100 * float(r["rms_position_error_m"]) for r in runs]
        final = [100 * float(r["final_position_error_m"]) for r in runs]
        want = [f"{np.median(rms):.2f}", f"{np.percentile(rms, 95):.2f}",
                f"{np.median(final):.2f}"]
        assert [c.strip("*") for c in cells[:3]] == want, (scenario, label)
        nees = summary["estimators"][estimator].get("nees")
        if nees:
            lo, hi = nees["bounds_95"]
            assert cells[3] == f"{nees['average_nees']:.2f} [{lo:.2f}, {hi:.2f}]"
        else:
            assert cells[3] == "—"


@pytest.mark.parametrize("scenario", ["eight", "flower"])
def test_the_readme_ratios_are_the_tables(scenario):
    """The sentence under the table: the EKF's advantage over odometry in median."""
    rows = {label: cells for s, label, cells in _readme_rows() if s == scenario}
    ratio = float(rows["`odometry`"][0]) / float(rows["`ekf`"][0].strip("*"))
    text = " ".join((ROOT / "README.md").read_text().split())
    said = re.search(r"The EKF beats odometry by ([\d.]+)x on the eight and ([\d.]+)x on the "
                     r"flower", text)
    assert said and float(said.group(1 if scenario == "eight" else 2)) == round(ratio, 1)
