"""The commissioning pipeline, step by step (each a ``kamdtw`` subcommand), each step taking its
samples from a source (harness.commission.steps.sources): a simulated cell (a Scenario, or
SimulatedCell) or a robot's logs (Recordings, with ``--recording`` and ``--from/--to``):

teach            the reference: the simulated nominal cycle's, or the recordings' (one after the other)
check-reference  the reference judged for the detector (harness.commission.steps.reference_check)
calibrate        thresholds from nominal runs (simulated cycles with noise and pose and timing
                 variation, or recordings) by one rule (harness.commission.steps.calibration) ->
                 thresholds.json (harness.commission.steps.thresholds_file), the false-alarm estimate
monitor, replay  the detector on a run (the scenario with its anomalies in the loop, or a recording
                 fed through it) -> recording.csv and the report
package          a detector FMU carrying the reference and thresholds (harness.commission.steps.export)

A source hands each step its samples (simulated: harness.commission.steps.from_simulation; recordings:
harness.commission.steps.from_recordings); what is done with them is here, once for both.
"""
from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ..reports import report
from ...detect.matched import matched
from ...detect.profile import profile_limits, read_profile
from ...detect.reference import read_reference_samples
from ...fmi.files import replacing_folder
from ...fmi.record import FORCE_THRESHOLD_NOW, THRESHOLD_NOW, RunRecord
from ...fmi.detector_settings import DetectorSettings
from .calibration import calibrated_thresholds, calibration_channels, with_estimated_force, with_recommended_lever_min
from .from_recordings import check_run_count, nominal_recordings, prepared_replay, teach_recordings
from ..cell.scenario_program import program_targets
from ..logs.recording import write_recording
from ..logs.recording_layout import Layout
from ..reports.report import ReportFiles
from ..reports.report_contents import FalseAlarmRate
from ..cell.scenario import Scenario
from .sources import Recordings, Segment, Source, Watch, WatchedRun, absolute_reference, sample_source, with_scenario
from .thresholds_file import (Calibration, calibrated_false_alarms, check_calibrated_on, file_sha256, profile_params,
                              split_thresholds, with_calibrated_force)
from .from_simulation import MONITOR_SEED_OFFSET, monitored_cycle, nominal_cycles, teach_cell


@dataclass(frozen=True)
class Run:
    """A monitored or replayed run: its record (what recording.csv holds) and the report written of it."""
    recording: RunRecord        # one row per step: monitor's co-simulation, replay's detector run
    report: ReportFiles


@dataclass(frozen=True)
class Replay:
    """A replayed recording: its run (signals, report) and, per known event, whether it was
    detected, how late and on which channels; the alarms outside every event are false alarms
    (without events: every alarm, which the report then calls alarms)."""
    run: Run
    events: list          # dicts: label, start, end, detected, delay (s), joints, force (the task force's channel)
    false_alarm_samples: int
    recording_csv: Path


def teach(source: Scenario | Source, out_dir: os.PathLike | str) -> Path:
    """out_dir/reference.csv, taught from the source: a simulated cell's nominal cycle with teach on
    (the detector FMU writes it; workflow.teach_cell, TeachError where it did not), or nominal
    recordings, each one (or each of its segments) after the other (from_recordings.teach_recordings).
    Its header comment states the sample step and the signal unit."""
    source = sample_source(source)
    if isinstance(source, Recordings):
        return teach_recordings(source, out_dir)
    return teach_cell(source.scenario, out_dir)


def teach_from_recordings(scenario: Scenario, recordings: Sequence[os.PathLike | str], out_dir: os.PathLike | str,
                          segments: Sequence[Segment] | None = None, layout: Layout | str | None = None) -> Path:
    """teach from recordings (segments: from, to in the file's time, s; default the cell's
    [recording].teach): teach(Recordings(scenario, recordings, segments, layout), out_dir)."""
    return teach(Recordings(scenario, recordings, segments, layout), out_dir)


