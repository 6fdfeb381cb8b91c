"""The cell as it varies: the detector's tool point on the payload, timing that varies per move,
the scenario fields for both, and which joints calibration keeps on."""
import textwrap
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from harness import load_robot, load_scenario, parse_scenario
from harness.commission.cell.cell_fmus import detector_settings
from harness.commission.cell.robot_table import scenario_robot
from harness.fmi.detector_settings import DetectorSettings
from harness.tasks.load_manipulation import payload_point_in_dh
from harness.commission.steps.reference_check import review_reference
from harness.commission.cell.scenario_program import build_program, moves_of, program_duration, varied_timing
from harness.commission.cell.scenario import ScenarioError
from harness.commission.steps.calibration import false_alarm_bound
from harness.detect.reference import write_reference
from harness.model.dh import DhChain, tcp_transform


@pytest.mark.parametrize("name", ["vp6242", "ur5", "ur10"])
def test_the_detector_tool_point_is_the_payload_centre_of_mass(name):
    # the detector's DH TCP and pinocchio's payload centre of mass are the same point in every pose
    robot = load_robot(name)
    scenario = replace(load_scenario("load-manipulation"), robot=name, payload_com=(0.01, -0.02, 0.07))
    settings = detector_settings(scenario, robot)
    chain = DhChain(robot.dh.a, robot.dh.alpha, robot.dh.d, robot.dh.offset, robot.dh.joint_type, robot.dh.convention,
                    tool=settings.tool)
    data = robot.model.createData()
    base, _ = robot.dh_alignment()      # the DH base frame in the URDF's (UR: half a turn about z)
    for q in np.random.default_rng(1).uniform(-2, 2, (5, robot.n_joints)):
        pin.framesForwardKinematics(robot.model, data, q)
        tcp = data.oMf[robot.tcp_frame]
        com = tcp.translation + tcp.rotation @ np.array([0.01, -0.02, 0.07])
        np.testing.assert_allclose(tcp_transform(chain, q)[:3, 3], base[:3, :3] @ com + base[:3, 3], atol=1e-9)
    assert base[2, 2] == pytest.approx(1.0)        # the same up: a base-frame load is the same force in both


def test_a_tool_given_in_the_file_wins_and_tool_frame_tasks_keep_the_tcp():
    robot = load_robot("vp6242")
    cell = load_scenario("load-manipulation")
    given = replace(cell, detector={**cell.detector, "tool": [0.0, 0.0, 0.12]})
    assert detector_settings(given, robot).tool_z == 0.12
    snap = load_scenario("snap-fit")
    assert detector_settings(snap, robot).tool_z == robot.dh_parameters()["tool.z"]
    assert payload_point_in_dh(robot, (0, 0, 0)) == pytest.approx(np.zeros(3), abs=1e-12)   # VP-6242: TCP = DH frame


def test_timing_varies_per_move_within_its_bounds():
    scenario = replace(load_scenario("load-manipulation"), timing_variation=0.1, pause=0.5)
    moves, dwells = varied_timing(scenario, np.random.default_rng(3))
    assert len(moves) == len(dwells) == moves_of(scenario) == 2 * len(scenario.targets) + 1
    assert np.all(np.abs(moves / scenario.move_time - 1) <= 0.1) and np.ptp(moves) > 0
    assert np.all(dwells[1::2] <= 1.1 * scenario.dwell) and np.all(dwells[0::2] <= 1.1 * scenario.dwell + 0.5)
    program, _ = build_program(scenario, timing=(moves, dwells))
    assert program.t[-1] == pytest.approx(moves.sum() + dwells.sum(), abs=scenario.step)
    # the payload rides from the end of each pick's dwell to the end of the place's
    grip, release, _ = program.phases[1]
    leave = np.cumsum(moves + dwells)
    assert (grip, release) == pytest.approx((leave[2], leave[3]))
    # even timing is today's program, sample for sample
    even, _ = build_program(scenario)
    assert even.t[-1] == pytest.approx(program_duration(scenario), abs=scenario.step)


def test_speed_override_scales_the_moves():
    base = load_scenario("snap-fit")
    fast = replace(base, speed=2.0)
    assert program_duration(base) - program_duration(fast) == pytest.approx(
        moves_of(base) * base.move_time / 2)


CELL = textwrap.dedent("""
    [task]
    kind = "load-manipulation"
    pick = [0.0, 0.9, 0.6, 0.0, 0.9, 0.0]
    places = [[0.9, 0.7, 0.9, 0.0, 0.8, 0.0]]
""")


@pytest.mark.parametrize("extra,message", [
    ("insertion_depth = 0.01", "insertion_depth: is no longer a field"),
    ("payload_com = [0.0, 0.0]", "payload_com: must be a list of 3 numbers"),
    ("payload_inertia = [1.0, 2.0, 0.0, 1.0, 0.0, 1.0]", "is not a positive semi-definite inertia"),
    ("speed = 5.0", "speed: 5.0 is out of range"),
])
def test_bad_task_fields_name_line_and_field(extra, message):
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(CELL + extra + "\n", "c.toml")


def test_new_fields_are_read():
    s = parse_scenario(CELL + "payload_com = [0.0, 0.01, 0.1]\nspeed = 0.5\n[detector]\nlever_mode = \"clamp\"\n"
                       "tool = [0.0, 0.0, 0.2]\n[calibrate]\ntiming_variation = 0.2\npause = 1.0\n", "c.toml")
    assert s.payload_com == (0.0, 0.01, 0.1) and s.speed == 0.5 and s.timing_variation == 0.2 and s.pause == 1.0
    assert detector_settings(s, scenario_robot(s)).lever_mode == "clamp"
    residual = parse_scenario(CELL.replace("[task]", "[detector]\nlever_mode = \"residual\"\n[task]"), "c.toml")
    assert detector_settings(residual, scenario_robot(residual)).lever_mode == "residual"
    default = parse_scenario(CELL, "c.toml")
    assert detector_settings(default, scenario_robot(default)).lever_mode == "residual"      # the residuals by default
    with pytest.raises(ScenarioError, match=r"lever_mode: 'loose' is not one of"):
        parse_scenario(CELL + "[detector]\nlever_mode = \"loose\"\n", "c.toml")


@pytest.mark.parametrize("method,lever_mode,all_on", [(0, 0, False), (0, 1, False), (0, 2, True), (1, 0, True)])
def test_only_lever_scaled_matching_switches_joints_off(tmp_path, method, lever_mode, all_on):
    # a vertical load: the VP-6242's base joint has no lever for it, which matters only when the
    # deviation is divided by the lever; mDTW and the residual see torques in N m on every joint
    robot = load_robot("vp6242")
    q = np.tile([0.0, 0.9, 0.6, 0.0, 0.9, 0.0], (50, 1))
    ref = write_reference(tmp_path / "r.csv", q, np.zeros_like(q))
    params = {"method": method, "lever.mode": lever_mode, "force.x": 0.0, "force.y": 0.0, "force.z": -1.0,
              "force.frame": 0}
    settings = DetectorSettings.for_chain(robot.dh).with_params(params)
    usable = np.array(review_reference(settings, q, np.zeros_like(q), str(ref)).monitored)   # calibrate's
    assert usable.all() == all_on and usable[1]


def test_false_alarm_bound():
    assert false_alarm_bound(0, 100) == pytest.approx(1 - 0.05 ** (1 / 100))     # none in N: 1 - 0.05^(1/N)
    assert false_alarm_bound(0, 10) > false_alarm_bound(0, 100) > 0
    assert false_alarm_bound(3, 10) > 0.3 and false_alarm_bound(10, 10) == 1.0
