"""Shared fixtures: DH arms to test on, their pinocchio twins (the oracle), the built FMUs."""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from harness.fmi.build import build
from harness.model.dh import MODIFIED, PRISMATIC, REVOLUTE, STANDARD, DhChain
from harness.model.robots import VP6242_DH

PI = math.pi


def pytest_addoption(parser):
    parser.addoption("--keep-screenshots", metavar="DIR", default=None,
                     help="keep the report pages' browser screenshots in DIR (tests/test_report_pages.py; "
                          "default: pytest's temporary folder)")

VP6242 = VP6242_DH  # Denso VP-6242, standard DH (shared/robots/vp6242.md), stated once: harness/model/robot_tables/vp6242.toml
UR5 = DhChain(  # Universal Robots UR5, standard DH as published by the maker
    a=(0, -0.425, -0.39225, 0, 0, 0), alpha=(PI / 2, 0, 0, PI / 2, -PI / 2, 0),
    d=(0.089159, 0, 0, 0.10915, 0.09465, 0.0823), offset=(0,) * 6, name="ur5")
PANDA = DhChain(  # Franka Panda, modified (Craig) DH, flange 0.107 m and a tilted, offset tool
    a=(0, 0, 0, 0.0825, -0.0825, 0, 0.088), alpha=(0, -PI / 2, PI / 2, PI / 2, -PI / 2, PI / 2, PI / 2),
    d=(0.333, 0, 0.316, 0, 0.384, 0, 0), offset=(0,) * 7, convention=MODIFIED,
    tool=(0.01, -0.02, 0.107 + 0.1034, 0.1, -0.2, -PI / 4), name="panda")
SCARA = DhChain(  # RRPR SCARA with a prismatic third joint and a tool offset
    a=(0.35, 0.30, 0, 0), alpha=(0, PI, 0, 0), d=(0.4, 0, 0.05, 0.1), offset=(0, 0, 0, 0.3),
    joint_type=(REVOLUTE, REVOLUTE, PRISMATIC, REVOLUTE), tool=(0.03, 0, 0.12, 0, 0.3, 0), name="scara")


def random_chain(rng: np.random.Generator, n: int, convention: int) -> DhChain:
    types = tuple(int(t) for t in rng.integers(0, 2, n))
    return DhChain(a=tuple(rng.uniform(-0.5, 0.5, n)), alpha=tuple(rng.uniform(-PI, PI, n)),
                   d=tuple(rng.uniform(-0.5, 0.5, n)), offset=tuple(rng.uniform(-PI, PI, n)), joint_type=types,
                   convention=convention, tool=tuple(rng.uniform(-0.3, 0.3, 3)) + tuple(rng.uniform(-PI, PI, 3)),
                   name=f"random{n}{'m' if convention else 's'}")


ARMS = [VP6242, UR5, PANDA, SCARA] + [random_chain(np.random.default_rng(s), n, c)
                                      for s, (n, c) in enumerate([(3, STANDARD), (7, STANDARD), (5, MODIFIED),
                                                                  (7, MODIFIED), (1, STANDARD)])]


def _se3(R, p) -> pin.SE3:
    return pin.SE3(np.asarray(R, dtype=float), np.asarray(p, dtype=float))


