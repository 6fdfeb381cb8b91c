"""What the user sees after a run: which joints alarmed, when, the detection delay after each
injected anomaly, matched reference sections and costs, as text and as figures like the paper's
(deviation and lever length over time; reference against window before and after scaling, the
matched section highlighted), written as PNG files and one self-contained HTML page: a verdict
first, then every channel on one zoomable time axis (report_page).

Everything a report shows of a run comes through one adapter, report_data, which turns the
signals a run gives (the detector's outputs by short name: time, deviation, lever, cost, alarm,
...) into a ReportData: the time axis, one Channel per joint and the task force's, the events,
units and the calibration's false-alarm bound. The summary, the figures and the page read only that."""
from __future__ import annotations

import io
import os
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .. import _palette as palette
from ..detect.events import first_detection, within_event
from . import decimate
from ..fmi.record import FORCE_THRESHOLD_NOW, THRESHOLD_NOW, RunRecord
from .files import write_atomic
from .recording_layout import same_unit

if TYPE_CHECKING:
    from .workflow import FalseAlarmRate

GRACE = 0.5   # s after an anomaly in which its alarms still count as detections, not false alarms
# the files write_report writes (match.png where the run has ready samples)
REPORT_FILES = ("summary.txt", "report.html", "signals.png", "cost.png", "match.png")
FORCE = "the task force"     # how the summary names the task force's channel (lever mode 2)
LEVER_FLOOR = 1e-6           # m: a lever no longer than this is no arm at all (a zero lever's rounding), drawn as 0
LOG_SPAN = 100.0             # a cost figure whose positive costs span more than this factor has a log scale
PNG_BUCKETS = 1500           # a PNG figure (1100 pixels wide) draws a long run's signals as this many buckets' envelope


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


# ------------------------------------------------------------------------------ what a report shows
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


def per_metre(unit: str) -> str:
    """A signal's unit divided by metres: a torque's (N·m) gives N; another's (A) A/m."""
    return "N" if same_unit(unit, "N·m") else f"{unit}/m"


def matched_unit(unit: str, parameters: dict | None) -> str:
    """The unit of what a joint's matcher compares, and so of its cost (a sum of absolute
    differences): the deviation divided by the lever (KA-mDTW with lever.mode 0 or 1), or the
    deviation's own (mDTW, method 1; the residual, lever.mode 2)."""
    parameters = parameters or {}
    if parameters.get("method", 0) == 1 or parameters.get("lever.mode", 0) == 2:
        return unit
    return per_metre(unit)


def report_data(rec: RunRecord, thresholds: ArrayLike | None,
                anomalies: Sequence[tuple[float, float, str]] | None = (), title: str = "kamdtw run",
                force_threshold: float | None = None, unit: str = "N·m", parameters: dict | None = None,
                false_alarms: FalseAlarmRate | None = None) -> ReportData:
    """The report's view of a run: the one place that reads the run's record (by the FMU's variable
    names: joint[k].deviation, lever, scaled, cost, alarm, matchStart, matchEnd, the any-channel
    alarm, ready, force.estimate, force.scaled, force.cost, force.alarm, and the harness's
    thresholds in force, harness.joint[k].thresholdNow and harness.force.thresholdNow).
    thresholds: the joints' (None: all off); anomalies: the (start, end, label) intervals where
    anomalies act (None: not known); force_threshold: the task force channel's (None: the detector
    has none); unit: the deviation's; parameters: the detector's (method and lever.mode say what its
    costs are in); false_alarms: the thresholds' calibrated estimate (workflow.FalseAlarmRate), where known."""
    t = np.asarray(rec["time"], float)
    cost = np.asarray(rec.joints("joint[k].cost"), float)
    n = cost.shape[1]
    alarm = np.asarray(rec.joints("joint[k].alarm"), bool)
    thresholds = np.zeros(n) if thresholds is None else np.asarray(thresholds, float)

    def column(variable: str, k: int) -> np.ndarray | None:
        return rec.joints(variable)[:, k] if rec.has_joints(variable) else None

    def scalar(name: str) -> np.ndarray | None:
        values = rec.get(name)
        return None if values is None else np.asarray(values, float)
    joints = [Channel(f"J{k + 1}", cost[:, k], alarm[:, k], float(thresholds[k]), column(THRESHOLD_NOW, k),
                      column("joint[k].deviation", k), column("joint[k].lever", k), column("joint[k].scaled", k),
                      column("joint[k].matchStart", k), column("joint[k].matchEnd", k)) for k in range(n)]
    force = None
    any_alarm = alarm.any(axis=1) | np.asarray(rec.get("alarm", np.zeros(len(t))), bool)
    if force_threshold is not None:
        force_alarm = np.asarray(rec["force.alarm"], bool)
        any_alarm = any_alarm | force_alarm
        force = Channel("force", np.asarray(rec["force.cost"], float), force_alarm, float(force_threshold),
                        scalar(FORCE_THRESHOLD_NOW), scalar("force.estimate"), matched=scalar("force.scaled"),
                        match_start=scalar("force.matchStart"), match_end=scalar("force.matchEnd"))
    return ReportData(title, t, np.asarray(rec["ready"], bool), any_alarm, joints, force,
                      None if anomalies is None else [(float(a), float(b), str(c)) for a, b, c in anomalies],
                      unit, matched_unit(unit, parameters), per_metre(unit), false_alarms)


