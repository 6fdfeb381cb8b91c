"""Robot models for the harness: a pinocchio model, a DH table where one exists, and the start
values of both FMUs.

Every arm is described by a robot table (harness.model.robot_table, the [robot] format of a cell
file) and built from it by robot_from_spec. The built-in robots are such tables, one file each:
``load_robot("vp6242")`` gives the Denso VP-6242 of the paper; ``load_robot("ur5")`` (ur3, ur10,
panda) the URDF shipped in the example-robot-data package; ``load_robot("ur5e")`` (ur3e, ur10e,
ur16e) a UR e-series arm built from Universal Robots' published DH table, link masses and centres
of mass (robot_names() lists them all); ``load_robot("arm.urdf")`` loads a user's URDF. Every arm
is reduced to its actuated serial chain (grippers' finger joints locked), and every arm has a DH
table: published where the maker gives one (VP-6242, UR), otherwise derived exactly from the
URDF's joint axes (harness.model.axes_dh).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path, PurePosixPath

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .axes_dh import dh_from_axes
from .dh import STANDARD, DhChain, joint_axes
from .robot_table import (DEFAULT_LIMITS, DEFAULT_MASS, DH_RATED_TORQUE, MAX_JOINTS, PACKAGE, RobotSpec, builtin_spec,
                          robot_names)

PI = math.pi
G = 9.81
# joints of any kind from a URDF's root to a link: pinocchio's parser recurses once per joint, and a
# chain of a few thousand overflows its stack (the process dies); a robot cell has tens
MAX_URDF_DEPTH = 1000

# Denso VP-6242, standard DH as published (its robot table, robot_tables/vp6242.toml)
def _builtin_dh(name: str) -> DhChain:
    chain = builtin_spec(name).dh
    if chain is None:
        raise ValueError(f"the built-in robot table {name}.toml gives no DH table")
    return chain


VP6242_DH = _builtin_dh("vp6242")


_DH_ALIGNMENTS: dict = {}     # Robot.dh_alignment, per arm description


@dataclass
class Drive:
    """Per-joint drive train: what turns a joint torque into a motor current."""
    armature: np.ndarray          # reflected rotor inertia, kg m^2 (or kg)
    viscous: np.ndarray           # N m s / rad
    coulomb: np.ndarray           # N m
    gear: np.ndarray              # gear ratio, motor turns per joint turn
    torque_constant: np.ndarray   # N m / A at the motor
    rated_current: np.ndarray     # A


@dataclass
class Robot:
    """An arm: its actuated pinocchio model and TCP frame, drive train, joint limits, DH table where
    one exists, where it came from and which of its figures are estimates."""
    name: str
    model: pin.Model              # the actuated chain, one 1-DoF joint per robot joint
    tcp_frame: int
    drive: Drive
    lower: np.ndarray
    upper: np.ndarray
    dh: DhChain | None = None
    source: str = ""
    estimates: str = ""
    # the DH table's base frame in the model's base frame (4x4) where it is known by construction
    # (a table derived from the model, or a model built from the table); None: dh_alignment fits it
    dh_base: np.ndarray | None = None
    data: pin.Data = field(init=False, repr=False)

    def __post_init__(self):
        self.data = self.model.createData()

    @property
    def n_joints(self) -> int:
        """How many joints the arm has."""
        return self.model.nq

    # ---------------------------------------------------------------- tables
    def joint_table(self) -> list[dict]:
        """URDF-style rows: joint origin in the parent link, axis, type, and the link's inertia."""
        rows = []
        for k in range(1, self.model.njoints):
            joint = self.model.joints[k]
            placement = self.model.jointPlacements[k]
            axis, jtype = _joint_axis(joint)
            inertia = self.model.inertias[k]
            I = inertia.inertia
            rows.append({
                "origin": np.r_[placement.translation, pin.rpy.matrixToRpy(placement.rotation)],
                "axis": axis, "type": jtype, "mass": float(inertia.mass), "com": np.array(inertia.lever),
                "inertia": np.array([I[0, 0], I[0, 1], I[0, 2], I[1, 1], I[1, 2], I[2, 2]]),
            })
        return rows

    def tool(self) -> np.ndarray:
        """TCP pose (x, y, z, roll, pitch, yaw) in the last link's frame."""
        frame = self.model.frames[self.tcp_frame]
        if frame.parentJoint != self.model.njoints - 1:
            raise ValueError(f"{self.name}: TCP frame is not on the last joint")
        return np.r_[frame.placement.translation, pin.rpy.matrixToRpy(frame.placement.rotation)]

    def model_vector(self, gravity: ArrayLike = (0.0, 0.0, -G)) -> np.ndarray:
        """The flat model array of the C dynamics' test API (see fmu_src/robot/export.c)."""
        values = []
        for row, armature in zip(self.joint_table(), self.drive.armature):
            values += list(row["origin"]) + list(row["axis"]) + [row["type"], row["mass"]] + list(row["com"]) + \
                list(row["inertia"]) + [armature]
        return np.array(values + list(self.tool()) + list(gravity), dtype=float)

    def dh_alignment(self) -> tuple[np.ndarray, np.ndarray]:
        """How the DH table's frames sit on this arm: (base, flange), 4x4 transforms with
        T_dh_last(q) = base @ T_tcp(q) @ flange for every q, T_dh_last the DH chain's last frame (no
        tool) and T_tcp the robot's TCP frame. A URDF's base frame may differ from the DH one (the UR
        URDFs' is turned half a turn about z). ValueError if the table does not describe the arm.
        Fitted once per arm description (a least-squares fit over a dozen poses takes a good part of
        a second), whichever Robot instance asks."""
        if self.dh is None:
            raise ValueError(f"{self.name} has no DH table")
        if self.dh_base is not None:     # known by construction: T_tcp = dh_base @ T_dh_last @ tool
            return np.linalg.inv(self.dh_base), np.linalg.inv(self.dh.tool_transform())
        key = (self.name, self.source, repr(self.dh), self.tcp_frame, self.n_joints)
        if key not in _DH_ALIGNMENTS:
            _DH_ALIGNMENTS[key] = self._fit_dh_alignment()
        base, flange = _DH_ALIGNMENTS[key]
        return base.copy(), flange.copy()

    def dh_force(self, force: ArrayLike, frame: int) -> np.ndarray:
        """A force direction given in this arm's base frame (frame 0) or TCP frame (frame 1) as the
        DH chain takes it: in the DH base frame, or in the DH table's tool frame. The detector FMU's
        chain has no base transform, so the base rotation between the two is folded into the force
        here (a direction only: where the chain's base sits does not change a lever)."""
        f = np.asarray(force, dtype=float).reshape(3)
        if self.dh is None:
            raise ValueError(f"{self.name} has no DH table")
        base, flange = self.dh_alignment()
        if frame == 0:
            return base[:3, :3] @ f
        # the TCP's axes in the DH tool frame: inv(tool) @ inv(flange) is the TCP in the DH tool frame
        tcp_in_tool = np.linalg.inv(self.dh.tool_transform()) @ np.linalg.inv(flange)
        return tcp_in_tool[:3, :3] @ f

    def _fit_dh_alignment(self) -> tuple[np.ndarray, np.ndarray]:
        """dh_alignment computed: a first guess from the origins (Kabsch), then a least-squares fit on SE(3)."""
        from dataclasses import replace
        from scipy.optimize import least_squares
        if self.dh is None:
            raise ValueError(f"{self.name} has no DH table")
        chain = replace(self.dh, tool=(0.0,) * 6)
        data = self.model.createData()
        qs = np.random.default_rng(0).uniform(-1.5, 1.5, (12, self.n_joints))
        qs[0] = 0.0

        def poses(q):
            pin.framesForwardKinematics(self.model, data, q)
            return pin.SE3(joint_axes(chain, q)[2]), data.oMf[self.tcp_frame].copy()
        pairs = [poses(q) for q in qs]
        # a first guess from the origins (Kabsch), then every pose exactly (least squares on SE(3))
        a = np.array([d.translation for d, _ in pairs])
        b = np.array([t.translation for _, t in pairs])
        ca, cb = a.mean(0), b.mean(0)
        u, _, vt = np.linalg.svd((b - cb).T @ (a - ca))
        sign = np.diag([1.0, 1.0, np.sign(np.linalg.det(vt.T @ u.T))])
        R = vt.T @ sign @ u.T
        base0 = pin.SE3(R, ca - R @ cb)
        flange0 = (base0 * pairs[0][1]).inverse() * pairs[0][0]

        def residual(x):
            base, flange = pin.exp6(x[:6]) * base0, flange0 * pin.exp6(x[6:])
            return np.concatenate([pin.log6(d.inverse() * base * t * flange).vector for d, t in pairs])
        fit = least_squares(residual, np.zeros(12), xtol=1e-15, ftol=1e-15, gtol=1e-15)
        if np.max(np.abs(fit.fun)) > 1e-6:
            raise ValueError(f"{self.name}: its DH table does not describe its kinematics (a residual of "
                             f"{np.max(np.abs(fit.fun)):.3g} m or rad)")
        base, flange = pin.exp6(fit.x[:6]) * base0, flange0 * pin.exp6(fit.x[6:])
        return base.homogeneous, flange.homogeneous

    def dh_parameters(self) -> dict:
        """Start values of the KaMdtwDetector FMU's kinematics for this arm."""
        if self.dh is None:
            raise ValueError(f"{self.name} has no DH table; give the detector one (DhChain)")
        return self.dh.detector_parameters()

    def fmu_parameters(self, gains: dict | None = None, **extra: float) -> dict:
        """Start values of the RobotDynamics FMU for this arm (gains: {kp, kd, ki} arrays)."""
        params: dict[str, float] = {"nJoints": self.n_joints}
        for k, row in enumerate(self.joint_table(), 1):
            j, l = f"joint[{k}]", f"link[{k}]"
            for name, value in zip(("x", "y", "z", "roll", "pitch", "yaw"), row["origin"]):
                params[f"{j}.origin.{name}"] = float(value)
            for name, value in zip("xyz", row["axis"]):
                params[f"{j}.axis.{name}"] = float(value)
            params[f"{j}.type"] = int(row["type"])
            params[f"{l}.mass"] = row["mass"]
            for name, value in zip("xyz", row["com"]):
                params[f"{l}.com.{name}"] = float(value)
            for name, value in zip(("xx", "xy", "xz", "yy", "yz", "zz"), row["inertia"]):
                params[f"{l}.inertia.{name}"] = float(value)
            d = self.drive
            params.update({f"{j}.armature": float(d.armature[k - 1]), f"{j}.viscous": float(d.viscous[k - 1]),
                           f"{j}.coulomb": float(d.coulomb[k - 1]), f"{j}.gear": float(d.gear[k - 1]),
                           f"{j}.torqueConstant": float(d.torque_constant[k - 1]),
                           f"{j}.ratedCurrent": float(d.rated_current[k - 1])})
        for name, value in zip(("x", "y", "z", "roll", "pitch", "yaw"), self.tool()):
            params[f"tool.{name}"] = float(value)
        for key, values in (gains or {}).items():
            for k, value in enumerate(values, 1):
                params[f"joint[{k}].{key}"] = float(value)
        params.update(extra)
        return params

    # ---------------------------------------------------------------- pinocchio helpers
    def payload_body(self, mass: float, com: ArrayLike = (0.0, 0.0, 0.0), inertia: ArrayLike | None = None) -> pin.Inertia:
        """A rigid body held at the TCP (com and inertia, 3x3 about the com, in the tool frame) as
        an inertia in the frame of the TCP frame's joint (the last one)."""
        frame = self.model.frames[self.tcp_frame]
        body = pin.Inertia(mass, np.asarray(com, float), np.zeros((3, 3)) if inertia is None else np.asarray(inertia))
        return frame.placement.act(body)

    def with_payload(self, mass: float, com: ArrayLike = (0.0, 0.0, 0.0), inertia: ArrayLike | None = None) -> pin.Model:
        """A copy of the model with a rigid body at the TCP (com in the tool frame)."""
        model = pin.Model(self.model)
        model.inertias[model.frames[self.tcp_frame].parentJoint] += self.payload_body(mass, com, inertia)
        return model


