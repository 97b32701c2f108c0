"""The edge tracker's hot path compiled with numba: the moving-edge search along the normals
(``moving_edges.search_normals``) and, per moving-edge pass, the robust VVS iterations with the
association of every site to its nearest hypothesis (``robust.vvs`` over
``association.Associator.associate``), then the final association the tests score.

The readable numpy modules stay the reference (``TrackerConfig.backend = "numpy"``); these
kernels are the same formulas, site by site (paper 001 section III-B: moving edges along the
normals, eq. 8's point-to-line distances and their interaction matrix, Tukey's biweight on the
1.4826 MAD scale, Gauss-Newton on the camera twist, ``cMo <- exp(v)^-1 cMo``). The search runs
the same IEEE operations in the same order as the vectorised numpy search (the same sites and
candidates); the VVS differs from the reference only in the order of the sums of the 6x6 normal
equations, the 6x6 solve (Gaussian elimination with partial pivoting, as LAPACK's ``gesv``) and
``exp6`` (closed form instead of pinocchio's): ``tests/test_edge_compiled.py`` checks the poses
to 1e-9 m / 1e-9 rad per frame and the same sites kept.

Compilation: ``njit(cache=True)``: the machine code is written next to this module's
``__pycache__`` (or in ``NUMBA_CACHE_DIR``, or numba's per-user cache when the package directory
is read-only), so a process pays only the cache load (tens of ms) on its first frame, and a
campaign worker, a long-lived process, pays it once. When no cache location is writable at all
the kernels are compiled per process (``_jit``, with one warning), never an error. Without numba installed the
tracker falls back to the numpy path (``AVAILABLE``).
"""

from __future__ import annotations

import math

import numpy as np

from naograsp.perception.edges.compiled_linalg import _solve6, exp6  # noqa: F401 (re-exported)
from naograsp.perception.edges.jit import AVAILABLE, _jit  # noqa: F401  (AVAILABLE: re-exported)

# ------------------------------------------------------------------------------- moving edges


