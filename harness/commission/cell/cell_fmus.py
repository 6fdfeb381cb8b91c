"""A cell ready to run: its robot, servo gains, both FMUs' parameters and files, and how one program
runs on it (co-simulation with the scenario's timing jitter, noise seed and nominal model)."""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike
from tqdm import tqdm

from ...fmi.build import build_fmu
from ...detect.cell_detector import cell_detector_settings
from ...fmi.detector_settings import DetectorSettings
from ...fmi.record import RunRecord
from ...fmi.variables import ROBOT
from ...model.robots import Robot
from ...sim.anomalies import Anomalies
from ...sim.cosim import cosimulate
from ...sim.programs import Program
from ...sim.servo import design_gains
from ...tasks import task
from .robot_table import scenario_robot
from .scenario import DETECTOR_DEFAULTS, Scenario, task_force, window_samples


@dataclass
class Cell:
    """A scenario's cell: its robot, the robot FMU's start values, the detector's settings and both FMUs' files."""
    scenario: Scenario
    robot: Robot
    robot_params: dict
    detector: DetectorSettings
    robot_fmu: Path
    detector_fmu: Path


def make_cell(scenario: Scenario, work_dir: os.PathLike | str) -> Cell:
    """The scenario's cell, its servo designed (ValueError if a joint's loop is unstable) and both
    FMUs built in work_dir/fmus."""
    robot, robot_params, det_params = cell_parameters(scenario)
    fmus = Path(work_dir) / "fmus"
    return Cell(scenario, robot, robot_params, det_params, build_fmu("RobotDynamics", fmus),
                build_fmu("KaMdtwDetector", fmus))


def cell_parameters(scenario: Scenario) -> tuple[Robot, dict, DetectorSettings]:
    """The scenario's robot, the robot FMU's start values and the detector's settings, as make_cell
    gives them to every run (its servo designed: ValueError if a joint's loop is unstable)."""
    robot = scenario_robot(scenario)
    gains, loops = design_gains(robot, step=0.001)
    unstable = [k + 1 for k, loop in enumerate(loops) if not loop.stable]
    if unstable:
        raise ValueError(f"servo design for {robot.name}: joints {unstable} are not stable")
    return robot, robot_parameters(scenario, robot, gains, seed=scenario.seed), detector_settings(scenario, robot)


def run_robot_parameters(robot_params: dict, program: Program, overrides: dict | None = None,
                         seed: int | None = None) -> dict:
    """The robot's start values of one run of program (run_cell's): the cell's, with the parameters
    the program's anomalies change (overrides), the run's noise seed and the program's first pose
    as joint[k].q0, so that the robot starts where the program does."""
    params = {**robot_params, **(overrides or {})}
    if seed is not None:
        params["noise.seed"] = int(seed)
    params.update(dict(zip(ROBOT.joint_names("q0", program.q.shape[1]), map(float, program.q[0]))))
    return params


def robot_parameters(scenario: Scenario, robot: Robot, gains: dict, seed: int | None = None) -> dict:
    """RobotDynamics' start values for the cell: the arm, its servo, the scenario's payload and noise."""
    extra = {**scenario.payload_parameters(), "noise.torque": scenario.noise}
    if seed is not None:
        extra["noise.seed"] = seed
    return robot.fmu_parameters(gains, **extra)


def detector_settings(scenario: Scenario, robot: Robot, sample_step: float | None = None) -> DetectorSettings:
    """KaMdtwDetector's settings for the cell, built here and only here: the arm's DH table, the
    scenario's [detector] settings (the file's, the defaults of DETECTOR_DEFAULTS and of its task,
    scenario.task_force) and the tool point, by harness.detect.cell_detector.cell_detector_settings
    (the force direction in the DH table's frames, the payload levers' inputs). sample_step: the
    step of the samples the detector sees (a recording's), where it is not the cell's: a window
    given as a duration is that many samples at it, and the payload levers' estimates of qd, qdd
    assume it (the cell's step where the two agree to rounding). The tool point is
    [detector].tool if the file gives one; for a load task it is otherwise the payload's centre of
    mass, where the load's weight acts (the flange would give every lever the wrong arm); for a
    tool-frame task the robot's TCP, with the DH table's tool orientation either way."""
    d = {**DETECTOR_DEFAULTS, **scenario.detector}
    force, frame, force_mode = task_force(scenario.task, scenario.detector)
    # a step within rounding of the cell's is the cell's (a log of the cell's own run, whose median
    # of time differences is off by rounding, runs as the cell does)
    near = sample_step is not None and abs(float(sample_step) - scenario.step) <= 1e-9 * scenario.step
    step = scenario.step if sample_step is None or near else float(sample_step)
    seconds = getattr(scenario, "window_seconds", None)
    tool = scenario.detector.get("tool")
    if tool is None:
        tool = task(scenario.task).tool_point(robot, scenario.payload_com)
    return cell_detector_settings(robot, force=force, force_frame=frame, tool=tool, sample_step=step,
                                  window=window_samples(seconds, step) if seconds else int(d["window"]),
                                  method=d["method"], lever_min=float(d["lever_min"]), lever_mode=d["lever_mode"],
                                  force_mode=force_mode, deviation_filter=d["deviation_filter"],
                                  payload=(scenario.payload_mass, scenario.payload_com, scenario.payload_inertia),
                                  force_channel=d["force_channel"])


# Progress bars of the runs: None shows them on a terminal only (tqdm's own choice), False never
# (kamdtw --quiet), True always.
progress_bars: bool | None = None


def _progress(label: str):
    """A progress(done, total) callback drawing a tqdm bar on stderr."""
    bar = None

    def show(done: int, total: int):
        nonlocal bar
        if bar is None:
            bar = tqdm(total=total, desc=label, unit="step", file=sys.stderr, dynamic_ncols=True,
                       disable=None if progress_bars is None else not progress_bars)
        bar.update(done - bar.n)
        if done >= total:
            bar.close()
    return show


def _steps(scenario: Scenario, n: int, seed: int):
    if scenario.jitter <= 0:
        return None
    rng = np.random.default_rng(seed)
    return np.clip(scenario.step + scenario.jitter * rng.normal(size=n), scenario.step / 4, 2 * scenario.step)


def run_cell(cell: Cell, program: Program, anomalies: Anomalies | None = None, detector: DetectorSettings | None = None,
             teach: ArrayLike | None = None, seed: int | None = None, label: str = "run") -> RunRecord:
    """One program co-simulated on the cell (cosimulate's record): the anomalies' parameters add to
    the robot's start values, their manipulators inject them; detector: the detector's settings for
    this run (default the cell's, e.g. with its reference file or thresholds); seed (default: the
    scenario's) seeds the noise and the step jitter; label names the progress bar."""
    seed = cell.scenario.seed if seed is None else seed
    anomalies = anomalies or Anomalies()
    robot_params = run_robot_parameters(cell.robot_params, program, anomalies.parameters, seed)
    detector = cell.detector if detector is None else detector
    return cosimulate(cell.robot_fmu, cell.detector_fmu, program, robot_params, detector.to_params(),
                      teach=teach, nominal=cell.scenario.nominal,
                      step_sizes=_steps(cell.scenario, len(program.t), seed), seed=seed, progress=_progress(label),
                      manipulators=anomalies.manipulators)
