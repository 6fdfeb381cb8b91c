"""Virtual commissioning, step by step (each a ``kamdtw`` subcommand):

teach      run the cell's nominal cycle, store the reference the detector FMU writes
calibrate  nominal cycles with noise and pose variation -> per-joint thresholds, false-alarm estimate
monitor    run the scenario (its anomalies injected) with the detector in the loop -> report
replay     feed a recording (ours, or a UR RTDE log) through the detector FMU -> report

Packaging for other tools (``package``, ``export_ssp``) is in ``harness.commission.export``.
"""
from __future__ import annotations

import json
import os
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from . import check as reference_check, report
from ..detect.levers import lever_lengths
from ..detect.matching import scale
from ..detect.motion import MotionFilter, payload_levers
from ..detect.profile import (ThresholdProfile, bin_peaks, bin_starts, calibrate_profile, profile_limits, read_profile,
                              write_profile)
from ..detect.reference import read_reference
from ..fmi.build import build_fmu
from ..fmi.driver import FmuError
from ..fmi.files import write_atomic
from .cell import Cell, make_cell, run_cell
from .programs import anomaly_intervals, build_program, varied_timing
from .recording import write_recording
from .report import ReportFiles
from .scenario import Scenario

PROFILE_FILE = "threshold-profile.csv"   # beside thresholds.json, with [calibrate] profile = true
PROFILE_FLOOR = 0.25  # no bin of a profile below this fraction of the channel's constant threshold


@dataclass(frozen=True)
class FalseAlarmRate:
    """The false alarms a calibration expects, estimated by leaving each run out in turn."""
    samples: float              # fraction of the held-out runs' ready samples with an alarm
    cycles: float               # fraction of the runs with an alarm
    cycles_upper_95: float      # 95 % upper confidence bound of that (Clopper-Pearson)
    method: str = "leave one run out"


@dataclass(frozen=True)
class Calibration:
    """What calibrate found, field for field as thresholds.json holds it."""
    robot: str
    scenario: str
    runs: int
    margin: float
    pose_variation: float
    timing_variation: float
    pause: float
    lever_mode: int
    thresholds: list[float]         # per joint; 0: the joint is not monitored
    force_threshold: float          # the task force's channel (lever mode 2); 0: off
    monitored: list[bool]
    peak_costs: list[list[float]]   # per run, per joint
    false_alarm_rate: FalseAlarmRate
    reference: str                  # the reference file, absolute
    force: list[float] | None = None    # the detector's force direction calibrated with
    force_frame: str = "base"
    force_estimated: bool = False       # estimated from the reference (calibrate --estimate-force)
    advice: list[str] = field(default_factory=list)     # what the reference check advises
    profile: str = ""               # the threshold profile file, absolute ("": the constant thresholds)

    def to_json(self) -> str:
        """The text of thresholds.json."""
        return json.dumps(asdict(self), indent=2) + "\n"


@dataclass(frozen=True)
class Run:
    """A monitored or replayed run: its signals and the report written of them."""
    recording: dict[str, np.ndarray]    # one row per step: monitor's co-simulation, replay's detector outputs
    report: ReportFiles