def summary_of(data: ReportData) -> Summary:
    """The summary of a run against its thresholds and events: an alarm inside an event (from its
    start, up to GRACE s after its end: detect.events.within_event) detects it, any other is a
    false alarm; without events (data.events None) alarms are just alarms."""
    scored = data.events is not None
    t = data.time
    alarm = np.column_stack([c.alarm for c in data.joints])
    force_alarm = data.force.alarm if data.force is not None else np.zeros(len(t), bool)
    any_alarm = data.any_alarm
    n = len(data.joints)
    first = [float(t[np.flatnonzero(alarm[:, k])[0]]) if alarm[:, k].any() else None for k in range(n)]
    explained = np.zeros(len(t), bool)
    found = []
    for start, end, label in data.events or ():
        explained |= within_event(t, start, end, GRACE)
        hit = first_detection(any_alarm, t, start, end, GRACE)
        if hit is not None:
            joints = [k + 1 for k in range(n) if alarm[hit, k]]
            found.append({"label": label, "start": start, "end": end, "detected": True,
                          "delay": float(t[hit] - start), "joints": joints, "force": bool(force_alarm[hit])})
        else:
            found.append({"label": label, "start": start, "end": end, "detected": False, "delay": None, "joints": [],
                          "force": False})
    false = any_alarm & ~explained
    force = None
    if data.force is not None:
        f = data.force
        force = ForceChannel(f.threshold, float(f.cost.max()) if len(f.cost) else 0.0, int(f.alarm.sum()),
                             float(t[np.flatnonzero(f.alarm)[0]]) if f.alarm.any() else None)
    # the span the samples cover (a log's clock need not start at zero): one step more than first to last
    duration = float(t[-1] - t[0] + (t[1] - t[0] if len(t) > 1 else 0.0))
    cost = np.column_stack([c.cost for c in data.joints])
    return Summary(data.title, len(t), duration, np.array([c.threshold for c in data.joints]), cost.max(axis=0),
                   alarm.sum(axis=0), first, found, int(false.sum()), [float(x) for x in t[false][:5]], force, scored,
                   [k + 1 for k in range(n) if (alarm[:, k] & false).any()], bool((force_alarm & false).any()))


def summarize(rec: RunRecord, thresholds: ArrayLike | None,
              anomalies: Sequence[tuple[float, float, str]] | None = (), title: str = "kamdtw run",
              force_threshold: float | None = None) -> Summary:
    """The summary of a run's signals against its thresholds and the (start, end, label) intervals where
    anomalies act (summary_of; the arguments as for report_data). anomalies None: the run's are not
    known (a log replayed without events), and its alarms are just alarms."""
    return summary_of(report_data(rec, thresholds, anomalies, title, force_threshold))


@dataclass(frozen=True)
class ReportFiles:
    """What write_report wrote, and the summary it wrote."""
    summary: Path                       # summary.txt
    html: Path                          # report.html, self-contained
    figures: dict                       # PNG paths by file name
    summary_data: Summary

    def moved_to(self, folder: os.PathLike | str) -> ReportFiles:
        """The same files in another folder (where the folder they were written in was moved)."""
        folder = Path(folder)
        return replace(self, summary=folder / self.summary.name, html=folder / self.html.name,
                       figures={name: folder / Path(path).name for name, path in self.figures.items()})


