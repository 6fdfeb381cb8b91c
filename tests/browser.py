"""A page opened in a real browser: Debian's chromium, headless, driven by its own command line
(--dump-dom for the page as drawn, --screenshot for a picture of it, --enable-logging=stderr for
what the page wrote to its console). Headless chromium logs every console message at one level, so
a page here must write nothing to its console but Bokeh's own two notes (its log level, and the
moment its document is drawn: "document idle at N ms")."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

CONSOLE = re.compile(r':CONSOLE[:(]\d+\)?\] "(.*)", source: (.*) \(\d+\)$')
BOKEH_NOTES = re.compile(r"^\[bokeh [\d.]+\] (setting log level to: '\w+'|document idle at \d+ ms)$")
IDLE = re.compile(r"document idle at (\d+) ms")


def chromium() -> str | None:
    """The chromium executable (Debian's chromium package), or None where there is none."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


@dataclass(frozen=True)
class Rendered:
    """What chromium made of a page: its DOM once drawn, its console messages, the ones that are not
    Bokeh's notes (errors: a report writes nothing else), when Bokeh's document was drawn (ms after
    the page started, None if it never was), the screenshot and the wall time both runs took."""
    dom: str
    console: list[str]
    errors: list[str]
    idle_ms: int | None
    screenshot: Path
    seconds: float


def _run(args: list[str], timeout: float) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory(prefix="kamdtw-chromium-") as profile:
        # a profile of its own: no state shared with another run, nothing left behind
        command = [chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                   "--no-first-run", "--disable-extensions", "--disable-background-networking",
                   f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0", *args]
        return subprocess.run(command, capture_output=True, text=True, timeout=timeout,
                              env={**os.environ, "LANG": "C.UTF-8"})


def render(page: os.PathLike | str, screenshot: os.PathLike | str, width: int = 1400, height: int = 2400,
           budget_ms: int = 30_000, timeout: float = 180.0) -> Rendered:
    """Open the page in headless chromium: its DOM and console (--dump-dom), then a screenshot of
    width × height pixels (--screenshot). budget_ms: the virtual time the page gets to draw."""
    url = Path(page).resolve().as_uri()
    start = time.perf_counter()
    dumped = _run([f"--virtual-time-budget={budget_ms}", "--dump-dom", url], timeout)
    console = [m.group(1) for line in dumped.stderr.splitlines() if (m := CONSOLE.search(line))]
    shot = _run([f"--virtual-time-budget={budget_ms}", f"--window-size={width},{height}",
                 f"--screenshot={Path(screenshot).resolve()}", url], timeout)
    seconds = time.perf_counter() - start
    if not Path(screenshot).is_file():
        raise RuntimeError(f"chromium made no screenshot of {page}: {shot.stderr[-2000:]}")
    idle = next((int(m.group(1)) for c in console if (m := IDLE.search(c))), None)
    return Rendered(dumped.stdout, console, [c for c in console if not BOKEH_NOTES.match(c)], idle,
                    Path(screenshot), seconds)
