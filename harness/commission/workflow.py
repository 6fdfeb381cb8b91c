"""Virtual commissioning, step by step (each a ``kamdtw`` subcommand):

teach      run the cell's nominal cycle, store the reference the detector FMU writes
calibrate  nominal cycles with noise and pose variation -> per-joint thresholds, false-alarm estimate
monitor    run the scenario (its anomalies injected) with the detector in the loop -> report
replay     feed a recording (ours, or a UR RTDE log) through the detector FMU -> report
           (harness.commission.from_recordings, with the steps from recordings)

Packaging for other tools (``package``, ``export_ssp``) is in ``harness.commission.export``.
"""
from __future__ import annotations

import hashlib
import json
import os
import warnings
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from . import check as reference_check, report
from ..detect.matched import matched
from ..detect.profile import (ThresholdProfile, bin_peaks, bin_starts, calibrate_profile, profile_limits, read_profile,
                              write_profile)
from ..detect.reference import read_reference
from ..fmi.build import build_fmu
from ..fmi.detector_settings import METHODS, DetectorSettings
from ..fmi.driver import FmuError
from ..fmi.files import replacing_folder, write_atomic
from ..fmi.record import FORCE_THRESHOLD_NOW, THRESHOLD_NOW, RunRecord
from ..model.robots import Robot
from .cell import make_cell, run_cell
from .programs import anomaly_intervals, build_program, program_targets, varied_timing
from .recording import write_recording
from .report import ReportFiles
from .report_contents import FalseAlarmRate
from .scenario import Scenario

THRESHOLDS_FILE = "thresholds.json"
PROFILE_FILE = "threshold-profile.csv"   # beside thresholds.json, with [calibrate] profile = true
MONITOR_SEED_OFFSET = 7    # monitor's noise seed is the scenario's plus this (the calibration runs' are +100...)
PROFILE_FLOOR = 0.25  # no bin of a profile below this fraction of the channel's constant threshold


@dataclass(frozen=True)
class Calibration:
    """What calibrate found, field for field as thresholds.json holds it (which holds the paths
    relative to its own folder: to_json)."""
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
    reference: str                  # the reference file calibrated on, absolute
    force: list[float] | None = None    # the detector's force direction calibrated with
    force_frame: str = "base"
    force_estimated: bool = False       # estimated from the reference (calibrate --estimate-force)
    advice: list[str] = field(default_factory=list)     # what the reference check advises
    profile: str = ""               # the threshold profile file, absolute ("": the constant thresholds)
    reference_sha256: str = ""      # the reference file's SHA-256 ("": not known, an older thresholds.json)
    window: int = 0                 # the detector's window calibrated with, samples (0: not known, an older one)
    sample_step: float = 0.0        # the step of the samples calibrated on, s (0: not known, an older one)
    # logs only: whether their nominal is usable (nominal_check.NominalVerdict) and the matcher that sets
    # ("method", where the cell's [detector] names none; monitor, replay and package take it back)
    nominal: dict = field(default_factory=dict)

    def to_json(self, folder: os.PathLike | str | None = None, **extra: Sequence[os.PathLike | str]) -> str:
        """The text of thresholds.json in folder: the reference's and the profile's paths (and
        those of extra's lists of paths, e.g. the recordings) relative to it, so that a copy of
        the cell folder finds its own files."""
        document = asdict(self)
        if not document["nominal"]:       # a simulated cell's thresholds.json stays as it was
            del document["nominal"]
        if folder is not None:
            document["reference"] = stored_path(self.reference, folder)
            document["profile"] = stored_path(self.profile, folder) if self.profile else ""
        for key, paths in extra.items():
            document[key] = [stored_path(p, folder) if folder is not None else str(p) for p in paths]
        return json.dumps(document, indent=2) + "\n"

    def thresholds_text(self) -> str:
        """The thresholds as calibrate prints them: each joint's ("J2 off" where it is not monitored),
        then the task force channel's where it is on."""
        joints = ", ".join(f"J{k + 1} {v:.3f}" if v > 0 else f"J{k + 1} off" for k, v in enumerate(self.thresholds))
        return joints + (f", task force {self.force_threshold:.3f}" if self.force_threshold > 0 else "")


