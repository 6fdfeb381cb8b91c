"""One command from nothing to a commissioned cell (``kamdtw commission``): identify, teach, force
estimation, check-reference, calibrate and package in order, each step the harness's own function
(harness.commission.steps.identify_dh, .pipeline, .reference_check, .export), each with a check. The first step that
fails its check stops the run; commissioning.md reports every step done so far either way.

The folder never mixes two commissionings: the run starts by removing the files a previous one left
there (OUTPUTS; robot.toml stays, see remove_outputs), so that an old FMU or thresholds.json never
stands beside a new reference, and
commissioning.md is rewritten before every step, saying which step is running. A run stopped by
Ctrl-C (or by an error) reports the step it stopped in and that the folder is not a commissioned
cell; one killed outright leaves the report saying which step was running.

The steps and their checks (also in docs/user-guide.md, "One command: kamdtw commission"):

1. identify         only with identify=True, or for an arm without a DH table: identify-dh on the
                    RobotDynamics FMU (virtual commissioning: the simulated arm is the true one); the
                    detector takes the identified table (robot.toml), the robot FMU keeps the arm.
                    Check: every joint axis's fit has an rms TCP residual of at most IDENTIFY_TOLERANCE.
2. teach            the nominal cycle -> reference.csv. Check: the detector FMU stored it (TeachError).
3. force            the direction the reference shows against the cell's (angle, R², better frame).
                    Check: the direction the detector will use (the cell's, or with estimate_force the
                    estimated one) explains at least reference_check.MIN_R2 of the loaded deviation.
4. check-reference  which joints to monitor and which lever.min to use. Check: some channel sees the
                    task: with lever-scaled matching (lever_mode clamp or regularized) some joint's
                    lever where the force acts is above reference_check.USABLE_LEVER; mDTW and the residual
                    match torques and always pass (their advice is reported).
5. calibrate        thresholds.json. Check: the leave-one-out false alarms are in at most
                    max_false_alarm_cycles (default MAX_FALSE_ALARM_CYCLES) of the nominal cycles.
6. package          KaMdtwDetector.fmu (skipped with package=False). Check: fmpy's validate_fmu finds
                    no problem.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ... import _palette as palette
from ...detect.force_direction import angle_between_lines
from ...detect.levers import signed_levers
from ...detect.matched import matched
from ...detect.reference import read_reference, read_reference_samples
from ...fmi.files import write_atomic
from ...model.dh import BASE, TOOL
from . import reference_check as checking
from .export import package as package_fmu
from .identify_dh import Identification, comparison_lines, identify_dh, write_robot_table
from ..cell.cell_fmus import detector_settings
from ..cell.robot_table import RobotSpec, scenario_robot
from ..cell.scenario import Scenario
from .pipeline import calibrate, teach
from .thresholds_file import PROFILE_FILE, THRESHOLDS_FILE, Calibration

IDENTIFY_TOLERANCE = 1e-3       # m: the largest rms TCP residual of a joint axis's fit that passes
MAX_FALSE_ALARM_CYCLES = 0.2    # the largest share of held-out nominal cycles with a false alarm that passes
STEPS = ("identify", "teach", "force", "check-reference", "calibrate", "package")
PASSED, FAILED, SKIPPED, INTERRUPTED = "passed", "failed", "skipped", "interrupted"
REPORT_FILE = "commissioning.md"
REPORT_PAGE = "commissioning.html"      # its twin for a browser: the same steps, the figures inline, the verdict in colour
# the files each step writes into the folder; a commissioning removes those of teach on first
OUTPUTS = {"identify": ("robot.toml",), "teach": ("reference.csv",), "force": ("force.png",),
           "check-reference": ("reference-check.json", "reference.png"),
           "calibrate": (THRESHOLDS_FILE, PROFILE_FILE, "calibration.png"), "package": ("KaMdtwDetector.fmu",)}


@dataclass(frozen=True)
class CommissioningStep:
    """One step of a commissioning: what it did, its figures, its check's verdict, the files it wrote."""
    number: int                     # 1-based, as in STEPS
    name: str
    status: str                     # passed, failed, skipped
    did: str
    verdict: str
    figures: list[str] = field(default_factory=list)
    files: list[str] = field(default_factory=list)
    numbers: str = ""               # what the step came to in a number or two (kamdtw commission prints it)


