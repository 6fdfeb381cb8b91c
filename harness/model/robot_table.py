"""The ``[robot]`` table: an arm as a cell file, ``kamdtw identify-dh`` and the built-in robots
describe it, read and checked field by field (errors name the file, the line and the field).
``harness.model.robots.robot_from_spec`` builds the Robot a table describes. It has one of three forms:

- ``name = "ur10e"``: a built-in robot (robot_names()).
- ``urdf = "arm.urdf"`` (relative to the file; ``"package://example-robot-data/robots/..."``: a
  file of the installed example-robot-data distribution, as the URDFs' own mesh paths name them),
  ``tcp_frame = "tool0"`` (default: the URDF's last frame), and either ``convention = "standard" |
  "modified"`` (of the DH table derived from the URDF's joint axes; default standard) or ``dh`` (the
  maker's published DH table of the arm, in the fields of the third form, for the detector; the
  model stays the URDF's, the table's base frame is fitted to it).
- ``dh = { convention = "standard", a = [...], alpha = [...], d = [...], offset = [...],
  joint_types = ["revolute", ...], tool = [x, y, z, roll, pitch, yaw] }`` (an inline table is one
  line in TOML; a ``[robot.dh]`` table of its own takes the same fields over several lines): an
  explicit DH table (m, rad; ``offset``, ``joint_types``, ``tool`` and ``name`` optional). The robot
  model is built from the table, each link a rod between its joint axes; beside ``dh``, [robot]
  takes the arm's figures where they are known: ``masses`` (kg per link), ``coms`` (each link's
  centre of mass, m, in DH frame k, as makers publish them; default: halfway along its rod),
  ``link_radius`` (m, of the rods the inertias are estimated from; default 0.04), ``limits``
  (``[[lower, upper], ...]``, rad or m), ``rated_torques`` (N m per joint, of the drive-train
  estimate) and ``estimates`` (which of the figures are estimates, in words; default: those the
  table leaves out).

The built-in robots are tables of this format, one file each in robot_tables/ beside this module
(``vp6242.toml``, ...): robot_names() lists them, builtin_spec(name) reads one.
"""
from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, replace
from functools import cache
from pathlib import Path
from typing import NoReturn

import numpy as np

from .._builtin import builtin_names
from .._fields import FieldReader, line_of
from ..fmi.variables import DETECTOR, ROBOT
from .dh import MODIFIED, PRISMATIC, REVOLUTE, STANDARD, DhChain

BUILT_IN = Path(__file__).parent / "robot_tables"
MAX_JOINTS = min(DETECTOR.max_joints, ROBOT.max_joints)    # the FMUs take arms of 1..MAX_JOINTS joints
CONVENTIONS = {"standard": STANDARD, "modified": MODIFIED}
JOINT_TYPES = {"revolute": REVOLUTE, "prismatic": PRISMATIC}
DEFAULT_MASS = 1.5              # kg per link, an estimate where the file gives no masses
DEFAULT_LIMITS = {REVOLUTE: (-np.pi, np.pi), PRISMATIC: (-1.0, 1.0)}
DH_RATED_TORQUE = 25.0          # N m, the drive-train estimate of load_urdf for a joint without an effort limit
LINK_RADIUS = 0.04              # m, of the rods a DH table's link inertias are estimated from
PACKAGE = "package://"          # a URDF of an installed distribution: package://<distribution>/<path in it>


class RobotTableError(ValueError):
    """A robot table file is malformed; the message names the file, line and field."""


@dataclass(frozen=True)
class RobotSpec:
    """What a [robot] table says about its robot: a built-in name, a URDF (absolute path or
    package:// URL, TCP frame, DH convention or the maker's DH table), or a DH table with what is
    known of the arm's masses, centres of mass, limits and drives."""
    name: str | None = None
    urdf: str | None = None
    tcp_frame: str | None = None
    convention: int = STANDARD
    dh: DhChain | None = None
    masses: tuple | None = None
    limits: tuple | None = None      # ((lower, upper), ...) per joint
    coms: tuple | None = None        # ((x, y, z), ...) per link, in DH frame k
    link_radius: float = LINK_RADIUS
    rated_torques: tuple | None = None
    estimates: str | None = None
    # what the robot is called and where its table is (a built-in's own name and file; None and "":
    # a cell file's table, named by its URDF's file or its DH table's name)
    robot_name: str | None = None
    source: str = ""
    # the detector's DH table where it was identified on the arm (kamdtw commission --identify), and
    # its base frame's pose (4x4) in the arm's base frame; the arm's own model stays as it is
    identified_dh: DhChain | None = None
    identified_base: tuple | None = None

    def label(self) -> str:
        """A short name of the robot, for Scenario.robot and the files written."""
        if self.name:
            return self.name
        if self.robot_name:
            return self.robot_name
        if self.urdf:
            return self.urdf
        return self.dh.name if self.dh is not None else "arm"

    @property
    def form(self) -> str:
        """Which form the table has: "name", "urdf" or "dh"."""
        return "name" if self.name else "urdf" if self.urdf else "dh"


