"""The compiled FMI-free core library, libkamdtw (fmu_src/kamdtw and fmu_src/robot), found once.

Its functions are typed where they are wrapped: ``harness.detect.native_detector`` (detector) and
``harness.sim.native_dynamics`` (robot dynamics).
"""
from __future__ import annotations

import ctypes
import os
from functools import lru_cache
from pathlib import Path

import numpy as np

from .fmi.build import installed_path

D = ctypes.POINTER(ctypes.c_double)
I = ctypes.POINTER(ctypes.c_int)  # noqa: E741 (ctypes' own naming)


def dp(x: np.ndarray) -> ctypes._Pointer:
    """A float64 array's data as a C double pointer."""
    return x.ctypes.data_as(D)


def library_dir() -> Path:
    """KAMDTW_LIB_DIR (another build's library, e.g. the sanitizer build), else the installed one."""
    return Path(os.environ.get("KAMDTW_LIB_DIR") or installed_path("_lib"))


@lru_cache(maxsize=1)
def core_library() -> ctypes.CDLL:
    """libkamdtw, loaded from library_dir() (the first match, once)."""
    lib_dir = library_dir()
    candidates = sorted(lib_dir.glob("*kamdtw*.so")) + sorted(lib_dir.glob("*kamdtw*.dylib")) + \
        sorted(lib_dir.glob("*kamdtw*.dll"))
    if not candidates:
        raise FileNotFoundError(f"libkamdtw not found in {lib_dir}: install the package with 'pip install .'")
    return ctypes.CDLL(str(candidates[0]))
