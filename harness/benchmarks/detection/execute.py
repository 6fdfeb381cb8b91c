"""One benchmark run on a worker: co-simulate its cycle once (robot FMU, detector FMU in the loop
without a reference), replay every detector on the recorded samples, and return what the
benchmark keeps of it: a reference, a calibration cycle's peak scores, or a scored cycle's
alarms. Everything a worker needs is built from the spec and cached per process."""
from __future__ import annotations

import atexit
import hashlib
import shutil
import tempfile
from functools import lru_cache, cache
from pathlib import Path

import numpy as np

from ...detect.events import first_detection
from ...detect.cell_detector import cell_detector_settings, median_levers, monitored_of, payload_fields
from ...detect.force_direction import loaded_samples
from ...detect.matched import matched
from ...detect.reference import write_reference
from ...fmi.build import build_fmu
from ...fmi.record import RunRecord
from ...model.robots import load_robot
from ...sim.artefacts import apply as apply_artefacts
from ...sim.cosim import cosimulate
from ...sim.servo import design_gains
from .cycles import Run, generate, task_phases
from ...detect.profile import bin_peaks, profile_limits, ThresholdProfile
from .detectors import Context, detectors_of, scores
from .spec import MATCHERS, OBSERVER_PAYLOADS, PROFILED, Spec
from ...tasks import task as task_named


@lru_cache(maxsize=1)
def _work_dir() -> Path:
    """This process's folder for the FMUs and reference files, removed when it exits."""
    path = Path(tempfile.mkdtemp(prefix="kamdtw-bench-detect-"))
    atexit.register(shutil.rmtree, path, True)
    return path


@cache
def _fmus() -> tuple[Path, Path]:
    return build_fmu("RobotDynamics", _work_dir()), build_fmu("KaMdtwDetector", _work_dir())


@cache
def _robot(name: str):
    import pinocchio as pin
    robot = load_robot(name)
    gains, loops = design_gains(robot, step=0.001)
    unstable = [k + 1 for k, loop in enumerate(loops) if not loop.stable]
    if unstable:
        raise ValueError(f"servo design for {name}: joints {unstable} are not stable")
    model = pin.Model(robot.model)
    model.armature = robot.drive.armature.copy()
    return robot, gains, model


@cache
def _coulomb_velocity(robot_fmu: Path) -> float:
    from fmpy import read_model_description
    variables = {v.name: v for v in read_model_description(str(robot_fmu)).modelVariables}
    return float(variables["friction.coulombVelocity"].start)


@cache
def _payload_start(robot_fmu: Path) -> tuple[np.ndarray, np.ndarray]:
    """The robot FMU's payload centre of mass (m, TCP frame) and inertia (3x3, kg m^2): the benchmark's
    cycles set only its mass."""
    from fmpy import read_model_description
    start = {v.name: float(v.start) for v in read_model_description(str(robot_fmu)).modelVariables
             if v.name.startswith(("payload.com.", "payload.inertia."))}
    (xx, xy, xz, yy, yz, zz) = (start[f"payload.inertia.{a}"] for a in ("xx", "xy", "xz", "yy", "yz", "zz"))
    return (np.array([start[f"payload.com.{a}"] for a in "xyz"]),
            np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]))


@cache
def _payload_models(robot_name: str, robot_fmu: Path, mass: float) -> dict:
    """The observer's model carrying each of OBSERVER_PAYLOADS' payloads (the carried one, as typed in)."""
    robot, _, _ = _robot(robot_name)
    com, inertia = _payload_start(robot_fmu)
    models = {}
    for name, (factor, offset) in OBSERVER_PAYLOADS.items():
        model = robot.with_payload(factor * mass, com + np.asarray(offset, float), inertia)
        model.armature = robot.drive.armature.copy()
        models[name] = model
    return models


def _attached(cycle) -> np.ndarray | None:
    """Where a cycle's program holds the payload (None: a task that carries none)."""
    return cycle.program.events.get("payload.attached")


