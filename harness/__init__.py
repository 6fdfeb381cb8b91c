"""kamdtw-fmu: contact-task-aware collision detection (KA-mDTW) as FMI 2.0 Co-Simulation FMUs, with
a harness for virtual commissioning.

The package is laid out by architecture; each layer imports only from the layers before it:

    fmi, model        the FMU files and how to step them; robot descriptions (DH, pinocchio, IK,
                      the robot tables of the built-in arms)
    sim, detect       the robot in co-simulation (servo, programs, master) | the detector offline
                      (lever lengths, matchers, the numpy twin, reference files, the C core)
    tasks             the contact tasks (load manipulation, snap-fit, drilling): programs,
                      anomalies, [task] fields, the detector's defaults for each
    commission        cells as scenario files, recordings, teach/calibrate/monitor/replay, reports,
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
    "scenario_robot": "commission.robot_table",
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
    "load_scenario": "commission.scenario", "parse_scenario": "commission.scenario",
    "Scenario": "commission.scenario", "ScenarioError": "commission.scenario",
    "read_recording": "commission.recording", "read_rtde": "commission.recording_layout",
    "write_recording": "commission.recording", "RecordingError": "commission.recording",
    "teach": "commission.workflow", "calibrate": "commission.workflow", "monitor": "commission.workflow",
    "replay": "commission.from_recordings", "read_thresholds": "commission.workflow",
    "Calibration": "commission.workflow", "FalseAlarmRate": "commission.report_contents", "Run": "commission.workflow",
    "read_log": "commission.recording_layout", "Layout": "commission.recording_layout",
    "RecordingWarning": "commission.recording_layout", "teach_from_recordings": "commission.from_recordings",
    "calibrate_from_recordings": "commission.from_recordings", "replay_recording": "commission.from_recordings",
    "read_events": "commission.from_recordings", "Replay": "commission.from_recordings",
    "package": "commission.export", "export_ssp": "commission.export", "run_demo": "commission.demo",
    "Demo": "commission.demo",
    # identifying a robot's DH table
    "identify_dh": "commission.identify", "Identification": "commission.identify",
    "read_tcp_recording": "commission.identify", "write_robot_table": "commission.identify",
    "check_reference": "commission.check", "review_reference": "commission.check",
    "ReferenceCheck": "commission.check", "JointCheck": "commission.check",
    # identifying a carried payload
    "identify_payload": "model.payload", "PayloadEstimate": "model.payload", "cell_payload": "commission.payload_check",
    "recorded_payload": "commission.payload_check",
    # every step in one go
    "commission_cell": "commission.guided", "Commissioning": "commission.guided",
    "CommissioningStep": "commission.guided",
}

__all__ = ["__version__", *_API]


__getattr__ = lazy_getattr(__name__, _API, globals())


def __dir__() -> list[str]:
    return sorted(__all__)


if TYPE_CHECKING:   # what the lazy names are, for type checkers and editors
    from .commission.check import JointCheck, ReferenceCheck, check_reference, review_reference
    from .commission.guided import Commissioning, CommissioningStep, commission_cell
    from .commission.demo import Demo, run_demo
    from .commission.export import export_ssp, package
    from .commission.identify import Identification, identify_dh, read_tcp_recording, write_robot_table
    from .commission.payload_check import cell_payload, recorded_payload
    from .commission.recording import RecordingError, read_recording, write_recording
    from .commission.robot_table import scenario_robot
    from .commission.from_recordings import (Replay, calibrate_from_recordings, read_events, replay, replay_recording,
                                             teach_from_recordings)
    from .commission.recording_layout import Layout, RecordingWarning, read_log, read_rtde
    from .commission.scenario import Scenario, ScenarioError, load_scenario, parse_scenario
    from .commission.report_contents import FalseAlarmRate
    from .commission.workflow import Calibration, Run, calibrate, monitor, read_thresholds, teach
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
