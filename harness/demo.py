"""The built-in demo cell: a Denso VP-6242 doing load manipulation (the paper's section 4.1).

One pick position, six place positions; a 2 kg load is carried from pick to place. The
RobotDynamics FMU runs the cell (servo, payload, sensor noise) and feeds the KaMdtwDetector FMU at
the VP-6242's 8 ms b-CAP cycle. The detector is taught one cycle, its thresholds are calibrated on
nominal cycles with noise and varied place poses, and it then monitors a cycle with other place
positions (no alarm expected) and one with a collision (alarm expected).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .build import build_fmu
from .cosim import cosimulate
from .programs import load_manipulation, with_collision
from .robots import load_robot
from .servo import design_gains

STEP = 0.008             # b-CAP cycle of the VP-6242 controller
PICK = np.array([0.0, 0.9, 0.6, 0.0, 0.9, 0.0])
# Four places with the pick's tool orientation at other reaches, two with other orientations.
PLACES = np.array([[0.9, 0.7, 0.9, 0.0, 0.8, 0.0], [0.9, 1.0, 0.3, 0.0, 1.2, 0.0],
                   [-0.8, 0.6, 1.1, 0.0, 0.6, 0.0], [-0.8, 0.8, 0.7, 0.0, 0.8, 0.0],
                   [0.5, 0.9, 0.5, 0.9, 0.7, 0.3], [-0.4, 0.7, 0.8, -0.8, 1.0, -0.4]])
COLLISION = {"time": 3.3, "duration": 0.25, "force": (60.0, 0.0, 0.0), "link": 3, "point": (0.0, 0.0, 0.1)}


def run_demo(out_dir: Path = Path("kamdtw-demo"), seed: int = 1, window: int = 50, margin: float = 1.5) -> dict:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    robot_fmu, detector_fmu = build_fmu("RobotDynamics", out_dir), build_fmu("KaMdtwDetector", out_dir)
    robot = load_robot("vp6242")
    gains, loops = design_gains(robot, step=0.001)
    robot_params = robot.fmu_parameters(gains, **{"payload.mass": 2.0, "noise.torque": 0.05})
    det_params = {**robot.dh_parameters(), "window": window, "lever.min": 0.02,
                  "force.x": 0.0, "force.y": 0.0, "force.z": -1.0}
    print(f"FMUs: {robot_fmu}, {detector_fmu}")
    print(f"servo: phase margins {min(l.phase_margin_deg for l in loops):.0f}..{max(l.phase_margin_deg for l in loops):.0f} deg, "
          f"crossover {np.median([l.crossover_hz for l in loops]):.0f} Hz")

    reference = (out_dir / "reference.csv").resolve()
    taught_program = load_manipulation(PICK, PLACES, STEP)
    taught = cosimulate(robot_fmu, detector_fmu, taught_program, robot_params,
                        {**det_params, "referenceOutputFile": str(reference)},
                        teach=np.ones(len(taught_program.t), bool), seed=seed)
    print(f"teach: {int(taught['referenceLength'][-1])} samples ({taught_program.t[-1]:.1f} s) -> {reference}")
    det_params["referenceFile"] = str(reference)

    # Joints whose lever stays near zero (joint 1 about the vertical) cannot see the load.
    usable = np.median(taught["lever"], axis=0) > 0.05
    rng = np.random.default_rng(seed + 100)
    costs = []
    for run in range(3):
        varied = load_manipulation(PICK, PLACES + rng.uniform(-0.05, 0.05, PLACES.shape), STEP)
        out = cosimulate(robot_fmu, detector_fmu, varied, robot_params, det_params, seed=seed + 10 + run)
        costs.append(out["cost"][out["ready"]].max(axis=0))
    threshold = np.where(usable, margin * np.max(costs, axis=0), 0.0)
    print("calibrate: thresholds " + ", ".join(f"J{k + 1} {v:.2f}" if v > 0 else f"J{k + 1} off"
                                               for k, v in enumerate(threshold)))
    det_params.update({f"joint[{k + 1}].threshold": float(threshold[k]) for k in range(6)})

    results = {}
    other = load_manipulation(PICK, PLACES + rng.uniform(-0.05, 0.05, PLACES.shape), STEP)
    out = cosimulate(robot_fmu, detector_fmu, other, robot_params, det_params, seed=seed + 20)
    results["other places"] = out
    print(f"monitor, other place positions: {int(out['anyAlarm'].sum())} alarm samples")
    hit = COLLISION
    collided = with_collision(load_manipulation(PICK, PLACES, STEP), hit["time"], hit["duration"], hit["force"],
                              hit["link"], hit["point"])
    out = cosimulate(robot_fmu, detector_fmu, collided, robot_params, det_params, seed=seed + 30)
    results["collision"] = out
    alarms = np.flatnonzero(out["anyAlarm"] & (out["time"] > hit["time"]))
    label = f"collision of {np.linalg.norm(hit['force']):.0f} N on link {hit['link']} at t = {hit['time']} s"
    if len(alarms):
        delay = out["time"][alarms[0]] - hit["time"]
        joints = [k + 1 for k in range(6) if out["alarm"][alarms[0], k]]
        print(f"monitor, {label}: alarm after {delay * 1000:.0f} ms on joints {joints}")
    else:
        print(f"monitor, {label}: NOT detected")
    report = out_dir / "summary.txt"
    with open(report, "w") as fh:
        fh.write("kamdtw demo: VP-6242 load manipulation, RobotDynamics -> KaMdtwDetector at 8 ms\n")
        fh.write(f"thresholds: {threshold.round(3).tolist()}\n")
        for name, res in results.items():
            fh.write(f"{name}: alarm samples {int(res['anyAlarm'].sum())}, max cost per joint "
                     f"{res['cost'].max(axis=0).round(3).tolist()}\n")
    print(f"report: {report}")
    return {"threshold": threshold, "taught": taught, **results}
