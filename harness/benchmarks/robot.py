"""`kamdtw bench robot`: the RobotDynamics FMU against a pinocchio ABA loop, in the same run. Nothing
here asserts a time."""
from __future__ import annotations

import tempfile

import numpy as np

from .stats import interleaved, machine, median_spread


def _row(label: str, seconds_simulated: float, times: list[float]) -> dict:
    med, spread = median_spread(times)
    return {"label": label, "median_s": med, "spread": spread, "realtime": seconds_simulated / med}


def bench_robot(robot_name: str = "vp6242", simulated: float = 5.0, repeats: int = 15) -> list[dict]:
    """Real-time factors of the RobotDynamics FMU (internal step 1 ms) and of pinocchio's ABA in a
    Python loop integrating the same arm at 1 ms (semi-implicit Euler, joint PD servo)."""
    import pinocchio as pin

    from ..fmi.build import build_fmu
    from ..fmi.driver import Fmu
    from ..model.robots import load_robot
    from ..sim.servo import design_gains

    robot = load_robot(robot_name)
    gains, _ = design_gains(robot)
    params = robot.fmu_parameters(gains)
    n = robot.n_joints
    target = np.linspace(0.3, -0.3, n)
    model = pin.Model(robot.model)
    model.armature = robot.drive.armature.copy()
    data = model.createData()
    kp, kd = gains["kp"], gains["kd"]

    def pinocchio_loop():
        q, v = np.zeros(n), np.zeros(n)
        for _s in range(int(round(simulated / 1e-3))):
            tau = pin.rnea(model, data, q, np.zeros(n), np.zeros(n)) + kp * (target - q) - kd * v
            a = pin.aba(model, data, q, v, tau)
            v += 1e-3 * a
            q += 1e-3 * v

    def pinocchio_aba_only():
        q, v, tau = np.zeros(n), np.zeros(n), np.zeros(n)
        for _s in range(int(round(simulated / 1e-3))):
            a = pin.aba(model, data, q, v, tau)
            v += 1e-3 * a
            q += 1e-3 * v

    def fmu_run(fmu, comm):
        """The FMU through fmpy's FMU2Slave, as a lean master calls it (value references looked up once)."""
        steps = int(round(simulated / comm))
        vrs = [fmu.variables[f"joint[{k + 1}].qRef"].valueReference for k in range(n)]
        references = [list(target * np.sin(s / steps * np.pi)) for s in range(steps)]

        def run():
            for s in range(steps):
                fmu.slave.setReal(vrs, references[s])
                fmu.slave.doStep(fmu.time, comm)
                fmu.time += comm
        return run

    def fmu_run_harness(fmu, comm):
        """The FMU through the harness's Fmu wrapper (names looked up, values converted, each step)."""
        steps = int(round(simulated / comm))

        def run():
            for s in range(steps):
                fmu.set({f"joint[{k + 1}].qRef": float(target[k] * np.sin(s / steps * np.pi)) for k in range(n)})
                fmu.do_step(comm)
        return run

    labels = {"fmu": "RobotDynamics FMU, doStep 0.1 s (100 internal steps of 1 ms)",
              "fmpy": "RobotDynamics FMU at 8 ms, harness master in Python (included)",
              "aba": "pinocchio: Python loop of aba + Euler at 1 ms (no servo)",
              "servo": "pinocchio: Python loop of rnea gravity + PD + aba + Euler at 1 ms"}
    with tempfile.TemporaryDirectory() as tmp:
        fmu_path = build_fmu("RobotDynamics", tmp)
        # One instance per figure, created outside the timing: only fmi2DoStep (and the master's
        # set calls) are timed; each repeat simulates the next `simulated` seconds.
        with Fmu(fmu_path, start_values=params) as coarse, Fmu(fmu_path, start_values=params) as fine:
            times = interleaved({"fmu": fmu_run(coarse, 0.1), "fmpy": fmu_run_harness(fine, 0.008),
                                  "aba": pinocchio_aba_only, "servo": pinocchio_loop}, repeats)
    return [_row(labels[name], simulated, times[name]) for name in labels]


def print_rows(title: str, rows: list[dict], baseline: int) -> None:
    """bench_robot's rows as a table, each against rows[baseline]."""
    print(f"{title}\nmachine: {machine()}")
    base = rows[baseline]["median_s"]
    width = max(len(r["label"]) for r in rows)
    print(f"{'':{width}}  {'median s':>9}  {'spread':>7}  {'x real time':>11}  {'x baseline':>10}")
    for r in rows:
        print(f"{r['label']:{width}}  {r['median_s']:9.4f}  {100 * r['spread']:6.1f}%  {r['realtime']:11.0f}  "
              f"{base / r['median_s']:10.2f}")
    print("spread: interquartile range over the median; the workloads run in turns, so that a slow spell "
          "of the machine falls on all of them")


def main_robot(robot: str = "vp6242", repeats: int = 15) -> None:
    """Measure and print the robot dynamics table."""
    rows = bench_robot(robot, repeats=repeats)
    print_rows(f"RobotDynamics ({robot}, 6 joints, 1 ms internal step): 5 s of motion", rows, baseline=2)
