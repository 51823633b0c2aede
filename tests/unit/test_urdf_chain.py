"""Tests of hybrid_vs.urdf_chain: URDF parsing, rpy convention, and the PyKDL chain conventions."""
import math

import numpy as np
import PyKDL
import pytest
from scipy.spatial.transform import Rotation

from hybrid_vs.transforms import rpy_to_matrix, transform_from_xyz_rpy
from hybrid_vs.urdf_chain import (
    UrdfModel,
    chain_fixed_transform,
    frame_to_matrix,
    kdl_chain,
    matrix_to_frame,
)

# A small tree: a -> b (fixed) -> c (revolute, tilted axis) -> d (prismatic) -> e (fixed),
# and a side branch b -> s (continuous, default origin and axis).
SMALL_URDF = """<?xml version="1.0"?>
<robot name="small">
  <link name="a"/><link name="b"/><link name="c"/><link name="d"/><link name="e"/><link name="s"/>
  <joint name="a_b" type="fixed">
    <parent link="a"/><child link="b"/>
    <origin xyz="0.1 -0.2 0.3" rpy="0.4 -0.5 0.6"/>
  </joint>
  <joint name="b_c" type="revolute">
    <parent link="b"/><child link="c"/>
    <origin xyz="0.5 0.0 -0.1" rpy="-1.2 0.3 2.0"/>
    <axis xyz="0 1 1"/>
    <limit lower="-1.5" upper="2.5" velocity="3.0" effort="10"/>
  </joint>
  <joint name="c_d" type="prismatic">
    <parent link="c"/><child link="d"/>
    <origin xyz="0 0.2 0" rpy="0 0 0.7"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.4" velocity="0.1" effort="10"/>
  </joint>
  <joint name="d_e" type="fixed">
    <parent link="d"/><child link="e"/>
    <origin xyz="0 0 0.05" rpy="3.141592653589793 0 0"/>
  </joint>
  <joint name="b_s" type="continuous">
    <parent link="b"/><child link="s"/>
  </joint>
</robot>
"""


@pytest.fixture(scope="module")
def small() -> UrdfModel:
    return UrdfModel.from_string(SMALL_URDF)


def _kdl_fk(chain: PyKDL.Chain, q) -> np.ndarray:
    q_kdl = PyKDL.JntArray(chain.getNrOfJoints())
    for i, value in enumerate(q):
        q_kdl[i] = value
    frame = PyKDL.Frame()
    assert PyKDL.ChainFkSolverPos_recursive(chain).JntToCart(q_kdl, frame) >= 0
    return frame_to_matrix(frame)


