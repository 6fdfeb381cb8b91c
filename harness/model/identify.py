"""Joint axes from single-axis moves: what the TCP traces when one joint moves alone.

A revolute joint turned alone moves the TCP on a circle about its axis; a prismatic one on a line
along it. Fitting those gives each joint's axis (direction and a point on it) in the home pose,
which is all a DH table is made of (``dh_from_axes``). With TCP orientations (a controller's
``actual_TCP_pose``) the rotation itself gives the axis, also where the TCP lies on it; with
positions only (a laser tracker) the TCP must stay off every axis.

Each fit uses the recorded joint values: the model of move k is p_i = c + R(z, q_i - q_home)(p_0 - c)
(and R_i = R(z, q_i - q_home) R_0 with orientations), fitted by least squares from a closed-form
start (a 3-D circle or line fit, or the rotations' axis). Pure numpy/scipy: no FMU here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from .axes_dh import dh_from_axes
from .dh import PRISMATIC, REVOLUTE, STANDARD, DhChain

# Orientation noise taken as position noise over this length (m per rad): a tool's orientation
# measured by three points 0.1 m apart. It is also the weight of rotation residuals in the fits.
ORIENTATION_LENGTH = 0.1


class IdentificationError(ValueError):
    """The measurement does not determine a joint's axis; the message says which and why."""


@dataclass(frozen=True)
class Circle:
    """A circle in space: centre, unit normal, radius and the rms distance of the points from it."""
    centre: np.ndarray
    normal: np.ndarray
    radius: float
    rms: float


@dataclass(frozen=True)
class Line:
    """A line in space: a point on it, a unit direction and the rms distance of the points from it."""
    point: np.ndarray
    direction: np.ndarray
    rms: float


def _perpendicular_basis(z: np.ndarray) -> np.ndarray:
    """Two unit vectors (2, 3) perpendicular to z and to each other."""
    helper = np.eye(3)[int(np.argmin(np.abs(z)))]
    e1 = np.cross(z, helper)
    e1 /= np.linalg.norm(e1)
    return np.array([e1, np.cross(z, e1)])


def _points(points: ArrayLike, least: int, joint: int | None = None) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    whose = "points" if joint is None else f"joint {joint + 1}'s TCP positions"
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{whose}: expected an (N, 3) array, got shape {p.shape}")
    if len(p) < least:
        raise IdentificationError(f"{whose}: {len(p)} samples, at least {least} are needed")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{whose}: must be finite")
    return p


def _travel(p: np.ndarray, ref: int) -> float:
    """How far the TCP got from where it was at sample ref (m)."""
    return float(np.max(np.linalg.norm(p - p[ref], axis=1)))


def fit_line(points: ArrayLike) -> Line:
    """The least-squares line through points (N, 3) (total least squares: the principal direction)."""
    p = _points(points, 2)
    centroid = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - centroid)
    direction = vt[0]
    off = (p - centroid) - np.outer((p - centroid) @ direction, direction)
    return Line(centroid, direction, float(np.sqrt(np.mean(np.sum(off ** 2, axis=1)))))


def _circle_residuals(p: np.ndarray, centre: np.ndarray, normal: np.ndarray, radius: float) -> np.ndarray:
    d = p - centre
    height = d @ normal
    in_plane = np.linalg.norm(d - np.outer(height, normal), axis=1)
    return np.concatenate([height, in_plane - radius])


def fit_circle(points: ArrayLike) -> Circle:
    """The circle through points (N >= 3, 3): plane by SVD, circle in it by the algebraic (Kasa)
    fit, then the geometric fit (distances to the circle) by least squares. The normal's sign is
    arbitrary here; ValueError if the points lie on a line or in one point."""
    p = _points(points, 3)
    centroid = p.mean(axis=0)
    _, s, vt = np.linalg.svd(p - centroid)
    if s[1] <= 1e-12 * max(s[0], 1e-300):
        raise ValueError("points lie on a line (or in one point): no circle through them")
    e1, e2, normal = vt
    u, v = (p - centroid) @ e1, (p - centroid) @ e2
    A = np.column_stack([2 * u, 2 * v, np.ones_like(u)])
    (a, b, c), *_ = np.linalg.lstsq(A, u ** 2 + v ** 2, rcond=None)
    centre0 = centroid + a * e1 + b * e2
    radius0 = float(np.sqrt(max(c + a * a + b * b, 0.0)))
    basis = np.array([e1, e2])

    def unpack(x):
        n = normal + x[3:5] @ basis
        return centre0 + x[:3], n / np.linalg.norm(n), radius0 + x[5]

    fit = least_squares(lambda x: _circle_residuals(p, *unpack(x)), np.zeros(6), x_scale=max(radius0, 1e-9),
                        xtol=1e-14, ftol=1e-14, gtol=1e-14)
    centre, n, radius = unpack(fit.x)
    rms = float(np.sqrt(np.mean(_circle_residuals(p, centre, n, radius).reshape(2, -1) ** 2) * 2))
    return Circle(centre, n, float(abs(radius)), rms)


