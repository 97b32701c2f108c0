"""Slow, readable formulations of the edge tracker's vectorised kernels: the oracles the fast
versions are tested against, bit for bit (``tests/test_edge_tracker.py``).

- ``search_normals_reference``: ``naograsp.perception.edges.moving_edges.search_normals`` in the
  straightforward (sites, offsets) layout;
- ``associate_reference``: ``naograsp.perception.edges.association.Associator.associate`` in
  the straightforward per-site layout (sites first, one concatenated per-edge table).
"""

from __future__ import annotations

import numpy as np

from naograsp.perception.edges.association import Associator, Geometry
from naograsp.perception.edges.geometry import PERM12, cross_rows
from naograsp.perception.edges.image import GradientPatch
from naograsp.perception.edges.moving_edges import SearchResult, offsets

_NEIGHBOURS = np.array([-1, 0, 1])


def _bilinear(patch: GradientPatch, idx, fx, fy):
    """Bilinear samples of the patch's gradients (as stored) at the pixels ``idx`` (flat index
    of the top-left neighbour) with fractions ``fx``, ``fy``."""
    G = np.concatenate((patch.gx.ravel(), patch.gy.ravel()))
    h, w = patch.shape
    w00 = (1.0 - fx) * (1.0 - fy)
    w01 = fx * (1.0 - fy)
    w10 = (1.0 - fx) * fy
    w11 = fx * fy
    i = idx[None] + np.array([0, h * w]).reshape((2,) + (1,) * idx.ndim)
    s = w00 * G[i] + w01 * G[i + 1] + w10 * G[i + w] + w11 * G[i + (w + 1)]
    return s[0], s[1]


