"""Tasks as data: the registry names every task and refuses others; each task's program has its
phases first, one per cycle, lasts what the task says it lasts and holds the robot still while it
works; a scenario file reads the [task] fields of its own task only and the anomalies that task can
have, with errors naming the file, line and field; the detector's defaults come from the task; and
the drilling cell commissions end to end through `kamdtw commission` and detects its anomaly."""
import json
import re
from pathlib import Path

import numpy as np
import pytest

from harness import cli
from harness.benchmarks.detection.spec import TASKS as BENCHMARK_TASKS
from harness.commission.cell.scenario_program import anomaly_intervals, build_program, program_duration, varied_timing
from harness.commission.cell.cell_fmus import detector_settings
from harness.commission.cell.robot_table import scenario_robot
from harness.commission.cell.scenario import (ANOMALIES, ScenarioError, load_scenario, parse_scenario, scenario_names,
                                              task_force)
from harness.tasks import task, task_names, tasks
from harness.tasks.drilling import DRILL_RAMP, DrillingSettings, drilling
from harness.tasks.snap_fit import SNAP_TIME

BUILT_IN = Path(__file__).resolve().parents[1] / "harness" / "commission" / "cell" / "scenarios"

DRILLING = """\
name = "drill"
[cell]
noise = 0.05
[task]
kind = "drilling"
pick = [0.0, 0.8, 0.7, 0.0, 0.9, 0.0]
poses = [[0.5, 0.9, 0.6, 0.0, 0.9, 0.0], [-0.5, 0.7, 0.9, 0.0, 0.8, 0.0]]
feed_force = 25.0
drill_time = 0.4
[calibrate]
runs = 2
[[anomaly]]
kind = "missing-part"
cycle = 2
"""


def refused(text: str) -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, "cell.toml")
    return str(info.value)


# ---------------------------------------------------------------- the registry
def test_the_registry_names_every_task_once_and_refuses_others():
    assert task_names() == ("load-manipulation", "snap-fit", "drilling") == BENCHMARK_TASKS
    assert [task(name) for name in task_names()] == list(tasks())
    with pytest.raises(ValueError, match="unknown task 'welding': one of load-manipulation, snap-fit, drilling"):
        task("welding")
    for t in tasks():
        assert set(t.anomalies) <= set(ANOMALIES) - {"collision"}
        assert t.force_frame in ("base", "tool") and np.linalg.norm(t.force) == 1.0


def test_every_task_has_a_built_in_scenario_that_loads():
    assert {load_scenario(name).task for name in scenario_names()} == set(task_names())


# ---------------------------------------------------------------- programs
@pytest.mark.parametrize("name", task_names())
def test_a_tasks_program_has_its_phases_first_and_lasts_its_duration(name):
    t = task(name)
    pick, targets = np.zeros(6), np.array([[0.4] * 6, [-0.3] * 6, [0.2, -0.2, 0.3, 0.1, 0.0, 0.5]])
    program = t.program(pick, targets, 0.004, 0.5, 0.2, factors=[1.0, 1.0, 1.0])
    assert len(program.phases) == len(targets)
    assert [p[0] for p in program.phases] == sorted(p[0] for p in program.phases)
    assert abs(program.t[-1] - t.duration(len(targets), 0.5, 0.2)) <= 0.004 / 2 + 1e-9
    # per-move timing takes moves() of each, and every stop lasts its dwell and the task's hold
    rng = np.random.default_rng(1)
    moves, dwells = rng.uniform(0.3, 0.6, t.moves(len(targets))), rng.uniform(0.1, 0.3, t.moves(len(targets)))
    varied = t.program(pick, targets, 0.004, moves, dwells)
    assert abs(varied.t[-1] - np.sum(moves + t.hold() + dwells)) <= 0.004 / 2 + 1e-9
    with pytest.raises(ValueError):
        t.program(pick, targets, 0.004, moves[:-1], dwells[:-1])


