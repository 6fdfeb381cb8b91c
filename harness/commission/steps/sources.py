"""Where a commissioning step takes its samples from: a simulated cell (SimulatedCell: the cell's
program co-simulated, harness.commission.steps.from_simulation) or a robot's logs (Recordings:
harness.commission.steps.from_recordings). The steps (harness.commission.steps.pipeline: teach, calibrate,
monitor and replay) take either, and what each source hands them is one of the types here: the
nominal runs calibrate sets thresholds on (NominalRuns), the run monitor or replay reports on
(WatchedRun)."""
from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...fmi.build import build_fmu
from ...fmi.detector_settings import DetectorSettings
from ...fmi.record import RunRecord
from ...model.robots import Robot
from ..logs.recording_layout import Layout
from ..reports.report_contents import FalseAlarmRate
from ..cell.scenario import Scenario

Segment = tuple[float | None, float | None]     # from, to in a recording's own time, s (None: its start, its end)


@dataclass(frozen=True)
class SimulatedCell:
    """The cell its file describes, co-simulated: teach runs its nominal cycle, calibrate its
    calibration cycles (noise, pose and timing variation), monitor the cycle with its anomalies."""
    scenario: Scenario


@dataclass(frozen=True)
class Recordings:
    """A robot's logs of the cell, read through the cell's [recording] table (or layout, a Layout or
    a preset's name): each file one run, or each of its segments (from, to in the file's time, s)
    one run. teach takes them one after the other (default segments: the cell's [recording].teach),
    calibrate each as a nominal run, replay one."""
    scenario: Scenario
    paths: Sequence[os.PathLike | str]
    segments: Sequence[Segment] | None = None
    layout: Layout | str | None = None

    def __post_init__(self) -> None:
        paths = [self.paths] if isinstance(self.paths, (str, os.PathLike)) else list(self.paths)
        object.__setattr__(self, "paths", paths)


Source = SimulatedCell | Recordings


def sample_source(source: Scenario | Source) -> Source:
    """The source a step takes its samples from: a scenario is its simulated cell."""
    return SimulatedCell(source) if isinstance(source, Scenario) else source


def with_scenario(source: Source, scenario: Scenario) -> Source:
    """The source with another scenario of the cell (e.g. the force direction calibrate estimated)."""
    from dataclasses import replace
    return replace(source, scenario=scenario)


@dataclass(frozen=True)
class NominalRuns:
    """A source's nominal runs, as calibrate sets thresholds on them: the detector's record of each
    (the reference loaded, no thresholds), with the settings it ran with and the robot they are of."""
    records: list[RunRecord]
    settings: DetectorSettings          # the detector's (each run's window at the runs' sample step)
    robot: Robot
    sample_step: float                  # s, the runs' (a recording's at the reference's rate)
    variation: tuple[float, float, float] = (0.0, 0.0, 0.0)    # pose, timing, pause (simulated runs)
    method: str = "leave one run out"   # how the false-alarm rate is estimated, as the report says
    recordings: Sequence[os.PathLike | str] | None = None       # the files the runs are of (listed in thresholds.json)
    nominal: dict = field(default_factory=dict)   # logs only: their nominal's verdict, the matcher it sets


@dataclass(frozen=True)
class Watch:
    """What the detector of a monitored or replayed run is given besides the samples: the thresholds
    (the joints', the task force's, a threshold profile as the detector's start value) and the
    false alarms their calibration expects; the scenario with the force direction they were
    calibrated with."""
    scenario: Scenario
    thresholds: np.ndarray
    force_threshold: float
    profiled: dict                      # {"thresholdProfileFile": path}, or {} without a profile
    false_alarms: FalseAlarmRate | None

    def params(self, n_joints: int) -> dict:
        """The detector's start values for the thresholds (and the profile)."""
        from .thresholds_file import threshold_params
        return {**threshold_params(self.thresholds, n_joints, self.force_threshold), **self.profiled}


@dataclass(frozen=True)
class WatchedRun:
    """A monitored or replayed run as its source ran it, for recording.csv and the report: the record,
    the detector's settings, the anomalies or events to score it against (None: none known), its
    title and the unit of its torques."""
    record: RunRecord
    settings: DetectorSettings
    intervals: list | None
    title: str
    unit: str = "N·m"


def absolute_reference(path: os.PathLike | str) -> str:
    """The absolute path of a reference file, as the FMU is given it (a relative one would be taken
    relative to its resources folder); ValueError if there is no such file."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"reference file '{path}' does not exist (run kamdtw teach)")
    return str(path.resolve())


def nominal_scenario(scenario: Scenario) -> Scenario:
    """The scenario without its anomalies."""
    from dataclasses import replace
    return replace(scenario, anomalies=[])


def detector_fmu_for(out_dir: os.PathLike | str) -> Path:
    """The KaMdtwDetector FMU, built in out_dir/fmus."""
    return build_fmu("KaMdtwDetector", Path(out_dir) / "fmus")
