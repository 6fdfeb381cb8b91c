"""The ``kamdtw`` command: mirrors the harness's Python API, one subcommand per task."""
from __future__ import annotations

import argparse
import math
import os
import re
import sys
import traceback
from collections.abc import Sequence
from contextlib import contextmanager
from pathlib import Path

from . import __version__

EXAMPLES = """
a cell's commissioning, step by step (SCENARIO: a file, or a built-in one: {scenarios}):
  kamdtw teach SCENARIO --out cell
  kamdtw identify-payload SCENARIO
  kamdtw check-reference SCENARIO --reference cell/reference.csv
  kamdtw calibrate SCENARIO --reference cell/reference.csv --out cell
  kamdtw monitor SCENARIO --reference cell/reference.csv --thresholds cell/thresholds.json --out cell/run1
  kamdtw package SCENARIO --reference cell/reference.csv --thresholds cell/thresholds.json --out cell/Detector.fmu

from a robot's logs (CELL: a cell file; its [recording] table says how the logs are laid out):
  kamdtw teach CELL --recording nominal.csv [--from T0 --to T1] --out cell
  kamdtw calibrate CELL --reference cell/reference.csv --recording run1.csv run2.csv run3.csv --out cell
  kamdtw replay run4.csv CELL --reference cell/reference.csv --thresholds cell/thresholds.json --events events.csv --out cell/run4
or in one go (identify with --identify, teach, check, calibrate, package; report cell/commissioning.md):
  kamdtw commission SCENARIO --out cell
"""


class CommandError(Exception):
    """A command cannot do what it was asked; the message says why (no traceback is shown)."""


def _say(args, text: str) -> None:
    """An informative line: not with --quiet (only errors and the result lines then)."""
    if not args.quiet:
        print(text)


def _scenario(args):
    from .commission.cell.scenario import load_scenario
    return load_scenario(args.scenario)


def _reference(args, scenario) -> str:
    """The --reference file, read once to check it against the scenario's robot (a malformed one
    is named before a long run)."""
    from .detect.reference import read_reference
    path = Path(args.reference)
    if not path.exists():
        raise CommandError(f"reference file '{path}' does not exist (run kamdtw teach)")
    q, _ = read_reference(path, n_joints=_n_joints(scenario))    # a FIFO, a device, a folder: named by the reader
    if len(q) < 2:
        raise CommandError(f"reference file '{path}' has {len(q)} samples: a reference needs at least 2")
    return str(path)


def _thresholds(args, scenario):
    from .commission.steps.thresholds_file import read_thresholds
    return read_thresholds(args.thresholds, n_joints=_n_joints(scenario))


def _n_joints(scenario) -> int:
    from .commission.cell.robot_table import scenario_robot
    return scenario_robot(scenario).n_joints


def _no_task(scenario) -> CommandError:
    return CommandError(f"{scenario.source or scenario.name}: this cell has no [task]: give --recording")


def _segments(args, most: int | None = None) -> list[tuple[float | None, float | None]]:
    """The --from/--to pairs (s, in the recording's own time); at most `most` of them (None: any number)."""
    starts, ends = args.starts or [], args.ends or []
    if len(starts) == len(ends):
        pairs = list(zip(starts, ends))
    elif len(starts) + len(ends) == 1:
        pairs = [(starts[0] if starts else None, ends[0] if ends else None)]
    else:
        raise CommandError(f"{len(starts)} --from and {len(ends)} --to: give them in pairs, one pair per segment")
    if most is not None and len(pairs) > most:
        raise CommandError(f"{len(pairs)} segments (--from, --to): {args.command} takes {most}")
    for t0, t1 in pairs:
        if t0 is not None and t1 is not None and t0 >= t1:
            raise CommandError(f"--from {t0:g} --to {t1:g}: a segment must end after it starts")
    return pairs


def _inputs(args):
    """The scenario, reference and thresholds a command reads, each checked, the thresholds against
    the reference they were calibrated on; the scenario with the force direction calibrate
    estimated, where the thresholds file holds one."""
    from .commission.steps.thresholds_file import check_calibrated_on, with_calibrated_force
    scenario = _scenario(args)
    reference, thresholds = _reference(args, scenario), _thresholds(args, scenario)
    check_calibrated_on(args.thresholds, reference)
    return with_calibrated_force(scenario, args.thresholds), reference, thresholds


def _force_threshold(args) -> float:
    from .commission.steps.thresholds_file import read_force_threshold
    return read_force_threshold(args.thresholds)


def _false_alarms(args):
    from .commission.steps.thresholds_file import read_false_alarm_rate
    return read_false_alarm_rate(args.thresholds)


def _profile(args):
    from .commission.steps.thresholds_file import read_profile_path
    return read_profile_path(args.thresholds)


