"""Equivalent lever lengths in numpy (paper eqs. 1-10), the twin of the detector FMU's C code."""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..model.dh import BASE, PRISMATIC, TOOL, DhChain, joint_axes


def unit(direction: ArrayLike) -> np.ndarray:
    """direction (3,) scaled to length 1; ValueError for a zero or non-finite vector."""
    f = np.asarray(direction, dtype=float).reshape(3)
    norm = np.linalg.norm(f)
    if not np.isfinite(norm) or norm == 0.0:
        raise ValueError(f"force direction {tuple(f)}: must be a finite non-zero vector")
    return f / norm


def lever_lengths(chain: DhChain, q: ArrayLike, force: ArrayLike = (0.0, 0.0, -1.0), frame: int = BASE) -> np.ndarray:
    """Equivalent lever length of every joint (eq. 10) for configurations q, shape (n,) or (N, n).

    |z_k . (r_k x f)| for a revolute joint, r_k from its axis to the TCP; this is |J_v,k(q)^T f|.
    |z_k . f| (dimensionless) for a prismatic joint. ``frame``: 0 force fixed in the base frame,
    1 in the tool frame.
    """
    return np.abs(signed_levers(chain, q, force, frame))


def signed_levers(chain: DhChain, q: ArrayLike, force: ArrayLike = (0.0, 0.0, -1.0), frame: int = BASE) -> np.ndarray:
    """J_v,k(q)^T f with its sign: the torque at each joint of a unit force f at the TCP."""
    f_unit = unit(force)
    if frame not in (BASE, TOOL):
        raise ValueError(f"frame: {frame!r} is neither 0 (base) nor 1 (tool)")
    q = np.asarray(q, dtype=float)
    single = q.ndim == 1
    qs = np.atleast_2d(q)
    out = np.empty_like(qs)
    for s, qk in enumerate(qs):
        dirs, points, T = joint_axes(chain, qk)
        f = T[:3, :3] @ f_unit if frame == TOOL else f_unit
        r = T[:3, 3] - points
        revolute = np.einsum("ij,ij->i", dirs, np.cross(r, f))
        prismatic = dirs @ f
        out[s] = np.where(np.asarray(chain.joint_type) == PRISMATIC, prismatic, revolute)
    return out[0] if single else out