def robot_names() -> list[str]:
    """The built-in robots (harness.model.robots.load_robot knows them by name)."""
    return builtin_names(BUILT_IN)


class _TableReader(FieldReader):
    """The checked-field reader of a robot table file: its errors are RobotTableErrors."""
    error = RobotTableError


@cache
def builtin_spec(name: str) -> RobotSpec:
    """The robot table of a built-in robot (robot_names()), read and checked; RobotTableError names
    the file, line and field of what is wrong, ValueError a name that is not a built-in."""
    if name not in robot_names():
        raise ValueError(f"unknown robot {name!r}: give one of {', '.join(robot_names())}")
    path = BUILT_IN / f"{name}.toml"
    text = path.read_text(encoding="utf-8")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RobotTableError(f"{path}: {exc}") from None
    r = _TableReader(text, str(path))
    r.unknown(data, None, {"robot"})
    table = r.table(data, None, "robot")
    spec = read_robot_table(r, table, str(path))
    if spec.form == "name":
        r.fail("robot", "name", "a built-in robot's table describes the arm: give urdf or dh")
    return replace(spec, robot_name=name, source=f"built in ({path.name})")


def read_robot_table(r: FieldReader, table: dict, path: str) -> RobotSpec:
    """The RobotSpec a [robot] table (of the TOML file at path: a relative URDF is found beside it)
    describes, checked field by field; r.fail names the file, line and field of what is wrong."""
    forms = [key for key in ("name", "urdf", "dh") if key in table]
    if forms == ["urdf", "dh"]:          # a URDF with its maker's DH table
        forms = ["urdf"]
    if len(forms) != 1:
        r.fail("robot", forms[1] if len(forms) > 1 else "name",
               "give exactly one of name (a built-in robot), urdf (a URDF file, with or without its maker's dh "
               "table) or dh (a DH table)")
    form = forms[0]
    allowed = {"name": {"name"}, "urdf": {"urdf", "tcp_frame", "convention", "dh"},
               "dh": {"dh", "masses", "coms", "link_radius", "limits", "rated_torques", "estimates"}}[form]
    r.unknown(table, "robot", allowed)
    if form == "name":
        name = table["name"]
        if not isinstance(name, str) or name.lower() not in robot_names():
            r.fail("robot", "name", f"{name!r} is not a built-in robot ({', '.join(robot_names())})")
        return RobotSpec(name=name.lower())
    if form == "urdf":
        return _urdf_spec(r, table, path)
    return _dh_spec(r, table)


def _urdf_spec(r: FieldReader, table: dict, path: str) -> RobotSpec:
    urdf = table["urdf"]
    if not isinstance(urdf, str) or not urdf:
        r.fail("robot", "urdf", f"must be the path of a URDF file, got {urdf!r}")
    if urdf.startswith(PACKAGE):
        if not urdf.startswith(f"{PACKAGE}example-robot-data/"):
            r.fail("robot", "urdf", f"{urdf!r}: the package:// URDFs known are example-robot-data's "
                   "(package://example-robot-data/robots/...)")
        where = urdf                 # found when the robot is built (harness.model.robots.urdf_file)
    else:
        file = Path(urdf) if Path(urdf).is_absolute() else Path(path).resolve().parent / urdf
        if not file.is_file():
            r.fail("robot", "urdf", f"'{file}' does not exist")
        where = str(file)
    tcp = table.get("tcp_frame")
    if tcp is not None and (not isinstance(tcp, str) or not tcp):
        r.fail("robot", "tcp_frame", f"must be the name of a frame of the URDF, got {tcp!r}")
    if "dh" in table and "convention" in table:
        r.fail("robot", "convention", "the URDF's DH table is given (dh), not derived from its joint axes: give "
               "the table's own convention inside dh")
    convention = CONVENTIONS[r.choice(table, "robot", "convention", tuple(CONVENTIONS), "standard")]
    chain = _dh_chain(r, table["dh"]) if "dh" in table else None
    return RobotSpec(urdf=where, tcp_frame=tcp, convention=convention, dh=chain)


