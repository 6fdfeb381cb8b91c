"""The calibration rule, one for every source of nominal runs (a simulated cell's cycles, a robot's
recordings): each watched channel's threshold is the margin times its highest cost over the runs
(with [calibrate] profile = true a threshold profile too), and the false-alarm rate leaves one run
out in turn (docs/method.md)."""
from __future__ import annotations

import os
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from . import reference_check
from ...detect.profile import ThresholdProfile, bin_peaks, bin_starts, calibrate_profile, profile_limits, write_profile
from ...detect.reference import read_reference, read_reference_samples
from ...fmi.detector_settings import DetectorSettings
from ...fmi.files import write_atomic
from ...fmi.record import RunRecord
from ...model.robots import Robot
from ..reports.report_contents import FalseAlarmRate
from ..cell.scenario import DETECTOR_DEFAULTS, Scenario
from .thresholds_file import LEVER_MIN_APPLIED, LEVER_MIN_DEFAULT, LEVER_MIN_GIVEN, PROFILE_FILE, THRESHOLDS_FILE, Calibration

PROFILE_FLOOR = 0.25  # no bin of a profile below this fraction of the channel's constant threshold


def false_alarm_bound(cycles_with_alarm: int, cycles: int, confidence: float = 0.95) -> float:
    """Upper confidence bound of the per-cycle false-alarm probability (Clopper-Pearson): with none
    in N cycles, 1 - (1 - confidence)^(1/N), about 3/N at 95 %."""
    from scipy.stats import beta
    if cycles_with_alarm >= cycles:
        return 1.0
    return float(beta.ppf(confidence, cycles_with_alarm + 1, cycles - cycles_with_alarm))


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
    """The scenario with the force direction and frame the reference shows (reference_check.estimated_direction)
    where estimate_force, else as it is."""
    if not estimate_force:
        return scenario
    estimated = reference_check.estimated_direction(reference_check.check_reference(scenario, reference))
    return reference_check.with_force_direction(scenario, *estimated)


class CalibrationWarning(UserWarning):
    """Calibrate goes on with a cell file's setting that the reference check advises against."""


def with_recommended_lever_min(scenario: Scenario, reference: os.PathLike | str) -> tuple[Scenario, dict]:
    """The scenario with the lever.min the reference check recommends (reference_check.recommended_lever_min)
    where its [detector] sets no lever_min, and what thresholds.json states of it (Calibration.lever_min):
    the value the detector runs with and where it came from (LEVER_MIN_APPLIED: the check's; LEVER_MIN_GIVEN:
    the cell file's; LEVER_MIN_DEFAULT: the default, where the check recommends none, as for mDTW or a
    reference that shows no task force), with the check's recommendation (None: none). A cell file's own
    lever_min wins, with a CalibrationWarning where the recommendation is more than
    reference_check.LEVER_MIN_DIFFERENCE of it away."""
    # a reference the detector refuses (a deviation beyond its limits) is refused by the runs, naming its
    # sample: the check's arithmetic overflowing on it is not worth a warning of its own
    with np.errstate(all="ignore"):
        check = reference_check.check_reference(scenario, reference)
    recommended = reference_check.recommended_lever_min(check.method, check.noise, check.estimate)
    given = scenario.detector.get("lever_min")
    if given is not None:
        if recommended is not None and reference_check.lever_min_differs(recommended, float(given)):
            warnings.warn(f"[detector] lever_min = {float(given):g} m of the cell file is kept; the reference check "
                          f"recommends {recommended:g} m (" + reference_check.lever_min_advice(recommended, float(given))
                          + "): leave lever_min out of the cell file and calibrate applies it", CalibrationWarning,
                          stacklevel=3)
        return scenario, {"value": float(given), "source": LEVER_MIN_GIVEN, "recommended": recommended}
    if recommended is None:
        return scenario, {"value": float(DETECTOR_DEFAULTS["lever_min"]), "source": LEVER_MIN_DEFAULT,
                          "recommended": None}
    scenario = replace(scenario, detector={**scenario.detector, "lever_min": recommended})
    return scenario, {"value": recommended, "source": LEVER_MIN_APPLIED, "recommended": recommended}


def calibrated_thresholds(scenario: Scenario, robot: Robot, settings: DetectorSettings, reference: os.PathLike | str,
                          reference_sha256: str,
                          runs: Sequence[np.ndarray], ends: Sequence[np.ndarray], out_dir: Path, estimate_force: bool,
                          sample_step: float, variation: tuple[float, float, float] = (0.0, 0.0, 0.0),
                          method: str = "leave one run out",
                          recordings: Sequence[os.PathLike | str] | None = None, nominal: dict | None = None,
                          lever_min: dict | None = None) -> Calibration:
    """The calibration rule, one for simulated runs and recordings alike: from each nominal run's
    costs and matched ends at its ready samples ((samples, channels): the joints', then the task
    force's where the detector has that channel), each watched channel's threshold is margin x its
    highest cost (the joints the reference check recommends, the force channel always); with
    [calibrate] profile = true a threshold profile too (docs/method.md). The false-alarm rate leaves
    one run out in turn (method names it). The thresholds hold for the detector's window of these
    settings on samples sample_step s apart, and say so (window, sample_step). Writes
    out_dir/threshold-profile.csv (with a profile) and out_dir/thresholds.json, which names the
    reference (relative to it) and its reference_sha256 (recordings: the recordings calibrated on,
    listed too; nominal: what Calibration.nominal states; lever_min: what Calibration.lever_min states,
    with_recommended_lever_min's). The check's advice on lever.min is left out of the calibration's: calibrate
    applied the recommendation, or warned that the cell file's value is kept."""
    checked = _reference_check(settings, reference)
    said = reference_check.lever_min_advice(checked.recommended_lever_min, checked.lever_min)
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
        force_estimated=estimate_force, advice=[a for a in checked.advice if a != said],
        profile=str((out_dir / PROFILE_FILE).resolve()) if rule is not None else "", reference_sha256=reference_sha256,
        window=int(settings.window), sample_step=float(sample_step), lever_min=dict(lever_min or {}),
        nominal=dict(nominal or {}))
    out_dir.mkdir(parents=True, exist_ok=True)
    if rule is not None:
        write_profile(out_dir / PROFILE_FILE, rule.make(range(len(runs))))
    extra = {"recordings": recordings} if recordings is not None else {}
    write_atomic(out_dir / THRESHOLDS_FILE, result.to_json(out_dir, **extra))
    return result


def _reference_check(settings: DetectorSettings, reference) -> reference_check.ReferenceCheck:
    """The reference judged for the detector with these settings (harness.commission.steps.reference_check): which
    joints to monitor, and what to do where the levers cannot see the force."""
    q, deviation, qd, qdd = read_reference_samples(reference)
    return reference_check.review_reference(settings, q, deviation, str(reference), qd=qd, qdd=qdd)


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
