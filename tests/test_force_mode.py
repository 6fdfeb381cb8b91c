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
from harness.detect import native_detector as core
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
    """Taught from the inputs qd, qdd (velocity.source 1), the reference's file carries them, so
    teaching and reading its file give the same matches, bit for bit; with the median of three
    (deviation.filter 1) the file holds the q, qd, qdd its levers were taken at (the sample before's)."""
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


@pytest.mark.parametrize("source", [0, 1])
def test_a_reference_taught_from_the_inputs_carries_their_qd_and_qdd(detector_fmu, tmp_path, source):
    """velocity.source 1: the taught file holds the inputs qd, qdd exactly and the teach samples'
    levers are the payload's at them (not at a lagging estimate); velocity.source 0: a file as before,
    without them, its levers at the estimate from q."""
    from harness.detect.reference import read_reference_samples
    from harness.detect.twin import run_detector
    q, qd, qdd, dev = payload_cycle(n=120, seed=7)
    out_file = tmp_path / "taught.csv"
    taught = run_detector(detector_fmu, q, dev, teach=np.ones(len(q), bool), qd=qd, qdd=qdd,
                          parameters={**mode1_params(source=source, window=5), "referenceOutputFile": str(out_file)})
    samples = read_reference_samples(out_file, 6)
    np.testing.assert_array_equal(samples.q, q)
    used_qd, used_qdd = (qd, qdd) if source == 1 else core.motion_filter(q, 5, 0.008)
    np.testing.assert_allclose(taught.joints("joint[k].lever"), np.abs(payload_levers(VP6242, q, used_qd, used_qdd)),
                               atol=1e-12)
    if source == 1:
        np.testing.assert_array_equal(samples.qd, qd)
        np.testing.assert_array_equal(samples.qdd, qdd)
    else:
        assert samples.qd is None and samples.qdd is None
        assert "qd1" not in out_file.read_text()


