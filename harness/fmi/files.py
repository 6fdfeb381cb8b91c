"""Files written whole or not at all: a write goes to a temporary file in the target's folder,
which replaces the target only once it is complete. An interrupted or failed write (a full disk,
Ctrl-C, an exception in the writer) leaves the old file as it was and no temporary file behind.
"""
from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Union

Content = Union[bytes, str, Callable[[Path], object]]


def atomic_write(path, content: Content) -> Path:
    """Write path from content: bytes, str (UTF-8), or a callable that writes the temporary file
    whose path it is given (for writers that want a path: zipfile, savefig). Returns path.

    The temporary file is a sibling of path (so that the rename stays on one file system) and the
    rename is os.replace, atomic on POSIX and Windows; the new file gets the permissions a plain
    open() would have given it."""
    path = Path(path)
    if not isinstance(content, (bytes, bytearray, str)) and not callable(content):
        raise TypeError(f"atomic_write({str(path)!r}): content must be bytes, str or a callable, "
                        f"not {type(content).__name__}")
    # the temporary name must stay a legal file name even when path's own name is near the limit
    with _naming(path):
        fd, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name[:64]}.", suffix=".part")
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "wb") as fh:
            if isinstance(content, (bytes, bytearray, str)):
                fh.write(content.encode() if isinstance(content, str) else bytes(content))
        if callable(content):
            content(tmp)
        with open(tmp, "rb+") as fh:      # on disk before it takes the old file's place
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        with _naming(path):
            os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


@contextmanager
def _naming(path: Path):
    """OS errors about the temporary file are errors about the file being written."""
    try:
        yield
    except OSError as exc:
        raise type(exc)(exc.errno, exc.strerror, str(path)) from exc


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
