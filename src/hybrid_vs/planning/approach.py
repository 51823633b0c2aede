"""The approach to a ball: from in front, never through it (beyond the paper), ROS-free.

A segment runs the tip along a straight line (nearly: a joint-space line) toward its goal. The
goal on a ball is the surface point facing the tool, s = c - r a* (``sphere_surface``). From in
front of the ball the line meets the surface only at s. From beside it, which is where the tip
is when it followed the ball as it was carried sideways or upward and lagged, the line cuts into
the ball on its way, and a ball held in a hand is pushed along. From behind it (a ball carried
past the tip) it crosses the ball.

:func:`approach_via` finds those lines and, for them, a point to go to first: out to
``clearance_m`` off the surface, and around the ball toward its front in steps no larger than
acos(r / (r + clearance_m)), so that no step's chord cuts into the ball. From the front the tip
then comes in along the tool axis. Where the arm cannot reach that point with the tool's axis
(the far low corners of the cell), the replanner goes straight, as the paper does, rather than
not at all. Units: m, rad; every point in the world frame.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np


def chord_dig_m(start: np.ndarray, end: np.ndarray, centre: np.ndarray, radius_m: float) -> float:
    """How much deeper (m) than ``start`` the straight line ``start`` -> ``end`` goes into the
    sphere (``centre``, ``radius_m``); 0 when it goes no deeper (or stays outside)."""
    start, end, centre = (np.asarray(v, dtype=float) for v in (start, end, centre))
    d = end - start
    length2 = float(d @ d)
    t = 0.0 if length2 < 1e-18 else min(1.0, max(0.0, float((centre - start) @ d) / length2))
    deepest = radius_m - float(np.linalg.norm(start + t * d - centre))
    at_start = max(0.0, radius_m - float(np.linalg.norm(start - centre)))
    return max(0.0, deepest - at_start)


def approach_via(start: np.ndarray, centre: np.ndarray, radius_m: float, front: np.ndarray,
                 clearance_m: float, margin_m: float) -> Optional[np.ndarray]:
    """Where the tip at ``start`` goes first on its way to the point of the sphere (``centre``,
    ``radius_m``) that faces ``front`` (a unit vector from the centre), or None to go straight:
    the line to it digs no more than ``margin_m`` into the sphere."""
    start, centre, front = (np.asarray(v, dtype=float) for v in (start, centre, front))
    front = front / np.linalg.norm(front)
    goal = centre + radius_m * front
    if chord_dig_m(start, goal, centre, radius_m) <= margin_m:
        return None
    out = start - centre
    norm = float(np.linalg.norm(out))
    u = front if norm < 1e-9 else out / norm
    angle = math.acos(max(-1.0, min(1.0, float(u @ front))))
    step = min(angle, math.acos(radius_m / (radius_m + clearance_m)))
    if angle - step < 1e-9:
        direction = front
    else:
        # rotate u toward front by step, about their common normal (any normal if opposite)
        normal = np.cross(u, front)
        if float(np.linalg.norm(normal)) < 1e-9:
            normal = np.cross(u, [0.0, 0.0, 1.0])
            if float(np.linalg.norm(normal)) < 1e-9:
                normal = np.cross(u, [1.0, 0.0, 0.0])
        normal /= np.linalg.norm(normal)
        w = np.cross(normal, u)                       # in the plane, 90 deg from u toward front
        direction = math.cos(step) * u + math.sin(step) * w
    return centre + (radius_m + clearance_m) * direction
