"""The package's architecture holds: each layer imports only from the layers before it, no module
imports itself through others, none uses another's private names, the flat API names what it says,
every public name is documented and annotated, and the generated variable names match the
variable tables."""
import ast
import subprocess
import sys
from pathlib import Path

import pytest

import harness

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "harness"     # the source tree, whichever copy is imported
# a layer may import from the layers with a lower number; sim and detect know nothing of each other,
# the tasks (a program and how the detector takes its force) sit above both
LAYERS = {"_native": 0, "_lazy": 0, "_builtin": 0, "fmi": 0, "model": 0, "sim": 1, "detect": 1, "tasks": 2,
          "commission": 3, "benchmarks": 3, "studies": 4, "cli": 4, "_palette": 0}
SIBLINGS_APART = {("sim", "detect"), ("detect", "sim"), ("commission", "benchmarks"), ("benchmarks", "commission")}


def _layer_of(module_parts: list[str]) -> str:
    return module_parts[0].removesuffix(".py")


def _imports(path: Path, package: Path):
    """(line, imported top-level harness part) for each harness import in a module."""
    rel = path.relative_to(package).with_suffix("").parts
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(rel[:-node.level]) if node.level <= len(rel) else []
                target = base + (node.module.split(".") if node.module else [])
                if not target and node.names:       # from . import x
                    target = [node.names[0].name]
            elif node.module and node.module.startswith("harness"):
                target = node.module.split(".")[1:]
            else:
                continue
            if target and target[0] != "__init__":
                yield node.lineno, target[0]
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("harness."):
                    yield node.lineno, alias.name.split(".")[1]


def back_imports(package: Path) -> list[str]:
    wrong = []
    for path in sorted(package.rglob("*.py")):
        rel = path.relative_to(package).parts
        if rel[0] == "__init__.py":
            continue
        own = _layer_of(list(rel))
        for line, target in _imports(path, package):
            if target == own or target not in LAYERS:
                continue
            if LAYERS[target] > LAYERS[own] or (own, target) in SIBLINGS_APART:
                wrong.append(f"{path.relative_to(package)}:{line} ({own}) imports {target}")
    return wrong


def test_no_layer_imports_from_a_later_one():
    assert back_imports(PACKAGE) == []


def test_the_layer_check_sees_back_and_sideways_imports(tmp_path):
    for sub in ("model", "sim", "detect"):
        (tmp_path / sub).mkdir()
    (tmp_path / "model" / "robots.py").write_text("from ..commission import workflow\n")
    (tmp_path / "sim" / "cosim.py").write_text("from harness.detect.twin import Detector\n")
    (tmp_path / "detect" / "twin.py").write_text("from ..model.dh import DhChain\nfrom . import levers\n")
    assert back_imports(tmp_path) == ["model/robots.py:1 (model) imports commission",
                                      "sim/cosim.py:1 (sim) imports detect"]



def _module_name(path: Path, package: Path) -> str:
    parts = path.relative_to(package).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _harness_imports(path: Path, package: Path, modules: set[str]):
    """(line, module, name) for each import of the package's anywhere in a module (in functions and
    under TYPE_CHECKING too): name None where the module itself is imported (``import harness.x``,
    ``from . import x`` where x is a module), else the name taken from that module."""
    here = _module_name(path, package).split(".")
    package_parts = here if path.name == "__init__.py" else here[:-1]
    package_parts = [p for p in package_parts if p]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                if node.level - 1 > len(package_parts):
                    continue
                target = package_parts[:len(package_parts) - node.level + 1] + (node.module or "").split(".")
                target = [p for p in target if p]
            elif node.module and (node.module + ".").startswith("harness."):
                target = node.module.split(".")[1:]
            else:
                continue
            for alias in node.names:
                sub = ".".join(target + [alias.name])
                yield (node.lineno, sub, None) if sub in modules else (node.lineno, ".".join(target), alias.name)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("harness."):
                    yield node.lineno, alias.name.removeprefix("harness."), None


def import_graph(package: Path) -> dict[str, dict[str, int]]:
    """Each module of the package (dotted, relative to it; a package by its own name) and the
    modules of the package it imports, with the line of the first import of each."""
    paths = {_module_name(path, package): path for path in sorted(package.rglob("*.py"))}
    graph: dict[str, dict[str, int]] = {}
    for name, path in paths.items():
        edges = graph.setdefault(name, {})
        for line, target, _ in _harness_imports(path, package, set(paths)):
            if target in paths and target != name:
                edges.setdefault(target, line)
    return graph


def import_cycle(package: Path) -> list[str]:
    """One circle of imports in the package, as "module:line -> module" steps ([] if there is none)."""
    graph = import_graph(package)
    state: dict[str, int] = {}      # 1: on the current path, 2: done
    path: list[str] = []

    def visit(module: str) -> list[str]:
        state[module] = 1
        path.append(module)
        for target in sorted(graph[module]):
            if state.get(target) == 1:
                circle = path[path.index(target):] + [target]
                return [f"{a}:{graph[a][b]} -> {b}" for a, b in zip(circle, circle[1:])]
            if target not in state and (found := visit(target)):
                return found
        path.pop()
        state[module] = 2
        return []

    for module in sorted(graph):
        if module not in state and (found := visit(module)):
            return found
    return []


