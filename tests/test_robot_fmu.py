"""The RobotDynamics FMU through fmpy: compliance, the equations of motion at every sample (against
pinocchio), servo tracking, payload and contact forces, reproducible noise, defaults."""
import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from fmpy.validation import validate_fmu

from harness.fmi.driver import Fmu, FmuError, run_fmu
from harness.model.robots import load_robot
from harness.sim.servo import design_gains
from harness.sim.trajectory import point_to_point

OUTPUTS = ("q", "qd", "qdd", "tau", "current", "tauNominal")


@pytest.fixture(scope="module")
def robot_fmu(fmu_dir):
    return fmu_dir / "RobotDynamics.fmu"


def run_robot(robot_fmu, robot, traj, params=None, events=None, step=0.008, step_sizes=None):
    n = robot.n_joints
    gains, _ = design_gains(robot)
    inputs = {}
    for k in range(n):
        inputs[f"joint[{k + 1}].qRef"] = traj.q[:, k]
        inputs[f"joint[{k + 1}].qdRef"] = traj.qd[:, k]
        inputs[f"joint[{k + 1}].qddRef"] = traj.qdd[:, k]
    inputs.update(events or {})
    start = robot.fmu_parameters(gains, **{f"joint[{k + 1}].q0": float(traj.q[0, k]) for k in range(n)})
    start.update(params or {})
    names = [f"joint[{k + 1}].{o}" for o in OUTPUTS for k in range(n)] + [f"tcp.{a}" for a in "xyz"]
    out = run_fmu(robot_fmu, inputs, names, start_values=start, step_size=step, step_sizes=step_sizes)
    return {o: np.column_stack([out[f"joint[{k + 1}].{o}"] for k in range(n)]) for o in OUTPUTS} | \
        {"tcp": np.column_stack([out[f"tcp.{a}"] for a in "xyz"]), "time": out["time"]}


def pick_and_place(robot, step=0.008):
    home = np.zeros(robot.n_joints)
    pick, place = home + 0.4, home - 0.3
    pick[0], place[0] = 0.6, -0.7
    return point_to_point([home, pick, place, home], [0.8, 1.0, 0.8], step, dwell=0.2)


def friction(robot, qd):
    d = robot.drive
    return d.viscous * qd + d.coulomb * np.tanh(qd / 0.01)


def test_fmpy_validate_is_clean(robot_fmu):
    assert validate_fmu(str(robot_fmu)) == []


