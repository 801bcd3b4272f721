"""Does the filter believe what its errors say? Per-robot consistency, and the warning.

For a consistent filter each normalised square has the mean of its degrees of freedom:
the NIS of each sensor's innovation (1 dof; no truth needed), and, where the truth is
known, the NEES of the pose (3 dof), of its position (2) and of its heading (1). Over a
run, a robot's averages are read against that mean with a tolerance of
:data:`TOLERANCE` times (the factor the estimator issue's acceptance uses): an average
above ``TOLERANCE * dof`` means the filter is **overconfident** (its covariance is too
small for its errors: its updates trust readings too much, and its gates and ellipses
mislead), one below ``dof / TOLERANCE`` that it is **conservative** (reported, never
warned about: it loses accuracy, not honesty). A run of a few hundred steps has its
averages spread by chance too; the limits are widened to the 99.9% chi-square band of
the average NIS of that many steps where that is wider (it is, below about 60 steps).

A consistent filter's normalised innovations ``y / sqrt(S)`` are also **white**: each
sensor's are uncorrelated from one step to the next (Bar-Shalom, Li and Kirubarajan 2001,
section 5.4.2). :func:`autocorrelation` measures it per robot, :func:`whiteness` over a
study: a model error that persists over several steps (an unmodelled slip, a wrong noise
in a turn) shows as a positive autocorrelation even where the NIS averages 1.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ddmr_mj.core.numbers import chi2_ppf
from ddmr_mj.core.trace import Trace
from ddmr_mj.estimation.gates import GATED_SENSORS
from ddmr_mj.study.metrics import nees, nees_components

#: How far a robot's average NIS or NEES may stray from its degrees of freedom.
TOLERANCE = 1.5

#: The averages checked: name -> degrees of freedom.
DOF = {"nees": 3, "nees_position": 2, "nees_heading": 1,
       **{f"nis_{s}": 1 for s in GATED_SENSORS}}
#: The lags (high-level steps) of the whiteness test; a robot's row has the first.
WHITENESS_LAGS = (1, 2, 5)
#: The normal quantile of the whiteness test's two-sided 95% band.
Z95 = 1.959963984540054
#: The per-robot columns a study adds for a filter whose covariance it checks.
COLUMNS = (*(f"mean_{k}" for k in DOF), "overconfident",
           *(f"innovation_rho1_{s}" for s in GATED_SENSORS))


def _lagged(z: np.ndarray, lag: int):
    """The sums behind the autocorrelation of each row of ``z (n, m)`` at ``lag``: the
    cross sum, the two squares' sums and the number of pairs, over the pairs where both
    ends are finite (a step without an update, or a diverged robot's, counts for none)."""
    a, b = z[:, :-lag], z[:, lag:]
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = np.where(ok, a, 0.0), np.where(ok, b, 0.0)
    return (a * b).sum(axis=1), (a * a).sum(axis=1), (b * b).sum(axis=1), ok.sum(axis=1)


def autocorrelation(z: np.ndarray, lag: int = 1) -> np.ndarray:
    """Each robot's normalised autocorrelation of ``z (n, m)`` at ``lag``:
    ``sum z_t z_{t+lag} / sqrt(sum z_t^2 sum z_{t+lag}^2)`` over its finite pairs, in
    [-1, 1]; NaN where it has fewer than two pairs. For white innovations it is about
    normal with standard deviation ``1 / sqrt(pairs)``."""
    z = np.asarray(z, dtype=float)
    if z.ndim != 2 or not 0 < lag < z.shape[1]:
        raise ValueError(f"autocorrelation needs (robots, steps) and 0 < lag < steps; got "
                         f"shape {z.shape} and lag {lag}")
    return _ratio(*_lagged(z, lag))


def _ratio(cross, sa, sb, pairs) -> np.ndarray:
    """Each row's autocorrelation from its :func:`_lagged` sums (NaN below two pairs)."""
    den = np.sqrt(sa * sb)
    good = (pairs >= 2) & (den > 0)
    return np.where(good, cross / np.where(good, den, 1.0), np.nan)


def whiteness(trace: Trace, lags=WHITENESS_LAGS) -> dict[str, dict]:
    """The whiteness test of each sensor the filter reads (its innovations finite after the
    first sample), at each lag: the ensemble autocorrelation over every robot's pairs
    (``sum`` over robots of the cross sums over the root of the squares' sums), its 95% band
    for white innovations (``+-1.96 / sqrt(pairs)``), and how many robots' own
    autocorrelation lies outside their own band (about 5% of them for white innovations)."""
    z_all = trace.innovation[:, 1:]
    out: dict[str, dict] = {}
    for i, s in enumerate(GATED_SENSORS):
        z = z_all[..., i]
        if not z.size or not np.isfinite(z).any(axis=1).all():
            continue
        per_lag = {}
        for lag in lags:
            if lag >= z.shape[1]:
                continue
            cross, sa, sb, pairs = _lagged(z, lag)
            mine = _ratio(cross, sa, sb, pairs)
            outside = np.abs(mine) > Z95 / np.sqrt(np.maximum(pairs, 1))
            den = float(np.sqrt(sa.sum() * sb.sum()))
            per_lag[str(lag)] = {
                "ensemble": float(cross.sum()) / den if den > 0 else math.nan,
                "band": float(Z95 / np.sqrt(pairs.sum())),
                "robot_median": (float(np.nanmedian(mine)) if np.isfinite(mine).any()
                                 else math.nan),
                "robots_outside_band": int(np.sum(outside & np.isfinite(mine))),
                "robots": int(np.isfinite(mine).sum())}
        out[s] = per_lag
    return out


def _upper(dof: int, steps: int) -> float:
    """The largest average of ``steps`` chi-square(``dof``) values called consistent."""
    band = float(chi2_ppf(0.9995, dof * max(steps, 1))) / max(steps, 1)
    return max(TOLERANCE * dof, band)


def per_robot(trace: Trace, truth: bool = True) -> dict[str, np.ndarray]:
    """Each robot's ``mean_<name>`` over samples 1..n (NaN where the filter has no such
    figure: a sensor it does not read, a zero covariance), and ``overconfident`` (1.0 or
    0.0): an average above its limit. ``truth=False`` checks the NIS alone."""
    n = trace.true_pose.shape[0]
    means: dict[str, np.ndarray] = {}
    nis = trace.nis[:, 1:]
    for i, s in enumerate(GATED_SENSORS):
        v = nis[..., i]
        ok = np.isfinite(v).all(axis=1)
        means[f"nis_{s}"] = np.where(ok, np.mean(np.where(np.isfinite(v), v, 0.0), axis=1),
                                     np.nan)
    if truth:
        # A sample whose covariance is not positive definite or not finite (a diverged
        # robot's, or a step the run never reached) has no NEES: its robot is not judged.
        p = trace.p_pose
        good = np.isfinite(p).all(axis=(-2, -1)) & np.isfinite(trace.est_pose).all(axis=-1)
        p = np.where(good[..., None, None], p, np.eye(3))
        good &= (np.linalg.eigvalsh(p)[..., 0] > 0)
        safe = dataclasses.replace(trace, p_pose=np.where(good[..., None, None], p, np.eye(3)),
                                   est_pose=np.where(good[..., None], trace.est_pose, 0.0))
        pose, (pos, head) = nees(safe), nees_components(safe)
        for name, v in (("nees", pose), ("nees_position", pos), ("nees_heading", head)):
            means[name] = np.where(good[:, 1:].all(axis=1), v.mean(axis=1), np.nan)
    rho = {}
    if trace.innovation is not None and trace.innovation.shape[1] > 2:
        for i, s in enumerate(GATED_SENSORS):
            rho[f"innovation_rho1_{s}"] = autocorrelation(trace.innovation[:, 1:, i], 1)
    steps = max(trace.nis.shape[1] - 1, 1)
    over = np.zeros(n, dtype=bool)
    for name, v in means.items():
        over |= np.nan_to_num(v, nan=0.0) > _upper(DOF[name], steps)
    return {**{f"mean_{k}": v for k, v in means.items()}, "overconfident": over.astype(float),
            **rho}


def warning(estimator: str, figures: dict[str, float], steps: int) -> str | None:
    """One line naming what is overconfident in one robot's ``figures`` (:func:`per_robot`
    of that robot, as floats, over ``steps`` samples), or None if nothing is."""
    if not figures.get("overconfident"):
        return None
    parts = [f"{name.replace('_', ' ')} {figures[f'mean_{name}']:.2f} ({dof} dof)"
             for name, dof in DOF.items()
             if np.isfinite(figures.get(f"mean_{name}", np.nan))
             and figures[f"mean_{name}"] > _upper(dof, steps)]
    return (f"warning: the {estimator} filter is overconfident on this run: average "
            f"{', '.join(parts) or 'NIS or NEES above its band'}, above {TOLERANCE:g} "
            "times the degrees of freedom; its covariance understates its errors")
