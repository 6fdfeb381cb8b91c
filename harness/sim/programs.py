"""Robot programs of the built-in cells (after the paper's section 4): joint-space pick-and-place
with a payload, snap-fit insertions, drilling. The anomalies injected into a run are the master's
manipulators (harness.sim.anomalies)."""
from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from ..fmi.variables import ROBOT
from .trajectory import point_to_point

ROBOT_EVENTS = ROBOT.input     # what a program may drive besides the joint references


@dataclass
class Program:
    """What the robot does, sample by sample: joint references and event signals (robot inputs)."""
    t: np.ndarray                        # (N,) s, end of each communication step
    q: np.ndarray                        # (N, n) references
    qd: np.ndarray
    qdd: np.ndarray
    events: dict = field(default_factory=dict)   # robot input name -> (N,) array
    phases: list = field(default_factory=list)   # (start s, end s, label) for reports

    def __post_init__(self):
        for name, values in self.events.items():
            if name not in ROBOT_EVENTS:
                raise ValueError(f"Program.events: {name!r} is not a RobotDynamics input ({', '.join(ROBOT_EVENTS)})")
            if len(values) != len(self.t):
                raise ValueError(f"Program.events[{name!r}]: {len(values)} samples, the program has {len(self.t)}")


def stop_times(move_time: ArrayLike, dwell: ArrayLike, moves: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-move durations and dwells (scalars broadcast), and when each stop's dwell ends: move k
    arrives at its waypoint at arrive[k] and leaves it at leave[k]."""
    moves_t = np.broadcast_to(np.asarray(move_time, float), (moves,)).copy()
    dwells = np.broadcast_to(np.asarray(dwell, float), (moves,)).copy()
    leave = np.cumsum(moves_t + dwells)
    return moves_t, dwells, leave - dwells, leave


def load_manipulation(pick: ArrayLike, places: ArrayLike, step: float = 0.008, move_time: ArrayLike = 0.8,
                      dwell: ArrayLike = 0.16, home: ArrayLike | None = None) -> Program:
    """Home -> (pick -> place_i) for every place -> home. The payload is attached from the end of
    the dwell at the pick to the end of the dwell at the place. move_time and dwell: one for all
    moves, or one per move (2 per place, plus the move home), so that timing can vary as in a cell."""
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
        attached |= (traj.t > grip) & (traj.t <= release)
        phases.append((float(grip), float(release), f"carry to place {i + 1}"))
    return Program(traj.t, traj.q, traj.qd, traj.qdd, {"payload.attached": attached}, phases)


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
            force[inside] = snap_profile(traj.t[inside] - start, peak, factors[i])
        phases.append((start, start + SNAP_TIME, f"insertion {i + 1}"))
    return Program(traj.t, traj.q, traj.qd, traj.qdd, {"force.tool.z": -force}, phases)


DRILL_RAMP = 0.05   # s for the feed force to build up when the drill touches, and to fall when it leaves


def drilling(pick: ArrayLike, poses: ArrayLike, feed: float, step: float = 0.008, move_time: ArrayLike = 0.8,
             dwell: ArrayLike = 0.2, drill_time: float = 0.5, factors: ArrayLike | None = None,
             missing: Collection[int] = ()) -> Program:
    """Home -> each hole's pose -> home; at each pose the robot stands still while it drills: a
    constant feed force along the tool z (on the robot, -z: the workpiece pushes back) for
    drill_time s, ramped up and down in DRILL_RAMP s. factor > 1 is a blunt drill or harder material
    (more force); a missing workpiece (missing, 1-based) leaves no force."""
    poses = np.atleast_2d(np.asarray(poses, float))
    factors = np.ones(len(poses)) if factors is None else np.asarray(factors, float)
    if not (np.isfinite(drill_time) and drill_time > 2 * DRILL_RAMP):
        raise ValueError(f"drilling: drill_time = {drill_time} s must be longer than two ramps ({2 * DRILL_RAMP} s)")
    waypoints = [np.asarray(pick, float), *poses, np.asarray(pick, float)]
    hold = drill_time + dwell
    traj = point_to_point(waypoints, move_time, step, dwell=hold)
    force = np.zeros(len(traj.t))
    phases = []
    for i in range(len(poses)):
        start = (i + 1) * move_time + i * hold + dwell / 2
        inside = (traj.t > start) & (traj.t <= start + drill_time)
        if i + 1 not in missing:
            local = traj.t[inside] - start
            ramp = np.clip(np.minimum(local, drill_time - local) / DRILL_RAMP, 0.0, 1.0)
            force[inside] = feed * factors[i] * ramp
        phases.append((start, start + drill_time, f"drilling {i + 1}"))
    return Program(traj.t, traj.q, traj.qd, traj.qdd, {"force.tool.z": -force}, phases)
