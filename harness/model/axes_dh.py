"""A DH table from joint axes: the exact Denavit-Hartenberg description of a serial arm given the
lines of its joint axes and its TCP pose in one configuration (q = 0).

How the frames are chosen (both conventions use the same lines; only where the frames sit on them
differs):

- Frame 0 (the DH base): z on the first joint's axis, its origin the foot of the given base frame's
  origin on that axis, x the given base frame's x projected onto the plane normal to the axis (its y
  where x is along the axis). Its pose in the given base frame is returned beside the chain, so a
  vector in the base frame is ``B[:3, :3].T @ v`` in the DH base frame.
- Between consecutive axes k and k+1 the common normal gives x and the link length a:
  skew axes: the unique shortest segment; intersecting axes: a = 0 at the intersection, x along
  ±(z_k × z_k+1), the sign that keeps x nearest the previous frame's x (offsets within ±π/2);
  parallel axes: the common normal through the point where the previous common normal meets axis k
  (in the standard convention that point is the previous frame's origin), so d_k = 0 there;
  coincident axes: a = 0, d = 0, x kept from the previous frame.
- The last frame: z on the last axis, x kept from the frame before it, its origin the foot of the
  TCP's origin on the last axis; ``tool`` is the TCP in that frame.
- Offsets: theta (revolute) or d (prismatic) at q = 0 are the values of the given configuration, so
  the chain at q reproduces the arm at q.

Axes within PARALLEL_TOL (|z_k × z_k+1|) of parallel are taken as parallel and within DISTANCE_TOL
as meeting. Axes a little further from parallel have their unique common normal far away (d ~
distance / angle): the table is still exact, but ill-conditioned, as DH tables of nearly parallel
axes are; measured axes that should be parallel are best made so before they come here.

Standard (``convention=0``): frame k sits on axis k+1, its origin where the common normal of axes k
and k+1 meets axis k+1. Modified (``convention=1``, Craig): frame k sits on axis k, its origin where
that normal leaves axis k.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from .dh import MODIFIED, PRISMATIC, REVOLUTE, STANDARD, DhChain

PARALLEL_TOL = 1e-9      # |z_k x z_k+1| below this: parallel axes
DISTANCE_TOL = 1e-9      # m: lines closer than this meet
# m: no axis or TCP of an arm lies further from its base frame's origin (a km is far beyond any cell;
# much further and the table's 1e-8 m checks are below what doubles hold)
MAX_DISTANCE = 1000.0


def _vector_text(v) -> str:
    return "(" + ", ".join(f"{float(x):.6g}" for x in v) + ")"


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    norm = np.linalg.norm(v)
    if not np.all(np.isfinite(v)) or not np.isfinite(norm) or norm < 1e-12:
        raise ValueError(f"{what}: its direction {_vector_text(v)} "
                         + ("is not finite" if not np.all(np.isfinite(v)) else "has no length (a zero axis)"))
    return v / norm


def _near(point: np.ndarray, what: str) -> None:
    if not np.all(np.isfinite(point)):
        raise ValueError(f"{what} {_vector_text(point)}: not a finite point")
    if np.max(np.abs(point)) > MAX_DISTANCE:
        raise ValueError(f"{what} {_vector_text(point)}: more than {MAX_DISTANCE:g} m from the base frame's origin")


def _foot(point: np.ndarray, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """The foot of point on the line through origin along the unit direction."""
    return origin + direction * float(direction @ (point - origin))


def _perpendicular(v: np.ndarray, z: np.ndarray) -> np.ndarray | None:
    """v's component normal to the unit z, made unit length (None if v is along z)."""
    p = v - z * float(z @ v)
    n = np.linalg.norm(p)
    return p / n if n > 1e-9 else None


def _frame(x: np.ndarray, z: np.ndarray, origin: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 0], T[:3, 2] = x, z
    T[:3, 1] = np.cross(z, x)
    T[:3, 3] = origin
    return T


