"""Moving-edge sites: points sampled along the visible projected edges of the box model.

Paper 001, section III-B (after ViSP's vpMbtDistanceLine / vpMeLine): from a pose ``cMo``,

1. visibility: back-face culling of the box faces with ViSP-like hysteresis (a hidden face
   appears under ``face_angle_appear_deg``, a visible one disappears beyond
   ``face_angle_disappear_deg``); the sampled edges are those adjacent to a visible face
   (exact for a convex box), clipped to the near plane and to the image. Edges shared with a
   *thin* visible face (a few px wide, seen edge-on) are not sampled: they cannot be told from
   that face's silhouette;
2. sites every ``sample_step`` px along each projected edge (``end_margin`` px from its ends),
   each with the edge's image normal (its direction rotated by +90 deg);
3. silhouette alternatives: a silhouette edge whose hidden neighbour face is nearly visible
   (within ``silhouette_lookahead_deg`` of grazing) also offers that face's opposite edge, and
   the direction away from the visible face (``edges.association`` uses the outermost line).

The few corners / faces / edges are handled per visible-face set through tables made once, and,
when the whole box is in front of the camera and inside the image, on Python floats: the same
IEEE operations as the element-wise numpy formulation (``SiteSampler.general``,
``clip_segments``, ``sample_segments``), bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.edges.backend import kernels, use_compiled
from naograsp.perception.edges.box import BoxModel, FaceSetTables
from naograsp.perception.edges.config import TrackerConfig
from naograsp.perception.edges.geometry import clip_segments, row_dots

_ROT90 = np.array([-1.0, 1.0])  # (x, y) -> (-y, x) as (y, x) * _ROT90


@dataclass
class Sites:
    """The sites of one pose."""

    uv: np.ndarray  # (n, 2) pixel of each site
    normal: np.ndarray  # (n, 2) unit image normal of its edge
    edge: np.ndarray  # (n,) index into model.edges
    face_visible: np.ndarray  # per face, at this pose
    edge_config: np.ndarray  # per model edge: bit 0/1 = adjacent face 0/1 visible
    # per site: opposite edge of the nearly visible hidden face (-1: none), and the image
    # direction away from the visible face; both None when no site has an alternative
    alt: np.ndarray | None
    outward: np.ndarray | None


class KernelTables(NamedTuple):
    """``SiteSampler``'s tables as the compiled kernels take them (``SiteSampler.kernel_tables``),
    in ``compiled_sites.sites_kernel``'s argument order."""

    config: np.ndarray  # per visible-face set: each edge's configuration
    silhouette: np.ndarray  # ... whether it is a silhouette edge
    hidden: np.ndarray  # ... its hidden face
    visible: np.ndarray  # ... its visible face
    opposite: np.ndarray  # ... the hidden face's opposite edge
    faces: np.ndarray
    edge_faces: np.ndarray
    e0: np.ndarray  # the edges' first and second corners
    e1: np.ndarray
    camera: np.ndarray  # fx, fy, cx, cy, width, height
    frame_points: np.ndarray  # corners, face centres, face normals

    @property
    def sampler(self) -> tuple[np.ndarray, ...]:
        """The tables before the frame points (``compiled_attempt.pass_kernel``'s order)."""
        return tuple(self)[:10]


