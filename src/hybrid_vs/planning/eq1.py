"""The segmented replanner's goal for the next segment (the paper's eq. 1 and constraints).

- Eq. 1: y*_k = y_k(t0) + alpha (s_{k-1} - y_k(t0)), where y_k(t0) = y*_{k-1}(t_e) is where the
  previous segment ends; alpha = 0.8, and 1.0 once the target is closer than 2 cm.
- The goal position is clamped to the workcell bounds.
- The tool axis a* = [cos g, sin g, 0] in world, with g the yaw of (s_{k-1} - y_k(t0)) about +z
  from +x, clamped to +-pi/4: horizontal, toward the operator's side (+x). This is the paper's
  a* = [sin g, cos g, 0] in its frame, whose y axis points toward the operator.

No ROS here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from hybrid_vs.config import as_float, as_vector, load_config, reject_unknown


@dataclass(frozen=True)
class GoalParams:
    """Eq. 1's discount (alpha far, alpha near, the distance (m) between them), the bounds (m)
    and the yaw limit (rad); the bounds and the yaw limit come from config/workcell.yaml."""

    bounds_lower: tuple
    bounds_upper: tuple
    yaw_limit_rad: float
    alpha: float = 0.8
    alpha_near: float = 1.0
    near_m: float = 0.02
    yaw_hold_m: float = 0.03

    @classmethod
    def from_dict(cls, spec: Mapping, where: str = "replanner", cell: Mapping | None = None) -> "GoalParams":
        """Parameters from ``spec`` (a replanner config section); bounds and yaw limit from the
        workcell's config unless ``spec`` gives them."""
        reject_unknown(spec, cls.__dataclass_fields__, where)
        bounds = (load_config("workcell") if cell is None else cell)["bounds"]
        values: dict[str, Any] = {"bounds_lower": tuple(bounds["lower"]), "bounds_upper": tuple(bounds["upper"]),
                  "yaw_limit_rad": float(bounds["yaw_limit"])}
        for key in ("alpha", "alpha_near"):
            if key in spec:
                values[key] = as_float(spec[key], f"{where}.{key}", 1e-6, 1.0)
        for key in ("near_m", "yaw_hold_m"):
            if key in spec:
                values[key] = as_float(spec[key], f"{where}.{key}", 0.0, 1.0)
        if "yaw_limit_rad" in spec:
            values["yaw_limit_rad"] = as_float(spec["yaw_limit_rad"], f"{where}.yaw_limit_rad", 0.0, math.pi)
        for key in ("bounds_lower", "bounds_upper"):
            if key in spec:
                values[key] = tuple(as_vector(spec[key], f"{where}.{key}", 3))
        return cls(**values)


def discount(distance_m: float, params: GoalParams) -> float:
    """Eq. 1's alpha for a target ``distance_m`` away."""
    return params.alpha_near if distance_m < params.near_m else params.alpha


def goal_position(y_start: np.ndarray, target: np.ndarray, params: GoalParams) -> np.ndarray:
    """y*_k (m, world): eq. 1 from the previous goal ``y_start`` toward the target, clamped."""
    y_start = np.asarray(y_start, dtype=float)
    step = np.asarray(target, dtype=float) - y_start
    goal = y_start + discount(float(np.linalg.norm(step)), params) * step
    return np.clip(goal, params.bounds_lower, params.bounds_upper)


def goal_yaw(y_start: np.ndarray, target: np.ndarray, params: GoalParams,
             current_yaw_rad: float | None = None) -> float:
    """g (rad): the yaw of (target - y_start) about +z from +x (toward the operator), clamped.

    Closer than ``yaw_hold_m`` (horizontally) the direction to the target is mostly noise: a
    point target under the tip would swing the tool by up to +-pi/4 every segment. There the
    yaw stays ``current_yaw_rad`` (the tool's, clamped), when given."""
    d = np.asarray(target, dtype=float) - np.asarray(y_start, dtype=float)
    horizontal = math.hypot(d[0], d[1])
    if horizontal < params.yaw_hold_m and current_yaw_rad is not None:
        yaw = current_yaw_rad
    elif horizontal < 1e-9:
        yaw = 0.0
    else:
        yaw = math.atan2(d[1], d[0])
    return float(np.clip(yaw, -params.yaw_limit_rad, params.yaw_limit_rad))


def tool_axis(yaw_rad: float) -> np.ndarray:
    """a* (unit, world): the horizontal tool axis at ``yaw_rad``."""
    return np.array([math.cos(yaw_rad), math.sin(yaw_rad), 0.0])