class ThresholdsWarning(UserWarning):
    """A thresholds file cannot show that it belongs with the files it is used with (an older
    thresholds.json): the run goes on."""


def stored_path(path: os.PathLike | str, folder: os.PathLike | str) -> str:
    """path as a cell file in folder stores it: relative to the folder (POSIX separators), so that
    the folder copied or moved whole still names its own files; absolute only where no relative
    path leads there (another drive)."""
    try:
        return Path(os.path.relpath(Path(path).resolve(), Path(folder).resolve())).as_posix()
    except ValueError:
        return str(Path(path).resolve())


def file_sha256(path: os.PathLike | str) -> str:
    """The SHA-256 of a file's bytes, hex (as sha256sum prints it)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


@dataclass(frozen=True)
class Run:
    """A monitored or replayed run: its record (what recording.csv holds) and the report written of it."""
    recording: RunRecord        # one row per step: monitor's co-simulation, replay's detector run
    report: ReportFiles


def absolute_reference(path: os.PathLike | str) -> str:
    """The absolute path of a reference file, as the FMU is given it (a relative one would be taken
    relative to its resources folder); ValueError if there is no such file."""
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
        rec = run_cell(cell, program, detector=cell.detector.replace(reference_output_file=str(reference)),
                       teach=np.ones(len(program.t), bool), label="teach")
    except FmuError as exc:
        if str(reference) in str(exc):
            raise TeachError(f"detector: {exc}") from None     # "... the taught reference was not stored: ..."
        raise
    warned = [m.message for m in rec.messages if m.instance == "detector" and m.status != "OK"]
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


def _reference_check(settings: DetectorSettings, reference) -> reference_check.ReferenceCheck:
    """The reference judged for the detector with these settings (harness.commission.check): which
    joints to monitor, and what to do where the levers cannot see the force."""
    q, deviation = read_reference(reference)
    return reference_check.review_reference(settings, q, deviation, str(reference))


def _state_rate_and_unit(reference: Path, scenario: Scenario) -> None:
    """Add the sample step and unit of a simulated cell to the header comment of the reference the
    FMU wrote (the same samples), so that replaying a recording of another rate or unit is warned of."""
    from ..detect.reference import write_reference
    from .recording_layout import reference_comment
    q, deviation = read_reference(reference)
    write_reference(reference, q, deviation,
                    reference_comment(scenario.step, "N·m", f"simulated: {scenario.name} ({scenario.source})"))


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
    export-ssp take an estimated one from it. Written to out_dir/thresholds.json (and, with
    [calibrate] profile = true, out_dir/threshold-profile.csv): calibrated_thresholds."""
    out_dir = Path(out_dir)
    places = program_targets(scenario)              # ValueError for a cell without a [task]
    digest = file_sha256(absolute_reference(reference))      # the reference as the runs read it
    scenario = with_estimated_force(scenario, reference, estimate_force)
    cell = make_cell(scenario, out_dir)
    rng = np.random.default_rng(scenario.seed + 1000)
    runs, ends = [], []
    for i in range(scenario.calibrate_runs):
        varied = places + rng.uniform(-scenario.pose_variation, scenario.pose_variation, places.shape)
        program, _ = build_program(nominal_scenario(scenario), varied, varied_timing(scenario, rng))
        out = run_cell(cell, program, detector=cell.detector.replace(reference_file=absolute_reference(reference)),
                       seed=scenario.seed + 100 + i, label=f"calibrate {i + 1}/{scenario.calibrate_runs}")
        costs, matched_ends = calibration_channels(out, cell.detector)
        runs.append(costs)
        ends.append(matched_ends)
    return calibrated_thresholds(scenario, cell.robot, cell.detector, reference, digest, runs, ends, out_dir,
                                 estimate_force, scenario.step, variation=(scenario.pose_variation, scenario.timing_variation,
                                                            scenario.pause))


