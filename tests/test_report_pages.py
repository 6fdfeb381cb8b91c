"""The reports' pages in a real browser (headless chromium, tests/browser.py): monitor's and
replay's report.html and commission's commissioning.html open without a network, write nothing to
the console but Bokeh's notes, show the verdict and every channel, and draw every panel's colours.
A screenshot of each is kept: in pytest's temporary folder (report-pages0/), or in the folder
given by --keep-screenshots DIR. The hour-long replay's report (tests/long_run.py) is built and
drawn too, its build time, size and drawing time printed (not asserted).

Chromium is Debian's package (.ci/install-tools installs it); without it these tests skip."""
import html
import json
import re
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from harness import cli
from harness import _palette as palette
from harness.commission.cell.scenario import load_scenario

sys.path.insert(0, str(Path(__file__).resolve().parent))
from browser import chromium, render  # noqa: E402

pytestmark = pytest.mark.skipif(chromium() is None, reason="no chromium (Debian's chromium package; "
                                                            ".ci/install-tools installs it): the pages are not opened")
BUILT_IN = Path(__file__).resolve().parents[1] / "harness" / "commission" / "cell" / "scenarios"
JOINTS = [f"J{k}" for k in range(1, 7)]


@pytest.fixture(scope="module")
def shots(request, tmp_path_factory) -> Path:
    """Where the screenshots are kept."""
    keep = request.config.getoption("--keep-screenshots")
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        return Path(keep)
    return tmp_path_factory.mktemp("report-pages")


@pytest.fixture(scope="module")
def commissioned(tmp_path_factory) -> tuple[Path, Path]:
    """A small load-manipulation cell (two places, a collision at 1.2 s, two calibration runs),
    commissioned by kamdtw commission: the cell file and its folder."""
    folder = tmp_path_factory.mktemp("cell")
    text = (BUILT_IN / "load-manipulation.toml").read_text()
    text = re.sub(r"places = \[\[.*?\]\]\n", "places = [[0.9, 0.7, 0.9, 0.0, 0.8, 0.0], [-0.8, 0.6, 1.1, 0.0, 0.6, 0.0]]\n",
                  text, flags=re.S)
    cell = folder / "cell.toml"
    cell.write_text(text.replace("runs = 10", "runs = 2").replace("time = 3.3", "time = 1.2"))
    assert load_scenario(cell).anomalies
    assert cli.main(["-q", "commission", str(cell), "--out", str(folder / "out"), "--no-package"]) == 0
    return cell, folder / "out"


@pytest.fixture(scope="module")
def monitored(commissioned) -> Path:
    cell, out = commissioned
    assert cli.main(["-q", "monitor", str(cell), "--reference", str(out / "reference.csv"), "--thresholds",
                     str(out / "thresholds.json"), "--out", str(out.parent / "monitored")]) == 0
    return out.parent / "monitored"


def _colours_drawn(png: Path, colours, tolerance: int = 24) -> dict[str, int]:
    """How many pixels of the screenshot are each of these colours (within tolerance per channel)."""
    with Image.open(png) as image:
        pixels = np.asarray(image.convert("RGB"), int)
    counts = {}
    for colour in colours:
        rgb = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)])
        counts[colour] = int((np.abs(pixels - rgb).max(axis=2) <= tolerance).sum())
    return counts


def _verdict(dom: str) -> str:
    match = re.search(r'<div class="verdict (\w+)" id="verdict"[^>]*><h2[^>]*>(.*?)</h2>', dom, re.S)
    assert match, "no verdict on the page"
    return match.group(1), html.unescape(match.group(2))


def _channel_rows(dom: str) -> list[str]:
    return re.findall(r"<tr class=\"[\w ]*\"><td>([^<]+)</td>", dom)


def _assert_report_drawn(page: Path, shot: Path):
    rendered = render(page, shot, height=3600)
    rendered = replace(rendered, dom=html.unescape(rendered.dom))
    assert rendered.errors == [], rendered.errors
    assert rendered.idle_ms is not None, f"Bokeh never drew its document: {rendered.console}"
    # every panel drew its lines: the deviation, the lever, the cost, the threshold, the alarm marks
    counts = _colours_drawn(shot, [palette.DEVIATION, palette.LEVER, palette.COST, palette.ALARM])
    assert all(n > 200 for n in counts.values()), counts
    # Bokeh's panels are its root's children, drawn in shadow DOM: the root was filled
    assert re.search(r'data-root-id="[^"]+"[^>]*>\s*<div', rendered.dom) or "bk-" in rendered.dom
    return rendered