def search_normals_reference(
    patch: GradientPatch,
    uv: np.ndarray,
    normal: np.ndarray,
    sign: np.ndarray,
    ref_magnitude: np.ndarray,
    search_range: int,
    min_gradient: float,
    ratio_bounds: tuple[float, float] | None = (0.5, 2.0),
    subpixel: bool = True,
    image_size: tuple[int, int] | None = None,
    n_candidates: int = 1,
) -> SearchResult:
    """``search_normals`` in the straightforward (sites, offsets) layout.

    Search each site's normal for the strongest gradients of the expected sign.

    ``sign[i]`` in {-1, 0, +1}: required sign of the gradient along ``normal[i]`` (0 = either,
    the magnitude is used). ``ref_magnitude[i]`` > 0 enables the contrast-ratio test
    ``ratio_bounds[0] <= |g| / ref <= ratio_bounds[1]`` (ViSP's mu1/mu2). Candidates must be
    local maxima of the score along the normal, with ``|g| >= min_gradient`` and inside the image
    (``image_size = (W, H)``) and the gradient patch. The ``n_candidates`` strongest are kept
    (1 = ViSP's single maximum-likelihood point)."""
    n = len(uv)
    C = max(1, int(n_candidates))
    if n == 0:
        z = np.zeros((C, 0))
        return SearchResult(np.zeros((C, 0), dtype=bool), z, z)
    k, inner_k, _ = offsets(search_range)
    K = len(k)
    nx = normal[:, 0:1]
    ny = normal[:, 1:2]
    px = uv[:, 0:1] + k * nx
    py = uv[:, 1:2] + k * ny
    h, w = patch.shape
    x0, y0 = patch.x0, patch.y0
    lx = px - x0
    ly = py - y0
    # Coordinates are monotonic along each normal (k * n is, and so is adding a constant):
    # their extremes are those of the first and last samples.
    ends = slice(None, None, K - 1) if K > 1 else slice(None)
    ex, ey = lx[:, ends], ly[:, ends]
    if ex.min() >= 0.0 and ey.min() >= 0.0 and ex.max() < w - 1 and ey.max() < h - 1:
        # Every sample strictly inside the patch: the clamping below is a no-op, and the
        # samples are inside the image if the patch is.
        xf = np.floor(lx)
        yf = np.floor(ly)
        fx = lx - xf
        fy = ly - yf
        idx = (yf * w + xf).astype(np.int64)
        all_inside = image_size is None or (
            x0 >= 0 and y0 >= 0 and x0 + w <= image_size[0] and y0 + h <= image_size[1]
        )
        if not all_inside:
            ex, ey = px[:, ends], py[:, ends]
            all_inside = (
                ex.min() >= 0.0
                and ex.max() <= image_size[0] - 1
                and ey.min() >= 0.0
                and ey.max() <= image_size[1] - 1
            )
    else:
        xi = np.clip(np.floor(lx).astype(np.int64), 0, w - 2)
        yi = np.clip(np.floor(ly).astype(np.int64), 0, h - 2)
        fx = np.clip(lx - xi, 0.0, 1.0)
        fy = np.clip(ly - yi, 0.0, 1.0)
        idx = yi * w + xi
        all_inside = False
    sx, sy = _bilinear(patch, idx, fx, fy)
    g = sx * nx + sy * ny
    # Score: the gradient times the expected sign, its magnitude where the sign is unknown.
    # Where the score is positive it is |g|, so the magnitude tests apply to the score.
    score = np.sign(sign)[:, None] * g
    zero = sign == 0
    if zero.any():
        np.abs(g, out=score, where=zero[:, None])
    # Thresholds in the patch's units (its scale is a power of two: exact).
    lo = min_gradient / patch.scale
    if ratio_bounds is not None:
        ref = ref_magnitude / patch.scale
        off = ref <= 0.0
        hi = np.where(off, np.inf, ratio_bounds[1] * ref)[:, None]
        lo = np.where(off, lo, np.maximum(lo, ratio_bounds[0] * ref))[:, None]
        cand = (score >= lo) & (score <= hi)
    else:
        cand = score >= lo
    if not min_gradient > 0.0:
        cand &= score > 0.0
    if not all_inside:
        inside = (lx >= 0.0) & (lx <= w - 1) & (ly >= 0.0) & (ly <= h - 1)
        if image_size is not None:
            inside &= (
                (px >= 0.0) & (px <= image_size[0] - 1) & (py >= 0.0) & (py <= image_size[1] - 1)
            )
        cand &= inside
    # Local maxima of the score along the normal (strict on one side to break plateaus).
    cand[:, 1:] &= score[:, 1:] > score[:, :-1]
    cand[:, :-1] &= score[:, :-1] >= score[:, 1:]
    neg = np.where(cand, score, -np.inf)
    np.negative(neg, out=neg)
    rows = np.arange(n)[:, None]
    if C == 1:
        best = neg.argmin(axis=1)[:, None]
    elif C >= K:
        best = neg.argsort(axis=1)
    else:
        part = neg.argpartition(C - 1, axis=1)[:, :C]
        order = neg.ravel()[rows * K + part].argsort(axis=1)
        best = part.ravel()[rows * C + order]
    flat = rows * K + best
    valid = cand.ravel()[flat]
    offset = k[best]
    if subpixel:
        # Score at the peak and its two neighbours (wrapped indices where the peak has no
        # neighbour, unused).
        s3 = score.ravel().take(flat[..., None] + _NEIGHBOURS, mode="wrap")
        s_m, s0, s_p = s3[..., 0], s3[..., 1], s3[..., 2]
        denom = s_m - 2.0 * s0 + s_p
        with np.errstate(divide="ignore", invalid="ignore"):
            delta = np.where(inner_k[best] & (denom < 0.0), 0.5 * (s_m - s_p) / denom, 0.0)
        offset = offset + np.minimum(np.maximum(delta, -0.5), 0.5)
    offset = np.where(valid, offset, 0.0)
    gb = g.ravel()[flat]
    if patch.scale != 1.0:
        gb = gb * patch.scale
    gradient = np.where(valid, gb, 0.0)
    return SearchResult(valid.T, offset.T, gradient.T)