@dataclass
class Commissioning:
    """A commissioning's steps (those done, in order) and what they produced; ``failed`` is the step
    that stopped it (None: every step passed or was skipped)."""
    # the cell as it was commissioned, with the identified table if any (an estimated force
    # direction is in the calibration, as thresholds.json holds it)
    scenario: Scenario
    out_dir: Path
    steps: list[CommissioningStep] = field(default_factory=list)
    identification: Identification | None = None
    reference: Path | None = None
    force_check: checking.ReferenceCheck | None = None      # with the cell's direction
    reference_check: checking.ReferenceCheck | None = None  # with the direction the detector uses
    calibration: Calibration | None = None
    fmu: Path | None = None
    report: Path | None = None
    running: str | None = None      # the step under way (the report says so until it ends)
    finished: bool = False          # every step run, or stopped by its check (not by an interrupt or an error)

    @property
    def failed(self) -> CommissioningStep | None:
        """The step whose check failed, or that an interrupt or an error stopped, if one did."""
        return next((s for s in self.steps if s.status in (FAILED, INTERRUPTED)), None)

    @property
    def ok(self) -> bool:
        """Whether every step passed (or was skipped)."""
        return self.failed is None


class CommissioningInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a commissioning: the message says in which step, and that the report says so."""


class _Stop(Exception):
    """A step's check failed: its verdict, with the figures found so far."""

    def __init__(self, verdict: str, figures: list[str] | None = None):
        super().__init__(verdict)
        self.verdict, self.figures = verdict, figures or []


def _vector(v) -> str:
    return "[" + ", ".join(f"{x:.3f}" for x in v) + "]"


def _png(fig, path: Path) -> Path:
    import io
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
    return write_atomic(path, buf.getvalue())


def _reference_figure(scenario: Scenario, reference: Path, path: Path) -> Path:
    """The taught reference: each joint's deviation, and its lever as the detector measures it."""
    from matplotlib.figure import Figure
    q, deviation, qd, qdd = read_reference_samples(reference)
    levers = matched(detector_settings(scenario, scenario_robot(scenario)), q, deviation, qd, qdd).lever
    from matplotlib.lines import Line2D
    from ..reports.report_contents import LEVER_FLOOR
    fig = Figure(figsize=(10, 1.6 * q.shape[1] + 0.6), layout="constrained")
    axes = fig.subplots(q.shape[1], 1, sharex=True, squeeze=False)[:, 0]
    for k, ax in enumerate(axes):
        ax.plot(deviation[:, k], color=palette.DEVIATION, lw=1)
        ax.set_ylabel(f"J{k + 1} [N·m]")
        ax.ticklabel_format(axis="y", useOffset=False)
        twin = ax.twinx()
        lever = np.where(levers[:, k] <= LEVER_FLOOR, 0.0, levers[:, k])     # a zero lever's rounding: 0
        twin.plot(1000 * lever, color=palette.LEVER, lw=1)
        twin.set_ylabel("lever [mm]")
        twin.ticklabel_format(axis="y", useOffset=False)
        if not lever.any():
            twin.set_ylim(-0.05, 1.0)
            twin.set_yticks([0])
            ax.text(0.99, 0.9, "lever 0: the task force has no arm about this joint", transform=ax.transAxes,
                    ha="right", va="top", fontsize=8, color=palette.LEVER)
    fig.legend(handles=[Line2D([], [], color=palette.DEVIATION, lw=1, label="deviation [N·m]"),
                        Line2D([], [], color=palette.LEVER, lw=1, label="lever length [mm]")],
               loc="outside upper center", ncol=2, fontsize=8, frameon=False, title_fontsize=11,
               title="The taught reference: each joint's deviation, and its lever for the detector's force direction")
    axes[-1].set_xlabel("reference sample")
    return _png(fig, path)