def _absolute(path) -> str:
    """Reference paths for the FMU: a relative one would be taken relative to its resources folder."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"reference file '{path}' does not exist (run kamdtw teach)")
    return str(path.resolve())


def nominal_scenario(scenario: Scenario) -> Scenario:
    """The scenario without its anomalies."""
    from dataclasses import replace
    return replace(scenario, anomalies=[])


class TeachError(RuntimeError):
    """The detector FMU did not store the taught reference; the message says why."""


def _file_signature(path: Path):
    """What changes when a file is written or replaced (None: no such file)."""
    try:
        st = path.stat()
    except FileNotFoundError:
        return None
    return st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns


def teach(scenario: Scenario, out_dir: os.PathLike | str) -> Path:
    """The nominal cycle with teach on; the detector FMU writes out_dir/reference.csv. Raises
    TeachError unless that file was written by this run and holds the taught reference (an FMU
    that cannot write it says so with fmi2Error, and the old file stays in place)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cell = make_cell(scenario, out_dir)
    program, _ = build_program(nominal_scenario(scenario))
    reference = (out_dir / "reference.csv").resolve()
    before = _file_signature(reference)
    try:
        rec = run_cell(cell, program, det_extra={"referenceOutputFile": str(reference)},
                       teach=np.ones(len(program.t), bool), label="teach")
    except FmuError as exc:
        if str(reference) in str(exc):
            raise TeachError(f"detector: {exc}") from None     # "... the taught reference was not stored: ..."
        raise
    warned = [m.message for m in rec["messages"] if m.instance == "detector" and m.status != "OK"]
    failed = [w for w in warned if "reference file" in w or str(reference) in w]
    if failed:
        raise TeachError(f"the detector FMU did not store the taught reference: {'; '.join(failed)}")
    if not reference.is_file() or _file_signature(reference) == before:
        said = f" (the detector FMU warned: {'; '.join(warned)})" if warned else ""
        raise TeachError(f"the reference '{reference}' was not written by this run{said}")
    taught = int(rec["referenceLength"][-1])
    try:
        stored = len(read_reference(reference)[0])
    except ValueError as exc:
        raise TeachError(f"the reference written is unreadable: {exc}") from None
    if stored != taught:
        raise TeachError(f"the reference '{reference}' holds {stored} samples, the detector taught {taught}")
    _state_rate_and_unit(reference, scenario)
    return reference


def _reference_check(cell: Cell, reference) -> reference_check.ReferenceCheck:
    """The reference judged for the cell's detector (harness.commission.check): which joints to
    monitor, and what to do where the levers cannot see the force."""
    q, deviation = read_reference(reference)
    return reference_check.review_reference(cell.robot.dh, cell.detector_params, q, deviation, str(reference))


def _state_rate_and_unit(reference: Path, scenario: Scenario) -> None:
    """Add the sample step and unit of a simulated cell to the header comment of the reference the
    FMU wrote (the same samples), so that replaying a recording of another rate or unit is warned of."""
    from ..detect.reference import write_reference
    from .recording_layout import reference_comment
    q, deviation = read_reference(reference)
    write_reference(reference, q, deviation,
                    reference_comment(scenario.step, "N·m", f"simulated: {scenario.name} ({scenario.source})"))


def _usable_joints(cell: Cell, reference) -> np.ndarray:
    """The joints whose costs mean something: the reference check's recommendation. Lever-scaled
    matching (lever.mode clamp or regularized) switches off a joint whose median lever where the
    force acts is below check.USABLE_LEVER, but never every joint; mDTW and the residual match
    torques in N m, and every joint stays on."""
    return np.array(_reference_check(cell, reference).monitored)


def false_alarm_bound(cycles_with_alarm: int, cycles: int, confidence: float = 0.95) -> float:
    """Upper confidence bound of the per-cycle false-alarm probability (Clopper-Pearson): with none
    in N cycles, 1 - (1 - confidence)^(1/N), about 3/N at 95 %."""
    from scipy.stats import beta
    if cycles_with_alarm >= cycles:
        return 1.0
    return float(beta.ppf(confidence, cycles_with_alarm + 1, cycles - cycles_with_alarm))


