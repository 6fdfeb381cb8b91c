"""Threshold profiles: a joint's threshold that depends on where along the reference the window
matched (the matched section's end, ``matchEnd``, tells the task phase).

A profile file is a small CSV, read by the KaMdtwDetector FMU (parameter ``thresholdProfileFile``)
and by ``read_profile`` here, which refuse the same files with the same messages (the format is
defined at the top of fmu_src/kamdtw/threshold_profile.h):

    # kamdtw threshold profile: 3 bins, 6 joints, force channel
    from_index,threshold_J1,threshold_J2,threshold_J3,threshold_J4,threshold_J5,threshold_J6,threshold_F
    0,0.8,1.2,...
    40,...

Each row holds from its ``from_index`` (reference samples, the first row's 0, increasing) to the
next row's; the last row to the end of the reference. The force column is optional.

``calibrate_profile`` builds one from nominal runs' (cost, matchEnd) samples, ``profile_limits``
gives the threshold in force at each sample, as the FMU applies it.
"""
from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ..fmi.files import write_atomic
from ..fmi.text import finite_decimal
from .reference import csv_fields

MAX_ROWS = 1_000_000          # the FMU's limit (KAMDTW_PROFILE_MAX_ROWS), the reference's sample limit
MAX_FILE_BYTES = 1 << 28      # the FMU's (threshold_profile.c)


class ProfileFormatError(ValueError):
    """A threshold profile file is malformed; the message names the file, line and column."""


@dataclass(frozen=True)
class ThresholdProfile:
    """Thresholds per bin of the reference: bin b holds for matchEnd in [starts[b], starts[b + 1])."""
    starts: np.ndarray            # (B,) int, starts[0] == 0, increasing
    joints: np.ndarray            # (B, n) thresholds of the joints
    force: np.ndarray | None      # (B,) the task force channel's, or None (the constant force.threshold)

    def at(self, end: ArrayLike) -> np.ndarray:
        """The bin of each matched end (index into starts; ends below 0 get bin 0)."""
        return np.maximum(np.searchsorted(self.starts, np.asarray(end), side="right") - 1, 0)


def profile_header(n_joints: int, force: bool) -> list[str]:
    """The column names of a profile file: from_index, threshold_J1..threshold_Jn[, threshold_F]."""
    return ["from_index"] + [f"threshold_J{k + 1}" for k in range(n_joints)] + (["threshold_F"] if force else [])


def write_profile(path: os.PathLike | str, profile: ThresholdProfile) -> Path:
    """Write a profile file, whole or not at all; values with 17 significant digits (read back exactly)."""
    n = profile.joints.shape[1]
    force = profile.force is not None
    values = np.column_stack([profile.joints] + ([profile.force] if force else []))
    if not np.all(np.isfinite(values)) or np.any(values < 0):
        raise ValueError("profile thresholds must be finite and >= 0")
    lines = [f"# kamdtw threshold profile: {len(profile.starts)} bins, {n} joints{', force channel' if force else ''}",
             ",".join(profile_header(n, force))]
    lines += [",".join([str(int(s))] + [repr(float(v)) for v in row]) for s, row in zip(profile.starts, values)]
    return write_atomic(Path(path), "\n".join(lines) + "\n")


