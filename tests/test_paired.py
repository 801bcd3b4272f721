"""The paired bootstrap of two studies' robots: the interval covers what it should, pairs
by seed, and leaves out a robot that diverged in either study."""

import numpy as np
import pytest

from ddmr_mj.study.metrics import bootstrap_interval, paired_ratio


def test_the_interval_holds_the_statistic_and_shrinks_with_more_robots():
    """A median's 95% interval contains the median; with 16 times the robots it is about 4
    times narrower (measured 3.9 to 4.1 over seeds; bound 2.5 to 6); the same rng seed gives
    the same bits."""
    rng = np.random.default_rng(11)
    small, large = rng.lognormal(size=64), rng.lognormal(size=1024)
    m, lo, hi = bootstrap_interval(small, np.random.default_rng(0))
    assert lo <= m <= hi and m == np.median(small)
    _, lo2, hi2 = bootstrap_interval(large, np.random.default_rng(0))
    assert 2.5 < (hi - lo) / (hi2 - lo2) < 6
    assert bootstrap_interval(small, np.random.default_rng(5)) == \
        bootstrap_interval(small, np.random.default_rng(5))
    with pytest.raises(ValueError):
        bootstrap_interval(small[:1], np.random.default_rng(0))


def test_a_paired_ratio_pairs_by_seed_and_only_over_robots_in_both():
    """b is a times 1.1 robot by robot, listed in another order, with one robot only in a
    (diverged in b) whose value would move the median: the ratio is 1.1 exactly with a
    degenerate interval, over the robots in both. Unpaired, the same values have a wide
    spread: the pairing is what narrows it."""
    rng = np.random.default_rng(2)
    a = {s: float(v) for s, v in enumerate(rng.lognormal(size=50))}
    b = {s: 1.1 * a[s] for s in reversed(range(50)) if s != 7}
    a[7] = 1e9
    m, lo, hi, n = paired_ratio(b, a, np.random.default_rng(0))
    assert n == 49 and m == pytest.approx(1.1, rel=1e-12)
    assert lo == pytest.approx(1.1, rel=1e-12) and hi == pytest.approx(1.1, rel=1e-12)
    shuffled = dict(zip(sorted(b), rng.permutation(list(b.values())), strict=True))
    _, lo_u, hi_u, _ = paired_ratio(shuffled, a, np.random.default_rng(0))
    assert hi_u - lo_u > 0.3


def test_every_robot_can_be_drawn_and_the_interval_is_the_central_95_percent():
    """Drawn with replacement, each of n robots is in a resample with probability
    1 - (1 - 1/n)^n (0.67 for 5 robots), far above 2.5%: so the interval of the maximum
    reaches the largest robot's value, and that of the minimum the smallest's. And the
    interval is the central 95% of the resampled statistic: for the mean of 1000 normal
    values its half width is 1.96 standard errors (measured 0.981 to 1.021 of it over 40
    seeds; bound 6%; the central 90% would give 0.84)."""
    five = np.array([3.0, 1.0, 4.0, 1.5, 9.0])
    assert bootstrap_interval(five, np.random.default_rng(0), stat=np.max)[2] == 9.0
    assert bootstrap_interval(five, np.random.default_rng(0), stat=np.min)[1] == 1.0
    v = np.random.default_rng(100).standard_normal(1000)
    m, lo, hi = bootstrap_interval(v, np.random.default_rng(0), resamples=10000,
                                   stat=np.mean)
    se = v.std(ddof=1) / np.sqrt(len(v))
    assert (hi - lo) / 2 == pytest.approx(1.959964 * se, rel=0.06)
    assert abs((lo + hi) / 2 - m) < 0.1 * se


def test_a_paired_ratio_is_the_median_of_each_robots_ratio_not_a_ratio_of_medians():
    """Robots whose ratio and whose figures are ordered differently: the median of the
    per-robot ratios (1.5 here) is not the ratio of the two medians (2.0); the paired
    ratio is the first, and its interval is that of the same statistic."""
    a = {0: 1.0, 1: 2.0, 2: 4.0, 3: 8.0, 4: 16.0}
    b = {0: 4.0, 1: 3.0, 2: 8.0, 3: 12.0, 4: 8.0}  # ratios 4, 1.5, 2, 1.5, 0.5
    ratios = [b[s] / a[s] for s in a]
    assert np.median(ratios) == 1.5 and np.median(list(b.values())) / np.median(
        list(a.values())) == 2.0
    m, lo, hi, n = paired_ratio(b, a, np.random.default_rng(0))
    assert (m, n) == (1.5, 5)
    _, lo2, hi2 = bootstrap_interval(np.array([[a[s], b[s]] for s in a]),
                                     np.random.default_rng(0),
                                     stat=lambda p: np.median(p[:, 1] / p[:, 0]))
    assert (lo, hi) == (lo2, hi2)


def test_the_script_compares_b_s_own_estimator_when_asked(tmp_path):
    """experiments/paired.py --estimator-b: B's rows of another estimator (a variant filter
    on the same robots) are paired with A's by seed; without it B is read with A's
    estimator and a study without it is one line and exit 2."""
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "experiments" / "paired.py"
    head = "seed,estimator,status,rms_position_error_m\n"
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text(head + "".join(f"{s},ekf,ok,{0.01 * (s + 1)}\n" for s in range(8)))
    b.write_text(head + "".join(f"{s},ekf-yaw-lag,ok,{0.005 * (s + 1)}\n" for s in range(8)))
    done = subprocess.run([sys.executable, str(script), str(a), str(b), "--estimator-b",
                           "ekf-yaw-lag", "--resamples", "200"], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "paired B / A: median 0.5000 [0.5000, 0.5000]" in done.stdout
    done = subprocess.run([sys.executable, str(script), str(a), str(b), "--resamples", "200"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "has no rows of estimator 'ekf'" in done.stderr
