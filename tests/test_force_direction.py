"""The task force's direction from a reference: against deviations built from pinocchio's Jacobians
(the oracle), in both frames, and on the built-in cells taught with the FMUs."""
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from harness.commission.cell.cell_fmus import detector_settings
from harness.commission.cell.scenario import load_scenario
from harness.commission.steps.pipeline import teach
from harness.detect.force_direction import (angle_between_lines, estimate_force, jacobians, loaded_phases,
                                            loaded_samples)
from harness.detect.levers import signed_levers
from harness.detect.reference import read_reference
from harness.model.robots import load_robot

NOISY_ANGLE = 2.0     # degrees: the direction recovered from deviations with 0.05 N m noise
LOAD_ANGLE = 8.0      # degrees: the load cell (the payload's inertial forces while it moves tilt the fit)
SNAP_ANGLE = 2.0      # degrees: the snap-fit cell (the robot stands still while it inserts)


def _angle(a, b) -> float:
    """Degrees between two directions, sign included."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


@pytest.fixture(scope="module")
def vp6242():
    """The VP-6242: its DH chain with the tool point at the robot's TCP, and pinocchio's model."""
    robot = load_robot("vp6242")
    base, flange = robot.dh_alignment()
    inverse = np.linalg.inv(flange)            # the TCP in the DH table's last frame
    tool = tuple(inverse[:3, 3]) + tuple(pin.rpy.matrixToRpy(inverse[:3, :3]))
    return robot, replace(robot.dh, tool=tool), base


def pinocchio_deviations(robot, base, q, force, frame):
    """tau - tauNominal of a motor holding a force at the TCP: -J_v(q)^T F, J_v from pinocchio's
    frame Jacobian (LOCAL_WORLD_ALIGNED), F in the DH base frame or the TCP frame."""
    model, data = robot.model, robot.model.createData()
    out = []
    for qk in q:
        pin.computeJointJacobians(model, data, qk)
        pin.updateFramePlacements(model, data)
        J = pin.getFrameJacobian(model, data, robot.tcp_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
        R = data.oMf[robot.tcp_frame].rotation
        F = base[:3, :3].T @ np.asarray(force, float)         # DH base frame -> the model's base frame
        if frame == "tool":
            F = R @ np.asarray(force, float)
        out.append(-J.T @ F)
    return np.array(out)


def random_poses(robot, n, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(np.maximum(robot.lower, -2.5), np.minimum(robot.upper, 2.5), (n, robot.n_joints))


def test_jacobians_match_pinocchio_and_the_signed_levers(vp6242):
    robot, chain, base = vp6242
    q = random_poses(robot, 40, 1)
    rows, rotations = jacobians(chain, q)
    for axis in np.eye(3):
        np.testing.assert_allclose(rows @ axis, -pinocchio_deviations(robot, base, q, axis, "base"), atol=1e-12)
        np.testing.assert_allclose(np.einsum("tkj,tj->tk", rows, rotations @ axis),
                                   -pinocchio_deviations(robot, base, q, axis, "tool"), atol=1e-12)
        np.testing.assert_allclose(rows @ axis, signed_levers(chain, q, axis, 0), atol=1e-12)


@pytest.mark.parametrize("frame", ["base", "tool"])
def test_a_constant_force_is_recovered_exactly_and_its_frame_chosen(vp6242, frame):
    robot, chain, base = vp6242
    q = random_poses(robot, 200, 2)
    true = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    deviation = pinocchio_deviations(robot, base, q, 17.0 * true, frame)
    est = estimate_force(chain, q, deviation, loaded=np.ones(len(q), bool))
    fit = getattr(est, frame)
    np.testing.assert_allclose(fit.direction, true, atol=1e-9)
    assert fit.magnitude == pytest.approx(17.0, rel=1e-9) and fit.r2 == pytest.approx(1.0, abs=1e-12)
    other = est.tool if frame == "base" else est.base
    assert est.better == frame and other.r2_profile < 0.95


@pytest.mark.parametrize("frame", ["base", "tool"])
def test_with_noise_within_the_stated_angle(vp6242, frame):
    robot, chain, base = vp6242
    q = random_poses(robot, 300, 3)
    true = np.array([-0.2, 0.6, -0.77])
    profile = np.abs(np.sin(np.linspace(0, 3 * np.pi, len(q)))) * 25.0 + 5.0     # the magnitude varies
    deviation = np.array([pinocchio_deviations(robot, base, qk[None], m * true / np.linalg.norm(true), frame)[0]
                          for qk, m in zip(q, profile)])
    deviation += np.random.default_rng(4).normal(0, 0.05, deviation.shape)
    est = estimate_force(chain, q, deviation, loaded=np.ones(len(q), bool))
    assert est.better == frame
    assert _angle(getattr(est, frame).direction, true) < NOISY_ANGLE
    assert getattr(est, frame).r2_profile > 0.99
    assert getattr(est, frame).angle_error < NOISY_ANGLE


def test_loaded_samples_are_where_the_force_acts(vp6242):
    robot, chain, base = vp6242
    q = np.linspace(robot.lower * 0.3, robot.upper * 0.3, 600)
    magnitude = np.zeros(len(q))
    magnitude[100:200] = 20.0
    magnitude[350:450] = 20.0
    deviation = np.array([pinocchio_deviations(robot, base, qk[None], (0, 0, -m), "base")[0] if m else np.zeros(6)
                          for qk, m in zip(q, magnitude)])
    deviation += np.random.default_rng(5).normal(0, 0.05, deviation.shape)
    phases = loaded_phases(loaded_samples(deviation))
    assert len(phases) == 2
    for (start, end), (a, b) in zip(phases, [(100, 199), (350, 449)]):
        assert abs(start - a) <= 6 and abs(end - b) <= 6
    assert not loaded_samples(np.random.default_rng(6).normal(0, 0.05, (500, 6))).any()
    with pytest.raises(ValueError, match="no loaded sample"):
        estimate_force(chain, q, np.zeros_like(q))


# ---------------------------------------------------------------- the built-in cells, taught with the FMUs

@pytest.fixture(scope="module")
def taught(tmp_path_factory):
    """The built-in cells, three places / poses each (the sixth place's and the fourth pose's
    orientations are kept), taught: scenario, detector chain, reference."""
    cells = {}
    for name, keep in (("load-manipulation", [0, 4, 5]), ("snap-fit", [0, 1, 2])):
        scenario = load_scenario(name)
        scenario = replace(scenario, targets=scenario.targets[keep], anomalies=[])
        robot = load_robot(scenario.robot)
        chain = detector_settings(scenario, robot).chain()
        cells[name] = scenario, chain, teach(scenario, tmp_path_factory.mktemp(name))
    return cells


@pytest.mark.parametrize("name,frame,true,within", [
    ("load-manipulation", "base", (0.0, 0.0, -1.0), LOAD_ANGLE),     # the load's weight on the robot
    ("snap-fit", "tool", (0.0, 0.0, -1.0), SNAP_ANGLE),              # the part pushing back along the tool's z
])
def test_the_built_in_cells_directions_are_recovered(taught, name, frame, true, within):
    scenario, chain, reference = taught[name]
    q, deviation = read_reference(reference)
    est = estimate_force(chain, q, deviation)
    assert est.better == frame
    assert _angle(est.best.direction, true) < within                          # sign included
    # the scenario's own direction (snap-fit: +z, the force the robot applies) is the same line
    assert angle_between_lines(est.best.direction, scenario.detector["force"]) < within
    assert len(est.phases) == len(scenario.targets)                            # one loaded phase per carry / insertion
    if name == "load-manipulation":
        assert est.best.magnitude == pytest.approx(scenario.payload_mass * 9.81, rel=0.25)