def test_the_reference_levers_take_its_files_qd_and_qdd(detector_fmu, tmp_path):
    """A reference file with qd, qdd: the FMU, CoreDetector and the numpy twin scale it at them where
    the detector takes the robot's motion (velocity.source 1), and at the estimate from q where it
    does not (0); the two differ, in a fast move, by the estimate's lag."""
    from harness.detect.reference import read_reference_samples, write_reference
    from harness.detect.twin import Detector, run_detector
    q, qd, qdd, dev = payload_cycle(n=150, seed=8)
    ref = write_reference(tmp_path / "ref.csv", q, dev, qd=qd, qdd=qdd)
    q2, qd2, qdd2, dev2 = payload_cycle(n=60, seed=9)
    costs = {}
    for source in (0, 1):
        params = {**mode1_params(ref, source, 5), "lever.mode": 2}
        out = run_detector(detector_fmu, q2, dev2, parameters=params, qd=qd2, qdd=qdd2, outputs=("cost",))
        settings = DetectorSettings.for_chain(VP6242).with_params(params)
        twin, c_core = Detector(settings), core.CoreDetector(settings)
        twin.set_reference(*read_reference_samples(ref))
        c_core.set_reference(*read_reference_samples(ref))
        for s in range(len(q2)):
            r, c = twin.step(q2[s], dev2[s], qd2[s], qdd2[s]), c_core.step(q2[s], dev2[s], qd2[s], qdd2[s])
        np.testing.assert_allclose(out.joints("joint[k].cost")[-1], r.cost, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(out.joints("joint[k].cost")[-1], c.cost, rtol=1e-12, atol=1e-12)
        costs[source] = out.joints("joint[k].cost")[-1]
    assert np.max(np.abs(costs[0] - costs[1])) > 1e-3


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
    ({"force.mode": 3}, "force.mode = 3"),
    ({"force.mode": 2, "force.frame": 1}, "force.mode = 2 (wrench) needs force.frame = 0"),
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
    from harness.commission.cell.cell_fmus import make_cell
    from harness.commission.cell.scenario import load_scenario
    from harness.sim.cosim import cosimulate
    from harness.tasks.load_manipulation import load_manipulation
    scenario = load_scenario("load-manipulation")
    cell = make_cell(scenario, tmp_path_factory.mktemp("cell"))
    program = load_manipulation(scenario.pick, scenario.targets[:2], scenario.step, move_time=0.4, dwell=0.16)
    carried = program.events["payload.attached"] & (np.linalg.norm(program.qd, axis=1) > 0.05)
    weight = scenario.payload_mass * G
    runs = {}
    # the detector's tool point at the DH table's TCP, 5 cm from the payload's centre of mass: the
    # payload's levers there, and its whole wrench's with the cell's stated payload
    from harness.commission.cell.robot_table import scenario_robot
    from harness.detect.cell_detector import payload_fields
    robot = scenario_robot(scenario)
    at_tcp = {f"tool.{a}": float(v) for a, v in zip(("x", "y", "z", "roll", "pitch", "yaw"), robot.dh.tool)}
    stated = DetectorSettings.for_chain(robot.dh).replace(**payload_fields(
        robot, robot.dh.tool, scenario.payload_mass, scenario.payload_com, scenario.payload_inertia)).to_params()
    stated = {name: value for name, value in stated.items() if name.startswith("payload.")}
    for name, extra in {"fixed": {"force.mode": 0, "deviation.filter": 0},
                        "estimated": {"force.mode": 1, "velocity.source": 0, "deviation.filter": 0},
                        "inputs": {"force.mode": 1, "velocity.source": 1, "deviation.filter": 0},
                        "inputs, median": {"force.mode": 1, "velocity.source": 1, "deviation.filter": 1},
                        "estimated, median": {"force.mode": 1, "velocity.source": 0, "deviation.filter": 1},
                        "payload at the tcp": {"force.mode": 1, "velocity.source": 1, "deviation.filter": 0, **at_tcp},
                        "wrench at the tcp": {"force.mode": 2, "velocity.source": 1, "deviation.filter": 0, **at_tcp,
                                              **stated}}.items():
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


def test_the_whole_wrench_explains_a_payload_whose_centre_of_mass_is_off_the_tool_point(carrying):
    """The detector's tool point on the TCP, the payload's centre of mass 5 cm beyond it: the
    payload's levers (force.mode 1) miss the moment of the offset weight and of the inertia (the
    task force a median 25 % off its weight, joints up to 50 %); its whole wrench's (force.mode 2)
    with the cell's stated payload explain the deviations to rounding (the nominal model is exact
    here, without noise), where force.mode 1 on the centre of mass leaves up to 2 % (the payload's
    rotational inertia)."""
    force, joints = carrying["wrench at the tcp"]
    assert force.max() <= 1e-6 and joints.max() <= 1e-6 and joints.size > 100
    force, joints = carrying["payload at the tcp"]
    assert np.median(force) >= 0.1 and joints.max() >= 0.3
    assert carrying["inputs"][1].max() >= 0.005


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
    from harness.commission.cell.cell_fmus import detector_settings
    from harness.commission.cell.robot_table import scenario_robot
    from harness.commission.cell.scenario import BUILT_IN, ScenarioError, parse_scenario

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



def test_scenario_force_mode_wrench_takes_the_cells_stated_payload(tmp_path):
    """force_mode = "wrench": the detector's payload is the cell's [task] payload in the detector's
    tool frame (the built-in cell's tool point is the payload's centre of mass: no offset; a tool
    point given at the flange leaves the centre of mass's 5 cm), its inertia as stated; the
    packaged FMU and the SSP carry them; a payload without mass and the tool frame are refused."""
    from harness.commission.cell.cell_fmus import detector_settings
    from harness.commission.steps.export import export_ssp, package
    from harness.commission.cell.robot_table import scenario_robot
    from harness.commission.cell.scenario import BUILT_IN, ScenarioError, parse_scenario
    text = (BUILT_IN / "load-manipulation.toml").read_text().replace('force_mode = "payload"', 'force_mode = "wrench"')
    scenario = parse_scenario(text)
    settings = detector_settings(scenario, scenario_robot(scenario))
    assert (settings.force_mode, settings.velocity_source) == ("wrench", "inputs")
    assert settings.payload_mass == scenario.payload_mass
    assert (settings.payload_com_x, settings.payload_com_y, settings.payload_com_z) == (0.0, 0.0, 0.0)
    xx, xy, xz, yy, yz, zz = scenario.payload_inertia
    assert (settings.payload_inertia_xx, settings.payload_inertia_yy, settings.payload_inertia_zz) == \
        pytest.approx((xx, yy, zz), abs=1e-15)
    at_flange = parse_scenario(text.replace("[detector]\n", "[detector]\ntool = [0.0, 0.0, 0.0]\n", 1))
    flange = detector_settings(at_flange, scenario_robot(at_flange))
    assert flange.payload_com_z == pytest.approx(scenario.payload_com[2], abs=1e-12)
    with pytest.raises(ScenarioError, match="payload_mass = 0"):
        parse_scenario(re.sub(r"(?m)^payload_mass = .*$", "payload_mass = 0.0", text), "light.toml")
    snap = (BUILT_IN / "snap-fit.toml").read_text().replace("[detector]\n", '[detector]\nforce_mode = "wrench"\n', 1)
    with pytest.raises(ScenarioError, match=r"\"wrench\" needs force_frame = \"base\""):
        parse_scenario(snap, "snap.toml")
    from harness.detect.reference import write_reference
    q, qd, qdd, dev = payload_cycle(n=80, seed=13)
    reference = write_reference(tmp_path / "reference.csv", q, dev, qd=qd, qdd=qdd)
    fmu = package(scenario, reference, np.ones(6), tmp_path / "cell.fmu")
    import zipfile
    with zipfile.ZipFile(fmu) as z:
        described = z.read("modelDescription.xml").decode() + "".join(
            z.read(name).decode(errors="replace") for name in z.namelist() if name.endswith((".txt", ".ssv", ".xml")))
    assert "payload.inertia.zz" in described
    ssp = export_ssp(scenario, reference, np.ones(6), tmp_path / "cell.ssp")
    with zipfile.ZipFile(ssp) as z:
        bound = "".join(z.read(name).decode(errors="replace") for name in z.namelist() if name.endswith(".ssv"))
    assert 'name="payload.mass"' in bound and "force.mode" in bound


# ---------------------------------------------------------------- force.mode 2: the payload's whole wrench

def pinocchio_wrench_levers(chain, q, qd, qdd, com, inertia, down, gravity):
    """-(RNEA with the payload on the TCP's body - RNEA without) / (m |g|): the joint torques the
    payload's wrench takes per unit of its weight; and the tool frame's angular velocity and
    acceleration (LOCAL_WORLD_ALIGNED)."""
    model, fid = pinocchio_model(chain)
    model.gravity.linear = gravity * np.asarray(down, float) / np.linalg.norm(down)
    mass = 1.7
    xx, xy, xz, yy, yz, zz = inertia
    body = pin.Inertia(mass, np.asarray(com, float), mass * np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]))
    loaded = pin.Model(model)
    frame = model.frames[fid]
    loaded.inertias[frame.parentJoint] += frame.placement.act(body)
    tau = [pin.rnea(m, m.createData(), q, qd, qdd).copy() for m in (model, loaded)]
    data = model.createData()
    pin.forwardKinematics(model, data, q, qd, qdd)
    pin.updateFramePlacements(model, data)
    omega = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).angular
    alpha = pin.getFrameAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).angular
    return -(tau[1] - tau[0]) / (mass * gravity), omega, alpha


