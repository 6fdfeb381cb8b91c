"""Assemble .fmu archives from the FMU trees that `pip install .` compiled into this package.

Each tree ``harness/_fmu/<Model>/`` holds modelDescription.xml (generated from the variable table
in ``modelDescription/``), ``binaries/<platform>/<Model>.<so|dylib|dll>`` (the FMI 2.0 folder of
the platform it was built on, e.g. ``linux64``, ``darwin64``, ``win64``) and ``sources/`` so that
``fmpy compile`` can rebuild the binary for another platform. ``build(..., platforms=...)`` adds
binaries for other platforms, cross-compiled from the same sources (harness/fmi/platforms.py).

The FMI 3.0 FMUs, from the same tables and sources, have their trees in ``harness/_fmu/fmi3/<Model>/``
(binaries in FMI 3.0's folders, e.g. ``x86_64-linux``; ``sources/buildDescription.xml``): every
function here takes ``fmi_version="3.0"`` for them.
"""
from __future__ import annotations

import hashlib
import math
import os
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Iterable, Mapping
from functools import cache
from importlib import metadata
from pathlib import Path

from .files import replacing
from .platforms import cross_compile

PACKAGE = Path(__file__).resolve().parent.parent
FMU_NAMES = ("KaMdtwDetector", "RobotDynamics")
FMI_VERSIONS = ("2.0", "3.0")
# Where an FMI version's trees are in fmu_trees().
_TREES = {"2.0": ".", "3.0": "fmi3"}


@cache
def installed_path(name: str) -> Path:
    """``harness/<name>`` as `pip install` compiled it (``_fmu``: the FMU trees, ``_lib``: the core
    library). Beside this package when it is the installed one; otherwise (an editable install, or
    the source tree first on sys.path, as when running from the repository root) in the installed
    distribution's files."""
    here = PACKAGE / name
    if here.exists():
        return here
    try:
        there = Path(str(metadata.distribution("kamdtw-fmu").locate_file(f"harness/{name}")))
    except metadata.PackageNotFoundError:
        return here
    return there if there.exists() else here


def fmu_trees() -> Path:
    """KAMDTW_FMU_TREES (another build's trees, e.g. the sanitizer build of .ci/sanitize), else the
    installed ones."""
    return Path(os.environ.get("KAMDTW_FMU_TREES") or installed_path("_fmu"))


def fmu_tree(name: str, fmi_version: str = "2.0") -> Path:
    """The unpacked tree of FMU `name` for an FMI version (its modelDescription.xml and binaries) to
    zip into a file."""
    if name not in FMU_NAMES:
        raise ValueError(f"unknown FMU {name!r}: known are {', '.join(FMU_NAMES)}")
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"unknown FMI version {fmi_version!r}: known are {', '.join(FMI_VERSIONS)}")
    tree = fmu_trees() / _TREES[fmi_version] / name
    if not (tree / "modelDescription.xml").exists():
        raise FileNotFoundError(f"{tree} is missing: the package was installed without its compiled FMUs "
                                "(install it with 'pip install .')")
    return tree


# An FMI 3.0 variable's element names its type; FMI 2.0's is the child of its ScalarVariable.
_FMI3_TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String"}


def _variables(root: ET.Element) -> Iterable[tuple[ET.Element, str, ET.Element]]:
    """(variable element, its type as FMI 2.0 names it, the element that takes its start) of a
    modelDescription of either FMI version."""
    if root.get("fmiVersion", "").startswith("3."):
        variables = root.find("ModelVariables")
        for element in variables if variables is not None else ():
            yield element, _FMI3_TYPES.get(element.tag, element.tag), element
    else:
        for sv in root.iter("ScalarVariable"):
            typed = next(iter(sv))
            yield sv, typed.tag, typed


def _set_start(element: ET.Element, kind: str, value: str, fmi3: bool) -> None:
    """FMI 3.0's String start is a Start child; every other start is an attribute."""
    if kind == "String" and fmi3:
        for child in list(element):
            element.remove(child)
        ET.SubElement(element, "Start", value=value)
    else:
        element.set("start", value)


def _model_description(tree: Path, start_values: dict | None) -> tuple[bytes, str]:
    """The modelDescription.xml with the given start values, and the same values as the FMU's
    resources/startValues.txt (which the FMU applies at instantiation, so that it behaves as its
    XML says whether or not the master sets start values)."""
    text = (tree / "modelDescription.xml").read_bytes()
    if not start_values:
        return text, ""
    root = ET.fromstring(text)
    fmi3 = root.get("fmiVersion", "").startswith("3.")
    remaining = dict(start_values)
    lines = ["# start values of this packaged FMU (the same as in modelDescription.xml)"]
    for variable, kind, elem in _variables(root):
        name = variable.get("name")
        if name in remaining:
            value = remaining.pop(name)
            if variable.get("causality") not in ("parameter", "input"):
                raise ValueError(f"start value for {name}: only parameters and inputs take start values")
            if kind == "Boolean":
                value = "true" if value else "false"
            elif kind == "Real":
                if not math.isfinite(float(value)):      # the FMU takes finite Reals only, and so does the XML
                    raise ValueError(f"start value for {name}: {float(value)!r} is not finite")
                value = repr(float(value))
            elif kind == "Integer":
                value = str(int(value))
            elif any(c in str(value) for c in "\n\r\0"):      # the FMU reads startValues.txt line by line
                raise ValueError(f"start value for {name}: a string start value cannot span lines or hold a NUL byte")
            _set_start(elem, kind, str(value), fmi3)
            lines.append(f"{name} = {value}")
    if remaining:
        raise ValueError(f"start values for unknown variables: {', '.join(sorted(remaining))}")
    xml = b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")
    return xml, "\n".join(lines) + "\n"


