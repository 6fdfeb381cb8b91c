"""Commissioning from a robot's logs instead of a simulated program (each a ``kamdtw`` subcommand
with ``--recording``):

teach      a reference from a nominal recording, or from several segments of recordings (composite)
calibrate  thresholds from nominal recordings, each one run: margin × the highest cost, and the
           false-alarm estimate leaving one recording out in turn
replay     a recording through the detector FMU with its own step sizes; scored against known
           event intervals (detected, delay, false alarms outside them); recording.csv and report

How a log is laid out is the cell's ``[recording]`` table or a preset (recording_layout). A
reference carries its sample step and signal unit in its header comment; replay and calibrate
warn (RecordingWarning) when a recording's differ.
"""
from __future__ import annotations

import csv
import hashlib
import os
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from . import report
from ..detect.matched import taken_samples
from ..detect.matching import median_of_three, sample_before
from ..detect.reference import MAX_SAMPLES, read_reference, write_reference
from ..detect.twin import run_detector
from ..fmi.record import LOG_LINE, RunRecord
from ..model.robots import Robot
from ..fmi.detector_settings import DetectorSettings
from .cell import detector_settings
from .robot_table import scenario_robot
from .recording import RecordingError, write_recording
from .recording_layout import (Layout, LogRecording, nominal_from_model, preset, read_log, reference_comment,
                               sniff_layout, warn_mismatches, at_reference_rate, measured_motion)
from .scenario import Scenario, ScenarioError, window_problem, window_samples
from .report_contents import FalseAlarmRate
from .workflow import (Calibration, Run, absolute_reference, reference_view, with_profile_thresholds,
                       calibrated_false_alarms, calibrated_thresholds, calibration_channels, check_calibrated_on,
                       check_run_folder, detector_fmu_for, file_sha256,
                       profile_params, run_folder, split_thresholds, threshold_params, with_calibrated_force,
                       with_estimated_force)

Segment = tuple[float | None, float | None]


@dataclass(frozen=True)
class Replay:
    """A replayed recording: its run (signals, report) and, per known event, whether it was
    detected, how late and on which channels; the alarms outside every event are false alarms
    (without events: every alarm, which the report then calls alarms)."""
    run: Run
    events: list          # dicts: label, start, end, detected, delay (s), joints, force (the task force's channel)
    false_alarm_samples: int
    recording_csv: Path


def cell_layout(scenario: Scenario, layout: Layout | str | None = None, path: os.PathLike | str | None = None) -> Layout:
    """The layout to read a cell's logs with: the one given (a Layout or a preset's name), else the
    cell's [recording] table, else the preset the file looks like (rtde by its header, else ours)."""
    if isinstance(layout, Layout):
        return layout
    if layout:
        return preset(layout)
    table = getattr(scenario, "recording", None)
    if table is not None:
        return table
    return sniff_layout(path) if path is not None else preset("kamdtw")


def load_recording(path: os.PathLike | str, scenario: Scenario, layout: Layout | str | None = None,
                   robot: Robot | None = None) -> LogRecording:
    """A log of the cell's robot, read through its layout, its joint positions within the robot's
    limits, with tau_nominal from the robot's model where the layout says nominal = "model" (zero
    for "zero")."""
    robot = robot or scenario_robot(scenario)
    lay = cell_layout(scenario, layout, path)
    rec = read_log(path, lay, robot.n_joints, robot)
    if lay.nominal_source == "model":
        rec.tau_nominal = nominal_from_model(rec, robot, lay.filter_window)
    return rec


def cut(rec: LogRecording, segments: Sequence[Segment] | None) -> list[LogRecording]:
    """The recording's segments (from, to in the file's time, s), or the whole of it."""
    if not segments:
        return [rec]
    return [rec.segment(t0, t1) for t0, t1 in segments]


def piece_name(path: os.PathLike | str, piece: LogRecording, segments: Sequence[Segment] | None) -> str:
    """How messages name a recording, or a segment of it (segments given): 'run.csv', or 'run.csv'
    line 12 (time 3.0) to line 911 (time 12.0)."""
    whole = f"'{path}'"
    return f"{whole} {piece.where(0)} to {piece.where(len(piece.time) - 1)}" if segments else whole


