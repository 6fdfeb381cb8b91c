"""Virtual commissioning, step by step (each a ``kamdtw`` subcommand):

teach      run the cell's nominal cycle, store the reference the detector FMU writes
calibrate  nominal cycles with noise and pose variation -> per-joint thresholds, false-alarm estimate
monitor    run the scenario (its anomalies injected) with the detector in the loop -> report
replay     feed a recording (ours, or a UR RTDE log) through the detector FMU -> report
package    a detector FMU carrying the reference and the thresholds, for another tool
export_ssp an SSP file with both FMUs and their connections, for other co-simulation tools
"""
from __future__ import annotations

import json
import sys
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import report
from .build import build_fmu
from .cosim import cosimulate
from .detector import run_detector
from .kinematics import lever_lengths
from .matching import scale
from .programs import anomaly_intervals, build_program
from .recording import read_recording, read_rtde, write_recording
from .reference import read_reference
from .robots import load_robot
from .scenario import Scenario
from .servo import design_gains

USABLE_LEVER = 0.05   # m: a joint whose median reference lever is below this cannot see the force


@dataclass
class Cell:
    scenario: Scenario
    robot: object
    robot_params: dict
    detector_params: dict
    robot_fmu: Path
    detector_fmu: Path


def make_cell(scenario: Scenario, work_dir) -> Cell:
    work_dir = Path(work_dir)
    robot = load_robot(scenario.robot)
    gains, loops = design_gains(robot, step=0.001)
    unstable = [k + 1 for k, loop in enumerate(loops) if not loop.stable]
    if unstable:
        raise ValueError(f"servo design for {robot.name}: joints {unstable} are not stable")
    robot_params = robot.fmu_parameters(gains, **{"payload.mass": scenario.payload_mass, "noise.torque": scenario.noise,
                                                  "noise.seed": scenario.seed})
    det_params = {**robot.dh_parameters(), **scenario.detector_parameters()}
    fmus = work_dir / "fmus"
    return Cell(scenario, robot, robot_params, det_params, build_fmu("RobotDynamics", fmus),
                build_fmu("KaMdtwDetector", fmus))


def _progress(label: str):
    """A progress bar on stderr when it is a terminal; silent otherwise (logs, CI)."""
    if not sys.stderr.isatty():
        return None

    def show(done: int, total: int):
        width = 30
        filled = int(width * done / max(total, 1))
        sys.stderr.write(f"\r{label:<28} [{'#' * filled}{'.' * (width - filled)}] {100 * done // max(total, 1):3d}%")
        if done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()
    return show


def _steps(scenario: Scenario, n: int, seed: int):
    if scenario.jitter <= 0:
        return None
    rng = np.random.default_rng(seed)
    return np.clip(scenario.step + scenario.jitter * rng.normal(size=n), scenario.step / 4, 2 * scenario.step)


def _run(cell: Cell, program, overrides=None, det_extra=None, teach=None, seed=None, label="run"):
    seed = cell.scenario.seed if seed is None else seed
    return cosimulate(cell.robot_fmu, cell.detector_fmu, program, {**cell.robot_params, **(overrides or {})},
                      {**cell.detector_params, **(det_extra or {})}, teach=teach, nominal=cell.scenario.nominal,
                      step_sizes=_steps(cell.scenario, len(program.t), seed), seed=seed, progress=_progress(label))


def _absolute(path) -> str:
    """Reference paths for the FMU: a relative one would be taken relative to its resources folder."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"reference file '{path}' does not exist (run kamdtw teach)")
    return str(path.resolve())


def nominal_scenario(scenario: Scenario) -> Scenario:
    from dataclasses import replace
    return replace(scenario, anomalies=[])


def teach(scenario: Scenario, out_dir) -> Path:
    """The nominal cycle with teach on; the detector FMU writes out_dir/reference.csv."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cell = make_cell(scenario, out_dir)
    program, _ = build_program(nominal_scenario(scenario))
    reference = (out_dir / "reference.csv").resolve()
    _run(cell, program, det_extra={"referenceOutputFile": str(reference)}, teach=np.ones(len(program.t), bool),
         label="teach")
    return reference


def _usable_joints(cell: Cell, reference) -> np.ndarray:
    q, _ = read_reference(reference)
    p = cell.detector_params
    force = (p["force.x"], p["force.y"], p["force.z"])
    return np.median(lever_lengths(cell.robot.dh, q, force, p["force.frame"]), axis=0) > USABLE_LEVER