@dataclass(frozen=True)
class JointAxis:
    """A joint's axis in the home pose: unit direction (positive q turns or moves along it), a point
    on it (for a prismatic joint, the TCP at home), the TCP pose at home that the fit found, the
    radius of the TCP's circle (the travel for a prismatic joint), the rms position residual (m),
    and how far the measured motion per unit q is from 1 (a wrong joint scale or sign shows here)."""
    joint_type: int
    direction: np.ndarray
    point: np.ndarray
    home_position: np.ndarray
    home_rotation: np.ndarray | None
    radius: float
    rms: float
    scale: float


def _rotations(rotation: ArrayLike | None, n: int) -> np.ndarray | None:
    if rotation is None:
        return None
    R = np.asarray(rotation, dtype=float)
    if R.shape != (n, 3, 3):
        raise ValueError(f"rotation: expected ({n}, 3, 3), got {R.shape}")
    return R


def fit_revolute_axis(dq: ArrayLike, positions: ArrayLike, rotations: ArrayLike | None = None, joint: int = 0,
                      min_radius: float = 0.005) -> JointAxis:
    """The axis of a revolute joint turned alone by dq (N,) from home (dq = 0), with the TCP at
    positions (N, 3) and, if measured, rotations (N, 3, 3). Without rotations the TCP's circle
    must have at least min_radius (m): IdentificationError otherwise (joint is 0-based, for the
    message)."""
    dq = np.asarray(dq, dtype=float)
    p = _points(positions, 3, joint)
    R = _rotations(rotations, len(p))
    if dq.shape != (len(p),):
        raise ValueError(f"dq: expected ({len(p)},), got {dq.shape}")
    _check_span(dq, joint, REVOLUTE)
    ref = int(np.argmin(np.abs(dq)))
    if R is not None:
        # the rotations' axis: R_i R_ref^T = Rot(z, dq_i - dq_ref), its rotation vector is z (dq_i - dq_ref)
        rel = Rotation.from_matrix(R @ R[ref].T).as_rotvec()
        step = dq - dq[ref]
        within = np.abs(step) < 2.5                  # a rotation vector wraps past half a turn
        z = rel[within].T @ step[within]
        # a joint's turn turns the TCP as much: a turn under a tenth of it is no rotation of this joint
        if np.linalg.norm(z) < 0.1 * float(step[within] @ step[within]):
            turned = float(np.max(np.linalg.norm(rel, axis=1)))
            raise IdentificationError(
                f"joint {joint + 1}: its moves turn the TCP by {turned * 1e3:.1f} mrad while the joint turns "
                f"{np.ptp(dq):.3g} rad: the recorded TCP orientations do not follow this joint (orientation columns "
                "that do not change, or another joint's q in its column?)")
        z /= np.linalg.norm(z)
        # a point on it from the rigid motion: (I - R_i) c = p_i - R_i p_ref
        Rrel = Rotation.from_rotvec(np.outer(step, z)).as_matrix()
        A = (np.eye(3) - Rrel).reshape(-1, 3)
        b = (p - np.einsum("nij,j->ni", Rrel, p[ref])).reshape(-1)
        c, *_ = np.linalg.lstsq(A, b, rcond=None)
    else:
        try:
            circle = fit_circle(p)
        except ValueError:
            circle = None
        travel = _travel(p, ref)
        if travel < 1e-6:
            raise IdentificationError(
                f"joint {joint + 1}: its moves trace no circle: the TCP moved {travel * 1e3:.1f} mm while the joint "
                f"turned {np.ptp(dq):.3g} rad: it is on the joint's axis (or the positions do not come from this "
                "joint's moves). Measure the TCP's orientation too (a pose), measure a point off the axis, or choose "
                "a home pose where another joint moves the TCP off it")
        if circle is None or circle.radius < min_radius:
            radius = 0.0 if circle is None else circle.radius
            raise IdentificationError(
                f"joint {joint + 1}: the TCP moves on a circle of {radius * 1000:.3g} mm radius only: it is (nearly) "
                "on the joint's axis. Measure the TCP's orientation too (a pose), measure a point off the axis, "
                "or choose a home pose where another joint moves the TCP off it")
        z, c = circle.normal, circle.centre
        e = _perpendicular_basis(z)
        angle = np.unwrap(np.arctan2((p - c) @ e[1], (p - c) @ e[0]))
        if np.polyfit(dq, angle, 1)[0] < 0:       # positive q turns the TCP counter-clockwise about z
            z = -z
    return _refine_revolute(dq, p, R, z, c, joint)


