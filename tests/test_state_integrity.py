"""Serialized FMU states from outside: every single bit flip is refused (a CRC-32 over the bytes, the
same as zlib's), and a forged state with a right checksum still meets the instance's own
parameters (a detector capacity beyond referenceCapacity is refused before anything is reserved)."""
import math
import struct
import zlib

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from harness.fmi.detector_settings import DetectorSettings
from harness.detect.native_detector import strips_supported
from harness.detect.reference import write_reference
from harness.fmi.driver import Fmu, FmuError
from harness.fmi.variables import DETECTOR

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


# ---------------------------------------------------------------- forged states with a right checksum
# A forger can rewrite any value and the checksum after it. A restored state must hold only what a
# run of the detector can: samples it accepted (finite, within its limit of 1e300, levers not
# negative), matches inside the reference. Anything else is refused by fmi2SetFMUstate, naming what
# is wrong, and the instance never steps on it (a NaN reference crashed the strips matchers).

N_JOINTS, WINDOW, TAUGHT = 6, 4, 10
MAX_JOINTS = DETECTOR.max_joints      # the library's KAMDTW_MAX_JOINTS: the struct's arrays' length
FORGED_MATCHERS = {0: "auto", 1: "plain", 2: "lanes", 3: "strips", 4: "strips-avx2"}


class DetectorState:
    """A serialized detector state, its parts found by the sizes the header gives and by values the
    outputs show (the last sample and the matches lie in the detector struct as doubles and ints)."""

    def __init__(self, blob: bytes, outputs: dict, residual: bool):
        self.blob = bytearray(blob)
        self.outputs = outputs
        self.model = model_part(blob)
        model_size = SIZES.unpack_from(blob, HEADER - SIZES.size)[2]
        n, m, nj = TAUGHT, WINDOW, N_JOINTS
        arrays = 8 * (4 * nj * n + (n + m if residual else 0) + 2 * nj * m)
        self.arrays = self.model + model_size - arrays            # after the two ints and the struct
        self.ref_force = self.arrays + 8 * 4 * nj * n
        self.win_force = self.ref_force + 8 * n
        self.window = self.arrays + 8 * (4 * nj * n + (n + m if residual else 0))

    def put(self, at: int, fmt: str, *values) -> None:
        struct.pack_into(fmt, self.blob, at, *values)

    def find(self, fmt: str, *values) -> int:
        """Offset of these values in the detector struct (exactly once)."""
        packed = struct.pack(fmt, *values)
        at = self.blob.find(packed, self.model, self.arrays)
        assert at > 0 and self.blob.find(packed, at + 1, self.arrays) < 0, (fmt, values)
        return at

    def reference(self, what: str, sample: int, joint: int, value: float) -> None:
        """Reference array what (q, deviation, lever, scaled) at a sample and joint (1-based)."""
        column = ("q", "deviation", "lever", "scaled").index(what)
        self.put(self.arrays + 8 * ((4 * (joint - 1) + column) * TAUGHT + sample - 1), "<d", value)

    def window_value(self, what: str, slot: int, joint: int, value: float) -> None:
        base = self.window + (8 * N_JOINTS * WINDOW if what == "deviation" else 0)
        self.put(base + 8 * ((joint - 1) * WINDOW + slot - 1), "<d", value)

    def match(self, joint: int, start=None, end=None, cost=None) -> None:
        o = self.outputs
        old = (o[f"joint[{joint}].cost"], o[f"joint[{joint}].matchStart"], o[f"joint[{joint}].matchEnd"])
        at = self.find("<dii", *old)
        self.put(at, "<dii", old[0] if cost is None else cost, old[1] if start is None else start,
                 old[2] if end is None else end)

    def last_sample(self, what: str, joint: int, value: float) -> None:
        """The last sample's lever, deviation or scaled value of a joint: the struct's arrays of
        KAMDTW_MAX_JOINTS doubles each, in that order, found by the levers (the scaled values stand
        twice, once more as they were before the channels' filter)."""
        levers = [self.outputs[f"joint[{k}].lever"] for k in range(1, N_JOINTS + 1)]
        array = {"lever": 0, "deviation": 1, "scaled": 2}[what]
        self.put(self.find(f"<{N_JOINTS}d", *levers) + 8 * (MAX_JOINTS * array + joint - 1), "<d", value)

    def sealed(self) -> bytes:
        return reseal(self.blob)


