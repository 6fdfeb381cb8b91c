"""The carried payload identified from joint-torque deviations (harness.model.payload), against
pinocchio's RNEA with the payload added to the last body and against the payload the simulator
carries; teach's and identify-payload's summary through the CLI."""
from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest

from harness import cli
from harness.commission.cell.cell_fmus import make_cell, run_cell
from harness.commission.steps.payload_check import cell_payload, recorded_payload
from harness.commission.cell.scenario_program import build_program
from harness.commission.logs.recording import write_recording
from harness.commission.cell.scenario import BUILT_IN, load_scenario
from harness.model.payload import (PayloadIdentificationError, carried_samples, identify_payload, payload_inertia,
                                   payload_regressor)
from harness.model.robots import load_robot

# what the identification must meet on the simulated cells' teach runs (the robot's qd, qdd)
MASS_TOLERANCE = 0.02       # of the mass
COM_TOLERANCE = 0.005       # m, each coordinate


def _states(n, count, seed, wrist=True):
    rng = np.random.default_rng(seed)
    q, qd, qdd = (rng.uniform(-lim, lim, (count, n)) for lim in (2.0, 1.5, 4.0))
    if not wrist:                       # a still wrist: the last joint neither turns nor accelerates
        qd[:, -1] = qdd[:, -1] = 0.0
    return q, qd, qdd


@pytest.mark.parametrize("name", ["vp6242", "ur5", "panda"])
def test_the_regressor_gives_what_rnea_adds_with_the_payload_on_the_last_body(name):
    robot = load_robot(name)
    mass, com, inertia = 1.7, (0.03, -0.02, 0.08), (4e-3, 1e-4, -2e-4, 3e-3, 5e-4, 2e-3)
    xx, xy, xz, yy, yz, zz = inertia
    body = pin.Inertia(mass, np.array(com), np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]))
    loaded = robot.model.copy()
    loaded.inertias[robot.model.njoints - 1] += robot.model.frames[robot.tcp_frame].placement.act(body)
    pi = payload_inertia(robot, mass, com, inertia).toDynamicParameters()
    q, qd, qdd = _states(robot.n_joints, 8, 1)
    Y = payload_regressor(robot, q, qd, qdd)
    data, data_loaded = robot.model.createData(), loaded.createData()
    for s in range(len(q)):
        added = pin.rnea(loaded, data_loaded, q[s], qd[s], qdd[s]) - pin.rnea(robot.model, data, q[s], qd[s], qdd[s])
        np.testing.assert_allclose(Y[s] @ pi, added, atol=1e-9 * max(1.0, np.max(np.abs(added))))


def test_noise_free_deviations_give_every_parameter_back_where_the_motion_excites_it():
    robot = load_robot("ur5")
    mass, com, inertia = 2.5, (0.01, 0.02, 0.06), (6e-3, 2e-4, -1e-4, 5e-3, 3e-4, 4e-3)
    pi = payload_inertia(robot, mass, com, inertia).toDynamicParameters()
    q, qd, qdd = _states(robot.n_joints, 200, 2)
    noise = np.random.default_rng(3).normal(0.0, 1e-4, (len(q), robot.n_joints))
    estimate = identify_payload(robot, q, qd, qdd, payload_regressor(robot, q, qd, qdd) @ pi + noise)
    assert estimate.inertia is not None and estimate.not_excited == ()
    assert estimate.mass == pytest.approx(mass, rel=1e-4)
    np.testing.assert_allclose(estimate.com, com, atol=1e-5)
    np.testing.assert_allclose(estimate.inertia, inertia, atol=1e-5)
    # the standard deviations are those of the noise: the estimate lies within a few of them
    assert abs(estimate.mass - mass) < 5 * estimate.mass_std