def _check_window(scenario: Scenario, step: float, whose: str = "the recordings' sample step") -> None:
    """A [detector].window given as a duration in s, at the recording's step (whose: which step that
    is, for the error): ScenarioError naming the cell file's field, its value and its samples where
    these are outside the detector's range (scenario.window_problem)."""
    seconds = getattr(scenario, "window_seconds", None)
    if not seconds:
        return
    samples = window_samples(seconds, step)
    if window_problem(seconds, samples, step, whose) is None:
        return
    where, written = _written_window(scenario)
    raise ScenarioError(f"{where}: [detector].window: {window_problem(written, samples, step, whose)}")


def _written_window(scenario: Scenario) -> tuple[str, object]:
    """Where the cell file gives its [detector].window ("cell.toml line 7") and the window as written
    there, for an error found once the file was read; the file's name and the duration the scenario
    holds where the file no longer says so."""
    from .._fields import line_of
    from .recording_layout import parse_duration
    where, held = scenario.source or scenario.name, f"{scenario.window_seconds:g} s"
    try:
        text = Path(where).read_text(encoding="utf-8")
        written = tomllib.loads(text)["detector"]["window"]
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, KeyError, TypeError):
        return where, held
    if not isinstance(written, str) or parse_duration(written) != scenario.window_seconds:
        return where, held
    line = line_of(text, "window", "detector")
    return (f"{where} line {line}" if line else where), written


def _settings(scenario: Scenario, robot: Robot, step: float, recording: str) -> DetectorSettings:
    """The cell's detector settings for samples at a recording's step: a window given as a duration
    is that many samples at it, and the payload levers' estimates of qd, qdd assume it (the cell's
    step where they agree to rounding: cell.detector_settings). recording: its name as messages
    give it ('run.csv', piece_name)."""
    _check_window(scenario, step, f"the sample step of the recording {recording}")
    return detector_settings(scenario, robot, step)


def teach_from_recordings(scenario: Scenario, recordings: Sequence[os.PathLike | str], out_dir: os.PathLike | str,
                          segments: Sequence[Segment] | None = None, layout: Layout | str | None = None) -> Path:
    """out_dir/reference.csv from nominal recordings: q and the deviation (measured - nominal) of
    each recording, or of each of its segments (from, to in the file's time, s; default the cell's
    [recording].teach), one after the other (a composite reference). Its header comment states the
    sample step and the signal unit."""
    recordings = [recordings] if isinstance(recordings, (str, os.PathLike)) else list(recordings)
    robot = scenario_robot(scenario)
    pieces: list[LogRecording] = []
    for path in recordings:
        rec = load_recording(path, scenario, layout, robot)
        lay = cell_layout(scenario, layout, path)
        pieces += cut(rec, segments if segments else lay.teach)
    units = {p.unit for p in pieces}
    if len(units) > 1:
        raise RecordingError(f"the recordings are in different units ({', '.join(sorted(units))}): a reference "
                             "holds one")
    step = float(np.median(np.concatenate([np.diff(p.time) for p in pieces])))
    q = np.vstack([p.q for p in pieces])
    _check_window(scenario, step)
    settings = _settings(scenario, robot, step, ", ".join(f"'{path}'" for path in recordings))
    # the reference holds what the detector's teach would store: its deviations after its filter and the
    # q its levers take (taken_samples), each piece from its own first sample
    taken = [taken_samples(settings, p.q, _deviation(p)) for p in pieces]
    q, deviation = np.vstack([t[0] for t in taken]), np.vstack([t[1] for t in taken])
    window = settings.window
    if len(q) < window:
        raise RecordingError(f"the reference would have {len(q)} samples, fewer than the detector's window ({window})")
    if len(q) > MAX_SAMPLES:
        raise RecordingError(f"the reference would have {len(q)} samples, more than a reference holds ({MAX_SAMPLES}): "
                             "teach from shorter segments (--from, --to)")
    source = "; ".join(f"{Path(p.source).name} {p.where(0)} to {p.where(len(p.time) - 1)}" for p in pieces)
    comment = reference_comment(step, pieces[0].unit, f"recorded: {source}")
    _refuse_what_the_detector_refuses(pieces, q, deviation, settings, comment)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return write_reference(out_dir / "reference.csv", q, deviation, comment)


