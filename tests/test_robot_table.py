"""The [robot] table of a cell file: a built-in name, a URDF with its TCP frame, or an explicit DH
table; errors name the file, line and field; a DH-table cell and a URDF cell teach, calibrate and
monitor end to end (the CLI and the workflow)."""
import json
import math
import textwrap
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from harness import cli
from harness.commission.cell.cell_fmus import detector_settings
from harness.commission.cell.robot_table import scenario_robot
from harness.commission.cell.scenario import ScenarioError, parse_scenario
from harness.commission.steps.pipeline import calibrate, monitor, teach
from harness.detect.levers import lever_lengths
from harness.model.dh import MODIFIED, PRISMATIC, tcp_transform
from harness.model.robots import load_robot

TASK = """
[task]
kind = "load-manipulation"
pick = {pick}
places = {places}
move_time = 0.5
dwell = 0.1
[detector]
window = 20
[calibrate]
runs = 2
"""

# a 4-joint arm in the modified convention with a prismatic joint, its masses and limits
DH_LINE = ('dh = { convention = "modified", a = [0.0, 0.0, 0.3, 0.25], alpha = [0.0, 1.5708, 0.0, -1.5708], '
           'd = [0.3, 0.0, 0.05, 0.0], offset = [0.0, 0.5, 0.0, 0.0], '
           'joint_types = ["revolute", "revolute", "prismatic", "revolute"], tool = [0.0, 0.0, 0.08, 0.0, 0.0, 0.0] }')
DH_CELL = textwrap.dedent("""\
    name = "dh cell"
    [cell]
    noise = 0.05
    [robot]
    {dh}
    masses = [3.0, 2.0, 1.5, 0.5]
    limits = [[-3.0, 3.0], [-2.0, 2.0], [-0.1, 0.2], [-3.0, 3.0]]
    """).replace("{dh}", DH_LINE) + TASK.format(pick="[0.0, 0.4, 0.05, 0.3]",
                                                places="[[0.8, 0.2, 0.1, -0.2], [-0.6, 0.6, 0.0, 0.5]]")


def _urdf(path):
    """A 3-joint arm, its base turned a quarter turn against its first axis' frame, a tilted tool."""
    link = '<link name="{}"><inertial><mass value="{}"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" ' \
           'izz="0.01"/></inertial></link>'
    joint = '<joint name="{}" type="revolute"><parent link="{}"/><child link="{}"/><origin xyz="{}" rpy="{}"/>' \
            '<axis xyz="{}"/><limit lower="-2.5" upper="2.5" effort="80" velocity="2"/></joint>'
    path.write_text('<?xml version="1.0"?><robot name="three">' + '<link name="world"/>' +
                    link.format("l1", 3.0) + link.format("l2", 2.0) + link.format("l3", 1.0) + '<link name="flange"/>' +
                    joint.format("j1", "world", "l1", "0 0 0.2", "0 0 1.5708", "0 0 1") +
                    joint.format("j2", "l1", "l2", "0.05 0 0.15", "0 0 0", "0 1 0") +
                    joint.format("j3", "l2", "l3", "0 0 0.35", "0 0 0", "0 1 0") +
                    '<joint name="tip" type="fixed"><parent link="l3"/><child link="flange"/>'
                    '<origin xyz="0.3 0 0" rpy="0 1.2 0"/></joint></robot>')
    return path


def urdf_cell(tmp_path, extra=""):
    folder = tmp_path / "robots"
    folder.mkdir(exist_ok=True)
    _urdf(folder / "three.urdf")
    text = textwrap.dedent(f"""\
        name = "urdf cell"
        [robot]
        urdf = "robots/three.urdf"
        tcp_frame = "flange"
        {extra}""") + TASK.format(pick="[0.0, 0.5, 0.6]", places="[[0.9, 0.3, 0.8], [-0.7, 0.7, 0.4]]")
    path = tmp_path / "cell.toml"
    path.write_text(text)
    return path


# ---------------------------------------------------------------- the three forms
def test_a_built_in_name():
    text = '[robot]\nname = "ur10e"\n' + TASK.format(pick="[0, -1.2, 1.2, 0, 1.2, 0]", places="[[0.5, -1.2, 1.2, 0, 1.2, 0]]")
    s = parse_scenario(text, "cell.toml")
    assert s.robot == "ur10e"
    robot = scenario_robot(s)
    assert robot.name == "ur10e" and robot.dh.d[0] == pytest.approx(0.1807)


def test_the_cell_table_form_still_works():
    text = '[cell]\nrobot = "ur5"\n' + TASK.format(pick="[0, -1.2, 1.2, 0, 1.2, 0]", places="[[0.5, -1.2, 1.2, 0, 1.2, 0]]")
    s = parse_scenario(text, "cell.toml")
    assert s.robot == "ur5" and scenario_robot(s).dh == load_robot("ur5").dh
    # a scenario whose robot is replaced in code gets the robot it names
    assert scenario_robot(replace(s, robot="vp6242")).name == "vp6242"


