"""The KA-mDTW detector offline: a numpy twin of the KaMdtwDetector FMU, and a runner for the FMU.

``Detector`` (DetectorSettings) follows the FMU's step semantics (FIFO window of the last m scaled samples, matched
against the reference once the window is full) so recordings can be analysed without an FMI
master, and so the FMU has a second implementation to be tested against.
``run_detector`` feeds arrays through the real FMU with fmpy and returns its run's record (a RunRecord).
"""
from __future__ import annotations

import os
from collections import deque
from collections.abc import Iterable
import numpy as np
from numpy.typing import ArrayLike

from . import matching
from ..fmi.detector_settings import DetectorSettings
from ..fmi.driver import run_fmu
from ..fmi.record import FMU_TIME, RunRecord
from ..fmi.variables import DETECTOR
from .matched import filtered_channels, force_channel_of, scaled_from_levers, signed_levers_of
from .motion import MotionFilter
from .profile import ThresholdProfile
from .step import StepResult

PER_JOINT_OUTPUTS = DETECTOR.joint_output
SCALAR_OUTPUTS = DETECTOR.output


class Detector:
    """The detector FMU with these settings (method, lever mode, force mode, force direction and
    frame, DH table and tool point, window, lever.min, velocity source, window and sample time)
    over a reference, one sample per ``step``.

    With payload levers (force_mode "payload") the levers are a carried payload's,
    J_v,k^T (g - a_c) / |g| with g along the force direction (base frame): from the qd, qdd given
    to ``step`` when the settings take the robot's (velocity_source "inputs"), else (and always
    for a reference without its own qd, qdd) estimated from q by a
    ``MotionFilter(velocity_window, velocity_sample_time)``, as the FMU does."""

    def __init__(self, settings: DetectorSettings):
        self.settings = settings
        self.chain = settings.chain()
        n = settings.n_joints
        self._motion = MotionFilter(n, settings.velocity_window, settings.velocity_sample_time)
        self._reference_motion = MotionFilter(n, settings.velocity_window, settings.velocity_sample_time)
        self.reference_q = np.zeros((0, n))
        self.reference_deviation = np.zeros((0, n))
        self.reference_scaled = np.zeros((0, n))
        self.reference_force = np.zeros(0)
        median = settings.deviation_filter == "median3"
        self._despike = matching.MedianOfThree() if median else None
        self._delay = matching.MotionDelay() if median else None     # the levers' motion: the median's instant
        # "median3-channels": each matched channel's median (joints', then the force channel's)
        self._channels = matching.MedianOfThree() if settings.deviation_filter == "median3-channels" else None
        self._scaled = deque(maxlen=settings.window)
        self._raw = deque(maxlen=settings.window)
        self._force = deque(maxlen=settings.window)

    def _scale(self, q, deviation, qd=None, qdd=None):
        signed = signed_levers_of(self.settings, q, qd, qdd, self.chain)
        scaled, force = scaled_from_levers(self.settings, signed, deviation)
        return np.abs(signed), scaled, force, force_channel_of(self.settings, signed, deviation)

    def set_reference(self, q: ArrayLike, deviation: ArrayLike, qd: ArrayLike | None = None,
                      qdd: ArrayLike | None = None) -> None:
        """Store a reference (N, n); it is scaled once, here. qd, qdd (N, n): its joints' motion,
        as a reference file's columns give it, which the payload's levers take where the settings take
        the robot's (velocity_source "inputs"); else they estimate it from q, from its first row."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        deviation = np.atleast_2d(np.asarray(deviation, dtype=float))
        if self.settings.uses_payload_levers:
            self._reference_motion.reset()
            estimate = self._reference_motion.run(q)
            if qd is None or qdd is None or not self.settings.takes_motion_inputs:
                qd, qdd = estimate
            else:
                qd, qdd = np.atleast_2d(np.asarray(qd, float)), np.atleast_2d(np.asarray(qdd, float))
        _, scaled, _, channel = self._scale(q, deviation, qd, qdd)
        scaled, channel = filtered_channels(self.settings, np.atleast_2d(scaled), np.atleast_1d(channel))
        self.reference_q, self.reference_deviation, self.reference_scaled = q, deviation, scaled
        self.reference_force = channel
        self.clear_window()

    def clear_window(self) -> None:
        """Forget the window (the reference stays): the next steps fill it anew."""
        self._scaled.clear()
        self._raw.clear()
        self._force.clear()

    def step(self, q: ArrayLike, deviation: ArrayLike, qd: ArrayLike | None = None,
             qdd: ArrayLike | None = None) -> StepResult:
        """Feed one sample (q and deviation, (n,) each; qd and qdd too where the settings take the
        robot's) and match the window against the reference."""
        q = np.asarray(q, dtype=float)
        deviation = np.asarray(deviation, dtype=float)
        if self._despike is not None:
            deviation = self._despike.push(deviation)
        if self._delay is not None:     # the sample before's motion, which the median's output belongs to
            takes = self.settings.takes_motion_inputs and qd is not None and qdd is not None
            zeros = np.zeros_like(q)
            q, qd_before, qdd_before = self._delay.push(np.stack([q, qd if takes else zeros, qdd if takes else zeros]))
            if takes:
                qd, qdd = qd_before, qdd_before
        if self.settings.uses_payload_levers:
            estimate = self._motion.push(q)
            if self.settings.takes_motion_inputs:
                if qd is None or qdd is None:
                    raise ValueError("velocity_source = 'inputs': give qd and qdd to step")
            else:
                qd, qdd = estimate
        lever, scaled, force, channel = self._scale(q, deviation, qd, qdd)
        if self._channels is not None:
            both = self._channels.push(np.append(scaled, channel))
            scaled, channel = both[:-1], both[-1]
        self._scaled.append(scaled)
        self._raw.append(deviation)
        self._force.append(float(np.asarray(channel).reshape(-1)[0]))
        force_estimate = float(np.asarray(force).reshape(-1)[0])
        n = self.chain.n_joints
        cost, raw_cost = np.zeros(n), np.zeros(n)
        start, end = -np.ones(n, dtype=int), -np.ones(n, dtype=int)
        ready = len(self._scaled) == self.settings.window and self.reference_scaled.shape[0] >= 2
        if ready:
            window_scaled, window_raw = np.array(self._scaled), np.array(self._raw)
            for k in range(n):
                match = matching.mdtw(window_scaled[:, k], self.reference_scaled[:, k])
                cost[k], start[k], end[k] = match.cost, match.start, match.end
                raw_cost[k] = matching.dtw(window_raw[:, k], self.reference_deviation[match.start:match.end + 1, k])
        result = StepResult(ready, cost, start, end, raw_cost, lever, deviation, scaled, force_estimate=force_estimate,
                            force_scaled=self._force[-1])
        if ready and self.settings.has_force_channel:     # the task force's own channel
            result.force_match = matching.mdtw(np.array(self._force), self.reference_force)
        return result


def step_alarms(result: StepResult, thresholds: ArrayLike, force_threshold: float = 0.0,
                profile: ThresholdProfile | None = None) -> tuple[np.ndarray, bool]:
    """The alarms of one step as the FMU raises them: per joint, and the task force channel's.
    A joint's threshold is its constant one (joint[k].threshold), or with a profile
    (thresholdProfileFile) the profile's at the joint's matched end (the force channel's at its own,
    where the profile has a force column); a constant threshold <= 0 keeps the channel off."""
    thresholds = np.asarray(thresholds, float)
    limits = thresholds.copy()
    force_limit = float(force_threshold)
    if profile is not None:
        limits = np.where(thresholds > 0, profile.joints[profile.at(result.match_end), np.arange(len(thresholds))], 0.0)
        if profile.force is not None and result.force_match is not None and force_limit > 0:
            force_limit = float(profile.force[profile.at(result.force_match.end)])
    alarm = result.ready & (limits > 0) & (result.cost > limits)
    force_alarm = bool(result.ready and result.force_match is not None and force_limit > 0
                       and result.force_match.cost > force_limit)
    return alarm, force_alarm


def run_detector(fmu_path: os.PathLike | str, q: ArrayLike, deviation: ArrayLike | None = None, *,
                 tau: ArrayLike | None = None, tau_nominal: ArrayLike | None = None, teach: ArrayLike | None = None,
                 parameters: dict | None = None, step_size: float = 0.008, step_sizes: ArrayLike | None = None,
                 outputs: Iterable[str] = PER_JOINT_OUTPUTS,
                 instance_name: str = "detector", qd: ArrayLike | None = None, qdd: ArrayLike | None = None) -> RunRecord:
    """Feed samples through a KaMdtwDetector FMU, one doStep per sample.

    Give either ``deviation`` (N, n) or ``tau`` and ``tau_nominal``; ``teach`` is an optional
    boolean array (N,). ``step_sizes`` (N,) steps each sample with its own size (uneven
    sampling), else every step is ``step_size``; ``qd`` and ``qdd`` (N, n), optional, feed the
    inputs joint[k].qd and joint[k].qdd (force.mode 1 with velocity.source 1). Returns the run's
    record, every column under the FMU's name: the joint inputs as given (joint[k].q, joint[k].tau,
    joint[k].tauNominal, with ``deviation`` the deviation as tau and a zero nominal; joint[k].qd,
    joint[k].qdd where given), the per-joint outputs named in ``outputs`` (short names: ``cost``,
    ``matchStart`` ...), every scalar output (``alarm``: any channel's), and harness.fmuTime (the
    communication points, also the record's time), with the FMU's log messages.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if deviation is not None:
        tau, tau_nominal = np.atleast_2d(np.asarray(deviation, dtype=float)), np.zeros_like(q)
    if tau is None or tau_nominal is None:
        raise ValueError("give deviation, or tau and tau_nominal")
    tau, tau_nominal = np.atleast_2d(tau), np.atleast_2d(tau_nominal)
    if tau.shape != q.shape or tau_nominal.shape != q.shape:
        raise ValueError(f"q {q.shape}, tau {tau.shape} and tau_nominal {tau_nominal.shape} must have one shape")
    n_samples, n = q.shape
    params = {"nJoints": n, **(parameters or {})}
    teach = np.zeros(n_samples, dtype=bool) if teach is None else np.asarray(teach, dtype=bool)
    inputs = {"teach": teach}
    motion = [(name, np.atleast_2d(np.asarray(values, dtype=float))) for name, values in (("qd", qd), ("qdd", qdd))
              if values is not None]
    given = {}
    for name, values in [("q", q), ("tau", tau), ("tauNominal", tau_nominal)] + motion:
        if values.shape != q.shape:
            raise ValueError(f"{name} {values.shape} must have the shape of q {q.shape}")
        given.update(zip(DETECTOR.joint_names(name, n), values.T))
    inputs.update(given)
    names = [name for o in outputs for name in DETECTOR.joint_names(o, n)] + list(SCALAR_OUTPUTS)
    out = run_fmu(fmu_path, inputs, names, start_values=params, step_size=step_size, step_sizes=step_sizes,
                  instance_name=instance_name)
    columns = {**given, **{name: out[name] for name in names}, FMU_TIME: out["time"]}
    return RunRecord(out["time"], columns, out["messages"])
