"""Tests of the model-based edge tracker (naograsp.perception.edges) on synthetic images."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from edge_reference import associate_reference, search_normals_reference
from synthetic_cube import moving_sequence, perturb, pose_error, render_cube, table_pose

from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.edges import (
    BoxModel,
    EdgeTracker,
    TrackerConfig,
    TrackResult,
    point_to_line_interaction,
    point_to_line_residual,
    tukey_weights,
)
from naograsp.perception.edges.association import Geometry
from naograsp.perception.edges.geometry import clip_segments
from naograsp.perception.edges.image import gradient_patch, to_gray
from naograsp.perception.edges.moving_edges import search_normals
from naograsp.perception.edges.robust import median
from naograsp.perception.edges.sites import sample_segments

CAM = CameraIntrinsics.nao(320, 240)
SIZE = 0.04


def make_tracker(config: TrackerConfig | None = None) -> EdgeTracker:
    return EdgeTracker(BoxModel(SIZE), CAM, config)


# ------------------------------------------------------------------------------------- model


def test_box_model_geometry():
    size = np.array([0.04, 0.06, 0.02])
    m = BoxModel(size)
    assert m.corners.shape == (8, 3) and m.edges.shape == (12, 2) and m.faces.shape == (6, 4)
    np.testing.assert_allclose(np.abs(m.corners), np.broadcast_to(size / 2, (8, 3)))
    # Each edge is parallel to one axis and as long as the box along it; 4 edges per axis.
    d = m.corners[m.edges[:, 1]] - m.corners[m.edges[:, 0]]
    axis = np.argmax(np.abs(d), axis=1)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), size[axis])
    assert np.bincount(axis, minlength=3).tolist() == [4, 4, 4]
    for f in range(6):
        n = m.normals[f]
        quad = m.corners[m.faces[f]]
        # Corners on the face plane, outward normal, counter-clockwise seen from outside.
        np.testing.assert_allclose(quad @ n, np.abs(n) @ size / 2)
        assert m.face_centers[f] @ n > 0
        for i in range(4):
            a, b, c = quad[i], quad[(i + 1) % 4], quad[(i + 2) % 4]
            assert np.cross(b - a, c - b) @ n > 0
    for k, (i, j) in enumerate(m.edges):
        for side, f in enumerate(m.edge_faces[k]):
            assert i in m.faces[f] and j in m.faces[f]
            o = m.edge_opposite[k, side]
            assert o != k and set(m.edges[o]) <= set(m.faces[f])
            do = m.corners[m.edges[o, 1]] - m.corners[m.edges[o, 0]]
            np.testing.assert_allclose(np.cross(do, d[k]), 0.0, atol=1e-12)


def test_back_face_culling():
    m = BoxModel(SIZE)
    cMo = np.eye(4)
    cMo[2, 3] = 0.3  # object axes = camera axes: only the -z face looks at the camera
    vis = m.visible_faces(cMo)
    assert vis.tolist() == [False, False, False, False, False, True]
    assert m.visible_edges(vis).sum() == 4
    # Three faces of a box on a table seen from above at an angle.
    vis = m.visible_faces(table_pose(0.25, 35, 30))
    assert vis.sum() == 3 and m.visible_edges(vis).sum() == 9


def test_segment_clipping_and_sampling():
    a = np.array([[-10.0, 5.0], [5.0, 5.0], [-5.0, -5.0]])
    b = np.array([[10.0, 5.0], [5.0, 8.0], [-1.0, -1.0]])
    ca, cb, ok = clip_segments(a, b, (0.0, 0.0), (8.0, 8.0))
    assert ok.tolist() == [True, True, False]
    np.testing.assert_allclose(ca[0], [0.0, 5.0])
    np.testing.assert_allclose(cb[0], [8.0, 5.0])
    uv, normal, seg = sample_segments(np.array([[0.0, 0.0]]), np.array([[20.0, 0.0]]), 5.0, 3.0)
    np.testing.assert_allclose(uv[:, 0], [5.0, 10.0, 15.0])
    np.testing.assert_allclose(normal, [[0.0, 1.0]] * 3)
    assert seg.tolist() == [0, 0, 0]


# ---------------------------------------------------------------- point-to-line interaction


def test_point_to_line_residual_is_pixel_distance():
    rng = np.random.default_rng(0)
    P1 = rng.uniform([-0.05, -0.05, 0.2], [0.05, 0.05, 0.3], (20, 3))
    P2 = rng.uniform([-0.05, -0.05, 0.2], [0.05, 0.05, 0.3], (20, 3))
    uv = rng.uniform([100, 80], [220, 160], (20, 2))
    r = point_to_line_residual(P1, P2, uv, np.linalg.inv(CAM.K))
    a, b = CAM.project(P1), CAM.project(P2)
    d = b - a
    dist = np.abs(d[:, 0] * (uv[:, 1] - a[:, 1]) - d[:, 1] * (uv[:, 0] - a[:, 0]))
    np.testing.assert_allclose(np.abs(r), dist / np.linalg.norm(d, axis=1), rtol=1e-9)


def test_point_to_line_interaction_matches_numeric():
    """d(distance)/d(camera twist) for cMo <- exp(v)^-1 cMo, against central differences."""
    rng = np.random.default_rng(1)
    K_inv = np.linalg.inv(CAM.K)
    cMo = table_pose(0.25, 35, 30, (0.01, -0.02))
    m = BoxModel(SIZE)
    P1o = m.corners[m.edges[:, 0]]
    P2o = m.corners[m.edges[:, 1]]
    uv = CAM.project(m.corners[m.edges].mean(axis=1) @ cMo[:3, :3].T + cMo[:3, 3])
    uv = uv + rng.normal(0.0, 3.0, uv.shape)

    def residual(M):
        R, t = M[:3, :3], M[:3, 3]
        return point_to_line_residual(P1o @ R.T + t, P2o @ R.T + t, uv, K_inv)

    R, t = cMo[:3, :3], cMo[:3, 3]
    r, J = point_to_line_interaction(P1o @ R.T + t, P2o @ R.T + t, uv, K_inv)
    np.testing.assert_allclose(r, residual(cMo))
    h = 1e-6
    J_num = np.zeros_like(J)
    for k in range(6):
        v = np.zeros(6)
        v[k] = h
        plus = pin.exp6(-v).homogeneous @ cMo
        minus = pin.exp6(v).homogeneous @ cMo
        J_num[:, k] = (residual(plus) - residual(minus)) / (2 * h)
    np.testing.assert_allclose(J, J_num, rtol=1e-5, atol=1e-4 * np.abs(J).max())


def test_tukey_weights():
    r = np.concatenate([np.random.default_rng(0).normal(0, 0.5, 100), [10.0, -12.0]])
    w, sigma = tukey_weights(r, 0.1)
    assert 0.3 < sigma < 0.8
    assert w[-1] == 0 and w[-2] == 0 and np.median(w[:100]) > 0.8
    # The biweight and scale exactly as written with np.median.
    med = np.median(r)
    s_ref = max(1.4826 * float(np.median(np.abs(r - med))), 0.1)
    u = np.abs(r - med) / (4.6851 * s_ref)
    assert sigma == s_ref
    np.testing.assert_array_equal(w, np.where(u < 1.0, (1.0 - u * u) ** 2, 0.0))


def test_fast_median_is_numpy_median():
    rng = np.random.default_rng(4)
    for n in range(1, 40):
        x = np.round(rng.normal(0.0, 1.0, n), int(rng.integers(1, 6)))
        assert median(x) == np.median(x)
    assert np.isnan(median(np.array([1.0, np.nan, 0.0])))


def test_raw_gradient_search_is_the_normalised_search():
    """Raw integer Sobel sums (a power-of-two scale away) give bit-identical search results."""
    cMo = table_pose(0.25, 35, 30)
    gray = to_gray(render_cube(CAM, cMo, SIZE, seed=3))
    rng = np.random.default_rng(5)
    uv = rng.uniform([120, 90], [200, 150], (60, 2))
    a = rng.uniform(0, 2 * np.pi, 60)
    normal = np.stack([np.cos(a), np.sin(a)], axis=1)
    sign = rng.choice([-1.0, 0.0, 1.0], 60)
    ref = np.where(rng.random(60) < 0.7, rng.uniform(5, 60, 60), 0.0)
    for ksize in (3, 5):
        roi = (100, 70, 230, 175)
        norm = gradient_patch(gray, roi, ksize)
        raw = gradient_patch(gray, roi, ksize, raw=True)
        assert raw.scale != 1.0 and norm.scale == 1.0
        for C, ratio in ((3, (0.4, 2.5)), (1, None)):
            r1 = search_normals(norm, uv, normal, sign, ref, 10, 8.0, ratio, True, (320, 240), C)
            r2 = search_normals(raw, uv, normal, sign, ref, 10, 8.0, ratio, True, (320, 240), C)
            for f in ("valid", "offset", "gradient"):
                np.testing.assert_array_equal(getattr(r1, f), getattr(r2, f))
            assert r1.found.sum() > 10


def test_search_normals_is_the_reference_search():
    """The (offsets, sites) layout of ``search_normals`` gives the straightforward (sites,
    offsets) formulation's candidates bit for bit (``tests/edge_reference.py``): sites whose
    normals stay inside the gradient patch (the unclamped path) and sites near or beyond its
    border and the image's (clamped samples, masked candidates), every option."""
    cMo = table_pose(0.25, 35, 30)
    gray = to_gray(render_cube(CAM, cMo, SIZE, seed=3))
    rng = np.random.default_rng(9)
    n = 50
    a = rng.uniform(0, 2 * np.pi, n)
    normal = np.stack([np.cos(a), np.sin(a)], axis=1)
    sign = rng.choice([-1.0, 0.0, 1.0], n)
    ref = np.where(rng.random(n) < 0.7, rng.uniform(5, 60, n), 0.0)
    inner = rng.uniform([125, 95], [205, 150], (n, 2))  # >= 11 px inside the patch below
    border = rng.uniform([-4, -4], [20, 20], (n, 2))  # across the image's top-left corner
    cases = [
        ((100, 70, 230, 175), inner),
        ((100, 70, 230, 175), inner + [-20, 0]),
        ((0, 0, 60, 60), border),
    ]
    found = {}
    for (roi, uv), raw in zip(cases * 2, (True,) * 3 + (False,) * 3, strict=True):
        patch = gradient_patch(gray, roi, 3, raw=raw)
        for C, ratio, lo, sub, size in (
            (1, (0.4, 2.5), 8.0, True, (320, 240)),
            (3, (0.4, 2.5), 8.0, True, (320, 240)),
            (3, None, 0.0, False, None),
            (21, (0.5, 2.0), 8.0, True, (320, 240)),
            (30, None, 8.0, True, (320, 240)),
        ):
            args = (patch, uv, normal, sign, ref, 10, lo, ratio, sub, size, C)
            fast, slow = search_normals(*args), search_normals_reference(*args)
            for f in ("valid", "offset", "gradient"):
                assert _bits(getattr(fast, f)) == _bits(getattr(slow, f)), (roi, C, f)
            found[roi] = found.get(roi, 0) + int(fast.found.sum())
    assert found[(100, 70, 230, 175)] > 50  # (the cube's edges are found)


