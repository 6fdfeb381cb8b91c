"""The detector of a robot cell, as commissioning and the detection benchmark both configure and
judge it: its settings for the robot (``cell_detector_settings``: the robot's DH table and tool
point, the force direction turned into the DH table's frames, the payload levers' inputs) and the
joints a taught reference lets it monitor (``monitored_joints``: the rule of kamdtw check-reference
and calibrate, harness.commission.steps.reference_check). One place, so that what the benchmark measures is what a
commissioned cell runs."""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..fmi.detector_settings import FORCE_FRAMES, DetectorSettings
from ..model.dh import rpy_matrix
from ..model.robots import Robot
from .force_direction import loaded_samples
from .matched import matched

USABLE_LEVER = 0.05    # m: a joint whose median lever where the force acts is below this cannot see it


# The cells' detector where a cell file leaves a field out (harness.commission.cell.scenario reads
# the file; the benchmark's "default" detector is these too); the words are the detector's
# choices (harness.fmi.detector_settings)
# deviation_filter "median3-channels" is the default: a controller log's one-sample glitch (a UR10e's J2
# target current at the start/stop pose) false-alarmed every log without a median of three and none with
# it, the same collisions found one sample later. The median of each matched channel (computed from
# the sample's own deviations and levers), not of each deviation ("median3"): on the goals spec's UR5
# and UR10 load cells a median of the deviations joint by joint mixed instants of a payload's inertial
# torques that no task force explains, and raised the calibrated thresholds 3-8 times on J1, J2 and F
# (delay 1 -> 4 samples); the channels' median lowers them 20-40 % below no filter at all
# (docs/detection-benchmark.md)
# force_channel "projection" (F |s|, in the deviation's unit) is well-posed near upright, where F is not,
# and cut F's false alarms on a log's start/stop transients near upright 4 times (snap-fit, the
# artefacts spec), but it makes the channel pose-dependent: on the clean cells of the default spec it
# raised the false-alarm cycles of snap-fit from 0 to 5 and of drilling from 0 to 3 of 36, and on the
# built-in load cell (2 calibration runs) 1 of 2 held-out cycles (docs/detection-benchmark.md)
DETECTOR_DEFAULTS: dict[str, Any] = {"window": 50, "method": "ka-mdtw", "lever_min": 0.02, "lever_mode": "residual",
                                     "deviation_filter": "median3-channels", "force_channel": "force"}


def payload_fields(robot: Robot, chain_tool: Sequence[float], mass: float, com: ArrayLike,
                   inertia: ArrayLike) -> dict[str, float]:
    """The detector's payload parameters (force_mode "wrench") for the robot's stated payload: its
    mass, its centre of mass com (m, the robot's TCP frame) and inertia about it (kg m^2: xx, xy,
    xz, yy, yz, zz, TCP-frame axes), turned into the detector's tool frame chain_tool (x, y, z,
    roll, pitch, yaw in the DH table's last frame), which Robot.dh_alignment fixes to the same link."""
    _, flange = robot.dh_alignment()
    tcp = np.linalg.inv(flange)                   # the robot's TCP frame in the DH table's last frame
    x, y, z, roll, pitch, yaw = (float(v) for v in chain_tool)
    R_tool = rpy_matrix(roll, pitch, yaw)
    c = R_tool.T @ (tcp[:3, :3] @ np.asarray(com, float) + tcp[:3, 3] - np.array([x, y, z]))
    xx, xy, xz, yy, yz, zz = np.asarray(inertia, float).reshape(6)
    R = R_tool.T @ tcp[:3, :3]
    inertia_tool = R @ np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]) @ R.T
    c = np.where(np.abs(c) < 1e-12, 0.0, c)        # a fitted alignment's rounding noise
    fields = {"payload_mass": float(mass), **{f"payload_com_{a}": float(v) for a, v in zip("xyz", c)}}
    for (i, j), name in zip(((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)), ("xx", "xy", "xz", "yy", "yz", "zz")):
        value = inertia_tool[i, j]
        fields[f"payload_inertia_{name}"] = float(0.0 if abs(value) < 1e-15 else value)
    return fields


