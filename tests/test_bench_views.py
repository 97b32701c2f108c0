"""`naograsp bench` times perception on views the methods actually see."""

from naograsp.bench.tracker import tracker_ms, tracker_view
from naograsp.perception.camera import CameraIntrinsics


def test_tracker_bench_sees_the_cube_in_the_middle(world):
    img, cMo = tracker_view(world)
    u, v = CameraIntrinsics.nao(320, 240).project(cMo[:3, 3][None])[0]
    assert 80 < u < 240 and 60 < v < 180  # not at the image edge (the SitReady head's view)
    assert tracker_ms(world, repeats=1, frames=3) > 0  # raises if the tracker loses the cube
    world.reset()
