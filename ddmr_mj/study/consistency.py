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
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ddmr_mj.core.trace import Trace
from ddmr_mj.estimation.gates import GATED_SENSORS
from ddmr_mj.study.metrics import nees, nees_components

#: How far a robot's average NIS or NEES may stray from its degrees of freedom.
TOLERANCE = 1.5

#: The averages checked: name -> degrees of freedom.
DOF = {"nees": 3, "nees_position": 2, "nees_heading": 1,
       **{f"nis_{s}": 1 for s in GATED_SENSORS}}
#: The per-robot columns a study adds for a filter whose covariance it checks.
COLUMNS = (*(f"mean_{k}" for k in DOF), "overconfident")


def _upper(dof: int, steps: int) -> float:
    """The largest average of ``steps`` chi-square(``dof``) values called consistent."""
    from scipy import stats  # 1 s to import: only when a run is checked

    band = float(stats.chi2.ppf(0.9995, dof * max(steps, 1))) / max(steps, 1)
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
    steps = max(trace.nis.shape[1] - 1, 1)
    over = np.zeros(n, dtype=bool)
    for name, v in means.items():
        over |= np.nan_to_num(v, nan=0.0) > _upper(DOF[name], steps)
    return {**{f"mean_{k}": v for k, v in means.items()}, "overconfident": over.astype(float)}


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
