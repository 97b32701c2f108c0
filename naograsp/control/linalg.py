"""Small fixed-size linear algebra for the per-control-step hot paths.

``np.cross`` on two 3-vectors costs ~20 us (axis normalisation, broadcasting, moveaxis); the
control loops call it several times a step. :func:`cross3` computes the same products in the
same order (``a1 b2 - a2 b1``, ...), so its result is bitwise equal to ``np.cross(a, b)``;
:func:`norm` and :func:`pinv` are ``np.linalg``'s own computations without their argument
handling (bitwise equal too; ``tests/test_control_linalg.py``).
"""

from __future__ import annotations

import math

import numpy as np


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross(a, b)`` for two 3-vectors (any sequence of 3 floats), ~25x faster."""
    a0, a1, a2 = a.tolist() if isinstance(a, np.ndarray) else (float(v) for v in a)
    b0, b1, b2 = b.tolist() if isinstance(b, np.ndarray) else (float(v) for v in b)
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def skew3(v: np.ndarray) -> np.ndarray:
    """The 3x3 cross-product matrix ``[v]x`` (``[v]x w = v x w``)."""
    x, y, z = v.tolist() if isinstance(v, np.ndarray) else (float(c) for c in v)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def norm(v: np.ndarray) -> float:
    """``float(np.linalg.norm(v))`` of a float64 vector (or the Frobenius norm of a matrix),
    bitwise: the same ``sqrt(x . x)`` on the same flattened copy."""
    x = np.asarray(v, dtype=float).ravel(order="K")
    return math.sqrt(x.dot(x))


def pinv(a: np.ndarray) -> np.ndarray:
    """``np.linalg.pinv(a)`` (default ``rcond``) of a real 2-D float64 matrix, bitwise: the same
    SVD, cut-off and products, without the broadcasting and wrapping of the general function."""
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.size == 0:
        return np.linalg.pinv(a)
    u, s, vt = np.linalg.svd(a, full_matrices=False)
    large = s > 1e-15 * s.max()
    s = np.divide(1, s, where=large, out=s)
    s[~large] = 0
    return vt.T @ (s[:, None] * u.T)
