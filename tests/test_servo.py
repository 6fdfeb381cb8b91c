"""The servo check: each joint loop's margins and crossover, against a dense frequency sweep of the
same loop discretized independently (scipy's zero-order hold of the state-space plant, evaluated
as (zI - A)^-1, no transfer-function polynomials), and the README's figures for the VP-6242."""
import numpy as np
import pytest
from scipy.signal import cont2discrete

from harness.model.robots import load_robot
from harness.sim.servo import design_gains

STEP = 0.001


def swept_margins(loop, viscous: float, step: float = STEP, points: int = 100_000):
    """Gain margin (dB), phase margin (deg) and crossover (Hz) of L = [(kp + ki T/(z-1)) P_q + kd P_v] / z,
    P_q, P_v the ZOH samplings of u -> q, u -> qd of 1 / (J s^2 + b s): the last gain crossover,
    and the first phase crossing of -180 deg above it, each refined by linear interpolation."""
    J = loop.inertia
    A, B = np.array([[0.0, 1.0], [0.0, -viscous / J]]), np.array([[0.0], [1.0 / J]])
    Ad, Bd, *_ = cont2discrete((A, B, np.eye(2), np.zeros((2, 1))), step, method="zoh")
    w = np.logspace(-1, np.log10(np.pi / step), points)[:-1]
    z = np.exp(1j * w * step)
    x = np.linalg.solve(z[:, None, None] * np.eye(2) - Ad, np.broadcast_to(Bd, (len(z), 2, 1)))[:, :, 0]
    p_q, p_v = x[:, 0], x[:, 1]
    L = ((loop.kp + loop.ki * step / (z - 1)) * p_q + loop.kd * p_v) / z
    mag = np.abs(L)
    c = np.flatnonzero(np.diff(np.sign(mag - 1)))[-1]                    # last gain crossover
    f = (1 - mag[c]) / (mag[c + 1] - mag[c])
    wc = w[c] + f * (w[c + 1] - w[c])
    phase_c = np.angle(L[c]) + f * np.angle(L[c + 1] / L[c])
    pm = np.degrees(phase_c) % 360 - 180
    # -180 deg crossings: the imaginary part changes sign with the real part negative
    above = np.arange(c + 1, len(w) - 1)
    cross = above[(np.sign(L.imag[above]) != np.sign(L.imag[above + 1])) & (L.real[above] < 0)]
    if len(cross) == 0:
        return np.inf, pm, wc / (2 * np.pi)
    i = cross[0]
    g = L.imag[i] / (L.imag[i] - L.imag[i + 1])
    gain = np.abs(L.real[i] + g * (L.real[i + 1] - L.real[i]))
    return -20 * np.log10(gain), pm, wc / (2 * np.pi)


@pytest.mark.parametrize("name", ["vp6242", "ur5", "panda"])
def test_margins_match_a_dense_sweep(name):
    robot = load_robot(name)
    _, loops = design_gains(robot, step=STEP)
    for k, loop in enumerate(loops):
        gm, pm, crossover = swept_margins(loop, float(robot.drive.viscous[k]))
        assert loop.stable
        assert loop.gain_margin_db == pytest.approx(gm, abs=2e-3), (name, k)
        assert loop.phase_margin_deg == pytest.approx(pm, abs=2e-3), (name, k)
        assert loop.crossover_hz == pytest.approx(crossover, abs=2e-3), (name, k)


def test_vp6242_figures_of_the_readme():
    _, loops = design_gains(load_robot("vp6242"), step=STEP)
    pm = [loop.phase_margin_deg for loop in loops]
    assert 68 <= min(pm) and max(pm) <= 81.5                        # "phase margin 68-81 deg"
    assert all(19.5 < loop.gain_margin_db < 20.5 for loop in loops)     # "about 20 dB"
    assert all(15.5 < loop.crossover_hz < 16.5 for loop in loops)       # "crossover at 16 Hz"
