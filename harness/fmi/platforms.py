"""The FMUs' binaries for other platforms than this one, cross-compiled with zig (``zig cc``, from the
``ziglang`` wheel on PyPI: ``pip install ".[platforms]"``) from an FMU tree's own ``sources/``, the
files its modelDescription.xml names as SourceFiles (the ones ``fmpy compile`` builds), against the
FMI 2.0 headers fmpy ships. One FMU can then carry:

- ``binaries/linux64``: x86_64 Linux against glibc 2.17 (RHEL/CentOS 7 and every later distribution),
  where the native build needs the glibc of the machine that built it;
- ``binaries/win64``: an x86_64 Windows DLL (MinGW-w64 with the Universal C Runtime, Windows 10 or
  later as shipped, older Windows with the UCRT update);
- ``binaries/darwin64``: a universal Mach-O dylib with an x86_64 and an arm64 slice, macOS 11 or
  later. FMI 2.0 names one folder for 64-bit macOS and importers on Apple silicon (fmpy, the
  Reference FMUs' build) load ``darwin64`` too, so both architectures go into one file, as Apple's
  ``lipo`` makes it (written here: the fat header is 20 bytes a slice).

The FMI 3.0 FMUs (``fmi_version="3.0"``) are built from their trees' sources the same way, against
fmpy's FMI 3.0 headers, into FMI 3.0's folders: ``x86_64-linux``, ``x86_64-windows``, and for darwin64
two folders of thin dylibs, ``x86_64-darwin`` and ``aarch64-darwin`` (FMI 3.0 names a folder per
architecture). The platforms keep their FMI 2.0 names as the CLI's ``--platforms`` takes them.

Every build is compiled with ``-ffp-contract=off``: no multiply-add is fused (x86_64's baseline has
no FMA, arm64's has, and clang would fuse there by default), so each platform's binary rounds the
same operations as the native one.
"""
from __future__ import annotations

import os
import shutil
import struct
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

OLDEST_GLIBC = "2.17"
OLDEST_MACOS = "11.0"


@dataclass(frozen=True)
class Platform:
    """An FMI 2.0 binaries folder and the zig targets that fill it (several: one universal Mach-O),
    and the FMI 3.0 folder of each of those targets' binaries."""

    folder: str
    zig_targets: tuple[str, ...]
    extension: str
    fmi3_folders: tuple[str, ...]


PLATFORMS: dict[str, Platform] = {p.folder: p for p in (
    Platform("linux64", (f"x86_64-linux-gnu.{OLDEST_GLIBC}",), ".so", ("x86_64-linux",)),
    Platform("win64", ("x86_64-windows-gnu",), ".dll", ("x86_64-windows",)),
    Platform("darwin64", (f"x86_64-macos.{OLDEST_MACOS}", f"aarch64-macos.{OLDEST_MACOS}"), ".dylib",
             ("x86_64-darwin", "aarch64-darwin")),
)}

# The native build's (CMakeLists.txt) flags, and -ffp-contract=off (see above); -g0: no debug info
# (zig cc emits it by default), as a CMake Release build has none.
COMPILE_FLAGS = ("-std=c99", "-O3", "-DNDEBUG", "-fPIC", "-fvisibility=hidden", "-fno-math-errno", "-ffp-contract=off",
                 "-g0", "-s")


class CrossCompileError(RuntimeError):
    """zig is missing or a cross-compilation failed (the message carries the compiler's output)."""


def parse_platforms(text: str) -> tuple[str, ...]:
    """``"all"`` or a comma-separated list of FMI 2.0 folders (linux64, win64, darwin64), in PLATFORMS' order."""
    names = list(PLATFORMS) if text.strip() == "all" else [part.strip() for part in text.split(",") if part.strip()]
    unknown = [name for name in names if name not in PLATFORMS]
    if unknown or not names:
        raise ValueError(f"unknown platform {', '.join(map(repr, unknown)) or repr(text)}: "
                         f"give 'all' or some of {', '.join(PLATFORMS)}")
    return tuple(name for name in PLATFORMS if name in names)


def zig_command() -> list[str]:
    """The command that runs zig: the ``ziglang`` package's, through this Python."""
    try:
        import ziglang  # noqa: F401  (only whether it is installed)
    except ImportError:
        raise CrossCompileError("cross-compiling the FMUs needs zig: pip install ziglang "
                                "(or install this package with its [platforms] extra)") from None
    return [sys.executable, "-m", "ziglang"]


def fmi_headers() -> Path:
    """The FMI 2.0 and 3.0 headers fmpy ships (as the native build uses)."""
    import fmpy
    return Path(fmpy.__file__).parent / "c-code"


def source_files(tree: Path) -> list[Path]:
    """The C files of an FMU tree's SourceFiles (its modelDescription.xml; FMI 3.0: the SourceFiles of
    sources/buildDescription.xml), in sources/."""
    build_description = tree / "sources" / "buildDescription.xml"
    if build_description.exists():
        root = ET.parse(build_description).getroot()
        return [tree / "sources" / f.get("name", "") for f in root.iter("SourceFile")]
    root = ET.parse(tree / "modelDescription.xml").getroot()
    return [tree / "sources" / f.get("name", "") for f in root.iter("File")]