def calibrate(scenario: Scenario, reference, out_dir) -> dict:
    """Thresholds from scenario.calibrate_runs nominal cycles with noise and varied poses: margin
    times the highest cost seen per joint; joints that cannot see the force are off. The expected
    false-alarm rate is estimated by leaving each run out in turn: thresholds from the others,
    alarms counted in it."""
    out_dir = Path(out_dir)
    cell = make_cell(scenario, out_dir)
    usable = _usable_joints(cell, reference)
    rng = np.random.default_rng(scenario.seed + 1000)
    runs = []
    for i in range(scenario.calibrate_runs):
        varied = scenario.targets + rng.uniform(-scenario.pose_variation, scenario.pose_variation, scenario.targets.shape)
        program, _ = build_program(nominal_scenario(scenario), varied)
        out = _run(cell, program, det_extra={"referenceFile": _absolute(reference)}, seed=scenario.seed + 100 + i,
                   label=f"calibrate {i + 1}/{scenario.calibrate_runs}")
        runs.append(out["cost"][out["ready"]])
    peaks = np.array([r.max(axis=0) for r in runs])
    thresholds = np.where(usable, scenario.margin * peaks.max(axis=0), 0.0)
    alarm_samples = ready_samples = runs_with_alarm = 0
    for i, costs in enumerate(runs):
        others = np.delete(peaks, i, axis=0).max(axis=0)
        held_out = np.where(usable, scenario.margin * others, np.inf)
        alarms = (costs > held_out).any(axis=1)
        alarm_samples += int(alarms.sum())
        ready_samples += len(costs)
        runs_with_alarm += int(alarms.any())
    result = {"robot": scenario.robot, "scenario": scenario.name, "runs": scenario.calibrate_runs,
              "margin": scenario.margin, "pose_variation": scenario.pose_variation,
              "thresholds": [float(x) for x in thresholds], "monitored": [bool(u) for u in usable],
              "peak_costs": peaks.tolist(),
              "false_alarm_rate": {"samples": alarm_samples / max(ready_samples, 1),
                                   "cycles": runs_with_alarm / len(runs), "method": "leave one run out"},
              "reference": str(Path(reference).resolve())}
    (out_dir / "thresholds.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


def read_thresholds(path) -> np.ndarray:
    try:
        data = json.loads(Path(path).read_text())
        values = np.asarray(data["thresholds"], float)
    except FileNotFoundError:
        raise ValueError(f"thresholds file '{path}' does not exist (run kamdtw calibrate)") from None
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"thresholds file '{path}': no list 'thresholds' of numbers ({exc})") from None
    return values


def _threshold_params(thresholds) -> dict:
    return {f"joint[{k + 1}].threshold": float(v) for k, v in enumerate(thresholds)}


def _reference_view(chain, params: dict, reference):
    """The reference's deviations unscaled and as the detector matches them, for the figures."""
    q, dev = read_reference(reference)
    force = (params["force.x"], params["force.y"], params["force.z"])
    lever = lever_lengths(chain, q, force, params["force.frame"])
    return dev, dev if params.get("method", 0) == 1 else scale(dev, lever, params["lever.min"])


def monitor(scenario: Scenario, reference, thresholds, out_dir, targets=None, title: str | None = None,
            seed_offset: int = 7) -> dict:
    """The scenario with its anomalies (targets replace its places/poses), the detector in the
    loop; recording.csv and the report in out_dir."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cell = make_cell(scenario, out_dir)
    program, overrides = build_program(scenario, targets)
    rec = _run(cell, program, overrides, {"referenceFile": _absolute(reference), **_threshold_params(thresholds)},
               seed=scenario.seed + seed_offset, label="monitor")
    write_recording(out_dir / "recording.csv", rec)
    paths = report.write_report(out_dir, rec, thresholds, anomaly_intervals(scenario, program),
                                title or f"{scenario.name}: monitor",
                                _reference_view(cell.robot.dh, cell.detector_params, reference),
                                cell.detector_params["window"])
    return {"recording": rec, "report": paths}


def replay(recording_path, scenario: Scenario, reference, thresholds, out_dir, fmt: str = "auto") -> dict:
    """A recorded trajectory through the detector FMU (no robot FMU); report in out_dir."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = Path(recording_path)
    if fmt == "auto":
        head = path.read_text(errors="replace")[:4096] if path.is_file() else ""
        fmt = "rtde" if "actual_q_0" in head else "csv"
    rec = read_rtde(path) if fmt == "rtde" else read_recording(path)
    robot = load_robot(scenario.robot)
    params = {**robot.dh_parameters(), **scenario.detector_parameters(), "referenceFile": _absolute(reference),
              **_threshold_params(thresholds)}
    if rec.n_joints != robot.n_joints:
        raise ValueError(f"recording '{path}' has {rec.n_joints} joints, the scenario's robot {robot.n_joints}")
    steps = np.diff(np.r_[0.0, rec.time]) if rec.time[0] > 0 else np.r_[np.diff(rec.time)[:1], np.diff(rec.time)]
    out = run_detector(detector_fmu_for(out_dir), rec.q, tau=rec.tau, tau_nominal=rec.tau_nominal,
                       parameters=params, step_size=float(np.median(steps)))
    out["time"] = rec.time
    out["alarm"] = out["alarm"].astype(bool)
    paths = report.write_report(out_dir, out, thresholds, [], f"replay of {path.name}",
                                _reference_view(robot.dh, params, reference), params["window"])
    return {"detector": out, "report": paths}


