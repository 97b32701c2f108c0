"""Small fixed-size linear algebra for the per-control-step hot paths.

``np.cross`` on two 3-vectors costs ~20 us (axis normalisation, broadcasting, moveaxis); the
control loops call it several times a step. :func:`cross3` computes the same products in the
same order (``a1 b2 - a2 b1``, ...), so its result is bitwise equal to ``np.cross(a, b)``;
:func:`norm`, :func:`pinv`, :func:`solve` and :func:`inv` are ``np.linalg``'s own computations (the same
LAPACK gufuncs under the same floating-point error state) without their argument handling
(bitwise equal too; ``tests/test_control_linalg.py``). :class:`ErrState` is ``np.errstate`` for
hot loops.
"""

from __future__ import annotations

import math

import numpy as np

try:  # numpy >= 2 keeps the floating-point error state in a context variable
    from numpy._core.umath import _extobj_contextvar, _make_extobj
except ImportError:  # pragma: no cover
    _extobj_contextvar = _make_extobj = None


class ErrState:
    """``np.errstate(**modes)`` for hot loops: ``token = e.enter()`` ... ``e.exit(token)``.

    ``np.errstate`` builds its state object on every entry; this one builds it once per current
    state (derived from it, as ``np.errstate`` does) and sets the context variable directly.
    (The cache is one (current state, derived state) pair, replaced as a whole: safe across
    threads.)"""

    __slots__ = ("modes", "_cache")

    def __init__(self, **modes) -> None:
        self.modes = modes
        self._cache: tuple = (None, None)

    def enter(self):
        if _extobj_contextvar is None:  # pragma: no cover
            e = np.errstate(**self.modes)
            e.__enter__()
            return e
        cur = _extobj_contextvar.get()
        cache = self._cache
        if cache[0] is not cur:
            cache = self._cache = (cur, _make_extobj(**self.modes))
        return _extobj_contextvar.set(cache[1])

    @staticmethod
    def exit(token) -> None:
        if _extobj_contextvar is None:  # pragma: no cover
            token.__exit__(None, None, None)
        else:
            _extobj_contextvar.reset(token)


try:  # the gufuncs behind np.linalg.svd / solve and the errors they raise
    from numpy.linalg import _umath_linalg
    from numpy.linalg._linalg import (
        _raise_linalgerror_singular,
        _raise_linalgerror_svd_nonconvergence,
    )

    _svd_s = _umath_linalg.svd_s
    _solve1 = _umath_linalg.solve1
    _inv = _umath_linalg.inv
    _SVD_ERRORS = ErrState(
        call=_raise_linalgerror_svd_nonconvergence,
        invalid="call",
        over="ignore",
        divide="ignore",
        under="ignore",
    )
    _SOLVE_ERRORS = ErrState(
        call=_raise_linalgerror_singular,
        invalid="call",
        over="ignore",
        divide="ignore",
        under="ignore",
    )
except (ImportError, AttributeError):  # pragma: no cover
    _svd_s = _solve1 = _inv = None


_F64 = np.dtype(np.float64)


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
    if type(v) is np.ndarray and v.dtype == _F64 and v.ndim == 1 and v.flags.c_contiguous:
        return math.sqrt(v.dot(v))  # (what ravel(order="K") gives: v itself)
    x = np.asarray(v, dtype=float).ravel(order="K")
    return math.sqrt(x.dot(x))


def pinv(a: np.ndarray) -> np.ndarray:
    """``np.linalg.pinv(a)`` (default ``rcond``) of a real 2-D float64 matrix, bitwise: the same
    SVD, cut-off and products, without the broadcasting and wrapping of the general function."""
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.size == 0:
        return np.linalg.pinv(a)
    if _svd_s is None:  # pragma: no cover
        u, s, vt = np.linalg.svd(a, full_matrices=False)
    else:  # np.linalg.svd(a, full_matrices=False): its gufunc and error state
        token = _SVD_ERRORS.enter()
        try:
            u, s, vt = _svd_s(a, signature="d->ddd")
        finally:
            _SVD_ERRORS.exit(token)
    # (the singular values come sorted, largest first: when the last is above the cut-off,
    # every one is inverted, and 1 / s is what the masked division gives)
    cutoff = 1e-15 * s[0]  # (= s.max(): sorted)
    if s[-1] > cutoff:
        s = 1.0 / s
    else:
        large = s > cutoff
        s = np.divide(1, s, where=large, out=s)
        s[~large] = 0
    return vt.T @ (s[:, None] * u.T)


def solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(a, b)`` of a float64 square matrix and a float64 vector, bitwise: the
    same gufunc under the same error state (``LinAlgError`` if singular)."""
    if _solve1 is None or b.ndim != 1:  # pragma: no cover
        return np.linalg.solve(a, b)
    token = _SOLVE_ERRORS.enter()
    try:
        return _solve1(a, b, signature="dd->d")
    finally:
        _SOLVE_ERRORS.exit(token)


def inv(a: np.ndarray) -> np.ndarray:
    """``np.linalg.inv(a)`` of a float64 square matrix, bitwise: the same gufunc under the same
    error state (``LinAlgError`` if singular)."""
    a = np.asarray(a)
    if _inv is None or a.dtype != np.float64 or a.ndim != 2:  # pragma: no cover
        return np.linalg.inv(a)
    token = _SOLVE_ERRORS.enter()
    try:
        return _inv(a, signature="d->d")
    finally:
        _SOLVE_ERRORS.exit(token)
