"""Figures of a run: tracking, NEES consistency, and the wheel-velocity step figures.

Each reads arrays (a :class:`~ddmr_mj.core.trace.Trace`, a
:class:`~ddmr_mj.study.stepresponse.StepTrace`) and returns numbers; nothing here runs a
simulation.
"""

from __future__ import annotations

import numpy as np

from ddmr_mj.core.kinematics import wrap_angle
from ddmr_mj.core.numbers import chi2_ppf
from ddmr_mj.core.trace import Trace


def tracking_metrics(trace: Trace) -> dict[str, np.ndarray]:
    """Per-robot figures over the whole run (arrays of shape (n,))."""
    ref = trace.ref_pose[:, : trace.true_pose.shape[1]]
    err = np.hypot(*(trace.true_pose[..., :2] - ref[..., :2]).transpose(2, 0, 1))
    head = wrap_angle(trace.true_pose[..., 2] - ref[..., 2])
    est_err = np.hypot(*(trace.est_pose[..., :2] - trace.true_pose[..., :2]).transpose(2, 0, 1))
    return {
        "rms_position_error_m": np.sqrt(np.mean(err**2, axis=1)),
        "max_position_error_m": np.max(err, axis=1),
        "final_position_error_m": err[:, -1],
        "rms_heading_error_rad": np.sqrt(np.mean(head**2, axis=1)),
        "rms_estimation_error_m": np.sqrt(np.mean(est_err**2, axis=1)),
        "mean_belief": np.mean(trace.belief, axis=1),
        "min_belief": np.min(trace.belief, axis=1),
        "max_abs_voltage_v": (np.max(np.abs(trace.voltage), axis=(1, 2))
                              if trace.voltage.shape[1] else np.zeros(len(err))),
        **position_belief(trace),
        # Readings the estimator's innovation gates rejected (:mod:`ddmr_mj.estimation.gates`).
        "gated_gyro_steps": np.sum(trace.gated[..., 0], axis=1).astype(float),
        "gated_accel_steps": np.sum(trace.gated[..., 1], axis=1).astype(float),
    }


#: Probability that a 2-D Gaussian error lies inside its 3-sigma (Mahalanobis 3) ellipse.
COVERAGE_3SIGMA_EXPECTED = 1.0 - float(np.exp(-4.5))


def position_belief(trace: Trace) -> dict[str, np.ndarray]:
    """What the filter's position covariance says, per robot, over samples 1..n:

    ``mean_position_std_mm``, the mean of the largest standard deviation of the position
    (the square root of the position block's larger eigenvalue) in mm, and ``coverage_3sigma``,
    the fraction of samples whose true position lies inside the 3-sigma ellipse (for a
    consistent filter, :data:`COVERAGE_3SIGMA_EXPECTED` = 0.989). Where the covariance is
    zero (the truth estimator), a sample is covered if its error is zero. And
    ``mean_one_minus_belief``, the mean of ``1 - bel = sqrt(det P)`` (eq. 31), computed as
    such rather than as one minus a number that rounds to 1.
    """
    e = trace.est_pose[:, 1:, :2] - trace.true_pose[:, 1:, :2]
    p = trace.p_pose[:, 1:, :2, :2]
    a, b, c = p[..., 0, 0], p[..., 0, 1], p[..., 1, 1]
    lam = 0.5 * (a + c) + np.sqrt((0.5 * (a - c)) ** 2 + b * b)
    det = a * c - b * b
    ex, ey = e[..., 0], e[..., 1]
    quad = c * ex * ex - 2.0 * b * ex * ey + a * ey * ey  # e' adj(P) e = det * e' P^-1 e
    with np.errstate(divide="ignore", invalid="ignore"):
        inside = np.where(det > 0, quad <= 9.0 * det, (ex == 0) & (ey == 0))
    root_det = np.sqrt(np.maximum(np.linalg.det(trace.p_pose[:, 1:]), 0.0))
    return {"mean_position_std_mm": 1e3 * np.mean(np.sqrt(np.maximum(lam, 0.0)), axis=1),
            "coverage_3sigma": np.mean(inside, axis=1),
            "mean_one_minus_belief": np.mean(root_det, axis=1)}


def nees(trace: Trace) -> np.ndarray:
    """Normalised estimation error squared of the pose, ``(n, n_hl)`` (samples 1..n_hl)."""
    e = trace.est_pose[:, 1:] - trace.true_pose[:, 1:]
    e[..., 2] = wrap_angle(e[..., 2])
    p = trace.p_pose[:, 1:]
    sol = np.linalg.solve(p, e[..., None])[..., 0]
    return np.einsum("...i,...i->...", e, sol)


def nees_components(trace: Trace) -> tuple[np.ndarray, np.ndarray]:
    """Position-only (2 dof, the position block of P) and heading-only (1 dof) NEES,
    each ``(n, n_hl)``: the two halves the pose NEES can hide by cancelling."""
    e = trace.est_pose[:, 1:] - trace.true_pose[:, 1:]
    e[..., 2] = wrap_angle(e[..., 2])
    p = trace.p_pose[:, 1:]
    exy = e[..., :2]
    sol = np.linalg.solve(p[..., :2, :2], exy[..., None])[..., 0]
    return np.einsum("...i,...i->...", exy, sol), e[..., 2] ** 2 / p[..., 2, 2]


