"""Tracker cost per frame on rendered 320x240 images of the default scene, seen from the head
pose the mbt starts from (``MbtMethod.start_joints``: the cube in the middle of the image)."""

from __future__ import annotations

import statistics
import time

from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.edges import BoxModel, EdgeTracker, TrackerConfig
from naograsp.sim.world import GroundTruth, SimWorld


def tracker_view(world: SimWorld):
    """(image, ^cM_o) of the default scene from the mbt's start head pose, after settling."""
    from naograsp.methods.mbt import MbtMethod

    world.reset(start_joints=MbtMethod().start_joints)
    world.step(100)
    return world.render("CameraBottom", 320, 240), GroundTruth(world).cube_in_camera("CameraBottom")


def tracker_ms(world: SimWorld, repeats: int = 5, frames: int = 50) -> float:
    """Median over ``repeats`` of the mean ``EdgeTracker.track`` time (ms) on one image of the
    static cube (the tracker initialised at the true pose; every frame must track)."""
    img, cMo = tracker_view(world)
    tracker = EdgeTracker(
        BoxModel(world.cfg.cube.size), CameraIntrinsics.nao(320, 240), TrackerConfig()
    )
    tracker.init(cMo, img)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(frames):
            r = tracker.track(img)
            if not r.ok:
                raise RuntimeError(f"bench: the tracker lost the static cube ({r.reason})")
        times.append((time.perf_counter() - t) / frames)
    return 1e3 * statistics.median(times)
