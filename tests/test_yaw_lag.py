"""The chassis's yaw lag behind its wheels: its identification, its model and what it buys."""

import numpy as np
import pytest

from ddmr_mj.core.numbers import ScalarOps
from ddmr_mj.estimation import NavModel
from ddmr_mj.model import yawlag
from ddmr_mj.sensing.sensors import SensorConfig

#: Weaves the calibration never drove: (forward speed m/s, yaw-rate amplitude rad/s, Hz).
HELD_OUT = ((0.08, 1.0, 0.7), (0.12, 0.6, 0.35), (0.0, 0.9, 0.8))


@pytest.mark.parametrize("weave", HELD_OUT, ids=["forward-fast", "forward-slow", "in-place"])
def test_the_identified_lag_predicts_the_yaw_slip_of_weaves_it_never_drove(model, calib,
                                                                             weave):
    """On the nominal robot, the per-period yaw slip (true heading change less the wheels'
    chi-model one, its scale and offset fitted away) with the committed calibration's lag
    ``-(tau0 + tau1 |omega|) d omega`` taken off: the residual's RMS is 4.4%, 8.4% and 5.2%
    of the slip's on these weaves (measured). Bound 0.15 (about 1.8x the largest): a lag
    with the wrong sign, the wrong units (per period for per second) or no rate term leaves
    most of the slip (with tau1 = 0: about 0.6 on the fast weave)."""
    assert calib.yaw_lag > 0 and calib.yaw_lag_per_rate > 0
    lag = calib.effective_half_track
    slip, dth, omega, d_omega = yawlag._columns(yawlag.weave_rows(model, *weave, lag), lag,
                                                0.02)

    def residual_rms(s):
        a = np.stack([dth, np.ones(len(s))], axis=1)
        return np.sqrt(np.mean((s - a @ np.linalg.lstsq(a, s, rcond=None)[0]) ** 2))

    modelled = -(calib.yaw_lag + calib.yaw_lag_per_rate * np.abs(omega)) * d_omega
    assert residual_rms(slip - modelled) < 0.15 * residual_rms(slip)


def test_the_prediction_takes_the_lag_off_the_wheels_heading_change(params, calib):
    """The filters' heading increment is the wheels' ``u = k (dR' - dL) / (2 L_eff)`` plus
    ``tau (omega - u / Ts)``, with ``tau = tau0 + tau1 |omega|`` at the prior's yaw rate
    omega; the new yaw rate is the increment over Ts; the other filters' model has none;
    and its own noise, ``dev |c|``, adds to the yaw slip's standard deviation."""
    off = NavModel.build(params, calib, SensorConfig(), 0.02)
    nav = off.with_yaw_lag()
    tau0, tau1, dev = nav.yaw_lag
    assert (tau0, tau1) == (calib.yaw_lag, calib.yaw_lag_per_rate) and dev > 0
    x = np.zeros(11)
    x[5], x[6], x[3] = 1.0, 1.01, -0.6  # turning right the period before
    dr, dl = 0.004, 0.001
    u = 1.01 * (dr - dl) / (2 * nav.half_track)
    tau = tau0 + tau1 * 0.6
    want = u + tau * (-0.6 - u / 0.02)
    assert off.yaw_lag == (0.0, 0.0, 0.0) and not off.lagged
    got, plain = nav.motion(x, dr, dl, ops=ScalarOps), off.motion(x, dr, dl, ops=ScalarOps)
    assert got[2] == pytest.approx(want, rel=1e-12) and plain[2] == pytest.approx(u, rel=1e-12)
    assert got[3] == pytest.approx(want / 0.02, rel=1e-12)
    _, g = nav.jacobians(ScalarOps, x, dr, dl)
    q_lag = nav.process_noise(ScalarOps, x, dr, dl, g)
    _, g_off = off.jacobians(ScalarOps, x, dr, dl)
    slip = nav.slip_rel * abs(want) + nav.slip_floor  # chi's deviation on the increment
    # theta's own variance: the encoders' part (the same in both, for G's dth/dR scaled by
    # the lag's 1 - tau / Ts) and the slip's: (slip + dev |c|)^2 against slip^2.
    b = 1.0 - tau / 0.02
    enc = nav.enc_var * (g_off[2, 0] ** 2 + g_off[2, 1] ** 2)
    assert q_lag[2, 2] == pytest.approx(b * b * enc + (slip + dev * abs(want - u)) ** 2,
                                        rel=1e-9)


@pytest.mark.xdist_group("flower")
def test_the_lag_lowers_the_gyros_nis_on_the_flower():
    """The flower's petal tips change the curvature fastest: without the lag the gyro's
    innovations are correlated from one period to the next and its NIS far above 1. On 32
    robots (seeds 100000 on, MPU-6050) the gyro NIS averaged 3.45 with ``ekf`` and 1.72
    with ``ekf-yaw-lag``, the lag-1 autocorrelation 0.70 and 0.52. Here 4 of those robots:
    the NIS with the lag below 0.75 times the NIS without (measured 0.50 over 32)."""
    from ddmr_mj.api import run_batch

    nis = {}
    for name in ("ekf-yaw-lag", "ekf"):
        res = run_batch("flower", seeds=range(100000, 100004), perturb=True, estimator=name)
        nis[name] = float(np.nanmean(res.trace.nis[..., 0]))
    assert nis["ekf-yaw-lag"] < 0.75 * nis["ekf"], nis
