"""The reference CSV: one row per sample, header q1..qN,deviation1..deviationN.

The same format is read by the KaMdtwDetector FMU (parameter ``referenceFile``) and written by it
(``referenceOutputFile``) at the end of a teach phase. Lines starting with '#' are comments.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..fmi.files import write_atomic


class ReferenceFormatError(ValueError):
    """A reference file is malformed; the message names the file, line and column."""


def header(n_joints: int) -> list[str]:
    return [f"q{k + 1}" for k in range(n_joints)] + [f"deviation{k + 1}" for k in range(n_joints)]


def write_reference(path, q, deviation, comment: str | None = None) -> Path:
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


def read_reference(path, n_joints: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Read a reference file; returns (q, deviation), each (N, n)."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise ReferenceFormatError(f"cannot open reference file '{path}': {exc.strerror}") from exc
    names = None
    rows = []
    for line_no, line in enumerate(lines, 1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        fields = [f.strip() for f in text.split(",")]
        if names is None:
            n = n_joints if n_joints is not None else len(fields) // 2
            expected = header(n)
            for col, (want, got) in enumerate(zip(expected, fields), 1):
                if want != got:
                    raise ReferenceFormatError(
                        f"reference file '{path}' line {line_no}, column {col}: header expected '{want}', found '{got}'")
            if len(fields) != len(expected):
                raise ReferenceFormatError(
                    f"reference file '{path}' line {line_no}: header has {len(fields)} columns, expected {len(expected)}")
            names = expected
            continue
        if len(fields) != len(names):
            raise ReferenceFormatError(
                f"reference file '{path}' line {line_no}: {len(fields)} values, expected {len(names)}")
        row = []
        for col, (name, field) in enumerate(zip(names, fields), 1):
            try:
                value = float(field)
            except ValueError:
                raise ReferenceFormatError(
                    f"reference file '{path}' line {line_no}, column {col} ({name}): '{field}' is not a number") from None
            if not math.isfinite(value):
                raise ReferenceFormatError(
                    f"reference file '{path}' line {line_no}, column {col} ({name}): '{field}' is not finite")
            row.append(value)
        rows.append(row)
    if names is None:
        raise ReferenceFormatError(f"reference file '{path}' is empty: no header line")
    data = np.array(rows, dtype=float).reshape(-1, len(names))
    n = len(names) // 2
    return data[:, :n], data[:, n:]