def _force_figure(scenario: Scenario, reference: Path, check: checking.ReferenceCheck, path: Path) -> Path:
    """The task force along the reference, F = sum s_k d_k / sum s_k^2 with s the signed levers (as
    the detector's force.estimate): for the cell's direction and for the one the reference shows best."""
    from matplotlib.figure import Figure
    chain = detector_settings(scenario, scenario_robot(scenario)).chain()
    q, deviation = read_reference(reference)
    step = scenario.step
    t = np.arange(len(q)) * step
    fig = Figure(figsize=(10, 3), layout="constrained")
    ax = fig.subplots()
    directions = [(check.force, check.force_frame, f"the cell's direction (R² {check.detector_direction_r2:.3f})",
                   palette.series_style(0))]
    if check.estimate is not None:
        best = check.estimate.best
        directions.append((best.direction, best.frame, f"estimated, {best.frame} frame (R² {best.r2_profile:.3f})",
                           palette.series_style(1)))
    for direction, frame, label, style in directions:
        s = signed_levers(chain, q, direction, BASE if frame == "base" else TOOL)
        norm = (s ** 2).sum(axis=1)
        force = np.where(norm > 1e-12, (s * deviation).sum(axis=1) / np.where(norm > 1e-12, norm, 1.0), np.nan)
        ax.plot(t, force, color=style.color, ls=style.dash, lw=1, label=label)
    for start, end in check.phases:
        ax.axvspan(start * step, end * step, color="0.85", lw=0, zorder=0)
    ax.plot([], [], color="0.85", lw=6, label="loaded phases")
    ax.set_xlabel("time in the reference [s]")
    ax.set_ylabel("task force [N]")
    fig.legend(fontsize=8, loc="outside upper center", ncol=3, frameon=False, title_fontsize=11,
               title="The task force along the taught reference, as the detector's force.estimate sees it")
    return _png(fig, path)


def _calibration_figure(cal: Calibration, path: Path) -> Path:
    """Each channel's peak cost per calibration run against its threshold."""
    from matplotlib.figure import Figure
    peaks = np.asarray(cal.peak_costs)
    limits = list(cal.thresholds) + ([cal.force_threshold] if peaks.shape[1] > len(cal.thresholds) else [])
    names = [f"J{k + 1}" for k in range(len(cal.thresholds))] + ["force"] * (len(limits) - len(cal.thresholds))
    fig = Figure(figsize=(8, 3.3), layout="constrained")
    ax = fig.subplots()
    for c in range(peaks.shape[1]):
        ax.plot(np.full(len(peaks), c), peaks[:, c], "o", color=palette.COST, mfc="none", ms=5,
                label="highest cost of a run" if c == 0 else None)
        if limits[c] > 0:
            ax.plot([c - 0.3, c + 0.3], [limits[c]] * 2, "-", color=palette.THRESHOLD, lw=2,
                    label="threshold" if c == 0 else None)
    ax.set_xticks(range(len(names)), names)
    ax.set_yscale("log")
    ax.set_ylabel("cost")
    fig.legend(loc="outside upper center", ncol=2, fontsize=8, frameon=False, title_fontsize=11,
               title=f"Calibration: {cal.runs} nominal runs, thresholds {cal.margin:g} × the highest peak")
    return _png(fig, path)


def _identified(scenario: Scenario, identification: Identification) -> Scenario:
    """The scenario with the identified DH table for the detector; the robot FMU keeps the arm."""
    spec = scenario.robot_spec if scenario.robot_spec is not None and scenario.robot_spec.label() == scenario.robot \
        else RobotSpec(urdf=scenario.robot) if scenario.robot.endswith(".urdf") else RobotSpec(name=scenario.robot)
    spec = replace(spec, identified_dh=identification.chain,
                   identified_base=tuple(float(v) for v in np.asarray(identification.base).ravel()))
    return replace(scenario, robot_spec=spec)


