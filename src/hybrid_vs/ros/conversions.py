"""Conversions between ROS messages and the core's numpy types: the one module that knows both.

Images are converted with numpy (no cv_bridge). Every ``*_from_msg`` checks what it reads and
raises :class:`MessageError` naming what is wrong; the nodes log it and refuse the message.
"""
from __future__ import annotations

import math
from typing import Iterable, Optional, Sequence

import numpy as np
from genpy import Duration, Time
from geometry_msgs.msg import Point, PointStamped, Pose, PoseStamped, Quaternion, TransformStamped, Vector3
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Header
from stereo_msgs.msg import DisparityImage
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from hybrid_vs.arm.trajectory import CommandRefused, Trajectory, trajectory_from_points
from hybrid_vs.msg import MasterSelection, StereoEstimate
from hybrid_vs.transforms import make_transform, matrix_from_quaternion, quaternion_from_matrix

ENCODINGS = {  # encoding -> (numpy dtype, channels)
    "bgr8": (np.uint8, 3),
    "rgb8": (np.uint8, 3),
    "mono8": (np.uint8, 1),
    "16UC1": (np.uint16, 1),
    "32FC1": (np.float32, 1),
}


# No sensor in the cell sees farther than this (Kinect v2: 4.5 m); a point farther from the
# frame's origin is a corrupt value, not a measurement.
MAX_POINT_RANGE_M = 10.0
# A stamp this far (s) ahead of the receiver's clock is corrupt: measurements are stamped when
# they were taken. The margin covers clock skew between hosts and a lagging /clock.
MAX_STAMP_AHEAD_S = 2.0


class MessageError(ValueError):
    """A message is malformed: wrong frame, size, encoding, non-finite or out-of-range value."""


def to_time(seconds: float) -> Time:
    """ROS time of a float (s)."""
    return Time.from_sec(max(0.0, float(seconds)))


def header(stamp_s: float, frame_id: str) -> Header:
    return Header(stamp=to_time(stamp_s), frame_id=frame_id)


# --- images ---------------------------------------------------------------------------------
def image_msg(array: np.ndarray, encoding: str, stamp_s: float, frame_id: str) -> Image:
    """sensor_msgs/Image of a (H, W[, C]) array in ``encoding``."""
    dtype, channels = ENCODINGS[encoding]
    arr = np.ascontiguousarray(array, dtype=dtype)
    h, w = arr.shape[:2]
    msg = Image(header=header(stamp_s, frame_id), height=h, width=w, encoding=encoding, is_bigendian=0,
                step=w * channels * arr.itemsize)
    msg.data = arr.tobytes()
    return msg


def image_from_msg(msg: Image, expect_encoding: Optional[Iterable[str]] = None) -> np.ndarray:
    """The image as an (H, W[, C]) numpy array (a view of the message data)."""
    if msg.encoding not in ENCODINGS:
        raise MessageError(f"image encoding {msg.encoding!r} is not supported ({', '.join(ENCODINGS)})")
    if expect_encoding is not None and msg.encoding not in set(expect_encoding):
        raise MessageError(f"image encoding {msg.encoding!r}, expected {', '.join(expect_encoding)}")
    dtype, channels = ENCODINGS[msg.encoding]
    itemsize = np.dtype(dtype).itemsize
    if msg.height == 0 or msg.width == 0:
        raise MessageError(f"empty image ({msg.width}x{msg.height})")
    if msg.step < msg.width * channels * itemsize or len(msg.data) < msg.step * msg.height:
        raise MessageError(f"image of {msg.width}x{msg.height} {msg.encoding} has step {msg.step} and "
                           f"{len(msg.data)} bytes")
    if msg.is_bigendian and itemsize > 1:
        raise MessageError("big-endian images are not supported")
    rows = np.frombuffer(msg.data, dtype=np.uint8, count=msg.step * msg.height).reshape(msg.height, msg.step)
    pixels = rows[:, : msg.width * channels * itemsize].view(dtype)
    shape = (msg.height, msg.width, channels) if channels > 1 else (msg.height, msg.width)
    return pixels.reshape(shape)


