"""Joint servo design with python-control: PID gains per joint and the margins that check them.

The controller runs the nominal model as feedforward, so the feedback only sees what the model
misses. Each joint's loop is designed on the rigid plant 1 / (J s^2 + b s), with J the joint's
diagonal of the mass matrix (plus armature) at a given pose and b its viscous friction, for a
closed-loop natural frequency and damping, then checked in discrete time: zero-order hold at the
servo step and one step of computation delay, as the FMU runs it.
"""
from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
import pinocchio as pin

from ..model.robots import Robot


@dataclass
class JointLoop:
    kp: float
    kd: float
    ki: float
    inertia: float
    gain_margin_db: float
    phase_margin_deg: float
    crossover_hz: float
    stable: bool


def _margins(loop, step: float) -> tuple[float, float, float]:
    """Gain margin (ratio), phase margin (deg) and crossover (rad/s) of a discrete loop, read off its
    frequency response at the (last) gain crossover and the phase crossovers above it. The loop
    has three integrators, so the phase starts at -270 deg; unwrapping from the Nyquist frequency
    down keeps the margins those of the crossover that matters."""
    w = np.logspace(-1, np.log10(np.pi / step), 4000)
    resp = control.frequency_response(loop, w)
    mag, phase = np.abs(resp.complex).ravel(), np.unwrap(np.angle(resp.complex).ravel()[::-1])[::-1]
    phase = phase - 2 * np.pi * np.round((phase[-1] + np.pi) / (2 * np.pi))   # Nyquist end near -180..-540
    above = np.flatnonzero(mag >= 1.0)
    if len(above) == 0:
        return float("inf"), float("inf"), 0.0
    c = above[-1]
    pm = 180.0 + np.degrees(phase[c])
    pm = (pm + 180.0) % 360.0 - 180.0
    crossings = np.flatnonzero((np.diff(np.sign(np.sin((phase + np.pi) / 2))) != 0))
    crossings = crossings[crossings > c]
    gm = 1.0 / mag[crossings[0]] if len(crossings) else float("inf")
    return float(gm), float(pm), float(w[c])


def design_gains(robot: Robot, bandwidth_hz: float = 8.0, damping: float = 1.0, integral_ratio: float = 0.1,
                 step: float = 0.001, q=None) -> tuple[dict, list[JointLoop]]:
    """PID gains {kp, kd, ki} (arrays per joint) placing each joint's closed-loop poles at
    bandwidth_hz with the given damping (ki = integral_ratio * wn * kp), the inertia they are
    designed for ({servoInertia}: the RobotDynamics FMU scales the feedback by the mass matrix
    relative to it, so the design holds in every pose), and each loop's check."""
    q = np.zeros(robot.n_joints) if q is None else np.asarray(q, float)
    M = pin.crba(robot.model, robot.model.createData(), q)
    wn = 2 * np.pi * bandwidth_hz
    gains = {"kp": [], "kd": [], "ki": [], "servoInertia": []}
    loops = []
    z = control.tf([1, 0], [1], step)
    for k in range(robot.n_joints):
        J = float(M[k, k] + robot.drive.armature[k])
        kp, kd = J * wn ** 2, 2 * damping * wn * J
        ki = integral_ratio * wn * kp
        # The servo feeds back the measured position and velocity (no differentiated error):
        # L(z) = [(kp + ki T/(z-1)) P_q(z) + kd P_v(z)] / z, with P_q, P_v the zero-order-hold
        # samplings of u -> q and u -> qd, and one step of computation delay (conservative).
        p_q = control.c2d(control.tf([1.0], [J, float(robot.drive.viscous[k]), 0.0]), step, "zoh")
        p_v = control.c2d(control.tf([1.0], [J, float(robot.drive.viscous[k])]), step, "zoh")
        c_q = control.tf([kp, ki * step - kp], [1.0, -1.0], step)
        loop = (c_q * p_q + kd * p_v) / z
        gm, pm, wgc = _margins(loop, step)
        closed = control.feedback(loop, 1)
        stable = bool(np.all(np.abs(control.poles(closed)) < 1.0))
        loops.append(JointLoop(kp, kd, ki, J, float(20 * np.log10(gm)) if np.isfinite(gm) else float("inf"),
                               float(pm), float(wgc) / (2 * np.pi), stable))
        for key, value in (("kp", kp), ("kd", kd), ("ki", ki), ("servoInertia", J)):
            gains[key].append(value)
    return {k: np.array(v) for k, v in gains.items()}, loops
