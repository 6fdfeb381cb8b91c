"""A robot's logs as the commissioning steps' source of samples (harness.commission.steps.sources.
Recordings; the steps are in harness.commission.steps.pipeline, each with ``--recording`` in the CLI):

teach      a reference from a nominal recording, or from several segments of recordings (composite):
           teach_recordings
calibrate  nominal recordings, each one run (or each of their segments), through the detector FMU:
           nominal_recordings
replay     a recording through the detector FMU with its own step sizes, scored against known
           event intervals (read_events): prepared_replay

How a log is laid out is the cell's ``[recording]`` table or a preset (recording_layout). A
reference carries its sample step and signal unit in its header comment; replay and calibrate
warn (RecordingWarning) when a recording's differ.
"""
from __future__ import annotations

import csv
import hashlib
import os
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from ...detect.matched import taken_samples
from ...detect.matching import median_of_three, sample_before
from ...detect.reference import MAX_SAMPLES, read_reference, write_reference
from ...detect.twin import run_detector
from ...fmi.record import LOG_LINE, RunRecord
from ...model.dynamics_fit import (DynamicsFitError, Motion, NominalFit, fit_path, identify_nominal, model_parameters,
                                   read_nominal_fit, write_nominal_fit)
from ...model.robots import Robot
from ...fmi.detector_settings import DetectorSettings
from ..cell.cell_fmus import detector_settings
from ..cell.robot_table import scenario_robot
from ..logs.recording import RecordingError
from ..logs.recording_layout import (Layout, LogRecording, nominal_from_model, preset, read_log, reference_comment,
                                     sniff_layout, warn_mismatches, at_reference_rate, measured_motion, derivatives,
                                     same_unit, RecordingWarning)
from ..cell.scenario import Scenario, ScenarioError, window_problem, window_samples
from ..logs.nominal_check import NominalVerdict, comment_line, default_method, nominal_verdict
from .sources import NominalRuns, Recordings, Segment, Watch, WatchedRun, absolute_reference, detector_fmu_for

STILL_SPEED = 0.01      # rad/s (m/s): a joint slower than this stands still (a measured qd is never exactly 0)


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
                   robot: Robot | None = None, reference: os.PathLike | str | None = None) -> LogRecording:
    """A log of the cell's robot, read through its layout, its joint positions within the robot's
    limits, with tau_nominal from the robot's model where the layout says nominal = "model" (zero
    for "zero"), and for "identified" from the fit kept beside the reference (zero without one:
    teach identifies it, identified_nominal). Teach, calibrate and replay take a whole log with its
    stand-still at the ends held where the layout says so (with_still_ends_held)."""
    robot = robot or scenario_robot(scenario)
    lay = cell_layout(scenario, layout, path)
    rec = read_log(path, lay, robot.n_joints, robot)
    if lay.nominal_source == "model":
        rec.tau_nominal = nominal_from_model(rec, robot, lay.filter_window)
    if lay.nominal_source == "identified" and reference is not None:
        fit = read_nominal_fit(fit_path(reference), robot.name, robot.n_joints)
        if not same_unit(fit.unit, rec.unit):
            raise RecordingError(f"recording '{path}' is in {rec.unit}, the nominal identified beside the reference "
                                 f"'{reference}' in {fit.unit}: teach and calibrate on logs of one unit")
        rec.tau_nominal = fit.predict(robot.model, rec.q, *derivatives(rec, lay.filter_window)[:2])
    return rec


def still_ends(rec: LogRecording, layout: Layout) -> tuple[int, int]:
    """Where a log's arm stands still at its start and end: its first sample at which a joint moves
    (faster than STILL_SPEED, by the log's qd or q's derivative as nominal = "model" takes it, q's
    differences where the log is too short for that filter) and the one after its last; (0, N) where
    no sample moves (no stand-still at the ends: the arm never starts)."""
    if len(rec.time) < 2:
        return 0, len(rec.time)
    try:
        qd = derivatives(rec, layout.filter_window)[0]
    except RecordingError:          # a filter window longer than the log: what moves shows in q's differences
        qd = np.gradient(rec.q, rec.time, axis=0)
    moving = np.flatnonzero(np.any(np.abs(qd) >= STILL_SPEED, axis=1))
    return (int(moving[0]), int(moving[-1]) + 1) if len(moving) else (0, len(rec.time))


def with_still_ends_held(rec: LogRecording, layout: Layout) -> LogRecording:
    """The whole log (a new one) with its deviation held at its level (its median there) where the arm stands still
    before it first moves and after it last stops (still_ends): its nominal there is the measured
    signal less that level. A controller's log spans the drives enabling and the brakes engaging,
    whose transients there differ in size and sign from run to run and which no nominal holds:
    against a reference and thresholds from other runs they false-alarm the windows that hold them.
    The measured signal stays as logged; where the arm moves, every sample is as it was. Only where
    the layout says so ([recording] still_ends = "held"); a segment of a log (--from, --to,
    [recording].teach), which the user cut where the run is, stays as cut."""
    if layout.still_ends != "held":
        return rec
    lead, trail = still_ends(rec, layout)
    held = rec.tau_nominal.copy()
    for part in (slice(0, lead), slice(trail, len(rec.time))):
        with np.errstate(over="ignore", invalid="ignore"):
            deviation = rec.tau[part] - rec.tau_nominal[part]
        # a sample that is no number is left for the steps' own checks to name
        if deviation.size and np.all(np.isfinite(deviation)):
            held[part] = rec.tau[part] - np.median(deviation, axis=0)
    return replace(rec, tau_nominal=held)