def test_fast_site_sampling_is_the_general_one():
    """The Python-float path of the site sampling gives the numpy path's sites, bit for bit."""
    tracker = make_tracker()
    rng = np.random.default_rng(6)
    n_fast = 0
    for i in range(30):
        cMo = perturb(table_pose(rng.uniform(0.12, 0.4), 35, 30 + 11 * i), 0.01, 20.0, rng)
        R, t = cMo[:3, :3], cMo[:3, 3]
        Pc = tracker.model.corners @ R.T + t
        fv = tracker.model.visible_faces(cMo)
        mask = int(fv @ (1 << np.arange(6)))
        fast = tracker.sites.in_front(Pc.tolist(), mask)
        if fast is None:
            continue
        n_fast += 1
        general = tracker.sites.general(cMo, Pc, fv, tracker.sites.edge_config(mask))
        for x, y in zip(fast, general, strict=True):
            np.testing.assert_array_equal(x, y)
    assert n_fast > 20


def _bits(a):
    return None if a is None else (a.shape, a.dtype.str, np.ascontiguousarray(a).tobytes())


def _subset(g, mask):
    """The sites ``mask`` of geometry ``g`` (copies)."""
    uv, out = (None, None) if g.uv is None else (g.uv[:, mask], g.outward[:, mask])
    alt = None if g.alt is None else g.alt[mask]
    return Geometry(g.edge[mask], alt, g.q[:, :, mask], g.qinvalid[:, mask], uv, out)


