"""A commissioned cell for other tools: a detector FMU that carries its reference and thresholds
(``package``), and an SSP with both FMUs wired (``export_ssp``).

The SSP gives every parameter as an SSP parameter binding: a parameter set (``.ssv``) per
component, beside the FMUs in the archive, so that a parameter can be changed by editing the
``.ssv`` without rebuilding an FMU. Two layouts, because no one layout serves both importers:

``flavour="fmpy"`` (fmpy's ``simulate_ssp``): every robot input (joint references, events, the
    collision and force inputs of anomalies) is a system input and the alarms system outputs;
    ``simulate_ssp`` feeds a system only through such system-level connectors. It applies no
    parameter bindings of its own (it reads them, then sets only the ``parameter_set`` it is
    given), so the FMUs also carry the parameters as start values; pass
    ``parameter_set=fmpy_parameter_set(ssp)`` to run it with the ``.ssv`` files as they are.
``flavour="libcosim"`` (libcosim / libcosimpy, the Open Simulation Platform; Ecos): only component-to-
    component connections, since libcosim's parser requires a start and an end element on every
    connection and refuses the system-level ones. libcosim applies the ``.ssv`` bindings, so the
    FMUs carry no start values but the reference file the detector loads; the robot's inputs are
    left open for the importer to drive (e.g. an override manipulator), and the step size is
    given in an OSP annotation.

The parameter sets hold the start values ``kamdtw monitor`` runs the cell with (monitor_start_values),
so that an SSP run driven with the program's references and events gives monitor's alarms, each
COUPLING_LAG_STEPS communication steps later: an SSP master passes the robot's outputs to the
detector after the step, where monitor passes them within it (docs/user-guide.md, "Coupling lag").

Strings are not in the ``.ssv`` files (fmpy's simulate_ssp cannot set them): the detector's
reference stays in its FMU's resources.
"""
from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

from numpy.typing import ArrayLike

from ...fmi.build import build_fmu, fmu_tree, platform_binaries
from ...fmi.detector_settings import DetectorSettings
from ...fmi.variables import ROBOT
from ..files import replacing
from ..cell.robot_table import scenario_robot
from ..cell.cell_fmus import cell_parameters, detector_settings, run_robot_parameters
from ..cell.scenario_program import build_program
from ..logs.recording_layout import reference_info
from ..cell.scenario import Scenario
from .thresholds_file import (Calibration, check_calibrated_on, check_calibrated_with, profile_params, split_thresholds,
                              threshold_params, with_calibrated_force)
from .from_simulation import MONITOR_SEED_OFFSET

if TYPE_CHECKING:
    from fmpy.ssp.ssd import ParameterSet

FLAVOURS = ("fmpy", "libcosim")
SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
XML_HEADER = b'<?xml version="1.0" encoding="UTF-8"?>\n'
# One name for the parameter sets of all components: an importer that applies the parameter sets of
# one name (Ecos: init(parameter_set=...)) applies both components' together.
PARAMETER_SET = "monitor"
COUPLING_LAG_STEPS = 1      # an SSP master's detector sees the robot's outputs this many steps after monitor's
DEFAULT_STOP_TIME = 10.0    # s, a cell without a program (from recordings): no cycle to fit


def packaged_step(scenario: Scenario, reference: os.PathLike | str) -> float:
    """The sample step a packaged detector runs at: the one the reference's header states (that of
    the samples it was taught from: a simulated cell's step, or a robot log's), the cell's step for
    a reference that states none."""
    step, _ = reference_info(reference)
    return scenario.step if step is None else step


def packaged_settings(scenario: Scenario, reference: os.PathLike | str,
                      thresholds: ArrayLike | Calibration | os.PathLike | str | None = None) -> DetectorSettings:
    """The cell's detector settings as package and export_ssp give them with this reference: at its
    sample step (packaged_step: a window given as a duration is that many samples at it, the
    payload levers' estimates of qd, qdd assume it). thresholds (a Calibration or a thresholds
    file's path) are checked to have been calibrated with that window and step
    (thresholds_file.check_calibrated_with): ValueError naming both otherwise."""
    step = packaged_step(scenario, reference)
    settings = detector_settings(scenario, scenario_robot(scenario), step)
    if thresholds is not None:
        check_calibrated_with(thresholds, settings.window, step, reference)
    return settings