FORGERIES = {
    "reference scaled NaN": (lambda s: s.reference("scaled", 4, 2, math.nan),
                             "reference sample 4 of 10: joint[2].scaled = nan is not finite"),
    "reference scaled huge": (lambda s: s.reference("scaled", 10, 6, 1e301),
                              "reference sample 10 of 10: joint[6].scaled = 1e+301 exceeds 1e+300"),
    "reference lever inf": (lambda s: s.reference("lever", 1, 1, math.inf),
                            "reference sample 1 of 10: joint[1].lever = inf is not finite"),
    "reference lever negative": (lambda s: s.reference("lever", 2, 3, -0.5),
                                 "reference sample 2 of 10: joint[3].lever = -0.5 is negative"),
    "reference deviation -inf": (lambda s: s.reference("deviation", 7, 6, -math.inf),
                                 "reference sample 7 of 10: joint[6].deviation = -inf is not finite"),
    "reference q NaN": (lambda s: s.reference("q", 3, 3, math.nan),
                        "reference sample 3 of 10: joint[3].q = nan is not finite"),
    "window scaled NaN": (lambda s: s.window_value("scaled", 3, 4, math.nan),
                          "window slot 3 of 4: joint[4].scaled = nan is not finite"),
    "window deviation huge": (lambda s: s.window_value("deviation", 1, 1, 1e305),
                              "window slot 1 of 4: joint[1].deviation = 1e+305 exceeds 1e+300"),
    "match end past the reference": (lambda s: s.match(2, end=TAUGHT), "joint[2]'s match"),
    "match start before it": (lambda s: s.match(5, start=-7), "joint[5]'s match"),
    "match start after its end": (lambda s: s.match(1, start=TAUGHT - 1, end=0), "joint[1]'s match"),
    "match cost NaN": (lambda s: s.match(3, cost=math.nan), "joint[3]'s match"),
    "last lever NaN": (lambda s: s.last_sample("lever", 2, math.nan),
                       "the last sample's joint[2].lever = nan is not finite"),
    "last scaled inf": (lambda s: s.last_sample("scaled", 6, -math.inf),
                        "the last sample's joint[6].scaled = -inf is not finite"),
    "teaching not a Boolean": (lambda s: s.put(s.model, "<i", 2), "the state's teach phase (teaching 2"),
}


def taught_detector(fmu):
    """A detector taught TAUGHT samples and ready, with a full window that has wrapped around."""
    detector_steps(fmu, TAUGHT + WINDOW + 3, seed=1, teach_until=TAUGHT)
    names = [f"joint[{k}].{o}" for o in ("cost", "matchStart", "matchEnd", "lever", "scaled") for k in range(1, 7)]
    outputs = fmu.get(names + ["ready", "referenceLength"])
    assert outputs["ready"] and outputs["referenceLength"] == TAUGHT
    return outputs


def assert_refused_and_harmless(fmu, forged: bytes, genuine: bytes, message: str, steps=None):
    """The forged state passes its checksum, is refused naming what is wrong, and the instance
    neither steps on it nor crashes: it goes on from a genuine state exactly as that state does
    (returns what steps(fmu) gives then; the detector's three steps by default)."""
    copy = fmu.slave.deSerializeFMUstate(forged)
    with pytest.raises(FMICallException):
        fmu.slave.setFMUstate(copy)
    fmu.slave.freeFMUstate(copy)
    errors = [m.message for m in fmu.messages if m.status == "Error"]
    assert any(message in e and e.startswith("fmi2SetFMUstate: ") for e in errors), errors
    with pytest.raises(FmuError):
        fmu.do_step(0.008)                   # an instance whose state was refused does not step
    state = fmu.slave.deSerializeFMUstate(genuine)
    fmu.slave.setFMUstate(state)
    fmu.slave.freeFMUstate(state)
    return steps(fmu) if steps is not None else detector_steps(fmu, 3, seed=7)


def assert_forgery_refused(detector_fmu, params: dict, forge, message: str, residual: bool):
    """A taught detector's genuine state, forged by forge and sealed again, is refused naming what is
    wrong (message), and the instance goes on from the genuine state as that state does."""
    with Fmu(detector_fmu, start_values={"window": WINDOW, "referenceCapacity": 16, **params}) as fmu:
        outputs = taught_detector(fmu)
        genuine = serialized(fmu)
        expected = detector_steps(fmu, 3, seed=7)
        state = DetectorState(genuine, outputs, residual=residual)
        forge(state)
        assert assert_refused_and_harmless(fmu, state.sealed(), genuine, message) == expected


@pytest.mark.parametrize("forgery", list(FORGERIES))
@pytest.mark.parametrize("matcher", list(FORGED_MATCHERS))
def test_a_forged_detector_state_is_refused_naming_what_is_wrong(detector_fmu, matcher, forgery):
    name = FORGED_MATCHERS[matcher]
    if name.startswith("strips") and not strips_supported(name):
        pytest.skip(f"this CPU lacks the instruction set of the {name} matcher")
    forge, message = FORGERIES[forgery]
    assert_forgery_refused(detector_fmu, {"matcher": matcher}, forge, message, residual=False)


