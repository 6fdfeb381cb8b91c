"""Cell scenarios as data: a TOML file says which robot, what task, which detector settings and
which anomalies to inject. ``load_scenario(path or built-in name)`` reads and checks one; errors
name the file, the line and the field at fault. Built in (harness/commission/scenarios/,
``scenario_names()``): the paper's section 4 cells, ``load-manipulation`` and ``snap-fit``, and a
``drilling`` cell. What a task is (its program, anomalies, [task] fields and detector defaults)
is harness.tasks'.
"""
from __future__ import annotations

import os
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..._builtin import builtin_names, read_builtin_or_path
from ..._fields import FieldReader, line_of
from ...fmi.detector_settings import DEVIATION_FILTERS, FORCE_CHANNELS, FORCE_FRAMES, FORCE_MODES, LEVER_MODES, METHODS
from ...fmi.variables import DETECTOR
from ...detect.cell_detector import DETECTOR_DEFAULTS
from ...model.robot_table import RobotSpec, read_robot_table, robot_names
from ...tasks import task as task_named
from ...tasks import task_names

if TYPE_CHECKING:
    from ...model.robots import Robot

BUILT_IN = Path(__file__).parent / "scenarios"
PAYLOAD_COM = (0.0, 0.0, 0.05)                         # m, tool frame: RobotDynamics' default
PAYLOAD_INERTIA = (2e-3, 0.0, 0.0, 2e-3, 0.0, 2e-3)    # kg m^2 about the centre of mass, tool frame
# [detector] fields a file may leave out: harness.detect.cell_detector.DETECTOR_DEFAULTS (the others
# default by task: force, force_frame, force_mode (task_force), tool (harness.commission.cell.detector_settings))
ANOMALIES = ("collision", "missing-part", "wrong-payload", "misalignment")
# RobotDynamics' noise.seed is an fmi2Integer (a 32-bit int: a larger seed would wrap to another
# one); the workflow adds up to 1100 to the scenario's seed (calibration runs, monitor).
SEED_MAX = 2**31 - 1 - 1100
# the detector's window (samples): its variable table's min and max


def _window_range() -> tuple[int, int]:
    low, high = DETECTOR.ranges["window"]
    if low is None or high is None:
        raise ValueError("the detector's variable table gives window no min or no max")
    return int(low), int(high)


WINDOW_MIN, WINDOW_MAX = _window_range()
MAX_STEPS = 250_000     # communication steps of one program (at 8 ms: 33 minutes)
MAX_CYCLES = 100        # places, or insertion poses
MAX_ANOMALIES = 100


class ScenarioError(ValueError):
    """A scenario file is malformed; the message names the file, line and field."""


@dataclass
class Anomaly:
    """One anomaly of a scenario: its kind (collision, missing-part, misalignment, wrong-payload) and
    the fields that kind uses."""
    kind: str
    time: float = 0.0            # s, start (collision)
    duration: float = 0.2        # s (collision)
    force: tuple = (0.0, 0.0, 0.0)   # N, base frame (collision)
    link: int = 3                # collision
    point: tuple = (0.0, 0.0, 0.0)   # link frame (collision)
    cycle: int = 1               # which pick/place or insertion (1-based): missing-part, misalignment
    mass: float = 0.0            # kg (wrong-payload)
    factor: float = 2.0          # force scale of a misaligned insertion