def calibration_channels(out: RunRecord, settings: DetectorSettings) -> tuple[np.ndarray, np.ndarray]:
    """A nominal run's costs and matched ends at its ready samples, (samples, channels) each, as
    calibrated_thresholds takes them: the joints', then the task force's where the detector with
    these settings has that channel (DetectorSettings.has_force_channel), thresholded by the same rule."""
    ready = np.asarray(out["ready"], bool)
    force = settings.has_force_channel
    costs = np.hstack([out.joints("joint[k].cost")] + ([out["force.cost"][:, None]] if force else []))
    ends = np.column_stack([out.joints("joint[k].matchEnd")] + ([out["force.matchEnd"]] if force else []))
    return costs[ready], ends[ready].astype(int)


def with_estimated_force(scenario: Scenario, reference: os.PathLike | str, estimate_force: bool) -> Scenario:
    """The scenario with the force direction and frame the reference shows (check.estimated_direction)
    where estimate_force, else as it is."""
    if not estimate_force:
        return scenario
    estimated = reference_check.estimated_direction(reference_check.check_reference(scenario, reference))
    return reference_check.with_force_direction(scenario, *estimated)


def calibrated_thresholds(scenario: Scenario, robot: Robot, settings: DetectorSettings, reference: os.PathLike | str,
                          reference_sha256: str,
                          runs: Sequence[np.ndarray], ends: Sequence[np.ndarray], out_dir: Path, estimate_force: bool,
                          sample_step: float, variation: tuple[float, float, float] = (0.0, 0.0, 0.0),
                          method: str = "leave one run out",
                          recordings: Sequence[os.PathLike | str] | None = None, nominal: dict | None = None
                          ) -> Calibration:
    """The calibration rule, one for simulated runs and recordings alike: from each nominal run's
    costs and matched ends at its ready samples ((samples, channels): the joints', then the task
    force's where the detector has that channel), each watched channel's threshold is margin x its
    highest cost (the joints the reference check recommends, the force channel always); with
    [calibrate] profile = true a threshold profile too (docs/method.md). The false-alarm rate leaves
    one run out in turn (method names it). The thresholds hold for the detector's window of these
    settings on samples sample_step s apart, and say so (window, sample_step). Writes
    out_dir/threshold-profile.csv (with a profile) and out_dir/thresholds.json, which names the
    reference (relative to it) and its reference_sha256 (recordings: the recordings calibrated on,
    listed too; nominal: what Calibration.nominal states)."""
    checked = _reference_check(settings, reference)
    usable = np.array(checked.monitored)
    watched = np.r_[usable, [True] * (runs[0].shape[1] - len(usable))]
    rule = _profile_rule(len(read_reference(reference)[0]), settings.window, robot.n_joints, scenario.margin,
                         watched, runs, ends) if scenario.profile else None
    limits, rate, peaks = thresholds_from_costs(runs, watched, scenario.margin, ends, rule, method)
    pose_variation, timing_variation, pause = variation
    result = Calibration(
        robot=scenario.robot, scenario=scenario.name, runs=len(runs), margin=scenario.margin,
        pose_variation=pose_variation, timing_variation=timing_variation, pause=pause,
        lever_mode=settings.to_params()["lever.mode"], thresholds=[float(x) for x in limits[:len(usable)]],
        force_threshold=float(limits[len(usable)]) if len(watched) > len(usable) else 0.0,
        monitored=[bool(u) for u in usable], peak_costs=peaks.tolist(), false_alarm_rate=rate,
        reference=str(Path(reference).resolve()), force=list(checked.force), force_frame=checked.force_frame,
        force_estimated=estimate_force, advice=checked.advice,
        profile=str((out_dir / PROFILE_FILE).resolve()) if rule is not None else "", reference_sha256=reference_sha256,
        window=int(settings.window), sample_step=float(sample_step), nominal=dict(nominal or {}))
    out_dir.mkdir(parents=True, exist_ok=True)
    if rule is not None:
        write_profile(out_dir / PROFILE_FILE, rule.make(range(len(runs))))
    extra = {"recordings": recordings} if recordings is not None else {}
    write_atomic(out_dir / THRESHOLDS_FILE, result.to_json(out_dir, **extra))
    return result


