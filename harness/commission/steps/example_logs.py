"""The logs of the README's "From your robot's logs": a UR10e's controller logs at 100 Hz in UR's
header-less CSV layout (time, q, qd, measured current, target current, target moment), made by
co-simulating RobotDynamics and writing what a real controller's logger does to them
(harness.sim.artefacts): a one-sample glitch of J2's target at the start/stop pose, transients
where a run starts and stops, dropped and duplicated samples, timestamp jitter.

``write_example_logs(folder)`` (``kamdtw example-logs --out FOLDER``) writes

    cell.toml         the cell file a user writes for such logs: the robot and the layout, no [task]
    logs/nominal0.csv the run to teach on
    logs/nominal1..3  three runs to calibrate on (place poses and timing varied)
    logs/nominal4.csv a held-out nominal run (no alarm expected)
    logs/bump.csv     a run in which the arm bumps a fixture (a collision on link 3)
    events.csv        when the bump happened, in the log's own clock

Every run is the same program of one cell (``GENERATOR``), each with its own noise seed; the logs
are a pure function of the seed. The project ships the ones seed 1 gives in examples/ur10e-logs/.

``write_transient_runs(folder, transients)`` writes nominal runs of one trajectory whose start and
stop transients differ in size (given per run) and sign (drawn per run and joint), and a bump run,
as a controller's logs of one program differ: what the splits of teach, calibrate and held-out
runs are measured on (tests/test_still_ends.py).
"""
from __future__ import annotations

import os
import tempfile
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ...fmi.files import write_atomic
from ...fmi.record import RunRecord
from ...sim.artefacts import Artefacts
from ...sim.artefacts import apply as apply_artefacts
from ..cell.cell_fmus import Cell, make_cell, run_cell
from ..cell.scenario_program import anomaly_intervals, build_program, program_targets, varied_timing
from ..cell.scenario import Scenario, parse_scenario

T0 = 3047.8161        # s: a UR controller's clock does not start at zero
BUMP = "bumped the fixture"

# The cell the logs come from: a UR10e carrying 5 kg between a pick and two places at 100 Hz, the
# arm starting and stopping at the pick. The collision is the one of logs/bump.csv.
GENERATOR = textwrap.dedent("""
    name = "UR10e pick and place, logged at 100 Hz"
    [cell]
    robot = "ur10e"
    step = 0.01
    seed = 1
    noise = 0.3
    [task]
    kind = "load-manipulation"
    pick = [0.0, -1.3, 1.6, -1.87, -1.57, 0.0]
    places = [[1.0, -1.1, 1.3, -1.77, -1.57, 0.0], [-0.9, -1.5, 1.9, -1.97, -1.57, 0.0]]
    payload_mass = 5.0
    payload_com = [0.0, 0.0, 0.05]
    move_time = 1.2
    dwell = 0.3
    [calibrate]
    pose_variation = 0.05
    timing_variation = 0.05
    [[anomaly]]
    kind = "collision"
    time = 4.1
    duration = 0.25
    force = [0.0, 80.0, 0.0]
    link = 3
    point = [0.0, 0.0, 0.2]
""")

# What the user's cell file says of these logs: the robot and the logs' layout; the detector's
# window in seconds (its samples follow from the logs' rate)
CELL_FILE = textwrap.dedent("""\
    # A UR10e's controller logs at 100 Hz, UR's header-less CSV layout
    [cell]
    robot = "ur10e"
    [recording]
    preset = "ur-csv"        # measured current against the controller's target current, A
    [detector]
    window = "0.5 s"         # 50 samples at 100 Hz
""")

# A real controller's logger: one glitch of J2's target at the start/stop pose (about the rated
# torque, as a UR10e logged 13 A for one sample), small transients as the drives enable and the
# brakes engage, a sample in 200 dropped or logged twice, 0.5 ms of timestamp jitter
ARTEFACTS = Artefacts(glitches=1, glitch_size=1.0, glitch_at="ends", glitch_joints=(2,), start_transient=0.01,
                      stop_transient=0.01, transient_time=0.3, drop=0.005, duplicate=0.005, jitter=0.0005)


@dataclass(frozen=True)
class ExampleLogs:
    """What write_example_logs wrote: the cell file, the logs by name and the events file."""
    cell: Path
    logs: dict[str, Path]
    events: Path


def generator_scenario(seed: int = 1) -> Scenario:
    """The cell the example logs are co-simulated on, with its noise seed."""
    return replace(parse_scenario(GENERATOR, "<example logs>"), seed=int(seed))


