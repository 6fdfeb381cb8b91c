"""How a robot's log is laid out, and reading one: delimiter, header or none, the time column and its
unit, the columns of q, of the measured and the nominal torque (or current), of qd and qdd, and
the scale factors that turn them into the unit the detector is given.

A layout is a preset, or a cell file's ``[recording]`` table (a preset with fields changed):

``kamdtw``       our CSV: a run's record, header ``time,joint[1].q..,joint[1].tau..,joint[1].tauNominal..``
                 (N·m; monitor's and replay's recording.csv), or the older ``time,q1..qN,tau1..tauN,
                 tauNominal1..tauNominalN``
``rtde``         a Universal Robots RTDE ``record.py`` log: ``timestamp``, ``actual_q_k``, measured
                 ``actual_current_k`` against the controller's ``target_current_k`` (A), k = 0..5
``rtde-torque``  the same with ``actual_current_as_torque_k`` (PolyScope 5.23 and later) against
                 ``target_moment_k`` (N·m)
``ur-csv``       UR's header-less CSV: time, q1..6, qd1..6, current1..6, target current1..6,
                 target moment1..6 (31 columns; an older layout has 25, whose columns 20-25 are
                 taken as the target current only where they fit the measured current)

A column is named (a header word, or a pattern with ``{k}`` for the joint: ``actual_q_{k}``) or
counted from 1 (``2``: joints in columns 2..7; ``[2, 3, 4, 5, 6, 7]``). Times are kept as the file
writes them, for messages; every error names the file, its line and column and the text there.
"""
from __future__ import annotations

import itertools
import math
import os
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from ...fmi.text import DECIMAL, NOT_FINITE_WORDS, decimal, open_regular
from .recording import (MAX_BYTES, MAX_LINE_BYTES, Recording, RecordingError, limits_fault, numeric_columns,
                        recording_lines)

TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
DELIMITERS = {"auto": None, ",": ",", ";": ";", "tab": "\t", "\t": "\t", "space": " ", " ": " "}
NOMINAL_SOURCES = ("columns", "model", "identified", "zero")
RATE_TOLERANCE = 0.05      # a reference and a recording whose sample steps differ by more are warned of
# A nominal column that leaves a deviation this many times the measured signal's own size (rms) explains
# nothing of it: it holds another signal (a target moment read as a current, a temperature). An honest
# nominal leaves less than the measured signal (at rest, noise against noise: sqrt(2) of it).
NOMINAL_FIT = 2.0
UNEVEN = 0.10              # steps varying by more than this fraction of the median are uneven sampling

Spec = str | int | list


class RecordingWarning(UserWarning):
    """A recording and what it is compared with do not fit (sample rate, unit): the run goes on."""


@dataclass(frozen=True)
class Layout:
    """Where a log keeps each signal and in which unit (see the module's docstring)."""
    name: str = "kamdtw"
    delimiter: str = "auto"             # ",", ";", "\t", " " (any run of blanks), "auto"
    header: bool = True
    time: str | int = "time"            # name or 1-based column
    time_unit: str = "s"
    q: Spec = "q{k}"
    measured: Spec = "tau{k}"
    nominal: Spec = "tauNominal{k}"     # or "model" / "identified" / "zero" (see nominal_source)
    qd: Spec | None = None
    qdd: Spec | None = None
    first_joint: int = 1                # the k of the first joint in {k} patterns
    q_scale: tuple = (1.0,)             # one factor, or one per joint
    measured_scale: tuple = (1.0,)
    nominal_scale: tuple = (1.0,)
    unit: str = "N·m"                   # the measured and nominal signals' unit after scaling
    filter_window: float | None = None  # s, the Savitzky-Golay window of nominal = "model" (None: the default)
    teach: tuple = ()                   # ((t0, t1), ...): the segments teach takes, in the file's time (s)
    still_ends: str = "as-logged"       # "held": the deviation held at its level where the arm stands still at the ends
    doc: str = ""                       # what the preset's columns are, for messages
    # a preset's guesses, checked against the file (a [recording] table that names the columns is taken at
    # its word): the column counts its files have (() any), and whether its nominal columns must fit the
    # measured ones (NOMINAL_FIT)
    widths: tuple = ()
    nominal_checked: bool = True

    @property
    def nominal_source(self) -> str:
        """Where the nominal signal comes from: the log's columns, the robot's model, the model identified
        from the teach logs (harness.model.dynamics_fit), or zero."""
        return self.nominal if self.nominal in NOMINAL_SOURCES[1:] else "columns"


