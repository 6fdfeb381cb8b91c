"""Scenario and thresholds values that would be silently wrong (a wrapped seed, a NaN, a target
beyond the joint limits, an anomaly outside the program, a program too long to hold) are refused
where they are read, naming the file, the line and the field."""
import json
import math

import numpy as np
import pytest

from harness.commission.cell.scenario_program import build_program, program_duration
from harness.commission.cell.scenario import SEED_MAX, ScenarioError, load_scenario, parse_scenario
from harness.commission.steps.thresholds_file import read_thresholds
from harness.fmi.driver import Fmu, FmuError
from test_workflow import SMALL


def refused(text: str) -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, "small.toml")
    return str(info.value)


@pytest.mark.parametrize("seed", [4294967297, 2**31, SEED_MAX + 1, -1])
def test_seeds_the_robot_fmu_cannot_take_are_refused(seed):
    text = SMALL.replace("noise = 0.05", f"noise = 0.05\nseed = {seed}")
    assert f"small.toml line 6: [cell].seed: {seed} is out of range [0, {SEED_MAX}]" in refused(text)
    assert parse_scenario(text.replace(str(seed), str(SEED_MAX))).seed == SEED_MAX


def test_an_integer_the_fmu_would_wrap_is_an_error(robot_fmu_path):
    """fmi2Integer is a C int: 4294967297 would reach the FMU as 1."""
    with pytest.raises(FmuError, match=r"noise.seed = 4294967297 is outside the fmi2Integer range"):
        Fmu(robot_fmu_path, start_values={"noise.seed": 2**32 + 1})
    with Fmu(robot_fmu_path, start_values={"noise.seed": 2**31 - 1}) as fmu:
        assert fmu.get(["noise.seed"]) == {"noise.seed": 2**31 - 1}


@pytest.mark.parametrize("change,where", [
    (("places = [[0.9,", "places = [[nan,"), "line 9: [task].places: entry 1 must be a list of 6 finite numbers"),
    (("pick = [0.0,", "pick = [inf,"), "line 8: [task].pick: must be a list of 6 numbers"),
    (("noise = 0.05", "noise = nan"), "line 5: [cell].noise: must be a finite number, got nan"),
    (("window = 40", "window = 40\nlever_min = inf"), "line 12: [detector].lever_min: must be a finite number"),
    (("time = 1.2", "time = nan"), "line 16: [anomaly].time: must be a finite number"),
    (("point = [0.0, 0.0, 0.1]", "point = [0.0, -inf, 0.1]"), "line 20: [anomaly].point: must be a list of 3"),
    (("runs = 3", "runs = 3\nmargin = nan"), "line 14: [calibrate].margin: must be a finite number"),
])
def test_non_finite_numbers_are_refused_where_they_are_read(change, where):
    assert where in refused(SMALL.replace(*change))


@pytest.mark.parametrize("change,where", [
    (("places = [[0.9, 0.7,", "places = [[50.0, 0.7,"),
     "line 9: [task].places: entry 1: joint 1 at 50 is outside vp6242's limits [-2.793, 2.793]"),
    (("[-0.8, 0.6, 1.1,", "[-0.8, 0.6, 1.3,"),
     "line 9: [task].places: entry 2: joint 3 at 1.3 is outside vp6242's limits [-1.222, 1.239]"),
    (("pick = [0.0, 0.9,", "pick = [0.0, -2.5,"), "line 8: [task].pick: joint 2 at -2.5 is outside"),
])
def test_joint_targets_beyond_the_robots_limits_are_refused(change, where):
    assert where in refused(SMALL.replace(*change))


@pytest.mark.parametrize("change,where", [
    (("time = 1.2", "time = 1e9"), "line 16: [anomaly].time: 1e+09 s is not inside the program, which lasts 4.8 s"),
    (("duration = 0.2", "duration = 3.7"), "line 17: [anomaly].duration: the collision ends at 4.9 s, after the "
                                           "program (4.8 s)"),
    (("duration = 0.2", "duration = 0.0"), "[anomaly].duration: 0 s is shorter than one communication step"),
    (("force = [0.0, 60.0, 0.0]", "force = [0.0, 0.0, 0.0]"), "[anomaly].force: a collision needs a force"),
    (('kind = "collision"', 'kind = "missing-part"\ncycle = 3'),
     "line 16: [anomaly].cycle: 3 is not a cycle of the program, which has 2 (places: 1..2)"),
])
def test_anomalies_outside_the_program_are_refused(change, where):
    assert where in refused(SMALL.replace(*change))


@pytest.mark.parametrize("change,where", [
    (("[detector]", "move_time = 1e7\n[detector]"), "line 10: [task].move_time: 10000000.0 is out of range"),
    (("[detector]", "dwell = 1e300\n[detector]"), "[task].dwell: 1e+300 is out of range"),
    (("[detector]", "move_time = 500.0\n[detector]"),
     "[task].places: the program (2 cycles, move_time 500 s, dwell 0.16 s) lasts 2500.8 s, 312600 steps"),
    (("places = [", "places = [" + "[0.9, 0.7, 0.9, 0.0, 0.8, 0.0], " * 100), "[task].places: 102 entries, at most"),
])
def test_programs_too_long_to_hold_are_refused(change, where):
    assert where in refused(SMALL.replace(*change))