def _detector_parameters(scenario: Scenario, thresholds, force_threshold: float = 0.0,
                         reference: os.PathLike | str | None = None) -> dict:
    """The packaged detector's start values: at the reference's sample step (packaged_settings), at
    the cell's without a reference."""
    scenario = with_calibrated_force(scenario, thresholds)      # an estimated direction goes with its thresholds
    settings = detector_settings(scenario, scenario_robot(scenario)) if reference is None else \
        packaged_settings(scenario, reference, thresholds)
    thresholds, force_threshold = split_thresholds(thresholds, force_threshold)
    return settings.with_params(threshold_params(thresholds, None, force_threshold)).to_params(only_changed=True)


def monitor_start_values(scenario: Scenario, thresholds: ArrayLike | Calibration,
                         force_threshold: float = 0.0,
                         detector: DetectorSettings | None = None) -> tuple[dict, dict, float | None]:
    """Both FMUs' start values as ``kamdtw monitor`` runs the cell (pipeline.monitor), taken where
    monitor takes them: the cell's (cell.cell_parameters, with a calibrated force direction), the
    robot's for the program's run (cell.run_robot_parameters: first pose q0, the anomalies'
    parameters such as a wrong payload, monitor's noise seed) and the thresholds (the detector's:
    those that differ from its own start values, DetectorSettings.to_params(only_changed=True)); and
    the length of the program (None for a cell without a [task], whose robot then starts at its q0
    defaults). detector: the detector's settings instead of the cell's (export_ssp's, at the
    reference's sample step: packaged_settings)."""
    scenario = with_calibrated_force(scenario, thresholds)
    thresholds, force_threshold = split_thresholds(thresholds, force_threshold)
    robot, robot_params, settings = cell_parameters(scenario)
    settings = settings if detector is None else detector
    seed = scenario.seed + MONITOR_SEED_OFFSET
    if scenario.targets is None:
        robot_params, length = {**robot_params, "noise.seed": seed}, None
    else:
        program, anomalies = build_program(scenario)
        robot_params, length = run_robot_parameters(robot_params, program, anomalies.parameters, seed), \
            program_length(scenario)
    detector = settings.with_params(threshold_params(thresholds, robot.n_joints, force_threshold))
    return robot_params, detector.to_params(only_changed=True), length


def _build_into(out: Path, build) -> Path:
    """``build(folder)`` writes an FMU in a temporary folder beside ``out``; it is renamed to ``out``
    once whole, and the folder goes in any case."""
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=f".{out.stem}-") as tmp:
        os.replace(build(Path(tmp)), out)
    return out


PROFILE_RESOURCE = "threshold-profile.csv"


def experiment(scenario: Scenario, length: float | None, step: float | None = None) -> dict:
    """The DefaultExperiment of a cell's FMUs and SSP: its program's length (DEFAULT_STOP_TIME for a
    cell without a program) at its communication step (or at step: the reference's, packaged_step)."""
    return {"stopTime": DEFAULT_STOP_TIME if length is None else length,
            "stepSize": scenario.step if step is None else step}


def program_length(scenario: Scenario) -> float | None:
    """How long the scenario's program runs (s), None for a cell without a [task]."""
    return None if scenario.targets is None else float(build_program(scenario)[0].t[-1])


def _detector_fmu(reference, start: dict, folder: Path, filename: str = "KaMdtwDetector.fmu",
                  profile: dict | None = None, default_experiment: dict | None = None, platforms: Iterable[str] = (),
                  fmi_version: str = "2.0") -> Path:
    """profile: profile_params' {"thresholdProfileFile": path}, carried into resources/ ({}: none);
    platforms: binaries cross-compiled for these too (harness.fmi.build.platform_binaries); fmi_version:
    "2.0" or "3.0"."""
    resources, files = {"reference.csv": Path(reference)}, {"referenceFile": "reference.csv"}
    if profile:
        resources[PROFILE_RESOURCE] = Path(profile["thresholdProfileFile"])
        files["thresholdProfileFile"] = PROFILE_RESOURCE
    binaries = platform_binaries(["KaMdtwDetector"], platforms, folder / "platforms", fmi_version).get("KaMdtwDetector")
    return build_fmu("KaMdtwDetector", folder, filename=filename, resources=resources, start_values={**start, **files},
                     experiment=default_experiment, binaries=binaries, fmi_version=fmi_version)


