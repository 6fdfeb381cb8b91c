"""The detector's fast matchers (all joints as vectorized lanes; anti-diagonal strips in AVX-512
registers) give exactly the straightforward per-joint algorithm's results: cost (bit for bit), start
and end, on random and realistic signals, and the straightforward numpy implementation agrees
through the FMU."""
import numpy as np
import pytest

from harness.fmi.detector_settings import DetectorSettings
from harness.detect import native_detector as _core
from conftest import PANDA, VP6242, random_chain
from test_detector_fmu import vp6242_cycle

FAST = ["lanes", "strips", "strips-avx2"]


@pytest.fixture(params=FAST)
def fast_matcher(request):
    if request.param.startswith("strips") and not _core.strips_supported(request.param):
        pytest.skip(f"this CPU lacks the instruction set of the {request.param} matcher")
    return request.param


@pytest.mark.parametrize("signals", ["random-walk", "realistic"])
@pytest.mark.parametrize("window", [2, 20, 64])
def test_fast_detector_step_equals_plain_step(signals, window, fast_matcher):
    rng = np.random.default_rng(window)
    if signals == "realistic":
        q_ref, dev_ref = vp6242_cycle(n=900, seed=1)
        q, dev = vp6242_cycle(n=300, seed=2)
    else:
        q_ref = rng.uniform(-1, 1, (900, 6))
        dev_ref = np.cumsum(rng.normal(size=(900, 6)), axis=0)
        q = q_ref[300:600] + 0.01 * rng.normal(size=(300, 6))
        dev = dev_ref[300:600] + 0.5 * rng.normal(size=(300, 6))
    fast = _core.CoreDetector(DetectorSettings.for_chain(VP6242, window=window, lever_min=0.01, reference_capacity=1000,
                                                         matcher=fast_matcher))
    plain = _core.CoreDetector(DetectorSettings.for_chain(VP6242, window=window, lever_min=0.01, reference_capacity=1000,
                                                          matcher="plain"))
    assert (fast.matcher, plain.matcher) == (fast_matcher, "plain")
    for d in (fast, plain):
        d.set_reference(q_ref, dev_ref)
    for s in range(len(q)):
        r_fast, r_plain = fast.step(q[s], dev[s]), plain.step(q[s], dev[s])
        assert r_fast.ready == r_plain.ready
        np.testing.assert_array_equal(r_fast.cost, r_plain.cost)                # bit for bit
        np.testing.assert_array_equal(r_fast.match_start, r_plain.match_start)
        np.testing.assert_array_equal(r_fast.match_end, r_plain.match_end)
        if fast_matcher == "lanes":                                           # every cell of every matrix
            assert r_fast.cells == r_plain.cells
        else:                                                                 # less the strips' pruned ones
            assert r_fast.cells <= r_plain.cells and (r_fast.cells > 0) == r_fast.ready
        np.testing.assert_array_equal(r_fast.raw_cost, r_plain.raw_cost)        # DTW on the matched section


