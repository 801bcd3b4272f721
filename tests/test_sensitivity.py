"""Global sensitivity (Sobol, SALib) and the sweeps' resumption (issue 12, item 5)."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from ddmr_mj.core import exits
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.study import executors as engines
from ddmr_mj.study import sobol

REPO = Path(__file__).resolve().parent.parent


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name, REPO / "experiments" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_indices_of_a_linear_function_are_recovered():
    """y = sum a_i x_i with independent uniform x_i: S1_i = ST_i = a_i^2 var_i / sum over j
    (by hand: 1/12, 16/12, 1/12 of 18/12 for a = 1, 2, 0.5 on widths 1, 2, 2; a fourth
    input that y ignores has 0). Measured with N = 1024: every index within 0.012 of the
    truth; bound 0.03."""
    prob = sobol.problem(["a", "b", "c", "unused"], [(0, 1), (0, 2), (-1, 1), (5, 6)])
    x, _ = sobol.design(prob, 1024, seed=3)
    assert x.shape == (1024 * 6, 4)
    y = 1.0 * x[:, 0] + 2.0 * x[:, 1] + 0.5 * x[:, 2]
    got = sobol.indices(prob, y, seed=3)
    truth = {"a": 1 / 18, "b": 16 / 18, "c": 1 / 18, "unused": 0.0}
    for name, value in truth.items():
        assert got[name]["S1"] == pytest.approx(value, abs=0.03), name
        assert got[name]["ST"] == pytest.approx(value, abs=0.03), name
        assert 0 <= got[name]["ST_conf"] < 0.1


def test_the_ishigami_functions_first_order_and_total_indices_are_told_apart():
    """An additive function has S1 = ST; Ishigami's (a = 7, b = 0.1) has interactions:
    analytically S1 = 0.3139, 0.4424, 0 and ST = 0.5576, 0.4424, 0.2437 (Saltelli et al.
    2008). Measured with N = 1024: within 0.0084 of each; bound 0.03."""
    prob = sobol.problem(["x1", "x2", "x3"], [(-np.pi, np.pi)] * 3)
    x, _ = sobol.design(prob, 1024, seed=3)
    y = np.sin(x[:, 0]) + 7 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])
    got = sobol.indices(prob, y, seed=3)
    for name, s1, st in (("x1", 0.3139, 0.5576), ("x2", 0.4424, 0.4424),
                         ("x3", 0.0, 0.2437)):
        assert got[name]["S1"] == pytest.approx(s1, abs=0.03), name
        assert got[name]["ST"] == pytest.approx(st, abs=0.03), name


def test_the_confidence_half_widths_are_95_percent_ones():
    """Survivor S08 (eleventh set): the half-widths at 90%, called 95%. SALib's half-width
    is the normal quantile of the level times the bootstrap's spread: from the same
    resamples (the seed ``indices`` gives SALib, seed + 1) at the 50% level, every one is
    z(0.975) / z(0.75) = 2.906 times smaller (2.440 for 90%)."""
    from SALib.analyze import sobol as salib
    from scipy import stats

    prob = sobol.problem(["a", "b", "c"], [(0, 1), (0, 2), (-1, 1)])
    x, _ = sobol.design(prob, 64, seed=5)
    y = 1.0 * x[:, 0] + 2.0 * x[:, 1] + 0.5 * x[:, 2] * x[:, 0]
    got = sobol.indices(prob, y, seed=5)
    half = salib.analyze(prob, y, calc_second_order=False, num_resamples=200,
                         conf_level=0.5, seed=6)
    ratio = stats.norm.ppf(0.975) / stats.norm.ppf(0.75)
    for i, name in enumerate(prob["names"]):
        assert got[name]["S1_conf"] == pytest.approx(ratio * half["S1_conf"][i], rel=1e-9)
        assert got[name]["ST_conf"] == pytest.approx(ratio * half["ST_conf"][i], rel=1e-9)


def test_the_design_gives_a_base_sample_and_its_mixed_rows_one_noise_seed():
    """SALib's rows come in blocks A_j, AB_1 .. AB_D, B_j: each AB_i is A with column i
    from B, and the noise seed (an input that is never swapped) is A's for A and the AB
    rows, and its own for B."""
    prob = sobol.problem(["p", "q", "r"], [(0, 1), (0, 1), (0, 1)])
    x, seeds = sobol.design(prob, 4, seed=0)
    for j in range(4):
        a, b = x[5 * j], x[5 * j + 4]
        for i in range(3):
            expect = a.copy()
            expect[i] = b[i]
            np.testing.assert_array_equal(x[5 * j + 1 + i], expect)
        assert seeds[5 * j: 5 * j + 5] == [j, j, j, j, 4 + j]
    with pytest.raises(ValueError, match="power of two"):
        sobol.design(prob, 6)
    with pytest.raises(ValueError, match="non-finite"):
        sobol.indices(prob, np.r_[np.zeros(19), np.nan])


def _short(module, monkeypatch, seconds=1.0):
    """The script's runs cut to ``seconds`` of the eight (the logic, not the physics)."""
    base = module._base
    monkeypatch.setattr(module, "_base",
                        lambda est: base(est).__class__(**{**base(est).__dict__,
                                                           "duration": seconds}))