PRESETS = {
    "kamdtw": Layout(doc="time, joint[k].q, joint[k].tau, joint[k].tauNominal for k = 1..N (N·m; or the older "
                         "q1..qN, tau1..tauN, tauNominal1..tauNominalN), with a header line"),
    "rtde": Layout(name="rtde", time="timestamp", q="actual_q_{k}", measured="actual_current_{k}",
                   nominal="target_current_{k}", first_joint=0, unit="A",
                   doc="timestamp, actual_q_0..5, actual_current_0..5 and target_current_0..5 (A) by name; "
                       "joint torques instead: preset = \"rtde-torque\" (actual_current_as_torque_k, "
                       "target_moment_k, PolyScope 5.23 and later)"),
    "rtde-torque": Layout(name="rtde-torque", time="timestamp", q="actual_q_{k}",
                          measured="actual_current_as_torque_{k}", nominal="target_moment_{k}", first_joint=0,
                          doc="timestamp, actual_q_0..5, actual_current_as_torque_0..5 and target_moment_0..5 "
                              "(N·m) by name; currents instead: preset = \"rtde\""),
    "ur-csv": Layout(name="ur-csv", delimiter=",", header=False, time=1, q=2, qd=8, measured=14, nominal=20,
                     unit="A", widths=(25, 31),
                     doc="no header; column 1 time, 2-7 q, 8-13 qd, 14-19 current, 20-25 target current (A), "
                         "26-31 target moment (N·m); an older layout has 25 columns, read as these where its "
                         "columns 20-25 fit the current as a target current"),
}

TABLE_FIELDS = ("preset", "delimiter", "header", "time", "time_unit", "q", "measured", "nominal", "qd", "qdd",
                "first_joint", "q_scale", "measured_scale", "nominal_scale", "unit", "filter_window", "teach",
                "still_ends")
STILL_ENDS = ("as-logged", "held")      # a whole log's stand-still at its start and end, as teach, calibrate, replay take it


def preset(name: str) -> Layout:
    """A preset layout by name (kamdtw, rtde, rtde-torque, ur-csv)."""
    if name not in PRESETS:
        raise RecordingError(f"no recording layout '{name}' (presets: {', '.join(PRESETS)})")
    return PRESETS[name]