def _single_alternatives(g):
    """Subsets of geometry ``g`` keeping one of its silhouette sites with an alternative line
    (and every site without one), each with the same subset without the alternative."""
    plain = g.alt < 0
    none = Geometry(g.edge, np.full_like(g.alt, -1), g.q, g.qinvalid, g.uv, g.outward)
    masks = [plain | (np.arange(len(g.alt)) == i) for i in g.alt_sites]
    return [(_subset(g, m), _subset(none, m)) for m in masks]


@pytest.mark.parametrize("candidates", [3, 1])
def test_fast_association_is_the_reference_one(candidates):
    """``Associator.associate`` (buffers, site axis last, transposed products) gives
    ``associate_reference``'s choices, residuals and Jacobians bit for bit, on the geometries
    of real tracking (moving cube, faces turning into view: silhouette alternatives), and on
    their subsets with a single alternative site (its line from its own products, appended as a
    13th line when it is the outermost)."""
    # (the numpy path: the compiled one is checked against it in test_edge_compiled.py)
    tracker = make_tracker(TrackerConfig(n_candidates=candidates, backend="numpy"))
    assoc = tracker.associator
    calls = {"n": 0, "alt": 0, "prefix": 0, "single": 0, "single_outer": 0}
    fast = assoc.associate

    def same(M, g, jacobian):
        out = fast(M, g, jacobian)
        for x, y in zip(out, associate_reference(assoc, M, g, jacobian), strict=True):
            assert _bits(x) == _bits(y)
        return out

    def checked(M, g, jacobian):
        out = same(M, g, jacobian)
        calls["n"] += 1
        calls["prefix"] += g.stride != len(g.edge)  # the VVS's sites, a prefix of the found ones
        if g.alt_sites is not None:
            calls["alt"] += 1
            for gs, gs_none in _single_alternatives(g):
                r = same(M, gs, jacobian)[1]
                r_none = fast(M, gs_none, False)[1]
                calls["single"] += 1
                calls["single_outer"] += not np.array_equal(r, r_none)
        return out

    assoc.associate = checked
    start = table_pose(0.25, 35, 30)
    seq = moving_sequence(25, start, step_m=0.002, step_deg=2.5)
    tracker.init(
        perturb(seq[0], 0.003, 3.0, np.random.default_rng(7)), render_cube(CAM, seq[0], SIZE)
    )
    for k, cMo in enumerate(seq):
        tracker.track(render_cube(CAM, cMo, SIZE, seed=k))
    assert calls["n"] > 100 and calls["alt"] > 0 and (calls["prefix"] > 0 or candidates == 1)
    assert calls["single_outer"] > 0 and calls["single"] > calls["single_outer"]


