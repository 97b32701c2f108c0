"""The edge tracker's fused attempt (``naograsp.perception.edges.compiled_attempt``): the grey
levels and Sobel sums against OpenCV's, the tests against ``EdgeTracker._check``, the patch
rectangle against ``moving_edges.search_sites``' formula, and whole sequences down every path of
``EdgeTracker._attempt_compiled`` (one call per pass; the compiled sampler handing over to the
numpy one; OpenCV for other images and apertures) against the numpy reference tracker."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from synthetic_cube import moving_sequence, perturb, render_cube, table_pose
from test_edge_compiled import _compare

from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.edges import BoxModel, EdgeTracker, TrackerConfig, compiled
from naograsp.perception.edges import compiled_attempt as fused
from naograsp.perception.edges import tracker as tracker_module
from naograsp.perception.edges.image import LazyGray, gradient_of

pytestmark = pytest.mark.skipif(not compiled.AVAILABLE, reason="numba not installed")

CAM = CameraIntrinsics.nao(320, 240)
SIZE = 0.04


def _opencv_gradients(image: np.ndarray, rgb: bool, roi: tuple[int, int, int, int]):
    """The reference path's gradients of ``roi`` (``search_sites``: ``LazyGray.crop`` then
    ``gradient_of(..., raw=True)``: OpenCV's cvtColor and spatialGradient)."""
    x0, y0, x1, y1 = roi
    patch = gradient_of(LazyGray(image, rgb).crop(x0, y0, x1, y1), x0, y0, 3, raw=True)
    return patch.gx, patch.gy


@pytest.mark.parametrize("rgb", [True, False])
def test_gradient_kernel_is_opencv_on_every_rgb_triple(rgb):
    """The 2^24 RGB triples as one 4096 x 4096 image: the Sobel sums of the grey levels equal
    OpenCV's everywhere (a grey level off by one anywhere would change its neighbours' sums)."""
    v = np.arange(1 << 24, dtype=np.uint32)
    img = np.empty((1 << 24, 3), dtype=np.uint8)
    img[:, 0] = v >> 16
    img[:, 1] = (v >> 8) & 255
    img[:, 2] = v & 255
    img = img.reshape(4096, 4096, 3)
    gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY if rgb else cv2.COLOR_BGR2GRAY)
    ex, ey = cv2.spatialGradient(gray, ksize=3, borderType=cv2.BORDER_REPLICATE)
    gx, gy = fused.gradient_kernel(img, rgb, 0, 0, 4096, 4096)
    assert gx.dtype == ex.dtype == np.int16 and gy.dtype == ey.dtype
    assert np.array_equal(gx, ex) and np.array_equal(gy, ey)
    assert len(np.unique(gray)) == 256 and np.abs(ey).max() > 100


def test_gradient_kernel_is_opencv_on_cut_outs():
    """Rectangles anywhere in colour (both channel orders) and grey images, down to 2 px wide,
    against the reference path's OpenCV gradients of the same rectangle."""
    rng = np.random.default_rng(3)
    rendered = render_cube(CAM, table_pose(0.25, 35, 30), SIZE, seed=1)
    noise = rng.integers(0, 256, (240, 320, 3), dtype=np.uint8)
    n = 0
    for img in (rendered, noise):
        grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
        for _ in range(100):
            x0, y0 = int(rng.integers(0, 318)), int(rng.integers(0, 238))
            x1, y1 = int(rng.integers(x0 + 2, 321)), int(rng.integers(y0 + 2, 241))
            roi = (x0, y0, x1, y1)
            for rgb in (True, False):
                ex, ey = _opencv_gradients(img, rgb, roi)
                gx, gy = fused.gradient_kernel(img, rgb, *roi)
                assert np.array_equal(gx, ex) and np.array_equal(gy, ey), (roi, rgb)
            ex, ey = _opencv_gradients(grey, True, roi)
            gx, gy = fused.gradient_kernel(grey.reshape(240, 320, 1), True, *roi)
            assert np.array_equal(gx, ex) and np.array_equal(gy, ey), roi
            n += int(np.count_nonzero(ex))
    assert n > 100_000


def _tracker(**config) -> EdgeTracker:
    t = EdgeTracker(BoxModel(SIZE), CAM, TrackerConfig(**config))
    t._compiled_path()  # (the kernels' parameters)
    return t


