"""Benchmarks: figures measured side by side with a baseline in the same run (ratios, not
absolute times, are what to compare across machines). Nothing here asserts a time.

    kamdtw bench robot      RobotDynamics FMU against a pinocchio ABA loop
"""
from __future__ import annotations

import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


def _repeat(fn, repeats: int) -> list[float]:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return times


def _row(label: str, seconds_simulated: float, times: list[float]) -> dict:
    med = statistics.median(times)
    spread = (max(times) - min(times)) / med if med > 0 else 0.0
    return {"label": label, "median_s": med, "spread": spread, "realtime": seconds_simulated / med}


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def bench_robot(robot_name: str = "vp6242", simulated: float = 5.0, repeats: int = 7) -> list[dict]:
    """Real-time factors of the RobotDynamics FMU (internal step 1 ms) and of pinocchio's ABA in a
    Python loop integrating the same arm at 1 ms (semi-implicit Euler, joint PD servo)."""
    import pinocchio as pin

    from .build import build_fmu
    from .fmu import Fmu
    from .robots import load_robot
    from .servo import design_gains

    robot = load_robot(robot_name)
    gains, _ = design_gains(robot)
    params = robot.fmu_parameters(gains)
    n = robot.n_joints
    target = np.linspace(0.3, -0.3, n)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        fmu_path = build_fmu("RobotDynamics", tmp)

        # One instance per figure, created outside the timing: only fmi2DoStep (and the master's
        # set calls) are timed; each repeat simulates the next `simulated` seconds.
        for comm, label in ((0.1, "RobotDynamics FMU, doStep 0.1 s (100 internal steps of 1 ms)"),
                            (0.008, "RobotDynamics FMU driven by fmpy at 8 ms (Python master included)")):
            with Fmu(fmu_path, start_values=params) as fmu:
                steps = int(round(simulated / comm))

                def run():
                    for s in range(steps):
                        fmu.set({f"joint[{k + 1}].qRef": float(target[k] * np.sin(s / steps * np.pi))
                                 for k in range(n)})
                        fmu.do_step(comm)
                rows.append(_row(label, simulated, _repeat(run, repeats)))

    model = pin.Model(robot.model)
    model.armature = robot.drive.armature.copy()
    data = model.createData()
    kp, kd = gains["kp"], gains["kd"]

    def pinocchio_loop():
        q, v = np.zeros(n), np.zeros(n)
        for s in range(int(round(simulated / 1e-3))):
            tau = pin.rnea(model, data, q, np.zeros(n), np.zeros(n)) + kp * (target - q) - kd * v
            a = pin.aba(model, data, q, v, tau)
            v += 1e-3 * a
            q += 1e-3 * v

    def pinocchio_aba_only():
        q, v, tau = np.zeros(n), np.zeros(n), np.zeros(n)
        for s in range(int(round(simulated / 1e-3))):
            a = pin.aba(model, data, q, v, tau)
            v += 1e-3 * a
            q += 1e-3 * v

    rows.append(_row("pinocchio: Python loop of aba + Euler at 1 ms (no servo)", simulated,
                     _repeat(pinocchio_aba_only, repeats)))
    rows.append(_row("pinocchio: Python loop of rnea gravity + PD + aba + Euler at 1 ms", simulated,
                     _repeat(pinocchio_loop, repeats)))
    return rows


def print_rows(title: str, rows: list[dict], baseline: int) -> None:
    print(f"{title}\nmachine: {machine()}")
    base = rows[baseline]["median_s"]
    width = max(len(r["label"]) for r in rows)
    print(f"{'':{width}}  {'median s':>9}  {'spread':>7}  {'x real time':>11}  {'x baseline':>10}")
    for r in rows:
        print(f"{r['label']:{width}}  {r['median_s']:9.4f}  {100 * r['spread']:6.1f}%  {r['realtime']:11.0f}  "
              f"{base / r['median_s']:10.2f}")


def main_robot(robot: str = "vp6242", repeats: int = 7) -> None:
    rows = bench_robot(robot, repeats=repeats)
    print_rows(f"RobotDynamics ({robot}, 6 joints, 1 ms internal step): 5 s of motion", rows, baseline=2)