def calibrate(scenario: Scenario, reference: os.PathLike | str, out_dir: os.PathLike | str,
              estimate_force: bool = False) -> Calibration:
    """Thresholds from scenario.calibrate_runs nominal cycles with noise, varied poses (up to
    +-pose_variation rad) and varied timing (move times and dwells by up to +-timing_variation, waits
    of up to `pause` s at the pick): margin times the highest cost seen per joint; joints that cannot
    see the force are off (the reference check's recommendation, harness.commission.check). The
    expected false-alarm rate is estimated by leaving each run out in turn (thresholds from the
    others, alarms counted in it), with its 95 % upper bound. estimate_force: the detector takes the
    force direction and frame the reference shows (check.estimated_direction) instead of the
    scenario's; thresholds.json records the direction either way, and monitor, replay, package and
    export-ssp take an estimated one from it. Written to out_dir/thresholds.json."""
    out_dir = Path(out_dir)
    if estimate_force:
        estimated = reference_check.estimated_direction(reference_check.check_reference(scenario, reference))
        scenario = reference_check.with_force_direction(scenario, *estimated)
    cell = make_cell(scenario, out_dir)
    checked = _reference_check(cell, reference)
    usable = np.array(checked.monitored)
    force_channel = int(cell.detector_params.get("lever.mode", 0) == 2 and cell.detector_params.get("method", 0) == 0)
    rng = np.random.default_rng(scenario.seed + 1000)
    runs, ends = [], []
    for i in range(scenario.calibrate_runs):
        varied = scenario.targets + rng.uniform(-scenario.pose_variation, scenario.pose_variation, scenario.targets.shape)
        program, _ = build_program(nominal_scenario(scenario), varied, varied_timing(scenario, rng))
        out = run_cell(cell, program, det_extra={"referenceFile": _absolute(reference)}, seed=scenario.seed + 100 + i,
                   label=f"calibrate {i + 1}/{scenario.calibrate_runs}")
        # lever mode 2 has one more channel, the task force's; it is thresholded by the same rule
        channels = [out["cost"]] + ([out["forceCost"][:, None]] if force_channel else [])
        runs.append(np.hstack(channels)[out["ready"]])
        ends.append(np.column_stack([out["matchEnd"]] + ([out["forceMatchEnd"]] if force_channel else []))
                    [out["ready"]].astype(int))
    peaks = np.array([r.max(axis=0) for r in runs])
    watched = np.r_[usable, [True] * force_channel]
    limits = np.where(watched, scenario.margin * peaks.max(axis=0), 0.0)
    thresholds, force_threshold = limits[:len(usable)], float(limits[len(usable)]) if force_channel else 0.0
    profile_rule = _profile_rule(scenario, cell, reference, watched, runs, ends) if scenario.profile else None
    alarm_samples = ready_samples = runs_with_alarm = 0
    for i, costs in enumerate(runs):
        others = np.delete(peaks, i, axis=0).max(axis=0)
        held_out = np.where(watched, scenario.margin * others, np.inf)
        if profile_rule is not None:      # the profile from the other runs, at this run's matched ends
            held_out = profile_rule.limits_at(profile_rule.make([j for j in range(len(runs)) if j != i]), ends[i])
        alarms = (costs > held_out).any(axis=1)
        alarm_samples += int(alarms.sum())
        ready_samples += len(costs)
        runs_with_alarm += int(alarms.any())
    result = Calibration(
        robot=scenario.robot, scenario=scenario.name, runs=scenario.calibrate_runs, margin=scenario.margin,
        pose_variation=scenario.pose_variation, timing_variation=scenario.timing_variation, pause=scenario.pause,
        lever_mode=cell.detector_params.get("lever.mode", 0), thresholds=[float(x) for x in thresholds],
        force_threshold=force_threshold,
        monitored=[bool(u) for u in usable], peak_costs=peaks.tolist(),
        false_alarm_rate=FalseAlarmRate(samples=alarm_samples / max(ready_samples, 1),
                                        cycles=runs_with_alarm / len(runs),
                                        cycles_upper_95=false_alarm_bound(runs_with_alarm, len(runs))),
        reference=str(Path(reference).resolve()), force=list(checked.force), force_frame=checked.force_frame,
        force_estimated=estimate_force, advice=checked.advice,
        profile=str((out_dir / PROFILE_FILE).resolve()) if profile_rule is not None else "")
    if profile_rule is not None:
        write_profile(out_dir / PROFILE_FILE, profile_rule.make(range(len(runs))))
    write_atomic(out_dir / "thresholds.json", result.to_json())
    return result


