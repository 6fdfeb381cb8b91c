"""The robot of a cell: ``scenario_robot(scenario)`` gives the Robot a scenario describes, whichever
form its file used: a ``[robot]`` table (a built-in name, a URDF or a DH table: the format
harness.model.robot_table reads, as the built-in robots and ``kamdtw identify-dh`` write it), or
``[cell].robot``. The file's robot is read with the rest of it (harness.commission.cell.scenario,
parse_robot).
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from ...model.robot_table import RobotSpec
from ...model.robots import Robot, load_robot, robot_from_spec

if TYPE_CHECKING:
    from .scenario import Scenario

__all__ = ["RobotSpec", "robot_from_spec", "scenario_robot"]


def scenario_robot(scenario: Scenario) -> Robot:
    """The robot of a scenario: the one its file described ([robot] or [cell].robot), or, for a
    scenario made in code or whose robot was replaced (dataclasses.replace(s, robot="ur5")), the
    built-in robot or URDF that Scenario.robot names."""
    spec = getattr(scenario, "robot_spec", None)
    if spec is not None and spec.label() == scenario.robot:
        return robot_from_spec(spec)
    return load_robot(scenario.robot)

