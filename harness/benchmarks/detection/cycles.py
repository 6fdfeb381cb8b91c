"""Which cycles a benchmark runs, and each cycle generated from the spec and its run index alone: a
numpy Generator from SeedSequence((spec seed, run index)) draws its variation and its anomaly, so
a cycle is the same on any worker, in any order."""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from ...sim.anomalies import collision
from ...sim.cosim import Manipulator
from ...sim.programs import Program
from ...tasks import task
from .spec import Spec

ROLES_UNSCORED = ("reference", "calibrate")


@dataclass(frozen=True)
class Run:
    """One run of a benchmark: which cell (robot, task) and role, and its place among them."""
    index: int          # global, the seed of everything random in the cycle
    robot: str
    task: str
    role: str           # reference | calibrate | nominal | an anomaly class
    ordinal: int        # index among the cell's runs of this role (spreads force bins and variation levels)


@dataclass
class Cycle:
    """A run's cycle: its program, the robot FMU's overrides and steps, its variation levels and its
    anomaly (where, how strong; the manipulators that inject a collision into the co-simulation)."""
    run: Run
    program: Program
    robot_overrides: dict
    step_sizes: np.ndarray | None
    pose_level: float
    timing_level: float
    anomaly: tuple | None = None        # (first sample, last sample) where the anomaly acts
    force: float = 0.0                  # N, collisions
    location: str = ""                  # "link k" or "tcp", collisions
    notes: dict = field(default_factory=dict)
    manipulators: tuple[Manipulator, ...] = ()


def plan(spec: Spec) -> list[Run]:
    """Every run of the benchmark, in index order: per cell its reference cycle, its calibration
    cycles, then the scored ones."""
    runs = []
    for robot, task_name in spec.cells():
        roles = [("reference", 1), ("calibrate", spec.runs["calibrate"]), ("nominal", spec.runs["nominal"]),
                 ("collision", spec.runs["collision"])]
        roles += [(kind, spec.runs[kind]) for kind in task(task_name).anomalies]
        for role, count in roles:
            for k in range(count):
                runs.append(Run(len(runs), robot, task_name, role, k))
    return runs


def rng_of(spec: Spec, run: Run) -> np.random.Generator:
    """The run's own generator: the same for the same spec seed and run index, wherever it runs."""
    return np.random.default_rng(np.random.SeedSequence((spec.seed, run.index)))