def test_fast_step_through_the_fmu_equals_the_numpy_twin(detector_fmu, tmp_path):
    # the FMU runs the fast step; the straightforward numpy implementation agrees
    from harness.detect.twin import Detector, run_detector
    from harness.detect.reference import write_reference
    q_ref, dev_ref = vp6242_cycle(n=400, seed=3)
    q, dev = vp6242_cycle(n=120, seed=4)
    ref = write_reference(tmp_path / "r.csv", q_ref, dev_ref)
    out = run_detector(detector_fmu, q, dev, parameters={"window": 30, "referenceFile": str(ref)})
    twin = Detector(DetectorSettings.for_chain(VP6242, window=30))
    twin.set_reference(q_ref, dev_ref)
    for s in range(len(q)):
        r = twin.step(q[s], dev[s])
        np.testing.assert_allclose(out.joints("joint[k].cost")[s, :6], r.cost, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("n_joints", [1, 3, 7])
def test_fast_step_for_odd_joint_counts(n_joints, fast_matcher):
    # the lanes in use are rounded up to pairs: the unused lane must not change anything
    chain = PANDA if n_joints == 7 else random_chain(np.random.default_rng(n_joints), n_joints, 0)
    rng = np.random.default_rng(40 + n_joints)
    q_ref = rng.uniform(-1, 1, (500, n_joints))
    dev_ref = np.cumsum(rng.normal(size=(500, n_joints)), axis=0)
    fast = _core.CoreDetector(DetectorSettings.for_chain(chain, window=25, lever_min=0.01, reference_capacity=600,
                                                         matcher=fast_matcher))
    plain = _core.CoreDetector(DetectorSettings.for_chain(chain, window=25, lever_min=0.01, reference_capacity=600,
                                                          matcher="plain"))
    for d in (fast, plain):
        d.set_reference(q_ref, dev_ref)
    for s in range(200, 320):
        a, b = fast.step(q_ref[s], dev_ref[s] + 0.1), plain.step(q_ref[s], dev_ref[s] + 0.1)
        for field in ("cost", "match_start", "match_end"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


def assert_same_steps(fast, plain, q, dev):
    for s in range(len(q)):
        a, b = fast.step(q[s], dev[s]), plain.step(q[s], dev[s])
        assert a.ready == b.ready
        for field in ("cost", "match_start", "match_end", "raw_cost"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


@pytest.mark.parametrize("window", [2, 3, 8, 9, 10, 16, 17, 65, 130])
@pytest.mark.parametrize("length", [2, 5, 9, 70, 200])
def test_strip_and_chunk_boundaries(window, length, fast_matcher):
    """Windows that fill a strip of 8 rows exactly, leave one row over or fall short, references
    shorter than a strip or a checkpoint chunk; signals quantized so that ties are everywhere and the
    tie-breaking of matching.h decides the path."""
    rng = np.random.default_rng(window * 1000 + length)
    chain = random_chain(rng, 3, 0)
    q_ref = rng.uniform(-1, 1, (length, 3))
    dev_ref = rng.integers(0, 3, (length, 3)).astype(float)
    q = rng.uniform(-1, 1, (window + 30, 3))
    dev = rng.integers(0, 3, (window + 30, 3)).astype(float)
    fast, plain = (_core.CoreDetector(DetectorSettings.for_chain(chain, window=window, method="mdtw",
                                                                 reference_capacity=length + 11, matcher=name))
                   for name in (fast_matcher, "plain"))
    for d in (fast, plain):
        d.set_reference(q_ref, dev_ref)
    assert_same_steps(fast, plain, q, dev)


def test_reference_growing_between_steps(fast_matcher):
    """Teaching appends to the reference while the window slides: each step sees a longer one."""
    rng = np.random.default_rng(7)
    q_ref, dev_ref = vp6242_cycle(n=400, seed=5)
    fast, plain = (_core.CoreDetector(DetectorSettings.for_chain(VP6242, window=40, lever_min=0.01, reference_capacity=400,
                                                                 matcher=name))
                   for name in (fast_matcher, "plain"))
    for part in range(0, 400, 37):
        for d in (fast, plain):
            d.set_reference(q_ref[part:part + 37], dev_ref[part:part + 37])
        q = q_ref[rng.integers(0, 360):][:45]
        assert_same_steps(fast, plain, q, dev_ref[:45] + rng.normal(0, 0.2, (45, 6)))


def test_auto_runs_the_fastest_matcher_this_cpu_has():
    d = _core.CoreDetector(DetectorSettings.for_chain(VP6242, window=256, reference_capacity=4096))
    expected = ("strips" if _core.strips_supported("strips") else
                "strips-avx2" if _core.strips_supported("strips-avx2") else "lanes")
    assert d.matcher == expected
    with pytest.raises(ValueError, match="matcher = 'columns'"):
        _core.CoreDetector(DetectorSettings.for_chain(VP6242, matcher="columns"))


def test_auto_falls_back_to_lanes_when_the_strips_workspace_is_too_large():
    # strips need about 0.8 m n bytes; above 64 MB the detector takes the O(n) lanes instead
    big = _core.CoreDetector(DetectorSettings.for_chain(VP6242, window=2000, reference_capacity=60000))
    assert big.matcher == "lanes"
    assert big.memory() < 64 * 2 ** 20


@pytest.mark.parametrize("matcher", [1, 2, 3, 4])
def test_the_fmu_matcher_parameter_changes_speed_not_results(detector_fmu, tmp_path, matcher):
    from harness.detect.twin import run_detector
    from harness.detect.reference import write_reference
    names = {1: "plain", 2: "lanes", 3: "strips", 4: "strips-avx2"}
    if names[matcher].startswith("strips") and not _core.strips_supported(names[matcher]):
        pytest.skip(f"this CPU lacks the instruction set of the {names[matcher]} matcher")
    q_ref, dev_ref = vp6242_cycle(n=300, seed=3)
    q, dev = vp6242_cycle(n=80, seed=4)
    ref = write_reference(tmp_path / "r.csv", q_ref, dev_ref)
    runs = {m: run_detector(detector_fmu, q, dev, parameters={"window": 40, "referenceFile": str(ref), "matcher": m})
            for m in (0, matcher)}
    for output in ("cost", "rawCost", "matchStart", "matchEnd"):
        np.testing.assert_array_equal(runs[matcher].joints(f"joint[k].{output}"), runs[0].joints(f"joint[k].{output}"))
    from harness.fmi.driver import Fmu
    with Fmu(detector_fmu, start_values={"matcher": matcher}, logging_on=True) as fmu:
        said = [m.message for m in fmu.messages if m.message.startswith("matcher: ")]
    expected = {"plain": "plain", "lanes": "lanes", "strips": "strips (anti-diagonals, AVX-512)",
                "strips-avx2": "strips (anti-diagonals, AVX2)"}[names[matcher]]
    assert said and said[0].startswith("matcher: " + expected), said


def test_a_snapshot_from_a_cpu_with_avx512_restores_on_one_without():
    """An FMU state moves between machines: a detector saved while running the AVX-512 strips
    continues on a CPU without them (here: one that reports them missing) with the best matcher
    there, and gives the same results as the original."""
    if not _core.strips_supported("strips"):
        pytest.skip("this CPU has no AVX-512F/DQ to save a snapshot with")
    q_ref, dev_ref = vp6242_cycle(n=400, seed=11)
    q, dev = vp6242_cycle(n=120, seed=12)
    original = _core.CoreDetector(DetectorSettings.for_chain(VP6242, window=50, lever_min=0.01, reference_capacity=400,
                                                             matcher="strips"))
    original.set_reference(q_ref, dev_ref)
    for s in range(60):
        original.step(q[s], dev[s])
    snapshot = original.save()
    try:
        _core.strips_hide("strips")
        moved = _core.CoreDetector(DetectorSettings.for_chain(VP6242, window=50, lever_min=0.01, reference_capacity=400,
                                                              matcher="plain"))
        moved.restore(snapshot)
        assert moved.matcher == ("strips-avx2" if _core.strips_supported("strips-avx2") else "lanes")
        for s in range(60, 120):
            a, b = original.step(q[s], dev[s]), moved.step(q[s], dev[s])
            assert a.ready == b.ready
            for field in ("cost", "match_start", "match_end", "raw_cost"):
                np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
        with pytest.raises(ValueError, match="no AVX-512"):    # asked for outright: refused, with the reason
            _core.CoreDetector(DetectorSettings.for_chain(VP6242, window=50, reference_capacity=400, matcher="strips"))
    finally:
        _core.strips_hide()


NAN_CASES = """
import json, sys
import numpy as np
from harness.detect import native_detector as core
rng = np.random.default_rng(9)
out = []
for where, at in (("window", 0), ("window", 20), ("window", 39), ("reference", 0), ("reference", 50),
                  ("reference", 99)):
    a, b = rng.normal(size=40), rng.normal(size=100)
    (a if where == "window" else b)[at] = np.nan
    match = core.mdtw_strips(a, b, sys.argv[1])
    out.append([where, at, match.start, match.end])
print(json.dumps(out))
"""


@pytest.mark.parametrize("strips", ["strips", "strips-avx2"])
def test_a_nan_in_the_matrix_leaves_the_strips_match_inside_the_reference(strips):
    """Samples within the detector's limit never make a cost NaN (kamdtw_detector_observe, and a
    restored state, refuse the others); were one NaN all the same, the strips' last-row minimum is a
    column of the row: it used to search past the row's end until the host crashed. In a child
    process, so that a crash fails this test only."""
    import json
    import subprocess
    import sys
    if not _core.strips_supported(strips):
        pytest.skip(f"this CPU lacks the instruction set of the {strips} matcher")
    child = subprocess.run([sys.executable, "-c", NAN_CASES, strips], capture_output=True, text=True, timeout=120)
    assert child.returncode == 0, child.stderr[-2000:]
    cases = json.loads(child.stdout)
    assert len(cases) == 6
    for where, at, start, end in cases:
        assert 0 <= start <= end < 100, (where, at, start, end)
