"""The FMI 3.0 Co-Simulation FMUs (`kamdtw build --fmi-version 3`), built from the same sources and
variable tables as the FMI 2.0 ones: fmpy validates them, they keep every variable and value
reference, fmpy.simulate_fmu gives the FMI 2.0 FMUs' golden outputs bit for bit, their FMU state
survives a round trip (serialized, into another instance), and bad input gets fmi3Error with a
logged message, never a crash."""
from __future__ import annotations

import contextlib
import io
import zipfile
from pathlib import Path

import fmpy
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave, fmi3Error
from fmpy.validation import validate_fmu
from golden import HERE, TRACES, H, Trace, cells, differences, exact_here, input_signals, read_table, simulate, variable_types

from harness.cli import main
from harness.fmi.build import FMU_NAMES, build_fmu



@pytest.fixture(scope="module")
def cli_fmu3_dir(tmp_path_factory) -> Path:
    """Both FMI 3.0 FMUs, as the CLI writes them."""
    out = tmp_path_factory.mktemp("fmi3")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["build", "--fmi-version", "3", "--out", str(out)]) == 0
    assert printed.getvalue().split() == [str(out / f"{name}.fmu") for name in FMU_NAMES]
    return out


@pytest.mark.parametrize("name", FMU_NAMES)
def test_the_fmi3_fmus_validate_and_carry_fmi3_binaries_and_sources(cli_fmu3_dir, name):
    fmu = cli_fmu3_dir / f"{name}.fmu"
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    assert md.fmiVersion == "3.0" and md.coSimulation is not None and md.modelExchange is None
    files = zipfile.ZipFile(fmu).namelist()
    assert f"binaries/{fmpy.platform_tuple}/{name}.so" in files and "binaries/linux64/" not in "".join(files)
    assert "sources/buildDescription.xml" in files and "sources/fmi3/fmi3_functions.c" in files
    assert not any(f.startswith("sources/fmi2/") for f in files)


@pytest.mark.parametrize("name", FMU_NAMES)
def test_the_fmi3_fmu_has_the_fmi2_fmus_variables_and_value_references(fmu3_dir, fmu_dir, name):
    """The same table: each variable's value reference, causality, variability, type (FMI 3.0's
    name of it), unit, range and start value; the GUID is the instantiation token. FMI 3.0 adds its
    independent variable, time."""
    md2 = read_model_description(str(fmu_dir / f"{name}.fmu"))
    md3 = read_model_description(str(fmu3_dir / f"{name}.fmu"))
    assert md3.instantiationToken == md2.guid

    def described(md, types):
        return {v.name: (v.valueReference, v.causality, v.variability, types.get(v.type, v.type), v.unit, v.min, v.max,
                         v.start) for v in md.modelVariables}

    two = described(md2, {})
    three = described(md3, {"Float64": "Real", "Int32": "Integer"})
    assert three.pop("time") == (0, "independent", "continuous", "Real", "s", None, None, None)
    assert three == two and len(two) > 100
    for two_, three_ in ((md2.outputs, md3.outputs), (md2.initialUnknowns, md3.initialUnknowns)):
        assert [u.variable.valueReference for u in three_] == [u.variable.valueReference for u in two_]
        assert [u.dependencies for u in three_] == [u.dependencies for u in two_]
    assert md3.outputs and all(u.dependencies == [] for u in md3.outputs)      # no direct feedthrough
    assert {u.name for u in md3.unitDefinitions} == {u.name for u in md2.unitDefinitions} | {"s"}


@pytest.fixture(params=sorted(TRACES))
def trace(request) -> Trace:
    return TRACES[request.param]


def test_golden_trace_of_the_fmi3_fmu_in_fmpy(trace, fmu3_dir, fmu_dir):
    """fmpy.simulate_fmu on the FMI 3.0 FMU from the golden inputs gives the FMI 2.0 FMU's outputs,
    time included, bit for bit, and so the committed golden trace."""
    three = simulate(trace, fmu3_dir / f"{trace.model}.fmu")
    two = simulate(trace, fmu_dir / f"{trace.model}.fmu")
    assert three == two
    types = variable_types(fmu3_dir / f"{trace.model}.fmu")
    assert differences(read_table(trace.out_path), three, types, exact_here()) == []


