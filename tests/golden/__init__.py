"""Golden traces of both FMUs: a short deterministic run of each, from fixed start values and inputs,
whose outputs are committed beside its inputs (as the Modelica Reference-FMUs keep <Model>_in.csv and
<Model>_out.csv), so that any change of what an FMU puts out shows in review as a diff of its trace.

Files here, per FMU:

- ``<Model>_in.csv``: the inputs, one row per communication point (time 0, h, 2h, ...), each set
  before the step from that time;
- ``<Model>_out.csv``: the outputs after initialization (time 0) and after each step, as
  ``fmpy.simulate_fmu`` gives them (a user's fmpy run, the FMU as ``kamdtw build`` writes it);
- ``KaMdtwDetector_reference.csv``: the reference file the detector's run reads.

The start values are ``Trace.start`` below. Reals are written as Python's repr (the shortest
decimal that reads back to the same double), so a trace compares bit for bit; inputs are rounded to
a few decimals, which every importer reads to the same double. Regenerate after an intended change of
the outputs, and review the diff::

    python -m tests.golden --update
"""
from __future__ import annotations

import contextlib
import csv
import io
import sysconfig
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from harness.detect.motion import payload_levers
from harness.detect.reference import write_reference
from harness.fmi.files import write_atomic
from harness.model.robots import VP6242_DH

HERE = Path(__file__).resolve().parent
# The communication step, s: 2^-7 = 7.8125 ms, about the VP-6242's 8 ms b-CAP cycle, and a binary
# fraction, so that every time point k h and every step (k + 1) h - k h is exact. fmpy steps from k h
# to (k + 1) h, while the harness's master and fmi-sim step by h: at 8 ms their steps differ in the last
# bit (0.08 - 0.07200000000000001 = 0.007999999999999993), which the robot's integrator sees.
H = 2.0**-7
REGENERATE = "python -m tests.golden --update"
# The traces were written here. On this platform they compare bit for bit; elsewhere another libm
# (sin, cos, exp in the FMUs) or another compiler's contraction of a * b + c into one FMA changes
# the last bits of Reals, so Reals compare to REAL_TOLERANCE there (Integers and Booleans exactly).
GOLDEN_PLATFORM = "linux-x86_64"
REAL_TOLERANCE = {"rtol": 1e-9, "atol": 1e-12}


# ---------------------------------------------------------------- the detector's run
# A VP-6242 (the detector's default DH table) moves a 2 kg load between two poses. The reference is
# that move (80 samples); the monitored run is the same move 10 % slower, between dwells, with
# measurement noise, a collision on joints 2 and 3 (steps 40-47: those joints' channels alarm, and the
# force's, whose estimate the hit disturbs) and a load 60 % heavier (steps 70-85: its weight is
# explained by the task force, so only the force channel alarms). lever.mode 2 (the residuals and the
# task force's channel) with force.mode 1 (the payload's levers), as a cell file sets them for a
# carried load, here with q-dot and q-ddot estimated from q (velocity.source 0, a master that gives q only).
DETECTOR_POSES = (np.array([0.0, 0.3, 1.2, 0.0, 0.8, 0.0]), np.array([0.9, 0.6, 0.9, 0.4, 0.5, -0.5]))
LOAD_WEIGHT = 2.0 * 9.81                                        # N: the task force
FRICTION = np.array([0.3, 0.4, 0.3, 0.15, 0.1, 0.08])           # N m: unmodelled Coulomb friction
REFERENCE_SAMPLES = 80
DETECTOR_STEPS = 120
DWELL = 8                                                       # samples at rest before the move


def _rounded(x: np.ndarray, decimals: int) -> np.ndarray:
    """x rounded to decimals, without negative zeros (a rounded -1e-9 reads -0.0)."""
    return np.round(x, decimals) + 0.0


