"""identify-dh measured: DH tables identified from noisy single-axis moves against the true arm (the
figures of docs/identification.md).

For each arm and TCP noise level, the moves are sampled from the arm's kinematics (pinocchio), noise
is added, the chain is identified, and it is compared with the arm: the TCP pose at random joint
positions, each DH parameter against the exact table (the same frame choices on the true axes),
and the lever lengths (paper eq. 10) along a load-manipulation task, a weight in the base frame and
a force along the tool's z, against pinocchio's |J_v^T f|.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from ..detect.native_detector import lever_lengths     # the C core's (the numpy twin's are the same, 100 times slower)
from ..model.dh import STANDARD, TOOL, tcp_transform
from ..model.robots import Robot, load_robot
from ..commission.steps.identify_dh import (exact_chain, identify_recording, measure_kinematically, parameter_errors,
                                            positions_only, tcp_poses, with_noise)

ARMS = ("vp6242", "ur3", "ur5", "panda")
NOISES = (0.0, 1e-4, 5e-4)         # m: TCP position noise (orientation: noise / 0.1 m rad)
WEIGHT = np.array([0.0, 0.0, -1.0])  # the load's weight, base frame
TOOL_FORCE = np.array([0.0, 0.0, 1.0])  # an insertion force, along the tool's z


def task_positions(robot: Robot, seed: int = 0) -> np.ndarray:
    """Joint positions (N, n) along a load-manipulation cycle: for the VP-6242 the built-in cell's
    taught program, for another arm a pick and six places drawn within 80 % of its limits."""
    from ..commission.cell.scenario_program import build_program
    from ..commission.cell.scenario import load_scenario
    from ..tasks.load_manipulation import load_manipulation
    if robot.name == "vp6242":
        return build_program(load_scenario("load-manipulation"))[0].q
    rng = np.random.default_rng(seed)
    low, high = 0.8 * np.maximum(robot.lower, -2.0), 0.8 * np.minimum(robot.upper, 2.0)
    pick = rng.uniform(low, high) * 0.5
    places = np.clip(pick + rng.uniform(-0.6, 0.6, (6, robot.n_joints)), low, high)
    return load_manipulation(pick, places, step=0.008).q


def true_levers(robot: Robot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio's |J_v^T f| at the TCP for the weight (base frame) and the tool force (tool frame), (N, n) each."""
    data = robot.model.createData()
    weight, tool = np.empty_like(q), np.empty_like(q)
    for i, qi in enumerate(q):
        J = pin.computeFrameJacobian(robot.model, data, qi, robot.tcp_frame, pin.LOCAL_WORLD_ALIGNED)[:3]
        weight[i] = np.abs(J.T @ WEIGHT)
        tool[i] = np.abs(J.T @ (data.oMf[robot.tcp_frame].rotation @ TOOL_FORCE))
    return weight, tool


@dataclass
class IdentificationResult:
    """One identification compared with the arm: the largest TCP position (m) and orientation (rad)
    errors at random q, the largest error of each DH parameter kind against the exact table, and the
    largest lever errors (m) along the task beside the largest true levers."""
    arm: str
    noise: float
    orientation: bool
    tcp_position: float
    tcp_rotation: float
    parameters: dict
    lever_weight: float
    lever_tool: float
    lever_weight_max: float
    lever_tool_max: float


def evaluate(robot: Robot, noise: float, seed: int = 0, orientation: bool = True, convention: int = STANDARD,
             samples: int = 31, q_task: np.ndarray | None = None, span: float | None = None) -> IdentificationResult:
    """Identify the arm from its kinematics with noise (m) and compare (see the module's notes).
    Without orientation the TCP positions alone are fitted, measured at a marker 58 mm off the TCP
    (the TCP lies on the last axis of every built-in arm), each joint over ±1.5 rad (within its
    limits; span overrides the ±0.6 rad or ±1.5 rad); the tool-frame levers are then not defined."""
    marker = None if orientation else (0.05, 0.03, 0.0)
    if span is None:
        span = 0.6 if orientation else 1.5   # a circle's plane needs a long arc (its sagitta)
    clean = measure_kinematically(robot, span=span, samples=samples, marker=marker)
    recording = with_noise(clean if orientation else positions_only(clean), noise, seed)
    result = identify_recording(recording, [row["type"] for row in robot.joint_table()], convention)
    exact, _ = exact_chain(robot, result.home, convention, marker, orientation)
    qs = np.random.default_rng(seed + 1).uniform(np.maximum(robot.lower, -1.5), np.minimum(robot.upper, 1.5),
                                                 (50, robot.n_joints))
    true_pose = tcp_poses(robot, qs, marker)
    ident = np.array([result.base @ tcp_transform(result.chain, q) for q in qs])
    position = float(np.max(np.linalg.norm(ident[:, :3, 3] - true_pose.position, axis=1)))
    rotation = float("nan")
    if orientation:
        turn = np.einsum("nji,njk->nik", ident[:, :3, :3], true_pose.rotation)
        rotation = float(np.max(Rotation.from_matrix(turn).magnitude()))
    errors = parameter_errors(result.chain, exact)
    parameters = {name: float(np.max(np.abs(v))) for name, v in errors.items() if name != "tool"}
    parameters["tool_position"] = float(np.linalg.norm(errors["tool"]))
    q_task = task_positions(robot) if q_task is None else q_task
    if orientation:
        weight, tool = true_levers(robot, q_task)
        f_dh = result.base[:3, :3].T @ WEIGHT
        lever_weight = float(np.max(np.abs(lever_lengths(result.chain, q_task, f_dh) - weight)))
        lever_tool = float(np.max(np.abs(lever_lengths(result.chain, q_task, TOOL_FORCE, TOOL) - tool)))
        tool_max = float(np.max(tool))
    else:
        weight = _marker_levers(robot, q_task, marker)
        f_dh = result.base[:3, :3].T @ WEIGHT
        lever_weight = float(np.max(np.abs(lever_lengths(result.chain, q_task, f_dh) - weight)))
        lever_tool = tool_max = float("nan")
    return IdentificationResult(robot.name, noise, orientation, position, rotation, parameters, lever_weight,
                                lever_tool, float(np.max(weight)), tool_max)


