"""Distance from the shoulder, as the computed report's failure geography uses it."""

import numpy as np


def test_shoulder_xy_matches_the_simulated_robot(world):
    # Independent source: the MuJoCo world's RShoulder body (the simulator's own kinematics of the
    # welded, seated robot), not Pinocchio.
    from naograsp.experiment.workspace import shoulder_xy
    from naograsp.sim.world import GroundTruth

    world.reset()
    truth = GroundTruth(world).body_pose("RShoulder")[:2, 3]
    assert np.allclose(shoulder_xy(), truth, atol=1e-6)
    # right shoulder: behind the table edge and on the right (y < 0) of F_n's origin
    x, y = shoulder_xy()
    assert x < 0 and y < 0
    left = GroundTruth(world).body_pose("LShoulder")[:2, 3]
    assert np.allclose(shoulder_xy("L"), left, atol=1e-6)
