"""Extreme values through fmpy: derived values that overflow are refused like non-finite inputs, force
directions of any magnitude give the same levers, and a diverging robot is stopped in the step where
it diverges."""
import math
import re

import numpy as np
import pytest

from harness.detect.twin import run_detector
from harness.fmi.driver import Fmu, FmuError, run_fmu
from harness.detect.reference import read_reference, write_reference
from conftest import VP6242, pinocchio_levers, pinocchio_signed_levers
from test_detector_fmu import vp6242_cycle

JOINTS = range(1, 7)


def sample(q, dev, teach=False):
    return {**{f"joint[{k}].q": q[k - 1] for k in JOINTS}, **{f"joint[{k}].tau": dev[k - 1] for k in JOINTS},
            **{f"joint[{k}].tauNominal": 0.0 for k in JOINTS}, "teach": teach}


DETECTOR_OUTPUTS = [f"joint[{k}].{name}" for k in JOINTS for name in ("lever", "deviation", "scaled", "cost", "rawCost")]


# ------------------------------------------------------------------ derived values out of range

def test_overflowing_deviation_never_enters_the_taught_reference(detector_fmu, tmp_path):
    q, dev = vp6242_cycle(n=60)
    written = tmp_path / "taught.csv"
    with Fmu(detector_fmu, start_values={"window": 10, "referenceOutputFile": str(written)}) as fmu:
        for s in range(40):
            fmu.set(sample(q[s], dev[s], teach=True))
            if s == 20:                                   # 1e308 - (-1e308) overflows to inf
                fmu.set({"joint[3].tau": 1e308, "joint[3].tauNominal": -1e308})
            fmu.do_step(0.008)
        assert fmu.get(["rejectedSamples", "referenceLength"]) == {"rejectedSamples": 1, "referenceLength": 39}
        assert any("t = 0.16: joint[3].deviation = inf (tau - tauNominal) is not finite; sample rejected (1 so far)"
                   in w for w in fmu.warnings())
        fmu.set(sample(q[40], dev[40]))
        fmu.do_step(0.008)                                # teach ends: the reference is written
    ref_q, ref_dev = read_reference(written)
    assert ref_q.shape == (39, 6) and np.all(np.isfinite(ref_dev))
    np.testing.assert_array_equal(ref_dev, np.delete(dev[:40], 20, axis=0))
    with Fmu(detector_fmu, start_values={"window": 10, "referenceFile": str(written)}) as again:
        assert again.get(["referenceLength"]) == {"referenceLength": 39}       # and it reads back


@pytest.mark.parametrize("change,message", [
    # joint 1 of the VP-6242 has no lever under gravity: the floor 1e-12 makes 1e299 / 1e-12 overflow
    ({"joint[1].tau": 1e299}, "joint[1].scaled = inf (the deviation as lever.mode matches it) is not finite"),
    ({"joint[1].tau": 1e295}, "joint[1].scaled = 1e+307 (the deviation as lever.mode matches it) exceeds 1e+300"),
    # finite, but a matching cost over the window could overflow
    ({"joint[2].tau": 1e305}, "joint[2].deviation = 1e+305 (tau - tauNominal) exceeds 1e+300"),
])
def test_out_of_range_derived_values_are_rejected_in_monitoring(detector_fmu, change, message):
    q, dev = vp6242_cycle(n=80)
    with Fmu(detector_fmu, start_values={"window": 10, "lever.min": 1e-12}) as fmu:
        for s in range(60):
            fmu.set(sample(q[s], dev[s], teach=s < 40))
            fmu.do_step(0.008)
        before = fmu.get(DETECTOR_OUTPUTS + ["windowFill", "referenceLength"])
        fmu.set({**sample(q[60], dev[60]), **change})
        fmu.do_step(0.008)
        assert any(message in w and "sample rejected (1 so far)" in w for w in fmu.warnings()), fmu.warnings()
        after = fmu.get(DETECTOR_OUTPUTS + ["windowFill", "referenceLength", "rejectedSamples"])
        assert after.pop("rejectedSamples") == 1
        assert after == before                            # outputs and window as they were
        assert before["windowFill"] == 10 and before["joint[2].cost"] > 0       # a full window, matched
        fmu.set(sample(q[61], dev[61]))
        fmu.do_step(0.008)                                # and it goes on
        going_on = fmu.get(["joint[2].cost", "rejectedSamples"])
        assert going_on["rejectedSamples"] == 1 and going_on["joint[2].cost"] != before["joint[2].cost"]


