"""Association of the moving-edge sites with the model lines at a pose: the residuals of eq. 8
(paper 001) and their interaction matrix, as the virtual visual servoing needs them.

At every VVS iteration (``edges.robust.vvs``) each site is associated with its candidate edge
point nearest to the current projected model line (the multiple-hypothesis moving edges of
Comport / Marchand's tracker), and a silhouette site whose hidden neighbour face is near grazing
uses the outermost of its line and that face's opposite edge (``edges.sites``), so that a face
turning into view pulls the pose instead of being rejected as outliers.

The arrays are small (a few dozen sites), so the cost is the number of numpy calls, not
arithmetic: the lines and the line-dependent parts of the interaction matrix
(``edges.geometry.point_to_line_interaction``) are computed once per model edge and gathered per
site, with the site axis last, into buffers made once. The same IEEE operations run in the same
order as in the straightforward per-site formulation, so the results are bit for bit the same
(``tests/test_edge_tracker.py``).
"""

from __future__ import annotations

import numpy as np

from naograsp.perception.edges.box import BoxModel
from naograsp.perception.edges.geometry import PERM12, cross_rows
from naograsp.perception.edges.moving_edges import SearchResult
from naograsp.perception.edges.sites import Sites

# Per-edge D and N are kept with their components rotated 0, 2 and 1 times (in that order).
_ROTATION_ORDER = (0, 2, 1)


class Geometry:
    """Per-site inputs of the VVS, site axis last: each site's model edge ``edge`` (n,) and
    alternative silhouette edge ``alt`` (-1 if none; None if no site has one), its candidate
    edge points ``q``
    (x / y, C, n) and which of them are invalid (``qinvalid`` (C, n)); for the sites with an
    alternative, the sampled point ``uv`` and the outward direction ``outward`` (2, n; None
    when no site has one).

    A geometry may be the first sites of another one (``prefix``): its arrays are then views of
    the other's, and ``qxy`` (the candidates flattened, (2, C * stride)) is the other's."""

    __slots__ = (
        "edge",
        "alt",
        "q",
        "qinvalid",
        "uv",
        "outward",
        "stride",
        "alt_sites",
        "alt_e0",
        "alt_a0",
        "alt_ref",
        "alt_out",
        "q0t",
        "q1t",
        "qxy",
        "cols",
        "_work",
    )

    def __init__(
        self,
        edge: np.ndarray,
        alt: np.ndarray | None,
        q: np.ndarray,
        qinvalid: np.ndarray,
        uv: np.ndarray | None,
        outward: np.ndarray | None,
        parent: Geometry | None = None,
    ) -> None:
        self.edge = edge
        self.alt = alt
        self.q = q
        self.qinvalid = qinvalid
        self.uv = uv
        self.outward = outward
        self.alt_sites = None
        if uv is not None:
            alt_sites = (alt >= 0).nonzero()[0]
            if len(alt_sites):
                self.alt_sites = alt_sites
                self.alt_e0 = edge.take(alt_sites)
                self.alt_a0 = alt.take(alt_sites)
                self.alt_ref = uv.take(alt_sites, axis=1)  # (2, k)
                self.alt_out = outward.take(alt_sites, axis=1)
        C, n = q.shape[1:]
        if C > 1:  # (with one candidate: qxy = the (2, n) points)
            self.q0t = q[0]
            self.q1t = q[1]
            self.stride = n if parent is None else parent.stride
            self.qxy = q.reshape(2, C * n) if parent is None else parent.qxy
        else:
            self.q0t = self.q1t = None
            self.stride = n
            self.qxy = q[:, 0]
        self.cols = np.arange(n)
        self._work: _Work | None = None  # Associator.associate's buffers

    def prefix(self, m: int) -> Geometry:
        """The geometry of the first ``m`` sites (views)."""
        return Geometry(
            self.edge[:m],
            None if self.alt is None else self.alt[:m],
            self.q[:, :, :m],
            self.qinvalid[:, :m],
            None if self.uv is None else self.uv[:, :m],
            None if self.outward is None else self.outward[:, :m],
            self,
        )


