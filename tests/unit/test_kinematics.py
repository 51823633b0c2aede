"""Tests of hybrid_vs.kinematics: DH FK, closed-form IK, limits, and the URDF/KDL-based IKSolver."""
import dataclasses
import math
from pathlib import Path

import numpy as np
import PyKDL
import pytest
import yaml

from hybrid_vs import kinematics
from hybrid_vs.kinematics import (
    IKSolver,
    analytic_ik,
    forward_kinematics,
    ik_benchmark,
    load_ur_model,
    pose_error,
    wrap_to_limits,
)
from hybrid_vs.urdf_chain import UrdfModel, chain_fixed_transform, frame_to_matrix, kdl_chain

REPO = Path(__file__).resolve().parents[2]
WORKCELL_URDF = REPO / "urdf" / "workcell.urdf"
PI = math.pi

# The inverted UR10 in the ros-industrial ur_description (DH-style) layout, plus a tip 0.26 m along tool0 z.
TEST_URDF = """<?xml version="1.0"?>
<robot name="test_cell">
  <link name="world"/><link name="base_link"/><link name="base_link_inertia"/><link name="base"/>
  <link name="shoulder_link"/><link name="upper_arm_link"/><link name="forearm_link"/>
  <link name="wrist_1_link"/><link name="wrist_2_link"/><link name="wrist_3_link"/>
  <link name="flange"/><link name="tool0"/><link name="tip"/>
  <joint name="world_to_base_link" type="fixed">
    <parent link="world"/><child link="base_link"/>
    <origin xyz="-0.7 0 1.4" rpy="3.141592653589793 0 0"/>
  </joint>
  <joint name="base_link-base_link_inertia" type="fixed">
    <parent link="base_link"/><child link="base_link_inertia"/>
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
  </joint>
  <joint name="base_link-base_fixed_joint" type="fixed">
    <parent link="base_link"/><child link="base"/>
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
  </joint>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link_inertia"/><child link="shoulder_link"/>
    <origin xyz="0 0 0.1273" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="2.0944" effort="330"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="2.0944" effort="330"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="-0.612 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="3.1416" effort="150"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/><child link="wrist_1_link"/>
    <origin xyz="-0.5723 0 0.163941" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.1416" effort="54"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin xyz="0 -0.1157 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.1416" effort="54"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin xyz="0 0.0922 0" rpy="1.5707963267948966 3.141592653589793 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.1416" effort="54"/>
  </joint>
  <joint name="wrist_3-flange" type="fixed">
    <parent link="wrist_3_link"/><child link="flange"/>
    <origin xyz="0 0 0" rpy="0 -1.5707963267948966 -1.5707963267948966"/>
  </joint>
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/><child link="tool0"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 1.5707963267948966"/>
  </joint>
  <joint name="tool0_to_tip" type="fixed">
    <parent link="tool0"/><child link="tip"/>
    <origin xyz="0 0 0.26" rpy="0 0 0"/>
  </joint>
</robot>
"""


@pytest.fixture(scope="module")
def model():
    return load_ur_model()


@pytest.fixture(scope="module")
def urdf():
    return UrdfModel.from_string(TEST_URDF)


@pytest.fixture(scope="module")
def solver(urdf, model):
    return IKSolver(urdf, "world", "tip", ur_model=model)


def random_q(rng, model, n=None):
    size = None if n is None else (n, 6)
    return rng.uniform(model.lower, model.upper, size=size)


def reference_dh_fk(q, d, a, alpha):
    """Independent DH product: explicit Rz(theta) Tz(d) Tx(a) Rx(alpha) factors."""
    def rot_z(t):
        return np.array([[math.cos(t), -math.sin(t), 0, 0], [math.sin(t), math.cos(t), 0, 0],
                         [0, 0, 1, 0], [0, 0, 0, 1]])

    def rot_x(t):
        return np.array([[1, 0, 0, 0], [0, math.cos(t), -math.sin(t), 0],
                         [0, math.sin(t), math.cos(t), 0], [0, 0, 0, 1]])

    def trans(x, y, z):
        T = np.eye(4)
        T[:3, 3] = (x, y, z)
        return T

    T = np.eye(4)
    for qi, di, ai, al in zip(q, d, a, alpha):
        T = T @ rot_z(qi) @ trans(0, 0, di) @ trans(ai, 0, 0) @ rot_x(al)
    return T


