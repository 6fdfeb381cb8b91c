"""The task force's direction from a taught reference: which force at the tool point, constant in
the base frame or in the tool frame, best explains every joint's deviation through J_v(q)^T.

Sign: deviation = tau - tauNominal, and a motor that holds its pose against a force F acting on the
tool point shows tau - tauNominal = -J_v(q)^T F. The direction reported is that of F, the force on
the robot (a load's weight: base -z; the reaction of a part pushed in along the tool's z: tool -z).
The detector itself is blind to the sign (levers are |J_v^T f|, the residual's fitted force takes
either sign), so f and -f are the same direction to it.

The loaded samples (where the task's force acts) are found from the deviations alone, whatever the
direction: ``loaded_samples``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from ..model.dh import MODIFIED, PRISMATIC, DhChain

FRAMES = ("base", "tool")
SMOOTH = 9            # samples of the moving average the loaded samples are found on
NOISE_FACTOR = 5.0    # loaded: the smoothed deviation's norm above this many times its noise ...
PEAK_SHARE = 0.1      # ... and above this share of its 99th percentile
GAP = 5               # samples: shorter gaps inside a loaded stretch are bridged
MIN_PHASE = 5         # samples: shorter loaded stretches are dropped


@dataclass(frozen=True)
class PhaseFit:
    """The force fitted over one loaded phase (samples start..end, end inclusive)."""
    start: int
    end: int
    direction: tuple[float, float, float]    # unit vector, the force on the robot
    magnitude: float                          # N where the deviations are N m
    r2: float                                 # share of the phase's deviation it explains


@dataclass(frozen=True)
class ForceFit:
    """The force constant in one frame ("base" or "tool") that best explains the loaded samples,
    and the same fitted phase by phase."""
    frame: str
    direction: tuple[float, float, float]    # unit vector, the force on the robot
    magnitude: float                          # N where the deviations are N m
    r2: float                                 # 1 - SS_res / SS_tot over the loaded samples
    r2_profile: float                         # the same with the magnitude free at each sample
    angle_error: float                        # degrees: 1-sigma uncertainty of the direction
    phases: list[PhaseFit] = field(default_factory=list)
    r2_per_phase: float = 0.0                 # R^2 of the per-phase fits together


@dataclass(frozen=True)
class ForceEstimate:
    """The force direction a reference shows, in both frames, and which frame fits better."""
    base: ForceFit
    tool: ForceFit
    better: str                               # "base" or "tool": the higher r2_profile
    loaded_samples: int
    phases: list[tuple[int, int]]             # loaded phases, (start, end) sample indices inclusive

    @property
    def best(self) -> ForceFit:
        """The fit in the better frame."""
        return self.base if self.better == "base" else self.tool


def _batch(theta: np.ndarray, d: np.ndarray, a: float, alpha: float, modified: bool) -> np.ndarray:
    """Joint k's DH transforms for N samples, (N, 4, 4): Rz(theta) Tz(d) Tx(a) Rx(alpha) (standard)
    or Rx(alpha) Tx(a) Rz(theta) Tz(d) (modified), as harness.model.dh.joint_axes composes them."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    T = np.zeros((len(theta), 4, 4))
    T[:, 3, 3] = 1.0
    if not modified:
        T[:, 0] = np.stack([ct, -st * ca, st * sa, a * ct], axis=1)
        T[:, 1] = np.stack([st, ct * ca, -ct * sa, a * st], axis=1)
        T[:, 2, 1], T[:, 2, 2], T[:, 2, 3] = sa, ca, d
    else:
        T[:, 0] = np.stack([ct, -st, np.zeros_like(ct), np.full_like(ct, a)], axis=1)
        T[:, 1] = np.stack([st * ca, ct * ca, np.full_like(ct, -sa), -sa * d], axis=1)
        T[:, 2] = np.stack([st * sa, ct * sa, np.full_like(ct, ca), ca * d], axis=1)
    return T