def parse_duration(value: Any) -> float | None:
    """A duration as a cell file writes it: a number, or a string of seconds ("0.4 s", "400 ms");
    None if it is neither."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        match = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(s|ms|us)\s*", value)
        if match:
            return float(match.group(1)) * TIME_UNITS[match.group(2)]
    return None


def parse_layout_table(table: Any, fail: Callable[[str, str], NoReturn]) -> Layout:
    """A cell file's [recording] table as a Layout; fail(key, message) reports a bad field (it must
    raise: the scenario reader names the file and line)."""
    if not isinstance(table, dict):
        fail("recording", "must be a table")
    for key in table:
        if key not in TABLE_FIELDS:
            fail(key, f"unknown field (known: {', '.join(sorted(TABLE_FIELDS))})")
    name = table.get("preset", "kamdtw")
    if name not in PRESETS:
        fail("preset", f"{name!r} is not one of {', '.join(PRESETS)}")
    layout = PRESETS[name]
    changes: dict[str, Any] = {}
    if "delimiter" in table:
        if table["delimiter"] not in DELIMITERS:
            fail("delimiter", f"{table['delimiter']!r} is not one of ',', ';', 'tab', 'space', 'auto'")
        changes["delimiter"] = DELIMITERS[table["delimiter"]] or "auto"
    if "header" in table:
        if not isinstance(table["header"], bool):
            fail("header", f"must be true or false, got {table['header']!r}")
        changes["header"] = table["header"]
    if "time_unit" in table:
        if table["time_unit"] not in TIME_UNITS:
            fail("time_unit", f"{table['time_unit']!r} is not one of {', '.join(TIME_UNITS)}")
        changes["time_unit"] = table["time_unit"]
    if "time" in table:
        value = table["time"]
        if not (isinstance(value, str) and value) and not (isinstance(value, int) and not isinstance(value, bool)
                                                           and value >= 1):
            fail("time", f"must be a column name or a column number from 1, got {value!r}")
        changes["time"] = value
    for key in ("q", "measured", "nominal", "qd", "qdd"):
        if key in table:
            value = table[key]
            if key == "nominal" and value in NOMINAL_SOURCES[1:]:
                changes[key] = value
                continue
            problem = _spec_problem(value)
            if problem:
                extra = ', or "model", "identified" or "zero"' if key == "nominal" else ""
                fail(key, f"{problem}{extra}")
            changes[key] = value
    if "first_joint" in table:
        if table["first_joint"] not in (0, 1) or isinstance(table["first_joint"], bool):
            fail("first_joint", f"must be 0 or 1 (the k of the first joint in a {{k}} pattern), got {table['first_joint']!r}")
        changes["first_joint"] = table["first_joint"]
    for key in ("q_scale", "measured_scale", "nominal_scale"):
        if key in table:
            value = table[key]
            values = value if isinstance(value, list) else [value]
            if not values or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                                     and v != 0 for v in values):
                fail(key, f"must be a number that is not zero, or a list of them (one per joint), got {value!r}")
            changes[key] = tuple(float(v) for v in values)
    if "unit" in table:
        if not isinstance(table["unit"], str) or not table["unit"].strip():
            fail("unit", f"must be a unit's name (e.g. \"N·m\", \"A\", \"%\"), got {table['unit']!r}")
        changes["unit"] = table["unit"].strip()
    if "filter_window" in table:
        seconds = parse_duration(table["filter_window"])
        if seconds is None or not 0 < seconds <= 10:
            fail("filter_window", f"must be a duration in (0, 10] s (e.g. 0.05 or \"50 ms\"), got {table['filter_window']!r}")
        changes["filter_window"] = seconds
    if "teach" in table:
        segments = table["teach"]
        if not isinstance(segments, list) or not segments:
            fail("teach", "must be a list of [from, to] times (s, in the file's time)")
        pairs = []
        for i, pair in enumerate(segments):
            start, end = [parse_duration(v) for v in pair] if isinstance(pair, list) and len(pair) == 2 else [None, None]
            if start is None or end is None or start >= end:
                fail("teach", f"entry {i + 1} must be [from, to] with from < to, got {pair!r}")
            pairs.append((start, end))
        changes["teach"] = tuple(pairs)
    if "still_ends" in table:
        if table["still_ends"] not in STILL_ENDS:
            fail("still_ends", f"{table['still_ends']!r} is not one of {', '.join(repr(v) for v in STILL_ENDS)}")
        changes["still_ends"] = table["still_ends"]
    unit = changes.get("unit", layout.unit)
    if changes.get("nominal") == "model" and not same_unit(unit, "N·m"):
        fail("nominal", f"\"model\" gives joint torques in N·m, but the measured signal is in {unit}: give "
             "measured_scale (e.g. torque constant × gear ratio, N·m per A, one per joint) and unit = \"N·m\"")
    if not changes:
        return layout
    if changes.keys() & {"time", "q", "measured", "nominal", "qd", "qdd", "header", "delimiter"}:
        changes["widths"] = ()              # the table says where the columns are: any count that holds them
    if "nominal" in changes:
        changes["nominal_checked"] = False
    changed = replace(layout, **changes)
    return replace(changed, name=f"{name} as the [recording] table changes it", doc=describe(changed))


def describe(layout: Layout) -> str:
    """What a layout's columns are, in words, for messages."""
    def spec(value):
        if isinstance(value, int):
            return f"columns {value}.. (one per joint)"
        if isinstance(value, str):
            return f"'{value}' with k from {layout.first_joint}"
        return ", ".join(map(str, value))
    parts = [f"time {spec(layout.time) if isinstance(layout.time, str) else f'column {layout.time}'} ({layout.time_unit})",
             f"q {spec(layout.q)}", f"measured {spec(layout.measured)}"]
    parts.append(f"nominal {layout.nominal if layout.nominal_source != 'columns' else spec(layout.nominal)} ({layout.unit})")
    return ", ".join(parts) + ("" if layout.header else "; no header line")


def _spec_problem(value: Any) -> str | None:
    """Why value is not a column spec (None if it is one)."""
    if isinstance(value, bool):
        return f"must be a column pattern with {{k}}, a column number, or a list of names or numbers, got {value!r}"
    if isinstance(value, int):
        return None if value >= 1 else f"column numbers start at 1, got {value}"
    if isinstance(value, str):
        return None if "{k}" in value else f"a name pattern needs {{k}} where the joint's number goes, got {value!r}"
    if isinstance(value, list) and value and (all(isinstance(v, str) and v for v in value) or
                                              all(isinstance(v, int) and not isinstance(v, bool) and v >= 1
                                                  for v in value)):
        return None
    return f"must be a column pattern with {{k}}, a column number, or a list of names or numbers, got {value!r}"


