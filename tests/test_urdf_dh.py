"""Every arm has a DH table, and its levers are pinocchio's: l_k = |J_v,k^T f| with J the TCP frame's
Jacobian (LOCAL_WORLD_ALIGNED), to 1e-9, for forces in the base and in the tool frame, on the UR3,
UR5, UR10 (published tables), the Panda (derived, modified convention), the UR e-series (built from
UR's tables, and checked against UR's own description) and arms of random axes the test writes as
URDFs."""
import numpy as np
import pinocchio as pin
import pytest

from harness.detect.levers import lever_lengths
from harness.model.dh import MODIFIED, STANDARD, joint_axes
from harness.model.robots import dh_from_model, load_robot, load_urdf, robot_names

TOL = 1e-9
# Universal Robots e-series, from UR's page "DH parameters for calculations of kinematics and
# dynamics": standard DH (a, d; alpha (90°, 0, 0, 90°, -90°, 0), offsets 0), link masses (kg),
# centres of mass (m, in DH frame k) and maximum joint torques (N m)
UR_E_SERIES = {
    "ur3e": {"a": (0, -0.24355, -0.2132, 0, 0, 0), "d": (0.15185, 0, 0, 0.13105, 0.08535, 0.0921),
             "masses": (1.98, 3.4445, 1.437, 0.871, 0.805, 0.261),
             "coms": ((0, -0.02, 0), (0.13, 0, 0.1157), (0.05, 0, 0.0238), (0, 0, 0.01), (0, 0, 0.01), (0, 0, -0.02)),
             "torques": (54, 54, 28, 9, 9, 9)},
    "ur5e": {"a": (0, -0.425, -0.3922, 0, 0, 0), "d": (0.1625, 0, 0, 0.1333, 0.0997, 0.0996),
             "masses": (3.761, 8.058, 2.846, 1.37, 1.3, 0.365),
             "coms": ((0, -0.02561, 0.00193), (0.2125, 0, 0.11336), (0.15, 0, 0.0265), (0, -0.0018, 0.01634),
                      (0, 0.0018, 0.01634), (0, 0, -0.001159)),
             "torques": (150, 150, 150, 28, 28, 28)},
    "ur10e": {"a": (0, -0.6127, -0.57155, 0, 0, 0), "d": (0.1807, 0, 0, 0.17415, 0.11985, 0.11655),
              "masses": (7.369, 13.051, 3.989, 2.1, 1.98, 0.615),
              "coms": ((0.021, 0, 0.027), (0.38, 0, 0.158), (0.24, 0, 0.068), (0, 0.007, 0.018), (0, 0.007, 0.018),
                       (0, 0, -0.026)),
              "torques": (330, 330, 150, 54, 54, 54)},
    "ur16e": {"a": (0, -0.4784, -0.36, 0, 0, 0), "d": (0.1807, 0, 0, 0.17415, 0.11985, 0.11655),
              "masses": (7.369, 10.45, 4.321, 2.18, 2.033, 0.907),
              "coms": ((0, -0.016, 0.03), (0.302, 0, 0.16), (0.194, 0, 0.065), (0, -0.009, 0.011), (0, 0.018, 0.012),
                       (0, 0, -0.044)),
              "torques": (330, 330, 150, 54, 54, 54)},
}
FORCES = [(0.0, 0.0, -1.0), (1.0, 0.0, 0.0), (0.3, -0.8, 0.5)]