def test_transposed_products_are_bitwise_equal():
    """The BLAS products ``Associator.associate`` makes on transposed operands equal the reference's."""
    K_inv = np.linalg.inv(CAM.K)
    rng = np.random.default_rng(8)
    lT = np.empty((3, 12))
    for n in (6, 13, 40, 59, 97):
        for _ in range(30):
            N = rng.normal(size=(12, 3)) * 10.0 ** rng.uniform(-4, 1)
            np.matmul(K_inv.T, np.ascontiguousarray(N.T), out=lT)
            assert np.array_equal(lT, (N @ K_inv).T)
            G = rng.normal(size=(n, 3)) * [1e-2, 1e-2, 3.0]
            assert np.array_equal(K_inv @ np.ascontiguousarray(G.T), (G @ K_inv.T).T)


# --------------------------------------------------------------------------------- tracking


@pytest.mark.parametrize(
    "distance, elevation, yaw", [(0.2, 35, 30), (0.25, 35, 30), (0.3, 35, 30), (0.25, 50, 60)]
)
def test_static_cube_converges_from_perturbed_pose(distance, elevation, yaw):
    cMo = table_pose(distance, elevation, yaw, (0.01, -0.01))
    image = render_cube(CAM, cMo, SIZE, seed=1)
    rng = np.random.default_rng(2)
    for _ in range(3):
        start = perturb(cMo, 0.005, 3.0, rng)
        tracker = make_tracker()
        tracker.init(start, image)
        for _ in range(4):
            res = tracker.track(image)
        assert isinstance(res, TrackResult)
        assert res.ok, res.reason
        dt, dr = pose_error(res.cMo, cMo)
        assert dt <= 3.0 and dr <= 2.0, (dt, dr)
        assert res.residual_px < 0.5
        assert res.n_good >= 0.8 * res.n_sites
        assert tracker.stats() == {"failures": 0, "reinits": 0, "frames": 4}


