"""FMI compliance beyond validation: the resources URI decoded (spaces, percent-encoding), many
instances in one process without shared state, fmi2Reset, calls in the wrong state."""
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from harness.fmi.build import build_fmu
from harness.detect.twin import run_detector
from harness.fmi.driver import Fmu
from harness.detect.reference import write_reference
from conftest import raw_slave, rebuild_with_fmpy
from test_detector_fmu import vp6242_cycle


def test_resources_in_a_folder_with_spaces_and_percent_signs(tmp_path):
    q, dev = vp6242_cycle(n=120, seed=8)
    ref = write_reference(tmp_path / "ref.csv", q, dev)
    fmu = build_fmu("KaMdtwDetector", tmp_path / "cell 1 %20 & more", resources={"taught cell.csv": ref})
    out = run_detector(fmu, q[40:70], dev[40:70], parameters={"window": 30, "referenceFile": "taught cell.csv"})
    assert out["referenceLength"][-1] == 120 and out["ready"][-1]
    assert (out.joints("joint[k].matchStart")[-1, 1], out.joints("joint[k].matchEnd")[-1, 1]) == (40, 69)


def test_uri_decoding_of_the_resource_location(tmp_path, detector_fmu):
    # fmpy hands over file:///... URIs; here an instance is made with a percent-encoded one by hand
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    q, dev = vp6242_cycle(n=60, seed=9)
    target = tmp_path / "a b%c"
    unzipped = extract(str(detector_fmu), str(target))
    (target / "resources").mkdir(exist_ok=True)
    write_reference(target / "resources" / "r.csv", q, dev)
    md = read_model_description(unzipped)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="KaMdtwDetector", instanceName="uri")
    slave.instantiate()            # resourceLocation = Path(unzipped, "resources").as_uri(): "a%20b%25c"
    assert "%20" in (target / "resources").as_uri() and "%25" in (target / "resources").as_uri()
    slave.setupExperiment(startTime=0)
    slave.enterInitializationMode()
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    slave.setString([vrs["referenceFile"]], ["r.csv"])
    slave.setInteger([vrs["window"]], [10])
    slave.exitInitializationMode()
    assert slave.getInteger([vrs["referenceLength"]]) == [60]
    slave.terminate()
    slave.freeInstance()


def test_many_instances_in_one_process_do_not_share_state(detector_fmu):
    q, dev = vp6242_cycle(n=160, seed=10)
    teach = np.arange(160) < 100
    alone = run_detector(detector_fmu, q, dev, teach=teach, parameters={"window": 20})
    instances = [Fmu(detector_fmu, start_values={"window": 20}, instance_name=f"d{i}") for i in range(8)]
    try:
        costs = [[] for _ in instances]
        for s in range(160):                      # interleaved, each with its own signal scale
            for i, fmu in enumerate(instances):
                scale = 1.0 + i
                fmu.set({**{f"joint[{k + 1}].q": q[s, k] for k in range(6)},
                         **{f"joint[{k + 1}].tau": scale * dev[s, k] for k in range(6)}, "teach": bool(teach[s])})
                fmu.do_step(0.008)
                costs[i].append(fmu.get(["joint[2].cost"])["joint[2].cost"])
    finally:
        for fmu in instances:
            fmu.close()
    np.testing.assert_array_equal(costs[0], alone.joints("joint[k].cost")[:, 1])
    np.testing.assert_allclose(costs[3], 4.0 * alone.joints("joint[k].cost")[:, 1], rtol=1e-12)


def test_reset_returns_to_start_values(detector_fmu):
    q, dev = vp6242_cycle(n=80, seed=11)
    with Fmu(detector_fmu, start_values={"window": 10}) as fmu:
        for s in range(80):
            fmu.set({**{f"joint[{k + 1}].q": q[s, k] for k in range(6)},
                     **{f"joint[{k + 1}].tau": dev[s, k] for k in range(6)}, "teach": s < 50})
            fmu.do_step(0.008)
        assert fmu.get(["referenceLength"])["referenceLength"] == 50
        fmu.slave.reset()
        assert fmu.get(["window", "referenceLength"]) == {"window": 100, "referenceLength": 0}
        fmu.slave.setupExperiment(startTime=0)
        fmu.slave.enterInitializationMode()
        fmu.set({"window": 30})                 # fixed parameters are settable again after a reset
        fmu.slave.exitInitializationMode()
        assert fmu.get(["window", "ready"]) == {"window": 30, "ready": False}


def test_calls_in_the_wrong_state_are_errors(detector_fmu):
    messages = []
    slave = raw_slave(detector_fmu, messages, "state")
    with pytest.raises(FMICallException):
        slave.doStep(0.0, 0.008)                # before initialization
    with pytest.raises(FMICallException):
        slave.exitInitializationMode()          # not in initialization mode
    assert "fmi2DoStep is not allowed in state 'instantiated'" in messages
    assert "fmi2ExitInitializationMode is not allowed in state 'instantiated'" in messages
    slave.freeInstance()


def test_null_arrays_are_errors_not_crashes(detector_fmu):
    messages = []
    slave = raw_slave(detector_fmu, messages, "null")
    for function in ("fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2SetBoolean", "fmi2GetString"):
        raw = getattr(slave.dll, function)
        assert raw(slave.component, None, 2, None) == 3          # fmi2Error
        assert f"{function}: NULL array for 2 values" in messages
    assert slave.dll.fmi2GetFMUstate(slave.component, None) == 3
    slave.freeInstance()


def test_robot_sources_rebuild_with_fmpy_compile(robot_fmu_path, tmp_path):
    from harness.fmi.driver import run_fmu
    rebuilt = rebuild_with_fmpy(robot_fmu_path, tmp_path)
    inputs = {"joint[2].qRef": np.linspace(0, 0.5, 100), "payload.attached": np.arange(100) > 40}
    a = run_fmu(rebuilt, inputs, ["joint[2].q", "joint[2].tau"])
    b = run_fmu(robot_fmu_path, inputs, ["joint[2].q", "joint[2].tau"])
    np.testing.assert_allclose(a["joint[2].tau"], b["joint[2].tau"], rtol=1e-12, atol=1e-12)


def test_a_packaged_fmu_has_its_own_guid_and_runs(tmp_path):
    # other start values make another FMU: its own GUID, which the same binary accepts as its variant
    import xml.etree.ElementTree as ET
    import zipfile

    from fmpy import simulate_fmu
    from fmpy.validation import validate_fmu
    plain = build_fmu("KaMdtwDetector", tmp_path / "plain")
    packaged = build_fmu("KaMdtwDetector", tmp_path / "packaged", start_values={"window": 7})
    other = build_fmu("KaMdtwDetector", tmp_path / "other", start_values={"window": 8})

    def guid(fmu):
        return ET.fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml")).get("guid")
    assert guid(packaged).startswith(guid(plain) + "+") and len(guid(packaged)) == len(guid(plain)) + 17
    assert guid(packaged) != guid(other)
    assert validate_fmu(str(packaged)) == []
    simulate_fmu(str(packaged), stop_time=0.04, output_interval=0.008)
    # a GUID that is neither the binary's nor a variant of it is refused, naming both forms
    last_digit_changed = guid(plain)[:-2] + ("1" if guid(plain)[-2] == "0" else "0") + "}"
    for wrong in (guid(plain) + "+zz", last_digit_changed, guid(packaged) + "0"):
        messages = []
        with pytest.raises(Exception, match="instantiate"):
            raw_slave(plain, messages, "wrong", guid=wrong)
        assert any("nor a packaged variant" in m for m in messages), messages