def cell_detector_settings(robot: Robot, *, force: Sequence[float], force_frame: str, tool: Sequence[float] | None,
                           sample_step: float, payload: tuple | None = None, **fields: Any) -> DetectorSettings:
    """The detector's settings for a cell of this robot: its DH table, the tool point (x, y, z[,
    roll, pitch, yaw] in the DH table's last frame; None: the table's own, whose orientation is also
    kept where only a point is given) and fields (window, method, lever_min, lever_mode, force_mode,
    ...). The force direction is given in the robot's base frame or TCP frame (force_frame) and
    turned into the DH table's base or tool frame (Robot.dh_force: the detector's chain has no base
    transform, and a URDF's base may be turned against the DH one, as the UR URDFs' is), except a
    tool-frame force with a tool that gives its orientation, which is in that tool frame already.
    The payload's levers (force_mode "payload", "wrench") take the robot's qd, qdd (velocity_source
    "inputs"), their estimates assuming samples sample_step apart; its whole wrench's ("wrench") the
    robot's stated payload (mass, com, inertia in the robot's TCP frame: payload_fields). Fields not
    given are the FMU's."""
    chain = robot.dh
    if chain is None:
        raise ValueError(f"{robot.name} has no DH table; give the detector one (DhChain)")
    if tool is not None:
        chain = replace(chain, tool=tuple(float(v) for v in (*tool, *chain.tool[len(tool):])))
    direction = np.asarray(force, float).reshape(3)
    if force_frame == "base" or tool is None or len(tool) != 6:
        direction = robot.dh_force(direction, FORCE_FRAMES.index(force_frame))
        direction = np.where(np.abs(direction) < 1e-12, 0.0, direction)      # a fitted alignment's rounding noise
    if fields.get("force_mode") in ("payload", "wrench"):
        fields = {"velocity_source": "inputs", "velocity_sample_time": float(sample_step), **fields}
    if fields.get("force_mode") == "wrench" and payload is not None:
        fields = {**payload_fields(robot, chain.tool, *payload), **fields}
    return DetectorSettings.for_chain(chain, force_frame=force_frame, force_x=float(direction[0]),
                                      force_y=float(direction[1]), force_z=float(direction[2]), **fields)


def median_levers(lever: np.ndarray, loaded: np.ndarray) -> np.ndarray:
    """Each joint's median lever (N, n) over the loaded samples, where the task's force acts (over
    every sample where none is loaded)."""
    where = loaded if loaded.any() else np.ones(len(lever), bool)
    return np.median(lever[where], axis=0)


def monitored_of(settings: DetectorSettings, medians: np.ndarray, usable_lever: float = USABLE_LEVER) -> np.ndarray:
    """The joints to monitor, from their median levers where the force acts: with lever-scaled
    matching (DetectorSettings.is_lever_scaled) those whose median is above usable_lever, the
    others cannot see the force; every joint where none can (the check then says what works
    instead), and with mDTW and the residual, which match torques."""
    sees = np.asarray(medians) > usable_lever
    return sees if settings.is_lever_scaled and sees.any() else np.ones(len(sees), bool)


def monitored_joints(settings: DetectorSettings, q: ArrayLike, deviation: ArrayLike,
                     usable_lever: float = USABLE_LEVER) -> np.ndarray:
    """The joints the detector with these settings monitors on a reference (q, deviation: (N, n)):
    monitored_of the median levers the detector measures (harness.detect.matched) over the
    reference's loaded samples (force_direction.loaded_samples)."""
    d = np.atleast_2d(np.asarray(deviation, float))
    return monitored_of(settings, median_levers(matched(settings, q, d).lever, loaded_samples(d)), usable_lever)
