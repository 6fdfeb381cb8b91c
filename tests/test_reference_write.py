"""The detector FMU writes a taught reference whole or not at all: into a temporary file beside
the target, renamed over it once complete. A write that fails leaves the old reference as it was
and no temporary behind."""
import os
from pathlib import Path

import numpy as np
import pytest

from harness.detect.reference import read_reference, write_reference
from harness.detect.twin import run_detector
from harness.fmi.build import build_fmu
from harness.fmi.driver import FmuError
from test_detector_fmu import vp6242_cycle


def test_a_taught_reference_replaces_the_old_one_whole(detector_fmu, tmp_path):
    target = tmp_path / "reference.csv"
    write_reference(target, *vp6242_cycle(n=30, seed=1))
    old_inode = target.stat().st_ino
    q, dev = vp6242_cycle(n=60, seed=2)
    run_detector(detector_fmu, q, dev, teach=np.ones(60, bool), parameters={"window": 5, "referenceOutputFile": str(target)})
    stored_q, _ = read_reference(target)
    assert len(stored_q) == 60
    assert target.stat().st_ino != old_inode                       # a new file renamed into place
    assert sorted(p.name for p in tmp_path.iterdir()) == ["reference.csv"]


def test_a_failed_write_keeps_the_old_reference(detector_fmu, tmp_path):
    target = tmp_path / "reference.csv"
    write_reference(target, *vp6242_cycle(n=30, seed=1))
    before = target.read_bytes()
    blocker = tmp_path / f"reference.csv.part-{os.getpid()}"     # where the FMU (in this process) writes first
    blocker.mkdir()
    q, dev = vp6242_cycle(n=60, seed=2)
    with pytest.raises(FmuError) as info:                          # the teach phase ends at sample 50
        run_detector(detector_fmu, q, dev, teach=np.arange(60) < 50,
                     parameters={"window": 5, "referenceOutputFile": str(target)})
    assert str(info.value) == (f"t = 0.4: the taught reference (50 samples) was not stored: cannot write reference "
                               f"file '{target}': Is a directory")
    assert target.read_bytes() == before
    blocker.rmdir()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["reference.csv"]


def test_a_relative_output_path_is_relative_to_the_working_directory(detector_fmu, tmp_path, monkeypatch):
    """Not to the resources folder: the importer may unpack the FMU into a temporary folder and
    remove it after the run, and a packaged FMU's resources are its own, not the user's."""
    q, dev = vp6242_cycle(n=30, seed=3)
    packaged = build_fmu("KaMdtwDetector", tmp_path / "fmu", filename="Packaged.fmu",
                         start_values={"referenceOutputFile": "taught/packaged.csv"})
    monkeypatch.chdir(tmp_path)
    (tmp_path / "taught").mkdir()
    run_detector(detector_fmu, q, dev, teach=np.arange(30) < 20, parameters={"window": 5,
                                                                            "referenceOutputFile": "taught/plain.csv"})
    run_detector(packaged, q, dev, teach=np.ones(30, bool), parameters={"window": 5})     # ends at fmi2Terminate
    assert len(read_reference(tmp_path / "taught" / "plain.csv")[0]) == 20
    assert len(read_reference(tmp_path / "taught" / "packaged.csv")[0]) == 30


@pytest.mark.parametrize("given", ["absolute", "relative"])
def test_a_reference_that_cannot_be_stored_is_an_error_naming_path_and_reason(detector_fmu, tmp_path, monkeypatch,
                                                                             given):
    """At the end of teach (here at fmi2Terminate, the teach phase still open) the FMU cannot write the
    file: an fmi2Error, never a warning the end of the run would pass over."""
    monkeypatch.chdir(tmp_path)
    target = tmp_path / "no such folder" / "reference.csv" if given == "absolute" else Path("no such folder/ref.csv")
    q, dev = vp6242_cycle(n=30, seed=4)
    with pytest.raises(FmuError) as info:
        run_detector(detector_fmu, q, dev, teach=np.ones(30, bool),
                     parameters={"window": 5, "referenceOutputFile": str(target)})
    relative = "" if given == "absolute" else \
        " (referenceOutputFile is relative to the working directory of the importing process)"
    assert str(info.value) == (f"at fmi2Terminate: the taught reference (30 samples) was not stored: cannot write "
                               f"reference file '{target}': No such file or directory{relative}")