def thresholds_from_costs(runs: Sequence[np.ndarray], watched: np.ndarray, margin: float,
                          ends: Sequence[np.ndarray] | None = None, profile_rule: ProfileRule | None = None,
                          method: str = "leave one run out") -> tuple[np.ndarray, FalseAlarmRate, np.ndarray]:
    """Each watched channel's threshold, margin x its highest cost over the runs (costs of ready
    samples, one array (samples, channels) per run); the false-alarm rate leaving each run out in
    turn (with a profile rule: each run against the profile from the others, at its matched ends);
    and the peaks (runs, channels)."""
    peaks = np.array([r.max(axis=0) for r in runs])
    limits = np.where(watched, margin * peaks.max(axis=0), 0.0)
    alarm_samples = ready_samples = runs_with_alarm = 0
    for i, costs in enumerate(runs):
        held_out = np.where(watched, margin * np.delete(peaks, i, axis=0).max(axis=0), np.inf)
        if profile_rule is not None:      # the profile from the other runs, at this run's matched ends
            if ends is None:
                raise ValueError("thresholds_from_costs: a profile rule needs each run's matched ends (ends)")
            held_out = profile_rule.limits_at(profile_rule.make([j for j in range(len(runs)) if j != i]), ends[i])
        alarms = (costs > held_out).any(axis=1)
        alarm_samples += int(alarms.sum())
        ready_samples += len(costs)
        runs_with_alarm += int(alarms.any())
    rate = FalseAlarmRate(samples=alarm_samples / max(ready_samples, 1), cycles=runs_with_alarm / len(runs),
                          cycles_upper_95=false_alarm_bound(runs_with_alarm, len(runs)), method=method)
    return limits, rate, peaks


@dataclass(frozen=True)
class ProfileRule:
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


