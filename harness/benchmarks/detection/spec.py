"""A detection benchmark as data: a TOML spec names the robots, the tasks and their poses, the
variation, the anomalies and how many cycles of each. Keys a spec leaves out take the built-in
default spec's values (so a small spec only says what differs). Every field is checked when the
spec is read; errors name the file, the line and the field.

Built in (next to this file, in specs/): ``default`` (about 5 minutes on 2 cores), ``full``
(for a cluster), ``goals``, ``goals-anchor`` (goals' load cells against the observer with the
payload's model) and ``artefacts`` (a controller log's artefacts on the scored cycles, scored with
and without them).
"""
from __future__ import annotations

import copy
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..._builtin import read_builtin_or_path
from ..._fields import FieldReader
from ...detect.cell_detector import DETECTOR_DEFAULTS
from ...fmi.variables import DETECTOR
from ...sim.artefacts import Artefacts, read_table as read_artefacts
from ...tasks import task_names

BUILT_IN = Path(__file__).parent / "specs"
WINDOW_MIN, WINDOW_MAX = DETECTOR.ranges["window"]      # samples, from the detector's variable table
TASKS = task_names()        # which anomaly classes each can have besides collisions: its Task.anomalies
ANOMALIES = ("collision", "missing-part", "wrong-payload", "misalignment")
SECTIONS = ("cycle", "detectors", "variation", "runs", "collision", "anomaly", "artefacts")

# the detectors the benchmark compares (harness.benchmarks.detection.detectors runs them); the matchers:
# how each one's settings differ from the cell's detector (the paper's KA-mDTW)
# the cells' detector fields a matcher takes over (window and lever_min are the spec's)
CELLS_DEFAULT = {k: DETECTOR_DEFAULTS[k] for k in ("method", "lever_mode", "deviation_filter", "force_channel")}
MATCHERS = {"mdtw": {"method": "mdtw"}, "ka-mdtw": {"method": "ka-mdtw", "lever_mode": "clamp"},
            "ka-mdtw-regularized": {"method": "ka-mdtw", "lever_mode": "regularized"},
            "ka-mdtw-residual": {"method": "ka-mdtw", "lever_mode": "residual"},
            "ka-mdtw-payload": {"method": "ka-mdtw", "lever_mode": "residual", "force_mode": "payload",
                                "velocity_source": "inputs"},
            # the payload's whole wrench (force_mode "wrench": its centre of mass off the tool point, its inertia)
            "ka-mdtw-residual-wrench": {"method": "ka-mdtw", "lever_mode": "residual", "force_mode": "wrench",
                                        "velocity_source": "inputs"},
            # the residual mode with each deviation's median of three (deviation_filter "median3")
            "ka-mdtw-residual-median": {"method": "ka-mdtw", "lever_mode": "residual", "deviation_filter": "median3"},
            # the cells' own detector, as `kamdtw commission` builds one where the cell file leaves every
            # [detector] field out: DETECTOR_DEFAULTS and the task's force mode (TASK_FORCE_MODE), at the
            # task's tool point (for a load its centre of mass); and the same with the payload's whole wrench
            "default": {**CELLS_DEFAULT, "force_mode": "task"},
            "default-wrench": {**CELLS_DEFAULT, "force_mode": "task-wrench"},
            # the default with each deviation's median of three, joint by joint, instead of each channel's
            "default-median3": {**CELLS_DEFAULT, "deviation_filter": "median3", "force_mode": "task"}}
# a matcher's force_mode "task": the task's default (Task.default_force_mode); "task-wrench": "wrench"
# where that is the payload's levers (a carried load), the task's default elsewhere
TASK_FORCE_MODES = ("task", "task-wrench")
# threshold-profile variants: the named matcher's costs, thresholded by a profile along the reference
PROFILED = {"ka-mdtw-profile": "ka-mdtw", "ka-mdtw-residual-profile": "ka-mdtw-residual"}
# the momentum observer with a model of the payload (while the program holds it), as a controller's own
# collision detection takes one typed in: (mass factor, centre-of-mass offset in the TCP frame, m)
# against the payload the robot carries: exact, 10 % too heavy, its centre of mass 1 cm off along x
OBSERVER_PAYLOADS = {"observer-payload": (1.0, (0.0, 0.0, 0.0)), "observer-payload-mass": (1.1, (0.0, 0.0, 0.0)),
                     "observer-payload-com": (1.0, (0.01, 0.0, 0.0))}
