"""A scenario's program: its task (harness.tasks) with its cycles' anomalies, what the other anomalies
do to its run (harness.sim.anomalies: a collision injected by the co-simulation master, a wrong
payload's mass), and where the anomalies act (for scoring and reports)."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..sim.anomalies import Anomalies, OneAtATime, collision
from ..sim.programs import Program
from ..tasks import task

if TYPE_CHECKING:
    from .scenario import Scenario


def program_targets(scenario: Scenario, targets: ArrayLike | None = None) -> np.ndarray:
    """The places (or insertion poses) a program visits: targets where given, else the scenario's;
    ValueError for a cell without a [task], which has no program to simulate."""
    if targets is not None:
        return np.asarray(targets, float)
    if scenario.targets is None:
        raise ValueError(f"{scenario.source or scenario.name}: this cell has no [task], so it has no program to "
                         "simulate: teach and calibrate it from recordings (give --recording)")
    return scenario.targets


def program_duration(scenario: Scenario) -> float:
    """How long the scenario's program lasts, s (its last sample is within a step of it), known
    without building it: each move followed by its stop (the dwell, and the task's work there)."""
    return task(scenario.task).duration(len(program_targets(scenario)), scenario.move_time / scenario.speed, scenario.dwell,
                                        scenario.task_settings)


def moves_of(scenario: Scenario, targets: ArrayLike | None = None) -> int:
    """How many point-to-point moves the scenario's program makes."""
    return task(scenario.task).moves(len(program_targets(scenario, targets)))


def varied_timing(scenario: Scenario, rng: np.random.Generator,
                  targets: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Move times and dwells as a cell varies them: each move's time and each dwell by up to
    +-timing_variation (a speed override per move), and at each stop where the task waits for a
    part an extra wait of up to `pause` s (a part that comes late)."""
    moves = moves_of(scenario, targets)
    v = scenario.timing_variation
    move_times = scenario.move_time / scenario.speed * rng.uniform(1 - v, 1 + v, moves)
    dwells = scenario.dwell * rng.uniform(1 - v, 1 + v, moves)
    stops = task(scenario.task).part_stops
    if scenario.pause > 0 and stops is not None:
        dwells[stops] += rng.uniform(0.0, scenario.pause, len(dwells[stops]))
    return move_times, dwells


def build_program(scenario: Scenario, targets: ArrayLike | None = None,
                  timing: tuple[ArrayLike, ArrayLike] | None = None) -> tuple[Program, Anomalies]:
    """The scenario's program (targets replace its places/poses, e.g. varied ones; timing = (move
    times, dwells) per move replaces its even timing) with its cycles' anomalies (a missing or
    misaligned part), and what its other anomalies do to the run: the robot parameters they change
    (a wrong payload's mass) and the manipulators that inject them (a collision)."""
    targets = program_targets(scenario, targets)
    move_times, dwells = (scenario.move_time / scenario.speed, scenario.dwell) if timing is None else timing
    factors, missing = np.ones(len(targets)), set()
    for a in scenario.anomalies:
        if a.kind == "misalignment":
            factors[a.cycle - 1] = a.factor
        elif a.kind == "missing-part":
            missing.add(a.cycle)
    program = task(scenario.task).program(scenario.pick, targets, scenario.step, move_times, dwells,
                                          scenario.task_settings, factors, missing)
    overrides = {}
    collisions = []
    for a in scenario.anomalies:
        if a.kind == "collision":
            collisions.append(collision(a.time, a.duration, a.force, a.link, a.point))
        elif a.kind == "wrong-payload":
            overrides["payload.mass"] = a.mass
    return program, Anomalies(overrides, (OneAtATime(tuple(collisions)),) if collisions else ())


def anomaly_intervals(scenario: Scenario, program: Program) -> list[tuple[float, float, str]]:
    """Where the scenario's anomalies act, for reports (detection delay, false alarms): a cycle's
    anomaly in its phase (the task's phases come first, one per cycle), a wrong payload in every one."""
    out = []
    for a in scenario.anomalies:
        if a.kind == "collision":
            out.append((a.time, a.time + a.duration, f"collision on link {a.link}"))
        elif a.kind in ("missing-part", "misalignment"):
            start, end, _ = program.phases[a.cycle - 1]
            out.append((start, end, f"{a.kind} in cycle {a.cycle}"))
        elif a.kind == "wrong-payload":
            out += [(s, e, f"wrong payload ({a.mass} kg)") for s, e, _ in program.phases[:len(program_targets(scenario))]]
    return out