# ------------------------------------------------------------------------------------------ reading
@dataclass
class LogRecording(Recording):
    """A recording read through a layout: the Recording, plus where each sample was in the file,
    the times as written, qd and qdd where the log has them, and the signals' unit."""
    lines: np.ndarray = field(default_factory=lambda: np.zeros(0, int))   # the file's line of each sample
    time_text: list = field(default_factory=list)                          # the time as written
    qd: np.ndarray | None = None
    qdd: np.ndarray | None = None
    unit: str = ""
    layout: str = ""

    @property
    def step(self) -> float:
        """The median sample step, s."""
        return float(np.median(np.diff(self.time))) if len(self.time) > 1 else 0.0

    @property
    def steps(self) -> np.ndarray:
        """The step each sample is fed with: the time since the previous sample (the first: the median)."""
        return np.r_[self.step, np.diff(self.time)]

    @property
    def uneven(self) -> bool:
        """Whether the steps vary by more than UNEVEN of the median."""
        return bool(np.any(np.abs(np.diff(self.time) - self.step) > UNEVEN * self.step))

    def where(self, i: int) -> str:
        """Sample i as the file has it: its line and time as written."""
        return f"line {int(self.lines[i])} (time {self.time_text[i]})"

    def segment(self, t0: float | None, t1: float | None) -> LogRecording:
        """The samples with t0 <= time <= t1 (seconds in the file's own time); RecordingError if none."""
        lo = -np.inf if t0 is None else t0
        hi = np.inf if t1 is None else t1
        keep = (self.time >= lo) & (self.time <= hi)
        if keep.sum() < 2:
            span = f"from {'the start' if t0 is None else f'{t0:g} s'} to {'the end' if t1 is None else f'{t1:g} s'}"
            raise RecordingError(f"recording '{self.source}': {int(keep.sum())} samples {span} (the file's time runs "
                                 f"from {self.time_text[0]} to {self.time_text[-1]}): a segment needs at least 2")
        def pick(a):
            return None if a is None else a[keep]
        return LogRecording(self.time[keep], self.q[keep], self.tau[keep], self.tau_nominal[keep],
                            {k: v[keep] for k, v in self.extra.items()}, self.source, self.lines[keep],
                            [t for t, k in zip(self.time_text, keep) if k], pick(self.qd), pick(self.qdd), self.unit,
                            self.layout)


    def resampled(self, step: float) -> LogRecording:
        """The recording at another sample step: every signal interpolated linearly onto the times
        time[0], time[0] + step, ... up to its last; each new sample keeps the file line of the one
        nearest it, for messages, and its time written as computed."""
        grid = self.time[0] + step * np.arange(int(np.floor((self.time[-1] - self.time[0]) / step * (1 + 1e-12))) + 1)
        def at(a):
            return None if a is None else np.column_stack([np.interp(grid, self.time, a[:, k]) for k in range(a.shape[1])])
        nearest = np.clip(np.searchsorted(self.time, grid), 1, len(self.time) - 1)
        nearest -= (grid - self.time[nearest - 1]) < (self.time[nearest] - grid)
        return LogRecording(grid, at(self.q), at(self.tau), at(self.tau_nominal),
                            {k: np.interp(grid, self.time, v) if v.ndim == 1 else at(v) for k, v in self.extra.items()},
                            self.source, self.lines[nearest], [f"{t:.9g}" for t in grid], at(self.qd), at(self.qdd),
                            self.unit, self.layout)


def _split(line: str, delimiter: str) -> list[str]:
    if delimiter == " ":
        return line.split()
    return [f.strip().strip('"') for f in line.split(delimiter)]


def _looks_numeric(fields: list[str]) -> bool:
    return bool(fields) and all(DECIMAL.fullmatch(f) for f in fields)