def _joint_axis(joint) -> tuple[np.ndarray, int]:
    name = joint.shortname()
    unit = {"X": (1.0, 0, 0), "Y": (0, 1.0, 0), "Z": (0, 0, 1.0)}
    if name in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        return np.array(unit[name[-1]]), 0
    if name in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        return np.array(unit[name[-1]]), 1
    if name == "JointModelRevoluteUnaligned":
        return np.array(joint.extract().axis), 0
    if name == "JointModelPrismaticUnaligned":
        return np.array(joint.extract().axis), 1
    raise ValueError(f"joint type {name} is not a 1-DoF revolute or prismatic joint")


def _default_drive(n: int, rated_torque) -> Drive:
    """Typical harmonic-drive figures (ESTIMATES): gear 100, 0.1 N m/A motors, rated current for
    the given rated joint torques."""
    gear = np.full(n, 100.0)
    kt = np.full(n, 0.1)
    return Drive(armature=np.full(n, 0.02), viscous=np.full(n, 0.5), coulomb=np.full(n, 0.3), gear=gear,
                 torque_constant=kt, rated_current=np.asarray(rated_torque, float) / (gear * kt))


def model_from_dh(chain: DhChain, masses: ArrayLike, radius: float = 0.04,
                  coms: ArrayLike | None = None) -> tuple[pin.Model, int]:
    """A pinocchio model of a DH arm, its base frame the DH base frame. Each link a solid rod of the
    given mass and radius between its joint axes (an estimate of its inertia); its centre of mass
    halfway along the rod, or coms[k] (x, y, z in DH frame k, the frame at the link's far end, as
    makers publish them) where given, the rod's inertia then taken about that point."""
    model = pin.Model()
    parent, after = 0, pin.SE3.Identity()
    coms = None if coms is None else np.asarray(coms, float).reshape(chain.n_joints, 3)
    for k in range(chain.n_joints):
        fixed = pin.SE3(pin.utils.rotate("z", chain.offset[k]), np.array([0, 0, chain.d[k]])) * \
            pin.SE3(pin.utils.rotate("x", chain.alpha[k]), np.array([chain.a[k], 0, 0]))
        joint = pin.JointModelPZ() if chain.joint_type[k] else pin.JointModelRZ()
        if chain.convention == 0:
            placement, after_joint = after, fixed
        else:
            pre = pin.SE3(pin.utils.rotate("x", chain.alpha[k]), np.array([chain.a[k], 0, 0]))
            placement = after * pre
            after_joint = pin.SE3(pin.utils.rotate("z", chain.offset[k]), np.array([0, 0, chain.d[k]]))
        parent = model.addJoint(parent, joint, placement, f"joint{k + 1}")
        end = after_joint.translation                     # far end of the link in the joint frame
        length = max(float(np.linalg.norm(end)), radius)
        m = float(masses[k])
        rod = np.diag([m * (3 * radius ** 2 + length ** 2) / 12] * 2 + [m * radius ** 2 / 2])
        # DH frame k is the joint frame moved by the link's fixed part (standard: all of the row)
        com = end / 2 if coms is None else (fixed if chain.convention == 0 else after_joint).act(coms[k])
        model.appendBodyToJoint(parent, pin.Inertia(m, com, rod), pin.SE3.Identity())
        after = after_joint
    x, y, z, roll, pitch, yaw = chain.tool
    tcp = model.addFrame(pin.Frame("tcp", parent, 0, after * pin.SE3(pin.rpy.rpyToMatrix(roll, pitch, yaw),
                                                                     np.array([x, y, z])), pin.FrameType.OP_FRAME))
    return model, tcp