def _common_normal(p1, z1, p2, z2, entry, x_prev):
    """(start on line 1, end on line 2, unit x from line 1 to line 2, parallel?) of two lines; entry is
    where the previous common normal meets line 1 (used for parallel and coincident lines)."""
    cross = np.cross(z1, z2)
    s = np.linalg.norm(cross)
    if s < PARALLEL_TOL:                       # parallel: the normal through the entry point
        start = _foot(entry, p1, z1)
        end = _foot(start, p2, z2)
        gap = end - start
        if np.linalg.norm(gap) < DISTANCE_TOL:  # coincident
            return start, start, x_prev
        return start, end, gap / np.linalg.norm(gap)
    n = cross / s
    w = p2 - p1
    # closest points: p1 + t1 z1, p2 + t2 z2
    b = float(z1 @ z2)
    d, e = float(z1 @ w), float(z2 @ w)
    denom = s * s                              # 1 - b², without its cancellation near parallel
    t1 = (d - b * e) / denom
    t2 = (b * d - e) / denom
    start, end = p1 + t1 * z1, p2 + t2 * z2
    gap = end - start
    if np.linalg.norm(gap) < DISTANCE_TOL:     # intersecting: x along ±(z1 x z2), nearest the previous x
        x = n if float(n @ x_prev) >= 0 else -n
        middle = (start + end) / 2
        return middle, middle, x
    return start, end, gap / np.linalg.norm(gap)


def _standard_row(T: np.ndarray) -> tuple[float, float, float, float]:
    """(theta, d, a, alpha) of T = Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    R, p = T[:3, :3], T[:3, 3]
    theta = float(np.arctan2(R[1, 0], R[0, 0]))
    alpha = float(np.arctan2(R[2, 1], R[2, 2]))
    return theta, float(p[2]), float(p[0] * np.cos(theta) + p[1] * np.sin(theta)), alpha


def _modified_row(T: np.ndarray) -> tuple[float, float, float, float]:
    """(theta, d, a, alpha) of T = Rx(alpha) Tx(a) Rz(theta) Tz(d)."""
    R, p = T[:3, :3], T[:3, 3]
    alpha = float(np.arctan2(-R[1, 2], R[2, 2]))
    theta = float(np.arctan2(-R[0, 1], R[0, 0]))
    return theta, float(-p[1] * np.sin(alpha) + p[2] * np.cos(alpha)), float(p[0]), alpha


def _rpy(R: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) with R = Rz(yaw) Ry(pitch) Rx(roll) (dh.rpy_matrix's order)."""
    pitch = float(np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0])))
    if np.hypot(R[0, 0], R[1, 0]) < 1e-12:     # gimbal lock: put all of the turn into roll
        return float(np.arctan2(-R[1, 2], R[1, 1])), pitch, 0.0
    return float(np.arctan2(R[2, 1], R[2, 2])), pitch, float(np.arctan2(R[1, 0], R[0, 0]))