def test_no_module_imports_itself_in_a_circle():
    assert import_cycle(PACKAGE) == []


def test_the_circle_check_sees_a_circle_through_function_level_and_package_imports(tmp_path):
    (tmp_path / "commission").mkdir()
    (tmp_path / "commission" / "__init__.py").write_text("")
    (tmp_path / "commission" / "scenario.py").write_text("def f():\n    from .robot_table import g\n")
    (tmp_path / "commission" / "robot_table.py").write_text("from harness.commission import programs\n")
    (tmp_path / "commission" / "programs.py").write_text("import os\n\n\nfrom . import scenario\n")
    (tmp_path / "commission" / "report.py").write_text("from . import programs\n")    # into the circle, not in it
    assert import_cycle(tmp_path) == ["commission.programs:4 -> commission.scenario",
                                      "commission.scenario:2 -> commission.robot_table",
                                      "commission.robot_table:1 -> commission.programs"]
    (tmp_path / "commission" / "programs.py").write_text("from ..fmi import files\n")
    assert import_cycle(tmp_path) == []


def private_uses(package: Path) -> list[str]:
    """Each private name (a leading underscore, not a dunder) one module of the package takes from
    another: ``from .m import _name`` or ``m._name`` of an imported module m. A private module
    (harness._fields) is the package's own and may be imported."""
    paths = {_module_name(path, package): path for path in sorted(package.rglob("*.py"))}
    found = []
    for path in paths.values():
        where = path.relative_to(package).as_posix()
        bound = {}
        for line, module, imported in _harness_imports(path, package, set(paths)):
            if imported is None:
                bound[module.rsplit(".", 1)[-1]] = module
            elif imported.startswith("_") and not imported.startswith("__"):
                found.append(f"{where}:{line} imports {imported} from {module or 'harness'}")
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.alias) and node.asname and node.name.split(".")[-1] in bound:
                bound[node.asname] = bound[node.name.split(".")[-1]]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in bound
                    and node.attr.startswith("_") and not node.attr.startswith("__")
                    and f"{bound[node.value.id]}.{node.attr}" not in paths):
                found.append(f"{where}:{node.lineno} uses {bound[node.value.id]}.{node.attr}")
    return found


def test_no_module_uses_another_ones_private_names():
    found = private_uses(PACKAGE)
    assert not found, "\n".join(found)


def test_the_private_name_check_sees_imports_and_attributes(tmp_path):
    (tmp_path / "commission").mkdir()
    (tmp_path / "commission" / "workflow.py").write_text("def _absolute(p): return p\n")
    (tmp_path / "commission" / "from_recordings.py").write_text(
        "from .workflow import _absolute\nfrom . import workflow as wf\nfrom .. import _fields\n\n\n"
        "def f():\n    return wf._absolute, wf.__doc__, _fields.line_of\n")
    (tmp_path / "commission" / "export.py").write_text("from harness.commission import workflow\nx = workflow._absolute\n")
    (tmp_path / "_fields.py").write_text("def line_of(): pass\n")
    assert private_uses(tmp_path) == ["commission/export.py:2 uses commission.workflow._absolute",
                                      "commission/from_recordings.py:1 imports _absolute from commission.workflow",
                                      "commission/from_recordings.py:7 uses commission.workflow._absolute"]


# A layer's package is layered within too: commission's logs come before the cell (whose file names
# its logs' [recording] layout), the cell and the reports (which know nothing of each other) before
# the steps; files.py, the atomic writes, is below all of them.
SUBLAYERS = {"commission": {"files": 0, "logs": 0, "cell": 1, "reports": 1, "steps": 2}}
SUBLAYERS_APART = {("commission", "cell", "reports"), ("commission", "reports", "cell")}


def back_imports_within(package: Path) -> list[str]:
    """Each import from one subpackage (or top-level module) of a layered package (SUBLAYERS) into
    another of a later sublayer, or into its sibling apart; and each one not in the table."""
    paths = {_module_name(path, package): path for path in sorted(package.rglob("*.py"))}
    wrong = []
    for name, path in paths.items():
        own = name.split(".")
        if len(own) < 2 or own[0] not in SUBLAYERS:
            continue
        layers, where = SUBLAYERS[own[0]], path.relative_to(package).as_posix()
        if own[1] not in layers:
            wrong.append(f"{where}: {own[0]}.{own[1]} is in no layer of {own[0]}")
            continue
        for line, module, _ in _harness_imports(path, package, set(paths)):
            target = module.split(".")
            if len(target) < 2 or target[0] != own[0] or target[1] == own[1] or target[1] not in layers:
                continue
            if layers[target[1]] > layers[own[1]] or (own[0], own[1], target[1]) in SUBLAYERS_APART:
                wrong.append(f"{where}:{line} ({own[0]}.{own[1]}) imports {own[0]}.{target[1]}")
    return wrong


def test_no_subpackage_imports_from_a_later_one():
    assert back_imports_within(PACKAGE) == []