def camera_info_msg(width: int, height: int, k: np.ndarray, stamp_s: float, frame_id: str,
                    p_tx: float = 0.0, d: Sequence[float] = (0.0,) * 5) -> CameraInfo:
    """sensor_msgs/CameraInfo of a rectified pinhole camera. ``d``: the plumb_bob coefficients it
    carries (kinect2_bridge's sd camera_info has the factory ones although its images are
    already rectified; K and P are what to use)."""
    info = CameraInfo(header=header(stamp_s, frame_id), width=width, height=height, distortion_model="plumb_bob")
    info.D = [float(v) for v in d]
    info.K = [float(v) for v in np.asarray(k, dtype=float).reshape(9)]
    info.R = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    info.P = [info.K[0], 0.0, info.K[2], p_tx, 0.0, info.K[4], info.K[5], 0.0, 0.0, 0.0, 1.0, 0.0]
    return info


def intrinsics_from_camera_info(info: CameraInfo) -> tuple[int, int, float, float, float, float]:
    """(width, height, fx, fy, cx, cy) of a camera_info, checked: a size, positive focal
    lengths and the principal point inside the image."""
    fx, fy, cx, cy = info.K[0], info.K[4], info.K[2], info.K[5]
    if info.width == 0 or info.height == 0 or not all(math.isfinite(v) for v in (fx, fy, cx, cy)) \
            or fx <= 0.0 or fy <= 0.0 or not (0.0 <= cx < info.width and 0.0 <= cy < info.height):
        raise MessageError(f"camera_info of {info.header.frame_id!r} ({info.width}x{info.height}) has no valid "
                           f"intrinsics (K={list(info.K)})")
    return info.width, info.height, fx, fy, cx, cy


def check_camera_info(info: CameraInfo, expect_frame: str,
                      sensor: Optional[CameraInfo] = None) -> tuple[int, int, float, float, float, float]:
    """The intrinsics of a camera_info in ``expect_frame`` (as :func:`intrinsics_from_camera_info`);
    MessageError also if its size is not that of ``sensor``, the camera_info accepted before (a
    sensor's resolution does not change while it runs)."""
    check_frame(info.header, expect_frame, "camera_info")
    intrinsics = intrinsics_from_camera_info(info)
    if sensor is not None and (info.width, info.height) != (sensor.width, sensor.height):
        raise MessageError(f"camera_info of {info.width}x{info.height}; "
                           f"this sensor's is {sensor.width}x{sensor.height}")
    return intrinsics


def check_image_size(image: np.ndarray, info: Optional[CameraInfo], what: str = "image") -> None:
    """MessageError unless ``image`` (H, W[, C]) has the size that camera_info ``info`` gives
    (no check without one)."""
    if info is not None and image.shape[:2] != (info.height, info.width):
        raise MessageError(f"{what} of {image.shape[1]}x{image.shape[0]}, camera_info says {info.width}x{info.height}")


def check_frame(msg_header: Header, expect_frame: str, what: str) -> None:
    """MessageError if a message's frame is not ``expect_frame``."""
    if msg_header.frame_id != expect_frame:
        raise MessageError(f"{what} in frame {msg_header.frame_id!r}, expected {expect_frame!r}")


def check_stamp(msg_header: Header, now_s: float, what: str, max_ahead_s: float = MAX_STAMP_AHEAD_S) -> None:
    """MessageError if a message is stamped more than ``max_ahead_s`` after ``now_s`` (s)."""
    ahead = msg_header.stamp.to_sec() - now_s
    if ahead > max_ahead_s:
        raise MessageError(f"{what} stamped {ahead:.1f} s in the future (at most {max_ahead_s:g} s)")


