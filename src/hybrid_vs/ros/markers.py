"""visualization_msgs/Marker builders for /hybrid_vs/markers, and one colour per thing shown, so
that rviz (rviz/workcell.rviz) tells the sensors, the modes and the plan apart:

- each Kinect's estimate, the fused EtoH estimate and the EinH estimate: small spheres;
- the Master's target: a larger sphere in the mode's colour, and the EinH frustum in it;
- the cameras fusion uses: lines from each to the fused estimate;
- the replanner's goal X*_k (arrow along a*_k), its planned tip path, the workcell bounds and a
  text with the mode and the iteration.
"""
from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np
import rospy
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker

from hybrid_vs.ros import conversions as conv

COLOURS = {
    "kinect1": (1.0, 0.35, 0.35, 0.9),
    "kinect2": (1.0, 0.85, 0.2, 0.9),
    "kinect3": (0.75, 0.4, 1.0, 0.9),
    "kinect4": (1.0, 0.55, 0.1, 0.9),
    "etoh": (0.2, 0.5, 1.0, 0.9),     # the fused estimate, and the EtoH mode
    "einh": (0.1, 0.9, 0.2, 0.9),     # the stereo estimate, and the EinH mode
    "cameras_used": (0.2, 0.8, 1.0, 0.8),
    "path": (1.0, 0.6, 0.0, 0.9),
    "goal": (1.0, 0.2, 0.8, 1.0),
    "bounds": (0.85, 0.85, 0.85, 0.6),
}
ESTIMATE_DIAMETER_M = 0.02
TARGET_DIAMETER_M = 0.03
LINE_WIDTH_M = 0.004


def colour(name: str) -> ColorRGBA:
    """The colour of ``name`` (a key of COLOURS; an EtoH/EinH mode name works too)."""
    return ColorRGBA(*COLOURS[name.lower()])


def _marker(kind: int, ns: str, stamp_s: float, frame: str, rgba: ColorRGBA, lifetime_s: float,
            marker_id: int = 0) -> Marker:
    m = Marker(type=kind, action=Marker.ADD, ns=ns, id=marker_id)
    m.header = conv.header(stamp_s, frame)
    m.pose.orientation.w = 1.0
    m.color = rgba
    m.lifetime = rospy.Duration(lifetime_s)
    return m


def sphere(ns: str, stamp_s: float, frame: str, position: Sequence[float], diameter_m: float, rgba: ColorRGBA,
           lifetime_s: float = 1.0, marker_id: int = 0) -> Marker:
    """A sphere of ``diameter_m`` (m) at ``position`` (m, in ``frame``)."""
    m = _marker(Marker.SPHERE, ns, stamp_s, frame, rgba, lifetime_s, marker_id)
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in position)
    m.scale.x = m.scale.y = m.scale.z = diameter_m
    return m


def text(ns: str, stamp_s: float, frame: str, position: Sequence[float], words: str, height_m: float,
         rgba: ColorRGBA, lifetime_s: float = 1.0) -> Marker:
    """A text facing the viewer, ``height_m`` (m) tall, at ``position`` (m, in ``frame``)."""
    m = _marker(Marker.TEXT_VIEW_FACING, ns, stamp_s, frame, rgba, lifetime_s)
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in position)
    m.scale.z = height_m
    m.text = words
    return m


def lines(ns: str, stamp_s: float, frame: str, segments: Iterable[Sequence[Sequence[float]]], rgba: ColorRGBA,
          lifetime_s: float = 1.0, width_m: float = LINE_WIDTH_M) -> Marker:
    """A LINE_LIST of (start, end) pairs (m, in ``frame``)."""
    m = _marker(Marker.LINE_LIST, ns, stamp_s, frame, rgba, lifetime_s)
    m.scale.x = width_m
    for a, b in segments:
        m.points += [Point(*(float(v) for v in a)), Point(*(float(v) for v in b))]
    return m


def strip(ns: str, stamp_s: float, frame: str, points: Iterable[Sequence[float]], rgba: ColorRGBA,
          lifetime_s: float = 0.0, width_m: float = LINE_WIDTH_M) -> Marker:
    """A LINE_STRIP through ``points`` (m, in ``frame``); lifetime 0 keeps it until replaced."""
    m = _marker(Marker.LINE_STRIP, ns, stamp_s, frame, rgba, lifetime_s)
    m.scale.x = width_m
    m.points = [Point(*(float(v) for v in p)) for p in points]
    return m


def arrow(ns: str, stamp_s: float, frame: str, tail: Sequence[float], head: Sequence[float], rgba: ColorRGBA,
          lifetime_s: float = 0.0) -> Marker:
    """An arrow from ``tail`` to ``head`` (m, in ``frame``)."""
    m = _marker(Marker.ARROW, ns, stamp_s, frame, rgba, lifetime_s)
    m.scale.x, m.scale.y, m.scale.z = 0.008, 0.016, 0.02
    m.points = [Point(*(float(v) for v in tail)), Point(*(float(v) for v in head))]
    return m


def box_edges(lower: Sequence[float], upper: Sequence[float]) -> np.ndarray:
    """(12, 2, 3) the edges of the axis-aligned box from ``lower`` to ``upper`` (m)."""
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    corners = np.array([[hi[i] if (k >> i) & 1 else lo[i] for i in range(3)] for k in range(8)])
    return np.array([(corners[a], corners[b]) for a in range(8) for b in range(a + 1, 8)
                     if bin(a ^ b).count("1") == 1])