def ur_csv_text(record: RunRecord, torque_constant: np.ndarray, gear: np.ndarray, t0: float = T0) -> str:
    """A run's record in UR's header-less CSV: time, q1..n, qd1..n, measured current1..n, target
    current1..n, target moment1..n, as a UR controller writes them (currents in A at the motor:
    torque / (torque constant x gear))."""
    q, qd, tau, nominal = (record.joints(f"joint[k].{v}") for v in ("q", "qd", "tau", "tauNominal"))
    amperes = 1.0 / (np.asarray(torque_constant, float) * np.asarray(gear, float))
    values = np.column_stack([q, qd, tau * amperes, nominal * amperes, nominal])
    return "".join(f"{t0 + t:.4f}," + ",".join(f"{v:.6g}" for v in row) + "\n"
                   for t, row in zip(record.time, values))


def write_example_logs(folder: os.PathLike | str, seed: int = 1) -> ExampleLogs:
    """Co-simulate the example's runs and write them, with a controller log's artefacts, into folder
    (see the module's docstring); every file written whole or not at all."""
    folder = Path(folder)
    scenario = generator_scenario(seed)
    with tempfile.TemporaryDirectory(prefix="kamdtw-example-logs-") as work:
        return _write(folder, scenario, make_cell(scenario, work), seed)


def write_transient_runs(folder: os.PathLike | str, transients: Sequence[tuple[float, float]], seed: int = 1,
                         bump: tuple[float, float] = (0.03, 0.03)) -> ExampleLogs:
    """Nominal runs of the example's program, one trajectory (logs/run0.csv .. in folder), each with
    its own noise seed and the example's artefacts but its own start and stop transients
    (transients: per run, (start, stop) x the joints' rated torque, their signs drawn per run and
    joint), and logs/bump.csv, the example's bump with the transients bump; the cell file and
    events.csv as write_example_logs writes them."""
    folder = Path(folder)
    scenario = generator_scenario(seed)
    with tempfile.TemporaryDirectory(prefix="kamdtw-transient-runs-") as work:
        cell = make_cell(scenario, work)
        rng = np.random.default_rng(seed)
        nominal = build_program(replace(scenario, anomalies=[]))[0]
        runs: dict[str, tuple] = {f"run{i}": (nominal, None, replace(ARTEFACTS, start_transient=float(start),
                                                                    stop_transient=float(stop)))
                                  for i, (start, stop) in enumerate(transients)}
        program, anomalies = build_program(scenario)
        runs["bump"] = (program, anomalies, replace(ARTEFACTS, start_transient=float(bump[0]),
                                                    stop_transient=float(bump[1])))
        return _write_runs(folder, scenario, cell, runs, rng, program)


def _write(folder: Path, scenario: Scenario, cell: Cell, seed: int) -> ExampleLogs:
    rng = np.random.default_rng(seed)
    nominal = replace(scenario, anomalies=[])
    runs: dict[str, tuple] = {"nominal0": (build_program(nominal)[0], None, ARTEFACTS)}
    stated = program_targets(scenario)
    for i in range(1, 5):
        places = stated + rng.uniform(-scenario.pose_variation, scenario.pose_variation, stated.shape)
        runs[f"nominal{i}"] = (build_program(nominal, places, varied_timing(scenario, rng))[0], None, ARTEFACTS)
    program, anomalies = build_program(scenario)
    runs["bump"] = (program, anomalies, ARTEFACTS)
    return _write_runs(folder, scenario, cell, runs, rng, program)


def _write_runs(folder: Path, scenario: Scenario, cell: Cell, runs: dict[str, tuple], rng: np.random.Generator,
                bump_program) -> ExampleLogs:
    """Each run {name: (program, anomalies, artefacts)} co-simulated on the cell (noise seed the
    scenario's + 10 per run, in order) and written to logs/<name>.csv in UR's layout with its
    artefacts (drawn from rng, run after run); events.csv the bump program's anomaly, and the cell file."""
    drive = cell.robot.drive
    rated = drive.rated_current * drive.torque_constant * drive.gear
    rated_values = {"joint[k].tau": rated, "joint[k].tauNominal": rated}
    logs: dict[str, Path] = {}
    for i, (name, (run_program, run_anomalies, artefacts)) in enumerate(runs.items()):
        record = run_cell(cell, run_program, run_anomalies, seed=scenario.seed + 10 * i, label=name)
        logged, _, _ = apply_artefacts(record, artefacts, rng, rated_values)
        logs[name] = folder / "logs" / f"{name}.csv"
        logs[name].parent.mkdir(parents=True, exist_ok=True)
        write_atomic(logs[name], ur_csv_text(logged, drive.torque_constant, drive.gear))
    [(start, end, _)] = anomaly_intervals(scenario, bump_program)
    events = folder / "events.csv"
    write_atomic(events, f"start,end,label\n{T0 + start:.4f},{T0 + end:.4f},{BUMP}\n")
    cell_file = folder / "cell.toml"
    write_atomic(cell_file, CELL_FILE)
    return ExampleLogs(cell_file, logs, events)
