"""A scenario's program: its task (load manipulation or snap-fit), the anomalies injected into its
run (harness.sim.anomalies), and where those anomalies act (for scoring and reports)."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..sim.anomalies import Anomalies, collision, missing_payload
from ..sim.programs import SNAP_TIME, Program, load_manipulation, snap_fit

if TYPE_CHECKING:
    from .scenario import Scenario


def program_duration(scenario: Scenario) -> float:
    """How long the scenario's program lasts, s (its last sample is within a step of it), known
    without building it: home -> (pick -> place) per place -> home, or pick -> poses -> pick, each
    move followed by a dwell (at a pose: the insertion and the dwell)."""
    cycles = len(scenario.targets)
    move = scenario.move_time / scenario.speed
    if scenario.task == "load-manipulation":
        return (2 * cycles + 1) * (move + scenario.dwell)
    return (cycles + 1) * (move + SNAP_TIME + scenario.dwell)


def moves_of(scenario: Scenario, targets: ArrayLike | None = None) -> int:
    """How many point-to-point moves the scenario's program makes."""
    cycles = len(scenario.targets if targets is None else targets)
    return 2 * cycles + 1 if scenario.task == "load-manipulation" else cycles + 1


def varied_timing(scenario: Scenario, rng: np.random.Generator,
                  targets: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Move times and dwells as a cell varies them: each move's time and each dwell by up to
    +-timing_variation (a speed override per move), and at each visit of the pick an extra wait of up
    to `pause` s (a part that comes late)."""
    moves = moves_of(scenario, targets)
    v = scenario.timing_variation
    move_times = scenario.move_time / scenario.speed * rng.uniform(1 - v, 1 + v, moves)
    dwells = scenario.dwell * rng.uniform(1 - v, 1 + v, moves)
    if scenario.pause > 0 and scenario.task == "load-manipulation":
        dwells[0::2] += rng.uniform(0.0, scenario.pause, len(dwells[0::2]))   # stops at the pick (and home)
    return move_times, dwells


def build_program(scenario: Scenario, targets: ArrayLike | None = None,
                  timing: tuple[ArrayLike, ArrayLike] | None = None) -> tuple[Program, Anomalies]:
    """The scenario's program (targets replace its places/poses, e.g. varied ones; timing = (move
    times, dwells) per move replaces its even timing), and what its anomalies do to the run: the
    robot parameters they change and the manipulators that inject them (a snap-fit's misaligned
    or missing part is in the program's insertion force)."""
    if scenario.targets is None and targets is None:
        raise ValueError(f"{scenario.source or scenario.name}: this cell has no [task], so it has no program to "
                         "simulate: teach and calibrate it from recordings (give --recording)")
    targets = scenario.targets if targets is None else np.asarray(targets, float)
    move_times, dwells = (scenario.move_time / scenario.speed, scenario.dwell) if timing is None else timing
    overrides = {}
    manipulators = []
    if scenario.task == "load-manipulation":
        program = load_manipulation(scenario.pick, targets, scenario.step, move_times, dwells)
    else:
        factors = np.ones(len(targets))
        missing = set()
        for a in scenario.anomalies:
            if a.kind == "misalignment":
                factors[a.cycle - 1] = a.factor
            elif a.kind == "missing-part":
                missing.add(a.cycle)
        program = snap_fit(scenario.pick, targets, scenario.insertion_force, scenario.step, move_times,
                           dwells, factors, missing)
    for a in scenario.anomalies:
        if a.kind == "collision":
            manipulators.append(collision(a.time, a.duration, a.force, a.link, a.point))
        elif a.kind == "wrong-payload":
            overrides["payload.mass"] = a.mass
        elif a.kind == "missing-part" and scenario.task == "load-manipulation":
            grip, release, _ = program.phases[a.cycle - 1]
            manipulators.append(missing_payload(grip, release, f"missing part in cycle {a.cycle}"))
    return program, Anomalies(overrides, tuple(manipulators))


def anomaly_intervals(scenario: Scenario, program: Program) -> list[tuple[float, float, str]]:
    """Where the scenario's anomalies act, for reports (detection delay, false alarms)."""
    out = []
    for a in scenario.anomalies:
        if a.kind == "collision":
            out.append((a.time, a.time + a.duration, f"collision on link {a.link}"))
        elif a.kind in ("missing-part", "misalignment"):
            start, end, _ = program.phases[a.cycle - 1]
            out.append((start, end, f"{a.kind} in cycle {a.cycle}"))
        elif a.kind == "wrong-payload":
            carries = [p for p in program.phases if p[2].startswith("carry")]
            out += [(s, e, f"wrong payload ({a.mass} kg)") for s, e, _ in carries]
    return out
