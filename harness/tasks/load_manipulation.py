"""Load manipulation (the paper's section 4.1): the robot carries a payload from one pick position
to each place position. The task's force is the load's weight: constant in the base frame, straight
down, acting at the payload's centre of mass."""
from __future__ import annotations

import math
from collections.abc import Collection, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ..sim.programs import Program, stop_times
from ..sim.trajectory import point_to_point
from .base import Task

if TYPE_CHECKING:
    from ..model.robots import Robot


def load_manipulation(pick: ArrayLike, places: ArrayLike, step: float = 0.008, move_time: ArrayLike = 0.8,
                      dwell: ArrayLike = 0.16, home: ArrayLike | None = None, missing: Collection[int] = ()) -> Program:
    """Home -> (pick -> place_i) for every place -> home. The payload is attached from the end of
    the dwell at the pick to the end of the dwell at the place, except on the carries of `missing`
    (1-based: the gripper closed on nothing). move_time and dwell: one for all moves, or one per move
    (2 per place, plus the move home), so that timing can vary as in a cell."""
    pick = np.asarray(pick, float)
    places = np.atleast_2d(np.asarray(places, float))
    home = pick if home is None else np.asarray(home, float)
    waypoints = [home]
    for place in places:
        waypoints += [pick, place]
    waypoints.append(home)
    moves, dwells, _, leave = stop_times(move_time, dwell, len(waypoints) - 1)
    traj = point_to_point(waypoints, moves, step, dwell=dwells)
    attached = np.zeros(len(traj.t), bool)
    phases = []
    for i in range(len(places)):
        grip = leave[2 * i]                       # end of the dwell at the pick
        release = leave[2 * i + 1]                # end of the dwell at the place
        if i + 1 not in missing:
            attached |= (traj.t > grip) & (traj.t <= release)
        phases.append((float(grip), float(release), f"carry to place {i + 1}"))
    return Program(traj.t, traj.q, traj.qd, traj.qdd, {"payload.attached": attached}, phases)


def payload_point_in_dh(robot: Robot, com: ArrayLike) -> np.ndarray:
    """The payload's centre of mass (given in the robot's TCP frame) in the DH table's last frame:
    both frames are fixed to the last link (Robot.dh_alignment), so the offset is a constant."""
    _, flange = robot.dh_alignment()
    inverse = np.linalg.inv(flange)
    return inverse[:3, :3] @ np.asarray(com, float) + inverse[:3, 3]


class LoadManipulation(Task):
    """Pick and place of a payload: its weight is the task's force, in the base frame."""
    name = "load-manipulation"
    targets_key = "places"
    anomalies = ("missing-part", "wrong-payload")
    force = (0.0, 0.0, -1.0)
    force_frame = "base"
    part_stops = slice(0, None, 2)          # the stops at the pick (and home): a part may come late

    def program(self, pick: ArrayLike, targets: ArrayLike, step: float, move_time: ArrayLike, dwell: ArrayLike,
                settings: Any = None, factors: ArrayLike | None = None, missing: Collection[int] = ()) -> Program:
        """load_manipulation through the places (a load has no force to scale: factors are not used)."""
        return load_manipulation(pick, targets, step, move_time, dwell, missing=missing)

    def moves(self, cycles: int) -> int:
        """Home to the first pick, then pick -> place -> pick per place, and the move home."""
        return 2 * cycles + 1

    def default_force_mode(self, frame: str, force: Sequence[float]) -> str:
        """"payload" for the load's weight (base frame, along gravity: thresholds up to 6 times lower
        than with the fixed direction at the same false-alarm rate, docs/method.md), else "fixed"."""
        x, y, z = (float(v) for v in force)
        vertical = z < 0 and math.hypot(x, y) <= 1e-9 * abs(z)
        return "payload" if frame == "base" and vertical else "fixed"

    def tool_point(self, robot: Robot, payload_com: ArrayLike) -> tuple[float, ...]:
        """The payload's centre of mass, where the load's weight acts (the flange would give every
        lever the wrong arm)."""
        return tuple(payload_point_in_dh(robot, payload_com))


LOAD_MANIPULATION = LoadManipulation()
