"""dh_from_axes against pinocchio: random arms built from axis lines (skew, parallel, intersecting,
coincident axes, prismatic joints), both DH conventions; the chain's joint axes and TCP at random q
must agree with pinocchio's forward kinematics of the same arm to 1e-9."""
import numpy as np
import pinocchio as pin
import pytest

from harness.model.axes_dh import dh_from_axes
from harness.model.dh import MODIFIED, PRISMATIC, STANDARD, joint_axes

TOL = 1e-9


def _unit(v):
    return v / np.linalg.norm(v)


def random_arm(rng, n, kinds):
    """Axis lines (directions, points) of an n-joint arm; kinds[k] says how axis k+1 sits on axis k:
    'skew', 'parallel', 'intersect', 'coincident' or 'antiparallel'."""
    dirs, points = [_unit(rng.normal(size=3))], [rng.normal(size=3) * 0.3]
    for k in range(1, n):
        kind = kinds[k - 1]
        z, p = dirs[-1], points[-1]
        if kind == "parallel":
            d, q = z.copy(), p + rng.normal(size=3) * 0.3
        elif kind == "antiparallel":
            d, q = -z, p + rng.normal(size=3) * 0.3
        elif kind == "intersect":
            d = _unit(rng.normal(size=3))
            q = p + z * rng.normal() * 0.3 + d * rng.normal() * 0.3
        elif kind == "coincident":
            d, q = z.copy(), p + z * rng.normal() * 0.3
        else:
            d, q = _unit(rng.normal(size=3)), p + rng.normal(size=3) * 0.3
        dirs.append(d)
        points.append(q)
    return np.array(dirs), np.array(points)


def pinocchio_arm(dirs, points, types, tcp):
    """The oracle: joint k at points[k] with world-aligned frames at q = 0, turning about (sliding
    along) dirs[k]; the TCP a frame on the last joint."""
    model = pin.Model()
    parent, placed = 0, np.zeros(3)
    for k, (z, p, t) in enumerate(zip(dirs, points, types)):
        joint = pin.JointModelPrismaticUnaligned(z) if t == PRISMATIC else pin.JointModelRevoluteUnaligned(z)
        parent = model.addJoint(parent, joint, pin.SE3(np.eye(3), p - placed), f"j{k}")
        model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
        placed = p
    frame = model.addFrame(pin.Frame("tcp", parent, 0, pin.SE3(np.eye(3), -placed) * pin.SE3(tcp),
                                     pin.FrameType.OP_FRAME))
    return model, frame


def random_tcp(rng, points):
    R = pin.Quaternion(_unit(rng.normal(size=4))).matrix()
    return pin.SE3(R, points[-1] + rng.normal(size=3) * 0.2).homogeneous


def assert_same_arm(chain, B, model, frame, rng, samples=5):
    data = model.createData()
    for _ in range(samples):
        q = rng.uniform(-2.5, 2.5, model.nq)
        pin.framesForwardKinematics(model, data, q)
        dirs, pts, T = joint_axes(chain, q)
        assert np.abs(B @ T - data.oMf[frame].homogeneous).max() < TOL
        for k in range(model.nq):
            M = data.oMi[k + 1]
            z_oracle = M.rotation @ model.joints[k + 1].extract().axis
            z = B[:3, :3] @ dirs[k]
            assert np.abs(z - z_oracle).max() < TOL
            # the chain's point lies on the oracle's axis line
            off = B[:3, :3] @ pts[k] + B[:3, 3] - M.translation
            assert np.linalg.norm(np.cross(off, z_oracle)) < TOL


KINDS = ["skew", "parallel", "intersect", "coincident", "antiparallel"]


@pytest.mark.parametrize("convention", [STANDARD, MODIFIED])
@pytest.mark.parametrize("seed", range(6))
def test_random_arms_match_pinocchio(convention, seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))
    kinds = [KINDS[(seed + k) % len(KINDS)] if rng.random() < 0.7 else "skew" for k in range(n - 1)]
    dirs, points = random_arm(rng, n, kinds)
    types = [PRISMATIC if rng.random() < 0.25 else 0 for _ in range(n)]
    tcp = random_tcp(rng, points)
    chain, B = dh_from_axes(dirs, points, types, tcp, convention)
    assert chain.convention == convention and chain.joint_type == tuple(types)
    assert_same_arm(chain, B, *pinocchio_arm(dirs, points, types, tcp), rng)


@pytest.mark.parametrize("convention", [STANDARD, MODIFIED])
def test_every_kind_of_neighbour(convention):
    """Each pair kind in one arm, with prismatic joints on either side of a parallel pair."""
    rng = np.random.default_rng(42)
    kinds = ["parallel", "intersect", "coincident", "skew", "antiparallel", "parallel", "intersect"]
    dirs, points = random_arm(rng, len(kinds) + 1, kinds)
    types = [0, PRISMATIC, 0, 0, PRISMATIC, 0, 0, PRISMATIC]
    tcp = random_tcp(rng, points)
    chain, B = dh_from_axes(dirs, points, types, tcp, convention)
    assert_same_arm(chain, B, *pinocchio_arm(dirs, points, types, tcp), rng, samples=10)


