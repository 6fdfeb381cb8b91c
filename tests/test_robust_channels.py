"""Options for a controller's real logs: the deviations' median of three (deviation.filter 1),
which removes a glitch of one sample and passes a collision one sample late, the same median of
the matched channels (deviation.filter 2), and the force
channel's projection on the levers (force.channel 1), which stays the size of the deviations where
every lever is small. Oracles: numpy's median over the sample and the two before it, pinocchio's
levers, and the FMU's own runs without the option."""
import re

import numpy as np
import pytest

from conftest import VP6242, pinocchio_signed_levers
from harness.detect.reference import write_reference
from harness.detect.twin import run_detector
from test_force_channel import task_cycle


def median_of_three(x: np.ndarray) -> np.ndarray:
    """Each sample's median with the two before it, the first sample standing in for missing ones."""
    padded = np.concatenate([x[:1], x[:1], x])
    return np.median(np.stack([padded[:-2], padded[1:-1], padded[2:]]), axis=0)


def test_the_median_of_three_is_numpys_and_removes_a_glitch_of_one_sample(detector_fmu):
    rng = np.random.default_rng(4)
    q = np.tile(np.array([0.1, 0.5, -0.4, 0.2, 0.3, 0.0]), (60, 1))
    tau = rng.normal(size=(60, 6))
    nominal = np.zeros((60, 6))
    nominal[30, 1] = 159.0                           # a controller's glitch of J2's target torque
    params = {"window": 10, "deviation.filter": 1}
    out = run_detector(detector_fmu, q, tau=tau, tau_nominal=nominal, parameters=params, outputs=("deviation",))
    np.testing.assert_array_equal(out.joints("joint[k].deviation"), median_of_three(tau - nominal))
    assert np.abs(out.joints("joint[k].deviation")[:, 1]).max() < 5          # the glitch is gone
    raw = run_detector(detector_fmu, q, tau=tau, tau_nominal=nominal, parameters={"window": 10}, outputs=("deviation",))
    np.testing.assert_array_equal(raw.joints("joint[k].deviation"), tau - nominal)


def test_a_step_passes_one_sample_late(detector_fmu):
    q = np.tile(np.array([0.1, 0.5, -0.4, 0.2, 0.3, 0.0]), (20, 1))
    dev = np.zeros((20, 6))
    dev[8:, 2] = 30.0                                 # a collision's torque from sample 8 on
    out = run_detector(detector_fmu, q, dev, parameters={"window": 5, "deviation.filter": 1}, outputs=("deviation",))
    assert list(np.flatnonzero(out.joints("joint[k].deviation")[:, 2])) == list(range(9, 20))


def test_the_levers_are_those_of_the_sample_the_median_belongs_to(detector_fmu):
    """The median passes a smooth deviation one sample late: the levers it is divided by (and the task
    force fitted with) are those of the sample before's q, the first sample's own for the first."""
    q_run, dev_run = task_cycle(40, 1.0, seed=8)
    params = {"window": 10, "lever.mode": 2, "lever.min": 0.02, "deviation.filter": 1}
    out = run_detector(detector_fmu, q_run, dev_run, parameters=params, outputs=("lever", "deviation"))
    before = np.concatenate([q_run[:1], q_run[:-1]])
    levers = np.array([pinocchio_signed_levers(VP6242, x, (0, 0, -1.0), 0) for x in before])
    np.testing.assert_allclose(out.joints("joint[k].lever"), np.abs(levers), rtol=1e-9, atol=1e-12)
    filtered = median_of_three(dev_run)
    np.testing.assert_allclose(out["force.estimate"], np.sum(levers * filtered, axis=1) / np.sum(levers ** 2, axis=1),
                               rtol=1e-9, atol=1e-9)
    plain = run_detector(detector_fmu, q_run, dev_run, parameters={**params, "deviation.filter": 0}, outputs=("lever",))
    np.testing.assert_allclose(plain.joints("joint[k].lever"), np.abs(np.array(
        [pinocchio_signed_levers(VP6242, x, (0, 0, -1.0), 0) for x in q_run])), rtol=1e-9, atol=1e-12)


