"""Cartesian targets: inverse kinematics with pinocchio, checked with the C forward kinematics, and
scenarios that give TCP poses instead of joint positions."""
import numpy as np
import pytest

from harness.sim import native_dynamics as robot_core
from harness.model.ik import IkError, solve_ik
from harness.model.dh import rpy_matrix
from harness.model.robots import load_robot
from harness.commission.cell.scenario import ScenarioError, parse_scenario
from test_workflow import SMALL


@pytest.mark.parametrize("name", ["vp6242", "ur5", "panda"])
def test_ik_reaches_poses_the_arm_can_reach(name):
    robot = load_robot(name)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q_true = robot.lower + (robot.upper - robot.lower) * rng.uniform(0.3, 0.7, robot.n_joints)
        T = robot_core.robot_tcp_pose(robot.n_joints, robot.model_vector(), q_true)
        roll, pitch, yaw = np.arctan2(T[2, 1], T[2, 2]), np.arcsin(-T[2, 0]), np.arctan2(T[1, 0], T[0, 0])
        target = np.r_[T[:3, 3], roll, pitch, yaw]
        q = solve_ik(robot, target, q_true + 0.1)
        reached = robot_core.robot_tcp_pose(robot.n_joints, robot.model_vector(), q)
        np.testing.assert_allclose(reached[:3, 3], target[:3], atol=1e-8)
        np.testing.assert_allclose(reached[:3, :3], rpy_matrix(roll, pitch, yaw), atol=1e-8)
        assert np.all(q >= robot.lower - 1e-12) and np.all(q <= robot.upper + 1e-12)


def test_unreachable_targets_are_reported():
    with pytest.raises(IkError, match="not reached within the joint limits"):
        solve_ik(load_robot("vp6242"), [2.0, 0.0, 0.3])


def test_scenario_with_tcp_targets():
    robot = load_robot("vp6242")
    places = [robot_core.robot_tcp_pose(6, robot.model_vector(), np.array(q))[:3, 3].tolist()
              for q in ([0.9, 0.7, 0.9, 0.0, 0.8, 0.0], [-0.8, 0.6, 1.1, 0.0, 0.6, 0.0])]
    text = SMALL.replace("places = [[0.9, 0.7, 0.9, 0.0, 0.8, 0.0], [-0.8, 0.6, 1.1, 0.0, 0.6, 0.0]]",
                         f"places_tcp = {places}")
    s = parse_scenario(text, "tcp.toml")
    for q, target in zip(s.targets, places):
        np.testing.assert_allclose(robot_core.robot_tcp_pose(6, robot.model_vector(), q)[:3, 3], target, atol=1e-8)
    far = text.replace(f"places_tcp = {places}", "places_tcp = [[3.0, 0.0, 0.2]]")
    with pytest.raises(ScenarioError, match=r"tcp.toml line 9: \[task\].places_tcp: entry 1: IK target"):
        parse_scenario(far, "tcp.toml")
