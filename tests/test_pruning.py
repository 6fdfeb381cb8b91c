"""The strips' exact pruning (strips.h): cells above an upper bound of the cost are skipped where a
whole stretch of a strip exceeds it, and nothing else changes. Against the plain matcher (which
never prunes, itself tested against brute force) and the same strips unpruned: cost bit for bit,
start and end, over random, tied, constant, level and extreme signals, bounds from the exact cost
itself to none, and the detector in every method, lever mode and force mode, with one thread and two."""
import numpy as np
import pytest

from harness.benchmarks.detector import WRENCH_LOAD, cell_signals
from harness.detect import native_detector as _core
from harness.fmi.detector_settings import DetectorSettings
from harness.model.robots import VP6242_DH

STRIPS = ["strips", "strips-avx2"]


@pytest.fixture(params=STRIPS)
def strips(request):
    if not _core.strips_supported(request.param):
        pytest.skip(f"this CPU lacks the instruction set of the {request.param} matcher")
    return request.param


@pytest.fixture
def unpruned():
    """Runs the body with the strips ignoring their bounds; pruning again afterwards, whatever happens."""
    _core.strips_prune(False)
    try:
        yield
    finally:
        _core.strips_prune(True)


def signals(kind: str, m: int, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    if kind == "noise":
        return rng.normal(size=m), rng.normal(size=n)
    if kind == "ties":             # small integers: equal costs everywhere, the tie rules decide
        return rng.integers(0, 3, m).astype(float), rng.integers(0, 3, n).astype(float)
    if kind == "constant":         # every cell 0: nothing is ever above the bound
        return np.full(m, 2.5), np.full(n, 2.5)
    if kind == "levels":           # piecewise flat, as the lever-scaled load profile: pruning skips much
        b = np.repeat(rng.choice([0.0, 5.0, 9.0], size=n // 40 + 1), 40)[:n] + 0.01 * rng.integers(0, 3, n)
        start = int(rng.integers(0, max(n - m, 1)))
        a = np.resize(b[start:start + m], m) + 0.01 * rng.integers(0, 3, m)
        return a, b
    if kind == "extreme":          # near the detector's sample limit: costs near 1e302, still finite
        return (rng.choice([-1.0, 1.0], m) * 1e299 * rng.integers(1, 4, m),
                rng.choice([-1.0, 1.0], n) * 1e299 * rng.integers(1, 4, n))
    return np.cumsum(rng.normal(size=m)), np.cumsum(rng.normal(size=n))        # random walk


@pytest.mark.parametrize("kind", ["noise", "ties", "constant", "levels", "extreme", "walk"])
def test_pruned_strips_give_the_plain_matchers_results(kind, strips):
    rng = np.random.default_rng(len(kind))
    sizes = [(2, 2), (3, 40), (33, 33), (34, 300), (65, 97), (97, 700), (130, 1000), (200, 64)]
    for m, n in sizes:
        a, b = signals(kind, m, n, rng)
        plain = _core.mdtw(a, b)
        j1 = int(rng.integers(0, n))
        line = _core.mdtw_line_bound(a, b, int(rng.integers(0, j1 + 1)), j1)
        # the exact cost (the tightest bound: cells equal to it must stay), just above it, looser ones
        for bound in (plain.cost, np.nextafter(plain.cost, np.inf), 2 * plain.cost, line, np.inf):
            assert _core.mdtw_strips(a, b, strips, bound) == plain, (m, n, bound)


def test_a_bound_is_what_the_strips_prune_by(strips, unpruned):
    # A bound below the cost is the caller's error: with 0 (every cell is more here) the strips skip
    # all they can and miss the minimum, whose section lies far from the columns each strip computes
    # before its first check; with the pruning switched off the same call is exact. So the bound is
    # used, and the switch reaches the unpruned pass.
    rng = np.random.default_rng(5)
    a, b = rng.normal(size=100) + 10, rng.normal(size=500)
    plain = _core.mdtw(a, b)
    assert _core.mdtw_strips(a, b, strips, 0.0) == plain                   # unpruned (the fixture)
    _core.strips_prune(True)
    assert plain.start > 100 and _core.mdtw_strips(a, b, strips, 0.0).cost > plain.cost
    assert _core.mdtw_strips(a, b, strips, plain.cost) == plain


def path_cost(a: np.ndarray, b: np.ndarray, j0: int, j1: int) -> float:
    """The straight path's cost as the matcher adds it: eqs. 13/14 at (0, j0), then |a_i - b_j| added
    cell by cell, diagonally (or down) into each row, then along it to the line's column."""
    m, n = len(a), len(b)
    here = abs(a[0] - b[j0])
    cost = here + abs(a[1] - b[j0]) if j0 == n - 1 else \
        here + min(abs(a[0] - b[j0 + 1]), min(abs(a[1] - b[j0 + 1]), abs(a[1] - b[j0])))
    j = j0
    for i in range(1, m):
        column = j0 + (j1 - j0) * i // (m - 1)
        if column > j:
            j += 1
        cost = abs(a[i] - b[j]) + cost
        while j < column:
            j += 1
            cost = abs(a[i] - b[j]) + cost
    return cost


def test_the_line_bound_is_its_paths_cost_and_above_the_matchers():
    rng = np.random.default_rng(9)
    for m, n in [(2, 2), (2, 50), (40, 3), (64, 64), (100, 900)]:
        a, b = rng.normal(size=m), rng.normal(size=n)
        cost = _core.mdtw(a, b).cost
        for j0, j1 in [(0, 0), (n - 1, n - 1), (0, n - 1)] + [tuple(sorted(rng.integers(0, n, 2))) for _ in range(5)]:
            bound = _core.mdtw_line_bound(a, b, j0, j1)
            assert bound == path_cost(a, b, j0, j1)                    # bit for bit
            assert bound >= cost
    with pytest.raises(ValueError, match="0 <= j0 = 3 <= j1 = 2"):
        _core.mdtw_line_bound(np.zeros(5), np.zeros(9), 3, 2)


MODES = {
    "paper": {},
    "mdtw": {"method": "mdtw"},
    "regularized": {"lever_mode": "regularized"},
    "residual": {"lever_mode": "residual"},
    "residual payload projection": {"lever_mode": "residual", "force_mode": "payload", "force_channel": "projection",
                                    "force_lever_scale": 0.1},
    "residual wrench": WRENCH_LOAD,
}


@pytest.mark.parametrize("mode", list(MODES))
def test_the_pruning_detector_equals_the_plain_one_in_every_mode(mode, strips):
    """A load carried on half the cycle: the scaled signals step between levels, where the pruning
    skips stretches (fewer cells computed than the plain matcher's), and the results are the plain
    matcher's bit for bit, the force channel's too; with two threads as with one."""
    n, m = 1500, 70
    q_ref, dev_ref = cell_signals(n, seed=1, places=3)
    q, dev = cell_signals(n, seed=2, places=3)
    settings = DetectorSettings.for_chain(VP6242_DH, window=m, lever_min=0.02, reference_capacity=n,
                                          **MODES[mode])
    detectors = [_core.CoreDetector(settings.replace(matcher=name, threads=threads))
                 for name, threads in (("plain", 1), (strips, 1), (strips, 2))]
    cells = np.zeros(len(detectors))
    try:
        for d in detectors:
            d.set_reference(q_ref, dev_ref)
        for s in range(n // 2 - m, n // 2 + 40):
            plain, *fast = [d.step(q[s], dev[s]) for d in detectors]
            for r in fast:
                assert r.ready == plain.ready
                for field in ("cost", "match_start", "match_end", "raw_cost"):
                    np.testing.assert_array_equal(getattr(r, field), getattr(plain, field), err_msg=field)
                assert r.force_match == plain.force_match
            cells += [r.cells for r in [plain, *fast]]
    finally:
        for d in detectors:
            d.close()
    assert cells[1] == cells[2] < cells[0]            # pruned, the same with either thread count
