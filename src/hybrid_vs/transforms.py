"""Rigid transforms as 4x4 numpy arrays: ``a_T_b`` maps points in frame b into frame a.

Rotations follow URDF/ROS conventions: rpy is fixed-axis roll-pitch-yaw, R = Rz(y) Ry(p) Rx(r);
quaternions are (x, y, z, w) as in geometry_msgs.
"""
from __future__ import annotations

import math

import numpy as np

from hybrid_vs.types import Vector


def rot_x(angle_rad: float) -> np.ndarray:
    """3x3 rotation about x."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle_rad: float) -> np.ndarray:
    """3x3 rotation about y."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle_rad: float) -> np.ndarray:
    """3x3 rotation about z."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_to_matrix(rpy: Vector) -> np.ndarray:
    """3x3 rotation of URDF roll-pitch-yaw (rad)."""
    roll, pitch, yaw = (float(v) for v in rpy)
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def matrix_to_rpy(rotation: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (rad) of a 3x3 rotation (the inverse of :func:`rpy_to_matrix`)."""
    r = np.asarray(rotation, dtype=float)
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    if abs(r[2, 0]) < 1.0 - 1e-12:
        roll = math.atan2(r[2, 1], r[2, 2])
        yaw = math.atan2(r[1, 0], r[0, 0])
    else:  # gimbal lock: put everything in yaw
        roll = 0.0
        yaw = math.atan2(-r[0, 1], r[1, 1])
    return roll, pitch, yaw


def make_transform(rotation: np.ndarray | None = None, translation: Vector = (0.0, 0.0, 0.0)) -> np.ndarray:
    """4x4 transform from a 3x3 rotation (identity if None) and a translation (m)."""
    out = np.eye(4)
    if rotation is not None:
        out[:3, :3] = rotation
    out[:3, 3] = translation
    return out


def transform_from_xyz_rpy(xyz: Vector, rpy: Vector) -> np.ndarray:
    """4x4 transform of a URDF origin (xyz in m, rpy in rad)."""
    return make_transform(rpy_to_matrix(rpy), xyz)


def invert(a_T_b: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform (b_T_a)."""
    out = np.eye(4)
    rot = a_T_b[:3, :3]
    out[:3, :3] = rot.T
    out[:3, 3] = -rot.T @ a_T_b[:3, 3]
    return out


def transform_points(a_T_b: np.ndarray, points_b: np.ndarray) -> np.ndarray:
    """Points (N, 3) in frame b expressed in frame a."""
    pts = np.asarray(points_b, dtype=float)
    return pts @ a_T_b[:3, :3].T + a_T_b[:3, 3]


def look_at_rotation(forward: Vector, up: Vector) -> np.ndarray:
    """3x3 rotation whose x axis is ``forward`` and whose z axis is as close to ``up`` as possible."""
    x = np.asarray(forward, dtype=float)
    x = x / np.linalg.norm(x)
    y = np.cross(np.asarray(up, dtype=float), x)
    if np.linalg.norm(y) < 1e-9:
        raise ValueError("look_at_rotation: forward and up are parallel")
    y /= np.linalg.norm(y)
    z = np.cross(x, y)
    return np.column_stack((x, y, z))


def quaternion_from_matrix(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a 3x3 rotation, w >= 0."""
    m = np.asarray(rotation, dtype=float)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    quat = np.asarray(q)
    quat /= np.linalg.norm(quat)
    return -quat if quat[3] < 0.0 else quat


def matrix_from_quaternion(quat_xyzw: Vector) -> np.ndarray:
    """3x3 rotation of a quaternion (x, y, z, w); normalises it (ValueError if zero)."""
    x, y, z, w = (float(v) for v in quat_xyzw)
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(norm) or norm < 1e-12:
        raise ValueError(f"quaternion {quat_xyzw!r} is not a rotation")
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