def test_tests_kernel_decides_as_check():
    """``tests_kernel`` against ``EdgeTracker._check`` on cases at every test's threshold
    (counts, fraction, residual, translation and rotation jumps exactly at and around their
    thresholds, a non-finite pose, the object behind the camera or its centre off the image):
    a pass only where ``_check`` passes, and a pass wherever it passes away from the jump's
    margins."""
    t = _tracker()
    cfg = t.config
    rng = np.random.default_rng(8)
    start = table_pose(0.25, 35, 30)
    step = cfg.max_jump_m / math.sqrt(3.0)
    cases = []
    for scale in (0.0, 0.5, 0.999, 1.0, 1.001, 2.0):  # translation jumps along (1, 1, 1)
        M = start.copy()
        M[:3, 3] += scale * step
        cases.append(M)
    for deg in (0.0, 5.0, 19.99, 20.0, 20.01, 40.0):  # rotation jumps
        M = start.copy()
        c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
        M[:3, :3] = start[:3, :3] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        cases.append(M)
    for _ in range(40):
        cases.append(perturb(start, rng.uniform(0, 0.05), rng.uniform(0, 30), rng))
    behind = start.copy()
    behind[2, 3] = -0.1
    off = start.copy()
    off[0, 3] = 0.2
    nan = start.copy()
    nan[0, 0] = np.nan
    cases += [behind, off, nan]
    counts = [(40, 30, 0.4), (40, 11, 0.4), (40, 19, 0.4), (40, 20, 0.4), (40, 30, 1.5)]
    counts += [(40, 30, 1.5000001), (30, 12, 0.2)]
    passed = decided = 0
    for M in cases:
        for start_pose in (start, M):
            for n_sites, n_good, residual in counts:
                args = (M, start_pose, n_sites, n_good, residual, 0.5)
                status = fused.tests_kernel(*args, t._attempt_params, cfg.min_good_sites)
                reason = t._check(start_pose, M, n_sites, n_good, residual, 0.5)
                if status == fused.PASSED:
                    assert reason == "", args
                    passed += 1
                else:
                    assert status == fused.CHECK_IN_PYTHON
                    dt, dr = _pose_distance(M, start_pose)
                    near = abs(dt - cfg.max_jump_m) <= fused.JUMP_MARGIN_M
                    near |= abs(dr - cfg.max_jump_deg) <= fused.JUMP_MARGIN_DEG
                    assert reason != "" or near, args
                    decided += reason != ""
    assert passed > 100 and decided > 300, (passed, decided)


def _pose_distance(A: np.ndarray, B: np.ndarray) -> tuple[float, float]:
    """Translation (m) and rotation (deg) between two poses, from the rotation's axis-angle."""
    R = A[:3, :3] @ B[:3, :3].T
    angle = float(np.linalg.norm(cv2.Rodrigues(R)[0])) if np.isfinite(R).all() else np.nan
    return float(np.linalg.norm(A[:3, 3] - B[:3, 3])), math.degrees(angle)


def test_sample_kernel_rectangle_is_the_padded_bounding_box():
    """The patch rectangle of ``sample_kernel``: the sites' bounding box widened by
    ``search_range + sobel_ksize // 2 + 3`` px, floored / ceiled, clipped to the image (the
    formula of ``moving_edges.search_sites``, written out here on the returned sites)."""
    t = _tracker()
    rng = np.random.default_rng(2)
    tables = t.sites.kernel_tables()
    n = clipped = 0
    for _ in range(200):
        M = table_pose(rng.uniform(0.12, 0.4), rng.uniform(5, 85), rng.uniform(-180, 180))
        M[:3, 3] += rng.normal(size=3) * [0.03, 0.02, 0.01]
        R = int(rng.integers(3, 30))
        out = fused.sample_kernel(
            M, tables[10], t.model.visible_faces(M), t._sample_params, *tables[:10], R, 320, 240
        )
        ok, uv, x0, y0, x1, y1 = out[0], out[1], *out[9:]
        if not ok or len(uv) == 0:
            continue
        pad = R + 1 + 3
        lo, hi = uv.min(axis=0), uv.max(axis=0)
        expected = (
            max(int(np.floor(lo[0])) - pad, 0),
            max(int(np.floor(lo[1])) - pad, 0),
            min(int(np.ceil(hi[0])) + pad + 1, 320),
            min(int(np.ceil(hi[1])) + pad + 1, 240),
        )
        assert (x0, y0, x1, y1) == expected
        n += 1
        clipped += x0 == 0 or y0 == 0 or x1 == 320 or y1 == 240
    assert n > 100 and clipped > 5, (n, clipped)


