"""The reference CSV: one row per sample, header q1..qN,deviation1..deviationN.

The same format is read by the KaMdtwDetector FMU (parameter ``referenceFile``) and written by it
(``referenceOutputFile``) at the end of a teach phase. Lines starting with '#' are comments; the
whole format is defined at the top of fmu_src/kamdtw/reference_csv.h.
"""
from __future__ import annotations

from collections.abc import Iterator

import os
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ..fmi.files import write_atomic
from ..fmi.text import finite_decimal, is_finite_decimal, open_regular


MAX_SAMPLES = 1_000_000      # the FMU's limit (KAMDTW_REFERENCE_MAX_SAMPLES)
MAX_FILE_BYTES = 1 << 30     # the FMU's (reference_csv.c): larger cannot hold MAX_SAMPLES samples anyway


class ReferenceFormatError(ValueError):
    """A reference file is malformed; the message names the file, line and column."""


def header(n_joints: int) -> list[str]:
    """The column names of a reference file for n_joints joints: q1..qn, deviation1..deviationn."""
    return [f"q{k + 1}" for k in range(n_joints)] + [f"deviation{k + 1}" for k in range(n_joints)]


def write_reference(path: os.PathLike | str, q: ArrayLike, deviation: ArrayLike, comment: str | None = None) -> Path:
    """Write samples q (N, n) and deviation (N, n) as a reference file."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    deviation = np.atleast_2d(np.asarray(deviation, dtype=float))
    if q.shape != deviation.shape:
        raise ValueError(f"q has shape {q.shape} but deviation {deviation.shape}")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(deviation))):
        raise ValueError("q and deviation must be finite (a reference sample cannot be NaN or Inf)")
    lines = [f"# kamdtw reference: {q.shape[0]} samples, {q.shape[1]} joints"]
    lines += [f"# {line}" for line in (comment or "").splitlines()]
    lines.append(",".join(header(q.shape[1])))
    lines += [",".join(repr(float(v)) for v in row) for row in np.hstack([q, deviation])]
    return write_atomic(Path(path), "\n".join(lines) + "\n")


def csv_fields(path: Path, where: str, error: type[ValueError],
               max_bytes: int = MAX_FILE_BYTES) -> Iterator[tuple[int, list[str]]]:
    """(line number, comma-separated fields with blanks trimmed) of each line of the file at path
    that is not blank nor a comment ('#'): the line syntax of the reference and the threshold
    profile, as fmu_src/common/text_file.c reads it. The file is read here, whole, if it is a
    regular file of at most max_bytes (error, naming `where`, if it cannot be, or holds a NUL byte);
    its lines are split as they are asked for. Lines end with LF or CRLF; any other CR is refused
    (error, naming `where` and the line)."""
    try:
        with open_regular(path, where, error, max_bytes) as fh:
            raw = fh.read()
    except OSError as exc:
        raise error(f"cannot read {where}: {exc.strerror}") from exc
    if b"\0" in raw:
        raise error(f"{where} is not text (it contains a NUL byte)")
    return _fields(raw, where, error)


def _fields(raw: bytes, where: str, error: type[ValueError]) -> Iterator[tuple[int, list[str]]]:
    pieces = raw.decode("latin-1").split("\n")          # bytes as they are
    for line_no, line in enumerate(pieces, 1):
        if line_no < len(pieces) and line.endswith("\r"):
            line = line[:-1]
        if "\r" in line:
            raise error(f"{where} line {line_no}: a carriage return not followed by a line feed "
                        "(lines end with LF or CRLF)")
        if not line.strip(" \t") or line.lstrip(" \t").startswith("#"):
            continue
        yield line_no, [f.strip(" \t") for f in line.split(",")]


def read_reference(path: os.PathLike | str, n_joints: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Read a reference file; returns (q, deviation), each (N, n). The format is defined at the top
    of fmu_src/kamdtw/reference_csv.h; this reader refuses what the FMU's parser refuses, with the
    same messages. n_joints None takes the joint count from the header."""
    path = Path(path)
    where = f"reference file '{path}'"
    lines = csv_fields(path, where, ReferenceFormatError)

    def header_joints(fields):
        n = len(fields) // 2
        return n if len(fields) >= 2 and len(fields) % 2 == 0 and fields == header(n) else 0

    def header_error(fields, n, line_no):
        other, expected = header_joints(fields), header(n)
        pattern = f"q1..q{n},deviation1..deviation{n}"
        if other:
            return (f"{where} line {line_no}: the header is that of a reference of {other} joint"
                    f"{'' if other == 1 else 's'} (q1..q{other},deviation1..deviation{other}), but nJoints = {n}")
        for col, (want, got) in enumerate(zip(expected, fields), 1):
            if want != got:
                missing = "; is the header line missing?" if is_finite_decimal(got) else ""
                return (f"{where} line {line_no}, column {col}: header expected '{want}', found '{got[:40]}' "
                        f"(for nJoints = {n} the header is {pattern}{missing})")
        count = len(fields)
        return (f"{where} line {line_no}: header has {count} column{'' if count == 1 else 's'}, "
                f"{'expected' if count < len(expected) else 'more than the'} {len(expected)} for nJoints = {n} ({pattern})")

    names = None
    rows = []
    for line_no, fields in lines:
        if names is None:
            n = n_joints if n_joints is not None else header_joints(fields)
            if not n:
                raise ReferenceFormatError(f"{where} line {line_no}: the header is not q1..qN,deviation1..deviationN "
                                           "for any number of joints N")
            if fields != header(n):
                raise ReferenceFormatError(header_error(fields, n, line_no))
            names = header(n)
            continue
        if len(rows) >= MAX_SAMPLES:
            raise ReferenceFormatError(f"{where} line {line_no}: more than {MAX_SAMPLES} samples (the limit)")
        if len(fields) != len(names):
            raise ReferenceFormatError(f"{where} line {line_no}: {len(fields)} value{'' if len(fields) == 1 else 's'}, "
                                       f"expected {len(names)}")
        row = []
        for col, (name, field) in enumerate(zip(names, fields), 1):
            value, why = finite_decimal(field)
            if why is not None:
                raise ReferenceFormatError(f"{where} line {line_no}, column {col} ({name}): '{field[:40]}' is {why}")
            row.append(value)
        rows.append(row)
    if names is None:
        pattern = f" q1..q{n_joints},deviation1..deviation{n_joints}" if n_joints is not None else ""
        raise ReferenceFormatError(f"{where} is empty: no header line{pattern}")
    data = np.array(rows, dtype=float).reshape(-1, len(names))
    n = len(names) // 2
    return data[:, :n], data[:, n:]
