#!/usr/bin/env python3
"""Generate an FMU's modelDescription.xml and its C variables header from one variable table.

The table (TOML, one file per FMU in this folder) is the single source of truth for variable
names, value references, types, causalities, start values and units. This script uses only the
standard library so that the C build (CMake) can run it before any of the project is installed.

    python generate.py KaMdtwDetector.toml --xml OUT/modelDescription.xml --header OUT/KaMdtwDetector_variables.h
    python generate.py KaMdtwDetector.toml --fmi-version 3.0 --xml OUT3/modelDescription.xml \
        --build-description OUT3/sources/buildDescription.xml

The table's [model].sources (C files, relative to fmu_src/: the layer, the model's core and its
adapter) and the FMI version's front end (FRONT_ENDS) are the build's source list: `--cmake-sources
fmu_src` prints them for CMake, with the headers they include, as `SOURCES;<file.c>...;HEADERS;<file.h>...`
(absolute paths). One table makes the FMI 2.0 and the FMI 3.0 FMU: the same variables, value
references, GUID (FMI 3.0's instantiationToken) and C header; only the XML's form and the front end
differ.
"""
from __future__ import annotations

import argparse
import hashlib
import math
import os
import re
import sys
import tomllib
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

# The FMI version's functions over the layer (fmu_src/layer), the first source of its binary.
FRONT_ENDS = {"2.0": "fmi2/fmi2_functions.c", "3.0": "fmi3/fmi3_functions.c"}
# FMI 3.0's independent variable (exactly one, time), which FMI 2.0 leaves implicit: the FMI 3.0
# FMU's variable of this value reference, kept free in every table (FMU_TIME_VR in fmu_variable.h).
TIME_VR = 0
# A table's types as FMI 3.0 names them (its variables' element names).
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
TYPES = {"Real": "double", "Integer": "int", "Boolean": "int", "String": "char *"}
TYPE_ENUM = {"Real": "FMU_REAL", "Integer": "FMU_INTEGER", "Boolean": "FMU_BOOLEAN", "String": "FMU_STRING"}
CAUSALITIES = {"parameter": "FMU_PARAMETER", "input": "FMU_INPUT", "output": "FMU_OUTPUT",
               "calculatedParameter": "FMU_CALCULATED_PARAMETER", "local": "FMU_LOCAL"}
VARIABILITIES = {"constant": "FMU_CONSTANT", "fixed": "FMU_FIXED", "tunable": "FMU_TUNABLE",
                 "discrete": "FMU_DISCRETE", "continuous": "FMU_CONTINUOUS"}
# SI base-unit exponents of the units the tables may use (FMI 2.0 UnitDefinitions, BaseUnit). Every
# Real of a table states its `unit`: one of these, or "" for none (a direction, a ratio, or a signal
# whose unit is the master's, like the detector's torques or currents). A joint's position unit is
# that of a revolute joint (rad, rad/s, N.m/rad, ...); the descriptions say what a prismatic one uses.
UNITS = {
    "m": {"m": 1}, "rad": {"rad": 1}, "s": {"s": 1}, "kg": {"kg": 1},
    "N": {"kg": 1, "m": 1, "s": -2}, "N.m": {"kg": 1, "m": 2, "s": -2},
    "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2},
    "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2},
    "kg.m2": {"kg": 1, "m": 2}, "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1}, "N.m/(rad.s)": {"kg": 1, "m": 2, "s": -3, "rad": -1},
    "N.m/A": {"kg": 1, "m": 2, "s": -2, "A": -1}, "A": {"A": 1}, "%": {"factor": 0.01},
    "1/s": {"s": -1},
}
# Display units (value in display unit = factor * value in unit), given to every Real of that unit.
DEGREES = 180.0 / math.pi
DISPLAY_UNITS = {"rad": ("deg", DEGREES), "rad/s": ("deg/s", DEGREES), "rad/s2": ("deg/s2", DEGREES)}
# A description that names a unit in words ("N m", "rad/s", "kg", "% of") while the table gives none
# is a forgotten unit.
UNIT_IN_WORDS = re.compile(r"\bN ?[.\u00b7]? ?m\b|\brad\b|\bdeg\b|\bkg\b|\bm/s|\bm\)|%")
# ModelStructure. The knowns of an output's dependencies are the inputs at the same communication
# point (FMI 2.0, section 2.2.8: outputs "at the current Communication Point (CoSimulation)", the
# algebraic relationship to the inputs; "if present as empty list, the Unknown depends on none of
# the Knowns"). Both FMUs compute their outputs in fmi2DoStep from the inputs set before it, and
# fmi2GetXXX returns them unchanged until the next step: an input set at a communication point
# changes no output at that point (no direct feedthrough), however much the outputs after the next
# step depend on it. So every output declares dependencies="" (tests/test_metadata.py checks this
# on both FMUs). The InitialUnknowns carry no dependencies attribute: they are computed at
# fmi2ExitInitializationMode from the inputs and parameters, and "not present" declares a
# dependency on all knowns, which is true enough and never wrong.
OUTPUT_DEPENDENCIES = ""
DEFAULT_EXPERIMENT = {"startTime": 0.0, "stopTime": 10.0, "stepSize": 0.008,
                      # neither FMU has a tolerance-controlled solver; a master that asks gets this
                      "tolerance": 1e-6}


