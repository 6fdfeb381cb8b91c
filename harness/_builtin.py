"""Files given by path or by the name of one the package ships (built-in scenarios, robots, benchmark specs)."""
from __future__ import annotations

import os
import re
from pathlib import Path


def builtin_names(folder: Path) -> list[str]:
    """The names of the built-in files in folder (<name>.toml), in natural order (ur3 before ur10)."""
    return sorted((p.stem for p in folder.glob("*.toml")),
                  key=lambda name: [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name)])


def builtin_or_path(name_or_path: os.PathLike | str, folder: Path) -> tuple[Path | None, list[str]]:
    """The file name_or_path names: folder/<name>.toml for a bare built-in name, else the path as
    given; None if there is no such file. Also the built-in names, for the message that says so."""
    path = Path(name_or_path)
    if not path.suffix and (folder / f"{name_or_path}.toml").exists():
        path = folder / f"{name_or_path}.toml"
    return (path if path.is_file() else None), builtin_names(folder)


def read_builtin_or_path(name_or_path: os.PathLike | str, folder: Path, kind: str,
                         error: type[Exception]) -> tuple[str, Path]:
    """The text of the file name_or_path names (builtin_or_path) and its path; error (the reader's
    own ValueError) naming the file for one that does not exist or cannot be read: kind says what
    it is ("scenario", "benchmark spec"), as the message says "no such file or built-in <kind>"."""
    path, names = builtin_or_path(name_or_path, folder)
    if path is None:
        raise error(f"{kind} {str(name_or_path)!r}: no such file or built-in {kind} ({', '.join(names)})")
    try:
        return path.read_text(encoding="utf-8"), path
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{kind} '{path}' cannot be read: {getattr(exc, 'strerror', None) or exc}") from None
