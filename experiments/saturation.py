"""A low-level step that saturates at +-12 V, with and without anti-windup (issue 12, item 6).

    python experiments/saturation.py [--out experiments/figures/saturation]

Fig. 8's setting (the nominal robot on the floor, the low-level integral LQR alone, the
closed loop's encoders), but both sides are asked for 1.3 m/s, more than the motors' no-load
rim speed at 12 V (1.12 m/s), for 2.5 s, then for 0.3 m/s. The voltage saturates during the
first step whatever the controller does; what the anti-windup changes is what follows. With
it, the integrators are held where they reproduce the limit, and the wheels leave full speed
as soon as the command drops. Without it (``IntegralLqr(..., anti_windup=False)``,
only for this comparison), the integrators keep adding the unreachable error, and the
voltage stays at the limit after the command has dropped until they have unwound. Writes
saturation.json (per run: the speed reached, the time at the limit before and after the
drop, and the settling time to 2% after it), saturation.md (the table), saturation.png and
prints the table.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

import numpy as np

from ddmr_mj.model.robot import NominalParameters, load_model
from ddmr_mj.outputs import plotting
from ddmr_mj.study.script import StudyScript, markdown_table
from ddmr_mj.study.stepresponse import step_response

HIGH, LOW, DROP, DURATION = 1.3, 0.3, 2.5, 6.0
SCHEDULE = ((0.0, (HIGH, HIGH)), (DROP, (LOW, LOW)))
#: A voltage counts as at the limit within this much of it (V).
AT_LIMIT_V = 1e-3


def measure(anti_windup: bool) -> tuple[dict, object]:
    """The figures of one run, and its StepTrace."""
    st = step_response(schedule=SCHEDULE, duration=DURATION, anti_windup=anti_windup)
    limit = NominalParameters.from_model(load_model()).voltage_limit
    v, u, t = st.v_true[:, 0], st.voltage[:, 0], st.t
    period = float(t[1] - t[0])
    before, after = t < DROP, t >= DROP
    at_limit = np.abs(u) >= limit - AT_LIMIT_V
    # After the drop: how long the voltage stays at the limit, counted from the drop.
    stuck = np.argmax(~at_limit[after]) * period if at_limit[after].any() else 0.0
    off = np.flatnonzero(np.abs(v[after] - LOW) > 0.02 * LOW)
    return ({"anti_windup": anti_windup,
             "speed_reached_mps": float(v[before].max()),
             "time_at_limit_before_drop_s": float(at_limit[before].sum() * period),
             "time_at_limit_after_drop_s": float(stuck),
             "settling_time_after_drop_s": float((off[-1] + 1) * period if len(off) else 0.0),
             "undershoot_mps": float(max(LOW - v[after].min(), 0.0))}, st)


def _plot(runs: list, path: Path) -> None:
    fig, (ax_v, ax_u) = plotting.figure(2, 1, figsize=(7.5, 5.8), sharex=True)
    for (row, st), color in zip(runs, ("#268bd2", "#cb4b16"), strict=True):
        name = "with anti-windup" if row["anti_windup"] else "without anti-windup"
        ax_v.plot(st.t, st.v_true[:, 0], color=color,
                  label=f"$V_R$, {name} (settles {row['settling_time_after_drop_s']:.2f} s "
                        "after the drop)")
        ax_u.plot(st.t, st.voltage[:, 0], color=color,
                  label=f"{name}: at the limit {row['time_at_limit_after_drop_s']:.2f} s "
                        "after the drop")
    ax_v.plot(runs[0][1].t, runs[0][1].v_cmd[:, 0], "k--", lw=1, label="$V_R^*$, command")
    ax_v.set_ylabel("wheel rim speed (m/s)")
    ax_v.legend(fontsize=8)
    ax_v.set_title("A step beyond the motors' reach: the voltage saturates, the integrators "
                   "are held", fontsize=10)
    ax_u.axhline(12.0, color="k", lw=0.8, ls=":")
    ax_u.set_ylabel("front-right motor voltage (V)")
    ax_u.set_xlabel("time (s)")
    ax_u.legend(fontsize=8, loc="center right")
    plotting.save(fig, path)


STUDY = StudyScript("saturation", __doc__, threads=False)


def _main(argv: list[str] | None = None) -> None:
    args = STUDY.parser().parse_args(argv)
    STUDY.check(args)
    runs = [measure(aw) for aw in (True, False)]
    rows = [r for r, _ in runs]
    keys = [k for k in rows[0] if k != "anti_windup"]
    table = markdown_table(["", *keys], [
        ["with anti-windup" if r["anti_windup"] else "without anti-windup",
         *(f"{r[k]:.3f}" for k in keys)] for r in rows])
    STUDY.publish(args, {"schedule": [list(map(float, (t, *v))) for t, v in SCHEDULE],
                         "rows": rows}, table, lambda png: _plot(runs, png))


def main(argv: list[str] | None = None) -> int:
    return exits.run_main(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
