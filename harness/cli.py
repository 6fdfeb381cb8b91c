"""The ``kamdtw`` command: mirrors the harness's Python API, one subcommand per task."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _cmd_build(args) -> int:
    from .build import build
    for path in build(args.out):
        print(path)
    return 0


def _cmd_demo(args) -> int:
    from .demo import run_demo
    run_demo(out_dir=Path(args.out), seed=args.seed)
    return 0


def _cmd_bench(args) -> int:
    from . import bench
    if args.target == "robot":
        bench.main_robot(args.robot, repeats=args.repeats)
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="kamdtw", description="Contact-task-aware collision detection (KA-mDTW) as FMI 2.0 FMUs")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build", help="write the FMUs (KaMdtwDetector.fmu, RobotDynamics.fmu) into a folder",
                       description="Write KaMdtwDetector.fmu and RobotDynamics.fmu into OUT (binaries for this platform and sources).")
    p.add_argument("--out", default="fmus", help="output folder (default: ./fmus)")
    p.set_defaults(func=_cmd_build)

    p = sub.add_parser("demo", help="teach and monitor a built-in VP-6242 load-manipulation cell",
                       description="Build the detector FMU, teach it on the built-in Denso VP-6242 load-manipulation "
                                   "cycle, then monitor a cycle with other place positions and one with a collision.")
    p.add_argument("--out", default="kamdtw-demo", help="output folder (default: ./kamdtw-demo)")
    p.add_argument("--seed", type=int, default=1, help="noise seed (default: 1)")
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("bench", help="benchmark an FMU against a baseline measured in the same run",
                       description="Print timings side by side with a baseline measured in the same run: "
                                   "'robot' runs the RobotDynamics FMU against a pinocchio ABA loop.")
    p.add_argument("target", choices=["robot"], help="what to benchmark")
    p.add_argument("--robot", default="vp6242", help="robot for 'robot' (default: vp6242)")
    p.add_argument("--repeats", type=int, default=7, help="repetitions per figure (default: 7)")
    p.set_defaults(func=_cmd_bench)

    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, RuntimeError) as exc:
        print(f"kamdtw {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
