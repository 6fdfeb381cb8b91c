"""An hour-long replay's report: the detector's signals of a recording of 450 000 samples at 125 Hz
on 6 joints (a 12 s cycle over and over, sensor noise, three collisions and one alarm no event
explains), made up here since only the report's build is measured, and the report built from them.

Run as a script it prints the build's time and the page's size (and, where chromium is there, how
long the browser takes to draw it):

    python tests/long_run.py [--out FOLDER] [--samples N]
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from harness.commission.reports import report  # noqa: E402
from harness.fmi.record import RunRecord  # noqa: E402

STEP = 0.008                # s: 125 Hz
HOUR = 450_000              # samples: an hour at 125 Hz
THRESHOLD = 3.0             # the joints' (N)
FORCE_THRESHOLD = 60.0


def long_run(samples: int = HOUR, joints: int = 6, seed: int = 0) -> tuple[RunRecord, np.ndarray, list]:
    """The detector's outputs over a long recording (rec, as the detector gives them), the joints'
    thresholds and the (start, end, label) events: a 12 s cycle of six moves repeated, the
    deviation a load's torque through each joint's lever plus noise, the costs the residual's
    running mean with collisions that raise them above the thresholds; one alarm outside them."""
    rng = np.random.default_rng(seed)
    t = (np.arange(samples) + 1) * STEP
    phase = (t % 12.0) / 12.0 * 6
    move = np.clip(np.abs(np.sin(np.pi * phase)) * 1.5, 0, 1)
    lever = np.column_stack([0.3 * np.abs(np.sin(np.pi * phase + k)) * (k != 5) for k in range(joints)])
    load = -20.0 * (np.floor(phase) % 2)[:, None]
    deviation = load * lever + 0.05 * rng.standard_normal((samples, joints)) + 0.2 * move[:, None]
    base = 1.0 + 0.2 * np.abs(np.sin(0.1 * t))[:, None] + 0.05 * rng.standard_normal((samples, joints))
    cost = np.abs(base)
    events = [(600.0, 600.25, "collision 1"), (1800.0, 1800.25, "collision 2"), (3000.0, 3000.25, "collision 3")]
    for start, end, _ in events:
        hit = (t >= start) & (t <= end + 0.4)
        cost[hit, :3] += 40.0 * np.exp(-(t[hit, None] - start) / 0.2)
    stray = (t >= 2400.0) & (t <= 2400.1)
    cost[stray, 4] += 5.0
    ready = t > 0.32
    cost[~ready] = 0.0
    thresholds = np.full(joints, THRESHOLD)
    alarm = (cost > thresholds) & ready[:, None]
    force_cost = np.where(ready, 20.0 + 5 * np.abs(np.sin(np.pi * phase)), 0.0)
    per_joint = {"deviation": deviation, "lever": lever, "scaled": deviation, "cost": cost, "alarm": alarm,
                 "matchStart": np.zeros((samples, joints)), "matchEnd": np.full((samples, joints), 40.0)}
    rec = RunRecord.of(t, {f"joint[k].{name}": values for name, values in per_joint.items()},
                       {"ready": ready, "alarm": alarm.any(axis=1),
                        "force.estimate": -20.0 * (np.floor(phase) % 2) + 0.1 * rng.standard_normal(samples),
                        "force.cost": force_cost, "force.alarm": force_cost > FORCE_THRESHOLD})
    return rec, thresholds, events


def build(out: Path, samples: int = HOUR) -> tuple[report.ReportFiles, float]:
    """The long run's report in out, and how long its build took (s)."""
    rec, thresholds, events = long_run(samples)
    start = time.perf_counter()
    files = report.write_report(out, rec, thresholds, events, f"replay of an hour-long log ({samples} samples)",
                                force_threshold=FORCE_THRESHOLD)
    return files, time.perf_counter() - start


def main() -> None:
    """Build the long report and say what it took (see the module's notes)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="the report's folder (default: a temporary one)")
    parser.add_argument("--samples", type=int, default=HOUR)
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="kamdtw-long-report-"))
    files, seconds = build(out, args.samples)
    print(f"{args.samples} samples: report built in {seconds:.1f} s; report.html {files.html.stat().st_size / 1e6:.1f} MB"
          f" -> {files.html}")
    from browser import chromium, render
    if chromium() is not None:
        page = render(files.html, out / "report.png", height=1600)
        print(f"chromium: drawn in {page.seconds:.1f} s, {len(page.errors)} console errors")


if __name__ == "__main__":
    main()