def same_angles(q_a, q_b, tol):
    return bool(np.all(np.abs(np.remainder(np.asarray(q_a) - q_b + PI, 2 * PI) - PI) < tol))


# --------------------------------------------------------------------------- model / config


def test_load_default_model(model):
    assert model.joint_names == ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                                 "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
    np.testing.assert_allclose(model.d, [0.1273, 0.0, 0.0, 0.163941, 0.1157, 0.0922])
    np.testing.assert_allclose(model.a, [0.0, -0.612, -0.5723, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(model.upper[2], PI)
    np.testing.assert_allclose(model.lower[2], -PI)
    np.testing.assert_allclose(model.velocity_limit[0], 2.0944)
    assert model.acceleration_limit.shape == (6,)
    with pytest.raises(ValueError):
        model.d[0] = 1.0  # read-only
    with pytest.raises(dataclasses.FrozenInstanceError):
        model.d = np.zeros(6)


def test_load_model_from_path(tmp_path):
    text = kinematics.DEFAULT_CONFIG_PATH.read_text()
    path = tmp_path / "ur.yaml"
    path.write_text(text.replace("d: [0.1273,", "d: [0.2,"))
    assert load_ur_model(path).d[0] == pytest.approx(0.2)
    path.write_text(text.replace("velocity:", "speed:"))
    with pytest.raises(ValueError, match="velocity"):
        load_ur_model(path)
    path.write_text(text.replace("alpha: [1.5707963267948966,", "alpha: [1.0,"))
    with pytest.raises(ValueError, match="UR structure"):
        load_ur_model(path)


# --------------------------------------------------------------------------- forward kinematics


def test_fk_zero_pose(model):
    T = forward_kinematics(np.zeros(6))
    d, a = model.d, model.a
    # q = 0: arm stretched along base -x, tool0 z along base -y, tool0 axes = Rx(pi/2).
    np.testing.assert_allclose(T[:3, 3], [a[1] + a[2], -(d[3] + d[5]), d[0] - d[4]], atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], [-1.1843, -0.256141, 0.0116], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-12)


def test_fk_upright_pose(model):
    # q = (0, -pi/2, 0, -pi/2, 0, 0): upper arm and forearm straight up, tool0 z along base -y.
    T = forward_kinematics([0, -PI / 2, 0, -PI / 2, 0, 0], model)
    d, a = model.d, model.a
    np.testing.assert_allclose(T[:3, 3], [0, -(d[3] + d[5]), d[0] - a[1] - a[2] + d[4]], atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], [0, -0.256141, 1.4273], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], [[-1, 0, 0], [0, 0, -1], [0, -1, 0]], atol=1e-12)


def test_fk_matches_independent_dh(model):
    rng = np.random.default_rng(11)
    for q in random_q(rng, model, 300):
        np.testing.assert_allclose(forward_kinematics(q, model),
                                   reference_dh_fk(q, model.d, model.a, model.alpha), atol=1e-12)


def test_fk_one_argument_public_contract(model):
    q = np.array([0.1, -0.8, 1.2, -0.5, 1.4, 0.3])
    np.testing.assert_allclose(kinematics.forward_kinematics(q), forward_kinematics(q, model), atol=0)
    assert kinematics.default_ur_model() is kinematics.default_ur_model()
    with pytest.raises(ValueError):
        forward_kinematics(np.zeros(5))


# --------------------------------------------------------------------------- analytic IK


def test_analytic_ik_round_trip(model):
    rng = np.random.default_rng(12)
    counts = []
    for q in random_q(rng, model, 2000):
        T = forward_kinematics(q, model)
        solutions = analytic_ik(T, model)
        assert 1 <= len(solutions) <= 8
        counts.append(len(solutions))
        errors = [np.abs(forward_kinematics(s, model) - T).max() for s in solutions]
        assert max(errors) < 1e-9          # every returned solution reproduces the pose
        assert any(same_angles(s, q, 1e-7) for s in solutions)  # and the original q is among them
        assert np.all(np.abs(solutions) <= PI + 1e-12)
    assert max(counts) == 8