class TableError(ValueError):
    """A variable table entry is malformed; the message names the entry and the field."""


@dataclass
class Variable:
    name: str            # expanded name, e.g. joint[3].a
    field: str           # C struct field, e.g. joint_a
    index: int | None    # array index in the struct (k - 1) or None for a scalar
    vr: int
    type: str
    causality: str
    variability: str
    start: object = None
    attrs: dict = field(default_factory=dict)
    description: str = ""
    finite: bool = False  # a Real whose sets refuse NaN and +-inf (FmuVariable.finite)


def c_field(name: str) -> str:
    return re.sub(r"[^0-9A-Za-z_]", "_", name.replace("[k]", "")).strip("_").replace("__", "_")


def expand(table: dict) -> tuple[dict, list[Variable], list[dict]]:
    model = table.get("model")
    if not isinstance(model, dict) or "name" not in model:
        raise TableError("[model] section with a 'name' is required")
    max_joints = int(model.get("maxJoints", 1))
    variables: list[Variable] = []
    entries = table.get("variable", [])
    for pos, entry in enumerate(entries, 1):
        where = f"variable #{pos} ({entry.get('name', '?')})"
        for key in ("name", "vr", "type", "causality", "variability"):
            if key not in entry:
                raise TableError(f"{where}: field '{key}' is missing")
        if entry["type"] not in TYPES:
            raise TableError(f"{where}: field 'type' must be one of {sorted(TYPES)}")
        if entry["causality"] not in CAUSALITIES:
            raise TableError(f"{where}: field 'causality' must be one of {sorted(CAUSALITIES)}")
        if entry["variability"] not in VARIABILITIES:
            raise TableError(f"{where}: field 'variability' must be one of {sorted(VARIABILITIES)}")
        if entry["type"] == "Real":
            check_unit(where, entry)
        elif "unit" in entry:
            raise TableError(f"{where}: only a Real takes a 'unit'")
        if entry["type"] == "String" and entry.get("start", "") != "":
            raise TableError(f"{where}: String start values must be empty")
        finite = takes_finite_only(where, entry)
        entry = with_choice_range(where, entry)
        per_joint = "[k]" in entry["name"]
        count = max_joints if per_joint else 1
        start = entry.get("start")
        if isinstance(start, list) and (not per_joint or len(start) != max_joints):
            raise TableError(f"{where}: field 'start' must be a scalar or a list of {max_joints} values")
        attrs = {key: entry[key] for key in ("unit", "min", "max", "nominal") if entry.get(key, "") != ""}
        if attrs.get("unit") in DISPLAY_UNITS:
            attrs["displayUnit"] = DISPLAY_UNITS[attrs["unit"]][0]
        for k in range(count):
            variables.append(Variable(
                name=entry["name"].replace("[k]", f"[{k + 1}]"),
                field=c_field(entry["name"]),
                index=k if per_joint else None,
                vr=int(entry["vr"]) + k,
                type=entry["type"], causality=entry["causality"], variability=entry["variability"],
                start=start[k] if isinstance(start, list) else start,
                attrs=attrs, description=entry.get("description", ""), finite=finite))
    seen: dict[int, str] = {TIME_VR: "FMI 3.0's independent variable time"}
    for v in variables:
        if v.vr in seen:
            raise TableError(f"value reference {v.vr} is used by both {seen[v.vr]} and {v.name}")
        seen[v.vr] = v.name
        needs_start = v.causality in ("parameter", "input") or v.variability == "constant"
        if needs_start and v.start is None:
            raise TableError(f"{v.name}: field 'start' is required for a {v.causality}")
        if v.causality == "output" and v.start is not None:
            raise TableError(f"{v.name}: an output is calculated and takes no 'start'")
        if v.type == "Real" and v.start is not None and not math.isfinite(float(v.start)):
            raise TableError(f"{v.name}: field 'start' = {v.start} is not finite")   # nor valid in the XML and C
    return model, variables, entries