def _output(path, folder: bool) -> Path:
    """Where a command writes (a folder, or a file), checked before it runs: not a file where a
    folder is needed nor a folder where a file is, nor under a file."""
    path = Path(path)
    try:
        if folder and path.exists() and not path.is_dir():
            raise CommandError(f"cannot write into '{path}': it is a file, not a folder")
        if not folder and path.is_dir():
            raise CommandError(f"cannot write '{path}': it is a folder (give the name of the file to write)")
        for parent in path.parents:
            if parent.exists():
                if not parent.is_dir():
                    raise CommandError(f"cannot write '{path}': '{parent}' is a file, not a folder")
                break
    except OSError as exc:
        raise CommandError(f"cannot write '{path}': {exc.strerror or exc}") from None
    return path


def _cmd_build(args) -> int:
    from .fmi.build import build
    for path in build(_output(args.out, folder=True), platforms=args.platforms,
                      fmi_version=f"{args.fmi_version}.0"):
        print(path)
    return 0


def _cmd_demo(args) -> int:
    from .commission.steps.demo import run_demo
    run_demo(out_dir=_output(args.out, folder=True), seed=args.seed, say=lambda text: _say(args, text))
    return 0


def _cmd_example_logs(args) -> int:
    from .commission.steps.example_logs import write_example_logs
    made = write_example_logs(_output(args.out, folder=True), seed=args.seed)
    for path in (made.cell, *made.logs.values(), made.events):
        print(path)
    return 0


def _cmd_teach(args) -> int:
    from .commission.steps.pipeline import teach
    scenario = _scenario(args)
    reference = teach(_source(args, scenario), _output(args.out, folder=True))
    print(f"reference: {reference}")
    if args.recording:
        from .commission.steps.from_recordings import cell_layout
        from .model.dynamics_fit import fit_path, read_nominal_fit
        if cell_layout(scenario, args.layout, args.recording[0]).nominal_source == "identified":
            print(f"nominal: {fit_path(reference)}: {read_nominal_fit(fit_path(reference)).summary()}")
    _payload_summary(args, scenario, recorded=bool(args.recording))
    return 0


def _source(args, scenario):
    """Where the command takes its samples from: the --recording files (cut by --from/--to), else the
    simulated cell, which needs a [task] and takes no --from/--to."""
    from .commission.steps.sources import Recordings, SimulatedCell
    if args.recording:
        return Recordings(scenario, args.recording, _segments(args), args.layout)
    if scenario.targets is None:
        raise _no_task(scenario)
    _no_segments(args)
    return SimulatedCell(scenario)


def _payload_summary(args, scenario, recorded: bool) -> None:
    """teach's summary of a load cell: the payload the teach run shows beside the one the cell states,
    warned of where they differ (not with --quiet)."""
    from .commission.steps.payload_check import states_payload
    if args.quiet or not states_payload(scenario):
        return
    lines, warnings = _identified_payload(args, scenario, recorded)
    for line in lines:
        print(line)
    for warning in warnings:
        print(f"kamdtw {args.command}: warning: {warning}", file=sys.stderr)


def _identified_payload(args, scenario, recorded: bool) -> tuple[list[str], list[str]]:
    from .commission.steps.payload_check import cell_payload, payload_report, recorded_payload
    from .model.payload import PayloadIdentificationError
    try:
        estimate = recorded_payload(scenario, args.recording, _segments(args), args.layout) if recorded else \
            cell_payload(scenario, getattr(args, "out", None))
    except PayloadIdentificationError as exc:
        if args.command == "identify-payload":
            raise CommandError(str(exc)) from None
        return [], [f"payload not identified: {exc}"]
    return payload_report(scenario, estimate)


def _cmd_identify_payload(args) -> int:
    scenario = _scenario(args)
    if not args.recording:
        from .commission.steps.payload_check import states_payload
        if not states_payload(scenario):
            raise CommandError(f"{scenario.source or scenario.name}: not a load-manipulation cell: give --recording")
        _no_segments(args)
    lines, warnings = _identified_payload(args, scenario, recorded=bool(args.recording))
    for line in lines:
        print(line)
    for warning in warnings:
        print(f"kamdtw {args.command}: warning: {warning}", file=sys.stderr)
    return 1 if warnings else 0


def _no_segments(args) -> None:
    if args.starts or args.ends:
        raise CommandError("--from and --to cut a recording: give --recording")


