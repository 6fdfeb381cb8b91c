"""The colours, line styles and markers of every figure the package draws: one fixed palette, so
that up to 24 series (the detection benchmark's detectors, a report's channels) each have a colour
of their own, and a dash pattern and marker that tell neighbours apart where colours are close or
lines lie on one another. Also the colours a report gives its recurring meanings (the deviation,
the lever, the cost, an alarm, an anomaly's window, a verdict)."""
from __future__ import annotations

from dataclasses import dataclass

# Paul Tol's "muted" scheme (distinct for colour-blind readers) with black, his "vibrant" orange and
# blue, in an order where neighbours differ in lightness as well as hue; then his vibrant magenta, grey
# and cyan for the 13th to 15th series, his "light" scheme's blue, orange and olive for the 16th to 18th,
# its mint, pear and pink for the 19th to 21st, and his "high-contrast" blue, yellow and red for the 22nd to 24th
PALETTE = ("#332288", "#EE7733", "#117733", "#CC6677", "#88CCEE", "#000000",
           "#999933", "#AA4499", "#44AA99", "#882255", "#DDCC77", "#0077BB",
           "#EE3377", "#BBBBBB", "#33BBEE", "#77AADD", "#EE8866", "#AAAA00",
           "#44BB99", "#BBCC33", "#FFAABB", "#004488", "#DDAA33", "#BB5566")
# matplotlib dash patterns; 5 of them against 24 colours: no two series within 5 of each other share one
DASHES = ("-", "--", "-.", ":", (0, (5, 1, 1, 1, 1, 1)))
BOKEH_DASHES = ("solid", "dashed", "dashdot", "dotted", "dotdash")
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "h", "*", "p", "d", "H", "8", "x", "+", "1",
           "2", "3", "4", "|", "_", (7, 0, 0))

# what a report's colours mean, everywhere
DEVIATION = "#EE7733"       # a joint's deviation, the task force's estimate (the measured signal)
LEVER = "#0077BB"           # the equivalent lever length
COST = "#117733"            # a channel's matching cost
THRESHOLD = "#000000"       # its threshold (dashed)
ALARM = "#CC3311"           # alarm samples and marks
ANOMALY = "#CC3311"         # an anomaly's (an event's) window, shaded
VERDICT = {"good": "#1b7a3a", "bad": "#b3261e", "warn": "#9a6700"}   # a verdict's colour: passed, failed, doubtful


@dataclass(frozen=True)
class SeriesStyle:
    """How the i-th of several series is drawn: colour, dash (matplotlib's and Bokeh's name) and marker."""
    color: str
    dash: str | tuple
    bokeh_dash: str
    marker: str | tuple       # a matplotlib marker: its name, or (sides, style, angle)


def series_style(i: int) -> SeriesStyle:
    """The style of series i (0-based); distinct for i < 24 (PALETTE), repeating after."""
    return SeriesStyle(PALETTE[i % len(PALETTE)], DASHES[i % len(DASHES)], BOKEH_DASHES[i % len(BOKEH_DASHES)],
                       MARKERS[i % len(MARKERS)])