def check_disparity(msg: DisparityImage) -> None:
    """MessageError unless a DisparityImage's f, T and disparity range make sense. A
    min_disparity of 0 is stereo_image_proc's default (its invalid pixels are then -1)."""
    values = (msg.f, msg.T, msg.min_disparity, msg.max_disparity)
    if not (all(math.isfinite(v) for v in values) and msg.f > 0.0 and msg.T > 0.0
            and 0.0 <= msg.min_disparity < msg.max_disparity):
        raise MessageError(f"disparity image has f={msg.f}, T={msg.T}, "
                           f"range [{msg.min_disparity}, {msg.max_disparity}]")


def disparity_msg(disparity: np.ndarray, f_px: float, baseline_m: float, min_disparity: float,
                  max_disparity: float, delta_d: float, stamp_s: float, frame_id: str) -> DisparityImage:
    """stereo_msgs/DisparityImage as stereo_image_proc fills it: ``disparity``'s invalid pixels
    (<= 0) become min_disparity - 1 (-1 with its default min_disparity of 0)."""
    disparity = np.where(disparity > 0.0, disparity, np.float32(min_disparity - 1.0)).astype(np.float32)
    msg = DisparityImage(header=header(stamp_s, frame_id), f=float(f_px), T=float(baseline_m),
                         min_disparity=float(min_disparity), max_disparity=float(max_disparity),
                         delta_d=float(delta_d))
    msg.image = image_msg(disparity, "32FC1", stamp_s, frame_id)
    msg.valid_window.width = disparity.shape[1]
    msg.valid_window.height = disparity.shape[0]
    return msg


# --- joints and trajectories ------------------------------------------------------------------
def joint_state_msg(stamp_s: float, names: Sequence[str], positions: Sequence[float],
                    velocities: Sequence[float]) -> JointState:
    msg = JointState(header=header(stamp_s, ""))
    msg.name = list(names)
    msg.position = [float(v) for v in positions]
    msg.velocity = [float(v) for v in velocities]
    msg.effort = []
    return msg


def trajectory_from_msg(msg: JointTrajectory, joint_names: Sequence[str]) -> Trajectory:
    """The trajectory in ``joint_names`` order (MessageError if malformed). A header stamp of 0
    means "start now"; otherwise start_time is the stamp (s)."""
    points = msg.points
    if not points:
        raise MessageError("trajectory has no points")
    has_vel = all(len(p.velocities) > 0 for p in points)
    has_acc = has_vel and all(len(p.accelerations) > 0 for p in points)
    if not has_vel and any(len(p.velocities) > 0 for p in points):
        raise MessageError("velocities given for some points only")
    try:
        traj = trajectory_from_points(
            joint_names, msg.joint_names, [p.positions for p in points],
            [p.time_from_start.to_sec() for p in points],
            [p.velocities for p in points] if has_vel else None,
            [p.accelerations for p in points] if has_acc else None)
    except CommandRefused as err:
        raise MessageError(str(err)) from None
    traj.start_time = msg.header.stamp.to_sec()
    return traj


def joint_trajectory_msg(traj: Trajectory, joint_names: Sequence[str], stamp_s: float = 0.0) -> JointTrajectory:
    """A JointTrajectory of ``traj`` (positions, and velocities/accelerations where given); a
    stamp of 0 means "start on receipt"."""
    msg = JointTrajectory(header=header(stamp_s, ""), joint_names=list(joint_names))
    for k, t in enumerate(traj.times):
        point = JointTrajectoryPoint(positions=[float(v) for v in traj.positions[k]],
                                     time_from_start=duration(float(t)))
        if traj.velocities is not None:
            point.velocities = [float(v) for v in traj.velocities[k]]
        if traj.accelerations is not None:
            point.accelerations = [float(v) for v in traj.accelerations[k]]
        msg.points.append(point)
    return msg


