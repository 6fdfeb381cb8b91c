"""Long recordings on a screen: a report's page shows an hour of samples (450 000 at 125 Hz) as a
few thousand points per signal, each point a bucket's extreme, so that the browser draws it in a
moment and a spike or an alarm shorter than a bucket still shows. For display only: every score
and summary is taken on every sample.

A DisplayGrid cuts the samples into consecutive buckets: BUCKETS of them evenly over the whole
recording (a screen's width a few times over), and around each event and alarm onset every sample
a bucket of its own (DETAIL_SECONDS either side, DETAIL_SAMPLES in all), so that zooming into what
matters shows every sample. A bucket of one sample is one display point; a longer one is two, at its
first and last sample's times, holding its lowest and highest value in the order they came (the
min/max envelope: the curve's outline at the bucket's width)."""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

BUCKETS = 5000              # even buckets over the whole recording (a 2000-pixel screen 2.5 times over)
DETAIL_SECONDS = 2.0        # every sample shown this long before and after an event or an alarm onset
DETAIL_SAMPLES = 40_000     # at most this many samples shown one by one, the events' first, then the alarms'


@dataclass(frozen=True)
class DisplayGrid:
    """The buckets a recording is shown in (see the module's notes) and the display points' times."""
    starts: np.ndarray          # each bucket's first sample
    sizes: np.ndarray           # its number of samples
    x: np.ndarray               # the display points' times: one for a bucket of one sample, else two

    @property
    def samples(self) -> int:
        """The number of samples the grid covers."""
        return int(self.sizes.sum())


def _spans(time: np.ndarray, spans: Sequence[tuple[float, float]], limit: int) -> list[tuple[int, int]]:
    """The sample ranges [i, j) of the given time spans, taken in order until limit samples."""
    out, total = [], 0
    for start, end in spans:
        i, j = np.searchsorted(time, start - DETAIL_SECONDS), np.searchsorted(time, end + DETAIL_SECONDS, "right")
        if j > i and total + (j - i) <= limit:
            out.append((int(i), int(j)))
            total += j - i
    return out


def onsets(flags: ArrayLike) -> np.ndarray:
    """The indices where a flag (an alarm) turns on."""
    flags = np.asarray(flags, bool)
    return np.flatnonzero(flags & ~np.concatenate([[False], flags[:-1]]))


def display_grid(time: ArrayLike, detail: Sequence[tuple[float, float]] = (), buckets: int = BUCKETS,
                 detail_samples: int = DETAIL_SAMPLES) -> DisplayGrid:
    """The buckets to show samples at these times in: buckets even ones, and every sample within
    DETAIL_SECONDS of each (start, end) span of detail (in its order, until detail_samples) one
    of its own. A recording of at most 2 × buckets samples is shown whole, sample by sample."""
    time = np.asarray(time, float)
    n = len(time)
    first = np.zeros(n, bool)
    if n <= 2 * buckets:
        first[:] = True
    else:
        first[np.linspace(0, n, buckets + 1).astype(int)[:-1]] = True
        for i, j in _spans(time, detail, detail_samples):
            first[i:j] = True
            if j < n:
                first[j] = True
    starts = np.flatnonzero(first)
    sizes = np.diff(np.append(starts, n))
    ends = starts + sizes - 1
    x = np.column_stack([time[starts], time[ends]])
    return DisplayGrid(starts, sizes, x[_two(sizes)])


def _two(sizes: np.ndarray) -> np.ndarray:
    """The mask over the (bucket, first or last) pairs that are display points: both for a bucket
    of two samples or more, the first alone for a bucket of one."""
    keep = np.ones((len(sizes), 2), bool)
    keep[:, 1] = sizes > 1
    return keep


def _first_at(hit: np.ndarray, bucket_of: np.ndarray, buckets: int) -> np.ndarray:
    """Per bucket, the first sample where hit is true (-1 where there is none)."""
    where = np.full(buckets, -1)
    idx = np.flatnonzero(hit)
    found, first = np.unique(bucket_of[idx], return_index=True)
    where[found] = idx[first]
    return where


def envelope(values: ArrayLike, grid: DisplayGrid) -> np.ndarray:
    """A signal at the grid's display points: each bucket's lowest and highest value in the order
    they came (a bucket of one sample: its value). NaN where a bucket has no finite value."""
    v = np.asarray(values, float)
    if len(v) != grid.samples:
        raise ValueError(f"{len(v)} values for a display grid of {grid.samples} samples")
    if len(grid.starts) == len(v):
        return v.copy()
    finite = np.isfinite(v)
    low, high = np.where(finite, v, np.inf), np.where(finite, v, -np.inf)
    lo, hi = np.minimum.reduceat(low, grid.starts), np.maximum.reduceat(high, grid.starts)
    bucket_of = np.repeat(np.arange(len(grid.starts)), grid.sizes)
    at_lo = _first_at(low == lo[bucket_of], bucket_of, len(lo))
    at_hi = _first_at(high == hi[bucket_of], bucket_of, len(hi))
    lo_first = at_lo <= at_hi
    pair = np.column_stack([np.where(lo_first, lo, hi), np.where(lo_first, hi, lo)])
    pair[~np.isfinite(pair)] = np.nan          # a bucket without a finite value
    return pair[_two(grid.sizes)]


def marks(flags: ArrayLike, values: ArrayLike, grid: DisplayGrid) -> tuple[np.ndarray, np.ndarray]:
    """Where a flag (an alarm) is on, one mark per bucket: the time index and value of the bucket's
    highest flagged value (as indices into the samples and the values there)."""
    flags = np.asarray(flags, bool)
    v = np.asarray(values, float)
    if len(grid.starts) == len(v):
        idx = np.flatnonzero(flags)
        return idx, v[idx]
    flagged = np.where(flags & np.isfinite(v), v, -np.inf)
    hi = np.maximum.reduceat(flagged, grid.starts)
    bucket_of = np.repeat(np.arange(len(grid.starts)), grid.sizes)
    at = _first_at(flags & (flagged == hi[bucket_of]), bucket_of, len(hi))
    at = at[(at >= 0) & np.isfinite(hi)]
    return at, v[at]