def test_the_monitor_report_opens_in_a_browser_with_its_verdict_and_every_channel(monitored, shots):
    summary = (monitored / "summary.txt").read_text()
    rendered = _assert_report_drawn(monitored / "report.html", shots / "monitor-report.png")
    level, headline = _verdict(rendered.dom)
    # the summary (every sample scored) says detected: the page's verdict says so, in the colour of a pass
    detected = re.search(r"^(collision.*) at ([\d.]+) s: detected after (\d+) ms on (.*)$", summary, re.M)
    assert detected, summary
    false_alarms = int(re.search(r"^false alarms: (\d+) samples", summary, re.M).group(1))
    if false_alarms == 0:
        assert level == "good" and headline.startswith(f"Detected: {detected.group(1)} at {float(detected.group(2)):.3f} s, "
                                                       f"after {detected.group(3)} ms on ")
    else:
        assert level == "warn" and "false alarms" in headline
    assert _channel_rows(rendered.dom) == JOINTS + ["task force"]
    assert "The thresholds' calibration (leave one run out) expects false alarms in" in rendered.dom
    print(f"\nmonitor report: {shots / 'monitor-report.png'}, Bokeh drew it in {rendered.idle_ms} ms")


def test_a_replay_without_events_says_alarms_not_false_alarms(commissioned, monitored, shots, tmp_path):
    cell, out = commissioned
    assert cli.main(["-q", "replay", str(monitored / "recording.csv"), str(cell), "--reference",
                     str(out / "reference.csv"), "--thresholds", str(out / "thresholds.json"),
                     "--out", str(tmp_path / "replayed")]) == 0
    summary = (tmp_path / "replayed" / "summary.txt").read_text()
    rendered = _assert_report_drawn(tmp_path / "replayed" / "report.html", shots / "replay-report.png")
    level, headline = _verdict(rendered.dom)
    alarms = int(re.search(r"^alarms: (\d+) samples, first at ([\d.]+) s", summary, re.M).group(1))
    assert alarms > 0 and level == "warn"
    assert headline.startswith("Alarms on ") and "the recording's events are not known" in headline
    assert "false" not in headline
    assert _channel_rows(rendered.dom) == JOINTS + ["task force"]


def test_the_commissioning_page_opens_with_its_verdict_steps_figures_and_channels(commissioned, shots):
    _, out = commissioned
    shot = shots / "commissioning.png"
    rendered = render(out / "commissioning.html", shot, height=5200)
    rendered = replace(rendered, dom=html.unescape(rendered.dom))
    assert rendered.errors == [] and rendered.console == [], rendered.console
    level, headline = _verdict(rendered.dom)
    assert level == "good" and headline == "Commissioned: every step run passed its check."
    steps = re.findall(r'<h2 id="step-([\w-]+)">Step (\d)', rendered.dom)
    assert steps == [("identify", "1"), ("teach", "2"), ("force", "3"), ("check-reference", "4"), ("calibrate", "5"),
                     ("package", "6")]
    rows = re.findall(r"<tr><td>([^<]+)</td><td>([^<]+)</td>", rendered.dom)
    thresholds = json.loads((out / "thresholds.json").read_text())
    assert rows == [(f"J{k}", f"{v:.4g}") for k, v in enumerate(thresholds["thresholds"], 1)] + [
        ("task force", f"{thresholds['force_threshold']:.4g}")]
    assert len(re.findall(r'<img alt="(force|reference|calibration)" src="data:image/png;base64,', rendered.dom)) == 3
    # the figures were decoded and drawn: their deviation, lever and cost colours are on the screen
    counts = _colours_drawn(shot, [palette.DEVIATION, palette.LEVER, palette.COST])
    assert all(n > 200 for n in counts.values()), counts
    print(f"\ncommissioning page: {shot}")


def test_an_hour_long_replay_report_builds_and_draws(shots, tmp_path):
    """450 000 samples at 125 Hz on 6 joints: the report's build time and size and the browser's
    drawing time are printed; what is asserted is that it draws whole, every alarm marked."""
    from long_run import HOUR, build
    files, seconds = build(tmp_path / "hour")
    size = files.html.stat().st_size
    rendered = render(files.html, shots / "hour-long-report.png", height=1800)
    assert rendered.errors == [] and rendered.idle_ms is not None, rendered.console
    assert _channel_rows(rendered.dom) == JOINTS + ["task force"]
    level, headline = _verdict(rendered.dom)
    assert level == "warn" and headline == "Detected 3 of 3 events, and false alarms on J5"
    counts = _colours_drawn(shots / "hour-long-report.png", [palette.COST, palette.ALARM])
    assert all(n > 200 for n in counts.values()), counts
    report = (f"\nhour-long replay ({HOUR} samples): report built in {seconds:.1f} s, report.html "
              f"{size / 1e6:.1f} MB, drawn by chromium in {rendered.idle_ms / 1000:.1f} s "
              f"({rendered.seconds:.1f} s for both chromium runs); screenshot {shots / 'hour-long-report.png'}")
    print(report)
    (shots / "hour-long-report.txt").write_text(report.lstrip() + "\n")


def test_the_browser_check_sees_a_console_error_and_a_page_that_never_draws(tmp_path):
    """The check above can fail: a page that writes to its console, or throws, is caught."""
    page = tmp_path / "broken.html"
    page.write_text("<!DOCTYPE html><html><body><p>x</p><script>console.error('drawn wrong'); no_such();"
                    "</script></body></html>")
    rendered = render(page, tmp_path / "broken.png", height=300)
    assert rendered.errors == ["drawn wrong", "Uncaught ReferenceError: no_such is not defined"]
    assert rendered.idle_ms is None