CHOICE_WORD = re.compile(r"^[a-z][a-z0-9]*(-[a-z0-9]+)*$")


def choices_of(entry: dict) -> list[str] | None:
    """The words of an enumerated Integer's values 0, 1, ... (its `choices`), or None."""
    return entry.get("choices")


def with_choice_range(where: str, entry: dict) -> dict:
    """The entry with the range its `choices` imply, min 0 and max the last index (an enumerated
    Integer states no min or max of its own: one source). The choices are checked: a list of at
    least two distinct lower-case words (letters, digits, single hyphens), and the start among them."""
    choices = choices_of(entry)
    if choices is None:
        return entry
    if entry["type"] != "Integer":
        raise TableError(f"{where}: only an Integer takes 'choices'")
    if not isinstance(choices, list) or len(choices) < 2 or not all(isinstance(c, str) for c in choices):
        raise TableError(f"{where}: field 'choices' must be a list of at least two words")
    bad = [c for c in choices if not CHOICE_WORD.match(c)]
    if bad:
        raise TableError(f"{where}: choice {bad[0]!r} is not a lower-case word (letters, digits, single hyphens)")
    if len(set(choices)) != len(choices):
        raise TableError(f"{where}: field 'choices' names a word twice")
    for key in ("min", "max"):
        if key in entry:
            raise TableError(f"{where}: an Integer with 'choices' takes no '{key}': its range is 0..{len(choices) - 1}")
    start = entry.get("start")
    if not isinstance(start, int) or isinstance(start, bool) or not 0 <= start < len(choices):
        raise TableError(f"{where}: field 'start' = {start!r} is not one of the choices' values 0..{len(choices) - 1}")
    return {**entry, "min": 0, "max": len(choices) - 1}


def choice_constant(prefix: str, name: str, word: str) -> str:
    """The C enumerator of an enumerated parameter's choice, e.g. KAMDTWDETECTOR_LEVER_MODE_RESIDUAL."""
    return f"{prefix}_{c_field(name).upper()}_{re.sub(r'[^0-9A-Za-z]', '_', word).upper()}"


def takes_finite_only(where: str, entry: dict) -> bool:
    """Whether the FMU refuses NaN and +-inf for this variable (on every set, in startValues.txt and
    in a restored state). Every Real parameter and input does, unless its entry says `finite = false`:
    a NaN that slips into a parameter or an input silently disables or corrupts what uses it (a NaN
    threshold is never exceeded), so only a variable whose description says what a non-finite value
    does (the detector's measurements: a dropped sample) may take one."""
    settable_real = entry["type"] == "Real" and entry["causality"] in ("parameter", "input")
    if "finite" not in entry:
        return settable_real
    if not settable_real:
        raise TableError(f"{where}: only a Real parameter or input takes 'finite'")
    if not isinstance(entry["finite"], bool):
        raise TableError(f"{where}: field 'finite' must be true or false")
    return entry["finite"]