def package(scenario: Scenario, reference: os.PathLike | str, thresholds: ArrayLike | Calibration, out: os.PathLike | str,
            force_threshold: float = 0.0, profile: os.PathLike | str | None = None, platforms: Iterable[str] = (),
            fmi_version: str = "2.0") -> Path:
    """A KaMdtwDetector FMU with the reference (and a threshold profile, given or the Calibration's)
    in resources/ and the cell's kinematics, force direction, window and thresholds as start
    values, at the reference's sample step (packaged_settings; its default experiment's step too):
    ready to import elsewhere, on this platform and on ``platforms`` (FMI 2.0 folders, cross-compiled
    with zig: harness.fmi.build.platform_binaries), as an FMI 2.0 or (fmi_version "3.0") an FMI 3.0
    Co-Simulation FMU. A Calibration of another reference is refused
    (thresholds_file.check_calibrated_on), and so is one of another window or sample step."""
    check_calibrated_on(thresholds, reference)
    out = Path(out)
    start = _detector_parameters(scenario, thresholds, force_threshold, reference)
    profiled = profile_params(thresholds, profile)
    cycle = experiment(scenario, program_length(scenario), packaged_step(scenario, reference))
    return _build_into(out, lambda folder: _detector_fmu(reference, start, folder, out.name, profiled, cycle, platforms,
                                                         fmi_version))


def _variable_types(model: str) -> dict:
    root = ET.parse(fmu_tree(model) / "modelDescription.xml").getroot()
    return {sv.get("name"): next(iter(sv)).tag for sv in root.iter("ScalarVariable")}


def parameter_set(name: str, values: dict, model: str) -> bytes:
    """An SSP parameter set (.ssv) with ``values`` typed as the FMU ``model`` declares them."""
    types = _variable_types(model)
    ET.register_namespace("ssv", SSV)
    root = ET.Element(f"{{{SSV}}}ParameterSet", {"version": "1.0", "name": name})
    params = ET.SubElement(root, f"{{{SSV}}}Parameters")
    for var, value in values.items():
        kind = types.get(var)
        if kind not in ("Real", "Integer"):
            raise ValueError(f"parameter set {name}: {var} is {kind or 'not a variable of ' + model}; "
                             "only Real and Integer parameters are bound")
        text = repr(float(value)) if kind == "Real" else str(int(value))
        ET.SubElement(ET.SubElement(params, f"{{{SSV}}}Parameter", {"name": var}), f"{{{SSV}}}{kind}",
                      {"value": text})
    return XML_HEADER + ET.tostring(root)


def _ssd(scenario: Scenario, n: int, flavour: str, bindings: dict, stop_time: float, step: float) -> bytes:
    ET.register_namespace("ssd", SSD)
    ET.register_namespace("ssc", SSC)
    ET.register_namespace("osp", OSP)
    root = ET.Element(f"{{{SSD}}}SystemStructureDescription", {"version": "1.0", "name": scenario.name})
    system = ET.SubElement(root, f"{{{SSD}}}System", {"name": "cell"})

    def connectors(parent, items):
        conns = ET.SubElement(parent, f"{{{SSD}}}Connectors")
        for name, kind, typ in items:
            c = ET.SubElement(conns, f"{{{SSD}}}Connector", {"name": name, "kind": kind})
            ET.SubElement(c, f"{{{SSC}}}{typ}")

    def component(name, model, items):
        el = ET.SubElement(elements, f"{{{SSD}}}Component", {"name": name, "source": f"resources/{model}.fmu",
                                                             "type": "application/x-fmu-sharedlibrary"})
        connectors(el, items)
        ET.SubElement(ET.SubElement(el, f"{{{SSD}}}ParameterBindings"), f"{{{SSD}}}ParameterBinding",
                      {"source": bindings[name]})

    joints = range(1, n + 1)
    # every input of the robot, the events an anomaly drives (collision.*, force.*, payload.attached) too
    robot_types = _variable_types("RobotDynamics")
    sys_inputs = [(f"joint[{k}].{v}", "input", "Real") for v in ROBOT.joint_input for k in joints] + \
        [(name, "input", robot_types[name]) for name in ROBOT.input]
    sys_outputs = [("alarm", "output", "Boolean")] + [(f"joint[{k}].cost", "output", "Real") for k in joints]
    system_level = flavour == "fmpy"
    if system_level:
        connectors(system, sys_inputs + sys_outputs)
    elements = ET.SubElement(system, f"{{{SSD}}}Elements")
    # force.mode 1 with velocity.source 1 (a scenario's force_mode = "payload"): the robot's qd, qdd wired too
    motion = ("qd", "qdd") if detector_settings(scenario, scenario_robot(scenario)).takes_motion_inputs else ()
    wired = [f"joint[{k}].{v}" for v in ("q", "tau", "tauNominal", *motion) for k in joints]
    component("robot", "RobotDynamics", sys_inputs + [(w, "output", "Real") for w in wired])
    component("detector", "KaMdtwDetector", [(w, "input", "Real") for w in wired] + sys_outputs)
    connections = ET.SubElement(system, f"{{{SSD}}}Connections")

    def connect(start, end):
        attrs = {}
        for role, (element, connector) in (("start", start), ("end", end)):
            if element is not None:
                attrs[f"{role}Element"] = element
            attrs[f"{role}Connector"] = connector
        ET.SubElement(connections, f"{{{SSD}}}Connection", attrs)

    if system_level:
        for name, _, _ in sys_inputs:
            connect((None, name), ("robot", name))
    for w in wired:
        connect(("robot", w), ("detector", w))
    if system_level:
        for name, _, _ in sys_outputs:
            connect(("detector", name), (None, name))
    experiment = ET.SubElement(root, f"{{{SSD}}}DefaultExperiment", {"startTime": "0.0", "stopTime": repr(float(stop_time))})
    if not system_level:
        annotation = ET.SubElement(ET.SubElement(experiment, f"{{{SSD}}}Annotations"), f"{{{SSC}}}Annotation",
                                   {"type": "com.opensimulationplatform"})
        ET.SubElement(ET.SubElement(annotation, f"{{{OSP}}}Algorithm"), f"{{{OSP}}}FixedStepAlgorithm",
                      {"baseStepSize": repr(float(step))})
    return XML_HEADER + ET.tostring(root)