def _deviation(rec: LogRecording) -> np.ndarray:
    """measured - nominal of a log; RecordingError naming the line where it is not finite (overflows)."""
    with np.errstate(over="ignore", invalid="ignore"):
        deviation = rec.tau - rec.tau_nominal
    bad = np.argwhere(~np.isfinite(deviation))
    if len(bad):
        i, k = (int(x) for x in bad[0])
        raise RecordingError(f"recording '{rec.source}' {rec.where(i)}: the deviation of joint {k + 1}, measured "
                             f"{rec.tau[i, k]:g} - nominal {rec.tau_nominal[i, k]:g}, is not finite")
    return deviation


def _refuse_what_the_detector_refuses(pieces: list[LogRecording], q: np.ndarray, deviation: np.ndarray,
                                      settings: DetectorSettings, comment: str) -> None:
    """The reference loaded into the detector FMU with the settings calibrate and replay give it, before
    it is written: a sample the detector refuses (a deviation, lever or scaled deviation beyond 1e300)
    is a RecordingError naming the recording and its line, not an error of every later step."""
    import re
    import tempfile
    from ..fmi.build import build_fmu
    from ..fmi.driver import Fmu, FmuError
    with tempfile.TemporaryDirectory(prefix="kamdtw-teach-") as tmp:
        reference = write_reference(Path(tmp) / "reference.csv", q, deviation, comment)
        try:
            with Fmu(build_fmu("KaMdtwDetector", tmp), start_values=settings.replace(reference_file=str(reference)).to_params(),
                     instance_name="detector"):
                pass
        except FmuError as exc:
            found = re.search(r"sample (\d+) of \d+: ([^;]*)", str(exc))
            if found is None:
                sources = ", ".join(dict.fromkeys(f"'{piece.source}'" for piece in pieces))
                raise RecordingError(f"the detector refuses the reference taught from {sources}: "
                                     f"{str(exc).replace(str(reference), 'reference.csv')}") from None
            i = int(found.group(1)) - 1
            for piece in pieces:
                if i < len(piece.time):
                    break
                i -= len(piece.time)
            raise RecordingError(f"recording '{piece.source}' {piece.where(i)}: the detector refuses this sample of a "
                                 f"reference: {found.group(2)}") from None


def _replay_detector(rec: LogRecording, settings: DetectorSettings, out_dir: Path) -> RunRecord:
    """The detector FMU on a recording's samples, each stepped with its own step size: the run's
    record at the log's own times (harness.fmuTime: the FMU's communication points, the log's steps
    added up), with the log's line of each sample (harness.line)."""
    motion: dict = {}
    if settings.takes_motion_inputs:   # force_mode "payload": the log's qd (and qdd), else estimated from q
        measured = measured_motion(rec)
        if measured is not None:
            motion = {"qd": measured[0], "qdd": measured[1]}
        else:
            settings = settings.replace(velocity_source="estimate")
    out = run_detector(detector_fmu_for(out_dir), rec.q, tau=rec.tau, tau_nominal=rec.tau_nominal,
                       parameters=settings.to_params(), step_sizes=rec.steps, **motion)
    out.time = rec.time
    out[LOG_LINE] = rec.lines.astype(float)
    return out


def _check_joints(reference: os.PathLike | str, robot: Robot) -> None:
    q, _ = read_reference(reference)
    if q.shape[1] != robot.n_joints:
        raise ValueError(f"reference '{reference}' has {q.shape[1]} joints, the cell's robot {robot.n_joints}")


