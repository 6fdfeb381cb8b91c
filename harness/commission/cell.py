"""A cell ready to run: its robot, servo gains, both FMUs' parameters and files, and how one program
runs on it (co-simulation with the scenario's timing jitter, noise seed and nominal model)."""
from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..fmi.build import build_fmu
from ..model.robots import load_robot
from ..sim.cosim import cosimulate
from ..sim.servo import design_gains
from .scenario import Scenario


@dataclass
class Cell:
    scenario: Scenario
    robot: object
    robot_params: dict
    detector_params: dict
    robot_fmu: Path
    detector_fmu: Path


def make_cell(scenario: Scenario, work_dir) -> Cell:
    work_dir = Path(work_dir)
    robot = load_robot(scenario.robot)
    gains, loops = design_gains(robot, step=0.001)
    unstable = [k + 1 for k, loop in enumerate(loops) if not loop.stable]
    if unstable:
        raise ValueError(f"servo design for {robot.name}: joints {unstable} are not stable")
    robot_params = robot.fmu_parameters(gains, **{"payload.mass": scenario.payload_mass, "noise.torque": scenario.noise,
                                                  "noise.seed": scenario.seed})
    det_params = {**robot.dh_parameters(), **scenario.detector_parameters()}
    fmus = work_dir / "fmus"
    return Cell(scenario, robot, robot_params, det_params, build_fmu("RobotDynamics", fmus),
                build_fmu("KaMdtwDetector", fmus))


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


def run_cell(cell: Cell, program, overrides=None, det_extra=None, teach=None, seed=None, label="run"):
    seed = cell.scenario.seed if seed is None else seed
    return cosimulate(cell.robot_fmu, cell.detector_fmu, program, {**cell.robot_params, **(overrides or {})},
                      {**cell.detector_params, **(det_extra or {})}, teach=teach, nominal=cell.scenario.nominal,
                      step_sizes=_steps(cell.scenario, len(program.t), seed), seed=seed, progress=_progress(label))
