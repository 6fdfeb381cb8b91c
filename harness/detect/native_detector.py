"""ctypes binding to the detector's FMI-free C core (fmu_src/kamdtw): lever lengths, matchers, the
whole detector. Used by the tests (C against numpy and brute force) and the benchmarks.
"""
from __future__ import annotations

import ctypes
import os
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from .._native import D as _D, I as _I, core_library, dp as _dp
from ..fmi.detector_settings import MATCHERS as DETECTOR_MATCHERS, DetectorSettings
from ..fmi.variables import DETECTOR
from ..model.dh import DhChain
from .matching import Match
from .step import StepResult

@lru_cache(maxsize=1)
def library() -> ctypes.CDLL:
    """libkamdtw with the detector core's functions typed."""
    lib = core_library()
    lib.kamdtw_api_lever_lengths.argtypes = [ctypes.c_int, ctypes.c_int, _D, _D, _D, _D, _I, _D, ctypes.c_int, _D,
                                             _D, ctypes.c_int, _D]
    lib.kamdtw_api_tcp_pose.argtypes = [ctypes.c_int, ctypes.c_int, _D, _D, _D, _D, _I, _D, _D, _D, _D]
    lib.kamdtw_api_mdtw.argtypes = [_D, ctypes.c_int, _D, ctypes.c_int, ctypes.c_int, _D, _I, _I]
    lib.kamdtw_api_mdtw_strips.argtypes = [ctypes.c_int, _D, ctypes.c_int, _D, ctypes.c_int, ctypes.c_double, _D, _I,
                                           _I]
    lib.kamdtw_api_mdtw_line_bound.argtypes = [_D, ctypes.c_int, _D, ctypes.c_int, ctypes.c_int, ctypes.c_int, _D]
    lib.kamdtw_api_dtw.argtypes = [_D, ctypes.c_int, _D, ctypes.c_int, _D]
    lib.kamdtw_api_reference_check.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_int, _I, ctypes.c_char_p,
                                               ctypes.c_int]
    lib.kamdtw_api_payload_levers.argtypes = [ctypes.c_int, ctypes.c_int, _D, _D, _D, _D, _I, _D, _D, ctypes.c_double,
                                              _D, _D, _D, ctypes.c_int, _D, _D]
    lib.kamdtw_api_motion_filter.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_double, _D, ctypes.c_int, _D, _D]
    lib.kamdtw_api_wrench_levers.argtypes = [ctypes.c_int, ctypes.c_int, _D, _D, _D, _D, _I, _D, _D, _D, _D,
                                             ctypes.c_double, _D, _D, _D, ctypes.c_int, _D, _D, _D]
    for fn in (lib.kamdtw_api_lever_lengths, lib.kamdtw_api_tcp_pose, lib.kamdtw_api_mdtw, lib.kamdtw_api_mdtw_strips,
               lib.kamdtw_api_dtw, lib.kamdtw_api_reference_check, lib.kamdtw_api_payload_levers,
               lib.kamdtw_api_motion_filter, lib.kamdtw_api_wrench_levers, lib.kamdtw_api_mdtw_line_bound):
        fn.restype = ctypes.c_int
    return lib



def _chain_args(chain: DhChain):
    arrays = [np.ascontiguousarray(getattr(chain, f), dtype=float) for f in ("a", "alpha", "d", "offset")]
    types = np.ascontiguousarray(chain.joint_type, dtype=np.intc)
    tool = np.ascontiguousarray(chain.tool, dtype=float)
    keep = arrays + [types, tool]
    return keep, [chain.n_joints, int(chain.convention)] + [_dp(x) for x in arrays] + [types.ctypes.data_as(_I), _dp(tool)]


def lever_lengths(chain: DhChain, q: ArrayLike, force: ArrayLike = (0.0, 0.0, -1.0), frame: int = 0) -> np.ndarray:
    """The C core's lever lengths (as harness.detect.levers.lever_lengths) for q, shape (n,) or (N, n)."""
    single = np.ndim(q) == 1
    q = np.ascontiguousarray(np.atleast_2d(q), dtype=float)
    out = np.empty_like(q)
    f = np.ascontiguousarray(force, dtype=float)
    keep, args = _chain_args(chain)
    rc = library().kamdtw_api_lever_lengths(*args, int(frame), _dp(f), _dp(q), q.shape[0], _dp(out))
    if rc != 0:
        raise ValueError("kamdtw_api_lever_lengths rejected its arguments")
    return out[0] if single else out


