"""An arm's nominal joint signal identified from its own logs: tau = Y(q, qd, qdd) theta, fitted by
least squares, as in the dynamic-calibration literature (Gautier & Khalil; Swevers et al.).

theta holds, for each body, pinocchio's ten inertial parameters (m, m c, the inertia about the
joint frame's origin: pin.computeJointTorqueRegressor's columns), and for each joint its drive's
armature (qdd), viscous (qd) and Coulomb friction (tanh(qd / COULOMB_VELOCITY), the smooth sign
RobotDynamics' nominal model uses) and a constant offset (a sensor's or a current's bias).

The log's unit need not be N·m. A motor current is the joint torque over its drive's constant,
i_k = tau_k / c_k, so joint k's row is i_k = Y_k (theta / c_k): still linear, with a parameter
vector of its own that absorbs c_k. Each joint is therefore fitted on its own row, in the log's
unit, and the masses of theta / c_k stay >= 0 as theta's do (c_k > 0).

Per joint k:
- the base parameters: the columns of Y_k that the rows can tell apart, found numerically by QR
  with column pivoting on regressors stacked at random states (structural, not what one log
  happens to excite); the others are combinations of them (beta = theta_base + K theta_rest);
- the fit: bounded least squares (scipy.optimize.lsq_linear) on every standard parameter, with
  the physical constraints masses >= 0, armature >= 0, viscous >= 0, Coulomb >= 0 (the offset
  is free), and a Tikhonov term (a share of each column's size over random states of the arm, chosen per joint among
  REGULARIZATIONS by the cross-validation) pulling theta towards the built-in model's parameters
  scaled to the log's unit: a direction the logs do not excite stays at the model's value instead
  of taking any value the noise likes, and a log too poor to fit the arm keeps the model. The inertias are not
  held to be positive definite (a pseudo-inertia constraint would need a semidefinite program).

Numpy, scipy and pinocchio only: the logs are read and differentiated in harness.commission.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..fmi.files import write_atomic

COULOMB_VELOCITY = 0.01     # rad/s: tanh(qd / this) is the Coulomb term's sign, as RobotDynamics' nominal model
DRIVE_TERMS = ("armature", "viscous", "coulomb", "offset")
INERTIAL_TERMS = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
# the prior's weights tried, relative to each column's typical norm (_fit_joint); the cross-validation
# chooses one per joint (1e-4: the data's own least squares, 10: the built-in model's parameters)
REGULARIZATIONS = (1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0)
BASE_TOLERANCE = 1e-8       # |R_ii| under this share of |R_00| (unit-norm columns): a dependent column
MAX_FIT_SAMPLES = 50000     # a longer log is fitted on evenly spaced samples of it (time: the regressor's)
FOLDS = 5                   # k-fold cross-validation of a single log, in contiguous blocks
FORMAT = "kamdtw identified nominal 1"


class DynamicsFitError(ValueError):
    """The logs cannot identify the arm's nominal (too few samples, no motion); the message says why."""


def parameter_names(n_joints: int) -> list[str]:
    """The names of theta's entries: body k's inertial ones ("m3", "Izz3"), then joint k's drive's."""
    return ([f"{name}{k}" for k in range(1, n_joints + 1) for name in INERTIAL_TERMS]
            + [f"{name}{k}" for k in range(1, n_joints + 1) for name in DRIVE_TERMS])


def _check_model(model: pin.Model) -> int:
    if model.nq != model.nv or model.nv != model.njoints - 1:
        raise ValueError(f"the identification takes a chain of 1-DoF joints, the model has nq {model.nq}, "
                         f"nv {model.nv}, {model.njoints - 1} joints")
    return model.nv


def regressor(model: pin.Model, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray:
    """Y (N, n, 14 n): joint torques = Y theta at each sample, theta as parameter_names orders it."""
    n = _check_model(model)
    q, qd, qdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, qdd))
    data = model.createData()
    Y = np.zeros((len(q), n, 14 * n))
    for i, (qi, vi, ai) in enumerate(zip(q, qd, qdd)):
        Y[i, :, :10 * n] = pin.computeJointTorqueRegressor(model, data, qi, vi, ai)
    joints = np.arange(n)
    drive = 10 * n + 4 * joints
    Y[:, joints, drive] = qdd
    Y[:, joints, drive + 1] = qd
    Y[:, joints, drive + 2] = np.tanh(qd / COULOMB_VELOCITY)
    Y[:, joints, drive + 3] = 1.0
    return Y


