"""Anomalies injected into a co-simulated run: manipulators of the master (harness.sim.cosim) that
override the robot's inputs while an anomaly acts, as libcosim's scenario manager sets variables
from one time to another, and the start values an anomaly changes.

A collision pushes a link with a base-frame force (collision). The anomalies of a task's cycle (a
missing part, a misaligned insertion, a blunt drill) are in the task's program (harness.tasks).
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from numpy.typing import ArrayLike

from .cosim import Manipulator, Value


@dataclass(frozen=True)
class InputOverride:
    """A manipulator: robot inputs set to `during` at the steps whose program time t has
    start < t <= end, and to `outside` at every other step (an input `outside` does not name is
    left to the program there). label says what it is, for reports."""
    start: float
    end: float
    during: Mapping[str, Value]
    outside: Mapping[str, Value] = field(default_factory=dict)
    label: str = ""

    def robot_inputs(self, step: int, time: float) -> Mapping[str, Value]:
        """The overrides at a step of the program (time: its sample's time on the program's clock)."""
        return self.during if self.start < time <= self.end else self.outside


def collision(time: float, duration: float, force: ArrayLike, link: int,
              point: ArrayLike = (0.0, 0.0, 0.0)) -> InputOverride:
    """A collision from `time` for `duration` s: a base-frame force (N) on a link (1-based) at a
    point in its frame (m). The point is set at every step, the link and the force only while it acts."""
    at = {f"collision.point.{axis}": float(point[i]) for i, axis in enumerate("xyz")}
    during = {"collision.link": int(link), **{f"collision.force.{axis}": float(force[i]) for i, axis in enumerate("xyz")}, **at}
    outside = {"collision.link": 0, **{f"collision.force.{axis}": 0.0 for axis in "xyz"}, **at}
    return InputOverride(time, time + duration, during, outside, f"collision on link {link}")


@dataclass(frozen=True)
class OneAtATime:
    """A manipulator of overrides that act one after another on the same inputs (a cell's
    collisions): at each step the acting one's `during`, elsewhere the `outside` of the next one to
    act (after the last, the last's), so that one override's `outside` never undoes another's
    `during` as overrides applied in turn would."""
    overrides: tuple[InputOverride, ...]

    def __post_init__(self):
        ordered = tuple(sorted(self.overrides, key=lambda o: o.start))
        for a, b in zip(ordered, ordered[1:]):
            if b.start < a.end:
                raise ValueError(f"{b.label or 'an override'} from {b.start:g} s starts before "
                                 f"{a.label or 'the one before'} ends at {a.end:g} s: they act on the same inputs")
        object.__setattr__(self, "overrides", ordered)

    def robot_inputs(self, step: int, time: float) -> Mapping[str, Value]:
        """The acting override's inputs at a step, or the next one's resting values."""
        for override in self.overrides:
            if time <= override.end:
                return override.robot_inputs(step, time)
        return self.overrides[-1].robot_inputs(step, time) if self.overrides else {}


@dataclass(frozen=True)
class Anomalies:
    """What a run's anomalies do to the robot beyond its program: the start values they change (a
    wrong payload's mass) and the manipulators that override its inputs while they act."""
    parameters: dict = field(default_factory=dict)
    manipulators: tuple[Manipulator, ...] = ()
