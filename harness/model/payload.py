"""A carried payload identified from joint-torque deviations: mass, centre of mass and, where the
motion excites it, inertia.

A payload held rigidly by the last link adds to the joint torques what it adds to the last body's
inertial parameters: with pinocchio's joint-torque regressor Y(q, qd, qdd) (nv x 10 per body, the
body's parameters pi = [m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz] in its joint
frame, inertia about the joint frame's origin) the deviations of the carried samples are

    tau_measured - tau_nominal = Y_last(q, qd, qdd) pi_payload + noise,

linear in pi_payload: least squares over the carried samples, the parameters' covariance from the
residuals (sigma^2 (Y^T Y)^-1, sigma^2 the residuals' variance, times the residuals' correlation
time in samples: what the model leaves out, e.g. accelerations a log's q cannot show, is not white
noise, and counting its samples as independent would make the estimate look surer than it is). The mass and the first moments are
excited by gravity in any pose that turns the last link's frame; the inertia only by the payload's
angular acceleration and velocity, which point-to-point moves with a still wrist barely give. A
parameter whose standard deviation is more than its physical scale (the mass's: a tenth of itself;
the first moments': the mass times 1 cm; the inertia's: the mass times (2 cm)^2) is reported as not
excited, and a fit without excited inertia takes the payload as a point mass (inertia zero about
its centre), which keeps the mass and centre of mass from trading off against unseen inertia.

Frames: the result is given in the robot's TCP frame (the Scenario's payload_com, payload_inertia:
the frame RobotDynamics attaches the payload in), computed in the last joint's frame.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from .robots import Robot

PARAMETER_NAMES = ("m", "m*cx", "m*cy", "m*cz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
INERTIA_ORDER = ("xx", "xy", "xz", "yy", "yz", "zz")    # the Scenario's order of an inertia's entries
# a parameter is excited when its standard deviation is below its scale: the mass's share of itself,
# the first moment's lever (m), the inertia's radius of gyration (m)
MASS_SCALE, MOMENT_LEVER, INERTIA_RADIUS = 0.1, 0.01, 0.02
# a stated payload mismatches when it is this many standard deviations (and the floors) off
MISMATCH_SIGMAS = 4.0
MASS_FLOOR, COM_FLOOR = 0.02, 0.005     # relative mass, m: what the model's own error may leave


class PayloadIdentificationError(ValueError):
    """The samples do not determine the payload; the message says why."""


def _tcp_in_last(robot: Robot) -> pin.SE3:
    frame = robot.model.frames[robot.tcp_frame]
    if frame.parentJoint != robot.model.njoints - 1:
        raise ValueError(f"{robot.name}: the TCP frame is not on the last joint")
    return frame.placement


def payload_inertia(robot: Robot, mass: float, com: ArrayLike, inertia: ArrayLike = (0.0,) * 6) -> pin.Inertia:
    """A payload (mass kg, centre of mass m and inertia about it kg m^2 as xx, xy, xz, yy, yz, zz,
    both in the TCP frame) as a pinocchio Inertia in the last joint's frame."""
    xx, xy, xz, yy, yz, zz = (float(v) for v in inertia)
    _tcp_in_last(robot)         # the regressor's parameters are the last body's: the TCP must be on it
    return robot.payload_body(float(mass), np.asarray(com, float).reshape(3),
                              np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]))


