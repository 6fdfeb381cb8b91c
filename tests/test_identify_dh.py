"""identify-dh: DH tables identified from single-axis moves against the arms' own kinematics.

Oracles: pinocchio's forward kinematics and |J_v^T f| of the arm that made the moves (not the DH
code under test), analytic circles and lines, the makers' published tables where a DH parameter is
unique (|a|, d, |alpha|: the signs of the x axes are a choice)."""
import math
import tomllib

import numpy as np
import pinocchio as pin
import pytest

from harness.studies.identification_study import evaluate, task_positions, true_levers
from harness.commission.steps.identify_dh import (TcpRecording, at_marker, exact_chain, identify_recording,
                                                  measure_kinematically, measure_on_fmu, positions_only,
                                                  read_tcp_recording, split_moves, tcp_poses, with_noise,
                                                  write_tcp_recording)
from harness.commission.logs.recording import RecordingError
from harness.detect.levers import lever_lengths
from harness.model.dh import MODIFIED, STANDARD, TOOL, tcp_transform
from harness.model.identify import IdentificationError, fit_circle, fit_line, fit_revolute_axis
from harness.model.robots import VP6242_DH, Robot, _default_drive, load_robot, model_from_dh
from conftest import SCARA

ARMS = ["vp6242", "ur3", "ur5", "panda"]
# Lever errors along the task, as a multiple of the TCP noise sigma, each joint moved ±0.6 rad:
# measured, the worst of five noise seeds on these four arms (docs/identification.md), 5.1 sigma for
# the weight (Panda) and 9.1 sigma for the tool force (UR5); stated with a margin of about 1.5.
WEIGHT_LEVER_TOL = 8.0
TOOL_LEVER_TOL = 14.0


@pytest.fixture(scope="module")
def robots():
    return {name: load_robot(name) for name in ARMS}


def _random_q(robot, n=30, seed=5):
    return np.random.default_rng(seed).uniform(np.maximum(robot.lower, -2.0), np.minimum(robot.upper, 2.0),
                                               (n, robot.n_joints))


def _pinocchio_levers(robot, qs, force, frame):
    data = robot.model.createData()
    out = []
    for q in qs:
        J = pin.computeFrameJacobian(robot.model, data, q, robot.tcp_frame, pin.LOCAL_WORLD_ALIGNED)[:3]
        f = data.oMf[robot.tcp_frame].rotation @ force if frame == TOOL else force
        out.append(np.abs(J.T @ f))
    return np.array(out)


# ------------------------------------------------------------------ the fits
def test_circle_fit_recovers_analytic_circles():
    rng = np.random.default_rng(3)
    for _ in range(20):
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        centre, radius = rng.normal(size=3), rng.uniform(0.01, 1.0)
        e1 = np.cross(normal, rng.normal(size=3))
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(normal, e1)
        start = rng.uniform(-math.pi, math.pi)
        t = start + np.linspace(0, rng.uniform(0.3, 2 * math.pi), 25)
        points = centre + radius * (np.outer(np.cos(t), e1) + np.outer(np.sin(t), e2))
        circle = fit_circle(points)
        np.testing.assert_allclose(circle.centre, centre, atol=1e-9)
        assert abs(abs(circle.normal @ normal) - 1) < 1e-12
        assert abs(circle.radius - radius) < 1e-9 and circle.rms < 1e-9
    with pytest.raises(ValueError, match="on a line"):
        fit_circle(np.outer(np.linspace(0, 1, 5), [1.0, 2.0, 3.0]))


def test_circle_fit_with_noise_is_within_its_statistics():
    # 0.1 mm noise on 60 points of a full 0.3 m circle: the radius to a few sigma / sqrt(N)
    rng = np.random.default_rng(4)
    t = np.linspace(0, 2 * math.pi, 60, endpoint=False)
    points = np.column_stack([0.3 * np.cos(t), 0.3 * np.sin(t), np.zeros_like(t)]) + 1e-4 * rng.normal(size=(60, 3))
    circle = fit_circle(points)
    assert abs(circle.radius - 0.3) < 5 * 1e-4 / math.sqrt(60)
    assert np.linalg.norm(circle.centre) < 5 * 1e-4 / math.sqrt(30)
    assert 0.5e-4 < circle.rms < 2e-4


