"""`naograsp bench` times perception on views the methods actually see, with a tracker that
holds the cube there (a timing of a tracker that has lost the cube would mean nothing)."""

import numpy as np

from naograsp.bench.tracker import tracker_ms, tracker_view
from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.edges import BoxModel, EdgeTracker, TrackerConfig, pose_distance


def test_tracker_bench_sees_the_cube_in_the_middle_and_tracks_it_there(world):
    img, cMo = tracker_view(world)
    intr = CameraIntrinsics.nao(320, 240)
    u, v = intr.project(cMo[:3, 3][None])[0]
    assert 80 < u < 240 and 60 < v < 180  # not at the image edge (the SitReady head's view)
    # the truth's cube projects onto the blue of the rendered image (the view is the scene's)
    r, g, b = (int(c) for c in img[int(round(v)), int(round(u))])
    assert b > 100 and b > 2 * r and b > 2 * g, (r, g, b)
    # what the bench times: the tracker on this image, initialised at the true pose, staying on it
    tracker = EdgeTracker(BoxModel(world.cfg.cube.size), intr, TrackerConfig())
    tracker.init(cMo, img)
    for _ in range(3):
        res = tracker.track(img)
        assert res.ok, res.reason
    dt, dr = pose_distance(res.cMo, cMo)
    assert dt < 0.003 and dr < 2.0, (dt, dr)  # mm and degrees, against the simulator's truth
    ms = tracker_ms(world, repeats=1, frames=3)
    assert np.isfinite(ms) and 0.05 < ms < 1000.0  # a per-frame time in ms, not in s or us
    world.reset()
