"""Batch-size-independent small products.

``x @ m.T`` on an (n, k) array goes to BLAS, whose kernel (and so the rounding) depends on
n: robot i of a batch would not compute exactly what the same robot computes alone, and the
closed loop (encoder quantisation, contacts) amplifies a last-bit difference into a visible
one. :func:`rows_times` sums in a fixed order, elementwise, so every row gets the same bits
whatever n is. (Stacked 3-D ``matmul`` and ``inv`` are per-slice and already consistent.)
"""

from __future__ import annotations

import numpy as np


def rows_times(x: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``x @ m.T`` for ``x (n, k)`` and ``m (j, k)``, the same bits for any n."""
    out = x[:, 0, None] * m[None, :, 0]
    for k in range(1, m.shape[1]):
        out = out + x[:, k, None] * m[None, :, k]
    return out