def model_parameters(model: pin.Model, armature: ArrayLike, viscous: ArrayLike, coulomb: ArrayLike) -> np.ndarray:
    """theta of a pinocchio model and a drive (armature, viscous, Coulomb per joint; no offset)."""
    n = _check_model(model)
    inertial = np.concatenate([model.inertias[k].toDynamicParameters() for k in range(1, n + 1)])
    drive = np.column_stack([np.broadcast_to(np.asarray(v, float), (n,)) for v in (armature, viscous, coulomb)]
                            + [np.zeros(n)])
    return np.concatenate([inertial, drive.ravel()])


def _columns_of_joint(n: int, k: int) -> np.ndarray:
    """The columns of theta that joint k's row can depend on: bodies k.. and joint k's drive."""
    return np.r_[np.arange(10 * k, 10 * n), 10 * n + 4 * k + np.arange(4)]


def _lower_bounds(n: int, columns: np.ndarray) -> np.ndarray:
    """0 for masses, armatures, viscous and Coulomb friction; -inf for the rest."""
    nonneg = np.zeros(14 * n, bool)
    nonneg[10 * np.arange(n)] = True
    for j in range(n):
        nonneg[10 * n + 4 * j: 10 * n + 4 * j + 3] = True
    return np.where(nonneg[columns], 0.0, -np.inf)