@dataclass
class Scenario:
    """A cell as a scenario file describes it: robot, timing, noise, task and poses, payload,
    detector settings, calibration and anomalies."""
    name: str
    robot: str = "vp6242"
    step: float = 0.008
    jitter: float = 0.0
    seed: int = 1
    noise: float = 0.05
    nominal: str = "model"
    task: str = "load-manipulation"
    pick: np.ndarray | None = None
    targets: np.ndarray | None = None         # places, or insertion poses
    payload_mass: float = 2.0
    payload_com: tuple = PAYLOAD_COM          # m, tool frame
    payload_inertia: tuple = PAYLOAD_INERTIA  # kg m^2 about the centre of mass: xx, xy, xz, yy, yz, zz
    move_time: float = 0.8
    dwell: float = 0.16
    speed: float = 1.0                        # speed override: move times are move_time / speed
    task_settings: Any = None                 # the task's own [task] fields (its Task.settings_type; None: defaults)
    detector: dict = field(default_factory=dict)
    anomalies: list = field(default_factory=list)
    # 25 runs: at +-0.15 rad of pose variation 10 runs left 5.8 % of nominal cycles with a false
    # alarm and 25 none in 204 (docs/detection-benchmark.md, the calibration study)
    calibrate_runs: int = 25
    pose_variation: float = 0.05
    timing_variation: float = 0.1             # each move time and dwell varied by up to this fraction
    pause: float = 0.0                        # s, longest extra wait at the pick (waiting for a part)
    margin: float = 2.0
    profile: bool = False                     # thresholds along the reference (a threshold profile)
    source: str = ""
    robot_spec: RobotSpec | None = None       # the robot the file describes ([robot] or [cell].robot)
    recording: Any = None                     # the [recording] table: a recording_layout.Layout (None: absent)
    window_seconds: float | None = None       # [detector].window given as a duration ("0.4 s")

    def payload_parameters(self) -> dict:
        """The payload as RobotDynamics takes it."""
        params = {"payload.mass": float(self.payload_mass)}
        params.update({f"payload.com.{a}": float(v) for a, v in zip("xyz", self.payload_com)})
        params.update({f"payload.inertia.{a}": float(v)
                       for a, v in zip(("xx", "xy", "xz", "yy", "yz", "zz"), self.payload_inertia)})
        return params


def task_force(task: str, detector: dict) -> tuple[tuple[float, float, float], str, str]:
    """The detector's force direction, frame and force mode for a task: those the [detector] table
    gives, the task's defaults for the others. The one place that knows the tasks' defaults: a load
    is carried in the base frame with the force along gravity, (0, 0, -1); an insertion pushes
    along the tool's z, (0, 0, 1) in the tool frame. force_mode where the table gives none is
    default_force_mode's."""
    kind = task_named(task)
    x, y, z = (float(v) for v in detector.get("force", kind.force))
    force, frame = (x, y, z), str(detector.get("force_frame", kind.force_frame))
    return force, frame, str(detector.get("force_mode", default_force_mode(task, frame, force)))


def default_force_mode(task: str, frame: str, force: Sequence[float]) -> str:
    """force_mode where a file gives none: the task's (Task.default_force_mode: "payload" for a
    load's weight, else "fixed", the paper's)."""
    return task_named(task).default_force_mode(frame, force)


def window_samples(seconds: float, step: float) -> int:
    """A window given as a duration ([detector].window = "0.4 s"), in samples at a sample step: the nearest."""
    return round(seconds / step)


def window_problem(value: Any, samples: int, step: float, whose: str) -> str | None:
    """What is wrong with a window of `samples` samples at `step` (value: the window as the cell file
    gives it; whose: the step's, "the cell's step"), or None where the detector takes it (its
    variable table's range, WINDOW_MIN to WINDOW_MAX)."""
    if WINDOW_MIN <= samples <= WINDOW_MAX:
        return None
    return (f"{value!r} is {samples} sample{'' if samples == 1 else 's'} at {whose} of {step:g} s: the detector's "
            f"window is {WINDOW_MIN} to {WINDOW_MAX} samples ({WINDOW_MIN * step:g} s to {WINDOW_MAX * step:g} s at "
            "this step)")


def key_line(text: str, key: str, section: str | None, occurrence: int = 0) -> int:
    """Best line for a key inside a [section] (or the occurrence-th [[section]]); 1-based (1 where
    the file has no such section)."""
    return line_of(text, key, section, occurrence) or 1


class _Reader(FieldReader):
    """The checked-field reader of cell and scenario files: its errors are ScenarioErrors."""
    error = ScenarioError


