"""What the modelDescription.xml of both FMUs tells an importer: a unit on every Real that has one,
with SI exponents and degrees as display unit, output dependencies that match what the FMUs do, a
default tolerance; and the variable-table checks of modelDescription/generate.py."""
import importlib.util
import math
import re
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

from harness.fmi.driver import Fmu

TABLES = Path(__file__).parents[1] / "modelDescription"


def load_generate():
    spec = importlib.util.spec_from_file_location("generate", TABLES / "generate.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["generate"] = module
    spec.loader.exec_module(module)
    return module


def description(fmu_path) -> ET.Element:
    with zipfile.ZipFile(fmu_path) as zf:
        return ET.fromstring(zf.read("modelDescription.xml"))


def reals(root):
    """{name: (unit, displayUnit)} of every Real variable."""
    out = {}
    for sv in root.iter("ScalarVariable"):
        real = sv.find("Real")
        if real is not None:
            out[sv.get("name")] = (real.get("unit"), real.get("displayUnit"))
    return out


def per_joint(names, n=7):
    return {name.replace("[k]", f"[{k}]") for name in names for k in range(1, n + 1)}


# What each unit is in SI base units, worked out here from the symbols (an oracle independent of the
# generator's table): N = kg m s-2; products "a.b", quotients "a/b" and "a/(b.c)", powers "m2".
ATOMS = {"kg": {"kg": 1}, "m": {"m": 1}, "s": {"s": 1}, "A": {"A": 1}, "rad": {"rad": 1},
         "N": {"kg": 1, "m": 1, "s": -2}}


def si_exponents(unit: str) -> dict:
    numerator, _, denominator = unit.partition("/")
    total: dict = {}
    for part, sign in ((numerator, 1), (denominator.strip("()"), -1)):
        for factor in filter(None, part.split(".")):
            symbol, power = re.fullmatch(r"([A-Za-z]+)(\d*)", factor).groups()
            for base, e in ATOMS[symbol].items():
                total[base] = total.get(base, 0) + sign * e * int(power or 1)
    return {k: e for k, e in total.items() if e}


UNITLESS = {
    "KaMdtwDetector": {"force.x", "force.y", "force.z", "force.estimate", "force.scaled", "force.cost",
                       "force.threshold"} | per_joint(
        ["joint[k].threshold", "joint[k].tau", "joint[k].tauNominal", "joint[k].deviation", "joint[k].scaled",
         "joint[k].cost", "joint[k].rawCost"]),
    "RobotDynamics": per_joint(["joint[k].axis.x", "joint[k].axis.y", "joint[k].axis.z", "joint[k].gear"]),
}
EXPECTED_UNITS = {
    "KaMdtwDetector": {"joint[3].q": "rad", "joint[3].lever": "m", "lever.min": "m", "joint[2].alpha": "rad",
                       "tool.yaw": "rad", "joint[1].d": "m"},
    "RobotDynamics": {"joint[2].q": "rad", "joint[2].qd": "rad/s", "joint[2].qdd": "rad/s2", "joint[2].q0": "rad",
                      "joint[2].qRef": "rad", "joint[2].qdRef": "rad/s", "joint[2].qddRef": "rad/s2",
                      "joint[2].tau": "N.m", "joint[2].tauNominal": "N.m", "joint[2].current": "%",
                      "joint[2].kp": "N.m/rad", "joint[2].kd": "N.m.s/rad", "joint[2].ki": "N.m/(rad.s)",
                      "joint[2].torqueConstant": "N.m/A", "joint[2].ratedCurrent": "A", "link[2].mass": "kg",
                      "link[2].inertia.xx": "kg.m2", "payload.com.x": "m", "collision.force.x": "N",
                      "gravity.z": "m/s2", "stepSize": "s", "tcp.roll": "rad", "friction.coulombVelocity": "rad/s"},
}


@pytest.fixture(params=["KaMdtwDetector", "RobotDynamics"])
def fmu(request, fmu_dir):
    return request.param, fmu_dir / f"{request.param}.fmu"


def test_every_real_with_a_unit_declares_it(fmu):
    name, path = fmu
    units = {variable: unit for variable, (unit, _) in reals(description(path)).items()}
    assert {variable for variable, unit in units.items() if unit is None} == UNITLESS[name]
    for variable, unit in EXPECTED_UNITS[name].items():
        assert units[variable] == unit, variable


def test_unit_definitions_give_si_exponents_and_degrees(fmu):
    name, path = fmu
    root = description(path)
    definitions = {u.get("name"): u for u in root.find("UnitDefinitions")}
    used = {unit for unit, _ in reals(root).values() if unit is not None}
    assert used == set(definitions)
    for unit, element in definitions.items():
        base = {k: float(v) for k, v in element.find("BaseUnit").attrib.items()}
        if unit == "%":
            assert base == {"factor": 0.01}
        else:
            assert base == {k: float(e) for k, e in si_exponents(unit).items()}, unit
        displays = {d.get("name"): float(d.get("factor")) for d in element.findall("DisplayUnit")}
        if unit.startswith("rad"):
            assert displays == {unit.replace("rad", "deg"): 180 / math.pi}, unit
        else:
            assert displays == {}, unit
    for variable, (unit, display) in reals(root).items():      # degrees shown wherever radians are
        assert display == (unit.replace("rad", "deg") if unit and unit.startswith("rad") else None), variable


def test_default_experiment_has_a_tolerance(fmu):
    experiment = description(fmu[1]).find("DefaultExperiment")
    assert float(experiment.get("tolerance")) == 1e-6


def test_outputs_declare_no_direct_dependency_on_inputs(fmu):
    root = description(fmu[1])
    outputs = root.find("ModelStructure").find("Outputs")
    assert len(outputs) == sum(sv.get("causality") == "output" for sv in root.iter("ScalarVariable"))
    assert all(u.get("dependencies") == "" for u in outputs)


def test_setting_inputs_changes_no_output_before_the_next_step(fmu):
    # What dependencies="" claims: at a communication point, every output is what the last step
    # (or the initialization) made it, whatever the inputs are set to.
    name, path = fmu
    root = description(path)
    variables = {sv.get("name"): sv for sv in root.iter("ScalarVariable")}
    inputs = [n for n, sv in variables.items() if sv.get("causality") == "input" and not re.search(r"\[7\]", n)]
    outputs = [n for n, sv in variables.items() if sv.get("causality") == "output"]
    rng = np.random.default_rng(3)

    def values():
        out = {}
        for n in inputs:
            kind = next(iter(variables[n])).tag
            out[n] = bool(rng.integers(2)) if kind == "Boolean" else int(rng.integers(0, 3)) if kind == "Integer" \
                else float(rng.uniform(-0.5, 0.5))
        return out

    with Fmu(path, start_values={"window": 3} if name == "KaMdtwDetector" else {}) as instance:
        for s in range(8):
            before = instance.get(outputs)
            instance.set(values())
            assert instance.get(outputs) == before, f"after step {s}"
            instance.do_step(0.008)
        assert instance.get(outputs) != before                # while a step does change them


# ------------------------------------------------------------------ the generator's checks

def table(**real):
    entry = {"name": "x", "vr": 1, "type": "Real", "causality": "parameter", "variability": "fixed", "start": 0.0}
    entry.update(real)
    return {"model": {"name": "M"}, "variable": [entry]}


@pytest.mark.parametrize("entry,message", [
    ({"description": "Joint torque"}, "a Real needs a 'unit'"),
    ({"unit": "Nm"}, "field 'unit' 'Nm' is not among"),
    ({"unit": "", "description": "Joint torque, N m"}, "the description names a unit ('N m')"),
    ({"unit": "", "description": "Velocity limit in rad/s"}, "the description names a unit ('rad')"),
    ({"unit": "", "description": "Motor current, % of rated"}, "the description names a unit ('%')"),
    ({"type": "Integer", "unit": "m", "start": 0}, "only a Real takes a 'unit'"),
])
def test_generator_refuses_a_missing_unknown_or_forgotten_unit(entry, message):
    generate = load_generate()
    with pytest.raises(generate.TableError, match=re.escape(message)):
        generate.expand(table(**entry))


def test_generator_accepts_a_unitless_real_that_says_none():
    generate = load_generate()
    _, variables, _ = generate.expand(table(unit="", description="Contact-force direction, x"))
    assert "unit" not in variables[0].attrs
    _, variables, _ = generate.expand(table(unit="rad/s", description="Joint velocity"))
    assert variables[0].attrs == {"unit": "rad/s", "displayUnit": "deg/s"}


def settable(**real):
    """table(**real), where a None drops the field (an output takes no start)."""
    t = table(**real)
    t["variable"][0] = {k: v for k, v in t["variable"][0].items() if v is not None}
    return t


@pytest.mark.parametrize("entry,message", [
    ({"causality": "output", "start": None, "finite": True}, "only a Real parameter or input takes 'finite'"),
    ({"type": "Integer", "start": 0, "finite": False}, "only a Real parameter or input takes 'finite'"),
    ({"finite": "yes"}, "field 'finite' must be true or false"),
    ({"start": math.inf}, "x: field 'start' = inf is not finite"),
    ({"start": math.nan, "finite": False}, "x: field 'start' = nan is not finite"),
])
def test_generator_refuses_a_misplaced_finite_or_a_non_finite_start(entry, message):
    generate = load_generate()
    with pytest.raises(generate.TableError, match=re.escape(message)):
        generate.expand(settable(unit="" if entry.get("type") != "Integer" else None, **entry))


@pytest.mark.parametrize("entry,finite", [
    ({}, True), ({"causality": "input", "variability": "continuous"}, True), ({"finite": False}, False),
    ({"causality": "output", "variability": "discrete", "start": None}, False),
    ({"type": "Integer", "start": 0, "unit": None}, False)])
def test_generator_makes_settable_reals_finite_unless_the_table_says_otherwise(entry, finite):
    generate = load_generate()
    model, variables, entries = generate.expand(settable(**{"unit": "", **entry}))
    assert variables[0].finite is finite
    header = generate.c_header(model, variables, entries, "{guid}")
    assert re.search(rf'"x", 0, 0, 0\.0, 0\.0, {int(finite)} \}}', header)
