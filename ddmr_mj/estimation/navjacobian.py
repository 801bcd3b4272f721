"""The prediction's Jacobians F = df/dX and G = df/du of :class:`~ddmr_mj.estimation.
navmodel.NavModel`, written out (each entry a float for one robot, an (n,) row for a batch).
"""

from __future__ import annotations

import functools

import numpy as np

NX = 11
# The entries of F and G that depend on the state and the inputs, in the order
# jacobians gives them; the rest are the templates' constants.
_F_ENTRIES = ((0, 2), (0, 5), (0, 6), (1, 2), (1, 5), (1, 6), (2, 6), (3, 6),
              (0, 8), (1, 8), (2, 8), (3, 8))
_F_LAG = ((0, 3), (1, 3), (2, 3), (3, 3))  # the yaw lag's: d/d omega of x, y, theta, omega
_G_ENTRIES = ((0, 0), (0, 1), (0, 2), (0, 3), (0, 4), (1, 0), (1, 1), (1, 2), (1, 3), (1, 4),
              (2, 0), (2, 1), (3, 0), (3, 1))
_F_TEMPLATE = np.eye(NX)
_F_TEMPLATE[3, 3] = 0.0
_F_TEMPLATE.flags.writeable = False


@functools.lru_cache(maxsize=16)
def _g_template(ts: float) -> np.ndarray:
    """G's constant entries at the period ``ts`` (read-only)."""
    g = np.zeros((NX, 5))
    g[2, 2] = 1.0
    g[3, 2] = 1.0 / ts
    g.flags.writeable = False
    return g


def jacobians(m, ops, n, xs, dr, dl, parts):
    """F (11 x 11) and G (11 x 5), written out; entries are floats or (n,) rows.

    The derivatives by dR are the asymmetry's ``1 + e`` times those by the corrected
    ``dR' = (1 + e) dR``, and those by ``e`` are ``dR`` times them."""
    dd, dth, lat, c, sn, _ = parts
    s, kk, e = xs[5], xs[6], xs[8]
    l2 = 2.0 * m.half_track
    ts = m.ts
    beta_t = m.sideslip / ts
    drr = dr + e * dr
    d_enc = 0.5 * (drr + dl)
    th_enc = (drr - dl) / l2

    def column(d_dd, d_mid, d_lat):
        """(d x, d y) of the chord step, from the derivatives of dD, the mid-period
        heading and the lateral slip."""
        return (d_dd * c - dd * sn * d_mid - d_lat * sn - lat * c * d_mid,
                d_dd * sn + dd * c * d_mid + d_lat * c - lat * sn * d_mid)

    lag = m.lagged
    if lag:  # d(dtheta)/du = b for the wheels' increment u, d(dtheta)/d omega = d3
        _, b, d3 = m._lag(xs, kk * th_enc)
        th_enc = b * th_enc
    x_th, y_th = column(0.0, 1.0, 0.0)
    x_s, y_s = column(d_enc, 0.0, -beta_t * d_enc * dth)
    x_k, y_k = column(0.0, 0.5 * th_enc, -beta_t * dd * th_enc)
    dth_r, dth_l = kk / l2, -1.0 * kk / l2  # d(dtheta)/d(dR'), d(dtheta)/d(dL)
    if lag:
        dth_r, dth_l = b * dth_r, b * dth_l
    x_r, y_r = column(0.5 * s, 0.5 * dth_r, -beta_t * (0.5 * s * dth + dd * dth_r))
    #      x    y    theta  omega  b_g  s     k            g    e
    # x  [1.0, 0.0, x_th,  0.0,   0.0, x_s,  x_k,         0.0, dR x_r]
    # y  [0.0, 1.0, y_th,  0.0,   0.0, y_s,  y_k,         0.0, dR y_r]
    # th [0.0, 0.0, 1.0,   0.0,   0.0, 0.0,  th_enc,      0.0, dR dth_r]
    # w  [0.0, 0.0, 0.0,   0.0,   0.0, 0.0,  th_enc / ts, 0.0, dR dth_r / ts]
    # b_g, s, k, g, e, b_a, a: identity rows
    values = (x_th, x_s, x_k, y_th, y_s, y_k, th_enc, th_enc / ts,
              dr * x_r, dr * y_r, dr * dth_r, dr * dth_r / ts)
    if lag:
        x_3, y_3 = column(0.0, 0.5 * d3, -beta_t * dd * d3)
        f = ops.fill(_F_TEMPLATE, _F_ENTRIES + _F_LAG, values + (x_3, y_3, d3, d3 / ts), n)
    else:
        f = ops.fill(_F_TEMPLATE, _F_ENTRIES, values, n)
    er = 1.0 + e
    x_l, y_l = column(0.5 * s, 0.5 * dth_l, -beta_t * (0.5 * s * dth + dd * dth_l))
    x_w, y_w = column(0.0, 0.5, -beta_t * dd)
    x_a, y_a = column(1.0, 0.0, -beta_t * dth)
    #      dR               dL          w          w_lat  w_along
    # x  [er x_r,           x_l,        x_w,       -sn,   x_a]
    # y  [er y_r,           y_l,        y_w,       c,     y_a]
    # th [er dth_r,         dth_l,      1.0,       0.0,   0.0]
    # w  [er dth_r / ts,    dth_l / ts, 1.0 / ts,  0.0,   0.0]
    # b_g, s, k, g, e, b_a, a: zero rows
    g = ops.fill(_g_template(ts), _G_ENTRIES,
                 (er * x_r, x_l, x_w, -sn, x_a, er * y_r, y_l, y_w, c, y_a,
                  er * dth_r, dth_l, er * (dth_r / ts), dth_l / ts), n)
    return f, g
