"""What every contact task says about itself (Task), and the defaults most tasks share."""
from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

from numpy.typing import ArrayLike

from .._fields import FieldReader
from ..sim.programs import Program

if TYPE_CHECKING:
    from ..model.robots import Robot


@dataclass(frozen=True)
class NoSettings:
    """The settings of a task that has no [task] fields of its own."""


class Task:
    """A contact task: its program, its anomalies, how the detector sees its force by default and
    the [task] fields of its own. One subclass per task, with one instance in the registry
    (harness.tasks.tasks()).

    Its program has one phase per cycle (a carry, an insertion, a drilling), in cycle order and
    before any other (Program.phases[k - 1] is cycle k's): the anomalies of a cycle act there."""
    name: str = ""                          # [task].kind
    targets_key: str = "poses"              # the [task] key of its targets (with "_tcp": as TCP poses)
    # what can be injected into its program besides a collision (in the benchmark's order of runs)
    anomalies: tuple[str, ...] = ()
    force: tuple[float, float, float] = (0.0, 0.0, 1.0)    # default [detector].force: the force on the robot
    force_frame: str = "tool"               # default [detector].force_frame: "base" or "tool"
    settings_type: type = NoSettings        # a frozen dataclass of its own [task] fields, with their defaults
    # which of its stops (every move ends in one) wait for a part: [calibrate].pause lengthens them
    part_stops: slice | None = None

    @property
    def fields(self) -> tuple[str, ...]:
        """Its own [task] fields (besides those every task has): the fields of settings_type."""
        return tuple(f.name for f in fields(self.settings_type))

    def settings(self, value: Any = None) -> Any:
        """value, or its default settings for None; ValueError for another task's settings."""
        if value is None:
            return self.settings_type()
        if not isinstance(value, self.settings_type):
            raise ValueError(f"{type(value).__name__} are not the settings of a {self.name} task "
                             f"({self.settings_type.__name__})")
        return value

    def settings_from(self, values: Mapping[str, Any]) -> Any:
        """Its settings from a mapping holding (at least) every one of its fields, e.g. a benchmark
        spec's [cycle]."""
        return self.settings_type(**{name: values[name] for name in self.fields})

    def read_settings(self, r: FieldReader, table: dict) -> Any:
        """Its own fields of a scenario file's [task] table, checked (r.fail names the file, line and field)."""
        return self.settings_type()

    def program(self, pick: ArrayLike, targets: ArrayLike, step: float, move_time: ArrayLike, dwell: ArrayLike,
                settings: Any = None, factors: ArrayLike | None = None, missing: Collection[int] = ()) -> Program:
        """The task's program from pick through its targets and back, sampled every step: move_time
        and dwell one for every move or one per move (moves() of them); factors scale the force of
        each cycle (a misaligned insertion, a blunt drill), missing (1-based cycles) have no part."""
        raise NotImplementedError

    def moves(self, cycles: int) -> int:
        """How many point-to-point moves its program makes for `cycles` targets."""
        return cycles + 1

    def hold(self, settings: Any = None) -> float:
        """s the robot stays at each stop besides the dwell (doing the task there)."""
        return 0.0

    def duration(self, cycles: int, move_time: float, dwell: float, settings: Any = None) -> float:
        """How long its program lasts, s, with even timing (its last sample is within a step of
        it): every move followed by its stop."""
        return self.moves(cycles) * (move_time + self.hold(settings) + dwell)

    def default_force_mode(self, frame: str, force: Sequence[float]) -> str:
        """[detector].force_mode where a file gives none, for its force_frame and force: "fixed",
        the paper's levers for a force of fixed direction."""
        return "fixed"

    def tool_point(self, robot: Robot, payload_com: ArrayLike) -> tuple[float, ...] | None:
        """The detector's tool point in the last DH frame where [detector].tool gives none; None:
        the robot's TCP (the DH table's tool)."""
        return None

    def __repr__(self) -> str:
        return f"<task {self.name}>"
