"""One FMU for every platform: `kamdtw build --platforms all` cross-compiles both FMUs with zig from
their sources/ for linux64 (glibc 2.17), win64 and darwin64 (x86_64 and arm64 in one universal
dylib). Each binary's format and imports are read with binutils' objdump and LLVM's Mach-O tools;
the win64 DLLs run in a real host under Wine and the old-glibc linux64 .so files here, against the
native build's results. The darwin64 binaries are built and inspected, not run (no macOS here).

The cross builds run once for the module (about 30 s of CPU on an idle 2-core machine once zig's
cache holds its C libraries; a fresh cache first builds glibc's stubs, MinGW-w64's CRT and libSystem's
stubs, a few minutes once)."""
from __future__ import annotations

import glob
import math
import os
import re
import shutil
import subprocess
import sys
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import fmpy
import pytest
from fmpy.validation import validate_fmu

from harness.cli import main
from harness.fmi.build import FMU_NAMES, fmu_tree
from harness.fmi.platforms import (COMPILE_FLAGS, OLDEST_GLIBC, OLDEST_MACOS, PLATFORMS, parse_platforms, source_files,
                                   universal_macho, zig_command)

HERE = Path(__file__).parent
HEADERS = Path(fmpy.__file__).parent / "c-code"
STEPS = 60
# Windows' C library is not glibc: the DLLs' sin, cos and log (linked in from zig's Windows runtime)
# and atan2 and tanh (imported from the UCRT) differ from glibc's in the last bit for some arguments, which the robot's
# integration carries on over 60 steps (at most 33 ULP measured, in tauNominal).
WINDOWS_ULPS = 64

try:
    import ziglang  # noqa: F401
    NO_ZIG = None
except ImportError:
    NO_ZIG = "zig is not installed (pip install ziglang, part of the [test] extra)"
pytestmark = pytest.mark.skipif(NO_ZIG is not None, reason=str(NO_ZIG))


def llvm_tool(name: str) -> str | None:
    """An LLVM binary (llvm-14 comes with clang, which .ci/install-tools installs), or None."""
    found = shutil.which(name) or sorted(glob.glob(f"/usr/lib/llvm-*/bin/{name}"))
    return found if isinstance(found, str) else (found[-1] if found else None)


def wine() -> str | None:
    """Debian's wine64 loader (its package puts it outside PATH without the wine wrapper package)."""
    return shutil.which("wine64") or next((p for p in ("/usr/lib/wine/wine64",) if os.access(p, os.X_OK)), None)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """Both FMUs with every platform's binaries, extracted: {name: (fmu, tree)}."""
    out = tmp_path_factory.mktemp("platforms")
    assert main(["build", "--platforms", "all", "--out", str(out)]) == 0
    paths = [out / f"{name}.fmu" for name in FMU_NAMES]
    trees = {}
    for path in paths:
        tree = out / path.stem
        with zipfile.ZipFile(path) as zf:
            zf.extractall(tree)
        trees[path.stem] = (path, tree)
    return trees


@pytest.fixture(scope="module")
def prefixed_symbols(tmp_path_factory):
    """Each FMU's sources compiled for win64 with FMI2_FUNCTION_PREFIX=<Model>_, as a tool linking
    several statically does (tests/test_static_link.py on Linux): {name: the objects' defined globals}.
    (A prefixed build exports nothing from a DLL: fmi2Functions.h drops dllexport with the prefix.)"""
    out = tmp_path_factory.mktemp("prefixed")

    def compile_object(job: tuple[str, Path]) -> list[str]:
        name, source = job
        tree = fmu_tree(name)
        obj = out / f"{name}-{source.relative_to(tree / 'sources').as_posix().replace('/', '_')}.o"
        subprocess.run([*zig_command(), "cc", "-target", "x86_64-windows-gnu", *COMPILE_FLAGS, "-c",
                        f"-DFMI2_FUNCTION_PREFIX={name}_", "-I", str(tree / "sources"), "-I", str(HEADERS),
                        str(source), "-o", str(obj)], check=True, capture_output=True)
        assert "file format pe-x86-64" in run("objdump", "-f", str(obj))
        # .refptr.<name>: the compiler's pointer to an extern datum (MinGW's pseudo-relocations), not a name of ours
        return [line.split()[0].removeprefix(".refptr.")
                for line in run("nm", "-g", "--defined-only", "-P", str(obj)).splitlines() if line.strip()]

    jobs = [(name, source) for name in FMU_NAMES for source in source_files(fmu_tree(name))]
    symbols: dict[str, list[str]] = {name: [] for name in FMU_NAMES}
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        for (name, _), defined in zip(jobs, pool.map(compile_object, jobs)):
            symbols[name] += defined
    return symbols