WRENCH_PAYLOAD = ((0.04, -0.03, 0.09), (3e-3, 2e-4, -4e-4, 5e-3, 1e-4, 2e-3))


@pytest.mark.parametrize("chain", CHAINS, ids=lambda c: c.name)
def test_wrench_levers_match_pinocchio_rnea_with_the_payload_on_the_last_body(chain):
    """The C core and the numpy twin against pinocchio's RNEA with the payload added to the body
    that carries the TCP, for a centre of mass off the TCP and a full inertia; omega and alpha
    against the TCP frame's velocity and acceleration."""
    from harness.detect.motion import tool_rotation, wrench_levers
    rng = np.random.default_rng(10 + chain.n_joints)
    down = (0.1, -0.2, -1.0) if chain.name == "ur5-tool" else (0.0, 0.0, -1.0)
    com, inertia = WRENCH_PAYLOAD
    for _ in range(4):
        q, qd, qdd = rng.uniform(-2, 2, chain.n_joints), rng.uniform(-3, 3, chain.n_joints), rng.uniform(-20, 20, chain.n_joints)
        want, omega_want, alpha_want = pinocchio_wrench_levers(chain, q, qd, qdd, com, inertia, down, G)
        lever, omega, alpha = core.wrench_levers(chain, q, qd, qdd, com, inertia, down, G)
        np.testing.assert_allclose(omega, omega_want, atol=1e-9)
        np.testing.assert_allclose(alpha, alpha_want, atol=1e-9)
        np.testing.assert_allclose(lever, want, atol=1e-9)
        np.testing.assert_allclose(wrench_levers(chain, q, qd, qdd, com, inertia, down, G), want, atol=1e-9)
        twin_omega, twin_alpha = tool_rotation(chain, q, qd, qdd)
        np.testing.assert_allclose(twin_omega, omega_want, atol=1e-9)
        np.testing.assert_allclose(twin_alpha, alpha_want, atol=1e-9)


