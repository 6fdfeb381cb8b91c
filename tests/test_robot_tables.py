"""The built-in robots are robot tables (the [robot] format of a cell file), built by the one function
that builds every table's robot: each carries the makers' published figures and the documented
estimates, checked against pinocchio (a URDF parsed afresh, the rods' inertias, the published
centres of mass); robot_names() lists the tables; a table's errors name its file, line and field;
the CLI's help lists robot_names()."""
import math
import textwrap

import numpy as np
import pinocchio as pin
import pytest

from harness import cli
from harness.commission.cell.robot_table import scenario_robot
from harness.commission.cell.scenario import ScenarioError, parse_scenario
from harness.model.dh import MODIFIED, DhChain, joint_axes
from harness.model.robot_table import BUILT_IN, RobotTableError, builtin_spec, robot_names
from harness.model.robots import dh_from_model, example_robot_data_dir, load_robot
from test_urdf_dh import UR_E_SERIES

PI = math.pi
GEAR, TORQUE_CONSTANT = 100.0, 0.1       # the drive-train estimate: rated current = rated torque / (gear kt)
# the published figures: Denso's DH table of the VP-6242 (its masses estimates), its limits in degrees
VP6242 = {"a": (0, 0.210, -0.075, 0, 0, 0), "alpha": (PI / 2, 0, -PI / 2, PI / 2, -PI / 2, 0),
          "d": (0.280, 0, 0, 0.210, 0, 0.070), "offset": (0, PI / 2, -PI, 0, 0, 0),
          "masses": (2.5, 3.0, 1.6, 1.2, 0.5, 0.2), "limits": [(-160, 160), (-120, 120), (-70, 71), (-160, 160),
                                                               (-120, 120), (-360, 360)],
          "rated": (20, 30, 15, 5, 5, 3)}
UR_ALPHA = (PI / 2, 0, 0, PI / 2, -PI / 2, 0)
UR_DH = {"ur3": ((0, -0.24365, -0.21325, 0, 0, 0), (0.1519, 0, 0, 0.11235, 0.08535, 0.0819)),
         "ur5": ((0, -0.425, -0.39225, 0, 0, 0), (0.089159, 0, 0, 0.10915, 0.09465, 0.0823)),
         "ur10": ((0, -0.612, -0.5723, 0, 0, 0), (0.1273, 0, 0, 0.163941, 0.1157, 0.0922))}
URDFS = {"ur3": ("ur_description/urdf/ur3_robot.urdf", "tool0"), "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0"),
         "ur10": ("ur_description/urdf/ur10_robot.urdf", "tool0"),
         "panda": ("panda_description/urdf/panda.urdf", "panda_hand_tcp")}


def test_robot_names_are_the_tables():
    assert robot_names() == ["panda", "ur3", "ur3e", "ur5", "ur5e", "ur10", "ur10e", "ur16e", "vp6242"]
    assert sorted(robot_names()) == sorted(p.stem for p in BUILT_IN.glob("*.toml"))


def _rod_inertia_eigenvalues(mass, length, radius):
    return sorted([mass * (3 * radius ** 2 + length ** 2) / 12] * 2 + [mass * radius ** 2 / 2])


def _assert_dh_built(robot, chain, masses, coms, radius, limits, rated):
    """A robot built from a DH table: the table, the limits, each link a rod of its mass between its
    joint axes, its centre of mass the published one (or the rod's middle), the drives' rated torques."""
    assert robot.dh == chain and robot.dh.name == robot.name
    np.testing.assert_array_equal(np.c_[robot.lower, robot.upper], limits)
    np.testing.assert_array_equal(robot.drive.rated_current, np.asarray(rated, float) / (GEAR * TORQUE_CONSTANT))
    data = robot.model.createData()
    q = np.random.default_rng(0).uniform(-1.5, 1.5, 6)
    pin.forwardKinematics(robot.model, data, q)
    _, points, _ = joint_axes(chain, q)
    for k in range(6):
        inertia = robot.model.inertias[k + 1]
        assert inertia.mass == masses[k]
        length = max(math.hypot(chain.a[k], chain.d[k]), radius)
        np.testing.assert_allclose(sorted(np.linalg.eigvalsh(inertia.inertia)),
                                   _rod_inertia_eigenvalues(masses[k], length, radius), rtol=1e-12)
        frame = joint_axes(DhChain(chain.a[:k + 1], chain.alpha[:k + 1], chain.d[:k + 1], chain.offset[:k + 1]),
                           q[:k + 1])[2]      # DH frame k + 1, at the link's far end
        com = data.oMi[k + 1].act(inertia.lever)
        far = frame[:3, 3]
        # without published ones, halfway along the rod from the joint's frame to the next one's
        expected = (points[k] + far) / 2 if coms is None else frame[:3, :3] @ coms[k] + far
        np.testing.assert_allclose(com, expected, atol=1e-12)
    # the model is the table's arm
    pin.framesForwardKinematics(robot.model, data, q)
    np.testing.assert_allclose(data.oMf[robot.tcp_frame].homogeneous, joint_axes(chain, q)[2], atol=1e-12)