def test_a_task_force_beyond_the_limit_is_rejected_in_residual_mode(detector_fmu):
    """lever.mode 2 matches the task force F = sum s d / sum s^2 as a channel of its own. Deviations
    along levers shorter than 1 m make F larger than any of them: one each within 1e300 can give an F
    beyond it, which is refused like a deviation beyond it (the force channel's cost overflowed)."""
    q, dev = vp6242_cycle(n=80)
    with Fmu(detector_fmu, start_values={"window": 10, "lever.mode": 2}) as fmu:
        for s in range(60):
            fmu.set(sample(q[s], dev[s], teach=s < 40))
            fmu.do_step(0.008)
        before = fmu.get(DETECTOR_OUTPUTS + ["force.cost", "force.estimate", "windowFill"])
        levers = pinocchio_signed_levers(VP6242, q[60], (0.0, 0.0, -1.0), 0)
        assert np.max(np.abs(levers)) < 0.9
        force = 0.99e300 / np.max(np.abs(levers))            # every deviation within 1e300, F beyond it
        fmu.set(sample(q[60], force * levers))
        fmu.do_step(0.008)
        assert any(re.search(r"force\.estimate = [0-9.]+e\+300 \(the task force that best explains the "
                             r"deviations\) exceeds 1e\+300.*sample rejected \(1 so far\)", w)
                   for w in fmu.warnings()), fmu.warnings()
        assert fmu.get(DETECTOR_OUTPUTS + ["force.cost", "force.estimate", "windowFill"]) == before
        assert before["windowFill"] == 10 and before["force.cost"] > 0


def test_a_lever_that_is_not_finite_is_rejected(detector_fmu):
    # A prismatic joint along z0 at d + q = 1.7e308 + 1.7e308: the TCP position, and so the lever of
    # the revolute joint after it, is not finite.
    arm = {"nJoints": 2, "joint[1].type": 1, "joint[1].d": 1.7e308, "joint[1].a": 0.0, "joint[1].alpha": 0.0,
           "joint[1].offset": 0.0, "joint[2].a": 0.3, "joint[2].alpha": 0.0, "joint[2].d": 0.0,
           "joint[2].offset": 0.0, "force.x": 1.0, "force.z": 0.0}
    with Fmu(detector_fmu, start_values=arm) as fmu:
        fmu.set({"joint[1].q": 0.1, "joint[2].q": 0.2, "joint[1].tau": 1.0, "teach": True})
        fmu.do_step(0.008)
        good = fmu.get(["joint[2].lever", "referenceLength"])
        assert good["referenceLength"] == 1 and math.isfinite(good["joint[2].lever"])
        fmu.set({"joint[1].q": 1.7e308})
        fmu.do_step(0.008)
        assert fmu.get(["joint[2].lever", "referenceLength", "rejectedSamples"]) == {**good, "rejectedSamples": 1}
        assert any("joint[2].lever = nan (the lever length at q) is not finite" in w for w in fmu.warnings())


def test_non_finite_inputs_at_initialization_give_no_non_finite_outputs(detector_fmu):
    with Fmu(detector_fmu, start_values={"joint[4].q": float("nan")}) as fmu:
        outputs = fmu.get(DETECTOR_OUTPUTS)
        assert all(math.isfinite(value) for value in outputs.values()), outputs
        assert any("at initialization: joint[4].q is not finite; sample rejected" in w for w in fmu.warnings())
        assert fmu.get(["rejectedSamples"]) == {"rejectedSamples": 0}


def test_a_reference_file_whose_scaled_values_overflow_is_an_error(detector_fmu, tmp_path):
    q, dev = vp6242_cycle(n=30)
    dev[12, 4] = 1e305
    path = write_reference(tmp_path / "huge.csv", q, dev)
    with pytest.raises(FmuError, match=r"referenceFile '.*huge.csv', sample 13 of 30: joint\[5\].deviation = 1e\+305 "
                                       r"\(column deviation5\) exceeds 1e\+300"):
        Fmu(detector_fmu, start_values={"window": 10, "referenceFile": str(path)})


# ------------------------------------------------------------------ force directions of any magnitude