def test_line_fit_and_revolute_axis_sign():
    line = fit_line(np.outer(np.linspace(-1, 2, 7), [0, 3.0, 4.0]) + [1.0, 0, 0])
    assert abs(abs(line.direction @ [0, 0.6, 0.8]) - 1) < 1e-12 and line.rms < 1e-12
    # a point turning about -z as q grows: the axis found is -z, through (0.2, 0, 0)
    dq = np.linspace(-0.5, 0.5, 11)
    points = np.column_stack([0.2 + 0.1 * np.cos(-dq), 0.1 * np.sin(-dq), np.full_like(dq, 0.3)])
    axis = fit_revolute_axis(dq, points)
    np.testing.assert_allclose(axis.direction, [0, 0, -1], atol=1e-9)
    np.testing.assert_allclose(axis.point, [0.2, 0, 0.3], atol=1e-9)
    assert abs(axis.radius - 0.1) < 1e-9 and abs(axis.scale) < 1e-9


def test_tcp_on_the_axis_needs_orientations():
    robot = load_robot("vp6242")      # its TCP lies on axis 6 (and on axis 4 at q = 0)
    recording = positions_only(measure_kinematically(robot, samples=11))
    with pytest.raises(IdentificationError, match="on the joint's axis"):
        identify_recording(recording)


# ------------------------------------------------------------------ whole arms, no noise
@pytest.mark.parametrize("convention", [STANDARD, MODIFIED], ids=["standard", "modified"])
@pytest.mark.parametrize("arm", ARMS)
def test_zero_noise_reproduces_the_arm(robots, arm, convention):
    robot = robots[arm]
    result = identify_recording(measure_kinematically(robot, samples=9), convention=convention)
    qs = _random_q(robot)
    true = tcp_poses(robot, qs)
    ident = np.array([result.base @ tcp_transform(result.chain, q) for q in qs])
    np.testing.assert_allclose(ident[:, :3, 3], true.position, atol=1e-9)
    np.testing.assert_allclose(ident[:, :3, :3], true.rotation, atol=1e-9)
    weight = np.array([0.3, -0.2, -1.0])
    np.testing.assert_allclose(lever_lengths(result.chain, qs, result.base[:3, :3].T @ weight),
                               _pinocchio_levers(robot, qs, weight / np.linalg.norm(weight), 0), atol=1e-9)
    np.testing.assert_allclose(lever_lengths(result.chain, qs, (0, 0, 1.0), TOOL),
                               _pinocchio_levers(robot, qs, np.array([0, 0, 1.0]), TOOL), atol=1e-9)
    exact, _ = exact_chain(robot, result.home, convention)
    for name in ("a", "alpha", "d", "offset", "tool"):
        diff = np.subtract(getattr(result.chain, name), getattr(exact, name))
        np.testing.assert_allclose(np.arctan2(np.sin(diff), np.cos(diff)), 0, atol=1e-9, err_msg=name)


@pytest.mark.parametrize("arm", ["vp6242", "ur3", "ur5"])
def test_zero_noise_gives_the_published_table_where_it_is_unique(robots, arm):
    robot = robots[arm]
    published = VP6242_DH if arm == "vp6242" else robot.dh
    chain = identify_recording(measure_kinematically(robot, samples=9)).chain
    np.testing.assert_allclose(np.abs(chain.a), np.abs(published.a), atol=1e-9)
    np.testing.assert_allclose(chain.d[1:], published.d[1:], atol=1e-9)   # d1: where the base frame sits
    np.testing.assert_allclose(np.abs(chain.alpha), np.abs(published.alpha), atol=1e-9)


