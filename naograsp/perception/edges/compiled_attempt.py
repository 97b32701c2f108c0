"""The edge tracker's attempt fused into one compiled call per moving-edge pass (issue 23): the
Python glue between the kernels of ``compiled``, ``compiled_sites`` and ``compiled_contrast``
(argument conversions, masks, dataclasses, OpenCV's calls, one dispatch per kernel) cost more
than the kernels.

``pass_kernel``, one pass of ``EdgeTracker._attempt_compiled``:

1. ``sample_kernel``: the sites at the pose (``compiled_sites.sites_kernel``) and the image
   rectangle the search reads (``moving_edges.search_sites``' padded bounding box);
2. ``gradient_kernel``: the rectangle's grey levels and 3x3 Sobel sums, in the integer
   arithmetic of OpenCV's 8-bit ``cvtColor`` and ``spatialGradient`` (the same values);
3. ``attempt_kernel``: the expected contrast (``compiled_contrast.expected_kernel``), the search
   along the normals (``compiled.search_kernel``), the sites used in the estimation (those of
   edges of known contrast, ``EdgeTracker._attempt``), the VVS and final association
   (``compiled.vvs_kernel``) and, on the last pass, the score (``compiled.score_kernel``) and the
   tests of ``EdgeTracker._check`` as a status code (``tests_kernel``).

When the compiled sampler hands over to the numpy one (a corner behind the near plane, a sampled
edge leaving the image), or the image is not 8-bit RGB / BGR / grey, or the Sobel aperture is
not 3, the tracker runs the three steps by separate calls (``EdgeTracker._pass_in_parts``: the
numpy sampler, OpenCV).

These kernels compose the existing ones, so every float is computed by the same IEEE operations
in the same order as by the separate calls (the records do not change:
``tests/test_records_unchanged.py``). The one test not reproduced bit for bit is the pose jump
(``geometry.pose_distance``: numpy's dot, 3x3 product and arccos may round differently from the
loops and ``math.acos`` here); it only feeds a threshold comparison, and when the value is within
``JUMP_MARGIN_M`` / ``JUMP_MARGIN_DEG`` of its threshold the kernel returns ``CHECK_IN_PYTHON``
and ``EdgeTracker._check`` decides on the reference values. The failure reasons are written by
``_check`` too (only on failure).

Compilation (``njit(cache=True)``, ``jit._jit``): composing the kernels makes numba optimise
them again inside their callers; a cold compile of the tracker's kernels takes ~27 s on the
development machine (17 s before the fusion), once per machine; a process loads them from the
cache in ~0.7 s (1.0 s before: fewer kernels to load).

Constant inputs come packed in a float and an int array (``attempt_params``, ``sample_params``;
the index names below): numba's dispatch costs ~0.25 us per scalar argument, ~0.1 us per array.
"""

from __future__ import annotations

import math

import numpy as np

from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.edges.compiled import score_kernel, search_kernel, vvs_kernel
from naograsp.perception.edges.compiled_contrast import expected_kernel
from naograsp.perception.edges.compiled_sites import sites_kernel
from naograsp.perception.edges.config import TrackerConfig
from naograsp.perception.edges.image import gradient_scale
from naograsp.perception.edges.jit import _jit

# ---------------------------------------------------------------- parameter layouts

# sample_params' floats (the site sampler's, ``compiled_sites.sites_kernel``)
(
    S_COS_DISAPPEAR,
    S_COS_APPEAR,
    S_COS_LOOKAHEAD,
    S_NEAR_Z,
    S_IMAGE_MARGIN,
    S_THIN_PX,
    S_STEP,
    S_END_MARGIN,
    S_LOOKAHEAD,  # 1.0: silhouette alternatives on
    S_PAD_EXTRA,  # the patch's padding beyond the search range: sobel_ksize // 2 + 3
) = range(10)