@pytest.mark.parametrize("frame", [0, 1])
def test_levers_do_not_depend_on_the_magnitude_of_the_force_direction(detector_fmu, frame):
    q = np.random.default_rng(5).uniform(-math.pi, math.pi, (12, 6))
    expected = np.array([pinocchio_levers(VP6242, qk, (0, 0, -1), frame) for qk in q])
    levers = {}
    for z in (-1e200, -1.0, -1e-300):
        params = {**VP6242.detector_parameters(), "force.x": 0.0, "force.y": 0.0, "force.z": z, "force.frame": frame}
        levers[z] = run_detector(detector_fmu, q, np.zeros_like(q), parameters=params).joints("joint[k].lever")
        np.testing.assert_allclose(levers[z], expected, rtol=1e-12, atol=1e-12, err_msg=f"force.z = {z}")
    # a power-of-two scaling is exact: (0, 0, z) normalizes to (0, 0, -1) bit for bit
    np.testing.assert_array_equal(levers[-1e200], levers[-1.0])
    np.testing.assert_array_equal(levers[-1e-300], levers[-1.0])


def test_a_skewed_direction_at_extreme_magnitudes_gives_the_same_levers(detector_fmu):
    q = np.random.default_rng(6).uniform(-math.pi, math.pi, (12, 6))
    direction = np.array([1.0, 2.0, -0.5])
    expected = np.array([pinocchio_levers(VP6242, qk, direction, 0) for qk in q])
    for scale in (1e300, 1.0, 1e-305):
        f = direction * scale
        params = {**VP6242.detector_parameters(), "force.x": f[0], "force.y": f[1], "force.z": f[2]}
        lever = run_detector(detector_fmu, q, np.zeros_like(q), parameters=params).joints("joint[k].lever")
        np.testing.assert_allclose(lever, expected, rtol=1e-12, atol=1e-12, err_msg=f"scale {scale}")


@pytest.mark.parametrize("force", [(0.0, 0.0, -1e-320), (5e-324, -1e-310, 0.0)])
def test_a_subnormal_force_direction_is_an_error(detector_fmu, force):
    params = {"force.x": force[0], "force.y": force[1], "force.z": force[2]}
    with pytest.raises(FmuError, match=r"force.x/y/z = \(.*\): the contact-force direction is too small to normalize"):
        Fmu(detector_fmu, start_values=params)


def test_robot_joint_axes_of_any_magnitude(robot_fmu_path):
    inputs = {"joint[2].qRef": np.linspace(0, 0.3, 20)}
    plain = run_fmu(robot_fmu_path, inputs, ["joint[2].q", "joint[3].tau", "tcp.x"])
    for scale in (1e300, 1e-300):
        axis = {f"joint[{k}].axis.{c}": scale * v for k in JOINTS for c, v in zip("xyz", (0.0, 0.0, 1.0))}
        scaled = run_fmu(robot_fmu_path, inputs, ["joint[2].q", "joint[3].tau", "tcp.x"], start_values=axis)
        for name in ("joint[2].q", "joint[3].tau", "tcp.x"):
            np.testing.assert_array_equal(scaled[name], plain[name], err_msg=f"{name}, axes scaled by {scale}")
    with pytest.raises(FmuError, match=r"joint\[3\].axis = \(0, 9.99989e-321, 0\): too small to normalize"):
        Fmu(robot_fmu_path, start_values={"joint[3].axis.x": 0.0, "joint[3].axis.y": 1e-320, "joint[3].axis.z": 0.0})


# ------------------------------------------------------------------ a diverging robot

ROBOT_OUTPUTS = [f"joint[{k}].{name}" for k in JOINTS for name in ("q", "qd", "qdd", "tau", "current", "tauNominal")] + \
    [f"tcp.{c}" for c in ("x", "y", "z", "roll", "pitch", "yaw")]


def run_until_error(fmu, h, steps):
    """Steps until an FmuError; returns the outputs after every successful step and the error."""
    outputs = []
    for _s in range(steps):
        try:
            fmu.do_step(h)
        except FmuError as exc:
            return outputs, str(exc)
        outputs.append(fmu.get(ROBOT_OUTPUTS))
    return outputs, None


@pytest.mark.parametrize("gains", [{"joint[2].kd": 800.0}, {"joint[5].kd": 50.0}, {"joint[5].kp": 3e5},
                                   {"joint[2].kd": 500.0, "servo.mode": 0}, {"joint[2].kd": 450.0, "servo.mode": 0}])
