"""The detectors compared, each replayed offline on the same recorded samples (q, qd, tau,
tauNominal of one co-simulated cycle). Each gives a score per sample and joint (N, n) and where
it is valid; an alarm is a valid score above the joint's threshold.

threshold   |tau - tauNominal|
lowpass     the same residual through a causal second-order Butterworth low-pass (scipy.signal),
            cut-off ``lowpass_hz``, designed for the nominal step
observer    the generalized-momentum observer (De Luca et al. 2003, 2006):
            r = K_O (p(t) - p(0) - integral(tau_m + C(q, qd)^T qd - g(q) + r) dt), p = M(q) qd,
            the nominal model from pinocchio (with the drives' armature) and tau_m the measured
            torque less the drives' nominal friction; |r| is the score. It starts at
            ``observer_start`` s, once the servo's start-up transient (faster than the 8 ms
            samples can integrate) has passed; the arm stands still until then
same-index  |deviation - reference deviation at the same sample index|
mdtw        the detector FMU's cost with method = 1, against the taught reference
ka-mdtw     the detector FMU's cost with method = 0 (KA-mDTW), lever.mode 0: the paper's clamp
ka-mdtw-regularized, ka-mdtw-residual
            the same with lever.mode 1 (d l / (l^2 + lever_min^2)) and 2 (the residual after the
            task force fitted over the joints, with the task force's own channel as one more score
            column after the joints'): the variants of docs/method.md, as named options
ka-mdtw-payload
            ka-mdtw-residual with force.mode 1: the levers of a carried payload, J_v^T (g - a_c) / |g|,
            with the recorded qd, qdd of the robot (velocity.source 1; the reference's estimated
            from its q); the same as ka-mdtw-residual for the tool-frame tasks, where it does not apply
ka-mdtw-residual-wrench
            ka-mdtw-payload with force.mode 2: the levers of the payload's whole wrench at the tool
            point, J^T [f; n] / |g| per unit mass, with the cell's stated payload (the robot FMU's
            default centre of mass, where a load's tool point is, and inertia); as ka-mdtw-payload
            the robot's qd, qdd and, for the tool-frame tasks, ka-mdtw-residual
ka-mdtw-residual-median
            ka-mdtw-residual with each deviation's median of three first (deviation.filter 1), as
            for a controller's logs with one-sample glitches of their nominal signal
default     the cells' own detector where a cell file leaves every [detector] field out
            (DETECTOR_DEFAULTS: residuals + task force, median of three; the task's force mode, the
            payload's levers for a load), what `kamdtw commission` builds
default-wrench
            the default with the payload's whole wrench (force_mode "wrench") for a load
default-median3
            the default with each deviation's median of three (deviation_filter "median3") in place
            of each matched channel's
observer-payload, observer-payload-mass, observer-payload-com
            the observer with the payload's model on the last body while the program holds it
            (payload.attached), as a controller's collision detection with the payload's data typed
            in: exact, with 10 % more mass, and with its centre of mass 1 cm off along the TCP's x
            (spec.OBSERVER_PAYLOADS); the observer itself for a task that carries no payload
ka-mdtw-profile, ka-mdtw-residual-profile
            the same costs as ka-mdtw and ka-mdtw-residual (one FMU run serves both), against a
            threshold profile along the reference instead of one threshold per joint: each
            channel's threshold is the profile's value at the matched section's end (matchEnd),
            calibrated per reference bin (harness.detect.profile)
"""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
import pinocchio as pin
from scipy import signal

from ...detect.twin import run_detector
from ...fmi.detector_settings import DetectorSettings
from ...fmi.record import RunRecord
from .spec import DETECTORS, MATCHERS, OBSERVER_PAYLOADS, PROFILED, TASK_FORCE_MODES, Spec



def matcher_settings(detector: DetectorSettings, name: str, step: float, task_force_mode: str = "fixed") -> DetectorSettings:
    """The settings a matcher runs with: the cell's detector as MATCHERS[name] changes it. The
    payload's levers apply to base-frame tasks only: a tool-frame task keeps the fixed direction
    (ka-mdtw-payload is then ka-mdtw-residual); their estimates assume samples `step` apart. The
    whole wrench's take the cell's stated payload, which the cell's detector holds (context).
    task_force_mode: the task's default force mode, for the matchers that take it (TASK_FORCE_MODES)."""
    changes: dict[str, Any] = dict(MATCHERS[name])
    if changes.get("force_mode") in TASK_FORCE_MODES:
        wrench = changes["force_mode"] == "task-wrench" and task_force_mode == "payload"
        changes["force_mode"] = "wrench" if wrench else task_force_mode
        if changes["force_mode"] in ("payload", "wrench"):
            changes["velocity_source"] = "inputs"
    if changes.get("force_mode") in ("payload", "wrench"):
        if detector.force_frame != "base":
            changes = {k: v for k, v in changes.items() if k not in ("force_mode", "velocity_source")}
        else:
            changes["velocity_sample_time"] = float(step)
    return detector.replace(**changes)


def detectors_of(spec: Spec) -> tuple[str, ...]:
    """The detectors a spec runs: its detectors.only, or every one (in DETECTORS' order)."""
    only = spec.detectors.get("only") or DETECTORS
    return tuple(name for name in DETECTORS if name in only)



