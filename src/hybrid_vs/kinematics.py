"""UR10 kinematics: DH forward kinematics, closed-form inverse kinematics and a URDF-based IK solver.

The DH parameters and joint limits come from ``config/ur10.yaml`` (see :func:`load_ur_model`).
DH convention (Universal Robots): ``T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``; the DH product
is the pose of ``tool0`` in the UR's ``base`` frame. Lengths are in m, angles in rad.

The closed-form IK follows the standard derivation for the UR arms (three parallel shoulder/elbow/
wrist-1 axes, non-spherical wrist; K. P. Hawkins, "Analytic inverse kinematics for the Universal
Robots UR-5/UR-10 arms", 2013), written with atan2 throughout so that it stays accurate near the
wrist, elbow and shoulder singularities.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np
import PyKDL
import yaml

from hybrid_vs.config import CONFIG_DIR
from hybrid_vs.types import Vector

from .transforms import invert
from .urdf_chain import UrdfModel, frame_to_matrix, kdl_chain, matrix_to_frame

__all__ = [
    "URModel",
    "DEFAULT_CONFIG_PATH",
    "load_ur_model",
    "default_ur_model",
    "dh_transform",
    "forward_kinematics",
    "analytic_ik",
    "wrap_to_limits",
    "pose_error",
    "IKSolver",
    "ik_benchmark",
]

DEFAULT_CONFIG_PATH = CONFIG_DIR / "ur10.yaml"

N_JOINTS = 6
TWO_PI = 2.0 * math.pi
HALF_PI = 0.5 * math.pi
# The UR arm structure the closed form relies on (DH twist angles, rad).
UR_ALPHA = (HALF_PI, 0.0, 0.0, HALF_PI, -HALF_PI, 0.0)
UR_ZERO_A_INDICES = (0, 3, 4, 5)
STRUCTURE_TOLERANCE = 1e-9          # rad / m, for the UR structure check of a DH table
DOMAIN_TOLERANCE = 1e-10            # relative slack before a sqrt/acos argument counts as impossible
WRIST_SINGULAR_TOLERANCE = 1e-12    # |sin(theta5)| below which theta6 is free
DUPLICATE_TOLERANCE = 1e-10         # rad, closed-form branches closer than this are merged
LIMIT_TOLERANCE = 1e-12             # rad, a joint this far outside a limit is clipped onto it
DEFAULT_POSITION_TOLERANCE = 1e-6   # m, accepted IK pose error
DEFAULT_ORIENTATION_TOLERANCE = 1e-6  # rad, accepted IK pose error
DEFAULT_CONSISTENCY_TOLERANCE = 1e-6  # m / rad, URDF arm versus DH table
DEFAULT_POLISH_EPS = 1e-12          # KDL NR_JL twist-norm stop criterion
DEFAULT_POLISH_ITERATIONS = 50
MS_PER_S = 1e3
# Arbitrary, well-spread joint configurations (rad) on which the URDF arm is compared with the DH table.
CONSISTENCY_PROBES = (
    (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.3, -1.1, 1.7, -0.4, 0.9, -2.3),
    (-2.5, 0.7, -2.9, 2.1, -1.3, 0.6),
)


@dataclass(frozen=True, eq=False)
class URModel:
    """DH table and joint limits of a UR arm (m, rad, rad/s, rad/s^2); arrays are read-only."""

    joint_names: Tuple[str, ...]
    d: np.ndarray
    a: np.ndarray
    alpha: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: np.ndarray
    acceleration_limit: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "joint_names", tuple(self.joint_names))
        if len(self.joint_names) != N_JOINTS:
            raise ValueError(f"a UR model has {N_JOINTS} joints, got {len(self.joint_names)}")
        for name in ("d", "a", "alpha", "lower", "upper", "velocity_limit", "acceleration_limit"):
            value = np.array(getattr(self, name), dtype=float)
            if value.shape != (N_JOINTS,):
                raise ValueError(f"URModel.{name}: expected {N_JOINTS} values, got shape {value.shape}")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"URModel.{name}: values must be finite")
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        if np.any(self.lower > self.upper):
            raise ValueError("URModel: a lower position limit exceeds its upper limit")
        if np.any(np.abs(self.alpha - np.array(UR_ALPHA)) > STRUCTURE_TOLERANCE) or \
                np.any(np.abs(self.a[list(UR_ZERO_A_INDICES)]) > STRUCTURE_TOLERANCE):
            raise ValueError("URModel: DH table does not have the UR structure "
                             f"(alpha = {UR_ALPHA}, a1 = a4 = a5 = a6 = 0)")


def _list(section: dict, key: str, where: str) -> List[float]:
    if not isinstance(section, dict) or key not in section:
        raise ValueError(f"{where}: missing '{key}'")
    value = section[key]
    if not isinstance(value, list):
        raise ValueError(f"{where}: '{key}' must be a list")
    return value


def load_ur_model(path: "str | Path | None" = None) -> URModel:
    """Read a UR model from YAML (default ``<package root>/config/ur10.yaml``)."""
    path = DEFAULT_CONFIG_PATH if path is None else Path(path)
    with open(path, "r", encoding="utf-8") as stream:
        data = yaml.safe_load(stream)
    where = str(path)
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a mapping at the top level")
    dh = data.get("dh")
    limits = data.get("limits")
    return URModel(
        joint_names=tuple(str(n) for n in _list(data, "joint_names", where)),
        d=_list(dh, "d", where + " dh"),
        a=_list(dh, "a", where + " dh"),
        alpha=_list(dh, "alpha", where + " dh"),
        lower=_list(limits, "position_lower", where + " limits"),
        upper=_list(limits, "position_upper", where + " limits"),
        velocity_limit=_list(limits, "velocity", where + " limits"),
        acceleration_limit=_list(limits, "acceleration", where + " limits"),
    )


@lru_cache(maxsize=1)
def default_ur_model() -> URModel:
    """The model of ``config/ur10.yaml``, loaded once."""
    return load_ur_model()


def dh_transform(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """4x4 ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` (rad, m)."""
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array([
        [ct, -st * ca, st * sa, a * ct],
        [st, ct * ca, -ct * sa, a * st],
        [0.0, sa, ca, d],
        [0.0, 0.0, 0.0, 1.0],
    ])


def _joint_vector(q: Vector) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape != (N_JOINTS,):
        raise ValueError(f"expected {N_JOINTS} joint values, got shape {q.shape}")
    return q


def forward_kinematics(q: Vector, model: Optional[URModel] = None) -> np.ndarray:
    """4x4 pose of ``tool0`` in the UR ``base`` frame (m) for joint angles ``q`` (6, rad)."""
    model = default_ur_model() if model is None else model
    q = _joint_vector(q)
    T = np.eye(4)
    for i in range(N_JOINTS):
        T = T @ dh_transform(q[i], model.d[i], model.a[i], model.alpha[i])
    return T


def _wrap_angle(x: float) -> float:
    return math.remainder(x, TWO_PI)


def analytic_ik(base_T_tool0: np.ndarray, model: Optional[URModel] = None,
                q6_free: float = 0.0) -> np.ndarray:
    """All closed-form IK solutions, shape (n, 6) with 0 <= n <= 8, angles in (-pi, pi] (rad).

    ``base_T_tool0`` is the 4x4 goal of ``tool0`` in ``base`` (m). Impossible branches (goal out of
    reach) are skipped; at a wrist singularity (sin(theta5) = 0) theta6 is free and set to ``q6_free``.
    """
    model = default_ur_model() if model is None else model
    T = np.asarray(base_T_tool0, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"expected a 4x4 pose, got shape {T.shape}")
    d, a, alpha = model.d, model.a, model.alpha
    x6, y6, z6, p6 = T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3]
    p5 = p6 - d[5] * z6                      # wrist-2/wrist-3 axes' crossing point
    offset = d[1] + d[2] + d[3]              # distance of p5 from the shoulder plane, along z1
    r2 = p5[0] * p5[0] + p5[1] * p5[1]
    slack2 = r2 - offset * offset
    if slack2 < -DOMAIN_TOLERANCE * max(offset * offset, r2):
        return np.zeros((0, N_JOINTS))
    phi = math.atan2(p5[1], p5[0])
    root = math.sqrt(max(slack2, 0.0))
    solutions: List[Tuple[float, ...]] = []
    for sign1 in (1.0, -1.0):
        # z1 = (sin q1, -cos q1, 0) and p5 . z1 = offset  <=>  sin(q1 - phi) = offset / r
        q1 = _wrap_angle(phi + math.atan2(offset, sign1 * root))
        s1, c1 = math.sin(q1), math.cos(q1)
        xz = x6[0] * s1 - x6[1] * c1          # z1 in the tool0 frame = (s5 c6, -s5 s6, c5)
        yz = y6[0] * s1 - y6[1] * c1
        zz = z6[0] * s1 - z6[1] * c1
        s5_abs = math.hypot(xz, yz)
        for sign5 in (1.0, -1.0):
            q5 = sign5 * math.atan2(s5_abs, zz)
            if s5_abs < WRIST_SINGULAR_TOLERANCE:
                q6 = _wrap_angle(q6_free)
            else:
                q6 = math.atan2(-yz * sign5, xz * sign5)
            T01 = dh_transform(q1, d[0], a[0], alpha[0])
            T46 = dh_transform(q5, d[4], a[4], alpha[4]) @ dh_transform(q6, d[5], a[5], alpha[5])
            T14 = invert(T01) @ T @ invert(T46)
            px, py = T14[0, 3], T14[1, 3]
            c3 = (px * px + py * py - a[1] * a[1] - a[2] * a[2]) / (2.0 * a[1] * a[2])
            if abs(c3) > 1.0 + DOMAIN_TOLERANCE:
                continue
            c3 = min(1.0, max(-1.0, c3))
            s3_abs = math.sqrt(max(0.0, 1.0 - c3 * c3))
            q234 = math.atan2(T14[1, 0], T14[0, 0])
            for sign3 in (1.0, -1.0):
                s3 = sign3 * s3_abs
                q3 = math.atan2(s3, c3)
                q2 = _wrap_angle(math.atan2(py, px) - math.atan2(a[2] * s3, a[1] + a[2] * c3))
                q4 = _wrap_angle(q234 - q2 - q3)
                candidate = (q1, q2, q3, q4, q5, q6)
                if not any(_angular_distance(candidate, other) < DUPLICATE_TOLERANCE for other in solutions):
                    solutions.append(candidate)
    return np.array(solutions, dtype=float).reshape(-1, N_JOINTS)


def _angular_distance(q_a: Vector, q_b: Vector) -> float:
    return max(abs(_wrap_angle(x - y)) for x, y in zip(q_a, q_b))


def wrap_to_limits(q: Vector, seed: Vector,
                   model: Optional[URModel] = None) -> Optional[np.ndarray]:
    """Per joint, the equivalent ``q + 2 pi k`` inside the limits closest to ``seed`` (rad).

    Returns None when some joint has no equivalent inside its limits.
    """
    model = default_ur_model() if model is None else model
    q = _joint_vector(q)
    seed = _joint_vector(seed)
    lower = model.lower - LIMIT_TOLERANCE
    upper = model.upper + LIMIT_TOLERANCE
    k_min = np.ceil((lower - q) / TWO_PI)
    k_max = np.floor((upper - q) / TWO_PI)
    if np.any(k_min > k_max):
        return None
    # |q + 2 pi k - seed| is convex in k: the best integer is the rounded optimum, clipped.
    k = np.clip(np.round((seed - q) / TWO_PI), k_min, k_max)
    return np.clip(q + TWO_PI * k, model.lower, model.upper)


def pose_error(T_a: np.ndarray, T_b: np.ndarray) -> Tuple[float, float]:
    """(position error in m, rotation angle in rad) between two 4x4 poses."""
    dp = float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]))
    R = T_a[:3, :3].T @ T_b[:3, :3]
    vee = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    angle = math.atan2(0.5 * float(np.linalg.norm(vee)), 0.5 * (float(np.trace(R)) - 1.0))
    return dp, abs(angle)


REFINE_ITERATIONS = 20     # Newton steps from a closed-form seed on a calibrated chain


class ChainKinematics:
    """Forward kinematics and the geometric Jacobian of a URDF chain in numpy, joint by joint
    (a calibrated arm: its joint origins are not the DH table's). ``pre[i]`` is the fixed
    transform up to joint i's frame, ``axes[i]`` its unit axis there, ``post`` the fixed rest."""

    def __init__(self, model: UrdfModel, root_link: str, tip_link: str) -> None:
        self.pre: List[np.ndarray] = []
        self.axes: List[np.ndarray] = []
        acc = np.eye(4)
        for joint in model.chain_joints(root_link, tip_link):
            acc = acc @ joint.origin
            if joint.is_fixed:
                continue
            self.pre.append(acc)
            self.axes.append(np.asarray(joint.axis, dtype=float) / float(np.linalg.norm(joint.axis)))
            acc = np.eye(4)
        self.post = acc

    def _rotations(self, qs: np.ndarray, i: int) -> np.ndarray:
        """(N, 4, 4) rotations about joint i's axis by ``qs[:, i]`` (Rodrigues)."""
        kx, ky, kz = self.axes[i]
        k = np.array([[0.0, -kz, ky], [kz, 0.0, -kx], [-ky, kx, 0.0]])
        s, c = np.sin(qs[:, i])[:, None, None], np.cos(qs[:, i])[:, None, None]
        out = np.zeros((len(qs), 4, 4))
        out[:, :3, :3] = np.eye(3) + s * k + (1.0 - c) * (k @ k)
        out[:, 3, 3] = 1.0
        return out

    def fk_batch(self, qs: np.ndarray) -> np.ndarray:
        """(N, 4, 4) tip poses (root frame, m) for joint angles ``qs`` (N, 6, rad)."""
        qs = np.asarray(qs, dtype=float).reshape(-1, len(self.pre))
        T = np.broadcast_to(np.eye(4), (len(qs), 4, 4))
        for i, pre in enumerate(self.pre):
            T = T @ pre @ self._rotations(qs, i)
        return T @ self.post

    def pose_and_jacobian(self, q: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """The tip pose (4x4) and its 6x6 geometric Jacobian (linear rows first) at ``q`` (6, rad)."""
        qs = np.asarray(q, dtype=float)[None, :]
        T = np.eye(4)
        axes, origins = [], []
        for i, pre in enumerate(self.pre):
            T = T @ pre
            axes.append(T[:3, :3] @ self.axes[i])
            origins.append(T[:3, 3].copy())
            T = T @ self._rotations(qs, i)[0]
        T = T @ self.post
        jac = np.empty((6, len(self.pre)))
        for i, (axis, origin) in enumerate(zip(axes, origins)):
            jac[:3, i] = np.cross(axis, T[:3, 3] - origin)
            jac[3:, i] = axis
        return T, jac


def _rotation_vector(R: np.ndarray) -> np.ndarray:
    """Axis times angle (rad) of a 3x3 rotation well short of pi (a Newton step's error)."""
    angle = math.acos(max(-1.0, min(1.0, (float(np.trace(R)) - 1.0) / 2.0)))
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return 0.5 * v if angle < 1e-9 else angle / (2.0 * math.sin(angle)) * v


def _to_jnt_array(q: np.ndarray) -> PyKDL.JntArray:
    array = PyKDL.JntArray(len(q))
    for i, value in enumerate(q):
        array[i] = float(value)
    return array


def _from_jnt_array(array: PyKDL.JntArray) -> np.ndarray:
    return np.array([array[i] for i in range(array.rows())])


class IKSolver:
    """Inverse kinematics of a UR arm inside a URDF, from ``root_link`` to ``tip_link``.

    The KDL chain root -> tip must contain exactly the UR's six revolute joints (names of the
    :class:`URModel`) plus fixed joints; root must be an ancestor of the arm and tip a descendant of
    ``tool_link``. The fixed transforms root -> ``base_link`` (the UR ``base`` frame, a side branch)
    and ``tool_link`` -> tip are taken from the URDF; the arm between them is solved in closed form
    with the DH table, and the URDF arm is checked against that table at construction.
    Joint limits are those of the :class:`URModel` (config/ur10.yaml).

    ``calibrated``: the URDF is the arm as its factory calibration measured it (ur_calibration's
    kinematics, :mod:`hybrid_vs.factory_kinematics`), so it may differ from the DH table. Then
    the closed-form solutions on the nominal table are the seeds, refined by Newton steps on the
    URDF's own chain, and :meth:`fk_batch` and :meth:`pose_and_jacobian` follow that chain.
    """

    def __init__(self, model: UrdfModel, root_link: str = "world", tip_link: str = "tip",
                 ur_model: Optional[URModel] = None, base_link: str = "base", tool_link: str = "tool0",
                 weights: Optional[Vector] = None, polish: bool = False,
                 position_tolerance: float = DEFAULT_POSITION_TOLERANCE,
                 orientation_tolerance: float = DEFAULT_ORIENTATION_TOLERANCE,
                 consistency_tolerance: float = DEFAULT_CONSISTENCY_TOLERANCE,
                 polish_eps: float = DEFAULT_POLISH_EPS,
                 polish_iterations: int = DEFAULT_POLISH_ITERATIONS, calibrated: bool = False) -> None:
        """Build the KDL chains; ``weights`` (6, default ones) weight the joint distance to the seed;
        tolerances are in m (position) and rad (orientation)."""
        self.ur_model = default_ur_model() if ur_model is None else ur_model
        self.root_link, self.tip_link = root_link, tip_link
        self.base_link, self.tool_link = base_link, tool_link
        self.weights = np.ones(N_JOINTS) if weights is None else np.asarray(weights, dtype=float)
        if self.weights.shape != (N_JOINTS,) or np.any(self.weights < 0.0):
            raise ValueError(f"weights: expected {N_JOINTS} non-negative values")
        self.polish = polish
        self.position_tolerance = position_tolerance
        self.orientation_tolerance = orientation_tolerance

        joints = model.chain_joints(root_link, tip_link)
        movable = [j for j in joints if not j.is_fixed]
        names = tuple(j.name for j in movable)
        if names != self.ur_model.joint_names:
            raise ValueError(f"chain {root_link!r} -> {tip_link!r} has movable joints {names}, "
                             f"expected {self.ur_model.joint_names}")
        arm_base = movable[0].parent
        self.chain = kdl_chain(model, root_link, tip_link)
        self.root_T_base = self._fixed(model, root_link, base_link)
        root_T_arm_base = self._fixed(model, root_link, arm_base)
        self.tool0_T_tip = self._fixed(model, tool_link, tip_link)
        model.chain_joints(root_link, tool_link)  # tool_link must lie on the chain (raises otherwise)
        dp, dr = pose_error(self.root_T_base, root_T_arm_base)
        if dp > consistency_tolerance or dr > consistency_tolerance:
            raise ValueError(f"{base_link!r} does not coincide with {arm_base!r} "
                             f"(error {dp:.3g} m, {dr:.3g} rad)")
        self._base_T_root = invert(self.root_T_base)
        self._tip_T_tool0 = invert(self.tool0_T_tip)

        self._fk_solver = PyKDL.ChainFkSolverPos_recursive(self.chain)
        self._jac_solver = PyKDL.ChainJntToJacSolver(self.chain)
        self._vel_solver = PyKDL.ChainIkSolverVel_pinv(self.chain)
        self._nr_jl = PyKDL.ChainIkSolverPos_NR_JL(
            self.chain, _to_jnt_array(self.ur_model.lower), _to_jnt_array(self.ur_model.upper),
            self._fk_solver, self._vel_solver, polish_iterations, polish_eps)
        self.chain_kinematics: Optional[ChainKinematics] = None
        for probe in CONSISTENCY_PROBES:
            q = np.array(probe)
            expected = self.root_T_base @ forward_kinematics(q, self.ur_model) @ self.tool0_T_tip
            dp, dr = pose_error(self.fk(q), expected)
            if dp > consistency_tolerance or dr > consistency_tolerance:
                if calibrated:   # the arm as measured: solve on its own chain
                    self.chain_kinematics = ChainKinematics(model, root_link, tip_link)
                    break
                raise ValueError(f"URDF arm {root_link!r} -> {tip_link!r} disagrees with the DH table "
                                 f"at q = {probe} (error {dp:.3g} m, {dr:.3g} rad); a factory-calibrated "
                                 "arm's URDF needs calibrated=True")

    @staticmethod
    def _fixed(model: UrdfModel, root_link: str, tip_link: str) -> np.ndarray:
        chain = kdl_chain(model, root_link, tip_link)
        if chain.getNrOfJoints() != 0:
            raise ValueError(f"chain {root_link!r} -> {tip_link!r} must be fixed, "
                             f"it has {chain.getNrOfJoints()} movable joints")
        frame = PyKDL.Frame()
        PyKDL.ChainFkSolverPos_recursive(chain).JntToCart(PyKDL.JntArray(0), frame)
        return frame_to_matrix(frame)

    @property
    def joint_names(self) -> Tuple[str, ...]:
        """The six UR joint names, in chain order."""
        return self.ur_model.joint_names

    def fk(self, q: Vector) -> np.ndarray:
        """4x4 pose of the tip in the root frame (m) through KDL, for joint angles ``q`` (6, rad)."""
        frame = PyKDL.Frame()
        status = self._fk_solver.JntToCart(_to_jnt_array(_joint_vector(q)), frame)
        if status < 0:
            raise RuntimeError(f"KDL forward kinematics failed (status {status})")
        return frame_to_matrix(frame)

    def _links(self, qs: np.ndarray) -> np.ndarray:
        """(N, 6, 4, 4) DH link transforms for joint configurations ``qs`` (N, 6)."""
        model = self.ur_model
        ct, st = np.cos(qs), np.sin(qs)
        ca, sa = np.cos(model.alpha), np.sin(model.alpha)
        links = np.zeros(qs.shape + (4, 4))
        links[..., 0, 0], links[..., 0, 1], links[..., 0, 2], links[..., 0, 3] = ct, -st * ca, st * sa, model.a * ct
        links[..., 1, 0], links[..., 1, 1], links[..., 1, 2], links[..., 1, 3] = st, ct * ca, -ct * sa, model.a * st
        links[..., 2, 1], links[..., 2, 2], links[..., 2, 3] = sa, ca, model.d
        links[..., 3, 3] = 1.0
        return links

    def fk_batch(self, qs: np.ndarray) -> np.ndarray:
        """(N, 4, 4) tip poses in the root frame (m) for joint configurations ``qs`` (N, 6, rad),
        from the DH table in numpy (agrees with :meth:`fk`, tested)."""
        qs = np.asarray(qs, dtype=float).reshape(-1, N_JOINTS)
        if self.chain_kinematics is not None:
            return self.chain_kinematics.fk_batch(qs)
        links = self._links(qs)
        T = np.broadcast_to(self.root_T_base, (len(qs), 4, 4))
        for i in range(N_JOINTS):
            T = T @ links[:, i]
        return T @ self.tool0_T_tip

    def pose_and_jacobian(self, q: Vector) -> Tuple[np.ndarray, np.ndarray]:
        """The tip pose (4x4, root frame, m) and its 6x6 geometric Jacobian (as :meth:`jacobian`)
        from the DH table in one numpy pass: several times faster than KDL through Python, for
        the planner's inner loop. Agrees with :meth:`fk` / :meth:`jacobian` (tested)."""
        if self.chain_kinematics is not None:
            return self.chain_kinematics.pose_and_jacobian(_joint_vector(q))
        links = self._links(_joint_vector(q)[None, :])[0]
        frames = [self.root_T_base]
        for i in range(N_JOINTS):
            frames.append(frames[-1] @ links[i])
        T = frames[-1] @ self.tool0_T_tip
        before = np.stack(frames[:N_JOINTS])
        # Joint i turns about the z axis of the frame before its DH transform.
        axes, origins = before[:, :3, 2], before[:, :3, 3]
        lever = T[:3, 3] - origins
        jac = np.empty((6, N_JOINTS))
        # z_i x (p_tip - p_i), written out (np.cross costs more than the rest of the pass).
        jac[0] = axes[:, 1] * lever[:, 2] - axes[:, 2] * lever[:, 1]
        jac[1] = axes[:, 2] * lever[:, 0] - axes[:, 0] * lever[:, 2]
        jac[2] = axes[:, 0] * lever[:, 1] - axes[:, 1] * lever[:, 0]
        jac[3:] = axes.T
        return T, jac

    def jacobian(self, q: Vector) -> np.ndarray:
        """6x6 geometric Jacobian of the tip (reference point: tip origin) in the root frame;
        rows: linear velocity (m/s) then angular velocity (rad/s), per joint rate (rad/s)."""
        jac = PyKDL.Jacobian(N_JOINTS)
        status = self._jac_solver.JntToJac(_to_jnt_array(_joint_vector(q)), jac)
        if status < 0:
            raise RuntimeError(f"KDL Jacobian failed (status {status})")
        return np.array([[jac[i, j] for j in range(N_JOINTS)] for i in range(N_JOINTS)])

    def distance(self, q: np.ndarray, seed: np.ndarray) -> float:
        """Weighted joint distance sqrt(sum w_i (q_i - seed_i)^2) (rad)."""
        diff = np.asarray(q, dtype=float) - np.asarray(seed, dtype=float)
        return float(math.sqrt(float(np.dot(self.weights, diff * diff))))

    def candidates(self, root_T_tip: np.ndarray, seed: Vector) -> List[np.ndarray]:
        """All closed-form solutions for the tip goal (4x4, m), wrapped into the limits closest to
        ``seed`` (rad), sorted by weighted distance to the seed."""
        seed = _joint_vector(seed)
        goal = self._base_T_root @ np.asarray(root_T_tip, dtype=float) @ self._tip_T_tool0
        wrapped = (wrap_to_limits(q, seed, self.ur_model)
                   for q in analytic_ik(goal, self.ur_model, q6_free=float(seed[5])))
        result = [q for q in wrapped if q is not None]
        if self.chain_kinematics is not None:
            refined = (self._refine(q, np.asarray(root_T_tip, dtype=float)) for q in result)
            result = [q for q in refined if q is not None]
        result.sort(key=lambda q: self.distance(q, seed))
        return result

    def _refine(self, q: np.ndarray, root_T_tip: np.ndarray) -> Optional[np.ndarray]:
        """Newton steps from ``q`` (a closed-form seed) to ``root_T_tip`` on the calibrated chain;
        None if it leaves the limits or does not get within the tolerances."""
        assert self.chain_kinematics is not None
        q = q.copy()
        for _ in range(REFINE_ITERATIONS):
            T, jac = self.chain_kinematics.pose_and_jacobian(q)
            err = np.concatenate([root_T_tip[:3, 3] - T[:3, 3],
                                  _rotation_vector(root_T_tip[:3, :3] @ T[:3, :3].T)])
            if np.linalg.norm(err[:3]) <= self.position_tolerance and \
                    np.linalg.norm(err[3:]) <= self.orientation_tolerance:
                break
            q += np.linalg.lstsq(jac, err, rcond=None)[0]
        if np.any(q < self.ur_model.lower) or np.any(q > self.ur_model.upper):
            return None
        return q

    def _polish(self, q: np.ndarray, goal: PyKDL.Frame) -> np.ndarray:
        q_out = PyKDL.JntArray(N_JOINTS)
        status = self._nr_jl.CartToJnt(_to_jnt_array(q), goal, q_out)
        polished = _from_jnt_array(q_out)
        if status < 0 or np.any(polished < self.ur_model.lower) or np.any(polished > self.ur_model.upper):
            return q
        return polished

    def solve(self, root_T_tip: np.ndarray, seed: Vector) -> Optional[np.ndarray]:
        """Joint angles (6, rad) within the limits reaching the tip goal ``root_T_tip`` (4x4, m),
        the closed-form solution closest to ``seed`` (rad); None when unreachable."""
        root_T_tip = np.asarray(root_T_tip, dtype=float)
        goal_frame = matrix_to_frame(root_T_tip) if self.polish else None
        for q in self.candidates(root_T_tip, seed):
            if self.polish:
                q = self._polish(q, goal_frame)
            dp, dr = pose_error(self.fk(q), root_T_tip)
            if dp <= self.position_tolerance and dr <= self.orientation_tolerance:
                return q
        return None


def ik_benchmark(solver: IKSolver, n: int, rng: np.random.Generator) -> Dict[str, float]:
    """Solve ``n`` random reachable tip goals (fk of random q within limits) from random seeds.

    Returns {"ik_solve_rate": fraction solved within the solver's tolerances and limits,
    "ik_solve_ms_median": median wall time of ``solve`` (ms), "n": n}.
    """
    lower, upper = solver.ur_model.lower, solver.ur_model.upper
    solved = 0
    times_ms: List[float] = []
    for _ in range(n):
        goal = solver.fk(rng.uniform(lower, upper))
        seed = rng.uniform(lower, upper)
        start = time.perf_counter()
        q = solver.solve(goal, seed)
        times_ms.append((time.perf_counter() - start) * MS_PER_S)
        if q is None or np.any(q < lower) or np.any(q > upper):
            continue
        dp, dr = pose_error(solver.fk(q), goal)
        if dp <= solver.position_tolerance and dr <= solver.orientation_tolerance:
            solved += 1
    return {
        "ik_solve_rate": solved / n if n else float("nan"),
        "ik_solve_ms_median": float(np.median(times_ms)) if times_ms else float("nan"),
        "n": n,
    }