def run(*command: str, **kwargs) -> str:
    return subprocess.run(command, capture_output=True, text=True, check=True, **kwargs).stdout


def defined_dynamic(so: Path) -> set[str]:
    return {line.split()[-1] for line in run("nm", "-D", "--defined-only", str(so)).splitlines() if line.strip()}


def native_exports(name: str) -> set[str]:
    """The fmi2 functions the native build (CMake, this machine's compiler) exports: the oracle."""
    names = defined_dynamic(fmu_tree(name) / "binaries" / "linux64" / f"{name}.so")
    assert len(names) == 34 and all(n.startswith("fmi2") for n in names)
    return names


def dll_exports(dll: Path) -> set[str]:
    text = run("objdump", "-p", str(dll))
    table = text.split("[Ordinal/Name Pointer] Table", 1)[1]
    return set(re.findall(r"^\s*\[\s*\d+\]\s+(\S+)$", table.split("\n\n", 1)[0], re.M))


def test_the_fmus_carry_every_platform_and_validate(fmus):
    for name, (fmu, tree) in fmus.items():
        assert sorted(p.name for p in (tree / "binaries").iterdir()) == ["darwin64", "linux64", "win64"]
        assert set(fmpy.supported_platforms(str(fmu))) == {"c-code", "linux64", "win64", "darwin64"}
        assert validate_fmu(str(fmu)) == [], name


@pytest.mark.parametrize("name", FMU_NAMES)
def test_linux64_needs_no_glibc_newer_than_the_oldest(fmus, name):
    so = fmus[name][1] / "binaries" / "linux64" / f"{name}.so"
    assert "file format elf64-x86-64" in run("objdump", "-f", str(so))
    dynamic = run("objdump", "-T", str(so))
    versions = {tuple(map(int, v.split("."))) for v in re.findall(r"GLIBC_([0-9.]+)", dynamic)}
    oldest = tuple(map(int, OLDEST_GLIBC.split(".")))
    assert versions and max(versions) <= oldest, sorted(versions)
    assert defined_dynamic(so) == native_exports(name)
    # the native build's, for contrast: this machine's glibc is newer, and so are the versions it binds
    native = run("objdump", "-T", str(fmu_tree(name) / "binaries" / "linux64" / f"{name}.so"))
    assert max(tuple(map(int, v.split("."))) for v in re.findall(r"GLIBC_([0-9.]+)", native)) > oldest


@pytest.mark.parametrize("name", FMU_NAMES)
def test_win64_dll_exports_every_fmi2_function_and_nothing_else(fmus, prefixed_symbols, name):
    dll = fmus[name][1] / "binaries" / "win64" / f"{name}.dll"
    assert "file format pei-x86-64" in run("objdump", "-f", str(dll))
    assert dll_exports(dll) == native_exports(name)
    # with FMI2_FUNCTION_PREFIX every fmi2 function is there prefixed, and every global the objects define
    # carries the prefix (the cores' too, which would clash with a host's otherwise)
    symbols = set(prefixed_symbols[name])
    assert {f"{name}_{n}" for n in native_exports(name)} <= symbols
    assert [s for s in symbols if not s.startswith(f"{name}_")] == []