def context(spec: Spec, robot_name: str, task: str) -> Context:
    """The cell (robot, task) of the spec on this worker, its FMUs built once per process."""
    robot, gains, model = _robot(robot_name)
    robot_fmu, detector_fmu = _fmus()
    d = spec.detectors
    kind = task_named(task)
    com, inertia = _payload_start(robot_fmu)
    # the cells' detector as commissioning builds one (cell_detector_settings, at the task's tool point:
    # for a load the payload's centre of mass, where its weight acts; the robot's TCP otherwise), the
    # paper's clamp and fixed direction that the matchers vary
    tool = kind.tool_point(robot, com)
    det = cell_detector_settings(robot, force=tuple(float(v) for v in kind.force), force_frame=kind.force_frame,
                                 tool=robot.dh.tool if tool is None else tool, sample_step=spec.step,
                                 window=int(d["window"]), lever_min=float(d["lever_min"]), method="ka-mdtw",
                                 lever_mode="clamp", force_mode="fixed")
    # the robot's stated payload, for the whole wrench's levers (force_mode "wrench"; unused otherwise)
    if float(spec.cycle["payload_mass"]) > 0:
        inertia6 = inertia[np.triu_indices(3)]       # xx, xy, xz, yy, yz, zz
        det = det.replace(**payload_fields(robot, det.chain().tool, float(spec.cycle["payload_mass"]), com, inertia6))
    return Context(robot, robot.fmu_parameters(gains), det, d, robot_fmu, detector_fmu, model,
                   _coulomb_velocity(robot_fmu), spec.step, _work_dir(),
                   _payload_models(robot_name, robot_fmu, float(spec.cycle["payload_mass"])),
                   kind.default_force_mode(kind.force_frame, kind.force))


def _cycle(spec: Spec, run: Run, ctx: Context):
    robot = ctx.robot
    n = robot.n_joints
    link_points = [np.array(robot.model.inertias[k + 1].lever) for k in range(n)]
    cycle = generate(spec, run, n, robot.tool()[:3], link_points, robot.lower, robot.upper)
    rec = cosimulate(ctx.robot_fmu, ctx.detector_fmu, cycle.program, {**ctx.robot_parameters, **cycle.robot_overrides},
                     ctx.detector.to_params(), step_sizes=cycle.step_sizes, manipulators=cycle.manipulators)
    return cycle, rec


def reference_run(spec: Spec, run: Run) -> dict:
    """The taught cycle: nominal poses and timing; its q and deviation (with the robot's qd, qdd,
    as a simulated teach stores them) are the matchers' reference, its phases say where each task
    phase lies in it, its levers which joints see the task's force: with joints = "lever" the
    joints the reference check of commissioning monitors for the paper's KA-mDTW
    (harness.detect.cell_detector.monitored_joints: median lever over the loaded samples above
    usable_lever), the same for every detector; "all": every joint."""
    ctx = context(spec, run.robot, run.task)
    cycle, rec = _cycle(spec, run, ctx)
    q = rec.joints("joint[k].q")
    deviation = rec.joints("joint[k].tau") - rec.joints("joint[k].tauNominal")
    median_lever = median_levers(matched(ctx.detector, q, deviation).lever, loaded_samples(deviation))
    monitored = monitored_of(ctx.detector, median_lever, spec.detectors["usable_lever"]) \
        if spec.detectors["joints"] == "lever" else np.ones(len(median_lever), bool)
    return {"run": run, "q": q, "deviation": deviation, "qd": rec.joints("joint[k].qd"),
            "qdd": rec.joints("joint[k].qdd"), "phases": task_phases(cycle.program),
            "median_lever": median_lever, "monitored": monitored}


def _with_reference_file(reference: dict, ctx: Context, run: Run) -> dict:
    """The reference as the detector FMU reads it: a file in this worker's folder, named by its
    content (a worker may serve several benchmarks)."""
    digest = hashlib.sha256(b"".join(np.ascontiguousarray(reference[key]).tobytes()
                                     for key in ("q", "deviation", "qd", "qdd"))).hexdigest()[:20]
    path = ctx.work_dir / f"reference-{digest}.csv"
    if not path.exists():
        tmp = path.with_suffix(f".{run.index}.tmp")
        write_reference(tmp, reference["q"], reference["deviation"], qd=reference["qd"], qdd=reference["qdd"])
        tmp.replace(path)
    return {**reference, "file": str(path)}