def test_a_still_wrist_leaves_the_inertia_unexcited_and_the_payload_a_point_mass():
    robot = load_robot("vp6242")
    mass, com = 2.0, (0.0, 0.01, 0.05)
    pi = payload_inertia(robot, mass, com).toDynamicParameters()
    q, qd, qdd = _states(robot.n_joints, 300, 4, wrist=False)
    qd[:, :] *= 0.05                                # slow, smooth: little centripetal or angular excitation
    qdd[:, :] *= 0.05
    noise = np.random.default_rng(5).normal(0.0, 0.05, (len(q), robot.n_joints))
    estimate = identify_payload(robot, q, qd, qdd, payload_regressor(robot, q, qd, qdd) @ pi + noise)
    assert estimate.inertia is None and "inertia" in estimate.not_excited
    assert estimate.mass == pytest.approx(mass, rel=MASS_TOLERANCE)
    np.testing.assert_allclose(estimate.com, com, atol=COM_TOLERANCE)
    assert "not excited: inertia" in estimate.summary()


def test_deviations_without_a_payload_are_refused():
    robot = load_robot("vp6242")
    q, qd, qdd = _states(robot.n_joints, 100, 6)
    with pytest.raises(PayloadIdentificationError, match="do not identify a payload"):
        identify_payload(robot, q, qd, qdd, np.random.default_rng(7).normal(0.0, 0.05, q.shape))
    with pytest.raises(PayloadIdentificationError, match="too few"):
        identify_payload(robot, q[:2], qd[:2], qdd[:2], np.zeros((2, robot.n_joints)))


def _ur_load_cell(robot):
    poses = {"ur5": ([0.0, -1.3, 1.6, -1.87, -1.57, 0.0], [[1.0, -1.1, 1.3, -1.77, -1.57, 0.0],
                                                            [-0.9, -1.5, 1.9, -1.97, -1.57, 0.0]])}
    pick, places = poses[robot]
    return (f'name = "{robot} load"\n[cell]\nrobot = "{robot}"\n[task]\nkind = "load-manipulation"\n'
            f'pick = {pick}\nplaces = {places}\npayload_mass = 3.0\npayload_com = [0.01, -0.02, 0.07]\n')


@pytest.mark.parametrize("cell", ["built-in", "ur5"])
def test_the_simulated_teach_run_gives_the_simulators_payload(cell, tmp_path):
    if cell == "built-in":
        scenario = load_scenario("load-manipulation")
    else:
        path = tmp_path / "ur5.toml"
        path.write_text(_ur_load_cell("ur5"))
        scenario = load_scenario(path)
    estimate = cell_payload(scenario, tmp_path)
    assert estimate.mass == pytest.approx(scenario.payload_mass, rel=MASS_TOLERANCE)
    np.testing.assert_allclose(estimate.com, scenario.payload_com, atol=COM_TOLERANCE)
    assert estimate.mismatches(scenario.payload_mass, scenario.payload_com) == []
    assert estimate.mismatches(1.1 * scenario.payload_mass, scenario.payload_com)          # 10 % off: seen
    assert estimate.mismatches(scenario.payload_mass, np.add(scenario.payload_com, (0.0, 0.0, 0.02)))


def _nominal_run(scenario, folder):
    from harness.commission.steps.sources import nominal_scenario
    cell = make_cell(scenario, folder)
    program, _ = build_program(nominal_scenario(scenario))
    return run_cell(cell, program, label="nominal"), program, cell.robot


def test_where_a_log_carries_the_payload_is_found_from_its_deviations(tmp_path):
    scenario = load_scenario("load-manipulation")
    rec, program, robot = _nominal_run(scenario, tmp_path)
    q, qd, qdd = (rec.joints(f"joint[k].{x}") for x in ("q", "qd", "qdd"))
    found = carried_samples(robot, q, qd, qdd, rec.joints("joint[k].tau") - rec.joints("joint[k].tauNominal"))
    assert np.mean(found == program.events["payload.attached"]) > 0.99


