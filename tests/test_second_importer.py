"""Both FMUs in a second, independent FMI importer (fmi-sim, a Rust FMI 2.0 master from crates.io):
every output equals, bit for bit, what the harness's fmpy-based master gets from the same inputs.

Inputs are written so that no master's input convention can change them: each sample is held
constant from t - h/4 to t + h/4 around its communication point, so linear interpolation or
sample-and-hold at a slightly drifted time returns exactly that sample."""
import csv
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from harness.fmi.driver import run_fmu
from harness.model.robots import load_robot
from harness.sim.servo import design_gains

H = 0.008


def fmi_sim() -> str:
    exe = shutil.which("fmi-sim") or str(Path.home() / ".cargo" / "bin" / "fmi-sim")
    if not os.access(exe, os.X_OK):
        pytest.fail("fmi-sim is not installed: run .ci/install-tools (cargo install fmi-sim)")
    return exe


def write_held(path, inputs: dict, n: int, step: float = H):
    names = list(inputs)
    with open(path, "w") as fh:
        fh.write("time," + ",".join(names) + "\n")
        for i in range(n):
            row = ",".join(str(int(inputs[k][i])) if inputs[k].dtype == bool else repr(float(inputs[k][i])) for k in names)
            for t in (max(0.0, i * step - step / 4), i * step + step / 4):
                fh.write(f"{t!r},{row}\n")


def compare(tmp_path, fmu, inputs, start_values, n):
    write_held(tmp_path / "in.csv", inputs, n)
    init = [arg for name, value in start_values.items() for arg in ("--init-values", f"{name}={value}")]
    result = subprocess.run([fmi_sim(), "--model", str(fmu), "-i", str(tmp_path / "in.csv"), "-o", str(tmp_path / "out.csv"),
                             "co-simulation", "--step", repr(H), "-n", "0", "-f", repr(n * H), *init],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    rows = list(csv.reader(open(tmp_path / "out.csv")))
    header, rows = rows[0], rows[2:]                       # row 1 is the initial state at t = 0
    outputs = [name for name in header if name != "time"]
    ours = run_fmu(fmu, inputs, outputs, start_values=start_values, step_size=H)
    assert len(rows) == n
    for name in outputs:
        column = header.index(name)
        theirs = np.array([float(r[column]) if r[column] not in ("true", "false") else float(r[column] == "true")
                           for r in rows])
        np.testing.assert_array_equal(theirs, ours[name].astype(float), err_msg=name)
    return outputs


def test_detector_identical_in_fmi_sim(tmp_path, detector_fmu):
    n = 150
    t = np.arange(n) * H
    rng = np.random.default_rng(0)
    inputs = {}
    for k in range(1, 7):
        inputs[f"joint[{k}].q"] = 0.4 * np.sin(t * (k + 1))
        inputs[f"joint[{k}].tau"] = np.cos(t * 3 * k) + 0.01 * rng.normal(size=n)
        inputs[f"joint[{k}].tauNominal"] = 0.1 * np.sin(t * k)
    inputs["teach"] = np.arange(n) < 80
    outputs = compare(tmp_path, detector_fmu, inputs, {"window": 20, "joint[2].threshold": 5.0, "method": 0}, n)
    assert "joint[2].cost" in outputs and "alarm" in outputs


def test_robot_identical_in_fmi_sim(tmp_path, robot_fmu_path):
    robot = load_robot("vp6242")
    gains, _ = design_gains(robot)
    n = 200
    t = np.arange(n) * H
    inputs = {f"joint[{k}].qRef": 0.3 * np.sin(2 * t + k) * (1 - np.exp(-5 * t)) for k in range(1, 7)}
    inputs["payload.attached"] = (t > 0.4) & (t < 1.2)
    inputs["force.tool.z"] = np.where((t > 0.6) & (t < 0.8), 15.0, 0.0)
    inputs["collision.link"] = np.where((t > 1.3) & (t < 1.4), 3, 0)
    inputs["collision.force.x"] = np.full(n, 40.0)
    start = {"noise.torque": 0.05, "noise.seed": 3, "payload.mass": 2.0}
    start.update({f"joint[{k}].kp": repr(float(gains["kp"][k - 1])) for k in range(1, 7)})
    outputs = compare(tmp_path, robot_fmu_path, {k: np.asarray(v) for k, v in inputs.items()}, start, n)
    assert "joint[2].tau" in outputs and "tcp.z" in outputs
