"""The ``kamdtw`` command: mirrors the harness's Python API, one subcommand per task."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXAMPLES = """
a cell's commissioning, step by step (SCENARIO: a file, or load-manipulation / snap-fit):
  kamdtw teach SCENARIO --out cell
  kamdtw calibrate SCENARIO --reference cell/reference.csv --out cell
  kamdtw monitor SCENARIO --reference cell/reference.csv --thresholds cell/thresholds.json --out cell/run1
  kamdtw package SCENARIO --reference cell/reference.csv --thresholds cell/thresholds.json --out cell/Detector.fmu
"""


def _scenario(args):
    from .commission.scenario import load_scenario
    return load_scenario(args.scenario)


def _cmd_build(args) -> int:
    from .fmi.build import build
    for path in build(args.out):
        print(path)
    return 0


def _cmd_demo(args) -> int:
    from .commission.demo import run_demo
    run_demo(out_dir=Path(args.out), seed=args.seed)
    return 0


def _cmd_teach(args) -> int:
    from .commission.workflow import teach
    print(f"reference: {teach(_scenario(args), args.out)}")
    return 0


def _cmd_calibrate(args) -> int:
    from .commission.workflow import calibrate
    result = calibrate(_scenario(args), args.reference, args.out)
    th = ", ".join(f"J{k + 1} {v:.3f}" if v > 0 else f"J{k + 1} off" for k, v in enumerate(result["thresholds"]))
    far = result["false_alarm_rate"]
    print(f"thresholds: {th}")
    print(f"expected false alarms ({far['method']}): {100 * far['samples']:.3f} % of samples, "
          f"{100 * far['cycles']:.0f} % of cycles")
    print(f"written: {Path(args.out) / 'thresholds.json'}")
    return 0


def _cmd_monitor(args) -> int:
    from .commission.workflow import monitor, read_thresholds
    result = monitor(_scenario(args), args.reference, read_thresholds(args.thresholds), args.out)
    print(result["report"]["summary_data"].text(), end="")
    print(f"report: {result['report']['html']}")
    return 0


def _cmd_replay(args) -> int:
    from .commission.workflow import read_thresholds, replay
    result = replay(args.recording, _scenario(args), args.reference, read_thresholds(args.thresholds), args.out,
                    args.format)
    print(result["report"]["summary_data"].text(), end="")
    print(f"report: {result['report']['html']}")
    return 0


def _cmd_package(args) -> int:
    from .commission.export import package
    from .commission.workflow import read_thresholds
    print(package(_scenario(args), args.reference, read_thresholds(args.thresholds), args.out))
    return 0


def _cmd_export_ssp(args) -> int:
    from .commission.export import export_ssp
    from .commission.workflow import read_thresholds
    print(export_ssp(_scenario(args), args.reference, read_thresholds(args.thresholds), args.out))
    return 0


def _cmd_bench(args) -> int:
    from .benchmarks import detector, robot
    if args.target == "robot":
        robot.main_robot(args.robot, repeats=args.repeats)
    else:
        detector.main_detector(quick=args.quick)
    return 0


def _cmd_bench_detect(args) -> int:
    from .benchmarks.detection.command import main
    return main(args)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="kamdtw", description="Contact-task-aware collision detection (KA-mDTW) as FMI 2.0 FMUs",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)

    def command(name, func, help_text, description=None, aliases=()):
        p = sub.add_parser(name, help=help_text, description=description or help_text, aliases=list(aliases))
        p.set_defaults(func=func)
        return p

    def scenario_args(p, reference=True, thresholds=True):
        p.add_argument("scenario", help="scenario file (TOML), or a built-in one: load-manipulation, snap-fit")
        if reference:
            p.add_argument("--reference", required=True, help="reference CSV (from kamdtw teach)")
        if thresholds:
            p.add_argument("--thresholds", required=True, help="thresholds JSON (from kamdtw calibrate)")

    p = command("build", _cmd_build, "write the FMUs (KaMdtwDetector.fmu, RobotDynamics.fmu) into a folder",
                "Write KaMdtwDetector.fmu and RobotDynamics.fmu into OUT (binaries for this platform and sources).")
    p.add_argument("--out", default="fmus", help="output folder (default: ./fmus)")

    p = command("demo", _cmd_demo, "teach, calibrate and monitor the built-in VP-6242 load-manipulation cell",
                "Co-simulate the built-in Denso VP-6242 load-manipulation cell (RobotDynamics -> KaMdtwDetector): "
                "teach one cycle, calibrate thresholds, monitor a cycle with other place positions and one with a "
                "collision; write the reports.")
    p.add_argument("--out", default="kamdtw-demo", help="output folder (default: ./kamdtw-demo)")
    p.add_argument("--seed", type=int, default=1, help="noise seed (default: 1)")

    p = command("teach", _cmd_teach, "run the cell's nominal cycle and store the reference",
                "Run the scenario's nominal cycle (no anomalies) with the detector in teach mode; the detector "
                "FMU writes OUT/reference.csv.")
    scenario_args(p, reference=False, thresholds=False)
    p.add_argument("--out", default="cell", help="output folder (default: ./cell)")

    p = command("calibrate", _cmd_calibrate, "set per-joint thresholds from nominal cycles",
                "Run the scenario's calibration cycles (noise, varied poses), set each joint's threshold to the "
                "margin times its highest cost, estimate the false-alarm rate; write OUT/thresholds.json.")
    scenario_args(p, thresholds=False)
    p.add_argument("--out", default="cell", help="output folder (default: ./cell)")

    p = command("monitor", _cmd_monitor, "run the scenario with the detector in the loop and report",
                "Co-simulate the scenario with its anomalies injected; write OUT/recording.csv, OUT/summary.txt, "
                "figures and OUT/report.html.", aliases=("cosim",))
    scenario_args(p)
    p.add_argument("--out", default="run", help="output folder (default: ./run)")

    p = command("replay", _cmd_replay, "feed a recorded trajectory through the detector FMU",
                "Feed a recording (our CSV: time,q1..,tau1..,tauNominal1..; or a UR RTDE log) through the "
                "detector FMU, without the robot FMU; write the report.")
    p.add_argument("recording", help="recording CSV or UR RTDE log")
    scenario_args(p)
    p.add_argument("--format", choices=["auto", "csv", "rtde"], default="auto", help="recording format (default: auto)")
    p.add_argument("--out", default="replay", help="output folder (default: ./replay)")

    p = command("package", _cmd_package, "write a detector FMU carrying the reference and thresholds",
                "Write a KaMdtwDetector FMU with the reference in its resources folder and the cell's kinematics, "
                "force direction, window and thresholds as start values.")
    scenario_args(p)
    p.add_argument("--out", default="KaMdtwDetector.fmu", help="FMU file to write")

    p = command("export-ssp", _cmd_export_ssp, "write an SSP file with both FMUs and their connections",
                "Write an SSP (System Structure and Parameterization) file: the robot FMU with the cell's parameters, "
                "the packaged detector, their connections; references and events as system inputs.")
    scenario_args(p)
    p.add_argument("--out", default="cell.ssp", help="SSP file to write")

    p = command("bench", _cmd_bench, "benchmark an FMU against a baseline measured in the same run",
                "Print timings side by side with baselines measured in the same run: 'robot' runs the "
                "RobotDynamics FMU against a pinocchio ABA loop; 'detector' times one 6-joint KA-mDTW step (FMU "
                "doStep and C library) against the plain C recomputation, the numpy implementation and "
                "dtaidistance, for windows m of 64..256 and references n of 1024..16384.")
    p.add_argument("target", choices=["robot", "detector"], help="what to benchmark")
    p.add_argument("--quick", action="store_true", help="detector: only m in {64, 256}, n in {1024, 4096}")
    p.add_argument("--robot", default="vp6242", help="robot for 'robot' (default: vp6242)")
    p.add_argument("--repeats", type=int, default=15, help="repetitions per figure (default: 15)")

    from .benchmarks.detection.command import add_arguments
    add_arguments(command("bench-detect", _cmd_bench_detect, "compare collision detectors on generated cells",
                          "Generate cycles from a spec (robots, tasks, variation, anomalies, seeds), co-simulate "
                          "each once, replay six detectors on the same samples, calibrate them by one rule, and "
                          "write rates, delays, false alarms and figures; on a Dask cluster."))

    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, RuntimeError) as exc:
        print(f"kamdtw {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
