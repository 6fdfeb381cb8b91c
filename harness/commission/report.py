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

from .files import write_atomic

GRACE = 0.5   # s after an anomaly in which its alarms still count as detections, not false alarms
# the files write_report writes (match.png where the run has ready samples)
REPORT_FILES = ("summary.txt", "report.html", "signals.png", "cost.png", "match.png")


@dataclass
class Summary:
    """What a run shows per joint (threshold, highest cost, alarms) and per anomaly (detected, delay),
    and its false alarms."""
    title: str
    samples: int
    duration: float
    thresholds: np.ndarray
    max_cost: np.ndarray
    alarm_samples: np.ndarray           # per joint
    first_alarm: list                   # per joint: time or None
    anomalies: list = field(default_factory=list)   # dicts: label, start, end, detected, delay, joints
    false_alarm_samples: int = 0
    false_alarm_times: list = field(default_factory=list)

    def text(self) -> str:
        """The summary as the plain-text table of summary.txt."""
        lines = [self.title, f"{self.samples} samples, {self.duration:.2f} s", "",
                 "joint  threshold  max cost  alarm samples  first alarm"]
        for k, th in enumerate(self.thresholds):
            first = "-" if self.first_alarm[k] is None else f"{self.first_alarm[k]:.3f} s"
            lines.append(f"J{k + 1:<5} {('off' if th <= 0 else f'{th:9.3f}'):>9}  {self.max_cost[k]:8.3f}  "
                         f"{int(self.alarm_samples[k]):13d}  {first}")
        lines.append("")
        for a in self.anomalies:
            if a["detected"]:
                lines.append(f"{a['label']} at {a['start']:.3f} s: detected after {1000 * a['delay']:.0f} ms on joints "
                             f"{a['joints']}")
            else:
                lines.append(f"{a['label']} at {a['start']:.3f} s: NOT detected")
        lines.append(f"false alarms: {self.false_alarm_samples} samples"
                     + (f", first at {self.false_alarm_times[0]:.3f} s" if self.false_alarm_times else ""))
        return "\n".join(lines) + "\n"


def summarize(rec: dict[str, np.ndarray], thresholds: ArrayLike | None, anomalies: Sequence[tuple[float, float, str]] = (),
              title: str = "kamdtw run") -> Summary:
    """The summary of a run's signals against its thresholds and the (start, end, label) intervals where
    anomalies act: an alarm inside one (or up to GRACE s after it) detects it, any other is a false alarm."""
    t = rec["time"]
    alarm = np.asarray(rec["alarm"], bool)
    # the joints' alarms, or the detector's own "any" (which lever mode 2's task force channel raises too)
    any_alarm = alarm.any(axis=1) | np.asarray(rec.get("anyAlarm", np.zeros(len(t))), bool)
    n = alarm.shape[1]
    thresholds = np.zeros(n) if thresholds is None else np.asarray(thresholds, float)
    first = [float(t[np.flatnonzero(alarm[:, k])[0]]) if alarm[:, k].any() else None for k in range(n)]
    explained = np.zeros(len(t), bool)
    found = []
    for start, end, label in anomalies:
        window = (t > start) & (t <= end + GRACE)
        explained |= window
        hits = np.flatnonzero(any_alarm & window)
        if len(hits):
            joints = [k + 1 for k in range(n) if alarm[hits[0], k]]      # none: the task force's channel
            found.append({"label": label, "start": start, "end": end, "detected": True,
                          "delay": float(t[hits[0]] - start), "joints": joints})
        else:
            found.append({"label": label, "start": start, "end": end, "detected": False, "delay": None, "joints": []})
    false = any_alarm & ~explained
    cost = np.asarray(rec["cost"])
    # the span the samples cover (a log's clock need not start at zero): one step more than first to last
    duration = float(t[-1] - t[0] + (t[1] - t[0] if len(t) > 1 else 0.0))
    return Summary(title, len(t), duration, thresholds, cost.max(axis=0), alarm.sum(axis=0), first, found,
                   int(false.sum()), [float(x) for x in t[false][:5]])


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
    for start, end, _label in anomalies:
        ax.axvspan(start, end, color="tab:red", alpha=0.15, lw=0)


