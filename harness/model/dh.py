"""Denavit-Hartenberg kinematics in numpy: the chain of a serial arm, its joint axes and TCP pose.

The C library in ``fmu_src/kamdtw/kinematics.c`` computes the same inside the detector FMU; this
module is the second implementation, used by the tests, the robot descriptions and offline analysis.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

STANDARD, MODIFIED = 0, 1
REVOLUTE, PRISMATIC = 0, 1
BASE, TOOL = 0, 1


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1.0]])
    ry = np.array([[cp, 0, sp], [0, 1.0, 0], [-sp, 0, cp]])
    rx = np.array([[1.0, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def _homogeneous(R: np.ndarray, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def _rot_z(theta: float) -> np.ndarray:
    return _homogeneous(rpy_matrix(0.0, 0.0, theta), (0, 0, 0))


def _rot_x(alpha: float) -> np.ndarray:
    return _homogeneous(rpy_matrix(alpha, 0.0, 0.0), (0, 0, 0))


def _trans(x=0.0, y=0.0, z=0.0) -> np.ndarray:
    return _homogeneous(np.eye(3), (x, y, z))


@dataclass(frozen=True)
class DhChain:
    """A serial arm in DH notation: row k is (a, alpha, d, offset, type) of joint k.

    Standard: T_k = Rz(theta) Tz(d) Tx(a) Rx(alpha), joint k turns about z_(k-1).
    Modified (Craig): T_k = Rx(alpha) Tx(a) Rz(theta) Tz(d), joint k turns about z_k.
    theta = q + offset for a revolute joint; theta = offset and d + q for a prismatic one.
    ``tool`` = (x, y, z, roll, pitch, yaw) of the TCP in the last DH frame.
    """
    a: tuple
    alpha: tuple
    d: tuple
    offset: tuple
    joint_type: tuple = ()
    convention: int = STANDARD
    tool: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    name: str = field(default="arm", compare=False)

    def __post_init__(self):
        n = len(self.a)
        for label in ("alpha", "d", "offset"):
            if len(getattr(self, label)) != n:
                raise ValueError(f"DhChain.{label}: {len(getattr(self, label))} values for {n} joints")
        if not self.joint_type:
            object.__setattr__(self, "joint_type", (REVOLUTE,) * n)
        if len(self.joint_type) != n:
            raise ValueError(f"DhChain.joint_type: {len(self.joint_type)} values for {n} joints")
        if self.convention not in (STANDARD, MODIFIED):
            raise ValueError(f"DhChain.convention: {self.convention!r} is neither 0 (standard) nor 1 (modified)")
        if len(self.tool) != 6:
            raise ValueError("DhChain.tool: give (x, y, z, roll, pitch, yaw)")

    @property
    def n_joints(self) -> int:
        """How many joints the chain has."""
        return len(self.a)

    def tool_transform(self) -> np.ndarray:
        """The tool's 4x4 transform in the last DH frame."""
        x, y, z, roll, pitch, yaw = self.tool
        return _homogeneous(rpy_matrix(roll, pitch, yaw), (x, y, z))

    def detector_parameters(self) -> dict:
        """Start values of the KaMdtwDetector FMU's kinematic parameters for this arm."""
        params: dict[str, float] = {"nJoints": self.n_joints, "dh.convention": int(self.convention)}
        for k in range(self.n_joints):
            j = f"joint[{k + 1}]"
            params[f"{j}.a"] = float(self.a[k])
            params[f"{j}.alpha"] = float(self.alpha[k])
            params[f"{j}.d"] = float(self.d[k])
            params[f"{j}.offset"] = float(self.offset[k])
            params[f"{j}.type"] = int(self.joint_type[k])
        for name, value in zip(("x", "y", "z", "roll", "pitch", "yaw"), self.tool):
            params[f"tool.{name}"] = float(value)
        return params


def joint_axes(chain: DhChain, q: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Axis directions (n, 3), points on the axes (n, 3) in the base frame, and the TCP transform."""
    q = np.asarray(q, dtype=float)
    if q.shape != (chain.n_joints,):
        raise ValueError(f"q: expected {chain.n_joints} joint values, got shape {q.shape}")
    T = np.eye(4)
    dirs, points = np.zeros((chain.n_joints, 3)), np.zeros((chain.n_joints, 3))
    for k in range(chain.n_joints):
        prismatic = chain.joint_type[k] == PRISMATIC
        theta = chain.offset[k] + (0.0 if prismatic else q[k])
        d = chain.d[k] + (q[k] if prismatic else 0.0)
        z_part = _rot_z(theta) @ _trans(z=d)
        x_part = _trans(x=chain.a[k]) @ _rot_x(chain.alpha[k])
        if chain.convention == STANDARD:
            dirs[k], points[k] = T[:3, 2], T[:3, 3]
            T = T @ z_part @ x_part
        else:
            T = T @ _rot_x(chain.alpha[k]) @ _trans(x=chain.a[k])
            dirs[k], points[k] = T[:3, 2], T[:3, 3]
            T = T @ z_part
    return dirs, points, T @ chain.tool_transform()


def tcp_transform(chain: DhChain, q: ArrayLike) -> np.ndarray:
    """The TCP's 4x4 transform in the base frame at joint positions q."""
    return joint_axes(chain, q)[2]
