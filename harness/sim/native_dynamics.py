"""ctypes binding to the robot FMU's FMI-free C dynamics (fmu_src/robot): RNEA, forward dynamics and
the TCP pose, for the tests against pinocchio."""
from __future__ import annotations

import ctypes
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from .._native import D as _D, core_library, dp as _dp
from ..fmi.variables import ROBOT


@lru_cache(maxsize=1)
def _robot_lib() -> ctypes.CDLL:
    lib = core_library()
    for fn in (lib.robot_api_rnea, lib.robot_api_forward_dynamics):
        fn.argtypes = [ctypes.c_int, _D, _D, _D, _D, _D, _D, _D]
        fn.restype = ctypes.c_int
    lib.robot_api_tcp_pose.argtypes = [ctypes.c_int, _D, _D, _D, _D]
    lib.robot_api_tcp_pose.restype = ctypes.c_int
    return lib


def _optional(x):
    return None if x is None else _dp(x)


def _robot_call(fn, n, model_vector, body, x1, x2, x3, fext):
    arrays = [np.ascontiguousarray(v, dtype=float) for v in (model_vector, x1, x2, x3)]
    body = None if body is None else np.ascontiguousarray(body, dtype=float)
    fext = None if fext is None else np.ascontiguousarray(fext, dtype=float).reshape(n, 6)
    out = np.empty(n)
    rc = fn(n, _dp(arrays[0]), _optional(body), _dp(arrays[1]), _dp(arrays[2]), _dp(arrays[3]), _optional(fext),
            _dp(out))
    if rc != 0:
        raise ValueError(f"robot dynamics: {n} joints is outside 1..{ROBOT.max_joints}")
    return out


def robot_rnea(n: int, model_vector: ArrayLike, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
               fext: ArrayLike | None = None, body: ArrayLike | None = None) -> np.ndarray:
    """tau of the C RNEA. body = (mass, com xyz, inertia xx xy xz yy yz zz) at the TCP or None."""
    return _robot_call(_robot_lib().robot_api_rnea, n, model_vector, body, q, qd, qdd, fext)


def robot_forward_dynamics(n: int, model_vector: ArrayLike, q: ArrayLike, qd: ArrayLike, tau: ArrayLike,
                           fext: ArrayLike | None = None, body: ArrayLike | None = None) -> np.ndarray:
    """qdd of the C forward dynamics (ABA) for torques tau; fext and body as in robot_rnea."""
    return _robot_call(_robot_lib().robot_api_forward_dynamics, n, model_vector, body, q, qd, tau, fext)


def robot_tcp_pose(n: int, model_vector: ArrayLike, q: ArrayLike) -> np.ndarray:
    """The TCP's 4x4 transform in the base frame, from the C kinematics."""
    mv, q = np.ascontiguousarray(model_vector, dtype=float), np.ascontiguousarray(q, dtype=float)
    R, p = np.empty(9), np.empty(3)
    if _robot_lib().robot_api_tcp_pose(n, _dp(mv), _dp(q), _dp(R), _dp(p)) != 0:
        raise ValueError(f"robot dynamics: {n} joints is outside 1..{ROBOT.max_joints}")
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R.reshape(3, 3), p
    return T
