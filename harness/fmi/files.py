"""Files written whole or not at all: each is written under a temporary name in its own folder and
renamed into place (a rename within one folder is atomic), so a reader, or a run that stopped
half-way (an error, a full disk, Ctrl-C), never sees a half-written reference, recording, report,
SSP or FMU under the final name: the old file stays as it was and no temporary file is left.
"""
from __future__ import annotations

import os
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
