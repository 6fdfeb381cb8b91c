"""The robot of a cell file: the ``[robot]`` table, in one of three forms, or ``[cell].robot``.

- ``[robot] name = "ur10e"``: a built-in robot (harness.model.robots.robot_names()).
- ``[robot] urdf = "arm.urdf"`` (relative to the cell file), ``tcp_frame = "tool0"`` (default: the
  URDF's last frame), ``convention = "standard" | "modified"`` (of the DH table derived from the
  URDF's joint axes; default standard).
- ``[robot] dh = { convention = "standard", a = [...], alpha = [...], d = [...], offset = [...],
  joint_types = ["revolute", ...], tool = [x, y, z, roll, pitch, yaw] }`` (an inline table is one
  line in TOML; a ``[robot.dh]`` table of its own takes the same fields over several lines): an
  explicit DH table (m, rad; ``offset``, ``joint_types``, ``tool`` and ``name`` optional), with
  optional ``masses`` (kg per link) and ``limits`` (``[[lower, upper], ...]``, rad or m) in [robot].
  The robot model is built from the table, each link a rod between its joint axes: its masses are
  estimates unless ``masses`` gives them, its inertias are estimates in any case.

``[cell] robot = "name"`` or ``"path.urdf"`` is the short form of the first two (a relative URDF path
taken from the cell file's folder where the file is there, else from the working folder, as before).
``scenario_robot(scenario)`` gives the Robot a scenario describes, whichever form it used.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

import numpy as np

from ..model.dh import MODIFIED, PRISMATIC, REVOLUTE, STANDARD, DhChain
from ..model.robots import MAX_JOINTS, Robot, _default_drive, load_robot, load_urdf, model_from_dh, robot_names
from .scenario import ScenarioError, _line_of, _Reader

if TYPE_CHECKING:
    from .scenario import Scenario

CONVENTIONS = {"standard": STANDARD, "modified": MODIFIED}
JOINT_TYPES = {"revolute": REVOLUTE, "prismatic": PRISMATIC}
DEFAULT_MASS = 1.5              # kg per link, an estimate where the file gives no masses
DEFAULT_LIMITS = {REVOLUTE: (-np.pi, np.pi), PRISMATIC: (-1.0, 1.0)}
DH_RATED_TORQUE = 25.0          # N m, the drive-train estimate of load_urdf for a joint without an effort limit


@dataclass(frozen=True)
class RobotSpec:
    """What a cell file says about its robot: a built-in name, a URDF (absolute path, TCP frame, DH
    convention), or a DH table with optional link masses and joint limits."""
    name: str | None = None
    urdf: str | None = None
    tcp_frame: str | None = None
    convention: int = STANDARD
    dh: DhChain | None = None
    masses: tuple | None = None
    limits: tuple | None = None      # ((lower, upper), ...) per joint
    # the detector's DH table where it was identified on the arm (kamdtw commission --identify), and
    # its base frame's pose (4x4) in the arm's base frame; the arm's own model stays as it is
    identified_dh: DhChain | None = None
    identified_base: tuple | None = None

    def label(self) -> str:
        """A short name of the robot, for Scenario.robot and the files written."""
        if self.name:
            return self.name
        if self.urdf:
            return self.urdf
        return self.dh.name if self.dh is not None else "arm"


def robot_from_spec(spec: RobotSpec) -> Robot:
    """The Robot a RobotSpec describes (with its identified DH table, where it has one)."""
    robot = _described_robot(spec)
    if spec.identified_dh is None:
        return robot
    from dataclasses import replace
    return replace(robot, dh=spec.identified_dh, dh_base=np.array(spec.identified_base, float).reshape(4, 4),
                   source=f"{robot.source}; DH table identified on the arm")


def _described_robot(spec: RobotSpec) -> Robot:
    if spec.name:
        return load_robot(spec.name)
    if spec.urdf:
        return load_urdf(spec.urdf, spec.tcp_frame, dh_convention=spec.convention)
    chain = spec.dh
    if chain is None:
        raise ValueError("a robot spec names a built-in robot, a URDF or a DH table; this one none")
    n = chain.n_joints
    masses = spec.masses or (DEFAULT_MASS,) * n
    limits = np.array(spec.limits if spec.limits else [DEFAULT_LIMITS[t] for t in chain.joint_type], float)
    model, tcp = model_from_dh(chain, masses)
    estimates = "link inertias, drive train" + ("" if spec.masses else ", link masses") + \
        ("" if spec.limits else ", joint limits")
    return Robot(name=chain.name, model=model, tcp_frame=tcp, drive=_default_drive(n, np.full(n, DH_RATED_TORQUE)),
                 lower=limits[:, 0].copy(), upper=limits[:, 1].copy(), dh=chain, source="DH table of the cell file",
                 estimates=estimates, dh_base=np.eye(4))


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
    forms = [key for key in ("name", "urdf", "dh") if key in table]
    if len(forms) != 1:
        r.fail("robot", forms[1] if len(forms) > 1 else "name",
               "give exactly one of name (a built-in robot), urdf (a URDF file) or dh (a DH table)")
    form = forms[0]
    allowed = {"name": {"name"}, "urdf": {"urdf", "tcp_frame", "convention"}, "dh": {"dh", "masses", "limits"}}[form]
    r.unknown(table, "robot", allowed)
    if form == "name":
        name = table["name"]
        if not isinstance(name, str) or name.lower() not in robot_names():
            r.fail("robot", "name", f"{name!r} is not a built-in robot ({', '.join(robot_names())})")
        spec = RobotSpec(name=name.lower())
    elif form == "urdf":
        spec = _urdf_spec(r, table, path)
    else:
        spec = _dh_spec(r, table)
    field = "tcp_frame" if spec.tcp_frame is not None else form
    return spec, _load(r, spec, "robot", field)


def _load(r: _Reader, spec: RobotSpec, section: str, field: str) -> Robot:
    """robot_from_spec, a failure (a malformed URDF, an unknown TCP frame) an error of the field."""
    try:
        return robot_from_spec(spec)
    except Exception as exc:    # pinocchio's URDF parser raises plain RuntimeErrors
        named = spec.urdf is not None and f"'{spec.urdf}'" in str(exc)     # our own refusals name the file
        r.fail(section, field, str(exc) if named else f"{spec.label()!r} cannot be loaded: {exc}")


def _urdf_spec(r: _Reader, table: dict, path: str) -> RobotSpec:
    urdf = table["urdf"]
    if not isinstance(urdf, str) or not urdf:
        r.fail("robot", "urdf", f"must be the path of a URDF file, got {urdf!r}")
    file = Path(urdf) if Path(urdf).is_absolute() else Path(path).resolve().parent / urdf
    if not file.is_file():
        r.fail("robot", "urdf", f"'{file}' does not exist")
    tcp = table.get("tcp_frame")
    if tcp is not None and (not isinstance(tcp, str) or not tcp):
        r.fail("robot", "tcp_frame", f"must be the name of a frame of the URDF, got {tcp!r}")
    convention = CONVENTIONS[r.choice(table, "robot", "convention", tuple(CONVENTIONS), "standard")]
    return RobotSpec(urdf=str(file), tcp_frame=tcp, convention=convention)


class _DhReader(_Reader):
    """The scenario reader's checks for the fields of the DH table: a [robot.dh] table of its own, or
    the inline table [robot].dh = { ... } (one line, as TOML has it): an error names the field's line."""

    def fail(self, section: str | None, key: str, message: str, occurrence: int = 0) -> NoReturn:
        """Raise ScenarioError naming the file, the field's line and the field."""
        if re.search(r"^\s*\[\s*robot\.dh\s*\]", self.text, re.M):
            raise ScenarioError(f"{self.path} line {_line_of(self.text, key, 'robot.dh')}: [robot.dh].{key}: {message}")
        raise ScenarioError(f"{self.path} line {_line_of(self.text, 'dh', 'robot')}: [robot].dh.{key}: {message}")