def _cmd_calibrate(args) -> int:
    from .commission.steps.pipeline import calibrate
    from .commission.steps.thresholds_file import LEVER_MIN_APPLIED
    scenario = _scenario(args)
    reference = _reference(args, scenario)
    result = calibrate(_source(args, scenario), reference, _output(args.out, folder=True),
                       estimate_force=args.estimate_force)
    if not args.quiet:
        for advice in getattr(result, "advice", ()):
            print(f"kamdtw calibrate: warning: {advice}", file=sys.stderr)
    if getattr(result, "force_estimated", False) and result.force is not None:
        print(f"force: [{', '.join(f'{v:.3f}' for v in result.force)}] ({result.force_frame} frame, estimated from "
              "the reference)")
    lever_min = getattr(result, "lever_min", {})
    if lever_min.get("source") == LEVER_MIN_APPLIED:
        _say(args, f"lever.min: {lever_min['value']:g} m (the reference check's recommendation; the cell file sets none)")
    far = result.false_alarm_rate
    print(f"thresholds: {result.thresholds_text()}")
    _say(args, f"expected false alarms ({far.method}): {100 * far.samples:.3f} % of samples, "
               f"{100 * far.cycles:.0f} % of cycles ({round(far.cycles * result.runs)} of {result.runs} held-out cycles "
               f"with an alarm; 95 % upper bound {100 * far.cycles_upper_95:.0f} % of cycles)")
    print(f"written: {Path(args.out) / 'thresholds.json'}" + (f", {result.profile}" if result.profile else ""))
    return 0


def _cmd_check_reference(args) -> int:
    from .commission.steps.reference_check import check_reference
    scenario = _scenario(args)
    check = check_reference(scenario, _reference(args, scenario))
    json_out = _output(args.json, folder=False) if args.json else None
    if not args.quiet:
        print(check.text(), end="")
    else:
        print("recommended: monitor " + (", ".join(f"J{j.joint}" for j in check.joints if j.monitored) or "none")
              + f"; lever.min {check.recommended_lever_min:g} m")
    if json_out is not None:
        with _writing(json_out):
            print(f"written: {check.write_json(json_out)}")
    return 0


def _report(args, run) -> int:
    if not args.quiet:
        print(run.report.summary_data.text(), end="")
    print(f"report: {run.report.html}")
    return 0


def _cmd_monitor(args) -> int:
    from .commission.steps.pipeline import monitor
    scenario, reference, thresholds = _inputs(args)
    if scenario.targets is None:
        raise CommandError(f"{scenario.source}: this cell has no [task] to simulate: replay a recording of it "
                           "(kamdtw replay)")
    out = _output(args.out, folder=True)
    with _writing(out):
        run = monitor(scenario, reference, thresholds, out, force_threshold=_force_threshold(args), profile=_profile(args),
                      false_alarms=_false_alarms(args))
    return _report(args, run)


def _cmd_replay(args) -> int:
    from .commission.steps.pipeline import replay_recording
    scenario, reference, thresholds = _inputs(args)
    layout = args.layout or {"auto": None, "csv": "kamdtw", "rtde": "rtde"}[args.format]
    out = _output(args.out, folder=True)
    with _writing(out):
        result = replay_recording(args.recording, scenario, reference, thresholds, out, args.events, layout,
                                  force_threshold=_force_threshold(args), profile=_profile(args),
                                  false_alarms=_false_alarms(args), segment=next(iter(_segments(args, most=1)), None))
    if args.events:
        found = sum(e["detected"] for e in result.events)
        print(f"events: {found} of {len(result.events)} detected, {result.false_alarm_samples} false-alarm samples "
              "outside them")
    print(f"recording: {result.recording_csv}")
    return _report(args, result.run)


@contextmanager
def _writing(out: Path):
    """OS errors about the file being written, a folder on its way, or a temporary file or folder
    beside it (where it is built before it is renamed into place) are errors writing that file."""
    target = Path(os.path.abspath(out))

    def concerns(name) -> bool:
        about = Path(os.path.abspath(name))
        return about == target or about in target.parents or any(
            p.parent == target.parent and p.name.startswith(f".{target.stem}") for p in (about, *about.parents))
    try:
        yield
    except OSError as exc:
        if any(isinstance(name, (str, os.PathLike)) and concerns(name) for name in (exc.filename, exc.filename2)):
            raise CommandError(f"cannot write '{out}': {exc.strerror or exc}") from None
        raise


def _cmd_package(args) -> int:
    from .commission.steps.export import package, packaged_settings
    scenario, reference, thresholds = _inputs(args)
    packaged_settings(scenario, reference, args.thresholds)     # calibrated with the window and step it packages
    out = _output(args.out, folder=False)
    with _writing(out):
        print(package(scenario, reference, thresholds, out, force_threshold=_force_threshold(args), profile=_profile(args),
                      platforms=args.platforms, fmi_version=f"{args.fmi_version}.0"))
    return 0


def _cmd_export_ssp(args) -> int:
    from .commission.steps.export import export_ssp, packaged_settings
    scenario, reference, thresholds = _inputs(args)
    packaged_settings(scenario, reference, args.thresholds)     # calibrated with the window and step it packages
    out = _output(args.out, folder=False)
    with _writing(out):
        print(export_ssp(scenario, reference, thresholds, out, flavour=args.flavour, force_threshold=_force_threshold(args),
                         profile=_profile(args), platforms=args.platforms))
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