def _levels(spec: Spec, run: Run, rng) -> tuple[float, float]:
    """Variation levels: none for the reference, every combination in turn for the scored nominal
    cycles (so that false alarms can be read against each), drawn at random otherwise."""
    pose, timing = spec.variation["pose"], spec.variation["timing"]
    if run.role == "reference":
        return 0.0, 0.0
    if run.role == "nominal":
        return float(pose[run.ordinal % len(pose)]), float(timing[(run.ordinal // len(pose)) % len(timing)])
    return float(pose[rng.integers(len(pose))]), float(timing[rng.integers(len(timing))])


def phase_samples(program: Program, start: float, end: float) -> tuple[int, int]:
    """First and last sample of a phase given in program time."""
    inside = np.flatnonzero((program.t > start) & (program.t <= end))
    return (int(inside[0]), int(inside[-1])) if len(inside) else (0, -1)


def with_pause(program: Program, at: int, samples: int) -> Program:
    """The program standing still for `samples` more samples at sample `at` (the arm at rest there):
    the sample is repeated, and everything after it comes later."""
    repeat = np.r_[np.arange(at + 1), np.full(samples, at), np.arange(at + 1, len(program.t))]
    step = program.t[0]
    shift = samples * step
    t = step * np.arange(1, len(repeat) + 1)
    qd, qdd = program.qd[repeat], program.qdd[repeat]
    qd[at + 1:at + 1 + samples] = 0.0
    qdd[at + 1:at + 1 + samples] = 0.0
    events = {name: values[repeat] for name, values in program.events.items()}
    cut = program.t[at]
    phases = [(s + shift, e + shift, label) if s >= cut else (s, e, label) for s, e, label in program.phases]
    return Program(t, program.q[repeat], qd, qdd, events, phases)


def generate(spec: Spec, run: Run, n_joints: int, tool_point: ArrayLike, link_points: Sequence[ArrayLike],
             lower: ArrayLike, upper: ArrayLike) -> Cycle:
    """The cycle of a run: the program with its variation and anomaly, and what the robot FMU
    needs beyond the cell's parameters (noise, seed, payload mass)."""
    rng = rng_of(spec, run)
    var, c = spec.variation, spec.cycle
    pose_level, timing_level = _levels(spec, run, rng)
    poses = spec.poses[run.robot][run.task]
    targets = poses["targets"] + rng.uniform(-pose_level, pose_level, poses["targets"].shape)
    targets = np.clip(targets, lower, upper)
    speed = rng.uniform(1 - timing_level, 1 + timing_level)
    dwell_factor = rng.uniform(1 - timing_level, 1 + timing_level)
    move_time, dwell = c["move_time"] / speed, c["dwell"] * dwell_factor
    noise = float(rng.uniform(*var["noise"])) if run.role != "reference" else float(np.mean(var["noise"]))
    overrides = {"noise.torque": noise, "noise.seed": int(rng.integers(1, 2 ** 31 - 1)),
                 "payload.mass": float(c["payload_mass"])}
    cycles = len(targets)
    factors, missing, which = np.ones(cycles), set(), int(rng.integers(cycles))
    if run.role == "misalignment":
        factors[which] = rng.uniform(*spec.anomaly["misalignment"])
    elif run.role == "missing-part":
        missing.add(which + 1)
    kind = task(run.task)
    program = kind.program(poses["pick"], targets, spec.step, move_time, dwell, kind.settings_from(c), factors, missing)
    notes = {"speed": speed, "dwell_factor": dwell_factor, "noise": noise}
    if timing_level > 0 and rng.uniform() < var["pause_probability"]:
        at_rest = np.flatnonzero(np.all(program.qd == 0.0, axis=1))
        in_phase = np.zeros(len(program.t), bool)
        for start, end, _ in program.phases:
            in_phase |= (program.t > start - c["dwell"]) & (program.t <= end + c["dwell"])
        candidates = at_rest[~in_phase[at_rest]]
        if len(candidates):
            samples = int(round(rng.uniform(0.0, var["pause"]) / spec.step))
            program = with_pause(program, int(candidates[rng.integers(len(candidates))]), samples)
            notes["pause_s"] = samples * spec.step
    anomaly, force, location = None, 0.0, ""
    manipulators: tuple[Manipulator, ...] = ()
    task_phases = list(program.phases)
    if run.role == "collision":
        bins = spec.collision["bins"]
        b = run.ordinal % (len(bins) - 1)
        force = float(rng.uniform(bins[b], bins[b + 1]))
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        links = spec.collision["links"]      # each a link of every robot of the spec (parse_spec checks)
        # links 1..n, or n + 1: the TCP; or one of the spec's links
        where = int(links[rng.integers(len(links))]) - 1 if links else int(rng.integers(n_joints + 1))
        link, point = (n_joints, tool_point) if where == n_joints else (where + 1, link_points[where])
        location = "tcp" if where == n_joints else f"link {where + 1}"
        duration = spec.collision["duration"]
        total = program.t[-1]
        time = float(rng.uniform(0.05 * total, 0.95 * total - duration))
        manipulators = (collision(time, duration, force * direction, link, point),)
        anomaly = phase_samples(program, time, time + duration)
    elif run.role in ("missing-part", "misalignment"):
        start, end, _ = task_phases[which]
        anomaly = phase_samples(program, start, end)
    elif run.role == "wrong-payload":
        factor = float(spec.anomaly["payload_factors"][rng.integers(len(spec.anomaly["payload_factors"]))])
        overrides["payload.mass"] = factor * c["payload_mass"]
        spans = [phase_samples(program, s, e) for s, e, _ in task_phases]
        anomaly = (spans[0][0], spans[-1][1])
        notes["payload_factor"] = factor
    steps = None
    if var["jitter"] > 0:
        steps = np.clip(spec.step + var["jitter"] * rng.normal(size=len(program.t)), spec.step / 4, 2 * spec.step)
    return Cycle(run, program, overrides, steps, pose_level, timing_level, anomaly, force, location, notes, manipulators)


def task_phases(program: Program) -> list[tuple[int, int, str]]:
    """The task's contact phases in samples, with their kind (label without its number)."""
    out = []
    for start, end, label in program.phases:
        if label.startswith("collision"):
            continue
        first, last = phase_samples(program, start, end)
        out.append((first, last, label.rsplit(" ", 1)[0] if label[-1].isdigit() else label))
    return out