def dh_from_model(model: pin.Model, tcp_frame: int, convention: int = STANDARD,
                  name: str = "arm") -> tuple[DhChain, np.ndarray]:
    """The exact DH table of a pinocchio model's serial chain (1-DoF joints, the TCP frame on the
    last one), from its joint axes at q = 0 (dh_from_axes), and the DH base frame's 4x4 pose in the
    model's base frame."""
    data = model.createData()
    q = np.zeros(model.nq)
    pin.framesForwardKinematics(model, data, q)
    dirs, points, types = [], [], []
    for k in range(1, model.njoints):
        axis, jtype = _joint_axis(model.joints[k])
        M = data.oMi[k]
        dirs.append(M.rotation @ axis)
        points.append(M.translation)
        types.append(jtype)
    if model.frames[tcp_frame].parentJoint != model.njoints - 1:
        raise ValueError(f"{name}: the TCP frame {model.frames[tcp_frame].name!r} is not on the last joint")
    return dh_from_axes(np.array(dirs), np.array(points), types, data.oMf[tcp_frame].homogeneous,
                        convention, name=name)


ROBOT_DATA = "example-robot-data"     # the distribution that ships the URDFs, and its folder's name


def example_robot_data_dir() -> Path:
    """The robots/ folder of the installed example-robot-data distribution (its URDFs and meshes),
    found among the files the distribution records (wherever its build put them: share/ of a
    prefix inside site-packages, today); FileNotFoundError if it is not installed or has none."""
    try:
        dist = distribution(ROBOT_DATA)
    except PackageNotFoundError:
        uses = [name for name in robot_names() if (builtin_spec(name).urdf or "").startswith(f"{PACKAGE}{ROBOT_DATA}/")]
        raise FileNotFoundError(f"{ROBOT_DATA} is not installed (needed for the built-in "
                                f"{', '.join(uses)}): pip install {ROBOT_DATA}") from None
    for file in dist.files or ():       # None: installed without a record of its files
        parts = file.parts
        for i in range(len(parts) - 2):
            if parts[i:i + 2] == (ROBOT_DATA, "robots"):
                root = Path(str(dist.locate_file(PurePosixPath(*parts[:i + 2]))))
                if root.is_dir():
                    return root
    raise FileNotFoundError(f"the installed {ROBOT_DATA} lists no folder {ROBOT_DATA}/robots among its "
                            "files: reinstall it (pip install --force-reinstall example-robot-data)")