def _identify(result: Commissioning, noise: float, forced: bool) -> list[str]:
    scenario = result.scenario
    arm = scenario_robot(scenario)
    identification = identify_dh(arm, noise=noise, use_fmu=True, seed=scenario.seed, work_dir=result.out_dir)
    result.identification = identification
    figures = [f"joint {k} ({'prismatic' if a.joint_type else 'revolute'}): "
               f"{'travel' if a.joint_type else 'circle radius'} {a.radius * 1e3:.1f} mm, rms residual "
               f"{a.rms * 1e3:.3f} mm" for k, a in enumerate(identification.axes, 1)]
    figures += comparison_lines(identification, arm)[-2:]
    worst = int(np.argmax([a.rms for a in identification.axes]))
    figures.append(f"numbers: worst rms TCP residual {identification.axes[worst].rms * 1e3:.3f} mm (joint {worst + 1}), "
                   f"tolerance {IDENTIFY_TOLERANCE * 1e3:g} mm")
    if identification.axes[worst].rms > IDENTIFY_TOLERANCE:
        raise _Stop(f"joint {worst + 1}'s axis fits its TCP path with an rms residual of "
                    f"{identification.axes[worst].rms * 1e3:.3f} mm, above the tolerance of "
                    f"{IDENTIFY_TOLERANCE * 1e3:g} mm (a noisy measurement, or a joint that did not move alone)", figures)
    out = write_robot_table(result.out_dir / "robot.toml", identification, list(zip(arm.lower, arm.upper)),
                            comment=f"Identified by kamdtw commission from single-axis moves of {arm.name} on the "
                                    f"RobotDynamics FMU, TCP noise {noise * 1e3:g} mm.")
    result.scenario = _identified(scenario, identification)
    why = "asked for (--identify)" if forced else f"{arm.name} has no DH table"
    figures.insert(0, f"identified because {why}; the detector takes the identified table, the robot FMU keeps the arm")
    return figures + [f"files: {out}"]


def _taught(result: Commissioning) -> Path:
    """The reference the teach step wrote, which the later steps take."""
    if result.reference is None:
        raise _Stop("no reference: the teach step has not written one")
    return result.reference


def _force(result: Commissioning, estimate_force: bool) -> tuple[list[str], Scenario]:
    """The force step's figures and the scenario with the direction the detector will use."""
    check = checking.check_reference(result.scenario, _taught(result))
    result.force_check = check
    figures = [f"the cell's direction (as the detector takes it): {_vector(check.force)} in the {check.force_frame} "
               f"frame, explains R² {check.detector_direction_r2:.3f} of the loaded deviation"]
    if check.estimate is None:
        raise _Stop(check.advice[0] if check.advice else "the reference has no loaded sample", figures)
    for fit in (check.estimate.base, check.estimate.tool):
        angle = (f", {angle_between_lines(check.force, fit.direction):.1f}° from the cell's"
                 if fit.frame == check.force_frame else "")
        figures.append(f"estimated in the {fit.frame} frame: {_vector(fit.direction)}, {fit.magnitude:.3g} N, "
                       f"R² {fit.r2_profile:.3f}{angle}")
    best = check.estimate.best
    figures.append(f"better frame: {best.frame}")
    figures.append(f"files: {_force_figure(result.scenario, _taught(result), check, result.out_dir / 'force.png')}")
    scenario = result.scenario
    if estimate_force:
        try:
            direction, frame = checking.estimated_direction(check)
        except ValueError as exc:
            raise _Stop(str(exc), figures) from None
        figures.append(f"used (--estimate-force): {_vector(direction)} in the {frame} frame")
        used, r2 = "the estimated direction", best.r2_profile
        scenario = checking.with_force_direction(scenario, direction, frame)
    else:
        used, r2 = "the cell's direction", check.detector_direction_r2
    off = angle_between_lines(check.force, best.direction) if best.frame == check.force_frame else None
    figures.append(f"numbers: {used} explains R² {r2:.3f} (at least {checking.MIN_R2} needed)"
                   + (f"; the estimate is {off:.1f}° from the cell's" if off is not None else ""))
    if r2 < checking.MIN_R2:
        better = "" if estimate_force else (f"; the reference shows {_vector(best.direction)} in the {best.frame} "
                                            f"frame (R² {best.r2_profile:.3f}): --estimate-force uses it")
        raise _Stop(f"{used} explains R² {r2:.3f} of the loaded deviation, below {checking.MIN_R2}{better}",
                    figures)
    return figures, scenario


def _check_reference(result: Commissioning, judged: Scenario) -> list[str]:
    check = checking.check_reference(judged, _taught(result))
    result.reference_check = check
    out = write_atomic(result.out_dir / "reference-check.json", check.to_json())
    figure = _reference_figure(judged, _taught(result), result.out_dir / "reference.png")
    figures = check.text().splitlines()[1:] + [f"files: {out}", f"files: {figure}"]
    watched = [f"J{j.joint}" for j in check.joints if j.monitored]
    figures.append(f"numbers: monitor {', '.join(watched) or 'no joint'}; lever.min {check.recommended_lever_min:g} m "
                   f"recommended; largest median lever {max(j.median_lever for j in check.joints):.3f} m")
    if detector_settings(judged, scenario_robot(judged)).is_lever_scaled and not check.sees_force:
        largest = max(check.joints, key=lambda j: j.median_lever)
        raise _Stop(f"no joint can see the task's force with lever_mode = \"{check.lever_mode}\": no lever reaches "
                    f"{checking.USABLE_LEVER} m where it acts (the largest median: J{largest.joint}, "
                    f"{largest.median_lever:.3f} m); lever_mode = \"residual\" or method = \"mdtw\" works here",
                    figures)
    return figures