def check_unit(where: str, entry: dict) -> None:
    """A Real's unit: given, known, and "" only where the description names none."""
    if "unit" not in entry:
        raise TableError(f"{where}: a Real needs a 'unit': one of {sorted(UNITS)}, or \"\" for none "
                         "(a direction, a ratio, or a signal in the master's unit)")
    unit = entry["unit"]
    if unit != "" and unit not in UNITS:
        raise TableError(f"{where}: field 'unit' {unit!r} is not among {sorted(UNITS)}")
    words = UNIT_IN_WORDS.search(entry.get("description", ""))
    if unit == "" and words:
        raise TableError(f"{where}: the description names a unit ({words.group(0)!r}) but field 'unit' is empty")


def fmt_value(v: Variable, value) -> str:
    if v.type == "Boolean":
        return "true" if value else "false"
    if v.type == "Real":
        return repr(float(value))
    if v.type == "Integer":
        return str(int(value))
    return str(value)


def model_sources(model: dict, fmi_version: str) -> list[str]:
    """The C files of the FMU's binary for an FMI version, relative to fmu_src/: its front end, then
    the table's sources."""
    return [FRONT_ENDS[fmi_version], *model.get("sources", [])]


def common_elements(model: dict, units: list[str]) -> list[str]:
    """UnitDefinitions, LogCategories and DefaultExperiment, alike in FMI 2.0 and 3.0."""
    out = []
    if units:
        out.append('  <UnitDefinitions>')
        for unit in units:
            base = " ".join(f'{k}="{e}"' for k, e in UNITS[unit].items())
            display = ""
            if unit in DISPLAY_UNITS:
                name, factor = DISPLAY_UNITS[unit]
                display = f'<DisplayUnit name={quoteattr(name)} factor="{factor!r}"/>'
            out.append(f'    <Unit name={quoteattr(unit)}><BaseUnit {base}/>{display}</Unit>')
        out.append('  </UnitDefinitions>')
    if model.get("logCategories"):
        out.append('  <LogCategories>')
        out += [f'    <Category name={quoteattr(c)}/>' for c in model["logCategories"]]
        out.append('  </LogCategories>')
    exp = {**DEFAULT_EXPERIMENT, **model.get("defaultExperiment", {})}
    out.append('  <DefaultExperiment ' + " ".join(f'{k}="{v}"' for k, v in exp.items()) + '/>')
    return out


def model_description(model: dict, variables: list[Variable], guid: str) -> str:
    units = sorted({v.attrs["unit"] for v in variables if "unit" in v.attrs})
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           '<fmiModelDescription fmiVersion="2.0"'
           f' modelName={quoteattr(model["name"])} guid={quoteattr(guid)}'
           f' description={quoteattr(model.get("description", ""))}'
           f' author={quoteattr(model.get("author", ""))} version={quoteattr(model.get("version", ""))}'
           ' generationTool="kamdtw-fmu modelDescription/generate.py"'
           ' variableNamingConvention="structured" numberOfEventIndicators="0">',
           f'  <CoSimulation modelIdentifier={quoteattr(model["name"])}'
           ' canHandleVariableCommunicationStepSize="true" canNotUseMemoryManagementFunctions="true"'
           f' canGetAndSetFMUstate="{str(model.get("canGetAndSetFMUstate", False)).lower()}"'
           f' canSerializeFMUstate="{str(model.get("canSerializeFMUstate", False)).lower()}"'
           ' providesDirectionalDerivative="false">',
           '    <SourceFiles>']
    out += [f'      <File name={quoteattr(src)}/>' for src in model_sources(model, "2.0")]
    out += ['    </SourceFiles>', '  </CoSimulation>']
    out += common_elements(model, units)
    out.append('  <ModelVariables>')
    outputs, initial_unknowns = [], []
    for index, v in enumerate(variables, 1):
        out.append(f'    <!-- {index} -->')
        out.append(f'    <ScalarVariable name={quoteattr(v.name)} valueReference="{v.vr}"'
                   f' causality="{v.causality}" variability="{v.variability}"'
                   f' description={quoteattr(v.description)}>')
        attrs = "".join(f' {k}={quoteattr(val if k in ("unit", "displayUnit") else fmt_value(v, val))}'
                        for k, val in v.attrs.items())
        if v.start is not None:
            attrs += f' start={quoteattr(fmt_value(v, v.start))}'
        out.append(f'      <{v.type}{attrs}/>')
        out.append('    </ScalarVariable>')
        if v.causality == "output":
            outputs.append(index)
        if v.causality in ("output", "calculatedParameter"):
            initial_unknowns.append(index)
    out.append('  </ModelVariables>')
    out.append('  <ModelStructure>')
    if outputs:
        out.append('    <Outputs>')
        out += [f'      <Unknown index="{i}" dependencies="{OUTPUT_DEPENDENCIES}"/>' for i in outputs]
        out.append('    </Outputs>')
    if initial_unknowns:
        out.append('    <InitialUnknowns>')
        out += [f'      <Unknown index="{i}"/>' for i in initial_unknowns]
        out.append('    </InitialUnknowns>')
    out.append('  </ModelStructure>')
    out.append('</fmiModelDescription>')
    return "\n".join(out) + "\n"


