"""The model-based servo's small dense algebra compiled (numba): the Moore–Penrose inverse of
eq. 3, the interaction matrix of the pose feature (eq. 10), and the secondary task in the null
space of the primary one.

A LAPACK SVD of a 4×5 task matrix costs ~15 µs in workspace queries and calls around a few
hundred flops; the arm and head call it twice a control period, and the rest of these formulas
are a dozen numpy calls each. Here each is one compiled call.

Each function is a different rounding of a formula the readable code states once and keeps as
the reference (``tests/test_control_compiled.py``):

* :func:`pinv` — ``np.linalg.pinv`` (default ``rcond = 1e-15``), through the one-sided Jacobi
  SVD (Hestenes 1958; Demmel & Veselić 1992: it computes the singular values to high relative
  accuracy), singular values at or below ``1e-15 σ_max`` dropped as numpy does;
* :func:`pose_interaction_matrix` — ``PoseFeature.interaction_matrix`` with
  ``features.rotation_block`` (eq. 10);
* :func:`nullspace_correction` — ``control.solve.nullspace_correction`` (Siciliano–Slotine).
"""

from __future__ import annotations

import math

import numpy as np

from naograsp.jit import jit

RCOND = 1e-15
"""numpy's default cut-off of ``pinv``: singular values ``<= RCOND * σ_max`` are treated as 0."""

_MAX_SWEEPS = 60  # (a 4x5 matrix converges in 4 to 7 sweeps; 60 is never reached in practice)


@jit
def _orthogonalise_columns(W: np.ndarray, V: np.ndarray) -> None:
    """One-sided Jacobi: plane rotations applied to the columns of ``W`` (p×k, p ≥ k) and of
    ``V`` (k×k, starting as I) until every pair of columns of ``W`` is orthogonal to machine
    precision; then ``W_in = W Vᵀ`` with ``V`` orthogonal and ``W``'s columns the singular vectors
    scaled by the singular values."""
    p, k = W.shape
    eps = 2.220446049250313e-16
    for _ in range(_MAX_SWEEPS):
        rotated = False
        for i in range(k - 1):
            for j in range(i + 1, k):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for r in range(p):
                    alpha += W[r, i] * W[r, i]
                    beta += W[r, j] * W[r, j]
                    gamma += W[r, i] * W[r, j]
                if gamma == 0.0 or abs(gamma) <= eps * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = 1.0 / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                if zeta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for r in range(p):
                    wi, wj = W[r, i], W[r, j]
                    W[r, i] = c * wi - s * wj
                    W[r, j] = s * wi + c * wj
                for r in range(k):
                    vi, vj = V[r, i], V[r, j]
                    V[r, i] = c * vi - s * vj
                    V[r, j] = s * vi + c * vj
        if not rotated:
            return


@jit
def pinv(A: np.ndarray) -> np.ndarray:
    """``A⁺`` (n×m) of a real m×n matrix: the SVD by one-sided Jacobi on the taller of ``A`` and
    ``Aᵀ`` (``X = W Vᵀ``, ``σ_j = |w_j|``), then ``X⁺ = Σ_j v_j w_jᵀ / σ_j²`` over the singular
    values above ``RCOND σ_max`` (numpy's rule); ``A⁺ = X⁺`` or ``(X⁺)ᵀ``."""
    m, n = A.shape
    tall = m >= n
    X = A.copy() if tall else A.T.copy()
    p, k = X.shape
    V = np.eye(k)
    _orthogonalise_columns(X, V)
    s2 = np.empty(k)
    big = 0.0
    for j in range(k):
        acc = 0.0
        for r in range(p):
            acc += X[r, j] * X[r, j]
        s2[j] = acc
        big = max(big, acc)
    cut = (RCOND * RCOND) * big  # σ_j > RCOND σ_max  <=>  σ_j² > RCOND² σ_max²
    out = np.zeros((n, m))
    for j in range(k):
        if not s2[j] > cut:
            continue
        inv = 1.0 / s2[j]
        for a in range(k):
            va = V[a, j] * inv
            for b in range(p):
                if tall:  # X = A: A⁺[a, b] += v_a w_b / σ²
                    out[a, b] += va * X[b, j]
                else:  # X = Aᵀ: A⁺ = (X⁺)ᵀ, A⁺[b, a] += w_b v_a / σ²
                    out[b, a] += va * X[b, j]
    return out


