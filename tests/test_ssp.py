"""The exported SSP in three importers: fmpy's simulate_ssp, libcosim (libcosimpy) and Ecos (ecospy).
Driven with the cell's program, each gives monitor's alarms one communication step later (the
coupling lag), and no other; fmpy and libcosim give the same costs and alarms for the same joint
references; a parameter edited in a .ssv file inside the SSP changes the run in both (libcosim
applies the bindings itself, fmpy through fmpy_parameter_set); the SSP and the packaged FMU are
written whole, leaving no temporary behind."""
import re
import zipfile
from dataclasses import replace
from pathlib import Path

import xml.etree.ElementTree as ET

import numpy as np
import pytest
from ecospy import EcosLib, EcosSimulation
from fmpy.ssp.simulation import simulate_ssp
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver

from harness.commission.steps import export
from harness.fmi.build import build_fmu
from harness.commission.steps.export import COUPLING_LAG_STEPS, export_ssp, fmpy_parameter_set, package
from harness.commission.cell.scenario_program import anomaly_intervals, build_program
from harness.sim.cosim import robot_inputs
from harness.commission.reports.report_contents import GRACE
from harness.commission.cell.scenario import parse_scenario
from harness.commission.steps.pipeline import calibrate, monitor, teach
from test_workflow import SMALL

STEP, STEPS = 0.008, 50            # the scenario's communication step (the SSP's OSP annotation)
INPUTS = {"joint[2].qRef": lambda t: 0.9 + 0.1 * np.sin(5 * t), "joint[3].qRef": lambda t: 0.6,
          "joint[5].qRef": lambda t: 0.9}
THRESHOLDS = np.array([0.0, 1.0, 1.0, 0.0, 1.0, 0.0])
COSTS = [f"joint[{k}].cost" for k in range(1, 7)]


@pytest.fixture(scope="module")
def taught(tmp_path_factory):
    out = tmp_path_factory.mktemp("ssp")
    scenario = parse_scenario(SMALL, "small.toml")
    reference = teach(scenario, out)
    # exported without measurement noise: the robot FMU draws its noise per communication point,
    # and the two importers count time differently (float sums against integer nanoseconds)
    return replace(scenario, noise=0.0), reference


def run_fmpy(ssp, parameter_set=None):
    result = simulate_ssp(str(ssp), stop_time=STEPS * STEP - STEP / 2, step_size=STEP, input=INPUTS,
                          parameter_set=parameter_set)
    assert len(result) == STEPS
    return np.column_stack([result[c] for c in COSTS]), result["alarm"].astype(bool)


def run_libcosim(ssp):
    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(str(ssp))        # step size from the SSP's annotation
    robot, detector = (execution.slave_index_from_instance_name(n) for n in ("robot", "detector"))
    refs = {i: {v.name.decode(): v.reference for v in execution.slave_variables(i)} for i in (robot, detector)}
    inputs = CosimManipulator.create_override()
    execution.add_manipulator(inputs)
    values = CosimObserver.create_last_value()
    execution.add_observer(values)
    costs, alarms = [], []
    for i in range(STEPS):
        inputs.slave_real_values(robot, [refs[robot][n] for n in INPUTS], [f(i * STEP) for f in INPUTS.values()])
        assert execution.step()
        costs.append(values.last_real_values(detector, [refs[detector][c] for c in COSTS]))
        alarms.append(values.last_boolean_values(detector, [refs[detector]["alarm"]])[0])
    return np.array(costs), np.array(alarms, bool)


def edited(ssp, out, member, name, value):
    """A copy of the SSP with one parameter of one .ssv file set to value."""
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == member:
                text, count = re.subn(rf'(name="{re.escape(name)}"><ssv:\w+ value=")[^"]*', rf"\g<1>{value}",
                                      data.decode())
                assert count == 1
                data = text.encode()
            dst.writestr(item, data)
    return out


