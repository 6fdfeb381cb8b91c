"""lever.mode 2 matches the task force as a channel of its own: the residuals no longer hold an
anomaly of the task itself (it acts along the task direction), the force channel does."""
import numpy as np
import pytest

from harness.fmi.detector_settings import DetectorSettings
from conftest import VP6242, pinocchio_signed_levers
from harness.detect.reference import read_reference, write_reference
from harness.detect.twin import Detector, run_detector
from test_detector_fmu import vp6242_cycle


MATCHERS = {0: "auto", 1: "plain", 2: "lanes", 3: "strips", 4: "strips-avx2"}


def skip_unless_runs(matcher: int):
    from harness.detect.native_detector import strips_supported
    if MATCHERS[matcher].startswith("strips") and not strips_supported(MATCHERS[matcher]):
        pytest.skip(f"this CPU lacks the instruction set of the {MATCHERS[matcher]} matcher")


def task_cycle(n: int, scale: float, seed: int):
    """Deviations that are exactly the torques of a task force along -z (pinocchio's J^T f), with a
    force profile that ramps and holds, times scale, plus noise."""
    rng = np.random.default_rng(seed)
    q, _ = vp6242_cycle(n=n, seed=seed)
    t = np.linspace(0.0, 1.0, n)
    profile = scale * 20.0 * np.clip(np.sin(3 * np.pi * t), 0.0, None)
    dev = np.array([profile[s] * pinocchio_signed_levers(VP6242, q[s], (0, 0, -1.0), 0) for s in range(n)])
    return q, dev + 0.01 * rng.normal(size=dev.shape)


def test_fmu_force_channel_equals_the_numpy_twin(detector_fmu, tmp_path):
    q_ref, dev_ref = task_cycle(300, 1.0, seed=1)
    ref = write_reference(tmp_path / "ref.csv", q_ref, dev_ref)
    q, dev = task_cycle(120, 1.3, seed=2)
    params = {"window": 25, "referenceFile": str(ref), "lever.mode": 2, "lever.min": 0.02}
    out = run_detector(detector_fmu, q, dev, parameters=params, outputs=("scaled", "cost"))
    twin = Detector(DetectorSettings.for_chain(VP6242, window=25, lever_min=0.02, lever_mode="residual"))
    twin.set_reference(*read_reference(ref))
    for s in range(len(q)):
        r = twin.step(q[s], dev[s])
        assert bool(out["ready"][s]) == r.ready
        if r.ready:
            assert out["force.cost"][s] == pytest.approx(r.force_match.cost, rel=1e-9, abs=1e-9)
            assert (out["force.matchStart"][s], out["force.matchEnd"][s]) == (r.force_match.start, r.force_match.end)
        else:
            assert out["force.cost"][s] == 0 and out["force.matchStart"][s] == -1


def test_a_task_anomaly_is_seen_by_the_force_channel_not_the_residuals(detector_fmu, tmp_path):
    q_ref, dev_ref = task_cycle(300, 1.0, seed=1)
    ref = write_reference(tmp_path / "ref.csv", q_ref, dev_ref)
    params = {"window": 25, "referenceFile": str(ref), "lever.mode": 2, "lever.min": 0.02}
    runs = {}
    for label, scale in (("nominal", 1.0), ("twice the force", 2.0)):
        q, dev = task_cycle(300, scale, seed=3)
        runs[label] = run_detector(detector_fmu, q, dev, parameters=params, outputs=("cost",))
    ready = runs["nominal"]["ready"].astype(bool)
    residual = {k: v.joints("joint[k].cost")[ready].max() for k, v in runs.items()}
    force = {k: v["force.cost"][ready].max() for k, v in runs.items()}
    assert force["twice the force"] > 10 * force["nominal"]                    # the force channel sees it
    assert residual["twice the force"] < 2 * residual["nominal"] + 1e-6        # the residuals hardly do