def test_moving_cube_is_followed():
    """2 mm and 1 deg per frame over 40 frames, with a face turning out of and into view."""
    poses = moving_sequence(40, table_pose(0.25, 45, 20, (-0.02, 0.0)), 0.002, 1.0)
    m = BoxModel(SIZE)
    visible = {tuple(m.visible_faces(M)) for M in poses}
    assert len(visible) >= 3  # the sequence changes the set of visible faces
    tracker = make_tracker()
    tracker.init(poses[0], render_cube(CAM, poses[0], SIZE, seed=0))
    errors = []
    for i, M in enumerate(poses):
        res = tracker.track(render_cube(CAM, M, SIZE, seed=i))
        assert res.ok, (i, res.reason)
        errors.append(pose_error(res.cMo, M))
    errors = np.array(errors)
    assert errors[:, 0].max() <= 3.0 and errors[:, 1].max() <= 2.0, errors.max(axis=0)
    assert tracker.stats() == {"failures": 0, "reinits": 0, "frames": 40}


def _track_static(tracker, cMo, n, seed0=0):
    for i in range(n):
        res = tracker.track(render_cube(CAM, cMo, SIZE, seed=seed0 + i))
        assert res.ok, res.reason
    return res


def test_jump_is_detected_then_reinitialised_from_last_pose():
    cMo = table_pose(0.25, 35, 30)
    tracker = make_tracker()
    tracker.init(cMo, render_cube(CAM, cMo, SIZE))
    good = _track_static(tracker, cMo, 3)
    jumped = cMo.copy()
    jumped[:3, 3] += [0.05, 0.0, 0.0]  # teleported 5 cm
    for i in range(3):
        res = tracker.track(render_cube(CAM, jumped, SIZE, seed=10 + i))
        assert not res.ok
        np.testing.assert_allclose(res.cMo, good.cMo)  # the last accepted pose is kept
    assert tracker.failures == 1 and tracker.lost and tracker.lost_frames == 3
    assert tracker.reinits == 0
    back = perturb(cMo, 0.002, 1.0, np.random.default_rng(3))  # near the last pose
    res = tracker.track(render_cube(CAM, back, SIZE, seed=20))
    assert res.ok and res.reinitialized, res.reason
    assert tracker.reinits == 1 and not tracker.lost
    dt, dr = pose_error(res.cMo, back)
    assert dt <= 3.0 and dr <= 2.0, (dt, dr)
    res = _track_static(tracker, back, 3, seed0=30)
    dt, dr = pose_error(res.cMo, back)
    assert dt <= 3.0 and dr <= 2.0, (dt, dr)
    assert tracker.stats() == {"failures": 1, "reinits": 1, "frames": 10}


