"""What a real controller's log does to the samples it records, added to simulated recordings so that
the tests and the detection benchmark see it: one-sample glitches in the nominal (target) signal,
transients where a run starts and stops, dropped and duplicated samples, timestamp jitter, a change
of the sampling rate, and friction drifting with the joints' temperature.

`apply(samples, settings, rng, rated)` is pure: the samples are a run's record (harness.fmi.record),
the signals it touches named as the FMUs name them (joint[k].tau, joint[k].tauNominal,
joint[k].current, joint[k].qd). It returns a new record, every artefact injected (its kind, its
samples in the new recording, its joints and size), and for each new sample the recorded one it
comes from, so that a scorer can tell an artefact's samples from an anomaly's. With the settings'
defaults (every artefact off) the samples come back unchanged, bit for bit.

The artefacts act on the record after the run, not inside it as the co-simulation's manipulators
(harness.sim.anomalies) act on the robot's inputs: they are what a controller's logger does to the
samples it writes (a rate change spans the rest of the log, a stop transient its last samples),
and the benchmark scores one co-simulated cycle as recorded and as logged.

Magnitudes are relative to the signal: a size k adds k times the joint's rated value of each signal
it touches (rated: signal -> (n,) values, e.g. the rated torque for joint[k].tau and
joint[k].tauNominal, 100 for joint[k].current in % of the rated current), so the same artefact is
consistent across a joint's torque and current columns, as a controller's target moment and target
current jump together.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._fields import FieldReader
from ..fmi.record import RunRecord

NOMINAL_SIGNALS = ("joint[k].tauNominal",)               # the controller's target (nominal) torque: glitches
MEASURED_SIGNALS = ("joint[k].tau", "joint[k].current")   # the measured torque and current: transients, friction drift
GLITCH_PLACES = ("ends", "rest", "any")
REST_SPEED = 0.01        # rad/s: a joint slower than this is at rest (a measured qd is never exactly 0)
KINDS = ("glitch", "start-transient", "stop-transient", "drift", "rate", "dropped", "duplicated", "jitter")


@dataclass(frozen=True)
class Artefacts:
    """Which artefacts a recording gets and how strong; every one off by default.

    glitches        one-sample glitches per recording in the nominal signals (tauNominal): the
                    sample's value jumps by glitch_size x the joint's rated value, with a random sign,
                    for that one sample (a controller logging a stale or corrupt target)
    glitch_size     times the joint's rated torque (and current)
    glitch_at       where: "ends" (the arm at rest at the recording's start or end: the start/stop
                    pose), "rest" (any sample where every joint is at rest), "any"
    glitch_joints   which joints (1-based) may glitch; empty: any joint, one drawn per glitch
    start_transient, stop_transient
                    a transient of the measured signals (tau, current) over the recording's first and
                    last transient_time s (the drives enabling, the brakes engaging): per joint, size
                    x rated with a random sign, times (1 - s/T) sin(4 pi s / T) at s s into it (two
                    oscillations fading to zero)
    transient_time  s
    drift           friction's relative change per hour with the joints' temperature (e.g. -0.2: warmed
                    up, 20 % less friction after an hour): the measured torque gets
                    drift x (hours + t / 3600) x friction(qd), its current the same relative to rated
    drift_hours     the recording starts U(0, drift_hours) hours after the reference was taught
    rate            the sampling rate from rate_from on, relative to the recorded one (0.909: 100 Hz
                    becomes 90.9 Hz); every column is interpolated linearly at the new instants (flags
                    and counters: the sample before), so the step changes at that sample
    rate_from       where the rate changes, as a fraction of the recording (0: all of it)
    rate_probability
                    the share of recordings whose rate changes (one log among several at another rate)
    drop            probability of a sample being missing (its row removed: the step doubles there)
    duplicate       probability of a sample being logged twice (an exact copy, time included,
                    right after it)
    jitter          s, standard deviation of the logged timestamps' error (values are not moved),
                    clipped to 0.45 of the step so that the timestamps stay increasing
    """
    glitches: int = 0
    glitch_size: float = 0.0
    glitch_at: str = "ends"
    glitch_joints: tuple[int, ...] = ()
    start_transient: float = 0.0
    stop_transient: float = 0.0
    transient_time: float = 0.3
    drift: float = 0.0
    drift_hours: float = 0.0
    rate: float = 1.0
    rate_from: float = 0.0
    rate_probability: float = 1.0
    drop: float = 0.0
    duplicate: float = 0.0
    jitter: float = 0.0

    def __post_init__(self):
        if self.glitch_at not in GLITCH_PLACES:
            raise ValueError(f"Artefacts.glitch_at = {self.glitch_at!r}: one of {', '.join(GLITCH_PLACES)}")
        if not self.rate > 0:
            raise ValueError(f"Artefacts.rate = {self.rate!r}: a rate factor above 0")
        for name, high in (("drop", 0.5), ("duplicate", 0.5), ("rate_probability", 1.0)):
            if not 0.0 <= getattr(self, name) <= high:
                raise ValueError(f"Artefacts.{name} = {getattr(self, name)!r}: a probability in [0, {high:g}]")

    @property
    def active(self) -> bool:
        """Whether any artefact is on."""
        return bool((self.glitches > 0 and self.glitch_size > 0) or self.start_transient > 0 or
                    self.stop_transient > 0 or self.drift != 0 or (self.rate != 1.0 and self.rate_probability > 0)
                    or self.drop > 0 or
                    self.duplicate > 0 or self.jitter > 0)


@dataclass(frozen=True)
class Injected:
    """One artefact put into a recording: its kind, its first and last sample in the new recording,
    the joints it acts on (0-based; empty: the whole row) and its size (x rated, or s, or a factor)."""
    kind: str
    first: int
    last: int
    joints: tuple[int, ...] = ()
    size: float = 0.0


def _resampled(samples: RunRecord, t_new: np.ndarray) -> RunRecord:
    """Every column at the new instants: floats linearly, flags and counters held."""
    t_old = samples.time
    held = np.clip(np.searchsorted(t_old, t_new, side="right") - 1, 0, len(t_old) - 1)
    columns = {name: np.interp(t_new, t_old, values) if np.issubdtype(values.dtype, np.floating) else values[held]
               for name, values in samples.columns.items()}
    return RunRecord(t_new, columns, list(samples.messages))


def _at_rest(samples: RunRecord) -> np.ndarray:
    if not samples.has_joints("joint[k].qd"):
        return np.ones(samples.n_samples, bool)
    return np.all(np.abs(samples.joints("joint[k].qd")) < REST_SPEED, axis=1)


def _glitch_candidates(samples: RunRecord, where: str) -> np.ndarray:
    n_rows = samples.n_samples
    if where == "any":
        return np.arange(n_rows)
    rest = _at_rest(samples)
    if where == "rest":
        candidates = np.flatnonzero(rest)
    else:       # the stand-still at the start and at the end
        moving = np.flatnonzero(~rest)
        candidates = np.flatnonzero(rest) if not len(moving) else \
            np.r_[np.arange(moving[0]), np.arange(moving[-1] + 1, n_rows)]
    return candidates if len(candidates) else np.arange(n_rows)


def _column(variable: str, joint: int) -> str:
    """A per-joint variable's column of a joint (0-based)."""
    return variable.replace("joint[k].", f"joint[{joint + 1}].", 1)