def jacobian_levers(robot, q, force, frame):
    """|J_v^T f| from pinocchio, f in the base frame (0) or the TCP frame (1)."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    J = pin.computeFrameJacobian(robot.model, data, q, robot.tcp_frame, pin.LOCAL_WORLD_ALIGNED)
    f = np.asarray(force, float) / np.linalg.norm(force)
    if frame == 1:
        f = data.oMf[robot.tcp_frame].rotation @ f
    return np.abs(J[:3].T @ f)


def assert_levers_match(robot, seed=0, samples=6):
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(robot.lower, -3.0), np.minimum(robot.upper, 3.0)
    for q in rng.uniform(lo, hi, (samples, robot.n_joints)):
        for force in FORCES:
            for frame in (0, 1):
                ours = lever_lengths(robot.dh, q, robot.dh_force(force, frame), frame)
                np.testing.assert_allclose(ours, jacobian_levers(robot, q, force, frame), atol=TOL, rtol=0)


@pytest.mark.parametrize("name", ["ur3", "ur5", "ur10", "panda", "vp6242", *UR_E_SERIES])
def test_levers_are_pinocchios(name):
    assert name in robot_names()
    assert_levers_match(load_robot(name))


@pytest.mark.parametrize("name", ["ur3", "ur5", "ur10"])
def test_the_published_ur_tables_and_the_derived_ones_give_the_same_levers(name):
    robot = load_robot(name)
    derived = load_urdf(robot.source, robot.model.frames[robot.tcp_frame].name, name=name)
    assert derived.dh is not None and derived.dh != robot.dh       # another frame choice, the same arm
    for q in np.random.default_rng(1).uniform(-3, 3, (6, 6)):
        for force in FORCES:
            for frame in (0, 1):
                np.testing.assert_allclose(lever_lengths(robot.dh, q, robot.dh_force(force, frame), frame),
                                           lever_lengths(derived.dh, q, derived.dh_force(force, frame), frame),
                                           atol=TOL, rtol=0)
    # the same link lengths, up to sign: UR's table is the URDF's
    np.testing.assert_allclose(np.abs(derived.dh.a), np.abs(robot.dh.a), atol=TOL)
    np.testing.assert_allclose(np.abs(derived.dh.d), np.abs(robot.dh.d), atol=TOL)


def test_the_panda_gets_the_modified_table_and_its_tcp():
    robot = load_robot("panda")
    assert robot.dh.convention == MODIFIED and robot.dh.n_joints == 7
    # Franka's published link lengths (modified DH): d1 0.333, d3 0.316, d5 0.384, a4 0.0825, a5 0.0825, a7 0.088
    np.testing.assert_allclose(np.abs(robot.dh.d[:5]), [0.333, 0, 0.316, 0, 0.384], atol=TOL)
    np.testing.assert_allclose(np.abs(robot.dh.a), [0, 0, 0, 0.0825, 0.0825, 0, 0.088], atol=TOL)
    data = robot.model.createData()
    for q in np.random.default_rng(2).uniform(robot.lower, robot.upper, (4, 7)):
        pin.framesForwardKinematics(robot.model, data, q)
        np.testing.assert_allclose(robot.dh_base @ joint_axes(robot.dh, q)[2], data.oMf[robot.tcp_frame].homogeneous,
                                   atol=TOL)


def _origin(rng):
    return " ".join(f"{v:.6f}" for v in rng.normal(size=3) * 0.2), " ".join(f"{v:.6f}" for v in rng.uniform(-3, 3, 3))


def random_urdf(path, rng, n=6, prismatic=(2,)):
    """An arm of random joint origins and axes (one prismatic joint), a fixed tool link at the end."""
    links = ['<link name="base"/>'] + [f'<link name="l{k}"><inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" '
                                       f'ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>' for k in range(n)]
    links.append('<link name="tool"/>')
    joints = []
    for k in range(n):
        xyz, rpy = _origin(rng)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        kind = "prismatic" if k in prismatic else "revolute"
        parent = "base" if k == 0 else f"l{k - 1}"
        joints.append(f'<joint name="j{k}" type="{kind}"><parent link="{parent}"/><child link="l{k}"/>'
                      f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis[0]:.6f} {axis[1]:.6f} {axis[2]:.6f}"/>'
                      f'<limit lower="-2" upper="2" effort="50" velocity="2"/></joint>')
    xyz, rpy = _origin(rng)
    joints.append(f'<joint name="flange" type="fixed"><parent link="l{n - 1}"/><child link="tool"/>'
                  f'<origin xyz="{xyz}" rpy="{rpy}"/></joint>')
    path.write_text(f'<?xml version="1.0"?><robot name="random">{"".join(links + joints)}</robot>')
    return path


@pytest.mark.parametrize("convention", [STANDARD, MODIFIED])
@pytest.mark.parametrize("seed", [0, 1])
def test_a_random_urdf_gets_an_exact_table(tmp_path, convention, seed):
    path = random_urdf(tmp_path / "arm.urdf", np.random.default_rng(seed))
    robot = load_urdf(path, "tool", dh_convention=convention)
    assert robot.dh.convention == convention and robot.dh.joint_type == (0, 0, 1, 0, 0, 0)
    assert_levers_match(robot, seed)
    # the alignment the detector's tool point and forces use is the one known by construction
    base, flange = robot.dh_alignment()
    np.testing.assert_allclose(base @ robot.dh_base, np.eye(4), atol=1e-12)
    fitted = robot._fit_dh_alignment()
    np.testing.assert_allclose(fitted[0], base, atol=1e-6)
    np.testing.assert_allclose(fitted[1], flange, atol=1e-6)


def test_a_urdf_path_loads_with_its_table(tmp_path):
    path = random_urdf(tmp_path / "my_arm.urdf", np.random.default_rng(5), prismatic=())
    robot = load_robot(str(path))
    assert robot.dh.n_joints == 6 and robot.dh_parameters()["nJoints"] == 6


def test_the_derived_table_is_found_from_the_model_alone():
    robot = load_robot("ur5")
    chain, base = dh_from_model(robot.model, robot.tcp_frame)
    np.testing.assert_allclose(base, np.eye(4), atol=TOL)     # the URDF's base_link has z up, on the first axis


# ---------------------------------------------------------------- UR e-series
@pytest.mark.parametrize("name", list(UR_E_SERIES))
def test_e_series_arms_carry_the_published_figures(name):
    robot = load_robot(name)
    spec = UR_E_SERIES[name]
    assert robot.dh.a == spec["a"] and robot.dh.d == spec["d"]
    # the published centres of mass, in DH frame k, where pinocchio puts them at every q
    data = robot.model.createData()
    q = np.random.default_rng(3).uniform(-2, 2, 6)
    pin.forwardKinematics(robot.model, data, q)
    frames = _dh_frames(robot.dh, q)
    for k in range(6):
        assert robot.model.inertias[k + 1].mass == pytest.approx(spec["masses"][k])
        com = data.oMi[k + 1].act(robot.model.inertias[k + 1].lever)
        np.testing.assert_allclose(com, frames[k][:3, :3] @ spec["coms"][k] + frames[k][:3, 3], atol=TOL)
    # gravity torques: the published masses hold the arm up (RNEA vs the masses' moments about each axis)
    tau = pin.computeGeneralizedGravity(robot.model, data, q)
    dirs, points, _ = joint_axes(robot.dh, q)
    for k in range(6):
        moment = sum(spec["masses"][j] * np.cross(frames[j][:3, :3] @ spec["coms"][j] + frames[j][:3, 3] - points[k],
                                                  [0, 0, -9.81]) for j in range(k, 6))
        assert tau[k] == pytest.approx(-dirs[k] @ moment, abs=1e-9)


def _dh_frames(chain, q):
    """DH frames 1..n (standard convention) at q."""
    from dataclasses import replace
    return [joint_axes(replace(chain, a=chain.a[:k + 1], alpha=chain.alpha[:k + 1], d=chain.d[:k + 1],
                               offset=chain.offset[:k + 1], joint_type=chain.joint_type[:k + 1], tool=(0,) * 6),
                       q[:k + 1])[2] for k in range(chain.n_joints)]


# The e-series joints as URDF origins (x, y, z, roll, pitch, yaw of each joint in its parent link),
# from Universal Robots' ROS description (ur_description, config/<arm>/default_kinematics.yaml):
# example-robot-data ships no e-series URDF. Each row's joint turns about its z.
UR_DESCRIPTION = {
    "ur3e": [(0, 0, 0.15185, 0, 0, 0), (0, 0, 0, 1.570796327, 0, 0), (-0.24355, 0, 0, 0, 0, 0),
             (-0.2132, 0, 0.13105, 0, 0, 0), (0, -0.08535, -1.8e-11, 1.570796327, 0, 0),
             (0, 0.0921, -1.9e-11, 1.57079632659, 3.14159265359, 3.14159265359)],
    "ur5e": [(0, 0, 0.1625, 0, 0, 0), (0, 0, 0, 1.570796327, 0, 0), (-0.425, 0, 0, 0, 0, 0),
             (-0.3922, 0, 0.1333, 0, 0, 0), (0, -0.0997, -2e-11, 1.570796327, 0, 0),
             (0, 0.0996, -2e-11, 1.57079632659, 3.14159265359, 3.14159265359)],
    "ur10e": [(0, 0, 0.1807, 0, 0, 0), (0, 0, 0, 1.570796327, 0, 0), (-0.6127, 0, 0, 0, 0, 0),
              (-0.57155, 0, 0.17415, 0, 0, 0), (0, -0.11985, -2.5e-11, 1.570796327, 0, 0),
              (0, 0.11655, -2.4e-11, 1.57079632659, 3.14159265359, 3.14159265359)],
    "ur16e": [(0, 0, 0.1807, 0, 0, 0), (0, 0, 0, 1.570796327, 0, 0), (-0.4784, 0, 0, 0, 0, 0),
              (-0.36, 0, 0.17415, 0, 0, 0), (0, -0.11985, -2.5e-11, 1.570796327, 0, 0),
              (0, 0.11655, -2.4e-11, 1.57079632659, 3.14159265359, 3.14159265359)],
}


@pytest.mark.parametrize("name", list(UR_E_SERIES))
def test_e_series_tables_agree_with_urs_own_description(tmp_path, name):
    """UR's description written as a URDF, its DH table derived: the published |a| and |d|, and the
    same levers as the built-in arm (to the description's rounding of a quarter turn, 1e-10)."""
    links, joints, parent = ['<link name="base"/>'], [], "base"
    for k, (x, y, z, roll, pitch, yaw) in enumerate(UR_DESCRIPTION[name]):
        links.append(f'<link name="l{k}"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" '
                     f'iyz="0" izz="0.01"/></inertial></link>')
        joints.append(f'<joint name="j{k}" type="revolute"><parent link="{parent}"/><child link="l{k}"/>'
                      f'<origin xyz="{x} {y} {z}" rpy="{roll} {pitch} {yaw}"/><axis xyz="0 0 1"/>'
                      '<limit lower="-6.28" upper="6.28" effort="100" velocity="3"/></joint>')
        parent = f"l{k}"
    links.append('<link name="flange"/>')
    joints.append(f'<joint name="f" type="fixed"><parent link="{parent}"/><child link="flange"/></joint>')
    path = tmp_path / f"{name}.urdf"
    path.write_text(f'<?xml version="1.0"?><robot name="{name}">{"".join(links + joints)}</robot>')
    described, builtin = load_urdf(path, "flange"), load_robot(name)
    np.testing.assert_allclose(np.abs(described.dh.a), np.abs(builtin.dh.a), atol=1e-12)
    np.testing.assert_allclose(np.abs(described.dh.d), np.abs(builtin.dh.d), atol=1e-10)
    for q in np.random.default_rng(5).uniform(-3, 3, (6, 6)):
        for force in FORCES:
            for frame in (0, 1):
                np.testing.assert_allclose(lever_lengths(described.dh, q, described.dh_force(force, frame), frame),
                                           lever_lengths(builtin.dh, q, builtin.dh_force(force, frame), frame),
                                           atol=1e-9, rtol=0)


@pytest.mark.parametrize("name", list(UR_E_SERIES))
def test_e_series_dynamics_in_the_c_model_match_pinocchio(name):
    """RobotDynamics' C RNEA on the e-series model (its URDF-style rows) is pinocchio's."""
    from harness.sim import native_dynamics as robot_core
    robot = load_robot(name)
    model = pin.Model(robot.model)
    model.armature = np.asarray(robot.drive.armature, float)
    data = model.createData()
    mv = robot.model_vector((0.0, 0.0, -9.81))
    rng = np.random.default_rng(4)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-np.pi, np.pi, 6), rng.normal(size=6), rng.normal(size=6)
        np.testing.assert_allclose(robot_core.robot_rnea(6, mv, q, qd, qdd, np.zeros((6, 6))),
                                   pin.rnea(model, data, q, qd, qdd), rtol=1e-9, atol=1e-9)