@pytest.mark.parametrize("joint,value", [(4, 0.0), (4, PI), (4, 1e-9), (2, 0.0), (2, PI), (2, 1e-8)])
def test_analytic_ik_near_singular(model, joint, value):
    rng = np.random.default_rng(13)
    for q in random_q(rng, model, 100):
        q[joint] = value
        T = forward_kinematics(q, model)
        solutions = analytic_ik(T, model, q6_free=q[5])
        assert len(solutions) >= 1
        assert np.all(np.isfinite(solutions))
        for s in solutions:
            assert np.abs(forward_kinematics(s, model) - T).max() < 1e-9


def test_analytic_ik_unreachable_is_empty(model):
    T = forward_kinematics(np.zeros(6), model)
    T[:3, 3] = [3.0, 0.0, 0.0]
    assert analytic_ik(T, model).shape == (0, 6)
    T[:3, 3] = [0.0, 0.0, 0.3]  # wrist centre on the shoulder axis: inside the offset cylinder
    T[:3, :3] = np.eye(3)
    assert np.all(np.isfinite(analytic_ik(T, model)))


# --------------------------------------------------------------------------- limits


def test_wrap_to_limits_closest_to_seed(model):
    q = np.array([-0.1, 0.1, 3.0, 2.0, -3.0, 0.5])
    seed = np.array([6.0, -6.0, -3.0, -4.0, 3.5, 0.4])
    wrapped = wrap_to_limits(q, seed, model)
    expected = np.array([2 * PI - 0.1, 0.1 - 2 * PI, 3.0, 2.0 - 2 * PI, -3.0 + 2 * PI, 0.5])
    np.testing.assert_allclose(wrapped, expected, atol=1e-12)
    # The elbow (+-pi) keeps 3.0 although 3.0 - 2 pi would be closer to the seed -3.0.
    assert abs(wrapped[2] - 3.0) < 1e-12
    # Out of range values are brought back in; exactly +-pi stays.
    wrapped = wrap_to_limits([7.0, -7.0, -4.0, 13.0, 0.0, PI], np.zeros(6), model)
    np.testing.assert_allclose(wrapped, [7.0 - 2 * PI, 2 * PI - 7.0, 2 * PI - 4.0, 13.0 - 4 * PI, 0.0, PI],
                               atol=1e-12)
    assert wrap_to_limits([0, 0, PI, 0, 0, 0], np.zeros(6), model)[2] == pytest.approx(PI)
    # 0.1 + 2 pi would be closer to the seed 6.0 but lies beyond the +-2 pi limit.
    assert wrap_to_limits([0.1, 0, 0, 0, 0, 0], [6.0, 0, 0, 0, 0, 0], model)[0] == pytest.approx(0.1)


def test_wrap_to_limits_none_when_impossible(model):
    narrow = dataclasses.replace(model, lower=np.full(6, -0.5), upper=np.full(6, 0.5))
    assert wrap_to_limits([0.2, 0, 0, 0, 0, 2 * PI + 0.3], np.zeros(6), narrow) is not None
    assert wrap_to_limits([0.2, 0, 0, 0, 0, 1.0], np.zeros(6), narrow) is None


# --------------------------------------------------------------------------- URDF / KDL


def test_urdf_arm_equals_dh(urdf, model):
    rng = np.random.default_rng(14)
    arm = kdl_chain(urdf, "base_link_inertia", "tool0")
    assert arm.getNrOfJoints() == 6
    world_T_base = chain_fixed_transform(urdf, "world", "base")
    np.testing.assert_allclose(world_T_base, chain_fixed_transform(urdf, "world", "base_link_inertia"),
                               atol=1e-15)
    full = kdl_chain(urdf, "world", "tool0")
    fk_arm, fk_full = PyKDL.ChainFkSolverPos_recursive(arm), PyKDL.ChainFkSolverPos_recursive(full)
    for q in random_q(rng, model, 300):
        q_kdl = PyKDL.JntArray(6)
        for i, v in enumerate(q):
            q_kdl[i] = v
        f_arm, f_full = PyKDL.Frame(), PyKDL.Frame()
        fk_arm.JntToCart(q_kdl, f_arm)
        fk_full.JntToCart(q_kdl, f_full)
        dh = forward_kinematics(q, model)
        np.testing.assert_allclose(frame_to_matrix(f_arm), dh, atol=1e-9)
        np.testing.assert_allclose(np.linalg.inv(world_T_base) @ frame_to_matrix(f_full), dh, atol=1e-9)


