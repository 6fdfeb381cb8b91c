"""How many calibration runs, and which thresholds: a built-in cell taught as `kamdtw teach` does,
then nominal cycles varied as its calibration varies them (pose and timing variation as given) and
20 N collisions on links 2-4 at random times and directions, each co-simulated once with the
detector FMU in the loop. Calibration is then repeated offline on random subsets of N nominal
cycles, by calibrate's own rules (constant: margin x the highest cost; profile: the threshold
profile of `[calibrate] profile = true`), and scored on the other nominal cycles (false-alarm
cycles) and on the collisions (detected, delay). An alarm is cost > threshold at the sample, the
FMU's rule (tests/test_threshold_profile.py checks the FMU against this recomputation).

    python3 -m harness.studies.calibration_study load-manipulation --nominal 24 --collisions 8 --out DIR
"""
from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..commission.cell.cell_fmus import make_cell, run_cell
from ..commission.cell.scenario_program import build_program, program_targets, varied_timing
from ..commission.cell.scenario import Anomaly, load_scenario
from ..commission.steps.calibration import PROFILE_FLOOR, ProfileRule
from ..commission.steps.pipeline import teach
from ..commission.steps.sources import nominal_scenario

COLLISION_FORCE = 20.0      # N
COLLISION_DURATION = 0.15   # s
GRACE = 0.3                 # s after the collision in which an alarm still counts as its detection


def record(name: str, nominal: int, collisions: int, pose: float, timing: float, out: Path, seed: int = 7) -> dict:
    """Teach the built-in cell `name`, then co-simulate the nominal and collision cycles once."""
    scenario = replace(load_scenario(name), pose_variation=pose, timing_variation=timing, anomalies=[])
    reference = teach(scenario, out)
    cell = make_cell(scenario, out)
    rng = np.random.default_rng(seed)
    places = program_targets(scenario)
    runs, seconds = [], []
    for i in range(nominal + collisions):
        targets = places + rng.uniform(-pose, pose, places.shape)
        timing_i = varied_timing(scenario, rng)
        s = nominal_scenario(scenario)
        window = None
        if i >= nominal:
            program, _ = build_program(s, targets, timing_i)
            link = int(rng.integers(2, 5))
            direction = rng.normal(size=3)
            at = float(rng.uniform(0.05 * program.t[-1], 0.95 * program.t[-1] - COLLISION_DURATION))
            point = tuple(np.asarray(cell.robot.model.inertias[link].lever, float))
            s = replace(s, anomalies=[Anomaly("collision", time=at, duration=COLLISION_DURATION, link=link, point=point,
                                              force=tuple(COLLISION_FORCE * direction / np.linalg.norm(direction)))])
            window = (at, at + COLLISION_DURATION)
        program, anomalies = build_program(s, targets, timing_i)
        t0 = time.perf_counter()
        rec = run_cell(cell, program, anomalies, cell.detector.replace(reference_file=str(reference.resolve())),
                       seed=scenario.seed + 100 + i, label=f"{name} {i + 1}/{nominal + collisions}")
        seconds.append(time.perf_counter() - t0)
        runs.append({"cost": np.column_stack([rec.joints("joint[k].cost"), rec["force.cost"]]),
                     "end": np.column_stack([rec.joints("joint[k].matchEnd"), rec["force.matchEnd"]]).astype(int),
                     "ready": rec["ready"].astype(bool), "time": rec["time"], "collision": window})
    return {"scenario": scenario, "cell": cell, "reference": reference, "runs": runs, "nominal": nominal,
            "seconds_per_run": float(np.median(seconds))}


def _score(limits_of, run: dict, step: float) -> tuple[bool, int]:
    """(alarm anywhere, delay in samples from the collision's start: -1 if not detected)."""
    alarm = run["ready"] & (run["cost"] > limits_of(run)).any(axis=1)
    if run["collision"] is None:
        return bool(alarm.any()), -1
    first = int(np.searchsorted(run["time"], run["collision"][0]))
    last = int(np.searchsorted(run["time"], run["collision"][1] + GRACE))
    hits = np.flatnonzero(alarm[first:last + 1])
    return bool(alarm.any()), int(hits[0]) if len(hits) else -1


