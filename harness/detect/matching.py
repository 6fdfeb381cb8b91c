"""mDTW / KA-mDTW subsequence matching and classical DTW in numpy (the detector's twin).

Same equations and tie-breaking as ``fmu_src/kamdtw/matching.c`` (see matching.h): the last-row
minimum takes the smallest column; a cell's predecessor is chosen in the order d(i-1,j-1),
d(i,j-1), d(i-1,j), a later one winning only when strictly smaller.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class Match:
    """The best subsequence match of a window in a reference: its cost and where it lies."""
    cost: float   # min over the last row of d
    start: int    # 0-based reference index where the optimal path leaves the first row
    end: int      # 0-based reference index of the last-row minimum


def _check(a, b, min_len: int = 2) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(a, dtype=float).ravel()
    b = np.asarray(b, dtype=float).ravel()
    if a.size < min_len:
        raise ValueError(f"measurement vector: {a.size} samples, at least {min_len} needed")
    if b.size < min_len:
        raise ValueError(f"reference: {b.size} samples, at least {min_len} needed")
    return a, b


def _row(c: np.ndarray, prev: np.ndarray) -> np.ndarray:
    """One row of eqs. 15/16 at once: d(j) = c(j) + min(prev(j-1), d(j-1), prev(j)).

    The horizontal dependency is resolved by relaxation: start from the diagonal/vertical
    candidates, then let each cell take c(j) + d(j-1) while that is smaller; every pass extends
    the horizontal runs by one cell. Because floating-point addition is monotone,
    c + min(x, y) == min(c + x, c + y) exactly, so the result is bit-identical to the sequential
    recurrence of the C code (a prefix-sum formulation is not: it loses digits on long rows)."""
    d = c.copy()
    d[0] += prev[0]
    d[1:] += np.minimum(prev[:-1], prev[1:])
    while True:
        left = c[1:] + d[:-1]
        better = left < d[1:]
        if not better.any():
            return d
        d[1:][better] = left[better]


def mdtw_matrix(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """The m x n matrix d of eqs. 13-16."""
    a, b = _check(a, b)
    m, n = a.size, b.size
    d = np.empty((m, n))
    here = np.abs(a[0] - b)
    look = np.minimum(np.minimum(np.abs(a[1] - b[1:]), np.abs(a[1] - b[:-1])), np.abs(a[0] - b[1:]))
    d[0, :-1] = here[:-1] + look                              # eq. 13
    d[0, -1] = here[-1] + abs(a[1] - b[-1])                   # eq. 14
    for i in range(1, m):
        d[i] = _row(np.abs(a[i] - b), d[i - 1])
    return d


def backtrack(d: np.ndarray) -> Match:
    """Eqs. 17/18: from the last-row minimum follow the smallest predecessor to the first row."""
    m = d.shape[0]
    end = int(np.argmin(d[-1]))
    i, j = m - 1, end
    while i > 0:
        if j == 0:
            i -= 1
            continue
        bi, bj, best = i - 1, j - 1, d[i - 1, j - 1]
        if d[i, j - 1] < best:
            bi, bj, best = i, j - 1, d[i, j - 1]
        if d[i - 1, j] < best:
            bi, bj = i - 1, j
        i, j = bi, bj
    return Match(float(d[-1, end]), int(j), end)


def mdtw(a: ArrayLike, b: ArrayLike) -> Match:
    """Match measurement vector a (oldest first) against the best subsequence of reference b."""
    return backtrack(mdtw_matrix(a, b))


def scale(deviation: ArrayLike, lever: ArrayLike, lever_min: float = 1e-3, mode: str = "clamp") -> np.ndarray:
    """What KA-mDTW matches of each deviation sample, by the detector's ``lever.mode`` (a word of
    harness.fmi.detector_settings.LEVER_MODES): "clamp" deviation / max(lever, lever_min) (the
    paper's scaling); "regularized" deviation lever / (lever^2 + lever_min^2), smooth through zero
    levers; "residual" the residual deviation - s F, where lever holds the SIGNED levers s and F is
    the task force fitted over the joints (``task_force``). The one place in Python that computes
    the scaled values (harness.detect.matched and the numpy twin take them from here)."""
    if not lever_min > 0:
        raise ValueError(f"lever_min = {lever_min}: must be > 0")
    d, lever = np.asarray(deviation, dtype=float), np.asarray(lever, dtype=float)
    if mode == "clamp":
        return d / np.maximum(np.abs(lever), lever_min)
    if mode == "regularized":
        l = np.abs(lever)
        return d * l / (l * l + lever_min * lever_min)
    if mode == "residual":
        return d - lever * task_force(d, lever, lever_min)[..., None]
    raise ValueError(f"lever mode {mode!r}: clamp, regularized or residual")


def task_force(deviation: ArrayLike, signed_lever: ArrayLike, lever_min: float = 1e-3) -> np.ndarray:
    """The force along the task direction that best explains all joints' deviations at once,
    sum s_k d_k / sum s_k^2 per sample (0 where the levers' root sum of squares is below lever_min)."""
    d, s = np.atleast_1d(np.asarray(deviation, float)), np.atleast_1d(np.asarray(signed_lever, float))
    fit, norm = np.sum(s * d, axis=-1), np.sum(s * s, axis=-1)
    return np.where(norm > lever_min * lever_min, fit / np.where(norm > 0, norm, 1.0), 0.0)


def force_projection(deviation: ArrayLike, signed_lever: ArrayLike, lever_min: float = 1e-3) -> np.ndarray:
    """The task force's projection on the levers, sum s_k d_k / |s| per sample: the deviations'
    component along the levers, in their unit (never more than |d|; 0 where |s| is below lever_min)."""
    d, s = np.atleast_1d(np.asarray(deviation, float)), np.atleast_1d(np.asarray(signed_lever, float))
    fit, norm = np.sum(s * d, axis=-1), np.sum(s * s, axis=-1)
    return np.where(norm > lever_min * lever_min, fit / np.sqrt(np.where(norm > 0, norm, 1.0)), 0.0)


def lever_weight(signed_lever: ArrayLike, lever_scale: float) -> np.ndarray:
    """The force channel's weight of each sample, |s|^2 / (|s|^2 + L^2) (force.leverScale L > 0; 1 for
    L = 0): near 1 where the levers pin the task force down, going to 0 where every lever vanishes."""
    s = np.atleast_1d(np.asarray(signed_lever, float))
    norm = np.sum(s * s, axis=-1)
    if not lever_scale > 0:
        return np.ones_like(norm)
    return norm / (norm + lever_scale * lever_scale)


def median_of_three(deviation: ArrayLike) -> np.ndarray:
    """Each sample's median with the two samples before it, samples (N, n) or (N,) in time order,
    the first standing in for the ones before it (deviation.filter "median3", as the detector does
    from its first sample on: despike.h)."""
    x = np.asarray(deviation, float)
    if len(x) == 0:
        return x.copy()
    padded = np.concatenate([x[:1], x[:1], x])
    return np.median(np.stack([padded[:-2], padded[1:-1], padded[2:]]), axis=0)


class MedianOfThree:
    """median_of_three one sample at a time: push gives the median of a sample and the two before it."""

    def __init__(self) -> None:
        self._held: list[np.ndarray] = []

    def push(self, sample: ArrayLike) -> np.ndarray:
        """The median of sample (n,) and the two samples pushed before it (the first for missing ones)."""
        now = np.asarray(sample, float)
        last = self._held[-1] if self._held else now
        earlier = self._held[-2] if len(self._held) >= 2 else last
        self._held = [*self._held, now][-2:]
        return np.median(np.stack([earlier, last, now]), axis=0)


def sample_before(samples: ArrayLike) -> np.ndarray:
    """Each sample (N, n) or (N,) replaced by the one before it, the first standing in for the one
    before it: the motion the levers take with deviation.filter "median3", whose output belongs to
    the sample before the newest (despike.h's motion delay)."""
    x = np.asarray(samples, float)
    return np.concatenate([x[:1], x[:-1]]) if len(x) else x.copy()


class MotionDelay:
    """sample_before one sample at a time: push gives the sample pushed before (the first: itself)."""

    def __init__(self) -> None:
        self._held: np.ndarray | None = None

    def push(self, sample: ArrayLike) -> np.ndarray:
        """The sample pushed before this one (n,), or this one while none was."""
        now = np.array(sample, float)
        before, self._held = (now if self._held is None else self._held), now
        return before


def ka_mdtw(a: ArrayLike, lever_a: ArrayLike, b: ArrayLike, lever_b: ArrayLike, lever_min: float = 1e-3) -> Match:
    """KA-mDTW (eqs. 19-24): mDTW of the lever-scaled measurement against the lever-scaled reference."""
    return mdtw(scale(a, lever_a, lever_min), scale(b, lever_b, lever_min))


def dtw(a: ArrayLike, b: ArrayLike) -> float:
    """Classical DTW cost with absolute differences, d(1,1) to d(m,n)."""
    a, b = _check(a, b, min_len=1)
    prev = np.cumsum(np.abs(a[0] - b))
    for i in range(1, a.size):
        c = np.abs(a[i] - b)
        row = _row(c, prev)
        prev = row
    return float(prev[-1])
