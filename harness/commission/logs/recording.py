"""Recorded trajectories: what a robot controller logs, to replay through the detector.

Our format is CSV, one row per sample: ``time`` and a run's record by the FMUs' variable names
(``joint[k].q``, ``joint[k].tau``, ``joint[k].tauNominal``, then every other signal and the
detector's outputs: harness.fmi.record.run_columns), as monitor and replay write it; the older
``time,q1..qN,tau1..tauN,tauNominal1..tauNominalN`` is read too. Any further columns are kept.
Lines starting with '#' are comments.

Other layouts (Universal Robots RTDE ``record.py`` logs, UR's header-less CSV, any other through
a cell's ``[recording]`` table) are read by harness.commission.logs.recording_layout (read_log,
read_rtde), which builds on this module.

Every recording is read line by line (recording_lines): a regular file of at most MAX_BYTES, UTF-8
text (a byte order mark at its start, which Excel writes, is skipped), lines that end with LF,
CRLF or CR, each at most MAX_LINE_BYTES, at most MAX_SAMPLES samples; numbers in the syntax the
FMUs read (harness.fmi.text). A FIFO, a device, a binary file is refused by name, before it can
fill the memory.
"""
from __future__ import annotations

import csv
import math
import os
from collections.abc import Callable, Container, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, NoReturn

import numpy as np

from ...fmi.files import replacing
from ...fmi.record import RunRecord, joint_names, run_columns
from ...fmi.text import NotADecimal, decimals, open_regular

MAX_BYTES = 1 << 32           # a recording larger than this is refused before it is read
MAX_LINE_BYTES = 1 << 20      # a longer line is no line of a log (a binary file, a file without line ends)
# A replayed log may be hours long (5.5 h at UR RTDE's 500 Hz); the numbers kept are about 1.5 GB
# then. A reference taught from one holds at most 1,000,000 samples, which teach checks.
MAX_SAMPLES = 10_000_000
BOM = b"\xef\xbb\xbf"
_CHUNK = 1 << 20              # bytes read at a time
_CHUNK_LINES = 1 << 16        # lines kept as text before their columns are turned into numbers


class RecordingError(ValueError):
    """A recording is malformed; the message names the file, line and column."""


@dataclass
class Recording:
    """A recorded trajectory as the detector reads it: times, joint positions, measured and nominal
    torques (or currents), any other columns, and the file it came from."""
    time: np.ndarray          # (N,) s
    q: np.ndarray             # (N, n)
    tau: np.ndarray           # (N, n) measured torque or current
    tau_nominal: np.ndarray   # (N, n) nominal torque or current
    extra: dict = field(default_factory=dict)   # other columns, name -> (N,)
    source: str = ""

    @property
    def n_joints(self) -> int:
        """How many joints were recorded."""
        return self.q.shape[1]


def limits_fault(q: np.ndarray, robot: Any, hint: bool = True) -> tuple[int, int, str] | None:
    """The first sample and joint of q (N, n; rad or m) outside the robot's limits (its lower and
    upper, a harness.model.robots.Robot's), and what is wrong, as a cell file's [task] refuses a
    pose: None if every sample lies within them. hint: say so when the joint's values look like
    degrees (or millimetres) and the recording was read without q_scale."""
    lower, upper = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
    outside = ((q < lower) & np.isfinite(lower)) | ((q > upper) & np.isfinite(upper))
    if not outside.any():
        return None
    i, k = (int(x) for x in np.argwhere(outside)[0])
    why = f"q of joint {k + 1} = {q[i, k]:.10g} is outside {robot.name}'s limits [{lower[k]:.4g}, {upper[k]:.4g}]"
    if "joint limits" in getattr(robot, "estimates", ""):   # a DH table's defaults, not the arm's own
        why += " (the default of a DH table without limits: give the [robot] table the arm's limits)"
    prismatic = int(robot.joint_table()[k]["type"]) == 1
    unit, factor, text = ("m", 1e-3, "millimetres") if prismatic else ("rad", math.pi / 180, "degrees")
    # in that unit every value would lie within the limits, and some are beyond any plausible in rad (m)
    converted, beyond = q[:, k] * factor, 1.0 if prismatic else 2 * math.pi
    if hint and np.all((converted >= lower[k]) & (converted <= upper[k])) and np.max(np.abs(q[:, k])) > beyond:
        return i, k, (f"{why} ({unit}); the joint's values look like {text}: give the cell file a [recording] table "
                      f"with q_scale = {factor:.9g} ({'mm to m' if prismatic else 'degrees to radians'}; one factor per "
                      "joint where they differ)")
    return i, k, f"{why} ({unit})"