# --------------------------------------------------------------------------------------- PNG figures
def _figure(rows: int, cols: int, figsize, layout: str | None = "constrained", **kw):
    """A figure and its axes from matplotlib's object API: no pyplot, so the caller's backend,
    current figure and figure list stay as they were (and nothing needs closing)."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=figsize, layout=layout)
    return fig, fig.subplots(rows, cols, **kw)


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return buf.getvalue()


def _shade(ax, events):
    for start, end, _label in events or ():
        ax.axvspan(start, end, color=palette.ANOMALY, alpha=0.15, lw=0)


def _anomaly_handle(events):
    from matplotlib.patches import Patch
    labels = sorted({label for _, _, label in events or ()})
    if not labels:
        return []
    return [Patch(color=palette.ANOMALY, alpha=0.15, lw=0, label="anomaly: " + ", ".join(labels)
                  if len(labels) <= 2 else f"anomalies ({len(labels)})")]


def _figure_legend(fig, handles, title: str) -> None:
    """One legend for the whole figure, above its panels under the figure's title: it covers no
    data, and every panel's lines are in it."""
    fig.legend(handles=handles, loc="outside upper center", ncol=min(len(handles), 5), fontsize=8, frameon=False,
               title=title, title_fontsize=11)


def _at_least(ax, values: np.ndarray, span: float) -> None:
    """An axis spanning at least span: a flat signal is drawn flat, not blown up to fill the axis
    with its rounding noise."""
    values = values[np.isfinite(values)]
    if len(values) and values.max() - values.min() < span:
        mid = 0.5 * (values.max() + values.min())
        ax.set_ylim(mid - span, mid + span)


def _joints_shown(data: ReportData, joints: Sequence[int] | None) -> list[int]:
    """The 0-based joints the PNG figures show: those given, else the monitored ones (else the first 3)."""
    n = len(data.joints)
    joints = [k for k in range(n) if data.joints[k].on] if joints is None else list(joints)
    return joints or list(range(min(n, 3)))


def _log_scale(cost: np.ndarray, threshold: float) -> bool:
    """Whether a cost is drawn on a log scale: its positive values (and its threshold) span decades."""
    values = np.concatenate([cost[np.isfinite(cost) & (cost > 0)], [threshold] if threshold > 0 else []])
    return len(values) > 1 and values.max() > LOG_SPAN * values.min()


def _signals_figure(data: ReportData, joints: list[int]) -> bytes:
    from matplotlib.lines import Line2D
    grid = decimate.display_grid(data.time, buckets=PNG_BUCKETS)
    t = grid.x
    rows = [data.joints[k] for k in joints] + ([data.force] if data.force is not None and data.force.signal is not None
                                                else [])
    fig, axes = _figure(len(rows), 1, figsize=(10, 2.0 * len(rows)), sharex=True, squeeze=False)
    for ax, ch in zip(axes[:, 0], rows):
        unit = data.force_unit if ch.name == "force" else data.unit
        signal = decimate.envelope(ch.signal if ch.signal is not None else np.full(len(data.time), np.nan), grid)
        ax.plot(t, signal, color=palette.DEVIATION, lw=1)
        ax.set_ylabel(f"{ch.label} [{unit}]" if ch.name == "force" else f"{ch.name} deviation\n[{unit}]")
        ax.ticklabel_format(axis="y", useOffset=False)
        _at_least(ax, signal, 1e-9)
        if ch.lever is not None:
            twin = ax.twinx()
            lever = decimate.envelope(np.where(np.abs(ch.lever) <= LEVER_FLOOR, 0.0, ch.lever), grid)   # rounding: 0
            twin.plot(t, 1000 * lever, color=palette.LEVER, lw=1)
            twin.set_ylabel("lever [mm]")
            twin.ticklabel_format(axis="y", useOffset=False)
            if np.nanmax(np.abs(lever), initial=0.0) == 0.0:
                twin.set_ylim(-0.05, 1.0)
                twin.set_yticks([0])
                twin.text(0.99, 0.9, "lever 0: the task force has no arm about this joint", transform=ax.transAxes,
                          ha="right", va="top", fontsize=8, color=palette.LEVER)
        _shade(ax, data.events)
    handles = [Line2D([], [], color=palette.DEVIATION, lw=1, label=f"deviation [{data.unit}]"),
               Line2D([], [], color=palette.LEVER, lw=1, label="lever length [mm]")]
    if rows[-1].name == "force":
        handles.append(Line2D([], [], color=palette.DEVIATION, lw=1,
                              label=f"task force estimate [{data.force_unit}] (last panel)"))
    _figure_legend(fig, handles + _anomaly_handle(data.events), "Deviation and equivalent lever length (cf. the paper's "
                   "Fig. 3)" + (", and the task force" if rows[-1].name == "force" else ""))
    axes[-1, 0].set_xlabel("time [s]")
    return _png(fig)


