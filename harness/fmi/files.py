"""Files written whole or not at all: each is written under a temporary name in its own folder and
renamed into place (a rename within one folder is atomic), so a reader, or a run that stopped
half-way (an error, a full disk, Ctrl-C), never sees a half-written reference, recording, report,
SSP or FMU under the final name: the old file stays as it was and no temporary file is left.
A folder of files that belong together (a run's recording and report) is written the same way,
whole (replacing_folder).
"""
from __future__ import annotations

import os
import shutil
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def replacing(path: os.PathLike | str) -> Iterator[Path]:
    """Yields a fresh temporary path beside ``path`` for the caller to write; when the block ends
    without an exception that file, flushed to disk, replaces ``path``; otherwise it is removed.
    (Not mkstemp: the file is created by the caller, so it gets the permissions the umask gives,
    as a plain write would.) OS errors about the temporary file name ``path`` instead."""
    path = Path(path)
    # the temporary name stays a legal file name even when path's own one is near the limit
    tmp = path.with_name(f".{path.name[:64]}.{uuid.uuid4().hex[:12]}.part")
    try:
        try:
            yield tmp
            with open(tmp, "rb") as fh:     # on disk before it takes the old file's place
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except OSError as exc:
            if exc.filename is not None and os.fspath(exc.filename) == os.fspath(tmp):
                raise type(exc)(exc.errno, exc.strerror, str(path)) from exc
            raise
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_atomic(path: os.PathLike | str, data: bytes | str) -> Path:
    """``path`` with ``data`` (text as UTF-8), replaced whole."""
    path = Path(path)
    with replacing(path) as tmp, open(tmp, "xb") as fh:
        fh.write(data.encode() if isinstance(data, str) else data)
    return path


@contextmanager
def replacing_folder(path: os.PathLike | str) -> Iterator[Path]:
    """Yields a fresh empty folder beside ``path`` for the caller to fill; when the block ends
    without an exception it takes ``path``'s place whole, otherwise it is removed and ``path`` stays
    as it was. A folder already at ``path`` is renamed aside for the swap (a rename replaces no
    folder that holds files) and removed once the new one is in place; should the swap itself fail,
    it is renamed back. A symbolic link at ``path`` is followed: the folder it points to is
    replaced. OS errors about the temporary folders name ``path`` instead."""
    given = Path(path)
    path = Path(os.path.realpath(given))
    tag = f".{path.name[:64]}.{uuid.uuid4().hex[:12]}"
    tmp, aside = path.with_name(f"{tag}.part"), path.with_name(f"{tag}.old")

    def named(exc: OSError) -> OSError:
        """exc, naming the file in ``path`` where it names one in the temporary folder (or that folder)."""
        if exc.filename is None or not isinstance(exc.filename, (str, os.PathLike)):
            return exc
        about = Path(os.fspath(exc.filename))
        if about == aside:
            return type(exc)(exc.errno, exc.strerror, str(given))
        if about == tmp or tmp in about.parents:
            return type(exc)(exc.errno, exc.strerror, str(given / about.relative_to(tmp)))
        return exc

    moved_aside = False
    try:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp.mkdir()
            yield tmp
            if os.path.lexists(path):
                os.rename(path, aside)
                moved_aside = True
            try:
                os.rename(tmp, path)
            except BaseException:
                if moved_aside:
                    os.rename(aside, path)
                    moved_aside = False
                raise
        except OSError as exc:
            if named(exc) is exc:
                raise
            raise named(exc) from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if moved_aside:
        shutil.rmtree(aside, ignore_errors=True)
