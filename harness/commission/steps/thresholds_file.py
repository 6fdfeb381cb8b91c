"""A cell's thresholds file, thresholds.json (calibrate writes it; monitor, replay, package and
export-ssp read it): what calibrate found (Calibration), read back field by field, and the checks
that it belongs with the reference and the detector it is used with (check_calibrated_on,
check_calibrated_with). Every step reads the file through this module, whichever source its
samples came from."""
from __future__ import annotations

import hashlib
import json
import os
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import reference_check
from ...fmi.detector_settings import METHODS
from ..reports.report_contents import FalseAlarmRate
from ..cell.scenario import Scenario

THRESHOLDS_FILE = "thresholds.json"
PROFILE_FILE = "threshold-profile.csv"   # beside thresholds.json, with [calibrate] profile = true
# where the lever.min calibrated with came from (Calibration.lever_min's "source")
LEVER_MIN_APPLIED = "reference check"    # the check's recommendation, the cell file setting none
LEVER_MIN_GIVEN = "cell file"            # the cell file's [detector] lever_min
LEVER_MIN_DEFAULT = "default"            # neither: the check recommends none (mDTW, no task force shown)
LEVER_MIN_MAX = 10.0                     # m, the largest lever_min a cell file takes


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
    # the detector's lever.min calibrated with: "value" (m), "source" (LEVER_MIN_APPLIED, LEVER_MIN_GIVEN,
    # LEVER_MIN_DEFAULT), "recommended" (the reference check's, m; None: none); where the cell's [detector]
    # names none, monitor, replay and package take the value back, as nominal's method ({}: an older one)
    lever_min: dict = field(default_factory=dict)
    # logs only: whether their nominal is usable (nominal_check.NominalVerdict) and the matcher that sets
    # ("method", where the cell's [detector] names none; monitor, replay and package take it back)
    nominal: dict = field(default_factory=dict)

    def to_json(self, folder: os.PathLike | str | None = None, **extra: Sequence[os.PathLike | str]) -> str:
        """The text of thresholds.json in folder: the reference's and the profile's paths (and
        those of extra's lists of paths, e.g. the recordings) relative to it, so that a copy of
        the cell folder finds its own files."""
        document = asdict(self)
        if not document["nominal"]:       # a simulated cell's thresholds.json holds no nominal entry
            del document["nominal"]
        if not document["lever_min"]:
            del document["lever_min"]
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
    the settings calibrate chose where the cell file names none (_with_calibrated_settings: the matcher
    where the logs' nominal is not usable, the lever.min the reference check recommends)."""
    frame: str | None
    scenario = _with_calibrated_settings(scenario, thresholds)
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


def _with_calibrated_settings(scenario: Scenario, thresholds: ArrayLike | Calibration | os.PathLike | str) -> Scenario:
    """The scenario with the detector settings the thresholds state calibrate chose, each where the
    cell's [detector] names none (a cell file's own setting wins, as it did at calibrate): the matcher
    (Calibration.nominal's "method") and lever.min (Calibration.lever_min's "value")."""
    nominal: Any
    lever_min: Any
    if isinstance(thresholds, Calibration):
        nominal, lever_min, source = thresholds.nominal, thresholds.lever_min, "the calibration"
    elif isinstance(thresholds, (str, os.PathLike)):
        data, source = _thresholds_document(thresholds), f"thresholds file '{thresholds}'"
        nominal, lever_min = data.get("nominal"), data.get("lever_min")
    else:
        return scenario
    chosen = {}
    method = nominal.get("method") if isinstance(nominal, dict) else None
    if method is not None and "method" not in scenario.detector:
        if method not in METHODS:
            raise ValueError(f"{source}: nominal.method = {method!r}: one of {', '.join(METHODS)}")
        chosen["method"] = method
    if lever_min is not None and "lever_min" not in scenario.detector:
        value = lever_min.get("value") if isinstance(lever_min, dict) else None
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0 < value <= LEVER_MIN_MAX):
            raise ValueError(f"{source}: lever_min = {lever_min!r}: must state the lever.min calibrated with, "
                             f'{{"value": a number of m in (0, {LEVER_MIN_MAX:g}], "source": ...}}')
        chosen["lever_min"] = float(value)
    return replace(scenario, detector={**scenario.detector, **chosen}) if chosen else scenario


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
    from ..logs.recording_layout import RATE_TOLERANCE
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


def calibrated_false_alarms(thresholds: ArrayLike | Calibration, given: FalseAlarmRate | None = None) -> FalseAlarmRate | None:
    """The false alarms a run's thresholds are expected to give: those given, else a Calibration's."""
    if given is None and isinstance(thresholds, Calibration):
        return thresholds.false_alarm_rate
    return given
