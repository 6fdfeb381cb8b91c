"""A real controller's log artefacts added to simulated recordings (harness.sim.artefacts), each
against its description: where it acts, how strong, what it does to the rows and the timestamps."""
from dataclasses import replace

import numpy as np
import pytest

from harness.fmi.record import RunRecord
from harness.sim.artefacts import Artefacts, apply

N, JOINTS, STEP = 400, 3, 0.01
RATED = {"joint[k].tau": np.array([100.0, 200.0, 50.0]), "joint[k].tauNominal": np.array([100.0, 200.0, 50.0]),
         "joint[k].current": np.full(JOINTS, 100.0)}
JOINT_SIGNALS = ("q", "qd", "tau", "tauNominal", "current")


def signal(rec, name):
    """A signal of a record as the tests compare it: a per-joint variable's (N, n) matrix, or a column."""
    return rec.joints(f"joint[k].{name}") if name in JOINT_SIGNALS else rec[name]


def recording():
    """A recording at rest for its first and last 50 samples, moving in between."""
    t = STEP * np.arange(1, N + 1)
    moving = np.zeros(N)
    moving[50:N - 50] = np.sin(np.linspace(0, np.pi, N - 100))
    qd = np.outer(moving, [0.5, -0.3, 0.2])
    tau = np.outer(np.cos(t), [10.0, 40.0, 5.0])
    joints = {"q": np.cumsum(qd, axis=0) * STEP, "qd": qd, "tau": tau, "tauNominal": tau.copy(),
              "current": tau / RATED["joint[k].tau"] * 100.0}
    return RunRecord.of(t, {f"joint[k].{k}": v for k, v in joints.items()}, {"alarm": np.zeros(N, bool)}, ["kept"])


def run(settings, seed=1, **kw):
    return apply(recording(), settings, np.random.default_rng(seed), RATED, **kw)


def test_everything_off_gives_the_samples_unchanged_bit_for_bit():
    rec = recording()
    out, injected, source = apply(rec, Artefacts(), np.random.default_rng(0), RATED)
    assert injected == [] and np.array_equal(source, np.arange(N))
    assert out.names == rec.names and np.array_equal(out.time, rec.time) and out.messages == rec.messages
    for name in rec.names:
        assert np.array_equal(out[name], rec[name]) and out[name].dtype == rec[name].dtype
    # sizes without a switch on are still off
    assert not Artefacts(glitch_size=3.0, transient_time=1.0, drift_hours=2.0, rate_from=0.5).active


def test_a_glitch_is_one_sample_of_the_stated_size_on_the_nominal_signal_at_the_start_stop_pose():
    out, injected, _ = run(Artefacts(glitches=1, glitch_size=0.8, glitch_joints=(2,)))
    (glitch,) = injected
    rec = recording()
    diff = signal(out, "tauNominal") - signal(rec, "tauNominal")
    changed = np.argwhere(diff != 0)
    assert changed.tolist() == [[glitch.first, 1]] and glitch.joints == (1,)
    assert abs(diff[glitch.first, 1]) == pytest.approx(0.8 * 200.0)
    assert glitch.first < 50 or glitch.first >= N - 50            # at rest at a run's start or end
    assert np.array_equal(signal(out, "tau"), signal(rec, "tau"))                 # the measured torque is untouched


def test_transients_act_on_the_measured_signals_over_the_runs_first_and_last_transient_time():
    out, injected, _ = run(Artefacts(start_transient=0.1, stop_transient=0.2, transient_time=0.3))
    rec = recording()
    diff = signal(out, "tau") - signal(rec, "tau")
    span = 30
    kinds = {i.kind: i for i in injected}
    assert (kinds["start-transient"].first, kinds["start-transient"].last) == (0, span - 1)
    assert (kinds["stop-transient"].first, kinds["stop-transient"].last) == (N - span, N - 1)
    assert np.all(diff[span:N - span] == 0)
    assert np.abs(diff[:span]).max(axis=0) == pytest.approx(0.1 * RATED["joint[k].tau"], rel=0.15)
    assert np.abs(diff[N - span:]).max(axis=0) == pytest.approx(0.2 * RATED["joint[k].tau"], rel=0.15)
    # the current moves by the same share of its rated value
    assert np.allclose(signal(out, "current") - signal(rec, "current"), diff / RATED["joint[k].tau"] * 100.0)
    assert np.array_equal(signal(out, "tauNominal"), signal(rec, "tauNominal"))