def test_solver_frames(solver):
    # Inverted mount: base at (-0.7, 0, 1.4), z down; base_link rotated pi about x, base pi about z.
    np.testing.assert_allclose(solver.root_T_base[:3, 3], [-0.7, 0, 1.4], atol=1e-15)
    np.testing.assert_allclose(solver.root_T_base[:3, :3], [[-1, 0, 0], [0, 1, 0], [0, 0, -1]], atol=1e-15)
    np.testing.assert_allclose(solver.tool0_T_tip[:3, 3], [0, 0, 0.26], atol=1e-15)
    q = np.array([0.4, -1.0, 1.3, -0.6, 1.1, 0.2])
    np.testing.assert_allclose(solver.fk(q), solver.root_T_base @ forward_kinematics(q) @ solver.tool0_T_tip,
                               atol=1e-12)


def test_solver_solve_rate(solver, model):
    rng = np.random.default_rng(15)
    n, solved = 2000, 0
    for _ in range(n):
        goal = solver.fk(random_q(rng, model))
        q = solver.solve(goal, random_q(rng, model))
        if q is None:
            continue
        assert np.all(q >= model.lower) and np.all(q <= model.upper)
        dp, dr = pose_error(solver.fk(q), goal)
        assert dp < 1e-6 and dr < 1e-6
        solved += 1
    assert solved / n >= 0.995


def test_solver_picks_closest_to_seed(solver, model):
    rng = np.random.default_rng(16)
    for q in random_q(rng, model, 100):
        goal = solver.fk(q)
        np.testing.assert_allclose(solver.solve(goal, q), q, atol=1e-7)  # the seed itself is a solution
        seed = random_q(rng, model)
        result = solver.solve(goal, seed)
        # brute force: every closed-form branch, every 2 pi shift inside the limits
        best = math.inf
        for s in analytic_ik(np.linalg.inv(solver.root_T_base) @ goal @ np.linalg.inv(solver.tool0_T_tip)):
            shifts = [np.array([v + 2 * PI * k for k in (-2, -1, 0, 1, 2)
                                if lo - 1e-12 <= v + 2 * PI * k <= hi + 1e-12])
                      for v, lo, hi in zip(s, model.lower, model.upper)]
            best = min(best, math.sqrt(sum(np.min((c - t) ** 2) for c, t in zip(shifts, seed))))
        assert solver.distance(result, seed) == pytest.approx(best, abs=1e-9)


def test_solver_unreachable_returns_none(solver, model):
    goal = solver.fk(np.zeros(6))
    goal[:3, 3] = solver.root_T_base[:3, 3] + np.array([3.0, 0.0, 0.0])
    assert solver.solve(goal, np.zeros(6)) is None
    # reachable position, but only with the elbow outside tight limits
    tight = dataclasses.replace(model, lower=np.r_[model.lower[:2], -0.1, model.lower[3:]],
                                upper=np.r_[model.upper[:2], 0.1, model.upper[3:]])
    tight_solver = IKSolver(UrdfModel.from_string(TEST_URDF), "world", "tip", ur_model=tight)
    assert tight_solver.solve(solver.fk([0.3, -1.0, 2.0, -0.5, 1.0, 0.0]), np.zeros(6)) is None


def test_solver_polish(urdf, model):
    polishing = IKSolver(urdf, "world", "tip", ur_model=model, polish=True)
    rng = np.random.default_rng(17)
    for _ in range(50):
        goal = polishing.fk(random_q(rng, model))
        q = polishing.solve(goal, random_q(rng, model))
        dp, dr = pose_error(polishing.fk(q), goal)
        assert dp < 1e-9 and dr < 1e-9