def _cost_figure(data: ReportData, joints: list[int]) -> bytes:
    from matplotlib.lines import Line2D
    ready = data.ready
    grid = decimate.display_grid(data.time, buckets=PNG_BUCKETS)
    t = grid.x
    rows = [data.joints[k] for k in joints] + ([data.force] if data.force is not None else [])
    fig, axes = _figure(len(rows), 1, figsize=(10, 1.9 * len(rows)), sharex=True, squeeze=False)
    drawn = {"cost": True, "threshold": False, "profile": False, "alarm": False}
    for ax, ch in zip(axes[:, 0], rows):
        log = _log_scale(ch.cost[ready], ch.threshold)

        def shown(values, log=log):          # the ready samples' (on a log scale, the positive ones)
            values = np.where(ready, np.asarray(values, float), np.nan)
            return decimate.envelope(np.where(values > 0, values, np.nan) if log else values, grid)
        ax.plot(t, shown(ch.cost), lw=1, color=palette.COST)
        if ch.threshold_now is not None and ch.on:      # a threshold profile: the one at each sample
            ax.plot(t, shown(ch.threshold_now), color=palette.THRESHOLD, ls="--", lw=1)
            drawn["profile"] = True
        elif ch.on:
            ax.axhline(ch.threshold, color=palette.THRESHOLD, ls="--", lw=1)
            drawn["threshold"] = True
        at, peaks = decimate.marks(ch.alarm & ready, ch.cost, grid)
        if len(at):
            ax.plot(data.time[at], peaks, ".", color=palette.ALARM, ms=3)
            drawn["alarm"] = True
        if log:
            ax.set_yscale("log")
        else:
            ax.ticklabel_format(axis="y", useOffset=False)
        unit = data.force_unit if ch.name == "force" else data.cost_unit
        ax.set_ylabel(f"{ch.label} cost\n[{unit}]" + ("" if ch.on else "\n(alarm off)"))
        _shade(ax, data.events)
    handles = [Line2D([], [], color=palette.COST, lw=1, label="cost")]
    if drawn["threshold"]:
        handles.append(Line2D([], [], color=palette.THRESHOLD, ls="--", lw=1, label="threshold"))
    if drawn["profile"]:
        handles.append(Line2D([], [], color=palette.THRESHOLD, ls="--", lw=1, label="threshold (profile)"))
    if drawn["alarm"]:
        handles.append(Line2D([], [], color=palette.ALARM, ls="", marker=".", ms=6, label="alarm"))
    _figure_legend(fig, handles + _anomaly_handle(data.events), "KA-mDTW cumulative matching error and alarms"
                   + (" (the joints', then the task force's channel)" if data.force is not None else ""))
    axes[-1, 0].set_xlabel("time [s]")
    return _png(fig)