def test_occluder_is_detected_then_reinitialised():
    cMo = table_pose(0.25, 35, 30, (-0.01, 0.0))
    tracker = make_tracker()
    tracker.init(cMo, render_cube(CAM, cMo, SIZE))
    _track_static(tracker, cMo, 3)
    uv = CAM.project(BoxModel(SIZE).corners @ cMo[:3, :3].T + cMo[:3, 3])
    x0, y0 = (uv.min(axis=0) - 30).astype(int)
    x1, y1 = (uv.max(axis=0) + 30).astype(int)
    for i in range(2):
        img = render_cube(CAM, cMo, SIZE, occluder=(x0, y0, x1, y1), seed=10 + i)
        res = tracker.track(img)
        assert not res.ok
    assert tracker.failures == 1 and tracker.reinits == 0
    res = tracker.track(render_cube(CAM, cMo, SIZE, seed=20))
    assert res.ok and res.reinitialized, res.reason
    assert tracker.reinits == 1
    dt, dr = pose_error(res.cMo, cMo)
    assert dt <= 3.0 and dr <= 2.0, (dt, dr)


def test_partial_occlusion_is_tolerated():
    """A bar hiding about a third of the cube: the M-estimator rejects the occluder's edges."""
    cMo = table_pose(0.25, 35, 30)
    tracker = make_tracker()
    tracker.init(cMo, render_cube(CAM, cMo, SIZE))
    _track_static(tracker, cMo, 2)
    uv = CAM.project(BoxModel(SIZE).corners @ cMo[:3, :3].T + cMo[:3, 3])
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    bar = (int(lo[0]) - 10, int(lo[1]) - 10, int(lo[0] + 0.35 * (hi[0] - lo[0])), int(hi[1]) + 10)
    for i in range(3):
        res = tracker.track(render_cube(CAM, cMo, SIZE, occluder=bar, seed=5 + i))
        assert res.ok, res.reason
    dt, dr = pose_error(res.cMo, cMo)
    assert dt <= 3.0 and dr <= 2.0, (dt, dr)
    assert res.n_good < res.n_sites


def test_draw_overlays_visible_edges():
    cMo = table_pose(0.25, 35, 30)
    tracker = make_tracker()
    img = np.zeros((CAM.height, CAM.width, 3), np.uint8)
    out = tracker.draw(img, cMo, (0, 255, 0))
    assert out is img
    drawn = img[..., 1] > 100
    assert drawn.sum() > 100 and not img[..., 0].any()
    # Drawn pixels lie near the projected box.
    uv = CAM.project(BoxModel(SIZE).corners @ cMo[:3, :3].T + cMo[:3, 3])
    ys, xs = np.nonzero(drawn)
    assert xs.min() >= uv[:, 0].min() - 2 and xs.max() <= uv[:, 0].max() + 2
    assert ys.min() >= uv[:, 1].min() - 2 and ys.max() <= uv[:, 1].max() + 2


def test_track_requires_init():
    with pytest.raises(RuntimeError):
        make_tracker().track(np.zeros((CAM.height, CAM.width, 3), np.uint8))
