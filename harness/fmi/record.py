"""A run's record: one row per communication step, the step's time and every recorded variable
under the name the FMUs give it (modelDescription/*.toml): ``joint[2].cost``, ``force.cost``,
``alarm`` (the detector's any-channel alarm), ``joint[1].q`` ... A column the harness computes
itself, which no FMU has, is named with the ``harness.`` prefix (``harness.fmuTime``,
``harness.line``, ``harness.joint[k].thresholdNow``).

The co-simulation master (harness.sim.cosim) and the detector's runner (harness.detect.twin) both
return one; monitor, replay, the reports, calibration and the detection benchmark read it, and
recording.csv is written from it (harness.commission.logs.recording.write_recording) with the columns
of RUN_COLUMNS, the same after every command.
"""
from __future__ import annotations

import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .variables import DETECTOR

HARNESS = "harness."            # the prefix of a column the harness computes
JOINT = "joint[k]."             # a per-joint variable's name, as the variable tables write it
FMU_TIME = "harness.fmuTime"    # the FMUs' communication point after the step (a replayed log's own time is `time`)
LOG_LINE = "harness.line"       # the line of the replayed log the sample was read from
THRESHOLD_NOW = "harness.joint[k].thresholdNow"   # a joint's threshold in force at the sample (a threshold profile's)
FORCE_THRESHOLD_NOW = "harness.force.thresholdNow"  # the task force channel's, likewise

# What a run of the cell records, in recording.csv's order after `time`: the detector's inputs
# (the robot's outputs it is given, its nominal torque as given), the robot's other signals, every
# output of the detector, and the harness's clock and log line. A run that has no value of one
# (a replayed log holds no motor current) writes it as nan.
RUN_JOINT_VARIABLES = (*DETECTOR.joint_input, "current", "qRef", *DETECTOR.joint_output)
RUN_VARIABLES = (*DETECTOR.output, FMU_TIME, LOG_LINE)

_JOINT_NAME = re.compile(r"(harness\.)?joint\[(\d+)\]\.(.+)")


def joint_names(variable: str, n: int) -> list[str]:
    """The columns of a per-joint variable named as the variable tables name it (``joint[k].cost``,
    ``harness.joint[k].thresholdNow``) for joints 1..n: ``joint[1].cost``, ..., ``joint[n].cost``."""
    if "joint[k]." not in variable:
        raise KeyError(f"{variable!r} is not a per-joint variable's name (joint[k].NAME)")
    return [variable.replace("joint[k].", f"joint[{k}].", 1) for k in range(1, n + 1)]


def run_columns(n: int) -> list[str]:
    """The columns of a run of n joints after `time`, in recording.csv's order (RUN_JOINT_VARIABLES
    joint by joint for each variable, then RUN_VARIABLES)."""
    return [name for v in RUN_JOINT_VARIABLES for name in joint_names(JOINT + v, n)] + list(RUN_VARIABLES)


@dataclass
class RunRecord:
    """One run: ``time`` (N,) s and columns (N,) by variable name, in the order they were recorded,
    and the FMUs' log messages. ``record["force.cost"]`` is a column (``record["time"]`` the
    times); ``record.joints("joint[k].cost")`` a per-joint variable's columns as an (N, n) matrix."""
    time: np.ndarray
    columns: dict[str, np.ndarray] = field(default_factory=dict)
    messages: list = field(default_factory=list)

    def __post_init__(self):
        self.time = np.asarray(self.time, float)
        for name, values in self.columns.items():
            self._check(name, values)

    def _check(self, name: str, values: np.ndarray) -> None:
        if np.ndim(values) != 1 or len(values) != len(self.time):
            raise ValueError(f"RunRecord column {name!r}: shape {np.shape(values)}, the record has "
                             f"{len(self.time)} samples (one value per sample)")

    @classmethod
    def of(cls, time: ArrayLike, joints: Mapping[str, ArrayLike] | None = None,
           columns: Mapping[str, ArrayLike] | None = None, messages: Sequence = ()) -> RunRecord:
        """A record from per-joint matrices (N, n) by variable name (``{"joint[k].cost": ...}``) and
        single columns (N,) by name."""
        record = cls(np.asarray(time, float), {}, list(messages))
        for variable, matrix in (joints or {}).items():
            record.set_joints(variable, matrix)
        for name, values in (columns or {}).items():
            record[name] = values
        return record

    # -- columns
    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time":
            return self.time
        try:
            return self.columns[name]
        except KeyError:
            raise KeyError(f"the run recorded no {name!r}") from None

    def __setitem__(self, name: str, values: ArrayLike) -> None:
        values = np.asarray(values)
        self._check(name, values)
        self.columns[name] = values

    def __contains__(self, name: object) -> bool:
        return name == "time" or name in self.columns

    def __iter__(self) -> Iterator[str]:
        return iter(self.columns)

    def get(self, name: str, default: np.ndarray | None = None) -> np.ndarray | None:
        """A column, or default where the run recorded none of that name."""
        return self[name] if name in self else default

    @property
    def names(self) -> list[str]:
        """The columns' names in the order they were recorded (``time`` not among them)."""
        return list(self.columns)

    @property
    def n_samples(self) -> int:
        """How many samples (communication steps) the run recorded."""
        return len(self.time)

    @property
    def n_joints(self) -> int:
        """The highest joint any column is of (0: no per-joint column)."""
        return max((int(m.group(2)) for m in map(_JOINT_NAME.fullmatch, self.columns) if m), default=0)

    # -- per-joint variables
    def has_joints(self, variable: str) -> bool:
        """Whether every joint's column of a per-joint variable (``joint[k].qd``) was recorded."""
        n = self.n_joints
        return n > 0 and all(name in self.columns for name in joint_names(variable, n))

    def joints(self, variable: str) -> np.ndarray:
        """A per-joint variable's columns, joints 1..n, as an (N, n) matrix: ``joints("joint[k].cost")``."""
        names = joint_names(variable, self.n_joints)
        missing = [name for name in names if name not in self.columns]
        if missing or not names:
            raise KeyError(f"the run recorded no {variable!r}" + (f" (no {', '.join(missing)})" if missing else ""))
        return np.column_stack([self.columns[name] for name in names])

    def set_joints(self, variable: str, matrix: ArrayLike) -> None:
        """Set a per-joint variable's columns from an (N, n) matrix, one column per joint."""
        matrix = np.asarray(matrix)
        if matrix.ndim != 2:
            raise ValueError(f"RunRecord {variable!r}: a per-joint variable takes an (N, n) matrix, got shape "
                             f"{matrix.shape}")
        for name, column in zip(joint_names(variable, matrix.shape[1]), matrix.T):
            self[name] = column

    # -- whole records
    def rows(self, index: ArrayLike) -> RunRecord:
        """The record at the given sample indices (or mask), every column with it."""
        return RunRecord(self.time[index], {name: values[index] for name, values in self.columns.items()},
                         list(self.messages))

    def copy(self) -> RunRecord:
        """A record of its own: every column copied."""
        return RunRecord(self.time.copy(), {name: values.copy() for name, values in self.columns.items()},
                         list(self.messages))

    def without(self, *variables: str) -> RunRecord:
        """The record without the named columns (a per-joint variable's name, ``joint[k].qd``, drops
        each joint's)."""
        dropped = {name for v in variables for name in (joint_names(v, self.n_joints) if JOINT in v else [v])}
        return RunRecord(self.time, {k: v for k, v in self.columns.items() if k not in dropped}, list(self.messages))
