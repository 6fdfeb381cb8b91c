"""A commissioned cell for other tools: a detector FMU that carries its reference and thresholds
(``package``), and an SSP with both FMUs wired (``export_ssp``)."""
from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from ..fmi.build import build_fmu
from ..model.robots import load_robot
from ..sim.servo import design_gains
from .scenario import Scenario
from .workflow import threshold_params


def package(scenario: Scenario, reference, thresholds, out) -> Path:
    """A KaMdtwDetector FMU with the reference in resources/ and the cell's kinematics, force
    direction, window and thresholds as start values: ready to import elsewhere."""
    out = Path(out)
    robot = load_robot(scenario.robot)
    start = {**robot.dh_parameters(), **scenario.detector_parameters(), **threshold_params(thresholds),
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