def read_log(path: os.PathLike | str, layout: Layout | str = "kamdtw", n_joints: int = 6,
             robot: Any = None) -> LogRecording:
    """Read a robot's log through a layout (a Layout or a preset's name) for an arm of n_joints;
    RecordingError names the file, line, column and the text at fault. With robot (a
    harness.model.robots.Robot) every joint position must lie within its limits, as in a cell
    file's [task] (q in degrees without q_scale is told so)."""
    path = Path(path)
    layout = preset(layout) if isinstance(layout, str) else layout
    lines = recording_lines(path)
    first = next(lines, None)
    if first is None:
        raise RecordingError(f"recording '{path}' is empty: no samples")
    delimiter = layout.delimiter
    if delimiter == "auto":
        delimiter = next((d for d in (",", ";", "\t") if d in first[1]), " ")
    header: list[str] | None = None
    header_line = 0
    if layout.header:
        header_line, text = first
        header = _split(text, delimiter)
        if _looks_numeric(header):
            raise RecordingError(
                f"recording '{path}' line {header_line}: numbers where a header line is expected (layout "
                f"{layout.name}: {layout.doc}). For a file without a header give the cell a [recording] table "
                "(preset = \"ur-csv\" for UR's header-less layout: time, q, qd, current, target current, target moment)")
        first = next(lines, None)
    second = next(lines, None) if first is not None else None
    if first is None or second is None:
        raise RecordingError(f"recording '{path}': {0 if first is None else 1} samples, at least 2 needed")
    width = len(header) if header is not None else len(_split(first[1], delimiter))
    where = f"line {header_line}" if header is not None else f"line {first[0]}"
    if layout.widths and width not in layout.widths:
        counts = " or ".join(map(str, layout.widths))
        raise RecordingError(f"recording '{path}' {where}: {width} columns, but a file of layout {layout.name} has "
                             f"{counts} ({layout.doc}): for another layout give the cell a [recording] table that "
                             "names the columns")

    def columns(signal: str, spec: Spec, count: int) -> list[int]:
        """0-based columns of a signal, or RecordingError naming what the layout expects."""
        if isinstance(spec, int):
            wanted: list = list(range(spec, spec + count))
        elif isinstance(spec, str):
            wanted = [spec.format(k=k + layout.first_joint) for k in range(count)]
        else:
            wanted = list(spec)
        if isinstance(spec, int) and spec + count - 1 > width:
            span = f"column {spec}" if count == 1 else f"columns {spec}-{spec + count - 1}"
            raise RecordingError(f"recording '{path}' {where}: {width} columns, but {signal} is expected in {span} "
                                 f"(layout {layout.name}: {layout.doc})")
        if len(wanted) != count:
            raise RecordingError(f"recording '{path}': {len(wanted)} {signal} columns for an arm of {count} joints")
        found = []
        for w in wanted:
            if isinstance(w, int):
                if w > width:
                    raise RecordingError(f"recording '{path}' {where}: {width} columns, but {signal} is expected in "
                                         f"column {w} (layout {layout.name}: {layout.doc})")
                found.append(w - 1)
            else:
                if header is None:
                    raise RecordingError(f"recording '{path}': {signal} column '{w}' is named, but the layout has no "
                                         "header line (give column numbers, or header = true)")
                if w not in header:
                    shown = ", ".join(header[:12]) + (", ..." if len(header) > 12 else "")
                    raise RecordingError(f"recording '{path}' {where}: no column '{w}' for {signal} (layout "
                                         f"{layout.name}: {layout.doc}; the header has {shown})")
                found.append(header.index(w))
        return found

    def name(c: int) -> str:
        return f"column {c + 1} ({header[c]})" if header is not None else f"column {c + 1}"

    def scaled(signal: str, data: np.ndarray, factors: tuple) -> np.ndarray:
        if len(factors) not in (1, data.shape[1]):
            raise RecordingError(f"recording '{path}': {signal}_scale has {len(factors)} factors for {data.shape[1]} joints")
        return data * np.asarray(factors, float)

    n = n_joints
    time_col = columns("time", layout.time, 1)[0]
    wanted = {"q": layout.q, "measured": layout.measured, "nominal": layout.nominal, "qd": layout.qd, "qdd": layout.qdd}
    if header is not None and layout.first_joint == 1:     # our recording, by the FMUs' names or the older ones
        wanted = {signal: _our_columns(spec, header) for signal, spec in wanted.items()}
    optional = set()          # our recordings hold the robot's qd, qdd where the run had them (else nan)
    if layout.name == "kamdtw" and header is not None:
        for signal in ("qd", "qdd"):
            for pattern in (f"joint[{{k}}].{signal}", signal + "{k}"):
                if wanted[signal] is None and all(pattern.format(k=k + 1) in header for k in range(n_joints)):
                    wanted[signal] = pattern
                    optional.add(signal)
    if layout.nominal_source != "columns":
        wanted["nominal"] = None        # "model" is filled in by nominal_from_model, "zero" stays zero
    where_is = {signal: columns(signal, spec, n) for signal, spec in wanted.items() if spec is not None}
    # only the columns used are kept, as numbers; the times also as written, for messages
    signal_of: dict[int, str] = {time_col: "time"}
    for signal, cols in where_is.items():
        for c in cols:
            signal_of.setdefault(c, signal)
    rows = _whole_rows(path, ((line_no, _split(text, delimiter))
                              for line_no, text in itertools.chain([first, second], lines)), width, sorted(signal_of))
    column, line_numbers, texts = numeric_columns(
        path, rows, width, sorted(signal_of), name, finite={c for c, s in signal_of.items() if s not in optional},
        keep_text=[time_col],
        width_note=f" (as {'the header' if header is not None else f'line {first[0]}'} has)", signal_of=signal_of)
    time_text = texts[time_col]

    def values(cols: list[int]) -> np.ndarray:
        return np.column_stack([column[c] for c in cols])

    time = column[time_col] * TIME_UNITS[layout.time_unit]
    repeats = _logged_twice(time, [column[c] for c in sorted(signal_of)])
    if repeats.size:        # a logger that wrote a sample twice: the copy says nothing new
        _warn_logged_twice(path, [int(line_numbers[k]) for k in repeats], [int(line_numbers[k - 1]) for k in repeats])
        keep = np.ones(len(time), bool)
        keep[repeats] = False
        column = {c: read[keep] for c, read in column.items()}
        line_numbers = line_numbers[keep]
        time_text = [text for text, kept in zip(time_text, keep) if kept]
        time = time[keep]
    steps = np.diff(time)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0])
        how = "repeats" if steps[i] == 0 else "goes back"
        raise RecordingError(f"recording '{path}' line {line_numbers[i + 1]}, {name(time_col)}: time '{time_text[i + 1]}' "
                             f"{how} after '{time_text[i]}' on line {line_numbers[i]}: the time must increase "
                             "(a log of several runs? split it into files, one run each)")
    q = scaled("q", values(where_is["q"]), layout.q_scale)
    if robot is not None:
        fault = limits_fault(q, robot, hint=layout.q_scale == (1.0,))
        if fault is not None:
            i, k, why = fault
            c = where_is["q"][k]
            raise RecordingError(f"recording '{path}' line {line_numbers[i]}, {name(c)}: {why}")
    measured = scaled("measured", values(where_is["measured"]), layout.measured_scale)
    nominal = scaled("nominal", values(where_is["nominal"]), layout.nominal_scale) \
        if "nominal" in where_is else np.zeros_like(measured)
    for signal in optional:       # nan where the run had none: the log has none
        if not np.isfinite(values(where_is[signal])).all():
            del where_is[signal]
    if "nominal" in where_is and layout.nominal_checked:
        _check_nominal_fits(path, layout, measured, nominal, [name(c) for c in where_is["measured"]],
                            [name(c) for c in where_is["nominal"]])
    qd = values(where_is["qd"]) * np.asarray(layout.q_scale) if "qd" in where_is else None
    qdd = values(where_is["qdd"]) * np.asarray(layout.q_scale) if "qdd" in where_is else None
    return LogRecording(time, q, measured, nominal, {}, str(path), line_numbers, time_text,
                        qd, qdd, layout.unit, layout.name)


