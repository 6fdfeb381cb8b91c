"""NaN and inf where an FMU takes finite numbers only: every Real parameter and input of both
variable tables, except the detector's measurements (a non-finite sample is dropped, as documented).
A NaN threshold is never exceeded: it would switch the alarm off unseen. The layer refuses such a
value with fmi2Error naming the variable, whether it comes from fmi2SetReal (before or during a
run), from a packaged startValues.txt, or from a restored FMU state."""
import math
import re
import struct

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException

from conftest import raw_slave
from harness.fmi.build import build_fmu
from harness.fmi.driver import Fmu, FmuError
from test_layer_hardening import with_resource
from test_state_integrity import reseal, serialized

NON_FINITE = [math.nan, math.inf, -math.inf]
# the detector's measurements: documented to take a NaN or inf (the sample is dropped, rejectedSamples counts it)
MEASUREMENTS = {"q", "tau", "tauNominal", "qd", "qdd"}


def shown(value: float) -> str:
    return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")


def takes_non_finite(fmu_name: str, name: str) -> bool:
    return fmu_name == "KaMdtwDetector" and name.startswith("joint[") and name.split(".", 1)[1] in MEASUREMENTS


@pytest.mark.parametrize("fmu_name", ["KaMdtwDetector", "RobotDynamics"])
def test_every_real_parameter_and_input_refuses_nan_unless_the_table_allows_it(tmp_path, fmu_name):
    """fmi2SetReal of NaN and of inf on each Real parameter and input of the FMU, one at a time."""
    fmu = build_fmu(fmu_name, tmp_path)
    reals = [v for v in read_model_description(str(fmu)).modelVariables
             if v.type == "Real" and v.causality in ("parameter", "input")]
    assert len(reals) > 40
    messages: list[str] = []
    slave = raw_slave(fmu, messages, "sweep")
    try:
        for v in reals:
            for value in (math.nan, -math.inf):
                del messages[:]
                if takes_non_finite(fmu_name, v.name):
                    slave.setReal([v.valueReference], [value])          # accepted: the step drops the sample
                    assert messages == []
                else:
                    with pytest.raises(FMICallException):
                        slave.setReal([v.valueReference], [value])
                    assert messages == [f"fmi2SetReal: {v.name} = {shown(value)} is not finite"], v.name
                    assert math.isfinite(slave.getReal([v.valueReference])[0]), f"{v.name} was changed"
    finally:
        slave.freeInstance()


@pytest.fixture(scope="module")
def detector(tmp_path_factory):
    return build_fmu("KaMdtwDetector", tmp_path_factory.mktemp("finite"))


def teach_then_deviate(fmu: Fmu, deviation: float, steps: int) -> list[bool]:
    """Teach 20 samples of q moving with no deviation, then monitor them again with joint 2 off by
    deviation; the alarm after each monitored step."""
    q = np.linspace(0.0, 1.0, 20)
    alarms = []
    for s in range(20 + steps):
        fmu.set({"joint[1].q": q[s % 20], "joint[2].tau": deviation if s >= 20 else 0.0, "teach": s < 20})
        fmu.do_step(0.008)
        if s >= 20:
            alarms.append(fmu.get(["joint[2].alarm"])["joint[2].alarm"])
    return alarms


@pytest.mark.parametrize("name", ["joint[2].threshold", "force.threshold"])
@pytest.mark.parametrize("value", NON_FINITE, ids=shown)
def test_a_non_finite_threshold_before_the_run_is_an_error(detector, name, value):
    with pytest.raises(FmuError) as info:
        Fmu(detector, start_values={name: value})
    assert f"fmi2SetReal: {name} = {shown(value)} is not finite" in str(info.value)


