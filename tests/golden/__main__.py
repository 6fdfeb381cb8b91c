"""python -m tests.golden --update: build both FMUs from this checkout's compiled trees (as the
tests do) and rewrite the golden traces here from their fmpy runs."""
import argparse
import sys
import tempfile
from pathlib import Path

from harness.fmi.build import build

from . import HERE, TRACES, update


def main() -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.golden", description=__doc__)
    parser.add_argument("--update", action="store_true", required=True,
                        help=f"rewrite {', '.join(f'{name}_out.csv' for name in TRACES)} and their inputs in {HERE}")
    parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="kamdtw-golden-") as tmp:
        build(tmp)
        for path in update(Path(tmp)):
            print(f"{path.relative_to(Path.cwd()) if path.is_relative_to(Path.cwd()) else path}: "
                  f"{path.stat().st_size} bytes")
    print("review the change with: git diff --stat tests/golden")
    return 0


if __name__ == "__main__":
    sys.exit(main())