def model_description_3(model: dict, variables: list[Variable], guid: str) -> str:
    """The FMI 3.0 modelDescription.xml of the same table: the GUID as instantiationToken, the types
    as Float64/Int32/Boolean/String elements with the same value references, causalities,
    variabilities, units and start values, and the ModelStructure of the 2.0 one (outputs without
    direct feedthrough, see OUTPUT_DEPENDENCIES) by value reference. Its sources are named in
    sources/buildDescription.xml (build_description)."""
    units = sorted({"s", *(v.attrs["unit"] for v in variables if "unit" in v.attrs)})
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           '<fmiModelDescription fmiVersion="3.0"'
           f' modelName={quoteattr(model["name"])} instantiationToken={quoteattr(guid)}'
           f' description={quoteattr(model.get("description", ""))}'
           f' author={quoteattr(model.get("author", ""))} version={quoteattr(model.get("version", ""))}'
           ' generationTool="kamdtw-fmu modelDescription/generate.py"'
           ' variableNamingConvention="structured">',
           f'  <CoSimulation modelIdentifier={quoteattr(model["name"])}'
           ' canHandleVariableCommunicationStepSize="true"'
           f' canGetAndSetFMUState="{str(model.get("canGetAndSetFMUstate", False)).lower()}"'
           f' canSerializeFMUState="{str(model.get("canSerializeFMUstate", False)).lower()}"'
           ' providesDirectionalDerivative="false" providesAdjointDerivatives="false"'
           ' hasEventMode="false" providesIntermediateUpdate="false" mightReturnEarlyFromDoStep="false"/>']
    out += common_elements(model, units)
    out.append('  <ModelVariables>')
    out.append(f'    <Float64 name="time" valueReference="{TIME_VR}" causality="independent" variability="continuous"'
               ' description="Simulation time" unit="s"/>')
    outputs, initial_unknowns = [], []
    for v in variables:
        element = FMI3_TYPES[v.type]
        attrs = "".join(f' {k}={quoteattr(val if k in ("unit", "displayUnit") else fmt_value(v, val))}'
                        for k, val in v.attrs.items())
        head = (f'    <{element} name={quoteattr(v.name)} valueReference="{v.vr}"'
                f' causality="{v.causality}" variability="{v.variability}"'
                f' description={quoteattr(v.description)}{attrs}')
        if v.type == "String" and v.start is not None:     # FMI 3.0: a String's start is a Start element
            out += [head + '>', f'      <Start value={quoteattr(fmt_value(v, v.start))}/>', f'    </{element}>']
        else:
            start = f' start={quoteattr(fmt_value(v, v.start))}' if v.start is not None else ""
            out.append(f'{head}{start}/>')
        if v.causality == "output":
            outputs.append(v.vr)
        if v.causality in ("output", "calculatedParameter"):
            initial_unknowns.append(v.vr)
    out.append('  </ModelVariables>')
    out.append('  <ModelStructure>')
    out += [f'    <Output valueReference="{vr}" dependencies="{OUTPUT_DEPENDENCIES}"/>' for vr in outputs]
    out += [f'    <InitialUnknown valueReference="{vr}"/>' for vr in initial_unknowns]
    out.append('  </ModelStructure>')
    out.append('</fmiModelDescription>')
    return "\n".join(out) + "\n"


