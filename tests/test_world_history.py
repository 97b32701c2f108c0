"""A trial must not depend on what ran before it in the same process (campaign workers run trials
of several campaigns and side tasks, in any order). The worlds of one compiled model share its
actuator arrays, into which ``set_stiffness`` writes; a world made after another one softened the
joints must still start from the gains as compiled."""

from __future__ import annotations

import dataclasses

import numpy as np

from naograsp.sim.scene import SceneConfig, build_model
from naograsp.sim.world import SimWorld


def test_a_world_made_after_another_softened_the_joints_has_the_compiled_gains():
    cfg = SceneConfig()
    compiled = build_model(dataclasses.replace(cfg))  # independent: a model of its own
    kp, bias = compiled.actuator_gainprm[:, 0].copy(), compiled.actuator_biasprm[:, :3].copy()
    first = SimWorld(cfg)
    first.set_stiffness(np.full(first.model.nu, 0.5))  # e.g. the paper profile's fatigue
    second = SimWorld(cfg)  # the same cached model
    assert second.model is first.model
    second.reset(cfg)  # full stiffness
    np.testing.assert_array_equal(second.model.actuator_gainprm[:, 0], kp)
    np.testing.assert_array_equal(second.model.actuator_biasprm[:, :3], bias)
