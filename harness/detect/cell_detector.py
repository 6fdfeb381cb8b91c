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
from ..model.robots import Robot
from .force_direction import loaded_samples
from .matched import matched

USABLE_LEVER = 0.05    # m: a joint whose median lever where the force acts is below this cannot see it


def cell_detector_settings(robot: Robot, *, force: Sequence[float], force_frame: str, tool: Sequence[float] | None,
                           sample_step: float, **fields: Any) -> DetectorSettings:
    """The detector's settings for a cell of this robot: its DH table, the tool point (x, y, z[,
    roll, pitch, yaw] in the DH table's last frame; None: the table's own, whose orientation is also
    kept where only a point is given) and fields (window, method, lever_min, lever_mode, force_mode,
    ...). The force direction is given in the robot's base frame or TCP frame (force_frame) and
    turned into the DH table's base or tool frame (Robot.dh_force: the detector's chain has no base
    transform, and a URDF's base may be turned against the DH one, as the UR URDFs' is), except a
    tool-frame force with a tool that gives its orientation, which is in that tool frame already.
    The payload's levers (force_mode "payload") take the robot's qd, qdd (velocity_source
    "inputs"), their estimates assuming samples sample_step apart. Fields not given are the FMU's."""
    chain = robot.dh
    if chain is None:
        raise ValueError(f"{robot.name} has no DH table; give the detector one (DhChain)")
    if tool is not None:
        chain = replace(chain, tool=tuple(float(v) for v in (*tool, *chain.tool[len(tool):])))
    direction = np.asarray(force, float).reshape(3)
    if force_frame == "base" or tool is None or len(tool) != 6:
        direction = robot.dh_force(direction, FORCE_FRAMES.index(force_frame))
        direction = np.where(np.abs(direction) < 1e-12, 0.0, direction)      # a fitted alignment's rounding noise
    if fields.get("force_mode") == "payload":
        fields = {"velocity_source": "inputs", "velocity_sample_time": float(sample_step), **fields}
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
