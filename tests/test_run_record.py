"""One run record: cosimulate and run_detector return it, every column under its FMU variable's name,
and recording.csv is written from it with the same columns after `kamdtw monitor`, after
`kamdtw replay` and for the detection benchmark's records; the co-simulation master injects an
anomaly through a manipulator exactly as an input table of it drives the robot FMU."""
import numpy as np
import pytest

from harness import cli
from harness.commission.recording import read_recording, write_recording
from harness.commission.scenario import parse_scenario
from harness.commission.workflow import calibrate, monitor, teach
from harness.fmi.record import RunRecord, joint_names, run_columns
from harness.fmi.variables import DETECTOR
from test_workflow import SMALL

THRESHOLDS_NOW = [*joint_names("harness.joint[k].thresholdNow", 6), "harness.force.thresholdNow"]


def header(path):
    """recording.csv's column names."""
    return next(line for line in path.read_text().splitlines() if not line.startswith("#")).split(",")


@pytest.fixture(scope="module", params=[False, True], ids=["constant", "profile"])
def commissioned(request, tmp_path_factory):
    """The small cell as a file, taught and calibrated through the CLI (with a threshold profile or not)."""
    work = tmp_path_factory.mktemp("cell")
    cell = work / "small.toml"
    cell.write_text(SMALL.replace("runs = 3", "runs = 3\nprofile = true") if request.param else SMALL)
    assert cli.main(["-q", "teach", str(cell), "--out", str(work)]) == 0
    assert cli.main(["-q", "calibrate", str(cell), "--reference", str(work / "reference.csv"), "--out", str(work)]) == 0
    return cell, work, request.param


def test_monitor_and_replay_write_recordings_of_one_header(commissioned, tmp_path):
    cell, work, profiled = commissioned
    files = ["--reference", str(work / "reference.csv"), "--thresholds", str(work / "thresholds.json")]
    assert cli.main(["-q", "monitor", str(cell), *files, "--out", str(tmp_path / "monitor")]) == 0
    monitored = tmp_path / "monitor" / "recording.csv"
    assert cli.main(["-q", "replay", str(monitored), str(cell), *files, "--out", str(tmp_path / "replay")]) == 0
    replayed = tmp_path / "replay" / "recording.csv"
    expected = ["time", *run_columns(6), *(THRESHOLDS_NOW if profiled else [])]
    assert header(monitored) == header(replayed) == expected
    # each names what the FMUs name: every detector output, per joint and scalar
    assert {name for v in DETECTOR.joint_output for name in DETECTOR.joint_names(v, 6)} | set(DETECTOR.output) \
        <= set(expected)
    # the replay of monitor's log gives its detector outputs again, and knows the log's lines; monitor has none
    a, b = read_recording(monitored), read_recording(replayed)
    for name in [*DETECTOR.joint_names("cost", 6), "alarm", "force.cost", *(THRESHOLDS_NOW if profiled else [])]:
        np.testing.assert_array_equal(a.extra[name], b.extra[name], err_msg=name)
    assert np.isnan(a.extra["harness.line"]).all() and (np.diff(b.extra["harness.line"]) == 1).all()
    assert np.isnan(b.extra["joint[1].current"]).all() and np.isfinite(a.extra["joint[1].current"]).all()