def nees_summary(values: np.ndarray, dof: int = 3) -> dict:
    """Average NEES over runs and time with 95% chi-square bounds for ``n`` runs, ``dof``
    degrees of freedom, and the fraction of time steps whose average over the runs is
    inside them."""
    n = values.shape[0]
    per_time = values.mean(axis=0)
    lo, hi = chi2_ppf(np.array([0.025, 0.975]), dof * n) / n
    return {"average_nees": float(per_time.mean()), "dof": dof, "runs": n,
            "bounds_95": [float(lo), float(hi)],
            "fraction_of_time_within_bounds": float(np.mean((per_time >= lo) &
                                                            (per_time <= hi)))}


#: Samples of the centred moving mean the step figures are read from (5 x 10 ms = 50 ms).
STEP_SMOOTHING = 5


def centred_mean(y: np.ndarray, k: int) -> np.ndarray:
    """Centred moving mean over ``k`` samples (odd), shrinking the window at the ends."""
    if k <= 1:
        return y.copy()
    half = k // 2
    c = np.concatenate([[0.0], np.cumsum(y)])
    idx = np.arange(len(y))
    lo, hi = np.maximum(idx - half, 0), np.minimum(idx + half + 1, len(y))
    return (c[hi] - c[lo]) / (hi - lo)


def step_metrics(st, settle_band: float = 0.02,
                 smoothing: int = STEP_SMOOTHING) -> list[dict]:
    """Per step and side: overshoot (%), 10-90% rise (s), 2% settling (s), steady-state
    error (m/s, mean over the last 0.5 s before the next step), largest |voltage| (V).

    The response is the side-mean true wheel speed over each 10 ms period, stamped at the
    period's midpoint, read through a centred ``smoothing``-sample mean (50 ms): the sliding
    tyres add chatter, two thirds of its power above 10 Hz, that a 2.4 Hz loop does not
    act on. The same figures on the raw samples are returned under ``raw``.
    """
    out = step_metrics_of(st, st.v_true, settle_band, smoothing)
    raw = step_metrics_of(st, st.v_true, settle_band, 1)
    for m, r in zip(out, raw, strict=True):
        m["raw"] = {k: r[k] for k in ("overshoot_percent", "rise_time_s", "settling_time_s",
                                      "steady_state_error_mps")}
    return out


def step_metrics_of(st, response: np.ndarray, settle_band: float,
                    smoothing: int) -> list[dict]:
    times = [s[0] for s in st.schedule] + [st.t[-1] + (st.t[1] - st.t[0])]
    prev = np.zeros(2)
    out = []
    tm = st.t + 0.5 * (st.t[1] - st.t[0])
    for i, (t0, cmd) in enumerate(st.schedule):
        sel = (st.t >= t0) & (st.t < times[i + 1])
        for side, name in enumerate(("right", "left")):
            target, start = cmd[side], prev[side]
            delta = target - start
            y = centred_mean(response[sel, side], smoothing)
            tt = tm[sel] - t0
            sgn = np.sign(delta)
            rel = (y - start) * sgn / abs(delta)
            overshoot = max(0.0, float(np.max(rel) - 1.0)) * 100.0
            t10 = float(tt[np.argmax(rel >= 0.1)])
            t90 = float(tt[np.argmax(rel >= 0.9)])
            outside = np.flatnonzero(np.abs(rel - 1.0) > settle_band)
            settling = float(tt[outside[-1] + 1]) if outside.size and outside[-1] + 1 < len(tt) \
                else (0.0 if not outside.size else float("inf"))
            tail = tt >= tt[-1] - 0.5
            sse = float(abs(np.mean(y[tail]) - target))
            out.append({
                "step": i, "side": name, "from_mps": float(start), "to_mps": float(target),
                "overshoot_percent": overshoot, "rise_time_s": t90 - t10,
                "settling_time_s": settling, "steady_state_error_mps": sse,
                "steady_state_error_percent": 100.0 * sse / abs(delta),
                "max_abs_voltage_v": float(np.max(np.abs(st.voltage[sel]))),
            })
        prev = np.array(cmd, dtype=float)
    return out


def bootstrap_interval(values: np.ndarray, rng: np.random.Generator, resamples: int = 2000,
                       stat=np.median) -> tuple[float, float, float]:
    """``stat`` of ``values`` (robots on axis 0; an (n, 2) array resamples pairs together)
    and its 95% percentile-bootstrap interval, the robots drawn from ``rng``."""
    values = np.asarray(values, dtype=float)
    if len(values) < 2 or resamples < 1:
        raise ValueError("a bootstrap needs two robots or more and one resample or more")
    idx = rng.integers(0, len(values), size=(resamples, len(values)))
    boot = np.array([stat(values[i]) for i in idx])
    return float(stat(values)), *map(float, np.percentile(boot, [2.5, 97.5]))


def paired_ratio(b: dict, a: dict, rng: np.random.Generator,
                 resamples: int = 2000) -> tuple[float, float, float, int]:
    """The median over robots of ``b[seed] / a[seed]`` (each a figure per seed of the
    robots that did not diverge), over the seeds in both, with its paired 95% bootstrap
    interval, and how many robots it is over."""
    seeds = sorted(set(a) & set(b))
    pairs = np.array([[a[s], b[s]] for s in seeds], dtype=float).reshape(-1, 2)
    m, lo, hi = bootstrap_interval(pairs, rng, resamples,
                                   lambda p: np.median(p[:, 1] / p[:, 0]))
    return m, lo, hi, len(seeds)
