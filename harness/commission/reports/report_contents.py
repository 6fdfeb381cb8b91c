"""What a report shows of a run (harness.commission.reports.report turns a run's signals into it, report_page
and the figures draw it): the channels, the summary, the events' grace and the calibration's
false-alarm estimate."""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

GRACE = 0.5   # s after an anomaly in which its alarms still count as detections, not false alarms
FORCE = "the task force"     # how the summary names the task force's channel (lever mode 2)
LEVER_FLOOR = 1e-6           # m: a lever no longer than this is no arm at all (a zero lever's rounding), drawn as 0
LOG_SPAN = 100.0             # a cost figure whose positive costs span more than this factor has a log scale


@dataclass(frozen=True)
class FalseAlarmRate:
    """The false alarms a calibration expects, estimated by leaving each run out in turn
    (harness.commission.steps.calibration sets it; thresholds.json keeps it; a report shows it)."""
    samples: float              # fraction of the held-out runs' ready samples with an alarm
    cycles: float               # fraction of the runs with an alarm
    cycles_upper_95: float      # 95 % upper confidence bound of that (Clopper-Pearson)
    method: str = "leave one run out"


@dataclass
class ForceChannel:
    """What a run shows on the task force's channel (lever mode 2: the recording's force.cost,
    force.alarm): its threshold (0: off), highest cost, alarm samples and first alarm."""
    threshold: float
    max_cost: float
    alarm_samples: int
    first_alarm: float | None


@dataclass
class Summary:
    """What a run shows per joint (threshold, highest cost, alarms), on the task force's channel
    where the detector has one, per anomaly (detected, delay, on which channels), and its alarms
    outside every anomaly: false alarms where the run's anomalies are known (scored, even if there
    were none), else just alarms."""
    title: str
    samples: int
    duration: float
    thresholds: np.ndarray
    max_cost: np.ndarray
    alarm_samples: np.ndarray           # per joint
    first_alarm: list                   # per joint: time or None
    anomalies: list = field(default_factory=list)   # dicts: label, start, end, detected, delay, joints, force
    false_alarm_samples: int = 0        # samples with an alarm on any channel outside every anomaly
    false_alarm_times: list = field(default_factory=list)
    force: ForceChannel | None = None   # the task force's channel; None: the detector has none
    scored: bool = True                 # the anomalies are all the run had: an alarm outside them is false
    false_alarm_joints: list = field(default_factory=list)   # 1-based joints alarming outside every anomaly
    false_alarm_force: bool = False     # the task force's channel alarms outside every anomaly

    def text(self) -> str:
        """The summary as the plain-text table of summary.txt."""
        lines = [self.title, f"{self.samples} samples, {self.duration:.2f} s", "",
                 "channel  threshold  max cost  alarm samples  first alarm"]
        rows = [(f"J{k + 1}", th, self.max_cost[k], self.alarm_samples[k], self.first_alarm[k])
                for k, th in enumerate(self.thresholds)]
        if self.force is not None:
            f = self.force
            rows.append(("force", f.threshold, f.max_cost, f.alarm_samples, f.first_alarm))
        for name, th, peak, count, first in rows:
            first = "-" if first is None else f"{first:.3f} s"
            lines.append(f"{name:<7} {('off' if th <= 0 else f'{th:9.3f}'):>10}  {peak:8.3f}  {int(count):13d}  {first}")
        lines.append("")
        for a in self.anomalies:
            if a["detected"]:
                lines.append(f"{a['label']} at {a['start']:.3f} s: detected after {1000 * a['delay']:.0f} ms on "
                             f"{channels_text(a['joints'], a.get('force', False))}")
            else:
                lines.append(f"{a['label']} at {a['start']:.3f} s: NOT detected")
        what = "false alarms" if self.scored else "alarms"
        lines.append(f"{what}: {self.false_alarm_samples} samples"
                     + (f", first at {self.false_alarm_times[0]:.3f} s" if self.false_alarm_times else ""))
        return "\n".join(lines) + "\n"


def channels_text(joints: Sequence[int], force: bool) -> str:
    """The channels an alarm came on, as the summary names them: "joints [1, 3]", "joints [1] and
    the task force", "the task force"."""
    named = ([f"joints {list(joints)}"] if joints else []) + ([FORCE] if force else [])
    return " and ".join(named) or "the detector's alarm"


@dataclass(frozen=True)
class Channel:
    """One channel of the detector as a report shows it: a joint's (its deviation, lever, what was
    matched, cost, threshold, alarms) or the task force's (its estimate as the signal, no lever)."""
    name: str                           # "J1", ..., or "force"
    cost: np.ndarray
    alarm: np.ndarray                   # bool
    threshold: float                    # the constant threshold; <= 0: the channel's alarm is off
    threshold_now: np.ndarray | None = None     # a threshold profile's, at each sample (None: constant)
    signal: np.ndarray | None = None    # what the channel watches: a joint's deviation, the task force's estimate
    lever: np.ndarray | None = None     # m, a joint's equivalent lever length
    matched: np.ndarray | None = None   # what the matcher compared (the scaled deviation or residual)
    match_start: np.ndarray | None = None
    match_end: np.ndarray | None = None

    @property
    def label(self) -> str:
        """How the report names the channel: "J1", or "task force"."""
        return "task force" if self.name == "force" else self.name

    @property
    def on(self) -> bool:
        """Whether the channel's alarm is on (a threshold above 0)."""
        return self.threshold > 0


@dataclass(frozen=True)
class ReportData:
    """Everything a report shows of a run: the time axis, the channels, the events (None: not known,
    a log replayed without events), the signals' units and the calibration's false-alarm estimate."""
    title: str
    time: np.ndarray
    ready: np.ndarray                   # bool: the detector's window is full (its costs mean something)
    any_alarm: np.ndarray               # bool: an alarm on any channel, as the detector raises it
    joints: list[Channel]
    force: Channel | None = None        # the task force's channel (lever mode 2); None: the detector has none
    events: list[tuple[float, float, str]] | None = field(default_factory=list)
    unit: str = "N·m"                   # the deviation's (the measured signal's)
    cost_unit: str = "N"                # a joint's cost's: what its matcher compares
    force_unit: str = "N"               # the task force's estimate and cost
    false_alarms: FalseAlarmRate | None = None    # the thresholds' calibration's estimate, where known

    @property
    def channels(self) -> list[Channel]:
        """The joints' channels, then the task force's where there is one."""
        return self.joints + ([self.force] if self.force is not None else [])


def log_scale(cost: np.ndarray, threshold: float) -> bool:
    """Whether a cost is drawn on a log scale: its positive values (and its threshold) span decades."""
    values = np.concatenate([cost[np.isfinite(cost) & (cost > 0)], [threshold] if threshold > 0 else []])
    return len(values) > 1 and values.max() > LOG_SPAN * values.min()