def _marker_levers(robot: Robot, q: np.ndarray, marker) -> np.ndarray:
    """|J_v^T f| of the weight at the marker (a point fixed in the TCP frame)."""
    model = pin.Model(robot.model)
    tcp = model.frames[robot.tcp_frame]
    frame = model.addFrame(pin.Frame("marker", tcp.parentJoint, 0, tcp.placement * pin.SE3(np.eye(3), np.asarray(marker, float)),
                                     pin.FrameType.OP_FRAME))
    data = model.createData()
    return np.array([np.abs(pin.computeFrameJacobian(model, data, qi, frame, pin.LOCAL_WORLD_ALIGNED)[:3].T @ WEIGHT)
                     for qi in q])


def identification_table(arms: tuple = ARMS, noises: tuple = NOISES, seeds: int = 3, orientation: bool = True,
                         span: float | None = None) -> list[IdentificationResult]:
    """For each arm and noise, the worst of `seeds` identifications (each figure its own worst)."""
    rows = []
    for arm in arms:
        robot = load_robot(arm)
        q_task = task_positions(robot)
        for noise in noises:
            runs = [evaluate(robot, noise, seed, orientation, q_task=q_task, span=span)
                    for seed in range(seeds if noise else 1)]
            worst = runs[0]
            for run in runs[1:]:
                for field in ("tcp_position", "tcp_rotation", "lever_weight", "lever_tool"):
                    setattr(worst, field, max(getattr(worst, field), getattr(run, field)))
                worst.parameters = {k: max(v, run.parameters[k]) for k, v in worst.parameters.items()}
            rows.append(worst)
    return rows


def format_table(rows: list[IdentificationResult]) -> str:
    """The results as a Markdown table (mm, mrad)."""
    lines = ["| arm | TCP noise | TCP position | TCP orientation | a, d | alpha, offset | tool position | "
             "weight's lever: error / largest | tool force's lever: error / largest |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        p = r.parameters
        rotation = "—" if np.isnan(r.tcp_rotation) else f"{r.tcp_rotation * 1e3:.3g} mrad"
        tool = "—" if np.isnan(r.lever_tool) else f"{r.lever_tool * 1e3:.3g} / {r.lever_tool_max * 1e3:.0f} mm"
        lines.append(
            f"| {r.arm} | {r.noise * 1e3:.1f} mm | {r.tcp_position * 1e3:.3g} mm | {rotation} | "
            f"{max(p['a'], p['d']) * 1e3:.3g} mm | {max(p['alpha'], p['offset']) * 1e3:.3g} mrad | "
            f"{p['tool_position'] * 1e3:.3g} mm | {r.lever_weight * 1e3:.3g} / {r.lever_weight_max * 1e3:.0f} mm | "
            f"{tool} |")
    return "\n".join(lines)


def main_identification(seeds: int = 5) -> None:
    """Print the tables for the built-in arms: TCP poses with each joint moved ±0.6 rad and ±1.5 rad,
    and TCP positions alone (±1.5 rad); each figure the worst of `seeds` noise seeds."""
    print(f"TCP poses measured (orientation noise: position noise / 0.1 m), each joint over ±0.6 rad; worst of {seeds} seeds:")
    print(format_table(identification_table(seeds=seeds, span=0.6)))
    print("\nTCP poses, each joint over ±1.5 rad (within its limits):")
    print(format_table(identification_table(seeds=seeds, span=1.5)))
    print("\nTCP positions only, at a marker 58 mm off the TCP, each joint over ±1.5 rad:")
    print(format_table(identification_table(seeds=seeds, orientation=False)))
    print("\nThe VP-6242's levers of the load's weight along the load-manipulation cell, per joint (seed 0, ±0.6 rad):")
    print(joint_levers(load_robot("vp6242")))


def joint_levers(robot: Robot, noises: tuple = NOISES[1:], seed: int = 0, span: float = 0.6) -> str:
    """Per joint, the weight's lever along the task from the true arm (pinocchio) beside the error of
    the one from the identified table, for each noise (seed), as a Markdown table (mm)."""
    q_task = task_positions(robot)
    weight, _ = true_levers(robot, q_task)
    clean = measure_kinematically(robot, span=span, samples=31)
    types = [row["type"] for row in robot.joint_table()]
    errors = []
    for noise in noises:
        result = identify_recording(with_noise(clean, noise, seed), types)
        levers = lever_lengths(result.chain, q_task, result.base[:3, :3].T @ WEIGHT)
        errors.append(np.max(np.abs(levers - weight), axis=0))
    head = " | ".join(f"error at {noise * 1e3:g} mm" for noise in noises)
    lines = [f"| joint | true lever along the task (min – max) | {head} |", "|---|---|" + "---|" * len(noises)]
    for k in range(robot.n_joints):
        cells = " | ".join(f"{e[k] * 1e3:.3f} mm" for e in errors)
        lines.append(f"| {k + 1} | {weight[:, k].min() * 1e3:.1f} – {weight[:, k].max() * 1e3:.1f} mm | {cells} |")
    return "\n".join(lines)