def test_a_dh_table():
    s = parse_scenario(DH_CELL, "dh.toml")
    robot = scenario_robot(s)
    chain = robot.dh
    assert chain.convention == MODIFIED and chain.joint_type == (0, 0, PRISMATIC, 0)
    assert chain.a == (0.0, 0.0, 0.3, 0.25) and chain.offset[1] == 0.5 and chain.tool[2] == 0.08
    assert [robot.model.inertias[k].mass for k in range(1, 5)] == [3.0, 2.0, 1.5, 0.5]
    np.testing.assert_array_equal(robot.lower, [-3.0, -2.0, -0.1, -3.0])
    # the model built from the table is the table's arm
    data = robot.model.createData()
    for q in np.random.default_rng(0).uniform(robot.lower, robot.upper, (4, 4)):
        pin.framesForwardKinematics(robot.model, data, q)
        np.testing.assert_allclose(data.oMf[robot.tcp_frame].homogeneous, tcp_transform(chain, q), atol=1e-12)


def test_a_urdf_relative_to_the_cell_file(tmp_path):
    path = urdf_cell(tmp_path, 'convention = "modified"')
    s = parse_scenario(path.read_text(), str(path))
    robot = scenario_robot(s)
    assert robot.n_joints == 3 and robot.dh.convention == MODIFIED
    assert robot.model.frames[robot.tcp_frame].name == "flange"
    # the detector's force, in the DH base frame: the URDF's x is turned a quarter turn in it
    settings = detector_settings(replace(s, detector={**s.detector, "force": [1.0, 0.0, 0.0]}), robot)
    f = np.array(settings.force)
    q = np.array([0.3, 0.4, 0.5])
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    J = pin.computeFrameJacobian(robot.model, data, q, robot.tcp_frame, pin.LOCAL_WORLD_ALIGNED)
    chain = replace(robot.dh, tool=settings.tool)
    # the tool point is the payload's centre of mass (0.05 m along the TCP's z): the Jacobian there
    com_offset = data.oMf[robot.tcp_frame].rotation @ np.array([0, 0, 0.05])
    Jv = J[:3] - np.cross(com_offset, J[3:].T).T
    np.testing.assert_allclose(lever_lengths(chain, q, f, 0), np.abs(Jv.T @ [1.0, 0.0, 0.0]), atol=1e-9)


def test_panda_and_a_urdf_path_in_the_cell_table_have_detector_parameters(tmp_path):
    """The Panda and [cell].robot = "x.urdf" had no DH table: both get one, and the detector its start values."""
    text = '[cell]\nrobot = "panda"\n' + TASK.format(pick="[0, 0, 0, -1.5, 0, 1.5, 0]", places="[[0.3, 0, 0, -1.5, 0, 1.5, 0]]")
    s = parse_scenario(text, "panda.toml")
    settings = detector_settings(s, scenario_robot(s))
    assert settings.n_joints == 7 and settings.dh_convention == "modified" and settings.chain().convention == MODIFIED
    path = urdf_cell(tmp_path)
    text = path.read_text().replace('[robot]\nurdf = "robots/three.urdf"\ntcp_frame = "flange"',
                                    '[cell]\nrobot = "robots/three.urdf"')
    path.write_text(text)
    s = parse_scenario(text, str(path))                 # found beside the cell file
    assert detector_settings(s, scenario_robot(s)).n_joints == 3


# ---------------------------------------------------------------- errors name line and field
@pytest.mark.parametrize("change,message", [
    (("masses = [3.0, 2.0, 1.5, 0.5]", "masses = [3.0, 2.0]"), "dh.toml line 6: [robot].masses: must be a list of 4"),
    (("masses = [3.0, 2.0, 1.5, 0.5]", "masses = [3.0, -2.0, 1.5, 0.5]"), "line 6: [robot].masses: "),
    (("[-0.1, 0.2]", "[0.2, -0.1]"), "line 7: [robot].limits: joint 3: the lower limit"),
    (('"prismatic"', '"helical"'), "line 5: [robot].dh.joint_types: must be a list of 4"),
    (("d = [0.3, 0.0, 0.05, 0.0]", "d = [0.3, 0.0, 0.05]"), "line 5: [robot].dh.d: must be a list of 4 numbers"),
    (('convention = "modified"', 'convention = "craig"'), "line 5: [robot].dh.convention: 'craig' is not one of"),
    (("tool = [0.0, 0.0, 0.08, 0.0, 0.0, 0.0]", "tool = [0.0, 0.08]"), "line 5: [robot].dh.tool: must be a list of 6"),
    (("offset = [", "twist = [0.0, 0.0, 0.0, 0.0], offset = ["), "line 5: [robot].dh.twist: unknown field"),
    (("masses =", "color = 1\nmasses ="), "line 6: [robot].color: unknown field"),
    (("[robot]\n", "[robot]\nname = \"ur5\"\n"), "line 6: [robot].dh: give exactly one of name"),
    (("[cell]\n", "[cell]\nrobot = \"ur5\"\n"), "line 3: [cell].robot: the file has a [robot] table too"),
    (("task]", "task]\nplaces_tcp = 1"), "[task].places_tcp: must be a list"),
])
def test_dh_table_errors_name_line_and_field(change, message):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(DH_CELL.replace(*change), "dh.toml")
    assert message in str(info.value)


