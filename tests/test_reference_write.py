"""The detector FMU writes a taught reference whole or not at all: into a temporary file beside
the target, renamed over it once complete. A write that fails leaves the old reference as it was
and no temporary behind."""
import os

import numpy as np

from harness.detect.reference import read_reference, write_reference
from harness.detect.twin import run_detector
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
    out = run_detector(detector_fmu, q, dev, teach=np.arange(60) < 50,      # the teach phase ends at sample 50
                       parameters={"window": 5, "referenceOutputFile": str(target)})
    assert any("cannot write reference file" in m.message for m in out["messages"])
    assert target.read_bytes() == before
    blocker.rmdir()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["reference.csv"]
