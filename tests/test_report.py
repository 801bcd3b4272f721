"""How the commands print their figures (:mod:`ddmr_mj.core.report`): each number where
its column says, with its unit, rounded as stated."""

from __future__ import annotations

from ddmr_mj.core import report


def test_a_run_summary_prints_each_figure_with_its_unit_and_a_belief_as_one_minus():
    """Survivor S30 (eleventh set): a belief printed as ``1 - bel`` itself (``1 - 1`` for a
    belief of 1 - 1e-7). A belief is printed as 1 minus the distance to 1, every other
    float to 4 significant digits with the unit its key's suffix names."""
    text = report.table({"rms_position_error_m": 0.0123456, "final_heading_error_rad": 0.5,
                         "max_abs_voltage_v": 11.99, "overshoot_percent": 1.5,
                         "mean_belief": 1.0 - 1e-7, "steps": 99, "estimator": "ekf"})
    rows = dict(line.split(None, 1) for line in text.splitlines())
    assert rows == {"rms_position_error_m": "0.01235 m", "final_heading_error_rad": "0.5 rad",
                    "max_abs_voltage_v": "11.99 V", "overshoot_percent": "1.5 %",
                    "mean_belief": "1 - 1e-07", "estimator": "ekf"}


def test_a_study_table_prints_each_statistic_in_its_own_column(capsys):
    """Survivor S09 (eleventh set): the p95 column printing the max. Every statistic of a
    made-up summary differs, so each column shows which one it printed (in cm)."""
    rms = {"median": 0.0111, "mean": 0.0999, "p95": 0.0222, "max": 0.0333}
    summary = {"estimators": {"ekf": {
        "figures": {"rms_position_error_m": rms},
        "nees": {"average_nees": 4.44, "bounds_95": [2.5, 3.5]},
        "nis_gyro": {"average_nees": 5.55}, "nis_accel": {"average_nees": 6.66}}}}
    report.study_table(summary)
    row = next(line for line in capsys.readouterr().out.splitlines()
               if line.split()[:1] == ["ekf"])
    assert row.replace(",", " ").split() == [
        "ekf", "1.11", "2.22", "3.33", "4.44", "[2.50", "3.50]", "5.55", "6.66"]
