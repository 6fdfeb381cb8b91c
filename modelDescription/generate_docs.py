#!/usr/bin/env python3
"""Generate docs/fmu-reference.md, the variable reference of both FMUs, from the variable tables.

One source: the tables modelDescription/*.toml also make the XML, the C headers and the harness's
names. A test checks that the committed page is the one this script writes.

    python generate_docs.py            # rewrites ../docs/fmu-reference.md
    python generate_docs.py --check    # exit 1 if it is out of date
"""
from __future__ import annotations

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


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _range(entry: dict) -> str:
    lo, hi = entry.get("min"), entry.get("max")
    bounds = "" if lo is None and hi is None else f"[{'' if lo is None else _value(lo)}, {'' if hi is None else _value(hi)}]"
    if entry.get("finite", True) is False:
        return (bounds + " " if bounds else "") + "NaN, ±inf too"
    return bounds


def render() -> str:
    out = ["# FMU variable reference", "",
           "Generated from `modelDescription/*.toml` by `modelDescription/generate_docs.py`; do not edit.",
           "`joint[k].…` exists for k = 1 … maxJoints; a list of start values gives one per joint (the",
           "built-in Denso VP-6242 where the FMU describes a robot). Value references are part of the",
           "contract and never change. A Real parameter or input takes finite numbers only: a NaN or ±inf",
           "is an `fmi2Error` naming the variable, whether it comes from `fmi2SetReal`, `startValues.txt`",
           "or a restored FMU state, except where its range says \"NaN, ±inf too\".", ""]
    for model in MODELS:
        with open(HERE / f"{model}.toml", "rb") as fh:
            table = tomllib.load(fh)
        m = table["model"]
        out += [f"## {model}", "", _cell(m.get("description", "")), "",
                f"Up to {m.get('maxJoints', 1)} joints. Log categories: "
                + ", ".join(f"`{c}`" for c in m.get("logCategories", [])) + ".", ""]
        entries = sorted(table["variable"], key=lambda e: (ORDER.index(e["causality"]), e["vr"]))
        for causality in ORDER:
            group = [e for e in entries if e["causality"] == causality]
            if not group:
                continue
            out += [f"### {causality}s", "",
                    "| name | vr | type | variability | unit | start | range | description |",
                    "|---|---|---|---|---|---|---|---|"]
            for e in group:
                start = _value(e["start"]) if "start" in e else ""
                out.append(f"| `{e['name']}` | {e['vr']} | {e['type']} | {e['variability']} | {e.get('unit', '')} | "
                           f"{_cell(start)} | {_range(e)} | {_cell(e.get('description', ''))} |")
            out.append("")
    return "\n".join(out).rstrip() + "\n"


def main(argv: list[str] | None = None) -> int:
    return write_or_check(__doc__.splitlines()[0], TARGET, render, argv)


if __name__ == "__main__":
    sys.exit(main())