def test_jacobian_matches_finite_differences(solver, model):
    rng = np.random.default_rng(18)
    step = 1e-6
    for q in random_q(rng, model, 20):
        J = solver.jacobian(q)
        T = solver.fk(q)
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = step
            Tp, Tm = solver.fk(q + dq), solver.fk(q - dq)
            v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * step)
            dR = (Tp[:3, :3] - Tm[:3, :3]) / (2 * step) @ T[:3, :3].T
            w = np.array([dR[2, 1], dR[0, 2], dR[1, 0]])
            np.testing.assert_allclose(J[:3, j], v, atol=1e-7)
            np.testing.assert_allclose(J[3:, j], w, atol=1e-7)


def test_solver_rejects_wrong_chains(urdf, model):
    with pytest.raises(ValueError, match="movable joints"):
        IKSolver(urdf, "world", "wrist_2_link", ur_model=model)
    with pytest.raises(ValueError, match="'tool0'.*'wrist_3_link'"):
        IKSolver(urdf, "world", "wrist_3_link", ur_model=model)
    with pytest.raises(ValueError, match="'world'.*'nowhere'"):
        IKSolver(urdf, "world", "nowhere", ur_model=model)
    # a URDF whose arm does not match the DH table (forearm 1 cm longer)
    wrong = UrdfModel.from_string(TEST_URDF.replace('xyz="-0.5723 0 0.163941"', 'xyz="-0.5823 0 0.163941"'))
    with pytest.raises(ValueError, match="disagrees"):
        IKSolver(wrong, "world", "tip", ur_model=model)
    # a `base` frame that is not at the arm's base
    moved = UrdfModel.from_string(TEST_URDF.replace(
        '<child link="base"/>\n    <origin xyz="0 0 0"', '<child link="base"/>\n    <origin xyz="0 0 0.01"'))
    with pytest.raises(ValueError, match="coincide"):
        IKSolver(moved, "world", "tip", ur_model=model)


def test_ik_benchmark(solver):
    result = ik_benchmark(solver, 200, np.random.default_rng(19))
    assert set(result) == {"ik_solve_rate", "ik_solve_ms_median", "n"}
    assert result["n"] == 200
    assert result["ik_solve_rate"] >= 0.995
    assert 0.0 < result["ik_solve_ms_median"] < 50.0


# --------------------------------------------------------------------------- the real workcell URDF


def test_workcell_urdf(model):
    workcell = UrdfModel.from_file(WORKCELL_URDF)  # must exist: no skip
    solver = IKSolver(workcell, "world", "tip", ur_model=model)
    # its angles are written with 8 decimals, hence the looser agreement with the DH table
    rng = np.random.default_rng(20)
    for q in random_q(rng, model, 100):
        expected = solver.root_T_base @ forward_kinematics(q, model) @ solver.tool0_T_tip
        dp, dr = pose_error(solver.fk(q), expected)
        assert dp < 1e-7 and dr < 1e-7
    cell = yaml.safe_load((REPO / "config" / "workcell.yaml").read_text())
    np.testing.assert_allclose(solver.root_T_base[:3, 3], cell["arm_mount"]["xyz"], atol=1e-12)
    tool_length = cell["tools"][cell["default_tool"]]["length"]
    np.testing.assert_allclose(solver.tool0_T_tip[:3, 3], [0.0, 0.0, tool_length], atol=1e-12)
    result = ik_benchmark(solver, 500, rng)
    assert result["ik_solve_rate"] >= 0.995


def test_numpy_pose_jacobian_and_batch_agree_with_kdl():
    from hybrid_vs.description import workcell_urdf
    from hybrid_vs.urdf_chain import UrdfModel
    solver = IKSolver(UrdfModel.from_string(workcell_urdf("touch")), "world", "tip")
    rng = np.random.default_rng(4)
    qs = rng.uniform(-3.0, 3.0, size=(20, 6))
    batch = solver.fk_batch(qs)
    for q, pose in zip(qs, batch):
        T, J = solver.pose_and_jacobian(q)
        assert np.allclose(T, solver.fk(q), atol=1e-12) and np.allclose(pose, T, atol=1e-12)
        assert np.allclose(J, solver.jacobian(q), atol=1e-12)
