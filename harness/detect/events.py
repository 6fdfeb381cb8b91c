"""Alarms against known events: which samples an event explains, the one rule of the run reports
(harness.commission.reports.report) and the detection benchmark (harness.benchmarks.detection)."""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def within_event(at: ArrayLike, start: float, end: float, grace: float = 0.0) -> np.ndarray:
    """Which samples, at times (or sample indices) `at`, an event from start to end explains: from
    its start to grace after its end, both included. An alarm there detects the event (an alarm at
    the very sample it starts, with a delay of 0); an alarm outside every event is a false alarm.
    The grace is there because the detector's window still holds the event after it ends."""
    at = np.asarray(at)
    return (at >= start) & (at <= end + grace)


def first_detection(alarm: ArrayLike, at: ArrayLike, start: float, end: float, grace: float = 0.0) -> int | None:
    """The index of the first alarm sample within the event (within_event), None if it has none."""
    hits = np.flatnonzero(np.asarray(alarm, bool) & within_event(at, start, end, grace))
    return int(hits[0]) if len(hits) else None