def calibrate_from_recordings(scenario: Scenario, reference: os.PathLike | str, recordings: Sequence[os.PathLike | str],
                              out_dir: os.PathLike | str, layout: Layout | str | None = None,
                              estimate_force: bool = False, segments: Sequence[Segment] | None = None) -> Calibration:
    """Thresholds from nominal recordings (each one run, at least 2; or each of the segments of each
    recording, from, to in the file's time, s, as teach_from_recordings cuts them) by the rule of simulated
    calibration (workflow.calibrated_thresholds): margin × the highest cost seen per channel
    ([calibrate].margin), joints that cannot see the force off, a threshold profile with
    [calibrate] profile = true; the false-alarm rate estimated leaving one recording out in turn.
    estimate_force: the detector takes the force direction the reference shows, as for calibrate.
    Written to out_dir/thresholds.json, which also lists the recordings, and states the window and
    the sample step (the recordings' at the reference's rate) the thresholds hold for."""
    recordings = [recordings] if isinstance(recordings, (str, os.PathLike)) else list(recordings)
    pieces = len(recordings) * max(len(segments or ()), 1)
    if pieces < 2:
        raise ValueError(f"{len(recordings)} recording given: calibration needs at least 2 nominal runs, recordings "
                         "or segments of them (one is left out in turn to estimate the false alarms)")
    out_dir = Path(out_dir)
    digest = file_sha256(absolute_reference(reference))
    scenario = with_estimated_force(scenario, reference, estimate_force)
    robot = scenario_robot(scenario)
    _check_joints(reference, robot)
    logs, names = [], []
    for path in recordings:
        for piece in cut(load_recording(path, scenario, layout, robot), segments):
            logs.append(piece)
            names.append(piece_name(path, piece, segments))
    check_calibration_runs(recordings, logs, reference, names)
    out_dir.mkdir(parents=True, exist_ok=True)
    runs, ends, steps = [], [], []
    settings = DetectorSettings()
    for name, rec in zip(names, logs):
        rec = at_reference_rate(rec, reference, f"the recording {name}")
        warn_mismatches(reference, rec.step, rec.unit, f"the recording {name}")
        settings = _settings(scenario, robot, rec.step, name).replace(reference_file=absolute_reference(reference))
        out = _replay_detector(rec, settings, out_dir)
        ready = out["ready"]
        if not ready.any():
            raise RecordingError(f"recording {name} has {len(rec.time)} samples, fewer than the detector's window "
                                 f"({settings.window}): no cost to calibrate on")
        costs, matched_ends = calibration_channels(out, settings)
        runs.append(costs)
        ends.append(matched_ends)
        steps.append(rec.step)
    return calibrated_thresholds(scenario, robot, settings, reference, digest, runs, ends, out_dir, estimate_force,
                                 float(np.median(steps)), method="leave one recording out", recordings=recordings)


def _sample_rows(q: np.ndarray, deviation: np.ndarray) -> np.ndarray:
    """The samples (q, deviation) as rows of bytes, one per sample, to compare logs and references
    exactly (-0.0 as 0.0, which a file may write either way)."""
    rows = np.ascontiguousarray(np.hstack([q, deviation]) + 0.0)
    return rows.view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1]))).ravel()


def check_calibration_runs(recordings: Sequence[os.PathLike | str], logs: Sequence[LogRecording],
                           reference: os.PathLike | str, names: Sequence[str] | None = None) -> None:
    """ValueError unless each calibration run (logs: the recordings as read, or their segments, which
    names name as messages do: piece_name; default each recording's path) is a nominal run of its
    own: no file given twice, no two holding the same samples (q, measured, nominal: a copy of one
    log, or one segment twice), and none holding every sample of the reference (the log it was
    taught from, or a copy). A run
    counted twice, or one matched against its own samples (which shows none of the variation
    between runs: with force_mode "fixed" every cost is 0, and the teach log given twice set every
    threshold to 0, every channel off), makes the thresholds and the leave-one-out false-alarm
    estimate say what the runs do not."""
    once = "calibration needs each nominal run once (each is left out in turn to estimate the false alarms)"
    names = list(names) if names is not None else [f"'{path}'" for path in recordings]
    files: list[os.PathLike | str] = []
    for path in recordings:
        same = next((earlier for earlier in files if os.path.samefile(earlier, path)), None)
        if same is not None:
            twice = f"'{path}' is given twice" if str(same) == str(path) else f"'{same}' and '{path}' are one file"
            raise ValueError(f"calibration recordings: {twice}: {once}")
        files.append(path)
    seen: dict[str, str] = {}
    for name, log in zip(names, logs):
        digest = hashlib.sha256(b"".join(np.ascontiguousarray(a + 0.0).tobytes()
                                         for a in (log.q, log.tau, log.tau_nominal))).hexdigest()
        if digest in seen:
            raise ValueError(f"calibration recordings {seen[digest]} and {name} hold the same samples (q, measured "
                             f"and nominal; one run's log twice): {once}")
        seen[digest] = name
    taught = _sample_rows(*read_reference(reference))
    for name, log in zip(names, logs):
        deviation = log.tau - log.tau_nominal       # a reference taught from it holds it raw, or filtered (median3)
        if any(np.isin(taught, _sample_rows(q, d)).all()
               for q, d in ((log.q, deviation), (sample_before(log.q), median_of_three(deviation)))):
            raise ValueError(f"calibration recording {name} holds every sample of the reference '{reference}': it is "
                             "the log the reference was taught from, and against its own samples it shows none of the "
                             "variation between nominal runs the thresholds are for (with force_mode \"fixed\" every "
                             "cost is 0: thresholds of 0, every channel off): calibrate on nominal runs other than the "
                             "taught one")


