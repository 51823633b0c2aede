"""The joint goal q*_k of a segment: the paper's eq. 2,

    f(q) = |y* - y(q)|^2_W1 + |a* - a(q)|^2_W2 + |q - q_seed|^2_C,

minimised within the joint limits by damped Gauss-Newton from the previous goal q_seed. y(q) is
the tip position and a(q) the tool axis (the tip frame's z) in world; W1, W2 and C are diagonal
weights (config/replanner.yaml). No ROS here.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from hybrid_vs.config import ConfigError, as_float, as_vector, reject_unknown
from hybrid_vs.kinematics import IKSolver
from hybrid_vs.types import Vector


@dataclass(frozen=True)
class Eq2Weights:
    """Diagonal weights of eq. 2: W1 (1/m^2), W2 (unitless, on the axis vector), C (1/rad^2),
    and the solver's iteration limit, damping and stopping rules: a step under ``step_tol_rad``
    (rad) or a relative cost decrease under ``cost_rtol``."""

    w1: tuple = (1.0e4, 1.0e4, 1.0e4)
    w2: tuple = (1.0e2, 1.0e2, 1.0e2)
    c: tuple = (1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2)
    max_iterations: int = 40
    damping: float = 1.0e-6
    step_tol_rad: float = 1.0e-9
    cost_rtol: float = 1.0e-7

    @classmethod
    def from_dict(cls, spec: Mapping, where: str = "eq2") -> "Eq2Weights":
        reject_unknown(spec, cls.__dataclass_fields__, where)
        values: dict = {}
        for key, n in (("w1", 3), ("w2", 3), ("c", 6)):
            if key in spec:
                vec = as_vector(spec[key], f"{where}.{key}", n)
                if min(vec) < 0.0:
                    raise ConfigError(f"{where}.{key}: weights must be >= 0, got {vec}")
                values[key] = tuple(vec)
        if "max_iterations" in spec:
            values["max_iterations"] = int(as_float(spec["max_iterations"], f"{where}.max_iterations", 1, 1000))
        for key in ("damping", "step_tol_rad", "cost_rtol"):
            if key in spec:
                values[key] = as_float(spec[key], f"{where}.{key}", 0.0, 1.0)
        return cls(**values)


@dataclass
class Eq2Result:
    """The joint goal (rad), its cost, the position (m) and axis (rad) errors, iterations."""

    q: np.ndarray
    cost: float
    position_error_m: float
    axis_error_rad: float
    iterations: int


def _residual(solver: IKSolver, q: np.ndarray, y_goal: np.ndarray, a_goal: np.ndarray, q_seed: np.ndarray,
              sw1: np.ndarray, sw2: np.ndarray, sc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    world_T_tip, jac = solver.pose_and_jacobian(q)
    y, a = world_T_tip[:3, 3], world_T_tip[:3, 2]
    j_pos, j_rot = jac[:3], jac[3:]
    j_axis = -np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]]) @ j_rot  # d(a)/dq = w x a
    r = np.concatenate([sw1 * (y - y_goal), sw2 * (a - a_goal), sc * (q - q_seed)])
    J = np.vstack([sw1[:, None] * j_pos, sw2[:, None] * j_axis, np.diag(sc)])
    return r, J, world_T_tip


def solve_eq2(solver: IKSolver, y_goal: Vector, a_goal: Vector, q_seed: Vector,
              lower: Vector, upper: Vector, weights: Eq2Weights = Eq2Weights()) -> Eq2Result:
    """q*_k minimising eq. 2 within [lower, upper] (rad), from ``q_seed`` (the previous goal).

    ``y_goal`` (m) and ``a_goal`` (unit vector) are in the solver's root frame (world)."""
    y = np.asarray(y_goal, dtype=float)
    a = np.asarray(a_goal, dtype=float)
    a = a / np.linalg.norm(a)
    q_seed = np.asarray(q_seed, dtype=float)
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    sw1, sw2, sc = (np.sqrt(np.asarray(w, dtype=float)) for w in (weights.w1, weights.w2, weights.c))
    q = np.clip(q_seed.copy(), lower, upper)
    r, J, _ = _residual(solver, q, y, a, q_seed, sw1, sw2, sc)
    cost = float(r @ r)
    lam = weights.damping
    iterations = 0
    for iterations in range(1, weights.max_iterations + 1):  # noqa: B007  (the count is reported)
        H = J.T @ J
        step = -np.linalg.solve(H + lam * np.diag(np.diag(H) + 1e-12), J.T @ r)
        q_new = np.clip(q + step, lower, upper)
        r_new, J_new, _ = _residual(solver, q_new, y, a, q_seed, sw1, sw2, sc)
        cost_new = float(r_new @ r_new)
        if cost_new <= cost:
            moved = float(np.max(np.abs(q_new - q)))
            decrease = cost - cost_new
            q, r, J, cost = q_new, r_new, J_new, cost_new
            lam = max(lam * 0.3, 1e-12)
            if moved < weights.step_tol_rad or decrease <= weights.cost_rtol * cost:
                break
        else:
            lam *= 10.0
            if lam > 1e6:
                break
    world_T_tip = solver.fk_batch(q)[0]
    axis_cos = float(np.clip(world_T_tip[:3, 2] @ a, -1.0, 1.0))
    return Eq2Result(q, cost, float(np.linalg.norm(world_T_tip[:3, 3] - y)), float(np.arccos(axis_cos)),
                     iterations)