def identified_nominal(recs: Sequence[LogRecording], robot: Robot, layout: Layout) -> NominalFit:
    """The arm's nominal identified from logs (harness.model.dynamics_fit: base parameters and friction
    by bounded least squares, in the logs' unit, cross-validated leaving one log out), each log's
    tau_nominal set to it; q's derivatives as nominal = "model" takes them (derivatives)."""
    motions = [Motion(rec.q, *derivatives(rec, layout.filter_window)[:2], rec.tau, Path(rec.source).name)
               for rec in recs]
    prior = model_parameters(robot.model, robot.drive.armature, robot.drive.viscous, robot.drive.coulomb)
    try:
        fit = identify_nominal(robot.model, prior, motions, recs[0].unit, robot.name, robot.lower, robot.upper,
                               newton_metres=same_unit(recs[0].unit, "N·m"))
    except DynamicsFitError as exc:
        raise RecordingError(f"nominal = \"identified\" from {', '.join(repr(r.source) for r in recs)}: {exc}") from None
    for rec, motion in zip(recs, motions):
        rec.tau_nominal = fit.predict(robot.model, motion.q, motion.qd, motion.qdd)
    return fit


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
    from ..._fields import line_of
    from ..logs.recording_layout import parse_duration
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


def teach_recordings(source: Recordings, out_dir: os.PathLike | str) -> Path:
    """out_dir/reference.csv from nominal recordings: q and the deviation (measured - nominal) of
    each recording, or of each of its segments (from, to in the file's time, s; default the cell's
    [recording].teach), one after the other (a composite reference), with the logs' qd and qdd where
    every one has them (recording_layout.measured_motion). Its header comment states the sample step
    and the signal unit."""
    scenario, recordings, segments, layout = source.scenario, source.paths, source.segments, source.layout
    robot = scenario_robot(scenario)
    pieces: list[LogRecording] = []
    loaded = [load_recording(path, scenario, layout, robot) for path in recordings]
    units = {rec.unit for rec in loaded}
    if len(units) > 1:
        raise RecordingError(f"the recordings are in different units ({', '.join(sorted(units))}): a reference "
                             "holds one")
    first = cell_layout(scenario, layout, recordings[0])     # the nominal's source is the first log's layout's
    fit = identified_nominal(loaded, robot, first) if first.nominal_source == "identified" else None
    for path, rec in zip(recordings, loaded):
        lay = cell_layout(scenario, layout, path)
        cuts = segments if segments else lay.teach
        pieces += cut(rec, cuts) if cuts else [with_still_ends_held(rec, lay)]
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
    taught_from = "; ".join(f"{Path(p.source).name} {p.where(0)} to {p.where(len(p.time) - 1)}" for p in pieces)
    verdict = logs_verdict(loaded, first.nominal_source, "the teach logs", fit)
    comment = reference_comment(step, pieces[0].unit, f"recorded: {taught_from}") + "\n" + comment_line(verdict)
    _warn_of_method(verdict, scenario)
    # the logs' own qd, qdd where every piece has them, taken at the instant of its q (the median's
    # sample before, as taken_samples takes q)
    at = sample_before if settings.deviation_filter == "median3" else (lambda x: x)
    measured = [m for m in (measured_motion(p) for p in pieces) if m is not None]
    motion = {"qd": np.vstack([at(m[0]) for m in measured]), "qdd": np.vstack([at(m[1]) for m in measured])} \
        if len(measured) == len(pieces) else {}
    _refuse_what_the_detector_refuses(pieces, q, deviation, settings, comment, motion)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if fit is not None:
        write_nominal_fit(fit_path(out_dir / "reference.csv"), fit)
    return write_reference(out_dir / "reference.csv", q, deviation, comment, **motion)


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
                                      settings: DetectorSettings, comment: str, motion: dict) -> None:
    """The reference loaded into the detector FMU with the settings calibrate and replay give it, before
    it is written: a sample the detector refuses (a deviation, lever or scaled deviation beyond 1e300)
    is a RecordingError naming the recording and its line, not an error of every later step."""
    import re
    import tempfile
    from ...fmi.build import build_fmu
    from ...fmi.driver import Fmu, FmuError
    with tempfile.TemporaryDirectory(prefix="kamdtw-teach-") as tmp:
        reference = write_reference(Path(tmp) / "reference.csv", q, deviation, comment, **motion)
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