def test_monitors_record_is_what_its_recording_holds(tmp_path):
    """Run.recording round-trips through recording.csv, column for column, bit for bit; where its
    variables are alarms and indices, they are the FMU's Booleans and Integers."""
    scenario = parse_scenario(SMALL, "small.toml")
    reference = teach(scenario, tmp_path / "cell")
    run = monitor(scenario, reference, calibrate(scenario, reference, tmp_path / "cell"), tmp_path / "run")
    rec = run.recording
    written = read_recording(tmp_path / "run" / "recording.csv")
    columns = {**written.extra, **{name: values for signal, matrix in (("q", written.q), ("tau", written.tau),
                                                                        ("tauNominal", written.tau_nominal))
                                   for name, values in zip(DETECTOR.joint_names(signal, 6), matrix.T)}}
    assert set(columns) == set(run_columns(6)) and set(rec.names) == set(run_columns(6)) - {"harness.line"}
    np.testing.assert_array_equal(written.time, rec.time)
    for name in rec.names:
        np.testing.assert_array_equal(columns[name], rec[name].astype(float), err_msg=name)
    assert rec["alarm"].dtype == bool and rec["joint[1].matchEnd"].dtype.kind == "i"
    assert rec["alarm"].any() and (rec["alarm"] == rec.joints("joint[k].alarm").any(axis=1) | rec["force.alarm"]).all()


def test_the_benchmarks_records_have_the_same_columns(tmp_path):
    """A benchmark cycle's co-simulated record, and the same with a controller log's artefacts, are
    written with monitor's header."""
    from dataclasses import replace
    from harness.benchmarks.detection import execute
    from harness.benchmarks.detection.cycles import plan
    from harness.benchmarks.detection.spec import parse_spec
    from harness.sim.artefacts import Artefacts
    from test_bench_detect import TINY
    spec = parse_spec(TINY, "tiny.toml")
    run = next(r for r in plan(spec) if r.role == "collision")
    ctx = execute.context(spec, run.robot, run.task)
    _, rec = execute._cycle(spec, run, ctx)
    logged, injected, _ = execute.with_artefacts(replace(spec, artefacts=Artefacts(glitches=1, glitch_size=0.5, drop=0.02)),
                                                 run, ctx, rec)
    assert injected and logged.n_samples < rec.n_samples
    for name, record in (("cycle", rec), ("logged", logged)):
        assert header(write_recording(tmp_path / f"{name}.csv", record)) == ["time", *run_columns(6)]


def test_a_collision_manipulator_drives_the_robot_as_an_input_table_of_it(tmp_path):
    """The master with a collision manipulator gives the robot FMU's outputs that fmpy gives for the
    same inputs as a table: the program's references and events and the collision's inputs at the
    samples it acts on."""
    from harness.fmi.build import build_fmu
    from harness.fmi.driver import run_fmu
    from harness.fmi.variables import ROBOT
    from harness.model.robots import load_robot
    from harness.sim.anomalies import collision
    from harness.sim.cosim import cosimulate
    from harness.tasks.load_manipulation import load_manipulation
    from harness.sim.servo import design_gains
    robot = load_robot("vp6242")
    params = robot.fmu_parameters(design_gains(robot)[0], **{"payload.mass": 1.0, "noise.torque": 0.0})
    program = load_manipulation([0.0, 0.9, 0.6, 0.0, 0.9, 0.0], [[0.5, 0.7, 0.9, 0.0, 0.8, 0.0]], 0.008, 0.4, 0.1)
    hit = collision(0.5, 0.2, [0.0, 40.0, -10.0], 3, [0.0, 0.0, 0.1])
    rf, df = build_fmu("RobotDynamics", tmp_path), build_fmu("KaMdtwDetector", tmp_path)
    rec = cosimulate(rf, df, program, params, {**robot.dh_parameters(), "window": 20}, manipulators=[hit])
    acting = (program.t > 0.5) & (program.t <= 0.5 + 0.2)
    table = {**{name: values[:, k] for x, values in (("qRef", program.q), ("qdRef", program.qd), ("qddRef", program.qdd))
                for k, name in enumerate(ROBOT.joint_names(x, 6))}, **program.events,
             "collision.link": np.where(acting, 3, 0), "collision.force.y": np.where(acting, 40.0, 0.0),
             "collision.force.z": np.where(acting, -10.0, 0.0), "collision.point.z": np.full(len(program.t), 0.1)}
    start = {**params, **dict(zip(ROBOT.joint_names("q0", 6), map(float, program.q[0])))}
    steps = np.diff(np.r_[0.0, program.t])
    alone = run_fmu(rf, table, ROBOT.joint_names("tau", 6), start_values=start, step_sizes=steps)
    np.testing.assert_array_equal(rec.joints("joint[k].tau"), np.column_stack([alone[n] for n in ROBOT.joint_names("tau", 6)]))
    pushed = np.abs(rec.joints("joint[k].tau") - rec.joints("joint[k].tauNominal"))[acting].max()
    assert pushed > 1.0      # the collision acts: the robot is pushed off its nominal torques
    assert hit.robot_inputs(0, 0.5) == hit.outside and hit.robot_inputs(0, 0.6)["collision.link"] == 3