# long: the straightforward formulation, kept in one piece to be read as such
def associate_reference(self: Associator, M: np.ndarray, g: Geometry, jacobian: bool):
    """``Associator.associate`` (of ``self``) in the straightforward per-site layout:
    point-to-line residuals at pose ``M``.

    For silhouette sites with an alternative line (``g.alt``), the outermost of the two
    lines along ``g.outward`` is the model line. Each site is then associated with its
    candidate edge point nearest to the model line. Returns (choice (n,), residual (n,),
    J (n, 6) or None).

    The lines (and the pieces of the interaction matrix that depend only on the line) are
    computed once per model edge and gathered per site."""
    R, t = M[:3, :3], M[:3, 3]
    # Per edge (ends P1, P2): D = P2 - P1 and N = P1 x P2, each also with its components
    # rotated twice and once (for the cross products of the interaction matrix), from one
    # gather of the corners: DN (edges, D/N, rotations 0/2/1, xyz).
    buf = self._corner_buf
    np.add(self.model.corners @ R.T, t, out=self._corner_view)
    X = buf[self._dn_index_t.transpose(0, 4, 1, 2, 3)]  # (4, edges, D/N, rotation, xyz)
    DN = X[0] * X[1] - X[2] * X[3]
    l = DN[:, 1, 0] @ self.K_inv
    hyp = np.hypot(l[:, 0], l[:, 1])
    norm = np.maximum(hyp, 1e-300)
    inv = 1.0 / norm
    ee = g.edge
    extra = None
    if g.alt_sites is not None:
        hs = g.alt_sites
        e0 = ee[hs]
        a0 = g.alt[hs]
        l0 = l[e0]
        if len(hs) == 1:
            # numpy's product of a single row by R^T can differ in the last bit from the
            # same row of a larger product: the alternative line from its own product
            # (as computed per site).
            corners = self.model.corners
            A1 = corners[self._e0[a0]] @ R.T + t
            A2 = corners[self._e1[a0]] @ R.T + t
            Na = cross_rows(A1, A2)
            l1 = Na @ self.K_inv
            extra = (A1, A2, Na, l1)
        else:
            l1 = l[a0]
        n0 = hyp[e0]
        ref = g.uv.T[hs]
        d0 = (l0[:, 0] * ref[:, 0] + l0[:, 1] * ref[:, 1] + l0[:, 2]) / n0
        p = ref - d0[:, None] * (l0[:, :2] / n0[:, None])  # reference point on line 0
        o = g.outward.T[hs]
        num = l1[:, 0] * p[:, 0] + l1[:, 1] * p[:, 1] + l1[:, 2]
        den = l1[:, 0] * o[:, 0] + l1[:, 1] * o[:, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = -num / den
        outer = np.isfinite(t1) & (t1 > 0.0)
        if outer.any():
            ee = ee.copy()
            if extra is None:
                ee[hs[outer]] = a0[outer]
            else:  # a 13th "edge": the alternative line of the single site
                A1, A2, Na, l1 = extra
                Da = A2 - A1
                ha = np.hypot(l1[:, 0], l1[:, 1])
                l = np.concatenate((l, l1))
                norm = np.concatenate((norm, np.maximum(ha, 1e-300)))
                inv = 1.0 / norm
                if jacobian:
                    rot = self._rotations
                    dn = np.stack((Da[:, rot], Na[:, rot]), axis=1)  # (1, 2, 3, 3)
                    DN = np.concatenate((DN, dn))
                ee[hs] = len(l) - 1
    # Per edge: line (3), 1 / norm, norm (and DN); one gather per site.
    n = len(ee)
    if jacobian:
        E = np.concatenate((l, inv[:, None], norm[:, None], DN.reshape(-1, 18)), axis=1)[ee]
    else:
        E = np.concatenate((l, inv[:, None], norm[:, None]), axis=1)[ee]
    ns = E[:, 4]
    q = g.q.transpose(2, 1, 0)  # (sites, candidates, xy)
    C = q.shape[1]
    if C > 1:
        num = E[:, 0:1] * q[..., 0] + E[:, 1:2] * q[..., 1] + E[:, 2:3]
        d = num * E[:, 3:4]
        choice = np.where(~g.qinvalid.T, np.abs(d), np.inf).argmin(axis=1)
        flat = np.arange(n) * C + choice
        uv = q.reshape(-1, 2)[flat]
        r = num.ravel()[flat] / ns
    else:
        choice = np.zeros(n, dtype=np.int64)
        uv = q[:, 0]
        r = (E[:, 0] * uv[:, 0] + E[:, 1] * uv[:, 1] + E[:, 2]) / ns
    if not jacobian:
        return choice, r, None
    nc = ns[:, None]
    G = np.concatenate(((uv - r[:, None] * E[:, :2] / nc) / nc, E[:, 3:4]), axis=1)
    h = G @ self.K_inv.T  # = _line_gradient(...) @ K_inv.T
    # J = (h x D, h x N) = h' * (D'', N'') - h'' * (D', N') (' = components rotated once):
    # one product of (h', h'') with ((D'', D'), (N'', N')).
    P = h.take(PERM12, axis=1)[:, None] * E[:, 5:].reshape(n, 2, 3, 3)[:, :, 1:]
    return choice, r, (P[:, :, 0] - P[:, :, 1]).reshape(n, 6)