class _Work:
    """Per-site buffers of ``Associator.associate`` for n sites with C candidates each (site
    axis last), and the views of them it uses (made once)."""

    __slots__ = ("ET", "l01", "EDN", "num", "tmp", "G", "G2", "P", "J", "J3")

    def __init__(self, n: int, C: int) -> None:
        ET = self.ET = np.empty((23, n))  # the per-edge table's columns of the sites' edges
        self.l01 = ET[0:2]
        self.EDN = ET[5:].reshape(2, 3, 3, n)[:, 1:]
        self.num = np.empty((C, n))
        self.tmp = np.empty((C, n))
        self.G = np.empty((3, n))
        self.G2 = self.G[0:2]
        self.P = np.empty((2, 2, 3, n))
        self.J = np.empty((n, 6))  # C order, as the VVS's products expect it
        self.J3 = self.J.T.reshape(2, 3, n)
        assert np.shares_memory(self.J3, self.J)


def geometry_of(sites: Sites, idx: np.ndarray, res: SearchResult) -> Geometry:
    """VVS inputs for the sites ``idx`` with the candidates of the search ``res``: the points
    ``uv + offset * normal`` of each candidate."""
    uv = sites.uv.T.take(idx, axis=1)
    q = uv[:, None] + res.offset_cn.take(idx, axis=1) * sites.normal.T.take(idx, axis=1)[:, None]
    alt = None if sites.alt is None else sites.alt.take(idx)
    any_alt = alt is not None and bool((alt >= 0).any())
    return Geometry(
        sites.edge.take(idx),
        alt,
        q,
        ~res.valid_cn.take(idx, axis=1),
        uv if any_alt else None,
        sites.outward.T.take(idx, axis=1) if any_alt else None,
    )