def calibrate(source: Scenario | Source, reference: os.PathLike | str, out_dir: os.PathLike | str,
              estimate_force: bool = False) -> Calibration:
    """Thresholds from the source's nominal runs, by the one calibration rule
    (calibration.calibrated_thresholds): margin times the highest cost seen per channel, joints
    that cannot see the force off (the reference check's recommendation, harness.commission.steps.reference_check),
    a threshold profile too with [calibrate] profile = true; the expected false-alarm rate
    estimated by leaving each run out in turn, with its 95 % upper bound. The runs: a simulated
    cell's scenario.calibrate_runs cycles with noise, varied poses and timing
    (from_simulation.nominal_cycles), or nominal recordings, each (or each of its segments) one run, at
    least 2 (from_recordings.nominal_recordings). estimate_force: the detector takes the force
    direction and frame the reference shows (reference_check.estimated_direction) instead of the scenario's;
    thresholds.json records the direction either way, and monitor, replay, package and export-ssp
    take an estimated one from it. Where the cell file sets no [detector] lever_min, the detector takes
    the one the reference check recommends (calibration.with_recommended_lever_min); thresholds.json
    states the lever.min calibrated with and where it came from, and monitor, replay, package and
    export-ssp take it back where the cell file sets none. Written to out_dir/thresholds.json (which names the reference
    and its SHA-256, the window and the sample step the thresholds hold for, and the recordings
    calibrated on) and, with a profile, out_dir/threshold-profile.csv."""
    source = sample_source(source)
    if isinstance(source, Recordings):
        check_run_count(source)
    else:
        program_targets(source.scenario)            # ValueError for a cell without a [task]
    out_dir = Path(out_dir)
    digest = file_sha256(absolute_reference(reference))      # the reference as the runs read it
    scenario, lever_min = with_recommended_lever_min(with_estimated_force(source.scenario, reference, estimate_force),
                                                     reference)
    source = with_scenario(source, scenario)
    runs = nominal_recordings(source, reference, out_dir) if isinstance(source, Recordings) else \
        nominal_cycles(source, reference, out_dir)
    channels = [calibration_channels(record, runs.settings) for record in runs.records]
    return calibrated_thresholds(source.scenario, runs.robot, runs.settings, reference, digest,
                                 [costs for costs, _ in channels], [ends for _, ends in channels], out_dir,
                                 estimate_force, runs.sample_step, runs.variation, runs.method, runs.recordings,
                                 runs.nominal, lever_min)


def calibrate_from_recordings(scenario: Scenario, reference: os.PathLike | str, recordings: Sequence[os.PathLike | str],
                              out_dir: os.PathLike | str, layout: Layout | str | None = None,
                              estimate_force: bool = False, segments: Sequence[Segment] | None = None) -> Calibration:
    """calibrate on nominal recordings (each one run, or each of their segments):
    calibrate(Recordings(scenario, recordings, segments, layout), reference, out_dir, estimate_force)."""
    return calibrate(Recordings(scenario, recordings, segments, layout), reference, out_dir, estimate_force)


def watch_with(scenario: Scenario, reference: os.PathLike | str, thresholds: ArrayLike | Calibration,
               force_threshold: float = 0.0, profile: os.PathLike | str | None = None,
               false_alarms: FalseAlarmRate | None = None) -> Watch:
    """What a run's detector watches with (sources.Watch): thresholds the joints' (and force_threshold
    the task force's, profile a threshold profile file), or a Calibration, which holds them (and the
    force direction, where calibrate estimated it: the scenario takes it); a Calibration of another
    reference is refused (thresholds_file.check_calibrated_on). false_alarms: what the thresholds'
    calibration expects, for the report's verdict (default: a Calibration's)."""
    check_calibrated_on(thresholds, reference)
    false_alarms = calibrated_false_alarms(thresholds, false_alarms)
    scenario = with_calibrated_force(scenario, thresholds)
    profiled = profile_params(thresholds, profile)
    joints, force_threshold = split_thresholds(thresholds, force_threshold)
    return Watch(scenario, joints, force_threshold, profiled, false_alarms)