EVENTS_MAX_BYTES = 16 << 20     # a list of events; far more is not one


def read_events(path: os.PathLike | str) -> list[tuple[float, float, str]]:
    """Known event intervals (start, end, label), s in the recording's own time: a CSV with a header
    ``start,end[,label]``, or TOML with ``[[event]]`` tables (start, end, label). Errors name the
    file, line and field."""
    from ..fmi.text import NotADecimal, decimal, open_regular
    path = Path(path)
    if not path.exists():
        raise ValueError(f"events file '{path}' does not exist")
    with open_regular(path, f"events file '{path}'", ValueError, EVENTS_MAX_BYTES) as fh:   # no FIFO, no device
        raw = fh.read()
    try:
        if b"\0" in raw:
            raise ValueError("it holds a NUL byte")
        text = raw.removeprefix(b"\xef\xbb\xbf").decode("utf-8")
    except ValueError as exc:
        raise ValueError(f"events file '{path}' is not text: {exc}") from None
    events = []
    if path.suffix.lower() == ".toml":
        from .scenario import key_line
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{path}: {exc}") from None
        tables = data.get("event", [])
        if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
            raise ValueError(f"{path}: no [[event]] tables (each with start, end and an optional label)")
        for i, table in enumerate(tables):
            def bad(key, message, i=i):
                return ValueError(f"{path} line {key_line(text, key, 'event', i)}: [[event]] {i + 1}: {key}: {message}")
            for key in table:
                if key not in ("start", "end", "label"):
                    raise bad(key, "unknown field (known: end, label, start)")
            values = []
            for key in ("start", "end"):
                if key not in table:
                    raise bad(key, "is required (a time in s, in the recording's own time)")
                value = table[key]
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
                    raise bad(key, f"must be a time in s, got {value!r}")
                values.append(float(value))
            if values[1] < values[0]:
                raise bad("end", f"{values[1]:g} is before start {values[0]:g}")
            events.append((values[0], values[1], str(table.get("label", f"event {i + 1}"))))
        return events
    rows = [(i, line) for i, line in enumerate(text.splitlines(), 1) if line.strip() and not line.lstrip().startswith("#")]
    if not rows:
        raise ValueError(f"events file '{path}' is empty: a header start,end[,label] and one line per event")
    header_line, header = rows[0]
    names = [f.strip() for f in next(csv.reader([header]))]
    if names[:2] != ["start", "end"] or names[2:] not in ([], ["label"]):
        raise ValueError(f"events file '{path}' line {header_line}: the header must be start,end or start,end,label, "
                         f"found '{header[:60]}'")
    for line_no, line in rows[1:]:
        fields = [f.strip() for f in next(csv.reader([line]))]
        if len(fields) not in (2, len(names)):
            raise ValueError(f"events file '{path}' line {line_no}: {len(fields)} values, expected {len(names)}")
        times = []
        for col, (name, value) in enumerate(zip(("start", "end"), fields[:2]), 1):
            try:
                times.append(decimal(value))        # the FMUs' syntax: not 1_0, nor full-width digits
            except NotADecimal:
                raise ValueError(f"events file '{path}' line {line_no}, column {col} ({name}): '{value[:40]}' is not "
                                 "a number") from None
            if not np.isfinite(times[-1]):
                raise ValueError(f"events file '{path}' line {line_no}, column {col} ({name}): '{value}' is not finite")
        if times[1] < times[0]:
            raise ValueError(f"events file '{path}' line {line_no}: end '{fields[1]}' is before start '{fields[0]}'")
        label = fields[2] if len(fields) > 2 and fields[2] else f"event {len(events) + 1}"
        events.append((times[0], times[1], label))
    if not events:
        raise ValueError(f"events file '{path}' has a header but no events")
    return events