RESIDUAL_FORGERIES = {
    "reference force NaN": (lambda s: s.put(s.ref_force + 8, "<d", math.nan),
                            "reference sample 2 of 10: force.estimate = nan is not finite"),
    "window force inf": (lambda s: s.put(s.win_force, "<d", math.inf),
                         "window slot 1 of 4: force.estimate = inf is not finite"),
    "window force huge": (lambda s: s.put(s.win_force + 24, "<d", -2e300),
                          "window slot 4 of 4: force.estimate = -2e+300 exceeds 1e+300"),
}


@pytest.mark.parametrize("forgery", list(RESIDUAL_FORGERIES))
def test_a_forged_task_force_is_refused(detector_fmu, forgery):
    """lever.mode 2 keeps the task force of each sample for its own channel: the same rules."""
    forge, message = RESIDUAL_FORGERIES[forgery]
    assert_forgery_refused(detector_fmu, {"lever.mode": 2, "lever.min": 0.02}, forge, message, residual=True)


MOTION_DELAY_FORGERIES = {
    "motion delay q NaN": (lambda s, at: s.put(at + 8 * 2, "<d", math.nan),
                           "the motion delay holds joint[3].q = nan"),
    "motion delay qdd inf": (lambda s, at: s.put(at + 8 * (2 * 7 + 4), "<d", math.inf),
                             "the motion delay holds joint[5].q"),
    "motion delay holding 2": (lambda s, at: s.put(at - 8, "<i", 2), "the motion delay holds 2 samples (0..1)"),
}


@pytest.mark.parametrize("forgery", list(MOTION_DELAY_FORGERIES))
def test_a_forged_motion_delay_is_refused(detector_fmu, forgery):
    """deviation.filter 1 keeps the last sample's motion (q, qd, qdd: inputs, finite) for the levers of
    the next, and that it holds one (0 or 1): the same rules as for every other part of the state."""
    forge, message = MOTION_DELAY_FORGERIES[forgery]

    def at_delay(state):      # the last step's q (its motion filters hold none in force.mode 0): the delay's
        q = [state.outputs[f"joint[{k}].q"] for k in range(1, N_JOINTS + 1)]
        return state.find(f"<{N_JOINTS}d", *q)

    with Fmu(detector_fmu, start_values={"window": WINDOW, "referenceCapacity": 16, "deviation.filter": 1}) as fmu:
        outputs = taught_detector(fmu)
        outputs.update(fmu.get([f"joint[{k}].q" for k in range(1, N_JOINTS + 1)]))
        genuine = serialized(fmu)
        expected = detector_steps(fmu, 3, seed=7)
        state = DetectorState(genuine, outputs, residual=False)
        forge(state, at_delay(state))
        assert assert_refused_and_harmless(fmu, state.sealed(), genuine, message) == expected


CHANNEL_FILTER_FORGERIES = {
    "channel before the filter NaN": (0, 0, math.nan, "joint[1].scaled before the channels' filter = nan"),
    "channels' filter value inf": (1, 8 * 2, math.inf, "the channels' filter holds value 3 = inf"),
    "channels' filter holding 3": (1, -8 * 8 - 8, 3, "the channels' filter holds 3 samples (0..2)"),
}


@pytest.mark.parametrize("forgery", list(CHANNEL_FILTER_FORGERIES))
def test_a_forged_channel_filter_is_refused(detector_fmu, forgery):
    """deviation.filter 2 keeps the last sample's channels before the filter and the filter's last two
    samples (values a kept sample can have, 0..2 of them): the same rules as for every other part."""
    occurrence, offset, value, message = CHANNEL_FILTER_FORGERIES[forgery]
    params = {"window": WINDOW, "referenceCapacity": 16}
    with Fmu(detector_fmu, start_values={**params, "deviation.filter": 2}) as fmu, \
            Fmu(detector_fmu, start_values=params, instance_name="unfiltered") as plain:
        outputs = taught_detector(fmu)
        raw = taught_detector(plain)        # the same samples' channels without the filter
        genuine = serialized(fmu)
        expected = detector_steps(fmu, 3, seed=7)
        state = DetectorState(genuine, outputs, residual=False)
        packed = struct.pack(f"<{N_JOINTS}d", *(raw[f"joint[{k}].scaled"] for k in range(1, N_JOINTS + 1)))
        # the last sample's channels stand twice in the struct: kept before the filter, and in the filter
        first = state.blob.find(packed, state.model, state.arrays)
        second = state.blob.find(packed, first + 1, state.arrays)
        assert first > 0 and second > first and state.blob.find(packed, second + 1, state.arrays) < 0
        at = (first, second)[occurrence] + offset
        state.put(at, "<i" if isinstance(value, int) else "<d", value)
        assert assert_refused_and_harmless(fmu, state.sealed(), genuine, message) == expected


