"""report.html: a run's report as one page that opens offline in any browser. First the verdict,
in words and colour (detected, missed, false alarms; or alarms where the run's events are not
known), when and on which channels, and the false-alarm bound of the thresholds' calibration;
then the channels' table; then every channel on one time axis that zooms and pans (Bokeh, its
JavaScript inline): each joint's deviation and lever, its cost and threshold (constant or a
threshold profile) with its alarms marked, the task force's estimate and cost, the events' windows
shaded and labelled, and an overview strip to pick a stretch of a long recording. Then the PNG
figures, for documents. A long recording is shown decimated (decimate): for display only."""
from __future__ import annotations

import base64
import html
from dataclasses import dataclass, field

import numpy as np

from ... import _palette as palette
from . import decimate
from .report_contents import GRACE, LEVER_FLOOR, Channel, ReportData, Summary, log_scale

SIGNAL_HEIGHT = 200         # px, a signal's or a cost's panel
OVERVIEW_HEIGHT = 110       # px, the overview strip


@dataclass(frozen=True)
class Verdict:
    """What a run comes to, first thing on its page: a level (palette.VERDICT's good, bad or
    warn), a headline and the lines that say when and on which channels."""
    level: str
    headline: str
    lines: list[str] = field(default_factory=list)


def _channels(joints, force: bool) -> str:
    named = [f"J{k}" for k in joints] + (["the task force"] if force else [])
    return (", ".join(named[:-1]) + " and " + named[-1]) if len(named) > 1 else (named[0] if named else "no channel")


def _bound_line(data: ReportData) -> str | None:
    far = data.false_alarms
    if far is None:
        return None
    return (f"The thresholds' calibration ({far.method}) expects false alarms in {100 * far.samples:.3f} % of samples "
            f"and {100 * far.cycles:.0f} % of cycles, at most {100 * far.cycles_upper_95:.0f} % of cycles "
            "(95 % upper bound).")


def verdict(data: ReportData, summary: Summary) -> Verdict:
    """The run's verdict: missed (an event without an alarm: bad), false alarms (warn where every
    event was detected, bad where there was none to detect), detected, or no alarm (good). Without
    known events (a log replayed without them) the alarms are only alarms (warn)."""
    lines = []
    for a in summary.anomalies:
        if a["detected"]:
            lines.append(f"{a['label']} ({a['start']:.3f} to {a['end']:.3f} s): detected after "
                         f"{1000 * a['delay']:.0f} ms, at {a['start'] + a['delay']:.3f} s, on "
                         f"{_channels(a['joints'], a['force'])}.")
        else:
            lines.append(f"{a['label']} ({a['start']:.3f} to {a['end']:.3f} s): missed, no alarm on any channel "
                         f"up to {GRACE:g} s after it.")
    missed = [a for a in summary.anomalies if not a["detected"]]
    found = [a for a in summary.anomalies if a["detected"]]
    alarms = summary.false_alarm_samples
    where = _channels(summary.false_alarm_joints, summary.false_alarm_force)
    first = f", the first at {summary.false_alarm_times[0]:.3f} s" if summary.false_alarm_times else ""
    if alarms:
        kind = "false-alarm" if summary.scored else "alarm"
        outside = " outside every event" if summary.anomalies else ""
        lines.append(f"{alarms} {kind} sample{'' if alarms == 1 else 's'}{outside} on {where}{first}.")
    elif summary.scored:
        lines.append("No false alarm: no alarm outside " + ("the events." if summary.anomalies else "any event."))
    bound = _bound_line(data)
    if bound:
        lines.append(bound)
    if missed:
        names = ", ".join(a["label"] for a in missed)
        return Verdict("bad", f"Missed: {len(missed)} of {len(summary.anomalies)} events ({names})", lines)
    if not summary.scored:
        if alarms:
            return Verdict("warn", f"Alarms on {where}{first} (the recording's events are not known)", lines)
        return Verdict("good", "No alarm", lines)
    if alarms:
        if found:
            return Verdict("warn", f"Detected {len(found)} of {len(summary.anomalies)} events, and false alarms on "
                                   f"{where}", lines)
        return Verdict("bad", f"False alarms on {where}{first}", lines)
    if len(found) == 1:
        a = found[0]
        return Verdict("good", f"Detected: {a['label']} at {a['start']:.3f} s, after {1000 * a['delay']:.0f} ms on "
                               f"{_channels(a['joints'], a['force'])}; no false alarm", lines)
    if found:
        return Verdict("good", f"Detected: all {len(found)} events; no false alarm", lines)
    return Verdict("good", "No alarm, none expected", lines)


