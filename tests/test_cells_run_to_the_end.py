"""Ordinary cells run to the end: random place poses within the joint limits and random move and
dwell times, on every built-in robot, co-simulated with the default servo, finish without a
divergence, track their references, and give identical outputs when repeated. The decentralized
servo (servo.mode = 0), designed for the inertia of one pose, is shown to diverge on two of them."""
import numpy as np
import pytest

from harness import build_fmu, cosimulate, design_gains, load_manipulation, load_robot
from harness.fmi.driver import FmuError

ROBOTS = ["vp6242", "ur3", "ur5", "ur10", "panda", "ur5e", "ur16e"]


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmus")
    return build_fmu("RobotDynamics", out), build_fmu("KaMdtwDetector", out)


def random_cell(robot, rng):
    lo, hi = np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi)
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    pick = mid + 0.8 * half * rng.uniform(-1, 1, len(lo))
    places = mid + 0.8 * half * rng.uniform(-1, 1, (3, len(lo)))
    return load_manipulation(pick, places, step=float(rng.choice([0.008, 0.004])),
                             move_time=float(rng.uniform(0.5, 1.5)), dwell=float(rng.uniform(0.05, 0.3)))


def run(fmus, robot, program, **extra):
    gains, _ = design_gains(robot, step=0.001)
    params = robot.fmu_parameters(gains, **{"payload.mass": 2.0, "noise.torque": 0.05, "noise.seed": 3, **extra})
    return cosimulate(fmus[0], fmus[1], program, params, {"nJoints": robot.n_joints, "window": 20}, seed=3)


@pytest.mark.parametrize("name", ROBOTS)
def test_random_cells_run_to_the_end_and_repeat(fmus, name):
    robot = load_robot(name)
    rng = np.random.default_rng(ROBOTS.index(name))
    for _ in range(2):
        program = random_cell(robot, rng)
        first = run(fmus, robot, program)
        assert first.n_samples == len(program.t)
        for key in ("q", "tau", "tauNominal", "cost"):
            assert np.all(np.isfinite(first.joints(f"joint[k].{key}"))), key
        # an unmodelled 2 kg payload on moves over most of the joint range: tracked, if loosely on
        # light wrists (the payload is several times their inertia and not in the feedforward)
        assert np.max(np.abs(first.joints("joint[k].q") - program.q)) < 1.0
        again = run(fmus, robot, program)
        for key in ("q", "tau", "tauNominal", "cost"):
            np.testing.assert_array_equal(first.joints(f"joint[k].{key}"), again.joints(f"joint[k].{key}"))


def test_the_decentralized_servo_diverges_where_the_inertia_scaled_one_holds(fmus):
    # UR10, a pose sequence found by the random search above: the base joint's gains were designed
    # for the stretched arm's inertia (11.4 kg m^2); folded, the arm has 30 times less
    robot = load_robot("ur10")
    rng = np.random.default_rng(0)
    programs = [random_cell(robot, rng) for _ in range(8)]
    with pytest.raises(FmuError, match="diverged"):
        run(fmus, robot, programs[7], **{"servo.mode": 0})
    # lost, 2 rad off its reference, and then stopped by the speed limit: the base joint at 144 rad/s
    with pytest.raises(FmuError, match=r"joint\[1\] diverged at t = 5\.3"):
        run(fmus, robot, programs[3], **{"servo.mode": 0})
    for program in (programs[3], programs[7]):
        held = run(fmus, robot, program)
        assert np.max(np.abs(held.joints("joint[k].q") - program.q)) < 1.0
