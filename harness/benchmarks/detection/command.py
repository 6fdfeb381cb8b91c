"""The `kamdtw bench-detect` subcommand: its arguments and what it prints."""
from __future__ import annotations

import argparse
import time


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The subcommand's arguments, added to its parser."""
    p.add_argument("spec", nargs="?", default=None,
                   help="benchmark spec (TOML), or a built-in one: default, full, goals, artefacts "
                        "(default: default)")
    p.add_argument("--full", action="store_true", help="the built-in full spec (for a cluster) when no SPEC is given")
    p.add_argument("--scheduler", default=None, help="an existing Dask scheduler, tcp://host:port "
                                                      "(default: a LocalCluster on this machine's cores)")
    p.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: one per core)")
    p.add_argument("--out", default="bench-detect", help="output folder (default: ./bench-detect)")


def main(args: argparse.Namespace) -> int:
    """Run the benchmark the arguments name, write its outputs and print where; the exit status."""
    from .metrics import write_outputs
    from .run import run_benchmark
    from .spec import load_spec
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers {args.workers}: at least 1")
    spec = load_spec(args.spec, full=args.full)
    t0 = time.perf_counter()
    result = run_benchmark(spec, workers=args.workers, scheduler=args.scheduler)
    written = write_outputs(result, args.out)
    print(written["text"], end="")
    print(f"\n{len(result['scored'])} scored cycles, {len(result['calibrated'])} calibration cycles, "
          f"{len(result['references'])} references in {time.perf_counter() - t0:.0f} s")
    print("written: " + ", ".join(str(written[k]) for k in ("markdown", "summary", "runs", "thresholds")) + ", " +
          ", ".join(str(p) for p in written["figures"]))
    return 0