def joint_positions_from_msg(msg: JointState, joint_names: Sequence[str],
                             lower_rad: Optional[Sequence[float]] = None, upper_rad: Optional[Sequence[float]] = None,
                             margin_rad: float = 0.05, now_s: Optional[float] = None) -> np.ndarray:
    """The positions (rad) of ``joint_names`` from a JointState, in that order (MessageError if
    one is missing or named twice, the sizes differ, a position or velocity is not finite or,
    given the limits, a position is more than ``margin_rad`` beyond them: no arm reports a
    position it cannot reach) or, given the receiver's clock ``now_s`` (s), it is stamped in the
    future."""
    if now_s is not None:
        check_stamp(msg.header, now_s, "joint state")
    if len(msg.position) != len(msg.name):
        raise MessageError(f"joint state has {len(msg.name)} names and {len(msg.position)} positions")
    if len(set(msg.name)) != len(msg.name):
        raise MessageError(f"joint state names a joint twice ({list(msg.name)})")
    if msg.velocity and (len(msg.velocity) != len(msg.name) or not all(math.isfinite(v) for v in msg.velocity)):
        raise MessageError(f"joint state has {len(msg.velocity)} velocities for {len(msg.name)} names, or a "
                           f"non-finite one")
    index = {n: i for i, n in enumerate(msg.name)}
    missing = [n for n in joint_names if n not in index]
    if missing:
        raise MessageError(f"joint state lacks {missing}")
    q = np.array([msg.position[index[n]] for n in joint_names], dtype=float)
    if not np.all(np.isfinite(q)):
        raise MessageError(f"joint state has a non-finite position {q.tolist()}")
    if lower_rad is not None and upper_rad is not None:
        lower, upper = np.asarray(lower_rad, dtype=float), np.asarray(upper_rad, dtype=float)
        beyond = [n for n, v, lo, hi in zip(joint_names, q, lower, upper)
                  if not lo - margin_rad <= v <= hi + margin_rad]
        if beyond:
            raise MessageError(f"joint state puts {beyond} beyond the joint limits ({q.round(3).tolist()} rad)")
    return q


def duration(seconds: float) -> Duration:
    return Duration.from_sec(float(seconds))


# --- geometry ---------------------------------------------------------------------------------
def pose_msg(a_T_b: np.ndarray) -> Pose:
    q = quaternion_from_matrix(a_T_b[:3, :3])
    return Pose(position=Point(*[float(v) for v in a_T_b[:3, 3]]), orientation=Quaternion(*[float(v) for v in q]))


def pose_stamped_msg(a_T_b: np.ndarray, stamp_s: float, frame_id: str) -> PoseStamped:
    return PoseStamped(header=header(stamp_s, frame_id), pose=pose_msg(a_T_b))


def matrix_from_pose(pose: Pose) -> np.ndarray:
    """4x4 of a geometry_msgs/Pose (MessageError if not finite or not a rotation)."""
    p, o = pose.position, pose.orientation
    values = (p.x, p.y, p.z, o.x, o.y, o.z, o.w)
    if not all(math.isfinite(v) for v in values):
        raise MessageError(f"pose has a non-finite value {values}")
    try:
        rot = matrix_from_quaternion((o.x, o.y, o.z, o.w))
    except ValueError as err:
        raise MessageError(str(err)) from None
    return make_transform(rot, (p.x, p.y, p.z))


def point_stamped_msg(point: Sequence[float], stamp_s: float, frame_id: str) -> PointStamped:
    return PointStamped(header=header(stamp_s, frame_id), point=Point(*[float(v) for v in point]))


def point_from_msg(msg: PointStamped, expect_frame: Optional[str] = None,
                   max_range_m: float = MAX_POINT_RANGE_M, now_s: Optional[float] = None) -> np.ndarray:
    """The point (3,) in m, checked for frame, finiteness, range (at most ``max_range_m`` from
    the frame's origin) and, given the receiver's clock ``now_s`` (s), its stamp."""
    if expect_frame is not None:
        check_frame(msg.header, expect_frame, "point")
    if now_s is not None:
        check_stamp(msg.header, now_s, "point")
    return _checked_point(msg.point, msg.header.frame_id, "point", max_range_m)