def detector_fmu_for(out_dir) -> Path:
    return build_fmu("KaMdtwDetector", Path(out_dir) / "fmus")


def package(scenario: Scenario, reference, thresholds, out) -> Path:
    """A KaMdtwDetector FMU with the reference in resources/ and the cell's kinematics, force
    direction, window and thresholds as start values: ready to import elsewhere."""
    out = Path(out)
    robot = load_robot(scenario.robot)
    start = {**robot.dh_parameters(), **scenario.detector_parameters(), **_threshold_params(thresholds),
             "referenceFile": "reference.csv"}
    return build_fmu("KaMdtwDetector", out.parent, filename=out.name, resources={"reference.csv": Path(reference)},
                     start_values=start)


SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"


def export_ssp(scenario: Scenario, reference, thresholds, out) -> Path:
    """An SSP with the cell's robot FMU (its parameters as start values) and the packaged detector,
    the robot's q, tau and tauNominal wired to the detector, the joint references and events as
    system inputs and the alarms as system outputs."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.stem}-fmus"
    cell_robot = load_robot(scenario.robot)
    gains, _ = design_gains(cell_robot, step=0.001)
    robot_fmu = build_fmu("RobotDynamics", tmp, start_values=cell_robot.fmu_parameters(
        gains, **{"payload.mass": scenario.payload_mass, "noise.torque": scenario.noise}))
    detector_fmu = package(scenario, reference, thresholds, tmp / "KaMdtwDetector.fmu")
    n = cell_robot.n_joints
    ET.register_namespace("ssd", SSD)
    ET.register_namespace("ssc", SSC)
    root = ET.Element(f"{{{SSD}}}SystemStructureDescription", {"version": "1.0", "name": scenario.name})
    system = ET.SubElement(root, f"{{{SSD}}}System", {"name": "cell"})

    def connectors(parent, items):
        conns = ET.SubElement(parent, f"{{{SSD}}}Connectors")
        for name, kind, typ in items:
            c = ET.SubElement(conns, f"{{{SSD}}}Connector", {"name": name, "kind": kind})
            ET.SubElement(c, f"{{{SSC}}}{typ}")

    joints = range(1, n + 1)
    sys_inputs = [(f"joint[{k}].{v}", "input", "Real") for v in ("qRef", "qdRef", "qddRef") for k in joints] + \
        [("payload.attached", "input", "Boolean")]
    sys_outputs = [("alarm", "output", "Boolean")] + [(f"joint[{k}].cost", "output", "Real") for k in joints]
    connectors(system, sys_inputs + sys_outputs)
    elements = ET.SubElement(system, f"{{{SSD}}}Elements")
    robot_el = ET.SubElement(elements, f"{{{SSD}}}Component", {"name": "robot", "source": "resources/RobotDynamics.fmu",
                                                              "type": "application/x-fmu-sharedlibrary"})
    wired = [f"joint[{k}].{v}" for v in ("q", "tau", "tauNominal") for k in joints]
    connectors(robot_el, sys_inputs + [(w, "output", "Real") for w in wired])
    det_el = ET.SubElement(elements, f"{{{SSD}}}Component", {"name": "detector", "source": "resources/KaMdtwDetector.fmu",
                                                            "type": "application/x-fmu-sharedlibrary"})
    connectors(det_el, [(w, "input", "Real") for w in wired] + sys_outputs)
    connections = ET.SubElement(system, f"{{{SSD}}}Connections")
    for name, _, _ in sys_inputs:
        ET.SubElement(connections, f"{{{SSD}}}Connection", {"startConnector": name, "endElement": "robot",
                                                            "endConnector": name})
    for w in wired:
        ET.SubElement(connections, f"{{{SSD}}}Connection", {"startElement": "robot", "startConnector": w,
                                                            "endElement": "detector", "endConnector": w})
    for name, _, _ in sys_outputs:
        ET.SubElement(connections, f"{{{SSD}}}Connection", {"startElement": "detector", "startConnector": name,
                                                            "endConnector": name})
    ET.SubElement(root, f"{{{SSD}}}DefaultExperiment", {"startTime": "0.0", "stopTime": "10.0"})
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("SystemStructure.ssd", b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root))
        zf.write(robot_fmu, "resources/RobotDynamics.fmu")
        zf.write(detector_fmu, "resources/KaMdtwDetector.fmu")
    for f in (robot_fmu, detector_fmu):
        f.unlink()
    tmp.rmdir()
    return out