def parse_scenario(text: str, path: str = "<scenario>") -> Scenario:
    """The scenario a TOML text describes, checked field by field; ScenarioError names the file
    (path), line and field of what is wrong."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: {exc}") from None
    r = _Reader(text, path)
    r.unknown(data, None, {"name", "cell", "robot", "task", "detector", "anomaly", "calibrate", "recording"})
    cell, task = data.get("cell", {}), data.get("task", {})
    detector, calibrate = data.get("detector", {}), data.get("calibrate", {})
    for name, table in (("cell", cell), ("task", task), ("detector", detector), ("calibrate", calibrate)):
        if not isinstance(table, dict):
            r.fail(None, name, "must be a table")
    r.unknown(cell, "cell", {"robot", "step", "jitter", "seed", "noise", "nominal"})
    spec, robot_model = parse_robot(r, data, path, Scenario.robot)     # [robot], or [cell].robot
    s = Scenario(name=str(data.get("name", Path(path).stem)), robot=spec.label(), robot_spec=spec, source=path)
    s.step = r.number(cell, "cell", "step", s.step, low=1e-4, high=1.0)
    s.jitter = r.number(cell, "cell", "jitter", s.jitter, low=0.0, high=s.step / 2)
    s.seed = r.number(cell, "cell", "seed", s.seed, integer=True, low=0, high=SEED_MAX)
    s.noise = r.number(cell, "cell", "noise", s.noise, low=0.0, high=1e6)
    s.nominal = r.choice(cell, "cell", "nominal", ("model", "twin"), s.nominal)
    if "insertion_depth" in task:
        r.fail("task", "insertion_depth", "is no longer a field: it never had an effect (an insertion is the force "
               "profile of insertion_force, at a pose the robot holds); remove it")
    s.task = r.choice(task, "task", "kind", task_names(), s.task)
    cell_task = task_named(s.task)
    key = cell_task.targets_key
    r.unknown(task, "task", {"kind", "pick", key, "payload_mass", "payload_com", "payload_inertia", "move_time",
                             "dwell", "speed", "pick_tcp", f"{key}_tcp", *cell_task.fields})
    n = robot_model.n_joints
    has_task = "task" in data        # without one the cell is commissioned from recordings only
    if has_task:
        if "pick_tcp" in task or f"{key}_tcp" in task:
            _cartesian_targets(r, task, key, robot_model, n)      # TCP poses -> joint positions (IK)
        s.pick = np.array(r.vector(task, "task", "pick", n))
        _within_limits(r, "pick", s.pick, robot_model)
        targets = task.get(key)
        if not isinstance(targets, list) or not targets:
            r.fail("task", key, f"is required: a list of joint positions ({n} values each)")
        if len(targets) > MAX_CYCLES:
            r.fail("task", key, f"{len(targets)} entries, at most {MAX_CYCLES}")
        for i, t in enumerate(targets):
            if not isinstance(t, list) or len(t) != n or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                                and np.isfinite(v) for v in t):
                r.fail("task", key, f"entry {i + 1} must be a list of {n} finite numbers, got {t!r}")
            _within_limits(r, key, np.array(t, dtype=float), robot_model, f"entry {i + 1}: ")
        s.targets = np.array(targets, dtype=float)
        s.payload_mass = r.number(task, "task", "payload_mass", s.payload_mass, low=0.0, high=1000.0)
        s.move_time = r.number(task, "task", "move_time", s.move_time, low=0.05, high=600.0)
        s.dwell = r.number(task, "task", "dwell", s.dwell, low=0.0, high=600.0)
        s.payload_com = r.vector(task, "task", "payload_com", 3, s.payload_com)
        if max(abs(v) for v in s.payload_com) > 5.0:
            r.fail("task", "payload_com", f"{list(s.payload_com)}: a centre of mass more than 5 m from the TCP")
        s.payload_inertia = r.vector(task, "task", "payload_inertia", 6, s.payload_inertia)
        xx, xy, xz, yy, yz, zz = s.payload_inertia
        if np.linalg.eigvalsh(np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])).min() < 0:
            r.fail("task", "payload_inertia", f"{list(s.payload_inertia)} (xx, xy, xz, yy, yz, zz) is not a "
                   "positive semi-definite inertia")
        s.speed = r.number(task, "task", "speed", s.speed, low=0.05, high=2.0)
        s.task_settings = cell_task.read_settings(r, task)
        duration = cell_task.duration(len(s.targets), s.move_time / s.speed, s.dwell, s.task_settings)
        if duration / s.step > MAX_STEPS:
            r.fail("task", key, f"the program ({len(s.targets)} cycles, move_time {s.move_time:g} s, dwell {s.dwell:g} s) "
                   f"lasts {duration:g} s, {duration / s.step:.0f} steps of {s.step:g} s: at most {MAX_STEPS} steps")
    else:
        duration = 0.0
    if "recording" in data:
        from ..logs.recording_layout import parse_layout_table
        s.recording = parse_layout_table(data["recording"], lambda k, m: r.fail("recording", k, m))
    r.unknown(detector, "detector", {"window", "method", "lever_min", "lever_mode", "force_mode", "force", "force_frame",
                                     "tool", "deviation_filter", "force_channel"})
    r.choice(detector, "detector", "lever_mode", LEVER_MODES, DETECTOR_DEFAULTS["lever_mode"])
    r.choice(detector, "detector", "deviation_filter", DEVIATION_FILTERS, DETECTOR_DEFAULTS["deviation_filter"])
    r.choice(detector, "detector", "force_channel", FORCE_CHANNELS, DETECTOR_DEFAULTS["force_channel"])
    force_mode = r.choice(detector, "detector", "force_mode", FORCE_MODES, "fixed")
    if "tool" in detector:
        tool = detector["tool"]
        r.vector(detector, "detector", "tool", 6 if isinstance(tool, list) and len(tool) == 6 else 3)
    if isinstance(detector.get("window"), str):      # a duration: samples at the recording's (or the cell's) step
        from ..logs.recording_layout import parse_duration
        s.window_seconds = parse_duration(detector["window"])
        if s.window_seconds is None:
            r.fail("detector", "window", f"{detector['window']!r}: a window is a number of samples or a duration "
                   "in s (\"0.4 s\", \"400 ms\")")
        samples = window_samples(s.window_seconds, s.step)
        problem = window_problem(detector["window"], samples, s.step, "the cell's step")
        if problem is not None:
            r.fail("detector", "window", problem + ("; [cell].step is the step it is converted at: give it the logs' "
                                                    "sample step" if "recording" in data and "step" not in cell else ""))
        detector = {**detector, "window": samples}
    r.number(detector, "detector", "window", DETECTOR_DEFAULTS["window"], integer=True, low=WINDOW_MIN, high=WINDOW_MAX)
    r.choice(detector, "detector", "method", METHODS, DETECTOR_DEFAULTS["method"])
    r.number(detector, "detector", "lever_min", DETECTOR_DEFAULTS["lever_min"], low=1e-12, high=10.0)
    if "force" in detector:
        r.vector(detector, "detector", "force", 3)
        if not any(detector["force"]):
            r.fail("detector", "force", "the contact-force direction must not be zero")
    frame = r.choice(detector, "detector", "force_frame", FORCE_FRAMES, cell_task.force_frame)
    if force_mode in ("payload", "wrench") and frame != "base":
        r.fail("detector", "force_mode", f"\"{force_mode}\" needs force_frame = \"base\" (force is then where gravity "
               f"points); this detector's force frame is \"{frame}\"")
    if force_mode == "wrench" and not s.payload_mass > 0:
        r.fail("detector", "force_mode", "\"wrench\" takes the payload's stated mass, inertia and centre of mass "
               f"([task] payload_mass and the rest): payload_mass = {s.payload_mass:g} kg states none")
    s.detector = dict(detector)
    r.unknown(calibrate, "calibrate", {"runs", "pose_variation", "timing_variation", "pause", "margin", "profile"})
    s.calibrate_runs = r.number(calibrate, "calibrate", "runs", s.calibrate_runs, integer=True, low=2, high=1000)
    s.pose_variation = r.number(calibrate, "calibrate", "pose_variation", s.pose_variation, low=0.0, high=0.5)
    s.timing_variation = r.number(calibrate, "calibrate", "timing_variation", s.timing_variation, low=0.0, high=0.5)
    s.pause = r.number(calibrate, "calibrate", "pause", s.pause, low=0.0, high=60.0)
    s.margin = r.number(calibrate, "calibrate", "margin", s.margin, low=1.0, high=100.0)
    s.profile = calibrate.get("profile", s.profile)
    if not isinstance(s.profile, bool):
        r.fail("calibrate", "profile", f"must be true or false, got {s.profile!r}")
    anomalies = data.get("anomaly", [])
    if not isinstance(anomalies, list) or not all(isinstance(a, dict) for a in anomalies):
        r.fail(None, "anomaly", f"must be an array of tables ([[anomaly]]), got {anomalies!r}")
    if len(anomalies) > MAX_ANOMALIES:
        r.fail(None, "anomaly", f"{len(anomalies)} anomalies, at most {MAX_ANOMALIES}")
    if anomalies and not has_task:
        r.fail(None, "anomaly", "anomalies are injected into the [task]'s program, and this cell has no [task]")
    cycles = len(s.targets) if s.targets is not None else 0      # the [task]'s
    for i, a in enumerate(anomalies):
        r.unknown(a, "anomaly", {"kind", "time", "duration", "force", "link", "point", "cycle", "mass", "factor"}, i)
        kind = r.choice(a, "anomaly", "kind", ANOMALIES, None, i)
        if kind != "collision" and kind not in cell_task.anomalies:
            r.fail("anomaly", "kind", f"{kind!r} is not an anomaly of a {cell_task.name} task (its anomalies: "
                   f"{', '.join(('collision', *cell_task.anomalies))})", i)
        an = Anomaly(kind=kind)
        an.time = r.number(a, "anomaly", "time", 0.0, low=0.0, occurrence=i)
        an.duration = r.number(a, "anomaly", "duration", 0.2, low=0.0, occurrence=i)
        an.force = r.vector(a, "anomaly", "force", 3, (0.0, 0.0, 0.0), i)
        an.link = r.number(a, "anomaly", "link", 3, integer=True, low=1, high=n, occurrence=i)
        an.point = r.vector(a, "anomaly", "point", 3, (0.0, 0.0, 0.0), i)
        an.cycle = r.number(a, "anomaly", "cycle", 1, integer=True, occurrence=i)
        an.mass = r.number(a, "anomaly", "mass", 0.0, low=0.0, high=1000.0, occurrence=i)
        an.factor = r.number(a, "anomaly", "factor", 2.0, low=0.0, high=100.0, occurrence=i)
        if kind == "collision":
            # an anomaly outside the program is never injected, and would be reported as missed
            if "time" not in a:
                r.fail("anomaly", "time", "a collision needs a start time", i)
            if an.time >= duration:
                r.fail("anomaly", "time", f"{an.time:g} s is not inside the program, which lasts {duration:g} s", i)
            if an.duration < s.step:
                r.fail("anomaly", "duration", f"{an.duration:g} s is shorter than one communication step "
                       f"({s.step:g} s): the collision might act on no sample", i)
            if an.time + an.duration > duration:
                r.fail("anomaly", "duration", f"the collision ends at {an.time + an.duration:g} s, after the program "
                       f"({duration:g} s)", i)
            if not any(an.force):
                r.fail("anomaly", "force", "a collision needs a force that is not zero", i)
            for j, other in enumerate(s.anomalies):     # the robot takes one collision force at a time
                if other.kind == "collision" and an.time < other.time + other.duration and other.time < an.time + an.duration:
                    r.fail("anomaly", "time", f"the collision from {an.time:g} to {an.time + an.duration:g} s overlaps "
                           f"[[anomaly]] {j + 1}'s, from {other.time:g} to {other.time + other.duration:g} s: the robot "
                           "takes one collision at a time", i)
        if not 1 <= an.cycle <= cycles:
            r.fail("anomaly", "cycle", f"{an.cycle} is not a cycle of the program, which has {cycles} "
                   f"({key}: 1..{cycles})", i)
        if kind == "wrong-payload" and "mass" not in a:
            r.fail("anomaly", "mass", "a wrong payload needs its mass", i)
        s.anomalies.append(an)
    return s


def parse_robot(r: FieldReader, data: dict, path: str, default: str = "vp6242") -> tuple[RobotSpec, Robot]:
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


def _load(r: FieldReader, spec: RobotSpec, section: str, field: str) -> Robot:
    """robot_from_spec, a failure (a malformed URDF, an unknown TCP frame) an error of the field."""
    from ...model.robots import robot_from_spec      # pinocchio: loaded when a file is read, not on import
    try:
        return robot_from_spec(spec)
    except Exception as exc:    # pinocchio's URDF parser raises plain RuntimeErrors
        named = spec.urdf is not None and f"'{spec.urdf}'" in str(exc)     # our own refusals name the file
        r.fail(section, field, str(exc) if named else f"{spec.label()!r} cannot be loaded: {exc}")


def _within_limits(r: _Reader, key: str, q: np.ndarray, robot, prefix: str = "") -> None:
    """Joint positions outside the robot's limits are refused (the servo would chase them)."""
    lower, upper = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
    for k in range(len(q)):
        if (np.isfinite(lower[k]) and q[k] < lower[k]) or (np.isfinite(upper[k]) and q[k] > upper[k]):
            r.fail("task", key, f"{prefix}joint {k + 1} at {q[k]:g} is outside {robot.name}'s limits "
                   f"[{lower[k]:.4g}, {upper[k]:.4g}]")