# the older names of our recording's joint columns, and the FMUs' (a run record's: write_recording)
OUR_COLUMNS = {"q{k}": "joint[{k}].q", "tau{k}": "joint[{k}].tau", "tauNominal{k}": "joint[{k}].tauNominal",
               "qd{k}": "joint[{k}].qd", "qdd{k}": "joint[{k}].qdd"}


def _our_columns(spec: Spec | None, header: list[str]) -> Spec | None:
    """A column pattern of our recordings (q{k} ...) as the header names it: by the FMU's name
    (joint[{k}].q) where the header has that and not the older one; any other spec as it is."""
    if not isinstance(spec, str) or spec not in OUR_COLUMNS:
        return spec
    named = OUR_COLUMNS[spec]
    return named if spec.format(k=1) not in header and named.format(k=1) in header else spec


def _whole_rows(path: Path, rows: Iterator[tuple[int, list[str]]], width: int, used: list[int]
                ) -> Iterator[tuple[int, list[str]]]:
    """The rows of a log, its last one left out, with a RecordingWarning naming its line, where it
    is cut short: a logger stopped in the middle of writing it (too few values, all numbers but the
    last, which may be cut; or all of them with the last no number). Any other row is passed on as
    it is, for numeric_columns to judge."""
    held = next(rows, None)
    if held is None:
        return
    for row in rows:
        yield held
        held = row
    line_no, fields = held
    numbers = [bool(DECIMAL.fullmatch(f)) or f.lstrip("+-").lower() in NOT_FINITE_WORDS for f in fields]
    short = len(fields) < width and all(numbers[:-1])
    cut_in_last = len(fields) == width and all(numbers[c] for c in used if c < width - 1) and not numbers[-1]
    if not (short or cut_in_last):
        yield held
        return
    import warnings
    how = f"{len(fields)} of {width} values" if short else f"its last value '{fields[-1][:40]}' is cut"
    warnings.warn(RecordingWarning(f"recording '{path}' line {line_no}: the last line is cut short ({how}): left "
                                   "out (a logger stopped while writing it)"), stacklevel=3)


def _check_nominal_fits(path: Path, layout: Layout, measured: np.ndarray, nominal: np.ndarray,
                        measured_names: list[str], nominal_names: list[str]) -> None:
    """RecordingError where a preset's nominal column leaves a deviation over NOMINAL_FIT times the
    measured signal's rms: the column holds another signal than the layout says."""
    with np.errstate(over="ignore", invalid="ignore"):
        own = np.sqrt(np.mean(measured ** 2, axis=0))
        left = np.sqrt(np.mean((measured - nominal) ** 2, axis=0))
    for k in range(measured.shape[1]):
        if np.isfinite(left[k]) and left[k] > NOMINAL_FIT * own[k] + 1e-12:
            raise RecordingError(
                f"recording '{path}': {nominal_names[k]} does not fit joint {k + 1}'s nominal of layout {layout.name} "
                f"({layout.doc}): measured - nominal has an rms of {left[k]:.4g} where {measured_names[k]}, the "
                f"measured signal, has {own[k]:.4g}; the column holds another signal. Give the cell a [recording] "
                "table: nominal = \"zero\" or \"model\", or the columns that hold the nominal")