def _match_figure(data: ReportData, reference: tuple[np.ndarray, np.ndarray], window: int, k: int) -> bytes | None:
    ref_dev, ref_scaled = reference
    t = data.time
    ready = np.flatnonzero(data.ready)
    ch = data.joints[k]
    if not len(ready) or ch.match_start is None or ch.match_end is None or ch.signal is None or ch.matched is None:
        return None
    any_joint = np.column_stack([c.alarm for c in data.joints]).any(axis=1)
    s = int(np.flatnonzero(any_joint)[0]) if any_joint.any() else int(ready[len(ready) // 2])
    lo = max(0, s - window + 1)
    start, end = int(ch.match_start[s]), int(ch.match_end[s])
    fig, axes = _figure(2, 2, figsize=(11, 5.5), layout=None)
    axes[0, 0].plot(ref_dev[:, k], color=palette.LEVER, lw=1, label="reference")
    axes[0, 0].axvspan(start, end, color=palette.ANOMALY, alpha=0.2, label="matched section")
    axes[0, 0].set_title(f"{ch.name} reference, unscaled")
    axes[0, 1].plot(ref_scaled[:, k], color=palette.LEVER, lw=1)
    axes[0, 1].axvspan(start, end, color=palette.ANOMALY, alpha=0.2)
    axes[0, 1].set_title("reference, as the detector matches it")
    axes[1, 0].plot(np.arange(start, end + 1), ref_dev[start:end + 1, k], color=palette.LEVER, label="matched section")
    axes[1, 0].plot(np.linspace(start, end, s - lo + 1), ch.signal[lo:s + 1], color=palette.DEVIATION,
                    label="window")
    axes[1, 0].set_title("window against the matched section, unscaled")
    axes[1, 1].plot(np.arange(start, end + 1), ref_scaled[start:end + 1, k], color=palette.LEVER)
    axes[1, 1].plot(np.linspace(start, end, s - lo + 1), ch.matched[lo:s + 1], color=palette.DEVIATION)
    axes[1, 1].set_title(f"as matched; cost {ch.cost[s]:.3f} {data.cost_unit} at t = {t[s]:.3f} s")
    for row in axes:
        row[0].set_ylabel(f"deviation [{data.unit}]")
        row[1].set_ylabel(f"matched [{data.cost_unit}]")
    axes[1, 0].legend(fontsize=8)
    axes[0, 0].legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("reference sample")
    fig.tight_layout()
    return _png(fig)


def figure_pngs(data: ReportData, reference: tuple[np.ndarray, np.ndarray] | None = None,
                window: int | None = None, joints: Sequence[int] | None = None) -> dict[str, bytes]:
    """PNG bytes of the report's figures, by file name: signals.png (each shown joint's deviation
    and lever, the task force's estimate), cost.png (each shown channel's cost, threshold and
    alarms, the task force's last) and match.png, which needs the reference (deviations unscaled
    and as matched) and the detector's window length. joints: 0-based, default the monitored ones."""
    joints = _joints_shown(data, joints)
    out = {"signals.png": _signals_figure(data, joints), "cost.png": _cost_figure(data, joints)}
    if reference is not None and window is not None:
        match = _match_figure(data, reference, window, joints[0])
        if match is not None:
            out["match.png"] = match
    return out


def figures(rec: RunRecord, thresholds: ArrayLike | None,
            anomalies: Sequence[tuple[float, float, str]] | None = (),
            reference: tuple[np.ndarray, np.ndarray] | None = None, window: int | None = None,
            joints: Sequence[int] | None = None, force_threshold: float | None = None) -> dict[str, bytes]:
    """PNG bytes of the report's figures, by file name (figure_pngs; the arguments as for
    report_data). force_threshold: the task force's channel's (None: the detector has none), which
    cost.png then shows below the joints'."""
    return figure_pngs(report_data(rec, thresholds, anomalies, force_threshold=force_threshold), reference, window,
                       joints)


def write_report(out_dir: os.PathLike | str, rec: RunRecord, thresholds: ArrayLike | None,
                 anomalies: Sequence[tuple[float, float, str]] | None = (), title: str = "kamdtw run",
                 reference: tuple[np.ndarray, np.ndarray] | None = None, window: int | None = None,
                 force_threshold: float | None = None, unit: str = "N·m", parameters: dict | None = None,
                 false_alarms: FalseAlarmRate | None = None) -> ReportFiles:
    """summary.txt, the figures as PNG and report.html (self-contained, interactive: report_page)
    in out_dir, each file written whole (a reader never sees half a report). The arguments as for
    report_data."""
    from .report_page import report_page
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    data = report_data(rec, thresholds, anomalies, title, force_threshold, unit, parameters, false_alarms)
    summary = summary_of(data)
    text = write_atomic(out_dir / "summary.txt", summary.text())
    pngs = figure_pngs(data, reference, window)
    pictures = {name: write_atomic(out_dir / name, data_) for name, data_ in pngs.items()}
    page = write_atomic(out_dir / "report.html", report_page(data, summary, pngs))
    return ReportFiles(text, page, pictures, summary)