def _check_span(dq: np.ndarray, joint: int, joint_type: int) -> None:
    """A move long enough to show the axis, and no longer than a turn (revolute) or 10 m (prismatic):
    more is a recording in other units, and its rotations wrap."""
    span = float(np.ptp(dq))
    if joint_type == REVOLUTE and span < 0.05:
        raise IdentificationError(f"joint {joint + 1}: it moved {span:.3g} rad only; move it by more than "
                                  "0.05 rad (the further, the better the axis)")
    if joint_type == REVOLUTE and span > 2 * np.pi:
        raise IdentificationError(f"joint {joint + 1}: it moved {span:.3g} rad, more than a turn: is q in degrees?")
    if joint_type == PRISMATIC and span < 1e-3:
        raise IdentificationError(f"joint {joint + 1}: it moved {span * 1000:.3g} mm only; move it by more "
                                  "than 1 mm (the further, the better the axis)")
    if joint_type == PRISMATIC and span > 10.0:
        raise IdentificationError(f"joint {joint + 1}: it moved {span:.3g} m, more than 10 m: is q in mm?")


def _rodrigues(w: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of rotation vectors w (N, 3)."""
    angle = np.linalg.norm(w, axis=1)
    small = angle < 1e-12
    k = w / np.where(small, 1.0, angle)[:, None]
    K = np.zeros((len(w), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    K -= np.transpose(K, (0, 2, 1))
    s, c = np.sin(angle)[:, None, None], (1 - np.cos(angle))[:, None, None]
    return np.eye(3) + s * K + c * (K @ K)


def _small_log(M: np.ndarray) -> np.ndarray:
    """Rotation vectors (N, 3) of rotations M (N, 3, 3) well below half a turn (the fits' residuals)."""
    skew = np.stack([M[:, 2, 1] - M[:, 1, 2], M[:, 0, 2] - M[:, 2, 0], M[:, 1, 0] - M[:, 0, 1]], axis=1) / 2
    sin = np.linalg.norm(skew, axis=1)
    cos = (np.trace(M, axis1=1, axis2=2) - 1) / 2
    angle = np.arctan2(sin, cos)
    return skew * np.where(sin < 1e-12, 1.0, angle / np.where(sin < 1e-12, 1.0, sin))[:, None]


def _refine_revolute(dq, p, R, z0, c0, joint) -> JointAxis:
    """The maximum-likelihood axis: z, c and the home pose fitted to every sample at once."""
    basis = _perpendicular_basis(z0)
    c0 = c0 - (c0 @ z0) * z0            # the point nearest the origin: its position along the axis is free
    ref = int(np.argmin(np.abs(dq)))
    start = Rotation.from_rotvec(-dq[ref] * z0)
    p0 = c0 + start.apply(p[ref] - c0)
    R0 = None if R is None else start.as_matrix() @ R[ref]

    def unpack(x):
        z = z0 + x[:2] @ basis
        z /= np.linalg.norm(z)
        return z, c0 + x[2:4] @ basis, p0 + x[4:7], x[7:10]

    Rt = None if R is None else np.transpose(R, (0, 2, 1))

    def residual(x):
        z, c, home, w = unpack(x)
        turn = _rodrigues(np.outer(dq, z))
        res = [(turn @ (home - c) + c - p).ravel()]
        if R is not None:
            model = turn @ (_rodrigues(w[None])[0] @ R0)
            res.append(ORIENTATION_LENGTH * _small_log(Rt @ model).ravel())
        return np.concatenate(res)

    size = 10 if R is not None else 7
    fit = least_squares(lambda x: residual(np.r_[x, np.zeros(10 - size)]), np.zeros(size), x_scale=0.1,
                        xtol=1e-14, ftol=1e-14, gtol=1e-14)
    z, c, home, w = unpack(np.r_[fit.x, np.zeros(10 - size)])
    home_rotation = None if R is None else Rotation.from_rotvec(w).as_matrix() @ R0
    c = c + ((home - c) @ z) * z        # the foot of the TCP on the axis: where the fit pins the axis best
    radius = float(np.linalg.norm(home - c))
    position_error = fit.fun[:3 * len(p)].reshape(-1, 3)
    return JointAxis(REVOLUTE, z, c, home, home_rotation, radius,
                     float(np.sqrt(np.mean(np.sum(position_error ** 2, axis=1)))), _revolute_scale(dq, p, R, z, c))


def _revolute_scale(dq, p, R, z, c) -> float:
    """Measured turn per unit q, minus 1 (0 for a correct joint; 1 would be double the motion)."""
    if R is not None:
        ref = int(np.argmin(np.abs(dq)))
        turn = Rotation.from_matrix(R @ R[ref].T).as_rotvec() @ z
        step = dq - dq[ref]
    else:
        e = _perpendicular_basis(z)
        turn = np.unwrap(np.arctan2((p - c) @ e[1], (p - c) @ e[0]))
        turn, step = turn - turn.mean(), dq - dq.mean()
    return float(turn @ step / (step @ step) - 1.0)


def fit_prismatic_axis(dq: ArrayLike, positions: ArrayLike, rotations: ArrayLike | None = None,
                       joint: int = 0) -> JointAxis:
    """The axis of a prismatic joint moved alone by dq (N,) (m): p_i = p_home + z dq_i by least
    squares (the line fit's direction with the sign of the motion); the point is the TCP at home."""
    dq = np.asarray(dq, dtype=float)
    p = _points(positions, 2, joint)
    R = _rotations(rotations, len(p))
    if dq.shape != (len(p),):
        raise ValueError(f"dq: expected ({len(p)},), got {dq.shape}")
    _check_span(dq, joint, PRISMATIC)
    line = fit_line(p)
    A = np.column_stack([np.ones_like(dq), dq])
    (home, velocity), *_ = np.linalg.lstsq(A, p, rcond=None)
    if np.linalg.norm(velocity) < 0.1:      # the TCP moves as far as the joint: a tenth of it is not this joint
        raise IdentificationError(
            f"joint {joint + 1}: its moves trace no line: the TCP moved {_travel(p, int(np.argmin(np.abs(dq)))) * 1e3:.1f}"
            f" mm while the joint moved {np.ptp(dq) * 1e3:.3g} mm (TCP positions that do not change, or another "
            "joint's q in its column?)")
    z = line.direction * np.sign(line.direction @ velocity)
    home_rotation = None
    if R is not None:
        home_rotation = (Rotation.from_matrix(R).mean()).as_matrix()
    off = p - home - np.outer(dq, velocity)
    return JointAxis(PRISMATIC, z, home, home, home_rotation, float(np.ptp(dq)),
                     float(np.sqrt(np.mean(np.sum(off ** 2, axis=1)))), float(np.linalg.norm(velocity) - 1.0))


@dataclass(frozen=True)
class AxisMove:
    """One joint moved alone from the home pose: the recorded joint positions (N, n) and the TCP
    measured at each sample, positions (N, 3) and, if measured, rotations (N, 3, 3)."""
    joint: int
    q: np.ndarray
    position: np.ndarray
    rotation: np.ndarray | None = None


def fit_axes(moves: list[AxisMove], home: ArrayLike, joint_types: ArrayLike, min_radius: float = 0.005) -> list[JointAxis]:
    """Every joint's axis in the home pose, one move per joint (moves[k].joint == k)."""
    home = np.asarray(home, dtype=float)
    types = [int(t) for t in joint_types]
    if sorted(m.joint for m in moves) != list(range(len(types))):
        raise IdentificationError(f"expected one move per joint 1..{len(types)}, got moves of joints "
                                  f"{sorted(m.joint + 1 for m in moves)}")
    axes = []
    for move in sorted(moves, key=lambda m: m.joint):
        k = move.joint
        dq = np.asarray(move.q, float)[:, k] - home[k]
        if types[k] == PRISMATIC:
            axes.append(fit_prismatic_axis(dq, move.position, move.rotation, k))
        else:
            axes.append(fit_revolute_axis(dq, move.position, move.rotation, k, min_radius))
    return axes


def home_pose(axes: list[JointAxis]) -> np.ndarray:
    """The TCP's 4x4 pose at home: the mean of every fit's home pose (rotation: the base frame's
    orientation when no orientation was measured)."""
    T = np.eye(4)
    T[:3, 3] = np.mean([a.home_position for a in axes], axis=0)
    rotations = [a.home_rotation for a in axes if a.home_rotation is not None]
    if rotations:
        T[:3, :3] = Rotation.from_matrix(np.array(rotations)).mean().as_matrix()
    return T


# Axes closer to parallel than this (rad) are made parallel, and consecutive axes passing closer
# than MEET_TOL (m) are made to meet: a DH table of nearly parallel axes puts their common normal
# far away (d of metres that cancel), and a nearly intersecting pair gets a sub-millimetre a that
# is noise. 20 mrad and 5 mm are well above what 0.5 mm of TCP noise gives (a few mrad, under a
# millimetre) and below any designed offset of an industrial arm.
PARALLEL_TOL = 0.02
MEET_TOL = 0.005


def snap_axes(directions: ArrayLike, points: ArrayLike, parallel_tol: float = PARALLEL_TOL,
              meet_tol: float = MEET_TOL) -> tuple[np.ndarray, np.ndarray]:
    """The axis lines (directions (n, 3), points (n, 3)) with nearly parallel consecutive axes made
    parallel (each run of them takes their mean direction, turned about its own point) and nearly
    meeting consecutive axes made to meet (the later one shifted onto the earlier)."""
    z = np.array(directions, dtype=float)
    p = np.array(points, dtype=float)
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    n = len(z)
    k = 0
    while k < n:                      # runs of consecutive parallel axes
        end = k + 1
        while end < n and np.arccos(min(1.0, abs(float(z[end - 1] @ z[end])))) < parallel_tol:
            end += 1
        if end - k > 1:
            signs = np.sign(z[k:end] @ z[k])
            mean = (signs[:, None] * z[k:end]).sum(axis=0)
            mean /= np.linalg.norm(mean)
            z[k:end] = signs[:, None] * mean
        k = end
    for k in range(n - 1):            # consecutive axes that nearly meet
        cross = np.cross(z[k], z[k + 1])
        s = np.linalg.norm(cross)
        if s < 1e-12:
            continue
        gap = float((p[k + 1] - p[k]) @ cross) / s       # the length of their common normal, signed
        if abs(gap) < meet_tol:
            p[k + 1] -= gap * cross / s
    return z, p


def identify_chain(axes: list[JointAxis], home: ArrayLike, convention: int = STANDARD, base: ArrayLike | None = None,
                   parallel_tol: float = PARALLEL_TOL, meet_tol: float = MEET_TOL,
                   name: str = "identified") -> tuple[DhChain, np.ndarray]:
    """The DH chain (either convention) of the fitted axes and the pose of its base frame in the
    measurement's frame (dh_from_axes; base as there). The chain's q is the recorded q: the home
    pose's values go into the offsets (revolute) or d (prismatic). The TCP at home is the mean of
    the fits' (home_pose); without measured orientations the tool's orientation is the
    measurement frame's at home, and only the TCP's position is meaningful."""
    home = np.asarray(home, dtype=float)
    directions, points = snap_axes([a.direction for a in axes], [a.point for a in axes], parallel_tol, meet_tol)
    types = [a.joint_type for a in axes]
    chain, B = dh_from_axes(directions, points, types, home_pose(axes), convention, base, name)
    offset = [o - (h if t == REVOLUTE else 0.0) for o, h, t in zip(chain.offset, home, types)]
    d = [v - (h if t == PRISMATIC else 0.0) for v, h, t in zip(chain.d, home, types)]
    offset = [float(np.arctan2(np.sin(o), np.cos(o))) for o in offset]
    return DhChain(a=chain.a, alpha=chain.alpha, d=tuple(d), offset=tuple(offset), joint_type=chain.joint_type,
                   convention=chain.convention, tool=chain.tool, name=name), B
