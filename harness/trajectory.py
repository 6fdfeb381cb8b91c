"""Joint-space motion: point-to-point moves with smooth (quintic) profiles, sampled for the servo."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Trajectory:
    t: np.ndarray     # (N,) s, sample times (the end of each communication step)
    q: np.ndarray     # (N, n)
    qd: np.ndarray
    qdd: np.ndarray


def point_to_point(waypoints, durations, step: float, dwell: float = 0.0) -> Trajectory:
    """Through joint waypoints (K, n), move k taking durations[k] s with a quintic profile (zero
    velocity and acceleration at both ends), resting dwell s at each waypoint, sampled every step."""
    waypoints = np.atleast_2d(np.asarray(waypoints, dtype=float))
    durations = np.broadcast_to(np.asarray(durations, dtype=float), (len(waypoints) - 1,))
    if np.any(durations <= 0):
        raise ValueError("durations must be > 0")
    segments = []
    for k, T in enumerate(durations):
        segments.append((waypoints[k], waypoints[k + 1], T))
        if dwell > 0:
            segments.append((waypoints[k + 1], waypoints[k + 1], dwell))
    total = sum(T for _, _, T in segments)
    t = step * np.arange(1, int(round(total / step)) + 1)
    q, qd, qdd = (np.empty((len(t), waypoints.shape[1])) for _ in range(3))
    start = 0.0
    for a, b, T in segments:
        mask = (t > start - 1e-12) & (t <= start + T + 1e-12)
        s = np.clip((t[mask] - start) / T, 0.0, 1.0)
        pos = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
        vel = (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / T
        acc = (60 * s - 180 * s ** 2 + 120 * s ** 3) / T ** 2
        q[mask] = a + np.outer(pos, b - a)
        qd[mask] = np.outer(vel, b - a)
        qdd[mask] = np.outer(acc, b - a)
        start += T
    return Trajectory(t, q, qd, qdd)