@jit
def pinv_solve(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 3's solve ``(A⁺ b, A⁺)``."""
    P = pinv(A)
    x = _matvec(P, b)
    return x, P


@jit
def pose_interaction_matrix(t: np.ndarray, tu: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``L = [[-I, [t]×], [0, -L_ω(θu)]]`` (``PoseFeature``, eq. 10's ``L_ω`` as in
    ``features.rotation_block``: ``I - ½[θu]× + k(θ)[θu]×²``, ``k = (1 - sinc θ / sinc²(θ/2))/θ²``
    and its series ``1/12 + θ²/720`` below θ = 1e-4), restricted to ``rows``."""
    L6 = np.zeros((6, 6))
    for i in range(3):
        L6[i, i] = -1.0
    L6[0, 4], L6[0, 5] = -t[2], t[1]
    L6[1, 3], L6[1, 5] = t[2], -t[0]
    L6[2, 3], L6[2, 4] = -t[1], t[0]
    x, y, z = tu[0], tu[1], tu[2]
    theta = math.sqrt(x * x + y * y + z * z)
    if theta < 1e-4:
        k = 1.0 / 12.0 + theta * theta / 720.0
    else:
        h = 0.5 * theta
        sinc = math.sin(theta) / theta
        sinc_h = math.sin(h) / h if h >= 1e-4 else 1.0 - h * h / 6.0
        k = (1.0 - sinc / (sinc_h * sinc_h)) / (theta * theta)
    # [θu]× and [θu]×² = θu θuᵀ - θ² I
    W = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    for i in range(3):
        for j in range(3):
            w2 = tu[i] * tu[j] - (theta * theta if i == j else 0.0)
            Lw = (1.0 if i == j else 0.0) - 0.5 * W[i, j] + k * w2
            L6[3 + i, 3 + j] = -Lw
    out = np.empty((rows.shape[0], 6))
    for r in range(rows.shape[0]):
        out[r, :] = L6[rows[r], :]
    return out


@jit
def nullspace_correction(
    A1: np.ndarray,
    A1_pinv: np.ndarray,
    qdot1: np.ndarray,
    A2: np.ndarray,
    edot2: np.ndarray,
    damping: float,
) -> np.ndarray:
    """``dq = P (A2 P)ᵀ ((A2 P)(A2 P)ᵀ + μ² I)⁻¹ (ė2 - A2 q̇1)``, ``P = I - A1⁺ A1``
    (``control.solve.nullspace_correction``; the small system solved by Gaussian elimination with
    partial pivoting, ``solve_small``)."""
    n = A1.shape[1]
    P = np.eye(n) - _matmul(A1_pinv, A1)
    B = _matmul(A2, P)
    G = _matmul(B, B.T)
    m = G.shape[0]
    for i in range(m):
        G[i, i] += damping * damping
    r = edot2 - _matvec(A2, qdot1)
    # (G is positive definite for μ > 0: no zero pivot)
    return _matvec(P, _matvec(B.T, solve_small(G, r)[0]))


@jit
def _matmul(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A @ B`` by loops (numba's ``@`` would need SciPy's BLAS)."""
    m, k = A.shape
    n = B.shape[1]
    out = np.zeros((m, n))
    for i in range(m):
        for a in range(k):
            x = A[i, a]
            for j in range(n):
                out[i, j] += x * B[a, j]
    return out


@jit
def _matvec(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    m, k = A.shape
    out = np.zeros(m)
    for i in range(m):
        acc = 0.0
        for a in range(k):
            acc += A[i, a] * x[a]
        out[i] = acc
    return out


@jit
def solve_small(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, bool]:
    """x with A x = b (small, square) by Gaussian elimination with partial pivoting, as LAPACK's
    gesv; False when a pivot is exactly zero (numpy's LinAlgError). Also the edge tracker's VVS
    solve (``perception/edges/compiled_linalg``)."""
    n = b.shape[0]
    a = A.copy()
    x = b.copy()
    for k in range(n):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                p = i
        if big == 0.0:
            return x, False
        if p != k:
            for j in range(n):
                t = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = t
            t = x[k]
            x[k] = x[p]
            x[p] = t
        for i in range(k + 1, n):
            f = a[i, k] / a[k, k]
            for j in range(k + 1, n):
                a[i, j] -= f * a[k, j]
            x[i] -= f * x[k]
    for k in range(n - 1, -1, -1):
        s = x[k]
        for j in range(k + 1, n):
            s -= a[k, j] * x[j]
        x[k] = s / a[k, k]
    return x, True
