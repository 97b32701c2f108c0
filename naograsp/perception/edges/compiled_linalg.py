"""Small compiled linear algebra of the edge tracker's VVS (``compiled.vvs_kernel``): the 6x6
solve (``control.compiled.solve_small``: Gaussian elimination with partial pivoting, as LAPACK's
``gesv``) and the twist's
exponential ``exp6`` in closed form (``tests/test_edge_compiled.py``: against LAPACK and
pinocchio)."""

from __future__ import annotations

import math

import numpy as np

from naograsp.control.compiled import solve_small as _solve6  # noqa: F401 (the 6x6 solve)
from naograsp.perception.edges.jit import _jit


@_jit
def exp6(nu: np.ndarray) -> np.ndarray:
    """The SE(3) exponential (4x4) of the twist ``nu = (v, w)`` (pinocchio's ``exp6``):
    R = I + a [w]x + b [w]x^2, p = (I + b [w]x + c [w]x^2) v with a = sin t / t,
    b = (1 - cos t) / t^2, c = (t - sin t) / t^3, t = |w| (Taylor series below t = 1e-4, whose
    next terms are under 1e-18)."""
    vx, vy, vz, wx, wy, wz = nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]
    t2 = wx * wx + wy * wy + wz * wz
    t = math.sqrt(t2)
    if t < 1e-4:
        a = 1.0 - t2 / 6.0
        b = 0.5 - t2 / 24.0
        c = 1.0 / 6.0 - t2 / 120.0
    else:
        s = math.sin(t)
        h = math.sin(0.5 * t)
        a = s / t
        b = 2.0 * h * h / t2
        c = (t - s) / (t2 * t)
    W = np.array([[0.0, -wz, wy], [wz, 0.0, -wx], [-wy, wx, 0.0]])
    W2 = W @ W
    out = np.eye(4)
    v = (vx, vy, vz)
    for i in range(3):
        for j in range(3):
            out[i, j] += a * W[i, j] + b * W2[i, j]
        p = 0.0
        for j in range(3):
            V = (1.0 if i == j else 0.0) + b * W[i, j] + c * W2[i, j]
            p += V * v[j]
        out[i, 3] = p
    return out
