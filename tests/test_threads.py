"""The detector's helper threads (threads, fmu_src/kamdtw/workers.c): a step's channels split
between the instance's own threads give the results one thread gives, bit for bit, in every
matcher and lever mode; many instances with threads of their own run side by side in one host; a
state saved with helpers restores into an instance that has its own."""
import threading

import numpy as np
import pytest

from harness.detect.reference import write_reference
from harness.detect.twin import run_detector
from harness.fmi.driver import Fmu
from harness.fmi.variables import DETECTOR
from test_force_channel import skip_unless_runs, task_cycle

OUTPUTS = ("cost", "matchStart", "matchEnd", "rawCost", "scaled")


def same(a, b, names):
    for name in names:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def threads_used(detector_fmu, params) -> str:
    """What the detector says at initialization of the threads it matches with."""
    with Fmu(detector_fmu, start_values={"nJoints": 6, **params}, logging_on=True) as fmu:
        said = [m.message for m in fmu.messages if m.message.startswith("matcher: ")]
    assert len(said) == 1, said
    return said[0]


def compared(run) -> list[str]:
    return [n for n in run.names if n.startswith(("joint[", "force.")) or n in ("alarm", "ready")]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    q, dev = task_cycle(400, 1.0, seed=1)
    return write_reference(tmp_path_factory.mktemp("threads") / "ref.csv", q, dev)


@pytest.mark.parametrize("matcher", [1, 2, 3, 4])
@pytest.mark.parametrize("lever_mode", [0, 2])
def test_every_thread_count_gives_the_results_of_one(detector_fmu, reference, matcher, lever_mode):
    skip_unless_runs(matcher)
    q, dev = task_cycle(90, 1.4, seed=2)
    base = {"window": 20, "referenceFile": str(reference), "lever.mode": lever_mode, "lever.min": 0.02,
            "matcher": matcher, "force.threshold": 0.5, **dict.fromkeys(DETECTOR.joint_names("threshold", 6), 0.3)}
    one = run_detector(detector_fmu, q, dev, parameters={**base, "threads": 1}, outputs=OUTPUTS)
    assert one["ready"].any() and one["alarm"].any()
    for threads in (2, 3, 8):
        many = run_detector(detector_fmu, q, dev, parameters={**base, "threads": threads}, outputs=OUTPUTS)
        same(many, one, compared(one))
        used = threads_used(detector_fmu, {**base, "threads": threads})
        # at most one thread per channel (six joints, and the force channel in mode 2); lanes: one
        expected = 1 if matcher == 2 else min(threads, 6 + (lever_mode == 2))
        assert f"{expected} thread(s)" in used, used


def test_auto_uses_two_threads_on_a_machine_of_two_processors(detector_fmu, reference):
    import os
    used = threads_used(detector_fmu, {"window": 20, "referenceFile": str(reference)})
    assert f"{2 if (os.cpu_count() or 1) >= 2 else 1} thread(s)" in used, used


def test_a_thread_count_out_of_range_is_an_error_naming_it(detector_fmu):
    from harness.fmi.driver import FmuError
    with pytest.raises(FmuError, match="threads"):
        run_detector(detector_fmu, np.zeros((3, 6)), np.zeros((3, 6)), parameters={"threads": 9})


def test_fifty_instances_with_threads_of_their_own_run_side_by_side(detector_fmu, reference):
    """50 instances, 2 threads each, stepped by 8 host threads at once, give each its sequential
    results (fmpy's calls release the interpreter's lock, so the instances really run at once)."""
    runs = [task_cycle(60, 1.0 + 0.02 * i, seed=10 + i) for i in range(50)]
    params = {"window": 20, "referenceFile": str(reference), "lever.mode": 2, "threads": 2}
    alone = [run_detector(detector_fmu, q, dev, parameters=params, outputs=("cost",)) for q, dev in runs[:8]]
    results: dict[int, object] = {}
    errors: list[BaseException] = []

    def host(ids):
        try:
            for i in ids:
                q, dev = runs[i]
                results[i] = run_detector(detector_fmu, q, dev, parameters=params, outputs=("cost",),
                                          instance_name=f"detector{i}")
        except BaseException as exc:        # a failure in a host thread fails the test
            errors.append(exc)

    threads = [threading.Thread(target=host, args=(range(k, 50, 8),)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    assert sorted(results) == list(range(50))
    for i, expected in enumerate(alone):
        same(results[i], expected, compared(expected))


def test_a_state_saved_with_helpers_restores_into_another_instance(detector_fmu, reference):
    q, dev = task_cycle(80, 1.2, seed=4)
    params = {"nJoints": 6, "window": 20, "referenceFile": str(reference), "lever.mode": 2, "threads": 2}
    names = [*DETECTOR.joint_names("cost", 6), "force.cost"]

    def step(fmu, s):
        fmu.set({**dict(zip(DETECTOR.joint_names("q", 6), map(float, q[s]))),
                 **dict(zip(DETECTOR.joint_names("tau", 6), map(float, dev[s])))})
        fmu.do_step(0.008)
        return [fmu.get(names)[n] for n in names]

    with Fmu(detector_fmu, start_values=params, instance_name="whole") as whole:
        straight = [step(whole, s) for s in range(len(q))]
    with Fmu(detector_fmu, start_values=params, instance_name="first") as first:
        for s in range(50):
            step(first, s)
        state = first.slave.getFMUstate()
        blob = first.slave.serializeFMUstate(state)
        first.slave.freeFMUstate(state)
    with Fmu(detector_fmu, start_values={**params, "threads": 1}, instance_name="second") as second:
        state = second.slave.deSerializeFMUstate(blob)
        second.slave.setFMUstate(state)
        second.slave.freeFMUstate(state)
        resumed = [step(second, s) for s in range(50, len(q))]
    assert resumed == straight[50:]