DETECTORS = ("threshold", "lowpass", "observer", "same-index", *MATCHERS, *PROFILED, *OBSERVER_PAYLOADS)


class SpecError(ValueError):
    """A benchmark spec is malformed; the message names the file and the key."""


@dataclass(frozen=True)
class Spec:
    """A benchmark: its robots, tasks, cycle, detectors, variation, runs per role, collisions,
    anomalies and poses, and the seed of everything random."""
    name: str
    seed: int
    robots: tuple
    tasks: tuple
    step: float
    cycle: dict
    detectors: dict
    variation: dict
    runs: dict
    collision: dict
    anomaly: dict
    poses: dict          # robot -> task -> {"pick": array (n,), "targets": array (k, n)}
    source: str = ""
    artefacts: Artefacts = Artefacts()   # a controller log's artefacts on the scored cycles' recordings

    def cells(self) -> list[tuple[str, str]]:
        """Every (robot, task) the benchmark runs."""
        return [(robot, task) for robot in self.robots for task in self.tasks]


def _default_data() -> dict:
    return tomllib.loads((BUILT_IN / "default.toml").read_text())


class _SpecReader(FieldReader):
    """The checked-field reader of benchmark specs: its errors are SpecErrors."""
    error = SpecError


# The numbers of the spec's tables: (lowest, highest, integer?). Rules between fields (a cut-off
# below the Nyquist frequency, the jitter below half a step, ...) are checked after them.
NUMBERS = {
    "cycle": {"move_time": (0.05, 600.0, False), "dwell": (0.0, 600.0, False), "payload_mass": (0.0, 1000.0, False),
              "insertion_force": (0.0, 1e5, False), "feed_force": (0.0, 1e5, False), "drill_time": (0.0, 600.0, False)},
    "detectors": {"window": (WINDOW_MIN, WINDOW_MAX, True), "lever_min": (1e-12, 10.0, False),
                  "lowpass_hz": (1e-3, 1e4, False), "observer_gain": (1e-3, 1e6, False),
                  "observer_start": (0.0, 600.0, False), "margin": (1.0, 100.0, False), "usable_lever": (0.0, 10.0, False),
                  "profile_bin": (1, WINDOW_MAX, True), "profile_spread": (0, WINDOW_MAX, True),
                  "profile_floor": (0.0, 1.0, False)},
    "variation": {"pause_probability": (0.0, 1.0, False), "pause": (0.0, 60.0, False), "jitter": (0.0, 1.0, False)},
    "runs": {key: (0, 100_000, True) for key in ("calibrate", "nominal", *ANOMALIES)},
    "collision": {"duration": (0.0, 10.0, False), "grace": (0.0, 60.0, False)},
}


def _numbers_of(r: _SpecReader, table: dict, section: str, defaults: dict) -> dict:
    """The section's numbers, each the table's (checked) or the default spec's."""
    return {key: r.number(table, section, key, defaults[key], low=low, high=high, integer=integer)
            for key, (low, high, integer) in NUMBERS[section].items()}


def _low_high(r: _SpecReader, table: dict, section: str, key: str, default: list, high: float) -> list:
    """[low, high] of a uniform draw: two numbers in [0, high], the first not above the second."""
    pair = r.numbers(table, section, key, default, length=2, low=0.0, high=high)
    if pair[0] > pair[1]:
        r.fail(section, key, f"{pair}: [low, high] of a uniform draw, low not above high")
    return pair


