"""A simulated cell as the commissioning steps' source of samples (harness.commission.steps.sources.
SimulatedCell; the steps are in harness.commission.steps.pipeline):

teach      the cell's nominal cycle with teach on: the reference the detector FMU writes (teach_cell)
calibrate  nominal cycles with noise and pose and timing variation (nominal_cycles)
monitor    the scenario (its anomalies injected) with the detector in the loop (monitored_cycle)
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ...detect.reference import read_reference, read_reference_samples
from ...fmi.driver import FmuError
from ..cell.cell_fmus import make_cell, run_cell
from ..cell.scenario_program import anomaly_intervals, build_program, program_targets, varied_timing
from ..logs.recording_layout import warn_mismatches
from ..cell.scenario import Scenario
from .sources import NominalRuns, SimulatedCell, Watch, WatchedRun, absolute_reference, nominal_scenario

MONITOR_SEED_OFFSET = 7    # monitor's noise seed is the scenario's plus this (the calibration runs' are +100...)


class TeachError(RuntimeError):
    """The detector FMU did not store the taught reference; the message says why."""


def _file_signature(path: Path):
    """What changes when a file is written or replaced (None: no such file)."""
    try:
        st = path.stat()
    except FileNotFoundError:
        return None
    return st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns


def teach_cell(scenario: Scenario, out_dir: os.PathLike | str) -> Path:
    """The nominal cycle with teach on; the detector FMU writes out_dir/reference.csv. Raises
    TeachError unless that file was written by this run and holds the taught reference (an FMU
    that cannot write it says so with fmi2Error, and the old file stays in place)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cell = make_cell(scenario, out_dir)
    program, _ = build_program(nominal_scenario(scenario))
    reference = (out_dir / "reference.csv").resolve()
    before = _file_signature(reference)
    try:
        rec = run_cell(cell, program, detector=cell.detector.replace(reference_output_file=str(reference)),
                       teach=np.ones(len(program.t), bool), label="teach")
    except FmuError as exc:
        if str(reference) in str(exc):
            raise TeachError(f"detector: {exc}") from None     # "... the taught reference was not stored: ..."
        raise
    warned = [m.message for m in rec.messages if m.instance == "detector" and m.status != "OK"]
    failed = [w for w in warned if "reference file" in w or str(reference) in w]
    if failed:
        raise TeachError(f"the detector FMU did not store the taught reference: {'; '.join(failed)}")
    if not reference.is_file() or _file_signature(reference) == before:
        said = f" (the detector FMU warned: {'; '.join(warned)})" if warned else ""
        raise TeachError(f"the reference '{reference}' was not written by this run{said}")
    taught = int(rec["referenceLength"][-1])
    try:
        stored = len(read_reference(reference)[0])
    except ValueError as exc:
        raise TeachError(f"the reference written is unreadable: {exc}") from None
    if stored != taught:
        raise TeachError(f"the reference '{reference}' holds {stored} samples, the detector taught {taught}")
    _state_rate_and_unit(reference, scenario)
    return reference


def _state_rate_and_unit(reference: Path, scenario: Scenario) -> None:
    """Add the sample step and unit of a simulated cell to the header comment of the reference the
    FMU wrote (the same samples), so that replaying a recording of another rate or unit is warned of."""
    from ...detect.reference import write_reference
    from ..logs.recording_layout import reference_comment
    q, deviation, qd, qdd = read_reference_samples(reference)
    write_reference(reference, q, deviation,
                    reference_comment(scenario.step, "N·m", f"simulated: {scenario.name} ({scenario.source})"),
                    qd=qd, qdd=qdd)


def nominal_cycles(source: SimulatedCell, reference: os.PathLike | str, out_dir: os.PathLike | str) -> NominalRuns:
    """The cell's scenario.calibrate_runs nominal cycles with noise, varied poses (up to
    +-pose_variation rad) and varied timing (move times and dwells by up to +-timing_variation, waits
    of up to `pause` s at the pick), the detector matching them against the reference: calibrate's
    nominal runs. ValueError for a cell without a [task]."""
    scenario = source.scenario
    out_dir = Path(out_dir)
    places = program_targets(scenario)              # ValueError for a cell without a [task]
    cell = make_cell(scenario, out_dir)
    rng = np.random.default_rng(scenario.seed + 1000)
    records = []
    for i in range(scenario.calibrate_runs):
        varied = places + rng.uniform(-scenario.pose_variation, scenario.pose_variation, places.shape)
        program, _ = build_program(nominal_scenario(scenario), varied, varied_timing(scenario, rng))
        out = run_cell(cell, program, detector=cell.detector.replace(reference_file=absolute_reference(reference)),
                       seed=scenario.seed + 100 + i, label=f"calibrate {i + 1}/{scenario.calibrate_runs}")
        records.append(out)
    return NominalRuns(records, cell.detector, cell.robot, scenario.step,
                       variation=(scenario.pose_variation, scenario.timing_variation, scenario.pause))


def monitored_cycle(reference: os.PathLike | str, watch: Watch, folder: Path, *, targets: ArrayLike | None = None,
                    title: str | None = None, seed_offset: int = MONITOR_SEED_OFFSET) -> WatchedRun:
    """The scenario (watch.scenario) with its anomalies (targets replace its places/poses), the
    detector in the loop with the watch's thresholds, the cell's FMUs built in folder: monitor's run,
    scored against the anomalies the scenario injects."""
    scenario = watch.scenario
    cell = make_cell(scenario, folder)
    program, anomalies = build_program(scenario, targets)
    warn_mismatches(reference, scenario.step, "N·m", f"the simulated cell '{scenario.name}'")
    rec = run_cell(cell, program, anomalies, cell.detector.with_params({
                       "referenceFile": absolute_reference(reference), **watch.params(cell.robot.n_joints)}),
                   seed=scenario.seed + seed_offset, label="monitor")
    # the scenario names every anomaly it injects: an alarm outside them is a false alarm
    return WatchedRun(rec, cell.detector, anomaly_intervals(scenario, program), title or f"{scenario.name}: monitor")