def check_run_count(source: Recordings) -> None:
    """ValueError unless the recordings make at least 2 nominal runs (recordings, or segments of them):
    calibration leaves one out in turn."""
    pieces = len(source.paths) * max(len(source.segments or ()), 1)
    if pieces < 2:
        raise ValueError(f"{len(source.paths)} recording given: calibration needs at least 2 nominal runs, recordings "
                         "or segments of them (one is left out in turn to estimate the false alarms)")


def nominal_recordings(source: Recordings, reference: os.PathLike | str, out_dir: os.PathLike | str) -> NominalRuns:
    """Calibrate's nominal runs from recordings: each recording one run (or each of its segments, as
    teach_recordings cuts them; at least 2: check_run_count), at the reference's rate, through the
    detector FMU matching it against the reference. Each must be a run of its own
    (check_calibration_runs); the thresholds hold for the recordings' sample step at the
    reference's rate."""
    scenario, recordings, segments, layout = source.scenario, source.paths, source.segments, source.layout
    check_run_count(source)
    out_dir = Path(out_dir)
    robot = scenario_robot(scenario)
    _check_joints(reference, robot)
    logs, names = [], []
    as_read = []
    for path in recordings:
        rec = load_recording(path, scenario, layout, robot, reference)
        for piece in cut(rec, segments):
            as_read.append(piece)
            logs.append(piece if segments else with_still_ends_held(piece, cell_layout(scenario, layout, path)))
            names.append(piece_name(path, piece, segments))
    check_calibration_runs(recordings, logs, reference, names)
    verdict = logs_verdict(as_read, cell_layout(scenario, layout, recordings[0]).nominal_source,
                           "the calibration logs")
    method = _warn_of_method(verdict, scenario)
    scenario = replace(scenario, detector={**scenario.detector, "method": method}) if method else scenario
    out_dir.mkdir(parents=True, exist_ok=True)
    records, steps = [], []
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
        records.append(out)
        steps.append(rec.step)
    return NominalRuns(records, settings, robot, float(np.median(steps)), method="leave one recording out",
                       recordings=recordings, nominal={**verdict.to_json(), **({"method": method} if method else {})})


def logs_verdict(logs: Sequence[LogRecording], source: str, basis: str, fit: NominalFit | None = None) -> NominalVerdict:
    """The nominal's verdict (nominal_check.nominal_verdict) on logs as read (their nominal set); for a
    fit, on its cross-validated residuals."""
    if fit is not None:
        return nominal_verdict(fit.residual_rms ** 2, fit.signal_rms ** 2, source, f"{basis}, cross-validated")
    with np.errstate(over="ignore", invalid="ignore"):
        deviation = sum(np.sum((log.tau - log.tau_nominal) ** 2, axis=0) for log in logs)
        signal = sum(np.sum(log.tau ** 2, axis=0) for log in logs)
    return nominal_verdict(deviation, signal, source, basis)


def _warn_of_method(verdict: NominalVerdict, scenario: Scenario) -> str | None:
    """The matcher the verdict sets (None: the cell's), with a RecordingWarning where the cell file's own
    is known to fail on such logs."""
    method, warning = default_method(verdict, scenario.detector)
    if warning:
        import warnings
        warnings.warn(RecordingWarning(warning), stacklevel=3)
    return method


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
    from ...fmi.text import NotADecimal, decimal, open_regular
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
        from ..cell.scenario import key_line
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



def prepared_replay(source: Recordings, reference: os.PathLike | str, watch: Watch,
                    events: os.PathLike | str | Sequence[tuple[float, float, str]] | None = None
                    ) -> Callable[[Path], WatchedRun]:
    """Replay's run of one recording (or of its one segment), read and checked before anything runs:
    a function that feeds it through the detector FMU (built in the folder it is given) with the
    watch's thresholds, each sample stepped with its own step size, scored against known events (a
    file for read_events, or (start, end, label) intervals; None: no events known). Warns
    (RecordingWarning) when the reference's sample step or unit differ from the recording's."""
    scenario = watch.scenario
    if len(source.paths) != 1 or len(source.segments or ()) > 1:
        raise ValueError(f"replay takes one recording, or one segment of it: {len(source.paths)} recordings and "
                         f"{len(source.segments or ())} segments given")
    [recording] = source.paths
    segments = list(source.segments) if source.segments else None
    segment = segments[0] if segments else None
    robot = scenario_robot(scenario)
    [rec] = cut(load_recording(recording, scenario, source.layout, robot, reference), segments)
    rec = rec if segments else with_still_ends_held(rec, cell_layout(scenario, source.layout, recording))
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
        "referenceFile": absolute_reference(reference), **watch.params(robot.n_joints)})
    title = f"replay of {Path(recording).name}" + (
        f" from {rec.time_text[0]} s to {rec.time_text[-1]} s" if segment else "")

    def replayed(folder: Path) -> WatchedRun:
        # without events nothing says which alarms are false: the report calls them alarms
        return WatchedRun(_replay_detector(rec, settings, folder), settings, intervals if events is not None else None,
                          title, rec.unit or "N·m")
    return replayed
