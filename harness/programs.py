"""Robot programs of the built-in cells (after the paper's section 4): joint-space pick-and-place
with a payload, and anomalies to inject into a program."""
from __future__ import annotations

import numpy as np

from .cosim import Program
from .trajectory import point_to_point


def load_manipulation(pick, places, step: float = 0.008, move_time: float = 0.8, dwell: float = 0.16,
                      home=None) -> Program:
    """Home -> (pick -> place_i) for every place -> home. The payload is attached from the end of
    the dwell at the pick to the end of the dwell at the place."""
    pick = np.asarray(pick, float)
    places = np.atleast_2d(np.asarray(places, float))
    home = pick if home is None else np.asarray(home, float)
    waypoints = [home]
    for place in places:
        waypoints += [pick, place]
    waypoints.append(home)
    traj = point_to_point(waypoints, move_time, step, dwell=dwell)
    attached = np.zeros(len(traj.t), bool)
    phases = []
    segment = move_time + dwell
    for i in range(len(places)):
        grip = (1 + 2 * i) * segment              # end of the dwell at the pick
        release = grip + segment                  # end of the dwell at the place
        attached |= (traj.t > grip) & (traj.t <= release)
        phases.append((grip, release, f"carry to place {i + 1}"))
    return Program(traj.t, traj.q, traj.qd, traj.qdd, {"payload.attached": attached}, phases)


def with_collision(program: Program, time: float, duration: float, force, link: int, point=(0.0, 0.0, 0.0)) -> Program:
    """The program with a collision: a base-frame force on a link (at a point in its frame)."""
    hit = (program.t > time) & (program.t <= time + duration)
    events = dict(program.events)
    events["collision.link"] = np.where(hit, int(link), 0)
    for i, axis in enumerate("xyz"):
        events[f"collision.force.{axis}"] = np.where(hit, float(force[i]), 0.0)
        events[f"collision.point.{axis}"] = np.full(len(program.t), float(point[i]))
    return Program(program.t, program.q, program.qd, program.qdd, events,
                   program.phases + [(time, time + duration, f"collision on link {link}")])


SNAP_TIME = 0.7     # s of one insertion: ramp, snap, settle, bottoming spike, release


def snap_profile(t, peak: float, factor: float = 1.0) -> np.ndarray:
    """Insertion force over t in [0, SNAP_TIME): a ramp to the peak while the part is pushed in, a
    drop when it snaps, a bottoming spike, then release. factor > 1 is a misaligned insertion: more
    force, and the snap comes later."""
    ramp = 0.35 * max(factor, 1.0) ** 0.5
    ramp = min(ramp, 0.5)
    f = np.zeros_like(t)
    f = np.where(t < ramp, peak * factor * t / ramp, f)
    f = np.where((t >= ramp) & (t < ramp + 0.02), peak * factor * (1 - 0.8 * (t - ramp) / 0.02), f)
    f = np.where((t >= ramp + 0.02) & (t < ramp + 0.12), 0.2 * peak * factor, f)
    f = np.where((t >= ramp + 0.12) & (t < ramp + 0.16), 1.5 * peak * factor, f)
    return f


def snap_fit(pick, poses, peak: float, step: float = 0.008, move_time: float = 0.8, dwell: float = 0.3,
             factors=None, missing=()) -> Program:
    """Home -> each insertion pose -> home; at each pose the robot stands still while it inserts a
    part: a tool-frame force (along -z on the robot) of the snap profile."""
    poses = np.atleast_2d(np.asarray(poses, float))
    factors = np.ones(len(poses)) if factors is None else np.asarray(factors, float)
    waypoints = [np.asarray(pick, float), *poses, np.asarray(pick, float)]
    hold = SNAP_TIME + dwell
    traj = point_to_point(waypoints, move_time, step, dwell=hold)
    force = np.zeros(len(traj.t))
    phases = []
    for i in range(len(poses)):
        start = (i + 1) * move_time + i * hold + dwell / 2
        inside = (traj.t > start) & (traj.t <= start + SNAP_TIME)
        if i + 1 not in missing:
            force[inside] = snap_profile(traj.t[inside] - start, peak, factors[i])
        phases.append((start, start + SNAP_TIME, f"insertion {i + 1}"))
    return Program(traj.t, traj.q, traj.qd, traj.qdd, {"force.tool.z": -force}, phases)


def build_program(scenario, targets=None) -> tuple[Program, dict]:
    """The scenario's program (targets replace its places/poses, e.g. varied ones) with its
    anomalies, and the robot parameters the anomalies change."""
    targets = scenario.targets if targets is None else np.asarray(targets, float)
    overrides = {}
    if scenario.task == "load-manipulation":
        program = load_manipulation(scenario.pick, targets, scenario.step, scenario.move_time, scenario.dwell)
    else:
        factors = np.ones(len(targets))
        missing = set()
        for a in scenario.anomalies:
            if a.kind == "misalignment":
                factors[a.cycle - 1] = a.factor
            elif a.kind == "missing-part":
                missing.add(a.cycle)
        program = snap_fit(scenario.pick, targets, scenario.insertion_force, scenario.step, scenario.move_time,
                           scenario.dwell, factors, missing)
    for a in scenario.anomalies:
        if a.kind == "collision":
            program = with_collision(program, a.time, a.duration, a.force, a.link, a.point)
        elif a.kind == "wrong-payload":
            overrides["payload.mass"] = a.mass
        elif a.kind == "missing-part" and scenario.task == "load-manipulation":
            grip, release, label = program.phases[a.cycle - 1]
            attached = program.events["payload.attached"].copy()
            attached[(program.t > grip) & (program.t <= release)] = False
            program = Program(program.t, program.q, program.qd, program.qdd,
                              {**program.events, "payload.attached": attached},
                              program.phases + [(grip, release, f"missing part in cycle {a.cycle}")])
    return program, overrides


def anomaly_intervals(scenario, program: Program) -> list[tuple[float, float, str]]:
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
