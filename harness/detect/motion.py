"""The payload's dynamics in numpy (force.mode 1 and 2), the twin of the detector FMU's C code
(fmu_src/kamdtw/kinematics.c, motion_filter.c): the TCP point's acceleration from q, qd, qdd, the
payload's levers J_v,k(q)^T (g - a_c) / |g|, its whole wrench's J_k(q)^T [f; n] / |g|, and the
estimate of qd, qdd from sampled q.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..model.dh import PRISMATIC, DhChain, joint_axes
from .levers import unit

FILTER_WINDOWS = range(3, 17)       # velocity.window: KAMDTW_FILTER_MIN_WINDOW..KAMDTW_FILTER_MAX_WINDOW


def _columns(chain: DhChain, dirs: np.ndarray, points: np.ndarray, p: np.ndarray, upto: int) -> np.ndarray:
    """Columns 0..upto-1 of J_v at the point p: z_k x (p - p_k), or z_k for a prismatic joint."""
    cols = np.cross(dirs[:upto], p - points[:upto])
    prismatic = np.asarray(chain.joint_type[:upto]) == PRISMATIC
    cols[prismatic] = dirs[:upto][prismatic]
    return cols


def _acceleration(chain: DhChain, dirs: np.ndarray, points: np.ndarray, c: np.ndarray, qd: np.ndarray,
                  qdd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = chain.n_joints
    jac = _columns(chain, dirs, points, c, n)
    v_c = jac.T @ qd
    a, w = jac.T @ qdd, np.zeros(3)
    for k in range(n):
        z_dot = np.cross(w, dirs[k])        # axis k turns with the bodies of joints 1..k-1
        if chain.joint_type[k] == PRISMATIC:
            jdot = z_dot
        else:
            v_k = _columns(chain, dirs, points, points[k], k).T @ qd[:k] if k else np.zeros(3)
            jdot = np.cross(z_dot, c - points[k]) + np.cross(dirs[k], v_c - v_k)
            w = w + dirs[k] * qd[k]
        a = a + jdot * qd[k]
    return a, jac


def tcp_acceleration(chain: DhChain, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray:
    """The TCP point's acceleration in the base frame, J_v(q) qdd + dJ_v/dt qd, for one state (n,)."""
    dirs, points, T = joint_axes(chain, np.asarray(q, float))
    return _acceleration(chain, dirs, points, T[:3, 3], np.asarray(qd, float), np.asarray(qdd, float))[0]


def payload_levers(chain: DhChain, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, down: ArrayLike = (0.0, 0.0, -1.0),
                   gravity: float = 9.81) -> np.ndarray:
    """force.mode 1's signed levers J_v,k(q)^T (down - a_c / gravity) for states (n,) or (N, n) each:
    a payload of mass m carried at the TCP gives deviations m * gravity times these."""
    if not gravity > 0:
        raise ValueError(f"gravity = {gravity}: must be > 0")
    g = unit(down)
    q, qd, qdd = (np.asarray(x, float) for x in (q, qd, qdd))
    single = q.ndim == 1
    qs, qds, qdds = (np.atleast_2d(x) for x in (q, qd, qdd))
    out = np.empty_like(qs)
    for s in range(qs.shape[0]):
        dirs, points, T = joint_axes(chain, qs[s])
        a, jac = _acceleration(chain, dirs, points, T[:3, 3], qds[s], qdds[s])
        out[s] = jac @ (g - a / gravity)
    return out[0] if single else out


