"""Joint-space motion: point-to-point moves with smooth (quintic) profiles, sampled for the servo."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass
class Trajectory:
    """Joint positions, velocities and accelerations sampled at times t."""
    t: np.ndarray     # (N,) s, sample times (the end of each communication step)
    q: np.ndarray     # (N, n)
    qd: np.ndarray
    qdd: np.ndarray


def point_to_point(waypoints: ArrayLike, durations: ArrayLike, step: float, dwell: ArrayLike = 0.0) -> Trajectory:
    """Through joint waypoints (K, n), move k taking durations[k] s with a quintic profile (zero
    velocity and acceleration at both ends), resting dwell s (one for all, or one per move: dwell[k]
    after move k) at each waypoint, sampled every step.

    The samples are the ends of the communication steps, ``step * (1, 2, ..., N)`` with
    N = round(total / step). Where that rounds up, the samples past the last segment hold the last
    waypoint (at rest): every sample belongs to exactly one segment.
    """
    waypoints = np.atleast_2d(np.asarray(waypoints, dtype=float))
    durations = np.broadcast_to(np.asarray(durations, dtype=float), (len(waypoints) - 1,))
    if len(waypoints) < 2:
        raise ValueError("point_to_point needs at least two waypoints")
    if not np.all(np.isfinite(waypoints)):
        raise ValueError("waypoints must be finite")
    if not (np.all(np.isfinite(durations)) and np.all(durations > 0)):
        raise ValueError("durations must be finite and > 0")
    if not (np.isfinite(step) and step > 0):
        raise ValueError("step must be finite and > 0")
    dwells = np.broadcast_to(np.asarray(dwell, dtype=float), (len(waypoints) - 1,))
    if not (np.all(np.isfinite(dwells)) and np.all(dwells >= 0)):
        raise ValueError("dwell must be finite and >= 0")
    segments = []
    for k, T in enumerate(durations):
        segments.append((waypoints[k], waypoints[k + 1], float(T)))
        if dwells[k] > 0:
            segments.append((waypoints[k + 1], waypoints[k + 1], float(dwells[k])))
    starts = np.cumsum([0.0] + [T for _, _, T in segments[:-1]])
    total = starts[-1] + segments[-1][2]
    t = step * np.arange(1, max(1, int(round(total / step))) + 1)
    # Each sample belongs to the last segment that has started by then (within rounding), so a
    # sample on a boundary is the next segment's first: its position is that waypoint exactly.
    index = np.clip(np.searchsorted(starts - 1e-12, t, side="left") - 1, 0, len(segments) - 1)
    q, qd, qdd = (np.zeros((len(t), waypoints.shape[1])) for _ in range(3))
    for k, (a, b, T) in enumerate(segments):
        mask = index == k
        s = np.clip((t[mask] - starts[k]) / T, 0.0, 1.0)
        pos = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
        vel = (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / T
        acc = (60 * s - 180 * s ** 2 + 120 * s ** 3) / T ** 2
        q[mask] = a + np.outer(pos, b - a)
        qd[mask] = np.outer(vel, b - a)
        qdd[mask] = np.outer(acc, b - a)
    past = t > total + 1e-12
    q[past] = waypoints[-1]
    return Trajectory(t, q, qd, qdd)
