"""Time parametrisation of a replanning segment: the straight joint-space line from q*_{k-1} to
q*_k, from rest to rest, under the joint velocity, acceleration and jerk limits and the TCP speed
limit, with ruckig (jerk-limited, time-optimal) on the path parameter s in [0, 1].

On the line q(s) = q_start + s (q_goal - q_start), joint j moves at |dq_j| ds/dt, so the joint
limits bound ds/dt, d2s/dt2 and d3s/dt3 by the tightest joint; the tip moves at |dy/ds| ds/dt, so
the TCP limit bounds ds/dt by the largest |dy/ds| sampled along the line. Each limit is applied
at ``limit_fraction`` of its value, a margin for the controller's tracking and for the spline
that the driver fits between the waypoints.

The waypoints are points of the line at uniform times at most ``waypoint_dt_s`` apart, with
their positions, velocities and accelerations: the longer the move, the more waypoints. No ROS
here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Mapping, Optional

import numpy as np
import ruckig

from hybrid_vs.arm.trajectory import ArmLimits, Trajectory
from hybrid_vs.config import as_float, checked_fields, float_in, vector_of
from hybrid_vs.types import Vector

TipsFunction = Callable[[np.ndarray], np.ndarray]  # qs (N, 6) rad -> tip positions in world (N, 3), m
MIN_JOINT_MOVE_RAD = 1e-9


@dataclass(frozen=True)
class TimingParams:
    """Share of every limit used (0-1], jerk limits (rad/s^3), the largest time between
    waypoints (s), and how many points along the line sample the TCP speed."""

    limit_fraction: float = 0.9
    jerk: tuple = (30.0, 30.0, 30.0, 30.0, 30.0, 30.0)
    waypoint_dt_s: float = 0.05
    tcp_samples: int = 9

    @classmethod
    def from_dict(cls, spec: Mapping, where: str = "timing") -> "TimingParams":
        return cls(**checked_fields(spec, {
            "limit_fraction": float_in(0.05, 1.0), "jerk": vector_of(6, lo=1e-3),
            "waypoint_dt_s": float_in(0.005, 1.0),
            "tcp_samples": lambda v, n: int(as_float(v, n, 2, 200))}, where))


@dataclass(frozen=True)
class PathLimits:
    """Limits on the path parameter s (1/s, 1/s^2, 1/s^3) and which limit binds the speed."""

    velocity: float
    acceleration: float
    jerk: float
    binding: str  # "joint velocity" or "tcp speed"


def path_limits(q_start: np.ndarray, q_goal: np.ndarray, limits: ArmLimits, tips_of: TipsFunction,
                params: TimingParams) -> PathLimits:
    """The bounds on s's derivatives that keep every joint limit and the TCP speed limit."""
    dq = np.abs(np.asarray(q_goal, dtype=float) - np.asarray(q_start, dtype=float))
    moving = dq > MIN_JOINT_MOVE_RAD
    f = params.limit_fraction
    v = float(np.min(f * limits.velocity[moving] / dq[moving]))
    a = float(np.min(f * limits.acceleration[moving] / dq[moving]))
    j = float(np.min(f * np.asarray(params.jerk)[moving] / dq[moving]))
    s = np.linspace(0.0, 1.0, params.tcp_samples)
    q_start = np.asarray(q_start, dtype=float)
    step = np.asarray(q_goal, dtype=float) - q_start
    tips = tips_of(q_start + s[:, None] * step)
    # Chords under-estimate |dy/ds| on a curved tip path; the fraction's margin covers that.
    dy_ds = float(np.max(np.linalg.norm(np.diff(tips, axis=0), axis=1))) / (s[1] - s[0])
    binding = "joint velocity"
    if dy_ds > 0.0 and f * limits.tcp_speed_limit / dy_ds < v:
        v, binding = f * limits.tcp_speed_limit / dy_ds, "tcp speed"
    return PathLimits(v, a, j, binding)


def time_line(q_start: Vector, q_goal: Vector, limits: ArmLimits, tips_of: TipsFunction,
              params: TimingParams = TimingParams()) -> Optional[Trajectory]:
    """The rest-to-rest trajectory along the joint-space line from ``q_start`` to ``q_goal`` (rad),
    time-optimal under the limits (see the module docstring); None when the two coincide.

    Its times are from the segment's start (s), with positions (rad), velocities (rad/s) and
    accelerations (rad/s^2) at each waypoint."""
    q_start = np.asarray(q_start, dtype=float)
    q_goal = np.asarray(q_goal, dtype=float)
    step = q_goal - q_start
    if float(np.max(np.abs(step))) <= MIN_JOINT_MOVE_RAD:
        return None
    bounds = path_limits(q_start, q_goal, limits, tips_of, params)
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [1.0], [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [bounds.velocity], [bounds.acceleration], [bounds.jerk]
    profile = ruckig.Trajectory(1)
    result = ruckig.Ruckig(1).calculate(inp, profile)
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise ValueError(f"ruckig could not time the segment: {result} (limits {bounds})")
    duration = float(profile.duration)
    n = max(2, int(math.ceil(duration / params.waypoint_dt_s)) + 1)
    times = np.linspace(0.0, duration, n)
    s = np.empty(n)
    sd = np.empty(n)
    sdd = np.empty(n)
    for i, t in enumerate(times):
        p, v, a = profile.at_time(float(t))
        s[i], sd[i], sdd[i] = p[0], v[0], a[0]
    s[0], sd[0], sdd[0] = 0.0, 0.0, 0.0
    s[-1], sd[-1], sdd[-1] = 1.0, 0.0, 0.0
    return Trajectory(times=times, positions=q_start + s[:, None] * step, velocities=sd[:, None] * step,
                      accelerations=sdd[:, None] * step)


STOP_FRACTION = 0.5  # a stop decelerates at half the planning fraction of the limits


def stop_trajectory(q: Vector, qd: Vector, limits: ArmLimits,
                    params: TimingParams = TimingParams(), from_current_state: bool = False) -> Optional[Trajectory]:
    """Bring the arm from (q rad, qd rad/s) to rest at constant deceleration along its current
    direction; None when it is at rest.

    The cubic from (q, qd) to (q + qd T / 2, 0) over T has the constant acceleration -qd / T;
    T = max_j |qd_j| / (STOP_FRACTION limit_fraction a_j) keeps every joint well within its
    limit, which leaves room for (q, qd) being a few ms old. The speeds (joint and tip) only
    fall. With ``from_current_state`` the trajectory holds only its end point, and the
    controller starts it from its own current state (as a JointTrajectoryController splices)."""
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    if float(np.max(np.abs(qd))) <= MIN_JOINT_MOVE_RAD:
        return None
    decel = STOP_FRACTION * params.limit_fraction * limits.acceleration
    duration = max(params.waypoint_dt_s, float(np.max(np.abs(qd) / decel)))
    end = q + 0.5 * duration * qd
    if from_current_state:
        return Trajectory(times=np.array([duration]), positions=end[None, :], velocities=np.zeros((1, len(q))))
    return Trajectory(times=np.array([0.0, duration]), positions=np.vstack([q, end]),
                      velocities=np.vstack([qd, np.zeros_like(qd)]))
