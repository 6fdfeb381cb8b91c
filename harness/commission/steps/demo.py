"""The built-in demo cell: a Denso VP-6242 doing load manipulation (the paper's section 4.1),
commissioned virtually with the same steps as the kamdtw subcommands.

The scenario (harness/scenarios/load-manipulation.toml): one pick position, six place positions,
a 2 kg load. RobotDynamics runs the cell (servo, payload, sensor noise) and feeds KaMdtwDetector at
the VP-6242's 8 ms b-CAP cycle. The detector is taught one cycle, calibrated on nominal cycles with
noise and varied place poses, then monitors a cycle with other place positions (no alarm expected)
and the scenario's cycle with a collision (an alarm expected, and its delay reported).
"""
from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..cell.scenario import Scenario, load_scenario
from ..cell.scenario_program import program_targets
from .pipeline import Run, calibrate, monitor, teach
from .thresholds_file import Calibration


@dataclass(frozen=True)
class Demo:
    """What the demo did: its scenario, the taught reference, the calibration, and the two monitored runs."""
    scenario: Scenario
    reference: Path
    calibration: Calibration
    other_places: Run       # the nominal cycle at other place positions: no alarm expected
    collision: Run          # the scenario's cycle with its collision: an alarm expected


def run_demo(out_dir: os.PathLike | str = Path("kamdtw-demo"), seed: int = 1,
             say: Callable[[str], object] = print) -> Demo:
    """The demo; say(line) tells each step (the last line, the reports' paths, is printed always)."""
    out_dir = Path(out_dir)
    scenario = load_scenario("load-manipulation")
    scenario = replace(scenario, seed=seed)
    say(f"scenario: {scenario.source}")
    reference = teach(scenario, out_dir)
    say(f"teach: reference -> {reference}")
    cal = calibrate(scenario, reference, out_dir)
    thresholds = np.array(cal.thresholds)
    say("calibrate: thresholds " + ", ".join(f"J{k + 1} {v:.2f}" if v > 0 else f"J{k + 1} off"
                                               for k, v in enumerate(thresholds))
          + (f", task force {cal.force_threshold:.2f}" if cal.force_threshold > 0 else "")
          + f"; expected false alarms {100 * cal.false_alarm_rate.samples:.2f} % of samples")
    rng = np.random.default_rng(seed + 2000)
    places = program_targets(scenario)
    other_places = places + rng.uniform(-scenario.pose_variation, scenario.pose_variation, places.shape)
    nominal = monitor(replace(scenario, anomalies=[]), reference, thresholds, out_dir / "other-places", other_places,
                      f"{scenario.name}: other place positions", seed_offset=20, force_threshold=cal.force_threshold,
                      false_alarms=cal.false_alarm_rate)
    other = nominal.report.summary_data
    say(f"monitor, other place positions: {other.false_alarm_samples} alarm samples "
        f"-> {nominal.report.html}")
    hit = monitor(scenario, reference, thresholds, out_dir / "collision", title=f"{scenario.name}: collision",
                  seed_offset=30, force_threshold=cal.force_threshold, false_alarms=cal.false_alarm_rate)
    summary = hit.report.summary_data
    for a in summary.anomalies:
        if a["detected"]:
            say(f"monitor, {a['label']} at t = {a['start']} s: alarm after {1000 * a['delay']:.0f} ms on joints "
                f"{a['joints']} -> {hit.report.html}")
        else:
            say(f"monitor, {a['label']} at t = {a['start']} s: NOT detected -> {hit.report.html}")
    print(f"report: {hit.report.html} (and {nominal.report.html})")
    return Demo(scenario, reference, cal, nominal, hit)