def apply(samples: RunRecord, settings: Artefacts, rng: np.random.Generator,
          rated: Mapping[str, ArrayLike] | None = None,
          friction: Callable[[np.ndarray], np.ndarray] | None = None) -> tuple[RunRecord, list[Injected], np.ndarray]:
    """The record with the settings' artefacts, what was injected where, and for each new sample the
    index of the recorded sample it comes from (for a resampled one: the sample before it).

    samples: a run's record; its joint[k].qd (if recorded) says where the arm is at rest. rated:
    per signal (joint[k].tau, joint[k].tauNominal, joint[k].current) its joints' rated values, the
    unit of every size (a signal without one gets no value artefact). friction(qd) -> (N, n) N m:
    the drives' nominal friction, needed for drift. The row artefacts come first (rate, dropped,
    duplicated, jitter), then the value ones on the rows as logged, so every Injected's samples
    are those of the new recording."""
    rated = {} if rated is None else rated
    time = samples.time
    n_rows = len(time)
    source = np.arange(n_rows)
    injected: list[Injected] = []
    if not settings.active or n_rows == 0:
        return samples, injected, source
    if settings.drift and (friction is None or not samples.has_joints("joint[k].qd")):
        raise ValueError("artefacts: drift needs the drives' friction and the recording's joint velocities (qd)")
    step = float(np.median(np.diff(time))) if n_rows > 1 else float(time[0])
    out = samples.copy()

    if settings.rate != 1.0 and n_rows > 1 and (settings.rate_probability >= 1.0 or
                                                 rng.uniform() < settings.rate_probability):
        at = min(int(settings.rate_from * n_rows), n_rows - 1)
        t_change = time[at]
        after = t_change + (step / settings.rate) * np.arange(1, int((time[-1] - t_change) * settings.rate / step) + 1)
        t_new = np.r_[time[:at + 1], after]
        out = _resampled(out, t_new)
        source = np.clip(np.searchsorted(time, t_new, side="right") - 1, 0, n_rows - 1)
        injected.append(Injected("rate", at + 1, len(t_new) - 1, (), settings.rate))
    if settings.drop > 0:
        keep = rng.uniform(size=len(source)) >= settings.drop
        keep[0] = True                       # a recording keeps its first sample
        gone = np.flatnonzero(~keep)
        out, source = out.rows(np.flatnonzero(keep)), source[keep]
        for k in gone:                       # the sample after the gap, in the new recording
            at = int(k - np.count_nonzero(~keep[:k]))
            injected.append(Injected("dropped", max(at - 1, 0), min(at, len(source) - 1)))
    copies = np.zeros(len(source), bool)     # the rows logged a second time, right after their original
    if settings.duplicate > 0:
        twice = rng.uniform(size=len(source)) < settings.duplicate
        index = np.repeat(np.arange(len(source)), np.where(twice, 2, 1))
        out, source = out.rows(index), source[index]
        copies = np.r_[False, index[1:] == index[:-1]]
        for k in np.flatnonzero(twice):
            at = int(k + np.count_nonzero(twice[:k]))
            injected.append(Injected("duplicated", at, at + 1))
    if settings.jitter > 0:
        t = out.time
        jittered = t + np.clip(settings.jitter * rng.normal(size=len(t)), -0.45 * step, 0.45 * step)
        # a copy is the same sample written twice: its timestamp is its original's, jitter and all
        for k in np.flatnonzero(copies):
            jittered[k] = jittered[k - 1]
        out.time = jittered
        injected.append(Injected("jitter", 0, len(t) - 1, (), settings.jitter))

    rows = len(source)
    t = out.time
    valued = [v for v in NOMINAL_SIGNALS + MEASURED_SIGNALS if out.has_joints(v)]
    n = out.n_joints if valued else 0
    if settings.glitches > 0 and n:
        candidates = _glitch_candidates(out, settings.glitch_at)
        allowed = [j - 1 for j in settings.glitch_joints] or list(range(n))
        for _ in range(settings.glitches):
            at = int(candidates[rng.integers(len(candidates))])
            joint = int(allowed[rng.integers(len(allowed))])
            size = settings.glitch_size * (1.0 if rng.uniform() < 0.5 else -1.0)
            # a sample logged twice is one sample: its copy glitches with it
            first = at - 1 if copies[at] else at
            last = at + 1 if at + 1 < rows and copies[at + 1] else at
            for variable in NOMINAL_SIGNALS:
                if out.has_joints(variable) and variable in rated:
                    out[_column(variable, joint)][first:last + 1] += size * np.asarray(rated[variable], float)[joint]
            injected.append(Injected("glitch", first, last, (joint,), size))
    span = int(round(settings.transient_time / step)) if step > 0 else 0
    for kind, size, first in (("start-transient", settings.start_transient, 0),
                              ("stop-transient", settings.stop_transient, max(rows - span, 0))):
        if size > 0 and span > 0 and n:
            length = min(span, rows - first)
            s = (t[first:first + length] - t[first]) / settings.transient_time
            shape = np.where(s < 1.0, (1.0 - s) * np.sin(4 * np.pi * s), 0.0)
            signs = np.where(rng.uniform(size=n) < 0.5, -1.0, 1.0)
            for variable in MEASURED_SIGNALS:
                if out.has_joints(variable) and variable in rated:
                    amplitude = size * signs * np.asarray(rated[variable], float)
                    for j in range(n):
                        out[_column(variable, j)][first:first + length] += shape * amplitude[j]
            injected.append(Injected(kind, first, first + length - 1, tuple(range(n)), size))
    if settings.drift and n:
        assert friction is not None         # refused above: drift without the drives' friction
        hours = float(rng.uniform(0.0, settings.drift_hours)) if settings.drift_hours > 0 else 0.0
        extra = settings.drift * (hours + t / 3600.0)[:, None] * \
            np.asarray(friction(out.joints("joint[k].qd")), float)
        rated_tau = rated.get("joint[k].tau")
        for variable in MEASURED_SIGNALS:
            if not out.has_joints(variable):
                continue
            if variable == "joint[k].tau":
                added = extra
            elif variable in rated and rated_tau is not None:
                added = extra * (np.asarray(rated[variable], float) / np.asarray(rated_tau, float))
            else:
                continue
            for j in range(n):
                out[_column(variable, j)] += added[:, j]
        injected.append(Injected("drift", 0, rows - 1, tuple(range(n)), settings.drift))
    return out, injected, source


