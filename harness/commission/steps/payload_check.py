"""The carried payload identified from a teach run and set beside the one the cell states.

A simulated cell's teach run is its nominal cycle: its q, the robot's qd and qdd and the
deviations (tau - tauNominal) where the program holds the payload (payload.attached). A recording
gives its q, its qd and qdd where the log has them (else a Savitzky-Golay filter of q, as for the
log's nominal: harness.commission.recording_layout.derivatives) and its deviations; where the
payload is held is found from the deviations themselves (harness.model.payload.carried_samples).
The fit is harness.model.payload.identify_payload's.
"""
from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence

import numpy as np

from ...model.payload import PayloadEstimate, carried_samples, identify_payload
from ..logs.recording_layout import Layout
from ..cell.scenario import Scenario

LOAD_TASK = "load-manipulation"     # the task whose cells state a carried payload


def states_payload(scenario: Scenario) -> bool:
    """Whether the cell states a carried payload (a load-manipulation [task])."""
    return scenario.task == LOAD_TASK and scenario.targets is not None


def cell_payload(scenario: Scenario, work_dir: os.PathLike | str | None = None) -> PayloadEstimate:
    """The payload identified from a simulated cell's teach run (its nominal cycle, as kamdtw teach
    runs it; work_dir: where the cell's FMUs are built, default a temporary folder)."""
    from ..cell.cell_fmus import make_cell, run_cell
    from ..cell.scenario_program import build_program
    from .sources import nominal_scenario
    if not states_payload(scenario):
        raise ValueError(f"{scenario.source or scenario.name}: only a {LOAD_TASK} cell carries a payload "
                         "(give --recording for a log)")
    with tempfile.TemporaryDirectory() as tmp:
        cell = make_cell(scenario, tmp if work_dir is None else work_dir)
        program, _ = build_program(nominal_scenario(scenario))
        rec = run_cell(cell, program, label="identify-payload")
    q, qd, qdd = (rec.joints(f"joint[k].{x}") for x in ("q", "qd", "qdd"))
    deviation = rec.joints("joint[k].tau") - rec.joints("joint[k].tauNominal")
    return identify_payload(cell.robot, q, qd, qdd, deviation, program.events["payload.attached"])


def recorded_payload(scenario: Scenario, recordings: Sequence[os.PathLike | str],
                     segments: Sequence[tuple[float | None, float | None]] | None = None,
                     layout: Layout | str | None = None) -> PayloadEstimate:
    """The payload identified from recordings of the cell's robot (each, or each segment of it:
    from, to in the file's time; default the cell's [recording].teach), read as kamdtw teach reads
    them; the samples that carry it found in each piece."""
    from .from_recordings import cell_layout, cut, load_recording
    from ..logs.recording_layout import derivatives
    from ..cell.robot_table import scenario_robot
    robot = scenario_robot(scenario)
    parts = []
    for path in recordings:
        rec = load_recording(path, scenario, layout, robot)
        lay = cell_layout(scenario, layout, path)
        for piece in cut(rec, segments if segments else lay.teach):
            qd, qdd, _ = derivatives(piece, lay.filter_window)
            deviation = piece.tau - piece.tau_nominal
            parts.append((piece.q, qd, qdd, deviation, carried_samples(robot, piece.q, qd, qdd, deviation)))
    q, qd, qdd, deviation, carried = (np.concatenate(x) for x in zip(*parts))
    return identify_payload(robot, q, qd, qdd, deviation, carried)


def payload_report(scenario: Scenario, estimate: PayloadEstimate) -> tuple[list[str], list[str]]:
    """(lines, warnings) to print: the identified payload and, for a cell that states one, the
    stated payload and where the two differ beyond the estimate's uncertainty."""
    lines = [f"payload identified: {estimate.summary()}"]
    warnings = []
    if states_payload(scenario):
        com = ", ".join(f"{1e3 * v:.1f}" for v in scenario.payload_com)
        lines.append(f"payload stated: {scenario.payload_mass:.3f} kg, centre of mass [{com}] mm (TCP frame)")
        warnings = [f"the payload identified differs from the cell's: {m}" for m in
                    estimate.mismatches(scenario.payload_mass, scenario.payload_com)]
    return lines, warnings