def model_identifier(tree: Path) -> str:
    """The FMU's Co-Simulation modelIdentifier, the name of its binaries."""
    element = ET.parse(tree / "modelDescription.xml").getroot().find("CoSimulation")
    if element is None or not element.get("modelIdentifier"):
        raise ValueError(f"{tree / 'modelDescription.xml'}: no CoSimulation modelIdentifier")
    return str(element.get("modelIdentifier"))


def compile_shared_library(tree: Path, zig_target: str, out: Path, *, defines: Sequence[str] = ()) -> Path:
    """Compile the FMU tree's sources into the shared library ``out`` for one zig target (e.g.
    ``x86_64-windows-gnu``); defines: extra ``NAME=VALUE`` macros (``FMI2_FUNCTION_PREFIX=...``)."""
    out = Path(out)
    with tempfile.TemporaryDirectory(prefix="zig-") as work:   # zig writes .pdb and .lib beside its output
        built = Path(work) / out.name
        # a dylib records its install name, by default the path it was linked at (here a temporary
        # folder's): @rpath/<file> names it as a loaded plug-in's, the same wherever it was built
        install_name = [f"-Wl,-install_name,@rpath/{out.name}"] if "-macos" in zig_target else []
        command = [*zig_command(), "cc", "-target", zig_target, *COMPILE_FLAGS, *(f"-D{d}" for d in defines),
                   "-shared", "-I", str(tree / "sources"), "-I", str(fmi_headers()),
                   *map(str, source_files(tree)), "-lm", *install_name, "-o", str(built)]
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0:
            lines = result.stderr.strip().splitlines() or [f"exit status {result.returncode}"]
            first = next((line for line in lines if "error" in line), lines[0])
            raise CrossCompileError(f"zig cc -target {zig_target} failed for {tree.name}: {first.strip()}")
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(built), out)
    return out


# Mach-O: a thin file starts with MH_MAGIC_64 (little-endian here) and its CPU type and subtype; a
# universal one with FAT_MAGIC and, big-endian, per slice: cputype, cpusubtype, offset, size, align.
MH_MAGIC_64 = 0xFEEDFACF
FAT_MAGIC = 0xCAFEBABE
CPU_TYPE_ARM64 = 0x0100000C
SLICE_ALIGN = {CPU_TYPE_ARM64: 14}     # log2: arm64's 16 KiB pages; others (x86_64) 4 KiB


def universal_macho(slices: Sequence[bytes]) -> bytes:
    """One universal ("fat") Mach-O file of thin 64-bit ones, laid out as lipo does: a header, then
    each slice at an offset aligned to its page size."""
    header = struct.pack(">II", FAT_MAGIC, len(slices))
    entries, body = [], b""
    offset = len(header) + 20 * len(slices)
    for data in slices:
        magic, cputype, cpusubtype = struct.unpack_from("<Iii", data)
        if magic != MH_MAGIC_64:
            raise ValueError("universal_macho: a slice is not a thin 64-bit Mach-O file")
        align = SLICE_ALIGN.get(cputype, 12)
        start = -(-offset // (1 << align)) * (1 << align)
        body += b"\0" * (start - offset) + data
        entries.append(struct.pack(">iiIII", cputype, cpusubtype, start, len(data), align))
        offset = start + len(data)
    return header + b"".join(entries) + body


def cross_compile(trees: Mapping[str, Path], platforms: Iterable[str], out_dir: Path,
                  *, jobs: int | None = None, fmi_version: str = "2.0") -> dict[str, dict[str, Path]]:
    """Build each FMU tree's binary for each platform into ``out_dir/<FMU>/<folder>/<Model><ext>``,
    the zig invocations ``jobs`` at a time (default: the CPUs); returns {FMU: {folder: binary}}, the
    folders those of the FMI version (FMI 3.0: one a zig target, no universal Mach-O)."""
    out_dir = Path(out_dir)
    chosen = [PLATFORMS[name] for name in platforms]
    work = [(name, tree, platform, target) for name, tree in trees.items() for platform in chosen
            for target in platform.zig_targets]

    def one(item: tuple[str, Path, Platform, str]) -> Path:
        name, tree, platform, target = item
        binary = f"{model_identifier(tree)}{platform.extension}"   # a DLL records its own file name
        return compile_shared_library(tree, target, out_dir / name / "slices" / target / binary)

    with ThreadPoolExecutor(max_workers=jobs or os.cpu_count() or 1) as pool:
        built = dict(zip(((name, platform.folder, target) for name, _, platform, target in work), pool.map(one, work)))
    result: dict[str, dict[str, Path]] = {}
    for name, tree in trees.items():
        identifier = model_identifier(tree)
        for platform in chosen:
            if fmi_version == "3.0":
                for zig_target, folder in zip(platform.zig_targets, platform.fmi3_folders):
                    target = out_dir / name / folder / f"{identifier}{platform.extension}"
                    target.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(built[(name, platform.folder, zig_target)], target)
                    result.setdefault(name, {})[folder] = target
                continue
            target = out_dir / name / platform.folder / f"{identifier}{platform.extension}"
            target.parent.mkdir(parents=True, exist_ok=True)
            slices = [built[(name, platform.folder, t)] for t in platform.zig_targets]
            if len(slices) == 1:
                shutil.copyfile(slices[0], target)
            else:
                target.write_bytes(universal_macho([s.read_bytes() for s in slices]))
            result.setdefault(name, {})[platform.folder] = target
    return result
