"""MuJoCo's tyre contact against the explicit tyre: the Monte Carlo figures at 1 and 0.5 ms.

    python experiments/archive/tyre_convergence.py [--out experiments/figures/tyre]

Issue 11, item 1 (docs/ground_truth.md, "The explicit tyre"). Reads committed
``ddmr-mj montecarlo`` studies (each ``runs.csv``), pairs their robots by estimator and
seed, and writes ``tyre_convergence.md``, ``.json`` and ``.png``:

- MuJoCo's contact: 0.6's headline studies (``experiments/figures/contact/1ms``, the
  README's until 0.7) and their 0.5 ms re-runs (``contact/0.5ms``, ``contact/0.5ms-ukf``);
- the explicit tyre (``--model hbe_robocar_tyre``): ``experiments/figures/tyre/1ms`` and
  ``0.5ms`` (EKF and odometry), ``ukf-1ms`` (the UKF, the eight at 1 ms only),
  ``consider-1ms`` and ``consider-0.5ms`` (``ekf-consider``), ``ukf-consider-1ms`` and
  ``ukf-consider-0.5ms``, and MuJoCo's contact again with ``ekf-consider``
  (``contact-consider``, 1 ms only). These are 0.6.x studies under 0.6.x's names: its
  ``ekf-consider`` and ``ukf-consider`` are 0.7's ``ekf`` and ``ukf``, and its ``ekf``
  and ``ukf`` 0.7's ``ekf-scale-state`` and ``ukf-scale-state``.

For each plant, scenario and estimator: the median and 95th-percentile RMS and the median
final error at each step, the change of each from 1 to 0.5 ms, one robot's change
(median), and the robots lost (RMS over 0.5 m). The figure plots each robot's final error
at 0.5 ms against 1 ms: on a converged plant the points lie on the diagonal. Reads only
files; a second. The studies' commands are in the table's header.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

import numpy as np

from ddmr_mj.core.options import (
    OneLineParser,
    UsageError,
    atomic_write_bytes,
    atomic_write_text,
    check_writable,
)

REPO = Path(__file__).resolve().parents[2]
FIG = REPO / "experiments" / "figures"
#: (plant, studies at 1 ms, at 0.5 ms or None, scenarios): each a directory of
#: SCENARIO/runs.csv; an estimator is tabulated from the pair that holds it at both steps.
BOTH = ("eight", "flower")
STUDIES = (
    ("MuJoCo contact", FIG / "contact" / "1ms", FIG / "contact" / "0.5ms", BOTH),
    ("MuJoCo contact", FIG / "contact" / "1ms", FIG / "contact" / "0.5ms-ukf", BOTH),
    ("explicit tyre", FIG / "tyre" / "1ms", FIG / "tyre" / "0.5ms", BOTH),
    ("explicit tyre", FIG / "tyre" / "ukf-1ms", None, ("eight",)),
    ("explicit tyre", FIG / "tyre" / "consider-1ms", FIG / "tyre" / "consider-0.5ms", BOTH),
    ("explicit tyre", FIG / "tyre" / "ukf-consider-1ms", FIG / "tyre" / "ukf-consider-0.5ms",
     BOTH),
    ("MuJoCo contact", FIG / "tyre" / "contact-consider", None, BOTH),
)
SCENARIOS = BOTH
ESTIMATORS = ("odometry", "ekf", "ukf", "ekf-consider", "ukf-consider")
#: A robot whose RMS error exceeds this (m) is counted as lost.
LOST_M = 0.5


def runs(path: Path) -> dict[tuple[str, int], dict[str, float]]:
    """``(estimator, seed) -> {rms, final}`` of a study's finished robots."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        return {(r["estimator"], int(r["seed"])): {
                    "rms": float(r["rms_position_error_m"]),
                    "final": float(r["final_position_error_m"])}
                for r in rows if r["status"] == "ok"}
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror}") from None
    except (KeyError, ValueError):
        raise UsageError(f"{path} is not a montecarlo runs.csv") from None


def figures(a: dict, b: dict | None, est: str) -> dict:
    """The figures of ``est`` in study ``a`` (1 ms) and, paired by seed, ``b`` (0.5 ms)."""
    seeds = sorted(s for e, s in a if e == est and (b is None or (e, s) in b))
    out = {"robots": len(seeds)}
    for step, study in (("1ms", a), ("0.5ms", b)):
        if study is None:
            continue
        rms = np.array([study[est, s]["rms"] for s in seeds])
        final = np.array([study[est, s]["final"] for s in seeds])
        out[step] = {"median_rms_m": float(np.median(rms)),
                     "p95_rms_m": float(np.percentile(rms, 95)),
                     "median_final_m": float(np.median(final)),
                     "lost": int(np.sum(rms > LOST_M)),
                     "final_m": final.tolist()}
    if b is not None:
        one, half = out["1ms"], out["0.5ms"]
        out["change"] = {k: half[k] / one[k] - 1.0
                         for k in ("median_rms_m", "p95_rms_m", "median_final_m")}
        out["per_robot_final_change_median"] = float(np.median(np.abs(
            np.array(half["final_m"]) / np.array(one["final_m"]) - 1.0)))
    return out