def _cmd_identify_dh(args) -> int:
    from .commission.steps.identify_dh import comparison_lines, identify_dh, write_robot_table
    from .model.robots import load_robot
    if args.robot is None and args.recording is None:
        raise CommandError("give a robot to move (ROBOT) or a recording of its single-axis moves (--recording)")
    robot = None
    if args.robot is not None:
        robot = _cell_robot(args.robot) if args.robot.endswith(".toml") else load_robot(args.robot)
    out = _output(args.out, folder=False)
    result = identify_dh(robot, args.recording, noise=args.noise * 1e-3,
                         convention=1 if args.convention == "modified" else 0, use_fmu=args.fmu,
                         orientation=not args.positions_only, span=args.span, seed=args.seed, marker=args.marker)
    for k, axis in enumerate(result.axes, 1):
        kind = "prismatic" if axis.joint_type else "revolute"
        _say(args, f"joint {k} ({kind}): {'travel' if axis.joint_type else 'circle radius'} {axis.radius * 1e3:.1f} mm, "
                   f"rms residual {axis.rms * 1e3:.3f} mm, motion per unit q {1 + axis.scale:.4f}")
    if robot is not None and args.recording is None:
        for line in comparison_lines(result, robot, args.marker):
            _say(args, line)
    if args.recording:
        source = args.recording
    else:
        assert robot is not None        # refused above: neither a robot nor a recording
        source = f"{robot.name} ({'RobotDynamics FMU' if args.fmu else 'kinematics'})"
    comment = (f"Identified by kamdtw identify-dh from single-axis moves of {source}, TCP noise {args.noise} mm"
               f"{', positions only' if args.positions_only else ''}.")
    with _writing(out):
        limits = None if robot is None else list(zip(robot.lower, robot.upper))
        write_robot_table(out, result, limits, comment=comment)
    print(out)
    return 0


def _cmd_commission(args) -> int:
    from .commission.steps.commission_cell import commission_cell
    result = commission_cell(_scenario(args), _output(args.out, folder=True), identify=args.identify,
                        estimate_force=args.estimate_force, package=not args.no_package,
                        identify_noise=args.identify_noise * 1e-3, max_false_alarm_cycles=args.max_false_alarms)
    for step in result.steps:
        if step.status != "failed":     # a failed step is the error line
            _say(args, f"step {step.number} ({step.name}): {step.status}"
                       + (f": {step.verdict}" if step.status == "skipped" else f": {step.numbers}" if step.numbers else ""))
    if result.report is not None:
        print(f"report: {result.report} (and {result.report.with_suffix('.html').name})")
    if result.failed is not None:
        raise CommandError(f"step {result.failed.number} ({result.failed.name}): {result.failed.verdict}")
    return 0


def _share(text: str) -> float:
    value = float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"{value} is not a share in [0, 1]")
    return value


def _cell_robot(path: str):
    from .commission.cell.robot_table import scenario_robot
    from .commission.cell.scenario import load_scenario
    return scenario_robot(load_scenario(path))


def _platforms(text: str) -> tuple[str, ...]:
    from .fmi.platforms import parse_platforms
    try:
        return parse_platforms(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def platform_args(p: argparse.ArgumentParser) -> None:
    """--platforms of the commands that write FMUs (build, package, export-ssp)."""
    p.add_argument("--platforms", type=_platforms, default=(), metavar="all|LIST",
                   help="also cross-compile for these FMI 2.0 platforms with zig (pip install ziglang): 'all' or a "
                        "comma-separated list of linux64 (glibc 2.17), win64, darwin64 (default: this platform's binary only)")


def fmi_version_args(p: argparse.ArgumentParser) -> None:
    """--fmi-version of the commands that write FMUs of either version (build, package)."""
    p.add_argument("--fmi-version", choices=["2", "3"], default="2", type=lambda text: text.removesuffix(".0"),
                   help="the FMI version of the FMUs: 2 (FMI 2.0, the default) or 3 (FMI 3.0, whose binaries go "
                        "in its folders: x86_64-linux, x86_64-windows, x86_64-darwin and aarch64-darwin)")


def _seed(text: str) -> int:
    from .commission.cell.scenario import SEED_MAX
    value = int(text)
    if not 0 <= value <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"{value} is out of range [0, {SEED_MAX}]")
    return value


def _number_in(low: float, high: float, unit: str):
    """An argparse type: a finite number in [low, high] (unit: how the message names it)."""
    def number(text: str) -> float:
        value = float(text)
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text} is not a finite number")
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{text} is out of range [{low:g}, {high:g}] {unit}")
        return value
    return number


