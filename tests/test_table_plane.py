"""Table plane from the feet (paper 000): known leg poses give hand-derived normals; the estimate
from the simulated robot's encoders equals its true sole plane."""

import numpy as np
import pytest

from naograsp.experiment.table_plane_study import table_plane_study
from naograsp.kinematics.model import default_kinematics
from naograsp.perception.table_plane import TablePlane, angle_between, estimate_table_plane

TORSO_TO_SOLE_Z = 0.085 + 0.100 + 0.1029 + 0.04519  # hip offset + thigh + tibia + foot height


@pytest.fixture(scope="module")
def kin():
    return default_kinematics()


def test_straight_legs_give_the_torso_z_axis(kin):
    # nao-facts: at q = 0 the legs are straight, every joint frame has the torso's orientation.
    n, d = estimate_table_plane(kin, np.zeros(kin.nq), table_height=0.16)
    np.testing.assert_allclose(n, [0.0, 0.0, 1.0], atol=1e-12)
    # sole 0.333 m below the torso origin (nao-facts), table 0.16 above the sole
    assert d == pytest.approx(-TORSO_TO_SOLE_Z + 0.16, abs=1e-6)
    assert TORSO_TO_SOLE_Z == pytest.approx(0.333, abs=1e-3)


def test_pitch_joints_add_up_about_y(kin):
    # Hip, knee and ankle pitch turn about parallel y axes: the sole is rotated by R_y(a + b + c),
    # so its z axis is (sin(a+b+c), 0, cos(a+b+c)).
    q = np.zeros(kin.nq)
    a, b, c = -0.4, 0.7, -0.2
    q[kin.index(("RHipPitch", "RKneePitch", "RAnklePitch"))] = (a, b, c)
    n, _ = estimate_table_plane(kin, q, 0.16)
    t = a + b + c
    np.testing.assert_allclose(n, [np.sin(t), 0.0, np.cos(t)], atol=1e-9)


def test_hip_roll_tilts_about_x(kin):
    q = np.zeros(kin.nq)
    r = 0.15
    q[kin.index(("RHipRoll",))] = r
    n, _ = estimate_table_plane(kin, q, 0.16)
    np.testing.assert_allclose(n, [0.0, -np.sin(r), np.cos(r)], atol=1e-9)


def test_angle_between():
    assert angle_between([0, 0, 1], [0, 0, 2]) == pytest.approx(0.0, abs=1e-6)
    assert angle_between([1, 0, 0], [0, 1, 0]) == pytest.approx(90.0)
    assert angle_between([0, 0, 1], [0, np.sin(0.1), np.cos(0.1)]) == pytest.approx(np.degrees(0.1))


def test_plane_helpers():
    n = np.array([0.0, np.sin(0.2), np.cos(0.2)])
    plane = TablePlane(n, 0.05)
    p = np.array([0.1, -0.2, 0.3])
    assert plane.height(p) == pytest.approx(p @ n - 0.05)
    assert plane.height(plane.project(p)) == pytest.approx(0.0, abs=1e-12)
    E = plane.basis
    np.testing.assert_allclose(E.T @ E, np.eye(2), atol=1e-12)
    np.testing.assert_allclose(E.T @ n, 0.0, atol=1e-12)
    assert E[1, 0] == pytest.approx(0.0)  # e1 = torso x projected (n has no x component here)
    hit = plane.intersect_ray(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -1.0]))
    assert plane.height(hit) == pytest.approx(0.0, abs=1e-12)
    assert plane.intersect_ray(np.zeros(3) + n, n) is None  # pointing away


def test_basis_is_computed_once_and_read_only():
    n = np.array([0.1, np.sin(0.2), np.cos(0.2)])
    n /= np.linalg.norm(n)
    plane = TablePlane(n, 0.05)
    E = plane.basis
    assert plane.basis is E
    with pytest.raises(ValueError):
        E[0, 0] = 1.0
    e1 = np.array([1.0, 0.0, 0.0]) - n[0] * n
    e1 /= np.linalg.norm(e1)
    np.testing.assert_array_equal(E, np.column_stack([e1, np.cross(n, e1)]))
    assert plane == TablePlane(n, 0.05)  # the cache is not a field


def test_estimate_is_the_simulated_sole_plane(kin):
    # Ideal encoders: the estimate is the true (simulated) right sole's z axis, in the torso frame.
    from naograsp.robot.realism import IDEAL
    from naograsp.sim.sim_robot import SimNao
    from naograsp.sim.world import GroundTruth, SimWorld

    world = SimWorld()
    robot = SimNao(world, IDEAL)
    for _ in range(10):
        robot.wait_cycle()
    q = kin.full_configuration(robot.joint_names, robot.get_angles())
    n, d = estimate_table_plane(kin, q, 0.16)
    truth = GroundTruth(world)
    T_ws = np.linalg.inv(truth.torso_pose()) @ truth.site_pose("r_sole")
    assert angle_between(n, T_ws[:3, 2]) < 0.05
    assert d == pytest.approx(n @ T_ws[:3, 3] + 0.16, abs=1e-4)


def test_study_is_seeded_and_in_range():
    a = table_plane_study(2, "paper", seed=5)
    b = table_plane_study(2, "paper", seed=5)
    assert a == b
    assert all(0.0 <= v < 15.0 for v in a)
