"""The reference CSV: one row per sample, header q1..qN,deviation1..deviationN, optionally followed
by qd1..qdN,qdd1..qddN (the joint velocities and accelerations, where they are known).

The same format is read by the KaMdtwDetector FMU (parameter ``referenceFile``) and written by it
(``referenceOutputFile``) at the end of a teach phase. Lines starting with '#' are comments; the
whole format is defined at the top of fmu_src/kamdtw/reference_csv.h.
"""
from __future__ import annotations

from collections.abc import Iterator
from typing import NamedTuple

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


def header(n_joints: int, motion: bool = False) -> list[str]:
    """The column names of a reference file for n_joints joints: q1..qn, deviation1..deviationn, and
    with motion qd1..qdn, qdd1..qddn after them."""
    kinds = ("q", "deviation", "qd", "qdd") if motion else ("q", "deviation")
    return [f"{kind}{k + 1}" for kind in kinds for k in range(n_joints)]


class ReferenceSamples(NamedTuple):
    """A reference file's samples, (N, n) each: qd and qdd None where the file has none."""
    q: np.ndarray
    deviation: np.ndarray
    qd: np.ndarray | None
    qdd: np.ndarray | None


def write_reference(path: os.PathLike | str, q: ArrayLike, deviation: ArrayLike, comment: str | None = None,
                    qd: ArrayLike | None = None, qdd: ArrayLike | None = None) -> Path:
    """Write samples q (N, n) and deviation (N, n) as a reference file, with the joints' velocities
    and accelerations qd, qdd (N, n) where both are given."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    deviation = np.atleast_2d(np.asarray(deviation, dtype=float))
    columns = [("q", q), ("deviation", deviation)]
    if (qd is None) != (qdd is None):
        raise ValueError("give both qd and qdd, or neither")
    if qd is not None:
        columns += [("qd", np.atleast_2d(np.asarray(qd, dtype=float))), ("qdd", np.atleast_2d(np.asarray(qdd, dtype=float)))]
    for name, values in columns[1:]:
        if values.shape != q.shape:
            raise ValueError(f"q has shape {q.shape} but {name} {values.shape}")
    if not all(np.all(np.isfinite(values)) for _, values in columns):
        raise ValueError(f"{', '.join(name for name, _ in columns)} must be finite (a reference sample cannot be NaN "
                         "or Inf)")
    lines = [f"# kamdtw reference: {q.shape[0]} samples, {q.shape[1]} joints"]
    lines += [f"# {line}" for line in (comment or "").splitlines()]
    lines.append(",".join(header(q.shape[1], qd is not None)))
    lines += [",".join(repr(float(v)) for v in row) for row in np.hstack([values for _, values in columns])]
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
    """Read a reference file; returns (q, deviation), each (N, n) (read_reference_samples gives its
    qd, qdd too). n_joints None takes the joint count from the header."""
    samples = read_reference_samples(path, n_joints)
    return samples.q, samples.deviation


def read_reference_samples(path: os.PathLike | str, n_joints: int | None = None) -> ReferenceSamples:
    """Read a reference file, with its qd and qdd where it has them. The format is defined at the top
    of fmu_src/kamdtw/reference_csv.h; this reader refuses what the FMU's parser refuses, with the
    same messages. n_joints None takes the joint count from the header."""
    path = Path(path)
    where = f"reference file '{path}'"
    lines = csv_fields(path, where, ReferenceFormatError)

    def header_joints(fields):
        count = len(fields)
        if count >= 2 and count % 2 == 0 and fields == header(count // 2):
            return count // 2
        if count >= 4 and count % 4 == 0 and fields == header(count // 4, True):
            return count // 4
        return 0

    def header_error(fields, n, line_no):
        other, expected = header_joints(fields), header(n, True)
        pattern = f"q1..q{n},deviation1..deviation{n}"
        if other:
            return (f"{where} line {line_no}: the header is that of a reference of {other} joint"
                    f"{'' if other == 1 else 's'} (q1..q{other},deviation1..deviation{other}), but nJoints = {n}")
        for col, (want, got) in enumerate(zip(expected, fields), 1):
            if want != got:
                optional = f", optionally followed by qd1..qd{n},qdd1..qdd{n}" if col > 2 * n else ""
                missing = "; is the header line missing?" if is_finite_decimal(got) else ""
                return (f"{where} line {line_no}, column {col}: header expected '{want}', found '{got[:40]}' "
                        f"(for nJoints = {n} the header is {pattern}{optional}{missing})")
        count = len(fields)
        if count < 2 * n:
            return (f"{where} line {line_no}: header has {count} column{'' if count == 1 else 's'}, expected {2 * n} "
                    f"for nJoints = {n} ({pattern})")
        if count < 4 * n:
            return (f"{where} line {line_no}: header has {count} columns, expected {2 * n} for nJoints = {n} "
                    f"({pattern}), or {4 * n} with qd1..qd{n},qdd1..qdd{n} after them")
        return (f"{where} line {line_no}: header has {count} columns, more than the {4 * n} for nJoints = {n} "
                f"({pattern},qd1..qd{n},qdd1..qdd{n})")

    names = None
    rows = []
    for line_no, fields in lines:
        if names is None:
            n = n_joints if n_joints is not None else header_joints(fields)
            if not n:
                raise ReferenceFormatError(f"{where} line {line_no}: the header is not q1..qN,deviation1..deviationN "
                                           "for any number of joints N")
            if fields not in (header(n), header(n, True)):
                raise ReferenceFormatError(header_error(fields, n, line_no))
            names = fields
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
    n = n_joints if n_joints is not None else header_joints(names)
    columns = [data[:, k * n:(k + 1) * n] for k in range(len(names) // n)]
    return ReferenceSamples(columns[0], columns[1], *(columns[2:] if len(columns) == 4 else (None, None)))