def test_both_importers_run_the_ssp_alike_and_apply_edited_parameter_sets(taught, tmp_path):
    scenario, reference = taught
    for_fmpy = export_ssp(scenario, reference, THRESHOLDS, tmp_path / "fmpy.ssp")
    for_libcosim = export_ssp(scenario, reference, THRESHOLDS, tmp_path / "libcosim.ssp", flavour="libcosim")
    with zipfile.ZipFile(for_libcosim) as zf:         # the parameters are in the .ssv files only
        assert "resources/startValues.txt" not in zipfile.ZipFile(zf.open("resources/RobotDynamics.fmu")).namelist()

    cost_fmpy, alarm_fmpy = run_fmpy(for_fmpy)
    cost_libcosim, alarm_libcosim = run_libcosim(for_libcosim)
    assert cost_fmpy[:, 1].max() > 0 and not alarm_fmpy.any()
    # (not bit-equal: fmpy's time is a float sum of steps, so its sin(5 t) inputs differ in the last bits)
    np.testing.assert_allclose(cost_libcosim, cost_fmpy, rtol=1e-6, atol=1e-10)
    np.testing.assert_array_equal(alarm_libcosim, alarm_fmpy)
    # the bindings as exported are the start values fmpy ran with
    np.testing.assert_array_equal(run_fmpy(for_fmpy, fmpy_parameter_set(for_fmpy))[0], cost_fmpy)

    # a threshold edited in detector.ssv: J2 now alarms, alike in both
    low = 0.5 * cost_fmpy[-1, 1]
    cost_a, alarm_a = run_fmpy(for_fmpy, fmpy_parameter_set(
        edited(for_fmpy, tmp_path / "a.ssp", "resources/detector.ssv", "joint[2].threshold", low)))
    cost_b, alarm_b = run_libcosim(
        edited(for_libcosim, tmp_path / "b.ssp", "resources/detector.ssv", "joint[2].threshold", low))
    assert alarm_a.any() and not alarm_a[:10].any()
    np.testing.assert_array_equal(alarm_b, alarm_a)
    # measurement noise switched on in robot.ssv changes the costs in both
    noisy_a, _ = run_fmpy(for_fmpy, fmpy_parameter_set(
        edited(for_fmpy, tmp_path / "c.ssp", "resources/robot.ssv", "noise.torque", 0.05)))
    noisy_b, _ = run_libcosim(edited(for_libcosim, tmp_path / "d.ssp", "resources/robot.ssv", "noise.torque", 0.05))
    for noisy in (noisy_a, noisy_b):
        assert np.abs(noisy[:, 1] - cost_fmpy[:, 1]).max() > 0.1


def test_unknown_flavour_is_refused(taught, tmp_path):
    scenario, reference = taught
    with pytest.raises(ValueError, match="SSP flavour 'opensim': known are fmpy, libcosim"):
        export_ssp(scenario, reference, THRESHOLDS, tmp_path / "cell.ssp", flavour="opensim")


@pytest.mark.parametrize("write,failing", [("package", "build"), ("ssp", "second build"), ("ssp", "archive")])
def test_failed_exports_keep_the_old_file_and_leave_no_temporary(taught, tmp_path, monkeypatch, write, failing):
    scenario, reference = taught
    out = tmp_path / ("cell.ssp" if write == "ssp" else "Packaged.fmu")
    make = (lambda: export_ssp(scenario, reference, THRESHOLDS, out)) if write == "ssp" else \
        (lambda: package(scenario, reference, THRESHOLDS, out))
    make()
    before = out.read_bytes()
    builds = []

    def build_then_fail(name, folder, **kwargs):        # the robot FMU built, then half an FMU: disk full
        builds.append(name)
        if failing == "second build" and len(builds) == 1:
            return build_fmu(name, folder, **kwargs)
        (Path(folder) / "half.fmu").write_bytes(b"PK")
        raise OSError("disk full")

    def archive_fails(*args):                            # the SSP's archive half-written
        raise OSError("disk full")
    if failing == "archive":
        monkeypatch.setattr(export, "parameter_set", archive_fails)
    else:
        monkeypatch.setattr(export, "build_fmu", build_then_fail)
    with pytest.raises(OSError, match="disk full"):
        make()
    assert out.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == [out.name]


# ---------------------------------------------------------------- the SSP runs the cell as monitor does

@pytest.fixture(scope="module")
def monitored(tmp_path_factory):
    """The small cell (noise on, a collision) with a threshold profile, calibrated and monitored."""
    out = tmp_path_factory.mktemp("monitored")
    scenario = parse_scenario(SMALL.replace("runs = 3", "runs = 3\nprofile = true"), "small.toml")
    reference = teach(scenario, out)
    calibration = calibrate(scenario, reference, out)
    run = monitor(scenario, reference, calibration, out / "monitor")
    assert run.report.summary_data.false_alarm_samples == 0 and run.report.summary_data.anomalies[0]["detected"]
    return scenario, reference, calibration, run.recording, out


def program_inputs(scenario):
    """The robot's inputs as monitor sets them, one row per step: the references and events, and the
    anomalies' manipulators' overrides (cosim.robot_inputs, the master's own)."""
    program, anomalies = build_program(scenario)
    rows = [robot_inputs(program, anomalies.manipulators, s) for s in range(len(program.t))]
    return {name: np.array([row[name] for row in rows]) for name in rows[0]}


def drive_fmpy(ssp, inputs, step):
    """simulate_ssp passes a system input on to the robot one step late: it is given the next step's sample."""
    n = len(next(iter(inputs.values())))

    def at(values):
        return lambda t: values[min(n - 1, round(t / step) + 1)].item()
    result = simulate_ssp(str(ssp), stop_time=(n - 0.5) * step, step_size=step, input={k: at(v) for k, v in inputs.items()},
                          parameter_set=fmpy_parameter_set(ssp))
    assert len(result) == n
    return result["alarm"].astype(bool)


