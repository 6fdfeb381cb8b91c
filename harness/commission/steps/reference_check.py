"""A taught reference judged before calibration (``kamdtw check-reference``): per joint, how much of
the time its lever is below ``lever.min`` where the task's force acts, where the signal the
detector matches peaks, whether it sees every loaded phase; which joints to monitor and which
``lever.min`` to use; and the force direction the reference itself shows
(harness.detect.force_direction), in the base and the tool frame.

The rules (also in docs/user-guide.md):

- A *loaded* sample is one where the task's force acts, found from the deviations alone
  (``loaded_samples``); a *loaded phase* is a stretch of them.
- A joint *sees* the force where its lever is above USABLE_LEVER; it *covers* a loaded phase when
  its median lever over that phase is.
- Lever-scaled matching (DetectorSettings.is_lever_scaled: KA-mDTW with ``lever_mode`` clamp or
  regularized) monitors the joints whose median lever over the loaded samples is above
  USABLE_LEVER (harness.detect.cell_detector.monitored_of, which the detection benchmark applies too). mDTW and the residual match
  torques in N m: every joint stays on. When no joint sees the force, no joint is switched off
  either: every joint stays on and the advice says what works instead.
- The recommended ``lever.min`` keeps the torque noise, divided by it, below NOISE_SHARE of the
  task force's magnitude.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ...detect.force_direction import (FRAMES, ForceEstimate, angle_between_lines, direction_r2, estimate_force,
                                       jacobians, loaded_phases, loaded_samples, noise_levels)
from ...detect.cell_detector import USABLE_LEVER, median_levers, monitored_of
from ...detect.matched import matched
from ...detect.reference import read_reference_samples
from ...fmi.detector_settings import DetectorSettings
from ...fmi.files import write_atomic
from ...model.dh import DhChain
from ..cell.cell_fmus import detector_settings
from ..cell.robot_table import scenario_robot
from ..cell.scenario import Scenario
from ..logs.nominal_check import stated_verdict

SHARE_FLAG = 0.5       # a joint whose lever is below lever.min in more of the loaded samples is flagged
NOISE_SHARE = 0.1      # recommended lever.min: noise / lever.min at most this share of the task force
LEVER_MIN_DIFFERENCE = 0.5   # a lever.min this share away from the recommended one is advised (warned of) against
FRAME_ANGLE = 15.0     # degrees: an estimated direction this far from the detector's is worth a note
MIN_R2 = 0.5           # an estimated direction explaining less of the deviation is not used
TOOL_AXES = ("x", "y", "z", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class JointCheck:
    """One joint of the reference, seen with the detector's force direction."""
    joint: int                      # 1-based
    median_lever: float             # m, over the loaded samples
    share_below_lever_min: float    # of the loaded samples
    peak_sample: int                # where |the signal the detector matches| peaks (0-based)
    peak_value: float               # that signal there (N for scaled modes, N m for mDTW and the residual)
    lever_at_peak: float            # m
    phases_covered: list[bool]      # per loaded phase: its median lever there above USABLE_LEVER
    monitored: bool                 # recommended

    @property
    def covers_every_phase(self) -> bool:
        """Whether the joint sees the force in every loaded phase."""
        return all(self.phases_covered)