def write_recording(path: os.PathLike | str, rec: RunRecord) -> Path:
    """Write a run's record as a recording CSV: ``time``, then the columns of a run
    (harness.fmi.record.run_columns: joint[k].q, joint[k].tau, joint[k].tauNominal, ... every
    detector output, harness.fmuTime, harness.line), each written as nan where the run has none of
    it (a replayed log holds no motor current, a simulated run no log line), then the record's
    other columns in its order. Monitor, replay and the detection benchmark's records so have one
    header for a cell."""
    path = Path(path)
    n = rec.n_joints
    if not rec.has_joints("joint[k].q"):
        raise ValueError(f"recording '{path}': the record has no joint angles (joint[k].q) to write")
    standard = run_columns(n)
    names = ["time", *standard, *(name for name in rec.names if name not in standard)]
    missing = np.full(rec.n_samples, np.nan)
    table = np.column_stack([np.asarray(rec[c], dtype=float) if c in rec else missing for c in names])

    with replacing(path) as tmp, open(tmp, "w", newline="") as fh:
        fh.write(f"# kamdtw recording: {rec.n_samples} samples, {n} joints\n")
        fh.write(",".join(names) + "\n")
        for row in table:
            fh.write(",".join(repr(float(v)) for v in row) + "\n")
    return path


def recording_lines(path: os.PathLike | str) -> Iterator[tuple[int, str]]:
    """(line number, text) of each line of a recording that is neither blank nor a comment ('#'),
    read as they are asked for (see the module's notes); RecordingError names the file and the line
    of what is not a recording's text. More than MAX_SAMPLES + 1 such lines (a header and the
    samples) are refused."""
    where = f"recording '{path}'"
    with open_regular(path, where, RecordingError, MAX_BYTES) as fh:
        line_no = kept = 0
        for block in _raw_lines(fh):
            if line_no == 0 and block:
                if block[0].startswith((b"\xff\xfe", b"\xfe\xff")):
                    raise RecordingError(f"{where} is UTF-16 text: save it as UTF-8 (or ASCII)")
                block[0] = block[0].removeprefix(BOM)
            joined = b"\n".join(block)
            try:
                if b"\0" in joined or max(map(len, block), default=0) > MAX_LINE_BYTES:
                    raise ValueError
                text = joined.decode("utf-8")
            except ValueError:          # UnicodeDecodeError too: which line, and why
                _refuse_line(where, line_no, block)
            for line in text.split("\n"):
                line_no += 1
                stripped = line.strip()
                if not stripped or stripped[0] == "#":
                    continue
                kept += 1
                if kept > MAX_SAMPLES + 1:
                    raise RecordingError(f"{where} line {line_no}: more than {MAX_SAMPLES} samples (the limit: "
                                         "split the log into files)")
                yield line_no, line


def _refuse_line(where: str, before: int, block: list[bytes]) -> NoReturn:
    """RecordingError for the first line of block (line numbers from before + 1) that is no text."""
    for line_no, raw in enumerate(block, before + 1):
        if b"\0" in raw:
            raise RecordingError(f"{where} is not text (line {line_no} holds a NUL byte)")
        if len(raw) > MAX_LINE_BYTES:
            raise RecordingError(f"{where} line {line_no} is longer than {MAX_LINE_BYTES} bytes: no line of a log "
                                 "(is it text?)")
        try:
            raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise RecordingError(f"{where} is not text (line {line_no}, byte {exc.start + 1} of the line is not "
                                 "UTF-8)") from None
    raise AssertionError("no line of the block is at fault")