def parse_spec(text: str, path: str = "<spec>") -> Spec:
    """Read a spec from TOML text; missing keys come from the built-in default spec. Every field is
    checked here (type, range, the robots' joints and limits), before any cycle runs; SpecError
    names the file, the line and the field."""
    from ...model.robots import load_robot
    from ...tasks.drilling import drill_time_problem
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path}: {exc}") from None
    base = _default_data()
    r = _SpecReader(text, path)
    r.unknown(data, None, {"name", "seed", "robots", "tasks", "step", "poses", *SECTIONS})
    tables = {section: r.table(data, None, section) for section in SECTIONS}
    for section, table in tables.items():
        if section != "artefacts":      # its reader knows its fields
            r.unknown(table, section, base[section])
    name = r.string(data, None, "name", Path(path).stem)
    seed = r.number(data, None, "seed", base["seed"], integer=True, low=0)
    step = r.number(data, None, "step", base["step"], low=1e-4, high=1.0)
    robots = r.names(data, None, "robots", base["robots"])
    tasks = r.names(data, None, "tasks", base["tasks"], options=TASKS)

    cycle = _numbers_of(r, tables["cycle"], "cycle", base["cycle"])
    problem = drill_time_problem(cycle["drill_time"])
    if problem is not None:
        r.fail("cycle", "drill_time", problem)

    t, d = tables["detectors"], base["detectors"]
    det = {**_numbers_of(r, t, "detectors", d), "joints": r.choice(t, "detectors", "joints", ("lever", "all"), d["joints"]),
           "only": r.names(t, "detectors", "only", d["only"], options=DETECTORS, least=0)}
    if det["lowpass_hz"] >= 0.5 / step:
        r.fail("detectors", "lowpass_hz", f"{det['lowpass_hz']:g} Hz is not below the Nyquist frequency of the "
               f"{step:g} s step ({0.5 / step:g} Hz)")
    # the sampled observer's residual follows r_k = (1 - K dt) r_k-1 + ...: it alternates in sign from
    # sample to sample above K dt = 1 and diverges from 2 on, which a jittered step (up to 2 steps) reaches
    if det["observer_gain"] * step >= 1.0:
        r.fail("detectors", "observer_gain", f"{det['observer_gain']:g} 1/s times the {step:g} s step is "
               f"{det['observer_gain'] * step:g}: it must be below 1 (a gain below {1 / step:g} 1/s), else the "
               "sampled observer rings from sample to sample, and diverges at a jittered step")

    t, d = tables["variation"], base["variation"]
    var = {**_numbers_of(r, t, "variation", d), "pose": r.numbers(t, "variation", "pose", d["pose"], low=0.0, high=np.pi),
           "timing": r.numbers(t, "variation", "timing", d["timing"], low=0.0, high=1.0),
           "noise": _low_high(r, t, "variation", "noise", d["noise"], 1e3)}
    if max(var["timing"]) >= 1.0:
        r.fail("variation", "timing", f"{var['timing']}: levels must be below 1 (a speed override of 1/(1-l))")
    if var["jitter"] > step / 2:
        r.fail("variation", "jitter", f"{var['jitter']:g} s is more than half the {step:g} s step")

    runs = _numbers_of(r, tables["runs"], "runs", base["runs"])
    if runs["calibrate"] < 1:
        r.fail("runs", "calibrate", "at least one calibration cycle is needed")

    t, d = tables["collision"], base["collision"]
    collision = {**_numbers_of(r, t, "collision", d), "bins": r.numbers(t, "collision", "bins", d["bins"], least=2,
                                                                        low=0.0, high=1e5),
                 "links": r.numbers(t, "collision", "links", d["links"], least=0, integer=True, low=1)}
    if np.any(np.diff(collision["bins"]) <= 0):
        r.fail("collision", "bins", f"{collision['bins']}: force edges (N) must increase")
    if collision["duration"] < step:
        r.fail("collision", "duration", f"{collision['duration']:g} s is shorter than one step ({step:g} s): the "
               "collision might act on no sample")

    t, d = tables["anomaly"], base["anomaly"]
    anomaly = {"payload_factors": r.numbers(t, "anomaly", "payload_factors", d["payload_factors"], low=0.0, high=100.0),
               "misalignment": _low_high(r, t, "anomaly", "misalignment", d["misalignment"], 100.0)}

    artefacts = read_artefacts(r, tables["artefacts"], "artefacts", step)

    poses_data = copy.deepcopy(base["poses"])
    user_poses = r.table(data, None, "poses")
    for robot in user_poses:
        if robot not in robots:
            r.fail("poses", robot, f"poses of {robot!r}, which the spec does not run (robots: {', '.join(robots)})")
        for task, table in r.table(user_poses, "poses", robot).items():
            if task not in TASKS:
                r.fail(f"poses.{robot}", task, f"{task!r} is not a task ({', '.join(TASKS)})")
            r.unknown(r.table(user_poses[robot], f"poses.{robot}", task), f"poses.{robot}.{task}", ("pick", "targets"))
            poses_data.setdefault(robot, {})[task] = table
    poses = {}
    for robot in robots:
        try:
            model = load_robot(robot)
        except (ValueError, RuntimeError, OSError) as exc:
            r.fail(None, "robots", str(exc))
        if model.dh is None:
            r.fail(None, "robots", f"{robot!r} has no DH table (robot.dh): the lever-based detectors need one")
        n = model.n_joints
        for link in collision["links"]:
            if link > n:
                r.fail("collision", "links", f"link {link} is not a link of {robot} (links 1..{n})")
        for joint in artefacts.glitch_joints:
            if joint > n:
                r.fail("artefacts", "glitch_joints", f"joint {joint} is not a joint of {robot} (joints 1..{n})")
        poses[robot] = {}
        for task in tasks:
            section = f"poses.{robot}.{task}"
            table = poses_data.get(robot, {}).get(task)
            if table is None:
                r.fail(f"poses.{robot}", task, "is missing: give [poses.ROBOT.TASK] pick = [...] and "
                       "targets = [[...], ...] (joint positions, rad)")
            pick = np.array(r.numbers(table, section, "pick", None, length=n), float)
            targets = table.get("targets")
            if not isinstance(targets, list) or not targets:
                r.fail(section, "targets", f"is required: a list of joint positions ({n} values each), got {targets!r}")
            for i, target in enumerate(targets):
                if not isinstance(target, list) or len(target) != n:
                    r.fail(section, "targets", f"target {i + 1} must be a list of {n} numbers, got {target!r}")
                for k, v in enumerate(target):
                    r.check_number(section, "targets", v, what=f"target {i + 1}, joint {k + 1}: ")
            targets = np.array(targets, float)
            for key, what, q in (("pick", "", pick), *(("targets", f"target {i + 1}: ", t) for i, t in enumerate(targets))):
                for k in range(n):
                    if not model.lower[k] <= q[k] <= model.upper[k]:
                        r.fail(section, key, f"{what}joint {k + 1} at {q[k]:g} is outside {robot}'s limits "
                               f"[{model.lower[k]:.4g}, {model.upper[k]:.4g}]")
            poses[robot][task] = {"pick": pick, "targets": targets}
    return Spec(name=name, seed=int(seed), robots=tuple(robots), tasks=tuple(tasks), step=float(step), poses=poses,
                source=path, cycle=cycle, detectors=det, variation=var, runs=runs, collision=collision, anomaly=anomaly,
                artefacts=artefacts)


def load_spec(name_or_path: os.PathLike | str | None = None, full: bool = False) -> Spec:
    """A spec file, or a built-in one by name (``default``, ``full``); None: the default (or the
    full one with full=True)."""
    if name_or_path is None:
        name_or_path = "full" if full else "default"
    text, path = read_builtin_or_path(name_or_path, BUILT_IN, "benchmark spec", SpecError)
    return parse_spec(text, str(path))
