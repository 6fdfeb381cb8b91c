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
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ... import _palette as palette
from ...detect.events import first_detection, within_event
from . import decimate
from ...fmi.record import FORCE_THRESHOLD_NOW, THRESHOLD_NOW, RunRecord
from ..files import write_atomic
from ..logs.recording_layout import same_unit
from .report_contents import GRACE, LEVER_FLOOR, Channel, FalseAlarmRate, ForceChannel, ReportData, Summary, log_scale

# the files write_report writes (match.png where the run has ready samples)
REPORT_FILES = ("summary.txt", "report.html", "signals.png", "cost.png", "match.png")
PNG_BUCKETS = 1500           # a PNG figure (1100 pixels wide) draws a long run's signals as this many buckets' envelope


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
    costs are in); false_alarms: the thresholds' calibrated estimate (report_contents.FalseAlarmRate), where known."""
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
        log = log_scale(ch.cost[ready], ch.threshold)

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