def export_ssp(scenario: Scenario, reference: os.PathLike | str, thresholds: ArrayLike | Calibration, out: os.PathLike | str,
               flavour: str = "fmpy", force_threshold: float = 0.0, profile: os.PathLike | str | None = None,
               platforms: Iterable[str] = ()) -> Path:
    """An SSP with the cell's robot FMU and the detector carrying its reference, the robot's q, tau
    and tauNominal wired to the detector, every parameter bound from a .ssv file per component;
    for fmpy with the joint references and events as system inputs and the alarms as system
    outputs, for libcosim with the robot's inputs open (see the module's doc). The detector and the
    experiment are at the reference's sample step (packaged_settings). A Calibration of another
    reference, or of another window or sample step, is refused (thresholds_file.check_calibrated_on,
    check_calibrated_with). platforms: both FMUs' binaries cross-compiled for these too (package's)."""
    if flavour not in FLAVOURS:
        raise ValueError(f"SSP flavour {flavour!r}: known are {', '.join(FLAVOURS)}")
    check_calibrated_on(thresholds, reference)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    n = scenario_robot(scenario).n_joints
    detector = packaged_settings(with_calibrated_force(scenario, thresholds), reference, thresholds)
    robot_params, detector_params, length = monitor_start_values(scenario, thresholds, force_threshold, detector)
    baked = flavour == "fmpy"       # fmpy's simulate_ssp does not apply the .ssv files
    bindings = {"robot": "resources/robot.ssv", "detector": "resources/detector.ssv"}
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=f".{out.stem}-fmus-") as tmp:
        cycle = experiment(scenario, length, packaged_step(scenario, reference))
        robot_binaries = platform_binaries(["RobotDynamics"], platforms, Path(tmp) / "platforms").get("RobotDynamics")
        robot_fmu = build_fmu("RobotDynamics", tmp, start_values=robot_params if baked else None, experiment=cycle,
                              binaries=robot_binaries)
        # the profile is a file (a string parameter, which no .ssv holds): carried in the FMU, as the reference
        detector_fmu = _detector_fmu(reference, detector_params if baked else {}, Path(tmp),
                                     profile=profile_params(thresholds, profile), default_experiment=cycle,
                                     platforms=platforms)
        with replacing(out) as part, zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("SystemStructure.ssd", _ssd(scenario, n, flavour, bindings, cycle["stopTime"], cycle["stepSize"]))
            zf.write(robot_fmu, "resources/RobotDynamics.fmu")
            zf.write(detector_fmu, "resources/KaMdtwDetector.fmu")
            zf.writestr(bindings["robot"], parameter_set(PARAMETER_SET, robot_params, "RobotDynamics"))
            zf.writestr(bindings["detector"], parameter_set(PARAMETER_SET, detector_params, "KaMdtwDetector"))
    return out


def fmpy_parameter_set(ssp: os.PathLike | str) -> ParameterSet:
    """The SSP's component parameter bindings as one fmpy ParameterSet (names prefixed with the
    component), for ``fmpy.ssp.simulation.simulate_ssp(..., parameter_set=...)``, which does not
    apply the bindings itself."""
    from fmpy.ssp.ssd import ParameterSet, find_components, read_ssd
    merged = ParameterSet(name="bindings")
    for component in find_components(read_ssd(str(ssp)).system):
        for binding in component.parameterBindings:
            for values in binding.parameterValues:
                for p in values.parameters:
                    p.name = f"{component.name}.{p.name}"
                    merged.parameters.append(p)
    return merged