def _variant_guid(xml: bytes, start_file: str, resources: dict) -> bytes:
    """A packaged FMU is another FMU than the plain one (other start values, other resources): its
    GUID is the binary's with "+" and 16 hex digits of a hash of what it adds, which the binary
    accepts as its own variant."""
    digest = hashlib.sha256(start_file.encode())
    for res_name in sorted(resources):
        content = resources[res_name]
        digest.update(res_name.encode() + b"\0")
        digest.update(bytes(content) if isinstance(content, (bytes, bytearray)) else Path(content).read_bytes())
    root = ET.fromstring(xml)
    key = "instantiationToken" if root.get("fmiVersion", "").startswith("3.") else "guid"
    root.set(key, f"{root.get(key)}+{digest.hexdigest()[:16]}")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


def _with_experiment(xml: bytes, experiment: dict) -> bytes:
    root = ET.fromstring(xml)
    element = root.find("DefaultExperiment")
    if element is None:
        element = ET.SubElement(root, "DefaultExperiment")
    for key, value in experiment.items():
        element.set(key, repr(float(value)))
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


def build_fmu(name: str, out_dir: os.PathLike | str, *, filename: str | None = None, resources: dict | None = None,
              start_values: dict | None = None, experiment: dict | None = None,
              binaries: Mapping[str, os.PathLike | str] | None = None, fmi_version: str = "2.0") -> Path:
    """Write ``out_dir/<name>.fmu`` (of FMI version fmi_version: "2.0" or "3.0").

    resources: {name in resources/: path or bytes} bundled with the FMU (e.g. a taught reference);
    start_values: {variable name: value} replacing the table's start values (e.g. thresholds);
    experiment: DefaultExperiment attributes replacing the table's (e.g. {"stopTime": a cycle's length});
    binaries: {binaries folder of the FMI version: shared library} carried as ``binaries/<folder>/`` in
    place of the tree's folder of that name, if it has one (e.g. cross_compile's).
    """
    tree = fmu_tree(name, fmi_version)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / (filename or f"{name}.fmu")
    xml, start_file = _model_description(tree, start_values)
    if start_file or resources:
        # a packaged variant always carries startValues.txt: the FMU tells by it that its resources are there
        start_file = start_file or "# start values of this packaged FMU: those of modelDescription.xml\n"
        xml = _variant_guid(xml, start_file, resources or {})
    if experiment:
        xml = _with_experiment(xml, experiment)

    # a half-written FMU is never left, under the final name or another
    with replacing(target) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", xml)
        if start_file:
            zf.writestr("resources/startValues.txt", start_file)
        replaced = {f"binaries/{folder}" for folder in binaries or {}}
        for path in sorted(tree.rglob("*")):
            rel = path.relative_to(tree).as_posix()
            if path.is_file() and rel != "modelDescription.xml" and os.path.dirname(rel) not in replaced:
                zf.write(path, rel)
        for folder, binary in sorted((binaries or {}).items()):
            zf.write(Path(binary), f"binaries/{folder}/{Path(binary).name}")
        for res_name, content in (resources or {}).items():
            if isinstance(content, (bytes, bytearray)):
                zf.writestr(f"resources/{res_name}", bytes(content))
            else:
                zf.write(Path(content), f"resources/{res_name}")
    return target


def platform_binaries(names: Iterable[str], platforms: Iterable[str], work_dir: os.PathLike | str,
                      fmi_version: str = "2.0") -> dict[str, dict[str, Path]]:
    """The FMUs' binaries for ``platforms`` (linux64, win64, darwin64; see harness/fmi/platforms.py,
    which names their folders in either FMI version), cross-compiled with zig into work_dir: {FMU:
    {folder: binary}}, for build_fmu's ``binaries``; {} without platforms (this platform's own binary
    only)."""
    platforms = list(platforms)
    if not platforms:
        return {}
    return cross_compile({name: fmu_tree(name, fmi_version) for name in names}, platforms, Path(work_dir),
                         fmi_version=fmi_version)


def build(out_dir: os.PathLike | str, names: Iterable[str] = FMU_NAMES, platforms: Iterable[str] = (),
          fmi_version: str = "2.0") -> list[Path]:
    """Build every FMU of the project for an FMI version into out_dir, with the binaries of this platform
    and, cross-compiled with zig, of ``platforms`` (platform_binaries), which replace this platform's own
    folder where they name it (linux64: the glibc 2.17 build)."""
    names = list(names)
    with tempfile.TemporaryDirectory(prefix="kamdtw-platforms-") as work:
        binaries = platform_binaries(names, platforms, work, fmi_version)
        return [build_fmu(name, out_dir, binaries=binaries.get(name), fmi_version=fmi_version) for name in names]
