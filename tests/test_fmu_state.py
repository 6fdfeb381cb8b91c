"""FMU state (fmi2Get/Set/Serialize/DeSerializeFMUstate) of both FMUs: a master rolls back or moves
an instance mid-run and gets bit-identical results."""
import zlib

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from harness.fmi.driver import Fmu
from harness.model.robots import load_robot
from harness.sim.servo import design_gains
from test_detector_fmu import vp6242_cycle


def detector_inputs(q, dev, s, teach):
    values = {f"joint[{k + 1}].q": q[s, k] for k in range(6)}
    values.update({f"joint[{k + 1}].tau": dev[s, k] for k in range(6)})
    values["teach"] = teach
    return values


DETECTOR_OUT = [f"joint[{k}].{o}" for o in ("cost", "rawCost", "matchStart", "matchEnd", "scaled") for k in range(1, 7)] + \
    ["ready", "windowFill", "referenceLength"]


def run_detector_steps(fmu, q, dev, steps, teach_until):
    rows = []
    for s in steps:
        fmu.set(detector_inputs(q, dev, s, s < teach_until))
        fmu.do_step(0.008)
        rows.append(fmu.get(DETECTOR_OUT))
    return rows


def test_detector_rolls_back_mid_window_bit_identically(detector_fmu):
    q, dev = vp6242_cycle(n=200, seed=5)
    with Fmu(detector_fmu, start_values={"window": 30}) as fmu:
        run_detector_steps(fmu, q, dev, range(0, 150), teach_until=120)       # taught, window half full
        state = fmu.slave.getFMUstate()
        first = run_detector_steps(fmu, q, dev, range(150, 200), teach_until=120)
        fmu.slave.setFMUstate(state)
        again = run_detector_steps(fmu, q, dev, range(150, 200), teach_until=120)
        fmu.slave.freeFMUstate(state)
    assert first == again and first[-1]["ready"]


def test_detector_state_moves_to_another_instance(detector_fmu):
    q, dev = vp6242_cycle(n=200, seed=6)
    with Fmu(detector_fmu, start_values={"window": 30}) as a:
        run_detector_steps(a, q, dev, range(0, 140), teach_until=120)
        state = a.slave.getFMUstate()
        blob = a.slave.serializeFMUstate(state)
        a.slave.freeFMUstate(state)
        expected = run_detector_steps(a, q, dev, range(140, 200), teach_until=120)
    with Fmu(detector_fmu, start_values={"window": 5}) as b:                  # other parameters: replaced
        state = b.slave.deSerializeFMUstate(blob)
        b.slave.setFMUstate(state)
        b.slave.freeFMUstate(state)
        got = run_detector_steps(b, q, dev, range(140, 200), teach_until=120)
    assert got == expected


def test_robot_rolls_back_with_its_noise(robot_fmu_path):
    robot = load_robot("vp6242")
    params = robot.fmu_parameters(design_gains(robot)[0], **{"noise.torque": 0.1, "payload.mass": 1.0})
    names = [f"joint[{k}].{o}" for o in ("q", "qd", "tau", "tauNominal") for k in range(1, 7)]

    def steps(fmu, n0, n1):
        rows = []
        for s in range(n0, n1):
            fmu.set({"joint[2].qRef": 0.5 * np.sin(s / 40), "payload.attached": s > 60, "force.tool.z": 5.0 * (s > 80)})
            fmu.do_step(0.008)
            rows.append(fmu.get(names))
        return rows

    with Fmu(robot_fmu_path, start_values=params) as fmu:
        steps(fmu, 0, 70)
        state = fmu.slave.getFMUstate()
        blob = fmu.slave.serializeFMUstate(state)
        first = steps(fmu, 70, 120)
        fmu.slave.setFMUstate(state)
        fmu.slave.freeFMUstate(state)
        assert steps(fmu, 70, 120) == first
    with Fmu(robot_fmu_path, start_values=params) as other:
        state = other.slave.deSerializeFMUstate(blob)
        other.slave.setFMUstate(state)
        other.slave.freeFMUstate(state)
        assert steps(other, 70, 120) == first


def test_corrupt_states_are_refused(detector_fmu):
    with Fmu(detector_fmu) as fmu:
        state = fmu.slave.getFMUstate()
        blob = bytearray(fmu.slave.serializeFMUstate(state))
        fmu.slave.freeFMUstate(state)
        for bad, message in ((bytes(blob[:20]), "truncated"), (b"X" * len(blob), "not a state of KaMdtwDetector"),
                             (bytes(blob) + b"\0", "sizes are inconsistent")):
            with pytest.raises(FMICallException):
                fmu.slave.deSerializeFMUstate(bad)
            assert any(message in m.message for m in fmu.messages), message


@pytest.mark.parametrize("which", ["detector", "robot"])
def test_state_claiming_initialized_without_workspace_is_refused(which, detector_fmu, robot_fmu_path):
    """A state taken before initialization, corrupted to claim it was taken after: restoring it
    must not leave an initialized instance without its workspace (a doStep would then crash)."""
    with Fmu(detector_fmu if which == "detector" else robot_fmu_path) as fmu:
        fmu.slave.reset()                          # instantiated: no workspace yet
        state = fmu.slave.getFMUstate()
        blob = bytearray(fmu.slave.serializeFMUstate(state))
        fmu.slave.freeFMUstate(state)
        blob[48:52] = (2).to_bytes(4, "little")   # StateHeader.fmu_state := step complete
        with pytest.raises(FMICallException):             # with its checksum (the last 4 bytes) made right
            fmu.slave.deSerializeFMUstate(bytes(blob[:-4]) + zlib.crc32(blob[:-4]).to_bytes(4, "little"))
        assert any("does not match its workspace" in m.message for m in fmu.messages)
        blob[48:52] = (0).to_bytes(4, "little")   # and the untouched state still restores
        fmu.slave.setFMUstate(fmu.slave.deSerializeFMUstate(bytes(blob)))