# -------------------------------------------------------------------------------------------- page
STYLE = """
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 1400px; padding: 0 1em; color: #222; }
h1 { font-size: 1.4em; margin-bottom: 0.2em; }
.meta { color: #555; margin-top: 0; }
.verdict { border-left: 0.5em solid; padding: 0.6em 1em; margin: 1em 0; border-radius: 4px; }
.verdict h2 { margin: 0 0 0.3em 0; font-size: 1.3em; }
.verdict ul { margin: 0.2em 0; padding-left: 1.2em; }
table.channels { border-collapse: collapse; margin: 0.5em 0 1em 0; font-variant-numeric: tabular-nums; }
table.channels th, table.channels td { padding: 0.2em 0.8em; border-bottom: 1px solid #ddd; text-align: right; }
table.channels th:first-child, table.channels td:first-child { text-align: left; }
tr.alarmed td { background: #fbe9e7; }
tr.off td { color: #888; }
.note { color: #555; font-size: 0.9em; }
figure { margin: 1em 0; } img { max-width: 100%; }
"""

TEMPLATE = """
{% block postamble %}<style>{{ style }}</style>{% endblock %}
{% block contents %}
{{ header }}
{% for doc in docs %}{% for root in doc.roots %}{{ embed(root) }}{% endfor %}{% endfor %}
{{ footer }}
{% endblock %}
"""


def _verdict_html(v: Verdict) -> str:
    colour = palette.VERDICT[v.level]
    items = "".join(f"<li>{html.escape(line)}</li>" for line in v.lines)
    return (f'<div class="verdict {v.level}" id="verdict" style="border-color:{colour};background:{colour}14">'
            f'<h2 style="color:{colour}">{html.escape(v.headline)}</h2><ul>{items}</ul></div>')


def _number(value: float) -> str:
    return f"{value:.4g}"


def _table_html(data: ReportData, summary: Summary) -> str:
    rows = []
    for ch in data.channels:
        unit = data.force_unit if ch.name == "force" else data.cost_unit
        count = int(ch.alarm.sum())
        first = f"{data.time[np.flatnonzero(ch.alarm)[0]]:.3f} s" if count else "–"
        threshold = (f"{_number(ch.threshold)} {unit}" + (" (profile)" if ch.threshold_now is not None else "")
                     if ch.on else "off")
        cls = "alarmed" if count else ("off" if not ch.on else "")
        rows.append(f'<tr class="{cls}"><td>{html.escape(ch.label)}</td><td>{html.escape(threshold)}</td>'
                    f"<td>{_number(float(np.max(ch.cost)) if len(ch.cost) else 0.0)} {html.escape(unit)}</td>"
                    f"<td>{count}</td><td>{first}</td></tr>")
    return ('<table class="channels"><thead><tr><th>channel</th><th>threshold</th><th>highest cost</th>'
            "<th>alarm samples</th><th>first alarm</th></tr></thead><tbody>" + "".join(rows) + "</tbody></table>")


def _figures_html(pngs: dict[str, bytes]) -> str:
    parts = ['<h2>Figures for documents</h2><p class="note">The same run as PNG files beside this page '
             "(signals.png, cost.png, match.png).</p>"]
    for name, data in pngs.items():
        parts.append(f'<figure><img alt="{name}" src="data:image/png;base64,{base64.b64encode(data).decode()}">'
                     f"<figcaption>{html.escape(name)}</figcaption></figure>")
    return "\n".join(parts)


def _detail_spans(data: ReportData) -> list[tuple[float, float]]:
    """What a long recording shows sample by sample: the events, then the alarm onsets."""
    t = data.time
    spans = [(start, end + GRACE) for start, end, _ in data.events or ()]
    return spans + [(float(t[i]), float(t[i])) for i in decimate.onsets(data.any_alarm)]


