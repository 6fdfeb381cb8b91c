"""Text files and numbers as the FMUs read them, for the Python readers of the same files (the
reference, the threshold profile) and of a robot's recordings:

- A file is opened as fmu_src/common/text_file.c opens one: without blocking (a FIFO would block
  the reader until a writer comes), and only if it is a regular file (a directory or a device such
  as /dev/zero is no text file), no larger than the reader's limit, which is checked before a byte
  is read.
- A number is a decimal number as fmu_src/common/decimal.c reads one,
  ``[+-]digits[.digits][(e|E)[+-]digits]`` with a digit before or after the point, in ASCII digits,
  rounded to the nearest double; inf, infinity and nan (any case, signed) are read, as not finite.
  Python's float() reads more (``1_0``, full-width and Arabic-Indic digits, blanks around the
  number): those are not numbers here, as they are not to the FMUs.
"""
from __future__ import annotations

import math
import os
import re
import stat
from collections.abc import Sequence
from typing import BinaryIO

import numpy as np

DECIMAL = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")
NOT_FINITE_WORDS = ("inf", "infinity", "nan")
# Written with these characters alone, a text is a number to float() (and numpy) exactly when it
# is one in DECIMAL's syntax: no blank, '_', letter but e or E, or other digits than ASCII ones
_DECIMAL_CHARACTERS = re.compile(r"[-+.0-9eE\n]*")


class NotADecimal(ValueError):
    """A text is not a number in the FMUs' syntax; ``index`` is its place in the texts given."""

    def __init__(self, index: int, text: str):
        super().__init__(f"{text[:40]!r} is not a number")
        self.index, self.text = index, text


def decimal(text: str) -> float:
    """text as the FMUs read a number: the nearest double (inf beyond a double's range), inf or nan
    for inf, infinity, nan; NotADecimal for any other text (see the module's notes)."""
    if DECIMAL.fullmatch(text) is None and (text[1:] if text[:1] in "+-" else text).lower() not in NOT_FINITE_WORDS:
        raise NotADecimal(0, text)
    return float(text)


def finite_decimal(text: str) -> tuple[float, str | None]:
    """(decimal(text), None) where text is a finite number in the FMUs' syntax; else (nan, why it is
    not one: "not a number" or "not finite"), for a reader's error naming the line and column."""
    try:
        value = decimal(text)
    except NotADecimal:
        return math.nan, "not a number"
    return (value, None) if math.isfinite(value) else (math.nan, "not finite")


def is_finite_decimal(text: str) -> bool:
    """Whether text is a number in the FMUs' syntax and its value finite."""
    return DECIMAL.fullmatch(text) is not None and math.isfinite(float(text))


def decimals(texts: Sequence[str]) -> np.ndarray:
    """decimal of each text, as an array; NotADecimal (its index) for the first that is not a number.
    (A log has millions of cells: where they are all written with the characters of numbers, numpy
    reads them at once, as float() would, correctly rounded; else one by one.)"""
    texts = list(texts)
    if _DECIMAL_CHARACTERS.fullmatch("\n".join(texts)):
        try:
            return np.array(texts, dtype=float)
        except ValueError:      # one of them is not in the syntax ("1e", "--1", ""): found below
            pass
    out = np.empty(len(texts))
    for i, t in enumerate(texts):
        try:
            out[i] = decimal(t)
        except NotADecimal:
            raise NotADecimal(i, t) from None
    return out


def not_regular(mode: int) -> str | None:
    """None for a regular file's st_mode, else why it is no text file (as text_file.c says it)."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "it is a directory, not a regular file"
    if stat.S_ISFIFO(mode):
        return "it is a FIFO (named pipe), not a regular file"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "it is a device, not a regular file"
    return "it is not a regular file"


def open_regular(path: os.PathLike | str, where: str, error: type[ValueError], max_bytes: int) -> BinaryIO:
    """The file at path opened for reading bytes, as text_file_read opens it: error("cannot open
    <where>: <reason>") if it cannot be, error("cannot read <where>: <reason>") if it is not a
    regular file or is larger than max_bytes. (A FIFO is opened without blocking, then refused.)"""
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise error(f"cannot open {where}: {exc.strerror or exc}") from None
    try:
        info = os.fstat(fd)
        why = not_regular(info.st_mode)
        if why is None and info.st_size > max_bytes:
            why = f"it is larger than {max_bytes} bytes"
        if why is not None:
            raise error(f"cannot read {where}: {why}")
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise
