"""force.mode 1 (payload): levers J_v,k(q)^T (g - a_c) / |g| for a carried payload, a_c the TCP
point's acceleration. The C core and the numpy twin against pinocchio's frame acceleration, the
estimate of qd, qdd from q against analytic derivatives, the FMU against its twin step by step, FMU
state mid-run, and the robot FMU carrying a payload the nominal model lacks: deviation / lever stays
the payload's weight through fast moves in force.mode 1, and does not in force.mode 0."""
import re

import numpy as np
import pinocchio as pin
import pytest

from harness.fmi.detector_settings import DetectorSettings
from conftest import ARMS, UR5, VP6242, pinocchio_model
from harness.detect import core
from harness.detect.matching import mdtw_matrix
from harness.detect.motion import MotionFilter, payload_levers, tcp_acceleration
from harness.model.dh import DhChain

G = 9.81


def pinocchio_payload_levers(chain, q, qd, qdd, down, gravity):
    """J_v(q)^T (g - a_c) / |g| and a_c, with J and the classical acceleration of the TCP frame's
    origin from pinocchio (LOCAL_WORLD_ALIGNED: base-frame vectors)."""
    model, fid = pinocchio_model(chain)
    data = model.createData()
    pin.forwardKinematics(model, data, q, qd, qdd)
    pin.updateFramePlacements(model, data)
    a_c = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    g = np.asarray(down, float) / np.linalg.norm(down)
    return J.T @ (g - a_c / gravity), a_c


# VP-6242 and UR5 with a tool point offset in the last frame (a payload's centre of mass), and every
# arm of the lever tests (Panda modified DH with a tilted tool, SCARA with a prismatic joint, random arms).
OFFSET_TOOL = (0.03, -0.02, 0.11, 0.2, -0.3, 0.5)
CHAINS = [DhChain(a=c.a, alpha=c.alpha, d=c.d, offset=c.offset, joint_type=c.joint_type, convention=c.convention,
                  tool=OFFSET_TOOL, name=f"{c.name}-tool") for c in (VP6242, UR5)] + ARMS


@pytest.mark.parametrize("chain", CHAINS, ids=lambda c: c.name)
def test_payload_levers_and_tcp_acceleration_match_pinocchio(chain):
    rng = np.random.default_rng(chain.n_joints)
    down = (0.1, -0.2, -1.0) if chain.name == "ur5-tool" else (0.0, 0.0, -1.0)
    for _ in range(4):
        q, qd, qdd = rng.uniform(-2, 2, chain.n_joints), rng.uniform(-3, 3, chain.n_joints), rng.uniform(-20, 20, chain.n_joints)
        want, a_want = pinocchio_payload_levers(chain, q, qd, qdd, down, G)
        lever, a_c = core.payload_levers(chain, q, qd, qdd, down, G)
        np.testing.assert_allclose(a_c, a_want, atol=1e-9)
        np.testing.assert_allclose(lever, want, atol=1e-9)
        np.testing.assert_allclose(tcp_acceleration(chain, q, qd, qdd), a_want, atol=1e-9)
        np.testing.assert_allclose(payload_levers(chain, q, qd, qdd, down, G), want, atol=1e-9)


def test_payload_levers_at_rest_are_the_fixed_direction_levers():
    rng = np.random.default_rng(3)
    q = rng.uniform(-2, 2, (5, 6))
    zeros = np.zeros_like(q)
    lever, a_c = core.payload_levers(VP6242, q, zeros, zeros)
    np.testing.assert_array_equal(a_c, 0.0)
    np.testing.assert_allclose(np.abs(lever), core.lever_lengths(VP6242, q), atol=1e-15)


def smooth_motion(h, n=400):
    """A smooth motion with analytic derivatives: sines of different frequencies per joint."""
    t = h * np.arange(1, n + 1)
    w = np.array([1.0, 2.0, 3.0, 4.5, 6.0, 7.5])
    q = 0.5 * np.sin(np.outer(t, w))
    return q, 0.5 * w * np.cos(np.outer(t, w)), -0.5 * w ** 2 * np.sin(np.outer(t, w))