def _shown(names: list[str]) -> str:
    return ", ".join(names if len(names) <= 8 else names[:3] + ["...", names[-1]])


def _joints_out_of_range(path: Path, to: str, names: list[str]) -> ValueError:
    count = f"{len(names)} moving joints ({_shown(names)})" if names else "no moving joint"
    return ValueError(f"URDF '{path}': the chain from the base to {to!r} has {count}; the FMUs take arms of "
                      f"1..{MAX_JOINTS} joints")


# The numbers a link or joint of a URDF gives, by element: urdfdom drops an <inertial> whose mass is
# "nan" or negative without a word (the link then weighs nothing), and a NaN origin or limit would
# reach the dynamics unseen.
_URDF_NUMBERS = {"origin": ("xyz", "rpy"), "axis": ("xyz",), "mass": ("value",),
                 "inertia": ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), "limit": ("lower", "upper", "effort", "velocity")}
_URDF_NOT_NEGATIVE = {"mass": ("value",), "inertia": ("ixx", "iyy", "izz"), "limit": ("effort", "velocity")}


def _check_urdf_numbers(path: Path, kind: str, element, tag) -> None:
    """ValueError naming the file, the link or joint and the attribute of a number in it that is not
    finite, or negative where a mass, a principal moment of inertia or a limit of effort or velocity
    cannot be."""
    name = element.get("name", "?")
    for child in element.iter():
        child_tag = tag(child)
        for attribute in _URDF_NUMBERS.get(child_tag, ()):
            text = child.get(attribute)
            if text is None:
                continue
            try:
                values = [float(v) for v in text.split()]
            except ValueError:
                values = [math.nan]
            if not all(math.isfinite(v) for v in values):
                raise ValueError(f"URDF '{path}': {kind} {name!r}: <{child_tag} {attribute}=\"{text[:40]}\"> is not "
                                 "a finite number")
            if attribute in _URDF_NOT_NEGATIVE.get(child_tag, ()) and any(v < 0 for v in values):
                raise ValueError(f"URDF '{path}': {kind} {name!r}: <{child_tag} {attribute}=\"{text[:40]}\"> is "
                                 "negative")


