"""The compiled site sampler of the edge tracker (``sites.SiteSampler.sample`` for a box wholly
in front of the camera): visibility with hysteresis, thin faces, sites along the in-image edges
and the silhouette's alternatives, the same operations as the numpy sampler
(``tests/test_edge_compiled.py`` checks it against it). See ``compiled.py`` for the cache."""

from __future__ import annotations

import math

import numpy as np

from naograsp.perception.edges.jit import _jit


@_jit
def sites_kernel(
    M: np.ndarray,
    frame_points: np.ndarray,
    visible_before: np.ndarray,
    cos_disappear: float,
    cos_appear: float,
    cos_lookahead: float,
    lookahead: bool,
    config_tab: np.ndarray,
    sil_tab: np.ndarray,
    hidden_tab: np.ndarray,
    visible_tab: np.ndarray,
    opposite_tab: np.ndarray,
    faces: np.ndarray,
    edge_faces: np.ndarray,
    e0: np.ndarray,
    e1: np.ndarray,
    cam: np.ndarray,
    near: float,
    margin: float,
    thin_px: float,
    step: float,
    end_margin: float,
) -> tuple[bool, int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
    """``SiteSampler.sample`` when every corner is in front of the near plane and every sampled
    projected edge inside the image (``SiteSampler.in_front``; else the first output is False and
    the numpy sampler runs): face visibility with hysteresis, the sampled edges less those
    shared with a thin visible face, sites every ``step`` px, and the silhouette alternatives.

    ``frame_points``: the model's corners (8), face centres (6) and face normals (6);
    ``cam`` = (fx, fy, cx, cy, width, height). Returns (ok, visible-face mask, uv, normal, edge,
    face_visible, alt, outward, any alternative)."""
    n_faces = faces.shape[0]
    nc = frame_points.shape[0] - 2 * n_faces
    Y = np.empty((frame_points.shape[0], 3))
    for i in range(frame_points.shape[0]):
        for a in range(3):
            Y[i, a] = (
                frame_points[i, 0] * M[a, 0]
                + frame_points[i, 1] * M[a, 1]
                + frame_points[i, 2] * M[a, 2]
            )
            if i < nc + n_faces:
                Y[i, a] += M[a, 3]
    fx, fy, cx, cy, width, height = cam[0], cam[1], cam[2], cam[3], cam[4], cam[5]
    cosf = np.empty(n_faces)
    face_visible = np.zeros(n_faces, dtype=np.bool_)
    vis_mask = 0
    for f in range(n_faces):
        c = Y[nc + f]
        nn = Y[nc + n_faces + f]
        dist = math.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
        cosf[f] = -(nn[0] * c[0] + nn[1] * c[1] + nn[2] * c[2]) / max(dist, 1e-12)
        thr = cos_disappear if visible_before[f] else cos_appear
        if cosf[f] > thr:
            face_visible[f] = True
            vis_mask += 1 << f
    empty2 = np.zeros((0, 2))
    empty1 = np.zeros(0, dtype=np.int64)
    for i in range(nc):
        if not Y[i, 2] > near:
            return False, vis_mask, empty2, empty2, empty1, face_visible, empty1, empty2, False
    ux = np.empty(nc)  # x / z fx, y / z fy
    uy = np.empty(nc)
    for i in range(nc):
        ux[i] = Y[i, 0] / Y[i, 2] * fx
        uy[i] = Y[i, 1] / Y[i, 2] * fy
    thin = np.zeros(n_faces, dtype=np.bool_)
    if thin_px > 0:
        for f in range(n_faces):
            if not face_visible[f]:
                continue
            area = 0.0
            longest = 0.0
            nan_side = False
            for k in range(4):
                p = faces[f, k]
                q = faces[f, (k + 1) % 4]
                area += ux[p] * uy[q] - ux[q] * uy[p]
                dx = ux[q] - ux[p]
                dy = uy[q] - uy[p]
                s = math.sqrt(dx * dx + dy * dy)
                if s != s:
                    nan_side = True
                elif s > longest:
                    longest = s
            if nan_side:
                longest = np.nan
            if 0.5 * abs(area) / max(longest, 1e-12) < thin_px:
                thin[f] = True
    conf = config_tab[vis_mask]
    E = conf.shape[0]
    hx = width - 1 - margin
    hy = height - 1 - margin
    sel = np.empty(E, dtype=np.int64)
    ns = 0
    for e in range(E):
        if conf[e] == 0:
            continue
        if conf[e] == 3 and (thin[edge_faces[e, 0]] or thin[edge_faces[e, 1]]):
            continue
        sel[ns] = e
        ns += 1
    if ns == 0:
        return False, vis_mask, empty2, empty2, empty1, face_visible, empty1, empty2, False
    seg = np.empty((ns, 6))  # a (2), direction (2), start, count
    total = 0
    for k in range(ns):
        e = sel[k]
        ax = ux[e0[e]] + cx
        ay = uy[e0[e]] + cy
        bx = ux[e1[e]] + cx
        by = uy[e1[e]] + cy
        if not (
            margin <= ax <= hx and margin <= ay <= hy and margin <= bx <= hx and margin <= by <= hy
        ):
            return False, vis_mask, empty2, empty2, empty1, face_visible, empty1, empty2, False
        dx = ax + (bx - ax) - ax
        dy = ay + (by - ay) - ay
        length = math.hypot(dx, dy)
        usable = length - 2.0 * end_margin
        count = int(math.floor(usable / step)) + 1 if usable >= 0.0 else 0
        if length < 1e-9:
            count = 0
        div = max(length, 1e-12)
        seg[k, 0] = ax
        seg[k, 1] = ay
        seg[k, 2] = dx / div
        seg[k, 3] = dy / div
        seg[k, 4] = end_margin + 0.5 * (usable - (count - 1) * step)
        seg[k, 5] = count
        total += count
    uv = np.empty((total, 2))
    normal = np.empty((total, 2))
    edge = np.empty(total, dtype=np.int64)
    alt = np.full(total, -1, dtype=np.int64)
    outward = np.zeros((total, 2))
    j = 0
    for k in range(ns):
        for i in range(int(seg[k, 5])):
            s = seg[k, 4] + float(i) * step
            uv[j, 0] = seg[k, 0] + s * seg[k, 2]
            uv[j, 1] = seg[k, 1] + s * seg[k, 3]
            normal[j, 0] = -seg[k, 3]
            normal[j, 1] = seg[k, 2]
            edge[j] = sel[k]
            j += 1
    any_alt = False
    if lookahead and total > 0:
        for j in range(total):
            e = edge[j]
            if not (sil_tab[vis_mask, e] and cosf[hidden_tab[vis_mask, e]] > cos_lookahead):
                continue
            any_alt = True
            alt[j] = opposite_tab[vis_mask, e]
            c = visible_tab[vis_mask, e]  # the visible face's centre, projected
            P = np.empty(3)
            for a in range(3):
                P[a] = (
                    frame_points[nc + c, 0] * M[a, 0]
                    + frame_points[nc + c, 1] * M[a, 1]
                    + frame_points[nc + c, 2] * M[a, 2]
                ) + M[a, 3]
            cu = fx * P[0] / P[2] + cx
            cv = fy * P[1] / P[2] + cy
            d = normal[j, 0] * (uv[j, 0] - cu) + normal[j, 1] * (uv[j, 1] - cv)
            side = 1.0 if d > 0.0 else (-1.0 if d < 0.0 else 0.0)
            outward[j, 0] = side * normal[j, 0]
            outward[j, 1] = side * normal[j, 1]
    return True, vis_mask, uv, normal, edge, face_visible, alt, outward, any_alt
