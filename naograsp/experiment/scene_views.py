"""`naograsp scene`: what the bottom camera sees, and the setup from a third-person view."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from naograsp.experiment.config import NaograspConfig, scene_config
from naograsp.sim.world import GroundTruth, SimWorld


def write_scene(cfg: NaograspConfig, out: Path) -> tuple[list[Path], np.ndarray]:
    """The PNGs, and the cube's pose in the simulated world (4x4, F_n) they show."""
    world = SimWorld(scene_config(cfg))
    world.step(100)  # let the servos settle into the start posture
    out.mkdir(parents=True, exist_ok=True)
    bottom = world.render("CameraBottom", 320, 240)
    top = world.render("CameraTop", 320, 240)
    third = world.render("overview", 640, 480)
    paths = []
    for name, img in (
        ("bottom_camera_320x240", bottom),
        ("top_camera_320x240", top),
        ("third_person", third),
    ):
        p = out / f"{name}.png"
        cv2.imwrite(str(p), cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2BGR))
        paths.append(p)
    return paths, GroundTruth(world).cube_pose()
