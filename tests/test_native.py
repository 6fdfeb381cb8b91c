"""The FMU binaries in a C importer under valgrind (memcheck): many instantiate/free cycles and a
long teach/monitor run with non-finite samples, FMU state round trips and a reset (the detector's
second round in lever.mode 2 and force.mode 1, the default for a load) must report no invalid
access and no leak."""
import os
import subprocess
from pathlib import Path

import fmpy
import pytest
from fmpy import extract, read_model_description

HERE = Path(__file__).parent


@pytest.fixture(scope="module")
def driver(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("native")
    trees = {name: Path(extract(str(fmu_dir / f"{name}.fmu"), str(out / name))) for name in ("KaMdtwDetector", "RobotDynamics")}
    exe = out / "fmu_driver"
    headers = Path(fmpy.__file__).parent / "c-code"
    cc = os.environ.get("CC", "cc")
    subprocess.run([cc, "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-Wall", "-Werror", "-g", str(HERE / "native" / "fmu_driver.c"),
                    "-I", str(headers), "-I", str(trees["KaMdtwDetector"] / "sources"),
                    "-I", str(trees["RobotDynamics"] / "sources"), "-o", str(exe), "-ldl", "-lm"], check=True)
    return exe, trees


def run_memcheck(exe, tree, kind, cycles, steps, *extra):
    md = read_model_description(str(tree))
    binary = tree / "binaries" / fmpy.platform / f"{md.coSimulation.modelIdentifier}.so"
    cmd = ["valgrind", "--error-exitcode=99", "--leak-check=full", "--errors-for-leak-kinds=definite,indirect,possible",
           "--show-leak-kinds=definite,indirect,possible", str(exe), kind, str(binary), md.guid,
           (tree / "resources").as_uri(), str(cycles), str(steps), *extra]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=900)


@pytest.mark.parametrize("kind,name,cycles,steps", [("detector", "KaMdtwDetector", 1000, 600),
                                                     ("robot", "RobotDynamics", 1000, 1500)])
def test_memcheck_clean(driver, tmp_path, kind, name, cycles, steps):
    exe, trees = driver
    extra = [str(tmp_path / "taught.csv")] if kind == "detector" else []
    result = run_memcheck(exe, trees[name], kind, cycles, steps, *extra)
    assert result.returncode == 0, result.stdout + result.stderr[-4000:]
    assert "ERROR SUMMARY: 0 errors" in result.stderr
    assert "definitely lost" not in result.stderr or "definitely lost: 0 bytes" in result.stderr
    assert result.stdout.startswith("ok:")
    if kind == "detector":
        # round 0 taught the first half and wrote it, less the non-finite samples it rejected
        taught = sum(1 for s in range(steps // 2) if s % 97 != 50)
        assert (tmp_path / "taught.csv").read_text().startswith(f"# kamdtw reference: {taught} samples")