def test_the_filter_moves_with_the_state_and_refused_samples_leave_it(detector_fmu):
    """A sample the FMU refuses (tau not finite) is neither in the filter nor in the motion delay; a
    saved state brings both back."""
    from harness.fmi.driver import Fmu
    from harness.fmi.variables import DETECTOR
    rng = np.random.default_rng(2)
    dev = rng.normal(size=(12, 6))
    q = np.array([0.1, 0.5, -0.4, 0.2, 0.3, 0.0]) + 0.05 * np.arange(12)[:, None] * rng.normal(size=6)
    names = DETECTOR.joint_names("deviation", 6) + DETECTOR.joint_names("lever", 6)

    def feed(fmu, s, tau):
        fmu.set({**dict(zip(DETECTOR.joint_names("q", 6), q[s])), **dict(zip(DETECTOR.joint_names("tau", 6), tau))})
        fmu.do_step(0.008)
        values = fmu.get(names)
        return np.array([values[name] for name in names])

    levers = np.abs([pinocchio_signed_levers(VP6242, x, (0, 0, -1.0), 0) for x in np.concatenate([q[:1], q[:-1]])])
    expected = np.hstack([median_of_three(dev), levers])
    with Fmu(detector_fmu, start_values={"window": 4, "deviation.filter": 1}) as fmu:
        for s in range(5):      # the deviations exactly numpy's median, the levers pinocchio's to rounding
            got = feed(fmu, s, dev[s])
            np.testing.assert_array_equal(got[:6], expected[s, :6])
            np.testing.assert_allclose(got[6:], expected[s, 6:], rtol=1e-12, atol=1e-15)
        feed(fmu, 5, np.full(6, np.inf))             # refused: not a sample the filter holds
        state = fmu.slave.getFMUstate()
        blob = fmu.slave.serializeFMUstate(state)
        after = [feed(fmu, s, dev[s]) for s in range(5, 9)]
        fmu.slave.setFMUstate(state)
        fmu.slave.freeFMUstate(state)
        again = [feed(fmu, s, dev[s]) for s in range(5, 9)]
    with Fmu(detector_fmu, start_values={"window": 4, "deviation.filter": 1}) as other:
        restored = other.slave.deSerializeFMUstate(blob)
        other.slave.setFMUstate(restored)
        other.slave.freeFMUstate(restored)
        elsewhere = [feed(other, s, dev[s]) for s in range(5, 9)]
    np.testing.assert_array_equal(after, again)
    np.testing.assert_array_equal(after, elsewhere)
    np.testing.assert_array_equal(np.array(after)[:, :6], expected[5:9, :6])
    np.testing.assert_allclose(np.array(after)[:, 6:], expected[5:9, 6:], rtol=1e-12, atol=1e-15)