@pytest.mark.parametrize("value", NON_FINITE, ids=shown)
def test_a_non_finite_threshold_during_the_run_is_refused_and_the_alarm_stays_on(detector, value):
    with Fmu(detector, start_values={"window": 5, "joint[2].threshold": 0.5}) as fmu:
        assert teach_then_deviate(fmu, 3.0, 8)[-1]
        with pytest.raises(FmuError, match=rf"fmi2SetReal: joint\[2\]\.threshold = {shown(value)} is not finite"):
            fmu.set({"joint[2].threshold": value})
        assert fmu.get(["joint[2].threshold"]) == {"joint[2].threshold": 0.5}
        fmu.set({"joint[1].q": 0.5, "joint[2].tau": 3.0})
        fmu.do_step(0.008)
        assert fmu.get(["joint[2].alarm", "alarm"]) == {"joint[2].alarm": True, "alarm": True}
        fmu.set({"joint[2].threshold": 0.0})            # <= 0 still switches the channel off
        fmu.do_step(0.008)
        assert fmu.get(["joint[2].alarm"]) == {"joint[2].alarm": False}


@pytest.mark.parametrize("fmu_name,name", [("KaMdtwDetector", "joint[3].threshold"),
                                           ("KaMdtwDetector", "force.threshold"),
                                           ("RobotDynamics", "payload.inertia.xx")])
def test_a_non_finite_value_in_start_values_txt_is_an_error_at_instantiation(tmp_path, fmu_name, name):
    with pytest.raises(ValueError, match=rf"start value for {re.escape(name)}: inf is not finite"):
        build_fmu(fmu_name, tmp_path, start_values={name: math.inf})      # the package refuses it
    packaged = build_fmu(fmu_name, tmp_path, start_values={name: 1.5})
    edited = with_resource(packaged, tmp_path / "Edited.fmu", "startValues.txt",
                           f"# edited by hand\n{name} = inf\n".encode())
    with pytest.raises(FmuError) as info:
        Fmu(edited)
    assert f"startValues.txt: {name} = inf is not finite" in str(info.value)


def test_a_restored_state_with_a_nan_threshold_is_refused(detector):
    marker = 0.4242424242424242                          # the threshold's bytes are found by their value
    with Fmu(detector, start_values={"window": 5, "joint[2].threshold": marker}) as fmu:
        teach_then_deviate(fmu, 3.0, 2)
        blob = bytearray(serialized(fmu))
        at = blob.find(struct.pack("<d", marker))
        assert at > 0 and blob.find(struct.pack("<d", marker), at + 1) < 0
        blob[at:at + 8] = struct.pack("<d", math.nan)
        copy = fmu.slave.deSerializeFMUstate(reseal(blob))
        with pytest.raises(FMICallException):
            fmu.slave.setFMUstate(copy)
        fmu.slave.freeFMUstate(copy)
    assert any("fmi2SetFMUstate (corrupt state?): joint[2].threshold = nan is not finite" in m.message
               for m in fmu.messages)


def test_the_robots_payload_set_nan_during_a_run_is_refused_by_name(tmp_path):
    """payload.* is tunable: a NaN inertia once reached the dynamics and came out as a 'singular mass
    matrix' error naming a joint's output."""
    with Fmu(build_fmu("RobotDynamics", tmp_path)) as fmu:
        fmu.do_step(0.008)
        with pytest.raises(FmuError, match=r"fmi2SetReal: payload\.com\.z = nan is not finite"):
            fmu.set({"payload.com.z": math.nan})
        fmu.set({"payload.attached": True})
        fmu.do_step(0.008)
        assert all(math.isfinite(x) for x in fmu.get([f"joint[{k}].tau" for k in range(1, 7)]).values())


def test_a_dropped_measurement_sample_keeps_its_documented_behaviour(detector):
    with Fmu(detector, start_values={"window": 5}) as fmu:
        teach_then_deviate(fmu, 0.0, 1)
        before = fmu.get(["windowFill", "rejectedSamples"])
        fmu.set({"joint[4].tauNominal": math.inf})
        fmu.do_step(0.008)
        assert fmu.get(["windowFill", "rejectedSamples"]) == {"windowFill": before["windowFill"],
                                                              "rejectedSamples": before["rejectedSamples"] + 1}
        assert any("joint[4].tauNominal is not finite; sample rejected" in w for w in fmu.warnings())