def test_the_vp6242_carries_denso_s_table_and_its_documented_estimates():
    robot = load_robot("vp6242")
    chain = DhChain(VP6242["a"], VP6242["alpha"], VP6242["d"], VP6242["offset"])
    _assert_dh_built(robot, chain, VP6242["masses"], None, 0.04, np.radians(VP6242["limits"]), VP6242["rated"])
    assert robot.estimates == "link masses and inertias, drive train"


@pytest.mark.parametrize("name", list(UR_E_SERIES))
def test_an_e_series_arm_carries_urs_published_figures(name):
    spec = UR_E_SERIES[name]
    chain = DhChain(spec["a"], UR_ALPHA, spec["d"], (0,) * 6)
    limits = np.radians([(-360, 360), (-360, 360), (-180, 180), (-360, 360), (-360, 360), (-360, 360)])
    _assert_dh_built(load_robot(name), chain, spec["masses"], spec["coms"], 0.045, limits,
                     np.asarray(spec["torques"]) / 2)


@pytest.mark.parametrize("name", list(URDFS))
def test_a_urdf_arm_is_its_urdf_as_pinocchio_reads_it(name):
    robot = load_robot(name)
    rel, tcp = URDFS[name]
    full = pin.buildModelFromUrdf(str(example_robot_data_dir() / rel))
    tip, chain = full.frames[full.getFrameId(tcp)].parentJoint, set()
    while tip > 0:
        chain.add(tip)
        tip = full.parents[tip]
    locked = [j for j in range(1, full.njoints) if j not in chain]
    model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
    assert robot.model.nq == model.nq == len(chain) and robot.model.frames[robot.tcp_frame].name == tcp
    np.testing.assert_array_equal(robot.lower, model.lowerPositionLimit)
    np.testing.assert_array_equal(robot.upper, model.upperPositionLimit)
    effort = np.where(np.isfinite(model.effortLimit) & (model.effortLimit > 0), model.effortLimit, 50.0)
    np.testing.assert_array_equal(robot.drive.rated_current, effort / 2 / (GEAR * TORQUE_CONSTANT))
    for k in range(1, model.njoints):
        ours, theirs = robot.model.inertias[k], model.inertias[k]
        assert ours.mass == theirs.mass
        np.testing.assert_array_equal(ours.lever, theirs.lever)
        np.testing.assert_array_equal(ours.inertia, theirs.inertia)
        np.testing.assert_array_equal(robot.model.jointPlacements[k].homogeneous, model.jointPlacements[k].homogeneous)
    rng = np.random.default_rng(1)
    a, b = robot.model.createData(), model.createData()
    for q, qd, qdd in zip(*(rng.uniform(-1, 1, (3, model.nq)) for _ in range(3))):
        np.testing.assert_array_equal(pin.rnea(robot.model, a, q, qd, qdd), pin.rnea(model, b, q, qd, qdd))
    if name in UR_DH:        # UR's published table, its base frame fitted to the URDF's
        a_row, d_row = UR_DH[name]
        assert robot.dh == DhChain(a_row, UR_ALPHA, d_row, (0,) * 6) and robot.dh_base is None
    else:                    # derived from the URDF's joint axes, in the modified convention
        derived, base = dh_from_model(model, model.getFrameId(tcp), MODIFIED)
        assert robot.dh == derived and robot.dh.convention == MODIFIED
        np.testing.assert_array_equal(robot.dh_base, base)


@pytest.mark.parametrize("name", robot_names())
def test_a_built_in_table_is_a_cell_files_robot_table(name):
    """Each built-in's file, read as a cell file, describes the same arm as the built-in name."""
    path = BUILT_IN / f"{name}.toml"
    described, named = scenario_robot(parse_scenario(path.read_text(), str(path))), load_robot(name)
    assert named.name == builtin_spec(name).robot_name == name
    assert described.fmu_parameters() == named.fmu_parameters() and described.dh == named.dh
    assert described.dh_parameters() == named.dh_parameters()
    np.testing.assert_array_equal(np.c_[described.lower, described.upper], np.c_[named.lower, named.upper])


# ---------------------------------------------------------------- the format's extensions, in a cell file
TASK = """
[task]
kind = "load-manipulation"
pick = [0.0, -1.2, 1.2, 0.0, 1.2, 0.0]
places = [[0.5, -1.2, 1.2, 0.0, 1.2, 0.0]]
"""