def test_dropped_samples_are_missing_and_duplicated_ones_repeated():
    out, injected, source = run(Artefacts(drop=0.05), seed=3)
    dropped = [i for i in injected if i.kind == "dropped"]
    assert dropped and len(signal(out, "time")) == N - len(dropped)
    missing = sorted(set(range(N)) - set(source.tolist()))
    assert len(missing) == len(dropped)
    assert np.array_equal(signal(out, "tau"), signal(recording(), "tau")[source])
    # the step grows by one step per missing sample, where they are missing
    assert np.allclose(np.diff(signal(out, "time")), np.diff(source) * STEP) and np.diff(source).max() >= 2
    for i in dropped:            # the gap lies between the injected span's two samples
        assert source[i.last] - source[i.first] >= 2

    out, injected, source = run(Artefacts(duplicate=0.05), seed=3)
    duplicated = [i for i in injected if i.kind == "duplicated"]
    assert duplicated and len(signal(out, "time")) == N + len(duplicated)
    for i in duplicated:
        for key in ("time", "q", "tau", "tauNominal", "alarm"):
            assert np.array_equal(signal(out, key)[i.first], signal(out, key)[i.last])
    assert np.array_equal(np.unique(source), np.arange(N)) and out.messages == ["kept"]


def test_jitter_moves_the_timestamps_by_its_spread_and_not_the_values():
    out, injected, _ = run(Artefacts(jitter=0.001))
    error = signal(out, "time") - signal(recording(), "time")
    assert np.std(error) == pytest.approx(0.001, rel=0.15)
    assert np.all(np.diff(signal(out, "time")) > 0)
    assert np.array_equal(signal(out, "tau"), signal(recording(), "tau")) and [i.kind for i in injected] == ["jitter"]


def test_a_sample_logged_twice_keeps_its_jittered_time_and_the_times_never_go_back():
    out, injected, _ = run(Artefacts(duplicate=0.05, jitter=0.004), seed=3)
    duplicated = [i for i in injected if i.kind == "duplicated"]
    time = signal(out, "time")
    assert duplicated and all(time[i.first] == time[i.last] for i in duplicated)
    steps = np.diff(time)
    repeats = {i.first for i in duplicated}
    assert all(steps[k] > 0 for k in range(len(steps)) if k not in repeats)


def test_a_rate_change_steps_the_sampling_interval_where_it_is_stated():
    out, injected, source = run(Artefacts(rate=0.909, rate_from=0.5))
    (change,) = injected
    steps = np.diff(signal(out, "time"))
    assert np.allclose(steps[:change.first - 1], STEP)
    assert np.allclose(steps[change.first:], STEP / 0.909)
    # the signals are the recorded ones at the new instants
    recorded = recording()
    assert np.allclose(signal(out, "tau")[:, 0], np.interp(out.time, recorded.time, signal(recorded, "tau")[:, 0]))
    assert signal(out, "alarm").dtype == bool and np.all(np.diff(source) >= 0)


def test_drift_adds_friction_growing_at_its_slope():
    def friction(qd):
        return 2.0 * np.sign(qd) + 5.0 * qd
    out, injected, _ = run(Artefacts(drift=-0.3), friction=friction)
    rec = recording()
    extra = signal(out, "tau") - signal(rec, "tau")
    expected = -0.3 * (signal(rec, "time") / 3600)[:, None] * friction(signal(rec, "qd"))
    assert np.allclose(extra, expected)
    assert np.allclose(signal(out, "current") - signal(rec, "current"), extra / RATED["joint[k].tau"] * 100.0)
    # with hours since teaching, the offset is drawn in [0, drift_hours]
    out, _, _ = run(Artefacts(drift=-0.3, drift_hours=2.0), friction=friction)
    hours = (signal(out, "tau") - signal(rec, "tau"))[100, 0] / (-0.3 * friction(signal(rec, "qd"))[100, 0]) \
        - rec.time[100] / 3600
    assert 0.0 <= hours <= 2.0
    with pytest.raises(ValueError, match="drift needs the drives' friction"):
        run(Artefacts(drift=0.1))


def test_the_same_seed_gives_the_same_artefacts():
    every = Artefacts(glitches=2, glitch_size=0.5, glitch_at="any", start_transient=0.05, stop_transient=0.1,
                      rate=1.1, rate_from=0.3, drop=0.02, duplicate=0.02, jitter=0.0005)
    a, b, c = run(every, seed=5), run(every, seed=5), run(every, seed=6)
    assert a[1] == b[1] and all(np.array_equal(signal(a[0], k), signal(b[0], k)) for k in ("time", "tau", "tauNominal"))
    assert a[1] != c[1]
    assert replace(every, jitter=0.0).active and not replace(Artefacts(), rate=1.0).active


def test_a_sample_logged_twice_is_one_sample_whatever_acts_on_it():
    """A copy is the sample written twice: a glitch (and a transient) on it is on its copy too, so
    that a log's repeated time never carries two values (the log reader refuses that)."""
    settings = Artefacts(glitches=100, glitch_size=0.5, glitch_at="any", start_transient=0.05, stop_transient=0.05,
                         duplicate=0.3, jitter=0.002)
    out, injected, _ = run(settings, seed=4)
    duplicated = [i for i in injected if i.kind == "duplicated"]
    glitched = {k for i in injected if i.kind == "glitch" for k in range(i.first, i.last + 1)}
    assert any(i.first in glitched for i in duplicated)          # glitches fell on samples logged twice
    for i in duplicated:
        for name in out.names:
            assert np.array_equal(out[name][i.first], out[name][i.last]), (name, i.first)