def payload_levers(chain: DhChain, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, down: ArrayLike = (0.0, 0.0, -1.0),
                   gravity: float = 9.81) -> tuple[np.ndarray, np.ndarray]:
    """The C core's payload levers (force.mode 1) J_v,k(q)^T (g - a_c) / |g| for states (N, n) or (n,),
    and the TCP point's accelerations a_c (N, 3) or (3,)."""
    single = np.ndim(q) == 1
    q, qd, qdd = (np.ascontiguousarray(np.atleast_2d(x), dtype=float) for x in (q, qd, qdd))
    if not q.shape == qd.shape == qdd.shape:
        raise ValueError(f"q {q.shape}, qd {qd.shape} and qdd {qdd.shape} must have one shape")
    lever, acceleration = np.empty_like(q), np.empty((q.shape[0], 3))
    g = np.ascontiguousarray(down, dtype=float)
    keep, args = _chain_args(chain)
    rc = library().kamdtw_api_payload_levers(*args, _dp(g), float(gravity), _dp(q), _dp(qd), _dp(qdd), q.shape[0],
                                             _dp(lever), _dp(acceleration))
    if rc != 0:
        raise ValueError("kamdtw_api_payload_levers rejected its arguments")
    return (lever[0], acceleration[0]) if single else (lever, acceleration)


def wrench_levers(chain: DhChain, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, com: ArrayLike = (0.0, 0.0, 0.0),
                  inertia: ArrayLike = (0.0,) * 6, down: ArrayLike = (0.0, 0.0, -1.0),
                  gravity: float = 9.81) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The C core's levers of a payload's whole wrench (force.mode 2) for states (N, n) or (n,): its
    centre of mass com in the tool frame (m), its inertia per unit mass (m^2: xx, xy, xz, yy, yz,
    zz, tool frame); and the tool frame's angular velocity and acceleration (N, 3) or (3,) each."""
    single = np.ndim(q) == 1
    q, qd, qdd = (np.ascontiguousarray(np.atleast_2d(x), dtype=float) for x in (q, qd, qdd))
    if not q.shape == qd.shape == qdd.shape:
        raise ValueError(f"q {q.shape}, qd {qd.shape} and qdd {qdd.shape} must have one shape")
    lever, omega, alpha = np.empty_like(q), np.empty((q.shape[0], 3)), np.empty((q.shape[0], 3))
    c, inertia_, g = (np.ascontiguousarray(x, dtype=float) for x in (com, inertia, down))
    if c.shape != (3,) or inertia_.shape != (6,):
        raise ValueError(f"com {c.shape} must be (3,), inertia {inertia_.shape} (6,)")
    keep, args = _chain_args(chain)
    rc = library().kamdtw_api_wrench_levers(*args, _dp(c), _dp(inertia_), _dp(g), float(gravity), _dp(q), _dp(qd),
                                            _dp(qdd), q.shape[0], _dp(lever), _dp(omega), _dp(alpha))
    if rc != 0:
        raise ValueError("kamdtw_api_wrench_levers rejected its arguments")
    return (lever[0], omega[0], alpha[0]) if single else (lever, omega, alpha)


def motion_filter(q: ArrayLike, window: int = 3, sample_time: float = 0.008) -> tuple[np.ndarray, np.ndarray]:
    """The C core's estimates of qd and qdd from positions q (N, n), sample by sample (motion_filter.h)."""
    q = np.ascontiguousarray(np.atleast_2d(q), dtype=float)
    qd, qdd = np.empty_like(q), np.empty_like(q)
    if library().kamdtw_api_motion_filter(q.shape[1], int(window), float(sample_time), _dp(q), q.shape[0], _dp(qd),
                                          _dp(qdd)) != 0:
        raise ValueError(f"kamdtw_api_motion_filter: window {window} (3..16), sample time {sample_time} (> 0), "
                         f"{q.shape[1]} joints (1..{DETECTOR.max_joints})")
    return qd, qdd


def tcp_transform(chain: DhChain, q: ArrayLike) -> np.ndarray:
    """The C core's TCP 4x4 transform in the base frame at joint positions q."""
    q = np.ascontiguousarray(q, dtype=float)
    R, p = np.empty(9), np.empty(3)
    keep, args = _chain_args(chain)
    if library().kamdtw_api_tcp_pose(*args, _dp(q), _dp(R), _dp(p)) != 0:
        raise ValueError("kamdtw_api_tcp_pose rejected its arguments")
    T = np.eye(4)
    T[:3, :3] = R.reshape(3, 3)
    T[:3, 3] = p
    return T


