"""lever.mode: what KA-mDTW matches where levers pass near zero. The FMU against its numpy twin
step by step for every mode, the signed levers and the fitted task force against pinocchio, and
the property each mode is for."""
import numpy as np
import pytest

from harness.fmi.detector_settings import DetectorSettings
from conftest import ARMS, PANDA, VP6242, pinocchio_signed_levers
from harness.detect.levers import signed_levers
from harness.detect.matching import scale, task_force
from harness.detect.reference import read_reference, write_reference
from harness.detect.twin import Detector, run_detector
from test_detector_fmu import vp6242_cycle


@pytest.mark.parametrize("chain", ARMS, ids=lambda c: c.name)
@pytest.mark.parametrize("frame", [0, 1])
def test_signed_levers_match_pinocchio(chain, frame):
    rng = np.random.default_rng(chain.n_joints + 10 * frame)
    force = rng.normal(size=3)
    for q in rng.uniform(-2, 2, (5, chain.n_joints)):
        np.testing.assert_allclose(signed_levers(chain, q, force, frame),
                                   pinocchio_signed_levers(chain, q, force, frame), atol=1e-12)


@pytest.mark.parametrize("mode", [0, 1, 2])
def test_fmu_equals_numpy_twin_in_every_lever_mode(detector_fmu, tmp_path, mode):
    q, dev = vp6242_cycle(seed=1)
    ref_path = write_reference(tmp_path / "ref.csv", q, dev)
    q2, dev2 = vp6242_cycle(n=150, seed=2)
    params = {"window": 30, "referenceFile": str(ref_path), "lever.min": 0.03, "lever.mode": mode}
    out = run_detector(detector_fmu, q2, dev2, parameters=params, outputs=("lever", "scaled", "cost"))
    twin = Detector(DetectorSettings.for_chain(VP6242).with_params(params))
    twin.set_reference(*read_reference(ref_path))
    for s in range(len(q2)):
        r = twin.step(q2[s], dev2[s])
        np.testing.assert_allclose(out.joints("joint[k].lever")[s, :6], r.lever, atol=1e-12)
        np.testing.assert_allclose(out.joints("joint[k].scaled")[s, :6], r.scaled, rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(out.joints("joint[k].cost")[s, :6], r.cost, rtol=1e-8, atol=1e-9)


def test_a_pure_task_force_is_found_and_leaves_no_residual(detector_fmu):
    # deviations that are exactly the torques of a 17 N force along the task direction (pinocchio's J^T f)
    rng = np.random.default_rng(4)
    q = rng.uniform(-1.5, 1.5, (40, 7))
    force = np.array([0.3, -0.2, -1.0])
    dev = np.array([17.0 * pinocchio_signed_levers(PANDA, qs, force, 1) for qs in q])
    params = {"nJoints": 7, "window": 5, "lever.mode": 2, "force.frame": 1, "force.x": force[0],
              "force.y": force[1], "force.z": force[2], **PANDA.detector_parameters()}
    out = run_detector(detector_fmu, q, dev, parameters=params, outputs=("scaled",))
    np.testing.assert_allclose(out["force.estimate"], 17.0, rtol=1e-12)
    np.testing.assert_allclose(out.joints("joint[k].scaled"), 0.0, atol=1e-11)
    # and the numpy twin fits the same force
    np.testing.assert_allclose(task_force(dev, [signed_levers(PANDA, qs, force, 1) for qs in q]), 17.0, rtol=1e-12)


def test_the_regularized_quotient_stays_bounded_through_a_zero_lever():
    lever = np.linspace(-0.2, 0.2, 4001)           # a lever passing through zero
    d = np.full_like(lever, 5.0)
    clamp, smooth = scale(d, lever, 0.01, "clamp"), scale(d, lever, 0.01, "regularized")
    assert clamp.max() == pytest.approx(5.0 / 0.01)                  # the paper's scaling jumps to d / lever.min
    assert smooth.max() <= 5.0 / (2 * 0.01) + 1e-9                  # bounded by d / (2 eps), reached at |l| = eps
    assert smooth[np.argmin(np.abs(lever))] == pytest.approx(0.0, abs=1e-9)   # and 0 where nothing is seen
    far = np.abs(lever) > 0.1                                        # the same as the paper's where levers are long
    np.testing.assert_allclose(smooth[far], clamp[far], rtol=0.011)


def test_lever_mode_out_of_range_is_refused(detector_fmu):
    from harness.fmi.driver import FmuError
    q, dev = vp6242_cycle(n=10)
    with pytest.raises(FmuError, match="lever.mode"):
        run_detector(detector_fmu, q, dev, parameters={"lever.mode": 3})
