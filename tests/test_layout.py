"""The package's architecture holds: each layer imports only from the layers before it, the flat
API names what it says, every public name is documented and annotated, and the generated variable
names match the variable tables."""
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
          "commission": 3, "benchmarks": 3, "cli": 4, "_palette": 0}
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