def test_a_record_holds_one_value_per_sample_under_each_name():
    rec = RunRecord.of([0.1, 0.2, 0.3], {"joint[k].cost": np.arange(6.0).reshape(3, 2)}, {"alarm": [False, True, True]})
    assert rec.n_joints == 2 and rec.n_samples == 3 and rec.names == ["joint[1].cost", "joint[2].cost", "alarm"]
    np.testing.assert_array_equal(rec["joint[2].cost"], [1.0, 3.0, 5.0])
    np.testing.assert_array_equal(rec.joints("joint[k].cost"), np.arange(6.0).reshape(3, 2))
    np.testing.assert_array_equal(rec.rows([0, 2]).joints("joint[k].cost"), [[0.0, 1.0], [4.0, 5.0]])
    assert rec.has_joints("joint[k].cost") and not rec.has_joints("joint[k].q") and "time" in rec
    assert rec.without("joint[k].cost").names == ["alarm"]
    with pytest.raises(ValueError, match="'force.cost': shape \\(2,\\), the record has 3 samples"):
        rec["force.cost"] = [1.0, 2.0]
    with pytest.raises(KeyError, match="the run recorded no 'joint\\[k\\].q'"):
        rec.joints("joint[k].q")


def test_a_cells_collisions_each_act_in_their_own_interval():
    """Two collisions of one scenario: each pushes its link while it acts and no other input is
    set then (a second collision's resting values used to undo the first one's force); collisions
    that overlap are refused, naming the line, as the robot takes one collision at a time."""
    from harness.commission.programs import build_program
    from harness.commission.scenario import ScenarioError
    from harness.sim.cosim import robot_inputs
    text = SMALL + ("\n[[anomaly]]\nkind = \"collision\"\ntime = 0.3\nduration = 0.1\nforce = [0.0, 30.0, 0.0]\nlink = 2\n"
                    "\n[[anomaly]]\nkind = \"collision\"\ntime = 0.6\nduration = 0.1\nforce = [0.0, 0.0, 20.0]\nlink = 4\n")
    scenario = parse_scenario(text, "two.toml")
    collisions = [a for a in scenario.anomalies if a.kind == "collision"]
    assert len(collisions) >= 2
    program, anomalies = build_program(scenario)
    inputs = [robot_inputs(program, anomalies.manipulators, s) for s in range(len(program.t))]
    for a in collisions:
        acting = (program.t > a.time) & (program.t <= a.time + a.duration)
        assert acting.any()
        links = np.array([i["collision.link"] for i in inputs])
        force = np.array([[i[f"collision.force.{x}"] for x in "xyz"] for i in inputs])
        assert np.all(links[acting] == a.link) and np.allclose(force[acting], a.force)
    none = ~np.any([(program.t > a.time) & (program.t <= a.time + a.duration) for a in collisions], axis=0)
    assert np.all(np.array([i["collision.link"] for i in inputs])[none] == 0)
    overlapping = text.replace("time = 0.6", "time = 0.35")
    with pytest.raises(ScenarioError, match=r"two.toml line \d+: \[anomaly\].time: the collision from 0.35 to 0.45 s "
                                            r"overlaps \[\[anomaly\]\] \d+'s"):
        parse_scenario(overlapping, "two.toml")
