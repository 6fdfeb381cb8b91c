"""The C build: each FMU's sources come from one list, its FMI version's front end and its variable
table's [model].sources, which also names the SourceFiles of its modelDescription.xml (FMI 3.0: of
sources/buildDescription.xml) and what its sources/ folder holds."""
import re
import shutil
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import fmpy
import pytest

ROOT = Path(__file__).resolve().parent.parent
FMUS = ("KaMdtwDetector", "RobotDynamics")


FRONT_ENDS = {"2.0": "fmi2/fmi2_functions.c", "3.0": "fmi3/fmi3_functions.c"}


def table_sources(name: str) -> list[str]:
    with open(ROOT / "modelDescription" / f"{name}.toml", "rb") as fh:
        return tomllib.load(fh)["model"]["sources"]


def copy_project(tmp_path: Path) -> Path:
    """The files the C build reads, in a scratch folder (so that a test may edit a table)."""
    project = tmp_path / "project"
    for part in ("fmu_src", "modelDescription", "tests/fuzz", "cmake"):
        shutil.copytree(ROOT / part, project / part)
    shutil.copy(ROOT / "CMakeLists.txt", project)
    return project


def configure(project: Path, build: Path) -> subprocess.CompletedProcess:
    return subprocess.run(["cmake", "-S", str(project), "-B", str(build), "-G", "Ninja",
                           f"-DPython_EXECUTABLE={sys.executable}"], capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("fmi_version", sorted(FRONT_ENDS))
@pytest.mark.parametrize("name", FMUS)
def test_fmu_sources_are_the_tables_list(name, fmi_version, fmu_dir, fmu3_dir):
    """The packaged FMU's SourceFiles are its FMI version's front end and the table's list; sources/
    holds those files, the headers they include (found by following the quote includes here,
    independently of the build) and the generated variables header (FMI 3.0: and buildDescription.xml),
    and nothing else. Neither version's FMU carries the other's front end."""
    listed = [FRONT_ENDS[fmi_version], *table_sources(name)]
    with zipfile.ZipFile((fmu_dir if fmi_version == "2.0" else fmu3_dir) / f"{name}.fmu") as zf:
        names = {n[len("sources/"):] for n in zf.namelist() if n.startswith("sources/") and not n.endswith("/")}
        if fmi_version == "2.0":
            files = ET.fromstring(zf.read("modelDescription.xml")).iter("File")
        else:
            files = ET.fromstring(zf.read("sources/buildDescription.xml")).iter("SourceFile")
            names.remove("buildDescription.xml")
    assert [f.get("name") for f in files] == listed
    wanted, pending = set(listed), list(listed)
    while pending:
        text = (ROOT / "fmu_src" / pending.pop()).read_text()
        for inc in re.findall(r'#\s*include\s*"([^"]+)"', text):
            if (ROOT / "fmu_src" / inc).is_file() and inc not in wanted:
                wanted.add(inc)
                pending.append(inc)
    assert names == wanted | {f"{name}_variables.h"}


def test_cmake_takes_the_sources_from_the_table(tmp_path):
    """A source added to a table is one the build compiles: a missing file is a configure error
    naming it. (A CMakeLists.txt with its own list would not notice.)"""
    project = copy_project(tmp_path)
    table = project / "modelDescription" / "KaMdtwDetector.toml"
    text = table.read_text()
    assert '"kamdtw_detector_fmu.c"]' in text
    table.write_text(text.replace('"kamdtw_detector_fmu.c"]', '"kamdtw_detector_fmu.c", "kamdtw/not_there.c"]'))
    result = configure(project, tmp_path / "build")
    assert result.returncode != 0
    assert "kamdtw/not_there.c" in result.stderr and "is not a file" in result.stderr


def test_a_source_left_out_of_the_table_is_left_out_of_the_build(tmp_path):
    project = copy_project(tmp_path)
    table = project / "modelDescription" / "RobotDynamics.toml"
    table.write_text(table.read_text().replace('"robot/simulator.c", ', ""))
    result = configure(project, tmp_path / "build")
    assert result.returncode == 0, result.stderr
    ninja = (tmp_path / "build" / "build.ninja").read_text()
    robot_objects = re.findall(r"build CMakeFiles/RobotDynamics\.dir/\S+?\.o", ninja)
    assert robot_objects and not any("simulator.c" in o for o in robot_objects)
    assert any("dynamics.c" in o for o in robot_objects)
    # the core library's robot part is the table's too
    core_objects = re.findall(r"build CMakeFiles/kamdtw\.dir/\S+?\.o", ninja)
    assert not any("robot/simulator.c" in o for o in core_objects)


@pytest.mark.parametrize("system,pointer,folder", [
    ("Linux", 8, "linux64"), ("Linux", 4, "linux32"), ("Darwin", 8, "darwin64"),
    ("Windows", 8, "win64"), ("Windows", 4, "win32")])
def test_binaries_go_to_the_fmi2_platform_folder(tmp_path, system, pointer, folder):
    """FMI 2.0 names binaries/<platform> by system and pointer size; the build's rule for it, run
    for platforms this machine is not."""
    script = tmp_path / "platform.cmake"
    script.write_text(f'include("{(ROOT / "cmake" / "fmi2_platform.cmake").as_posix()}")\n'
                      f'fmi2_platform(FOLDER {system} {pointer})\nmessage("${{FOLDER}}")\n')
    result = subprocess.run(["cmake", "-P", str(script)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stderr.strip() == folder


@pytest.mark.parametrize("name", FMUS)
def test_an_fmu_holds_one_binary_in_this_platforms_folder(name, fmu_dir):
    from fmpy import sharedLibraryExtension
    with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as zf:
        binaries = [n for n in zf.namelist() if n.startswith("binaries/") and not n.endswith("/")]
    assert binaries == [f"binaries/{fmpy.platform}/{name}{sharedLibraryExtension}"]
