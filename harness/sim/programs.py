"""Robot programs: what the robot does sample by sample (Program) and the timing of a program's stops.
Each contact task builds its own programs (harness.tasks); an anomaly injected into a run is the
co-simulation master's manipulator (harness.sim.anomalies)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from ..fmi.variables import ROBOT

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
