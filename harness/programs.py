"""Robot programs of the built-in cells (after the paper's section 4): joint-space pick-and-place
with a payload, and anomalies to inject into a program."""
from __future__ import annotations

import numpy as np

from .cosim import Program
from .trajectory import point_to_point


def load_manipulation(pick, places, step: float = 0.008, move_time: float = 0.8, dwell: float = 0.16,
                      home=None) -> Program:
    """Home -> (pick -> place_i) for every place -> home. The payload is attached from the end of
    the dwell at the pick to the end of the dwell at the place."""
    pick = np.asarray(pick, float)
    places = np.atleast_2d(np.asarray(places, float))
    home = pick if home is None else np.asarray(home, float)
    waypoints = [home]
    for place in places:
        waypoints += [pick, place]
    waypoints.append(home)
    traj = point_to_point(waypoints, move_time, step, dwell=dwell)
    attached = np.zeros(len(traj.t), bool)
    phases = []
    segment = move_time + dwell
    for i in range(len(places)):
        grip = (1 + 2 * i) * segment              # end of the dwell at the pick
        release = grip + segment                  # end of the dwell at the place
        attached |= (traj.t > grip) & (traj.t <= release)
        phases.append((grip, release, f"carry to place {i + 1}"))
    return Program(traj.t, traj.q, traj.qd, traj.qdd, {"payload.attached": attached}, phases)


def with_collision(program: Program, time: float, duration: float, force, link: int, point=(0.0, 0.0, 0.0)) -> Program:
    """The program with a collision: a base-frame force on a link (at a point in its frame)."""
    hit = (program.t > time) & (program.t <= time + duration)
    events = dict(program.events)
    events["collision.link"] = np.where(hit, int(link), 0)
    for i, axis in enumerate("xyz"):
        events[f"collision.force.{axis}"] = np.where(hit, float(force[i]), 0.0)
        events[f"collision.point.{axis}"] = np.full(len(program.t), float(point[i]))
    return Program(program.t, program.q, program.qd, program.qdd, events,
                   program.phases + [(time, time + duration, f"collision on link {link}")])
