"""The golden traces (tests/golden): each FMU, run through fmpy from the committed start values and
inputs, puts out the committed outputs bit for bit; so do the harness's own master and a second,
independent importer (fmi-sim). A change of any recorded output fails here until the traces are
regenerated (python -m tests.golden --update) and the diff is committed with the change."""
import csv
import subprocess

import numpy as np
import pytest
from golden import (HERE, REGENERATE, TRACES, H, Trace, cell, cells, differences, exact_here, input_cells, input_signals,
                    read_table, simulate, variable_types, write_table)
from test_second_importer import fmi_sim, write_held

from harness.fmi.driver import run_fmu


@pytest.fixture(params=sorted(TRACES))
def trace(request) -> Trace:
    return TRACES[request.param]


def fmu_of(trace: Trace, fmu_dir):
    return fmu_dir / f"{trace.model}.fmu"


def assert_same(trace: Trace, run: dict, types: dict, golden: dict | None = None, importer: str = "fmpy"):
    found = differences(read_table(trace.out_path) if golden is None else golden, run, types, exact_here())
    assert not found, (f"{trace.model} in {importer} differs from {trace.out_path.relative_to(HERE.parent.parent)}:\n  "
                       + "\n  ".join(found[:12]) + f"\nIf the change is meant, regenerate the traces with `{REGENERATE}` "
                       "and commit their diff with it.")


def test_golden_trace_in_fmpy(trace, fmu_dir):
    """The user's path: fmpy.simulate_fmu on the FMU as built, the time column included."""
    fmu = fmu_of(trace, fmu_dir)
    assert_same(trace, simulate(trace, fmu), variable_types(fmu))


def test_golden_trace_in_the_harness_master(trace, fmu_dir):
    """harness.fmi.driver.run_fmu (what cosimulate and monitor step the FMUs with) gives the same
    outputs after each step (it keeps its own time: not compared)."""
    fmu = fmu_of(trace, fmu_dir)
    types = variable_types(fmu)
    signals = input_signals(trace, types)
    inputs = {name: signals[name] for name in signals.dtype.names if name != "time"}
    result = run_fmu(fmu, inputs, trace.outputs, start_values=trace.start_values(), step_size=H)
    golden = {name: column[1:] for name, column in read_table(trace.out_path).items()}   # after each step
    assert_same(trace, cells({name: result[name] for name in trace.outputs}, types), types, golden, "harness.fmi.driver")


def test_golden_trace_in_fmi_sim(trace, fmu_dir, tmp_path):
    """fmi-sim (a Rust FMI 2.0 master) from the same inputs, each held around its communication
    point (see test_second_importer), gives the same initial outputs and outputs after each step."""
    fmu = fmu_of(trace, fmu_dir)
    types = variable_types(fmu)
    signals = input_signals(trace, types)
    n = len(signals)
    write_held(tmp_path / "in.csv", {name: signals[name] for name in signals.dtype.names if name != "time"}, n, step=H)
    init = [arg for name, value in trace.start_values().items() for arg in ("--init-values", f"{name}={value}")]
    # a co-simulation's communication step is fmi-sim's output interval (else the DefaultExperiment's
    # stepSize, 8 ms: --step alone does not set it)
    steps = ["--step", repr(H), "--output-interval", repr(H), "-n", "0", "-f", repr(n * H)]
    result = subprocess.run([fmi_sim(), "--model", str(fmu), "-i", str(tmp_path / "in.csv"), "-o", str(tmp_path / "out.csv"),
                             "co-simulation", *steps, *init], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    with open(tmp_path / "out.csv", newline="") as fh:
        header, *rows = list(csv.reader(fh))
    theirs = {name: [row[header.index(name)] for row in rows] for name in trace.outputs}
    run = {name: [fmi_sim_cell(v, types[name]) for v in column] for name, column in theirs.items()}
    assert_same(trace, run, types, importer="fmi-sim")


def fmi_sim_cell(text: str, kind: str) -> str:
    """A cell of fmi-sim's output CSV (Booleans as true/false) as a golden trace writes it."""
    if kind == "Boolean":
        return cell(text in ("true", "1"), kind)
    return cell(float(text), kind)


def test_the_inputs_are_the_scripts(trace, fmu_dir, tmp_path):
    """The committed inputs and reference are what `python -m tests.golden --update` writes today: the
    script and the files do not drift apart."""
    if not exact_here():
        pytest.skip("another platform's sin and tanh may round an input's last decimal otherwise")
    for name, writer in trace.resources.items():
        assert writer(tmp_path / name).read_bytes() == (HERE / name).read_bytes(), f"{name}: run `{REGENERATE}`"
    written = write_table(tmp_path / trace.in_path.name, input_cells(trace, variable_types(fmu_of(trace, fmu_dir))))
    assert written.read_bytes() == trace.in_path.read_bytes(), f"{trace.in_path.name}: run `{REGENERATE}`"


def test_the_comparison_sees_a_changed_output(tmp_path):
    """A trace whose one Real differs in its last bit, or one Boolean, fails, naming the column, the
    time and both values."""
    golden = {"time": ["0.0", "0.008", "0.016"], "cost": ["0.0", "0.25", "0.5"], "alarm": ["0", "0", "1"]}
    types = {"cost": "Real", "alarm": "Boolean"}
    assert differences(golden, dict(golden), types, exact=True) == []
    nudged = dict(golden, cost=["0.0", repr(float(np.nextafter(0.25, 1.0))), "0.5"], alarm=["0", "1", "1"])
    assert differences(golden, nudged, types, exact=True) == [
        "cost: 1 of 3 rows differ, first at t = 0.008: golden 0.25, now 0.25000000000000006",
        "alarm: 1 of 3 rows differ, first at t = 0.008: golden 0, now 1"]
    assert differences(golden, nudged, types, exact=False) == [
        "alarm: 1 of 3 rows differ, first at t = 0.008: golden 0, now 1"]     # a last bit is within the tolerance


def test_the_traces_exercise_what_they_are_for():
    """The detector's trace holds joint alarms (the collision), a force alarm without a joint alarm
    (the heavier load) and matched sections; the robot's moves with the payload and the hit."""
    out = read_table(TRACES["KaMdtwDetector"].out_path)
    joint_alarm = np.array([[v == "1" for v in out[f"joint[{k}].alarm"]] for k in range(1, 7)]).any(axis=0)
    force_alarm = np.array([v == "1" for v in out["force.alarm"]])
    assert joint_alarm[40:60].any() and (force_alarm & ~joint_alarm).sum() >= 10
    assert len(set(out["joint[2].matchEnd"])) > 20 and set(out["ready"]) == {"0", "1"}
    robot = read_table(TRACES["RobotDynamics"].out_path)
    assert float(robot["joint[1].q"][-1]) > 0.45          # the servo followed the move to 0.5 rad