def drive_libcosim(ssp, inputs):
    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(str(ssp))
    robot, detector = (execution.slave_index_from_instance_name(n) for n in ("robot", "detector"))
    refs = {i: {v.name.decode(): v.reference for v in execution.slave_variables(i)} for i in (robot, detector)}
    manipulator = CosimManipulator.create_override()
    execution.add_manipulator(manipulator)
    values = CosimObserver.create_last_value()
    execution.add_observer(values)
    setters = {np.dtype(bool): manipulator.slave_boolean_values, np.dtype(int): manipulator.slave_integer_values}
    alarms = []
    for s in range(len(next(iter(inputs.values())))):
        for name, v in inputs.items():
            setters.get(v.dtype, manipulator.slave_real_values)(robot, [refs[robot][name]], [v[s].item()])
        assert execution.step()
        alarms.append(values.last_boolean_values(detector, [refs[detector]["alarm"]])[0])
    return np.array(alarms, bool)


def drive_ecos(ssp, inputs, step):
    EcosLib.set_log_level("warn")
    simulation = EcosSimulation(ssp_path=str(ssp), step_size=step)
    simulation.init(parameter_set="monitor")
    setters = {np.dtype(bool): simulation.set_bool, np.dtype(int): simulation.set_integer}
    alarms = []
    try:
        for s in range(len(next(iter(inputs.values())))):
            for name, v in inputs.items():
                setters.get(v.dtype, simulation.set_real)(f"robot::{name}", v[s].item())
            simulation.step()
            alarms.append(simulation.get_bool("detector::alarm"))
    finally:
        simulation.terminate()
    return np.array(alarms, bool)


def test_fmpy_libcosim_and_ecos_give_monitors_alarms_one_step_later(monitored, tmp_path):
    scenario, reference, calibration, recording, _ = monitored
    expected = recording["alarm"]
    assert expected.any() and calibration.profile       # the collision is found; the cell is profiled
    inputs = program_inputs(scenario)
    assert {"collision.link", "collision.force.y"} <= set(inputs)       # the anomaly is driven through them
    for_fmpy = export_ssp(scenario, reference, calibration, tmp_path / "fmpy.ssp")
    for_libcosim = export_ssp(scenario, reference, calibration, tmp_path / "libcosim.ssp", flavour="libcosim")
    lag = COUPLING_LAG_STEPS
    # where the collision explains an alarm (report.summarize's rule), one step later
    explained = np.zeros(len(expected), bool)
    for start, end, _ in anomaly_intervals(scenario, build_program(scenario)[0]):
        explained |= (recording["time"] > start + lag * scenario.step) & (recording["time"] <= end + GRACE + lag * scenario.step)
    for importer, alarms in (("fmpy", drive_fmpy(for_fmpy, inputs, scenario.step)),
                             ("libcosim", drive_libcosim(for_libcosim, inputs)),
                             ("Ecos", drive_ecos(for_libcosim, inputs, scenario.step))):
        # the same alarm samples, each one step later, and none in the first step
        np.testing.assert_array_equal(alarms[lag:], expected[:-lag], err_msg=importer)
        assert not alarms[:lag].any(), importer
        assert alarms.any() and not (alarms & ~explained).any(), importer       # the collision found, no false alarm


def fmu_experiment(fmu) -> dict:
    with zipfile.ZipFile(fmu) as zf:
        element = ET.fromstring(zf.read("modelDescription.xml")).find("DefaultExperiment")
    return {key: float(element.get(key)) for key in ("stopTime", "stepSize")}


def test_the_ssp_names_its_parameter_sets_alike_and_it_and_its_fmus_last_the_cycle(monitored, tmp_path):
    scenario, reference, calibration, recording, _ = monitored
    cycle = {"stopTime": pytest.approx(recording["time"][-1]), "stepSize": scenario.step}
    assert recording["time"][-1] > 10.0 / 4         # not the table's 10 s
    ssp = export_ssp(scenario, reference, calibration, tmp_path / "cell.ssp")
    with zipfile.ZipFile(ssp) as zf:
        names = {ET.fromstring(zf.read(f"resources/{c}.ssv")).get("name") for c in ("robot", "detector")}
        experiment = ET.fromstring(zf.read("SystemStructure.ssd")).find(
            "{http://ssp-standard.org/SSP1/SystemStructureDescription}DefaultExperiment")
        for model in ("RobotDynamics", "KaMdtwDetector"):
            zf.extract(f"resources/{model}.fmu", tmp_path)
            assert fmu_experiment(tmp_path / "resources" / f"{model}.fmu") == cycle
    assert names == {"monitor"}
    assert float(experiment.get("stopTime")) == pytest.approx(recording["time"][-1])
    assert fmu_experiment(package(scenario, reference, calibration, tmp_path / "Packaged.fmu")) == cycle