class _Calls:
    """Calls of ``compiled_attempt``'s kernels by the tracker, and the passes the compiled
    sampler handed over to the numpy one: the tracker reaches the kernels through
    ``fused_kernels()``, replaced by this proxy (the module's globals stay the kernels, which
    other kernels compiling meanwhile resolve)."""

    KERNELS = ("pass_kernel", "attempt_kernel", "gradient_kernel")

    def __init__(self, monkeypatch) -> None:
        self.n = dict.fromkeys(self.KERNELS, 0)
        self.n["handed"] = 0
        monkeypatch.setattr(tracker_module, "fused_kernels", lambda: self)

    def __getattr__(self, name: str):
        value = getattr(fused, name)
        if name not in self.KERNELS:
            return value

        def counted(*args):
            self.n[name] += 1
            out = value(*args)
            if name == "pass_kernel" and out[0] == fused.SAMPLE_IN_PYTHON:
                self.n["handed"] += 1
            return out

        return counted


def _sequence(n: int = 12) -> tuple[list[np.ndarray], np.ndarray]:
    seq = moving_sequence(n, table_pose(0.25, 35, 30), step_m=0.002, step_deg=2.5)
    frames = [render_cube(CAM, M, SIZE, seed=k) for k, M in enumerate(seq)]
    return frames, perturb(seq[0], 0.003, 3.0, np.random.default_rng(7))


@pytest.mark.parametrize(
    "form",
    ["rgb", "bgr", "grey", "rgba", "float", "ksize5", "passes2"],
)
def test_fused_tracker_follows_the_reference_on_every_image_form(form, monkeypatch):
    """The same sequence as RGB, BGR (``rgb=False``) and grey uint8 images (one call per pass),
    RGBA and float images and a 5x5 Sobel aperture (OpenCV, then ``attempt_kernel``), and two
    moving-edge passes a frame: per frame the numpy reference's outcome, counts, kept sites and
    pose (``test_edge_compiled._compare``)."""
    frames, start = _sequence()
    config: dict = {}
    if form == "bgr":
        frames = [np.ascontiguousarray(f[..., ::-1]) for f in frames]
        config["rgb"] = False
    elif form == "grey":
        frames = [cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in frames]
    elif form == "rgba":
        frames = [cv2.cvtColor(f, cv2.COLOR_RGB2RGBA) for f in frames]
    elif form == "float":
        frames = [f.astype(np.float64) for f in frames]
    elif form == "ksize5":
        config["sobel_ksize"] = 5
    elif form == "passes2":
        config["me_passes"] = 2
    calls = _Calls(monkeypatch)
    s = _compare(frames, start, config)
    assert s["ok"] >= 10
    one_call = form in ("rgb", "bgr", "grey", "passes2")
    assert (calls.n["pass_kernel"] > 0) == one_call, calls.n
    assert (calls.n["attempt_kernel"] > 0) == (not one_call), calls.n
    assert calls.n["gradient_kernel"] == 0, calls.n  # (no pass handed over)
    if form == "passes2":
        assert calls.n["pass_kernel"] >= 2 * len(frames)


def test_fused_tracker_follows_the_reference_when_the_cube_leaves_the_image(monkeypatch):
    """The cube sliding off the image's left border: the compiled sampler hands over to the
    numpy one (clipped edges), the pass then runs in parts (``gradient_kernel`` +
    ``attempt_kernel``), lost frames and re-initialisations; the numpy reference's outcomes."""
    poses = []
    for k in range(24):
        M = table_pose(0.25, 35, 30)
        M[0, 3] -= 0.07 + 0.004 * k  # centre from u = 83 px, 4.4 px a frame, to u = -17 px
        poses.append(M)
    frames = [render_cube(CAM, M, SIZE, seed=k) for k, M in enumerate(poses)]
    calls = _Calls(monkeypatch)
    s = _compare(frames, poses[0], {"predict": True})
    assert 0 < calls.n["gradient_kernel"] <= calls.n["handed"], calls.n
    assert calls.n["attempt_kernel"] > 0
    assert s["ok"] >= 5 and s["lost"] >= 1, s
