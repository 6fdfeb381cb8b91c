"""Drilling: at each hole's pose the robot stands still while it drills. The task's force is the
feed force along the tool's z: constant while the drill cuts, ramped up when it touches and down
when it leaves."""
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

DRILL_RAMP = 0.05   # s for the feed force to build up when the drill touches, and to fall when it leaves


def drill_time_problem(seconds: float) -> str | None:
    """What is wrong with a drilling of this many seconds (None: nothing): it must outlast its two ramps."""
    if np.isfinite(seconds) and seconds > 2 * DRILL_RAMP:
        return None
    return f"{seconds:g} s: a drilling must outlast the feed force's two ramps ({2 * DRILL_RAMP:g} s)"


def drilling(pick: ArrayLike, poses: ArrayLike, feed: float, step: float = 0.008, move_time: ArrayLike = 0.8,
             dwell: ArrayLike = 0.2, drill_time: float = 0.5, factors: ArrayLike | None = None,
             missing: Collection[int] = ()) -> Program:
    """Home -> each hole's pose -> home; at each pose the robot stands still while it drills: a
    constant feed force along the tool z (on the robot, -z: the workpiece pushes back) for
    drill_time s, ramped up and down in DRILL_RAMP s, half the dwell after it arrives. move_time and
    dwell: one for all moves, or one per move (one per pose, plus the move home). factor > 1 is a
    blunt drill or harder material (more force); a missing workpiece (missing, 1-based) leaves no
    force."""
    poses = np.atleast_2d(np.asarray(poses, float))
    factors = np.ones(len(poses)) if factors is None else np.asarray(factors, float)
    if drill_time_problem(drill_time) is not None:
        raise ValueError(f"drilling: drill_time = {drill_time} s must be longer than two ramps ({2 * DRILL_RAMP} s)")
    waypoints = [np.asarray(pick, float), *poses, np.asarray(pick, float)]
    count = len(waypoints) - 1
    if np.ndim(move_time) == 0 and np.ndim(dwell) == 0:
        # even timing: each start as a product, as the benchmark's cycles have always had it (a
        # running sum differs in the last bit, which can move a phase's edge by a sample)
        hold = drill_time + dwell
        traj = point_to_point(waypoints, move_time, step, dwell=hold)
        starts = [(i + 1) * move_time + i * hold + dwell / 2 for i in range(len(poses))]
    else:
        dwells = np.broadcast_to(np.asarray(dwell, float), (count,))
        moves, holds, arrive, _ = stop_times(move_time, drill_time + dwells, count)
        traj = point_to_point(waypoints, moves, step, dwell=holds)
        starts = [float(arrive[i] + dwells[i] / 2) for i in range(len(poses))]
    force = np.zeros(len(traj.t))
    phases = []
    for i, start in enumerate(starts):
        inside = (traj.t > start) & (traj.t <= start + drill_time)
        if i + 1 not in missing:
            local = traj.t[inside] - start
            ramp = np.clip(np.minimum(local, drill_time - local) / DRILL_RAMP, 0.0, 1.0)
            force[inside] = feed * factors[i] * ramp
        phases.append((start, start + drill_time, f"drilling {i + 1}"))
    return Program(traj.t, traj.q, traj.qd, traj.qdd, {"force.tool.z": -force}, phases)


@dataclass(frozen=True)
class DrillingSettings:
    """A drilling's own [task] fields."""
    feed_force: float = 40.0            # N, the constant feed along the tool z
    drill_time: float = 0.5             # s of each drilling, ramps included


class Drilling(Task):
    """Holes drilled at poses the robot holds: a tool-frame feed force along z."""
    name = "drilling"
    targets_key = "poses"
    anomalies = ("missing-part", "misalignment")
    force = (0.0, 0.0, 1.0)
    force_frame = "tool"
    settings_type = DrillingSettings

    def read_settings(self, r: FieldReader, table: dict) -> DrillingSettings:
        """[task].feed_force (N) and drill_time (s, longer than the two ramps)."""
        default = DrillingSettings()
        feed = r.number(table, "task", "feed_force", default.feed_force, low=0.0, high=1e5)
        seconds = r.number(table, "task", "drill_time", default.drill_time, low=0.0, high=600.0)
        problem = drill_time_problem(seconds)
        if problem is not None:
            r.fail("task", "drill_time", problem)
        return DrillingSettings(feed, seconds)

    def program(self, pick: ArrayLike, targets: ArrayLike, step: float, move_time: ArrayLike, dwell: ArrayLike,
                settings: Any = None, factors: ArrayLike | None = None, missing: Collection[int] = ()) -> Program:
        """drilling at the poses, with the settings' feed force and drill time."""
        s = self.settings(settings)
        return drilling(pick, targets, s.feed_force, step, move_time, dwell, s.drill_time, factors, missing)

    def hold(self, settings: Any = None) -> float:
        """One drilling's time at each stop, besides the dwell."""
        return self.settings(settings).drill_time


DRILLING = Drilling()
