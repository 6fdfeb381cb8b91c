"""The built-in demo cell: a Denso VP-6242 doing load manipulation (the paper's section 4.1).

One pick position, six place positions; a 2 kg load is carried from pick to place. The joint
torque deviations the detector sees are those of the load's weight, J_v(q)^T m g, plus sensor
noise. The detector FMU is taught one cycle, its thresholds are calibrated on nominal cycles with
noise and varied place poses, and it then monitors a cycle with other place positions (no alarm
expected) and one with a collision (alarm expected).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .build import build_fmu
from .detector import run_detector
from .kinematics import DhChain, joint_axes
from .reference import write_reference

PI = math.pi
VP6242 = DhChain(a=(0, 0.210, -0.075, 0, 0, 0), alpha=(PI / 2, 0, -PI / 2, PI / 2, -PI / 2, 0),
                 d=(0.280, 0, 0, 0.210, 0, 0.070), offset=(0, PI / 2, -PI, 0, 0, 0), name="Denso VP-6242")
STEP = 0.008             # b-CAP cycle of the VP-6242 controller
MOVE_TIME = 0.8          # s per point-to-point move
PICK = np.array([0.0, 0.9, 0.6, 0.0, 0.9, 0.0])
# Four places with the pick's tool orientation at other reaches, two with other orientations.
PLACES = np.array([[0.9, 0.7, 0.9, 0.0, 0.8, 0.0], [0.9, 1.0, 0.3, 0.0, 1.2, 0.0],
                   [-0.8, 0.6, 1.1, 0.0, 0.6, 0.0], [-0.8, 0.8, 0.7, 0.0, 0.8, 0.0],
                   [0.5, 0.9, 0.5, 0.9, 0.7, 0.3], [-0.4, 0.7, 0.8, -0.8, 1.0, -0.4]])


@dataclass
class Cycle:
    q: np.ndarray            # (N, 6) rad
    deviation: np.ndarray    # (N, 6) N.m
    carrying: np.ndarray     # (N,) bool


def quintic(t):
    """Smooth 0 -> 1 profile with zero velocity and acceleration at both ends."""
    return 10 * t ** 3 - 15 * t ** 4 + 6 * t ** 5


def make_cycle(places=PLACES, mass=2.0, noise=0.02, seed=0, collision=None) -> Cycle:
    """Joint trajectory pick -> place_1 -> pick -> ... -> place_6 -> pick and its deviations.

    collision: (time s, duration s, force N in the base frame at the TCP) or None."""
    rng = np.random.default_rng(seed)
    n = int(round(MOVE_TIME / STEP))
    s = quintic(np.arange(n) / n)
    q, carrying = [], []
    for place in places:
        for start, goal, loaded in ((PICK, place, True), (place, PICK, False)):
            q.append(start + np.outer(s, goal - start))
            carrying.append(np.full(n, loaded))
    q, carrying = np.vstack(q), np.concatenate(carrying)
    weight = np.array([0.0, 0.0, -9.81 * mass])
    deviation = np.empty_like(q)
    t = STEP * np.arange(len(q))
    for i, qi in enumerate(q):
        dirs, points, T = joint_axes(VP6242, qi)
        force = weight * carrying[i]
        if collision is not None and collision[0] <= t[i] < collision[0] + collision[1]:
            force = force + np.asarray(collision[2])
        deviation[i] = np.einsum("ij,ij->i", dirs, np.cross(T[:3, 3] - points, force))
    return Cycle(q, deviation + noise * rng.normal(size=deviation.shape), carrying)


def run_demo(out_dir: Path = Path("kamdtw-demo"), seed: int = 1, window: int = 50, margin: float = 1.5) -> dict:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fmu = build_fmu("KaMdtwDetector", out_dir)
    params = {"window": window, "lever.min": 0.02, **VP6242.detector_parameters()}
    print(f"detector FMU: {fmu}")

    taught = make_cycle(seed=seed)
    reference = write_reference(out_dir / "reference.csv", taught.q, taught.deviation,
                                comment="VP-6242 load manipulation, 2 kg, built-in demo cell")
    params["referenceFile"] = str(reference.resolve())
    print(f"teach: {len(taught.q)} samples ({len(taught.q) * STEP:.1f} s) -> {reference}")

    # Joints whose lever stays near zero (joint 1 about the vertical) cannot see the load.
    lever = np.array([np.abs(np.einsum("ij,ij->i", d, np.cross(T[:3, 3] - p, [0, 0, -1.0])))
                      for d, p, T in (joint_axes(VP6242, qi) for qi in taught.q)])
    usable = np.median(lever, axis=0) > 0.05
    rng = np.random.default_rng(seed + 100)
    costs = []
    for run in range(3):
        varied = PLACES + rng.uniform(-0.05, 0.05, PLACES.shape)
        cycle = make_cycle(varied, seed=seed + 10 + run)
        out = run_detector(fmu, cycle.q, cycle.deviation, parameters=params, step_size=STEP)
        costs.append(out["cost"][out["ready"].astype(bool), :6].max(axis=0))
    threshold = np.where(usable, margin * np.max(costs, axis=0), 0.0)
    print("calibrate: thresholds " + ", ".join(f"J{k + 1} {v:.2f}" if v > 0 else f"J{k + 1} off"
                                               for k, v in enumerate(threshold)))
    params.update({f"joint[{k + 1}].threshold": float(threshold[k]) for k in range(6)})

    results = {}
    other = make_cycle(PLACES + rng.uniform(-0.05, 0.05, PLACES.shape), seed=seed + 20)
    out = run_detector(fmu, other.q, other.deviation, parameters=params, step_size=STEP)
    results["other places"] = out
    print(f"monitor, other place positions: {int(out['anyAlarm'].sum())} alarm samples")
    hit_time = 3.3
    collided = make_cycle(PLACES, seed=seed + 30, collision=(hit_time, 0.25, (60.0, 0.0, 0.0)))
    out = run_detector(fmu, collided.q, collided.deviation, parameters=params, step_size=STEP)
    results["collision"] = out
    alarms = np.flatnonzero(out["anyAlarm"])
    first = alarms[alarms * STEP >= hit_time - STEP]
    if len(first):
        delay = (first[0] + 1) * STEP - hit_time
        joints = [k + 1 for k in range(6) if out["alarm"][first[0], k]]
        print(f"monitor, collision of 60 N at t = {hit_time} s: alarm after {delay * 1000:.0f} ms on joints {joints}")
    else:
        print(f"monitor, collision of 60 N at t = {hit_time} s: NOT detected")
    report = out_dir / "summary.txt"
    with open(report, "w") as fh:
        fh.write("kamdtw demo: VP-6242 load manipulation\n")
        fh.write(f"thresholds: {threshold.tolist()}\n")
        for name, res in results.items():
            fh.write(f"{name}: alarm samples {int(res['anyAlarm'].sum())}, max cost per joint "
                     f"{res['cost'][:, :6].max(axis=0).round(3).tolist()}\n")
    print(f"report: {report}")
    return {"threshold": threshold, **results}
