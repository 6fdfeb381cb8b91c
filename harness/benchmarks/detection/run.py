"""Run a benchmark on a Dask cluster: a LocalCluster on this machine's cores, or an existing
scheduler. Three rounds, each over all cells at once: the taught references, the calibration
cycles (thresholds), the scored cycles. Each run is seeded by its index and the results are put
back in index order, so they depend neither on the number of workers nor on which run finishes
first."""
from __future__ import annotations

import logging
import sys
import time
from contextlib import contextmanager

import numpy as np

from .cycles import plan
from ...detect.profile import ThresholdProfile, bin_starts, calibrate_profile
from .detectors import PROFILED, detectors_of
from .execute import calibration_run, reference_run, scored_run
from .spec import Spec


@contextmanager
def _client(workers: int | None, scheduler: str | None):
    from dask.distributed import Client, LocalCluster
    if scheduler:
        with Client(scheduler) as client:
            yield client
        return
    import os
    n = workers or os.cpu_count() or 1
    # One process per worker: fmpy changes the working directory while it loads an FMU, so FMUs must
    # not be instantiated by two threads of one process at once. A task's exception is raised again
    # here (client.gather), where the command reports it in one line: the workers' own log of it (a
    # traceback on stderr) is silenced.
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.CRITICAL) as cluster, Client(cluster) as client:
        yield client


def _progress(label: str, show: bool):
    """A bar on stderr while futures complete (as_completed); silent when show is False."""
    def run(client, futures):
        from dask.distributed import as_completed
        total, done, t0 = len(futures), 0, time.perf_counter()
        for _ in as_completed(futures):
            done += 1
            if show:
                width = 30
                filled = width * done // max(total, 1)
                sys.stderr.write(f"\r{label:<12} [{'#' * filled}{'.' * (width - filled)}] {done}/{total} "
                                 f"{time.perf_counter() - t0:5.0f} s")
                sys.stderr.flush()
        if show:
            sys.stderr.write("\n")
        return client.gather(futures)
    return run


def thresholds_of(spec: Spec, calibration: list[dict], reference: dict) -> dict:
    """The same rule for every detector: margin x the highest score per joint over the cell's
    calibration cycles; joints the rule switched off (no lever for the task's force) never alarm."""
    margin = spec.detectors["margin"]
    out = {}
    for name in detectors_of(spec):
        peak = np.max([c["peaks"][name] for c in calibration], axis=0)
        monitored = np.asarray(reference["monitored"], bool)
        extra = len(peak) - len(monitored)          # a channel beyond the joints (the task force) is always on
        out[name] = np.where(np.r_[monitored, np.ones(extra, bool)], margin * peak, np.inf)
    return out


def profiles_of(spec: Spec, calibration: list[dict], reference: dict, thresholds: dict) -> dict:
    """The profiled detectors' threshold profiles, by the rule of harness.detect.profile: per bin of
    the reference the highest score over the calibration cycles, spread to neighbouring bins, times
    the margin, floored at a fraction of the constant threshold."""
    d = spec.detectors
    out = {}
    for name in (n for n in PROFILED if n in detectors_of(spec)):
        limits = calibrate_profile([c["bin_peaks"][name] for c in calibration], d["margin"], int(d["profile_bin"]),
                                   int(d["profile_spread"]), d["profile_floor"])
        limits = np.where(np.isfinite(thresholds[name]), limits, np.inf)
        n = len(reference["monitored"])
        out[name] = ThresholdProfile(bin_starts(len(reference["q"]), int(d["profile_bin"])), limits[:, :n],
                                     limits[:, n] if limits.shape[1] > n else None)
    return out


def run_benchmark(spec: Spec, workers: int | None = None, scheduler: str | None = None,
                  progress: bool | None = None) -> dict:
    """Run every cycle of the spec; returns {"spec", "runs" (the plan), "references", "thresholds",
    "profiles" (the profiled detectors' ThresholdProfile per cell),
    "calibrated" (calibration run indices), "scored" (results in run-index order), "seconds"}."""
    show = sys.stderr.isatty() if progress is None else progress
    runs = plan(spec)
    t0 = time.perf_counter()
    with _client(workers, scheduler) as client:
        def submit(fn, items, label, *extra):
            futures = [client.submit(fn, spec, run, *(e(run) for e in extra), pure=False,
                                     key=f"{fn.__name__}-{run.index}") for run in items]
            return _progress(label, show)(client, futures)

        cells = spec.cells()
        refs = submit(reference_run, [r for r in runs if r.role == "reference"], "references")
        references = {(r["run"].robot, r["run"].task): r for r in refs}
        calibrate = [r for r in runs if r.role == "calibrate"]
        calibration = submit(calibration_run, calibrate, "calibration",
                             lambda run: references[(run.robot, run.task)])
        thresholds, profiles = {}, {}
        for cell in cells:
            mine = [c for c in calibration if (c["run"].robot, c["run"].task) == cell]
            thresholds[cell] = thresholds_of(spec, mine, references[cell])
            profiles[cell] = profiles_of(spec, mine, references[cell], thresholds[cell])
        scored_runs = [r for r in runs if r.role not in ("reference", "calibrate")]
        scored = submit(scored_run, scored_runs, "scored", lambda run: references[(run.robot, run.task)],
                        lambda run: thresholds[(run.robot, run.task)], lambda run: profiles[(run.robot, run.task)])
    scored.sort(key=lambda s: s["run"].index)
    return {"spec": spec, "runs": runs, "references": references, "thresholds": thresholds, "profiles": profiles,
            "calibrated": sorted(c["run"].index for c in calibration), "scored": scored,
            "seconds": time.perf_counter() - t0}