def read_profile(path: os.PathLike | str, n_joints: int) -> ThresholdProfile:
    """Read a profile file for a detector of n_joints joints; refuses what the FMU refuses, with the
    same messages (ProfileFormatError naming the file, line and column)."""
    path = Path(path)
    where = f"threshold profile file '{path}'"
    lines = csv_fields(path, where, ProfileFormatError, MAX_FILE_BYTES)
    names, rows = None, []
    for line_no, fields in lines:
        if names is None:
            for force in (False, True):
                if fields == profile_header(n_joints, force):
                    names = fields
            if names is None:
                raise ProfileFormatError(f"{where} line {line_no}: the header must be from_index,threshold_J1.."
                                         f"threshold_J{n_joints}[,threshold_F] for nJoints = {n_joints}")
            continue
        if len(rows) >= MAX_ROWS:
            raise ProfileFormatError(f"{where} line {line_no}: more than {MAX_ROWS} rows (the limit)")
        if len(fields) != len(names):
            raise ProfileFormatError(f"{where} line {line_no}: {len(fields)} value{'' if len(fields) == 1 else 's'}, "
                                     f"expected {len(names)}")
        row = []
        for col, (name, field) in enumerate(zip(names, fields), 1):
            at = f"{where} line {line_no}, column {col} ({name})"
            value, why = finite_decimal(field)
            if why is not None:
                raise ProfileFormatError(f"{at}: '{field[:40]}' is {why}")
            if value < 0:
                raise ProfileFormatError(f"{at}: {field[:40]} is negative (thresholds and indices are >= 0)")
            if col == 1:
                if value != math.floor(value) or value > MAX_ROWS:
                    raise ProfileFormatError(f"{at}: '{field[:40]}' is not a whole reference index 0..{MAX_ROWS}")
                previous = rows[-1][0] if rows else None
                if previous is None and value != 0:
                    raise ProfileFormatError(f"{at}: the first row must start at index 0, not {field[:40]}")
                if previous is not None and value <= previous:
                    raise ProfileFormatError(f"{at}: {field[:40]} does not follow {int(previous)} (from_index must increase)")
            row.append(value)
        rows.append(row)
    if names is None:
        raise ProfileFormatError(f"{where} is empty: no header line from_index,threshold_J1..threshold_J{n_joints}")
    if not rows:
        raise ProfileFormatError(f"{where} has a header and no row: a profile needs at least one")
    data = np.array(rows, float)
    force_column = data[:, 1 + n_joints] if len(names) == n_joints + 2 else None
    return ThresholdProfile(data[:, 0].astype(int), data[:, 1:1 + n_joints], force_column)


def profile_limits(profile: ThresholdProfile, end: ArrayLike, force_end: ArrayLike | None = None) -> np.ndarray:
    """The thresholds in force at each sample, as the FMU applies them: (N, n) from the joints'
    matched ends (N, n), and a last column from force_end (N,) when the profile has a force channel."""
    end = np.atleast_2d(np.asarray(end, int))
    limits = np.take_along_axis(profile.joints, profile.at(end), axis=0)
    if profile.force is not None and force_end is not None:
        limits = np.column_stack([limits, profile.force[profile.at(np.asarray(force_end, int))]])
    return limits


def bin_peaks(cost: ArrayLike, end: ArrayLike, ready: ArrayLike, reference_length: int) -> np.ndarray:
    """The highest ready cost per reference index, per channel: (reference_length, channels) from
    cost (N, channels) and each channel's matched end (N, channels); 0 where none was seen."""
    cost, end = np.atleast_2d(np.asarray(cost, float)), np.atleast_2d(np.asarray(end, int))
    ready = np.asarray(ready, bool)
    peaks = np.zeros((reference_length, cost.shape[1]))
    for c in range(cost.shape[1]):
        np.maximum.at(peaks[:, c], np.clip(end[ready, c], 0, reference_length - 1), cost[ready, c])
    return peaks


def calibrate_profile(peaks: ArrayLike | Sequence[np.ndarray], margin: float, bin_width: int, spread: int,
                      floor: float) -> np.ndarray:
    """Per-bin thresholds (B, channels) from per-index peaks (reference_length, channels), or a list
    of them (one per run, their maximum taken): the peak of each bin of bin_width samples, the
    highest of its neighbours within spread samples (matchEnd shifts with timing), times margin,
    and at least floor times the channel's global threshold (margin x its highest peak), so that a
    bin seen rarely is not near zero."""
    peaks = np.asarray(peaks, float)
    if peaks.ndim == 3:
        peaks = peaks.max(axis=0)
    from scipy.ndimage import maximum_filter1d
    length, channels = peaks.shape
    # the highest peak within spread samples either side ("nearest" repeats the edge, which is in reach)
    spread_peaks = maximum_filter1d(peaks, size=2 * spread + 1, axis=0, mode="nearest")
    starts = np.arange(0, length, bin_width)
    per_bin = np.array([spread_peaks[s:s + bin_width].max(axis=0) for s in starts]).reshape(len(starts), channels)
    return np.maximum(margin * per_bin, floor * margin * peaks.max(axis=0))


def bin_starts(reference_length: int, bin_width: int) -> np.ndarray:
    """The from_index of each bin of calibrate_profile."""
    return np.arange(0, reference_length, bin_width)
