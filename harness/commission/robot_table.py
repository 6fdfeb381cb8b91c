"""The robot of a cell file: its ``[robot]`` table (a built-in name, a URDF or a DH table: the
format harness.model.robot_table reads, as the built-in robots and ``kamdtw identify-dh`` write it),
or ``[cell].robot``.

``[cell] robot = "name"`` or ``"path.urdf"`` is the short form of the first two (a relative URDF path
taken from the cell file's folder where the file is there, else from the working folder, as before).
``scenario_robot(scenario)`` gives the Robot a scenario describes, whichever form it used.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from ..model.robot_table import RobotSpec, read_robot_table, robot_names
from ..model.robots import Robot, load_robot, robot_from_spec
from .scenario import _Reader

if TYPE_CHECKING:
    from .scenario import Scenario

__all__ = ["RobotSpec", "parse_robot", "robot_from_spec", "scenario_robot"]


def scenario_robot(scenario: Scenario) -> Robot:
    """The robot of a scenario: the one its file described ([robot] or [cell].robot), or, for a
    scenario made in code or whose robot was replaced (dataclasses.replace(s, robot="ur5")), the
    built-in robot or URDF that Scenario.robot names."""
    spec = getattr(scenario, "robot_spec", None)
    if spec is not None and spec.label() == scenario.robot:
        return robot_from_spec(spec)
    return load_robot(scenario.robot)


def parse_robot(r: _Reader, data: dict, path: str, default: str = "vp6242") -> tuple[RobotSpec, Robot]:
    """The robot of a parsed cell file (data): its [robot] table, or [cell].robot (default if
    neither), checked field by field, and the Robot it describes; r.fail names the file, line and
    field of what is wrong. A [robot].urdf is found relative to the cell file (path)."""
    cell = data.get("cell", {})
    if "robot" not in data:
        robot = cell.get("robot", default)
        if not isinstance(robot, str) or (robot not in robot_names() and not robot.endswith(".urdf")):
            r.fail("cell", "robot", f"{robot!r} is neither a built-in robot ({', '.join(robot_names())}) "
                   "nor a .urdf path")
        if robot in robot_names():
            spec = RobotSpec(name=robot)
        else:   # a URDF beside the cell file, or else where the path leads from the working folder
            beside = Path(path).resolve().parent / robot
            spec = RobotSpec(urdf=str(beside) if not Path(robot).is_absolute() and beside.is_file() else robot)
        return spec, _load(r, spec, "cell", "robot")
    table = data["robot"]
    if not isinstance(table, dict):
        r.fail(None, "robot", "must be a table ([robot])")
    if "robot" in cell:
        r.fail("cell", "robot", "the file has a [robot] table too: give the robot in one place")
    spec = read_robot_table(r, table, path)
    field = "tcp_frame" if spec.tcp_frame is not None else spec.form
    return spec, _load(r, spec, "robot", field)


def _load(r: _Reader, spec: RobotSpec, section: str, field: str) -> Robot:
    """robot_from_spec, a failure (a malformed URDF, an unknown TCP frame) an error of the field."""
    try:
        return robot_from_spec(spec)
    except Exception as exc:    # pinocchio's URDF parser raises plain RuntimeErrors
        named = spec.urdf is not None and f"'{spec.urdf}'" in str(exc)     # our own refusals name the file
        r.fail(section, field, str(exc) if named else f"{spec.label()!r} cannot be loaded: {exc}")
