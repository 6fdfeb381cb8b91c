"""Files the harness writes are whole or not there: a failed or interrupted write leaves the old
file byte for byte and no temporary file behind."""
import os
import stat
import zipfile

import pytest

from harness.fmi.build import build_fmu
from harness.fmi.files import atomic_write


def test_atomic_write_replaces_a_file_with_bytes_text_or_a_writer(tmp_path):
    path = tmp_path / "out.txt"
    atomic_write(path, b"one")
    assert path.read_bytes() == b"one"
    atomic_write(path, "two \u00e9")
    assert path.read_text(encoding="utf-8") == "two \u00e9"
    atomic_write(path, lambda tmp: tmp.write_text("three"))
    assert path.read_text() == "three"
    assert os.listdir(tmp_path) == ["out.txt"]
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask      # as open() would have made it


@pytest.mark.parametrize("failure", [OSError(28, "No space left on device"), KeyboardInterrupt()])
def test_a_failing_write_leaves_the_old_file_whole_and_no_temporary(tmp_path, failure):
    path = tmp_path / "thresholds.json"
    path.write_text("old and good\n")

    def half_then_fail(tmp):
        tmp.write_text("new but half")
        raise failure

    with pytest.raises(type(failure)):
        atomic_write(path, half_then_fail)
    assert path.read_text() == "old and good\n"
    assert os.listdir(tmp_path) == ["thresholds.json"]


def test_a_directory_in_the_way_is_an_error_and_leaves_nothing(tmp_path):
    (tmp_path / "reference.csv").mkdir()
    with pytest.raises(IsADirectoryError):
        atomic_write(tmp_path / "reference.csv", b"data")
    assert os.listdir(tmp_path) == ["reference.csv"]


def test_a_near_limit_file_name_is_written(tmp_path):
    path = tmp_path / ("x" * 250 + ".fmu")            # 254 characters: legal, though its temporary sibling is
    atomic_write(path, b"data")                         # not allowed to add to it
    assert path.read_bytes() == b"data"


def test_a_failed_fmu_build_leaves_the_old_fmu_and_no_part_file(tmp_path):
    good = build_fmu("KaMdtwDetector", tmp_path)
    before = good.read_bytes()
    with pytest.raises(FileNotFoundError):
        build_fmu("KaMdtwDetector", tmp_path, resources={"reference.csv": tmp_path / "missing.csv"})
    assert good.read_bytes() == before and zipfile.is_zipfile(good)
    assert os.listdir(tmp_path) == ["KaMdtwDetector.fmu"]
    with pytest.raises(ValueError, match="unknown variables: noSuchVariable"):
        build_fmu("KaMdtwDetector", tmp_path, start_values={"noSuchVariable": 1})
    assert os.listdir(tmp_path) == ["KaMdtwDetector.fmu"]
