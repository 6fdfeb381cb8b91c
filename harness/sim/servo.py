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
from numpy.typing import ArrayLike
import pinocchio as pin

from ..model.robots import Robot


@dataclass
class JointLoop:
    """One joint's designed servo loop: its gains, the inertia they were designed for, and the
    loop's margins, crossover and stability."""
    kp: float
    kd: float
    ki: float
    inertia: float
    gain_margin_db: float
    phase_margin_deg: float
    crossover_hz: float
    stable: bool


def _margins(loop, step: float) -> tuple[float, float, float]:
    """Gain margin (ratio), phase margin (deg) and crossover (rad/s) of a discrete loop, from
    python-control's stability margins: the phase margin at the (last) gain crossover, the gain
    margin at the first phase crossover above it.

    On the loop's frequency response (an FRD, 200 points from 0.1 rad/s to Nyquist: its spline
    gives the crossings to 1e-5 of a dense sweep), not on the transfer function: the polynomial
    method looks for |L| = 1 as roots of a polynomial in z whose roots cluster at z = 1 (the
    integrators), and for these loops it returns gain crossovers near 0.3-1.5 Hz where |L| is in
    fact 30-1500, so its smallest phase margin is meaningless (-2 deg for a loop with 68).
    The loop has three integrators, so its phase starts at -270 deg and crosses -180 deg at low
    frequency where the gain is large: a lower gain margin, which is why the gain margin taken is
    that of the first phase crossover above the gain crossover."""
    w = np.logspace(-1, np.log10(np.pi / step), 200)[:-1]
    gm, pm, _, w_phase, w_gain, _ = control.stability_margins(control.FRD(loop, w, smooth=True), returnall=True)
    if len(w_gain) == 0:
        return float("inf"), float("inf"), 0.0
    last = int(np.argmax(w_gain))
    above = w_phase > w_gain[last]
    return (float(np.min(gm[above])) if above.any() else float("inf")), float(pm[last]), float(w_gain[last])


def design_gains(robot: Robot, bandwidth_hz: float = 8.0, damping: float = 1.0, integral_ratio: float = 0.1,
                 step: float = 0.001, q: ArrayLike | None = None) -> tuple[dict, list[JointLoop]]:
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