def test_a_prismatic_joint_and_a_home_away_from_zero():
    model, tcp = model_from_dh(SCARA, [1.0] * 4)
    robot = Robot(name="scara", model=model, tcp_frame=tcp, drive=_default_drive(4, [10] * 4),
                  lower=np.array([-2.0, -2.0, -0.1, -3.0]), upper=np.array([2.0, 2.0, 0.2, 3.0]))
    home = np.array([0.4, -0.7, 0.05, 1.0])
    result = identify_recording(measure_kinematically(robot, home=home, samples=9), [0, 0, 1, 0])
    for q in _random_q(robot, 10):
        np.testing.assert_allclose(result.base @ tcp_transform(result.chain, q), _pinocchio_pose(robot, q), atol=1e-9)


def _pinocchio_pose(robot, q):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.tcp_frame].homogeneous


# ------------------------------------------------------------------ noise
@pytest.mark.parametrize("noise", [1e-4, 5e-4], ids=["0.1mm", "0.5mm"])
@pytest.mark.parametrize("arm", ARMS)
def test_noisy_levers_along_the_task_stay_within_tolerance(robots, arm, noise):
    robot = robots[arm]
    result = evaluate(robot, noise, seed=0, samples=21)
    assert result.lever_weight < WEIGHT_LEVER_TOL * noise, result
    assert result.lever_tool < TOOL_LEVER_TOL * noise, result
    assert result.lever_weight > 0.1 * noise          # the noise did reach the table


def test_task_levers_of_the_oracle_are_the_true_tables():
    # the benchmark's truth (pinocchio) is the arm's published table: the VP-6242's levers along its cell
    robot = load_robot("vp6242")
    q = task_positions(robot)[::50]
    weight, _ = true_levers(robot, q)
    np.testing.assert_allclose(weight, lever_lengths(VP6242_DH, q, (0, 0, -1.0)), atol=1e-12)


def test_positions_only_at_a_marker():
    robot = load_robot("ur5")
    marker = (0.05, 0.03, 0.0)
    clean = positions_only(measure_kinematically(robot, span=1.5, samples=11, marker=marker))
    result = identify_recording(clean)
    qs = _random_q(robot, 10)
    ident = np.array([result.base @ tcp_transform(result.chain, q) for q in qs])
    np.testing.assert_allclose(ident[:, :3, 3], tcp_poses(robot, qs, marker).position, atol=1e-9)
    noisy = evaluate(robot, 1e-4, orientation=False, samples=21)
    assert noisy.lever_weight < WEIGHT_LEVER_TOL * 1e-4 and np.isnan(noisy.lever_tool)


# ------------------------------------------------------------------ recordings
def test_rtde_recording_identifies_like_the_kinematics(tmp_path, robots):
    robot = robots["ur3"]
    rec = with_noise(measure_kinematically(robot, samples=9), 1e-4, seed=2)
    from scipy.spatial.transform import Rotation
    rotvec = Rotation.from_matrix(rec.rotation).as_rotvec()
    header = [f"actual_q_{k}" for k in range(6)] + [f"actual_TCP_pose_{k}" for k in range(6)] + ["timestamp"]
    rows = np.column_stack([rec.q, rec.position, rotvec, np.arange(len(rec.q)) * 0.008])
    path = tmp_path / "rtde.csv"
    path.write_text(" ".join(header) + "\n" + "\n".join(" ".join(repr(float(v)) for v in row) for row in rows) + "\n")
    read = read_tcp_recording(path)
    np.testing.assert_allclose(read.rotation, rec.rotation, atol=1e-12)
    a, b = identify_recording(read), identify_recording(rec)
    np.testing.assert_allclose(a.base @ tcp_transform(a.chain, np.full(6, 0.3)),
                               b.base @ tcp_transform(b.chain, np.full(6, 0.3)), atol=1e-9)
    ours = write_tcp_recording(tmp_path / "ours.csv", read)
    again = read_tcp_recording(ours)
    np.testing.assert_allclose(again.rotation, rec.rotation, atol=1e-12)
    np.testing.assert_allclose(again.position, rec.position, atol=0)