def test_a_sobol_run_killed_after_its_first_chunk_resumes_to_the_same_bytes(
        tmp_path, monkeypatch):
    sob = _script("sobol")
    _short(sob, monkeypatch)
    whole = tmp_path / "whole"
    assert sob.main(["--n", "2", "--chunk", "9", "--out", str(whole), "--quiet"]) == 0
    calls = []
    real = engines.run_chunk

    def dies_after_one(*task):
        calls.append(task[3])
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*task)

    monkeypatch.setattr(engines, "run_chunk", dies_after_one)
    cut = tmp_path / "cut"
    assert sob.main(["--n", "2", "--chunk", "9", "--out", str(cut), "--quiet"]) == \
        exits.INTERRUPTED
    assert len(list((tmp_path / "cut.chunks").glob("*.npz"))) == 1
    # Without --resume the kept chunks refuse; with it only the three missing chunks run.
    assert sob.main(["--n", "2", "--chunk", "9", "--out", str(cut), "--quiet"]) == exits.USAGE
    calls.clear()
    monkeypatch.setattr(engines, "run_chunk", real)
    monkeypatch.setattr(engines, "run_chunk", lambda *t: (calls.append(t[3]), real(*t))[1])
    assert sob.main(["--n", "2", "--chunk", "9", "--out", str(cut), "--quiet",
                     "--resume"]) == 0
    assert len(calls) == 3
    assert (cut / "sobol.json").read_bytes() == (whole / "sobol.json").read_bytes()
    assert not (tmp_path / "cut.chunks").exists()  # whole: the chunks are gone
    # A changed option refuses to resume, in one line.
    monkeypatch.setattr(engines, "run_chunk", dies_after_one)
    calls.clear()
    sob.main(["--n", "2", "--chunk", "9", "--out", str(cut), "--quiet"])
    assert sob.main(["--n", "2", "--chunk", "18", "--out", str(cut), "--quiet",
                     "--resume"]) == exits.USAGE


def test_a_sensitivity_sweep_resumes_without_running_its_finished_points(
        tmp_path, monkeypatch):
    sens = _script("sensitivity")
    monkeypatch.setattr(sens, "DIMENSIONS", {k: sens.DIMENSIONS[k]
                                             for k in ("mass", "gyro_scale")})
    ran = []

    def point(est, dim, v, runs, threads):
        ran.append((est, dim, v))
        if len(ran) == 4 and fail[0]:
            raise KeyboardInterrupt
        return {"median_cm": len(est) + v, "p95_cm": 2 * v + runs}

    monkeypatch.setattr(sens, "_point", point)
    monkeypatch.setattr(sens, "_plot", lambda *a: None)
    fail = [False]
    assert sens.main(["--runs", "2", "--out", str(tmp_path / "whole"), "--quiet"]) == 0
    every = list(ran)
    ran.clear()
    fail[0] = True
    assert sens.main(["--runs", "2", "--out", str(tmp_path / "cut"), "--quiet"]) == \
        exits.INTERRUPTED
    fail[0] = False
    ran.clear()
    assert sens.main(["--runs", "3", "--out", str(tmp_path / "cut"), "--quiet",
                      "--resume"]) == exits.USAGE  # another sweep's points
    assert sens.main(["--runs", "2", "--out", str(tmp_path / "cut"), "--quiet",
                      "--resume"]) == 0
    assert ran == every[3:]  # the three finished points were not run again
    assert json.loads((tmp_path / "cut" / "sensitivity.json").read_text()) == \
        json.loads((tmp_path / "whole" / "sensitivity.json").read_text())


def test_a_growth_study_resumes_without_running_its_finished_lap_counts(
        tmp_path, monkeypatch):
    growth = _script("growth")
    ran = []

    def study(scenario, runs, estimators, laps, threads, base):
        assert base == RunConfig()  # the defaults (the MPU-6050, the extended ranges)
        ran.append(laps)
        if laps == 3 and fail[0]:
            raise KeyboardInterrupt
        return laps, None, {e: 1.0 for e in estimators}

    def summarise(laps, _traces):
        fig = {"median": 0.01 * laps, "p95": 0.02 * laps}
        return {e: {"runs": 2, "diverged": 0,
                    "figures": {"rms_position_error_m": fig, "final_position_error_m": fig}}
                for e in growth.ESTIMATORS_RUN}

    monkeypatch.setattr(growth, "study", study)
    monkeypatch.setattr(growth, "summarise", summarise)
    monkeypatch.setattr(growth, "_plot", lambda *a: None)
    fail = [False]
    args = ["--runs", "2", "--laps", "4", "--quiet", "--out"]
    assert growth.main([*args, str(tmp_path / "whole")]) == 0
    fail[0] = True
    assert growth.main([*args, str(tmp_path / "cut")]) == exits.INTERRUPTED
    fail[0] = False
    ran.clear()
    assert growth.main([*args, str(tmp_path / "cut"), "--resume"]) == 0
    assert ran == [3, 4]  # laps 1 and 2 were kept
    assert (tmp_path / "cut" / "growth.json").read_bytes() == \
        (tmp_path / "whole" / "growth.json").read_bytes()
    assert not (tmp_path / "cut.chunks").exists()