def pinocchio_model(chain: DhChain) -> tuple[pin.Model, int]:
    """The arm as a pinocchio kinematic tree (built here from the DH rows, independently of the
    harness's and the C code's forward kinematics); returns the model and its TCP frame id."""
    model = pin.Model()
    parent, after = 0, pin.SE3.Identity()
    for k in range(chain.n_joints):
        rz_offset = _se3(pin.utils.rotate("z", chain.offset[k]), np.zeros(3))
        tz_d = _se3(np.eye(3), [0, 0, chain.d[k]])
        tx_a = _se3(np.eye(3), [chain.a[k], 0, 0])
        rx_alpha = _se3(pin.utils.rotate("x", chain.alpha[k]), np.zeros(3))
        joint = pin.JointModelPZ() if chain.joint_type[k] == PRISMATIC else pin.JointModelRZ()
        if chain.convention == STANDARD:    # Rz(q) or Tz(q) commutes with Rz(offset) Tz(d)
            placement, after_joint = after, rz_offset * tz_d * tx_a * rx_alpha
        else:
            placement, after_joint = after * rx_alpha * tx_a, rz_offset * tz_d
        parent = model.addJoint(parent, joint, placement, f"joint{k + 1}")
        model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
        after = after_joint
    x, y, z, roll, pitch, yaw = chain.tool
    tool = _se3(pin.rpy.rpyToMatrix(roll, pitch, yaw), [x, y, z])
    frame = model.addFrame(pin.Frame("tcp", parent, 0, after * tool, pin.FrameType.OP_FRAME))
    return model, frame


def pinocchio_levers(chain: DhChain, q: np.ndarray, force, frame: int) -> np.ndarray:
    """|J_v,k(q)^T f| with J from pinocchio (LOCAL_WORLD_ALIGNED, i.e. base-frame TCP velocity)."""
    return np.abs(pinocchio_signed_levers(chain, q, force, frame))


def pinocchio_signed_levers(chain: DhChain, q: np.ndarray, force, frame: int) -> np.ndarray:
    """J_v,k(q)^T f, signed, with J from pinocchio."""
    model, fid = pinocchio_model(chain)
    data = model.createData()
    f = np.asarray(force, dtype=float) / np.linalg.norm(force)
    pin.framesForwardKinematics(model, data, q)
    if frame == 1:
        f = data.oMf[fid].rotation @ f
    J = np.reshape(pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED), (6, model.nv))
    return J[:3].T @ f


def pinocchio_tcp(chain: DhChain, q: np.ndarray) -> np.ndarray:
    model, fid = pinocchio_model(chain)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[fid].homogeneous


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmus")
    build(out)
    return out


@pytest.fixture(scope="session")
def fmu3_dir(tmp_path_factory):
    """Both FMI 3.0 FMUs, as `kamdtw build --fmi-version 3` writes them."""
    out = tmp_path_factory.mktemp("fmus3")
    build(out, fmi_version="3.0")
    return out


@pytest.fixture(scope="session")
def detector_fmu(fmu_dir):
    return fmu_dir / "KaMdtwDetector.fmu"


@pytest.fixture(scope="session")
def robot_fmu_path(fmu_dir):
    return fmu_dir / "RobotDynamics.fmu"


def raw_slave(fmu_path, messages: list, name: str = "raw", guid: str | None = None):
    """An instantiated fmpy FMU2Slave whose log messages are appended to messages (for tests that
    call the FMI functions directly, outside harness.fmi.driver.Fmu); guid: another than the XML's."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    unzipped = extract(str(fmu_path))
    md = read_model_description(unzipped)
    slave = FMU2Slave(guid=guid or md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, n, status, cat, msg: messages.append(msg.decode()))
    slave._test_callbacks = callbacks        # keep the callback alive as long as the slave
    slave.instantiate(callbacks=callbacks)
    return slave


def rebuild_with_fmpy(fmu_path, tmp_path):
    """The FMU with its binary removed and rebuilt from sources/ by fmpy (what `fmpy compile` does)."""
    import shutil
    from fmpy import extract
    from fmpy.build import build_platform_binary
    unzipped = extract(str(fmu_path), str(tmp_path / "unzipped"))
    shutil.rmtree(f"{unzipped}/binaries")
    build_platform_binary(unzipped)
    rebuilt = tmp_path / "Rebuilt.fmu"
    shutil.make_archive(str(rebuilt.with_suffix("")), "zip", unzipped)
    rebuilt.with_suffix(".zip").rename(rebuilt)
    return rebuilt