def _plots(data: ReportData):
    """The Bokeh layout: the overview strip and each channel's signal and cost panels, on one x range."""
    from bokeh.layouts import column, gridplot
    from bokeh.models import (BoxAnnotation, ColumnDataSource, CrosshairTool, DataRange1d, HoverTool, Label, Legend,
                              LegendItem, LinearAxis, Range1d, RangeTool, Span)
    from bokeh.plotting import figure

    t = data.time
    grid = decimate.display_grid(t, _detail_spans(data))
    columns: dict[str, np.ndarray] = {"x": grid.x}

    def add(name: str, values: np.ndarray | None, positive: bool = False) -> str | None:
        if values is None:
            return None
        values = np.asarray(values, float)
        if positive:
            values = np.where(values > 0, values, np.nan)
        columns[name] = decimate.envelope(values, grid).astype(np.float32)
        return name

    t0, t1 = float(t[0]), float(t[-1]) if len(t) > 1 else float(t[0]) + 1.0
    x_range = Range1d(t0, t1, bounds=(t0, t1))
    crosshair = Span(dimension="height", line_color="#555", line_width=1, line_dash="dotted")
    plots = []
    source = ColumnDataSource()
    ready = data.ready

    def panel(title: str, y_axis_type: str = "linear", height: int = SIGNAL_HEIGHT):
        p = figure(height=height, sizing_mode="stretch_width", x_range=x_range, y_axis_type=y_axis_type,
                   tools="xpan,xwheel_zoom,box_zoom,reset,save", active_drag="xpan", active_scroll="xwheel_zoom",
                   title=title, min_border_left=90, min_border_right=70, output_backend="canvas")
        p.add_tools(CrosshairTool(overlay=crosshair))
        p.title.text_font_size = "11pt"
        for start, end, _label in data.events or ():
            p.add_layout(BoxAnnotation(left=start, right=end, fill_color=palette.ANOMALY, fill_alpha=0.15,
                                       line_alpha=0))
        plots.append(p)
        return p

    def legend(p, items):
        if data.events:
            names = sorted({label for _, _, label in data.events})
            swatch = p.quad(left=[], right=[], top=[], bottom=[], fill_color=palette.ANOMALY, fill_alpha=0.15,
                            line_alpha=0)
            items.append(LegendItem(label="anomaly: " + ", ".join(names) if len(names) <= 2 else "anomalies",
                                    renderers=[swatch]))
        box = Legend(items=items, orientation="horizontal", location="top_left", click_policy="hide",
                     label_text_font_size="9pt", spacing=12, padding=2, margin=2, border_line_alpha=0)
        p.add_layout(box, "above")

    def alarm_marks(p, ch: Channel, values: np.ndarray, items):
        idx, y = decimate.marks(ch.alarm & ready, values, grid)
        if len(idx):
            r = p.scatter(t[idx], y, size=5, color=palette.ALARM, marker="circle")
            items.append(LegendItem(label="alarm", renderers=[r]))

    # the overview: how close each sample comes to an alarm, cost over threshold, the highest of the channels
    on = [ch for ch in data.channels if ch.on]
    overview = None
    if on:
        with np.errstate(divide="ignore", invalid="ignore"):        # a profile's 0: no limit there
            margin = np.max([np.asarray(ch.cost, float) / (ch.threshold_now if ch.threshold_now is not None
                                                           else ch.threshold) for ch in on], axis=0)
        margin = np.where(ready & np.isfinite(margin), margin, np.nan)
        name = add("margin", margin, positive=True)
        overview = figure(height=OVERVIEW_HEIGHT, sizing_mode="stretch_width", y_axis_type="log", tools="",
                          toolbar_location=None, title="Overview: drag or stretch the grey box to pick the stretch the "
                          "panels show (the highest cost over its threshold of all channels; above 1: an alarm)",
                          min_border_left=90, min_border_right=70, x_range=Range1d(t0, t1, bounds=(t0, t1)))
        overview.title.text_font_size = "10pt"
        overview.line("x", name, source=source, color=palette.COST, line_width=1)
        overview.add_layout(Span(location=1.0, dimension="width", line_color=palette.THRESHOLD, line_dash="dashed"))
        for start, end, label in data.events or ():
            overview.add_layout(BoxAnnotation(left=start, right=end, fill_color=palette.ANOMALY, fill_alpha=0.25,
                                              line_alpha=0))
            overview.add_layout(Label(x=start, y=4, y_units="screen", text=label, text_font_size="9pt",
                                      text_color=palette.ANOMALY))
        idx = decimate.onsets(data.any_alarm)
        if len(idx):
            overview.scatter(t[idx], np.where(np.isfinite(margin[idx]) & (margin[idx] > 0), margin[idx], 1.0),
                             marker="inverted_triangle", size=7, color=palette.ALARM)
        tool = RangeTool(x_range=x_range)
        tool.overlay.fill_color, tool.overlay.fill_alpha = "#777", 0.2
        overview.add_tools(tool)
        overview.yaxis.axis_label = "cost / threshold"

    for ch in data.channels:
        force = ch.name == "force"
        signal_unit = data.force_unit if force else data.unit
        cost_unit = data.force_unit if force else data.cost_unit
        key = ch.name.replace("force", "F")
        # the signal: a joint's deviation and lever, the task force's estimate
        if ch.signal is not None:
            zero_lever = ch.lever is not None and np.nanmax(np.abs(ch.lever), initial=0.0) <= LEVER_FLOOR
            title = (f"{ch.label}: task force estimate" if force else
                     f"{ch.label}: deviation and lever length" + (" (lever 0: the task force has no arm about this "
                                                                  "joint)" if zero_lever else ""))
            p = panel(title)
            items = []
            r = p.line("x", add(f"{key}.signal", ch.signal), source=source, color=palette.DEVIATION, line_width=1)
            items.append(LegendItem(label=f"{'estimate' if force else 'deviation'} [{signal_unit}]", renderers=[r]))
            p.y_range = DataRange1d(renderers=[r])
            p.yaxis.axis_label = f"[{signal_unit}]"
            if ch.lever is not None and not zero_lever:
                p.extra_y_ranges = {"lever": DataRange1d()}
                lever = p.line("x", add(f"{key}.lever", 1000 * np.asarray(ch.lever, float)), source=source,
                               color=palette.LEVER, line_width=1, y_range_name="lever")
                p.extra_y_ranges["lever"].renderers = [lever]
                p.add_layout(LinearAxis(y_range_name="lever", axis_label="lever [mm]"), "right")
                items.append(LegendItem(label="lever length [mm]", renderers=[lever]))
            legend(p, items)
            p.add_tools(HoverTool(renderers=[r], tooltips=[("t", "@x{0.000} s"), (ch.label, f"$y{{0.000}} {signal_unit}")],
                                  mode="vline"))
        # the cost, its threshold and the alarms
        cost = np.where(ready, np.asarray(ch.cost, float), np.nan)
        log = log_scale(ch.cost[ready], ch.threshold)
        state = ("threshold profile" if ch.threshold_now is not None else f"threshold {ch.threshold:.4g} {cost_unit}") \
            if ch.on else "alarm off"
        p = panel(f"{ch.label}: cost ({state}{', log scale' if log else ''})", "log" if log else "linear")
        items = []
        r = p.line("x", add(f"{key}.cost", cost, positive=log), source=source, color=palette.COST, line_width=1)
        items.append(LegendItem(label=f"cost [{cost_unit}]", renderers=[r]))
        if ch.on:
            if ch.threshold_now is not None:
                limit = np.where(ready, np.asarray(ch.threshold_now, float), np.nan)
                th = p.line("x", add(f"{key}.threshold", limit, positive=log), source=source, color=palette.THRESHOLD,
                            line_dash="dashed", line_width=1)
                items.append(LegendItem(label="threshold (profile)", renderers=[th]))
            else:
                th = p.line([t0, t1], [ch.threshold, ch.threshold], color=palette.THRESHOLD, line_dash="dashed",
                            line_width=1)
                items.append(LegendItem(label="threshold", renderers=[th]))
        alarm_marks(p, ch, cost, items)
        legend(p, items)
        p.yaxis.axis_label = f"[{cost_unit}]"
        p.add_tools(HoverTool(renderers=[r], tooltips=[("t", "@x{0.000} s"), ("cost", f"$y{{0.000}} {cost_unit}")],
                              mode="vline"))
    plots[-1].xaxis.axis_label = "time [s]"
    source.data = columns
    panels = gridplot([[p] for p in plots], merge_tools=True, toolbar_location="right", sizing_mode="stretch_width")
    return column(([overview] if overview is not None else []) + [panels], sizing_mode="stretch_width"), grid