def watched_run(out_dir: os.PathLike | str, reference: os.PathLike | str, watch: Watch,
                run: Callable[[Path], WatchedRun]) -> tuple[WatchedRun, ReportFiles]:
    """A source's run (run: the run in the folder it is given), written to out_dir whole (run_folder):
    recording.csv with the thresholds in force at each sample (with_profile_thresholds) and the
    report; the run and the report as written in out_dir."""
    out_dir = Path(out_dir)
    with run_folder(out_dir) as folder:
        done = run(folder)
        rec, settings = done.record, done.settings
        with_profile_thresholds(rec, watch.thresholds, watch.profiled, watch.force_threshold)
        write_recording(folder / "recording.csv", rec)
        paths = report.write_report(folder, rec, watch.thresholds, done.intervals, done.title,
                                    reference_view(settings, reference), settings.window,
                                    watch.force_threshold if settings.has_force_channel else None,
                                    unit=done.unit, parameters=settings.to_params(), false_alarms=watch.false_alarms)
    return done, paths.moved_to(out_dir)


def monitor(source: Scenario | Source, reference: os.PathLike | str, thresholds: ArrayLike | Calibration,
            out_dir: os.PathLike | str, targets: ArrayLike | None = None, title: str | None = None,
            seed_offset: int = MONITOR_SEED_OFFSET, force_threshold: float = 0.0,
            profile: os.PathLike | str | None = None, false_alarms: FalseAlarmRate | None = None) -> Run:
    """The detector on a run of the source, its signals and report written to out_dir
    (recording.csv and the report), whole (run_folder): a simulated cell's scenario with its
    anomalies (targets replace its places/poses; seed_offset: the noise seed's offset from the
    scenario's), the detector in the loop, scored against them; or one recording (or one segment
    of it) fed through the detector FMU, as replay_recording does without events. thresholds,
    force_threshold, profile and false_alarms as for watch_with."""
    source = sample_source(source)
    if isinstance(source, Recordings):
        check_run_folder(out_dir)       # before the thresholds are read, as replay_recording
        watch = watch_with(source.scenario, reference, thresholds, force_threshold, profile, false_alarms)
        run = prepared_replay(source, reference, watch)
    else:
        watch = watch_with(source.scenario, reference, thresholds, force_threshold, profile, false_alarms)
        check_run_folder(out_dir)
        run = partial(monitored_cycle, reference, watch, targets=targets, title=title, seed_offset=seed_offset)
    done, paths = watched_run(out_dir, reference, watch, run)
    return Run(done.record, paths)


def replay_recording(recording: os.PathLike | str, scenario: Scenario, reference: os.PathLike | str,
                     thresholds: ArrayLike | Calibration, out_dir: os.PathLike | str,
                     events: os.PathLike | str | Sequence[tuple[float, float, str]] | None = None,
                     layout: Layout | str | None = None, force_threshold: float = 0.0,
                     profile: os.PathLike | str | None = None, false_alarms: FalseAlarmRate | None = None,
                     segment: Segment | None = None) -> Replay:
    """A recording through the detector FMU (no robot FMU), each sample stepped with its own step
    size: out_dir/recording.csv with every input and output signal, the report, and the scores
    against known events (a file for from_recordings.read_events, or (start, end, label)
    intervals): an alarm from an event's start to report.GRACE s after its end detects it, any
    other is a false alarm (without events, None, the report calls them alarms: nothing says they
    are false). thresholds as for monitor. Warns (RecordingWarning) when the reference's sample
    step or unit differ from the recording's. profile: a threshold profile (default: the
    Calibration's, if any). false_alarms: what the thresholds' calibration expects, for the report
    (default: a Calibration's). segment: (from, to) in the file's time, s, to replay that part of
    the recording alone."""
    check_run_folder(out_dir)
    watch = watch_with(scenario, reference, thresholds, force_threshold, profile, false_alarms)
    source = Recordings(watch.scenario, [recording], [segment] if segment else None, layout)
    done, paths = watched_run(out_dir, reference, watch, prepared_replay(source, reference, watch, events))
    summary = paths.summary_data
    return Replay(Run(done.record, paths), summary.anomalies, summary.false_alarm_samples,
                  Path(out_dir) / "recording.csv")


