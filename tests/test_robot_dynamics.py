"""The C rigid-body dynamics (RNEA, ABA, kinematics) against pinocchio on several arms."""
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from harness.sim import native_dynamics as robot_core
from harness.model import robots
from harness.model.robots import load_robot

ARMS = ["vp6242", "ur3", "ur5", "ur10", "panda"]
GRAVITY = np.array([0.0, 0.0, -9.81])


def random_state(robot, rng):
    n = robot.n_joints
    return rng.uniform(-np.pi, np.pi, n), rng.normal(size=n), rng.normal(size=n)


def pin_fext(model, fext):
    return [pin.Force.Zero()] + [pin.Force(np.r_[f[3:], f[:3]]) for f in fext]   # pinocchio: (linear; angular)


def pin_model(robot, armature, payload=None):
    model = robot.with_payload(*payload) if payload else pin.Model(robot.model)
    model.armature = np.asarray(armature, float)
    model.gravity.linear = GRAVITY
    return model


@pytest.mark.parametrize("name", ARMS)
def test_rnea_and_aba_match_pinocchio(name):
    robot = load_robot(name)
    rng = np.random.default_rng(len(name))
    n = robot.n_joints
    mv = robot.model_vector(GRAVITY)
    model = pin_model(robot, robot.drive.armature)
    data = model.createData()
    for _ in range(20):
        q, qd, qdd = random_state(robot, rng)
        fext = rng.normal(size=(n, 6)) * 5
        tau = pin.rnea(model, data, q, qd, qdd, pin_fext(model, fext))
        np.testing.assert_allclose(robot_core.robot_rnea(n, mv, q, qd, qdd, fext), tau, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(robot_core.robot_forward_dynamics(n, mv, q, qd, tau, fext),
                                   pin.aba(model, data, q, qd, tau, pin_fext(model, fext)), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(robot_core.robot_forward_dynamics(n, mv, q, qd, tau, fext), qdd, rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize("name", ["vp6242", "ur5", "panda"])
def test_payload_at_tcp_matches_pinocchio(name):
    robot = load_robot(name)
    rng = np.random.default_rng(3)
    n = robot.n_joints
    mv = robot.model_vector(GRAVITY)
    inertia = np.array([[0.01, 0.001, 0.0], [0.001, 0.02, 0.002], [0.0, 0.002, 0.015]])
    com = np.array([0.02, -0.01, 0.05])
    model = pin_model(robot, robot.drive.armature, (2.5, com, inertia))
    data = model.createData()
    body = np.r_[2.5, com, inertia[0, 0], inertia[0, 1], inertia[0, 2], inertia[1, 1], inertia[1, 2], inertia[2, 2]]
    for _ in range(10):
        q, qd, qdd = random_state(robot, rng)
        tau = pin.rnea(model, data, q, qd, qdd)
        np.testing.assert_allclose(robot_core.robot_rnea(n, mv, q, qd, qdd, body=body), tau, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(robot_core.robot_forward_dynamics(n, mv, q, qd, tau, body=body), qdd, rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize("name", ARMS)
def test_tcp_pose_matches_pinocchio(name):
    robot = load_robot(name)
    rng = np.random.default_rng(5)
    data = robot.model.createData()
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, robot.n_joints)
        pin.framesForwardKinematics(robot.model, data, q)
        np.testing.assert_allclose(robot_core.robot_tcp_pose(robot.n_joints, robot.model_vector(), q),
                                   data.oMf[robot.tcp_frame].homogeneous, atol=1e-12)


def test_vp6242_dh_and_dynamics_models_agree():
    # the detector's DH table and the dynamics model describe the same arm
    from harness.model import dh
    robot = load_robot("vp6242")
    q = np.random.default_rng(0).uniform(-1, 1, 6)
    np.testing.assert_allclose(robot_core.robot_tcp_pose(6, robot.model_vector(), q),
                               dh.tcp_transform(robot.dh, q), atol=1e-12)


def test_example_robot_data_is_found_through_its_distribution():
    from importlib.metadata import distribution
    root = robots.example_robot_data_dir()
    assert (root / "ur_description" / "urdf" / "ur5_robot.urdf").is_file()
    assert any(Path(distribution("example-robot-data").locate_file(f)) == root / "panda_description" / "urdf" / "panda.urdf"
               for f in distribution("example-robot-data").files)


class _Distribution:
    def __init__(self, files):
        self.files = files

    def locate_file(self, path):
        return Path("/nonexistent") / path


def test_example_robot_data_missing_is_a_clear_error(monkeypatch):
    from importlib.metadata import PackageNotFoundError, PackagePath

    def not_installed(name):
        raise PackageNotFoundError(name)
    monkeypatch.setattr(robots, "distribution", not_installed)
    with pytest.raises(FileNotFoundError, match="example-robot-data is not installed .*pip install example-robot-data"):
        robots.load_robot("ur5")
    for files in (None, [PackagePath("other/share/readme.md")],
                  [PackagePath("prefix/share/example-robot-data/robots/ur_description/x.urdf")]):
        monkeypatch.setattr(robots, "distribution", lambda name, files=files: _Distribution(files))
        with pytest.raises(FileNotFoundError, match="lists no folder example-robot-data/robots"):
            robots.example_robot_data_dir()
