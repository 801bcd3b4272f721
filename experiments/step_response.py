"""Reproduce the paper's Fig. 8: wheel-velocity steps under the low-level integral LQR.

    python experiments/step_response.py [--out experiments/figures]

Drives the nominal robot on the floor: both sides 0 -> 0.14 m/s at t = 0, then a turning
step (R 0.24, L 0.04 m/s) at t = 2.5 s. Writes step_response.png (velocities and the four
motor voltages) and step_response.json (overshoot, rise, settling, steady-state error and
largest voltage per step and side), step_response.md (the table), step_response.rrd (the
same, for the Rerun viewer), and prints the table.
"""

from __future__ import annotations

import sys

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

from ddmr_mj.model.robot import NominalParameters, RobotIndex, load_model
from ddmr_mj.outputs import plotting, recording
from ddmr_mj.study.metrics import step_metrics
from ddmr_mj.study.script import StudyScript, markdown_table
from ddmr_mj.study.stepresponse import step_response

STUDY = StudyScript("step_response", __doc__, threads=False, out="experiments/figures")


def _table(metrics: list[dict]) -> str:
    """The figures on the 50 ms centred mean of the true wheel speed, raw 10 ms ones in []."""
    return ("Figures on the 50 ms centred mean of the true wheel speed; the raw 10 ms "
            "samples' in [].\n\n" + markdown_table(
                ["step", "side", "from (m/s)", "to (m/s)", "overshoot (%)", "rise (s)",
                 "settling (s)", "steady-state error (%)", "largest voltage (V)"],
                [[m["step"], m["side"], f"{m['from_mps']:.2f}", f"{m['to_mps']:.2f}",
                  f"{m['overshoot_percent']:.2f} [{m['raw']['overshoot_percent']:.2f}]",
                  f"{m['rise_time_s']:.3f}",
                  f"{m['settling_time_s']:.3f} [{m['raw']['settling_time_s']:.3f}]",
                  f"{m['steady_state_error_percent']:.3f}", f"{m['max_abs_voltage_v']:.2f}"]
                 for m in metrics]))


def _main(argv: list[str] | None = None) -> None:
    args = STUDY.parser().parse_args(argv)
    STUDY.check(args)  # before the work, not after it
    st = step_response()
    metrics = step_metrics(st)
    fig, (ax_v, ax_u) = plotting.figure(2, 1, figsize=(7, 5.5), sharex=True)
    for side, name, color in ((0, "right", "#268bd2"), (1, "left", "#cb4b16")):
        ax_v.plot(st.t, st.v_true[:, side], color=color,
                  label=f"$V_{name[0].upper()}$, true (side mean, 10 ms)")
        ax_v.plot(st.t, st.v_cmd[:, side], "--", color=color, lw=1,
                  label=f"$V_{name[0].upper()}^*$, command")
    ax_v.set_ylabel("wheel rim speed (m/s)")
    plotting.legend_outside(ax_v)
    ax_v.set_title("Fig. 8 in MuJoCo: low-level integral LQR, nominal robot on the floor")
    idx = RobotIndex.from_model(load_model())
    for side, name, color in ((idx.right[0], "right", "#268bd2"),
                              (idx.left[0], "left", "#cb4b16")):
        ax_u.plot(st.t, st.voltage[:, side], color=color, label=f"{name} side (front = rear)")
    ax_u.axhline(12, color="k", lw=0.8, ls=":", label="±12 V limit")
    ax_u.axhline(-12, color="k", lw=0.8, ls=":")
    ax_u.set_ylabel("motor voltage (V)")
    ax_u.set_xlabel("time (s)")
    plotting.legend_outside(ax_u)
    STUDY.publish(args, metrics, _table(metrics), lambda png: plotting.save(fig, png))
    out = recording.Output(args.out / "step_response.rrd", layout=recording.step_blueprint())
    model = load_model()
    recording.Recorder(out.rec, model, NominalParameters.from_model(model),
                       {"scenario": "step (Fig. 8)"}).send_step(st)
    out.close()


def main(argv: list[str] | None = None) -> int:
    return exits.run_main(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