def random_states(model: pin.Model, lower: ArrayLike, upper: ArrayLike, samples: int = 400,
                  seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q within the limits, qd and qdd in (-2, 2) rad/s (rad/s^2): states that excite every column the
    structure lets move, for the numerical base parameters."""
    n = _check_model(model)
    rng = np.random.default_rng(seed)
    lo = np.maximum(np.asarray(lower, float), -np.pi)
    hi = np.minimum(np.asarray(upper, float), np.pi)
    return (lo + (hi - lo) * rng.random((samples, n)), rng.uniform(-2, 2, (samples, n)),
            rng.uniform(-2, 2, (samples, n)))


@dataclass(frozen=True)
class BaseParameters:
    """Joint k's base parameters: theta's columns kept (base) and the rest as combinations of them,
    beta = theta[base] + combination @ theta[rest]; Y_k theta = Y_k[:, base] beta for every state."""
    base: np.ndarray
    rest: np.ndarray
    combination: np.ndarray

    def of(self, theta: ArrayLike) -> np.ndarray:
        """beta of a full parameter vector theta."""
        theta = np.asarray(theta, dtype=float)
        return theta[self.base] + self.combination @ theta[self.rest]


def base_parameters(Y: np.ndarray, k: int) -> BaseParameters:
    """Joint k's (0-based) base parameters from regressors Y (N, n, 14 n) stacked at exciting states:
    QR with column pivoting of the row's columns scaled to unit norm, rank by BASE_TOLERANCE."""
    from scipy.linalg import qr, solve_triangular
    n = Y.shape[1]
    columns = _columns_of_joint(n, k)
    A = Y[:, k, columns]
    norms = np.linalg.norm(A, axis=0)
    live = norms > BASE_TOLERANCE * np.max(norms)        # a column of rounding errors only is no column
    A, columns, norms = A[:, live], columns[live], norms[live]
    _, R, order = qr(A / norms, mode="economic", pivoting=True)
    diagonal = np.abs(np.diag(R))
    rank = int(np.sum(diagonal > BASE_TOLERANCE * diagonal[0]))
    kept, dropped = order[:rank], order[rank:]
    # in scaled columns: A_rest = A_base R11^-1 R12, so theta_base' = theta_base + diag(1/nb) R11^-1 R12 diag(nr)
    K = solve_triangular(R[:rank, :rank], R[:rank, rank:]) if len(dropped) else np.zeros((rank, 0))
    K = K / norms[kept][:, None] * norms[dropped][None, :]
    base = columns[kept]
    ordering = np.argsort(base)
    return BaseParameters(base[ordering], columns[dropped], K[ordering])


@dataclass(frozen=True)
class Motion:
    """One log's samples for the fit: q, qd, qdd (N, n) and the measured signal (N, n), in the log's unit."""
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    signal: np.ndarray
    name: str = ""


@dataclass(frozen=True)
class NominalFit:
    """An arm's identified nominal: per joint, the standard parameters in the log's unit (theta / c_k,
    rows of theta), the base parameters they make, and the cross-validated residuals (rms per joint,
    in the unit) against the rms of the signal (what nominal = "zero" leaves) and of what the
    built-in model leaves (scaled per joint to the unit by least squares where it is not N·m)."""
    robot: str
    unit: str
    theta: np.ndarray                  # (n, 14 n): joint k's parameter vector (zero where its row has no column)
    residual_rms: np.ndarray           # cross-validated, per joint
    signal_rms: np.ndarray
    model_rms: np.ndarray
    validation: str                    # how the residuals were cross-validated
    samples: int
    model_scale: np.ndarray = field(default_factory=lambda: np.zeros(0))   # the model's per-joint scale to the unit

    @property
    def n_joints(self) -> int:
        """The arm's joints."""
        return int(self.theta.shape[0])

    @property
    def r_squared(self) -> np.ndarray:
        """1 - (residual rms / signal rms)^2 per joint: the share of the signal's power the fit explains
        on samples it was not fitted on."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.signal_rms > 0, 1 - (self.residual_rms / self.signal_rms) ** 2, 0.0)

    def predict(self, model: pin.Model, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray:
        """The nominal signal (N, n), in the fit's unit, at the states given."""
        if _check_model(model) != self.n_joints:
            raise ValueError(f"the fit is of an arm of {self.n_joints} joints, the model has {model.nv}")
        return predict(regressor(model, q, qd, qdd), self.theta)

    def summary(self) -> str:
        """One line: the residual rms per joint against the signal's, R², and what zero and the model leave."""
        joints = ", ".join(f"J{k + 1} {r:.3g}/{s:.3g}" for k, (r, s) in enumerate(zip(self.residual_rms, self.signal_rms)))
        return (f"identified nominal ({self.unit}, {self.validation}): residual rms / signal rms {joints}; "
                f"R² min {float(np.min(self.r_squared)):.3f}; the built-in model leaves "
                f"{', '.join(f'{v:.3g}' for v in self.model_rms)}")

    def to_json(self) -> dict[str, Any]:
        """The fit as the file stores it."""
        n = self.n_joints
        return {"format": FORMAT, "robot": self.robot, "unit": self.unit, "joints": n,
                "coulomb_velocity": COULOMB_VELOCITY, "samples": self.samples, "validation": self.validation,
                "residual_rms": _floats(self.residual_rms), "signal_rms": _floats(self.signal_rms),
                "model_rms": _floats(self.model_rms), "r_squared": _floats(self.r_squared),
                "model_scale": _floats(self.model_scale),
                "parameters": parameter_names(n),
                "theta": [_floats(row) for row in self.theta]}


def _floats(values: ArrayLike) -> list[float]:
    return [float(v) for v in np.asarray(values, dtype=float).ravel()]


def predict(Y: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Each joint's row of Y (N, n, P) times its own parameter vector (theta (n, P)): (N, n)."""
    return np.einsum("nkp,kp->nk", Y, theta)


@dataclass
class _Sums:
    """What least squares needs of a stretch of samples, per joint k: A_k^T A_k, A_k^T y_k, y_k^T y_k
    and the same of the built-in model's prediction p_k (A_k: joint k's columns of Y), and the count."""
    gram: list
    moment: list
    power: np.ndarray
    model_moment: np.ndarray
    model_power: np.ndarray
    samples: int

    def __add__(self, other: _Sums) -> _Sums:
        return _Sums([a + b for a, b in zip(self.gram, other.gram)], [a + b for a, b in zip(self.moment, other.moment)],
                     self.power + other.power, self.model_moment + other.model_moment,
                     self.model_power + other.model_power, self.samples + other.samples)


def _sums(model: pin.Model, motion: Motion, prior: np.ndarray, chunk: int = 2000) -> _Sums:
    """The sums of a motion, its regressor built a chunk of samples at a time (memory: chunk x n x 14 n)."""
    n = model.nv
    columns = [_columns_of_joint(n, k) for k in range(n)]
    gram = [np.zeros((len(c), len(c))) for c in columns]
    moment = [np.zeros(len(c)) for c in columns]
    power, model_moment, model_power = np.zeros(n), np.zeros(n), np.zeros(n)
    for a in range(0, len(motion.q), chunk):
        b = a + chunk
        Y = regressor(model, motion.q[a:b], motion.qd[a:b], motion.qdd[a:b])
        y = motion.signal[a:b]
        torque = Y @ prior
        for k, c in enumerate(columns):
            A = Y[:, k, c]
            gram[k] += A.T @ A
            moment[k] += A.T @ y[:, k]
        power += np.sum(y ** 2, axis=0)
        model_moment += np.sum(torque * y, axis=0)
        model_power += np.sum(torque ** 2, axis=0)
    return _Sums(gram, moment, power, model_moment, model_power, len(motion.q))


def _fit_joint(sums: _Sums, k: int, n: int, prior: np.ndarray, regularization: float, typical: np.ndarray
               ) -> np.ndarray:
    """Joint k's parameters (its columns) minimising |A x - y|^2 + regularization^2 |D (x - prior)|^2,
    masses, armature and friction >= 0: the bounded least squares of the normal equations' Cholesky
    factor (the same minimiser as the stacked samples', at the columns' size). D: each column's
    typical norm over the arm's states (typical, per sample) for the fit's samples, so that a
    parameter the logs hardly move is held as firmly as one they move fully: regularized by what it
    would do on other motions, not by the little the logs show of it."""
    from scipy.linalg import cho_factor, solve_triangular
    from scipy.optimize import lsq_linear
    columns = _columns_of_joint(n, k)
    G, m = sums.gram[k], sums.moment[k]
    scale = typical[k, columns] * np.sqrt(sums.samples)
    scale = np.where(scale > 0, scale, max(float(np.max(scale)), 1.0))
    H = G / np.outer(scale, scale) + regularization ** 2 * np.eye(len(columns))
    g = m / scale + regularization ** 2 * prior[columns] * scale
    L, _ = cho_factor(H, lower=True)
    L = np.tril(L)
    result = lsq_linear(L.T, solve_triangular(L, g, lower=True), bounds=(_lower_bounds(n, columns), np.inf),
                        method="bvls")
    return result.x / scale


def _residual_power(sums: _Sums, k: int, x: np.ndarray) -> float:
    """sum of (y_k - A_k x)^2 over the samples of sums."""
    return max(0.0, float(sums.power[k] - 2 * x @ sums.moment[k] + x @ sums.gram[k] @ x))


def _model_in_unit(sums: _Sums, newton_metres: bool) -> np.ndarray:
    """Each joint's scale taking the built-in model's torque to the signal's unit: 1 in N·m, else the
    least-squares scale (>= 0: a drive's constant is positive)."""
    if newton_metres:
        return np.ones(len(sums.power))
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = sums.model_moment / sums.model_power
    return np.clip(np.nan_to_num(scale), 0.0, None)


def identify_nominal(model: pin.Model, prior: ArrayLike, motions: list[Motion], unit: str, robot: str,
                     lower: ArrayLike, upper: ArrayLike, newton_metres: bool = True) -> NominalFit:
    """The fit of every motion (each a log, or a part of one) and its cross-validated residuals:
    leaving one motion out in turn where there are several, else FOLDS contiguous blocks of the one.
    Each joint's regularization is the one of REGULARIZATIONS with the least cross-validated residual
    (the fit keeps as much of the prior as the logs cannot tell from noise). prior: the built-in
    model's theta (model_parameters), in N·m; newton_metres: whether the signal is a torque in N·m
    (the prior is then taken as it is, else scaled per joint to the signal by least squares); lower,
    upper: the joint limits (the states the regularization's column sizes are taken at)."""
    n = _check_model(model)
    prior = np.asarray(prior, dtype=float)
    motions = [m for m in motions if len(m.q)]
    total = sum(len(m.q) for m in motions)
    if total < 20 * n:
        raise DynamicsFitError(f"{total} samples: identifying the nominal of a {n}-joint arm takes at least {20 * n}")
    moving = np.concatenate([m.qd for m in motions])
    still = np.flatnonzero(np.max(np.abs(moving), axis=0) < 1e-6)
    if len(still):
        raise DynamicsFitError(f"joint {int(still[0]) + 1} does not move in the logs: its friction and inertia "
                               "cannot be identified (give a log where every joint moves)")
    stride = max(1, math.ceil(total / MAX_FIT_SAMPLES))
    motions = [Motion(m.q[::stride], m.qd[::stride], m.qdd[::stride], m.signal[::stride], m.name) for m in motions]
    if len(motions) > 1:
        parts, validation = motions, f"leave one of {len(motions)} logs out"
    else:
        [one] = motions
        edges = np.linspace(0, len(one.q), FOLDS + 1).astype(int)
        parts = [Motion(one.q[a:b], one.qd[a:b], one.qdd[a:b], one.signal[a:b]) for a, b in zip(edges, edges[1:])]
        validation = f"{FOLDS}-fold, contiguous blocks"
    part_sums = [_sums(model, part, prior) for part in parts]
    every = part_sums[0]
    for more in part_sums[1:]:
        every = every + more
    scale = _model_in_unit(every, newton_metres)
    # each column's rms over random states of the arm (a column times its parameter is in the signal's unit)
    typical = np.sqrt(np.mean(regressor(model, *random_states(model, lower, upper)) ** 2, axis=0))
    theta, residual, model_residual = np.zeros((n, 14 * n)), np.zeros(n), np.zeros(n)
    for k in range(n):
        columns = _columns_of_joint(n, k)
        joint_prior = scale[k] * prior
        # each fold's mean square per regularization; the one-standard-error rule (Hastie, Tibshirani &
        # Friedman 7.10): the strongest regularization whose mean is within a standard error of the best,
        # since folds of one path keep its speeds and the fit's freedom beyond that shows on other paths only
        held_out = np.array([[_residual_power(held, k, _fit_joint(every + _negated(held), k, n, joint_prior, weight, typical))
                              / held.samples for weight in REGULARIZATIONS] for held in part_sums])
        mean = held_out.mean(axis=0)
        error = held_out.std(axis=0, ddof=1) / np.sqrt(len(part_sums))
        least = int(np.argmin(mean))
        chosen = max(r for r in range(len(REGULARIZATIONS)) if mean[r] <= mean[least] + error[least])
        theta[k, columns] = _fit_joint(every, k, n, joint_prior, REGULARIZATIONS[chosen], typical)
        residual[k] = sum(held_out[i, chosen] * held.samples for i, held in enumerate(part_sums))
        model_residual[k] = _residual_power(every, k, joint_prior[columns])
    count = every.samples
    return NominalFit(robot, unit, theta, np.sqrt(residual / count), np.sqrt(every.power / count),
                      np.sqrt(model_residual / count), validation, total, scale)


def _negated(sums: _Sums) -> _Sums:
    return _Sums([-g for g in sums.gram], [-m for m in sums.moment], -sums.power, -sums.model_moment,
                 -sums.model_power, -sums.samples)


def fit_path(reference: os.PathLike | str) -> Path:
    """Where the identified nominal of a reference is kept: beside it, reference.nominal.json."""
    reference = Path(reference)
    return reference.with_name(f"{reference.stem}.nominal.json")


def write_nominal_fit(path: os.PathLike | str, fit: NominalFit) -> Path:
    """The fit as JSON, written whole or not at all."""
    return write_atomic(path, json.dumps(fit.to_json(), indent=1) + "\n")


def read_nominal_fit(path: os.PathLike | str, robot: str | None = None, n_joints: int | None = None) -> NominalFit:
    """A fit written by write_nominal_fit; ValueError naming the file and what is wrong (not one, of
    another robot or number of joints)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ValueError(f"identified nominal '{path}' does not exist: teach with nominal = \"identified\" writes it "
                         "beside the reference") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"identified nominal '{path}': cannot be read: {exc}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"identified nominal '{path}': not a file of identified nominal (format '{FORMAT}')")
    try:
        n = int(data["joints"])
        theta = np.array(data["theta"], dtype=float)
        fields = {key: np.array(data[key], dtype=float) for key in ("residual_rms", "signal_rms", "model_rms",
                                                                     "model_scale")}
        fit = NominalFit(str(data["robot"]), str(data["unit"]), theta, fields["residual_rms"], fields["signal_rms"],
                         fields["model_rms"], str(data["validation"]), int(data["samples"]), fields["model_scale"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"identified nominal '{path}': a field is missing or malformed ({exc})") from None
    if theta.shape != (n, 14 * n) or not np.all(np.isfinite(theta)):
        raise ValueError(f"identified nominal '{path}': theta must be {n} rows of {14 * n} finite numbers")
    if robot is not None and fit.robot != robot:
        raise ValueError(f"identified nominal '{path}' is of the robot '{fit.robot}', the cell's is '{robot}': teach "
                         "again")
    if n_joints is not None and n != n_joints:
        raise ValueError(f"identified nominal '{path}' is of {n} joints, the cell's robot has {n_joints}")
    return fit