def test_the_force_threshold_raises_the_alarm(detector_fmu, tmp_path):
    q_ref, dev_ref = task_cycle(300, 1.0, seed=1)
    ref = write_reference(tmp_path / "ref.csv", q_ref, dev_ref)
    q, dev = task_cycle(300, 2.0, seed=3)
    base = {"window": 25, "referenceFile": str(ref), "lever.mode": 2, "lever.min": 0.02}
    quiet = run_detector(detector_fmu, q, dev, parameters=base, outputs=("cost",))
    assert not quiet["force.alarm"].any() and not quiet["alarm"].any()       # threshold 0: off
    limit = 0.5 * quiet["force.cost"].max()
    loud = run_detector(detector_fmu, q, dev, parameters={**base, "force.threshold": limit}, outputs=("cost",))
    np.testing.assert_array_equal(loud["force.alarm"], loud["force.cost"] > limit)
    assert loud["alarm"][loud["force.alarm"].astype(bool)].all()


def test_other_lever_modes_have_no_force_channel(detector_fmu, tmp_path):
    q_ref, dev_ref = vp6242_cycle(n=100, seed=1)
    ref = write_reference(tmp_path / "ref.csv", q_ref, dev_ref)
    out = run_detector(detector_fmu, *vp6242_cycle(n=40, seed=2), parameters={"window": 10, "referenceFile": str(ref)})
    assert not out["force.cost"].any() and (out["force.matchStart"] == -1).all()


@pytest.mark.parametrize("matcher", [0, 1, 2, 3, 4])
def test_the_force_channel_rolls_back_and_moves_with_the_state(detector_fmu, matcher):
    # taught in lever mode 2, the state carries the reference's task forces and the window's; the
    # matcher's own layout of the forces is derived again on restore
    from harness.fmi.driver import Fmu
    skip_unless_runs(matcher)
    from test_fmu_state import detector_inputs
    q, dev = task_cycle(200, 1.0, seed=5)
    names = ["force.cost", "force.matchStart", "force.matchEnd", "joint[2].cost", "ready"]

    def steps(fmu, span):
        rows = []
        for s in span:
            fmu.set(detector_inputs(q, dev, s, s < 120))
            fmu.do_step(0.008)
            rows.append(fmu.get(names))
        return rows
    params = {"window": 30, "lever.mode": 2, "lever.min": 0.02, "matcher": matcher}
    with Fmu(detector_fmu, start_values=params) as fmu, Fmu(detector_fmu, start_values=params) as moved:
        steps(fmu, range(0, 150))
        state = fmu.slave.getFMUstate()
        blob = fmu.slave.serializeFMUstate(state)
        first = steps(fmu, range(150, 200))
        fmu.slave.setFMUstate(state)
        again = steps(fmu, range(150, 200))
        fmu.slave.freeFMUstate(state)
        steps(moved, range(0, 3))
        copy = moved.slave.deSerializeFMUstate(blob)
        moved.slave.setFMUstate(copy)
        elsewhere = steps(moved, range(150, 200))
        moved.slave.freeFMUstate(copy)
    assert first == again == elsewhere and first[-1]["ready"] and first[-1]["force.cost"] > 0