@pytest.mark.parametrize("window,samples", [("1e-9 s", 0), ("0.01 s", 1), ("4 ms", 0), ("1000 s", 125000)])
def test_a_window_in_seconds_outside_the_detectors_range_is_refused(window, samples):
    """A window given as a duration is its samples at the cell's step; too few or too many for the
    detector (its variable table's min and max) is an error naming the value and the samples, never
    silently the minimum, as "1e-9 s" once became 2."""
    text = SMALL.replace("window = 40", f'window = "{window}"')
    assert (f"small.toml line 11: [detector].window: '{window}' is {samples} sample{'' if samples == 1 else 's'} at "
            "the cell's step of 0.008 s: "
            "the detector's window is 2 to 100000 samples (0.016 s to 800 s at this step)") in refused(text)


def test_a_window_in_seconds_too_short_for_a_logs_cell_says_which_step_converts_it():
    cell = '[cell]\nrobot = "vp6242"\n[detector]\nwindow = "10 ms"\n[recording]\npreset = "kamdtw"\n'
    assert refused(cell).endswith("is 1 sample at the cell's step of 0.008 s: the detector's window is 2 to 100000 "
                                  "samples (0.016 s to 800 s at this step); [cell].step is the step it is converted "
                                  "at: give it the logs' sample step")
    assert parse_scenario(cell.replace("[detector]", "step = 0.002\n[detector]")).detector["window"] == 5


@pytest.mark.parametrize("window,samples", [("16 ms", 2), ("0.4 s", 50), ("800 s", 100000)])
def test_a_window_in_seconds_is_its_samples_at_the_cells_step(window, samples):
    scenario = parse_scenario(SMALL.replace("window = 40", f'window = "{window}"'), "small.toml")
    from harness.commission.cell.cell_fmus import detector_settings
    from harness.commission.cell.robot_table import scenario_robot
    assert detector_settings(scenario, scenario_robot(scenario)).window == samples


def test_the_window_range_is_the_detectors_own():
    import tomllib
    from pathlib import Path
    from harness.commission.cell.scenario import WINDOW_MAX, WINDOW_MIN
    table = tomllib.loads((Path(__file__).parents[1] / "modelDescription" / "KaMdtwDetector.toml").read_text())
    window = next(v for v in table["variable"] if v["name"] == "window")
    assert (window["min"], window["max"]) == (WINDOW_MIN, WINDOW_MAX) == (2, 100000)


@pytest.mark.parametrize("anomalies", ["[1, 2]", '"collision"', "{ kind = 'collision', time = 1.0 }", "[[1], {}]"])
def test_anomalies_that_are_not_tables_are_refused(anomalies):
    text = f"anomaly = {anomalies}\n" + SMALL.split("[[anomaly]]")[0]
    assert "small.toml line 1: anomaly: must be an array of tables ([[anomaly]])" in refused(text)


FIELDS = [("cell", "step"), ("cell", "jitter"), ("cell", "seed"), ("cell", "noise"), ("task", "payload_mass"),
          ("task", "move_time"), ("task", "dwell"), ("task", "pick"), ("task", "places"), ("detector", "window"),
          ("detector", "lever_min"), ("detector", "force"), ("calibrate", "runs"), ("calibrate", "pose_variation"),
          ("calibrate", "margin"), ("anomaly", "time"), ("anomaly", "duration"), ("anomaly", "force"),
          ("anomaly", "link"), ("anomaly", "cycle")]
BAD = ["nan", "inf", "-inf", "1e300", "-1e300", '"x"', "true", "[]", "[nan]", "{}", "[[1, 2], [3]]",
       "9223372036854775807"]


@pytest.mark.parametrize("section,key", FIELDS)
def test_every_bad_value_of_every_field_is_a_scenario_error(section, key):
    """Nothing but a ScenarioError naming the field (no TypeError, no MemoryError, no wrong run)."""
    header = f"[[{section}]]" if section == "anomaly" else f"[{section}]"
    for bad in BAD:
        lines, inside, done = SMALL.splitlines(), False, False
        for i, line in enumerate(lines):
            inside = line.strip() == header or (inside and not line.startswith("["))
            if inside and line.split("=")[0].strip() == key:
                lines[i], done = f"{key} = {bad}", True
            elif inside and not done and (i + 1 == len(lines) or lines[i + 1].startswith("[")):
                lines.insert(i + 1, f"{key} = {bad}")
                done = True
        message = refused("\n".join(lines))
        assert f"[{section}].{key}:" in message, (bad, message)


@pytest.mark.parametrize("name", ["load-manipulation", "snap-fit", "drilling"])
def test_the_program_duration_is_the_built_programs(name):
    scenario = load_scenario(name)
    program, _ = build_program(scenario)
    assert abs(program.t[-1] - program_duration(scenario)) <= scenario.step / 2 + 1e-9


@pytest.mark.parametrize("thresholds,message", [
    ([0.0, float("nan"), 1.0], "thresholds[1] (joint 2) = nan: a threshold must be a finite number >= 0"),
    ([0.0, 1.0, -0.5], "thresholds[2] (joint 3) = -0.5"),
    ([float("inf")], "thresholds[0] (joint 1) = inf"),
    ([[1.0, 2.0]], "must be a flat list"),
])
def test_thresholds_that_would_silently_turn_an_alarm_off_are_refused(tmp_path, thresholds, message):
    path = tmp_path / "thresholds.json"
    path.write_text(json.dumps({"thresholds": thresholds}))         # json writes NaN and Infinity
    with pytest.raises(ValueError) as info:
        read_thresholds(path)
    assert f"thresholds file '{path}'" in str(info.value) and message in str(info.value)
    path.write_text(json.dumps({"thresholds": [0.0, 1.5]}))
    np.testing.assert_array_equal(read_thresholds(path), [0.0, 1.5])
    assert not math.isnan(read_thresholds(path).sum())