class _DhReader(FieldReader):
    """The checks of an outer reader (its error class) for the fields of the DH table: a [robot.dh]
    table of its own, or the inline table [robot].dh = { ... } (one line, as TOML has it): an error
    names the field's line."""

    def __init__(self, outer: FieldReader):
        super().__init__(outer.text, outer.path)
        self.error = outer.error

    def fail(self, section: str | None, key: str, message: str, occurrence: int = 0) -> NoReturn:
        """Raise the outer reader's error naming the file, the field's line and the field."""
        if re.search(r"^\s*\[\s*robot\.dh\s*\]", self.text, re.M):
            line = line_of(self.text, key, "robot.dh") or 1
            raise self.error(f"{self.path} line {line}: [robot.dh].{key}: {message}")
        raise self.error(f"{self.path} line {line_of(self.text, 'dh', 'robot') or 1}: [robot].dh.{key}: {message}")


def _dh_chain(outer: FieldReader, dh: object) -> DhChain:
    """The DH table of [robot].dh, checked."""
    if not isinstance(dh, dict):
        outer.fail("robot", "dh", "must be an inline table: dh = { a = [...], alpha = [...], d = [...], ... }")
    r, where = _DhReader(outer), "robot.dh"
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
    return DhChain(a=rows["a"], alpha=rows["alpha"], d=rows["d"], offset=offset,
                   joint_type=tuple(JOINT_TYPES[t] for t in types), convention=convention, tool=tool, name=name)


def _finite(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and bool(np.isfinite(value))


def _dh_spec(r: FieldReader, table: dict) -> RobotSpec:
    chain = _dh_chain(r, table["dh"])
    n = chain.n_joints
    masses = None
    if "masses" in table:
        masses = r.vector(table, "robot", "masses", n)
        if min(masses) <= 0 or max(masses) > 1000:
            r.fail("robot", "masses", f"{list(masses)}: each link's mass must be in (0, 1000] kg")
    coms = None
    if "coms" in table:
        value = table["coms"]
        if not isinstance(value, list) or len(value) != n or not all(
                isinstance(c, list) and len(c) == 3 and all(_finite(x) for x in c) for c in value):
            r.fail("robot", "coms", f"must be {n} points [x, y, z] (m, each link's centre of mass in DH frame k), "
                   f"got {value!r}")
        if max(abs(x) for c in value for x in c) > 5.0:
            r.fail("robot", "coms", "a centre of mass more than 5 m from its DH frame")
        coms = tuple(tuple(float(x) for x in c) for c in value)
    radius = r.number(table, "robot", "link_radius", LINK_RADIUS, low=1e-4, high=1.0)
    limits = None
    if "limits" in table:
        value = table["limits"]
        if not isinstance(value, list) or len(value) != n or not all(
                isinstance(v, list) and len(v) == 2 and all(_finite(x) for x in v) for v in value):
            r.fail("robot", "limits", f"must be {n} pairs [lower, upper] (rad, or m for a prismatic joint), got {value!r}")
        bad = [k + 1 for k, (lo, hi) in enumerate(value) if not lo < hi]
        if bad:
            r.fail("robot", "limits", f"joint {bad[0]}: the lower limit must be below the upper one")
        limits = tuple((float(lo), float(hi)) for lo, hi in value)
    rated = None
    if "rated_torques" in table:
        rated = r.vector(table, "robot", "rated_torques", n)
        if min(rated) <= 0 or max(rated) > 1e5:
            r.fail("robot", "rated_torques", f"{list(rated)}: each joint's rated torque must be in (0, 1e5] N m")
    estimates = r.string(table, "robot", "estimates", "") or None
    return RobotSpec(dh=chain, masses=masses, limits=limits, coms=coms, link_radius=float(radius), rated_torques=rated,
                     estimates=estimates)