@dataclass(frozen=True)
class _ProfileRule:
    """A threshold profile from some of the calibration runs (make), and the limits it sets at matched ends."""
    bin_peaks: list                 # per run, (reference length, channels)
    watched: np.ndarray             # per channel
    n_joints: int
    margin: float
    bin_width: int
    spread: int
    floor: float = PROFILE_FLOOR

    def make(self, which: Iterable[int]) -> ThresholdProfile:
        """The profile from the runs `which` (indices into bin_peaks); unwatched channels 0 (off)."""
        limits = calibrate_profile([self.bin_peaks[j] for j in which], self.margin, self.bin_width, self.spread,
                                   self.floor)
        limits = np.where(self.watched, limits, 0.0)
        n = self.n_joints
        return ThresholdProfile(bin_starts(len(self.bin_peaks[0]), self.bin_width), limits[:, :n],
                                limits[:, n] if limits.shape[1] > n else None)

    def limits_at(self, profile: ThresholdProfile, ends: np.ndarray) -> np.ndarray:
        """The thresholds in force at matched ends (N, channels); inf where a channel is off."""
        n = self.n_joints
        limits = profile_limits(profile, ends[:, :n], ends[:, n] if ends.shape[1] > n else None)
        return np.where(self.watched & (limits > 0), limits, np.inf)


def _profile_rule(scenario: Scenario, cell: Cell, reference, watched: np.ndarray, runs: list, ends: list) -> _ProfileRule:
    """The profile's rule for this cell: bins of a fifth of the window; each bin covers the peaks
    within half a window either side, since under timing variation the same phase of the task ends
    its match up to about that far apart along the reference (a window's content is warped onto
    it, and the end moves with the free start); see docs/method.md."""
    length = len(read_reference(reference)[0])
    window = int(cell.detector_params["window"])
    per_run = [bin_peaks(c, e, np.ones(len(c), bool), length) for c, e in zip(runs, ends)]
    return _ProfileRule(per_run, watched, cell.robot.n_joints,
                        scenario.margin, max(window // 5, 1), window // 2)


def read_thresholds(path: os.PathLike | str, n_joints: int | None = None) -> np.ndarray:
    """The thresholds of a thresholds file (from calibrate), checked: one finite number >= 0 per
    joint (n_joints of them, when given)."""
    try:
        data = json.loads(Path(path).read_text())
        values = np.asarray(data["thresholds"], float)
    except FileNotFoundError:
        raise ValueError(f"thresholds file '{path}' does not exist (run kamdtw calibrate)") from None
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"thresholds file '{path}': no list 'thresholds' of numbers ({exc})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"thresholds file '{path}' cannot be read: {getattr(exc, 'strerror', None) or exc}") from None
    if values.ndim != 1 or len(values) == 0:
        raise ValueError(f"thresholds file '{path}': 'thresholds' must be a flat list of numbers, one per joint")
    if n_joints is not None and len(values) != n_joints:
        raise ValueError(f"thresholds file '{path}': {len(values)} thresholds, the robot has {n_joints} joints")
    for k, value in enumerate(values):
        # a NaN threshold compares false with every cost: the joint's alarm would be off unseen
        if not np.isfinite(value) or value < 0:
            raise ValueError(f"thresholds file '{path}': thresholds[{k}] (joint {k + 1}) = {float(value)!r}: "
                             "a threshold must be a finite number >= 0 (0: the joint is not monitored)")
    return values


def split_thresholds(thresholds: ArrayLike | Calibration, force_threshold: float = 0.0) -> tuple[np.ndarray, float]:
    """The joints' thresholds and the task force's: from a Calibration (both), or an array of the
    joints' and force_threshold as given."""
    if isinstance(thresholds, Calibration):
        return np.asarray(thresholds.thresholds, float), float(thresholds.force_threshold)
    return np.asarray(thresholds, float), float(force_threshold)


def read_force_threshold(path: os.PathLike | str) -> float:
    """The task force channel's threshold of a thresholds file (lever mode 2), 0 where it has none."""
    try:
        value = json.loads(Path(path).read_text()).get("force_threshold", 0.0)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError) as exc:
        raise ValueError(f"thresholds file '{path}' cannot be read: {exc}") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0:
        raise ValueError(f"thresholds file '{path}': force_threshold = {value!r}: a threshold must be a finite "
                         "number >= 0 (0: off)")
    return float(value)


def with_calibrated_force(scenario: Scenario, thresholds: ArrayLike | Calibration | os.PathLike | str) -> Scenario:
    """The scenario with the force direction calibrate estimated from the reference (estimate_force),
    where thresholds (a Calibration, or a thresholds file's path) hold one; else the scenario as it
    is. The thresholds were set with that direction, so the detector must run with it too."""
    if isinstance(thresholds, Calibration):
        if not thresholds.force_estimated:
            return scenario
        force, frame = thresholds.force, thresholds.force_frame
    elif isinstance(thresholds, (str, os.PathLike)):
        try:
            data = json.loads(Path(thresholds).read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"thresholds file '{thresholds}' cannot be read: {getattr(exc, 'strerror', None) or exc}") from None
        if not isinstance(data, dict) or not data.get("force_estimated"):
            return scenario
        force, frame = data.get("force"), data.get("force_frame")
        if not (isinstance(force, list) and len(force) == 3 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in force) and any(force)):
            raise ValueError(f"thresholds file '{thresholds}': force = {force!r}: the estimated force direction must be "
                             "a list of 3 finite numbers, not all 0")
        if frame not in ("base", "tool"):
            raise ValueError(f"thresholds file '{thresholds}': force_frame = {frame!r}: base or tool")
    else:
        return scenario
    return reference_check.with_force_direction(scenario, force, frame)