class Associator:
    """Residuals and interaction matrices of the sites of a ``BoxModel`` seen by a camera of
    inverse intrinsic matrix ``K_inv``; holds the per-edge tables and buffers."""

    def __init__(self, model: BoxModel, K_inv: np.ndarray) -> None:
        self.model = model
        self.K_inv = K_inv
        n_edges = len(model.edges)
        self._e0 = model.edges[:, 0].copy()
        self._e1 = model.edges[:, 1].copy()
        # Camera-frame corners (flattened) followed by a 1, and the gather indices giving the
        # factors of DN = X0 * X1 - X2 * X3: for rotation k of the components (c -> c + k),
        # D = P2 - P1 as P2 * 1 - P1 * 1 and N = P1 x P2.
        n_corners = len(model.corners)
        self._corner_buf = np.ones(3 * n_corners + 1)
        self._corner_view = self._corner_buf[:-1].reshape(-1, 3)  # (a view)
        one = 3 * n_corners
        c3 = np.arange(3)
        idx = np.empty((4, n_edges, 2, 3, 3), dtype=np.int64)
        for slot, k in enumerate(_ROTATION_ORDER):
            rot = [(c3 + k + j) % 3 for j in range(3)]  # components rotated k, k+1, k+2 times
            a = [3 * model.edges[:, 0, None] + r_ for r_ in rot]
            b = [3 * model.edges[:, 1, None] + r_ for r_ in rot]
            idx[0, :, 0, slot], idx[1, :, 0, slot] = b[0], one
            idx[2, :, 0, slot], idx[3, :, 0, slot] = a[0], one
            idx[0, :, 1, slot], idx[1, :, 1, slot] = a[1], b[2]
            idx[2, :, 1, slot], idx[3, :, 1, slot] = a[2], b[1]
        self._rotations = np.array([(c3 + k) % 3 for k in _ROTATION_ORDER])  # (slot, xyz)
        # The per-edge buffers, edge axis last: the gathered factors X0..X3 of DN (from
        # ``_dn_index_t``), and the table TT (23, edges) of the line l (3 rows), 1 / norm,
        # norm and DN (18 rows, as (D/N, rotation slot, xyz)), those four as views of it; then
        # the unclamped norm and a temporary.
        self._dn_index_t = np.ascontiguousarray(idx.transpose(0, 2, 3, 4, 1))
        self._K_inv_t = K_inv.T
        gathered = np.empty(self._dn_index_t.shape)
        table = np.empty((23, n_edges))
        dn = table[5:].reshape(2, 3, 3, n_edges)
        assert np.shares_memory(dn, table)
        self._dn_gather = gathered
        self._edge_work = (
            *gathered,
            dn,
            table,
            table[0:3],
            np.empty(n_edges),
            table[4],
            table[3],
            np.empty(dn.shape),
        )
        self._table_pose: bytes | None = None  # the pose the table is of
        self._table13 = np.empty((23, n_edges + 1))  # TT and a 13th line (``_outermost``)
        # Per-site buffers by (sites, candidates): at most two geometries are in use at once
        # (an attempt's sites and the subset its VVS runs on), and they differ in size.
        self._works: dict[tuple[int, int], _Work] = {}

    def associate(
        self, M: np.ndarray, g: Geometry, jacobian: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Point-to-line residuals at pose ``M``. Returns (choice (n,), residual (n,), J (n, 6)
        or None).

        For silhouette sites with an alternative line (``g.alt``), the outermost of the two
        lines along ``g.outward`` is the model line. Each site is then associated with its
        candidate edge point nearest to the model line.

        The per-edge table (line, 1 / norm, norm, DN) and the per-site arrays are kept with the
        site (edge) axis last, so that the per-site factors broadcast along rows instead of
        columns, and are written into buffers made once (per associator, per geometry). The same
        elementwise operations run in the same order; the matrix products are the same BLAS
        products on transposed operands (``K_inv^T N^T = (N K_inv)^T`` and
        ``K_inv G^T = (G K_inv^T)^T``, equal bit for bit: ``tests/test_edge_tracker.py``), and
        ``J`` is written into a C-ordered (n, 6) array as before."""
        self._edge_table(M)
        TT, lT, hyp = self._edge_work[5:8]
        ee = g.edge
        if g.alt_sites is not None:
            TT, ee = self._outermost(M, g, TT, lT, hyp)
        w = g._work
        if w is None:  # per-site buffers, shared by the geometries with as many sites
            key = (len(ee), g.q.shape[1])
            w = g._work = self._works.get(key) or self._works.setdefault(key, _Work(*key))
        ET = TT.take(ee, axis=1, out=w.ET, mode="clip")
        ns = ET[4]
        if g.q0t is not None:
            num, d = w.num, w.tmp
            np.multiply(ET[0], g.q0t, out=num)
            np.multiply(ET[1], g.q1t, out=d)
            np.add(num, d, out=num)
            np.add(num, ET[2], out=num)
            np.multiply(num, ET[3], out=d)
            np.absolute(d, out=d)
            np.putmask(d, g.qinvalid, np.inf)
            choice = d.argmin(axis=0)
            flat = choice * len(ee)
            flat += g.cols
            r = num.take(flat) / ns
            if g.stride != len(ee):  # a prefix: its candidates are those of a longer geometry
                flat = choice * g.stride
                flat += g.cols
            uv = g.qxy.take(flat, axis=1)
        else:
            choice = np.zeros(len(ee), dtype=np.int64)
            uv = g.qxy
            r = (ET[0] * uv[0] + ET[1] * uv[1] + ET[2]) / ns
        if not jacobian:
            return choice, r, None
        return choice, r, self._jacobian(r, uv, ET, w)

    def _edge_table(self, M: np.ndarray) -> None:
        """Fill the per-edge table at pose ``M``: line, 1 / norm, norm and DN of each edge (kept
        while the pose is the same: a frame's first estimation step is at the last frame's
        final pose)."""
        pose = M.tobytes()
        if pose == self._table_pose:
            return
        self._table_pose = pose
        np.add(self.model.corners @ M[:3, :3].T, M[:3, 3], out=self._corner_view)
        X0, X1, X2, X3, DN, TT, lT, hyp, norm, inv, tmp = self._edge_work
        self._corner_buf.take(self._dn_index_t, out=self._dn_gather, mode="clip")
        np.multiply(X0, X1, out=DN)
        np.multiply(X2, X3, out=tmp)
        np.subtract(DN, tmp, out=DN)
        np.matmul(self._K_inv_t, DN[1, 0], out=lT)
        np.hypot(lT[0], lT[1], out=hyp)
        np.maximum(hyp, 1e-300, out=norm)
        np.divide(1.0, norm, out=inv)

    def _outermost(
        self, M: np.ndarray, g: Geometry, TT: np.ndarray, lT: np.ndarray, hyp: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The per-edge table and the sites' model edges, with the alternative edge where it is
        the outermost line along the outward direction (from the site's point on its own line).

        With a single such site, its alternative line comes from its own 1-row products (numpy's
        product of a single row by R^T can differ in the last bit from the same row of a larger
        product; the line is computed as per site): if it is the outermost, it is appended to
        the table as a 13th line."""
        hs = g.alt_sites
        a0 = g.alt_a0
        if len(hs) > 1:
            outer = self._outer(g, lT, hyp, lT.take(a0, axis=1))
            if outer is None:
                return TT, g.edge
            ee = g.edge.copy()
            ee[hs[outer]] = a0[outer]
            return TT, ee
        R, t = M[:3, :3], M[:3, 3]
        corners = self.model.corners
        A1 = corners[self._e0[a0]] @ R.T + t
        A2 = corners[self._e1[a0]] @ R.T + t
        Na = cross_rows(A1, A2)
        l1 = Na @ self.K_inv
        if self._outer(g, lT, hyp, l1.T) is None:
            return TT, g.edge
        T = self._table13
        T[:, :-1] = TT
        T[0:3, -1] = l1[0]
        norm = np.maximum(np.hypot(l1[:, 0], l1[:, 1]), 1e-300)
        T[3, -1] = np.divide(1.0, norm)[0]
        T[4, -1] = norm[0]
        rot = self._rotations
        T[5:, -1] = np.stack(((A2 - A1)[:, rot], Na[:, rot]), axis=1).reshape(18)
        ee = g.edge.copy()
        ee[hs] = len(self.model.edges)
        return T, ee

    @staticmethod
    def _outer(g: Geometry, lT: np.ndarray, hyp: np.ndarray, l1: np.ndarray) -> np.ndarray | None:
        """Mask of the alternative sites whose alternative line ``l1`` (3, k) lies beyond their
        own line along the outward direction (None: none)."""
        e0 = g.alt_e0
        l0 = lT.take(e0, axis=1)
        n0 = hyp.take(e0)
        ref = g.alt_ref
        d0 = (l0[0] * ref[0] + l0[1] * ref[1] + l0[2]) / n0
        p = ref - d0 * (l0[:2] / n0)  # reference point on line 0
        o = g.alt_out
        num = l1[0] * p[0] + l1[1] * p[1] + l1[2]
        den = l1[0] * o[0] + l1[1] * o[1]
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = -num / den
        outer = np.isfinite(t1) & (t1 > 0.0)
        return outer if outer.any() else None

    def _jacobian(self, r: np.ndarray, uv: np.ndarray, ET: np.ndarray, w: _Work) -> np.ndarray:
        """Interaction matrix (n, 6) of the residuals ``r`` of the points ``uv`` (2, n) to the
        lines of the gathered table ``ET``."""
        ns = ET[4]
        G, G2 = w.G, w.G2
        np.multiply(r, w.l01, out=G2)
        np.divide(G2, ns, out=G2)
        np.subtract(uv, G2, out=G2)
        np.divide(G2, ns, out=G2)
        G[2] = ET[3]
        h = self.K_inv @ G  # = (_line_gradient(...) @ K_inv.T)^T
        # J = (h x D, h x N) = h' * (D'', N'') - h'' * (D', N') (' = components rotated once):
        # one product of (h', h'') with ((D'', D'), (N'', N')).
        P = w.P
        np.multiply(h.take(PERM12, axis=0), w.EDN, out=P)
        np.subtract(P[:, 0], P[:, 1], out=w.J3)
        return w.J