# attempt_params' floats
(
    F_LO_MIN,  # min_gradient / gradient scale
    F_RATIO_LO,
    F_RATIO_HI,
    F_SCALE,  # the raw gradients' scale (a power of two)
    F_GAIN,
    F_EPS,
    F_MIN_SIGMA,
    F_GOOD_WEIGHT,
    F_MAX_RESIDUAL,
    F_MAX_JUMP_M,
    F_MAX_JUMP_DEG,
    F_NEAR_Z,
    F_FX,
    F_FY,
    F_CX,
    F_CY,
    F_WIDTH,
    F_HEIGHT,
) = range(18)

# attempt_params' ints
(
    I_CANDIDATES,
    I_USE_RATIO,
    I_POSITIVE_ONLY,
    I_SUBPIXEL,
    I_MAX_ITERATIONS,
    I_MIN_GOOD_SITES,
) = range(6)

# attempt_kernel's status
PASSED = 0
"""Estimated; on the last pass, the tests passed (``EdgeTracker._check`` would return "")."""
TOO_FEW_POINTS = 1
"""Fewer used edge points than ``max(6, min_good_sites)``: no estimation."""
CHECK_IN_PYTHON = 2
"""Last pass: a test failed, or the pose jump is within the margins of its thresholds:
``EdgeTracker._check`` decides and writes the reason."""
NO_SITES = 3
"""``pass_kernel``: no site at the pose (``EdgeTracker._attempt``'s "no visible site")."""
SAMPLE_IN_PYTHON = 4
"""``pass_kernel``: the compiled sampler hands over to the numpy one (a corner behind the near
plane, a sampled edge leaving the image): nothing computed."""

JUMP_MARGIN_M = 1e-9
"""|translation - max_jump_m| (m) under which the jump test is left to ``_check``: the kernel's
translation differs from numpy's by a few ulps (~1e-17 m at 3 cm)."""
JUMP_MARGIN_DEG = 1e-5
"""|rotation - max_jump_deg| (deg) under which the jump test is left to ``_check``: a few ulps
on the cosine move ``acos`` by at most ~2e-6 deg (at a zero angle, where its slope is
infinite), far less elsewhere."""