def read_profile_path(path: os.PathLike | str) -> Path | None:
    """The threshold profile a thresholds file names ("profile"; relative to the file's folder), or
    None where it names none; ValueError if the profile file is not there."""
    try:
        value = json.loads(Path(path).read_text()).get("profile", "")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError) as exc:
        raise ValueError(f"thresholds file '{path}' cannot be read: {exc}") from None
    if not isinstance(value, str):
        raise ValueError(f"thresholds file '{path}': profile = {value!r}: must be a file name, or \"\" for none")
    if not value:
        return None
    profile = Path(path).parent / value
    if not profile.is_file():
        raise ValueError(f"thresholds file '{path}': profile '{profile}' does not exist (run kamdtw calibrate)")
    return profile.resolve()


def profile_params(thresholds: ArrayLike | Calibration, profile: os.PathLike | str | None = None) -> dict:
    """The detector's thresholdProfileFile start value: the profile given, or a Calibration's; {} for none."""
    if profile is None and isinstance(thresholds, Calibration) and thresholds.profile:
        profile = thresholds.profile
    return {"thresholdProfileFile": str(Path(profile).resolve())} if profile else {}


def threshold_params(thresholds: ArrayLike, n_joints: int | None = None, force_threshold: float = 0.0) -> dict:
    """The detector's joint[k].threshold (and force.threshold) start values; ValueError unless one
    per joint (n_joints, when given)."""
    if n_joints is not None and len(thresholds) != n_joints:
        raise ValueError(f"{len(thresholds)} thresholds for a robot of {n_joints} joints: one per joint is needed")
    return {**{f"joint[{k + 1}].threshold": float(v) for k, v in enumerate(thresholds)},
            "force.threshold": float(force_threshold)}