def replay_recording(recording: os.PathLike | str, scenario: Scenario, reference: os.PathLike | str,
                     thresholds: ArrayLike | Calibration, out_dir: os.PathLike | str,
                     events: os.PathLike | str | Sequence[tuple[float, float, str]] | None = None,
                     layout: Layout | str | None = None, force_threshold: float = 0.0,
                     profile: os.PathLike | str | None = None, false_alarms: FalseAlarmRate | None = None,
                     segment: Segment | None = None) -> Replay:
    """A recording through the detector FMU (no robot FMU), each sample stepped with its own step
    size: out_dir/recording.csv with every input and output signal, the report, and the scores
    against known events (a file for read_events, or (start, end, label) intervals): an alarm
    from an event's start to report.GRACE s after its end detects it, any other is a false alarm
    (without events, None, the report calls them alarms: nothing says they are false).
    thresholds as for monitor. Warns (RecordingWarning) when the reference's sample step or unit
    differ from the recording's. profile: a threshold profile (default: the Calibration's, if any).
    false_alarms: what the thresholds' calibration expects, for the report (default: a Calibration's).
    segment: (from, to) in the file's time, s, to replay that part of the recording alone."""
    check_run_folder(out_dir)
    check_calibrated_on(thresholds, reference)
    false_alarms = calibrated_false_alarms(thresholds, false_alarms)
    scenario = with_calibrated_force(scenario, thresholds)
    profiled = profile_params(thresholds, profile)
    thresholds, force_threshold = split_thresholds(thresholds, force_threshold)
    out_dir = Path(out_dir)
    robot = scenario_robot(scenario)
    segments = [segment] if segment else None
    [rec] = cut(load_recording(recording, scenario, layout, robot), segments)
    name = piece_name(recording, rec, segments)
    _check_joints(reference, robot)
    warn_mismatches(reference, rec.step, rec.unit, f"the recording {name}")
    intervals = read_events(events) if isinstance(events, (str, os.PathLike)) else list(events or [])
    for start, end, label in intervals:
        if end < rec.time[0] or start > rec.time[-1]:
            raise ValueError(f"event '{label}' ({start:g} to {end:g} s) is outside the recording {name}, "
                             f"whose time runs from {rec.time_text[0]} to {rec.time_text[-1]} (events are in the "
                             "recording's own time)")
    settings = _settings(scenario, robot, rec.step, name).with_params({
        "referenceFile": absolute_reference(reference), **threshold_params(thresholds, robot.n_joints, force_threshold),
        **profiled})
    with run_folder(out_dir) as folder:
        out = _replay_detector(rec, settings, folder)
        with_profile_thresholds(out, thresholds, profiled, force_threshold)
        written = write_recording(folder / "recording.csv", out)
        # without events nothing says which alarms are false: the report calls them alarms
        paths = report.write_report(folder, out, thresholds, intervals if events is not None else None,
                                    f"replay of {Path(recording).name}" + (
                                        f" from {rec.time_text[0]} s to {rec.time_text[-1]} s" if segment else ""),
                                    reference_view(settings, reference),
                                    settings.window, force_threshold if settings.has_force_channel else None,
                                    unit=rec.unit or "N·m", parameters=settings.to_params(), false_alarms=false_alarms)
    summary = paths.summary_data
    return Replay(Run(out, paths.moved_to(out_dir)), summary.anomalies, summary.false_alarm_samples,
                  out_dir / written.name)


def replay(recording_path: os.PathLike | str, scenario: Scenario, reference: os.PathLike | str,
           thresholds: ArrayLike | Calibration, out_dir: os.PathLike | str, fmt: str = "auto",
           force_threshold: float = 0.0, profile: os.PathLike | str | None = None,
           false_alarms: FalseAlarmRate | None = None) -> Run:
    """A recorded trajectory through the detector FMU (no robot FMU): its signals (out_dir/recording.csv)
    and the report, written to out_dir. fmt: "auto" (the cell's [recording] table, else the file's
    look), "csv" (ours), "rtde", or a preset of harness.commission.recording_layout. thresholds as
    for monitor, false_alarms too. With known events to score: replay_recording."""
    scenario = with_calibrated_force(scenario, thresholds)
    layout = {"auto": None, "csv": "kamdtw", "rtde": "rtde"}.get(fmt, fmt)
    return replay_recording(recording_path, scenario, reference, thresholds, out_dir, layout=layout,
                            force_threshold=force_threshold, profile=profile, false_alarms=false_alarms).run