@pytest.mark.parametrize("window", [3, 5, 9])
def test_motion_filter_follows_analytic_derivatives(window):
    """Quadratic motion: exact (to rounding) once the window is full. A smooth motion: qdd within
    the lag bound of the window, jerk x (N - 1) / 2 samples (for a cubic it is exactly that), qd
    within jerk x ((N - 1) / 2 samples)^2 (for a cubic N = 3: a third of it), 20 % added for the
    higher derivatives. The C filter and the twin give the same estimates."""
    h = 0.008
    t = h * np.arange(1, 41)[:, None]
    quad = 0.3 + 0.7 * t - 2.5 * t ** 2 * np.ones((1, 2))
    qd, qdd = core.motion_filter(quad, window, h)
    np.testing.assert_allclose(qd[window:], 0.7 - 5.0 * t[window:] * np.ones((1, 2)), atol=1e-9)
    np.testing.assert_allclose(qdd[window:], -5.0, atol=1e-7)

    q, qd_true, qdd_true = smooth_motion(h)
    qd, qdd = core.motion_filter(q, window, h)
    jerk = 0.5 * np.array([1.0, 2.0, 3.0, 4.5, 6.0, 7.5]) ** 3           # the largest |d3q/dt3| per joint
    lag = (window - 1) / 2 * h
    settled = slice(window, None)
    assert np.all(np.abs(qdd - qdd_true)[settled] <= 1.2 * jerk * lag + 1e-6)
    assert np.all(np.abs(qd - qd_true)[settled] <= 1.2 * jerk * lag * lag + 1e-9)
    twin_qd, twin_qdd = MotionFilter(6, window, h).run(q)
    np.testing.assert_allclose(twin_qd, qd, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(twin_qdd, qdd, rtol=1e-9, atol=1e-7)


# ---------------------------------------------------------------- the FMU in force.mode 1

def payload_cycle(n=240, seed=0, h=0.008, mass=2.0):
    """A smooth VP-6242 motion, its analytic qd and qdd, and the deviations of a payload of mass
    picked at a third and released at two thirds of it: m |g| times the payload's levers."""
    rng = np.random.default_rng(seed)
    t = h * np.arange(1, n + 1)
    w = 2 * np.pi / (n * h)
    amp = np.array([0.8, 0.4, -0.5, 0.2, 0.5, 0.3])
    base = np.array([0.0, 0.3, 0.5, 0.2, -0.9, 0.0])
    q = base + amp * np.sin(np.outer(w * t, [1, 1, 2, 1, 1, 3]))
    qd = amp * np.array([1, 1, 2, 1, 1, 3]) * w * np.cos(np.outer(w * t, [1, 1, 2, 1, 1, 3]))
    qdd = -amp * (np.array([1, 1, 2, 1, 1, 3]) * w) ** 2 * np.sin(np.outer(w * t, [1, 1, 2, 1, 1, 3]))
    m = np.where((t > t[-1] / 3) & (t < 2 * t[-1] / 3), mass, 0.0)
    dev = m[:, None] * G * payload_levers(VP6242, q, qd, qdd)
    return q, qd, qdd, dev + 0.02 * rng.normal(size=dev.shape)


def mode1_params(ref_path=None, source=0, window=3):
    params = {"window": 30, "lever.min": 0.01, "force.mode": 1, "velocity.source": source, "velocity.window": window}
    if ref_path is not None:
        params["referenceFile"] = str(ref_path)
    return params


@pytest.mark.parametrize("source,lever_mode", [(0, 2), (1, 1)])
def test_fmu_equals_numpy_twin_step_by_step_in_force_mode_1(detector_fmu, tmp_path, source, lever_mode):
    from harness.detect.reference import read_reference, write_reference
    from harness.detect.twin import Detector, run_detector
    q, qd, qdd, dev = payload_cycle(n=150, seed=1)
    ref_path = write_reference(tmp_path / "ref.csv", q, dev)
    q2, qd2, qdd2, dev2 = payload_cycle(n=90, seed=2)
    params = {**mode1_params(ref_path, source, 5), "lever.mode": lever_mode}
    out = run_detector(detector_fmu, q2, dev2, parameters=params, qd=qd2, qdd=qdd2,
                       outputs=("lever", "scaled", "cost", "matchStart", "matchEnd"))
    twin = Detector(DetectorSettings.for_chain(VP6242).with_params(params))
    twin.set_reference(*read_reference(ref_path))
    for s in range(len(q2)):
        r = twin.step(q2[s], dev2[s], qd2[s], qdd2[s])
        np.testing.assert_allclose(out.joints("joint[k].lever")[s, :6], r.lever, atol=1e-9)
        np.testing.assert_allclose(out.joints("joint[k].scaled")[s, :6], r.scaled, rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(out.joints("joint[k].cost")[s, :6], r.cost, rtol=1e-6, atol=1e-7)
        for k in np.flatnonzero(out.joints("joint[k].matchEnd")[s, :6] != r.match_end):
            # levers differing in the last bits may pick another of two paths as cheap: the FMU's must be
            last_row = mdtw_matrix(np.array(twin._scaled)[:, k], twin.reference_scaled[:, k])[-1]
            assert last_row[out.joints("joint[k].matchEnd")[s, k]] == pytest.approx(r.cost[k], rel=1e-6, abs=1e-7)
        if lever_mode == 2 and r.ready:
            assert out["force.cost"][s] == pytest.approx(r.force_match.cost, rel=1e-6, abs=1e-7)


@pytest.mark.parametrize("median", [0, 1])
def test_a_reference_taught_in_force_mode_1_is_the_one_read_back_from_its_file(detector_fmu, tmp_path, median):
    """The reference's qd, qdd are estimated from its q however velocity.source is set (its file
    holds no qd, qdd), so teaching and reading its file give the same matches, bit for bit; with the
    median of three (deviation.filter 1) the file holds the q its levers were taken at (the sample
    before's), and the motion filters estimate from those."""
    from harness.detect.twin import run_detector
    q, qd, qdd, dev = payload_cycle(seed=3)
    n_teach = 200
    teach = np.arange(len(q)) < n_teach
    out_file = tmp_path / "taught.csv"
    taught = run_detector(detector_fmu, q, dev, teach=teach, qd=qd, qdd=qdd,
                          parameters={**mode1_params(source=1), "referenceOutputFile": str(out_file),
                                      "deviation.filter": median})
    # read back, the detector's live samples go on from the taught ones (the filter and the delay are full)
    loaded = run_detector(detector_fmu, q[n_teach - 2:], dev[n_teach - 2:], qd=qd[n_teach - 2:], qdd=qdd[n_teach - 2:],
                          parameters={**mode1_params(out_file, source=1), "deviation.filter": median})
    loaded = loaded.rows(np.arange(2, loaded.n_samples))
    np.testing.assert_array_equal(taught.joints("joint[k].lever")[n_teach:], loaded.joints("joint[k].lever"))
    np.testing.assert_array_equal(taught.joints("joint[k].cost")[-1], loaded.joints("joint[k].cost")[-1])
    np.testing.assert_array_equal(taught.joints("joint[k].matchStart")[-1], loaded.joints("joint[k].matchStart")[-1])
    assert loaded["ready"][-1]


def test_force_mode_1_state_rolls_back_bit_identically(detector_fmu):
    from harness.fmi.driver import Fmu
    q, qd, qdd, dev = payload_cycle(n=200, seed=5)
    names = [f"joint[{k}].{o}" for o in ("cost", "lever", "scaled", "matchEnd") for k in range(1, 7)] + ["ready"]

    def steps(fmu, span):
        rows = []
        for s in span:
            fmu.set({**{f"joint[{k + 1}].q": q[s, k] for k in range(6)}, **{f"joint[{k + 1}].tau": dev[s, k] for k in range(6)},
                     "teach": bool(s < 120)})
            fmu.do_step(0.008)
            rows.append(fmu.get(names))
        return rows

    with Fmu(detector_fmu, start_values={**mode1_params(window=7), "nJoints": 6}) as fmu:
        steps(fmu, range(0, 150))                   # taught, the window half full, the filters mid-history
        state = fmu.slave.getFMUstate()
        blob = fmu.slave.serializeFMUstate(state)
        first = steps(fmu, range(150, 200))
        fmu.slave.setFMUstate(state)
        again = steps(fmu, range(150, 200))
        fmu.slave.freeFMUstate(state)
    with Fmu(detector_fmu, start_values={**mode1_params(window=7), "nJoints": 6}) as other:
        restored = other.slave.deSerializeFMUstate(blob)
        other.slave.setFMUstate(restored)
        other.slave.freeFMUstate(restored)
        moved = steps(other, range(150, 200))
    assert first == again == moved and first[-1]["ready"]
    assert first[0]["joint[2].lever"] != 0.0


@pytest.mark.parametrize("params,message", [
    ({"force.mode": 2}, "force.mode = 2"),
    ({"force.mode": 1, "force.frame": 1}, "needs force.frame = 0"),
    ({"force.mode": 1, "velocity.window": 2}, "velocity.window = 2"),
    ({"force.mode": 1, "velocity.source": 3}, "velocity.source = 3"),
    ({"force.mode": 1, "force.gravity": 0.0}, "force.gravity = 0"),
    ({"force.mode": 1, "velocity.sampleTime": -1.0}, "velocity.sampleTime = -1"),
])
def test_bad_force_mode_parameters_are_errors_at_initialization(detector_fmu, params, message):
    from harness.fmi.driver import Fmu, FmuError
    with pytest.raises(FmuError) as caught:
        with Fmu(detector_fmu, start_values=params) as fmu:
            fmu.do_step(0.008)
    assert message in str(caught.value)


def test_a_step_of_another_size_than_the_sample_time_warns_once(detector_fmu):
    from harness.detect.twin import run_detector
    q, qd, qdd, dev = payload_cycle(n=20)
    out = run_detector(detector_fmu, q, dev, parameters=mode1_params(), step_size=0.004)
    warned = [str(m) for m in out.messages if "velocity.sampleTime" in str(m)]
    assert len(warned) == 1 and "0.004" in warned[0]
    # qd, qdd given as inputs (velocity.source 1): no estimate from q assumes the steps
    out = run_detector(detector_fmu, q, dev, qd=qd, qdd=qdd, parameters={**mode1_params(), "velocity.source": 1},
                       step_size=0.004)
    assert not [m for m in out.messages if "velocity.sampleTime" in str(m)]


# ---------------------------------------------------------------- the robot FMU carrying a payload

@pytest.fixture(scope="module")
def carrying(tmp_path_factory):
    """The built-in load-manipulation cell (VP-6242, 2 kg at 5 cm from the flange, the detector's
    tool point at its centre of mass) at twice its speed (0.4 s moves), without noise, the nominal
    model lacking the payload: the detector in force.mode 0, and 1 with qd, qdd estimated or from
    the robot, without and (force.mode 1) with the median of three. Returns {name: (|F| / m|g| - 1,
    |deviation| / lever / m|g| - 1 where lever > 0.15 m)} over the samples carrying the payload
    while the program moves."""
    from harness.commission.cell import make_cell
    from harness.commission.scenario import load_scenario
    from harness.sim.cosim import cosimulate
    from harness.tasks.load_manipulation import load_manipulation
    scenario = load_scenario("load-manipulation")
    cell = make_cell(scenario, tmp_path_factory.mktemp("cell"))
    program = load_manipulation(scenario.pick, scenario.targets[:2], scenario.step, move_time=0.4, dwell=0.16)
    carried = program.events["payload.attached"] & (np.linalg.norm(program.qd, axis=1) > 0.05)
    weight = scenario.payload_mass * G
    runs = {}
    for name, extra in {"fixed": {"force.mode": 0, "deviation.filter": 0},
                        "estimated": {"force.mode": 1, "velocity.source": 0, "deviation.filter": 0},
                        "inputs": {"force.mode": 1, "velocity.source": 1, "deviation.filter": 0},
                        "inputs, median": {"force.mode": 1, "velocity.source": 1, "deviation.filter": 1},
                        "estimated, median": {"force.mode": 1, "velocity.source": 0, "deviation.filter": 1}}.items():
        rec = cosimulate(cell.robot_fmu, cell.detector_fmu, program, {**cell.robot_params, "noise.torque": 0.0},
                         cell.detector.with_params({"lever.mode": 2, "velocity.sampleTime": scenario.step,
                                                    **extra}).to_params())
        force = np.abs(rec["force.estimate"][carried]) / weight - 1
        levered = carried[:, None] & (rec.joints("joint[k].lever") > 0.15)
        joints = np.abs(rec.joints("joint[k].deviation")[levered]) / rec.joints("joint[k].lever")[levered] / weight - 1
        runs[name] = (np.abs(force), np.abs(joints))
    return runs


def test_deviation_over_payload_lever_stays_the_payload_weight_through_fast_moves(carrying):
    """Measured with the robot's qd, qdd (velocity.source 1): within 1 % (the task force), 2 % (a
    joint); asserted within 3 %. Estimated from q at 8 ms (velocity.source 0): median 3 %, 95 % of
    samples within 17 %, at worst 40 % where the servo's acceleration jumps within one 8 ms step,
    which no estimate from 8 ms samples can follow. The paper's fixed direction (force.mode 0): the
    payload's inertia makes deviation / lever up to twice its weight (median 48 % off)."""
    force, joints = carrying["inputs"]
    assert force.max() <= 0.03 and joints.max() <= 0.03 and joints.size > 100
    force, joints = carrying["estimated"]
    assert np.median(force) <= 0.06 and np.percentile(force, 95) <= 0.25
    force, joints = carrying["fixed"]
    assert np.median(force) >= 0.3 and force.max() >= 0.6 and np.percentile(joints, 95) >= 0.6


def test_the_median_of_three_keeps_the_payload_weight_its_levers_belonging_to_its_instant(carrying):
    """deviation.filter 1 passes a smooth deviation one sample late; its levers are those of the same
    instant (the sample before's q, qd, qdd), so deviation / lever stays the payload's weight as without
    the filter. Measured with the robot's qd, qdd: within 1 % (the task force), 2 % (a joint); levers
    of the newest sample's motion against the filter's output were up to 34 % off."""
    force, joints = carrying["inputs, median"]
    assert force.max() <= 0.03 and joints.max() <= 0.03 and joints.size > 100
    unfiltered, _ = carrying["estimated"]
    force, joints = carrying["estimated, median"]
    assert np.median(force) <= 0.06 and np.percentile(force, 95) <= max(0.25, 1.1 * np.percentile(unfiltered, 95))


# ---------------------------------------------------------------- scenarios

def test_scenario_force_mode_payload_sets_the_detector_and_is_refused_in_the_tool_frame():
    from harness.commission.cell import detector_settings
    from harness.commission.robot_table import scenario_robot
    from harness.commission.scenario import BUILT_IN, ScenarioError, parse_scenario

    def settings_of(text):
        s = parse_scenario(text)
        return detector_settings(s, scenario_robot(s))
    text = re.sub(r"(?m)^force_mode = .*$", "", (BUILT_IN / "load-manipulation.toml").read_text())
    default = settings_of(text)      # a load's weight: the payload's levers by default
    fixed = settings_of(text.replace("[detector]\n", '[detector]\nforce_mode = "fixed"\n', 1))
    assert fixed.force_mode == "fixed" and fixed.velocity_source == "estimate"    # the FMU's default: unused
    payload = settings_of(text.replace("[detector]\n", '[detector]\nforce_mode = "payload"\n', 1))
    assert default == payload
    # a force that is not the weight (another direction, the tool frame) keeps the paper's fixed direction
    sideways = parse_scenario(re.sub(r"(?m)^force = \[0\.0, 0\.0, -1\.0\]", "force = [1.0, 0.0, -1.0]", text))
    assert sideways.detector["force"] == [1.0, 0.0, -1.0]
    assert detector_settings(sideways, scenario_robot(sideways)).force_mode == "fixed"
    assert settings_of((BUILT_IN / "snap-fit.toml").read_text()).force_mode == "fixed"
    assert settings_of((BUILT_IN / "load-manipulation.toml").read_text()) == payload
    assert (payload.force_mode, payload.velocity_source, payload.velocity_sample_time) == ("payload", "inputs", 0.008)
    snap = (BUILT_IN / "snap-fit.toml").read_text().replace("[detector]\n", '[detector]\nforce_mode = "payload"\n', 1)
    with pytest.raises(ScenarioError, match=r"line \d+.*force_mode.*needs force_frame = \"base\""):
        parse_scenario(snap, "snap.toml")
    with pytest.raises(ScenarioError, match="force_mode"):
        parse_scenario(text.replace("[detector]\n", '[detector]\nforce_mode = "inertial"\n', 1), "bad.toml")