def _reference_view(chain, params: dict, reference):
    """The reference's deviations unscaled and as the detector matches them, for the figures."""
    q, dev = read_reference(reference)
    force = (params["force.x"], params["force.y"], params["force.z"])
    if params.get("force.mode", 0) == 1:        # the payload's levers, q's derivatives estimated as the FMU does
        qd, qdd = MotionFilter(q.shape[1], params.get("velocity.window", 3), params.get("velocity.sampleTime", 0.008)).run(q)
        lever = np.abs(payload_levers(chain, q, qd, qdd, force, params.get("force.gravity", 9.81)))
    else:
        lever = lever_lengths(chain, q, force, params["force.frame"])
    return dev, dev if params.get("method", 0) == 1 else scale(dev, lever, params["lever.min"])


def monitor(scenario: Scenario, reference: os.PathLike | str, thresholds: ArrayLike | Calibration, out_dir: os.PathLike | str,
            targets: ArrayLike | None = None, title: str | None = None, seed_offset: int = 7,
            force_threshold: float = 0.0, profile: os.PathLike | str | None = None) -> Run:
    """The scenario with its anomalies (targets replace its places/poses), the detector in the
    loop: its signals and report, written to out_dir (recording.csv and the report). thresholds:
    the joints' (and force_threshold the task force's, profile a threshold profile file), or a
    Calibration, which holds them (and the force direction, where calibrate estimated it)."""
    scenario = with_calibrated_force(scenario, thresholds)
    profiled = profile_params(thresholds, profile)
    thresholds, force_threshold = split_thresholds(thresholds, force_threshold)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cell = make_cell(scenario, out_dir)
    program, overrides = build_program(scenario, targets)
    from .recording_layout import warn_mismatches
    warn_mismatches(reference, scenario.step, "N·m", f"the simulated cell '{scenario.name}'")
    rec = run_cell(cell, program, overrides, {"referenceFile": _absolute(reference),
                                              **threshold_params(thresholds, cell.robot.n_joints, force_threshold),
                                              **profiled},
               seed=scenario.seed + seed_offset, label="monitor")
    _with_profile_thresholds(rec, thresholds, profiled)
    write_recording(out_dir / "recording.csv", rec)
    paths = report.write_report(out_dir, rec, thresholds, anomaly_intervals(scenario, program),
                                title or f"{scenario.name}: monitor",
                                _reference_view(cell.robot.dh, cell.detector_params, reference),
                                cell.detector_params["window"])
    return Run(rec, paths)


def replay(recording_path: os.PathLike | str, scenario: Scenario, reference: os.PathLike | str,
           thresholds: ArrayLike | Calibration, out_dir: os.PathLike | str, fmt: str = "auto",
           force_threshold: float = 0.0, profile: os.PathLike | str | None = None) -> Run:
    """A recorded trajectory through the detector FMU (no robot FMU): its signals (out_dir/recording.csv)
    and the report, written to out_dir. fmt: "auto" (the cell's [recording] table, else the file's
    look), "csv" (ours), "rtde", or a preset of harness.commission.recording_layout. thresholds as
    for monitor. With known events to score: harness.commission.from_recordings.replay_recording."""
    from .from_recordings import replay_recording
    scenario = with_calibrated_force(scenario, thresholds)
    layout = {"auto": None, "csv": "kamdtw", "rtde": "rtde"}.get(fmt, fmt)
    return replay_recording(recording_path, scenario, reference, thresholds, out_dir, layout=layout,
                            force_threshold=force_threshold, profile=profile).run


def _with_profile_thresholds(rec: dict, thresholds: np.ndarray, profiled: dict) -> None:
    """With a threshold profile, the joints' thresholds in force at each sample ("thresholdNow",
    0 where a joint is off), for the recording and the report's cost figure."""
    if profiled:
        profile = read_profile(profiled["thresholdProfileFile"], len(thresholds))
        rec["thresholdNow"] = np.where(np.asarray(thresholds) > 0, profile_limits(profile, rec["matchEnd"].astype(int)), 0.0)


def detector_fmu_for(out_dir: os.PathLike | str) -> Path:
    """The KaMdtwDetector FMU, built in out_dir/fmus."""
    return build_fmu("KaMdtwDetector", Path(out_dir) / "fmus")