def test_a_packaged_fmi3_detector_runs_from_its_resources(tmp_path):
    """A packaged FMI 3.0 detector (its start values and reference inside, its own instantiation
    token) finds them through FMI 3.0's resourcePath: the golden trace with no start value given."""
    trace = TRACES["KaMdtwDetector"]
    fmu = build_fmu("KaMdtwDetector", tmp_path, fmi_version="3.0", start_values=trace.start,
                    resources={trace.start["referenceFile"]: HERE / trace.start["referenceFile"]})
    md = read_model_description(str(fmu))
    assert validate_fmu(str(fmu)) == [] and "+" in md.instantiationToken
    types = variable_types(fmu)
    with contextlib.redirect_stdout(io.StringIO()):
        result = simulate_fmu(str(fmu), input=input_signals(trace, types), output=list(trace.outputs),
                              stop_time=len(read_table(trace.in_path)["time"]) * H, output_interval=H)
    run = cells({name: result[name] for name in ("time", *trace.outputs)}, types)
    assert differences(read_table(trace.out_path), run, types, exact_here()) == []


# ---------------------------------------------------------------- through fmpy's FMU3Slave
class Instance:
    """An FMI 3.0 instance of an FMU file, its log messages kept as (status, message)."""

    def __init__(self, fmu: Path, unzipped: Path, name: str = "fmi3", token: str | None = None):
        self.md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []
        self.slave = FMU3Slave(guid=token or self.md.instantiationToken, unzipDirectory=str(unzipped),
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.slave.instantiate(logMessage=lambda env, status, category, message:
                               self.messages.append((status, message.decode())))

    def errors(self) -> list[str]:
        return [message for status, message in self.messages if status == fmi3Error]

    def outputs(self) -> list[float]:
        return self.slave.getFloat64([u.variable.valueReference for u in self.md.outputs if u.variable.type == "Float64"])


@pytest.fixture
def robot(fmu3_dir, tmp_path):
    fmu = fmu3_dir / "RobotDynamics.fmu"
    unzipped = Path(extract(str(fmu), str(tmp_path / "robot")))
    made = []

    def instance(**kwargs) -> Instance:
        made.append(Instance(fmu, unzipped, **kwargs))
        return made[-1]
    yield instance
    for each in made:
        with contextlib.suppress(Exception):
            each.slave.freeInstance()


def started(robot: Instance) -> Instance:
    """Initialized with noise on the torques and a move of joint 1 commanded."""
    robot.slave.setFloat64([robot.vr["noise.torque"]], [0.05])
    robot.slave.setInt32([robot.vr["noise.seed"]], [7])
    robot.slave.enterInitializationMode(startTime=0.0)
    robot.slave.exitInitializationMode()
    robot.slave.setFloat64([robot.vr["joint[1].qRef"]], [0.3])
    return robot


def steps(robot: Instance, t: float, n: int) -> list[list[float]]:
    """n steps from t, each step's flags checked: the outputs after each."""
    rows = []
    for k in range(n):
        event, terminate, early, last = robot.slave.doStep(t + k * H, H)
        assert (event, terminate, early) == (False, False, False) and last == t + k * H + H
        rows.append(robot.outputs())
    return rows


def test_fmu_state_round_trip_in_one_instance_and_into_another(robot):
    one = started(robot())
    steps(one, 0.0, 20)
    state = one.slave.getFMUState()
    serialized = one.slave.serializeFMUState(state)
    after = steps(one, 20 * H, 25)
    one.slave.setFMUState(state)                       # back to t = 20 h: the same 25 steps again
    assert one.slave.getFloat64([0]) == [20 * H]       # time, the independent variable
    assert steps(one, 20 * H, 25) == after
    one.slave.freeFMUState(state)
    other = robot(name="other")                        # a fresh instance, from the serialized bytes
    other.slave.setFMUState(other.slave.deserializeFMUState(serialized))
    assert steps(other, 20 * H, 25) == after
    assert one.errors() == [] and other.errors() == []


def test_bad_input_gets_fmi3_error_and_a_logged_message(robot):
    fmu = robot()
    cases = [
        (lambda: fmu.slave.doStep(0.0, H), "fmi3DoStep is not allowed in state 'instantiated'"),
        (lambda: fmu.slave.setInt32([fmu.vr["nJoints"]], [99]), "fmi3SetInt32: nJoints = 99 is outside [1, 7]"),
        (lambda: fmu.slave.setFloat64([fmu.vr["nJoints"]], [3.0]),
         f"fmi3SetFloat64: value reference {fmu.vr['nJoints']} (nJoints) is a Int32, not a Float64"),
        (lambda: fmu.slave.setFloat64([0], [1.0]), "fmi3SetFloat64: cannot set time (value reference 0)"),
        (lambda: fmu.slave.getFloat64([999999]), "fmi3GetFloat64: unknown value reference 999999"),
        (lambda: fmu.slave.getInt64([fmu.vr["nJoints"]]),
         "fmi3GetInt64: value reference 1 (nJoints) is a Int32, not a Int64 (RobotDynamics has no Int64 variables)"),
        (lambda: fmu.slave.setFloat64([fmu.vr["noise.torque"]], [float("nan")]), "noise.torque = nan is not finite"),
    ]
    for call, message in cases:
        before = len(fmu.errors())
        with pytest.raises(FMICallException) as info:
            call()
        assert info.value.status == fmi3Error
        assert any(message in m for m in fmu.errors()[before:]), (message, fmu.errors()[before:])
    started(fmu)                                      # still usable after refused calls
    steps(fmu, 0.0, 3)
    serialized = bytearray(fmu.slave.serializeFMUState(fmu.slave.getFMUState()))
    serialized[len(serialized) // 2] ^= 0x10
    with pytest.raises(FMICallException) as info:
        fmu.slave.deserializeFMUState(bytes(serialized))
    assert info.value.status == fmi3Error
    assert any(m.startswith("fmi3DeserializeFMUState: the state's checksum does not match") for m in fmu.errors())
    assert fmu.slave.fmi3GetVersion() == b"3.0"


def test_a_wrong_instantiation_token_is_refused_with_a_message(fmu3_dir, tmp_path):
    fmu = fmu3_dir / "KaMdtwDetector.fmu"
    unzipped = Path(extract(str(fmu), str(tmp_path / "d")))
    messages = []
    slave = FMU3Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=str(unzipped),
                      modelIdentifier="KaMdtwDetector", instanceName="wrong")
    with pytest.raises(Exception, match="Failed to instantiate"):
        slave.instantiate(logMessage=lambda env, status, category, message: messages.append((status, message.decode())))
    assert [s for s, _ in messages] == [fmi3Error]
    assert messages[0][1].startswith("instantiationToken {00000000-0000-0000-0000-000000000000} does not match this "
                                     "binary's {")


def test_the_detectors_state_errors_name_the_fmi3_function(fmu3_dir, tmp_path):
    """The models' own messages name the functions of the FMI version they run in: a detector that
    ends its teach phase at fmi3Terminate, unable to store the reference, says so with fmi3Error."""
    fmu = fmu3_dir / "KaMdtwDetector.fmu"
    det = Instance(fmu, Path(extract(str(fmu), str(tmp_path / "d"))))
    det.slave.setString([det.vr["referenceOutputFile"]], [str(tmp_path / "no such folder" / "ref.csv")])
    det.slave.setInt32([det.vr["window"]], [5])
    det.slave.enterInitializationMode(startTime=0.0)
    det.slave.exitInitializationMode()
    det.slave.setBoolean([det.vr["teach"]], [True])
    for k in range(10):
        det.slave.setFloat64([det.vr["joint[1].q"]], [0.01 * k])
        det.slave.doStep(k * H, H)
    with pytest.raises(FMICallException) as info:
        det.slave.terminate()
    assert info.value.status == fmi3Error
    assert any(m.startswith("at fmi3Terminate: the taught reference (10 samples) was not stored") for m in det.errors())
    det.slave.freeInstance()


def test_cross_compiled_fmi3_binaries_go_to_fmi3_folders(tmp_path):
    """`--platforms` with `--fmi-version 3`: the same zig builds as FMI 2.0's, each in FMI 3.0's folder
    of its architecture (here win64: x86_64-windows), the DLL exporting the native build's fmi3
    functions (tests/test_platforms.py checks every platform's FMI 2.0 binaries further)."""
    pytest.importorskip("ziglang", reason="zig is not installed (pip install ziglang, part of the [test] extra)")
    from test_platforms import defined_dynamic, dll_exports
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["build", "--fmi-version", "3", "--platforms", "win64", "--out", str(tmp_path)]) == 0
    for name in FMU_NAMES:
        fmu = tmp_path / f"{name}.fmu"
        assert validate_fmu(str(fmu)) == []
        tree = Path(extract(str(fmu), str(tmp_path / name)))
        assert sorted(p.name for p in (tree / "binaries").iterdir()) == ["x86_64-linux", "x86_64-windows"]
        native = defined_dynamic(tree / "binaries" / "x86_64-linux" / f"{name}.so")
        assert len(native) == 75 and all(n.startswith("fmi3") for n in native)
        assert dll_exports(tree / "binaries" / "x86_64-windows" / f"{name}.dll") == native