def _profile_rule(length: int, window: int, n_joints: int, margin: float, watched: np.ndarray, runs: Sequence,
                  ends: Sequence) -> ProfileRule:
    """The profile's rule for a reference of length samples and a detector of this window: bins of a
    fifth of the window; each bin covers the peaks within half a window either side, since under
    timing variation the same phase of the task ends its match up to about that far apart along the
    reference (a window's content is warped onto it, and the end moves with the free start); see
    docs/method.md."""
    per_run = [bin_peaks(c, e, np.ones(len(c), bool), length) for c, e in zip(runs, ends)]
    return ProfileRule(per_run, watched, n_joints, margin, max(window // 5, 1), window // 2)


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


def read_false_alarm_rate(path: os.PathLike | str) -> FalseAlarmRate | None:
    """The false alarms a thresholds file's calibration expects ("false_alarm_rate"), for a run's
    report; None where the file records none (thresholds written by hand) or not in full."""
    rate = _thresholds_document(path).get("false_alarm_rate")
    fields = ("samples", "cycles", "cycles_upper_95")
    if not isinstance(rate, dict) or not all(isinstance(rate.get(k), (int, float)) and not isinstance(rate.get(k), bool)
                                             and np.isfinite(rate[k]) for k in fields):
        return None
    return FalseAlarmRate(float(rate["samples"]), float(rate["cycles"]), float(rate["cycles_upper_95"]),
                          str(rate.get("method", FalseAlarmRate.method)))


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
    is. The thresholds were set with that direction, so the detector must run with it too; and so with
    the matcher calibrate chose where the logs' nominal is not usable (Calibration.nominal's method)."""
    frame: str | None
    scenario = _with_calibrated_method(scenario, thresholds)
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


def _with_calibrated_method(scenario: Scenario, thresholds: ArrayLike | Calibration | os.PathLike | str) -> Scenario:
    if isinstance(thresholds, Calibration):
        method = thresholds.nominal.get("method")
    elif isinstance(thresholds, (str, os.PathLike)):
        nominal = _thresholds_document(thresholds).get("nominal")
        method = nominal.get("method") if isinstance(nominal, dict) else None
    else:
        return scenario
    if method is None or "method" in scenario.detector:
        return scenario
    if method not in METHODS:
        raise ValueError(f"thresholds file '{thresholds}': nominal.method = {method!r}: one of {', '.join(METHODS)}")
    return replace(scenario, detector={**scenario.detector, "method": method})


def _thresholds_document(path: os.PathLike | str) -> dict:
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ValueError(f"thresholds file '{path}' does not exist (run kamdtw calibrate)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"thresholds file '{path}' cannot be read: {getattr(exc, 'strerror', None) or exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"thresholds file '{path}': not a JSON object (run kamdtw calibrate)")
    return data


def stored_file(thresholds: os.PathLike | str, value: str) -> Path:
    """A file a thresholds file names (its "profile"): relative to the thresholds file's folder. An
    absolute path (older calibrates wrote them) is the file of that name in that folder where there
    is one, since calibrate wrote it there: a copy of the folder takes its own file, not the
    original's; else the path as written."""
    stored = Path(value)
    folder = Path(thresholds).parent
    if stored.is_absolute() and (folder / stored.name).is_file():
        return folder / stored.name
    return folder / stored


def read_profile_path(path: os.PathLike | str) -> Path | None:
    """The threshold profile a thresholds file names ("profile"; relative to the file's folder, see
    stored_file), or None where it names none; ValueError if the profile file is not there."""
    value = _thresholds_document(path).get("profile", "")
    if not isinstance(value, str):
        raise ValueError(f"thresholds file '{path}': profile = {value!r}: must be a file name, or \"\" for none")
    if not value:
        return None
    profile = stored_file(path, value)
    if not profile.is_file():
        raise ValueError(f"thresholds file '{path}': profile '{profile}' does not exist (run kamdtw calibrate)")
    return profile.resolve()


def check_calibrated_on(thresholds: ArrayLike | Calibration | os.PathLike | str, reference: os.PathLike | str) -> None:
    """ValueError unless the thresholds (a Calibration, or a thresholds file's path) were calibrated
    on this reference: the SHA-256 they record ("reference_sha256") against the reference file's,
    so that the files of two commissionings are never run together. Thresholds that record none
    (a thresholds.json of an older calibrate) are warned of (ThresholdsWarning); thresholds given
    as numbers are taken as they are."""
    if isinstance(thresholds, Calibration):
        recorded, source, named = thresholds.reference_sha256, "the calibration", thresholds.reference
    elif isinstance(thresholds, (str, os.PathLike)):
        data = _thresholds_document(thresholds)
        recorded, source, stated = data.get("reference_sha256", ""), f"thresholds file '{thresholds}'", data.get("reference")
        named = str(Path(thresholds).parent / stated) if isinstance(stated, str) and stated else ""
        if not isinstance(recorded, str):
            raise ValueError(f"{source}: reference_sha256 = {recorded!r}: must be the reference's SHA-256 (64 hex "
                             "digits)")
    else:
        return
    if not recorded:
        if not isinstance(thresholds, Calibration):
            warnings.warn(f"{source} does not record the reference it was calibrated on (no reference_sha256: an "
                          f"older calibrate); it is taken to belong with '{reference}': calibrate again to be sure",
                          ThresholdsWarning, stacklevel=2)
        return
    actual = file_sha256(reference)
    if actual != recorded:
        was = f" ('{named}')" if named else ""
        raise ValueError(f"{source} was calibrated on another reference{was} than '{reference}': its reference_sha256 "
                         f"is {recorded[:16]}..., the reference's {actual[:16]}...; calibrate again on this reference, "
                         "or give the one the thresholds were calibrated on")


def check_calibrated_with(thresholds: ArrayLike | Calibration | os.PathLike | str, window: int, sample_step: float,
                          reference: os.PathLike | str) -> None:
    """ValueError unless the thresholds (a Calibration, or a thresholds file's path) were calibrated
    with the detector's window (samples) on samples sample_step s apart (the reference's step, as
    the package runs it; steps within recording_layout.RATE_TOLERANCE agree, as a recording's and a
    reference's do): costs over another window or of other samples are not those the thresholds
    were set on. Thresholds that state neither (an older calibrate) and thresholds given as numbers
    are taken as they are."""
    from .recording_layout import RATE_TOLERANCE
    if isinstance(thresholds, Calibration):
        stated, source = (thresholds.window, thresholds.sample_step), "the calibration"
    elif isinstance(thresholds, (str, os.PathLike)):
        data, source = _thresholds_document(thresholds), f"thresholds file '{thresholds}'"
        stated = (data.get("window", 0), data.get("sample_step", 0.0))
        for key, value in zip(("window", "sample_step"), stated):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0 \
                    or (key == "window" and value != int(value)):
                raise ValueError(f"{source}: {key} = {value!r}: must be the " + (
                    "detector's window calibrated with (samples)" if key == "window" else
                    "step of the samples calibrated on (s)"))
    else:
        return
    calibrated_window, calibrated_step = int(stated[0]), float(stated[1])
    if not calibrated_window and not calibrated_step:
        return
    window_differs = calibrated_window and calibrated_window != int(window)
    step_differs = calibrated_step and abs(calibrated_step - sample_step) > RATE_TOLERANCE * sample_step
    if window_differs or step_differs:
        raise ValueError(f"{source} was calibrated with a window of {calibrated_window} samples at a sample step of "
                         f"{calibrated_step:g} s, the reference '{reference}' runs with a window of {window} samples at "
                         f"a sample step of {sample_step:g} s: the thresholds hold for the costs they were set on; "
                         "calibrate again on this reference")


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


def reference_view(settings: DetectorSettings, reference: os.PathLike | str) -> tuple[np.ndarray, np.ndarray]:
    """The reference's deviations unscaled and as the detector with these settings matches them
    (harness.detect.matched: its lever mode, force mode, frame and tool point), for the figures."""
    q, dev = read_reference(reference)
    return dev, matched(settings, q, dev).scaled


RUN_FILES = ("recording.csv", *report.REPORT_FILES, "fmus")     # what a run folder holds


@contextmanager
def run_folder(out_dir: os.PathLike | str) -> Iterator[Path]:
    """The folder a run (monitor, replay) is written into, whole or not at all: the run fills a
    temporary folder beside out_dir, which takes out_dir's place once the run is done
    (fmi.files.replacing_folder); until then the previous run's folder stays as it was, and if the
    run stops it stays so. Since the folder is replaced whole, out_dir must hold nothing but a
    run's files (RUN_FILES): ValueError before anything runs, so that a run never takes the place
    of a cell's reference or thresholds."""
    check_run_folder(out_dir)
    with replacing_folder(out_dir) as folder:
        yield folder


def check_run_folder(out_dir: os.PathLike | str) -> None:
    """ValueError unless out_dir can take a run (run_folder): a folder holding only a run's files, or nothing there."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"cannot write the run into '{out_dir}': it is a file, not a folder")
    if out_dir.is_dir():
        foreign = sorted(name for name in os.listdir(out_dir)
                         if name not in RUN_FILES and not (name.startswith(".") and name.endswith(".part")))
        if foreign:
            listed = ", ".join(foreign[:4]) + (f" and {len(foreign) - 4} more" if len(foreign) > 4 else "")
            raise ValueError(f"cannot write the run into '{out_dir}': it holds files a run does not write ({listed}), "
                             "and a run replaces its folder whole: give the run a folder of its own, e.g. "
                             f"'{out_dir / 'run1'}'")


def monitor(scenario: Scenario, reference: os.PathLike | str, thresholds: ArrayLike | Calibration, out_dir: os.PathLike | str,
            targets: ArrayLike | None = None, title: str | None = None, seed_offset: int = MONITOR_SEED_OFFSET,
            force_threshold: float = 0.0, profile: os.PathLike | str | None = None,
            false_alarms: FalseAlarmRate | None = None) -> Run:
    """The scenario with its anomalies (targets replace its places/poses), the detector in the
    loop: its signals and report, written to out_dir (recording.csv and the report), whole
    (run_folder). thresholds: the joints' (and force_threshold the task force's, profile a
    threshold profile file), or a Calibration, which holds them (and the force direction, where
    calibrate estimated it); a Calibration of another reference is refused (check_calibrated_on).
    false_alarms: what the thresholds' calibration expects, for the report's verdict (default: a
    Calibration's)."""
    check_calibrated_on(thresholds, reference)
    false_alarms = calibrated_false_alarms(thresholds, false_alarms)
    scenario = with_calibrated_force(scenario, thresholds)
    profiled = profile_params(thresholds, profile)
    thresholds, force_threshold = split_thresholds(thresholds, force_threshold)
    out_dir = Path(out_dir)
    with run_folder(out_dir) as folder:
        cell = make_cell(scenario, folder)
        program, anomalies = build_program(scenario, targets)
        from .recording_layout import warn_mismatches
        warn_mismatches(reference, scenario.step, "N·m", f"the simulated cell '{scenario.name}'")
        rec = run_cell(cell, program, anomalies, cell.detector.with_params({
                           "referenceFile": absolute_reference(reference),
                           **threshold_params(thresholds, cell.robot.n_joints, force_threshold), **profiled}),
                       seed=scenario.seed + seed_offset, label="monitor")
        with_profile_thresholds(rec, thresholds, profiled, force_threshold)
        write_recording(folder / "recording.csv", rec)
        # the scenario names every anomaly it injects: an alarm outside them is a false alarm
        paths = report.write_report(folder, rec, thresholds, anomaly_intervals(scenario, program),
                                    title or f"{scenario.name}: monitor",
                                    reference_view(cell.detector, reference), cell.detector.window,
                                    force_threshold if cell.detector.has_force_channel else None,
                                    parameters=cell.detector.to_params(), false_alarms=false_alarms)
    return Run(rec, paths.moved_to(out_dir))


def calibrated_false_alarms(thresholds: ArrayLike | Calibration, given: FalseAlarmRate | None = None) -> FalseAlarmRate | None:
    """The false alarms a run's thresholds are expected to give: those given, else a Calibration's."""
    if given is None and isinstance(thresholds, Calibration):
        return thresholds.false_alarm_rate
    return given


def with_profile_thresholds(rec: RunRecord, thresholds: np.ndarray, profiled: dict, force_threshold: float = 0.0) -> None:
    """With a threshold profile, the thresholds in force at each sample, as the FMU applies them,
    for the recording and the report's cost figure: the joints' (harness.joint[k].thresholdNow, 0
    where a joint is off) and, where the profile has a force column and the channel is on, the task
    force's (harness.force.thresholdNow, at force.matchEnd)."""
    if profiled:
        profile = read_profile(profiled["thresholdProfileFile"], len(thresholds))
        ends = rec.joints("joint[k].matchEnd").astype(int)
        rec.set_joints(THRESHOLD_NOW, np.where(np.asarray(thresholds) > 0, profile_limits(profile, ends), 0.0))
        if profile.force is not None and force_threshold > 0:
            rec[FORCE_THRESHOLD_NOW] = profile.force[profile.at(np.asarray(rec["force.matchEnd"], int))]


def detector_fmu_for(out_dir: os.PathLike | str) -> Path:
    """The KaMdtwDetector FMU, built in out_dir/fmus."""
    return build_fmu("KaMdtwDetector", Path(out_dir) / "fmus")