def test_the_sublayer_check_sees_back_and_sideways_imports(tmp_path):
    for sub in ("logs", "cell", "reports", "steps"):
        (tmp_path / "commission" / sub).mkdir(parents=True)
    (tmp_path / "commission" / "logs" / "recording.py").write_text("from ..steps import pipeline\n")
    (tmp_path / "commission" / "cell" / "scenario.py").write_text(
        "from ..logs.recording import x\n\n\ndef f():\n    from harness.commission.reports.report import y\n")
    (tmp_path / "commission" / "reports" / "report.py").write_text("from . import decimate\n")
    (tmp_path / "commission" / "steps" / "pipeline.py").write_text("from ..cell import scenario\n")
    (tmp_path / "commission" / "study.py").write_text("")
    assert back_imports_within(tmp_path) == ["commission/cell/scenario.py:5 (commission.cell) imports commission.reports",
                                             "commission/logs/recording.py:1 (commission.logs) imports commission.steps",
                                             "commission/study.py: commission.study is in no layer of commission"]

@pytest.mark.parametrize("name", sorted(n for n in harness.__all__ if n != "__version__"))
def test_flat_api_names_resolve(name):
    value = getattr(harness, name)
    assert getattr(value, "__name__", name) == name


def test_import_harness_is_cheap():
    # the flat API loads lazily: importing the package pulls in neither pinocchio nor matplotlib nor fmpy
    code = "import sys, harness; print(sorted(m for m in ('pinocchio', 'matplotlib', 'fmpy') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd="/")
    assert out.stdout.strip() == "[]"


GENERATED = {"fmi/variables.py",      # written by modelDescription/generate_python.py
             "fmi/detector_settings.py"}   # and by modelDescription/generate_settings.py


def _undocumented(body: list[ast.stmt], where: str) -> list[str]:
    """Public functions, methods and classes in `body` lacking a docstring or an annotation (of
    a parameter other than self/cls, or of the return); nested functions are private to theirs."""
    missing = []
    for node in body:
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            continue
        if not node.name.startswith("_"):
            lacks = [] if ast.get_docstring(node) else ["a docstring"]
            if not isinstance(node, ast.ClassDef):
                a = node.args
                params = [*a.posonlyargs, *a.args, *a.kwonlyargs, *(p for p in (a.vararg, a.kwarg) if p)]
                lacks += [f"an annotation of {p.arg}" for p in params
                          if p.annotation is None and p.arg not in ("self", "cls")]
                if node.returns is None:
                    lacks.append("a return annotation")
            if lacks:
                missing.append(f"{where}:{node.lineno} {node.name} lacks {', '.join(lacks)}")
        if isinstance(node, ast.ClassDef):
            missing += _undocumented(node.body, where)
    return missing


def undocumented(package: Path) -> list[str]:
    missing = []
    for path in sorted(package.rglob("*.py")):
        rel = path.relative_to(package).as_posix()
        if rel not in GENERATED:
            missing += _undocumented(ast.parse(path.read_text(), str(path)).body, rel)
    return missing


def test_public_names_have_docstrings_and_annotations():
    missing = undocumented(PACKAGE)
    assert not missing, "\n".join(missing)


def test_the_docstring_check_sees_what_is_missing(tmp_path):
    (tmp_path / "m.py").write_text(
        'def shown(x: int) -> int:\n    """Shown."""\n    def inner(y): return y\n    return x\n\n\n'
        'def bare(x, *rest: int, **extra):\n    return x\n\n\n'
        'class Thing:\n    def method(self, y: int):\n        """M."""\n\n    def _private(self, z): pass\n\n\n'
        'class _Hidden:\n    def open(self) -> None:\n        pass\n')
    (tmp_path / "fmi").mkdir()
    (tmp_path / "fmi" / "variables.py").write_text("def generated(x): pass\n")
    assert undocumented(tmp_path) == [
        "m.py:7 bare lacks a docstring, an annotation of x, an annotation of extra, a return annotation",
        "m.py:11 Thing lacks a docstring", "m.py:12 method lacks a return annotation",
        "m.py:19 open lacks a docstring"]


def test_generated_variable_names_are_current():
    run = subprocess.run([sys.executable, str(ROOT / "modelDescription" / "generate_python.py"), "--check"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr


def test_generated_detector_settings_are_current():
    run = subprocess.run([sys.executable, str(ROOT / "modelDescription" / "generate_settings.py"), "--check"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr


def test_variable_names_come_from_the_table():
    from harness.fmi.variables import DETECTOR, ROBOT
    assert DETECTOR.joint_names("cost", 2) == ["joint[1].cost", "joint[2].cost"]
    assert "payload.attached" in ROBOT.input
    with pytest.raises(KeyError, match="joint\\[k\\].nonsense"):
        ROBOT.joint_names("nonsense", 3)
    with pytest.raises(ValueError, match="outside 1..7"):
        DETECTOR.joint_names("q", 8)


def test_generated_fmu_reference_is_current():
    run = subprocess.run([sys.executable, str(ROOT / "modelDescription" / "generate_docs.py"), "--check"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