def _cell_stating(mass, folder):
    text = (BUILT_IN / "load-manipulation.toml").read_text()
    text = re.sub(r"(?m)^payload_mass = .*$", f"payload_mass = {mass}", text)
    path = folder / f"stated-{mass}.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def nominal_log(tmp_path_factory):
    folder = tmp_path_factory.mktemp("log")
    rec, _, _ = _nominal_run(load_scenario("load-manipulation"), folder)
    return write_recording(folder / "nominal.csv", rec)


def test_a_recording_gives_the_payload_it_carried(nominal_log):
    estimate = recorded_payload(load_scenario("load-manipulation"), [nominal_log])
    assert estimate.mass == pytest.approx(2.0, rel=MASS_TOLERANCE)
    np.testing.assert_allclose(estimate.com, (0.0, 0.0, 0.05), atol=COM_TOLERANCE)


def run(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


def test_teach_warns_of_a_stated_payload_the_recording_does_not_carry(nominal_log, tmp_path, capsys):
    code, out, err = run(capsys, "teach", _cell_stating(2.0, tmp_path), "--recording", nominal_log,
                         "--out", tmp_path / "ok")
    assert code == 0 and "payload identified: 2.0" in out and "payload stated: 2.000 kg" in out
    assert "warning" not in err
    code, out, err = run(capsys, "teach", _cell_stating(2.4, tmp_path), "--recording", nominal_log,
                         "--out", tmp_path / "wrong")
    assert code == 0 and "payload stated: 2.400 kg" in out
    assert re.search(r"kamdtw teach: warning: the payload identified differs from the cell's: mass 2\.0\d\d kg "
                     r"identified, 2\.400 kg stated", err)
    code, out, _ = run(capsys, "-q", "teach", _cell_stating(2.4, tmp_path), "--recording", nominal_log,
                       "--out", tmp_path / "quiet")
    assert code == 0 and "payload" not in out


def test_identify_payload_alone(nominal_log, tmp_path, capsys):
    code, out, err = run(capsys, "identify-payload", "load-manipulation")
    assert code == 0 and out.startswith("payload identified: 2.0") and err == ""
    code, out, err = run(capsys, "identify-payload", _cell_stating(1.5, tmp_path), "--recording", nominal_log)
    assert code == 1 and "mass 2.0" in err and "1.500 kg stated" in err
    code, out, err = run(capsys, "identify-payload", "snap-fit")
    assert code == 1 and out == ""
    assert err.strip().splitlines() == [f"kamdtw identify-payload: error: {BUILT_IN / 'snap-fit.toml'}: not a "
                                        "load-manipulation cell: give --recording"]


def test_a_log_without_velocities_gives_a_coarser_payload_within_its_uncertainty(nominal_log, tmp_path):
    # q alone: q'' from a filter of q misses the accelerations between samples; the uncertainty,
    # counted by the residuals' correlation time, still covers the error, and no mismatch is seen
    lines = nominal_log.read_text().splitlines()
    header = lines[1].split(",")
    keep = [i for i, name in enumerate(header) if not name.endswith((".qd", ".qdd"))]
    assert len(keep) < len(header)
    q_only = tmp_path / "q-only.csv"
    q_only.write_text("\n".join([lines[0]] + [",".join(r.split(",")[i] for i in keep) for r in lines[1:]]) + "\n")
    with_velocities = recorded_payload(load_scenario("load-manipulation"), [nominal_log])
    estimate = recorded_payload(load_scenario("load-manipulation"), [q_only])
    assert estimate.samples == with_velocities.samples          # the same carried samples found
    assert estimate.mass_std > 3 * with_velocities.mass_std
    assert abs(estimate.mass - 2.0) < 4 * estimate.mass_std
    assert np.all(np.abs(estimate.com - (0.0, 0.0, 0.05)) < 4 * estimate.com_std)
    assert estimate.mismatches(2.0, (0.0, 0.0, 0.05)) == []