def test_wrench_levers_of_a_point_mass_at_the_tcp_are_the_payload_levers():
    rng = np.random.default_rng(4)
    q, qd, qdd = rng.uniform(-2, 2, (5, 6)), rng.uniform(-3, 3, (5, 6)), rng.uniform(-20, 20, (5, 6))
    lever, _, _ = core.wrench_levers(VP6242, q, qd, qdd)
    np.testing.assert_allclose(lever, core.payload_levers(VP6242, q, qd, qdd)[0], atol=1e-12)
    offset, _, _ = core.wrench_levers(VP6242, q, qd, qdd, com=(0.0, 0.0, 0.1))
    assert np.max(np.abs(offset - lever)) > 1e-2          # the moment of an offset centre of mass


def wrench_params(ref_path=None, source=1, window=5):
    com, inertia = WRENCH_PAYLOAD
    params = {**mode1_params(ref_path, source, window), "force.mode": 2, "payload.mass": 2.0, "lever.mode": 2,
              **{f"payload.com.{a}": v for a, v in zip("xyz", com)},
              **{f"payload.inertia.{a}": 2.0 * v for a, v in zip(("xx", "xy", "xz", "yy", "yz", "zz"), inertia)}}
    return params


@pytest.mark.parametrize("source", [0, 1])
def test_fmu_equals_numpy_twin_and_core_step_by_step_in_force_mode_2(detector_fmu, tmp_path, source):
    """The FMU's levers, scaled deviations, costs and task force against the numpy twin and
    CoreDetector over a reference carrying qd, qdd; its levers are the payload's whole wrench's at
    the sample's motion (the inputs, or the estimate from q)."""
    from harness.detect.motion import wrench_levers
    from harness.detect.reference import read_reference_samples, write_reference
    from harness.detect.twin import Detector, run_detector
    q, qd, qdd, dev = payload_cycle(n=150, seed=11)
    ref_path = write_reference(tmp_path / "ref.csv", q, dev, qd=qd, qdd=qdd)
    q2, qd2, qdd2, dev2 = payload_cycle(n=80, seed=12)
    params = wrench_params(ref_path, source)
    out = run_detector(detector_fmu, q2, dev2, parameters=params, qd=qd2, qdd=qdd2,
                       outputs=("lever", "scaled", "cost", "matchStart", "matchEnd"))
    settings = DetectorSettings.for_chain(VP6242).with_params(params)
    assert settings.payload_shape[1][0] == WRENCH_PAYLOAD[1][0]
    used = (qd2, qdd2) if source == 1 else core.motion_filter(q2, 5, 0.008)
    com, inertia = WRENCH_PAYLOAD
    np.testing.assert_allclose(out.joints("joint[k].lever"), np.abs(wrench_levers(VP6242, q2, *used, com, inertia)),
                               atol=1e-12)
    twin, c_core = Detector(settings), core.CoreDetector(settings)
    twin.set_reference(*read_reference_samples(ref_path))
    c_core.set_reference(*read_reference_samples(ref_path))
    for s in range(len(q2)):
        r, c = twin.step(q2[s], dev2[s], qd2[s], qdd2[s]), c_core.step(q2[s], dev2[s], qd2[s], qdd2[s])
        np.testing.assert_allclose(out.joints("joint[k].lever")[s], r.lever, atol=1e-9)
        np.testing.assert_allclose(out.joints("joint[k].scaled")[s], r.scaled, rtol=1e-8, atol=1e-8)
        np.testing.assert_array_equal(out.joints("joint[k].lever")[s], c.lever)
        np.testing.assert_array_equal(out.joints("joint[k].cost")[s], c.cost)
        assert out["force.estimate"][s] == pytest.approx(r.force_estimate, rel=1e-8, abs=1e-8)
        if r.ready:
            np.testing.assert_allclose(out.joints("joint[k].cost")[s], r.cost, rtol=1e-6, atol=1e-7)
            assert out["force.cost"][s] == pytest.approx(r.force_match.cost, rel=1e-6, abs=1e-7)
    assert r.ready


def test_force_mode_2_refuses_a_payload_without_mass(detector_fmu):
    from harness.fmi.driver import Fmu, FmuError
    with pytest.raises(FmuError, match=r"payload.mass"):
        with Fmu(detector_fmu, start_values={**wrench_params(), "payload.mass": 0.0, "nJoints": 6}) as fmu:
            fmu.do_step(0.008)