def study(recorded: dict, sizes: tuple[int, ...], splits: int = 20, seed: int = 0, spread: float = 0.5,
          floor: float = PROFILE_FLOOR) -> list[dict]:
    """Per calibration size N and rule: false-alarm cycles on the held-out nominal cycles (over
    `splits` random choices of the N), collisions detected and their median delay. spread (in
    windows) and floor: the profile rule's (calibrate's: half a window, PROFILE_FLOOR)."""
    scenario, runs, nominal = recorded["scenario"], recorded["runs"], recorded["nominal"]
    n = recorded["cell"].robot.n_joints
    watched = np.ones(n + 1, bool)
    rng = np.random.default_rng(seed)
    rows = []
    for size in sizes:
        if size >= nominal:
            continue
        counts: dict[str, dict] = {rule: {"fa": 0, "of": 0, "hit": 0, "hits_of": 0, "delays": []}
                                   for rule in ("constant", "profile")}
        for _ in range(splits):
            chosen = rng.choice(nominal, size, replace=False)
            held = [i for i in range(nominal) if i not in set(chosen)]
            calib = [runs[i] for i in chosen]
            costs = [r["cost"][r["ready"]] for r in calib]
            ends = [r["end"][r["ready"]] for r in calib]
            constant = scenario.margin * np.max([c.max(axis=0) for c in costs], axis=0)
            rule = _profile_rule_for(recorded, costs, ends, watched, spread, floor)
            profile = rule.make(range(size))
            limits: dict = {"constant": lambda r, c=constant: c,
                      "profile": lambda r, rule=rule, p=profile: rule.limits_at(p, r["end"])}
            for name, limit_of in limits.items():
                c = counts[name]
                for i in held:
                    c["fa"] += _score(limit_of, runs[i], scenario.step)[0]
                    c["of"] += 1
                for r in runs[nominal:]:
                    _, delay = _score(limit_of, r, scenario.step)
                    c["hit"] += delay >= 0
                    c["hits_of"] += 1
                    if delay >= 0:
                        c["delays"].append(delay)
        for name, c in counts.items():
            rows.append({"task": scenario.task, "runs": size, "rule": name, "fa_cycles": c["fa"], "of": c["of"],
                         "fa_rate": c["fa"] / c["of"], "detected": c["hit"] / max(c["hits_of"], 1),
                         "median_delay": float(np.median(c["delays"])) if c["delays"] else None})
    return rows


def _profile_rule_for(recorded: dict, costs: list, ends: list, watched: np.ndarray, spread: float,
                      floor: float) -> ProfileRule:
    from ..detect.profile import bin_peaks
    from ..detect.reference import read_reference
    length = len(read_reference(recorded["reference"])[0])
    window = recorded["cell"].detector.window
    per_run = [bin_peaks(c, e, np.ones(len(c), bool), length) for c, e in zip(costs, ends)]
    return ProfileRule(per_run, watched, recorded["cell"].robot.n_joints, recorded["scenario"].margin,
                        max(window // 5, 1), int(round(spread * window)), floor)


def load_recorded(name: str, out: Path, nominal: int, pose: float, timing: float) -> dict:
    """What record() kept in out (runs.npz, reference.csv), for other rules offline."""
    from types import SimpleNamespace
    from ..model.robots import load_robot
    from ..commission.cell.cell_fmus import detector_settings
    scenario = replace(load_scenario(name), pose_variation=pose, timing_variation=timing, anomalies=[])
    saved = np.load(out / "runs.npz")
    count = len([k for k in saved.files if k.startswith("cost")])
    runs = [{"cost": saved[f"cost{i}"], "end": saved[f"end{i}"].astype(int), "ready": saved[f"ready{i}"].astype(bool),
             "time": saved[f"time{i}"], "collision": tuple(saved[f"collision{i}"]) if saved[f"collision{i}"].size else None}
            for i in range(count)]
    robot = load_robot(scenario.robot)
    cell = SimpleNamespace(robot=robot, detector=detector_settings(scenario, robot))
    return {"scenario": scenario, "cell": cell, "reference": out / "reference.csv", "runs": runs, "nominal": nominal}


def main(argv: list[str] | None = None) -> None:
    """The command line: record one built-in cell (or, with --saved, take what a recording kept),
    print the study's rows as JSON lines."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("scenario")
    p.add_argument("--nominal", type=int, default=24)
    p.add_argument("--collisions", type=int, default=8)
    p.add_argument("--pose", type=float, default=0.15)
    p.add_argument("--timing", type=float, default=0.1)
    p.add_argument("--sizes", default="3,5,10,15,20")
    p.add_argument("--spread", type=float, default=0.5, help="the profile's spread, in windows")
    p.add_argument("--floor", type=float, default=PROFILE_FLOOR, help="the profile's floor, a fraction of the constant")
    p.add_argument("--saved", action="store_true", help="study the runs kept in --out instead of recording")
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if a.saved:
        recorded = load_recorded(a.scenario, a.out, a.nominal, a.pose, a.timing)
    else:
        recorded = record(a.scenario, a.nominal, a.collisions, a.pose, a.timing, a.out)
        # every run's channels (the joints', then the task force's), kept for other rules offline
        np.savez_compressed(a.out / "runs.npz", **{f"{key}{i}": np.asarray(r[key] if r[key] is not None else [], float)
                                                   for i, r in enumerate(recorded["runs"])
                                                   for key in ("cost", "end", "ready", "time", "collision")})
        print(json.dumps({"scenario": a.scenario, "seconds_per_run": recorded["seconds_per_run"],
                          "record_seconds": time.perf_counter() - t0}), flush=True)
    for row in study(recorded, tuple(int(x) for x in a.sizes.split(",")), spread=a.spread, floor=a.floor):
        print(json.dumps({**row, "spread": a.spread, "floor": a.floor}), flush=True)


if __name__ == "__main__":
    main()
