"""kamdtw-fmu: contact-task-aware collision detection (KA-mDTW) as FMI 2.0 Co-Simulation FMUs, with
a harness for virtual commissioning.

The package is laid out by architecture; each layer imports only from the layers before it:

    fmi, model        the FMU files and how to step them; robot descriptions (DH, pinocchio, IK,
                      the robot tables of the built-in arms)
    sim, detect       the robot in co-simulation (servo, programs, master) | the detector offline
                      (lever lengths, matchers, the numpy twin, reference files, the C core)
    tasks             the contact tasks (load manipulation, snap-fit, drilling): programs,
                      anomalies, [task] fields, the detector's defaults for each
    commission        cells as scenario files, recordings, the commissioning pipeline (teach, calibrate,
                      monitor/replay over a simulated cell or a robot's logs), reports,
    benchmarks        packaging for other tools | figures measured against baselines
    cli               the ``kamdtw`` command

The names below are the flat API (``from harness import teach, load_scenario``); they are loaded
on first use, so that ``import harness`` stays cheap.
"""
from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING

from ._lazy import lazy_getattr

try:
    __version__ = version("kamdtw-fmu")
except PackageNotFoundError:        # running from a source tree that was never installed
    __version__ = "0+unknown"

_API = {
    # FMU files and stepping them
    "build": "fmi.build", "build_fmu": "fmi.build", "Fmu": "fmi.driver", "FmuError": "fmi.driver",
    "run_fmu": "fmi.driver", "RunRecord": "fmi.record",
    # robots
    "load_robot": "model.robots", "Robot": "model.robots", "DhChain": "model.dh", "solve_ik": "model.ik",
    "load_urdf": "model.robots", "robot_names": "model.robots", "dh_from_axes": "model.axes_dh",
    "scenario_robot": "commission.cell.robot_table",
    # simulation
    "design_gains": "sim.servo", "point_to_point": "sim.trajectory", "Program": "sim.programs",
    "collision": "sim.anomalies", "cosimulate": "sim.cosim", "RunRecorder": "sim.cosim",
    # contact tasks
    "task": "tasks", "Task": "tasks", "load_manipulation": "tasks.load_manipulation", "snap_fit": "tasks.snap_fit",
    "drilling": "tasks.drilling",
    # detection
    "lever_lengths": "detect.levers", "mdtw": "detect.matching", "ka_mdtw": "detect.matching",
    "dtw": "detect.matching", "Detector": "detect.twin", "run_detector": "detect.twin",
    "StepResult": "detect.step", "read_reference": "detect.reference", "write_reference": "detect.reference",
    "estimate_force": "detect.force_direction", "ForceEstimate": "detect.force_direction",
    "ForceFit": "detect.force_direction", "DetectorSettings": "fmi.detector_settings", "matched": "detect.matched",
    # commissioning
    "load_scenario": "commission.cell.scenario", "parse_scenario": "commission.cell.scenario",
    "Scenario": "commission.cell.scenario", "ScenarioError": "commission.cell.scenario",
    "read_recording": "commission.logs.recording", "read_rtde": "commission.logs.recording_layout",
    "write_recording": "commission.logs.recording", "RecordingError": "commission.logs.recording",
    "teach": "commission.steps.pipeline", "calibrate": "commission.steps.pipeline", "monitor": "commission.steps.pipeline",
    "replay": "commission.steps.pipeline", "read_thresholds": "commission.steps.thresholds_file",
    "Calibration": "commission.steps.thresholds_file", "FalseAlarmRate": "commission.reports.report_contents",
    "Run": "commission.steps.pipeline", "SimulatedCell": "commission.steps.sources", "Recordings": "commission.steps.sources",
    "read_log": "commission.logs.recording_layout", "Layout": "commission.logs.recording_layout",
    "RecordingWarning": "commission.logs.recording_layout", "teach_from_recordings": "commission.steps.pipeline",
    "calibrate_from_recordings": "commission.steps.pipeline", "replay_recording": "commission.steps.pipeline",
    "read_events": "commission.steps.from_recordings", "Replay": "commission.steps.pipeline",
    "package": "commission.steps.export", "export_ssp": "commission.steps.export", "run_demo": "commission.steps.demo",
    "Demo": "commission.steps.demo",
    # identifying a robot's DH table
    "identify_dh": "commission.steps.identify_dh", "Identification": "commission.steps.identify_dh",
    "read_tcp_recording": "commission.steps.identify_dh", "write_robot_table": "commission.steps.identify_dh",
    "check_reference": "commission.steps.reference_check", "review_reference": "commission.steps.reference_check",
    "ReferenceCheck": "commission.steps.reference_check", "JointCheck": "commission.steps.reference_check",
    # identifying a carried payload
    "identify_payload": "model.payload", "PayloadEstimate": "model.payload", "cell_payload": "commission.steps.payload_check",
    "recorded_payload": "commission.steps.payload_check",
    # every step in one go
    "commission_cell": "commission.steps.commission_cell", "Commissioning": "commission.steps.commission_cell",
    "CommissioningStep": "commission.steps.commission_cell",
}

__all__ = ["__version__", *_API]


__getattr__ = lazy_getattr(__name__, _API, globals())


def __dir__() -> list[str]:
    return sorted(__all__)


if TYPE_CHECKING:   # what the lazy names are, for type checkers and editors
    from .commission.steps.reference_check import JointCheck, ReferenceCheck, check_reference, review_reference
    from .commission.steps.commission_cell import Commissioning, CommissioningStep, commission_cell
    from .commission.steps.demo import Demo, run_demo
    from .commission.steps.export import export_ssp, package
    from .commission.steps.identify_dh import Identification, identify_dh, read_tcp_recording, write_robot_table
    from .commission.steps.payload_check import cell_payload, recorded_payload
    from .commission.logs.recording import RecordingError, read_recording, write_recording
    from .commission.cell.robot_table import scenario_robot
    from .commission.steps.from_recordings import read_events
    from .commission.steps.pipeline import (Replay, calibrate_from_recordings, replay, replay_recording,
                                            teach_from_recordings)
    from .commission.logs.recording_layout import Layout, RecordingWarning, read_log, read_rtde
    from .commission.cell.scenario import Scenario, ScenarioError, load_scenario, parse_scenario
    from .commission.reports.report_contents import FalseAlarmRate
    from .commission.steps.pipeline import Run, calibrate, monitor, teach
    from .commission.steps.sources import Recordings, SimulatedCell
    from .commission.steps.thresholds_file import Calibration, read_thresholds
    from .detect.force_direction import ForceEstimate, ForceFit, estimate_force
    from .detect.levers import lever_lengths
    from .detect.matched import matched
    from .detect.matching import dtw, ka_mdtw, mdtw
    from .detect.reference import read_reference, write_reference
    from .detect.step import StepResult
    from .detect.twin import Detector, run_detector
    from .fmi.build import build, build_fmu
    from .fmi.detector_settings import DetectorSettings
    from .fmi.driver import Fmu, FmuError, run_fmu
    from .fmi.record import RunRecord
    from .model.axes_dh import dh_from_axes
    from .model.payload import PayloadEstimate, identify_payload
    from .model.dh import DhChain
    from .model.ik import solve_ik
    from .model.robots import Robot, load_robot, load_urdf, robot_names
    from .sim.anomalies import collision
    from .sim.cosim import RunRecorder, cosimulate
    from .sim.programs import Program
    from .sim.servo import design_gains
    from .sim.trajectory import point_to_point
    from .tasks import Task, task
    from .tasks.drilling import drilling
    from .tasks.load_manipulation import load_manipulation
    from .tasks.snap_fit import snap_fit
