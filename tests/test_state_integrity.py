"""Serialized FMU states from outside: every single bit flip is refused (a CRC-32 over the bytes, the
same as zlib's), and a forged state with a right checksum still meets the instance's own
parameters (a detector capacity beyond referenceCapacity is refused before anything is reserved)."""
import struct
import zlib

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from harness.fmi.driver import Fmu
from harness.detect.reference import write_reference

HEADER = 96          # StateHeader: magic, GUID, FMI state, has_model, time, start time, three sizes
SIZES = struct.Struct("<3Q")


def reseal(blob: bytearray) -> bytes:
    """A state's bytes with its checksum made right again (what a forger would do)."""
    blob[-4:] = struct.pack("<I", zlib.crc32(bytes(blob[:-4])))
    return bytes(blob)


def detector_steps(fmu, n, seed, teach_until=0):
    rng = np.random.default_rng(seed)
    rows = []
    for s in range(n):
        fmu.set({**{f"joint[{k}].q": rng.normal() for k in range(1, 7)},
                 **{f"joint[{k}].tau": rng.normal() for k in range(1, 7)}, "teach": s < teach_until})
        fmu.do_step(0.008)
        rows.append(fmu.get([f"joint[{k}].cost" for k in range(1, 7)] + ["referenceLength", "windowFill"]))
    return rows


def robot_steps(fmu, n, seed):
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n):
        fmu.set({f"joint[{k}].qRef": 0.1 * rng.normal() for k in range(1, 7)})
        fmu.do_step(0.008)
        rows.append(fmu.get([f"joint[{k}].{o}" for o in ("q", "tau") for k in range(1, 7)]))
    return rows


def serialized(fmu) -> bytes:
    state = fmu.slave.getFMUstate()
    blob = fmu.slave.serializeFMUstate(state)
    fmu.slave.freeFMUstate(state)
    return bytes(blob)


def test_the_checksum_is_crc32_of_the_bytes_before_it(detector_fmu):
    with Fmu(detector_fmu, start_values={"window": 4, "referenceCapacity": 16}) as fmu:
        detector_steps(fmu, 10, seed=1, teach_until=8)
        blob = serialized(fmu)
    assert struct.unpack("<I", blob[-4:])[0] == zlib.crc32(blob[:-4])


@pytest.mark.parametrize("which", ["detector", "robot"])
def test_every_single_bit_flip_is_refused_or_harmless(which, detector_fmu, robot_fmu_path):
    """Each bit of a serialized state flipped in turn: the state is refused, or (never seen with the
    checksum) it restores to an instance that runs on exactly as the unflipped one."""
    if which == "detector":
        fmu = Fmu(detector_fmu, start_values={"window": 4, "referenceCapacity": 16})
        detector_steps(fmu, 10, seed=1, teach_until=8)
        def run():
            return detector_steps(fmu, 6, seed=2)
    else:
        fmu = Fmu(robot_fmu_path)
        robot_steps(fmu, 5, seed=1)
        def run():
            return robot_steps(fmu, 4, seed=2)
    with fmu:
        blob = serialized(fmu)
        state = fmu.slave.deSerializeFMUstate(blob)
        fmu.slave.setFMUstate(state)
        expected = run()
        refused = harmless = 0
        for bit in range(8 * len(blob)):
            flipped = bytearray(blob)
            flipped[bit // 8] ^= 1 << (bit % 8)
            try:
                copy = fmu.slave.deSerializeFMUstate(bytes(flipped))
            except Exception:
                refused += 1
                continue
            try:
                fmu.slave.setFMUstate(copy)
            except Exception:
                refused += 1
                continue
            finally:
                fmu.slave.freeFMUstate(copy)
            assert run() == expected, f"bit {bit} restored to an instance that runs differently"
            harmless += 1
            fmu.slave.setFMUstate(state)
        fmu.slave.freeFMUstate(state)
    assert refused + harmless == 8 * len(blob) and refused > 0
    assert any("checksum does not match" in m.message for m in fmu.messages)


def model_part(blob: bytes) -> int:
    """Offset of the model's snapshot in a state (after the header, the variables and the strings)."""
    variables, strings, _ = SIZES.unpack_from(blob, HEADER - SIZES.size)
    return HEADER + variables + strings


@pytest.mark.parametrize("capacity", [50_000_000, 1_000_000, 12344])
def test_a_forged_detector_capacity_is_refused(detector_fmu, capacity):
    with Fmu(detector_fmu, start_values={"window": 4, "referenceCapacity": 12345}) as fmu:
        detector_steps(fmu, 10, seed=1, teach_until=8)
        blob = bytearray(serialized(fmu))
        at = model_part(blob)
        found = blob.find(struct.pack("<i", 12345), at)      # the detector's config.capacity
        assert found > at
        blob[found:found + 4] = struct.pack("<i", capacity)
        copy = fmu.slave.deSerializeFMUstate(reseal(blob))   # the checksum is right: the bytes pass
        with pytest.raises(FMICallException):
            fmu.slave.setFMUstate(copy)
        fmu.slave.freeFMUstate(copy)
    assert any(f"capacity {capacity}" in m.message and "referenceCapacity 12345" in m.message for m in fmu.messages)


def test_a_capacity_from_a_longer_reference_file_still_restores(detector_fmu, tmp_path):
    """initialize gives a reference file longer than referenceCapacity the room it needs: such a
    state is genuine and restores, bit-identically."""
    rng = np.random.default_rng(3)
    ref = write_reference(tmp_path / "ref.csv", rng.normal(size=(30, 6)), rng.normal(size=(30, 6)))
    params = {"window": 4, "referenceCapacity": 10, "referenceFile": str(ref)}
    with Fmu(detector_fmu, start_values=params) as fmu:
        detector_steps(fmu, 5, seed=4)
        blob = serialized(fmu)
        expected = detector_steps(fmu, 8, seed=5)
    with Fmu(detector_fmu, start_values=params) as other:
        state = other.slave.deSerializeFMUstate(blob)
        other.slave.setFMUstate(state)
        other.slave.freeFMUstate(state)
        assert detector_steps(other, 8, seed=5) == expected
    assert expected[-1]["referenceLength"] == 30