# The [artefacts] table of a benchmark spec or a cell file: each field's (lowest, highest, integer?)
NUMBERS = {"glitches": (0, 10_000, True), "glitch_size": (0.0, 100.0, False), "start_transient": (0.0, 100.0, False),
           "stop_transient": (0.0, 100.0, False), "transient_time": (0.0, 600.0, False), "drift": (-10.0, 10.0, False),
           "drift_hours": (0.0, 1e4, False), "rate": (0.1, 10.0, False), "rate_from": (0.0, 1.0, False),
           "rate_probability": (0.0, 1.0, False), "drop": (0.0, 0.5, False), "duplicate": (0.0, 0.5, False),
           "jitter": (0.0, 1.0, False)}
FIELDS = (*NUMBERS, "glitch_at", "glitch_joints")


def read_table(reader: FieldReader, table: dict, section: str, step: float) -> Artefacts:
    """The artefacts of a checked-field reader's [section] table (every field optional, off by
    default); the reader's error names the file, the line and the field of a bad one. step: the
    recording's sampling step, which jitter must stay below half of and a transient must last."""
    reader.unknown(table, section, FIELDS)
    default = Artefacts()
    values = {key: reader.number(table, section, key, getattr(default, key), integer=integer, low=low, high=high)
              for key, (low, high, integer) in NUMBERS.items()}
    values["glitch_at"] = reader.choice(table, section, "glitch_at", GLITCH_PLACES, default.glitch_at)
    values["glitch_joints"] = tuple(reader.numbers(table, section, "glitch_joints", [], least=0, integer=True, low=1))
    if values["jitter"] > step / 2:
        reader.fail(section, "jitter", f"{values['jitter']:g} s is more than half the {step:g} s step")
    if (values["start_transient"] > 0 or values["stop_transient"] > 0) and values["transient_time"] < step:
        reader.fail(section, "transient_time", f"{values['transient_time']:g} s is shorter than one step ({step:g} s): "
                    "the transient would act on no sample")
    if values["glitches"] > 0 and values["glitch_size"] == 0:
        reader.fail(section, "glitch_size", f"is 0 with glitches = {values['glitches']}: give the glitch's size "
                    "(times the joint's rated torque)")
    return Artefacts(**values)