def measured_motion(rec: LogRecording) -> tuple[np.ndarray, np.ndarray] | None:
    """qd and qdd as the log measures them, for a detector fed with them (velocity.source 1): qdd
    differentiated from the log's qd (centred Savitzky-Golay, DEFAULT_FILTER_WINDOW: the log is
    offline) where it has qd alone; None where it has no qd."""
    if rec.qd is None:
        return None
    if rec.qdd is not None:
        return rec.qd, rec.qdd
    from scipy.signal import savgol_filter
    samples = _filter_samples(rec, int(round(DEFAULT_FILTER_WINDOW / rec.step)) | 1)
    if samples < 3:
        return None
    return rec.qd, savgol_filter(rec.qd, samples, min(2, samples - 1), deriv=1, delta=rec.step, axis=0)


def sniff_layout(path: os.PathLike | str) -> Layout:
    """The preset a log is most likely in, for replay without a [recording] table: rtde if its
    header names actual_q_0, else ours."""
    try:
        with open_regular(path, f"recording '{path}'", RecordingError, MAX_BYTES) as fh:
            head = fh.read(8192).decode("utf-8", errors="replace")
    except (RecordingError, OSError):
        return PRESETS["kamdtw"]      # read_log says what is wrong with it
    if "actual_q_0" in head:
        return PRESETS["rtde-torque"] if "actual_current_as_torque_0" in head and "actual_current_0" not in head \
            else PRESETS["rtde"]
    return PRESETS["kamdtw"]


# ------------------------------------------------------------------------------ nominal from a model
DEFAULT_FILTER_WINDOW = 0.05   # s; at least FILTER_MIN_SAMPLES of a log's step, at most the log
FILTER_MIN_SAMPLES = 5         # a cubic's second derivative needs more than four


def _filter_samples(rec: LogRecording, samples: int) -> int:
    """A Savitzky-Golay window of `samples` (odd) widened to FILTER_MIN_SAMPLES and narrowed to the
    log's samples (the largest odd count it has)."""
    samples = max(FILTER_MIN_SAMPLES, samples)
    if samples > len(rec.time):
        samples = len(rec.time) if len(rec.time) % 2 else len(rec.time) - 1
    return samples


def derivatives(rec: LogRecording, window: float | None) -> tuple[np.ndarray, np.ndarray, int]:
    """qd and qdd of a log (its own where it has them), else from q by a Savitzky-Golay filter:
    cubic, centred (no delay: the log is offline), `window` s long rounded to an odd number of
    samples of the median step. None: DEFAULT_FILTER_WINDOW, widened to FILTER_MIN_SAMPLES and
    narrowed to the log; a window the cell file gives must come to FILTER_MIN_SAMPLES.. the log's
    samples at its step (RecordingError). Returns (qd, qdd, samples in the window)."""
    from scipy.signal import savgol_filter
    step = rec.step
    given = window is not None
    samples = int(round((DEFAULT_FILTER_WINDOW if window is None else window) / step)) | 1
    if given and not FILTER_MIN_SAMPLES <= samples <= len(rec.time):
        raise RecordingError(f"recording '{rec.source}': [recording] filter_window = {window:g} s is {samples} samples at "
                             f"the log's step of {step:.6g} s: the filter of q takes {FILTER_MIN_SAMPLES} to the log's "
                             f"{len(rec.time)} samples ({FILTER_MIN_SAMPLES * step:.6g} s to {len(rec.time) * step:.6g} s)")
    samples = _filter_samples(rec, samples)
    if samples < FILTER_MIN_SAMPLES:
        raise RecordingError(f"recording '{rec.source}': {len(rec.time)} samples, too few to differentiate q")
    qd = rec.qd if rec.qd is not None else savgol_filter(rec.q, samples, 3, deriv=1, delta=step, axis=0)
    qdd = rec.qdd if rec.qdd is not None else savgol_filter(rec.q, samples, 3, deriv=2, delta=step, axis=0)
    return qd, qdd, samples


def nominal_from_model(rec: LogRecording, robot: Any, window: float | None, coulomb_velocity: float = 0.01) -> np.ndarray:
    """tau_nominal of a log from the robot's model (N·m): pinocchio's RNEA on the measured q and the
    filtered qd, qdd (derivatives), plus the drive's armature (armature·qdd), viscous (viscous·qd)
    and Coulomb friction (coulomb·tanh(qd / coulomb_velocity)), as RobotDynamics' nominal model."""
    import pinocchio as pin
    qd, qdd, _ = derivatives(rec, window)
    data = robot.model.createData()
    d = robot.drive
    tau = np.array([pin.rnea(robot.model, data, q, v, a) for q, v, a in zip(rec.q, qd, qdd)])
    return tau + d.armature * qdd + d.viscous * qd + d.coulomb * np.tanh(qd / coulomb_velocity)