def test_a_cell_file_can_give_what_the_built_ins_give():
    """A DH table with centres of mass, rod radius, rated torques and estimates is the UR5e; a
    package:// URDF with its maker's table is the UR5."""
    e = UR_E_SERIES["ur5e"]
    rows = lambda values: "[" + ", ".join(repr(float(v)) for v in values) + "]"      # noqa: E731
    text = textwrap.dedent(f"""\
        [robot]
        masses = {rows(e["masses"])}
        coms = [{", ".join(rows(c) for c in e["coms"])}]
        link_radius = 0.045
        limits = [[-6.283185307179586, 6.283185307179586], [-6.283185307179586, 6.283185307179586],
                  [-3.141592653589793, 3.141592653589793], [-6.283185307179586, 6.283185307179586],
                  [-6.283185307179586, 6.283185307179586], [-6.283185307179586, 6.283185307179586]]
        rated_torques = {rows(np.asarray(e["torques"]) / 2)}
        estimates = "link inertias (solid rods), drive train"
        [robot.dh]
        a = {rows(e["a"])}
        alpha = {rows(UR_ALPHA)}
        d = {rows(e["d"])}
        """) + TASK
    robot = scenario_robot(parse_scenario(text, "cell.toml"))
    assert robot.fmu_parameters() == load_robot("ur5e").fmu_parameters() and robot.dh == load_robot("ur5e").dh
    assert robot.estimates == "link inertias (solid rods), drive train"
    text = textwrap.dedent("""\
        [robot]
        urdf = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
        tcp_frame = "tool0"
        dh = { a = [0, -0.425, -0.39225, 0, 0, 0], alpha = [1.5707963267948966, 0, 0, 1.5707963267948966, -1.5707963267948966, 0], d = [0.089159, 0, 0, 0.10915, 0.09465, 0.0823] }
        """) + TASK    # noqa: E501
    robot, ur5 = scenario_robot(parse_scenario(text, "cell.toml")), load_robot("ur5")
    assert robot.fmu_parameters() == ur5.fmu_parameters() and robot.dh == ur5.dh
    np.testing.assert_allclose(robot.dh_alignment()[0], ur5.dh_alignment()[0], atol=1e-12)


@pytest.mark.parametrize("change,message", [
    ("link_radius = 0.0", "cell.toml line 3: [robot].link_radius: 0.0 is out of range"),
    ("coms = [[0, 0, 0]]", "cell.toml line 3: [robot].coms: must be 2 points [x, y, z]"),
    ("coms = [[0, 0, 0], [0, 0, 9]]", "cell.toml line 3: [robot].coms: a centre of mass more than 5 m"),
    ("rated_torques = [10.0, 0.0]", "cell.toml line 3: [robot].rated_torques: [10.0, 0.0]: each joint's rated torque"),
    ("estimates = 3", "cell.toml line 3: [robot].estimates: must be a string"),
    ('tcp_frame = "tool0"', "cell.toml line 3: [robot].tcp_frame: unknown field"),
])
def test_the_extensions_are_checked_where_they_are_read(change, message):
    text = "[robot]\ndh = { a = [0.3, 0.2], alpha = [0, 0], d = [0.1, 0] }\n" + change + "\n"
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, "cell.toml")
    assert message in str(info.value)


@pytest.mark.parametrize("table,message", [
    ('urdf = "package://other/robots/arm.urdf"', "cell.toml line 2: [robot].urdf: 'package://other/robots/arm.urdf': "
     "the package:// URDFs known are example-robot-data's"),
    ('urdf = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"\nconvention = "modified"\n'
     'dh = { a = [0], alpha = [0], d = [0] }', "cell.toml line 3: [robot].convention: the URDF's DH table is given"),
    ('urdf = "package://example-robot-data/robots/nothere.urdf"', "cell.toml line 2: [robot].urdf: "),
])
def test_urdf_references_are_checked(table, message):
    with pytest.raises(ScenarioError) as info:
        parse_scenario("[robot]\n" + table + "\n", "cell.toml")
    assert message in str(info.value)


def test_a_broken_built_in_table_is_named_by_file_line_and_field(tmp_path, monkeypatch):
    from harness.model import robot_table
    (tmp_path / "arm.toml").write_text("[robot]\nmasses = [1.0]\n[robot.dh]\na = [0.3]\nalpha = [0]\nd = [0.1, 0.2]\n")
    monkeypatch.setattr(robot_table, "BUILT_IN", tmp_path)
    robot_table.builtin_spec.cache_clear()
    try:
        assert robot_names() == ["arm"]
        with pytest.raises(RobotTableError, match=r"arm.toml line 6: \[robot\.dh\]\.d: must be a list of 1 numbers"):
            builtin_spec("arm")
        with pytest.raises(ValueError, match="unknown robot 'ur5': give one of arm"):
            builtin_spec("ur5")
    finally:
        robot_table.builtin_spec.cache_clear()


def test_the_cli_lists_the_built_in_robots(capsys):
    for argv in (["identify-dh", "--help"], ["bench", "--help"]):
        with pytest.raises(SystemExit):
            cli.main(argv)
        assert ", ".join(robot_names()) in " ".join(capsys.readouterr().out.split())
    assert cli.main(["identify-dh", "ur99"]) == 1
    assert f"give one of {', '.join(robot_names())} or a URDF path" in capsys.readouterr().err