def replay(recording_path: os.PathLike | str, scenario: Scenario, reference: os.PathLike | str,
           thresholds: ArrayLike | Calibration, out_dir: os.PathLike | str, fmt: str = "auto",
           force_threshold: float = 0.0, profile: os.PathLike | str | None = None,
           false_alarms: FalseAlarmRate | None = None) -> Run:
    """A recorded trajectory through the detector FMU (no robot FMU): its signals (out_dir/recording.csv)
    and the report, written to out_dir. fmt: "auto" (the cell's [recording] table, else the file's
    look), "csv" (ours), "rtde", or a preset of harness.commission.logs.recording_layout. thresholds as
    for monitor, false_alarms too. With known events to score: replay_recording."""
    scenario = with_calibrated_force(scenario, thresholds)
    layout = {"auto": None, "csv": "kamdtw", "rtde": "rtde"}.get(fmt, fmt)
    return replay_recording(recording_path, scenario, reference, thresholds, out_dir, layout=layout,
                            force_threshold=force_threshold, profile=profile, false_alarms=false_alarms).run


def reference_view(settings: DetectorSettings, reference: os.PathLike | str) -> tuple[np.ndarray, np.ndarray]:
    """The reference's deviations unscaled and as the detector with these settings matches them
    (harness.detect.matched: its lever mode, force mode, frame and tool point), for the figures."""
    q, dev, qd, qdd = read_reference_samples(reference)
    return dev, matched(settings, q, dev, qd, qdd).scaled


RUN_FILES = ("recording.csv", *report.REPORT_FILES, "fmus")     # what a run folder holds


@contextmanager
def run_folder(out_dir: os.PathLike | str) -> Iterator[Path]:
    """The folder a run (monitor, replay) is written into, whole or not at all: the run fills a
    temporary folder beside out_dir, which takes out_dir's place once the run is done
    (fmi.files.replacing_folder); until then the previous run's folder stays as it was, and if the
    run stops it stays so. Since the folder is replaced whole, out_dir must hold nothing but a
    run's files (RUN_FILES): ValueError before anything runs, so that a run never takes the place
    of a cell's reference or thresholds."""
    check_run_folder(out_dir)
    with replacing_folder(out_dir) as folder:
        yield folder


def check_run_folder(out_dir: os.PathLike | str) -> None:
    """ValueError unless out_dir can take a run (run_folder): a folder holding only a run's files, or nothing there."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"cannot write the run into '{out_dir}': it is a file, not a folder")
    if out_dir.is_dir():
        foreign = sorted(name for name in os.listdir(out_dir)
                         if name not in RUN_FILES and not (name.startswith(".") and name.endswith(".part")))
        if foreign:
            listed = ", ".join(foreign[:4]) + (f" and {len(foreign) - 4} more" if len(foreign) > 4 else "")
            raise ValueError(f"cannot write the run into '{out_dir}': it holds files a run does not write ({listed}), "
                             "and a run replaces its folder whole: give the run a folder of its own, e.g. "
                             f"'{out_dir / 'run1'}'")


def with_profile_thresholds(rec: RunRecord, thresholds: np.ndarray, profiled: dict, force_threshold: float = 0.0) -> None:
    """With a threshold profile, the thresholds in force at each sample, as the FMU applies them,
    for the recording and the report's cost figure: the joints' (harness.joint[k].thresholdNow, 0
    where a joint is off) and, where the profile has a force column and the channel is on, the task
    force's (harness.force.thresholdNow, at force.matchEnd)."""
    if profiled:
        profile = read_profile(profiled["thresholdProfileFile"], len(thresholds))
        ends = rec.joints("joint[k].matchEnd").astype(int)
        rec.set_joints(THRESHOLD_NOW, np.where(np.asarray(thresholds) > 0, profile_limits(profile, ends), 0.0))
        if profile.force is not None and force_threshold > 0:
            rec[FORCE_THRESHOLD_NOW] = profile.force[profile.at(np.asarray(rec["force.matchEnd"], int))]
