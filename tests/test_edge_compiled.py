"""The compiled hot path of the edge tracker (``naograsp.perception.edges.compiled``, numba)
against the numpy reference (``TrackerConfig(backend="numpy")``): the moving-edge search bit for
bit, ``exp6`` against pinocchio, the 6x6 solve against LAPACK, and whole tracking sequences
(synthetic and MuJoCo renders, faces turning into view, a jump and its re-initialisation):
per frame the same outcome, the same sites kept and the pose within 1e-9 m and 1e-9 rad."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from synthetic_cube import moving_sequence, perturb, render_cube, table_pose

from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.edges import BoxModel, EdgeTracker, TrackerConfig, compiled
from naograsp.perception.edges.image import gradient_patch, to_gray
from naograsp.perception.edges.moving_edges import search_compiled, search_normals

pytestmark = pytest.mark.skipif(not compiled.AVAILABLE, reason="numba not installed")

CAM = CameraIntrinsics.nao(320, 240)
SIZE = 0.04
POSE_TOL_M = 1e-9  # the tolerance per frame (the observed gap is ~1e-16)
POSE_TOL_RAD = 1e-9


def _bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a).tobytes()


def test_search_kernel_is_the_numpy_search():
    """Bit for bit, on sites inside the gradient patch, across its border and the image's,
    raw (int16) and normalised (float32) gradients, every option; the expected values are the
    numpy search's (itself tested against the straightforward formulation in
    ``test_edge_tracker.py``)."""
    gray = to_gray(render_cube(CAM, table_pose(0.25, 35, 30), SIZE, seed=3))
    rng = np.random.default_rng(9)
    n = 60
    a = rng.uniform(0, 2 * np.pi, n)
    normal = np.stack([np.cos(a), np.sin(a)], axis=1)
    sign = rng.choice([-1.0, 0.0, 1.0], n)
    ref = np.where(rng.random(n) < 0.7, rng.uniform(5, 60, n), 0.0)
    inner = rng.uniform([125, 95], [205, 150], (n, 2))
    border = rng.uniform([-4, -4], [20, 20], (n, 2))
    cases = [((100, 70, 230, 175), inner), ((100, 70, 230, 175), inner + [-20, 0])]
    cases += [((0, 0, 60, 60), border)]
    found = 0
    for roi, uv in cases:
        for raw, ksize in ((True, 3), (False, 3), (True, 5)):
            patch = gradient_patch(gray, roi, ksize, raw=raw)
            for C, ratio, lo, sub, R in (
                (1, (0.4, 2.5), 8.0, True, 10),
                (3, (0.4, 2.5), 8.0, True, 10),
                (3, None, 0.0, False, 15),
                (21, (0.5, 2.0), 8.0, True, 10),
                (30, None, 8.0, True, 4),
            ):
                cfg = TrackerConfig(
                    n_candidates=C, contrast_ratio=ratio, min_gradient=lo, subpixel=sub
                )
                slow = search_normals(
                    patch, uv, normal, sign, ref, R, lo, ratio, sub, (320, 240), C
                )
                fast = search_compiled(patch, uv, normal, sign, ref, R, cfg, (320, 240))
                for f in ("valid_cn", "offset_cn", "gradient_cn"):
                    assert getattr(fast, f).shape == getattr(slow, f).shape
                    assert _bits(getattr(fast, f)) == _bits(getattr(slow, f)), (roi, C, f)
                found += int(fast.found.sum())
    assert found > 500  # (the cube's edges are found)


def test_exp6_is_pinocchio_exp6():
    """The closed-form SE(3) exponential against pinocchio's, small (Taylor branch) to large
    rotations."""
    rng = np.random.default_rng(1)
    for scale in (0.0, 1e-9, 1e-5, 9e-5, 1.1e-4, 1e-2, 0.5, 3.0):
        for _ in range(20):
            nu = rng.normal(size=6) * scale
            tol = 4e-16 * max(1.0, float(np.abs(nu).max())) ** 2  # a few ulps of the largest term
            np.testing.assert_allclose(
                compiled.exp6(nu), pin.exp6(nu).homogeneous, rtol=0, atol=tol
            )


def test_solve6_is_lapack_solve():
    rng = np.random.default_rng(2)
    for _ in range(50):
        J = rng.normal(size=(30, 6))
        A = J.T @ J
        b = rng.normal(size=6)
        x, ok = compiled._solve6(A, b)
        assert ok
        np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-10, atol=1e-12)
    x, ok = compiled._solve6(np.zeros((6, 6)), np.ones(6))  # numpy: LinAlgError
    assert not ok


class _Recorder:
    """Per scored attempt of a tracker (numpy ``_attempt`` or ``_attempt_compiled``): the
    good-site mask."""

    def __init__(self, tracker: EdgeTracker) -> None:
        self.calls: list[np.ndarray] = []
        for name in ("_attempt", "_attempt_compiled"):
            setattr(tracker, name, self._recorded(getattr(tracker, name)))

    def _recorded(self, attempt):
        def recorded(*args):
            att = attempt(*args)
            if att.good is not None:  # (scored: not an early failure)
                self.calls.append(att.good.copy())
            return att

        return recorded


def _rotation_gap(A: np.ndarray, B: np.ndarray) -> float:
    return float(np.linalg.norm(pin.log3(A[:3, :3] @ B[:3, :3].T)))


def _compare(
    frames: list[np.ndarray], start: np.ndarray, config: dict | None = None, size=SIZE
) -> dict:
    """Track ``frames`` from ``start`` with both backends; assert per frame the same outcome,
    counts and kept sites, and the pose within the tolerances. Returns counters."""
    trackers = {
        b: EdgeTracker(BoxModel(size), CAM, TrackerConfig(backend=b, **(config or {})))
        for b in ("numpy", "numba")
    }
    assert trackers["numba"]._compiled and not trackers["numpy"]._compiled
    rec = {b: _Recorder(t) for b, t in trackers.items()}
    for t in trackers.values():
        t.init(start, frames[0])
    stats = {"ok": 0, "lost": 0, "reinit": 0, "attempts": 0, "worst_m": 0.0, "worst_rad": 0.0}
    for k, img in enumerate(frames):
        a, b = trackers["numpy"].track(img), trackers["numba"].track(img)
        key = ("ok", "n_good", "n_sites", "iterations", "reinitialized", "reason")
        assert [getattr(a, f) for f in key] == [getattr(b, f) for f in key], k
        dt = float(np.linalg.norm(a.cMo[:3, 3] - b.cMo[:3, 3]))
        dr = _rotation_gap(a.cMo, b.cMo)
        assert dt <= POSE_TOL_M and dr <= POSE_TOL_RAD, (k, dt, dr)
        assert abs(a.residual_px - b.residual_px) <= 1e-9 or a.residual_px == b.residual_px
        stats["worst_m"] = max(stats["worst_m"], dt)
        stats["worst_rad"] = max(stats["worst_rad"], dr)
        stats["ok"] += a.ok
        stats["lost"] += not a.ok
        stats["reinit"] += a.reinitialized
    ga, gb = rec["numpy"].calls, rec["numba"].calls
    assert len(ga) == len(gb)
    for x, y in zip(ga, gb, strict=True):
        assert np.array_equal(x, y)  # the same sites kept, every attempt
    stats["attempts"] = len(ga)
    return stats


@pytest.mark.parametrize("candidates", [3, 1])
def test_compiled_tracker_follows_the_reference_on_a_moving_cube(candidates):
    """Faces turning out of and into view (silhouette alternatives, sign-agnostic new edges)."""
    seq = moving_sequence(30, table_pose(0.25, 35, 30), step_m=0.002, step_deg=2.5)
    frames = [render_cube(CAM, M, SIZE, seed=k) for k, M in enumerate(seq)]
    start = perturb(seq[0], 0.003, 3.0, np.random.default_rng(7))
    s = _compare(frames, start, {"n_candidates": candidates})
    assert s["ok"] >= 25 and s["attempts"] >= 30


def test_compiled_tracker_follows_the_reference_through_a_jump_and_reinit():
    """A 5 cm teleport (lost frames, re-initialisation attempts with several passes) and back,
    with the constant-velocity prediction on."""
    cMo = table_pose(0.25, 35, 30)
    jumped = cMo.copy()
    jumped[:3, 3] += [0.05, 0.0, 0.0]
    back = perturb(cMo, 0.002, 1.0, np.random.default_rng(3))
    poses = [cMo] * 3 + [jumped] * 3 + [back] * 4
    frames = [render_cube(CAM, M, SIZE, seed=k) for k, M in enumerate(poses)]
    s = _compare(frames, cMo, {"predict": True})
    assert s["lost"] == 3 and s["reinit"] == 1


def test_compiled_tracker_follows_the_reference_on_mujoco_renders():
    """The default scene from the model-based method's start view, the cube moved a little
    every frame, the tracker started 5 mm / 3 deg off."""
    from naograsp.sim.scene import SceneConfig
    from naograsp.sim.world import GroundTruth, SimWorld

    world = SimWorld(SceneConfig())
    frames = []
    for k in range(12):
        world.reset(
            SceneConfig(cube_xy=(0.002 * k, -0.10 + 0.001 * k), cube_yaw=0.03 * k),
            start_joints={"HeadYaw": -0.57, "HeadPitch": 0.11},
        )
        world.step(50)
        frames.append(world.render("CameraBottom", 320, 240))
        if k == 0:
            cMo = GroundTruth(world).cube_in_camera("CameraBottom")
    start = perturb(cMo, 0.005, 3.0, np.random.default_rng(4))
    s = _compare(frames, start, size=world.cfg.cube.size)
    assert s["ok"] >= 10


def test_kernels_compile_without_a_writable_cache(tmp_path: Path):
    """With no writable cache location (numba then refuses ``cache=True``), the kernels are
    compiled per process and the tracker runs: a subprocess whose only cache locator is a
    ``NUMBA_CACHE_DIR`` under a regular file (not creatable, even by root)."""
    blocker = tmp_path / "file"
    blocker.write_text("")
    env = dict(os.environ)
    env["NUMBA_CACHE_DIR"] = str(blocker / "cache")
    env["NUMBA_CACHE_LOCATOR_CLASSES"] = "UserProvidedCacheLocator"
    code = (
        "import numpy as np\n"
        "from naograsp.perception.edges import compiled\n"
        "M = compiled.exp6(np.zeros(6))\n"
        "assert np.array_equal(M, np.eye(4))\n"
        "assert compiled.exp6._cache.__class__.__name__ == 'NullCache'\n"
        "print('ok')\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
    assert "NUMBA_CACHE_DIR" in out.stderr  # the warning, once
    assert out.stderr.count("RuntimeWarning") == 1


def test_site_sampling_kernel_is_the_numpy_sampler():
    """``SiteSampler.sample`` compiled against numpy on poses all around the cube (near, far,
    grazing faces, thin faces, the image border, behind the camera: the kernel then hands
    over to numpy): the same edges, visibility and alternatives, the points to 1e-12 px."""
    from naograsp.perception.edges.sites import SiteSampler

    model = BoxModel(SIZE)
    rng = np.random.default_rng(5)
    samplers = {b: SiteSampler(model, CAM, TrackerConfig(backend=b)) for b in ("numpy", "numba")}
    n_alt = n_fallback = n_sites = 0
    for k in range(400):
        M = table_pose(rng.uniform(0.12, 0.5), rng.uniform(5, 85), rng.uniform(-180, 180))
        M[:3, 3] += rng.normal(size=3) * [0.05, 0.04, 0.02]
        if k % 50 == 0:
            M[2, 3] = 0.01  # corners behind the near plane
        before = model.visible_faces(perturb(M, 0.003, 5.0, rng), 89.0)
        a = samplers["numpy"].sample(M, before)
        b = samplers["numba"].sample(M, before)
        n_fallback += (
            samplers["numba"]._sample_compiled(M, before, *samplers["numba"]._constants()) is None
        )
        assert np.array_equal(a.edge, b.edge) and np.array_equal(a.face_visible, b.face_visible)
        assert np.array_equal(a.edge_config, b.edge_config)
        np.testing.assert_allclose(b.uv, a.uv, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b.normal, a.normal, rtol=0, atol=1e-12)
        assert (a.alt is None) == (b.alt is None)
        if a.alt is not None:
            assert np.array_equal(a.alt, b.alt)
            np.testing.assert_allclose(b.outward, a.outward, rtol=0, atol=1e-12)
            n_alt += 1
        n_sites += len(a.uv)
    assert n_alt > 20 and 10 < n_fallback < 300 and n_sites > 5000, (n_alt, n_fallback, n_sites)


def test_contrast_kernels_are_the_numpy_contrast():
    """``EdgeContrast.expected`` and ``learn`` compiled against numpy, bit for bit, over a run
    of 300 random learns (sites of 12 edges, their visibility configurations changing, hidden
    edges, resets, gradients that cancel to exactly 0 and NaNs): the same per-site expectation
    and the same learnt sign, magnitude and configuration after every step."""
    from naograsp.perception.edges.moving_edges import EdgeContrast
    from naograsp.perception.edges.sites import Sites

    rng = np.random.default_rng(11)
    n_edges = 12
    ref, fast = EdgeContrast(n_edges), EdgeContrast(n_edges)
    zero_sums = nan_steps = 0
    for step in range(300):
        n = int(rng.integers(1, 80))
        edge = rng.integers(0, n_edges, n).astype(np.int64)
        config = rng.integers(0, 4, n_edges).astype(np.int64)
        if step % 3:  # mostly the configuration of the last step, as in a tracked sequence
            config = np.where(rng.random(n_edges) < 0.8, ref.config, config).astype(np.int64)
        sites = Sites(np.zeros((n, 2)), np.zeros((n, 2)), edge, None, config, None, None)
        mask = rng.random(n) < 0.7
        grad = rng.choice([-3.0, 3.0, 0.0, 1.5, -1.5], n) if step % 4 == 0 else rng.normal(size=n)
        if step % 37 == 0:
            grad[0] = np.nan
            nan_steps += 1
        counts = np.bincount(edge[mask], minlength=n_edges)
        sums = np.bincount(edge[mask], weights=grad[mask], minlength=n_edges)
        zero_sums += int(((counts >= 2) & (sums == 0.0)).sum())  # learnt with no sign
        for a, b in zip(ref.expected(sites), fast.expected(sites, compiled=True), strict=True):
            assert _bits(a) == _bits(b)
        reset = step % 50 == 0
        ref.learn(sites, mask, grad, reset)
        fast.learn(sites, mask, grad, reset, compiled=True)
        for name in ("sign", "ref", "config"):
            assert _bits(getattr(ref, name)) == _bits(getattr(fast, name)), (step, name)
    assert zero_sums > 10 and nan_steps >= 8  # the corner cases did occur