def _raw_lines(fh: BinaryIO) -> Iterator[list[bytes]]:
    """The lines of a binary file without their ends (LF, CRLF or CR), a block at a time; a line that
    grows beyond MAX_LINE_BYTES is given as far as it was read, and is the last."""
    rest = b""
    while chunk := fh.read(_CHUNK):
        data = rest + chunk
        lines = data.splitlines()           # at LF, CRLF and CR only
        # the last line may go on in the next chunk (a CR there may be the first half of a CRLF)
        rest = b"" if data.endswith(b"\n") else lines.pop() + (b"\r" if data.endswith(b"\r") else b"")
        if len(rest) > MAX_LINE_BYTES:
            yield lines + [rest]
            return
        if lines:
            yield lines
    if rest:
        yield rest.splitlines()


def _column(texts: Sequence[str], finite: bool) -> tuple[np.ndarray, int | None, str]:
    """A column's values, and the first of them that is not a number (or, if finite, not finite):
    its index and which ("a number", "finite"); None if there is none."""
    try:
        values, first, what = decimals(texts), None, ""
    except NotADecimal as exc:
        values, first, what = decimals(texts[:exc.index]), exc.index, "a number"
    infinite = np.flatnonzero(~np.isfinite(values)) if finite else []
    if len(infinite):
        return values, int(infinite[0]), "finite"
    return values, first, what


def numeric_columns(path: Path, rows: Iterable[tuple[int, list[str]]], width: int, used: Sequence[int],
                    label: Callable[[int], str], finite: Container[int] = (), keep_text: Sequence[int] = (),
                    width_note: str = "", signal_of: Mapping[int, str] | None = None
                    ) -> tuple[dict[int, np.ndarray], np.ndarray, dict[int, list[str]]]:
    """The columns `used` (0-based) of a recording's rows (line number, fields) as numbers, turned into
    numbers a chunk of lines at a time, only they kept (a log of an hour at 500 Hz has millions of
    cells); the line of each row; the texts of the columns keep_text as written. RecordingError
    names the line of a row whose width is not `width`, and the line and column (label(c), and the
    signal it holds, signal_of[c]) of the first text in a chunk that is not a number, or, in a
    column of `finite`, not finite."""
    parts: dict[int, list[np.ndarray]] = {c: [] for c in used}
    texts: dict[int, list[str]] = {c: [] for c in keep_text}
    line_numbers: list[int] = []
    chunk: list[list[str]] = []
    chunk_lines: list[int] = []

    def convert() -> None:
        columns = list(zip(*chunk)) if chunk else [()] * width
        faults = []
        for c in used:
            values, bad, what = _column(columns[c], c in finite)
            parts[c].append(values)
            if bad is not None:
                faults.append((bad, c, what))
        if faults:
            i, c, what = min(faults)
            signal = f" ({signal_of[c]})" if signal_of else ""
            raise RecordingError(f"recording '{path}' line {chunk_lines[i]}, {label(c)}: '{columns[c][i][:40]}' is not "
                                 f"{what}{signal}")
        line_numbers.extend(chunk_lines)
        for c in keep_text:
            texts[c].extend(columns[c])

    for line_no, fields in rows:
        if len(fields) != width:
            raise RecordingError(f"recording '{path}' line {line_no}: {len(fields)} values, expected {width}{width_note}")
        chunk.append(fields)
        chunk_lines.append(line_no)
        if len(chunk_lines) == _CHUNK_LINES:
            convert()
            chunk, chunk_lines = [], []
    convert()
    return {c: np.concatenate(parts[c]) for c in used}, np.array(line_numbers, int), texts


def recording_header(path: Path) -> tuple[int, list[str], Iterator[tuple[int, list[str]]]]:
    """A recording of ours, a header line and rows: the header's line and names, and the rows
    (line number, fields) as they are read. Comma-separated (CSV, quotes allowed) when the header
    holds a comma, else blank-separated."""
    lines = recording_lines(path)
    first = next(lines, None)
    if first is None:
        raise RecordingError(f"recording '{path}' is empty: no header line")

    def split(line: str) -> list[str]:
        return [f.strip() for f in (next(csv.reader([line])) if comma else line.split())]
    comma = "," in first[1]
    return first[0], split(first[1]), ((line_no, split(line)) for line_no, line in lines)