@pytest.mark.parametrize("name", FMU_NAMES)
def test_darwin64_is_universal_with_both_architectures(fmus, name):
    lipo, objdump = llvm_tool("llvm-lipo"), llvm_tool("llvm-objdump")
    if lipo is None or objdump is None:
        pytest.skip("llvm-lipo and llvm-objdump are missing (the llvm package, which comes with clang)")
    dylib = fmus[name][1] / "binaries" / "darwin64" / f"{name}.dylib"
    assert run(lipo, "-archs", str(dylib)).split() == ["x86_64", "arm64"]
    # each slice at a multiple of its page size (arm64: 16 KiB, x86_64: 4 KiB), as lipo lays them out
    fat = run(objdump, "--macho", "--universal-headers", str(dylib))
    slices = re.findall(r"offset (\d+)\s+size \d+\s+align 2\^(\d+)", fat)
    assert [int(a) for _, a in slices] == [12, 14] and all(int(o) % (1 << int(a)) == 0 for o, a in slices)
    for arch in ("x86_64", "arm64"):
        headers = run(objdump, "--macho", f"--arch={arch}", "--private-headers", str(dylib))
        assert "MH_DYLIB" in headers or "DYLIB" in headers
        assert re.search(rf"minos {re.escape(OLDEST_MACOS)}\b", headers), arch
        if arch == "arm64":      # macOS on arm64 loads signed code only: zig's linker signs it ad hoc
            assert "LC_CODE_SIGNATURE" in headers
        trie = run(objdump, "--macho", f"--arch={arch}", "--exports-trie", str(dylib))
        exported = {m for m in re.findall(r"\s_(\w+)$", trie, re.M)}
        assert {e for e in exported if e.startswith("fmi2")} == native_exports(name), arch
        assert exported - native_exports(name) <= {"__dso_handle", "_mh_dylib_header"}   # the linker's own
        libraries = run(objdump, "--macho", f"--arch={arch}", "--dylibs-used", str(dylib))
        assert "/usr/lib/libSystem.B.dylib" in libraries
        # its install name is a plug-in's, not the temporary path it was linked at
        assert run(objdump, "--macho", f"--arch={arch}", "--dylib-id", str(dylib)).split()[-1] == f"@rpath/{name}.dylib"


def test_universal_macho_takes_thin_64_bit_slices_only():
    with pytest.raises(ValueError, match="not a thin 64-bit Mach-O"):
        universal_macho([b"\0" * 16])


def host_run(command: list[str], **kwargs) -> dict[str, float | int]:
    """loaded_host's printed outputs: Reals from hex floats, Integers as they are."""
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, **kwargs)
    assert result.returncode == 0, result.stderr
    values: dict[str, float | int] = {}
    for line in result.stdout.splitlines():
        key, text = line.split()
        values[key] = float.fromhex(text) if "0x" in text else int(text)
    assert len(values) == 6 * 7 + 1
    return values


@pytest.fixture(scope="module")
def native_run(tmp_path_factory):
    """loaded_host built by this machine's compiler, run on the native build's .so files."""
    out = tmp_path_factory.mktemp("linux-host")
    exe = out / "loaded_host"
    trees = [fmu_tree(name) for name in FMU_NAMES]
    subprocess.run([os.environ.get("CC", "cc"), "-std=c99", "-O2", "-Wall", "-Werror", str(HERE / "native" / "loaded_host.c"),
                    "-I", str(HEADERS), *(f"-I{t / 'sources'}" for t in trees), "-ldl", "-o", str(exe)], check=True)

    def on(libraries: list[Path]) -> dict[str, float | int]:
        return host_run([str(exe), *map(str, libraries), str(STEPS)])

    values = on([t / "binaries" / "linux64" / f"{t.name}.so" for t in trees])
    # the run is a real one: the detector taught, then matched the bump of the last steps
    assert values["referenceLength"] == STEPS // 2
    assert all(values[f"joint[{k}].cost"] > 1 for k in range(1, 7))
    return values, on


def test_old_glibc_linux64_gives_the_native_results_bit_for_bit(fmus, native_run):
    expected, on = native_run
    got = on([fmus[name][1] / "binaries" / "linux64" / f"{name}.so" for name in FMU_NAMES])
    assert got == expected


def ulps(a: float, b: float) -> float:
    return abs(a - b) / math.ulp(max(abs(a), abs(b)))


def test_win64_dlls_under_wine_give_the_native_results(fmus, native_run, tmp_path):
    loader = wine()
    if loader is None:
        pytest.skip("wine64 is missing (.ci/install-tools installs it)")
    expected, _ = native_run
    for name in FMU_NAMES:
        shutil.copy(fmus[name][1] / "binaries" / "win64" / f"{name}.dll", tmp_path)
    # the host, cross-compiled for Windows as the DLLs are; Windows loads DLLs from the program's folder
    subprocess.run([sys.executable, "-m", "ziglang", "cc", "-target", "x86_64-windows-gnu", "-std=c99", "-O2", "-Wall",
                    "-Werror", str(HERE / "native" / "loaded_host.c"), "-I", str(HEADERS),
                    *(f"-I{fmus[name][1] / 'sources'}" for name in FMU_NAMES), "-o", str(tmp_path / "loaded_host.exe")],
                   check=True, capture_output=True)
    env = {**os.environ, "WINEPREFIX": str(tmp_path / "wineprefix"), "WINEDEBUG": "-all", "WINEDLLOVERRIDES": "mscoree,mshtml="}
    got = host_run([loader, "loaded_host.exe", *(f"{name}.dll" for name in FMU_NAMES), str(STEPS)], cwd=tmp_path, env=env)
    assert set(got) == set(expected)
    for key, value in expected.items():
        if isinstance(value, int):
            assert got[key] == value, key
        else:
            assert ulps(got[key], value) <= WINDOWS_ULPS, (key, got[key], value)


