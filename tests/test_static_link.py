"""Both FMUs compiled from their sources/ with FMI2_FUNCTION_PREFIX and linked statically into one C
program (tests/native/two_fmus_host.c), as a tool embeds source FMUs: no symbol clashes, and the
same results, bit for bit, as the FMUs' shared libraries run by fmpy."""
import os
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import fmpy
import pytest
from fmpy import extract

from harness.fmi.driver import Fmu

HERE = Path(__file__).parent
HEADERS = Path(fmpy.__file__).parent / "c-code"
FMUS = ("KaMdtwDetector", "RobotDynamics")
STEPS = 60


def defined_globals(obj: Path) -> list[str]:
    out = subprocess.run(["nm", "-g", "--defined-only", "-P", str(obj)], capture_output=True, text=True,
                         check=True).stdout
    return [line.split()[0] for line in out.splitlines() if line.strip()]


@pytest.fixture(scope="module")
def host(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("static")
    cc = os.environ.get("CC", "cc")
    trees, objects, layer_symbols, all_symbols = {}, [], {}, {}
    for name in FMUS:
        tree = Path(extract(str(fmu_dir / f"{name}.fmu"), str(out / name)))
        trees[name] = tree
        sources = [f.get("name") for f in ET.parse(tree / "modelDescription.xml").iter("File")]
        layer_symbols[name], all_symbols[name] = [], []
        for source in sources:
            obj = out / f"{name}-{source.replace('/', '_')}.o"
            subprocess.run([cc, "-std=c99", "-O1", "-Wall", "-Werror", "-Wno-unused-parameter", "-c",
                            f"-DFMI2_FUNCTION_PREFIX={name}_", "-I", str(tree / "sources"), "-I", str(HEADERS),
                            str(tree / "sources" / source), "-o", str(obj)], check=True)
            objects.append(obj)
            all_symbols[name] += defined_globals(obj)
            if source.startswith(("fmi2/", "layer/")) or source.endswith("_fmu.c"):
                layer_symbols[name] += defined_globals(obj)
    exe = out / "two_fmus_host"
    link = subprocess.run([cc, "-std=c99", "-Wall", "-Werror", str(HERE / "native" / "two_fmus_host.c"),
                           "-I", str(HEADERS), "-I", str(trees["KaMdtwDetector"] / "sources"),
                           "-I", str(trees["RobotDynamics"] / "sources"), *map(str, objects), "-lm", "-o", str(exe)],
                          capture_output=True, text=True)
    return exe, trees, layer_symbols, link, all_symbols


def test_the_layers_external_symbols_carry_the_prefix(host):
    """Each FMU has its own copy of the FMI layer: every symbol it defines for the linker is
    prefixed, the fmi2 functions and the layer's internal ones alike."""
    _, _, layer_symbols, _, _ = host
    for name, symbols in layer_symbols.items():
        assert f"{name}_fmi2Instantiate" in symbols and f"{name}_fmi2DoStep" in symbols
        assert [s for s in symbols if not s.startswith(f"{name}_")] == []


@pytest.mark.parametrize("name", ["RobotDynamics", "KaMdtwDetector"])
def test_every_global_symbol_of_an_fmu_carries_the_prefix(host, name):
    """Not only the layer: the FMU's cores too (robot/, kamdtw/, common/), whose functions would
    otherwise clash with a host's of the same name."""
    symbols = host[4][name]
    assert len(symbols) > 30
    assert [s for s in symbols if not s.startswith(f"{name}_")] == []


def test_both_fmus_link_into_one_program(host):
    _, _, _, link, _ = host
    assert link.returncode == 0, link.stderr


def fmpy_run() -> dict:
    """The host's sequence through the shared libraries and fmpy."""
    from harness.fmi.build import build_fmu
    import tempfile
    values = {}
    with tempfile.TemporaryDirectory() as tmp:
        paths = {name: build_fmu(name, tmp) for name in FMUS}
        with Fmu(paths["KaMdtwDetector"], start_values={"window": 10}) as det, Fmu(paths["RobotDynamics"]) as rob:
            for s in range(STEPS):
                rob.set({f"joint[{k + 1}].qRef": 0.3 * (k + 1) / 6 * (1.0 - ((s % 40) - 20) * ((s % 40) - 20) / 400.0)
                         for k in range(6)})
                rob.slave.doStep(s * 0.008, 0.008)
                got = rob.get([f"joint[{k}].{o}" for o in ("q", "tau", "tauNominal") for k in range(1, 7)])
                det.set({**{f"joint[{k}].q": got[f"joint[{k}].q"] for k in range(1, 7)},
                         **{f"joint[{k}].tau": got[f"joint[{k}].tau"] for k in range(1, 7)},
                         **{f"joint[{k}].tauNominal": got[f"joint[{k}].tauNominal"] for k in range(1, 7)},
                         "teach": s < STEPS // 2})
                det.slave.doStep(s * 0.008, 0.008)
            values.update(rob.get([f"joint[{k}].{o}" for o in ("q", "tau") for k in range(1, 7)]))
            values.update(det.get([f"joint[{k}].{o}" for o in ("cost", "rawCost", "matchStart", "matchEnd")
                                   for k in range(1, 7)] + ["referenceLength"]))
    return values


def test_statically_linked_fmus_give_the_shared_libraries_results(host):
    exe, trees, _, link, _ = host
    assert link.returncode == 0, link.stderr
    result = subprocess.run([str(exe), (trees["KaMdtwDetector"] / "resources").as_uri(),
                             (trees["RobotDynamics"] / "resources").as_uri(), str(STEPS)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    printed = dict(line.split(" ", 1) for line in result.stdout.splitlines())
    expected = fmpy_run()
    assert set(printed) == set(expected)
    for name, value in expected.items():
        got = float(printed[name]) if isinstance(value, float) else int(printed[name])
        assert got == value, name
    assert expected["referenceLength"] == STEPS // 2 and expected["joint[2].matchEnd"] >= 0
    assert any(expected[f"joint[{k}].cost"] > 0 for k in range(1, 7))
