"""Files written whole or not at all: each is written under a temporary name in its own folder and
renamed into place (a rename within one folder is atomic), so a reader, or a run that stopped
half-way, never sees a half-written report, SSP or FMU under the final name."""
from __future__ import annotations

import os
import uuid
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def replacing(path):
    """Yields a fresh temporary path beside ``path`` for the caller to write; when the block ends
    without an exception that file replaces ``path``, otherwise it is removed. (Not mkstemp: the
    file is created by the caller, so it gets the permissions the umask gives, as a plain write
    would.)"""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:12]}.part")
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_atomic(path, data: bytes | str) -> Path:
    """``path`` with ``data`` (text as UTF-8), replaced whole."""
    path = Path(path)
    with replacing(path) as tmp, open(tmp, "xb") as fh:
        fh.write(data.encode() if isinstance(data, str) else data)
    return path