def build_description(model: dict) -> str:
    """FMI 3.0's sources/buildDescription.xml: the C99 files of the binary (as FMI 2.0's SourceFiles),
    their includes relative to sources/ (the folder itself)."""
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           '<fmiBuildDescription fmiVersion="3.0">',
           f'  <BuildConfiguration modelIdentifier={quoteattr(model["name"])}>',
           '    <SourceFileSet language="C99">']
    out += [f'      <SourceFile name={quoteattr(src)}/>' for src in model_sources(model, "3.0")]
    out += ['      <IncludeDirectory name="."/>', '    </SourceFileSet>', '  </BuildConfiguration>',
            '</fmiBuildDescription>']
    return "\n".join(out) + "\n"


def c_literal(v: Variable, value) -> str:
    if v.type == "Real":
        return repr(float(value))
    if v.type == "Boolean":
        return "1" if value else "0"
    return str(int(value))


def c_header(model: dict, variables: list[Variable], entries: list[dict], guid: str) -> str:
    name = model["name"]
    upper = re.sub(r"[^A-Z0-9]", "_", name.upper())
    max_joints = int(model.get("maxJoints", 1))
    lines = [f"/* {name}_variables.h: generated by modelDescription/generate.py from {name}.toml.",
             " * Do not edit: change the table and rebuild. */",
             f"#ifndef {upper}_VARIABLES_H", f"#define {upper}_VARIABLES_H", "",
             "#include <stddef.h>", '#include "layer/fmu_variable.h"', "",
             f'#define {upper}_MODEL_IDENTIFIER "{name}"',
             f'#define {upper}_GUID "{guid}"',
             f"#define {upper}_MAX_JOINTS {max_joints}", "",
             "/* The FMU's variables, as the FMI layer reads and writes them. */",
             f"typedef struct {name}Variables {{"]
    fields_done = set()
    for v in variables:
        if v.field in fields_done:
            continue
        fields_done.add(v.field)
        dim = f"[{upper}_MAX_JOINTS]" if v.index is not None else ""
        space = "" if v.type == "String" else " "
        lines.append(f"    {TYPES[v.type]}{space}{v.field}{dim}; /* {v.name.replace('[1]', '[k]')} */")
    lines += [f"}} {name}Variables;", "", "/* Value references (per-joint ones: first joint; joint k adds k - 1). */", "enum {"]
    for entry in entries:
        lines.append(f"    {upper}_VR_{c_field(entry['name'])} = {int(entry['vr'])},")
    lines += ["};", ""]
    for entry in entries:
        choices = choices_of(entry)
        if choices is None:
            continue
        lines.append(f"/* {entry['name']}: the table's choices, value = index; _CHOICES is how many there are. */")
        lines.append("enum {")
        lines += [f"    {choice_constant(upper, entry['name'], word)} = {value}," for value, word in enumerate(choices)]
        lines += [f"    {upper}_{c_field(entry['name']).upper()}_CHOICES = {len(choices)}", "};", ""]
    lines += ["/* Sorted by value reference for the layer's binary search. */",
              f"static const FmuVariable {name}_variables[] = {{"]
    for v in sorted(variables, key=lambda v: v.vr):
        offset = f"offsetof({name}Variables, {v.field})"
        if v.index is not None:
            offset += f" + {v.index} * sizeof(((({name}Variables *)0)->{v.field})[0])"
        lo, hi = v.attrs.get("min"), v.attrs.get("max")
        bounds = f"{int(lo is not None)}, {int(hi is not None)}, {float(lo or 0.0)!r}, {float(hi or 0.0)!r}"
        lines.append(f'    {{ {v.vr}u, {TYPE_ENUM[v.type]}, {CAUSALITIES[v.causality]}, '
                     f'{VARIABILITIES[v.variability]}, {offset}, "{v.name}", {bounds}, {int(v.finite)} }},')
    lines += ["};", f"#define {upper}_N_VARIABLES (sizeof({name}_variables) / sizeof({name}_variables[0]))", "",
              "/* Start values of the table. Strings start NULL, which reads as \"\". */",
              f"static inline void {name}_set_start_values({name}Variables *v)", "{"]
    for v in variables:
        if v.start is None or v.type == "String":
            continue
        target = f"v->{v.field}" + (f"[{v.index}]" if v.index is not None else "")
        lines.append(f"    {target} = {c_literal(v, v.start)};")
    lines += ["}", "", f"#endif /* {upper}_VARIABLES_H */", ""]
    return "\n".join(lines)