def test_residual_mode_calibrates_the_force_channel_and_finds_the_misaligned_insertion(tmp_path):
    # the built-in snap-fit cell with lever mode 2: the residuals alone miss its misaligned insertion
    from dataclasses import replace

    from harness import calibrate, load_scenario, monitor, teach
    from harness.commission.steps.thresholds_file import read_force_threshold
    base = load_scenario("snap-fit")
    scenario = replace(base, detector={**base.detector, "lever_mode": "residual"}, calibrate_runs=4)
    reference = teach(scenario, tmp_path)
    cal = calibrate(scenario, reference, tmp_path)
    assert cal.force_threshold > 0 and read_force_threshold(tmp_path / "thresholds.json") == cal.force_threshold
    run = monitor(scenario, reference, np.array(cal.thresholds), tmp_path / "run", force_threshold=cal.force_threshold)
    [misaligned] = run.report.summary_data.anomalies
    assert misaligned["detected"]
    assert run.recording["force.alarm"].any() and run.report.summary_data.false_alarm_samples == 0
    # monitor's report shows the channel: its row in summary.txt, and among the channels of the detection
    force = run.report.summary_data.force
    assert force.threshold == cal.force_threshold and force.alarm_samples == int(run.recording["force.alarm"].sum())
    lines = run.report.summary.read_text().splitlines()
    [row] = [line.split() for line in lines if line.startswith("force ")]
    assert row[:2] == ["force", f"{cal.force_threshold:.3f}"] and row[3] == str(force.alarm_samples)
    assert lines[-1] == "false alarms: 0 samples"
    # the residuals alone miss it: the task force's channel detected it, and the summary says so
    assert misaligned["force"] and not misaligned["joints"]
    assert any(line.endswith(f"detected after {1000 * misaligned['delay']:.0f} ms on the task force") for line in lines)
    without = monitor(scenario, reference, np.array(cal.thresholds), tmp_path / "without")      # the residuals alone
    assert not without.report.summary_data.anomalies[0]["detected"]


@pytest.mark.parametrize("force_mode", [0, 1])
@pytest.mark.parametrize("signals", ["random-walk", "realistic"])
@pytest.mark.parametrize("matcher", [0, 1, 2, 3, 4])
def test_every_matcher_matches_the_force_channel_as_the_plain_matcher_does(detector_fmu, matcher, signals, force_mode):
    # The force channel runs through each matcher beside the joints: its cost must be the plain
    # matcher's over the same forces bit for bit, its section and alarm the same. The reference is
    # taught in the same run (growing between steps), so the forces the FMU reports while teaching
    # are the reference's and the last `window` it reports are the window's.
    from harness.detect.native_detector import mdtw
    skip_unless_runs(matcher)
    taught, window = 150, 40
    if signals == "realistic":
        q, dev = task_cycle(taught + 120, 1.0, seed=7)
        dev[taught + 60:] *= 1.4                              # the task goes wrong on the way
    else:
        rng = np.random.default_rng(3)
        q = np.clip(np.cumsum(rng.normal(0, 0.02, (taught + 120, 6)), axis=0), -2.5, 2.5)
        dev = rng.normal(0, 2.0, q.shape)
    teach = np.arange(len(q)) < taught
    params = {"window": window, "lever.mode": 2, "lever.min": 0.02, "force.mode": force_mode,
              "force.threshold": 1.0, "velocity.window": 5}
    runs = {m: run_detector(detector_fmu, q, dev, teach=teach, parameters={**params, "matcher": m},
                            outputs=("cost", "rawCost", "matchStart", "matchEnd", "alarm")) for m in {1, matcher}}
    for name in ("force.cost", "force.matchStart", "force.matchEnd", "force.alarm", "force.estimate"):
        np.testing.assert_array_equal(runs[matcher][name], runs[1][name], err_msg=name)
    for name in ("cost", "rawCost", "matchStart", "matchEnd", "alarm"):
        np.testing.assert_array_equal(runs[matcher].joints(f"joint[k].{name}"), runs[1].joints(f"joint[k].{name}"),
                                      err_msg=name)
    out = runs[matcher]
    forces = out["force.estimate"]
    ready = np.flatnonzero(out["ready"])
    assert len(ready) > 50 and out["force.alarm"].any()
    for s in ready:
        n = min(s + 1, taught)                                # the reference so far
        plain = mdtw(forces[s + 1 - window:s + 1], forces[:n])
        assert out["force.cost"][s] == plain.cost
        assert (out["force.matchStart"][s], out["force.matchEnd"][s]) == (plain.start, plain.end)