@_jit
def search_kernel(
    gx: np.ndarray,
    gy: np.ndarray,
    x0: int,
    y0: int,
    uv: np.ndarray,
    normal: np.ndarray,
    sign: np.ndarray,
    ref: np.ndarray,
    search_range: int,
    lo_min: float,
    ratio_lo: float,
    ratio_hi: float,
    use_ratio: bool,
    positive_only: bool,
    subpixel: bool,
    W: int,
    H: int,
    C: int,
    scale: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``moving_edges.search_normals`` site by site: (valid, offset, gradient), each (C, n).

    ``gx``, ``gy``: the patch's gradients as stored (raw units: ``scale`` normalises them), its
    top-left pixel (``x0``, ``y0``); ``lo_min = min_gradient / scale``; the contrast-ratio
    bounds apply where ``use_ratio`` and ``ref > 0``; ``positive_only``: the score must be > 0
    (``min_gradient`` not > 0). Candidates: inside the patch and the image (W, H), passing the
    magnitude tests, local maxima of the score along the normal (strict on the lower side);
    the ``C`` highest kept (ties: the lower offset first)."""
    n = uv.shape[0]
    K = 2 * search_range + 1
    C = min(C, K)  # (as numpy's: at most one candidate per offset)
    h, w = gx.shape
    valid = np.zeros((C, n), dtype=np.bool_)
    offset = np.zeros((C, n))
    gradient = np.zeros((C, n))
    score = np.empty(K)
    g = np.empty(K)
    ok = np.empty(K, dtype=np.bool_)
    cand = np.empty(K, dtype=np.bool_)
    for i in range(n):
        ux = uv[i, 0]
        uy = uv[i, 1]
        nx = normal[i, 0]
        ny = normal[i, 1]
        s_i = sign[i]
        lo = lo_min
        hi = np.inf
        if use_ratio:
            r = ref[i] / scale
            if r > 0.0:
                hi = ratio_hi * r
                lo = max(lo_min, ratio_lo * r)
        for j in range(K):
            kk = float(j - search_range)
            px = ux + kk * nx
            py = uy + kk * ny
            lx = px - x0
            ly = py - y0
            xi = min(max(int(math.floor(lx)), 0), w - 2)
            yi = min(max(int(math.floor(ly)), 0), h - 2)
            fx = min(max(lx - xi, 0.0), 1.0)
            fy = min(max(ly - yi, 0.0), 1.0)
            ex = 1.0 - fx
            ey = 1.0 - fy
            w00 = ex * ey
            w01 = fx * ey
            w10 = ex * fy
            w11 = fx * fy
            sx = (
                w00 * float(gx[yi, xi])
                + w01 * float(gx[yi, xi + 1])
                + w10 * float(gx[yi + 1, xi])
                + w11 * float(gx[yi + 1, xi + 1])
            )
            sy = (
                w00 * float(gy[yi, xi])
                + w01 * float(gy[yi, xi + 1])
                + w10 * float(gy[yi + 1, xi])
                + w11 * float(gy[yi + 1, xi + 1])
            )
            gg = sx * nx + sy * ny
            g[j] = gg
            if s_i > 0.0:
                sc = gg
            elif s_i < 0.0:
                sc = -gg
            else:
                sc = abs(gg)
            score[j] = sc
            c = sc >= lo
            if use_ratio:
                c = c and sc <= hi
            if positive_only:
                c = c and sc > 0.0
            inside = (
                lx >= 0.0
                and lx <= w - 1
                and ly >= 0.0
                and ly <= h - 1
                and px >= 0.0
                and px <= W - 1
                and py >= 0.0
                and py <= H - 1
            )
            ok[j] = c and inside
        # Local maxima of the score along the normal (strict on one side to break plateaus).
        for j in range(K):
            c = ok[j]
            if j > 0:
                c = c and score[j] > score[j - 1]
            if j < K - 1:
                c = c and score[j] >= score[j + 1]
            cand[j] = c
        for slot in range(C):
            best = -1
            for j in range(K):
                if cand[j] and (best < 0 or score[j] > score[best]):
                    best = j
            if best < 0:
                break
            cand[best] = False
            valid[slot, i] = True
            off = float(best - search_range)
            if subpixel and best > 0 and best < K - 1:
                s_m = score[best - 1]
                s0 = score[best]
                s_p = score[best + 1]
                denom = s_m - 2.0 * s0 + s_p
                delta = 0.0
                if denom < 0.0:
                    delta = 0.5 * (s_m - s_p) / denom
                off = off + min(max(delta, -0.5), 0.5)
            offset[slot, i] = off
            gradient[slot, i] = g[best] * scale if scale != 1.0 else g[best]
    return valid, offset, gradient


# ------------------------------------------------------------------ association and VVS


@_jit
def _edge_lines(
    M: np.ndarray, corners: np.ndarray, e0: np.ndarray, e1: np.ndarray, K_inv: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per model edge at pose ``M``: D = P2 - P1, N = P1 x P2 (camera frame), the image line
    l = K^-T N (rows), hypot(l0, l1) and its floored value (``Associator._edge_table``)."""
    nc = corners.shape[0]
    P = np.empty((nc, 3))
    for c in range(nc):
        for a in range(3):
            P[c, a] = (
                corners[c, 0] * M[a, 0] + corners[c, 1] * M[a, 1] + corners[c, 2] * M[a, 2]
            ) + M[a, 3]
    E = e0.shape[0]
    D = np.empty((E, 3))
    N = np.empty((E, 3))
    L = np.empty((E, 3))
    hyp = np.empty(E)
    norm = np.empty(E)
    for e in range(E):
        a = e0[e]
        b = e1[e]
        for k in range(3):
            D[e, k] = P[b, k] - P[a, k]
        N[e, 0] = P[a, 1] * P[b, 2] - P[a, 2] * P[b, 1]
        N[e, 1] = P[a, 2] * P[b, 0] - P[a, 0] * P[b, 2]
        N[e, 2] = P[a, 0] * P[b, 1] - P[a, 1] * P[b, 0]
        for j in range(3):
            L[e, j] = N[e, 0] * K_inv[0, j] + N[e, 1] * K_inv[1, j] + N[e, 2] * K_inv[2, j]
        hh = math.hypot(L[e, 0], L[e, 1])
        hyp[e] = hh
        norm[e] = max(hh, 1e-300)
    return D, N, L, hyp, norm


@_jit
def _associate(
    M: np.ndarray,
    corners: np.ndarray,
    e0: np.ndarray,
    e1: np.ndarray,
    K_inv: np.ndarray,
    q: np.ndarray,
    qvalid: np.ndarray,
    edge: np.ndarray,
    alt: np.ndarray,
    ref: np.ndarray,
    outward: np.ndarray,
    m: int,
    choice: np.ndarray,
    r: np.ndarray,
    J: np.ndarray,
    jacobian: bool,
) -> None:
    """``Associator.associate`` of the first ``m`` sites, into ``choice``, ``r`` and (with
    ``jacobian``) ``J`` (m, 6): each site's model line (the outermost of its edge and its
    alternative silhouette edge along ``outward``), its candidate nearest to that line, the
    signed distance (eq. 8) and its interaction matrix (``geometry.point_to_line_interaction``).
    ``q`` (C, n, 2): the candidate points; ``ref`` (n, 2): the sampled points."""
    D, N, L, hyp, norm = _edge_lines(M, corners, e0, e1, K_inv)
    C = q.shape[0]
    for i in range(m):
        e = edge[i]
        a = alt[i]
        if a >= 0:  # the outermost of line e and line a along the outward direction
            n0 = hyp[e]
            rx = ref[i, 0]
            ry = ref[i, 1]
            d0 = (L[e, 0] * rx + L[e, 1] * ry + L[e, 2]) / n0
            px = rx - d0 * (L[e, 0] / n0)
            py = ry - d0 * (L[e, 1] / n0)
            num = L[a, 0] * px + L[a, 1] * py + L[a, 2]
            den = L[a, 0] * outward[i, 0] + L[a, 1] * outward[i, 1]
            if den != 0.0:  # (numpy: t1 = -num / 0 is not finite, never outer)
                t1 = -num / den
                if np.isfinite(t1) and t1 > 0.0:
                    e = a
        l0 = L[e, 0]
        l1 = L[e, 1]
        l2 = L[e, 2]
        ns = norm[e]
        inv = 1.0 / ns
        best = 0
        if C > 1:
            bd = np.inf
            for c in range(C):
                if qvalid[c, i]:
                    d = abs((l0 * q[c, i, 0] + l1 * q[c, i, 1] + l2) * inv)
                    if d < bd:
                        bd = d
                        best = c
        ux = q[best, i, 0]
        uy = q[best, i, 1]
        ri = (l0 * ux + l1 * uy + l2) / ns
        choice[i] = best
        r[i] = ri
        if jacobian:
            g0 = (ux - ri * l0 / ns) / ns
            g1 = (uy - ri * l1 / ns) / ns
            g2 = inv
            h0 = K_inv[0, 0] * g0 + K_inv[0, 1] * g1 + K_inv[0, 2] * g2
            h1 = K_inv[1, 0] * g0 + K_inv[1, 1] * g1 + K_inv[1, 2] * g2
            h2 = K_inv[2, 0] * g0 + K_inv[2, 1] * g1 + K_inv[2, 2] * g2
            J[i, 0] = h1 * D[e, 2] - h2 * D[e, 1]
            J[i, 1] = h2 * D[e, 0] - h0 * D[e, 2]
            J[i, 2] = h0 * D[e, 1] - h1 * D[e, 0]
            J[i, 3] = h1 * N[e, 2] - h2 * N[e, 1]
            J[i, 4] = h2 * N[e, 0] - h0 * N[e, 2]
            J[i, 5] = h0 * N[e, 1] - h1 * N[e, 0]


@_jit
def _median(x: np.ndarray) -> float:
    """``np.median`` (NaN if any element is NaN)."""
    s = np.sort(x)
    n = s.shape[0]
    if s[n - 1] != s[n - 1]:
        return np.nan
    k = n // 2
    if n % 2:
        return s[k]
    return (s[k - 1] + s[k]) / 2.0


@_jit
def score_kernel(
    choice: np.ndarray,
    r: np.ndarray,
    fi: np.ndarray,
    nu: int,
    gradient_cn: np.ndarray,
    known: np.ndarray,
    min_sigma: float,
    good_weight: float,
) -> tuple[int, float, np.ndarray, np.ndarray]:
    """``EdgeTracker._score``: Tukey weights of the final residuals ``r`` of the sites ``fi`` on
    the scale of the ``nu`` used ones; returns (good sites of known edges, weighted RMS residual
    of the used ones, good mask and the gradient at the associated candidate, per site)."""
    n = gradient_cn.shape[1]
    w = tukey_weights_kernel(r, r[:nu], min_sigma)
    grad = np.zeros(n)
    good = np.zeros(n, dtype=np.bool_)
    n_good = 0
    for i in range(fi.shape[0]):
        s = fi[i]
        grad[s] = gradient_cn[choice[i], s]
        if w[i] > good_weight:
            good[s] = True
            if known[s]:
                n_good += 1
    sw = 0.0
    swrr = 0.0
    for i in range(nu):
        sw += w[i]
        swrr += w[i] * r[i] * r[i]
    return n_good, math.sqrt(swrr / max(sw, 1e-12)), good, grad


@_jit
def tukey_weights_kernel(r: np.ndarray, ru: np.ndarray, min_sigma: float) -> np.ndarray:
    """Tukey biweights (c = 4.6851) of ``r`` about the median of ``ru``, scale 1.4826 MAD of
    ``ru`` floored at ``min_sigma`` (``robust.weights_at_scale_of``; a NaN deviation weighs 0)."""
    med = _median(ru)
    dev = np.abs(ru - med)
    sigma = max(1.4826 * _median(dev), min_sigma)
    w = np.empty(r.shape[0])
    for i in range(r.shape[0]):
        u = abs(r[i] - med) / (4.6851 * sigma)
        w[i] = (1.0 - u * u) ** 2 if u < 1.0 else 0.0
    return w


@_jit
def vvs_kernel(
    M0: np.ndarray,
    corners: np.ndarray,
    e0: np.ndarray,
    e1: np.ndarray,
    K_inv: np.ndarray,
    uv: np.ndarray,
    normal: np.ndarray,
    edge: np.ndarray,
    alt: np.ndarray,
    outward: np.ndarray,
    fi: np.ndarray,
    nu: int,
    valid_cn: np.ndarray,
    offset_cn: np.ndarray,
    gain: float,
    eps: float,
    min_sigma: float,
    max_iterations: int,
) -> tuple[np.ndarray, int, np.ndarray, np.ndarray]:
    """One moving-edge pass's estimation (``robust.vvs``) on the sites ``fi[:nu]``, then the
    association of all the sites ``fi`` at the estimated pose. Returns (pose, iterations,
    choice, residual) (both over ``fi``).

    Per iteration: associate (residuals and interaction matrix), Tukey weights on the 1.4826
    MAD scale (floored at ``min_sigma``), A = J^T W J regularised by 1e-12 (trace + 1e-12) on
    the diagonal, b = J^T W r, x = A^-1 b, ``M <- exp6(gain x) M``; stop on a singular A or
    ||gain x|| < eps."""
    m = fi.shape[0]
    C = valid_cn.shape[0]
    q = np.empty((C, m, 2))
    qvalid = np.empty((C, m), dtype=np.bool_)
    ed = np.empty(m, dtype=np.int64)
    al = np.empty(m, dtype=np.int64)
    ref = np.empty((m, 2))
    out = np.empty((m, 2))
    for i in range(m):
        s = fi[i]
        ed[i] = edge[s]
        al[i] = alt[s]
        ref[i, 0] = uv[s, 0]
        ref[i, 1] = uv[s, 1]
        out[i, 0] = outward[s, 0]
        out[i, 1] = outward[s, 1]
        for c in range(C):
            o = offset_cn[c, s]
            q[c, i, 0] = uv[s, 0] + o * normal[s, 0]
            q[c, i, 1] = uv[s, 1] + o * normal[s, 1]
            qvalid[c, i] = valid_cn[c, s]
    choice = np.zeros(m, dtype=np.int64)
    r = np.zeros(m)
    J = np.zeros((m, 6))
    M = M0.copy()
    iters = 0
    A = np.empty((6, 6))
    b = np.empty(6)
    for _ in range(max_iterations):
        _associate(M, corners, e0, e1, K_inv, q, qvalid, ed, al, ref, out, nu, choice, r, J, True)
        ru = r[:nu]
        med = _median(ru)
        dev = np.abs(ru - med)
        sc = 4.6851 * max(1.4826 * _median(dev), min_sigma)
        A[:] = 0.0
        b[:] = 0.0
        for i in range(nu):
            u = dev[i] / sc
            if not u < 1.0:  # (NaN too: np.fmin(NaN, 1) = 1)
                continue
            u = 1.0 - u * u
            wi = u * u
            for j in range(6):
                wj = J[i, j] * wi
                b[j] += wj * r[i]
                for k in range(6):
                    A[j, k] += wj * J[i, k]
        tr = 0.0
        for j in range(6):
            tr += A[j, j]
        reg = 1e-12 * (tr + 1e-12)
        for j in range(6):
            A[j, j] += reg
        x, ok = _solve6(A, b)
        if not ok:
            break
        mv = x if gain == 1.0 else gain * x
        M = exp6(mv) @ M
        iters += 1
        if (
            math.sqrt(mv[0] ** 2 + mv[1] ** 2 + mv[2] ** 2 + mv[3] ** 2 + mv[4] ** 2 + mv[5] ** 2)
            < eps
        ):
            break
    _associate(M, corners, e0, e1, K_inv, q, qvalid, ed, al, ref, out, m, choice, r, J, False)
    return M, iters, choice, r


# The site sampler's and the contrast's kernels live in their own modules (this module's size);
# callers reach them here. (The fused attempt composing them, ``compiled_attempt``, is reached
# by ``backend.fused_kernels``.)
from naograsp.perception.edges.compiled_contrast import (  # noqa: E402, F401
    expected_kernel,
    learn_kernel,
)
from naograsp.perception.edges.compiled_sites import sites_kernel  # noqa: E402, F401
