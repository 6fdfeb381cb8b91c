"""Fields of a TOML file read and checked one by one, for every TOML reader of the harness (cell
and scenario files, robot tables, benchmark specs): each field's type and range, with errors that
name the file, the line (tomllib gives none: the key is looked up in the text) and the field as
``[section].key``. A reader raises its own error class (a ValueError)."""
from __future__ import annotations

import math
import re
from collections.abc import Collection, Sequence
from typing import Any, NoReturn


def line_of(text: str, key: str, section: str | None, occurrence: int = 0) -> int | None:
    """Best line (1-based) for a key inside a [section] (or the occurrence-th [[section]]): the key's
    own line, else the header of a table under it ([section.key...]), else the section's header;
    None if the file has none of them."""
    lines = text.splitlines()
    start: int | None = 0
    seen = -1
    if section:
        pattern = re.compile(r"^\s*\[\[?\s*" + re.escape(section) + r"\s*\]\]?\s*(#.*)?$")
        for i, line in enumerate(lines):
            if pattern.match(line):
                seen += 1
                if seen == occurrence:
                    start = i
                    break
        else:
            start = None
    if start is not None:
        for i in range(start, len(lines)):
            if i > start and section and lines[i].lstrip().startswith("["):
                break
            if re.match(r"^\s*" + re.escape(key) + r"\s*=", lines[i]):
                return i + 1
    below = re.compile(r"^\s*\[\[?\s*" + re.escape(f"{section}.{key}" if section else key) + r"\s*[\].]")
    for i, line in enumerate(lines):
        if below.match(line):
            return i + 1
    return None if start is None else start + 1


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _interval(low: float | None, high: float | None) -> str:
    return f"[{'-inf' if low is None else low}, {'inf' if high is None else high}]"


class FieldReader:
    """Reads the fields of one TOML text (from path); fail raises `error` naming the file, line and field."""
    error: type[ValueError] = ValueError

    def __init__(self, text: str, path: str):
        self.text, self.path = text, path

    def fail(self, section: str | None, key: str, message: str, occurrence: int = 0) -> NoReturn:
        """Raise the reader's error naming the file, the line of the key (in its occurrence-th section)
        and the field."""
        where = f"[{section}]." if section else ""
        line = line_of(self.text, key, section, occurrence)
        at = f" line {line}" if line is not None else ""
        raise self.error(f"{self.path}{at}: {where}{key}: {message}")

    def table(self, data: dict, section: str | None, key: str, occurrence: int = 0) -> dict:
        """data[key], a table ({} if absent)."""
        value = data.get(key, {})
        if not isinstance(value, dict):
            self.fail(section, key, f"must be a table, got {value!r}", occurrence)
        return value

    def check_number(self, section: str | None, key: str, value: Any, *, integer: bool = False,
                     low: float | None = None, high: float | None = None, occurrence: int = 0,
                     what: str = "") -> Any:
        """value, a finite number (an integer with integer=True) in [low, high]; what prefixes the
        message (an entry of a list)."""
        if not _is_number(value) or (integer and not isinstance(value, int)):
            self.fail(section, key, f"{what}must be {'an integer' if integer else 'a number'}, got {value!r}", occurrence)
        if not math.isfinite(value):
            self.fail(section, key, f"{what}must be a finite number, got {value!r}", occurrence)
        if (low is not None and value < low) or (high is not None and value > high):
            self.fail(section, key, f"{what}{value!r} is out of range {_interval(low, high)}", occurrence)
        return value

    def number(self, table: dict, section: str | None, key: str, default: Any, *, integer: bool = False,
               low: float | None = None, high: float | None = None, occurrence: int = 0) -> Any:
        """table[key], a finite number (an integer with integer=True) in [low, high]; default if absent."""
        if key not in table:
            return default
        return self.check_number(section, key, table[key], integer=integer, low=low, high=high, occurrence=occurrence)

    def numbers(self, table: dict, section: str | None, key: str, default: Sequence | None, *,
                length: int | None = None, least: int = 1, integer: bool = False, low: float | None = None,
                high: float | None = None, occurrence: int = 0) -> list:
        """table[key], a list of finite numbers (`length` of them, or at least `least`), each in [low,
        high]; default if absent (required if None)."""
        if key not in table:
            if default is None:
                self.fail(section, key, "is required", occurrence)
            return list(default)
        value = table[key]
        count = f"{length} " if length is not None else f"{least} or more " if least > 0 else ""
        kind = "integers" if integer else "numbers"
        if not isinstance(value, list) or (length is not None and len(value) != length) or len(value) < least:
            self.fail(section, key, f"must be a list of {count}{kind}, got {value!r}", occurrence)
        return [self.check_number(section, key, v, integer=integer, low=low, high=high, occurrence=occurrence,
                                  what=f"entry {i + 1}: ") for i, v in enumerate(value)]

    def vector(self, table: dict, section: str | None, key: str, length: int, default: tuple | None = None,
               occurrence: int = 0) -> tuple[float, ...]:
        """table[key], a list of `length` finite numbers, as a tuple; default if absent (required if None)."""
        if key not in table:
            if default is None:
                self.fail(section, key, "is required", occurrence)
            return default
        value = table[key]
        if not isinstance(value, list) or len(value) != length or \
                not all(_is_number(v) and math.isfinite(v) for v in value):
            self.fail(section, key, f"must be a list of {length} numbers, got {value!r}", occurrence)
        return tuple(float(v) for v in value)

    def choice(self, table: dict, section: str | None, key: str, options: Sequence[str], default: str | None,
               occurrence: int = 0) -> str:
        """table[key] (default if absent; required if None), one of options."""
        value = table.get(key, default)
        if not isinstance(value, str) or value not in options:
            self.fail(section, key, f"{value!r} is not one of {', '.join(options)}", occurrence)
        return value

    def names(self, table: dict, section: str | None, key: str, default: Sequence[str], *,
              options: Sequence[str] | None = None, least: int = 1, occurrence: int = 0) -> list[str]:
        """table[key] (default if absent), a list of at least `least` different strings, each one of
        options where given."""
        value = table.get(key, default)
        if not isinstance(value, list) or len(value) < least or not all(isinstance(v, str) for v in value):
            count = f"{least} or more " if least > 0 else ""
            self.fail(section, key, f"must be a list of {count}names, got {value!r}", occurrence)
        for v in value:
            if options is not None and v not in options:
                self.fail(section, key, f"{v!r} is not one of {', '.join(options)}", occurrence)
            if value.count(v) > 1:
                self.fail(section, key, f"{v!r} is given {value.count(v)} times", occurrence)
        return list(value)

    def string(self, table: dict, section: str | None, key: str, default: str, occurrence: int = 0) -> str:
        """table[key] (default if absent), a string."""
        value = table.get(key, default)
        if not isinstance(value, str):
            self.fail(section, key, f"must be a string, got {value!r}", occurrence)
        return value

    def unknown(self, table: dict, section: str | None, allowed: Collection[str], occurrence: int = 0) -> None:
        """Fail on the first key of table that is not allowed."""
        for key in table:
            if key not in allowed:
                self.fail(section, key, f"unknown field (known: {', '.join(sorted(allowed))})", occurrence)
