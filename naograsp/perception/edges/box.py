"""The tracked object's model: a box (the cube) and its visible faces and edges.

Paper 001, section III-B: the tracker projects a CAD model of the object, here a box, and
searches its visible edges in the image. Visibility is back-face culling of the faces
(ViSP-like appear / disappear angles, applied in ``edges.sites``); for a convex box the
visible edges are those adjacent to a visible face. ``FaceSetTables`` holds, for each of the
64 sets of visible faces, what the site sampling needs of the edges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class BoxModel:
    """A box centred at the object-frame origin, axes along the object axes.

    Attributes (object frame, metres):
      ``size`` (3,), ``corners`` (8, 3) (corner ``i`` has sign ``+`` on axis ``k`` iff bit ``k``
      of ``i`` is set), ``edges`` (12, 2) corner indices, ``faces`` (6, 4) corner indices
      counter-clockwise seen from outside, ``normals`` (6, 3) outward unit normals,
      ``face_centers`` (6, 3), ``edge_faces`` (12, 2) the two faces adjacent to each edge,
      ``edge_opposite`` (12, 2) the edge opposite to each edge in each of those two faces.
      Faces are ordered +x, -x, +y, -y, +z, -z.
    """

    def __init__(self, size_xyz: float | tuple[float, float, float] | np.ndarray) -> None:
        size = np.broadcast_to(np.asarray(size_xyz, dtype=float), (3,)).copy()
        if np.any(size <= 0):
            raise ValueError(f"box size must be positive, got {size}")
        self.size = size
        half = size / 2.0
        bits = (np.arange(8)[:, None] >> np.arange(3)[None, :]) & 1
        self.corners = (2.0 * bits - 1.0) * half

        faces, normals = [], []
        for axis in range(3):
            b, c = (axis + 1) % 3, (axis + 2) % 3
            for s in (1, -1):
                base = (1 << axis) if s > 0 else 0
                # (b-, c-), (b+, c-), (b+, c+), (b-, c+): counter-clockwise about +axis.
                quad = [base, base | (1 << b), base | (1 << b) | (1 << c), base | (1 << c)]
                faces.append(quad if s > 0 else quad[::-1])
                n = np.zeros(3)
                n[axis] = s
                normals.append(n)
        self.faces = np.array(faces, dtype=np.int64)
        self.normals = np.array(normals)
        self.face_centers = self.normals * half

        edges, edge_faces = [], []
        for i in range(8):
            for axis in range(3):
                j = i | (1 << axis)
                if j == i:
                    continue
                edges.append((i, j))
                adj = [
                    2 * other + (0 if (i >> other) & 1 else 1)
                    for other in range(3)
                    if other != axis
                ]
                edge_faces.append(adj)
        self.edges = np.array(edges, dtype=np.int64)
        self.edge_faces = np.array(edge_faces, dtype=np.int64)
        index = {frozenset(map(int, e)): k for k, e in enumerate(self.edges)}
        opposite = np.zeros((12, 2), dtype=np.int64)
        for k, e in enumerate(self.edges):
            for side, f in enumerate(self.edge_faces[k]):
                quad = [int(c) for c in self.faces[f]]
                rest = [c for c in quad if c not in (int(e[0]), int(e[1]))]
                opposite[k, side] = index[frozenset(rest)]
        self.edge_opposite = opposite

    def topology(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(faces, edges, edge_faces, edge_opposite): what the face-set tables depend on."""
        return self.faces, self.edges, self.edge_faces, self.edge_opposite

    def face_cosines(self, cMo: np.ndarray) -> np.ndarray:
        """Cosine of the angle between each face's outward normal and the face-to-camera ray."""
        R, t = cMo[:3, :3], cMo[:3, 3]
        centers = self.face_centers @ R.T + t
        normals = self.normals @ R.T
        dist = np.linalg.norm(centers, axis=1)
        return -np.einsum("ij,ij->i", normals, centers) / np.maximum(dist, 1e-12)

    def visible_faces(self, cMo: np.ndarray, max_angle_deg: float = 89.0) -> np.ndarray:
        """Back-face culling: faces seen under less than ``max_angle_deg`` from their normal."""
        return self.face_cosines(cMo) > np.cos(np.deg2rad(max_angle_deg))

    def visible_edges(self, face_visible: np.ndarray) -> np.ndarray:
        """Edges adjacent to at least one visible face."""
        return face_visible[self.edge_faces].any(axis=1)


@dataclass
class FaceSetTables:
    """Per visible-face set (bit f = face f visible): each edge's visibility configuration (as
    an array and a list), the sampled edges, the visible faces with their corners, and, for
    silhouette edges, the hidden / visible adjacent faces and the hidden face's opposite edge."""

    config: list[np.ndarray]
    config_list: list[list[int]]
    sampled: list[list[int]]
    face_corners: list[list[tuple[int, tuple[int, ...]]]]
    silhouette: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]

    @classmethod
    def of(cls, model: BoxModel) -> FaceSetTables:
        """The tables of ``model``'s topology (faces, edge faces, opposite edges: the same for
        every box), made once per process and shared (read-only: the samplers only read them)."""
        key = tuple(np.ascontiguousarray(a, dtype=np.int64).tobytes() for a in model.topology())
        out = _TABLES.get(key)
        if out is None:
            out = _TABLES[key] = cls._build(model)
        return out

    @classmethod
    def _build(cls, model: BoxModel) -> FaceSetTables:
        n_faces, n_edges = len(model.faces), len(model.edges)
        faces = model.faces.tolist()
        rows = np.arange(n_edges)
        out = cls([], [], [], [], [])
        for mask in range(1 << n_faces):
            vis = ((mask >> np.arange(n_faces)) & 1).astype(bool)
            fv = vis[model.edge_faces]
            conf = fv[:, 0].astype(np.int64) | (fv[:, 1].astype(np.int64) << 1)
            hidden_side = np.where(conf == 1, 1, 0)
            out.config.append(conf)
            out.config_list.append(conf.tolist())
            out.sampled.append(np.flatnonzero(conf).tolist())
            out.face_corners.append([(f, tuple(faces[f])) for f in np.flatnonzero(vis).tolist()])
            out.silhouette.append(
                (
                    (conf == 1) | (conf == 2),
                    model.edge_faces[rows, hidden_side],
                    model.edge_faces[rows, 1 - hidden_side],
                    model.edge_opposite[rows, hidden_side],
                )
            )
        for a in out.config:
            a.setflags(write=False)
        for sil in out.silhouette:
            for a in sil:
                a.setflags(write=False)
        return out


_TABLES: dict[tuple[bytes, ...], FaceSetTables] = {}
