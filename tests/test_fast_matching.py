"""The detector's fast step (all joints as vectorized lanes) gives exactly the straightforward
per-joint algorithm's results: cost (bit for bit), start and end, on random and realistic signals,
and the straightforward numpy implementation agrees through the FMU."""
import numpy as np
import pytest

from harness import _core, kinematics
from conftest import PANDA, VP6242, random_chain
from test_detector_fmu import vp6242_cycle


@pytest.mark.parametrize("signals", ["random-walk", "realistic"])
@pytest.mark.parametrize("window", [2, 20, 64])
def test_fast_detector_step_equals_plain_step(signals, window):
    rng = np.random.default_rng(window)
    if signals == "realistic":
        q_ref, dev_ref = vp6242_cycle(n=900, seed=1)
        q, dev = vp6242_cycle(n=300, seed=2)
    else:
        q_ref = rng.uniform(-1, 1, (900, 6))
        dev_ref = np.cumsum(rng.normal(size=(900, 6)), axis=0)
        q = q_ref[300:600] + 0.01 * rng.normal(size=(300, 6))
        dev = dev_ref[300:600] + 0.5 * rng.normal(size=(300, 6))
    fast = _core.CoreDetector(VP6242, window=window, lever_min=0.01, capacity=1000)
    plain = _core.CoreDetector(VP6242, window=window, lever_min=0.01, capacity=1000, plain=True)
    for d in (fast, plain):
        d.set_reference(q_ref, dev_ref)
    for s in range(len(q)):
        r_fast, r_plain = fast.step(q[s], dev[s]), plain.step(q[s], dev[s])
        assert r_fast[0] == r_plain[0]
        np.testing.assert_array_equal(r_fast[1], r_plain[1])     # cost, bit for bit
        np.testing.assert_array_equal(r_fast[2], r_plain[2])     # start
        np.testing.assert_array_equal(r_fast[3], r_plain[3])     # end
        assert r_fast[4] == r_plain[4]                            # the same cells: exact, not pruned


def test_fast_step_through_the_fmu_equals_the_numpy_twin(detector_fmu, tmp_path):
    # the FMU runs the fast step; the straightforward numpy implementation agrees
    from harness.detector import Detector, run_detector
    from harness.reference import write_reference
    q_ref, dev_ref = vp6242_cycle(n=400, seed=3)
    q, dev = vp6242_cycle(n=120, seed=4)
    ref = write_reference(tmp_path / "r.csv", q_ref, dev_ref)
    out = run_detector(detector_fmu, q, dev, parameters={"window": 30, "referenceFile": str(ref)})
    twin = Detector(VP6242, window=30)
    twin.set_reference(q_ref, dev_ref)
    for s in range(len(q)):
        r = twin.step(q[s], dev[s])
        np.testing.assert_allclose(out["cost"][s, :6], r.cost, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("n_joints", [1, 3, 7])
def test_fast_step_for_odd_joint_counts(n_joints):
    # the lanes in use are rounded up to pairs: the unused lane must not change anything
    chain = PANDA if n_joints == 7 else random_chain(np.random.default_rng(n_joints), n_joints, 0)
    rng = np.random.default_rng(40 + n_joints)
    q_ref = rng.uniform(-1, 1, (500, n_joints))
    dev_ref = np.cumsum(rng.normal(size=(500, n_joints)), axis=0)
    fast = _core.CoreDetector(chain, window=25, lever_min=0.01, capacity=600)
    plain = _core.CoreDetector(chain, window=25, lever_min=0.01, capacity=600, plain=True)
    for d in (fast, plain):
        d.set_reference(q_ref, dev_ref)
    for s in range(200, 320):
        a, b = fast.step(q_ref[s], dev_ref[s] + 0.1), plain.step(q_ref[s], dev_ref[s] + 0.1)
        for x, y in zip(a[1:4], b[1:4]):
            np.testing.assert_array_equal(x, y)