def _checked_point(point: Point, frame_id: str, what: str, max_range_m: float = MAX_POINT_RANGE_M) -> np.ndarray:
    values = np.array([point.x, point.y, point.z], dtype=float)
    if not np.all(np.isfinite(values)):
        raise MessageError(f"{what} has a non-finite value {values.tolist()}")
    if float(np.linalg.norm(values)) > max_range_m:
        raise MessageError(f"{what} {values.round(3).tolist()} is {np.linalg.norm(values):.1f} m from "
                           f"{frame_id!r}'s origin, beyond {max_range_m:g} m")
    return values


def stereo_estimate_msg(position_world: Sequence[float], position_optical: Sequence[float],
                        frustum_distance_m: float, stamp_s: float) -> StereoEstimate:
    """The stereo tracker's estimate (m; world and the left optical frame), stamped as its image."""
    return StereoEstimate(header=header(stamp_s, "world"), position_world=Point(*[float(v) for v in position_world]),
                          position_optical=Point(*[float(v) for v in position_optical]),
                          frustum_distance_m=float(frustum_distance_m))


def stereo_estimate_from_msg(msg: StereoEstimate, now_s: Optional[float] = None) -> tuple[float, np.ndarray, float]:
    """(stamp s, position in world (3,) m, signed frustum distance m), checked: frame world,
    finite values within range, a stamp not from the future."""
    check_frame(msg.header, "world", "stereo estimate")
    if now_s is not None:
        check_stamp(msg.header, now_s, "stereo estimate")
    world = _checked_point(msg.position_world, "world", "stereo estimate position_world")
    _checked_point(msg.position_optical, "the stereo optical frame", "stereo estimate position_optical")
    if not math.isfinite(msg.frustum_distance_m):
        raise MessageError(f"stereo estimate frustum_distance_m is {msg.frustum_distance_m}")
    return msg.header.stamp.to_sec(), world, float(msg.frustum_distance_m)


def master_selection_msg(mode: str, stamp_s: float, position_world: Optional[Sequence[float]], source: str,
                         target_lost: bool) -> MasterSelection:
    """The Master's decision in one message; ``position_world`` None when it has no target
    (``stamp_s`` is then the decision's time)."""
    has = position_world is not None
    return MasterSelection(header=header(stamp_s, "world"), mode=mode, has_target=has,
                           position=Point(*[float(v) for v in position_world]) if has else Point(),
                           source=source if has else "", target_lost=bool(target_lost))


def master_selection_from_msg(msg: MasterSelection, modes: Iterable[str],
                              now_s: Optional[float] = None) -> tuple[float, Optional[np.ndarray], str, bool]:
    """(stamp s, target in world (3,) m or None, mode, target_lost), checked: frame world, a
    known mode, a finite target within range, a stamp not from the future."""
    check_frame(msg.header, "world", "master selection")
    if now_s is not None:
        check_stamp(msg.header, now_s, "master selection")
    modes = tuple(modes)
    if msg.mode not in modes:
        raise MessageError(f"master selection mode {msg.mode!r} is not one of {list(modes)}")
    target = _checked_point(msg.position, "world", "master selection position") if msg.has_target else None
    return msg.header.stamp.to_sec(), target, msg.mode, bool(msg.target_lost)


def transform_stamped_msg(a_T_b: np.ndarray, parent: str, child: str, stamp_s: float) -> TransformStamped:
    q = quaternion_from_matrix(a_T_b[:3, :3])
    msg = TransformStamped(header=header(stamp_s, parent), child_frame_id=child)
    msg.transform.translation = Vector3(*[float(v) for v in a_T_b[:3, 3]])
    msg.transform.rotation = Quaternion(*[float(v) for v in q])
    return msg


def matrix_from_transform(msg: TransformStamped) -> np.ndarray:
    t, r = msg.transform.translation, msg.transform.rotation
    return make_transform(matrix_from_quaternion((r.x, r.y, r.z, r.w)), (t.x, t.y, t.z))
