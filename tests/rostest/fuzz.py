"""Random malformed (and some valid) JointTrajectory messages for the fuzz tests of the bridge
and the safety node."""
import math

import numpy as np
import rospy
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

KINDS = ("nan", "inf", "unknown_joint", "missing_joint", "size_mismatch", "time_order", "negative_time",
         "beyond_limit", "too_fast", "far_start", "out_of_bounds", "no_points", "partial_velocities",
         "huge_acceleration", "valid_small")


def trajectory(rng: np.random.Generator, kind: str, names, q_now, lower, upper, velocity,
               outside=None) -> JointTrajectory:
    """A trajectory of ``kind`` from the current joint positions ``q_now`` (rad). ``outside(q)``
    says whether joint positions put the tip outside the workcell bounds (for out_of_bounds)."""
    names = list(names)
    n = len(names)
    k = int(rng.integers(1, 5))
    times = np.cumsum(rng.uniform(0.2, 1.0, k))
    q_goal = np.clip(q_now + rng.uniform(-0.05, 0.05, n), lower, upper)
    positions = [q_now + (q_goal - q_now) * (i + 1) / k for i in range(k)]
    velocities = None
    msg_names = list(names)
    if kind == "nan":
        positions[-1] = positions[-1].copy()
        positions[-1][rng.integers(n)] = math.nan
    elif kind == "inf":
        positions[0] = positions[0].copy()
        positions[0][rng.integers(n)] = math.inf
    elif kind == "unknown_joint":
        msg_names[rng.integers(n)] = "elbow_jiont"
    elif kind == "missing_joint":
        drop = int(rng.integers(n))
        msg_names = msg_names[:drop] + msg_names[drop + 1:]
        positions = [np.delete(p, drop) for p in positions]
    elif kind == "size_mismatch":
        positions[-1] = positions[-1][: n - 1]
    elif kind == "time_order":
        if k == 1:
            positions = positions + positions
            times = np.array([1.0, 0.5])
        else:
            times = times[::-1]
    elif kind == "negative_time":
        times = times - times[-1] - 0.1
    elif kind == "beyond_limit":
        j = int(rng.integers(n))
        positions[-1] = positions[-1].copy()
        positions[-1][j] = (upper[j] if rng.random() < 0.5 else lower[j]) + rng.choice([-1, 1]) * rng.uniform(0.01, 1.0)
        positions[-1][j] = positions[-1][j] if not lower[j] <= positions[-1][j] <= upper[j] else upper[j] + 0.1
    elif kind == "too_fast":
        j = int(rng.integers(n))
        positions[-1] = positions[-1].copy()
        positions[-1][j] = np.clip(q_now[j] + rng.choice([-1, 1]) * 3.0 * velocity[j] * 0.05, lower[j], upper[j])
        times = np.linspace(0.05, 0.05 * k, k) * 0.2
    elif kind == "far_start":
        times = np.concatenate([[0.0], times[1:]]) if k > 1 else np.array([0.0])
        positions[0] = np.clip(q_now + 0.3, lower, upper)
    elif kind == "out_of_bounds":
        for _ in range(100):  # a goal whose tip lies outside the bounds, reached slowly
            q = np.clip(q_now + rng.uniform(-2.0, 2.0, n), lower, upper)
            if outside is None or outside(q):
                break
        positions[-1] = q
        times = times * 4.0
    elif kind == "no_points":
        return JointTrajectory(joint_names=msg_names)
    elif kind == "partial_velocities":
        velocities = [np.zeros(n)] + [None] * (k - 1) if k > 1 else [np.zeros(n - 1)]
    elif kind == "huge_acceleration":
        velocities = [np.zeros(n) for _ in range(k)]
        velocities[0] = np.array(velocity) * 0.9 * rng.choice([-1, 1], n)
    msg = JointTrajectory(joint_names=msg_names)
    for i in range(len(positions)):
        point = JointTrajectoryPoint(positions=[float(v) for v in positions[i]],
                                     time_from_start=rospy.Duration.from_sec(float(times[min(i, len(times) - 1)])))
        if velocities is not None and velocities[i] is not None:
            point.velocities = [float(v) for v in velocities[i]]
        msg.points.append(point)
    return msg