def test_the_projection_is_the_deviations_along_the_levers(detector_fmu, tmp_path):
    q, dev = task_cycle(200, 1.0, seed=5)
    reference = write_reference(tmp_path / "ref.csv", q, dev)
    q_run, dev_run = task_cycle(80, 1.2, seed=6)
    params = {"window": 20, "referenceFile": str(reference), "lever.mode": 2, "lever.min": 0.02}
    force = run_detector(detector_fmu, q_run, dev_run, parameters=params, outputs=("cost",))
    projected = run_detector(detector_fmu, q_run, dev_run, parameters={**params, "force.channel": 1}, outputs=("cost",))
    levers = np.array([pinocchio_signed_levers(VP6242, x, (0, 0, -1.0), 0) for x in q_run])
    norm = np.linalg.norm(levers, axis=1)
    np.testing.assert_allclose(projected["force.scaled"], np.sum(levers * dev_run, axis=1) / norm, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(projected["force.estimate"], force["force.estimate"])   # F is F either way
    np.testing.assert_array_equal(force["force.scaled"], force["force.estimate"])
    # the joints' residuals are the same
    np.testing.assert_array_equal(projected.joints("joint[k].cost"), force.joints("joint[k].cost"))
    assert np.all(np.abs(projected["force.scaled"]) <= np.linalg.norm(dev_run, axis=1) * (1 + 1e-12))
    assert not np.array_equal(projected["force.cost"], force["force.cost"])


def test_near_upright_a_glitch_blows_up_the_force_not_its_projection(detector_fmu):
    """Where every lever is a few centimetres, one joint's glitch makes F 1/|s| times itself; the
    projection never exceeds the deviation."""
    q = np.tile(np.array([0.0, 0.0, -1.5707963267948966, 0.0, 0.0, 0.0]), (10, 1))   # the arm upright
    levers = pinocchio_signed_levers(VP6242, q[0], (0, 0, -1.0), 0)
    assert np.linalg.norm(levers) < 0.11
    dev = np.zeros((10, 6))
    dev[5, 1] = 159.0
    params = {"window": 4, "lever.mode": 2, "lever.min": 0.001}
    f = run_detector(detector_fmu, q, dev, parameters=params, outputs=("cost",))
    p = run_detector(detector_fmu, q, dev, parameters={**params, "force.channel": 1}, outputs=("cost",))
    norm = np.linalg.norm(levers)
    assert f["force.scaled"][5] == pytest.approx(levers[1] * 159.0 / norm ** 2, rel=1e-9)      # -1058 N
    assert p["force.scaled"][5] == pytest.approx(levers[1] * 159.0 / norm, rel=1e-9)           # -112 N m
    assert abs(p["force.scaled"][5]) <= 159.0


@pytest.mark.parametrize("name,value,message", [("deviation.filter", 3, "deviation.filter = 3 is outside [0, 2]"),
                                                ("force.channel", -1, "force.channel = -1 is outside [0, 1]")])
def test_other_choices_are_refused(detector_fmu, name, value, message):
    from harness.fmi.driver import Fmu, FmuError
    with pytest.raises(FmuError, match=re.escape(message)):
        with Fmu(detector_fmu, start_values={name: value}):
            pass


@pytest.mark.parametrize("channel", [0, 1])
def test_the_force_channel_weighted_by_its_levers(detector_fmu, tmp_path, channel):
    """force.leverScale L weights the channel's value by |s|^2 / (|s|^2 + L^2) (pinocchio's levers):
    the task force F where the levers are long, shrunk towards 0 where every lever vanishes (near
    upright), so that a transient there cannot fill the window; force.estimate stays F, the joints'
    residuals are the same; L = 0 is the channel as before. The numpy twin and the C core agree."""
    from harness.detect.native_detector import CoreDetector
    from harness.detect.twin import Detector
    from harness.fmi.detector_settings import DetectorSettings
    q, dev = task_cycle(200, 1.0, seed=5)
    reference = write_reference(tmp_path / "ref.csv", q, dev)
    q_run, dev_run = task_cycle(80, 1.2, seed=6)
    upright = np.array([0.0, 0.0, -1.5707963267948966, 0.0, 0.0, 0.0])
    q_run[60:] = upright                                        # the run ends near upright, a transient there
    dev_run[60:, 1] += 8.0 * np.sin(np.linspace(0, 2 * np.pi, 20))
    params = {"window": 20, "referenceFile": str(reference), "lever.mode": 2, "lever.min": 0.02,
              "force.channel": channel}
    plain = run_detector(detector_fmu, q_run, dev_run, parameters=params, outputs=("cost",))
    weighted = run_detector(detector_fmu, q_run, dev_run, parameters={**params, "force.leverScale": 0.2},
                            outputs=("cost",))
    levers = np.array([pinocchio_signed_levers(VP6242, x, (0, 0, -1.0), 0) for x in q_run])
    norm = np.sum(levers ** 2, axis=1)
    np.testing.assert_allclose(weighted["force.scaled"], plain["force.scaled"] * norm / (norm + 0.04),
                               rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(weighted["force.estimate"], plain["force.estimate"])
    np.testing.assert_array_equal(weighted.joints("joint[k].cost"), plain.joints("joint[k].cost"))
    assert np.abs(weighted["force.scaled"][60:]).max() < 0.25 * np.abs(plain["force.scaled"][60:]).max()   # |s| ~ 0.1 m
    settings = DetectorSettings.for_chain(VP6242).with_params({**params, "force.leverScale": 0.2,
                                                              "referenceCapacity": 400})
    twin, core = Detector(settings), CoreDetector(settings)
    for d in (twin, core):
        d.set_reference(q, dev)
    for s in range(len(q_run)):
        a, b = twin.step(q_run[s], dev_run[s]), core.step(q_run[s], dev_run[s])
        assert a.force_scaled == pytest.approx(weighted["force.scaled"][s], rel=1e-9, abs=1e-9)
        assert b.force_scaled == pytest.approx(weighted["force.scaled"][s], rel=1e-12, abs=1e-12)
        if b.ready:
            assert b.force_match.cost == pytest.approx(weighted["force.cost"][s], rel=1e-9, abs=1e-9)
            assert a.force_match.cost == pytest.approx(weighted["force.cost"][s], rel=1e-6, abs=1e-7)


def test_a_negative_lever_scale_is_refused(detector_fmu):
    from harness.fmi.driver import Fmu, FmuError
    with pytest.raises(FmuError, match=re.escape("force.leverScale")):
        with Fmu(detector_fmu, start_values={"force.leverScale": -0.1}):
            pass


def channels_of(out, with_force=True):
    """The matched channels of a run: joint[k].scaled, then force.scaled."""
    scaled = out.joints("joint[k].scaled")
    return np.column_stack([scaled, out["force.scaled"]]) if with_force else scaled


def test_the_channels_median_is_numpys_of_the_channels_and_removes_a_glitch_near_upright(detector_fmu, tmp_path):
    """deviation.filter 2: joint[k].scaled and force.scaled are numpy's median of three of the channels
    the FMU matches without a filter (each from the sample's own deviations and levers); a glitch of J2's
    nominal torque (159 N m for one sample) near upright, where the task force of it is blown up (every
    lever small), is gone from every channel and from the costs, which are those of the run without it."""
    q, dev = task_cycle(200, 1.0, seed=5)
    reference = write_reference(tmp_path / "ref.csv", q, dev)
    q_run, dev_run = task_cycle(80, 1.2, seed=6)
    q_run[50:] = np.array([0.0, 0.05, -1.52, 0.0, 0.05, 0.0])          # near upright: every lever small
    glitched = dev_run.copy()
    glitched[62, 1] -= 159.0
    params = {"window": 12, "referenceFile": str(reference), "lever.mode": 2, "lever.min": 0.02}
    plain = run_detector(detector_fmu, q_run, glitched, parameters=params, outputs=("scaled", "deviation"))
    assert np.abs(plain["force.scaled"][62]) > 4 * 159.0        # F of it, N per N m of the glitch: blown up
    median = run_detector(detector_fmu, q_run, glitched, parameters={**params, "deviation.filter": 2},
                          outputs=("scaled", "deviation", "cost"))
    np.testing.assert_array_equal(channels_of(median), median_of_three(channels_of(plain)))
    np.testing.assert_array_equal(median.joints("joint[k].deviation"), glitched)        # the deviations as given
    np.testing.assert_array_equal(median["force.estimate"], plain["force.estimate"])    # F of the sample itself
    clean = run_detector(detector_fmu, q_run, dev_run, parameters={**params, "deviation.filter": 2}, outputs=("cost",))
    # the glitch's sample holds a neighbour's value: the costs move by that much (a few %), not by the glitch
    np.testing.assert_allclose(median.joints("joint[k].cost"), clean.joints("joint[k].cost"), rtol=0.1, atol=0.05)
    np.testing.assert_allclose(median["force.cost"], clean["force.cost"], rtol=0.1, atol=0.5)
    unfiltered = run_detector(detector_fmu, q_run, glitched, parameters=params, outputs=("cost",))
    assert np.all(unfiltered["force.cost"][62:74] > 3 * clean["force.cost"][62:74])    # without: the window holds it


def test_the_channels_median_keeps_a_payloads_residuals_where_the_deviations_median_does_not(detector_fmu):
    """A payload's deviations that change from sample to sample (its inertial torques in a fast move,
    here at 8 ms with an oscillation of every joint's motion at a third of the sample rate): the
    payload's levers explain every sample, so the residuals of the sample's own deviations are noise.
    Each deviation's median (deviation.filter 1) takes each joint from another of three samples, which
    no task force explains: residuals of the size of the sample-to-sample changes. The channels'
    median (2) leaves them noise."""
    from test_force_mode import G, payload_levers
    h, n = 0.008, 120
    t = h * np.arange(n)
    base = np.array([0.0, 0.3, 0.5, 0.2, -0.9, 0.0])
    w = np.array([1.0, 1.3, 2.0, 1.1, 0.9, 3.0]) * 2 * np.pi / (3 * h)        # a third of the sample rate
    amp = 0.002 * np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    q = base + 0.8 * np.sin(np.outer(t, [4.0, 3.0, 5.0, 2.0, 3.0, 6.0])) * 0.1 + amp * np.sin(np.outer(t, w))
    qd = 0.08 * np.array([4.0, 3.0, 5.0, 2.0, 3.0, 6.0]) * np.cos(np.outer(t, [4.0, 3.0, 5.0, 2.0, 3.0, 6.0])) \
        + amp * w * np.cos(np.outer(t, w))
    qdd = -0.08 * np.array([16.0, 9.0, 25.0, 4.0, 9.0, 36.0]) * np.sin(np.outer(t, [4.0, 3.0, 5.0, 2.0, 3.0, 6.0])) \
        - amp * w ** 2 * np.sin(np.outer(t, w))
    dev = 2.0 * G * payload_levers(VP6242, q, qd, qdd)
    params = {"window": 20, "lever.mode": 2, "lever.min": 0.02, "force.mode": 1, "velocity.source": 1}
    residual = {f: run_detector(detector_fmu, q, dev, parameters={**params, "deviation.filter": f}, qd=qd, qdd=qdd,
                                outputs=("scaled",)).joints("joint[k].scaled")[5:] for f in (0, 1, 2)}
    change = np.abs(np.diff(dev, axis=0)).max()
    assert np.abs(residual[0]).max() < 1e-9 * np.abs(dev).max()          # the levers explain every sample
    assert np.abs(residual[2]).max() < 1e-9 * np.abs(dev).max()          # and their median stays so
    assert np.abs(residual[1]).max() > 0.01 * change > 1.0               # the deviations' median does not (N m)


def test_a_reference_taught_with_the_channels_median_holds_the_samples_and_reads_back_the_same(detector_fmu, tmp_path):
    """deviation.filter 2 teaches a reference of the deviations and q as given (the channels are
    filtered in the detector), and that file read back gives the taught run's costs: the reference's
    channels get the same median from its first sample on."""
    from harness.detect.reference import read_reference
    q_ref, dev_ref = task_cycle(120, 1.0, seed=7)
    dev_ref[40, 2] += 60.0                                           # a glitch in the taught run
    q_run, dev_run = task_cycle(60, 1.1, seed=8)
    out_file = tmp_path / "taught.csv"
    params = {"window": 15, "lever.mode": 2, "lever.min": 0.02, "deviation.filter": 2}
    teach = np.r_[np.ones(len(q_ref), bool), np.zeros(len(q_run), bool)]
    taught = run_detector(detector_fmu, np.vstack([q_ref, q_run]), np.vstack([dev_ref, dev_run]), teach=teach,
                          parameters={**params, "referenceOutputFile": str(out_file)}, outputs=("cost",))
    q_file, dev_file = read_reference(out_file)[:2]
    np.testing.assert_array_equal(q_file, q_ref)
    np.testing.assert_array_equal(dev_file, dev_ref)
    read_back = run_detector(detector_fmu, q_run, dev_run, parameters={**params, "referenceFile": str(out_file)},
                             outputs=("cost",))
    # from the window's first sample whose live median holds no sample from before the run (the taught
    # run's last two are in the taught detector's)
    later = np.flatnonzero(read_back["ready"].astype(bool))
    later = later[later >= 15 + 2]
    np.testing.assert_array_equal(read_back.joints("joint[k].cost")[later],
                                  taught.joints("joint[k].cost")[len(q_ref) + later])
    np.testing.assert_array_equal(read_back["force.cost"][later], taught["force.cost"][len(q_ref) + later])
