"""kamdtw check-reference: which joints can see the task's force, which to monitor, what to do when
none can; calibrate using it, and calibrate --estimate-force carrying the direction it estimates."""
import json
import textwrap

import numpy as np
import pytest

from harness import cli
from harness.commission.cell.cell_fmus import detector_settings
from harness.commission.steps.reference_check import USABLE_LEVER, check_reference, loaded_samples_of, review_reference
from harness.commission.cell.robot_table import scenario_robot
from harness.commission.steps.export import _detector_parameters
from harness.commission.cell.scenario import parse_scenario
from harness.commission.steps.pipeline import calibrate, teach
from harness.commission.steps.thresholds_file import with_calibrated_force
from harness.detect.force_direction import angle_between_lines
from harness.detect.levers import signed_levers
from harness.fmi.detector_settings import DetectorSettings
from harness.model.robots import load_robot

# degrees: one carry's direction (the payload's inertial forces while it moves tilt it; 9.3 degrees
# measured on this cell, within 0.2 degrees of -z where it stands still)
ONE_CARRY_ANGLE = 12.0
VERTICAL = {"force.x": 0.0, "force.y": 0.0, "force.z": -1.0, "force.frame": 0, "lever.min": 0.02}


def settings_for(robot, params: dict) -> DetectorSettings:
    """The robot's detector with these start values, the others the FMU's."""
    return DetectorSettings.for_chain(robot.dh).with_params(params)
# a VP-6242 working near upright: its tool point stays almost above every joint axis, so a vertical
# force has levers of a few millimetres on every joint
UPRIGHT = np.array([0.0, 0.02, 1.19, -0.13, 0.37, 0.0])

CELL = textwrap.dedent("""
    name = "{name}"
    [cell]
    robot = "vp6242"
    noise = 0.05
    [task]
    kind = "load-manipulation"
    pick = {pick}
    places = [{place}]
    [detector]
    window = 40
    lever_mode = "{mode}"
    force = {force}
    [calibrate]
    runs = 2
""")


