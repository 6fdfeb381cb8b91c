"""What every benchmark needs: a median with its interquartile spread, workloads timed in turns,
and the machine they ran on. Ratios measured in the same run, not absolute times, are what to
compare across machines."""
from __future__ import annotations

import os
import platform
import statistics
import time
from collections.abc import Sequence
from pathlib import Path


def median_spread(times: Sequence[float]) -> tuple[float, float]:
    """The median and the interquartile range over the median (the full range below 4 samples)."""
    med = statistics.median(times)
    if len(times) >= 4:
        q1, _, q3 = statistics.quantiles(times, n=4)
        return med, (q3 - q1) / med
    return med, (max(times) - min(times)) / med if med > 0 else 0.0


def interleaved(workloads: dict, repeats: int) -> dict:
    """Times of each workload, run in turns (a, b, c, a, b, c, ...) so that a slow spell of a shared
    machine falls on all of them alike and their ratios stay meaningful."""
    times = {name: [] for name in workloads}
    for _ in range(repeats):
        for name, fn in workloads.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return times


def machine() -> str:
    """This machine in one line: CPU model, cores, Python version."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"
