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