def _check_urdf_chains(path: Path, tcp_frame: str | None) -> None:
    """Refuse, from the URDF's XML alone (a streamed parse, before pinocchio builds anything), a tree
    deeper than MAX_URDF_DEPTH joints and an arm the FMUs do not take: a chain to tcp_frame (a link's
    or a joint's name) of other than 1..MAX_JOINTS moving joints, or, without tcp_frame, a tree whose
    every chain to a tip has more. (pinocchio's default TCP frame, its last, is on one of those
    chains; which one, only the built model tells: load_urdf checks that one.)"""
    import xml.etree.ElementTree as ET
    up: dict[str, tuple[str, str, bool]] = {}        # child link -> (joint, parent link, moving)
    links: list[str] = []
    def tag(element) -> str:                   # without a namespace, where the file declares one
        return element.tag.rsplit("}", 1)[-1] if isinstance(element.tag, str) else ""

    try:
        for _, element in ET.iterparse(path, events=("end",)):
            kind = tag(element)
            ends = {tag(e): e.get("link", "") for e in element if tag(e) in ("parent", "child")}
            if kind in ("link", "joint"):
                _check_urdf_numbers(path, kind, element, tag)
            if kind == "link" and element.get("name") is not None:
                links.append(element.get("name"))
            elif kind == "joint" and len(ends) == 2:     # not a <transmission>'s <joint>
                up[ends["child"]] = (element.get("name", ""), ends["parent"], element.get("type", "fixed") != "fixed")
            if kind in ("link", "joint"):
                element.clear()          # its children are read: memory stays small on a large file
    except ET.ParseError as exc:
        raise ValueError(f"URDF '{path}' is not well-formed XML: {exc}") from None
    reach: dict[str, tuple[int, int]] = {}     # link -> (joints, moving joints) from the root to it

    def joints_to(link: str) -> tuple[int, int]:
        walk, at = [], link
        while at not in reach and at in up:
            if len(walk) > len(up):
                raise ValueError(f"URDF '{path}': its joints make a loop through link {link!r}")
            walk.append(at)
            at = up[at][1]
        joints, moving = reach.setdefault(at, (0, 0))     # the root's, or a link's already known
        for name in reversed(walk):
            joints, moving = joints + 1, moving + up[name][2]
            reach[name] = (joints, moving)
        return reach[link]

    def moving_names(link: str) -> list[str]:
        names = []
        while link in up:
            joint, link, moving = up[link]
            names += [joint] if moving else []
        return names[::-1]

    for link in links:
        if joints_to(link)[0] > MAX_URDF_DEPTH:
            raise ValueError(f"URDF '{path}': more than {MAX_URDF_DEPTH} joints from the base to link {link!r} (the "
                             f"FMUs take arms of 1..{MAX_JOINTS} joints)")
    if tcp_frame is not None:
        by_joint = {joint: child for child, (joint, _, _) in up.items()}
        tcp_link = tcp_frame if tcp_frame in reach else by_joint.get(tcp_frame)
        if tcp_link is not None and not 1 <= joints_to(tcp_link)[1] <= MAX_JOINTS:
            raise _joints_out_of_range(path, tcp_frame, moving_names(tcp_link))
        return
    parents = {parent for _, parent, _ in up.values()}
    tips = [link for link in links if link not in parents]
    if tips and all(joints_to(t)[1] > MAX_JOINTS for t in tips):
        shortest = min(tips, key=lambda t: joints_to(t)[1])
        raise _joints_out_of_range(path, shortest, moving_names(shortest))