def jacobians(chain: DhChain, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """J_v(q)^T of the chain's tool point, (N, n, 3) (row k: the torque at joint k of a unit force
    along x, y, z of the base frame), and the tool's rotation in the base frame, (N, 3, 3); for all
    samples at once (the same frames as harness.model.dh.joint_axes)."""
    qs = np.atleast_2d(np.asarray(q, dtype=float))
    n, N = chain.n_joints, len(qs)
    modified = chain.convention == MODIFIED
    T = np.broadcast_to(np.eye(4), (N, 4, 4)).copy()
    dirs, points = np.empty((N, n, 3)), np.empty((N, n, 3))
    for k in range(n):
        prismatic = chain.joint_type[k] == PRISMATIC
        theta = chain.offset[k] + (np.zeros(N) if prismatic else qs[:, k])
        d = chain.d[k] + (qs[:, k] if prismatic else np.zeros(N))
        if not modified:
            dirs[:, k], points[:, k] = T[:, :3, 2], T[:, :3, 3]
            T = T @ _batch(theta, d, chain.a[k], chain.alpha[k], False)
        else:
            T = T @ _batch(np.zeros(N), np.zeros(N), chain.a[k], chain.alpha[k], True)    # Rx(alpha) Tx(a)
            dirs[:, k], points[:, k] = T[:, :3, 2], T[:, :3, 3]
            T = T @ _batch(theta, d, 0.0, 0.0, False)                                    # Rz(theta) Tz(d)
    T = T @ chain.tool_transform()
    prismatic = (np.asarray(chain.joint_type) == PRISMATIC)[None, :, None]
    # z_k . (r x f) = (z_k x r) . f for a revolute joint; z_k . f for a prismatic one
    rows = np.where(prismatic, dirs, np.cross(dirs, T[:, None, :3, 3] - points))
    return rows, T[:, :3, :3].copy()


def noise_levels(deviation: ArrayLike) -> np.ndarray:
    """Each joint's white noise (standard deviation, the deviation's unit), from the median
    absolute second difference: a smooth signal's second differences are small, white noise's
    have 6 times its variance."""
    d = np.atleast_2d(np.asarray(deviation, dtype=float))
    if len(d) < 3:
        return np.zeros(d.shape[1])
    second = np.diff(d, 2, axis=0)
    mad = np.median(np.abs(second - np.median(second, axis=0)), axis=0)
    return 1.4826 * mad / np.sqrt(6.0)


def _moving_average(d: np.ndarray, width: int) -> np.ndarray:
    width = max(1, min(width, len(d)))
    kernel = np.ones(width) / width
    padded = np.pad(d, ((width // 2, width - 1 - width // 2), (0, 0)), mode="edge")
    return np.stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(d.shape[1])], axis=1)


def loaded_samples(deviation: ArrayLike) -> np.ndarray:
    """Where the task's force acts, (N,) bool: the deviation vector's norm, smoothed over SMOOTH
    samples, above NOISE_FACTOR times its noise and above PEAK_SHARE of its 99th percentile; gaps
    of up to GAP samples are bridged and stretches shorter than MIN_PHASE samples dropped. Found
    from the deviations alone, so the same for every force direction."""
    d = np.atleast_2d(np.asarray(deviation, dtype=float))
    if len(d) == 0:
        return np.zeros(0, bool)
    norm = np.linalg.norm(_moving_average(d, SMOOTH), axis=1)
    noise = np.linalg.norm(noise_levels(d)) / np.sqrt(min(SMOOTH, len(d)))
    floor = max(NOISE_FACTOR * noise, PEAK_SHARE * float(np.percentile(norm, 99)))
    mask = norm > floor
    return _mask_of(_stretches(mask), len(mask))


def _stretches(mask: np.ndarray) -> list[tuple[int, int]]:
    """Runs of True (start, end inclusive), gaps up to GAP bridged, runs shorter than MIN_PHASE dropped."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    runs = [(int(a), int(b) - 1) for a, b in zip(edges[0::2], edges[1::2])]
    merged: list[tuple[int, int]] = []
    for start, end in runs:
        if merged and start - merged[-1][1] - 1 <= GAP:
            merged[-1] = (merged[-1][0], end)
        else:
            merged.append((start, end))
    return [(a, b) for a, b in merged if b - a + 1 >= MIN_PHASE]


def _mask_of(phases: list[tuple[int, int]], n: int) -> np.ndarray:
    mask = np.zeros(n, bool)
    for start, end in phases:
        mask[start:end + 1] = True
    return mask


def loaded_phases(loaded: ArrayLike) -> list[tuple[int, int]]:
    """The loaded phases of a loaded-sample mask: its runs, (start, end) inclusive."""
    mask = np.asarray(loaded, bool)
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return [(int(a), int(b) - 1) for a, b in zip(edges[0::2], edges[1::2])]


def _fit(rows: np.ndarray, deviation: np.ndarray) -> tuple[np.ndarray, float, float, float]:
    """Least squares of -deviation = rows f over all samples and joints: f, SS_res, SS_tot, and the
    direction's 1-sigma angular uncertainty (degrees)."""
    A = rows.reshape(-1, 3)
    b = -deviation.reshape(-1)
    f, *_ = np.linalg.lstsq(A, b, rcond=None)
    residual = b - A @ f
    ss_res, ss_tot = float(residual @ residual), float(b @ b)
    dof = max(len(b) - 3, 1)
    norm = float(np.linalg.norm(f))
    angle = 180.0
    if norm > 0:
        try:
            cov = ss_res / dof * np.linalg.inv(A.T @ A)
            across = np.eye(3) - np.outer(f, f) / norm ** 2       # the part that turns the direction
            angle = float(np.degrees(np.sqrt(max(np.trace(across @ cov @ across), 0.0)) / norm))
        except np.linalg.LinAlgError:
            pass
    return f, ss_res, ss_tot, min(angle, 180.0)


def _unit(f: np.ndarray) -> tuple[float, float, float]:
    norm = float(np.linalg.norm(f))
    x, y, z = (float(v) for v in (f / norm if norm > 0 else np.zeros(3)))
    return x, y, z


def _r2(ss_res: float, ss_tot: float) -> float:
    return 1.0 - ss_res / ss_tot if ss_tot > 0 else 0.0


def _profile_r2(rows: np.ndarray, deviation: np.ndarray, direction: tuple) -> float:
    """R^2 of the direction with its magnitude fitted at each sample (the detector's model: the
    residual's F), over all samples and joints given."""
    unit_torques = rows @ np.asarray(direction)                 # (N, n): J^T f_hat
    norm = np.sum(unit_torques ** 2, axis=1)
    magnitude = np.where(norm > 0, -np.sum(unit_torques * deviation, axis=1) / np.where(norm > 0, norm, 1.0), 0.0)
    residual = deviation + unit_torques * magnitude[:, None]
    return _r2(float(np.sum(residual ** 2)), float(np.sum(deviation ** 2)))


def direction_r2(rows: np.ndarray, deviation: ArrayLike, loaded: ArrayLike, direction: ArrayLike) -> float:
    """How much of the loaded samples' deviation a given direction explains with its magnitude free
    at each sample (rows: J_v^T, times the tool's rotation for a tool-frame direction)."""
    mask = np.asarray(loaded, bool)
    d = np.atleast_2d(np.asarray(deviation, dtype=float))
    return _profile_r2(rows[mask], d[mask], tuple(np.asarray(direction, float) / np.linalg.norm(direction)))


def fit_force(rows: np.ndarray, deviation: ArrayLike, phases: list[tuple[int, int]], frame: str) -> ForceFit:
    """The force constant in `frame` that best explains deviation (N, n) through rows (N, n, 3)
    (J_v^T, times the tool's rotation for the tool frame) over the phases, and per phase."""
    d = np.atleast_2d(np.asarray(deviation, dtype=float))
    mask = _mask_of(phases, len(d))
    f, ss_res, ss_tot, angle = _fit(rows[mask], d[mask])
    fits, phase_res = [], 0.0
    for start, end in phases:
        fp, res_p, tot_p, _ = _fit(rows[start:end + 1], d[start:end + 1])
        phase_res += res_p
        fits.append(PhaseFit(start, end, _unit(fp), float(np.linalg.norm(fp)), _r2(res_p, tot_p)))
    direction = _unit(f)
    return ForceFit(frame, direction, float(np.linalg.norm(f)), _r2(ss_res, ss_tot),
                    _profile_r2(rows[mask], d[mask], direction), angle, fits, _r2(phase_res, ss_tot))


def estimate_force(chain: DhChain, q: ArrayLike, deviation: ArrayLike, loaded: ArrayLike | None = None,
                   jacobian: tuple[np.ndarray, np.ndarray] | None = None) -> ForceEstimate:
    """The force on the chain's tool point that best explains the deviations (N, n) at joint
    positions q (N, n), constant in the base frame and constant in the tool frame, over the loaded
    samples (default: ``loaded_samples(deviation)``), each also fitted per loaded phase; ``better``
    is the frame whose direction explains more with its magnitude free at each sample (r2_profile:
    a snap-fit's force rises and falls, a constant force cannot follow it). ValueError if no
    sample is loaded. jacobian: ``jacobians(chain, q)`` where the caller has it already."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    d = np.atleast_2d(np.asarray(deviation, dtype=float))
    if q.shape != d.shape or q.shape[1] != chain.n_joints:
        raise ValueError(f"q {q.shape} and deviation {d.shape}: one row per sample, {chain.n_joints} joints each")
    mask = loaded_samples(d) if loaded is None else np.asarray(loaded, bool)
    phases = loaded_phases(mask)
    if not phases:
        raise ValueError("no loaded sample: the deviations never rise above their noise, so no task force shows")
    rows, rotations = jacobians(chain, q) if jacobian is None else jacobian
    base = fit_force(rows, d, phases, "base")
    tool = fit_force(rows @ rotations, d, phases, "tool")
    better = "base" if base.r2_profile >= tool.r2_profile else "tool"
    return ForceEstimate(base, tool, better, int(mask.sum()), phases)


def angle_between_lines(a: ArrayLike, b: ArrayLike) -> float:
    """The angle (degrees, 0..90) between the lines along a and b: the detector's levers are blind
    to a direction's sign."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    cos = abs(float(a @ b)) / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.degrees(np.arccos(min(cos, 1.0))))
