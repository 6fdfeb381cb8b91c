"""Inverse kinematics with pinocchio: joint positions that put the TCP at a pose (damped least
squares on the 6-D pose error, or on the 3-D position only), within the joint limits."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .dh import rpy_matrix

if TYPE_CHECKING:
    from .robots import Robot


class IkError(ValueError):
    """The target cannot be reached (within the joint limits) from the given start."""


def solve_ik(robot: Robot, target: ArrayLike, q0: ArrayLike | None = None, tol: float = 1e-9, max_iterations: int = 500,
             damping: float = 1e-4) -> np.ndarray:
    """Joint positions for a TCP target (x, y, z) or (x, y, z, roll, pitch, yaw) in the base frame,
    R = Rz(yaw) Ry(pitch) Rx(roll); q0 seeds the search (default: the middle of the limits)."""
    target = np.asarray(target, dtype=float)
    if target.shape not in ((3,), (6,)):
        raise ValueError(f"IK target: give (x, y, z) or (x, y, z, roll, pitch, yaw), got {target.tolist()}")
    model, data, fid = robot.model, robot.data, robot.tcp_frame
    lower, upper = robot.lower, robot.upper
    q = np.clip(np.asarray(q0, float) if q0 is not None else (lower + upper) / 2, lower, upper)
    full = target.size == 6
    goal = pin.SE3(rpy_matrix(*target[3:]) if full else np.eye(3), target[:3])
    for _ in range(max_iterations):
        pin.framesForwardKinematics(model, data, q)
        current = data.oMf[fid]
        if full:
            error = pin.log6(current.actInv(goal)).vector            # in the TCP frame
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)
        else:
            error = goal.translation - current.translation
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        if np.linalg.norm(error) < tol:
            return q
        dq = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(J.shape[0]), error)
        q = np.clip(pin.integrate(model, q, dq), lower, upper)
    raise IkError(f"IK target {target.tolist()}: not reached within the joint limits "
                  f"(remaining error {np.linalg.norm(error):.2e})")
