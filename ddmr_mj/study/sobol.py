"""Global (Sobol) sensitivity: Saltelli's design and the first-order and total indices.

SALib (Herman and Usher) does the sampling and the estimators; this module fixes the
layout that a robot study needs. :func:`design` returns SALib's Sobol-sequence sample of
the uncertain inputs, ``N (D + 2)`` rows in blocks of ``D + 2`` (the rows A_j, then A_j
with column i taken from B_j for each i, then B_j, SALib's order without second-order
terms), and one noise seed per row: the seeds are an input too (the sensor noise and the
disturbance stream), never swapped between A and B, so A_j and its D mixed rows share
seed ``j`` and B_j has seed ``N + j``. The noise's own share of the variance is then in
no S_i and in every S_T,i's complement.
"""

from __future__ import annotations

import numpy as np

from ddmr_mj.core.exits import UsageError


def _salib(part: str):
    try:
        return __import__(f"SALib.{part}.sobol", fromlist=["sobol"])
    except ImportError:
        raise UsageError("the Sobol indices need SALib: pip install 'ddmr_mj[studies]'"
                         ) from None


def problem(names: list[str], bounds: list[tuple[float, float]]) -> dict:
    """SALib's problem dictionary of independent uniform inputs."""
    if len(names) != len(bounds) or not names:
        raise ValueError("one (low, high) bound per input, and at least one input")
    for name, (lo, hi) in zip(names, bounds, strict=True):
        if not lo < hi:
            raise ValueError(f"input {name}: low {lo} must be below high {hi}")
    return {"num_vars": len(names), "names": list(names),
            "bounds": [[float(lo), float(hi)] for lo, hi in bounds]}


def design(prob: dict, n: int, seed: int = 0) -> tuple[np.ndarray, list[int]]:
    """``(X, seeds)``: the ``n (D + 2)`` input rows and each row's noise seed.

    ``n`` must be a power of two (Sobol sequences balance only then).
    """
    sampler = _salib("sample")
    if n < 2 or n & (n - 1):
        raise ValueError(f"the base sample size must be a power of two >= 2, got {n}")
    x = sampler.sample(prob, n, calc_second_order=False, scramble=True, seed=seed)
    d = prob["num_vars"]
    seeds = [j if k <= d else n + j for j in range(n) for k in range(d + 2)]
    return x, seeds


def indices(prob: dict, y: np.ndarray, seed: int = 0) -> dict[str, dict[str, float]]:
    """First-order ``S1`` and total ``ST`` indices of output ``y`` (one value per row of
    :func:`design`), with SALib's bootstrap 95% confidence half-widths."""
    analyzer = _salib("analyze")
    y = np.asarray(y, dtype=float)
    if y.shape != (len(y),) or len(y) % (prob["num_vars"] + 2):
        raise ValueError(f"y needs one value per row of the design, got shape {y.shape}")
    if not np.isfinite(y).all():
        raise ValueError("y has non-finite values (a diverged robot?)")
    # SALib takes a seed of 0 (falsy) for none and then draws its bootstrap from numpy's
    # global state; seed + 1 keeps every seed explicit.
    res = analyzer.analyze(prob, y, calc_second_order=False, num_resamples=200,
                           conf_level=0.95, seed=seed + 1)
    return {name: {"S1": float(res["S1"][i]), "S1_conf": float(res["S1_conf"][i]),
                   "ST": float(res["ST"][i]), "ST_conf": float(res["ST_conf"][i])}
            for i, name in enumerate(prob["names"])}