def _calibrate(result: Commissioning, estimate_force: bool, max_false_alarm_cycles: float) -> list[str]:
    # with estimate_force, calibrate estimates the direction itself and records it in
    # thresholds.json, as kamdtw calibrate --estimate-force does
    cal = calibrate(result.scenario, _taught(result), result.out_dir, estimate_force=estimate_force)
    result.calibration = cal
    far = cal.false_alarm_rate
    figures = [f"{cal.runs} nominal cycles, margin {cal.margin:g}: thresholds {cal.thresholds_text()}",
               f"expected false alarms ({far.method}): {100 * far.samples:.3f} % of samples, {100 * far.cycles:.0f} % "
               f"of cycles, at most {100 * far.cycles_upper_95:.0f} % of cycles (95 % upper bound)",
               f"files: {result.out_dir / 'thresholds.json'}"]
    figures.append(f"numbers: {cal.runs} nominal cycles; false alarms in {100 * far.cycles:.0f} % of them, at most "
                   f"{100 * far.cycles_upper_95:.0f} % (95 % upper bound)")
    if cal.profile:       # [calibrate] profile = true: the threshold profile beside it
        figures.append(f"files: {cal.profile}")
    figures.append(f"files: {_calibration_figure(cal, result.out_dir / 'calibration.png')}")
    if far.cycles > max_false_alarm_cycles:
        raise _Stop(f"{100 * far.cycles:.0f} % of the held-out nominal cycles raise a false alarm, more than "
                    f"{100 * max_false_alarm_cycles:.0f} %: give [calibrate] more runs or a larger margin", figures)
    return figures


def _package(result: Commissioning) -> list[str]:
    from fmpy.validation import validate_fmu
    if result.calibration is None:
        raise _Stop("no calibration: the calibrate step has not run")
    out = package_fmu(result.scenario, _taught(result), result.calibration, result.out_dir / "KaMdtwDetector.fmu")
    result.fmu = out
    problems = validate_fmu(str(out))
    figures = [f"fmpy validate_fmu: {len(problems)} problem{'' if len(problems) == 1 else 's'}", f"files: {out}",
               f"numbers: {len(problems)} problem{'' if len(problems) == 1 else 's'} (fmpy), "
               f"{out.stat().st_size / 1024:.0f} KiB"]
    if problems:
        raise _Stop(f"fmpy finds {len(problems)} problem(s) in '{out}': {'; '.join(map(str, problems))}", figures)
    return figures


DID = {
    "identify": "Moved each joint alone on the RobotDynamics FMU and fitted the DH table to its TCP poses (identify-dh).",
    "teach": "Ran the nominal cycle with the detector in teach mode; the detector FMU stored the reference.",
    "force": "Estimated the task force's direction from the reference and compared it with the cell's.",
    "check-reference": "Judged the reference for the detector: the joints to monitor, lever.min, what the levers see.",
    "calibrate": "Ran the nominal calibration cycles, set the thresholds and estimated the false-alarm rate.",
    "package": "Wrote the detector FMU with the reference and the thresholds, and validated it with fmpy.",
}