@pytest.mark.parametrize("name", ["snap-fit", "drilling"])
def test_a_tool_frame_task_works_at_rest_with_varied_timing(name):
    """Per-move times and dwells (a calibration's varied timing): every phase lies where the arm stands
    still, half the dwell after it arrives, and the force acts inside the phases only."""
    t = task(name)
    pick, poses = np.zeros(6), np.array([[0.3] * 6, [-0.3] * 6])
    moves, dwells = np.array([0.5, 0.7, 0.6]), np.array([0.2, 0.35, 0.25])
    program = t.program(pick, poses, 0.004, moves, dwells)
    force = -program.events["force.tool.z"]
    hold = t.hold()
    arrive = np.cumsum(moves + hold + dwells) - hold - dwells
    inside_any = np.zeros(len(program.t), bool)
    for k, (start, end, _) in enumerate(program.phases):
        assert start == pytest.approx(arrive[k] + dwells[k] / 2, abs=1e-12)
        assert end - start == pytest.approx(SNAP_TIME if name == "snap-fit" else hold, abs=1e-12)
        inside = (program.t > start) & (program.t <= end)
        assert np.all(program.qd[inside] == 0.0) and force[inside].max() > 0
        inside_any |= inside
    assert np.all(force[~inside_any] == 0.0)
    assert abs(program.t[-1] - np.sum(moves + hold + dwells)) <= 0.004 / 2 + 1e-9


def test_drilling_with_even_timing_per_move_is_the_same_drilling():
    pick, poses = np.zeros(6), np.array([[0.3] * 6, [-0.3] * 6])
    even = drilling(pick, poses, 40.0, 0.004, 0.5, 0.2, 0.6)
    per_move = drilling(pick, poses, 40.0, 0.004, [0.5] * 3, [0.2] * 3, 0.6)
    np.testing.assert_array_equal(even.q, per_move.q)
    np.testing.assert_allclose(even.events["force.tool.z"], per_move.events["force.tool.z"], atol=1e-9)
    np.testing.assert_allclose([p[:2] for p in even.phases], [p[:2] for p in per_move.phases], atol=1e-12)


@pytest.mark.parametrize("name", task_names())
def test_a_missing_part_takes_the_tasks_force_away_in_its_cycle_only(name):
    t = task(name)
    pick, targets = np.zeros(6), np.array([[0.4] * 6, [-0.3] * 6])
    whole, without = (t.program(pick, targets, 0.008, 0.5, 0.2, missing=missing) for missing in ((), (2,)))
    signal = "payload.attached" if name == "load-manipulation" else "force.tool.z"
    a, b = whole.events[signal].astype(float), without.events[signal].astype(float)
    start, end, _ = whole.phases[1]
    second = (whole.t > start) & (whole.t <= end)
    assert np.any(a[second] != 0) and np.all(b[second] == 0)
    np.testing.assert_array_equal(a[~second], b[~second])
    np.testing.assert_array_equal(whole.q, without.q)


# ---------------------------------------------------------------- a scenario's [task] and anomalies
def test_a_drilling_scenario_reads_its_own_fields():
    s = parse_scenario(DRILLING, "cell.toml")
    assert s.task == "drilling" and s.task_settings == DrillingSettings(feed_force=25.0, drill_time=0.4)
    program, _ = build_program(s)
    force = -program.events["force.tool.z"]
    start, end, _ = program.phases[0]
    steady = (program.t > start + DRILL_RAMP + 1e-9) & (program.t <= end - DRILL_RAMP - 1e-9)
    assert np.allclose(force[steady], 25.0) and end - start == pytest.approx(0.4)
    start, end, _ = program.phases[1]                # the missing workpiece: no force in the second hole
    assert np.all(force[(program.t > start) & (program.t <= end)] == 0)
    assert anomaly_intervals(s, program) == [(start, end, "missing-part in cycle 2")]
    assert abs(program.t[-1] - program_duration(s)) <= s.step / 2 + 1e-9
    timing = varied_timing(s, np.random.default_rng(0))
    varied, _ = build_program(s, timing=timing)
    assert abs(varied.t[-1] - np.sum(timing[0] + 0.4 + timing[1])) <= s.step / 2 + 1e-9