def test_the_forgery_helpers_change_nothing_unforged(detector_fmu):
    """The helpers above find the values they forge: a state resealed unchanged restores exactly."""
    with Fmu(detector_fmu, start_values={"window": WINDOW, "referenceCapacity": 16}) as fmu:
        outputs = taught_detector(fmu)
        genuine = serialized(fmu)
        expected = detector_steps(fmu, 3, seed=7)
        state = DetectorState(genuine, outputs, residual=False)
        state.reference("scaled", 4, 2, struct.unpack_from("<d", state.blob, state.arrays + 8 * (7 * TAUGHT + 3))[0])
        state.match(2)
        assert state.sealed() == genuine
        copy = fmu.slave.deSerializeFMUstate(state.sealed())
        fmu.slave.setFMUstate(copy)
        fmu.slave.freeFMUstate(copy)
        assert detector_steps(fmu, 3, seed=7) == expected


def robot_forge_by_value(blob: bytearray, fmt: str, old, new) -> None:
    """Replaces values of the robot's state, found where they lie (exactly once)."""
    at, packed = model_part(blob), struct.pack(fmt, *old)
    found = blob.find(packed, at)
    assert found > 0 and blob.find(packed, found + 1) < 0, (fmt, old)
    struct.pack_into(fmt, blob, found, *new)


ROBOT_FORGERIES = {
    "q NaN": ("q", 3, math.nan, "the robot state is corrupt: q is not finite"),
    "qd inf": ("qd", 1, math.inf, "the robot state is corrupt: qd is not finite"),
    "current NaN": ("current", 6, math.nan, "the robot state is corrupt: current is not finite"),
    "previous qRef NaN": ("qRef", 2, math.nan, "the robot state is corrupt: the previous qRef is not finite"),
    "a gain not the parameter's": ("kp", 4, 1.0, "the state's robot is not the one its parameters configure"),
}


@pytest.mark.parametrize("forgery", list(ROBOT_FORGERIES))
def test_a_forged_robot_state_is_refused_naming_what_is_wrong(robot_fmu_path, forgery):
    what, joint, value, message = ROBOT_FORGERIES[forgery]
    with Fmu(robot_fmu_path) as fmu:
        robot_steps(fmu, 5, seed=1)
        if what == "qRef":
            current = fmu.get([f"joint[{k}].qRef" for k in range(1, 7)])
        else:
            current = fmu.get([f"joint[{k}].{what}" for k in range(1, 7)])
        genuine = serialized(fmu)
        expected = robot_steps(fmu, 4, seed=2)
        old = [current[f"joint[{k}].{what}"] for k in range(1, 7)]
        new = list(old)
        new[joint - 1] = value
        blob = bytearray(genuine)
        robot_forge_by_value(blob, "<6d", old, new)
        assert assert_refused_and_harmless(fmu, reseal(blob), genuine, message,
                                           steps=lambda f: robot_steps(f, 4, seed=2)) == expected


def test_a_refused_library_snapshot_leaves_the_detector_as_it_was():
    """The detector library's own restore (what the FMU state holds, without the FMI layer) refuses a
    forged snapshot before it changes anything: the detector goes on exactly as its twin does."""
    from harness.detect.native_detector import CoreDetector
    from conftest import VP6242
    from test_detector_fmu import vp6242_cycle
    q, dev = vp6242_cycle(n=120, seed=21)
    source, target, twin = (CoreDetector(DetectorSettings.for_chain(VP6242, window=WINDOW, reference_capacity=16,
                                                                    lever_min=0.02)) for _ in range(3))
    for d in (source, target, twin):
        d.set_reference(q[:TAUGHT], dev[:TAUGHT])
    for s in range(TAUGHT, TAUGHT + 6):
        for d in (source, target, twin):
            d.step(q[s], dev[s])
    snapshot = bytearray(source.save())
    arrays = len(snapshot) - 8 * (4 * N_JOINTS * TAUGHT + 2 * N_JOINTS * WINDOW)
    struct.pack_into("<d", snapshot, arrays + 8 * ((4 * 2 + 3) * TAUGHT + 5), math.nan)   # joint 3's scaled, sample 6
    with pytest.raises(ValueError, match=r"reference sample 6 of 10: joint\[3\]\.scaled = nan is not finite"):
        target.restore(bytes(snapshot))
    for s in range(TAUGHT + 6, TAUGHT + 20):
        a, b = target.step(q[s], dev[s]), twin.step(q[s], dev[s])
        assert a.ready and b.ready
        for field in ("cost", "match_start", "match_end", "raw_cost"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
