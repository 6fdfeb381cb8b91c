"""Point-to-point trajectories: every sample is defined, boundaries land on the waypoints, and a
program whose length is not a whole number of steps holds its last waypoint (it used to leave the
last sample uninitialized, which made ordinary cells stop with "the simulation diverged")."""
import numpy as np
import pytest

from harness.sim.trajectory import point_to_point


def scalar_profile(waypoints, durations, dwell, t):
    """Independent evaluation, one time at a time: walk the segments until t falls in one."""
    segments = []
    for k, T in enumerate(durations):
        segments.append((waypoints[k], waypoints[k + 1], T))
        if dwell > 0:
            segments.append((waypoints[k + 1], waypoints[k + 1], dwell))
    start = 0.0
    for a, b, T in segments:
        if t <= start + T + 1e-12:
            s = min(max((t - start) / T, 0.0), 1.0)
            return a + (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5) * (b - a), \
                (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / T * (b - a)
        start += T
    return waypoints[-1], np.zeros_like(waypoints[-1])     # past the end: at rest on the last waypoint


@pytest.mark.parametrize("move_time,dwell,step", [
    (0.8, 0.15, 0.008),                   # total / step rounds up: the sample past the end
    (0.8, 0.13594036272469587, 0.008),    # a timing that stopped a real run
    (0.8, 0.16, 0.008),                   # whole number of steps
    (0.731, 0.0, 0.004),
    (1.1, 0.27, 0.002),
])
def test_every_sample_is_on_the_profile(move_time, dwell, step):
    rng = np.random.default_rng(3)
    waypoints = rng.uniform(-1.5, 1.5, (8, 6))
    durations = np.full(7, move_time)
    traj = point_to_point(waypoints, move_time, step, dwell=dwell)
    total = 7 * (move_time + dwell)
    assert len(traj.t) == round(total / step)
    assert np.all(np.isfinite(traj.q)) and np.all(np.isfinite(traj.qd)) and np.all(np.isfinite(traj.qdd))
    for i, t in enumerate(traj.t):
        q, qd = scalar_profile(waypoints, durations, dwell, t)
        np.testing.assert_allclose(traj.q[i], q, atol=1e-12, err_msg=f"sample {i}, t = {t}")
        np.testing.assert_allclose(traj.qd[i], qd, atol=1e-9, err_msg=f"sample {i}, t = {t}")
    # the end: on the last waypoint and at rest, whether the grid stops short of it or runs past it
    np.testing.assert_allclose(traj.q[-1], waypoints[-1], atol=1e-6)
    assert np.max(np.abs(np.diff(traj.q, axis=0))) < 0.1      # no jump anywhere


def test_samples_past_the_end_hold_the_last_waypoint_exactly():
    traj = point_to_point([[0.0, 0.5], [0.9, -0.3]], [1.05], 0.3)   # 3.5 steps -> 4 samples, the last at 1.2 s
    assert len(traj.t) == 4
    assert traj.t[-1] > 1.05
    np.testing.assert_array_equal(traj.q[-1], [0.9, -0.3])
    np.testing.assert_array_equal(traj.qd[-1], [0.0, 0.0])
    np.testing.assert_array_equal(traj.qdd[-1], [0.0, 0.0])


def test_repeated_calls_are_identical():
    args = (np.random.default_rng(5).uniform(-1, 1, (5, 6)), 0.77, 0.008)
    a, b = point_to_point(*args, dwell=0.151), point_to_point(*args, dwell=0.151)
    for x, y in ((a.q, b.q), (a.qd, b.qd), (a.qdd, b.qdd)):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("kwargs,message", [
    ({"durations": [0.0]}, "durations"), ({"durations": [np.nan]}, "durations"),
    ({"step": 0.0}, "step"), ({"dwell": -0.1}, "dwell"), ({"waypoints": [[0.0, np.nan], [1.0, 1.0]]}, "waypoints"),
])
def test_bad_arguments_are_refused(kwargs, message):
    args = {"waypoints": [[0.0, 0.0], [1.0, 1.0]], "durations": [1.0], "step": 0.01, **kwargs}
    with pytest.raises(ValueError, match=message):
        point_to_point(**args)