def _cartesian_targets(r: _Reader, task: dict, key: str, robot, n: int) -> None:
    """pick_tcp / places_tcp (poses_tcp): TCP targets (x, y, z[, roll, pitch, yaw]) solved by inverse
    kinematics into the joint positions pick / places (poses), each seeded from the pick."""
    from ...model.ik import IkError, solve_ik
    seed = np.array(r.vector(task, "task", "pick", n)) if "pick" in task else None
    if "pick_tcp" in task:
        target = task["pick_tcp"]
        if not isinstance(target, list) or len(target) not in (3, 6):
            r.fail("task", "pick_tcp", f"must be [x, y, z] or [x, y, z, roll, pitch, yaw], got {target!r}")
        try:
            seed = solve_ik(robot, target, seed)
        except (IkError, ValueError) as exc:
            r.fail("task", "pick_tcp", str(exc))
        task["pick"] = seed.tolist()
    name = f"{key}_tcp"
    if name in task:
        targets = task[name]
        if not isinstance(targets, list) or not targets:
            r.fail("task", name, "must be a list of TCP targets")
        solved = []
        for i, target in enumerate(targets):
            if not isinstance(target, list) or len(target) not in (3, 6):
                r.fail("task", name, f"entry {i + 1} must be [x, y, z] or [x, y, z, roll, pitch, yaw], got {target!r}")
            try:
                solved.append(solve_ik(robot, target, seed).tolist())
            except (IkError, ValueError) as exc:
                r.fail("task", name, f"entry {i + 1}: {exc}")
        task[key] = solved


def scenario_names() -> list[str]:
    """The built-in scenarios load_scenario knows by name."""
    return builtin_names(BUILT_IN)


def load_scenario(name_or_path: os.PathLike | str) -> Scenario:
    """A built-in scenario by name, or a scenario file."""
    text, path = read_builtin_or_path(name_or_path, BUILT_IN, "scenario", ScenarioError)
    return parse_scenario(text, str(path))