def load_urdf(path: os.PathLike | str, tcp_frame: str | None = None, name: str | None = None,
              dh_convention: int = STANDARD) -> Robot:
    """A robot from a URDF file: its revolute/prismatic chain, other moving joints (fingers) locked,
    and its DH table (dh_convention) derived exactly from the chain's joint axes (dh_from_model).
    ValueError naming the file for an arm the FMUs do not take (other than 1..MAX_JOINTS joints
    from the base to the TCP frame), refused before the model is built where the XML tells."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"URDF {path} does not exist")
    _check_urdf_chains(path, tcp_frame)
    full = pin.buildModelFromUrdf(str(path))
    # keep the chain from the base to the TCP frame; lock everything else
    frame_name = tcp_frame or full.frames[-1].name
    if not full.existFrame(frame_name):
        raise ValueError(f"{path.name}: no frame named {frame_name!r}")
    tip = full.frames[full.getFrameId(frame_name)].parentJoint
    chain = set()
    while tip > 0:
        chain.add(tip)
        tip = full.parents[tip]
    if not 1 <= len(chain) <= MAX_JOINTS:
        raise _joints_out_of_range(path, frame_name, [full.names[j] for j in sorted(chain)])
    locked = [j for j in range(1, full.njoints) if j not in chain]
    model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
    tcp = model.getFrameId(frame_name)
    if model.nq != model.njoints - 1:
        raise ValueError(f"{path.name}: the chain to {frame_name!r} has a joint that is not a 1-DoF revolute or "
                         "prismatic one (a continuous joint, a floating base?)")
    effort = np.where(np.isfinite(model.effortLimit) & (model.effortLimit > 0), model.effortLimit, 50.0)
    label = name or path.stem
    try:
        dh, dh_base = dh_from_model(model, tcp, dh_convention, name=label)
    except ValueError as exc:       # a degenerate axis or point of the file's chain
        raise ValueError(f"URDF '{path}': {exc}") from None
    return Robot(name=label, model=model, tcp_frame=tcp, drive=_default_drive(model.nq, effort / 2),
                 lower=np.array(model.lowerPositionLimit), upper=np.array(model.upperPositionLimit), dh=dh,
                 source=str(path), estimates="drive train (gear, motor, friction, armature)", dh_base=dh_base)


def urdf_file(urdf: str) -> Path:
    """The file a robot table's urdf names: a path, or a package:// URL of example-robot-data's files
    (package://example-robot-data/robots/..., as its URDFs name their meshes); FileNotFoundError if
    the distribution is not installed."""
    if not urdf.startswith(PACKAGE):
        return Path(urdf)
    package, _, rest = urdf[len(PACKAGE):].partition("/")
    if package != ROBOT_DATA:
        raise ValueError(f"{urdf!r}: the package:// URDFs known are {ROBOT_DATA}'s")
    return example_robot_data_dir().parent / rest


def robot_from_spec(spec: RobotSpec) -> Robot:
    """The Robot a robot table describes (harness.model.robot_table: a cell file's [robot], or a
    built-in's), with its identified DH table where it has one."""
    robot = _described_robot(spec)
    if spec.identified_dh is None:
        return robot
    from dataclasses import replace
    return replace(robot, dh=spec.identified_dh, dh_base=np.array(spec.identified_base, float).reshape(4, 4),
                   source=f"{robot.source}; DH table identified on the arm")


def _described_robot(spec: RobotSpec) -> Robot:
    if spec.name:
        return load_robot(spec.name)
    if spec.urdf:
        robot = load_urdf(urdf_file(spec.urdf), spec.tcp_frame, name=spec.robot_name, dh_convention=spec.convention)
        if spec.dh is not None:     # the maker's table (the UR arms': the same levers, tests/test_urdf_dh.py), its base fitted
            robot.dh, robot.dh_base = spec.dh, None
        return robot
    chain = spec.dh
    if chain is None:
        raise ValueError("a robot spec names a built-in robot, a URDF or a DH table; this one none")
    n = chain.n_joints
    masses = spec.masses or (DEFAULT_MASS,) * n
    limits = np.array(spec.limits if spec.limits else [DEFAULT_LIMITS[t] for t in chain.joint_type], float)
    model, tcp = model_from_dh(chain, masses, radius=spec.link_radius, coms=spec.coms)
    estimates = spec.estimates or ("link inertias, drive train" + ("" if spec.masses else ", link masses") +
                                   ("" if spec.limits else ", joint limits"))
    rated = spec.rated_torques or np.full(n, DH_RATED_TORQUE)
    return Robot(name=spec.robot_name or chain.name, model=model, tcp_frame=tcp, drive=_default_drive(n, rated),
                 lower=limits[:, 0].copy(), upper=limits[:, 1].copy(), dh=chain,
                 source=spec.source or "DH table of the cell file", estimates=estimates, dh_base=np.eye(4))


def load_robot(name_or_path: str) -> Robot:
    """A built-in robot by name (see robot_names(): each a robot table, built by robot_from_spec) or
    a URDF by path."""
    key = str(name_or_path).lower()
    if key in robot_names():
        return robot_from_spec(builtin_spec(key))
    if key.endswith(".urdf") or Path(name_or_path).is_file():
        return load_urdf(name_or_path)
    raise ValueError(f"unknown robot {name_or_path!r}: give one of {', '.join(robot_names())} or a URDF path")