def test_kamdtw_package_writes_the_cells_detector_as_fmi3_with_the_fmi2_packages_outputs(tmp_path):
    """`kamdtw package --fmi-version 3`: a taught and calibrated cell's detector (its reference,
    thresholds and the cell's settings inside) as an FMI 3.0 FMU that validates and, fed the same
    samples by fmpy.simulate_fmu, gives the FMI 2.0 package's outputs bit for bit, alarms included."""
    import numpy as np
    from test_workflow import SMALL
    cell = tmp_path / "small.toml"
    cell.write_text(SMALL)
    out = tmp_path / "cell"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["teach", str(cell), "--out", str(out)]) == 0
        assert main(["calibrate", str(cell), "--reference", str(out / "reference.csv"), "--out", str(out)]) == 0
        inputs = [str(cell), "--reference", str(out / "reference.csv"), "--thresholds", str(out / "thresholds.json")]
        assert main(["package", *inputs, "--out", str(tmp_path / "two.fmu")]) == 0
        assert main(["package", *inputs, "--fmi-version", "3", "--out", str(tmp_path / "three.fmu")]) == 0
    three, two = tmp_path / "three.fmu", tmp_path / "two.fmu"
    assert validate_fmu(str(three)) == [] and read_model_description(str(three)).fmiVersion == "3.0"
    assert {"resources/reference.csv", "resources/startValues.txt"} <= set(zipfile.ZipFile(three).namelist())
    # the reference's own samples, a 25 N m bump on J3 from its middle on: the detector matches and alarms
    from harness.detect.reference import read_reference
    q, deviation = read_reference(out / "reference.csv")[:2]
    n, step = len(q), 0.008
    names = [f"joint[{k}].{what}" for what in ("q", "tau") for k in range(1, 7)]
    signals = np.zeros(n, dtype=[("time", float)] + [(name, float) for name in names])
    signals["time"] = step * np.arange(n)
    for k in range(1, 7):
        signals[f"joint[{k}].q"] = q[:, k - 1]
        signals[f"joint[{k}].tau"] = deviation[:, k - 1] + (25.0 * (np.arange(n) > n // 2) if k == 3 else 0.0)
    outputs = ["alarm", "ready", *(f"joint[{k}].cost" for k in range(1, 7)), "force.cost"]
    with contextlib.redirect_stdout(io.StringIO()):
        runs = [simulate_fmu(str(fmu), input=signals, output=outputs, stop_time=(n - 1) * step, output_interval=step)
                for fmu in (two, three)]
    for name in outputs:
        np.testing.assert_array_equal(runs[1][name], runs[0][name], err_msg=name)
    assert runs[1]["alarm"].any() and runs[1]["ready"].any()