@dataclass(frozen=True)
class ReferenceCheck:
    """What check_reference found, field for field as its JSON holds it."""
    reference: str
    method: str                     # ka-mdtw, mdtw
    lever_mode: str                 # clamp, regularized, residual
    lever_min: float                # m
    force: tuple[float, float, float]
    force_frame: str                # base, tool
    samples: int
    loaded_samples: int
    phases: list[tuple[int, int]]   # loaded phases, (start, end) sample indices inclusive
    noise: list[float]              # per joint, N m (white noise of the deviation)
    joints: list[JointCheck]
    monitored: list[bool]           # the recommended set
    sees_force: bool                # some joint's lever is above USABLE_LEVER where the force acts
    recommended_lever_min: float    # m
    uncovered_phases: list[int]     # 1-based loaded phases that no monitored joint covers
    estimate: ForceEstimate | None  # the force direction the reference shows (None: no loaded sample)
    detector_direction_r2: float    # how much the detector's direction explains (magnitude free per sample)
    advice: list[str] = field(default_factory=list)
    nominal: str = ""               # the verdict on the logs' nominal the reference states (nominal_check; "": none)

    def to_json(self) -> str:
        """The check as JSON text."""
        return json.dumps(asdict(self), indent=2) + "\n"

    def text(self) -> str:
        """The check as a report for people."""
        lines = [f"reference: {self.reference}: {self.samples} samples, {self.loaded_samples} loaded in "
                 f"{len(self.phases)} phase{'' if len(self.phases) == 1 else 's'}",
                 f"detector: {self.method}, lever_mode {self.lever_mode}, lever.min {self.lever_min:g} m, "
                 f"force {_vector(self.force)} ({self.force_frame} frame)",
                 "joint  median lever  below lever.min  peak (sample: value, lever)  phases covered  monitored"]
        for j in self.joints:
            covered = f"{sum(j.phases_covered)}/{len(j.phases_covered)}"
            lines.append(f"J{j.joint:<5} {j.median_lever:9.3f} m  {100 * j.share_below_lever_min:13.0f} %  "
                         f"{j.peak_sample:>8}: {j.peak_value:9.3g}, {j.lever_at_peak:.3f} m  {covered:>14}  "
                         f"{'yes' if j.monitored else 'no':>9}")
        if self.estimate is not None:
            lines.append("force the reference shows (on the robot; the detector is blind to its sign):")
            for fit in (self.estimate.base, self.estimate.tool):
                spread = max((angle_between_lines(p.direction, fit.direction) for p in fit.phases), default=0.0)
                lines.append(f"  {fit.frame} frame: {_vector(fit.direction)}, {fit.magnitude:.3g} N, R² {fit.r2:.3f} "
                             f"(with its magnitude free per sample {fit.r2_profile:.3f}), ±{fit.angle_error:.1f}°; "
                             f"per phase R² {fit.r2_per_phase:.3f}, the phases' directions within {spread:.1f}° of it")
            best = self.estimate.best
            lines.append(f"  better: the {best.frame} frame; the detector's direction is "
                         f"{_angle_to(self, best):.1f}° from it and explains {self.detector_direction_r2:.3f}")
        monitored = ", ".join(f"J{j.joint}" for j in self.joints if j.monitored) or "none"
        lines.append(f"recommended: monitor {monitored}; lever.min {self.recommended_lever_min:g} m")
        lines += [f"nominal: {self.nominal}"] if self.nominal else []
        lines += [f"advice: {a}" for a in self.advice]
        return "\n".join(lines) + "\n"

    def write_json(self, path: os.PathLike | str) -> Path:
        """Write the check's JSON to path (atomically)."""
        return write_atomic(Path(path), self.to_json())


def _vector(v) -> str:
    return "[" + ", ".join(f"{x:.3f}" for x in v) + "]"


def _angle_to(check: ReferenceCheck, fit) -> float:
    """Degrees between the detector's direction and a fit's; 90 when they are in different frames
    (the frames differ by a pose-dependent rotation, so no one angle says how far apart they are)."""
    return angle_between_lines(check.force, fit.direction) if fit.frame == check.force_frame else 90.0


