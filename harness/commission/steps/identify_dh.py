"""identify-dh: a robot's DH table from single-axis moves, for an arm whose table nobody has.

From a home pose each joint moves alone; the TCP's pose (or only its position) is recorded at each
sample. The moves come from the RobotDynamics FMU (its ``tcp.*`` outputs, driven through a servoed
trajectory), from the robot's kinematics directly (what a controller's ``actual_TCP_pose`` is: its
forward kinematics of the measured q), or from a recording: an RTDE log with ``actual_q_k`` and
``actual_TCP_pose_0..5`` (x, y, z and an axis-angle rotation vector) or our CSV with ``q1..qN`` and
``tcp_x, tcp_y, tcp_z`` (and ``tcp_roll, tcp_pitch, tcp_yaw``). harness.model.identify fits the
axes and builds the chain.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from ...fmi.build import build_fmu
from ...fmi.driver import run_fmu
from ...fmi.files import replacing
from ...model.dh import PRISMATIC, STANDARD, DhChain, rpy_matrix
from ...model.identify import ORIENTATION_LENGTH, AxisMove, IdentificationError, JointAxis, fit_axes, identify_chain
from ...model.robots import Robot
from ...sim.servo import design_gains
from ...sim.trajectory import point_to_point
from ..logs.recording import RecordingError, recording_header, named_columns, limits_fault

POSE = ("x", "y", "z", "roll", "pitch", "yaw")
PRISMATIC_SPAN = 0.05       # m: how far a prismatic joint moves each way, where span is in rad


@dataclass(frozen=True)
class TcpRecording:
    """Joint positions (N, n) and the TCP measured with them: positions (N, 3) in the base frame and,
    if recorded, rotations (N, 3, 3)."""
    q: np.ndarray
    position: np.ndarray
    rotation: np.ndarray | None
    source: str = ""


def single_axis_program(robot: Robot, home: ArrayLike, span: float = 0.6) -> np.ndarray:
    """Waypoints (K, n): from home each joint in turn to home + span, home - span and back (within
    the joint's limits; a prismatic joint moves PRISMATIC_SPAN m where span is rad)."""
    home = np.asarray(home, dtype=float)
    waypoints = [home]
    for k in range(robot.n_joints):
        reach = PRISMATIC_SPAN if robot.joint_table()[k]["type"] == PRISMATIC else span
        for target in (home[k] + reach, home[k] - reach, home[k]):
            q = home.copy()
            q[k] = np.clip(target, robot.lower[k], robot.upper[k])
            waypoints.append(q)
    return np.array(waypoints)


def default_home(robot: Robot) -> np.ndarray:
    """q = 0, moved into the joint limits where it lies outside."""
    return np.clip(np.zeros(robot.n_joints), robot.lower, robot.upper)


def measure_kinematically(robot: Robot, home: ArrayLike | None = None, span: float = 0.6, samples: int = 41,
                          marker: ArrayLike | None = None) -> TcpRecording:
    """The single-axis moves sampled from the robot's forward kinematics (pinocchio): samples per
    move, each joint over home ± span. marker (x, y, z in the TCP frame) measures that point
    instead of the TCP (a tracker's target off the axes, for positions-only identification)."""
    home = default_home(robot) if home is None else np.asarray(home, dtype=float)
    waypoints = single_axis_program(robot, home, span)
    qs = [home[None]]          # the recording starts at home, as a real one does
    for k in range(robot.n_joints):
        _, high, low, _ = waypoints[3 * k:3 * k + 4]
        q = np.tile(home, (samples, 1))
        q[:, k] = np.linspace(low[k], high[k], samples)
        qs.append(q)
    return tcp_poses(robot, np.vstack(qs), marker)


def tcp_poses(robot: Robot, q: ArrayLike, marker: ArrayLike | None = None) -> TcpRecording:
    """The TCP pose (or the marker's: a point in the TCP frame) of the robot at each q (N, n)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    data = robot.model.createData()
    position, rotation = np.empty((len(q), 3)), np.empty((len(q), 3, 3))
    offset = np.zeros(3) if marker is None else np.asarray(marker, dtype=float)
    for i, qi in enumerate(q):
        pin.framesForwardKinematics(robot.model, data, qi)
        T = data.oMf[robot.tcp_frame]
        rotation[i] = T.rotation
        position[i] = T.translation + T.rotation @ offset
    return TcpRecording(q, position, rotation, f"{robot.name} kinematics")


def measure_on_fmu(robot: Robot, work_dir: os.PathLike | str, home: ArrayLike | None = None, span: float = 0.6,
                   move_time: float = 3.0, step: float = 0.008) -> TcpRecording:
    """The single-axis moves run on the RobotDynamics FMU, servoed (quintic moves of move_time s,
    recorded every step s): its measured q and TCP pose outputs. The servo's tracking error shows
    as the other joints' small motion during a move (split_moves bounds it)."""
    home = default_home(robot) if home is None else np.asarray(home, dtype=float)
    waypoints = single_axis_program(robot, home, span)
    trajectory = point_to_point(waypoints, move_time, step, dwell=0.1)
    gains, _ = design_gains(robot, step=0.001)
    n = robot.n_joints
    params = robot.fmu_parameters(gains, **{f"joint[{k + 1}].q0": float(home[k]) for k in range(n)})
    inputs = {}
    for name, values in (("qRef", trajectory.q), ("qdRef", trajectory.qd), ("qddRef", trajectory.qdd)):
        inputs.update({f"joint[{k + 1}].{name}": values[:, k] for k in range(n)})
    outputs = [f"joint[{k + 1}].q" for k in range(n)] + [f"tcp.{c}" for c in POSE]
    fmu = build_fmu("RobotDynamics", Path(work_dir) / "fmus")
    out = run_fmu(fmu, inputs, outputs, start_values=params, step_size=step, instance_name="identify-dh")
    q = np.column_stack([out[f"joint[{k + 1}].q"] for k in range(n)])
    rotation = np.array([rpy_matrix(r, p, y) for r, p, y in zip(out["tcp.roll"], out["tcp.pitch"], out["tcp.yaw"])])
    return TcpRecording(q, np.column_stack([out["tcp.x"], out["tcp.y"], out["tcp.z"]]), rotation,
                        f"{robot.name} on RobotDynamics")


def with_noise(recording: TcpRecording, noise: float, seed: int = 0,
               orientation_length: float = ORIENTATION_LENGTH) -> TcpRecording:
    """The recording with Gaussian noise of noise (m, standard deviation per coordinate) on the TCP
    positions and of noise / orientation_length (rad, per axis) on its orientations."""
    if noise < 0 or not np.isfinite(noise):
        raise ValueError(f"noise: {noise!r} m must be finite and >= 0")
    rng = np.random.default_rng(seed)
    position = recording.position + noise * rng.normal(size=recording.position.shape)
    rotation = recording.rotation
    if rotation is not None:
        turn = Rotation.from_rotvec(noise / orientation_length * rng.normal(size=(len(rotation), 3)))
        rotation = (turn * Rotation.from_matrix(rotation)).as_matrix()
    return TcpRecording(recording.q, position, rotation, recording.source)


def at_marker(recording: TcpRecording, marker: ArrayLike) -> TcpRecording:
    """The recording of a marker (x, y, z in the TCP frame) instead of the TCP: what a tracker's
    target off the axes measures (needs the recording's orientations)."""
    if recording.rotation is None:
        raise ValueError("at_marker: the recording has no orientations to place the marker with")
    position = recording.position + recording.rotation @ np.asarray(marker, dtype=float)
    return TcpRecording(recording.q, position, recording.rotation, recording.source)


def positions_only(recording: TcpRecording) -> TcpRecording:
    """The recording without its orientations (what a laser tracker gives)."""
    return TcpRecording(recording.q, recording.position, None, recording.source)


def split_moves(recording: TcpRecording, home: ArrayLike | None = None, tolerance: float = 2e-3,
                max_samples: int = 200) -> tuple[list[AxisMove], np.ndarray]:
    """The recording cut into single-axis moves: joint k's samples are those where every other joint
    is within tolerance (rad or m) of home (default: the first sample), at most max_samples of them
    evenly spread (a controller's log at 125 Hz has thousands; they add time, not accuracy).
    IdentificationError names a joint that never moved alone."""
    q = recording.q
    home = q[0].copy() if home is None else np.asarray(home, dtype=float)
    off = np.abs(q - home) > tolerance
    moves = []
    for k in range(q.shape[1]):
        others = np.delete(off, k, axis=1)
        mask = ~others.any(axis=1)
        if not off[mask, k].any():
            raise IdentificationError(f"{recording.source or 'recording'}: joint {k + 1} never moves alone "
                                      f"from the home pose (by more than {tolerance:g} with the others within it)")
        mask = np.flatnonzero(mask)
        if len(mask) > max_samples:
            mask = mask[np.round(np.linspace(0, len(mask) - 1, max_samples)).astype(int)]
        rotation = None if recording.rotation is None else recording.rotation[mask]
        moves.append(AxisMove(k, q[mask], recording.position[mask], rotation))
    return moves, home


def read_tcp_recording(path: os.PathLike | str, n_joints: int | None = None, robot: Robot | None = None) -> TcpRecording:
    """A recording of TCP poses with joint positions: an RTDE log (``actual_q_0..``,
    ``actual_TCP_pose_0..5``, the rotation as an axis-angle vector) or our CSV (``q1..qN``,
    ``tcp_x, tcp_y, tcp_z`` and optionally ``tcp_roll, tcp_pitch, tcp_yaw``), its joint positions
    within the robot's limits where a robot is given. RecordingError names the file, line and
    column of what is wrong."""
    path = Path(path)
    header_line, header, rows = recording_header(path)
    if "actual_TCP_pose_0" in header or "actual_q_0" in header:
        n = n_joints or sum(1 for c in header if c.startswith("actual_q_") and c[9:].isdigit())
        q_names = [f"actual_q_{k}" for k in range(n)]
        pose_names = [f"actual_TCP_pose_{k}" for k in range(6)]
        cols, lines, _ = named_columns(path, header_line, header, rows, q_names + pose_names)
        position = np.column_stack([cols[c] for c in pose_names[:3]])
        rotvec = np.column_stack([cols[c] for c in pose_names[3:]])
        far = np.flatnonzero(np.max(np.abs(rotvec), axis=1) > 1e3)       # a turn of 1000 rad is no pose
        if len(far):
            raise RecordingError(f"recording '{path}' line {lines[far[0]]}: actual_TCP_pose_3..5 "
                                 f"({', '.join(f'{v:.6g}' for v in rotvec[far[0]])}) is no rotation vector (rad, at most a "
                                 "turn long)")
        rotation = Rotation.from_rotvec(rotvec).as_matrix()
    else:
        n = n_joints or sum(1 for c in header if c.startswith("q") and c[1:].isdigit())
        if n == 0:
            raise RecordingError(f"recording '{path}' line {header_line}: no joint columns q1..qN or actual_q_0..")
        q_names = [f"q{k + 1}" for k in range(n)]
        angles = [f"tcp_{c}" for c in POSE[3:]]
        has_rotation = any(c in header for c in angles)
        pose_names = [f"tcp_{c}" for c in POSE[:3]] + (angles if has_rotation else [])
        cols, lines, _ = named_columns(path, header_line, header, rows, q_names + pose_names)
        position = np.column_stack([cols[c] for c in pose_names[:3]])
        rotation = np.array([rpy_matrix(*a) for a in zip(*(cols[c] for c in angles))]) if has_rotation else None
    q = np.column_stack([cols[c] for c in q_names])
    fault = None if robot is None or q.shape[1] != robot.n_joints else limits_fault(q, robot)
    if fault is not None:
        i, k, why = fault
        raise RecordingError(f"recording '{path}' line {lines[i]}, column {header.index(q_names[k]) + 1} "
                             f"({q_names[k]}): {why}")
    return TcpRecording(q, position, rotation, str(path))


def write_tcp_recording(path: os.PathLike | str, recording: TcpRecording) -> Path:
    """Write a TCP recording as our CSV (q1..qN, tcp_x..tcp_z and, with orientations, tcp_roll..tcp_yaw)."""
    path = Path(path)
    n = recording.q.shape[1]
    names = [f"q{k + 1}" for k in range(n)] + [f"tcp_{c}" for c in POSE[:3]]
    columns: list = [recording.q, recording.position]
    if recording.rotation is not None:
        names += [f"tcp_{c}" for c in POSE[3:]]
        columns.append([pin.rpy.matrixToRpy(R) for R in recording.rotation])   # roll, pitch, yaw
    table = np.hstack(columns)
    with replacing(path) as tmp, open(tmp, "w", newline="") as fh:
        fh.write(f"# kamdtw TCP recording: {len(table)} samples, {n} joints ({recording.source})\n")
        fh.write(",".join(names) + "\n")
        for row in table:
            fh.write(",".join(repr(float(v)) for v in row) + "\n")
    return path


@dataclass(frozen=True)
class Identification:
    """The identified arm: its DH chain, the pose (4x4) of the chain's base frame in the measurement's
    frame, the home pose, and each joint's fitted axis (residuals, radius, scale)."""
    chain: DhChain
    base: np.ndarray
    home: np.ndarray
    axes: list[JointAxis]


def identify_recording(recording: TcpRecording, joint_types: ArrayLike | None = None, convention: int = STANDARD,
                       home: ArrayLike | None = None, base: ArrayLike | None = None, name: str = "identified",
                       min_radius: float = 0.005) -> Identification:
    """The DH chain of the arm that made the recording (single-axis moves from home, see split_moves);
    joint_types default to all revolute; base as in dh_from_axes."""
    moves, home = split_moves(recording, home)
    types = [0] * recording.q.shape[1] if joint_types is None else [int(t) for t in joint_types]
    try:
        axes = fit_axes(moves, home, types, min_radius)
        chain, B = identify_chain(axes, home, convention, base, name=name)
    except ValueError as exc:      # IdentificationError, or a degenerate axis: say whose moves
        raise IdentificationError(f"{recording.source or 'recording'}: {exc}") from None
    return Identification(chain, B, home, axes)


def true_axes(robot: Robot, home: ArrayLike, marker: ArrayLike | None = None,
              orientation: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The arm's joint axes at home from its pinocchio model (directions (n, 3), points (n, 3)) and
    its TCP pose (4x4): what a perfect measurement would give. marker: the pose of that point in
    the TCP frame instead; orientation=False: with the base frame's orientation, as identify_chain
    takes a measurement of positions alone."""
    data = robot.model.createData()
    home = np.asarray(home, dtype=float)
    pin.framesForwardKinematics(robot.model, data, home)
    directions, points = np.empty((robot.n_joints, 3)), np.empty((robot.n_joints, 3))
    for k, row in enumerate(robot.joint_table()):
        M = data.oMi[k + 1]
        directions[k], points[k] = M.rotation @ row["axis"], M.translation
    tcp = data.oMf[robot.tcp_frame].homogeneous.copy()
    if marker is not None:
        tcp[:3, 3] += tcp[:3, :3] @ np.asarray(marker, dtype=float)
    if not orientation:
        tcp[:3, :3] = np.eye(3)
    return directions, points, tcp


def exact_chain(robot: Robot, home: ArrayLike, convention: int = STANDARD, marker: ArrayLike | None = None,
                orientation: bool = True) -> tuple[DhChain, np.ndarray]:
    """The arm's exact DH chain in the identification's frame choices (dh_from_axes on its true axes,
    the home pose's values moved into the offsets; marker, orientation as in true_axes): the table a perfect
    measurement identifies. It
    describes the same arm as a published table, which may choose other signs of the x axes."""
    from ...model.axes_dh import dh_from_axes
    home = np.asarray(home, dtype=float)
    directions, points, tcp = true_axes(robot, home, marker, orientation)
    types = [int(row["type"]) for row in robot.joint_table()]
    chain, B = dh_from_axes(directions, points, types, tcp, convention, name=f"{robot.name} (exact)")
    offset = [float(np.arctan2(np.sin(o - (h if t != PRISMATIC else 0.0)), np.cos(o - (h if t != PRISMATIC else 0.0))))
              for o, h, t in zip(chain.offset, home, types)]
    d = [v - (h if t == PRISMATIC else 0.0) for v, h, t in zip(chain.d, home, types)]
    return DhChain(a=chain.a, alpha=chain.alpha, d=tuple(d), offset=tuple(offset), joint_type=chain.joint_type,
                   convention=chain.convention, tool=chain.tool, name=chain.name), B


ANGLES = ("alpha", "offset")


def parameter_errors(identified: DhChain, exact: DhChain) -> dict[str, np.ndarray]:
    """identified - exact for each DH parameter row (a, alpha, d, offset: (n,); angles wrapped to
    (-pi, pi]), the tool's position (3,) and the angle of the rotation between the tools'
    orientations (``tool_rotation``, rad: roll, pitch and yaw differ by more near pitch = ±pi/2)."""
    errors = {}
    for name in ("a", "alpha", "d", "offset"):
        diff = np.asarray(getattr(identified, name), float) - np.asarray(getattr(exact, name), float)
        errors[name] = np.arctan2(np.sin(diff), np.cos(diff)) if name in ANGLES else diff
    errors["tool"] = np.asarray(identified.tool[:3], float) - np.asarray(exact.tool[:3], float)
    turn = identified.tool_transform()[:3, :3].T @ exact.tool_transform()[:3, :3]
    errors["tool_rotation"] = np.array(Rotation.from_matrix(turn).magnitude())
    return errors


def _numbers(values) -> str:
    return "[" + ", ".join(f"{float(v):.9g}" if abs(v) >= 1e-12 else "0.0" for v in values) + "]"


def _pose(T: np.ndarray) -> tuple[float, ...]:
    return (*T[:3, 3], *pin.rpy.matrixToRpy(T[:3, :3]))


def robot_table(identification: Identification, limits: ArrayLike | None = None, comment: str = "") -> str:
    """The identified arm as a cell file's [robot] table (TOML, the DH form of
    harness.model.robot_table): ``dh = {convention, a, alpha, d, offset, joint_types, tool,
    name}`` (m, rad; tool (x, y, z, roll, pitch, yaw) in the last DH frame) and ``limits`` where
    given ((n, 2), rad or m). The DH base frame's pose in the measurement's frame goes into a comment:
    a cell built from the table has its base frame there (the same frame up to the noise when the
    first axis is the measurement frame's z through its origin, as on a floor-mounted arm)."""
    chain = identification.chain
    types = ", ".join('"prismatic"' if t == PRISMATIC else '"revolute"' for t in chain.joint_type)
    lines = [f"# {line}" for line in comment.splitlines()]
    lines.append("# the DH base frame in the measurement's base frame (x, y, z, roll, pitch, yaw): "
                 + _numbers(_pose(identification.base)))
    lines += ["[robot]",
              "dh = { " + ", ".join([
                  f'convention = "{"modified" if chain.convention else "standard"}"', f"a = {_numbers(chain.a)}",
                  f"alpha = {_numbers(chain.alpha)}", f"d = {_numbers(chain.d)}", f"offset = {_numbers(chain.offset)}",
                  f"joint_types = [{types}]", f"tool = {_numbers(chain.tool)}",
                  f'name = "{chain.name}"']) + " }"]
    if limits is not None:
        lines.append("limits = [" + ", ".join(_numbers(pair) for pair in np.asarray(limits, float)) + "]")
    return "\n".join(lines) + "\n"


def write_robot_table(path: os.PathLike | str, identification: Identification, limits: ArrayLike | None = None,
                      comment: str = "") -> Path:
    """Write robot_table(...) to path, whole or not at all."""
    path = Path(path)
    with replacing(path) as tmp:
        Path(tmp).write_text(robot_table(identification, limits, comment), encoding="utf-8")
    return path


def identify_dh(robot: Robot | str | None = None, recording: os.PathLike | str | None = None, noise: float = 0.0,
                convention: int = STANDARD, use_fmu: bool = False, orientation: bool = True, span: float = 0.6,
                seed: int = 0, work_dir: os.PathLike | str | None = None,
                marker: ArrayLike | None = None) -> Identification:
    """A DH table identified from single-axis moves (see the module's notes).

    With ``recording`` (an RTDE log or our TCP CSV, see read_tcp_recording) the moves are read from it
    and ``robot``, if given, only says the joint types. Otherwise ``robot`` (a Robot, a built-in name or
    a URDF path) makes the moves: on the RobotDynamics FMU (``use_fmu``, built in ``work_dir``) or from
    its kinematics (what a controller's actual_TCP_pose is). ``noise`` (m) is Gaussian noise added to
    the TCP positions (and noise / 0.1 m rad to its orientations); ``orientation=False`` fits the
    positions alone; ``marker`` (x, y, z in the TCP frame) measures that point instead of the TCP
    (positions alone need a point off every axis, and a long arc: span 1.5 rad); ``span`` (rad) is
    how far each joint moves each way; ``convention`` 0 standard, 1 modified DH."""
    from ...model.robots import load_robot
    arm = load_robot(robot) if isinstance(robot, (str, os.PathLike)) else robot
    if recording is not None:
        measured = read_tcp_recording(recording, arm.n_joints if arm is not None else None, arm)
    elif arm is None:
        raise ValueError("identify_dh: give a robot to move or a recording of its single-axis moves")
    elif use_fmu:
        import tempfile
        with tempfile.TemporaryDirectory(prefix="kamdtw-identify-") as tmp:
            measured = measure_on_fmu(arm, work_dir or tmp, span=span)
    else:
        measured = measure_kinematically(arm, span=span)
    if marker is not None:
        measured = at_marker(measured, marker)
    if noise:
        measured = with_noise(measured, noise, seed)
    if not orientation:
        measured = positions_only(measured)
    types = None if arm is None else [int(row["type"]) for row in arm.joint_table()]
    if arm is not None and measured.q.shape[1] != arm.n_joints:
        raise RecordingError(f"recording '{measured.source}': {measured.q.shape[1]} joints, {arm.name} has {arm.n_joints}")
    name = f"{arm.name}-identified" if arm is not None else "identified"
    return identify_recording(measured, types, convention, name=name)


def comparison_lines(identification: Identification, robot: Robot, marker: ArrayLike | None = None) -> list[str]:
    """Lines comparing the identified chain with the robot's exact one: each DH parameter (identified,
    exact, error), and the TCP and the weight's levers at 50 random joint positions. marker: the
    point measured instead of the TCP (x, y, z in the TCP frame)."""
    from ...detect.levers import lever_lengths
    from ...model.dh import tcp_transform
    chain = identification.chain
    orientation = all(a.home_rotation is not None for a in identification.axes)
    exact, B_exact = exact_chain(robot, identification.home, chain.convention, marker, orientation)
    errors = parameter_errors(chain, exact)
    lines = [f"per-parameter errors against {robot.name}'s exact table (the same frame choices on its true axes):",
             f"{'joint':>5} {'a (mm)':>22} {'alpha (mrad)':>24} {'d (mm)':>22} {'offset (mrad)':>24}"]
    for k in range(chain.n_joints):
        cells = []
        for name, scale in (("a", 1e3), ("alpha", 1e3), ("d", 1e3), ("offset", 1e3)):
            cells.append(f"{getattr(exact, name)[k] * scale:10.3f} {errors[name][k] * scale:+10.3f}")
        lines.append(f"{k + 1:>5} " + "  ".join(f"{c:>22}" for c in cells))
    tool = errors["tool"]
    lines.append(f"tool: position error {np.linalg.norm(tool) * 1e3:.3f} mm, orientation error "
                 f"{float(errors['tool_rotation']) * 1e3:.3f} mrad")
    rng = np.random.default_rng(0)
    qs = rng.uniform(np.maximum(robot.lower, -1.5), np.minimum(robot.upper, 1.5), (50, robot.n_joints))
    true = tcp_poses(robot, qs, marker)
    ident = np.array([identification.base @ tcp_transform(chain, q) for q in qs])
    weight = np.array([0.0, 0.0, -1.0])
    levers = lever_lengths(chain, qs, identification.base[:3, :3].T @ weight)
    exact_levers = lever_lengths(exact, qs, B_exact[:3, :3].T @ weight)
    position_error = np.max(np.linalg.norm(ident[:, :3, 3] - true.position, axis=1))
    lines.append(f"at 50 random poses: TCP position error up to {position_error * 1e3:.3f} mm; "
                 f"the weight's levers off by up to {np.max(np.abs(levers - exact_levers)) * 1e3:.3f} mm "
                 f"(the largest is {np.max(exact_levers) * 1e3:.0f} mm)")
    return lines
