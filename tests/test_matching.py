"""mDTW / KA-mDTW / DTW: C core (both variants) against the numpy twin, brute force and dtw-python."""

import numpy as np
import pytest

from harness.detect import native_detector as _core, matching


def brute_force_mdtw(a, b):
    """Every warping path of eqs. 13-16 enumerated: it leaves the first row at once (eq. 13/14 give
    each first-row cell its own start), moves by (1,0), (0,1), (1,1), and ends anywhere in the last
    row. Returns the least cost and the set of (start, end) of the paths that reach it (the
    look-ahead of eq. 13 makes exact ties between different paths possible)."""
    m, n = len(a), len(b)

    def first(j):
        if j == n - 1:
            return abs(a[0] - b[j]) + abs(a[1] - b[j])
        return abs(a[0] - b[j]) + min(abs(a[1] - b[j + 1]), abs(a[1] - b[j]), abs(a[0] - b[j + 1]))

    ends = []
    for start in range(n):
        stack = [(0, start, first(start))]
        while stack:
            i, j, cost = stack.pop()
            if i == m - 1:
                ends.append((cost, start, j))
            moves = [(1, 0), (1, 1)] + ([(0, 1)] if i > 0 else [])
            for di, dj in moves:
                ni, nj = i + di, j + dj
                if ni < m and nj < n:
                    stack.append((ni, nj, cost + abs(a[ni] - b[nj])))
    best = min(c for c, _, _ in ends)
    return best, {(s, e) for c, s, e in ends if c <= best + 1e-12}


@pytest.mark.parametrize("m,n", [(2, 2), (2, 5), (3, 4), (4, 6), (5, 5), (6, 3), (4, 8)])
def test_mdtw_equals_brute_force(m, n):
    rng = np.random.default_rng(m * 100 + n)
    for _ in range(15):
        a, b = rng.normal(size=m), rng.normal(size=n)
        cost, optimal = brute_force_mdtw(a, b)
        for match in (_core.mdtw(a, b), _core.mdtw(a, b, full=True), matching.mdtw(a, b)):
            assert match.cost == pytest.approx(cost, rel=1e-12, abs=1e-12)
            assert (match.start, match.end) in optimal


def test_mdtw_first_row_follows_eqs_13_14():
    a, b = np.array([1.0, 2.0, 5.0]), np.array([0.0, 1.5, 2.5, 4.0])
    d = matching.mdtw_matrix(a, b)
    expected = [abs(1 - 0) + min(abs(2 - 1.5), abs(2 - 0), abs(1 - 1.5)),
                abs(1 - 1.5) + min(abs(2 - 2.5), abs(2 - 1.5), abs(1 - 2.5)),
                abs(1 - 2.5) + min(abs(2 - 4), abs(2 - 2.5), abs(1 - 4)),
                abs(1 - 4) + abs(2 - 4)]
    np.testing.assert_allclose(d[0], expected)
    np.testing.assert_allclose(d[1:, 0], np.cumsum(np.abs(a[1:] - b[0])) + d[0, 0])   # eq. 15


@pytest.mark.parametrize("m,n", [(10, 50), (64, 1024), (100, 700), (37, 37), (80, 20)])
def test_c_variants_and_numpy_agree_on_random_signals(m, n):
    rng = np.random.default_rng(m + n)
    for _ in range(5):
        a, b = np.cumsum(rng.normal(size=m)), np.cumsum(rng.normal(size=n))
        fast, full, twin = _core.mdtw(a, b), _core.mdtw(a, b, full=True), matching.mdtw(a, b)
        assert fast == full                    # bit-identical: same arithmetic, path start carried along
        assert twin.cost == pytest.approx(fast.cost, rel=1e-10)
        assert (twin.start, twin.end) == (fast.start, fast.end)


def test_exact_subsequence_is_found_with_zero_cost():
    rng = np.random.default_rng(5)
    b = np.cumsum(rng.normal(size=400))
    a = b[123:123 + 50].copy()
    match = _core.mdtw(a, b)
    assert (match.cost, match.start, match.end) == (0.0, 123, 172)


def test_time_warped_subsequence_is_located():
    t = np.linspace(0, 1, 600)
    b = np.sin(12 * t) + 0.3 * np.sin(31 * t)
    a = np.interp(np.linspace(0.40, 0.55, 120), t, b)    # the section 0.40..0.55 resampled 1.3x denser
    match = _core.mdtw(a, b)
    assert abs(match.start - 0.40 * 599) <= 2 and abs(match.end - 0.55 * 599) <= 2


@pytest.mark.parametrize("m,n", [(1, 1), (1, 7), (5, 1), (8, 13), (40, 25)])
def test_dtw_matches_dtw_python(m, n):
    dtw_python = pytest.importorskip("dtw", reason="dtw-python is a test dependency").dtw
    from dtw import symmetric1
    rng = np.random.default_rng(m * n)
    a, b = rng.normal(size=m), rng.normal(size=n)
    expected = dtw_python(a, b, dist_method="cityblock", step_pattern=symmetric1).distance
    assert _core.dtw(a, b) == pytest.approx(expected, rel=1e-12)
    assert matching.dtw(a, b) == pytest.approx(expected, rel=1e-12)


def test_ka_mdtw_is_mdtw_on_lever_scaled_samples():
    rng = np.random.default_rng(9)
    la, lb = rng.uniform(0, 0.5, 30), rng.uniform(0, 0.5, 200)
    a, b = rng.normal(size=30), rng.normal(size=200)
    ka = matching.ka_mdtw(a, la, b, lb, lever_min=0.01)
    assert ka == matching.mdtw(a / np.maximum(la, 0.01), b / np.maximum(lb, 0.01))


def test_scaling_undoes_the_lever():
    # Deviations that are one force profile times the lever: KA-mDTW sees the profile itself.
    rng = np.random.default_rng(2)
    force = np.repeat([0.0, 1.0, 3.0, 1.0, 0.0], 40) + 0.01 * rng.normal(size=200)
    lever_b, lever_a = np.linspace(0.2, 0.6, 200), np.linspace(0.9, 0.5, 60)
    a = force[60:120] * lever_a
    ka = matching.ka_mdtw(a, lever_a, force * lever_b, lever_b)
    assert abs(ka.start - 60) <= 2 and abs(ka.end - 119) <= 2


def test_too_short_sequences_are_rejected():
    with pytest.raises(ValueError, match="measurement vector"):
        matching.mdtw([1.0], [1.0, 2.0])
    with pytest.raises(ValueError):
        _core.mdtw(np.array([1.0, 2.0]), np.array([1.0]))
