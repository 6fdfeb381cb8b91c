"""Lever lengths (eqs. 1-10) of the C core and of the numpy twin against pinocchio's |J_v^T f|."""
import math

import numpy as np
import pytest

from harness.detect import native_detector as _core, levers
from harness.model import dh
from conftest import ARMS, VP6242, pinocchio_levers, pinocchio_tcp

FORCES = [((0, 0, -1), 0), ((1, 2, -0.5), 0), ((0, 0, 1), 1), ((0.3, -1, 0.2), 1)]


@pytest.mark.parametrize("chain", ARMS, ids=lambda c: c.name)
def test_tcp_pose_matches_pinocchio(chain):
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(-math.pi, math.pi, chain.n_joints)
        expected = pinocchio_tcp(chain, q)
        np.testing.assert_allclose(_core.tcp_transform(chain, q), expected, atol=1e-12)
        np.testing.assert_allclose(dh.tcp_transform(chain, q), expected, atol=1e-12)


@pytest.mark.parametrize("force,frame", FORCES, ids=lambda x: str(x))
@pytest.mark.parametrize("chain", ARMS, ids=lambda c: c.name)
def test_lever_lengths_match_pinocchio_jacobian(chain, force, frame):
    rng = np.random.default_rng(11)
    q = rng.uniform(-math.pi, math.pi, (30, chain.n_joints))
    expected = np.array([pinocchio_levers(chain, qk, force, frame) for qk in q])
    np.testing.assert_allclose(_core.lever_lengths(chain, q, force, frame), expected, atol=1e-12)
    np.testing.assert_allclose(levers.lever_lengths(chain, q, force, frame), expected, atol=1e-12)


def test_planar_arm_against_hand_calculation():
    # Two links of 0.4 m and 0.3 m in a vertical plane, force along -y (gravity in that plane):
    # the torque lever of joint 1 is the horizontal reach, of joint 2 the forearm's reach.
    arm = dh.DhChain(a=(0.4, 0.3), alpha=(0, 0), d=(0, 0), offset=(0, 0))
    for q1, q2 in [(0.0, 0.0), (0.3, -1.1), (2.0, 0.7)]:
        lever = _core.lever_lengths(arm, np.array([q1, q2]), (0, -1, 0), 0)
        reach1 = abs(0.4 * math.cos(q1) + 0.3 * math.cos(q1 + q2))
        reach2 = abs(0.3 * math.cos(q1 + q2))
        np.testing.assert_allclose(lever, [reach1, reach2], atol=1e-15)


def test_vp6242_home_pose():
    # DH zero pose of the VP-6242: arm straight up (offset pi/2 on joint 2), forearm forward.
    T = _core.tcp_transform(VP6242, np.zeros(6))
    np.testing.assert_allclose(T[:3, 3], pinocchio_tcp(VP6242, np.zeros(6))[:3, 3], atol=1e-15)
    # gravity acts along the base z axis: joint 1 (about z) never carries it
    q = np.random.default_rng(3).uniform(-1, 1, (10, 6))
    assert np.all(_core.lever_lengths(VP6242, q, (0, 0, -1), 0)[:, 0] < 1e-12)


def test_bad_force_direction_is_rejected():
    with pytest.raises(ValueError, match="force direction"):
        levers.lever_lengths(VP6242, np.zeros(6), (0, 0, 0))
    with pytest.raises(ValueError):
        _core.lever_lengths(VP6242, np.zeros(6), (0, 0, 0))