def commission_cell(scenario: Scenario, out_dir: os.PathLike | str, identify: bool = False, estimate_force: bool = False,
               package: bool = True, identify_noise: float = 0.0,
               max_false_alarm_cycles: float = MAX_FALSE_ALARM_CYCLES) -> Commissioning:
    """Commission the scenario's cell into out_dir: identify (with identify=True, or for an arm without
    a DH table; identify_noise, m, is TCP noise added to its measurement), teach, force estimation
    (estimate_force: the detector takes the estimated direction), check-reference, calibrate and
    package (unless package=False), each the harness's own function, each checked (see the module's
    notes). The first failing check stops the run: the result's ``failed`` step says why.
    out_dir/commissioning.md reports every step done, whether the run stopped or not. The files a
    previous commissioning left in out_dir are removed first (remove_outputs). Ctrl-C in a step raises
    CommissioningInterrupted once the report says where; another error is reported and raised."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    result = Commissioning(scenario=scenario, out_dir=out_dir)
    judged = scenario
    remove_outputs(out_dir)

    def run(name: str, work, skipped: str | None = None) -> bool:
        number = STEPS.index(name) + 1
        if skipped is not None:
            result.steps.append(CommissioningStep(number, name, SKIPPED, DID[name], skipped))
            return True
        status, verdict = PASSED, _VERDICT[name].format(limit=max_false_alarm_cycles)
        try:
            result.running = name
            write_report(result)
            figures = work()
        except _Stop as stop:
            status, verdict, figures = FAILED, stop.verdict, stop.figures
        except (ValueError, RuntimeError) as exc:      # TeachError, IdentificationError, a servo that is unstable
            status, verdict, figures = FAILED, str(exc), []
        except KeyboardInterrupt:
            result.steps.append(CommissioningStep(number, name, INTERRUPTED, DID[name], "interrupted (Ctrl-C)"))
            raise
        except BaseException as exc:        # a full disk, a bug: reported, then raised as it is
            result.steps.append(CommissioningStep(number, name, FAILED, DID[name], f"stopped by an error: {exc}"))
            raise
        finally:
            result.running = None
        # a step's lines: its figures, and the files it wrote and its numbers, marked so
        files = [f.removeprefix("files: ") for f in figures if f.startswith("files: ")]
        numbers = "; ".join(f.removeprefix("numbers: ") for f in figures if f.startswith("numbers: "))
        figures = [f for f in figures if not f.startswith(("files: ", "numbers: "))]
        result.steps.append(CommissioningStep(number, name, status, DID[name], verdict, figures, files, numbers))
        return status == PASSED

    def taught() -> list[str]:
        result.reference = teach(result.scenario, out_dir)
        q, _ = read_reference(result.reference)
        return [f"{len(q)} samples of {q.shape[1]} joints, {len(q) * result.scenario.step:.2f} s", f"files: {result.reference}",
                f"numbers: {len(q)} samples, {len(q) * result.scenario.step:.2f} s at {1 / result.scenario.step:g} Hz"]

    def forced() -> list[str]:
        nonlocal judged
        figures, judged = _force(result, estimate_force)
        return figures

    try:
        has_table = scenario_robot(scenario).dh is not None
        no_identify = "the cell's robot has a DH table (identify=True, --identify, measures one)"
        steps = [("identify", lambda: _identify(result, identify_noise, identify),
                  None if identify or not has_table else no_identify),
                 ("teach", taught, None), ("force", forced, None),
                 ("check-reference", lambda: _check_reference(result, judged), None),
                 ("calibrate", lambda: _calibrate(result, estimate_force, max_false_alarm_cycles), None),
                 ("package", lambda: _package(result), None if package else "not asked for (package=False, --no-package)")]
        for name, work, skipped in steps:
            if not run(name, work, skipped):
                break
        result.finished = True
    except KeyboardInterrupt:           # in a step, or between two
        raise CommissioningInterrupted(f"{_where(result)}; {out_dir / REPORT_FILE} says so: the folder is not a "
                                       "commissioned cell") from None
    finally:
        result.report = write_report(result)
    return result


_VERDICT = {
    "identify": f"passed: every joint axis fits with an rms TCP residual within {IDENTIFY_TOLERANCE * 1e3:g} mm",
    "teach": "passed: the detector FMU stored the taught reference, whole",
    "force": f"passed: the direction the detector uses explains at least {checking.MIN_R2} of the loaded deviation",
    "check-reference": "passed: some channel sees the task",
    "calibrate": "passed: the leave-one-out false alarms are in at most {limit:.0%} of the nominal cycles",
    "package": "passed: fmpy finds no problem in the FMU",
}


def remove_outputs(out_dir: Path) -> None:
    """Remove the files a previous commissioning left in out_dir (OUTPUTS from teach on, and its
    report), so that none of them stands beside this one's as if they belonged together. robot.toml
    stays: it may be a table identified by hand (kamdtw identify-dh), no later step reads it, and
    identify replaces it when it runs."""
    later = [name for step in STEPS[STEPS.index("teach"):] for name in OUTPUTS[step]]
    for name in (REPORT_FILE, REPORT_PAGE, *later):
        path = out_dir / name
        if path.is_file() or path.is_symlink():
            path.unlink()


NOT_A_CELL = "the files in this folder are not a commissioned cell"


def _where(result: Commissioning) -> str:
    """Where an interrupted commissioning stopped: in its interrupted step, or after the last step done."""
    last = result.steps[-1] if result.steps else None
    if last is None:
        return "before step 1"
    return f"{'at' if last.status == INTERRUPTED else 'after'} step {last.number} ({last.name})"


def _headline(result: Commissioning) -> str:
    failed = result.failed
    if result.running is not None:
        number = STEPS.index(result.running) + 1
        return (f"**Running step {number} ({result.running}):** {NOT_A_CELL} until this report says the "
                "commissioning ended (a run killed outright leaves this line)")
    if failed is not None and failed.status == INTERRUPTED:
        return (f"**Interrupted at step {failed.number} ({failed.name}):** {NOT_A_CELL}: they are those of the "
                "steps reported below; run kamdtw commission again")
    if failed is not None:
        return f"**Stopped at step {failed.number} ({failed.name}):** {failed.verdict}"
    if not result.finished:
        return (f"**Interrupted {_where(result)}:** {NOT_A_CELL}: they are those of the steps reported below; run "
                "kamdtw commission again")
    return "**Commissioned:** every step run passed its check."


def report_text(result: Commissioning) -> str:
    """commissioning.md's text: a section per step done, what it did, its figures, its check's verdict
    and the files it wrote."""
    failed = result.failed
    lines = [f"# Commissioning of {result.scenario.name}", "",
             f"Cell: `{result.scenario.source or result.scenario.name}`; robot: {result.scenario.robot}; "
             f"output folder: `{result.out_dir}`.", "", _headline(result), ""]
    for step in result.steps:
        lines += [f"## Step {step.number}: {step.name} ({step.status})", ""]
        if step.status == SKIPPED:
            lines += [f"Skipped: {step.verdict}.", ""]
            continue
        lines += [step.did, ""]
        if step.numbers:
            lines += [f"**In numbers:** {step.numbers}.", ""]
        if step.name == "calibrate" and result.calibration is not None and step.status != INTERRUPTED:
            lines += _channel_table(result.calibration) + [""]
        if step.figures:
            lines += ["```", *step.figures, "```", ""]
        check = {PASSED: step.verdict, INTERRUPTED: f"not reached: {step.verdict}"}.get(step.status,
                                                                                        f"failed: {step.verdict}")
        lines += [f"Check: {check}", ""]
        if step.files:
            lines += ["Files: " + ", ".join(f"`{Path(f).name}`" for f in step.files), ""]
        lines += [f"![{Path(f).stem}]({Path(f).name})\n" for f in step.files if f.endswith(".png")]
    done = {s.name for s in result.steps}
    left = [name for name in STEPS if name not in done]
    if left:
        why = ("running or still to run" if result.running is not None else
               "an earlier step failed its check" if result.finished else
               "an error stopped the run" if failed is not None and failed.status == FAILED else
               "the run was interrupted")
        lines += ["## Not run", "", ", ".join(left) + f" ({why})", ""]
    return "\n".join(lines).rstrip() + "\n"


def _channel_rows(cal: Calibration) -> list[tuple[str, str, str, str]]:
    """Per channel (the joints', the task force's where calibrated): its name, threshold, the highest
    peak cost of the calibration runs and its margin below the threshold."""
    peaks = np.asarray(cal.peak_costs, float)
    limits = list(cal.thresholds) + ([cal.force_threshold] if peaks.shape[1] > len(cal.thresholds) else [])
    rows = []
    for c, limit in enumerate(limits):
        name = f"J{c + 1}" if c < len(cal.thresholds) else "task force"
        peak = float(peaks[:, c].max()) if len(peaks) else float("nan")
        rows.append((name, f"{limit:.4g}" if limit > 0 else "off", f"{peak:.4g}",
                     f"{limit / peak:.2f} ×" if limit > 0 and peak > 0 else "–"))
    return rows


def _channel_table(cal: Calibration) -> list[str]:
    lines = ["| channel | threshold | highest cost of a calibration run | threshold / that |", "|---|---:|---:|---:|"]
    return lines + [f"| {' | '.join(row)} |" for row in _channel_rows(cal)]


def _status_colour(status: str) -> str:
    return palette.VERDICT[{PASSED: "good", SKIPPED: "good", FAILED: "bad"}.get(status, "warn")]


def report_page(result: Commissioning) -> str:
    """commissioning.html's text: report_text's steps for a browser, the verdict in colour, each
    step's numbers, figures (its PNG files inline: the page stands alone) and files."""
    import base64
    import html
    import re
    from ..reports.report_page import STYLE
    failed = result.failed
    headline = re.sub(r"\*\*(.*?)\*\*", r"\1", _headline(result))
    level = "good" if result.finished and failed is None and result.running is None else (
        "bad" if failed is not None and failed.status == FAILED else "warn")
    colour = palette.VERDICT[level]
    parts = [f"<h1>Commissioning of {html.escape(result.scenario.name)}</h1>",
             f'<div class="verdict {level}" id="verdict" style="border-color:{colour};background:{colour}14">'
             f'<h2 style="color:{colour}">{html.escape(headline)}</h2><ul>'
             + "".join(f"<li>Step {s.number} ({html.escape(s.name)}): {html.escape(s.status)}"
                       + (f": {html.escape(s.numbers)}" if s.numbers else "") + "</li>" for s in result.steps)
             + "</ul></div>",
             f'<p class="meta">Cell: <code>{html.escape(str(result.scenario.source or result.scenario.name))}</code>; '
             f"robot: {html.escape(str(result.scenario.robot))}; output folder: "
             f"<code>{html.escape(str(result.out_dir))}</code>.</p>"]
    for step in result.steps:
        parts.append(f'<h2 id="step-{step.name}">Step {step.number}: {html.escape(step.name)} '
                     f'<span style="color:{_status_colour(step.status)}">({html.escape(step.status)})</span></h2>')
        if step.status == SKIPPED:
            parts.append(f"<p>Skipped: {html.escape(step.verdict)}.</p>")
            continue
        parts.append(f"<p>{html.escape(step.did)}</p>")
        if step.numbers:
            parts.append(f"<p><b>In numbers:</b> {html.escape(step.numbers)}.</p>")
        if step.name == "calibrate" and result.calibration is not None and step.status != INTERRUPTED:
            rows = "".join("<tr>" + "".join(f"<td>{html.escape(v)}</td>" for v in row) + "</tr>"
                           for row in _channel_rows(result.calibration))
            parts.append('<table class="channels"><thead><tr><th>channel</th><th>threshold</th><th>highest cost of a '
                         f"calibration run</th><th>threshold / that</th></tr></thead><tbody>{rows}</tbody></table>")
        if step.figures:
            parts.append("<pre>" + html.escape("\n".join(step.figures)) + "</pre>")
        check = {PASSED: step.verdict, INTERRUPTED: f"not reached: {step.verdict}"}.get(step.status,
                                                                                        f"failed: {step.verdict}")
        parts.append(f'<p style="color:{_status_colour(step.status)}"><b>Check:</b> {html.escape(check)}</p>')
        if step.files:
            parts.append("<p>Files: " + ", ".join(f"<code>{html.escape(Path(f).name)}</code>" for f in step.files) + "</p>")
        for f in step.files:
            if f.endswith(".png") and Path(f).is_file():
                data = base64.b64encode(Path(f).read_bytes()).decode()
                parts.append(f'<figure><img alt="{html.escape(Path(f).stem)}" src="data:image/png;base64,{data}">'
                             f"<figcaption>{html.escape(Path(f).name)}</figcaption></figure>")
    left = [name for name in STEPS if name not in {s.name for s in result.steps}]
    if left:
        parts.append(f"<h2>Not run</h2><p>{html.escape(', '.join(left))}</p>")
    return ("<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>Commissioning of "
            f"{html.escape(result.scenario.name)}</title><style>{STYLE}</style></head><body>" + "\n".join(parts)
            + "</body></html>\n")


def write_report(result: Commissioning) -> Path:
    """Write out_dir/commissioning.md and its twin commissioning.html (each atomically); the former's path."""
    written = write_atomic(result.out_dir / REPORT_FILE, report_text(result))
    write_atomic(result.out_dir / REPORT_PAGE, report_page(result))
    return written