INCLUDE = re.compile(r'^[ \t]*#[ \t]*include[ \t]*"([^"]+)"', re.MULTILINE)


def source_files(model: dict, root: Path, fmi_version: str = "2.0") -> tuple[list[Path], list[Path]]:
    """The C sources under root of the FMU's binary for an FMI version (model_sources), and the headers
    under root that they include (directly or through other headers), each in a stable order. A listed
    source that does not exist is an error."""
    sources = []
    for name in model_sources(model, fmi_version):
        path = root / name
        if not path.is_file():
            raise TableError(f"[model].sources: {name!r} is not a file in {root}")
        sources.append(path)
    headers: list[Path] = []
    pending = list(sources)
    while pending:
        current = pending.pop(0)
        for name in INCLUDE.findall(current.read_text()):
            # quote includes: the including file's folder first, then the include root (fmu_src);
            # the rest (the FMI headers, the generated header) are found elsewhere by the compiler
            found = next((Path(os.path.normpath(p)) for p in (current.parent / name, root / name) if p.is_file()), None)
            if found is not None and found not in headers and found not in sources:
                headers.append(found)
                pending.append(found)
    return sources, headers


def cmake_sources(table_path: Path, root: Path, fmi_version: str = "2.0") -> str:
    with open(table_path, "rb") as fh:
        model, _, _ = expand(tomllib.load(fh))
    sources, headers = source_files(model, root, fmi_version)
    return ";".join(["SOURCES", *map(Path.as_posix, sources), "HEADERS", *map(Path.as_posix, headers)])


def generate(table_path: Path, fmi_version: str = "2.0") -> tuple[str, str, str | None]:
    """The modelDescription.xml of the FMI version, the C header (the same for both versions) and,
    for FMI 3.0, sources/buildDescription.xml (None for FMI 2.0, whose XML names the sources)."""
    with open(table_path, "rb") as fh:
        table = tomllib.load(fh)
    model, variables, entries = expand(table)
    # The GUID is a hash of the interface, so it changes exactly when the interface does; the FMI 3.0
    # FMU has the same (its instantiationToken), as its binary is compiled with the same header.
    digest = hashlib.sha256(model_description(model, variables, "").encode()).hexdigest()
    guid = "{" + str(uuid.UUID(digest[:32])) + "}"
    header = c_header(model, variables, entries, guid)
    if fmi_version == "3.0":
        return model_description_3(model, variables, guid), header, build_description(model)
    return model_description(model, variables, guid), header, None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("table", type=Path)
    parser.add_argument("--xml", type=Path)
    parser.add_argument("--header", type=Path)
    parser.add_argument("--build-description", type=Path,
                        help="FMI 3.0: write sources/buildDescription.xml here")
    parser.add_argument("--fmi-version", choices=sorted(FRONT_ENDS), default="2.0",
                        help="the FMI version of --xml and --cmake-sources (default 2.0)")
    parser.add_argument("--cmake-sources", type=Path, metavar="SOURCE_ROOT",
                        help="print the table's sources and the headers they include, as a CMake list")
    args = parser.parse_args(argv)
    try:
        if args.cmake_sources is not None:
            print(cmake_sources(args.table, args.cmake_sources, args.fmi_version))
            return 0
        if args.build_description is not None and args.fmi_version != "3.0":
            raise TableError("--build-description is FMI 3.0's (give --fmi-version 3.0)")
        xml, header, build = generate(args.table, args.fmi_version)
    except (TableError, tomllib.TOMLDecodeError, OSError) as exc:
        print(f"{args.table}: {exc}", file=sys.stderr)
        return 1
    for path, text in ((args.xml, xml), (args.header, header), (args.build_description, build)):
        if path is None or text is None:
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.exists() or path.read_text() != text:  # keep mtimes for incremental builds
            path.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
