"""What the detector matches, in numpy: for settings and samples (q, deviation), each joint's lever,
its deviation as the detector matches it (the FMU's ``joint[k].scaled``) and the task force that best
explains all joints (``force.estimate``), in every mode the FMU has (method, lever.mode, force.mode
with its velocity source, force.frame) and with the settings' own DH table and tool point. The
reference check and the report's figures take it from here; the numpy twin steps through the same
functions, and a test holds them to the FMU's outputs."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..fmi.detector_settings import DetectorSettings
from ..model.dh import DhChain
from .levers import signed_levers
from .matching import force_projection, lever_weight, median_of_three, sample_before, scale, task_force
from .motion import MotionFilter, payload_levers, wrench_levers


@dataclass(frozen=True)
class Matched:
    """What the detector makes of samples, (N, n) per joint or (N,)."""
    signed_lever: np.ndarray    # J_v,k^T f with its sign (force.mode payload: the payload's)
    lever: np.ndarray           # its magnitude: joint[k].lever
    scaled: np.ndarray          # what is matched: joint[k].scaled
    force: np.ndarray           # the task force along the direction: force.estimate
    force_scaled: np.ndarray    # what the force channel matches of it: force.scaled (0 without the channel)


def signed_levers_of(settings: DetectorSettings, q: ArrayLike, qd: ArrayLike | None = None,
                     qdd: ArrayLike | None = None, chain: DhChain | None = None) -> np.ndarray:
    """The signed levers the detector with these settings measures at q ((n,) or (N, n)): for the
    force direction in its frame, or (force.mode payload, wrench) a carried payload's from q, qd and
    qdd. qd and qdd are needed for the payload's; chain: settings.chain(), given where it is at hand."""
    chain = settings.chain() if chain is None else chain
    if settings.force_mode == "wrench":
        com, inertia = settings.payload_shape
        return wrench_levers(chain, q, qd, qdd, com, inertia, settings.force, settings.force_gravity)
    if settings.uses_payload_levers:
        return payload_levers(chain, q, qd, qdd, settings.force, settings.force_gravity)
    return signed_levers(chain, q, settings.force, settings.frame)


def scaled_from_levers(settings: DetectorSettings, signed: ArrayLike, deviation: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """What the detector matches of deviations with these signed levers, and the task force: the
    deviation itself for mDTW, else harness.detect.matching.scale by the lever mode."""
    deviation = np.asarray(deviation, dtype=float)
    scaled = deviation if settings.method == "mdtw" else scale(deviation, signed, settings.lever_min, settings.lever_mode)
    return scaled, task_force(deviation, signed, settings.lever_min)


def force_channel_of(settings: DetectorSettings, signed: ArrayLike, deviation: ArrayLike) -> np.ndarray:
    """What the force channel matches of samples with these signed levers (force.scaled): the task
    force (force.channel "force") or its projection on the levers ("projection"); 0 where the
    detector has no force channel."""
    deviation = np.asarray(deviation, dtype=float)
    if not settings.has_force_channel:
        return np.zeros(deviation.shape[:-1]) if deviation.ndim > 1 else np.zeros(())
    value = (force_projection if settings.force_channel == "projection" else task_force)(deviation, signed,
                                                                                      settings.lever_min)
    return value * lever_weight(signed, settings.force_lever_scale)


def motion_of(settings: DetectorSettings, q: ArrayLike, qd: ArrayLike | None = None,
              qdd: ArrayLike | None = None) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The qd and qdd the detector's payload levers take for samples q (N, n) seen from the first:
    the given ones where it takes the robot's (velocity.source inputs: a reference file's qd, qdd
    too), else estimated from q as the FMU does; (None, None) where the levers need none."""
    if not settings.uses_payload_levers:
        return None, None
    if settings.takes_motion_inputs and qd is not None and qdd is not None:
        return np.atleast_2d(np.asarray(qd, float)), np.atleast_2d(np.asarray(qdd, float))
    q = np.atleast_2d(np.asarray(q, float))
    return MotionFilter(q.shape[1], settings.velocity_window, settings.velocity_sample_time).run(q)


def taken_samples(settings: DetectorSettings, q: ArrayLike, deviation: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The q the levers are computed from and the deviations the detector matches, for its inputs
    q, deviation (N, n) seen from the first: with deviation_filter "median3" each deviation's median
    with the two before it, which belongs to the sample before, and so that sample's q; else the
    samples as they are. A reference the detector teaches holds exactly these (q and deviation), so
    a reference built from recorded samples is built from them ("median3-channels" filters the channels
    instead, harness.detect.matched.filtered_channels: the samples as they are)."""
    q, deviation = np.atleast_2d(np.asarray(q, float)), np.atleast_2d(np.asarray(deviation, float))
    if settings.deviation_filter == "median3":
        return sample_before(q), median_of_three(deviation)
    return q, deviation


def matched(settings: DetectorSettings, q: ArrayLike, deviation: ArrayLike, qd: ArrayLike | None = None,
            qdd: ArrayLike | None = None, inputs: bool = False) -> Matched:
    """What the detector with these settings matches of samples q, deviation (N, n), seen one after
    the other from the first: levers, scaled deviations and task forces (see Matched). qd, qdd: the
    robot's (N, n), used where the detector takes them (motion_of). inputs: the samples are the
    detector's inputs, whose deviations it filters first and whose motion it delays to the filter's
    instant (deviation_filter "median3": taken_samples), not a reference's, which it takes as they are
    (a taught one holds the filter's output and the delayed q already)."""
    q = np.atleast_2d(np.asarray(q, float))
    deviation = np.atleast_2d(np.asarray(deviation, float))
    if q.shape != deviation.shape or q.shape[1] != settings.n_joints:
        raise ValueError(f"q {q.shape} and deviation {deviation.shape} must be (samples, {settings.n_joints} joints)")
    if inputs:
        q, deviation = taken_samples(settings, q, deviation)
        if settings.deviation_filter == "median3":      # the robot's qd, qdd are delayed with q
            qd, qdd = (None if x is None else sample_before(np.atleast_2d(np.asarray(x, float))) for x in (qd, qdd))
    qd, qdd = motion_of(settings, q, qd, qdd)
    signed = np.atleast_2d(signed_levers_of(settings, q, qd, qdd))
    scaled, force = scaled_from_levers(settings, signed, deviation)
    channel = np.atleast_1d(force_channel_of(settings, signed, deviation))
    scaled, channel = filtered_channels(settings, scaled, channel)
    return Matched(signed, np.abs(signed), scaled, np.atleast_1d(force), channel)


def filtered_channels(settings: DetectorSettings, scaled: ArrayLike, channel: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The matched channels of samples seen from the first, scaled (N, n) and the force channel's
    (N,), as the detector matches them: with deviation_filter "median3-channels" each one's median with
    the two samples before it (the reference's too, from its first sample on), else as they are."""
    scaled, channel = np.asarray(scaled, float), np.asarray(channel, float)
    if settings.deviation_filter != "median3-channels":
        return scaled, channel
    return median_of_three(scaled), median_of_three(channel)