def named_columns(path: Path, header_line: int, header: list[str], rows: Iterable[tuple[int, list[str]]],
                  required: list[str]) -> tuple[dict[str, np.ndarray], np.ndarray, list[str]]:
    """Every column of a recording of ours by name (the required ones present and finite), the
    line of each sample, and the times as written (if there is a time column)."""
    missing = [c for c in required if c not in header]
    if missing:
        raise RecordingError(f"recording '{path}' line {header_line}: missing column(s) {', '.join(missing)}")
    time = [header.index("time")] if "time" in header else []
    columns, lines, texts = numeric_columns(path, rows, len(header), range(len(header)),
                                            lambda c: f"column {c + 1} ({header[c]})",
                                            finite={c for c, name in enumerate(header) if name in required},
                                            keep_text=time)
    if len(lines) < 2:
        raise RecordingError(f"recording '{path}': {len(lines)} samples, at least 2 needed")
    return {name: columns[i] for i, name in enumerate(header)}, lines, texts[time[0]] if time else []


def _check_time(path: Path, time: np.ndarray, lines: np.ndarray, texts: list[str], column: int) -> None:
    """Times must increase; the error names the file's lines and the times as written there."""
    if np.any(np.diff(time) <= 0):
        bad = int(np.flatnonzero(np.diff(time) <= 0)[0])
        how = "repeats" if time[bad + 1] == time[bad] else "goes back"
        raise RecordingError(f"recording '{path}' line {lines[bad + 1]}, column {column + 1} (time): time "
                             f"'{texts[bad + 1]}' {how} after '{texts[bad]}' on line {lines[bad]}: the time must increase")


def read_recording(path: os.PathLike | str) -> Recording:
    """Read a recording in our CSV format: the columns of a run's record (joint[k].q, joint[k].tau,
    joint[k].tauNominal required, as write_recording writes them), or the older names q1..qN,
    tau1..tauN, tauNominal1..tauNominalN. Every other column is in extra under its name."""
    path = Path(path)
    header_line, header, rows = recording_header(path)
    names = _joint_columns(header)
    if names is None:
        raise RecordingError(f"recording '{path}' line {header_line}: no joint columns joint[1].q.. or q1..qN (our "
                             "layout: time,joint[k].q,joint[k].tau,joint[k].tauNominal (or time,q1..qN,tau1..tauN,"
                             "tauNominal1..tauNominalN) with a header line). For another "
                             "layout give the cell a [recording] table, or --layout rtde (RTDE record.py) or "
                             "--layout ur-csv (UR's header-less CSV: time, q, qd, current, target current, target "
                             "moment)")
    required = ["time"] + [c for signal in ("q", "tau", "tauNominal") for c in names[signal]]
    cols, lines, times = named_columns(path, header_line, header, rows, required)
    _check_time(path, cols["time"], lines, times, header.index("time"))

    def stack(signal):
        return np.column_stack([cols[c] for c in names[signal]])
    extra = {c: v for c, v in cols.items() if c not in required}
    return Recording(cols["time"], stack("q"), stack("tau"), stack("tauNominal"), extra, str(path))


LEGACY_PATTERNS = {"q": "q{k}", "tau": "tau{k}", "tauNominal": "tauNominal{k}", "qd": "qd{k}", "qdd": "qdd{k}"}


def _joint_columns(header: Sequence[str]) -> dict[str, list[str]] | None:
    """Our recording's joint columns by signal (q, tau, tauNominal; qd, qdd where they are
    there), as the header names them: joint[k].q (a run record's), else the older q1..qN; None
    where it has neither."""
    n = sum(1 for c in header if c.startswith("joint[") and c.endswith("].q"))
    if n:
        names = {signal: joint_names(f"joint[k].{signal}", n) for signal in LEGACY_PATTERNS}
    else:
        n = sum(1 for c in header if c.startswith("q") and c[1:].isdigit())
        names = {signal: [pattern.format(k=k + 1) for k in range(n)] for signal, pattern in LEGACY_PATTERNS.items()}
    if n == 0:
        return None
    return {signal: columns for signal, columns in names.items()
            if signal in ("q", "tau", "tauNominal") or all(c in header for c in columns)}

