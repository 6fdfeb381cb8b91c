"""What both generators of committed files do with their text: write it where it changed, or, with
--check, say whether the committed file is the one they would write."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def write_or_check(description: str, target: Path, render, argv: list[str] | None = None) -> int:
    """The generator's command line: rewrite target with render() (only if it changed, to keep its
    time stamp), or with --check exit 1 when it is out of date."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--check", action="store_true", help="exit 1 if the file is out of date")
    args = parser.parse_args(argv)
    text = render()
    current = target.read_text() if target.exists() else ""
    if args.check:
        if current != text:
            print(f"{target} is out of date: run {Path(sys.argv[0]).name}", file=sys.stderr)
            return 1
        return 0
    if current != text:
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text)
    return 0