def test_parallel_axes_take_the_normal_through_the_previous_origin():
    """Standard convention, three parallel axes: d = 0 on each parallel pair (the documented choice)."""
    dirs = np.array([[0, 0, 1.0], [0, 1.0, 0], [0, 1.0, 0], [0, 1.0, 0]])
    points = np.array([[0, 0, 0.0], [0, 0.1, 0.3], [0.4, 0.2, 0.3], [0.8, -0.1, 0.3]])
    chain, B = dh_from_axes(dirs, points, [0] * 4, pin.SE3(np.eye(3), np.array([0.8, 0, 0.3])).homogeneous)
    assert chain.d[1] == pytest.approx(0, abs=TOL) and chain.d[2] == pytest.approx(0, abs=TOL)
    assert abs(chain.a[1]) == pytest.approx(0.4) and abs(chain.a[2]) == pytest.approx(0.4)
    assert chain.d[0] == pytest.approx(0.3) and chain.a[0] == pytest.approx(0, abs=TOL)
    np.testing.assert_allclose(B, np.eye(4), atol=TOL)


def test_given_base_frame_is_used_and_checked():
    rng = np.random.default_rng(3)
    dirs, points = random_arm(rng, 4, ["skew"] * 3)
    tcp = random_tcp(rng, points)
    z = dirs[0]
    x = _unit(np.cross(z, [1.0, 2.0, 3.0]))
    base = np.eye(4)
    base[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    base[:3, 3] = points[0] + 0.2 * z
    chain, B = dh_from_axes(dirs, points, [0] * 4, tcp, MODIFIED, base=base)
    np.testing.assert_allclose(B, base)
    assert_same_arm(chain, B, *pinocchio_arm(dirs, points, [0] * 4, tcp), rng)
    base[:3, 3] += x * 0.01
    with pytest.raises(ValueError, match="base"):
        dh_from_axes(dirs, points, [0] * 4, tcp, base=base)


@pytest.mark.parametrize("bad, match", [
    (dict(directions=np.zeros((2, 3))), r"joint 1's axis: its direction \(0, 0, 0\) has no length"),
    (dict(directions=[[0, 0, 1.0], [np.nan, 0, 1]]), r"joint 2's axis: its direction \(nan, 0, 1\) is not finite"),
    (dict(directions=[[0, 0, 1.0], [0, 1e-300, 0]]), r"joint 2's axis: its direction .* has no length"),
    (dict(points=[[0, 0, 0], [0, 1e300, 0]]), r"joint 2's axis passes through \(0, 1e\+300, 0\): more than 1000 m"),
    (dict(points=[[0, 0, 0], [0, np.inf, 0]]), r"joint 2's axis passes through \(0, inf, 0\): not a finite point"),
    (dict(joint_types=[0, 2]), "joint_types"),
    (dict(tcp=np.diag([1.0, 1.0, -1.0, 1.0])), "the TCP pose: its rotation is not a proper rotation"),
    (dict(tcp=np.full((4, 4), np.nan)), "the TCP pose: expected a finite 4x4 transform, got one that is not finite"),
    (dict(convention=2), "convention"),
    (dict(points=np.zeros((3, 3))), "points"),
])
def test_bad_input_is_refused(bad, match):
    """Degenerate numbers (a zero or NaN axis, a point at 1e300 m) are a ValueError naming the joint,
    never numpy's "Singular matrix" from a frame's inverse."""
    args = dict(directions=np.eye(3)[:2], points=np.zeros((2, 3)), joint_types=[0, 0], tcp=np.eye(4))
    args.update(bad)
    with pytest.raises(ValueError, match=match):
        dh_from_axes(**args)


@pytest.mark.parametrize("tilt", [1.01e-9, 3e-9, 1e-8, 2.7e-8, 1e-6])
@pytest.mark.parametrize("convention", [STANDARD, MODIFIED])
def test_axes_a_hair_from_parallel_give_the_exact_table_or_say_why_not(tilt, convention):
    """Axes tilted by 1e-9..1e-6 rad (a URDF's pi/2 rounded to 8 digits is 2.7e-8 off) are not
    parallel, and their common normal lies 0.4 m / tilt away: the exact table, where doubles hold it
    to 1e-8 m, else a ValueError naming the joints. Never a ZeroDivisionError (1 - cos^2 of the angle
    rounded to zero), numpy's "Singular matrix" or an internal ArithmeticError."""
    dirs = np.array([[0, 0, 1.0], [0, 1, 0], [0, 1, tilt], [1, 0, 0]])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    points = np.array([[0, 0, 0], [0, 0, 0.3], [0, 0, 0.7], [0, 0.1, 0.7]])
    tcp = np.eye(4)
    tcp[:3, 3] = [0.2, 0.1, 0.8]
    try:
        chain, B = dh_from_axes(dirs, points, [0] * 4, tcp, convention)
    except ValueError as exc:
        assert tilt < 1e-7 and str(exc).startswith(f"joints 2 and 3: their axes are {tilt:.3g} rad from parallel")
        return
    assert max(abs(v) for v in chain.d) > 0.4 / tilt / 2          # the common normal, far along the axes
    model, frame = pinocchio_arm(dirs, points, [0] * 4, tcp)
    data = model.createData()
    for q in np.random.default_rng(0).uniform(-2.5, 2.5, (5, 4)):
        pin.framesForwardKinematics(model, data, q)
        assert np.abs(B @ joint_axes(chain, q)[2] - data.oMf[frame].homogeneous).max() < 1e-6