def figures(rec: dict[str, np.ndarray], thresholds: ArrayLike | None, anomalies: Sequence[tuple[float, float, str]] = (),
            reference: tuple[np.ndarray, np.ndarray] | None = None, window: int | None = None,
            joints: Sequence[int] | None = None) -> dict[str, bytes]:
    """PNG bytes of the report's figures, by file name; match.png needs the reference (deviations
    unscaled and scaled) and the detector's window length."""
    t = rec["time"]
    n = rec["cost"].shape[1]
    thresholds = np.zeros(n) if thresholds is None else np.asarray(thresholds, float)
    joints = [k for k in range(n) if thresholds[k] > 0] if joints is None else joints
    joints = joints or list(range(min(n, 3)))
    out = {}

    fig, axes = _figure(len(joints), 1, figsize=(10, 2.2 * len(joints)), sharex=True, squeeze=False)
    for ax, k in zip(axes[:, 0], joints):
        ax.plot(t, rec["deviation"][:, k], color="tab:orange", lw=1, label="deviation")
        ax.set_ylabel(f"J{k + 1} deviation")
        twin = ax.twinx()
        twin.plot(t, 1000 * rec["lever"][:, k], color="tab:blue", lw=1, label="lever length")
        twin.set_ylabel("lever [mm]")
        _shade(ax, anomalies)
    axes[0, 0].set_title("Deviation and equivalent lever length (cf. the paper's Fig. 3)")
    axes[-1, 0].set_xlabel("time [s]")
    out["signals.png"] = _png(fig)

    fig, axes = _figure(len(joints), 1, figsize=(10, 2.0 * len(joints)), sharex=True, squeeze=False)
    for ax, k in zip(axes[:, 0], joints):
        ready = np.asarray(rec["ready"], bool)
        ax.plot(t[ready], rec["cost"][ready, k], lw=1, color="tab:green", label="cost")
        if "thresholdNow" in rec and thresholds[k] > 0:      # a threshold profile: the one at each sample
            ax.plot(t[ready], rec["thresholdNow"][ready, k], color="k", ls="--", lw=1, label="threshold (profile)")
        elif thresholds[k] > 0:
            ax.axhline(thresholds[k], color="k", ls="--", lw=1, label="threshold")
        alarms = np.asarray(rec["alarm"], bool)[:, k]
        ax.plot(t[alarms], rec["cost"][alarms, k], "r.", ms=3, label="alarm")
        ax.set_ylabel(f"J{k + 1} cost")
        _shade(ax, anomalies)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[0, 0].set_title("KA-mDTW cumulative matching error and alarms")
    axes[-1, 0].set_xlabel("time [s]")
    out["cost.png"] = _png(fig)

    if reference is not None and window is not None:
        ref_dev, ref_scaled = reference
        any_alarm = np.asarray(rec["alarm"], bool).any(axis=1)
        ready = np.flatnonzero(np.asarray(rec["ready"], bool))
        if len(ready):
            s = int(np.flatnonzero(any_alarm)[0]) if any_alarm.any() else int(ready[len(ready) // 2])
            k = joints[0]
            lo = max(0, s - window + 1)
            start, end = int(rec["matchStart"][s, k]), int(rec["matchEnd"][s, k])
            fig, axes = _figure(2, 2, figsize=(11, 5.5))
            axes[0, 0].plot(ref_dev[:, k], color="tab:blue", lw=1, label="reference")
            axes[0, 0].axvspan(start, end, color="tab:red", alpha=0.2, label="matched section")
            axes[0, 0].set_title(f"J{k + 1} reference, unscaled")
            axes[0, 1].plot(ref_scaled[:, k], color="tab:blue", lw=1)
            axes[0, 1].axvspan(start, end, color="tab:red", alpha=0.2)
            axes[0, 1].set_title("reference, scaled by lever length")
            axes[1, 0].plot(np.arange(start, end + 1), ref_dev[start:end + 1, k], color="tab:blue", label="matched section")
            axes[1, 0].plot(np.linspace(start, end, s - lo + 1), rec["deviation"][lo:s + 1, k], color="tab:orange",
                            label="window")
            axes[1, 0].set_title("window against the matched section, unscaled")
            axes[1, 1].plot(np.arange(start, end + 1), ref_scaled[start:end + 1, k], color="tab:blue")
            axes[1, 1].plot(np.linspace(start, end, s - lo + 1), rec["scaled"][lo:s + 1, k], color="tab:orange")
            axes[1, 1].set_title(f"after scaling; cost {rec['cost'][s, k]:.3f} at t = {t[s]:.3f} s")
            axes[1, 0].legend(fontsize=8)
            axes[0, 0].legend(fontsize=8)
            for ax in axes[1]:
                ax.set_xlabel("reference sample")
            fig.tight_layout()
            out["match.png"] = _png(fig)
    return out


def write_report(out_dir: os.PathLike | str, rec: dict[str, np.ndarray], thresholds: ArrayLike | None,
                 anomalies: Sequence[tuple[float, float, str]] = (), title: str = "kamdtw run",
                 reference: tuple[np.ndarray, np.ndarray] | None = None, window: int | None = None) -> ReportFiles:
    """summary.txt, the figures as PNG and report.html (self-contained) in out_dir, each file
    written whole (a reader never sees half a report)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = summarize(rec, thresholds, anomalies, title)
    text = write_atomic(out_dir / "summary.txt", summary.text())
    pngs = figures(rec, thresholds, anomalies, reference, window)
    pictures = {name: write_atomic(out_dir / name, data) for name, data in pngs.items()}
    body = [f"<h1>{html.escape(title)}</h1>", f"<pre>{html.escape(summary.text())}</pre>"]
    for name, data in pngs.items():
        body.append(f'<figure><img alt="{name}" src="data:image/png;base64,{base64.b64encode(data).decode()}">'
                    f"<figcaption>{html.escape(name)}</figcaption></figure>")
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>" + html.escape(title) + "</title>"
            "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto}img{max-width:100%}"
            "pre{background:#f4f4f4;padding:1em}</style></head><body>" + "\n".join(body) + "</body></html>")
    return ReportFiles(text, write_atomic(out_dir / "report.html", page), pictures, summary)
