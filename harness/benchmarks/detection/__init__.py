"""`kamdtw bench-detect`: a detection benchmark generated from a spec and its seed. Each cycle is
co-simulated once; the detectors (a residual threshold, the same low-passed, a momentum
observer, a same-index comparison with the reference, mDTW and KA-mDTW) are replayed offline on
the same recorded samples, calibrated by one rule on nominal cycles that are never scored, and
scored on the rest; with the spec's [artefacts] (harness.sim.artefacts: a controller log's glitches,
transients, drift, rate change, dropped and duplicated samples, jitter), the scored cycles are
scored again as logged with them, against the same thresholds. Runs spread over a Dask cluster (a
LocalCluster by default).

    spec       the TOML spec (built in: specs/default.toml, full.toml, goals.toml, artefacts.toml)
    cycles     which runs, and each cycle generated from the spec and its run index
    detectors  the detectors' scores on a recorded cycle
    execute    one run on a worker: co-simulate, replay, keep what the benchmark needs
    run        the rounds on the cluster (references, calibration, scoring)
    metrics    rates, delays, false alarms, matching; CSV, Markdown, figures
    command    the subcommand's arguments
"""
from __future__ import annotations

from ..._lazy import lazy_getattr

_API = {"load_spec": "spec", "parse_spec": "spec", "Spec": "spec", "SpecError": "spec", "run_benchmark": "run",
        "write_outputs": "metrics", "summary": "metrics", "markdown": "metrics"}
__all__ = list(_API)


__getattr__ = lazy_getattr(__name__, _API, globals())