# ------------------------------------------------------------------------- what a reference states
def same_unit(a: str, b: str) -> bool:
    """Whether two unit names mean the same (N·m, Nm, N m, N*m are one)."""
    def norm(u):
        return re.sub(r"[\s·*.]", "", u.strip()).lower()
    return norm(a) == norm(b)


def reference_comment(step: float, unit: str, source: str) -> str:
    """The comment lines a reference carries: its sample step and rate, its signal unit, its source."""
    return f"sample step: {step:.9g} s ({1 / step:.6g} Hz)\nunit: {unit}\nsource: {source}"


def reference_info(path: os.PathLike | str) -> tuple[float | None, str | None]:
    """The sample step (s) and unit a reference's header comment states (None where it states none)."""
    step = unit = None
    try:
        with open_regular(path, f"reference file '{path}'", RecordingError, MAX_BYTES) as fh:
            while (line := fh.readline(MAX_LINE_BYTES).decode("utf-8", errors="replace")).lstrip().startswith("#"):
                body = line.lstrip()[1:].strip()
                if body.startswith("sample step:"):
                    try:
                        value = decimal(body.split(":", 1)[1].split()[0])
                        step = value if math.isfinite(value) and value > 0 else None
                    except (ValueError, IndexError):
                        pass
                elif body.startswith("unit:"):
                    unit = body.split(":", 1)[1].strip() or None
    except (RecordingError, OSError):
        pass
    return step, unit


def mismatches(reference: os.PathLike | str, step: float, unit: str, what: str) -> list[str]:
    """What differs between a reference (its header comment) and a recording's sample step and unit."""
    ref_step, ref_unit = reference_info(reference)
    found = []
    if ref_step and step and abs(ref_step - step) > RATE_TOLERANCE * ref_step:
        found.append(f"the reference '{reference}' was taught at {1 / ref_step:.4g} Hz (step {ref_step:g} s), "
                     f"{what} is sampled at {1 / step:.4g} Hz (step {step:g} s): the window and the matching's "
                     "time warping see the motions at other speeds")
    if ref_unit and unit and not same_unit(ref_unit, unit):
        found.append(f"the reference '{reference}' holds deviations in {ref_unit}, {what} in {unit}: "
                     "costs compare numbers of different units (teach from a recording in the same unit)")
    return found


def at_reference_rate(rec: LogRecording, reference: os.PathLike | str, what: str) -> LogRecording:
    """A calibration recording at the sample step of the reference it is calibrated against:
    resampled (LogRecording.resampled) where the two differ by more than RATE_TOLERANCE, with a
    RecordingWarning saying so (costs at another rate are not the costs the detector will see)."""
    ref_step, _ = reference_info(reference)
    step = rec.step
    if not ref_step or not step or abs(ref_step - step) <= RATE_TOLERANCE * ref_step:
        return rec
    import warnings
    warnings.warn(RecordingWarning(f"{what} is sampled at {1 / step:.4g} Hz (step {step:g} s), the reference "
                                   f"'{reference}' at {1 / ref_step:.4g} Hz: resampled to the reference's step for "
                                   "calibration"), stacklevel=2)
    return rec.resampled(ref_step)


def _logged_twice(time: np.ndarray, columns: list[np.ndarray]) -> np.ndarray:
    """The rows that repeat the row before them exactly: the same time and the same value in every
    column read (NaN equal to NaN)."""
    same = time[1:] == time[:-1]
    for values in columns:
        if not same.any():
            break
        same &= (values[1:] == values[:-1]) | (np.isnan(values[1:]) & np.isnan(values[:-1]))
    return np.flatnonzero(same) + 1


def _warn_logged_twice(path: os.PathLike | str, lines: list[int], originals: list[int]) -> None:
    import warnings
    shown = ", ".join(f"line {a} repeats line {b}" for a, b in list(zip(lines, originals))[:3])
    more = f" and {len(lines) - 3} more" if len(lines) > 3 else ""
    warnings.warn(RecordingWarning(f"recording '{path}': {len(lines)} sample{'s' if len(lines) > 1 else ''} logged "
                                   f"twice ({shown}{more}): each is read once"), stacklevel=3)


def warn_mismatches(reference: os.PathLike | str, step: float, unit: str, what: str) -> None:
    """Warn (RecordingWarning) of each mismatch between a reference and a recording."""
    import warnings
    for message in mismatches(reference, step, unit, what):
        warnings.warn(RecordingWarning(message), stacklevel=2)


def read_rtde(path: os.PathLike | str, n_joints: int = 6) -> Recording:
    """Read a Universal Robots RTDE log (record.py): measured against the controller's target currents
    (actual_current_k, target_current_k, A), or, where the log has no currents, the joint torques
    (actual_current_as_torque_k, target_moment_k, N·m); times as the log has them."""
    return read_log(path, sniff_layout(path) if Path(path).is_file() else "rtde", n_joints)