def calibration_run(spec: Spec, run: Run, reference: dict) -> dict:
    """A nominal cycle that is never scored: each detector's highest valid score per joint (and for
    the profiled ones, per reference index their matched section ended at: "bin_peaks")."""
    ctx = context(spec, run.robot, run.task)
    cycle, rec = _cycle(spec, run, ctx)
    out = scores(rec, _with_reference_file(reference, ctx, run), ctx, detectors_of(spec), _attached(cycle))
    peaks, per_index = {}, {}
    for name, s in out.items():
        valid = s["score"][s["valid"]]
        peaks[name] = valid.max(axis=0) if len(valid) else np.zeros(s["score"].shape[1])
        if name in PROFILED:
            per_index[name] = bin_peaks(s["score"], s["end"], s["valid"], len(reference["q"]))
    return {"run": run, "peaks": peaks, "bin_peaks": per_index}


def _in_phase(s: dict, phases, reference_phases, window: int) -> dict:
    """Per joint, over the samples whose window lies inside a task phase: how many have their
    matched section inside a reference phase of the same kind ("in_phase", within a quarter
    window), and how many of those also end where the window's end is in its phase, at the same
    fraction of the phase within half a window ("aligned": the same point of the task, e.g. the
    stand-still before the release rather than the release); and of how many ("in_phase_of")."""
    n = s["start"].shape[1]
    counts = {key: np.zeros(n, int) for key in ("in_phase", "aligned", "in_phase_of")}
    quarter, half = window // 4, window // 2
    for first, last, kind in phases:
        samples = np.arange(first + window - 1, last + 1)
        samples = samples[s["valid"][samples]] if len(samples) else samples
        if not len(samples):
            continue
        start, end = s["start"][samples], s["end"][samples][:, :n]     # the joints' (not the force channel's)
        where = ((samples - first) / max(last - first, 1))[:, None]
        inside, aligned = np.zeros(start.shape, bool), np.zeros(start.shape, bool)
        for r_first, r_last, r_kind in reference_phases:
            if r_kind != kind:
                continue
            here = (start >= r_first - quarter) & (end <= r_last + quarter)
            inside |= here
            aligned |= here & (np.abs(end - (r_first + where * (r_last - r_first))) <= half)
        counts["in_phase"] += inside.sum(axis=0)
        counts["aligned"] += aligned.sum(axis=0)
        counts["in_phase_of"] += len(samples)
    return counts


def _limits(s: dict, threshold: np.ndarray, profile: ThresholdProfile | None) -> np.ndarray:
    """The thresholds in force at each sample: the constant ones, or a profile's at the matched ends
    (a channel the calibration switched off stays off: inf)."""
    if profile is None:
        return threshold
    n = profile.joints.shape[1]
    force_end = s["end"][:, n] if profile.force is not None else None
    return np.where(np.isfinite(threshold), profile_limits(profile, s["end"][:, :n], force_end), np.inf)


# which artefact an alarm sample is put down to when several reach it: the most local first. Jitter
# and drift act on every sample: an alarm no other artefact reaches is put down to "elsewhere"
ATTRIBUTION = ("glitch", "start-transient", "stop-transient", "dropped", "duplicated", "rate")


def with_artefacts(spec: Spec, run: Run, ctx: Context, rec: RunRecord) -> tuple[RunRecord, list, np.ndarray]:
    """The recording with the spec's artefacts, from the run's own random stream (apart from its
    cycle's, so that the cycle is the same with and without them): (recording, injected, for each
    sample the recorded one it comes from). Sizes are relative to the drives' rated torque
    (joint[k].tau, joint[k].tauNominal) and rated current (joint[k].current, in %)."""
    rng = np.random.default_rng(np.random.SeedSequence((spec.seed, run.index), spawn_key=(1,)))
    d = ctx.robot.drive
    rated_torque = d.rated_current * d.torque_constant * d.gear
    rated = {"joint[k].tau": rated_torque, "joint[k].tauNominal": rated_torque,
             "joint[k].current": np.full(len(rated_torque), 100.0)}
    return apply_artefacts(rec, spec.artefacts, rng, rated, ctx.friction)