def synthetic(robot, q, mass=2.0, noise=0.05, seed=0):
    """Deviations of a load's weight at the flange, carried over the middle half of q, with noise."""
    carried = np.zeros(len(q), bool)
    carried[len(q) // 4: 3 * len(q) // 4] = True
    weight = mass * 9.81
    deviation = -weight * signed_levers(robot.dh, q, (0, 0, -1), 0) * carried[:, None]     # -J^T F
    return deviation + np.random.default_rng(seed).normal(0, noise, deviation.shape)


def sweep(a, b, n=200):
    return np.linspace(np.asarray(a, float), np.asarray(b, float), n)


def test_a_joint_whose_lever_sits_below_lever_min_is_flagged():
    robot = load_robot("vp6242")
    q = sweep([0.0, 0.9, 0.6, 0.0, 0.9, 0.0], [0.9, 0.7, 0.9, 0.0, 0.8, 0.0])
    levers = np.abs(signed_levers(robot.dh, q, (0, 0, -1), 0))
    watched = levers.min(axis=0) > USABLE_LEVER
    k = int(np.flatnonzero(watched)[np.argmin(levers.max(axis=0)[watched])])      # the smallest seeing joint
    lever_min = 1.2 * levers[:, k].max()                                            # above its lever everywhere
    check = review_reference(settings_for(robot, {**VERTICAL, "lever.mode": 0, "lever.min": lever_min}), q, synthetic(robot, q))
    joint = check.joints[k]
    assert joint.share_below_lever_min == 1.0 and joint.monitored
    assert any(a.startswith(f"J{k + 1}: its lever is below lever.min in 100 %") for a in check.advice)
    # the base joint has no lever for a vertical force: off, and said so
    assert check.joints[0].median_lever < 1e-9 and not check.joints[0].monitored
    assert any(a.startswith("J1 is off") for a in check.advice)
    assert check.sees_force and len(check.phases) == 1


@pytest.mark.parametrize("method,mode", [(1, 0), (1, 1), (0, 2)])
def test_mdtw_and_the_residual_never_switch_joints_off(method, mode):
    robot = load_robot("vp6242")
    for q in (sweep([0.0, 0.9, 0.6, 0.0, 0.9, 0.0], [0.9, 0.7, 0.9, 0.0, 0.8, 0.0]),
              sweep(UPRIGHT, UPRIGHT + [0.6, 0.03, -0.04, 0.03, -0.02, 0.3])):
        check = review_reference(settings_for(robot, {**VERTICAL, "method": method, "lever.mode": mode}), q, synthetic(robot, q))
        assert all(check.monitored) and all(j.monitored for j in check.joints)
        assert not any("What works" in a for a in check.advice)


def test_near_upright_it_recommends_what_works_instead_of_switching_every_joint_off():
    robot = load_robot("vp6242")
    q = sweep(UPRIGHT, UPRIGHT + [0.6, 0.03, -0.04, 0.03, -0.02, 0.3])
    deviation = synthetic(robot, q, mass=20.0)            # a heavy load, so that its tiny torques show
    assert np.abs(signed_levers(robot.dh, q, (0, 0, -1), 0)).max() < USABLE_LEVER
    check = review_reference(settings_for(robot, {**VERTICAL, "lever.mode": 0}), q, deviation)
    assert not check.sees_force
    assert all(check.monitored)                           # the old rule switched every joint off here
    (said,) = [a for a in check.advice if "What works" in a]
    assert 'lever_mode = "residual"' in said and 'method = "mdtw"' in said
    # the force is vertical indeed: no other direction is offered as a way out
    assert "--estimate-force" not in said
    assert angle_between_lines(check.estimate.base.direction, (0, 0, 1)) < 5.0


# ---------------------------------------------------------------- cells taught with the FMUs

@pytest.fixture(scope="module")
def upright(tmp_path_factory):
    out = tmp_path_factory.mktemp("upright")
    text = CELL.format(name="upright", pick=UPRIGHT.tolist(), place=(UPRIGHT + [0.6, 0.03, -0.04, 0.03, -0.02, 0.3]).tolist(),
                       mode="clamp", force="[0.0, 0.0, -1.0]")
    (out / "cell.toml").write_text(text)
    scenario = parse_scenario(text, str(out / "cell.toml"))
    return scenario, teach(scenario, out), out


def test_calibrate_near_upright_keeps_every_joint_and_says_what_works(upright):
    scenario, reference, out = upright
    result = calibrate(scenario, reference, out)
    assert all(result.monitored) and all(t > 0 for t in result.thresholds)
    saved = json.loads((out / "thresholds.json").read_text())
    assert any('lever_mode = "residual"' in a for a in saved["advice"])
    assert saved["force"] == [0.0, 0.0, -1.0] and saved["force_frame"] == "base" and not saved["force_estimated"]
    # what it recommends: the residual keeps every joint and has nothing to warn about the levers
    residual = check_reference(parse_scenario(scenario_text(out).replace('"clamp"', '"residual"')), reference)
    assert all(residual.monitored) and not any("What works" in a for a in residual.advice)


def scenario_text(out):
    return (out / "cell.toml").read_text()


@pytest.fixture(scope="module")
def tilted(tmp_path_factory):
    """A load cell whose scenario states a wrong force direction (along x)."""
    out = tmp_path_factory.mktemp("tilted")
    text = CELL.format(name="tilted", pick=[0.0, 0.9, 0.6, 0.0, 0.9, 0.0], place=[0.9, 0.7, 0.9, 0.0, 0.8, 0.0],
                       mode="residual", force="[1.0, 0.0, 0.0]")
    (out / "cell.toml").write_text(text)
    scenario = parse_scenario(text, str(out / "cell.toml"))
    return scenario, teach(scenario, out), out


def run(capsys, *argv):
    code = cli.main(["--quiet", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def test_check_reference_suggests_the_direction_the_reference_shows(tilted, capsys, tmp_path):
    scenario, reference, out = tilted
    code, text, err = run(capsys, "check-reference", out / "cell.toml", "--reference", reference,
                          "--json", tmp_path / "check.json")
    assert code == 0 and err == "" and "recommended: monitor J1, J2, J3, J4, J5, J6" in text
    data = json.loads((tmp_path / "check.json").read_text())
    assert data["estimate"]["better"] == "base"
    assert angle_between_lines(data["estimate"]["base"]["direction"], (0, 0, -1)) < ONE_CARRY_ANGLE
    assert any("--estimate-force" in a for a in data["advice"])


def test_calibrate_estimate_force_records_the_direction_and_the_others_use_it(tilted, capsys):
    scenario, reference, out = tilted
    code, text, _ = run(capsys, "calibrate", out / "cell.toml", "--reference", reference, "--out", out,
                        "--estimate-force")
    assert code == 0 and "estimated from the reference" in text
    saved = json.loads((out / "thresholds.json").read_text())
    assert saved["force_estimated"] and saved["force_frame"] == "base"
    assert angle_between_lines(saved["force"], (0, 0, -1)) < ONE_CARRY_ANGLE
    # monitor, replay (the same function) and package take the estimated direction with the thresholds
    used = with_calibrated_force(scenario, out / "thresholds.json")
    assert angle_between_lines(detector_settings(used, scenario_robot(used)).force, saved["force"]) < 1e-9
    start = _detector_parameters(scenario, np.array(saved["thresholds"]))
    assert start["force.x"] == 1.0                         # an array of thresholds carries no direction
    assert with_calibrated_force(scenario, np.array(saved["thresholds"])) is scenario


def test_a_malformed_estimated_direction_is_an_error_naming_the_file(tmp_path):
    scenario = parse_scenario(CELL.format(name="c", pick=[0.0, 0.9, 0.6, 0.0, 0.9, 0.0],
                                          place=[0.9, 0.7, 0.9, 0.0, 0.8, 0.0], mode="residual",
                                          force="[0.0, 0.0, -1.0]"), "c.toml")
    path = tmp_path / "thresholds.json"
    path.write_text(json.dumps({"thresholds": [1.0] * 6, "force_estimated": True, "force": [0, 0], "force_frame": "base"}))
    with pytest.raises(ValueError, match=r"thresholds.json': force = \[0, 0\]"):
        with_calibrated_force(scenario, path)
    path.write_text(json.dumps({"thresholds": [1.0] * 6, "force_estimated": True, "force": [0, 0, 1], "force_frame": "up"}))
    with pytest.raises(ValueError, match="force_frame = 'up'"):
        with_calibrated_force(scenario, path)


@pytest.mark.parametrize("content,message", [
    (None, "reference file '{path}' does not exist (run kamdtw teach)"),
    ("q1,q2,deviation1,deviation2\n0,0,0,0\n", "the header is that of a reference of 2 joints"),
    ("q1,q2,q3,q4,q5,q6,deviation1,deviation2,deviation3,deviation4,deviation5,deviation6\n" + "0," * 11 + "x\n",
     "line 2, column 12 (deviation6): 'x' is not a number"),
])
def test_a_missing_or_malformed_reference_is_one_error_line(capsys, tmp_path, content, message):
    path = tmp_path / "reference.csv"
    if content is not None:
        path.write_text(content)
    code, out, err = run(capsys, "check-reference", "load-manipulation", "--reference", path)
    assert code == 1 and out == ""
    assert err.count("\n") == 1 and err.startswith("kamdtw check-reference: error: ")
    assert message.format(path=path) in err


def test_the_check_takes_lever_min_from_the_detector_settings():
    # a detector left at the FMU's own lever.min (0.001 m) is judged with it, not with 0.02 m
    robot = load_robot("vp6242")
    q = sweep([0.0, 0.9, 0.6, 0.0, 0.9, 0.0], [0.9, 0.7, 0.9, 0.0, 0.8, 0.0])
    settings = DetectorSettings.for_chain(robot.dh)
    assert settings.lever_min == 0.001
    check = review_reference(settings, q, synthetic(robot, q))
    assert check.lever_min == 0.001
    lever = np.abs(signed_levers(robot.dh, q, (0, 0, -1), 0))
    loaded = loaded_samples_of(check)
    for j in check.joints:
        assert j.share_below_lever_min == pytest.approx(np.mean(lever[loaded, j.joint - 1] < 0.001))


# ---------------------------------------------------------------- the recommended lever.min, applied by calibrate

def packaged_lever_min(fmu) -> float:
    """The lever.min start value a packaged detector FMU carries, as fmpy reads its modelDescription.xml."""
    from fmpy import read_model_description
    (variable,) = [v for v in read_model_description(str(fmu)).modelVariables if v.name == "lever.min"]
    return float(variable.start)


def monitored_signals(folder):
    """A monitor run's deviations, levers and scaled deviations (what the detector matched), joint by joint."""
    from harness.commission.logs.recording import read_recording
    rec = read_recording(folder / "recording.csv")
    return tuple(np.column_stack([rec.extra[f"joint[{k + 1}].{key}"] for k in range(6)])
                 for key in ("deviation", "lever", "scaled"))


def assert_matched_with(folder, lever_min):
    """The monitor run's detector divided each deviation by max(lever, lever_min) (lever_mode clamp)."""
    deviation, lever, scaled = monitored_signals(folder)
    np.testing.assert_allclose(scaled, deviation / np.maximum(lever, lever_min), rtol=1e-9, atol=1e-12)


@pytest.fixture(scope="module")
def upright_cells(upright, tmp_path_factory):
    """The upright clamp cell (levers of a few mm) as a cell file without lever_min and with lever_min = 0.005,
    with less torque noise (0.02 N m: the recommendation, about 1 cm, below the default 0.02 m) and the
    deviations matched as they are (no median of three: the scaled value of each sample is its own
    deviation over its own floored lever), taught anew."""
    _, _, taught = upright
    out = tmp_path_factory.mktemp("lever-min")
    text = scenario_text(taught).replace("noise = 0.05", "noise = 0.02").replace(
        "[detector]\n", "[detector]\ndeviation_filter = \"none\"\n")
    assert "lever_min" not in text and "noise = 0.02" in text
    (out / "without.toml").write_text(text)
    (out / "given.toml").write_text(text.replace("[detector]\n", "[detector]\nlever_min = 0.005\n"))
    reference = teach(parse_scenario(text, str(out / "without.toml")), out / "taught")
    return reference, out


def test_calibrate_applies_the_recommended_lever_min_and_monitor_and_package_take_it_back(upright_cells, capsys):
    reference, out = upright_cells
    cell = out / "without.toml"
    code, _, err = run(capsys, "check-reference", cell, "--reference", reference, "--json", out / "check.json")
    assert code == 0, err
    recommended = json.loads((out / "check.json").read_text())["recommended_lever_min"]
    default = 0.02                           # the cell file's default (scenario.DETECTOR_DEFAULTS)
    assert recommended != default
    assert cli.main(["calibrate", str(cell), "--reference", str(reference), "--out", str(out / "without")]) == 0
    text, err = capsys.readouterr()
    assert f"lever.min: {recommended:g} m (the reference check's recommendation" in text and "lever_min" not in err
    saved = json.loads((out / "without" / "thresholds.json").read_text())
    assert saved["lever_min"] == {"value": recommended, "source": "reference check", "recommended": recommended}
    assert not any(a.startswith("lever.min =") for a in saved["advice"])    # applied: nothing left to advise
    thresholds = out / "without" / "thresholds.json"
    code, _, err = run(capsys, "monitor", cell, "--reference", reference, "--thresholds", thresholds,
                       "--out", out / "run-without")
    assert code == 0, err
    assert_matched_with(out / "run-without", recommended)
    # the levers are below both floors at times: the default would have matched other values
    deviation, lever, scaled = monitored_signals(out / "run-without")
    assert not np.allclose(scaled, deviation / np.maximum(lever, default), rtol=1e-6, atol=1e-9)
    code, _, err = run(capsys, "package", cell, "--reference", reference, "--thresholds", thresholds,
                       "--out", out / "without.fmu")
    assert code == 0, err
    assert packaged_lever_min(out / "without.fmu") == recommended


def test_a_lever_min_the_cell_file_sets_wins_with_a_warning(upright_cells, capsys):
    reference, out = upright_cells
    cell = out / "given.toml"
    recommended = check_reference(parse_scenario(cell.read_text(), str(cell)), reference).recommended_lever_min
    assert abs(recommended - 0.005) > 0.5 * 0.005          # the check recommends something else
    assert cli.main(["calibrate", str(cell), "--reference", str(reference), "--out", str(out / "given")]) == 0
    text, err = capsys.readouterr()
    (warning,) = [line for line in err.splitlines() if "lever_min" in line]
    assert warning.startswith("kamdtw calibrate: warning: [detector] lever_min = 0.005 m of the cell file is kept; "
                              f"the reference check recommends {recommended:g} m")
    assert "the reference check's recommendation" not in text
    saved = json.loads((out / "given" / "thresholds.json").read_text())
    assert saved["lever_min"] == {"value": 0.005, "source": "cell file", "recommended": recommended}
    assert not any(a.startswith("lever.min =") for a in saved["advice"])     # said once, as the warning
    code, _, err = run(capsys, "monitor", cell, "--reference", reference, "--thresholds", out / "given" / "thresholds.json",
                       "--out", out / "run-given")
    assert code == 0, err
    assert_matched_with(out / "run-given", 0.005)


def test_the_cell_files_lever_min_wins_over_the_thresholds_files(upright_cells, capsys):
    """Thresholds calibrated with the recommendation, run with a cell file that sets its own: the cell
    file's (as for nominal's method: a cell file's own setting wins)."""
    reference, out = upright_cells
    given = parse_scenario((out / "given.toml").read_text(), str(out / "given.toml"))
    without = parse_scenario((out / "without.toml").read_text(), str(out / "without.toml"))
    if not (out / "without" / "thresholds.json").is_file():
        calibrate(without, reference, out / "without")
    thresholds = out / "without" / "thresholds.json"
    applied = json.loads(thresholds.read_text())["lever_min"]["value"]
    assert detector_settings(with_calibrated_force(given, thresholds), scenario_robot(given)).lever_min == 0.005
    assert detector_settings(with_calibrated_force(without, thresholds), scenario_robot(without)).lever_min == applied
    # thresholds given as numbers carry no lever.min: the cell file's default
    assert with_calibrated_force(without, np.ones(6)) is without


@pytest.mark.parametrize("stated", [{"value": -1.0, "source": "reference check"}, {"source": "reference check"},
                                    {"value": True}, 0.01, {"value": float("nan")}])
def test_a_malformed_lever_min_in_the_thresholds_file_is_one_error_line(upright_cells, capsys, tmp_path, stated):
    reference, out = upright_cells
    if not (out / "without" / "thresholds.json").is_file():
        calibrate(parse_scenario((out / "without.toml").read_text(), str(out / "without.toml")), reference,
                  out / "without")
    data = json.loads((out / "without" / "thresholds.json").read_text())
    data["lever_min"] = stated
    data["reference"] = str(reference)
    path = tmp_path / "thresholds.json"
    path.write_text(json.dumps(data))
    code, _, err = run(capsys, "monitor", out / "without.toml", "--reference", reference, "--thresholds", path,
                       "--out", tmp_path / "run")
    assert code == 1 and "Traceback" not in err
    assert err.splitlines() == [f"kamdtw monitor: error: thresholds file '{path}': lever_min = {stated!r}: must state "
                                "the lever.min calibrated with, {\"value\": a number of m in (0, 10], \"source\": ...}"]
