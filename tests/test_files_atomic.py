"""Files the harness writes are whole or not there: a failed or interrupted write leaves the old
file byte for byte and no temporary file behind."""
import os
import stat
import zipfile

import pytest

from harness.fmi.build import build_fmu
from harness.fmi.files import replacing, replacing_folder, write_atomic


def test_a_file_is_replaced_whole_with_bytes_text_or_by_a_writer(tmp_path):
    path = tmp_path / "out.txt"
    write_atomic(path, b"one")
    assert path.read_bytes() == b"one"
    write_atomic(path, "two \u00e9")
    assert path.read_text(encoding="utf-8") == "two \u00e9"
    with replacing(path) as tmp:
        tmp.write_text("three")
        assert path.read_text(encoding="utf-8") == "two \u00e9"       # the old file until the new one is whole
    assert path.read_text() == "three"
    assert os.listdir(tmp_path) == ["out.txt"]
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask      # as open() would have made it


@pytest.mark.parametrize("failure", [OSError(28, "No space left on device"), KeyboardInterrupt()])
def test_a_failing_write_leaves_the_old_file_whole_and_no_temporary(tmp_path, failure):
    path = tmp_path / "thresholds.json"
    path.write_text("old and good\n")

    with pytest.raises(type(failure)):
        with replacing(path) as tmp:
            tmp.write_text("new but half")
            raise failure
    assert path.read_text() == "old and good\n"
    assert os.listdir(tmp_path) == ["thresholds.json"]


def test_errors_name_the_file_written_not_its_temporary_and_leave_nothing(tmp_path):
    (tmp_path / "reference.csv").mkdir()
    with pytest.raises(IsADirectoryError) as info:
        write_atomic(tmp_path / "reference.csv", b"data")
    assert info.value.filename == str(tmp_path / "reference.csv")
    assert os.listdir(tmp_path) == ["reference.csv"]
    with pytest.raises(FileNotFoundError) as info:
        write_atomic(tmp_path / "no folder" / "thresholds.json", "{}")
    assert info.value.filename == str(tmp_path / "no folder" / "thresholds.json")
    with pytest.raises(FileNotFoundError) as info:          # an error about another file is left as it is
        with replacing(tmp_path / "out.fmu"):
            open(tmp_path / "missing.csv").close()
    assert info.value.filename == str(tmp_path / "missing.csv") and os.listdir(tmp_path) == ["reference.csv"]


def test_a_near_limit_file_name_is_written(tmp_path):
    path = tmp_path / ("x" * 250 + ".fmu")            # 254 characters: legal, though its temporary sibling is
    write_atomic(path, b"data")                         # not allowed to add to it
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


def _tree(folder):
    return {str(p.relative_to(folder)): p.read_bytes() if p.is_file() else None for p in sorted(folder.rglob("*"))}


def test_a_folder_is_replaced_whole_or_left_as_it_was(tmp_path):
    run = tmp_path / "run"
    with replacing_folder(run) as folder:
        (folder / "recording.csv").write_text("one")
        (folder / "fmus").mkdir()
        (folder / "fmus" / "x.fmu").write_text("fmu")
        assert not run.exists()                        # nothing under the name until it is whole
    assert _tree(run) == {"recording.csv": b"one", "fmus": None, "fmus/x.fmu": b"fmu"}
    for failure in (KeyboardInterrupt(), OSError(28, "No space left on device")):
        with pytest.raises(type(failure)):
            with replacing_folder(run) as folder:
                (folder / "recording.csv").write_text("two, and no report yet")
                raise failure
        assert _tree(run) == {"recording.csv": b"one", "fmus": None, "fmus/x.fmu": b"fmu"}
        assert os.listdir(tmp_path) == ["run"]
    with replacing_folder(run) as folder:               # the old folder's files do not linger in the new one
        (folder / "summary.txt").write_text("three")
    assert _tree(run) == {"summary.txt": b"three"} and os.listdir(tmp_path) == ["run"]


def test_a_failing_folder_swap_puts_the_old_folder_back_and_errors_name_the_folder(tmp_path, monkeypatch):
    run = tmp_path / "run"
    run.mkdir()
    (run / "summary.txt").write_text("old")
    real_rename = os.rename

    def refuse_the_new_one(src, dst):
        if str(src).endswith(".part"):
            raise PermissionError(13, "Permission denied", os.fspath(src), None, os.fspath(dst))
        real_rename(src, dst)
    monkeypatch.setattr(os, "rename", refuse_the_new_one)
    with pytest.raises(PermissionError) as info:
        with replacing_folder(run) as folder:
            (folder / "summary.txt").write_text("new")
    assert info.value.filename == str(run)
    assert _tree(run) == {"summary.txt": b"old"} and os.listdir(tmp_path) == ["run"]
    monkeypatch.undo()
    with pytest.raises(FileNotFoundError) as info:        # about a file inside: named where it was to be
        with replacing_folder(run) as folder:
            write_atomic(folder / "no such folder" / "summary.txt", "x")
    assert info.value.filename == str(run / "no such folder" / "summary.txt")