def alarms_by_artefact(alarm: np.ndarray, injected: list, reach: int, n_joints: int) -> dict:
    """{artefact kind: {channel: alarm samples}} of a cycle's per-channel alarms (N, channels;
    channels J1..Jn, then F for the task force's): each alarm sample goes to the first artefact, in
    ATTRIBUTION's order, whose samples extended by `reach` after them (a matcher's window) contain
    it; "elsewhere" where none does (with jitter or drift on: theirs, or the detector's own)."""
    n_rows = len(alarm)
    owner = np.full(n_rows, "elsewhere", dtype=object)
    for kind in reversed(ATTRIBUTION):
        for item in (i for i in injected if i.kind == kind):
            owner[item.first:min(item.last + reach, n_rows - 1) + 1] = kind
    out: dict = {}
    for row, col in zip(*np.nonzero(alarm)):
        label = f"J{col + 1}" if col < n_joints else "F"
        out.setdefault(str(owner[row]), {}).setdefault(label, 0)
        out[str(owner[row])][label] += 1
    return out


def _detector_rows(spec: Spec, out: dict, thresholds: dict, profiles: dict | None, time: np.ndarray,
                   anomaly: tuple | None, n_joints: int, injected: list | None = None) -> dict:
    """Per detector, a cycle's alarms against the thresholds (onsets, samples, whether and when the
    anomaly was detected), and with artefacts the alarm samples by artefact and channel."""
    grace = int(round(spec.collision["grace"] / spec.step))
    rows = {}
    for name, s in out.items():
        limits = _limits(s, thresholds[name], (profiles or {}).get(name))
        channels = s["valid"][:, None] & (s["score"] > limits)
        alarm = channels.any(axis=1)
        onsets = int(np.count_nonzero(alarm[1:] & ~alarm[:-1]) + alarm[0])
        row: dict = {"alarm_cycle": bool(alarm.any()), "alarms": onsets, "alarm_samples": int(np.count_nonzero(alarm))}
        if anomaly is not None:
            first, last = anomaly     # sample indices: the anomaly's first and last sample
            hit = first_detection(alarm, np.arange(len(alarm)), first, last, grace)
            row["early_alarm"] = bool(alarm[:first].any())
            row["detected"] = hit is not None
            row["delay_samples"] = int(hit - first) if hit is not None else -1
            row["delay_ms"] = float(1000 * (time[hit] - time[first])) if hit is not None else float("nan")
        if injected is not None:
            row["by_artefact"] = alarms_by_artefact(channels, injected, int(spec.detectors["window"]), n_joints)
        rows[name] = row
    return rows


def scored_run(spec: Spec, run: Run, reference: dict, thresholds: dict, profiles: dict | None = None) -> dict:
    """A scored cycle: per detector, its alarms against the thresholds the calibration set (for the
    profiled detectors, their profiles' at the matched section's end); with the spec's artefacts,
    the same cycle's recording with them scored against the same thresholds as well."""
    ctx = context(spec, run.robot, run.task)
    cycle, rec = _cycle(spec, run, ctx)
    ref = _with_reference_file(reference, ctx, run)
    attached = _attached(cycle)
    out = scores(rec, ref, ctx, detectors_of(spec), attached)
    time = rec["time"]
    window = int(spec.detectors["window"])
    phases = task_phases(cycle.program)
    n = ctx.robot.n_joints
    result = {"run": run, "pose_level": cycle.pose_level, "timing_level": cycle.timing_level, "force": cycle.force,
              "location": cycle.location, "duration_s": float(time[-1]), "notes": cycle.notes,
              "detectors": _detector_rows(spec, out, thresholds, profiles, time, cycle.anomaly, n)}
    for name, s in out.items():
        if name in MATCHERS:
            result["detectors"][name].update(_in_phase(s, phases, reference["phases"], window))
    if spec.artefacts.active:
        logged, injected, source = with_artefacts(spec, run, ctx, rec)
        anomaly = None
        if cycle.anomaly is not None:      # the anomaly's samples as logged
            first = int(np.searchsorted(source, cycle.anomaly[0], side="left"))
            last = max(int(np.searchsorted(source, cycle.anomaly[1], side="right")) - 1, first)
            anomaly = (min(first, len(source) - 1), min(last, len(source) - 1))
        logged_out = scores(logged, ref, ctx, detectors_of(spec), None if attached is None else attached[source])
        result["artefacts"] = {"injected": injected, "duration_s": float(logged["time"][-1]),
                               "detectors": _detector_rows(spec, logged_out, thresholds, profiles, logged["time"],
                                                           anomaly, n, injected)}
    return result