# TCP position noise added to an identification's measurement, mm: identify-dh's --noise,
# commission's --identify-noise
_tcp_noise = _number_in(0.0, 100.0, "mm")


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is not a positive integer")
    return value


# a number in a message, but not an index (joint[2] stays apart from joint[3])
NUMBER = re.compile(r"(?<![\[\w.])[-+]?\d+(\.\d+)?([eE][-+]?\d+)?(?!\])")


def _show_warnings(command: str, messages) -> None:
    """The FMUs' warnings, one line each; repeats that differ only in their numbers (times, counts)
    are one line with their count."""
    groups: dict[tuple, list] = {}
    for m in messages:
        if m.status == "Warning":
            key = (m.instance, NUMBER.sub("#", m.message))
            groups.setdefault(key, []).append(m)
    for (_instance, _), same in groups.items():
        count = f" [{len(same)} times]" if len(same) > 1 else ""
        print(f"kamdtw {command}: warning: {_fmu_text(same[0])}{count}", file=sys.stderr)


def _fmu_text(m) -> str:
    text = m.message.replace("##", "#")       # FMI 2.0 messages double a literal '#'
    return f"{m.instance}: {text}" if m.instance else text


def _run(args) -> int:
    """The command, its FMUs' warnings shown, its errors as one line: exit 1 for an error, 130 when
    interrupted; a traceback only for an internal error with --verbose."""
    import warnings
    from .commission.cell import cell_fmus as cell
    from .commission.logs.recording_layout import RecordingWarning
    from .commission.steps.calibration import CalibrationWarning
    from .commission.steps.thresholds_file import ThresholdsWarning
    from .fmi.driver import collect_messages
    cell.progress_bars = False if args.quiet else None

    def live(m):
        from tqdm import tqdm
        tqdm.write(f"kamdtw {args.command}: {m.status} [{m.category}] {_fmu_text(m)}", file=sys.stderr)

    with collect_messages(logging_on=args.verbose, on_message=live if args.verbose else None) as log, \
            warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RecordingWarning)
        warnings.simplefilter("always", ThresholdsWarning)
        warnings.simplefilter("always", CalibrationWarning)
        code, error = _outcome(args)
    for w in caught if not args.quiet else ():      # --quiet: errors and results only
        if issubclass(w.category, (RecordingWarning, ThresholdsWarning, CalibrationWarning)):
            print(f"kamdtw {args.command}: warning: {w.message}", file=sys.stderr)
        else:       # a library's (numpy's "invalid value", ...): one line, and where it came from
            print(f"kamdtw {args.command}: warning: {w.category.__name__}: {w.message} "
                  f"({Path(w.filename).name}:{w.lineno})", file=sys.stderr)
    if not args.quiet and not args.verbose:     # --verbose showed them as they came
        _show_warnings(args.command, [m for m in log.messages if error is None or m.message not in error])
    if error is not None:
        print(f"kamdtw {args.command}: {error}", file=sys.stderr)
    return code


def _outcome(args) -> tuple[int, str | None]:
    """(exit code, error line) of the command."""
    from numpy.linalg import LinAlgError
    from .commission.cell.scenario import ScenarioError
    from .fmi.driver import FmuError
    try:
        return args.func(args), None
    except KeyboardInterrupt as exc:     # its message, if any, says where (kamdtw commission's step)
        return 130, f"interrupted {exc}" if str(exc) else "interrupted"
    except LinAlgError as exc:          # numpy's words ("Singular matrix"): input the harness did not check
        return _internal_error(args, exc)
    except (CommandError, ScenarioError, FmuError, ValueError, RuntimeError) as exc:
        return 1, f"error: {exc}"
    except MemoryError:
        return 1, "error: out of memory"
    except OSError as exc:
        where = f"'{exc.filename}'" + (f" -> '{exc.filename2}'" if exc.filename2 else "") if exc.filename else ""
        return 1, f"error: {where}: {exc.strerror}" if where and exc.strerror else f"error: {exc}"
    except Exception as exc:            # a bug of the harness, not of the input
        return _internal_error(args, exc)


def _internal_error(args, exc: BaseException) -> tuple[int, str]:
    """A bug of the harness: its exception named as one (the traceback with --verbose)."""
    if args.verbose:
        traceback.print_exc()
    return 1, (f"error: internal error: {type(exc).__name__}: {exc}"
               + ("" if args.verbose else " (run with --verbose for the traceback)"))