def mdtw(a: ArrayLike, b: ArrayLike, full: bool = False) -> Match:
    """The C core's mDTW of window a against reference b; full: by the stored m x n matrix rather
    than the O(n) procedure the FMU runs."""
    a = np.ascontiguousarray(a, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    cost, start, end = ctypes.c_double(), ctypes.c_int(), ctypes.c_int()
    rc = library().kamdtw_api_mdtw(_dp(a), a.size, _dp(b), b.size, int(full), ctypes.byref(cost),
                                   ctypes.byref(start), ctypes.byref(end))
    if rc != 0:
        raise ValueError(f"kamdtw_api_mdtw: window {a.size} and reference {b.size} need at least 2 samples each")
    return Match(cost.value, start.value, end.value)


def mdtw_strips(a: ArrayLike, b: ArrayLike, matcher: str = "strips", bound: float = np.inf) -> Match:
    """The same by the strips matcher ("strips": AVX-512, or "strips-avx2"), where this CPU runs it,
    pruning the cells above `bound`, an upper bound of the cost (the default +inf prunes none; a
    bound below the cost gives undefined results)."""
    a = np.ascontiguousarray(a, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    cost, start, end = ctypes.c_double(), ctypes.c_int(), ctypes.c_int()
    rc = library().kamdtw_api_mdtw_strips(2 if matcher == "strips" else 1, _dp(a), a.size, _dp(b), b.size, float(bound),
                                          ctypes.byref(cost), ctypes.byref(start), ctypes.byref(end))
    if rc != 0:
        raise ValueError(f"kamdtw_api_mdtw_strips: window {a.size} and reference {b.size} need at least 2 samples "
                         f"each, and a CPU that runs the {matcher} matcher")
    return Match(cost.value, start.value, end.value)


def mdtw_line_bound(a: ArrayLike, b: ArrayLike, j0: int, j1: int) -> float:
    """The cost of the straight path from cell (0, j0) to (len(a) - 1, j1) of mDTW's matrix: an upper
    bound of mDTW's cost, by which the detector's strips prune (0 <= j0 <= j1 < len(b))."""
    a = np.ascontiguousarray(a, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    bound = ctypes.c_double()
    if library().kamdtw_api_mdtw_line_bound(_dp(a), a.size, _dp(b), b.size, int(j0), int(j1), ctypes.byref(bound)) != 0:
        raise ValueError(f"kamdtw_api_mdtw_line_bound: window {a.size} and reference {b.size} need at least 2 "
                         f"samples each, and 0 <= j0 = {j0} <= j1 = {j1} < {b.size}")
    return bound.value


def dtw(a: ArrayLike, b: ArrayLike) -> float:
    """The C core's classical DTW cost of a against b."""
    a = np.ascontiguousarray(a, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    cost = ctypes.c_double()
    if library().kamdtw_api_dtw(_dp(a), a.size, _dp(b), b.size, ctypes.byref(cost)) != 0:
        raise ValueError("kamdtw_api_dtw: empty sequence")
    return cost.value


# ---------------------------------------------------------------- the whole detector

def _detector_lib() -> ctypes.CDLL:
    lib = library()
    if not getattr(lib, "_detector_ready", False):
        lib.kamdtw_api_detector_new.argtypes = [ctypes.c_int, ctypes.c_int, _D, _D, _D, _D, _I, _D, ctypes.c_int, _D,
                                                ctypes.c_int, ctypes.c_int, ctypes.c_double, ctypes.c_int, ctypes.c_int,
                                                ctypes.c_int, ctypes.c_int, ctypes.c_double, ctypes.c_int, ctypes.c_int,
                                                ctypes.c_double, ctypes.c_int, ctypes.c_int, ctypes.c_double, _D, _D,
                                                ctypes.c_double]
        lib.kamdtw_api_detector_new.restype = ctypes.c_void_p
        lib.kamdtw_api_detector_reference.argtypes = [ctypes.c_void_p, _D, _D, _D, _D, ctypes.c_int]
        lib.kamdtw_api_detector_reference.restype = ctypes.c_int
        lib.kamdtw_api_detector_step.argtypes = [ctypes.c_void_p, _D, _D, _D, _D, _D, _I, _I, _D, _D, _D, _D, _D]
        lib.kamdtw_api_detector_step.restype = ctypes.c_int
        lib.kamdtw_api_detector_memory.argtypes = [ctypes.c_void_p]
        lib.kamdtw_api_detector_memory.restype = ctypes.c_double
        lib.kamdtw_api_detector_free.argtypes = [ctypes.c_void_p]
        lib.kamdtw_api_detector_free.restype = None
        lib.kamdtw_api_detector_set_threads.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_int]
        lib.kamdtw_api_detector_set_threads.restype = ctypes.c_int
        lib.kamdtw_api_detector_threads.argtypes = [ctypes.c_void_p]
        lib.kamdtw_api_detector_threads.restype = ctypes.c_int
        lib.kamdtw_api_detector_matcher.argtypes = [ctypes.c_void_p]
        lib.kamdtw_api_detector_matcher.restype = ctypes.c_int
        lib.kamdtw_api_strips_supported.argtypes = [ctypes.c_int]
        lib.kamdtw_api_strips_supported.restype = ctypes.c_int
        lib.kamdtw_api_strips_hide.argtypes = [ctypes.c_uint]
        lib.kamdtw_api_strips_hide.restype = None
        lib.kamdtw_api_strips_prune.argtypes = [ctypes.c_int]
        lib.kamdtw_api_strips_prune.restype = None
        lib.kamdtw_api_detector_save.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_double]
        lib.kamdtw_api_detector_save.restype = ctypes.c_double
        lib.kamdtw_api_detector_restore.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_double,
                                                    ctypes.c_char_p, ctypes.c_int]
        lib.kamdtw_api_detector_restore.restype = ctypes.c_int
        lib._detector_ready = True
    return lib


MATCHERS = DETECTOR_MATCHERS       # the table's choices of matcher: KamdtwMatcher, in its order


def strips_supported(matcher: str = "strips") -> bool:
    """Whether this CPU runs that strips matcher: "strips" (AVX-512F/DQ) or "strips-avx2"."""
    return bool(_detector_lib().kamdtw_api_strips_supported(2 if matcher == "strips" else 1))


def strips_prune(enabled: bool) -> None:
    """False: the strips matchers ignore their upper bounds from now on (the unpruned pass, for tests
    and benchmarks); True (the default): they prune. The results are the same either way."""
    _detector_lib().kamdtw_api_strips_prune(int(enabled))


def strips_hide(*matchers: str) -> None:
    """Report these strips matchers ("strips", "strips-avx2") as missing from this CPU from now on,
    to test what a detector does on another machine; strips_hide() reports the CPU as it is."""
    _detector_lib().kamdtw_api_strips_hide(sum(1 << (2 if m == "strips" else 1) for m in matchers))


class CoreDetector:
    """The C detector without the FMI layer (benchmarks, tests), configured as the FMU is by the same
    settings: every mode it has (method, lever.mode, force.mode with velocity.source, window and
    sampleTime, force.frame, force.channel, force.leverScale, deviation.filter), its DH table and tool point, window,
    lever.min, referenceCapacity, threads and matcher: "auto" (what the FMU runs: strips where the CPU
    has AVX-512 or AVX2, else lanes),
    "plain" (one joint after the other, row by row: the baseline), "lanes" (all joints at once,
    SSE2), "strips" (anti-diagonal strips, AVX-512) or "strips-avx2" (the same, AVX2)."""

    def __init__(self, settings: DetectorSettings):
        self._ptr = None
        matcher = settings.matcher
        if matcher.startswith("strips") and not strips_supported(matcher):
            raise ValueError(f"matcher = {matcher!r}: this CPU has no {'AVX-512F/DQ' if matcher == 'strips' else 'AVX2'}")
        self.settings = settings
        p = settings.to_params()
        self._keep, args = _chain_args(settings.chain())
        f = np.ascontiguousarray(settings.force, dtype=float)
        com = np.ascontiguousarray([p[f"payload.com.{a}"] for a in "xyz"], dtype=float)
        inertia = np.ascontiguousarray([p[f"payload.inertia.{a}"] for a in ("xx", "xy", "xz", "yy", "yz", "zz")],
                                       dtype=float)
        self._keep += [f, com, inertia]
        self.n = settings.n_joints
        self._ptr = _detector_lib().kamdtw_api_detector_new(
            *args, p["force.frame"], _dp(f), p["window"], p["method"], p["lever.min"], p["lever.mode"],
            p["referenceCapacity"], p["matcher"], p["force.mode"], p["force.gravity"], p["velocity.source"],
            p["velocity.window"], p["velocity.sampleTime"], p["force.channel"], p["deviation.filter"],
            p["payload.mass"], _dp(com), _dp(inertia), p["force.leverScale"])
        if not self._ptr:
            raise ValueError("kamdtw_api_detector_new rejected the configuration")
        err = ctypes.create_string_buffer(256)
        if _detector_lib().kamdtw_api_detector_set_threads(self._ptr, p["threads"], err, 256) != 0:
            self.close()
            raise ValueError(err.value.decode())
        self._cost, self._start, self._end = np.zeros(self.n), np.zeros(self.n, np.intc), np.zeros(self.n, np.intc)
        self._raw, self._lever, self._scaled, self._force = np.zeros(self.n), np.zeros(self.n), np.zeros(self.n), np.zeros(5)
        self._cells = ctypes.c_double()

    def set_reference(self, q: ArrayLike, deviation: ArrayLike, qd: ArrayLike | None = None,
                      qdd: ArrayLike | None = None) -> None:
        """Store a reference, q and deviation (N, n); ValueError if it exceeds the capacity. With the
        payload's levers its qd and qdd (N, n) are the given ones, as a reference file's columns, where
        the settings take the robot's (velocity_source "inputs"), else estimated from its q, as the FMU
        does."""
        q = np.ascontiguousarray(q, dtype=float)
        d = np.ascontiguousarray(deviation, dtype=float)
        motion = [None if x is None else np.ascontiguousarray(x, dtype=float) for x in (qd, qdd)]
        if any(x is not None and x.shape != q.shape for x in motion):
            raise ValueError(f"qd and qdd must have the shape of q {q.shape}")
        given = [None if qd is None or qdd is None else _dp(x) for x in motion]
        if _detector_lib().kamdtw_api_detector_reference(self._ptr, _dp(q), _dp(d), *given, q.shape[0]) != 0:
            raise ValueError("the reference does not fit the detector's capacity")

    def step(self, q: ArrayLike, deviation: ArrayLike, qd: ArrayLike | None = None,
             qdd: ArrayLike | None = None) -> StepResult:
        """Feed one sample (q and deviation, (n,) each; qd and qdd, where the settings take the
        robot's, else estimated from q) and match the window against the reference."""
        q = np.ascontiguousarray(q, dtype=float)
        d = np.ascontiguousarray(deviation, dtype=float)
        motion = [np.ascontiguousarray(x, dtype=float) if x is not None else None for x in (qd, qdd)]
        ready = _detector_lib().kamdtw_api_detector_step(
            self._ptr, _dp(q), *(None if x is None else _dp(x) for x in motion), _dp(d), _dp(self._cost),
            self._start.ctypes.data_as(_I), self._end.ctypes.data_as(_I), _dp(self._raw), _dp(self._lever),
            _dp(self._scaled), _dp(self._force), ctypes.byref(self._cells))
        result = StepResult(bool(ready), self._cost.copy(), self._start.copy(), self._end.copy(), self._raw.copy(),
                            lever=self._lever.copy(), deviation=d.copy(), scaled=self._scaled.copy(),
                            cells=int(self._cells.value), force_estimate=float(self._force[0]),
                            force_scaled=float(self._force[4]))
        if ready and self.settings.has_force_channel:
            result.force_match = Match(float(self._force[1]), int(self._force[2]), int(self._force[3]))
        return result

    def memory(self) -> int:
        """Bytes the C detector allocated."""
        return int(_detector_lib().kamdtw_api_detector_memory(self._ptr))

    def save(self) -> bytes:
        """The detector's snapshot, as an FMU state holds it."""
        lib = _detector_lib()
        size = int(lib.kamdtw_api_detector_save(self._ptr, None, 0.0))
        out = ctypes.create_string_buffer(size)
        lib.kamdtw_api_detector_save(self._ptr, out, float(size))
        return out.raw

    def restore(self, snapshot: bytes) -> None:
        """Rebuilds this detector from a snapshot of one with as many joints; ValueError with the reason."""
        err = ctypes.create_string_buffer(512)
        if _detector_lib().kamdtw_api_detector_restore(self._ptr, snapshot, float(len(snapshot)), err, 512) != 0:
            raise ValueError(err.value.decode())

    @property
    def threads(self) -> int:
        """The threads its steps match with (settings.threads resolved: 0 is auto)."""
        return int(_detector_lib().kamdtw_api_detector_threads(self._ptr))

    @property
    def matcher(self) -> str:
        """The matcher that runs ("plain", "lanes", "strips" or "strips-avx2")."""
        return MATCHERS[_detector_lib().kamdtw_api_detector_matcher(self._ptr)]

    def close(self) -> None:
        """Free the C detector; closing it again does nothing."""
        if self._ptr:
            _detector_lib().kamdtw_api_detector_free(self._ptr)
            self._ptr = None

    def __del__(self):
        self.close()


def reference_check(path: os.PathLike | str, n_joints: int, max_rows: int) -> int:
    """The C reference parser on a file with a row limit: the row count, or ValueError(message)."""
    lib = library()
    rows, err = ctypes.c_int(), ctypes.create_string_buffer(1024)
    if lib.kamdtw_api_reference_check(str(path).encode(), n_joints, max_rows, ctypes.byref(rows), err, 1024) != 0:
        raise ValueError(err.value.decode())
    return rows.value