def _quintic(t: np.ndarray, duration: float, start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, ...]:
    """q, qd, qdd of a rest-to-rest quintic move from start to end in duration s, at times t (at
    rest before 0 and after duration)."""
    s = np.clip(t / duration, 0.0, 1.0)
    moving = (t >= 0) & (t <= duration)
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    rate = np.where(moving, (30 * s**2 - 60 * s**3 + 30 * s**4) / duration, 0.0)
    accel = np.where(moving, (60 * s - 180 * s**2 + 120 * s**3) / duration**2, 0.0)
    span = end - start
    return start + np.outer(shape, span), np.outer(rate, span), np.outer(accel, span)


def _deviation(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """What a carried load of the given weight (N, per sample) and the friction add to the joints'
    torques: the load's force through the payload's levers, and a smoothed Coulomb friction."""
    return payload_levers(VP6242_DH, q, qd, qdd) * weight[:, None] + FRICTION * np.tanh(qd / 0.05)


def write_detector_reference(path: Path) -> Path:
    """The reference of the detector's run: the nominal move, sampled every h (6 decimals)."""
    t = np.arange(REFERENCE_SAMPLES) * H
    q, qd, qdd = _quintic(t, (REFERENCE_SAMPLES - 1) * H, *DETECTOR_POSES)
    deviation = _deviation(q, qd, qdd, np.full(REFERENCE_SAMPLES, LOAD_WEIGHT))
    return write_reference(path, _rounded(q, 6), _rounded(deviation, 6),
                           comment=f"the golden trace's reference (tests/golden): {REGENERATE} writes it")


def detector_inputs() -> dict[str, np.ndarray]:
    """The detector's monitored run: q (6 decimals), tau and tauNominal (4 decimals) of each joint."""
    n, joints = DETECTOR_STEPS, np.arange(1, 7)
    t = (np.arange(n) - DWELL) * H
    q, qd, qdd = _quintic(t, 1.1 * (REFERENCE_SAMPLES - 1) * H, *DETECTOR_POSES)
    weight = np.full(n, LOAD_WEIGHT)
    weight[70:86] *= 1.6
    deviation = _deviation(q, qd, qdd, weight) + np.random.default_rng(1).normal(0.0, 0.01, (n, 6))
    deviation[40:48] += np.outer(np.hanning(8), [0.0, 1.5, -1.0, 0.0, 0.0, 0.0])
    nominal = _rounded(2.0 * np.sin(q + joints), 4)             # any model's torques: deviation = tau - nominal
    tau = _rounded(nominal + deviation, 4)
    inputs = {}
    for k in joints:
        inputs[f"joint[{k}].q"] = _rounded(q[:, k - 1], 6)
        inputs[f"joint[{k}].tau"] = tau[:, k - 1]
        inputs[f"joint[{k}].tauNominal"] = nominal[:, k - 1]
    return inputs


# ---------------------------------------------------------------- the robot's run
# The VP-6242 (the robot FMU's defaults) servoes from rest at q = 0 along a 60-step quintic move with
# the velocity and acceleration feedforward, takes up its 2 kg payload at step 20, is pushed along the
# tool's z by 10 N (steps 40-49) and hit on link 3 by 40 N (steps 60-65), with 0.05 N m of torque noise.
ROBOT_TARGET = np.array([0.5, 0.4, -0.3, 0.6, -0.4, 0.8])
ROBOT_STEPS = 80


def robot_inputs() -> dict[str, np.ndarray]:
    """The robot's run: position, velocity and acceleration references (6 decimals) and the events."""
    n = ROBOT_STEPS
    step = np.arange(n)
    q, qd, qdd = _quintic(step * H, 60 * H, np.zeros(6), ROBOT_TARGET)
    inputs = {}
    for k in range(1, 7):
        inputs[f"joint[{k}].qRef"] = _rounded(q[:, k - 1], 6)
        inputs[f"joint[{k}].qdRef"] = _rounded(qd[:, k - 1], 6)
        inputs[f"joint[{k}].qddRef"] = _rounded(qdd[:, k - 1], 6)
    inputs["payload.attached"] = step >= 20
    inputs["force.tool.z"] = np.where((step >= 40) & (step < 50), 10.0, 0.0)
    inputs["collision.link"] = np.where((step >= 60) & (step < 66), 3, 0).astype(np.int32)
    inputs["collision.force.x"] = np.where((step >= 60) & (step < 66), 40.0, 0.0)
    return inputs


# ---------------------------------------------------------------- the two traces
@dataclass(frozen=True)
class Trace:
    """One FMU's golden run: its start values, inputs and recorded outputs, and its files here."""
    model: str
    start: dict
    outputs: tuple[str, ...]
    inputs: Callable[[], dict[str, np.ndarray]]
    resources: dict[str, Callable[[Path], Path]] = field(default_factory=dict)   # file name: its writer

    @property
    def in_path(self) -> Path:
        """The committed inputs."""
        return HERE / f"{self.model}_in.csv"

    @property
    def out_path(self) -> Path:
        """The committed outputs."""
        return HERE / f"{self.model}_out.csv"

    def start_values(self) -> dict:
        """The start values, with the files the run reads as absolute paths."""
        return {name: str(HERE / value) if name in FILE_PARAMETERS else value for name, value in self.start.items()}


FILE_PARAMETERS = {"referenceFile"}       # start values that name a file here
JOINTS = range(1, 7)
DETECTOR = Trace(
    model="KaMdtwDetector",
    start={"referenceFile": "KaMdtwDetector_reference.csv", "window": 12, "lever.mode": 2, "force.mode": 1,
           "velocity.sampleTime": H, "force.threshold": 1.5,
           **{f"joint[{k}].threshold": v for k, v in zip(JOINTS, (0.8, 0.25, 0.3, 0.25, 0.25, 0.2))}},
    outputs=(*(f"joint[{k}].cost" for k in JOINTS), *(f"joint[{k}].matchEnd" for k in JOINTS),
             *(f"joint[{k}].alarm" for k in JOINTS), "force.estimate", "force.cost", "force.matchEnd",
             "force.alarm", "alarm", "ready"),
    inputs=detector_inputs,
    resources={"KaMdtwDetector_reference.csv": write_detector_reference})
ROBOT = Trace(
    model="RobotDynamics",
    start={"noise.torque": 0.05, "noise.seed": 7},
    outputs=(*(f"joint[{k}].q" for k in JOINTS), *(f"joint[{k}].tau" for k in JOINTS),
             *(f"joint[{k}].tauNominal" for k in JOINTS)),
    inputs=robot_inputs)
TRACES = {trace.model: trace for trace in (DETECTOR, ROBOT)}


# ---------------------------------------------------------------- CSV files
# The FMI 3.0 FMUs' types as the traces (and FMI 2.0) name them.
FMI2_TYPE_OF = {"Float64": "Real", "Int32": "Integer"}


def variable_types(fmu: Path) -> dict[str, str]:
    """{variable name: FMI 2.0 type (Real, Integer, Boolean, String)} of an FMU file of either FMI version."""
    from fmpy import read_model_description
    return {v.name: FMI2_TYPE_OF.get(v.type, v.type) for v in read_model_description(str(fmu)).modelVariables}


def cell(value: object, kind: str) -> str:
    """A value as a trace's CSV holds it: a Real as its repr (exact), an Integer in digits, a Boolean 0 or 1."""
    if kind == "Real":
        return repr(float(value))
    if kind == "Boolean":
        return "1" if value else "0"
    return str(int(value))


def cells(columns: Mapping[str, np.ndarray], types: Mapping[str, str]) -> dict[str, list[str]]:
    """{column name: its cells} of columns of values of the given FMI types (Real where not given)."""
    return {name: [cell(v, types.get(name, "Real")) for v in values] for name, values in columns.items()}


def write_table(path: Path, table: Mapping[str, list[str]]) -> Path:
    """Write {column name: cells} (equal lengths) as a CSV: a header of the names, one row per sample."""
    rows = zip(*([name, *column] for name, column in table.items()))
    return write_atomic(path, "".join(",".join(row) + "\n" for row in rows))


def read_table(path: Path) -> dict[str, list[str]]:
    """{column name: its cells, as written} of a trace's CSV."""
    with open(path, newline="", encoding="utf-8") as fh:
        header, *rows = list(csv.reader(fh))
    return {name: [row[i] for row in rows] for i, name in enumerate(header)}


def input_cells(trace: Trace, types: Mapping[str, str]) -> dict[str, list[str]]:
    """The trace's inputs as its _in.csv holds them: time 0, h, 2h, ..., then each input."""
    inputs = trace.inputs()
    n = len(next(iter(inputs.values())))
    return cells({"time": np.arange(n) * H, **inputs}, types)


def input_signals(trace: Trace, types: Mapping[str, str]) -> np.ndarray:
    """The committed inputs as fmpy's input table (a structured array: time, then each input)."""
    table = read_table(trace.in_path)
    dtypes = {"Real": np.float64, "Integer": np.int32, "Boolean": np.bool_}
    names = list(table)
    signals = np.zeros(len(table["time"]), dtype=[(name, dtypes[types.get(name, "Real")]) for name in names])
    for name in names:
        values = [float(v) for v in table[name]]
        signals[name] = np.array(values, dtype=signals.dtype[name])
    return signals


# ---------------------------------------------------------------- running and comparing
def simulate(trace: Trace, fmu: Path) -> dict[str, list[str]]:
    """Run the FMU through fmpy's simulate_fmu with the committed inputs (and reference): the trace's
    cells, time 0 (after initialization) first."""
    from fmpy import simulate_fmu
    types = variable_types(fmu)
    signals = input_signals(trace, types)
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        result = simulate_fmu(str(fmu), start_values=trace.start_values(), input=signals, output=list(trace.outputs),
                              stop_time=len(signals) * H, output_interval=H)
    for line in printed.getvalue().splitlines():
        if not line.startswith("Warning: missing input"):   # the inputs left out keep their start values, as meant
            print(line)
    return cells({name: result[name] for name in ("time", *trace.outputs)}, types)


def differences(golden: Mapping[str, list[str]], run: Mapping[str, list[str]], types: Mapping[str, str],
                exact: bool) -> list[str]:
    """What differs between a golden trace and a run's (each {column: cells}; the run's columns are
    compared): per differing column, how many rows and the first, with both values. exact: every cell
    the same string; otherwise Reals to REAL_TOLERANCE."""
    found = []
    for name, cells in run.items():
        if name not in golden:
            found.append(f"{name}: not in the golden trace")
            continue
        expected = golden[name]
        if len(expected) != len(cells):
            found.append(f"{name}: {len(cells)} rows, the golden trace has {len(expected)}")
            continue
        if exact or types.get(name, "Real") != "Real":
            same = np.array([a == b for a, b in zip(expected, cells)])
        else:
            same = np.isclose(np.array(cells, dtype=float), np.array(expected, dtype=float), **REAL_TOLERANCE)
        if not same.all():
            wrong = np.flatnonzero(~same)
            i = int(wrong[0])
            at = f"t = {golden['time'][i]}" if "time" in golden else f"row {i + 1}"
            found.append(f"{name}: {len(wrong)} of {len(cells)} rows differ, first at {at}: "
                         f"golden {expected[i]}, now {cells[i]}")
    return found


def exact_here() -> bool:
    """Whether traces compare bit for bit on this platform (the one they were written on)."""
    return sysconfig.get_platform() == GOLDEN_PLATFORM


def update(fmu_dir: Path) -> list[Path]:
    """Write every trace's resources, inputs and outputs here from the FMUs in fmu_dir."""
    written = []
    for trace in TRACES.values():
        fmu = fmu_dir / f"{trace.model}.fmu"
        types = variable_types(fmu)
        written += [writer(HERE / name) for name, writer in trace.resources.items()]
        written.append(write_table(trace.in_path, input_cells(trace, types)))
        written.append(write_table(trace.out_path, simulate(trace, fmu)))
    return written