@dataclass
class Context:
    """A cell on this worker: the robot, both FMUs' parameters and files, the observer's model."""
    robot: object
    robot_parameters: dict
    detector: DetectorSettings      # the paper's KA-mDTW (clamp, fixed direction): the matchers vary it
    detector_settings: dict         # the spec's [detectors] table
    robot_fmu: Path
    detector_fmu: Path
    observer_model: object
    coulomb_velocity: float
    step: float
    work_dir: Path
    payload_models: dict = field(default_factory=dict)  # OBSERVER_PAYLOADS' names: the observer's model with each payload
    task_force_mode: str = "fixed"  # the task's default force mode (Task.default_force_mode), the default's

    def friction(self, qd: np.ndarray) -> np.ndarray:
        """The drives' nominal friction torque at joint velocities qd (viscous, and Coulomb smoothed by tanh)."""
        d = self.robot.drive
        return d.viscous * qd + d.coulomb * np.tanh(qd / self.coulomb_velocity)

def residual(rec: RunRecord) -> np.ndarray:
    """tau - tauNominal of a recorded cycle, (N, n)."""
    return rec.joints("joint[k].tau") - rec.joints("joint[k].tauNominal")


def lowpass(deviation: ArrayLike, step: float, cutoff_hz: float) -> np.ndarray:
    """Second-order Butterworth, causal, started at rest on the first sample (no start transient)."""
    b, a = signal.butter(2, cutoff_hz, fs=1.0 / step)
    zi = signal.lfilter_zi(b, a)[:, None] * deviation[0]
    return signal.lfilter(b, a, deviation, axis=0, zi=zi)[0]


def momentum_observer(model: pin.Model, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, dt: np.ndarray, gain: float,
                      start: int = 0, loaded: pin.Model | None = None, attached: np.ndarray | None = None) -> np.ndarray:
    """The observer's residual r (N, n), started at sample `start` (zero before), the integral by
    the trapezoidal rule over the recorded steps dt (N,): at 125 Hz Euler's error is of the order
    of the torques of a fast move. With `loaded` (the model carrying a payload), that model at the
    samples where `attached` (N,) holds."""
    models = [(model, model.createData())]
    if loaded is not None and attached is not None:
        models.append((loaded, loaded.createData()))
    which = np.zeros(len(q), int) if len(models) == 1 else np.asarray(attached, bool).astype(int)
    n = q.shape[1]
    out = np.zeros_like(q)
    r, integral, p0, before = np.zeros(n), np.zeros(n), None, None
    for s in range(start, len(q)):
        model, data = models[which[s]]
        M = pin.crba(model, data, q[s])
        M = np.triu(M) + np.triu(M, 1).T
        p = M @ qd[s]
        C = pin.computeCoriolisMatrix(model, data, q[s], qd[s])
        g = pin.computeGeneralizedGravity(model, data, q[s])
        known = tau[s] + C.T @ qd[s] - g
        if p0 is None:
            p0 = p
        else:
            integral += (0.5 * (before + known) + r) * dt[s]
        before = known
        r = gain * (p - p0 - integral)
        out[s] = r
    return out


def scores(rec: RunRecord, reference: dict, context: Context, detectors: Iterable[str] = DETECTORS,
           attached: np.ndarray | None = None) -> dict:
    """{detector: {"score": (N, n), "valid": (N,) bool, ...}} for one recorded cycle. reference:
    the taught cycle's {"q", "deviation", "file"}; context: the cell (models, parameters, FMU);
    attached: (N,) where the cycle's program holds a payload (None: nowhere)."""
    d = context.detector_settings
    dev = residual(rec)
    n_samples = len(dev)
    always = np.ones(n_samples, bool)
    out = {}
    for name in detectors:
        if name == "threshold":
            out[name] = {"score": np.abs(dev), "valid": always}
        elif name == "lowpass":
            out[name] = {"score": np.abs(lowpass(dev, context.step, d["lowpass_hz"])), "valid": always}
        elif name == "observer" or name in OBSERVER_PAYLOADS:
            q, qd = rec.joints("joint[k].q"), rec.joints("joint[k].qd")
            tau_m = rec.joints("joint[k].tau") - context.friction(qd)
            dt = np.diff(np.r_[0.0, rec["time"]])
            start = int(np.searchsorted(rec["time"], d["observer_start"]))
            r = momentum_observer(context.observer_model, q, qd, tau_m, dt, d["observer_gain"], start,
                                  context.payload_models.get(name), attached)
            out[name] = {"score": np.abs(r), "valid": np.arange(n_samples) >= start}
        elif name == "same-index":
            ref = reference["deviation"]
            aligned = ref[np.minimum(np.arange(n_samples), len(ref) - 1)]
            out[name] = {"score": np.abs(dev - aligned), "valid": always}
        elif name in MATCHERS:
            settings = matcher_settings(context.detector, name, context.step, context.task_force_mode)
            settings = settings.replace(reference_file=reference["file"])
            motion = {"qd": rec.joints("joint[k].qd"), "qdd": rec.joints("joint[k].qdd")} if settings.takes_motion_inputs else {}
            res = run_detector(context.detector_fmu, rec.joints("joint[k].q"), dev, parameters=settings.to_params(),
                               outputs=("cost", "matchStart", "matchEnd"), step_size=context.step, **motion)
            ready = res["ready"].astype(bool)
            cost = res.joints("joint[k].cost")
            end = res.joints("joint[k].matchEnd").astype(int)
            if settings.has_force_channel:     # the task force's channel: one more score column, its matched end too
                cost = np.column_stack([cost, res["force.cost"]])
                end = np.column_stack([end, res["force.matchEnd"].astype(int)])
            out[name] = {"score": np.where(ready[:, None], cost, 0.0), "valid": ready,
                         "start": res.joints("joint[k].matchStart").astype(int), "end": end}
        elif name in PROFILED:
            base = out.get(PROFILED[name]) or scores(rec, reference, context, (PROFILED[name],))[PROFILED[name]]
            out[name] = {"score": base["score"], "valid": base["valid"], "end": base["end"]}
        else:
            raise ValueError(f"detector {name!r}: one of {', '.join(DETECTORS)}")
    return out