def test_an_unstable_servo_is_an_error_in_the_step_where_it_diverges(robot_fmu_path, gains):
    # kd * stepSize beyond what the semi-implicit Euler step of the joint's inertia can damp: the
    # joint oscillates from one internal step to the next, growing.
    start = {**gains, "joint[2].qRef": 0.1, "joint[5].qRef": 0.1}      # held from the start
    with Fmu(robot_fmu_path, start_values=start) as fmu:
        outputs, error = run_until_error(fmu, 0.008, 300)
        failed_at = fmu.time
    assert error is not None
    for values in outputs:                                   # every fmi2OK step: finite and plausible
        assert all(math.isfinite(v) for v in values.values()), values
        assert max(abs(values[f"joint[{k}].qd"]) for k in JOINTS) <= 100.0
        assert max(abs(values[f"joint[{k}].q"]) for k in JOINTS) < math.pi
    assert len(outputs) < 20                                 # stopped early, not at the overflow
    diverged = float(error.split(" diverged at t = ")[1].split(" s:")[0])
    assert failed_at < diverged <= failed_at + 0.008 + 1e-12   # within the failing step
    assert f"t = {failed_at:g}: joint[" in error and "rad/s is beyond the limit of 1" in error
    assert "The servo is likely unstable, its gains too high for stepSize = 0.001 s" in error
    # the same internal steps taken one per communication step diverge at the same internal step
    with Fmu(robot_fmu_path, start_values=start) as fmu:
        fine, fine_error = run_until_error(fmu, 0.001, 3000)
    assert fine_error.split(":", 1)[1] == error.split(":", 1)[1]


def test_a_fast_commanded_motion_is_not_divergence(robot_fmu_path):
    # joint 6 commanded at 150 rad/s, beyond the 100 rad/s floor but within 10 times the command
    h, n = 0.008, 40
    t = np.arange(1, n + 1) * h
    speed = 150.0 * np.minimum(t / 0.1, 1.0)
    position = np.cumsum(speed) * h
    inputs = {"joint[6].qRef": position, "joint[6].qdRef": speed}
    out = run_fmu(robot_fmu_path, inputs, ["joint[6].qd"])
    assert np.all(np.isfinite(out["joint[6].qd"])) and np.max(np.abs(out["joint[6].qd"])) > 100.0


# ------------------------------------------------------------------ what a master sets when

def robot_program(n=60, h=0.008):
    t = np.arange(n) * h
    steps = {f"joint[{k}].qRef": 0.2 + 0.3 * np.sin(3 * t + k) for k in JOINTS}
    steps.update({f"joint[{k}].qdRef": 0.9 * np.cos(3 * t + k) for k in JOINTS})
    steps["payload.attached"] = t > 0.2
    steps["force.tool.z"] = np.where(t > 0.3, 12.0, 0.0)
    return [{name: (bool(v[s]) if v.dtype == bool else float(v[s])) for name, v in steps.items()} for s in range(n)]


def test_first_robot_step_does_not_depend_on_inputs_seen_at_initialization(robot_fmu_path):
    program = robot_program()
    runs = []
    for before_exit in (True, False):               # libcosim sets inputs only after initialization
        start = {"noise.torque": 0.05, "payload.mass": 2.0, **(program[0] if before_exit else {})}
        with Fmu(robot_fmu_path, start_values=start) as fmu:
            rows = []
            for inputs in program:
                fmu.set(inputs)
                fmu.do_step(0.008)
                rows.append(fmu.get(ROBOT_OUTPUTS))
            runs.append(rows)
    for s, (a, b) in enumerate(zip(*runs)):
        assert a == b, f"step {s}: {[n for n in a if a[n] != b[n]]}"


@pytest.mark.parametrize("link", [99, 7, -1])
def test_an_unknown_collision_link_is_a_warning_once_and_no_force(robot_fmu_path, link):
    program = robot_program(30)
    quiet, hit = [], []
    with Fmu(robot_fmu_path) as clean, Fmu(robot_fmu_path) as fmu:
        for s, inputs in enumerate(program):
            collision = {"collision.link": link if 5 <= s < 25 else 0, "collision.force.x": 80.0}
            clean.set(inputs)
            fmu.set({**inputs, **collision})               # accepted at set time, whatever the table
            clean.do_step(0.008)
            fmu.do_step(0.008)
            quiet.append(clean.get(ROBOT_OUTPUTS))
            hit.append(fmu.get(ROBOT_OUTPUTS))
        warnings = [w for w in fmu.warnings() if "collision.link" in w]
    assert warnings == [f"t = 0.04: collision.link = {link} is not a link (0..6); no collision force is applied "
                        "while it is set"]
    assert hit == quiet                                    # no force: the same motion, bit for bit
