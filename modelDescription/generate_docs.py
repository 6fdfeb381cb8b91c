#!/usr/bin/env python3
"""Generate docs/fmu-reference.md, the variable reference of both FMUs, from the variable tables.

One source: the tables modelDescription/*.toml also make the XML, the C headers and the harness's
names. A test checks that the committed page is the one this script writes.

    python generate_docs.py            # rewrites ../docs/fmu-reference.md
    python generate_docs.py --check    # exit 1 if it is out of date
    python generate_docs.py --html KaMdtwDetector out/index.html    # an FMU's documentation/index.html
"""
from __future__ import annotations

import html
import sys
import tomllib
from pathlib import Path

from generated_file import write_or_check

HERE = Path(__file__).resolve().parent
TARGET = HERE.parent / "docs" / "fmu-reference.md"
MODELS = ("KaMdtwDetector", "RobotDynamics")
ORDER = ("parameter", "calculatedParameter", "input", "output", "local")


def _value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list):
        return ", ".join(_value(v) for v in value) if len(set(map(str, value))) > 1 else _value(value[0])
    if isinstance(value, str):
        return f'"{value}"'
    return f"{value:g}" if isinstance(value, float) else str(value)


def _start(entry: dict) -> str:
    if "start" not in entry:
        return ""
    if entry.get("choices"):
        return f"{entry['start']} (`{entry['choices'][entry['start']]}`)"
    return _value(entry["start"])


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _range(entry: dict) -> str:
    if entry.get("choices"):        # an enumerated Integer: its values' words
        return ", ".join(f"{value} `{word}`" for value, word in enumerate(entry["choices"]))
    lo, hi = entry.get("min"), entry.get("max")
    bounds = "" if lo is None and hi is None else f"[{'' if lo is None else _value(lo)}, {'' if hi is None else _value(hi)}]"
    if entry.get("finite", True) is False:
        return (bounds + " " if bounds else "") + "NaN, ±inf too"
    return bounds


INTRO = ["`joint[k].…` exists for k = 1 … maxJoints; a list of start values gives one per joint (the",
         "built-in Denso VP-6242 where the FMU describes a robot). Value references are part of the",
         "contract and never change. A Real parameter or input takes finite numbers only: a NaN or ±inf",
         "is an `fmi2Error` naming the variable, whether it comes from `fmi2SetReal`, `startValues.txt`",
         "or a restored FMU state, except where its range says \"NaN, ±inf too\".",
         "A log category per kind of message: `logEvents` the informative ones (fmi2OK), `logStatusWarning`",
         "warnings, `logStatusError` errors. Instantiated with loggingOn = fmi2False, or after",
         "fmi2SetDebugLogging(fmi2False) with no category, an FMU logs warnings and errors only; with",
         "loggingOn = fmi2True it logs the categories listed (all where none is); an unknown category is an",
         "fmi2Warning naming it.",
         "The FMI 3.0 FMUs (`kamdtw build --fmi-version 3`) have the same variables, value references and",
         "behaviour, with FMI 3.0's types (Real is Float64, Integer Int32) and functions (`fmi3Error`,",
         "`fmi3SetFloat64`, ...), and `time` (value reference 0) as their independent variable."]
COLUMNS = ("name", "vr", "type", "variability", "unit", "start", "range", "description")


def _table(model: str) -> dict:
    with open(HERE / f"{model}.toml", "rb") as fh:
        return tomllib.load(fh)


def _groups(table: dict):
    """(causality, rows) per causality in ORDER, each row the COLUMNS' texts (name plain)."""
    entries = sorted(table["variable"], key=lambda e: (ORDER.index(e["causality"]), e["vr"]))
    for causality in ORDER:
        group = [e for e in entries if e["causality"] == causality]
        if group:
            yield causality, [(e["name"], str(e["vr"]), e["type"], e["variability"], e.get("unit", ""),
                               _start(e), _range(e), e.get("description", ""))
                              for e in group]


def _categories(model: dict) -> str:
    return ", ".join(f"`{c}`" for c in model.get("logCategories", []))


def render() -> str:
    out = ["# FMU variable reference", "",
           "Generated from `modelDescription/*.toml` by `modelDescription/generate_docs.py`; do not edit.",
           *INTRO, ""]
    for model in MODELS:
        table = _table(model)
        m = table["model"]
        out += [f"## {model}", "", _cell(m.get("description", "")), "",
                f"Up to {m.get('maxJoints', 1)} joints. Log categories: {_categories(m)}.", ""]
        for causality, rows in _groups(table):
            out += [f"### {causality}s", "", "| " + " | ".join(COLUMNS) + " |", "|---" * len(COLUMNS) + "|"]
            for row in rows:
                out.append(f"| `{row[0]}` | " + " | ".join(_cell(c) for c in row[1:]) + " |")
            out.append("")
    return "\n".join(out).rstrip() + "\n"


def _html_text(markdown: str) -> str:
    """Escaped text with the page's `code` spans as <code>."""
    parts = html.escape(markdown, quote=False).split("`")
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))


def render_html(model: str) -> str:
    """One FMU's documentation/index.html (FMI 2.0, 2.2.7): the same tables as fmu-reference.md."""
    table = _table(model)
    m = table["model"]
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
           f"<title>{html.escape(model)} {html.escape(str(m.get('version', '')))}</title>",
           "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
           "td,th{border:1px solid #bbb;padding:2px 6px;text-align:left;vertical-align:top}</style>",
           "</head>", "<body>", f"<h1>{html.escape(model)}</h1>", f"<p>{_html_text(m.get('description', ''))}</p>",
           f"<p>Version {html.escape(str(m.get('version', '')))}. Up to {m.get('maxJoints', 1)} joints. "
           f"Log categories: {_html_text(_categories(m))}.</p>", f"<p>{_html_text(' '.join(INTRO))}</p>"]
    for causality, rows in _groups(table):
        out += [f"<h2>{causality}s</h2>", "<table>", "<tr>" + "".join(f"<th>{c}</th>" for c in COLUMNS) + "</tr>"]
        for row in rows:
            out.append(f"<tr><td><code>{html.escape(row[0])}</code></td>"
                       + "".join(f"<td>{html.escape(c)}</td>" for c in row[1:]) + "</tr>")
        out.append("</table>")
    out += [f"<p>Generated from modelDescription/{html.escape(model)}.toml by modelDescription/generate_docs.py.</p>",
            "</body>", "</html>"]
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--html"]:          # --html MODEL OUT: an FMU's documentation/index.html (the build)
        if len(argv) != 3 or argv[1] not in MODELS:
            print(f"usage: generate_docs.py --html {{{','.join(MODELS)}}} OUT", file=sys.stderr)
            return 2
        out = Path(argv[2])
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(render_html(argv[1]), encoding="utf-8")
        return 0
    return write_or_check(__doc__.splitlines()[0], TARGET, render, argv)


if __name__ == "__main__":
    sys.exit(main())
