"""Tracker cost per frame on rendered 320x240 images of the default scene."""

from __future__ import annotations

import statistics
import time

from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.edge_tracker import BoxModel, EdgeTracker, TrackerConfig
from naograsp.sim.world import GroundTruth, SimWorld


def tracker_ms(world: SimWorld, repeats: int = 5, frames: int = 50) -> float:
    world.reset()
    world.step(100)
    img = world.render("CameraBottom", 320, 240)
    cMo = GroundTruth(world).cube_in_camera("CameraBottom")
    tracker = EdgeTracker(
        BoxModel(world.cfg.cube.size), CameraIntrinsics.nao(320, 240), TrackerConfig()
    )
    tracker.init(cMo, img)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(frames):
            tracker.track(img)
        times.append((time.perf_counter() - t) / frames)
    return 1e3 * statistics.median(times)