@pytest.mark.parametrize("change,message", [
    (("drill_time = 0.4", "drill_time = 0.08"),
     "cell.toml line 9: [task].drill_time: 0.08 s: a drilling must outlast the feed force's two ramps (0.1 s)"),
    (("feed_force = 25.0", "feed_force = -1.0"), "cell.toml line 8: [task].feed_force: -1.0 is out of range"),
    (("feed_force = 25.0", "insertion_force = 30.0"), "cell.toml line 8: [task].insertion_force: unknown field"),
    (("poses = [[", "places = [["), "cell.toml line 7: [task].places: unknown field"),
    (('kind = "missing-part"', 'kind = "wrong-payload"\nmass = 3.0'),
     "cell.toml line 13: [anomaly].kind: 'wrong-payload' is not an anomaly of a drilling task (its anomalies: "
     "collision, missing-part, misalignment)"),
    (('kind = "drilling"', 'kind = "welding"'),
     "cell.toml line 5: [task].kind: 'welding' is not one of load-manipulation, snap-fit, drilling"),
])
def test_drilling_fields_and_anomalies_are_checked_where_they_are_read(change, message):
    assert message in refused(DRILLING.replace(*change))


def test_a_misalignment_of_a_load_is_refused_not_ignored():
    """A load has no insertion force to scale: the anomaly used to be read and silently not injected."""
    text = (BUILT_IN / "load-manipulation.toml").read_text()
    text = re.sub(r'kind = "collision"\n(.*\n)*', 'kind = "misalignment"\ncycle = 2\nfactor = 3.0\n', text)
    message = refused(text)
    assert "[anomaly].kind: 'misalignment' is not an anomaly of a load-manipulation task (its anomalies: " \
           "collision, missing-part, wrong-payload)" in message


@pytest.mark.parametrize("name", task_names())
def test_the_detectors_defaults_are_the_tasks(name):
    t = task(name)
    text = (BUILT_IN / f"{name}.toml").read_text()
    head, detector = text.split("[detector]")
    detector, rest = detector.split("[calibrate]")
    text = head + "[detector]" + re.sub(r"\n(force|force_frame|force_mode) = .*", "", detector) + "[calibrate]" + rest
    scenario = parse_scenario(text, "cell.toml")
    force, frame, force_mode = task_force(scenario.task, scenario.detector)
    assert force == t.force and frame == t.force_frame
    assert force_mode == ("payload" if name == "load-manipulation" else "fixed")      # the payload's levers for a load
    settings = detector_settings(scenario, scenario_robot(scenario))
    assert settings.force_frame == t.force_frame and settings.force_mode == force_mode


# ---------------------------------------------------------------- drilling, end to end
def test_the_drilling_cell_commissions_and_detects_its_blunt_drill(tmp_path, capsys):
    out = tmp_path / "cell"
    assert cli.main(["-q", "commission", "drilling", "--out", str(out)]) == 0
    assert "**Commissioned:** every step run passed its check." in (out / "commissioning.md").read_text()
    assert (out / "KaMdtwDetector.fmu").is_file()
    thresholds = json.loads((out / "thresholds.json").read_text())
    assert thresholds["force_frame"] == "tool" and thresholds["force"] == [0.0, 0.0, 1.0]
    run = tmp_path / "run"
    assert cli.main(["-q", "monitor", "drilling", "--reference", str(out / "reference.csv"),
                     "--thresholds", str(out / "thresholds.json"), "--out", str(run)]) == 0
    summary = (run / "summary.txt").read_text()
    assert re.search(r"misalignment in cycle 3 at [0-9.]+ s: detected after \d+ ms", summary), summary
    assert "false alarms: 0 samples" in summary