class SiteSampler:
    """Samples the sites of a ``BoxModel`` at a pose, for a camera and a ``TrackerConfig`` (read
    at every call: its fields may change between calls)."""

    def __init__(
        self, model: BoxModel, intrinsics: CameraIntrinsics, config: TrackerConfig
    ) -> None:
        self.model = model
        self.cam = intrinsics
        self.config = config
        self._f2 = np.array([intrinsics.fx, intrinsics.fy], dtype=float)
        self._c2 = np.array([intrinsics.cx, intrinsics.cy], dtype=float)
        self._fxy_cxy = tuple(
            float(x) for x in (intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy)
        )
        self._frame_points = np.concatenate([model.corners, model.face_centers, model.normals])
        self._e0 = model.edges[:, 0].copy()
        self._e1 = model.edges[:, 1].copy()
        self._e0_list = self._e0.tolist()
        self._e1_list = self._e1.tolist()
        self._edge_faces_list = model.edge_faces.tolist()
        self._faces_next = np.roll(model.faces, -1, axis=1)
        self._pow2 = 1 << np.arange(len(model.faces), dtype=np.int64)
        self._tables = FaceSetTables.of(model)
        self._constants_key: tuple | None = None
        self._constants_val: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._thresholds: tuple = (None, None, None)  # (face_visible, cosines, thresholds)
        self._kernel_tables: KernelTables | None = None  # for compiled.sites_kernel

    def edge_config(self, vis_mask: int) -> np.ndarray:
        """Each edge's visibility configuration for the visible-face set ``vis_mask`` (a copy)."""
        return self._tables.config[vis_mask].copy()

    def project_edges(
        self, cMo: np.ndarray, edges: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Near-plane clipped projected ends of ``edges`` (m, 2) and a validity mask."""
        R, t = cMo[:3, :3], cMo[:3, 3]
        Pa = self.model.corners[edges[:, 0]] @ R.T + t
        Pb = self.model.corners[edges[:, 1]] @ R.T + t
        near = self.config.near_z
        za, zb = Pa[:, 2], Pb[:, 2]
        ok = (za > near) | (zb > near)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.clip((near - za) / (zb - za), 0.0, 1.0)
        Pn = Pa + s[:, None] * (Pb - Pa)
        Pa = np.where((za < near)[:, None], Pn, Pa)
        Pb = np.where((zb < near)[:, None], Pn, Pb)
        z_a = np.maximum(Pa[:, 2:3], near)
        z_b = np.maximum(Pb[:, 2:3], near)
        a = Pa[:, :2] / z_a * self._f2 + self._c2
        b = Pb[:, :2] / z_b * self._f2 + self._c2
        return a, b, ok

    def _constants(self) -> tuple[float, float, float]:
        """Cosine thresholds of the face (dis)appearance and of the silhouette look-ahead."""
        cfg = self.config
        key = (
            cfg.face_angle_disappear_deg,
            cfg.face_angle_appear_deg,
            cfg.silhouette_lookahead_deg,
        )
        if key != self._constants_key:
            self._constants_key = key
            self._constants_val = (
                np.cos(np.deg2rad(cfg.face_angle_disappear_deg)),
                np.cos(np.deg2rad(cfg.face_angle_appear_deg)),
                -np.sin(np.deg2rad(cfg.silhouette_lookahead_deg)),
            )
        return self._constants_val

    def sample(self, cMo: np.ndarray, face_visible_before: np.ndarray) -> Sites:
        """The sites at pose ``cMo``; ``face_visible_before``: the faces visible at the last
        accepted pose (the visibility hysteresis)."""
        cos_disappear, cos_appear, cos_lookahead = self._constants()
        if use_compiled(self.config):
            sites = self._sample_compiled(
                cMo, face_visible_before, cos_disappear, cos_appear, cos_lookahead
            )
            if sites is not None:
                return sites
        return self.sample_numpy(cMo, face_visible_before)

    def sample_numpy(self, cMo: np.ndarray, face_visible_before: np.ndarray) -> Sites:
        """``sample`` by the numpy sampler (any pose; the compiled one hands over to it when a
        corner is behind the near plane or a sampled edge leaves the image)."""
        cos_disappear, cos_appear, cos_lookahead = self._constants()
        R, t = cMo[:3, :3], cMo[:3, 3]
        # Corners, face centres and face normals in the camera frame (one product).
        Y = self._frame_points @ R.T
        Y[:14] += t
        Pc = Y[:8]
        centers = Y[8:14]
        normals = Y[14:]
        dist = np.sqrt(np.add.reduce(centers * centers, axis=1))  # = np.linalg.norm(axis=1)
        cos = -row_dots(normals, centers) / np.maximum(dist, 1e-12)
        # (the thresholds depend on the faces visible at the last accepted pose: made once each)
        fv = face_visible_before
        cache = self._thresholds
        if cache[0] is not fv or cache[1] != (cos_disappear, cos_appear):
            cache = self._thresholds = (
                fv,
                (cos_disappear, cos_appear),
                np.where(fv, cos_disappear, cos_appear),
            )
        face_visible = cos > cache[2]
        vis_mask = int(face_visible @ self._pow2)
        edge_config = self._tables.config[vis_mask].copy()
        sites = None
        P = Pc.tolist()
        near = self.config.near_z
        if all(p[2] > near for p in P):
            sites = self.in_front(P, vis_mask)
        if sites is None:
            uv, normal, edge = self.general(cMo, Pc, face_visible, edge_config)
        else:
            uv, normal, edge = sites
        alt, outward = self._alternatives(R, t, cos, cos_lookahead, vis_mask, uv, normal, edge)
        return Sites(uv, normal, edge, face_visible, edge_config, alt, outward)

    def _sample_compiled(
        self,
        cMo: np.ndarray,
        face_visible_before: np.ndarray,
        cos_disappear: float,
        cos_appear: float,
        cos_lookahead: float,
    ) -> Sites | None:
        """``sample`` by the compiled kernel (``compiled.sites_kernel``) when the whole box is in
        front of the camera and its sampled edges inside the image (else None: the numpy
        sampler)."""
        cfg = self.config
        conf, sil, hidden, visible, opposite, faces, edge_faces, e0, e1, cam, fp = (
            self.kernel_tables()
        )
        ok, vis_mask, uv, normal, edge, face_visible, alt, outward, any_alt = (
            kernels().sites_kernel(
                np.ascontiguousarray(cMo, dtype=np.float64),
                fp,
                np.ascontiguousarray(face_visible_before, dtype=np.bool_),
                float(cos_disappear),
                float(cos_appear),
                float(cos_lookahead),
                cfg.silhouette_lookahead_deg > 0,
                conf,
                sil,
                hidden,
                visible,
                opposite,
                faces,
                edge_faces,
                e0,
                e1,
                cam,
                float(cfg.near_z),
                float(cfg.image_margin),
                float(cfg.thin_face_px),
                float(cfg.sample_step),
                float(cfg.end_margin),
            )
        )
        if not ok:
            return None
        edge_config = self._tables.config[vis_mask].copy()
        if not any_alt:
            alt = outward = None
        return Sites(uv, normal, edge, face_visible, edge_config, alt, outward)

    def kernel_tables(self) -> KernelTables:
        """The sampler's tables as the compiled kernels take them (``compiled.sites_kernel``):
        per visible-face set the edges' configurations, silhouette flags, hidden / visible faces
        and opposite edges; the faces, edge faces, edge ends, the camera (fx, fy, cx, cy, width,
        height) and the frame points (corners, face centres, face normals). Made once."""
        if self._kernel_tables is None:
            t = self._tables
            sil = np.array([x[0] for x in t.silhouette])
            self._kernel_tables = KernelTables(
                np.ascontiguousarray(np.array(t.config), dtype=np.int64),
                np.ascontiguousarray(sil, dtype=np.bool_),
                *(
                    np.ascontiguousarray(np.array([x[k] for x in t.silhouette]), dtype=np.int64)
                    for k in (1, 2, 3)
                ),
                np.ascontiguousarray(self.model.faces, dtype=np.int64),
                np.ascontiguousarray(self.model.edge_faces, dtype=np.int64),
                np.ascontiguousarray(self._e0, dtype=np.int64),
                np.ascontiguousarray(self._e1, dtype=np.int64),
                np.array(
                    [*self._fxy_cxy, float(self.cam.width), float(self.cam.height)], dtype=float
                ),
                np.ascontiguousarray(self._frame_points, dtype=np.float64),
            )
        return self._kernel_tables

    def _alternatives(
        self,
        R: np.ndarray,
        t: np.ndarray,
        cos: np.ndarray,
        cos_lookahead: float,
        vis_mask: int,
        uv: np.ndarray,
        normal: np.ndarray,
        edge: np.ndarray,
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Silhouette edges (one adjacent face visible) whose hidden face F is nearly visible:
        the silhouette may in fact be F's opposite edge (if F is turning into view), so the
        VVS uses whichever of the two lines is outermost -- continuous across F's appearance.
        Returns the alternative edge per site (-1: none) and the outward directions, or
        (None, None) when no site has an alternative."""
        if self.config.silhouette_lookahead_deg > 0 and len(edge):
            sil, hidden, visible, opposite = self._tables.silhouette[vis_mask]
            use_edge = sil & (cos[hidden] > cos_lookahead)
            if use_edge.any():
                use = use_edge[edge]
                if use.any():
                    alt = np.full(len(edge), -1, dtype=np.int64)
                    outward = np.zeros(normal.shape)
                    eu = edge[use]
                    alt[use] = opposite[eu]
                    # (per-site product, as the rows of a 1-row product can differ)
                    cv = self.model.face_centers[visible[eu]] @ R.T + t
                    cv_uv = self.cam.project(cv)
                    nu = normal[use]
                    side = np.sign(row_dots(nu, uv[use] - cv_uv))
                    outward[use] = side[:, None] * nu
                    return alt, outward
        return None, None

    def in_front(self, P: list, vis_mask: int) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Sites of the sampled edges when every corner (``P``: camera frame, as lists) is in
        front of the near plane and every projected sampled edge inside the image (else None:
        ``general``).

        On Python floats: the same IEEE operations as the element-wise numpy ones of
        ``general``, ``clip_segments`` and ``sample_segments`` (so the same sites, bit for bit),
        without the per-call overhead."""
        cfg = self.config
        fx, fy, cx, cy = self._fxy_cxy
        uvf = [(p[0] / p[2] * fx, p[1] / p[2] * fy) for p in P]
        edges = self._unambiguous_edges(uvf, vis_mask)
        m = cfg.image_margin
        hx = self.cam.width - 1 - m
        hy = self.cam.height - 1 - m
        uvc = [(x + cx, y + cy) for x, y in uvf]  # (the same sums as per edge end)
        E0, E1 = self._e0_list, self._e1_list
        ca, d = [], []
        for e in edges:
            ax, ay = a = uvc[E0[e]]
            bx, by = uvc[E1[e]]
            if not (m <= ax <= hx and m <= ay <= hy and m <= bx <= hx and m <= by <= hy):
                return None  # clipped: general path
            # Clipping (t0 = 0, t1 = 1) gives cb = a + (b - a); sampling uses cb - a.
            ca.append(a)
            d.append((ax + (bx - ax) - ax, ay + (by - ay) - ay))
        if not edges:
            return None
        return self._sample_unclipped(edges, ca, d)

    def _unambiguous_edges(self, uvf: list, vis_mask: int) -> list[int]:
        """The sampled edges of ``vis_mask`` less those between two visible faces of which one
        is thin (they lie within a few pixels of the thin face's silhouette: ambiguous; the
        silhouette is sampled)."""
        edges = self._tables.sampled[vis_mask]
        thin_px = self.config.thin_face_px
        if thin_px > 0:
            thin = self._thin_faces(uvf, vis_mask, thin_px)
            if thin:
                ef = self._edge_faces_list
                conf = self._tables.config_list[vis_mask]
                edges = [
                    e for e in edges if not (ef[e][0] in thin or ef[e][1] in thin) or conf[e] != 3
                ]
        return edges

    def _sample_unclipped(
        self, edges: list[int], ca: list, d: list
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``sample_segments`` of the segments from ``ca`` along ``d`` (lists of pairs), on
        Python floats up to the per-site arrays; ``edges``: the segments' model edges."""
        step, margin = self.config.sample_step, self.config.end_margin
        dd = np.array(d)
        lengths = np.hypot(dd[:, 0], dd[:, 1]).tolist()
        tab, counts, total = [], [], 0
        for (ax, ay), (dx, dy), length in zip(ca, d, lengths, strict=True):
            usable = length - 2.0 * margin
            count = math.floor(usable / step) + 1 if usable >= 0.0 else 0
            if length < 1e-9:
                count = 0
            start = margin + 0.5 * (usable - (count - 1) * step)
            div = max(length, 1e-12)
            tab.append((ax, ay, dx / div, dy / div, start, total))
            counts.append(count)
            total += count
        if total == 0:
            return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
        ts = np.array(tab).repeat(counts, axis=0)  # one row per site
        s = ts[:, 4] + (np.arange(total) - ts[:, 5]) * step
        ds = ts[:, 2:4]
        uv = ts[:, :2] + s[:, None] * ds
        normal = ds[:, ::-1] * _ROT90
        return uv, normal, np.array(edges).repeat(counts)

    def _thin_faces(self, uvf: list, vis_mask: int, thin_px: float) -> set:
        """Visible faces whose projected width (area / longest side, px) is below ``thin_px``
        (``_face_thickness`` on Python floats: the shoelace sum from 0 in corner order, the four
        side lengths, NaN if any side is NaN; unrolled)."""
        thin = set()
        sqrt = math.sqrt
        for f, (c0, c1, c2, c3) in self._tables.face_corners[vis_mask]:
            x0, y0 = uvf[c0]
            x1, y1 = uvf[c1]
            x2, y2 = uvf[c2]
            x3, y3 = uvf[c3]
            area = 0.0
            area += x0 * y1 - x1 * y0
            area += x1 * y2 - x2 * y1
            area += x2 * y3 - x3 * y2
            area += x3 * y0 - x0 * y3
            dx = x1 - x0
            dy = y1 - y0
            s0 = sqrt(dx * dx + dy * dy)
            dx = x2 - x1
            dy = y2 - y1
            s1 = sqrt(dx * dx + dy * dy)
            dx = x3 - x2
            dy = y3 - y2
            s2 = sqrt(dx * dx + dy * dy)
            dx = x0 - x3
            dy = y0 - y3
            s3 = sqrt(dx * dx + dy * dy)
            if s0 != s0 or s1 != s1 or s2 != s2 or s3 != s3:
                longest = math.nan
            else:
                longest = max(s0, s1, s2, s3)
            if 0.5 * abs(area) / max(longest, 1e-12) < thin_px:
                thin.add(f)
        return thin

    def _face_thickness(self, uvf: np.ndarray | None) -> np.ndarray:
        """Projected width (px) of each face: area / longest side (inf if behind the camera).

        ``uvf``: the corners' (x/z fx, y/z fy), None if a corner is behind the near plane."""
        if uvf is None:
            return np.full(len(self.model.faces), np.inf)
        q = uvf[self.model.faces]  # (6, 4, 2)
        qn = uvf[self._faces_next]
        area = 0.5 * np.abs(np.sum(q[..., 0] * qn[..., 1] - qn[..., 0] * q[..., 1], axis=1))
        longest = np.max(np.linalg.norm(qn - q, axis=2), axis=1)
        return area / np.maximum(longest, 1e-12)

    def general(
        self, cMo: np.ndarray, Pc: np.ndarray, face_visible: np.ndarray, edge_config: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The sites by the element-wise numpy formulation (any pose: corners behind the near
        plane, edges leaving the image)."""
        cfg = self.config
        model = self.model
        sampled = edge_config != 0
        in_front = bool((Pc[:, 2] > cfg.near_z).all())
        uvf = Pc[:, :2] / Pc[:, 2:3] * self._f2 if in_front else None
        if cfg.thin_face_px > 0:
            thin = face_visible & (self._face_thickness(uvf) < cfg.thin_face_px)
            if thin.any():
                ft = thin[model.edge_faces]
                sampled &= ~((edge_config == 3) & (ft[:, 0] | ft[:, 1]))
        vis_idx = np.flatnonzero(sampled)
        if in_front:
            uv_corners = uvf + self._c2
            a = uv_corners[self._e0[vis_idx]]
            b = uv_corners[self._e1[vis_idx]]
            ok = np.ones(len(vis_idx), dtype=bool)
        else:
            a, b, ok = self.project_edges(cMo, model.edges[vis_idx])
        m = cfg.image_margin
        lo = np.array([m, m])
        hi = np.array([self.cam.width - 1 - m, self.cam.height - 1 - m])
        ca, cb, inside = clip_segments(a, b, lo, hi)
        keep = ok & inside
        # Keep the original orientation a->b (clipping preserves it).
        uv, normal, seg = sample_segments(ca[keep], cb[keep], cfg.sample_step, cfg.end_margin)
        return uv, normal, vis_idx[keep][seg]


def sample_segments(
    a: np.ndarray, b: np.ndarray, step: float, end_margin: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sites every ``step`` px along segments a[i]-b[i], keeping ``end_margin`` px from the ends.

    Returns ``(uv (n, 2), normal (n, 2), segment index (n,))``; the normal is the segment
    direction a->b rotated by +90 deg, so its orientation is tied to the edge's orientation."""
    d = b - a
    length = np.hypot(d[:, 0], d[:, 1])
    usable = length - 2.0 * end_margin
    count = np.where(usable >= 0.0, np.floor(usable / step).astype(np.int64) + 1, 0)
    count[length < 1e-9] = 0
    total = int(count.sum())
    if total == 0:
        empty = np.zeros((0, 2))
        return empty, empty, np.zeros(0, dtype=np.int64)
    seg = np.repeat(np.arange(len(a)), count)
    # Per segment: a (2), direction (2), start (1), first site index (1); one gather per site.
    tab = np.empty((len(a), 6))
    tab[:, :2] = a
    np.divide(d, np.maximum(length, 1e-12)[:, None], out=tab[:, 2:4])
    tab[:, 4] = end_margin + 0.5 * (usable - (count - 1) * step)
    tab[:, 5] = np.cumsum(count) - count
    ts = tab[seg]
    s = ts[:, 4] + (np.arange(total) - ts[:, 5]) * step
    ds = ts[:, 2:4]
    uv = ts[:, :2] + s[:, None] * ds
    normal = ds[:, ::-1] * _ROT90
    return uv, normal, seg