def review_reference(settings: DetectorSettings, q: ArrayLike, deviation: ArrayLike, reference: str = "<reference>",
                     usable_lever: float = USABLE_LEVER, qd: ArrayLike | None = None,
                     qdd: ArrayLike | None = None) -> ReferenceCheck:
    """The check of a reference (q, deviation: (N, n) each) for the detector with these settings
    (its method, lever mode, lever.min, force direction, frame and mode, DH table and tool point):
    its levers and what it matches are harness.detect.matched's. usable_lever: the lever a joint
    must exceed where the force acts to see it (USABLE_LEVER unless a benchmark says otherwise).
    qd, qdd: the reference file's, where it has them."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    d = np.atleast_2d(np.asarray(deviation, dtype=float))
    chain = settings.chain()
    seen = matched(settings, q, d, qd, qdd)
    lever_min = settings.lever_min
    frame = settings.frame
    force = np.array(settings.force, float)
    force /= np.linalg.norm(force)
    rows, rotations = jacobians(chain, q)
    frame_rows = rows if frame == 0 else rows @ rotations
    lever = seen.lever
    loaded = loaded_samples(d)
    phases = loaded_phases(loaded)
    where = loaded if loaded.any() else np.ones(len(q), bool)
    scaled_mode = settings.is_lever_scaled
    medians = median_levers(lever, loaded)
    sees = medians > usable_lever
    monitored = monitored_of(settings, medians, usable_lever)    # the rule the detection benchmark applies too
    joints = []
    for k in range(chain.n_joints):
        peak = int(np.argmax(np.abs(seen.scaled[:, k])))
        covered = [bool(np.median(lever[a:b + 1, k]) > usable_lever) for a, b in phases]
        joints.append(JointCheck(k + 1, float(medians[k]), float(np.mean(lever[where, k] < lever_min)), peak,
                                 float(seen.scaled[peak, k]), float(lever[peak, k]), covered, bool(monitored[k])))
    estimate = estimate_force(chain, q, d, loaded, (rows, rotations)) if phases else None
    noise = noise_levels(d)
    recommended = recommended_lever_min(settings.method, noise, estimate)
    recommended = lever_min if recommended is None else recommended
    uncovered = [p + 1 for p in range(len(phases)) if not any(j.phases_covered[p] for j in joints if j.monitored)]
    check = ReferenceCheck(
        reference=reference, method=settings.method, lever_mode=settings.lever_mode, lever_min=lever_min,
        force=(float(force[0]), float(force[1]), float(force[2])), force_frame=settings.force_frame, samples=len(q),
        loaded_samples=int(loaded.sum()), phases=phases, noise=[float(v) for v in noise], joints=joints,
        monitored=[bool(m) for m in monitored], sees_force=bool(sees.any()), recommended_lever_min=recommended,
        uncovered_phases=uncovered, estimate=estimate,
        detector_direction_r2=direction_r2(frame_rows, d, loaded, force) if phases else 0.0)
    return replace(check, advice=_advice(check, chain, q, rows, rotations, scaled_mode))


def recommended_lever_min(method: str, noise: ArrayLike, estimate: ForceEstimate | None) -> float | None:
    """The lever.min that keeps the largest joint's torque noise (N m), divided by it, below NOISE_SHARE
    of the task force's magnitude the reference shows (estimate), rounded up to the millimetre, between
    1 mm and USABLE_LEVER; None where there is none to recommend: mDTW does not divide by the levers,
    a reference that shows no task force (no estimate, or one of magnitude 0) gives no scale, and one
    whose figures overflow (a deviation the detector refuses) gives none either."""
    if estimate is None or method != "ka-mdtw" or not estimate.best.magnitude > 0:
        return None
    with np.errstate(all="ignore"):
        millimetres = 1000 * np.asarray(noise, float).max() / (NOISE_SHARE * estimate.best.magnitude)
    if not np.isfinite(millimetres):
        return None
    return float(np.clip(math.ceil(millimetres) / 1000, 0.001, USABLE_LEVER))


def lever_min_differs(recommended: float, lever_min: float) -> bool:
    """Whether a recommended lever.min is worth saying: more than LEVER_MIN_DIFFERENCE of lever_min away from it."""
    return abs(recommended - lever_min) > LEVER_MIN_DIFFERENCE * lever_min


def lever_min_advice(recommended: float, lever_min: float) -> str:
    """The advice that lever.min be the recommended one."""
    return (f"lever.min = {recommended:g} m (now {lever_min:g} m) keeps the torque noise divided by it below "
            f"{100 * NOISE_SHARE:.0f} % of the task force")


def _advice(check: ReferenceCheck, chain: DhChain, q: np.ndarray, rows: np.ndarray, rotations: np.ndarray,
            scaled_mode: bool) -> list[str]:
    """What to do about what the check found, one sentence each."""
    advice = []
    if not check.phases:
        advice.append(f"no task force shows in the reference: its deviations never rise above their noise "
                      f"({max(check.noise):.3g} N m); teach with the task's force present, or, if it is, no joint "
                      "feels it (its levers are all but zero)")
    best = check.estimate.best if check.estimate is not None else None
    if not check.sees_force:
        largest = max(check.joints, key=lambda j: j.median_lever)
        said = (f"no joint's lever reaches {USABLE_LEVER} m where the force acts (the largest median: "
                f"J{largest.joint}, {largest.median_lever:.3f} m)")
        if scaled_mode:
            other, levers = "", np.zeros(len(check.joints))
            if best is not None:
                along = rows if best.frame == "base" else rows @ rotations
                levers = np.median(np.abs(along @ np.asarray(best.direction))[loaded_samples_of(check)], axis=0)
            if best is not None and _angle_to(check, best) > FRAME_ANGLE and best.r2_profile >= MIN_R2 and \
                    (levers > USABLE_LEVER).any():
                seeing = ", ".join(f"J{k + 1}" for k in np.flatnonzero(levers > USABLE_LEVER))
                other = (f"; or force = {_vector(best.direction)} in the {best.frame} frame, estimated from the reference "
                         f"(calibrate --estimate-force), which {seeing} see")
            advice.append(f"{said}: dividing by the levers cannot see this force, so no joint is switched off (every "
                          f"joint stays on, thresholded on what it sees). What works: lever_mode = \"residual\" (every "
                          f"joint's torque left over by the task force, in N m, and the task force's own channel) "
                          f"or method = \"mdtw\" (the torques unscaled){other}")
        else:
            advice.append(f"{said}; {check.method if check.method == 'mdtw' else 'the residual'} does not divide by "
                          "the levers, so every joint stays on" +
                          ("; the task force's channel is weak where every lever is small" if check.lever_mode == "residual"
                           else ""))
    if scaled_mode:
        for j in check.joints:
            if check.sees_force and j.monitored and j.share_below_lever_min > SHARE_FLAG:
                advice.append(f"J{j.joint}: its lever is below lever.min in {100 * j.share_below_lever_min:.0f} % of "
                              "the loaded samples, where its scaled deviation is clamped")
            if not j.monitored:
                advice.append(f"J{j.joint} is off: its median lever where the force acts is {j.median_lever:.3f} m "
                              f"(below {USABLE_LEVER} m)")
        if check.sees_force:
            for p in check.uncovered_phases:
                a, b = check.phases[p - 1]
                advice.append(f"loaded phase {p} (samples {a}..{b}): no monitored joint's lever reaches "
                              f"{USABLE_LEVER} m there; the detector sees it through clamped levers only")
        if lever_min_differs(check.recommended_lever_min, check.lever_min):
            advice.append(lever_min_advice(check.recommended_lever_min, check.lever_min))
    if best is not None and best.r2_profile >= MIN_R2 and (_angle_to(check, best) > FRAME_ANGLE
                                      and best.r2_profile > check.detector_direction_r2 + 0.02):
        advice.append(f"the reference is explained better by force = {_vector(best.direction)} in the {best.frame} "
                      f"frame (R² {best.r2_profile:.3f}) than by the detector's {_vector(check.force)} in the "
                      f"{check.force_frame} frame (R² {check.detector_direction_r2:.3f}): calibrate --estimate-force "
                      "uses it")
    return advice


def loaded_samples_of(check: ReferenceCheck) -> np.ndarray:
    """The check's loaded samples as a mask."""
    mask = np.zeros(check.samples, bool)
    for a, b in check.phases:
        mask[a:b + 1] = True
    return mask