def dh_from_axes(directions: ArrayLike, points: ArrayLike, joint_types: Sequence[int], tcp: ArrayLike,
                 convention: int = STANDARD, base: ArrayLike | None = None,
                 name: str = "arm") -> tuple[DhChain, np.ndarray]:
    """The DH chain of the arm whose joint k turns about (revolute, 0) or slides along (prismatic, 1)
    the line through points[k] along directions[k] (base frame, at q = 0), with the TCP at the 4x4 pose
    tcp (base frame, q = 0); and the 4x4 pose B of the chain's base frame in the given base frame:
    B @ tcp_transform(chain, q) is the TCP in the base frame at every q, and joint k's axis of
    ``joint_axes(chain, q)`` is B's rotation times the arm's. ``base``: the DH base frame wanted (its
    z along the first axis and its origin on it; ValueError otherwise); None chooses it (see the
    module's notes). ValueError, naming the joint, for inconsistent shapes, a zero or non-finite
    direction, a point or TCP more than MAX_DISTANCE from the origin, or an improper TCP pose."""
    z_all = np.asarray(directions, dtype=float)
    p_all = np.asarray(points, dtype=float)
    n = len(z_all)
    if z_all.shape != (n, 3) or p_all.shape != (n, 3) or n == 0:
        raise ValueError(f"directions and points: expected two (n, 3) arrays, got {z_all.shape} and {p_all.shape}")
    types = tuple(int(t) for t in joint_types)
    if len(types) != n or any(t not in (REVOLUTE, PRISMATIC) for t in types):
        raise ValueError(f"joint_types: {n} values of 0 (revolute) or 1 (prismatic), got {tuple(joint_types)}")
    if convention not in (STANDARD, MODIFIED):
        raise ValueError(f"convention: {convention!r} is neither 0 (standard) nor 1 (modified)")
    z_all = np.array([_unit(z, f"joint {k + 1}'s axis") for k, z in enumerate(z_all)])
    for k, point in enumerate(p_all):
        _near(point, f"joint {k + 1}'s axis passes through")
    tcp = _proper_pose(tcp, "the TCP pose")
    _near(tcp[:3, 3], "the TCP at")
    # frame 0, on the first axis
    if base is None:
        x0 = _perpendicular(np.array([1.0, 0, 0]), z_all[0])
        if x0 is None:
            x0 = _perpendicular(np.array([0, 1.0, 0]), z_all[0])
            assert x0 is not None       # a unit z is not along both x and y
        F0 = _frame(x0, z_all[0], _foot(np.zeros(3), p_all[0], z_all[0]))
    else:
        F0 = _proper_pose(base, "base")
        _near(F0[:3, 3], "base: its origin")
        if np.linalg.norm(F0[:3, 2] - z_all[0]) > 1e-9 or \
                np.linalg.norm(F0[:3, 3] - _foot(F0[:3, 3], p_all[0], z_all[0])) > DISTANCE_TOL:
            raise ValueError("base: its z axis must lie on the first joint's axis, pointing the same way")
    # the common normal of each pair of consecutive axes
    starts, ends, xs = [], [], []
    entry, x_prev = F0[:3, 3], F0[:3, 0]
    for k in range(n - 1):
        start, end, x = _common_normal(p_all[k], z_all[k], p_all[k + 1], z_all[k + 1], entry, x_prev)
        starts.append(start)
        ends.append(end)
        xs.append(x)
        entry, x_prev = end, x
    last_origin = _foot(tcp[:3, 3], p_all[-1], z_all[-1])
    if convention == STANDARD:   # frame k on axis k+1 (k = 1..n-1), frame n on axis n
        frames = [F0] + [_frame(xs[k], z_all[k + 1], ends[k]) for k in range(n - 1)]
        frames.append(_frame(x_prev, z_all[-1], last_origin))
        rows = [_standard_row(_inverse(frames[k]) @ frames[k + 1]) for k in range(n)]
    else:                        # frame k on axis k (k = 1..n)
        frames = [F0] + [_frame(xs[k], z_all[k], starts[k]) for k in range(n - 1)]
        frames.append(_frame(x_prev, z_all[-1], last_origin))
        rows = [_modified_row(_inverse(frames[k]) @ frames[k + 1]) for k in range(n)]
    tool_T = _inverse(frames[-1]) @ tcp
    chain = DhChain(a=_clean(r[2] for r in rows), alpha=_clean(r[3] for r in rows), d=_clean(r[1] for r in rows),
                    offset=_clean(r[0] for r in rows), joint_type=types, convention=convention,
                    tool=_clean((*tool_T[:3, 3], *_rpy(tool_T[:3, :3]))), name=name)
    try:
        _check(chain, frames, tcp)
    except ArithmeticError:
        # axes a hair from parallel: their exact common normal so far away that doubles lose the arm
        far = max(range(n - 1), key=lambda k: np.linalg.norm(starts[k] - p_all[k]))
        reach = float(np.linalg.norm(starts[far] - p_all[far]))
        if reach <= MAX_DISTANCE:
            raise
        angle = float(np.arcsin(min(1.0, np.linalg.norm(np.cross(z_all[far], z_all[far + 1])))))
        raise ValueError(f"joints {far + 1} and {far + 2}: their axes are {angle:.3g} rad from parallel, so their "
                         f"common normal lies {reach:.3g} m away, and a DH table that far out cannot hold the arm "
                         "to 1e-8 m; make the axes parallel (an exact pi/2, not a rounded one) or turn them apart") from None
    return chain, F0


def _inverse(T: np.ndarray) -> np.ndarray:
    """The inverse of a rigid transform (never singular, unlike a general 4x4's)."""
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def _clean(values) -> tuple[float, ...]:
    """Rounding noise (below 1e-12) set to zero, so that a table reads as it would be written."""
    return tuple(0.0 if abs(v) < 1e-12 else float(v) for v in values)


def _proper_pose(T: ArrayLike, what: str) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError(f"{what}: expected a finite 4x4 transform, got "
                         + ("one that is not finite" if T.shape == (4, 4) else f"shape {T.shape}"))
    R = T[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0:
        raise ValueError(f"{what}: its rotation is not a proper rotation matrix")
    return T


def _check(chain: DhChain, frames: list, tcp: np.ndarray) -> None:
    """The chain at q = 0 reproduces the frames (a guard on the construction, not on the input)."""
    from .dh import joint_axes
    _, _, T = joint_axes(chain, np.zeros(chain.n_joints))
    error = np.abs(frames[0] @ T - tcp).max()
    if error > 1e-8:
        raise ArithmeticError(f"dh_from_axes: the chain misses the TCP by {error:.3g}")