def _dh_spec(r: _Reader, table: dict) -> RobotSpec:
    dh = table["dh"]
    if not isinstance(dh, dict):
        r.fail("robot", "dh", "must be an inline table: dh = { a = [...], alpha = [...], d = [...], ... }")
    outer, r, where = r, _DhReader(r.text, r.path), "robot.dh"
    r.unknown(dh, where, {"convention", "a", "alpha", "d", "offset", "joint_types", "tool", "name"})
    a = dh.get("a")
    if not isinstance(a, list) or not a:
        r.fail(where, "a", f"is required: the link lengths, one per joint (1 to {MAX_JOINTS}), got {a!r}")
    if len(a) > MAX_JOINTS:
        r.fail(where, "a", f"{len(a)} link lengths: the FMUs take arms of 1..{MAX_JOINTS} joints, one length per joint")
    n = len(a)
    rows = {key: r.vector(dh, where, key, n) for key in ("a", "alpha", "d")}
    offset = r.vector(dh, where, "offset", n, (0.0,) * n)
    types = dh.get("joint_types", ["revolute"] * n)
    if not isinstance(types, list) or len(types) != n or any(t not in JOINT_TYPES for t in types):
        r.fail(where, "joint_types", f"must be a list of {n} of \"revolute\" or \"prismatic\", got {types!r}")
    tool = r.vector(dh, where, "tool", 6, (0.0,) * 6)
    convention = CONVENTIONS[r.choice(dh, where, "convention", tuple(CONVENTIONS), "standard")]
    name = dh.get("name", "dh-arm")
    if not isinstance(name, str):
        r.fail(where, "name", f"must be a string, got {name!r}")
    chain = DhChain(a=rows["a"], alpha=rows["alpha"], d=rows["d"], offset=offset,
                    joint_type=tuple(JOINT_TYPES[t] for t in types), convention=convention, tool=tool, name=name)
    r, masses = outer, None
    if "masses" in table:
        masses = r.vector(table, "robot", "masses", n)
        if min(masses) <= 0 or max(masses) > 1000:
            r.fail("robot", "masses", f"{list(masses)}: each link's mass must be in (0, 1000] kg")
    limits = None
    if "limits" in table:
        value = table["limits"]
        if not isinstance(value, list) or len(value) != n or not all(
                isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                            and np.isfinite(x) for x in v) for v in value):
            r.fail("robot", "limits", f"must be {n} pairs [lower, upper] (rad, or m for a prismatic joint), got {value!r}")
        bad = [k + 1 for k, (lo, hi) in enumerate(value) if not lo < hi]
        if bad:
            r.fail("robot", "limits", f"joint {bad[0]}: the lower limit must be below the upper one")
        limits = tuple((float(lo), float(hi)) for lo, hi in value)
    return RobotSpec(dh=chain, masses=masses, limits=limits)
