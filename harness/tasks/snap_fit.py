"""Snap-fit assembly (the paper's section 4.2): at each pose the robot stands still while it pushes a
part in. The task's force acts along the tool's z: a ramp while the part is pushed in, a drop when
it snaps, a spike when it bottoms out."""
from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._fields import FieldReader
from ..sim.programs import Program, stop_times
from ..sim.trajectory import point_to_point
from .base import Task

SNAP_TIME = 0.7     # s of one insertion: ramp, snap, settle, bottoming spike, release


def snap_profile(t: ArrayLike, peak: float, factor: float = 1.0) -> np.ndarray:
    """Insertion force over t in [0, SNAP_TIME): a ramp to the peak while the part is pushed in, a
    drop when it snaps, a bottoming spike, then release. factor > 1 is a misaligned insertion: more
    force, and the snap comes later."""
    ramp = 0.35 * max(factor, 1.0) ** 0.5
    ramp = min(ramp, 0.5)
    f = np.zeros_like(t)
    f = np.where(t < ramp, peak * factor * t / ramp, f)
    f = np.where((t >= ramp) & (t < ramp + 0.02), peak * factor * (1 - 0.8 * (t - ramp) / 0.02), f)
    f = np.where((t >= ramp + 0.02) & (t < ramp + 0.12), 0.2 * peak * factor, f)
    f = np.where((t >= ramp + 0.12) & (t < ramp + 0.16), 1.5 * peak * factor, f)
    return f


def snap_fit(pick: ArrayLike, poses: ArrayLike, peak: float, step: float = 0.008, move_time: ArrayLike = 0.8,
             dwell: ArrayLike = 0.3, factors: ArrayLike | None = None, missing: Collection[int] = ()) -> Program:
    """Home -> each insertion pose -> home; at each pose the robot stands still while it inserts a
    part: a tool-frame force (along -z on the robot) of the snap profile. move_time and dwell: one
    for all moves, or one per move (one per pose, plus the move home)."""
    poses = np.atleast_2d(np.asarray(poses, float))
    factors = np.ones(len(poses)) if factors is None else np.asarray(factors, float)
    waypoints = [np.asarray(pick, float), *poses, np.asarray(pick, float)]
    dwells = np.broadcast_to(np.asarray(dwell, float), (len(waypoints) - 1,))
    moves, holds, arrive, _ = stop_times(move_time, SNAP_TIME + dwells, len(waypoints) - 1)
    traj = point_to_point(waypoints, moves, step, dwell=holds)
    force = np.zeros(len(traj.t))
    phases = []
    for i in range(len(poses)):
        start = float(arrive[i] + dwells[i] / 2)
        inside = (traj.t > start) & (traj.t <= start + SNAP_TIME)
        if i + 1 not in missing:
            force[inside] = snap_profile(traj.t[inside] - start, peak, float(factors[i]))
        phases.append((start, start + SNAP_TIME, f"insertion {i + 1}"))
    return Program(traj.t, traj.q, traj.qd, traj.qdd, {"force.tool.z": -force}, phases)


@dataclass(frozen=True)
class SnapFitSettings:
    """A snap-fit's own [task] fields."""
    insertion_force: float = 30.0       # N, the peak of the ramp before the snap


class SnapFit(Task):
    """Insertions at poses the robot holds: a tool-frame force along z."""
    name = "snap-fit"
    targets_key = "poses"
    anomalies = ("missing-part", "misalignment")
    force = (0.0, 0.0, 1.0)
    force_frame = "tool"
    settings_type = SnapFitSettings

    def read_settings(self, r: FieldReader, table: dict) -> SnapFitSettings:
        """[task].insertion_force (N)."""
        default = SnapFitSettings()
        return SnapFitSettings(r.number(table, "task", "insertion_force", default.insertion_force, low=0.0, high=1e5))

    def program(self, pick: ArrayLike, targets: ArrayLike, step: float, move_time: ArrayLike, dwell: ArrayLike,
                settings: Any = None, factors: ArrayLike | None = None, missing: Collection[int] = ()) -> Program:
        """snap_fit at the poses, its peak the settings' insertion_force."""
        return snap_fit(pick, targets, self.settings(settings).insertion_force, step, move_time, dwell, factors, missing)

    def hold(self, settings: Any = None) -> float:
        """One insertion's time at each stop (SNAP_TIME), besides the dwell."""
        return SNAP_TIME


SNAP_FIT = SnapFit()