def main(argv: Sequence[str] | None = None) -> int:
    """The kamdtw command on argv (default: sys.argv[1:]); its exit status."""
    from .commission.cell.scenario import scenario_names
    from .model.robot_table import robot_names
    scenarios, robots = ", ".join(scenario_names()), ", ".join(robot_names())
    parser = argparse.ArgumentParser(
        prog="kamdtw", description="Contact-task-aware collision detection (KA-mDTW) as FMI 2.0 FMUs",
        epilog=EXAMPLES.format(scenarios=" / ".join(scenario_names())),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"kamdtw {__version__}")

    def output_flags(p, default):
        # global flags, given before the subcommand or after it
        p.add_argument("-q", "--quiet", action="store_true", default=default,
                       help="only errors and the result lines (no progress bars, warnings or summaries)")
        p.add_argument("-v", "--verbose", action="store_true", default=default,
                       help="every log message of the FMUs, and the traceback of an internal error")

    output_flags(parser, False)
    flags = argparse.ArgumentParser(add_help=False)
    output_flags(flags, argparse.SUPPRESS)
    sub = parser.add_subparsers(dest="command", required=True)

    def command(name, func, help_text, description=None, aliases=()):
        p = sub.add_parser(name, help=help_text, description=description or help_text, aliases=list(aliases),
                           parents=[flags])
        p.set_defaults(func=func)
        return p

    from .commission.logs.recording_layout import PRESETS

    def recording_args(p, help_text, nargs):
        if nargs:
            p.add_argument("--recording", nargs=nargs, metavar="FILE", help=help_text)
        else:
            p.add_argument("--recording", action="append", metavar="FILE", help=help_text)
        p.add_argument("--layout", choices=list(PRESETS),
                       help="the logs' layout, a preset (instead of the cell's [recording] table)")

    def segment_args(p, help_text):
        p.add_argument("--from", dest="starts", type=float, action="append", metavar="T0", help=help_text)
        p.add_argument("--to", dest="ends", type=float, action="append", metavar="T1", help="end of that segment (s)")

    def scenario_args(p, reference=True, thresholds=True):
        p.add_argument("scenario", help=f"scenario file (TOML), or a built-in one: {scenarios}")
        if reference:
            p.add_argument("--reference", required=True, help="reference CSV (from kamdtw teach)")
        if thresholds:
            p.add_argument("--thresholds", required=True, help="thresholds JSON (from kamdtw calibrate)")

    p = command("build", _cmd_build, "write the FMUs (KaMdtwDetector.fmu, RobotDynamics.fmu) into a folder",
                "Write KaMdtwDetector.fmu and RobotDynamics.fmu into OUT (binaries for this platform and sources). "
                "--platforms all cross-compiles them with zig (pip install ziglang) from the FMUs' sources for "
                "linux64 (glibc 2.17), win64 and darwin64 (x86_64 and arm64, macOS 11) into the same files. "
                "--fmi-version 3 writes the FMI 3.0 Co-Simulation FMUs instead, from the same sources and variables.")
    p.add_argument("--out", default="fmus", help="output folder (default: ./fmus)")
    platform_args(p)
    fmi_version_args(p)

    p = command("demo", _cmd_demo, "teach, calibrate and monitor the built-in VP-6242 load-manipulation cell",
                "Co-simulate the built-in Denso VP-6242 load-manipulation cell (RobotDynamics -> KaMdtwDetector): "
                "teach one cycle, calibrate thresholds, monitor a cycle with other place positions and one with a "
                "collision; write the reports.")
    p.add_argument("--out", default="kamdtw-demo", help="output folder (default: ./kamdtw-demo)")
    p.add_argument("--seed", type=_seed, default=1, help="noise seed (default: 1)")

    p = command("example-logs", _cmd_example_logs, "write the example robot logs of the README's \"From your robot's logs\"",
                "Co-simulate a UR10e pick-and-place cell and write its runs as a controller logs them at 100 Hz, in "
                "UR's header-less CSV layout with a real logger's artefacts (a glitch, transients, samples dropped "
                "and logged twice, timestamp jitter): OUT/cell.toml, OUT/logs/nominal0..4.csv, OUT/logs/bump.csv "
                "(a collision) and OUT/events.csv.")
    p.add_argument("--out", default="ur10e-logs", help="output folder (default: ./ur10e-logs)")
    p.add_argument("--seed", type=_seed, default=1, help="noise and artefact seed (default: 1)")

    p = command("teach", _cmd_teach, "run the cell's nominal cycle and store the reference",
                "Run the scenario's nominal cycle (no anomalies) with the detector in teach mode; the detector "
                "FMU writes OUT/reference.csv.")
    scenario_args(p, reference=False, thresholds=False)
    p.add_argument("--out", default="cell", help="output folder (default: ./cell)")
    recording_args(p, "nominal recording(s) to teach from instead of simulating (repeat for a composite reference)",
                   nargs=None)
    segment_args(p, "start of a segment of the recording (s, in its own time); repeat with --to for several")

    p = command("identify-payload", _cmd_identify_payload, "identify the carried payload from the teach run",
                "Identify the payload a load cell carries (mass, centre of mass in the TCP frame and, where the motion "
                "excites it, inertia) by least squares from the teach run's deviations (measured - nominal torques) "
                "and the arm's kinematics, with 1-sigma uncertainties, from the simulated cell or from --recording; "
                "print it beside the cell's stated payload. Exit 1 when they differ beyond the uncertainty.")
    scenario_args(p, reference=False, thresholds=False)
    recording_args(p, "nominal recording(s) to identify from instead of simulating", nargs=None)
    segment_args(p, "start of a segment of the recording (s, in its own time); repeat with --to for several")

    p = command("calibrate", _cmd_calibrate, "set per-joint thresholds from nominal cycles",
                "Run the scenario's calibration cycles (noise, varied poses), set each joint's threshold to the "
                "margin times its highest cost, estimate the false-alarm rate; write OUT/thresholds.json.")
    scenario_args(p, thresholds=False)
    p.add_argument("--out", default="cell", help="output folder (default: ./cell)")
    p.add_argument("--estimate-force", action="store_true",
                   help="use the force direction and frame the reference shows (see check-reference) instead of "
                        "the scenario's; thresholds.json records it, and monitor, replay, package and export-ssp "
                        "take it from there")

    recording_args(p, "nominal recordings to calibrate on instead of simulating (at least 2, each one run)", nargs="+")
    segment_args(p, "start of a segment of each recording, each segment one run (s, in the recording's own time); "
                    "repeat with --to for several")

    p = command("check-reference", _cmd_check_reference, "judge a taught reference: levers, joints, force direction",
                "Per joint: the share of loaded samples whose lever is below lever.min, where the matched signal "
                "peaks, which loaded phases it sees; the joints to monitor and the lever.min to use; the force "
                "direction the reference shows in the base and the tool frame, and how much of the deviation it "
                "explains (R²).")
    scenario_args(p, thresholds=False)
    p.add_argument("--json", help="also write the check as JSON to this file")

    p = command("monitor", _cmd_monitor, "run the scenario with the detector in the loop and report",
                "Co-simulate the scenario with its anomalies injected; write OUT/recording.csv, OUT/summary.txt, "
                "figures and OUT/report.html.", aliases=("cosim",))
    scenario_args(p)
    p.add_argument("--out", default="run", help="output folder (default: ./run)")

    p = command("replay", _cmd_replay, "feed a recorded trajectory through the detector FMU",
                "Feed a recording (our CSV: time,q1..,tau1..,tauNominal1..; a UR RTDE log; any layout the cell's "
                "[recording] table describes) through the detector FMU, without the robot FMU, each sample with "
                "its own step; score the alarms against known events (--events); write OUT/recording.csv and the "
                "report.")
    p.add_argument("recording", help="recording CSV or UR RTDE log")
    scenario_args(p)
    p.add_argument("--format", choices=["auto", "csv", "rtde"], default="auto",
                   help="recording format (default: auto: the cell's [recording] table, else RTDE by its header, "
                        "else ours); --layout names any preset")
    p.add_argument("--layout", choices=list(PRESETS), help="the log's layout, a preset (instead of the cell's "
                   "[recording] table)")
    p.add_argument("--events", help="known event intervals to score the alarms against: CSV start,end[,label] "
                   "or TOML [[event]] tables (s, in the recording's own time)")
    segment_args(p, "replay the recording from T0 (s, in its own time) to --to T1 only")
    p.add_argument("--out", default="replay", help="output folder (default: ./replay)")

    p = command("package", _cmd_package, "write a detector FMU carrying the reference and thresholds",
                "Write a KaMdtwDetector FMU with the reference in its resources folder and the cell's kinematics, "
                "force direction, window and thresholds as start values (FMI 2.0, or FMI 3.0 with --fmi-version 3).")
    scenario_args(p)
    p.add_argument("--out", default="KaMdtwDetector.fmu", help="FMU file to write")
    platform_args(p)
    fmi_version_args(p)

    p = command("export-ssp", _cmd_export_ssp, "write an SSP file with both FMUs and their connections",
                "Write an SSP (System Structure and Parameterization) file: the robot FMU with the cell's parameters, "
                "the packaged detector, their connections; references and events as system inputs.")
    scenario_args(p)
    p.add_argument("--out", default="cell.ssp", help="SSP file to write")
    platform_args(p)
    p.add_argument("--flavour", choices=["fmpy", "libcosim"], default="fmpy",
                   help="fmpy: system-level inputs and outputs, start values in the FMUs (fmpy's simulate_ssp); "
                        "libcosim: component-to-component connections, parameters from the .ssv files only "
                        "(default: fmpy)")

    p = command("bench", _cmd_bench, "benchmark an FMU against a baseline measured in the same run",
                "Print timings side by side with baselines measured in the same run: 'robot' runs the "
                "RobotDynamics FMU against a pinocchio ABA loop; 'detector' times one 6-joint KA-mDTW step (FMU "
                "doStep and C library) against the plain C recomputation, the numpy implementation and "
                "dtaidistance, for windows m of 64..256 and references n of 1024..16384.")
    p.add_argument("target", choices=["robot", "detector"], help="what to benchmark")
    p.add_argument("--quick", action="store_true", help="detector: only m in {64, 256}, n in {1024, 4096}")
    p.add_argument("--robot", default="vp6242", help=f"robot for 'robot': {robots}, or a .urdf path (default: vp6242)")
    p.add_argument("--repeats", type=_positive, default=15, help="repetitions per figure (default: 15)")

    p = command("identify-dh", _cmd_identify_dh, "identify a robot's DH table from single-axis moves",
                "Move each joint alone from the home pose (on the RobotDynamics FMU with --fmu, else from the arm's "
                "kinematics, as a controller's actual_TCP_pose gives it) or read such moves from --recording (an "
                "RTDE log with actual_q_k and actual_TCP_pose_0..5, or a CSV with q1..qN and tcp_x..tcp_yaw); fit "
                "each joint's axis and write the DH table as a cell file's [robot] table. Prints the errors against "
                "the robot's exact table when the robot is known.")
    p.add_argument("robot", nargs="?", help=f"the robot to move: {robots}, a .urdf path, or a scenario file (its "
                                            "[robot] or [cell].robot); with --recording, its joint types")
    p.add_argument("--recording", help="a recording of single-axis moves instead of moving the robot")
    p.add_argument("--noise", type=_tcp_noise, default=0.0,
                   help="Gaussian TCP position noise added, mm (default: 0)")
    p.add_argument("--convention", choices=["standard", "modified"], default="standard",
                   help="the DH convention of the table (default: standard)")
    p.add_argument("--positions-only", action="store_true", help="fit the TCP positions alone (no orientations)")
    p.add_argument("--marker", type=_number_in(-10.0, 10.0, "m"), nargs=3, metavar=("X", "Y", "Z"),
                   help="measure this point (m, in the TCP frame) instead of the TCP: with --positions-only, a "
                        "point off every joint axis")
    p.add_argument("--fmu", action="store_true", help="run the moves on the RobotDynamics FMU (servoed)")
    p.add_argument("--span", type=_number_in(0.05, math.pi, "rad"), default=0.6,
                   help="how far each joint moves each way, rad (default: 0.6)")
    p.add_argument("--seed", type=_seed, default=0, help="noise seed (default: 0)")
    p.add_argument("--out", default="robot.toml", help="the [robot] table to write (default: ./robot.toml)")

    p = command("commission", _cmd_commission, "commission a cell in one go: identify, teach, check, calibrate, package",
                "Run identify-dh (with --identify), teach, the force estimation, check-reference, calibrate and "
                "package in order, each with its check; stop at the first step that fails its check (exit 1). "
                "OUT/commissioning.md reports every step done: what it did, its figures, its check, its files.")
    scenario_args(p, reference=False, thresholds=False)
    p.add_argument("--out", default="cell", help="output folder (default: ./cell)")
    p.add_argument("--identify", action="store_true",
                   help="identify the arm's DH table on the robot FMU and commission the detector with it")
    p.add_argument("--identify-noise", type=_tcp_noise, default=0.0, metavar="MM",
                   help="Gaussian TCP noise added to the identification's measurement, mm (default: 0; as "
                        "identify-dh's --noise)")
    p.add_argument("--estimate-force", action="store_true",
                   help="the detector takes the force direction the reference shows (as calibrate --estimate-force)")
    p.add_argument("--no-package", action="store_true", help="stop after calibrate (no KaMdtwDetector.fmu)")
    p.add_argument("--max-false-alarms", type=_share, default=0.2, metavar="SHARE",
                   help="calibrate's check: the largest share of held-out nominal cycles with a false alarm "
                        "(default: 0.2)")

    from .benchmarks.detection.command import add_arguments
    add_arguments(command("bench-detect", _cmd_bench_detect, "compare collision detectors on generated cells",
                          "Generate cycles from a spec (robots, tasks, variation, anomalies, seeds), co-simulate "
                          "each once, replay every detector the spec names (residual threshold, low-pass, observers, "
                          "mDTW, KA-mDTW variants, the cells' default) on the same samples, calibrate them by one "
                          "rule, and write rates, delays, false alarms and figures; on a Dask cluster."))

    args = parser.parse_args(argv)
    if args.quiet and args.verbose:
        parser.error("--quiet and --verbose exclude each other")
    try:
        return _run(args)
    except KeyboardInterrupt:           # while the harness's modules were still loading
        print(f"kamdtw {args.command}: interrupted", file=sys.stderr)
        return 130

if __name__ == "__main__":
    sys.exit(main())