@pytest.mark.parametrize("name", ["vp6242", "ur5", "panda"])
def test_outputs_satisfy_the_equations_of_motion(robot_fmu, name):
    """At every sample: tau = RNEA_true(q, qd, qdd) + friction - J^T f_ext, with the payload in
    the true model while attached; tauNominal = RNEA_nominal + friction. Oracle: pinocchio."""
    robot = load_robot(name)
    traj = pick_and_place(robot)
    N, _n = len(traj.t), robot.n_joints
    attached = (traj.t > 1.0) & (traj.t < 2.2)
    f_tool = np.where(((traj.t > 1.3) & (traj.t < 1.6))[:, None], [5.0, -3.0, 20.0], 0.0)
    hit = (traj.t > 2.5) & (traj.t < 2.7)
    link, point, f_hit = 2, np.array([0.05, 0.02, 0.1]), np.array([-30.0, 10.0, 5.0])
    events = {"payload.attached": attached, "collision.link": np.where(hit, link, 0)}
    events.update({f"force.tool.{a}": f_tool[:, i] for i, a in enumerate("xyz")})
    events.update({f"collision.force.{a}": np.where(hit, f_hit[i], 0.0) for i, a in enumerate("xyz")})
    events.update({f"collision.point.{a}": np.full(N, point[i]) for i, a in enumerate("xyz")})
    com = np.array([0.0, 0.0, 0.05])
    out = run_robot(robot_fmu, robot, traj, {"payload.mass": 2.0, "payload.com.z": com[2]}, events)
    nominal, loaded = pin.Model(robot.model), robot.with_payload(2.0, com)
    for model in (nominal, loaded):
        model.armature = robot.drive.armature.copy()
    for s in range(N):
        q, qd, qdd = out["q"][s], out["qd"][s], out["qdd"][s]
        model = loaded if attached[s] else nominal
        data = model.createData()
        pin.framesForwardKinematics(model, data, q)
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        tcp = model.frames[robot.tcp_frame]
        f_base = data.oMf[robot.tcp_frame].rotation @ f_tool[s]
        fext[tcp.parentJoint] += pin.Force(data.oMi[tcp.parentJoint].rotation.T @ f_base,
                                           np.cross(tcp.placement.translation, data.oMi[tcp.parentJoint].rotation.T @ f_base))
        if hit[s]:
            f_local = data.oMi[link].rotation.T @ f_hit
            fext[link] += pin.Force(f_local, np.cross(point, f_local))
        expected = pin.rnea(model, data, q, qd, qdd, fext) + friction(robot, qd)
        np.testing.assert_allclose(out["tau"][s], expected, rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(out["tauNominal"][s],
                                   pin.rnea(nominal, nominal.createData(), q, qd, qdd) + friction(robot, qd),
                                   rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(out["tcp"][s], data.oMf[robot.tcp_frame].translation, atol=1e-12)
    d = robot.drive
    np.testing.assert_allclose(out["current"], 100 * out["tau"] / (d.torque_constant * d.gear) / d.rated_current)
    # the contact and the payload are what the detector will see: deviations only where they act
    deviation = np.abs(out["tau"] - out["tauNominal"]).max(axis=1)
    quiet = ~attached & ~hit & (f_tool == 0).all(axis=1)
    assert deviation[quiet].max() < 1e-9 and deviation[attached].min() > 1e-3


def test_servo_tracks_the_reference(robot_fmu):
    robot = load_robot("vp6242")
    traj = pick_and_place(robot)
    out = run_robot(robot_fmu, robot, traj)
    # nominal feedforward, 8 ms references fine-interpolated to the 1 ms servo: within 3 mrad
    assert np.abs(out["q"] - traj.q).max() < 3e-3
    attached = (traj.t > 1.0) & (traj.t < 2.2)
    loaded = run_robot(robot_fmu, robot, traj, {"payload.mass": 2.0}, {"payload.attached": attached})
    assert np.abs(loaded["q"] - traj.q).max() < 0.05          # the unmodelled load is rejected by the PID
    assert np.abs(loaded["q"][-1] - traj.q[-1]).max() < 1e-3  # and the arm settles on the target


def test_uneven_communication_steps(robot_fmu):
    robot = load_robot("vp6242")
    traj = pick_and_place(robot)
    jitter = np.random.default_rng(0).uniform(0.006, 0.010, len(traj.t))
    out = run_robot(robot_fmu, robot, traj, step_sizes=jitter)
    np.testing.assert_allclose(out["time"], np.cumsum(jitter))
    assert np.all(np.isfinite(out["q"]))


def test_noise_is_reproducible_from_the_seed(robot_fmu):
    robot = load_robot("vp6242")
    traj = point_to_point([np.zeros(6), np.zeros(6)], [2.0], 0.008)
    a = run_robot(robot_fmu, robot, traj, {"noise.torque": 0.05, "noise.seed": 7})
    b = run_robot(robot_fmu, robot, traj, {"noise.torque": 0.05, "noise.seed": 7})
    c = run_robot(robot_fmu, robot, traj, {"noise.torque": 0.05, "noise.seed": 8})
    clean = run_robot(robot_fmu, robot, traj)
    np.testing.assert_array_equal(a["tau"], b["tau"])
    assert not np.array_equal(a["tau"], c["tau"])
    noise = a["tau"] - clean["tau"]
    assert 0.04 < noise.std() < 0.06 and abs(noise.mean()) < 0.01
    np.testing.assert_array_equal(a["q"], clean["q"])          # measurement noise only


def test_table_defaults_are_the_harness_vp6242():
    table = tomllib.loads((Path(__file__).parents[1] / "modelDescription" / "RobotDynamics.toml").read_text())
    starts = {}
    for v in table["variable"]:
        if "start" in v and "[k]" in v["name"] and isinstance(v["start"], list):
            for k, value in enumerate(v["start"][:6], 1):
                starts[v["name"].replace("[k]", f"[{k}]")] = value
    robot = load_robot("vp6242")
    expected = robot.fmu_parameters(design_gains(robot)[0])
    for name, value in starts.items():
        assert value == pytest.approx(expected[name], rel=1e-9, abs=1e-12), name


def test_bad_parameters_and_inputs_are_reported(robot_fmu):
    with pytest.raises(FmuError, match=r"joint\[2\].axis = \(0, 0, 0\)"):
        Fmu(robot_fmu, start_values={"joint[2].axis.x": 0.0, "joint[2].axis.y": 0.0, "joint[2].axis.z": 0.0})
    with pytest.raises(FmuError, match=r"fmi2SetReal: link\[3\].mass = nan is not finite"):
        Fmu(robot_fmu, start_values={"link[3].mass": float("nan")})
    with Fmu(robot_fmu) as fmu:
        with pytest.raises(FmuError, match=r"fmi2SetReal: joint\[4\].qRef = inf is not finite"):
            fmu.set({"joint[4].qRef": float("inf")})
        fmu.do_step(0.008)                                 # the value was refused: the arm runs on
    with Fmu(robot_fmu) as fmu:
        fmu.set({"collision.link": 7})                     # a link the 6-joint arm does not have
        fmu.do_step(0.008)
        assert any("collision.link = 7 is not a link" in w for w in fmu.warnings())
        with pytest.raises(FmuError, match=r"a communication step of 1e\+300 s needs more than"):
            fmu.do_step(1e300)