def report_page(data: ReportData, summary: Summary, pngs: dict[str, bytes]) -> str:
    """report.html's text: the verdict, the channels' table, the interactive panels, the PNG
    figures and summary.txt's text, in one file with Bokeh's JavaScript inline (bokeh.resources.INLINE): no network."""
    from bokeh.embed import file_html
    from bokeh.resources import INLINE
    layout, grid = _plots(data)
    shown = (f"every one of its {len(data.time)} samples" if len(grid.starts) == len(data.time) else
             f"{len(grid.x)} points for its {len(data.time)} samples (each point a bucket's lowest or highest value, "
             f"every sample within {decimate.DETAIL_SECONDS:g} s of an event or an alarm; summary and scores are "
             "taken on every sample)")
    meta = (f"{summary.samples} samples, {summary.duration:.2f} s, from {data.time[0]:.3f} to {data.time[-1]:.3f} s. "
            f"The panels below share one time axis: drag to pan, scroll to zoom, box-zoom with the toolbar's tool, "
            f"double-click or reset to see it all; a legend entry hides its line. They show {shown}.")
    header = (f"<h1>{html.escape(data.title)}</h1>{_verdict_html(verdict(data, summary))}"
              f"{_table_html(data, summary)}<p class='meta'>{html.escape(meta)}</p>")
    # summary.txt's text too, to copy from
    text = f"<details><summary>summary.txt</summary><pre>{html.escape(summary.text())}</pre></details>"
    return file_html(layout, resources=INLINE, title=data.title, template=TEMPLATE,
                     template_variables={"style": STYLE, "header": header, "footer": _figures_html(pngs) + text})