def _homogeneous(R=np.eye(3), p=np.zeros(3)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def test_rpy_matches_scipy_fixed_axis_xyz():
    rng = np.random.default_rng(3)
    for rpy in rng.uniform(-math.pi, math.pi, size=(200, 3)):
        expected = Rotation.from_euler("xyz", rpy).as_matrix()  # extrinsic x, y, z = Rz Ry Rx
        np.testing.assert_allclose(rpy_to_matrix(rpy), expected, atol=1e-14)


def test_rpy_single_axes():
    angle = 0.3
    c, s = math.cos(angle), math.sin(angle)
    np.testing.assert_allclose(rpy_to_matrix((angle, 0, 0)), [[1, 0, 0], [0, c, -s], [0, s, c]], atol=1e-15)
    np.testing.assert_allclose(rpy_to_matrix((0, angle, 0)), [[c, 0, s], [0, 1, 0], [-s, 0, c]], atol=1e-15)
    np.testing.assert_allclose(rpy_to_matrix((0, 0, angle)), [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-15)


def test_frame_matrix_round_trip():
    T = transform_from_xyz_rpy([0.1, 0.2, -0.3], [0.7, -0.2, 1.9])
    frame = matrix_to_frame(T)
    assert frame.p[0] == pytest.approx(0.1) and frame.p[2] == pytest.approx(-0.3)
    np.testing.assert_allclose(frame_to_matrix(frame), T, atol=1e-15)
    # KDL's own rpy constructor agrees with the URDF convention.
    np.testing.assert_allclose(frame_to_matrix(PyKDL.Frame(PyKDL.Rotation.RPY(0.7, -0.2, 1.9))),
                               transform_from_xyz_rpy([0, 0, 0], [0.7, -0.2, 1.9]), atol=1e-15)
    with pytest.raises(ValueError):
        matrix_to_frame(np.eye(3))


def test_parse_joints(small):
    assert small.name == "small"
    assert small.links == ("a", "b", "c", "d", "e", "s")
    b_c = small.joint("b_c")
    assert (b_c.name, b_c.type, b_c.parent, b_c.child) == ("b_c", "revolute", "b", "c")
    np.testing.assert_allclose(b_c.axis, np.array([0, 1, 1]) / math.sqrt(2))
    np.testing.assert_allclose(b_c.origin, transform_from_xyz_rpy([0.5, 0, -0.1], [-1.2, 0.3, 2.0]))
    assert (b_c.lower, b_c.upper, b_c.velocity) == (-1.5, 2.5, 3.0)
    b_s = small.joint("b_s")
    assert b_s.type == "continuous" and b_s.lower is None and b_s.upper is None
    np.testing.assert_allclose(b_s.origin, np.eye(4))
    np.testing.assert_allclose(b_s.axis, [1, 0, 0])  # URDF default axis
    assert all(j.child != "a" for j in small.joints)  # the root
    with pytest.raises(ValueError, match="nope"):
        small.joint("nope")


def test_chain_joints_order_and_errors(small):
    assert [j.name for j in small.chain_joints("a", "e")] == ["a_b", "b_c", "c_d", "d_e"]
    assert [j.name for j in small.chain_joints("b", "d")] == ["b_c", "c_d"]
    assert small.chain_joints("c", "c") == []
    with pytest.raises(ValueError, match="'a'.*'missing'"):
        small.chain_joints("a", "missing")
    with pytest.raises(ValueError, match="'s'.*'e'"):  # s is a sibling branch, not an ancestor
        small.chain_joints("s", "e")
    with pytest.raises(ValueError, match="'e'.*'a'"):  # reversed
        small.chain_joints("e", "a")


def test_fixed_joints_compose(small):
    only_fixed = UrdfModel.from_string(SMALL_URDF.replace('type="revolute"', 'type="fixed"')
                                       .replace('type="prismatic"', 'type="fixed"'))
    expected = (transform_from_xyz_rpy([0.1, -0.2, 0.3], [0.4, -0.5, 0.6])
                @ transform_from_xyz_rpy([0.5, 0.0, -0.1], [-1.2, 0.3, 2.0])
                @ transform_from_xyz_rpy([0, 0.2, 0], [0, 0, 0.7])
                @ transform_from_xyz_rpy([0, 0, 0.05], [math.pi, 0, 0]))
    chain = kdl_chain(only_fixed, "a", "e")
    assert chain.getNrOfSegments() == 4 and chain.getNrOfJoints() == 0
    np.testing.assert_allclose(_kdl_fk(chain, []), expected, atol=1e-14)
    np.testing.assert_allclose(chain_fixed_transform(only_fixed, "a", "e"), expected, atol=1e-14)
    np.testing.assert_allclose(chain_fixed_transform(small, "a", "b"), small.joint("a_b").origin)
    with pytest.raises(ValueError, match="b_c"):
        chain_fixed_transform(small, "a", "e")


def test_kdl_chain_joint_conventions(small):
    """child frame = parent frame @ origin @ motion(axis in joint frame, q)."""
    chain = kdl_chain(small, "a", "e")
    assert chain.getNrOfSegments() == 4 and chain.getNrOfJoints() == 2
    assert chain.getSegment(1).getName() == "c" and chain.getSegment(1).getJoint().getName() == "b_c"
    assert chain.getSegment(0).getJoint().getTypeName() == "Fixed"
    rng = np.random.default_rng(5)
    axis = np.array([0, 1, 1]) / math.sqrt(2)
    for q_rev, q_pri in zip(rng.uniform(-3, 3, 50), rng.uniform(0, 0.4, 50)):
        expected = (small.joint("a_b").origin
                    @ small.joint("b_c").origin @ _homogeneous(R=Rotation.from_rotvec(axis * q_rev).as_matrix())
                    @ small.joint("c_d").origin @ _homogeneous(p=[q_pri, 0, 0])
                    @ small.joint("d_e").origin)
        np.testing.assert_allclose(_kdl_fk(chain, [q_rev, q_pri]), expected, atol=1e-13)


def test_malformed_urdf_raises(tmp_path):
    with pytest.raises(ValueError, match="XML"):
        UrdfModel.from_string("<robot><link name='a'></robot>")
    with pytest.raises(ValueError, match="unknown link 'ghost'"):
        UrdfModel.from_string(SMALL_URDF.replace('<child link="e"/>', '<child link="ghost"/>'))
    with pytest.raises(ValueError, match="two joints"):
        UrdfModel.from_string(SMALL_URDF.replace('<child link="s"/>', '<child link="c"/>'))
    with pytest.raises(ValueError, match="unsupported"):
        UrdfModel.from_string(SMALL_URDF.replace('type="continuous"', 'type="floating"'))
    with pytest.raises(ValueError, match="rpy"):
        UrdfModel.from_string(SMALL_URDF.replace('rpy="0 0 0.7"', 'rpy="0 0"'))
    path = tmp_path / "small.urdf"
    path.write_text(SMALL_URDF)
    assert [j.name for j in UrdfModel.from_file(path).chain_joints("a", "e")] == ["a_b", "b_c", "c_d", "d_e"]