def test_a_robot_dh_table_header_works_too():
    """[robot.dh] as a table of its own (TOML's inline tables are one line), its arrays over lines."""
    body = textwrap.dedent("""\
        [robot.dh]
        a = [0.0, 0.0,
             0.3, 0.25]
        alpha = [0.0, 1.5708, 0.0, -1.5708]
        d = [0.3, 0.0, 0.05]
        """)
    text = "[robot]\nmasses = [1.0, 1.0, 1.0, 1.0]\n" + body + TASK.format(pick="[0, 0.4, 0.05, 0.3]",
                                                                           places="[[0, 0, 0, 0]]")
    with pytest.raises(ScenarioError, match=r"dh.toml line 7: \[robot\.dh\]\.d: must be a list of 4"):
        parse_scenario(text, "dh.toml")
    fixed = text.replace("d = [0.3, 0.0, 0.05]", "d = [0.3, 0.0, 0.05, 0.0]")
    assert scenario_robot(parse_scenario(fixed, "dh.toml")).dh.a == (0.0, 0.0, 0.3, 0.25)


@pytest.mark.parametrize("extra,message", [
    ('tcp_frame_x = "a"', "[robot].tcp_frame_x: unknown field"),
    ('convention = "x"', "[robot].convention: 'x' is not one of"),
])
def test_urdf_errors_name_line_and_field(tmp_path, extra, message):
    path = urdf_cell(tmp_path, extra)
    with pytest.raises(ScenarioError) as info:
        parse_scenario(path.read_text(), str(path))
    assert f"{path} line 5: {message}" in str(info.value)


def test_a_missing_urdf_or_frame_is_named(tmp_path):
    path = urdf_cell(tmp_path)
    text = path.read_text()
    with pytest.raises(ScenarioError, match=r"line 3: \[robot\]\.urdf: '.*nothere.urdf' does not exist"):
        parse_scenario(text.replace("three.urdf", "nothere.urdf"), str(path))
    with pytest.raises(ScenarioError, match=r"line 4: \[robot\]\.tcp_frame: .*no frame named 'gripper'"):
        parse_scenario(text.replace('"flange"', '"gripper"'), str(path))
    (tmp_path / "robots" / "three.urdf").write_text("<robot name='x'><link name='a'>")
    with pytest.raises(ScenarioError, match=r"line 4: \[robot\]\.tcp_frame: URDF '.*three.urdf' is not well-formed XML"):
        parse_scenario(text, str(path))


# ---------------------------------------------------------------- end to end
def test_a_dh_table_cell_teaches_calibrates_and_monitors_through_the_cli(tmp_path, capsys):
    path = tmp_path / "dh.toml"
    path.write_text(DH_CELL + textwrap.dedent("""
        [[anomaly]]
        kind = "collision"
        time = 1.0
        duration = 0.2
        force = [0.0, 80.0, 0.0]
        link = 2
        point = [0.1, 0.0, 0.0]
        """))
    out = tmp_path / "cell"
    assert cli.main(["--quiet", "teach", str(path), "--out", str(out)]) == 0
    assert cli.main(["--quiet", "calibrate", str(path), "--reference", str(out / "reference.csv"), "--out", str(out)]) == 0
    thresholds = json.loads((out / "thresholds.json").read_text())
    assert len(thresholds["thresholds"]) == 4
    run = tmp_path / "run"
    assert cli.main(["--quiet", "monitor", str(path), "--reference", str(out / "reference.csv"),
                     "--thresholds", str(out / "thresholds.json"), "--out", str(run)]) == 0
    summary = (run / "summary.txt").read_text()
    assert "collision on link 2 at 1.000 s: detected after" in summary and (run / "recording.csv").is_file()


def test_a_urdf_cell_teaches_and_monitors(tmp_path):
    path = urdf_cell(tmp_path)
    scenario = parse_scenario(path.read_text(), str(path))
    reference = teach(scenario, tmp_path / "cell")
    result = calibrate(scenario, reference, tmp_path / "cell")
    assert all(math.isfinite(t) for t in result.thresholds)
    run = monitor(scenario, reference, result, tmp_path / "run")
    assert run.recording.joints("joint[k].q").shape[1] == 3 and np.all(np.isfinite(run.recording.joints("joint[k].cost")))
    assert run.report.summary_data.false_alarm_samples == 0      # the nominal cycle, no anomaly: no alarm