def collect() -> list[dict]:
    rows = []
    for plant, at, half, scenarios in STUDIES:
        for sc in scenarios:
            a = runs(at / sc / "runs.csv")
            b = None if half is None else runs(half / sc / "runs.csv")
            for est in ESTIMATORS:
                if any(e == est for e, _ in a) and (b is None or any(e == est for e, _ in b)):
                    rows.append({"plant": plant, "scenario": sc, "estimator": est,
                                 "study": str(at.relative_to(REPO)),
                                 **figures(a, b, est)})
    return rows


def table(rows: list[dict]) -> str:
    cm = 100.0
    lines = [
        "Median and p95 RMS and median final position error (cm) over 256 perturbed robots "
        "(seeds 0-255, the defaults: MPU-6050, extended uncertainty), at 1 and 0.5 ms, and "
        "their change; one robot's change of its final error (median); robots lost (RMS "
        f"over {LOST_M:g} m). `python experiments/archive/tyre_convergence.py`. The studies: "
        "`ddmr-mj montecarlo SCENARIO --runs 256 --estimators E [--model hbe_robocar_tyre] "
        "[--physics-dt 0.0005] --out DIR`.", "",
        "| plant | scenario | estimator | median RMS 1 → 0.5 ms | p95 RMS | median final | "
        "one robot's final | lost |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        one, half, ch = r["1ms"], r.get("0.5ms"), r.get("change")

        def cell(key, one=one, half=half, ch=ch):
            if half is None:
                return f"{cm * one[key]:.2f} (1 ms only)"
            return f"{cm * one[key]:.2f} → {cm * half[key]:.2f} ({100 * ch[key]:+.2f}%)"
        per = "—" if half is None else f"{100 * r['per_robot_final_change_median']:.2g}%"
        lost = f"{one['lost']}" if half is None else f"{one['lost']} · {half['lost']}"
        lines.append(f"| {r['plant']} | {r['scenario']} | {r['estimator']} | "
                     f"{cell('median_rms_m')} | {cell('p95_rms_m')} | "
                     f"{cell('median_final_m')} | {per} | {lost} |")
    return "\n".join(lines) + "\n"


def plot(rows: list[dict]) -> bytes:
    from ddmr_mj.outputs import plotting

    fig, axes = plotting.figure(2, 2, figsize=(9.0, 8.0), sharex=True, sharey=True)
    colors = {"odometry": plotting.COLORS["odometry"], "ekf": plotting.COLORS["ekf"],
              "ukf": plotting.COLORS["ukf"], "ekf-consider": "#2a9d3a",
              "ukf-consider": "#b58900"}
    for i, sc in enumerate(SCENARIOS):
        for j, plant in enumerate(("MuJoCo contact", "explicit tyre")):
            ax = axes[i][j]
            for r in rows:
                if r["scenario"] != sc or r["plant"] != plant or "0.5ms" not in r:
                    continue
                x, y = (100 * np.array(r[k]["final_m"]) for k in ("1ms", "0.5ms"))
                ax.loglog(x, y, ".", ms=3, alpha=0.6, color=colors[r["estimator"]],
                          label=f"{r['estimator']} ({r['per_robot_final_change_median']:.2%}"
                                " per robot)")
            ax.plot([0.05, 2000], [0.05, 2000], color="0.5", lw=0.8)
            ax.set_title(f"{sc}, {plant}")
            ax.legend(loc="upper left", fontsize=8)
            if i == 1:
                ax.set_xlabel("final position error at 1 ms (cm)")
            if j == 0:
                ax.set_ylabel("final position error at 0.5 ms (cm)")
    fig.suptitle("Each robot's final error at half the step: on the diagonal when the "
                 "plant converges")
    return plotting.encode(fig)["png"]


def _main(argv: list[str] | None = None) -> None:
    p = OneLineParser(prog="python experiments/archive/tyre_convergence.py",
                      description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=FIG / "tyre")
    args = p.parse_args(argv)
    for name in ("tyre_convergence.md", "tyre_convergence.json", "tyre_convergence.png"):
        check_writable(args.out / name)
    rows = collect()
    atomic_write_text(args.out / "tyre_convergence.json", json.dumps(rows, indent=1) + "\n")
    atomic_write_text(args.out / "tyre_convergence.md", table(rows))
    atomic_write_bytes(args.out / "tyre_convergence.png", plot(rows))
    print(table(rows))


def main(argv: list[str] | None = None) -> int:
    return exits.run_main(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