def _symmetric(six: ArrayLike) -> np.ndarray:
    """The symmetric 3x3 of (xx, xy, xz, yy, yz, zz)."""
    xx, xy, xz, yy, yz, zz = np.asarray(six, float).reshape(6)
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def tool_rotation(chain: DhChain, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The tool frame's angular velocity and acceleration in the base frame for one state (n,):
    the sums over the revolute joints of z_k qd_k and of z_k qdd_k + (w_k x z_k) qd_k, w_k the
    angular velocity of the body axis k is fixed to."""
    dirs, _, _ = joint_axes(chain, np.asarray(q, float))
    qd, qdd = np.asarray(qd, float), np.asarray(qdd, float)
    omega, alpha = np.zeros(3), np.zeros(3)
    for k in range(chain.n_joints):
        if chain.joint_type[k] != PRISMATIC:
            alpha = alpha + dirs[k] * qdd[k] + np.cross(omega, dirs[k]) * qd[k]
            omega = omega + dirs[k] * qd[k]
    return omega, alpha


def wrench_levers(chain: DhChain, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, com: ArrayLike = (0.0, 0.0, 0.0),
                  inertia: ArrayLike = (0.0,) * 6, down: ArrayLike = (0.0, 0.0, -1.0), gravity: float = 9.81) -> np.ndarray:
    """force.mode 2's signed levers J_k(q)^T [f; n] / gravity for states (n,) or (N, n) each: the
    joint torques per unit of weight of a payload whose centre of mass sits at com (tool frame, m)
    and whose inertia about it per unit mass is inertia (m^2: xx, xy, xz, yy, yz, zz, tool frame):
    f = gravity down - a_c, a_c the centre of mass's acceleration, and n = c x f - (I alpha +
    omega x I omega) its moment about the TCP (c, I in the base frame). A payload of mass m of that
    shape gives deviations m * gravity times these; with com and inertia zero they are payload_levers."""
    if not gravity > 0:
        raise ValueError(f"gravity = {gravity}: must be > 0")
    g = unit(down) * gravity
    per_mass = _symmetric(inertia)
    q, qd, qdd = (np.asarray(x, float) for x in (q, qd, qdd))
    single = q.ndim == 1
    qs, qds, qdds = (np.atleast_2d(x) for x in (q, qd, qdd))
    out = np.empty_like(qs)
    revolute = np.asarray(chain.joint_type) != PRISMATIC
    for s in range(qs.shape[0]):
        dirs, points, T = joint_axes(chain, qs[s])
        R, p = T[:3, :3], T[:3, 3]
        r = R @ np.asarray(com, float)
        a, _ = _acceleration(chain, dirs, points, p + r, qds[s], qdds[s])
        omega, alpha = tool_rotation(chain, qs[s], qds[s], qdds[s])
        inertia_base = R @ per_mass @ R.T
        f = g - a
        n = np.cross(r, f) - (inertia_base @ alpha + np.cross(omega, inertia_base @ omega))
        out[s] = (_columns(chain, dirs, points, p, chain.n_joints) @ f + revolute * (dirs @ n)) / gravity
    return out[0] if single else out


class MotionFilter:
    """qd and qdd at each newest sample from the last ``window`` positions: the causal least-squares
    quadratic through them (Savitzky-Golay at the newest sample), samples ``sample_time`` apart. Fewer
    samples held: one gives zeros, two a difference (qdd 0), three or more the quadratic."""

    def __init__(self, n_joints: int, window: int = 3, sample_time: float = 0.008):
        if window not in FILTER_WINDOWS:
            raise ValueError(f"velocity window = {window}: must be 3..16 samples")
        if not sample_time > 0:
            raise ValueError(f"sample_time = {sample_time}: must be > 0")
        self.n_joints, self.window, self.sample_time = n_joints, window, sample_time
        self._weights = [self._fit(n) for n in range(1, window + 1)]
        self.reset()

    def _fit(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        h = self.sample_time
        if n == 1:
            return np.zeros(1), np.zeros(1)
        if n == 2:
            return np.array([1.0, -1.0]) / h, np.zeros(2)
        tau = -np.arange(n, dtype=float)
        fit = np.linalg.pinv(np.vander(tau, 3, increasing=True))
        return fit[1] / h, 2.0 * fit[2] / h ** 2

    def reset(self) -> None:
        """Forget every sample."""
        self._history = np.zeros((0, self.n_joints))

    def push(self, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Add the sample q (n,) and return the estimates (qd, qdd) at it."""
        q = np.asarray(q, float).reshape(1, self.n_joints)
        self._history = np.vstack([q, self._history])[:self.window]      # newest first
        wv, wa = self._weights[len(self._history) - 1]
        return wv @ self._history, wa @ self._history

    def run(self, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """push every row of q (N, n) in turn: the estimates (N, n) each."""
        out = [self.push(row) for row in np.atleast_2d(np.asarray(q, float))]
        return np.array([v for v, _ in out]).reshape(-1, self.n_joints), np.array([a for _, a in out]).reshape(-1, self.n_joints)
