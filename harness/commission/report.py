"""What the user sees after a run: which joints alarmed, when, the detection delay after each
injected anomaly, matched reference sections and costs, as text and as figures like the paper's
(deviation and lever length over time; reference against window before and after scaling, the
matched section highlighted), written as PNG files and one self-contained HTML page."""
from __future__ import annotations

import base64
import html
import io
import os
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ..detect.events import first_detection, within_event
from ..fmi.record import FORCE_THRESHOLD_NOW, THRESHOLD_NOW, RunRecord
from .files import write_atomic

GRACE = 0.5   # s after an anomaly in which its alarms still count as detections, not false alarms
# the files write_report writes (match.png where the run has ready samples)
REPORT_FILES = ("summary.txt", "report.html", "signals.png", "cost.png", "match.png")
FORCE = "the task force"     # how the summary names the task force's channel (lever mode 2)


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

    def text(self) -> str:
        """The summary as the plain-text table of summary.txt."""
        lines = [self.title, f"{self.samples} samples, {self.duration:.2f} s", "",
                 "channel  threshold  max cost  alarm samples  first alarm"]
        rows: list[tuple] = [(f"J{k + 1}", th, self.max_cost[k], self.alarm_samples[k], self.first_alarm[k])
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


def summarize(rec: RunRecord, thresholds: ArrayLike | None,
              anomalies: Sequence[tuple[float, float, str]] | None = (), title: str = "kamdtw run",
              force_threshold: float | None = None) -> Summary:
    """The summary of a run's signals against its thresholds and the (start, end, label) intervals where
    anomalies act: an alarm inside one (from its start, up to GRACE s after its end:
    detect.events.within_event) detects it, any other is a false alarm. anomalies None: the run's
    are not known (a log replayed without events), and its alarms are just alarms. force_threshold:
    the task force's channel's (the recording's force.cost and force.alarm), None where the detector
    has no such channel."""
    scored = anomalies is not None
    anomalies = anomalies or ()
    t = rec["time"]
    alarm = np.asarray(rec.joints("joint[k].alarm"), bool)
    n = alarm.shape[1]
    force_alarm = np.asarray(rec["force.alarm"], bool) if force_threshold is not None else np.zeros(len(t), bool)
    # the detector's own "any" too (its alarm: the joints' and the task force's channel)
    any_alarm = alarm.any(axis=1) | force_alarm | np.asarray(rec.get("alarm", np.zeros(len(t))), bool)
    thresholds = np.zeros(n) if thresholds is None else np.asarray(thresholds, float)
    first = [float(t[np.flatnonzero(alarm[:, k])[0]]) if alarm[:, k].any() else None for k in range(n)]
    explained = np.zeros(len(t), bool)
    found = []
    for start, end, label in anomalies:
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
    cost = rec.joints("joint[k].cost")
    force = None
    if force_threshold is not None:
        force_cost = np.asarray(rec["force.cost"], float)
        force = ForceChannel(float(force_threshold), float(force_cost.max()) if len(force_cost) else 0.0,
                             int(force_alarm.sum()), float(t[np.flatnonzero(force_alarm)[0]]) if force_alarm.any() else None)
    # the span the samples cover (a log's clock need not start at zero): one step more than first to last
    duration = float(t[-1] - t[0] + (t[1] - t[0] if len(t) > 1 else 0.0))
    return Summary(title, len(t), duration, thresholds, cost.max(axis=0), alarm.sum(axis=0), first, found,
                   int(false.sum()), [float(x) for x in t[false][:5]], force, scored)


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


def _figure(rows: int, cols: int, figsize, **kw):
    """A figure and its axes from matplotlib's object API: no pyplot, so the caller's backend,
    current figure and figure list stay as they were (and nothing needs closing)."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(rows, cols, **kw)


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return buf.getvalue()


def _shade(ax, anomalies):
    for start, end, _label in anomalies or ():
        ax.axvspan(start, end, color="tab:red", alpha=0.15, lw=0)


def figures(rec: RunRecord, thresholds: ArrayLike | None,
            anomalies: Sequence[tuple[float, float, str]] | None = (),
            reference: tuple[np.ndarray, np.ndarray] | None = None, window: int | None = None,
            joints: Sequence[int] | None = None, force_threshold: float | None = None) -> dict[str, bytes]:
    """PNG bytes of the report's figures, by file name; match.png needs the reference (deviations
    unscaled and scaled) and the detector's window length. force_threshold: the task force's
    channel's (None: the detector has none), which cost.png then shows below the joints'."""
    t = rec["time"]
    cost, deviation, scaled = (rec.joints(f"joint[k].{v}") for v in ("cost", "deviation", "scaled"))
    n = cost.shape[1]
    thresholds = np.zeros(n) if thresholds is None else np.asarray(thresholds, float)
    joints = [k for k in range(n) if thresholds[k] > 0] if joints is None else joints
    joints = joints or list(range(min(n, 3)))
    out = {}

    fig, axes = _figure(len(joints), 1, figsize=(10, 2.2 * len(joints)), sharex=True, squeeze=False)
    for ax, k in zip(axes[:, 0], joints):
        ax.plot(t, deviation[:, k], color="tab:orange", lw=1, label="deviation")
        ax.set_ylabel(f"J{k + 1} deviation")
        twin = ax.twinx()
        twin.plot(t, 1000 * rec[f"joint[{k + 1}].lever"], color="tab:blue", lw=1, label="lever length")
        twin.set_ylabel("lever [mm]")
        _shade(ax, anomalies)
    axes[0, 0].set_title("Deviation and equivalent lever length (cf. the paper's Fig. 3)")
    axes[-1, 0].set_xlabel("time [s]")
    out["signals.png"] = _png(fig)

    ready = np.asarray(rec["ready"], bool)
    # each panel: (label, cost, threshold (constant), threshold at each sample (a profile's) or None, alarms)
    threshold_now = rec.joints(THRESHOLD_NOW) if rec.has_joints(THRESHOLD_NOW) else None
    alarm = np.asarray(rec.joints("joint[k].alarm"), bool)
    panels = [(f"J{k + 1}", cost[:, k], thresholds[k], threshold_now[:, k] if threshold_now is not None else None,
               alarm[:, k]) for k in joints]
    if force_threshold is not None:
        panels.append(("force", np.asarray(rec["force.cost"], float), force_threshold, rec.get(FORCE_THRESHOLD_NOW),
                       np.asarray(rec["force.alarm"], bool)))
    fig, axes = _figure(len(panels), 1, figsize=(10, 2.0 * len(panels)), sharex=True, squeeze=False)
    for ax, (label, channel, threshold, in_force, alarms) in zip(axes[:, 0], panels):
        ax.plot(t[ready], channel[ready], lw=1, color="tab:green", label="cost")
        if in_force is not None and threshold > 0:      # a threshold profile: the one at each sample
            ax.plot(t[ready], np.asarray(in_force)[ready], color="k", ls="--", lw=1, label="threshold (profile)")
        elif threshold > 0:
            ax.axhline(threshold, color="k", ls="--", lw=1, label="threshold")
        ax.plot(t[alarms], channel[alarms], "r.", ms=3, label="alarm")
        ax.set_ylabel(f"{label} cost")
        _shade(ax, anomalies)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[0, 0].set_title("KA-mDTW cumulative matching error and alarms"
                         + (" (the joints', then the task force's channel)" if force_threshold is not None else ""))
    axes[-1, 0].set_xlabel("time [s]")
    out["cost.png"] = _png(fig)

    if reference is not None and window is not None:
        ref_dev, ref_scaled = reference
        any_alarm = alarm.any(axis=1)
        ready = np.flatnonzero(np.asarray(rec["ready"], bool))
        if len(ready):
            s = int(np.flatnonzero(any_alarm)[0]) if any_alarm.any() else int(ready[len(ready) // 2])
            k = joints[0]
            lo = max(0, s - window + 1)
            start, end = int(rec[f"joint[{k + 1}].matchStart"][s]), int(rec[f"joint[{k + 1}].matchEnd"][s])
            fig, axes = _figure(2, 2, figsize=(11, 5.5))
            axes[0, 0].plot(ref_dev[:, k], color="tab:blue", lw=1, label="reference")
            axes[0, 0].axvspan(start, end, color="tab:red", alpha=0.2, label="matched section")
            axes[0, 0].set_title(f"J{k + 1} reference, unscaled")
            axes[0, 1].plot(ref_scaled[:, k], color="tab:blue", lw=1)
            axes[0, 1].axvspan(start, end, color="tab:red", alpha=0.2)
            axes[0, 1].set_title("reference, scaled by lever length")
            axes[1, 0].plot(np.arange(start, end + 1), ref_dev[start:end + 1, k], color="tab:blue", label="matched section")
            axes[1, 0].plot(np.linspace(start, end, s - lo + 1), deviation[lo:s + 1, k], color="tab:orange",
                            label="window")
            axes[1, 0].set_title("window against the matched section, unscaled")
            axes[1, 1].plot(np.arange(start, end + 1), ref_scaled[start:end + 1, k], color="tab:blue")
            axes[1, 1].plot(np.linspace(start, end, s - lo + 1), scaled[lo:s + 1, k], color="tab:orange")
            axes[1, 1].set_title(f"after scaling; cost {cost[s, k]:.3f} at t = {t[s]:.3f} s")
            axes[1, 0].legend(fontsize=8)
            axes[0, 0].legend(fontsize=8)
            for ax in axes[1]:
                ax.set_xlabel("reference sample")
            fig.tight_layout()
            out["match.png"] = _png(fig)
    return out


def write_report(out_dir: os.PathLike | str, rec: RunRecord, thresholds: ArrayLike | None,
                 anomalies: Sequence[tuple[float, float, str]] | None = (), title: str = "kamdtw run",
                 reference: tuple[np.ndarray, np.ndarray] | None = None, window: int | None = None,
                 force_threshold: float | None = None) -> ReportFiles:
    """summary.txt, the figures as PNG and report.html (self-contained) in out_dir, each file
    written whole (a reader never sees half a report). anomalies and force_threshold as for summarize."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = summarize(rec, thresholds, anomalies, title, force_threshold)
    text = write_atomic(out_dir / "summary.txt", summary.text())
    pngs = figures(rec, thresholds, anomalies, reference, window, force_threshold=force_threshold)
    pictures = {name: write_atomic(out_dir / name, data) for name, data in pngs.items()}
    body = [f"<h1>{html.escape(title)}</h1>", f"<pre>{html.escape(summary.text())}</pre>"]
    for name, data in pngs.items():
        body.append(f'<figure><img alt="{name}" src="data:image/png;base64,{base64.b64encode(data).decode()}">'
                    f"<figcaption>{html.escape(name)}</figcaption></figure>")
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>" + html.escape(title) + "</title>"
            "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto}img{max-width:100%}"
            "pre{background:#f4f4f4;padding:1em}</style></head><body>" + "\n".join(body) + "</body></html>")
    return ReportFiles(text, write_atomic(out_dir / "report.html", page), pictures, summary)