def payload_regressor(robot: Robot, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray:
    """The joint torques' regressor in the last body's 10 inertial parameters (PARAMETER_NAMES, last
    joint frame) at states (N, n): (N, n, 10), with the model's gravity; a payload pi adds Y @ pi."""
    q, qd, qdd = (np.atleast_2d(np.asarray(x, float)) for x in (q, qd, qdd))
    if not q.shape == qd.shape == qdd.shape or q.shape[1] != robot.n_joints:
        raise ValueError(f"q, qd, qdd: expected (N, {robot.n_joints}) each, got {q.shape}, {qd.shape}, {qdd.shape}")
    data = robot.model.createData()
    return np.array([pin.computeJointTorqueRegressor(robot.model, data, a, b, c)[:, -10:]
                     for a, b, c in zip(q, qd, qdd)])


@dataclass(frozen=True)
class PayloadEstimate:
    """An identified payload, in the TCP frame: mass (kg), centre of mass (m) and inertia about it
    (kg m^2, xx, xy, xz, yy, yz, zz; None where the motion did not excite it), each with its
    standard deviation; parameters (10, PARAMETER_NAMES, last joint frame) and their covariance;
    which parameters were excited; the samples used and the residuals' rms (N m)."""
    mass: float
    com: np.ndarray
    inertia: np.ndarray | None
    mass_std: float
    com_std: np.ndarray
    inertia_std: np.ndarray | None
    parameters: np.ndarray
    covariance: np.ndarray
    excited: np.ndarray
    samples: int
    rms: float
    not_excited: tuple = field(default=())

    def mismatches(self, mass: float, com: ArrayLike) -> list[str]:
        """What is wrong with a stated payload (mass kg, centre of mass m in the TCP frame) given
        this estimate: each figure off by more than MISMATCH_SIGMAS standard deviations and the
        floors (MASS_FLOOR of the mass, COM_FLOOR), in words; [] when it fits."""
        out = []
        com = np.asarray(com, float).reshape(3)
        mass_limit = max(MISMATCH_SIGMAS * self.mass_std, MASS_FLOOR * max(abs(mass), abs(self.mass)))
        if abs(self.mass - mass) > mass_limit:
            out.append(f"mass {self.mass:.3f} kg identified, {mass:.3f} kg stated (limit +-{mass_limit:.3f} kg)")
        if self.mass > 0.0:
            com_limit = np.maximum(MISMATCH_SIGMAS * self.com_std, COM_FLOOR)
            off = np.abs(self.com - com) > com_limit
            if np.any(off):
                out.append(f"centre of mass [{_mm(self.com)}] mm identified, [{_mm(com)}] mm stated "
                           f"(limits +-[{_mm(com_limit)}] mm)")
        return out

    def summary(self) -> str:
        """The estimate in one line: mass, centre of mass, inertia where excited, with 1-sigma."""
        text = (f"{self.mass:.3f} +- {self.mass_std:.3f} kg, centre of mass [{_mm(self.com)}] "
                f"+- [{_mm(self.com_std)}] mm (TCP frame)")
        if self.inertia is not None and self.inertia_std is not None:
            text += (f", inertia [{', '.join(f'{v:.2e}' for v in self.inertia)}] +- "
                     f"[{', '.join(f'{v:.1e}' for v in self.inertia_std)}] kg m^2")
        if self.not_excited:
            text += f"; not excited: {', '.join(self.not_excited)}"
        return text + f" ({self.samples} samples, rms residual {self.rms:.3g} N m)"


def _mm(v: ArrayLike) -> str:
    return ", ".join(f"{1e3 * x:.1f}" for x in np.asarray(v, float))


def correlation_samples(residual: np.ndarray, longest: int = 200) -> float:
    """How many consecutive samples of residuals (N, n) count as one independent one: 1 + 2 sum of
    their autocorrelation over the lags up to its first non-positive value (at most `longest`),
    averaged over the joints; at least 1."""
    r = residual - residual.mean(axis=0)
    var = np.sum(r ** 2, axis=0)
    factors = []
    for k in range(r.shape[1]):
        if var[k] <= 0:
            continue
        total = 1.0
        for lag in range(1, min(longest, len(r) - 1)):
            rho = float(r[lag:, k] @ r[:-lag, k]) / var[k]
            if rho <= 0:
                break
            total += 2.0 * rho
        factors.append(total)
    return float(np.mean(factors)) if factors else 1.0


def _fit(Y: np.ndarray, d: np.ndarray, columns: np.ndarray, n_joints: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Least squares of d on Y's columns (the others zero), rows sample-major with n_joints per
    sample: parameters, covariance, residual rms."""
    A = Y[:, columns]
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    x, *_ = np.linalg.lstsq(A / scale, d, rcond=None)
    params = np.zeros(Y.shape[1])
    params[columns] = x / scale
    resid = d - A @ params[columns]
    dof = max(len(d) - int(columns.sum()), 1)
    sigma2 = float(resid @ resid) / dof * correlation_samples(resid.reshape(-1, n_joints))
    cov = np.zeros((Y.shape[1], Y.shape[1]))
    cov[np.ix_(columns, columns)] = sigma2 * np.linalg.pinv((A / scale).T @ (A / scale)) / np.outer(scale, scale)
    return params, cov, float(np.sqrt(np.mean(resid ** 2)))


def _point_mass_fit(Y: np.ndarray, d: np.ndarray, n_joints: int, iterations: int = 20) -> tuple[np.ndarray, np.ndarray, float]:
    """The payload as a point mass: its inertia about the joint origin m S(c)^T S(c) follows from
    (m, m c); fitted by fixed-point iteration on the linear fit of (m, m c) (the inertia's share of
    the torques is small where it is not excited, so this converges in a few steps)."""
    first = np.zeros(10, bool)
    first[:4] = True
    inertia = np.zeros(10)
    for _ in range(iterations):
        params, cov, rms = _fit(Y, d - Y @ inertia, first, n_joints)
        m = params[0]
        new = np.zeros(10)
        if m > 0:
            new[4:] = pin.Inertia(m, params[1:4] / m, np.zeros((3, 3))).toDynamicParameters()[4:]
        if np.allclose(new, inertia, rtol=1e-10, atol=1e-14):
            break
        inertia = new
    return params + inertia, cov, rms


def identify_payload(robot: Robot, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, deviation: ArrayLike,
                     carried: ArrayLike | None = None, joints: ArrayLike | None = None) -> PayloadEstimate:
    """The payload from deviations (N, n) (measured - nominal joint torques, N m) at states q, qd,
    qdd (N, n) of the robot: least squares over the carried samples (carried: (N,) bool; None: all)
    and the joints given (0-based; None: all). PayloadIdentificationError if too few samples or
    nothing identifies the mass."""
    q, qd, qdd, deviation = (np.atleast_2d(np.asarray(x, float)) for x in (q, qd, qdd, deviation))
    if deviation.shape != q.shape:
        raise ValueError(f"deviation: expected the shape of q {q.shape}, got {deviation.shape}")
    keep = np.ones(len(q), bool) if carried is None else np.asarray(carried, bool).reshape(len(q))
    cols = np.arange(robot.n_joints) if joints is None else np.asarray(joints, int)
    if keep.sum() * len(cols) < 20:
        raise PayloadIdentificationError(f"{int(keep.sum())} carried samples: too few to identify a payload")
    if not np.all(np.isfinite(deviation[keep])) or not np.all(np.isfinite(q[keep])):
        raise ValueError("q and the deviations must be finite where the payload is carried")
    Y = payload_regressor(robot, q[keep], qd[keep], qdd[keep])[:, cols, :].reshape(-1, 10)
    d = deviation[keep][:, cols].reshape(-1)
    params, cov, rms = _fit(Y, d, np.ones(10, bool), len(cols))
    m = params[0]
    if not m > 0 or np.sqrt(cov[0, 0]) > MASS_SCALE * abs(m):
        raise PayloadIdentificationError(f"the deviations do not identify a payload's mass ({m:.3g} +- "
                                         f"{np.sqrt(cov[0, 0]):.3g} kg): is the payload carried in these samples?")
    std = np.sqrt(np.diag(cov))
    scale = np.r_[MASS_SCALE * m, np.full(3, m * MOMENT_LEVER), np.full(6, m * INERTIA_RADIUS ** 2)]
    excited = std <= scale
    if not np.all(excited[4:]):
        params, cov, rms = _point_mass_fit(Y, d, len(cols))
        m = params[0]
        excited[4:] = False
    return _estimate(robot, params, cov, excited, int(keep.sum()), rms)


def _estimate(robot: Robot, params: np.ndarray, cov: np.ndarray, excited: np.ndarray, samples: int,
              rms: float) -> PayloadEstimate:
    """The parameters in the TCP frame, each figure's standard deviation by first-order propagation."""
    tcp_inv = _tcp_in_last(robot).inverse()

    def figures(p: np.ndarray) -> np.ndarray:
        inertia = tcp_inv.act(pin.Inertia.FromDynamicParameters(p))
        I = inertia.inertia
        return np.r_[inertia.mass, inertia.lever, I[0, 0], I[0, 1], I[0, 2], I[1, 1], I[1, 2], I[2, 2]]

    value = figures(params)
    J = np.zeros((10, 10))
    for j in range(10):
        h = 1e-7 * max(abs(params[j]), 1e-3)
        step = np.zeros(10)
        step[j] = h
        J[:, j] = (figures(params + step) - figures(params - step)) / (2 * h)
    std = np.sqrt(np.maximum(np.diag(J @ cov @ J.T), 0.0))
    with_inertia = bool(np.all(excited[4:]))
    names = tuple(n for n, e in zip(PARAMETER_NAMES, excited) if not e)
    if not with_inertia:
        names = tuple(n for n in names if not n.startswith("I")) + ("inertia",)
    return PayloadEstimate(float(value[0]), value[1:4], value[4:] if with_inertia else None, float(std[0]), std[1:4],
                           std[4:] if with_inertia else None, params, cov, excited, samples, rms, names)


def carried_samples(robot: Robot, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, deviation: ArrayLike,
                    iterations: int = 8, smooth: int = 9) -> np.ndarray:
    """Which samples carry the payload, for a log that does not say: alternately fit a point-mass
    payload to the samples taken as carried and take as carried the samples it explains (residual
    below the deviation itself by a margin of the noise), starting from every sample, a run of
    fewer than `smooth` samples folded into its neighbours. (N,) bool."""
    q, qd, qdd, deviation = (np.atleast_2d(np.asarray(x, float)) for x in (q, qd, qdd, deviation))
    Y = payload_regressor(robot, q, qd, qdd)
    carried = np.ones(len(q), bool)
    for _ in range(iterations):
        if carried.sum() < 2:
            break
        params, _, rms = _point_mass_fit(Y[carried].reshape(-1, 10), deviation[carried].reshape(-1), deviation.shape[1])
        predicted = Y @ params
        explained = np.sum(deviation ** 2, axis=1) - np.sum((deviation - predicted) ** 2, axis=1)
        new = _fold_short_runs(explained > 2.0 * rms ** 2 * deviation.shape[1], smooth)
        if np.array_equal(new, carried):
            break
        carried = new
    return carried


def _fold_short_runs(mask: np.ndarray, shortest: int) -> np.ndarray:
    """mask with every run of equal values shorter than `shortest` samples flipped (short gaps and blips)."""
    out = mask.copy()
    edges = np.flatnonzero(np.diff(out.astype(int))) + 1
    starts, ends = np.r_[0, edges], np.r_[edges, len(out)]
    for a, b in zip(starts, ends):
        if b - a < shortest and (a > 0 or b < len(out)):
            out[a:b] = ~out[a:b]
    return out