def test_old_glibc_linux64_passes_the_fmpy_tests(fmus, tmp_path):
    """The FMU tests that run the binaries through fmpy, on trees whose linux64 is the glibc 2.17 build.
    Not tests/test_golden.py nor the comparison with a rebuild by `fmpy compile`: the zig build's
    detector computes its costs 1 to 3 ULP off the golden trace's (the native build's) in some rows,
    most likely as it has zig's own sincos linked in where the native build calls glibc's."""
    trees = tmp_path / "trees"
    for name in FMU_NAMES:
        shutil.copytree(fmu_tree(name), trees / name)
        shutil.copy(fmus[name][1] / "binaries" / "linux64" / f"{name}.so", trees / name / "binaries" / "linux64")
    tests = ["tests/test_fmi_compliance.py", "tests/test_robot_fmu.py", "tests/test_detector_fmu.py"]
    result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *tests,
                             "-k", "not test_sources_rebuild_with_fmpy_compile"],
                            cwd=HERE.parent, env={**os.environ, "KAMDTW_FMU_TREES": str(trees)},
                            capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stdout[-3000:]
    assert re.search(r"\d+ passed", result.stdout)


def test_platform_names_are_checked():
    assert parse_platforms("all") == tuple(PLATFORMS)
    assert parse_platforms("darwin64, linux64") == ("linux64", "darwin64")
    with pytest.raises(ValueError, match="unknown platform 'win32'"):
        parse_platforms("linux64,win32")


def test_build_without_zig_is_one_error_line(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "ziglang", None)      # import ziglang raises ImportError
    assert main(["build", "--platforms", "win64", "--out", str(tmp_path / "out")]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["kamdtw build: error: cross-compiling the FMUs needs zig: pip install ziglang "
                   "(or install this package with its [platforms] extra)"]
    assert not list((tmp_path / "out").glob("*.fmu"))


def test_package_and_export_ssp_carry_every_platforms_binaries(fmus, tmp_path):
    """`kamdtw package --platforms` and `kamdtw export-ssp --platforms`: the packaged detector (and the
    SSP's two FMUs) carry the same cross-compiled binaries as `kamdtw build --platforms`, byte for
    byte, beside their reference and start values, and validate."""
    from test_workflow import SMALL
    scenario_file = tmp_path / "small.toml"
    scenario_file.write_text(SMALL)
    cell = tmp_path / "cell"
    assert main(["teach", str(scenario_file), "--out", str(cell)]) == 0
    assert main(["calibrate", str(scenario_file), "--reference", str(cell / "reference.csv"), "--out", str(cell)]) == 0
    inputs = [str(scenario_file), "--reference", str(cell / "reference.csv"), "--thresholds", str(cell / "thresholds.json")]
    packaged, ssp = tmp_path / "KaMdtwDetector.fmu", tmp_path / "cell.ssp"
    assert main(["package", *inputs, "--platforms", "all", "--out", str(packaged)]) == 0
    assert main(["export-ssp", *inputs, "--platforms", "win64,darwin64", "--out", str(ssp)]) == 0
    with zipfile.ZipFile(ssp) as archive:
        for name in FMU_NAMES:
            (tmp_path / f"ssp-{name}.fmu").write_bytes(archive.read(f"resources/{name}.fmu"))
    carried = {"KaMdtwDetector": [(packaged, ("linux64", "win64", "darwin64")),
                                  (tmp_path / "ssp-KaMdtwDetector.fmu", ("win64", "darwin64"))],
               "RobotDynamics": [(tmp_path / "ssp-RobotDynamics.fmu", ("win64", "darwin64"))]}
    for name, fmu_files in carried.items():
        for fmu_file, folders in fmu_files:
            assert validate_fmu(str(fmu_file)) == [], fmu_file
            with zipfile.ZipFile(fmu_file) as archive:
                members = set(archive.namelist())
                assert "resources/reference.csv" in members or name == "RobotDynamics"
                for folder in folders:
                    extension = PLATFORMS[folder].extension
                    binary = f"binaries/{folder}/{name}{extension}"
                    assert archive.read(binary) == (fmus[name][1] / binary).read_bytes(), (fmu_file, binary)