def test_recording_errors_name_file_line_and_column(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("q1,q2,tcp_x,tcp_y,tcp_z\n0,0,0.1,0.2,0.3\n0,0.1,0.1,zero,0.3\n")
    with pytest.raises(RecordingError, match=r"bad.csv' line 3, column 4 \(tcp_y\): 'zero' is not a number"):
        read_tcp_recording(path)
    path.write_text("q1,q2,tcp_x,tcp_y\n0,0,0.1,0.2\n0,0.1,0.1,0.2\n")
    with pytest.raises(RecordingError, match="line 1: missing column.*tcp_z"):
        read_tcp_recording(path)
    lonely = TcpRecording(np.array([[0, 0], [0.5, 0.5], [0, 0]]), np.zeros((3, 3)), None, "two.csv")
    with pytest.raises(IdentificationError, match="two.csv: joint 1 never moves alone"):
        split_moves(lonely)
    with pytest.raises(ValueError, match="no orientations"):
        at_marker(lonely, (0, 0, 0.1))


# ------------------------------------------------------------------ the FMU and the command
def test_moves_on_the_robot_fmu(tmp_path, fmu_dir):
    robot = load_robot("vp6242")
    rec = measure_on_fmu(robot, tmp_path, move_time=1.5)
    np.testing.assert_allclose(rec.position, tcp_poses(robot, rec.q).position, atol=1e-12)   # tcp.* outputs
    result = identify_recording(rec)
    # the servo's tracking error moves the other joints by up to 2 mrad during a move (split_moves'
    # tolerance): measured 0.016 mm and 0.06 mrad at random poses
    for q in _random_q(robot, 10):
        ident, true = result.base @ tcp_transform(result.chain, q), _pinocchio_pose(robot, q)
        assert np.linalg.norm(ident[:3, 3] - true[:3, 3]) < 5e-5
        assert np.abs(ident[:3, :3] - true[:3, :3]).max() < 2e-4


def test_cli_writes_a_robot_table_that_a_cell_file_reads(tmp_path, capsys):
    from harness.cli import main
    from harness.commission.cell.robot_table import scenario_robot
    from harness.commission.cell.scenario import parse_scenario
    out = tmp_path / "robot.toml"
    assert main(["identify-dh", "ur5", "--noise", "0.1", "--convention", "modified", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "per-parameter errors against ur5" in printed and str(out) in printed
    dh = tomllib.loads(out.read_text())["robot"]["dh"]
    assert dh["convention"] == "modified" and dh["joint_types"] == ["revolute"] * 6
    cell = out.read_text() + ('[task]\nkind = "load-manipulation"\npick = [0, -1.2, 1.2, -1.5, -1.5, 0]\n'
                              'places = [[0.5, -1.2, 1.2, -1.5, -1.5, 0]]\n')
    robot = scenario_robot(parse_scenario(cell, str(tmp_path / "cell.toml")))
    assert robot.dh.convention == MODIFIED and robot.name == "ur5-identified"
    ur5 = load_robot("ur5")
    np.testing.assert_allclose(robot.lower, ur5.lower)
    # the cell's base frame is the identified DH base frame: the UR5's own up to the noise
    for q in _random_q(ur5, 5):
        np.testing.assert_allclose(tcp_transform(robot.dh, q)[:3, 3], _pinocchio_pose(ur5, q)[:3, 3], atol=2e-3)
        np.testing.assert_allclose(_pinocchio_pose(robot, q)[:3, 3], _pinocchio_pose(ur5, q)[:3, 3], atol=2e-3)
    assert main(["identify-dh", "--out", str(out)]) == 1
    assert "kamdtw identify-dh: error: give a robot" in capsys.readouterr().err


def test_cli_reads_a_recording(tmp_path, capsys):
    from harness.cli import main
    recording = write_tcp_recording(tmp_path / "moves.csv", measure_kinematically(load_robot("vp6242"), samples=9))
    out = tmp_path / "robot.toml"
    assert main(["identify-dh", "--recording", str(recording), "--out", str(out)]) == 0
    dh = tomllib.loads(out.read_text())["robot"]["dh"]
    np.testing.assert_allclose(np.abs(dh["a"]), np.abs(VP6242_DH.a), atol=1e-8)
    bad = tmp_path / "bad.csv"
    bad.write_text("q1,q2,tcp_x,tcp_y,tcp_z\n0,0,0.1,0.2,0.3\n0,0.1,0.1,zero,0.3\n")
    assert main(["identify-dh", "--recording", str(bad), "--out", str(out)]) == 1
    assert "line 3, column 4 (tcp_y)" in capsys.readouterr().err


def test_cli_identifies_the_robot_of_a_cell_file(tmp_path, capsys):
    # a DH-table cell (modified convention, a prismatic joint): identified back into the same arm
    from harness.cli import main
    from harness.commission.cell.robot_table import scenario_robot
    from harness.commission.cell.scenario import load_scenario, parse_scenario
    from test_robot_table import DH_CELL
    cell = tmp_path / "cell.toml"
    cell.write_text(DH_CELL)
    out = tmp_path / "robot.toml"
    assert main(["identify-dh", str(cell), "--convention", "modified", "-q", "--out", str(out)]) == 0
    original = scenario_robot(load_scenario(cell))
    text = out.read_text() + DH_CELL[DH_CELL.index("[task]"):]
    identified = scenario_robot(parse_scenario(text, str(tmp_path / "again.toml")))
    assert identified.dh.joint_type == original.dh.joint_type
    for q in _random_q(original, 10):
        np.testing.assert_allclose(tcp_transform(identified.dh, q), tcp_transform(original.dh, q), atol=1e-9)


# ------------------------------------------------------------------ degenerate input
def _degenerate_recordings(tmp_path):
    """Recordings of a UR5's single-axis moves made degenerate one way each, and the error each gives."""
    rec = measure_kinematically(load_robot("ur5"), samples=21)
    n, move = len(rec.q), slice(1 + 2 * 21, 1 + 3 * 21)         # joint 3's move
    same_pose = np.tile(rec.position[0], (n, 1)), np.tile(rec.rotation[0], (n, 1, 1))
    frozen_position, frozen_rotation = rec.position.copy(), rec.rotation.copy()
    frozen_position[move], frozen_rotation[move] = rec.position[0], rec.rotation[0]
    still = rec.q.copy()
    still[:, 2] = still[0, 2]
    degrees = rec.q.copy()
    degrees[:, 1] = np.degrees(degrees[:, 1])
    cases = {
        "same-pose": (TcpRecording(rec.q, *same_pose, "x"),
                      "joint 1: its moves turn the TCP by 0.0 mrad while the joint turns 1.2 rad"),
        "same-position": (TcpRecording(rec.q, same_pose[0], None, "x"),
                          "joint 1: its moves trace no circle: the TCP moved 0.0 mm while the joint turned 1.2 rad"),
        "joint-3-tcp-frozen": (TcpRecording(rec.q, frozen_position, frozen_rotation, "x"),
                               "joint 3: its moves turn the TCP by 0.0 mrad"),
        "joint-3-never-moves": (TcpRecording(still, rec.position, rec.rotation, "x"), "joint 3 never moves alone"),
        "degrees": (TcpRecording(degrees, rec.position, rec.rotation, "x"),
                    "joint 2: it moved 68.8 rad, more than a turn: is q in degrees?"),
    }
    return {name: (write_tcp_recording(tmp_path / f"{name}.csv", r), message) for name, (r, message) in cases.items()}


def test_degenerate_recordings_name_the_joint_and_what_is_degenerate(tmp_path):
    """A TCP that does not move or turn while a joint does, a joint that never moves, q in degrees:
    an IdentificationError naming the file, the joint and what is degenerate, where numpy once
    said "SVD did not converge" (after LAPACK's own lines and a RuntimeWarning on stderr)."""
    for name, (path, message) in _degenerate_recordings(tmp_path).items():
        positions_only_ = name == "same-position"
        with pytest.raises(IdentificationError) as error:
            rec = read_tcp_recording(path)
            identify_recording(positions_only(rec) if positions_only_ else rec)
        assert str(error.value).startswith(f"{path}: ") and message in str(error.value), name


def test_cli_on_degenerate_recordings_is_one_error_line_and_quiet(tmp_path, capfd):
    """Through the command: exit 1, one `kamdtw identify-dh: error:` line and nothing else on
    stderr with --quiet (capfd: LAPACK's messages are written by C, past Python's sys.stderr)."""
    from harness.cli import main
    for name, (path, message) in _degenerate_recordings(tmp_path).items():
        args = ["-q", "identify-dh", "ur5", "--recording", str(path), "--out", str(tmp_path / "robot.toml")]
        assert main(args + (["--positions-only"] if name == "same-position" else [])) == 1, name
        out, err = capfd.readouterr()
        assert out == "" and err.count("\n") == 1, err
        if name == "degrees":       # with a robot given, its limits refuse the recording as it is read
            assert err.startswith(f"kamdtw identify-dh: error: recording '{path}' line ") and "look like degrees" in err
        else:
            assert err.startswith(f"kamdtw identify-dh: error: {path}: ") and message in err, name
    assert not (tmp_path / "robot.toml").exists()


def test_a_rotation_vector_of_a_thousand_radians_is_refused(tmp_path):
    header = [f"actual_q_{k}" for k in range(6)] + [f"actual_TCP_pose_{k}" for k in range(6)]
    path = tmp_path / "rtde.csv"
    path.write_text(" ".join(header) + "\n" + " ".join(["0"] * 9 + ["1e300", "0", "0"]) + "\n" + " ".join(["0"] * 12) + "\n")
    with pytest.raises(RecordingError, match=r"rtde.csv' line 2: actual_TCP_pose_3..5 \(1e\+300, 0, 0\) is no rotation"):
        read_tcp_recording(path)


DEGENERATE_URDF = """<?xml version="1.0"?>
<robot name="two">
  <link name="base"/>
  <link name="l1"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>
  </inertial></link>
  <link name="l2"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>
  </inertial></link>
  <link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="{origin}"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="3"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3"/><axis xyz="{axis}"/>
    <limit lower="-3" upper="3" effort="50" velocity="3"/></joint>
  <joint name="jt" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0.4 0 0"/></joint>
</robot>
"""


@pytest.mark.parametrize("origin, axis, message", [
    ("0 0 0", "0 0 0", "joint 2's axis: its direction (0, 0, 0) has no length (a zero axis)"),
    ("0 0 0", "0 1e-300 0", "joint 2's axis: its direction (0, 1e-300, 0) has no length (a zero axis)"),
    ("0 1e300 0", "0 1 0", "joint 1's axis passes through (0, 1e+300, 0): more than 1000 m from the base frame's origin"),
])
def test_degenerate_urdfs_are_refused_naming_the_file_and_joint(tmp_path, capsys, origin, axis, message):
    """A zero axis, a joint 1e300 m away: an error naming the URDF and the joint, where numpy once
    said "Singular matrix" or a message named neither."""
    from harness.cli import main
    urdf = tmp_path / "two.urdf"
    urdf.write_text(DEGENERATE_URDF.format(origin=origin, axis=axis))
    assert main(["-q", "identify-dh", str(urdf), "--out", str(tmp_path / "robot.toml")]) == 1
    out, err = capsys.readouterr()
    assert out == "" and err == f"kamdtw identify-dh: error: URDF '{urdf}': {message}\n"


@pytest.mark.parametrize("option, message", [
    (["--noise", "-1"], "argument --noise: -1 is out of range [0, 100] mm"),
    (["--noise", "nan"], "argument --noise: nan is not a finite number"),
    (["--span", "0"], "argument --span: 0 is out of range [0.05, 3.14159] rad"),
    (["--span", "inf"], "argument --span: inf is not a finite number"),
    (["--marker", "0", "nan", "0"], "argument --marker: nan is not a finite number"),
    (["--seed", "-3"], "argument --seed: -3 is out of range"),
])
def test_degenerate_options_are_usage_errors(tmp_path, capsys, option, message):
    from harness.cli import main
    with pytest.raises(SystemExit) as exit_:
        main(["identify-dh", "ur5", *option, "--out", str(tmp_path / "robot.toml")])
    assert exit_.value.code == 2 and f"kamdtw identify-dh: error: {message}" in capsys.readouterr().err