def check_reference(scenario: Scenario, reference: os.PathLike | str) -> ReferenceCheck:
    """The check of a reference file for the scenario's detector (its arm, tool point, method,
    lever mode, lever.min and force direction)."""
    robot = scenario_robot(scenario)     # the cell file's [robot], whichever form it has
    q, d, qd, qdd = read_reference_samples(reference, n_joints=robot.n_joints)
    if len(q) < 2:
        raise ValueError(f"reference file '{reference}' has {len(q)} samples: a reference needs at least 2")
    check = review_reference(detector_settings(scenario, robot), q, d, str(Path(reference).resolve()), qd=qd, qdd=qdd)
    return replace(check, nominal=stated_verdict(reference) or "")


def estimated_direction(check: ReferenceCheck) -> tuple[tuple[float, float, float], str]:
    """The direction and frame the check estimated, for the detector; ValueError if the reference
    shows none that explains at least MIN_R2 of its deviation."""
    if check.estimate is None:
        raise ValueError(f"cannot estimate the force direction from '{check.reference}': "
                         + (check.advice[0] if check.advice else "no loaded sample"))
    best = check.estimate.best
    if best.r2_profile < MIN_R2:
        raise ValueError(f"cannot estimate the force direction from '{check.reference}': the best one "
                         f"({_vector(best.direction)}, {best.frame} frame) explains {best.r2_profile:.2f} of the "
                         f"deviation, less than {MIN_R2}")
    return best.direction, best.frame


def with_force_direction(scenario: Scenario, direction: ArrayLike, frame: str) -> Scenario:
    """The scenario with its detector's force direction and frame replaced."""
    if frame not in FRAMES:
        raise ValueError(f"force frame {frame!r}: base or tool")
    direction = [float(v) for v in np.asarray(direction, float).reshape(3)]
    return replace(scenario, detector={**scenario.detector, "force": direction, "force_frame": frame})