def sample_params(cfg: TrackerConfig, cosines: tuple[float, float, float]) -> np.ndarray:
    """``sample_kernel``'s float parameters from ``cfg`` and the sampler's cosine thresholds
    (``SiteSampler._constants``), converted as ``SiteSampler._sample_compiled`` does."""
    p = np.empty(10)
    p[S_COS_DISAPPEAR], p[S_COS_APPEAR], p[S_COS_LOOKAHEAD] = (float(c) for c in cosines)
    p[S_NEAR_Z] = float(cfg.near_z)
    p[S_IMAGE_MARGIN] = float(cfg.image_margin)
    p[S_THIN_PX] = float(cfg.thin_face_px)
    p[S_STEP] = float(cfg.sample_step)
    p[S_END_MARGIN] = float(cfg.end_margin)
    p[S_LOOKAHEAD] = 1.0 if cfg.silhouette_lookahead_deg > 0 else 0.0
    p[S_PAD_EXTRA] = float(cfg.sobel_ksize // 2 + 3)
    return p


def attempt_params(cfg: TrackerConfig, cam: CameraIntrinsics) -> tuple[np.ndarray, np.ndarray]:
    """``attempt_kernel``'s float and int parameters from ``cfg`` and the camera, converted as
    ``moving_edges.search_compiled``, ``compiled.vvs_kernel`` / ``score_kernel`` and
    ``EdgeTracker._check`` take them."""
    scale = gradient_scale(cfg.sobel_ksize)
    ratio = cfg.contrast_ratio
    f = np.empty(18)
    f[F_LO_MIN] = float(cfg.min_gradient / scale)
    f[F_RATIO_LO] = float(ratio[0]) if ratio is not None else 0.0
    f[F_RATIO_HI] = float(ratio[1]) if ratio is not None else 0.0
    f[F_SCALE] = scale
    f[F_GAIN] = float(cfg.gain)
    f[F_EPS] = float(cfg.convergence_eps)
    f[F_MIN_SIGMA] = float(cfg.min_sigma_px)
    f[F_GOOD_WEIGHT] = float(cfg.good_weight)
    f[F_MAX_RESIDUAL] = float(cfg.max_residual_px)
    f[F_MAX_JUMP_M] = float(cfg.max_jump_m)
    f[F_MAX_JUMP_DEG] = float(cfg.max_jump_deg)
    f[F_NEAR_Z] = float(cfg.near_z)
    f[F_FX], f[F_FY], f[F_CX], f[F_CY] = (float(x) for x in (cam.fx, cam.fy, cam.cx, cam.cy))
    f[F_WIDTH], f[F_HEIGHT] = float(cam.width), float(cam.height)
    i = np.empty(6, dtype=np.int64)
    i[I_CANDIDATES] = max(1, int(cfg.n_candidates))
    i[I_USE_RATIO] = ratio is not None
    i[I_POSITIVE_ONLY] = not cfg.min_gradient > 0.0
    i[I_SUBPIXEL] = bool(cfg.subpixel)
    i[I_MAX_ITERATIONS] = int(cfg.max_iterations)
    i[I_MIN_GOOD_SITES] = int(cfg.min_good_sites)
    return f, i


# ---------------------------------------------------------------- kernels


@_jit
def sample_kernel(
    M: np.ndarray,
    frame_points: np.ndarray,
    visible_before: np.ndarray,
    sp: np.ndarray,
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
    search_range: int,
    W: int,
    H: int,
) -> tuple:
    """``compiled_sites.sites_kernel`` (parameters ``sp``: ``sample_params``) and the patch the
    search of its sites reads: ``moving_edges.search_sites``' rectangle [x0, x1) x [y0, y1),
    the sites' bounding box padded by ``search_range + sobel_ksize // 2 + 3`` and clipped to the
    W x H image. Returns (ok, uv, normal, edge, edge_config, face_visible, alt, outward, any_alt,
    x0, y0, x1, y1); not ok: the numpy sampler's case (``SiteSampler.in_front``)."""
    ok, vis_mask, uv, normal, edge, face_visible, alt, outward, any_alt = sites_kernel(
        M,
        frame_points,
        visible_before,
        sp[S_COS_DISAPPEAR],
        sp[S_COS_APPEAR],
        sp[S_COS_LOOKAHEAD],
        sp[S_LOOKAHEAD] != 0.0,
        config_tab,
        sil_tab,
        hidden_tab,
        visible_tab,
        opposite_tab,
        faces,
        edge_faces,
        e0,
        e1,
        cam,
        sp[S_NEAR_Z],
        sp[S_IMAGE_MARGIN],
        sp[S_THIN_PX],
        sp[S_STEP],
        sp[S_END_MARGIN],
    )
    edge_config = config_tab[vis_mask].copy()
    x0 = y0 = x1 = y1 = 0
    n = uv.shape[0]
    if ok and n > 0:
        lo_x = hi_x = uv[0, 0]
        lo_y = hi_y = uv[0, 1]
        for i in range(1, n):  # (the sites are finite: inside the image)
            lo_x = min(lo_x, uv[i, 0])
            hi_x = max(hi_x, uv[i, 0])
            lo_y = min(lo_y, uv[i, 1])
            hi_y = max(hi_y, uv[i, 1])
        pad = search_range + int(sp[S_PAD_EXTRA])
        x0 = max(int(math.floor(lo_x)) - pad, 0)
        y0 = max(int(math.floor(lo_y)) - pad, 0)
        x1 = min(int(math.ceil(hi_x)) + pad + 1, W)
        y1 = min(int(math.ceil(hi_y)) + pad + 1, H)
    return ok, uv, normal, edge, edge_config, face_visible, alt, outward, any_alt, x0, y0, x1, y1


@_jit
def tests_kernel(
    M: np.ndarray,
    start: np.ndarray,
    n_sites: int,
    n_good: int,
    residual: float,
    min_good_fraction: float,
    fp: np.ndarray,
    min_good_sites: int,
) -> int:
    """``EdgeTracker._check``'s tests in its order: ``PASSED`` when all pass, else
    ``CHECK_IN_PYTHON`` (a failure, or a pose jump within the margins of its thresholds)."""
    for a in range(4):
        for b in range(4):
            if not np.isfinite(M[a, b]):
                return CHECK_IN_PYTHON
    if n_good < min_good_sites:
        return CHECK_IN_PYTHON
    if n_good < min_good_fraction * n_sites:
        return CHECK_IN_PYTHON
    if residual > fp[F_MAX_RESIDUAL]:
        return CHECK_IN_PYTHON
    # geometry.pose_distance: translation (m) and rotation angle (deg) between M and start
    dx = M[0, 3] - start[0, 3]
    dy = M[1, 3] - start[1, 3]
    dz = M[2, 3] - start[2, 3]
    dt = math.sqrt(dx * dx + dy * dy + dz * dz)
    tr = 0.0  # trace(R_M R_start^T)
    for a in range(3):
        for b in range(3):
            tr += M[a, b] * start[a, b]
    c = (tr - 1.0) / 2.0
    dr = math.degrees(math.acos(max(min(c, 1.0), -1.0)))
    jump_m = fp[F_MAX_JUMP_M]
    jump_deg = fp[F_MAX_JUMP_DEG]
    if abs(dt - jump_m) <= JUMP_MARGIN_M or abs(dr - jump_deg) <= JUMP_MARGIN_DEG:
        return CHECK_IN_PYTHON
    if dt > jump_m or dr > jump_deg:
        return CHECK_IN_PYTHON
    x = M[0, 3]
    y = M[1, 3]
    z = M[2, 3]
    if z <= fp[F_NEAR_Z]:
        return CHECK_IN_PYTHON
    u = fp[F_FX] * x / z + fp[F_CX]
    v = fp[F_FY] * y / z + fp[F_CY]
    if not (u >= 0.0 and u <= fp[F_WIDTH] and v >= 0.0 and v <= fp[F_HEIGHT]):
        return CHECK_IN_PYTHON
    return PASSED


@_jit
def attempt_kernel(
    gx: np.ndarray,
    gy: np.ndarray,
    x0: int,
    y0: int,
    W: int,
    H: int,
    uv: np.ndarray,
    normal: np.ndarray,
    edge: np.ndarray,
    edge_config: np.ndarray,
    alt: np.ndarray,
    outward: np.ndarray,
    learnt_config: np.ndarray,
    learnt_sign: np.ndarray,
    learnt_ref: np.ndarray,
    M0: np.ndarray,
    start: np.ndarray,
    corners: np.ndarray,
    e0: np.ndarray,
    e1: np.ndarray,
    K_inv: np.ndarray,
    fp: np.ndarray,
    ip: np.ndarray,
    search_range: int,
    min_good_fraction: float,
    final: bool,
) -> tuple:
    """One moving-edge pass of ``EdgeTracker._attempt`` on the ``n`` sites (``uv`` ...
    ``outward``; ``alt`` -1 and ``outward`` 0 where a site has no alternative) from pose ``M0``,
    in the gradients ``gx``, ``gy`` of the patch at (``x0``, ``y0``) of a W x H image, with the
    learnt contrast (``EdgeContrast.config``, ``sign``, ``ref``); ``fp``, ``ip``:
    ``attempt_params``. With ``final``, also the score and the tests (``start``: the attempt's
    start pose; ``min_good_fraction``: the attempt's).

    Returns (status, pose, VVS iterations, n_sites, used sites, n_good, residual, found, good,
    gradient): ``n_sites`` sites of known contrast (all of them while learning), ``found`` (n,)
    the sites with an edge point; with ``final``, ``n_good`` / ``residual`` / ``good`` /
    ``gradient`` as ``EdgeTracker._score`` (else 0, 0.0 and zeros)."""
    n = uv.shape[0]
    sign, ref = expected_kernel(edge, edge_config, learnt_config, learnt_sign, learnt_ref)
    valid, offset, gradient = search_kernel(
        gx,
        gy,
        x0,
        y0,
        uv,
        normal,
        sign,
        ref,
        search_range,
        fp[F_LO_MIN],
        fp[F_RATIO_LO],
        fp[F_RATIO_HI],
        ip[I_USE_RATIO] != 0,
        ip[I_POSITIVE_ONLY] != 0,
        ip[I_SUBPIXEL] != 0,
        W,
        H,
        ip[I_CANDIDATES],
        fp[F_SCALE],
    )
    found = valid[0]
    min_good_sites = ip[I_MIN_GOOD_SITES]
    # The sites of edges of known contrast, or all while (re)learning everything.
    known = np.empty(n, dtype=np.bool_)
    # (the counters typed int64 from the start: a literal 0 would have numba compile the kernels
    # they are passed to for that literal too, while it infers their types)
    n_sites = np.int64(0)
    for i in range(n):
        known[i] = sign[i] != 0.0
        if known[i]:
            n_sites += 1
    if n_sites < min_good_sites:
        known[:] = True
        n_sites = n
    # The found sites, those used in the estimation (found, known) first, each part in site
    # order: the estimation runs on the first nu.
    n_found = np.int64(0)
    nu = np.int64(0)
    for i in range(n):
        if found[i]:
            n_found += 1
            if known[i]:
                nu += 1
    zeros = np.zeros(n)
    no_good = np.zeros(n, dtype=np.bool_)
    if nu < max(6, min_good_sites):
        return TOO_FEW_POINTS, M0, 0, n_sites, nu, 0, np.inf, found, no_good, zeros
    fi = np.empty(n_found, dtype=np.int64)
    a = 0
    b = nu
    for i in range(n):
        if found[i]:
            if known[i]:
                fi[a] = i
                a += 1
            else:
                fi[b] = i
                b += 1
    M, iters, choice, r = vvs_kernel(
        M0,
        corners,
        e0,
        e1,
        K_inv,
        uv,
        normal,
        edge,
        alt,
        outward,
        fi,
        nu,
        valid,
        offset,
        fp[F_GAIN],
        fp[F_EPS],
        fp[F_MIN_SIGMA],
        ip[I_MAX_ITERATIONS],
    )
    if not final:
        return PASSED, M, iters, n_sites, nu, 0, 0.0, found, no_good, zeros
    n_good, residual, good, grad = score_kernel(
        choice, r, fi, nu, gradient, known, fp[F_MIN_SIGMA], fp[F_GOOD_WEIGHT]
    )
    status = tests_kernel(
        M, start, n_sites, n_good, residual, min_good_fraction, fp, min_good_sites
    )
    return status, M, iters, n_sites, nu, n_good, residual, found, good, grad


@_jit
def gradient_kernel(
    image: np.ndarray, rgb: bool, x0: int, y0: int, x1: int, y1: int
) -> tuple[np.ndarray, np.ndarray]:
    """``image.gradient_of(LazyGray(image, rgb).crop(x0, y0, x1, y1), ..., ksize=3, raw=True)``:
    the grey levels of the rectangle [x0, x1) x [y0, y1) of ``image`` (H, W, 3) uint8 (RGB, or
    BGR when not ``rgb``) or (H, W, 1) (grey), and their raw 3x3 Sobel sums (int16) with the
    rectangle's border replicated, as ``cv2.spatialGradient``.

    Grey levels as OpenCV's 8-bit ``cvtColor(..., COLOR_RGB2GRAY)``: (9798 R + 19235 G + 3735 B
    + 2^14) >> 15, the 0.299 / 0.587 / 0.114 weights in 15-bit fixed point
    (``tests/test_edge_fused.py`` checks every RGB triple against OpenCV). Integer arithmetic:
    the same values as OpenCV's."""
    h = y1 - y0
    w = x1 - x0
    # The grey levels with a one-pixel replicated border (int32: the weighted sums reach 2^23).
    g = np.empty((h + 2, w + 2), dtype=np.int32)
    c_r = np.int32(9798)
    c_g = np.int32(19235)
    c_b = np.int32(3735)
    half = np.int32(16384)
    for y in range(h):
        row = image[y0 + y, x0:x1]
        gr = g[y + 1]
        if image.shape[2] == 1:
            for x in range(w):
                gr[x + 1] = np.int32(row[x, 0])
        elif rgb:  # (constant channel indices: a faster loop)
            for x in range(w):
                r, gg, b = np.int32(row[x, 0]), np.int32(row[x, 1]), np.int32(row[x, 2])
                gr[x + 1] = (c_r * r + c_g * gg + c_b * b + half) >> 15
        else:
            for x in range(w):
                b, gg, r = np.int32(row[x, 0]), np.int32(row[x, 1]), np.int32(row[x, 2])
                gr[x + 1] = (c_r * r + c_g * gg + c_b * b + half) >> 15
        gr[0] = gr[1]
        gr[w + 1] = gr[w]
    g[0] = g[1]
    g[h + 1] = g[h]
    # 3x3 Sobel: x, the right column minus the left (1, 2, 1); y, the bottom row minus the top.
    gx = np.empty((h, w), dtype=np.int16)
    gy = np.empty((h, w), dtype=np.int16)
    for y in range(h):
        a = g[y]
        m = g[y + 1]
        c = g[y + 2]
        ox = gx[y]
        oy = gy[y]
        for x in range(w):
            ox[x] = (a[x + 2] + 2 * m[x + 2] + c[x + 2]) - (a[x] + 2 * m[x] + c[x])
            oy[x] = (c[x] + 2 * c[x + 1] + c[x + 2]) - (a[x] + 2 * a[x + 1] + a[x + 2])
    return gx, gy


@_jit
def pass_kernel(
    image: np.ndarray,
    rgb: bool,
    M0: np.ndarray,
    start: np.ndarray,
    frame_points: np.ndarray,
    visible_before: np.ndarray,
    sp: np.ndarray,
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
    learnt_config: np.ndarray,
    learnt_sign: np.ndarray,
    learnt_ref: np.ndarray,
    corners: np.ndarray,
    K_inv: np.ndarray,
    fp: np.ndarray,
    ip: np.ndarray,
    search_range: int,
    min_good_fraction: float,
    final: bool,
) -> tuple:
    """One moving-edge pass in one call: ``sample_kernel`` at ``M0``, ``gradient_kernel`` of its
    rectangle of ``image`` (H, W, 3 or 1) and ``attempt_kernel``. Returns ``attempt_kernel``'s
    outputs then the sites (uv, normal, edge, edge_config, face_visible, alt, outward, any_alt);
    status ``NO_SITES`` when there is no site, ``SAMPLE_IN_PYTHON`` when the compiled sampler
    hands over to the numpy one (then nothing else is computed)."""
    H = image.shape[0]
    W = image.shape[1]
    ok, uv, normal, edge, edge_config, face_visible, alt, outward, any_alt, x0, y0, x1, y1 = (
        sample_kernel(
            M0,
            frame_points,
            visible_before,
            sp,
            config_tab,
            sil_tab,
            hidden_tab,
            visible_tab,
            opposite_tab,
            faces,
            edge_faces,
            e0,
            e1,
            cam,
            search_range,
            W,
            H,
        )
    )
    n = uv.shape[0]
    if not ok or n == 0:
        status = SAMPLE_IN_PYTHON if not ok else NO_SITES
        zeros = np.zeros(n)
        none = np.zeros(n, dtype=np.bool_)
        return (
            status, M0, 0, 0, 0, 0, np.inf, none, none, zeros,
            uv, normal, edge, edge_config, face_visible, alt, outward, any_alt,
        )  # fmt: skip
    gx, gy = gradient_kernel(image, rgb, x0, y0, x1, y1)
    status, M, iters, n_sites, nu, n_good, residual, found, good, grad = attempt_kernel(
        gx,
        gy,
        x0,
        y0,
        W,
        H,
        uv,
        normal,
        edge,
        edge_config,
        alt,
        outward,
        learnt_config,
        learnt_sign,
        learnt_ref,
        M0,
        start,
        corners,
        e0,
        e1,
        K_inv,
        fp,
        ip,
        search_range,
        min_good_fraction,
        final,
    )
    return (
        status, M, iters, n_sites, nu, n_good, residual, found, good, grad,
        uv, normal, edge, edge_config, face_visible, alt, outward, any_alt,
    )  # fmt: skip
