"""The real arm as it differs from its model: hidden kinematic deviations and its response.

* :func:`draw_joint_deviations` draws, for a build, the per-joint origin deviations of the form a
  UR's factory calibration file corrects (ur_calibration writes per-link x, y, z, roll, pitch,
  yaw); :func:`deviate_joints` applies them to a URDF. The simulator's arm is built from the
  deviated URDF; the planner keeps the nominal one unless it is given the arm's factory
  calibration, which :func:`factory_origins` gives as ur_calibration would read it from the
  robot.
* :class:`ArmResponse` turns the controller's reference into the arm's motion: a command takes
  effect ``latency_s`` later and the joints follow it with a first-order lag of ``lag_s``.
* :func:`quantise_joints` rounds joint positions to the encoders' resolution.

Units: m, rad, s.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections import deque
from typing import Mapping, Optional, Sequence

import numpy as np

from hybrid_vs.sim.errors import stream_rng

Deviation = dict[str, list[float]]  # joint name -> [dx, dy, dz, droll, dpitch, dyaw] (m, rad)


def draw_joint_deviations(build_seed: int, joint_names: Sequence[str], params: Mapping[str, float]) -> Deviation:
    """Deviations of each arm joint's origin for the cell built from ``build_seed``: translations
    N(0, length_sigma_m) per axis, roll and pitch N(0, angle_sigma_rad) (the DH alphas' errors)
    and yaw about the joint axis N(0, joint_offset_sigma_rad) (its zero offset)."""
    rng = stream_rng(build_seed, "arm_kinematics")
    out: Deviation = {}
    for name in joint_names:
        dxyz = rng.normal(0.0, params["length_sigma_m"], 3)
        drp = rng.normal(0.0, params["angle_sigma_rad"], 2)
        dyaw = rng.normal(0.0, params["joint_offset_sigma_rad"])
        out[name] = [float(v) for v in (*dxyz, *drp, dyaw)]
    return out


def _floats(text: Optional[str]) -> list[float]:
    return [float(v) for v in (text or "0 0 0").split()]


def deviate_joints(urdf_xml: str, deviations: Deviation) -> str:
    """``urdf_xml`` with each named joint's origin offset by its deviation (added to xyz and rpy;
    rotations this small commute to well under a microradian). KeyError for a joint the URDF
    lacks."""
    root = ET.fromstring(urdf_xml)
    joints = {j.get("name"): j for j in root.iter("joint")}
    for name, dev in deviations.items():
        origin = joints[name].find("origin")
        if origin is None:
            origin = ET.SubElement(joints[name], "origin")
        xyz = [a + b for a, b in zip(_floats(origin.get("xyz")), dev[:3])]
        rpy = [a + b for a, b in zip(_floats(origin.get("rpy")), dev[3:])]
        origin.set("xyz", " ".join(repr(v) for v in xyz))
        origin.set("rpy", " ".join(repr(v) for v in rpy))
    return "<?xml version=\"1.0\"?>\n" + ET.tostring(root, encoding="unicode") + "\n"


def factory_origins(urdf_xml: str, deviations: Deviation, joint_names: Sequence[str]) -> dict[str, tuple[float, ...]]:
    """The arm's joint origins ``{joint: (x, y, z, roll, pitch, yaw)}`` (m, rad) as its factory
    calibration measured them: what ur_calibration extracts from the robot's controller, exact
    ("Each UR robot is calibrated inside the factory giving exact forward and inverse
    kinematics", ur_calibration/README.md). ``urdf_xml`` is the nominal workcell; ``deviations``
    the build's (empty: the nominal arm)."""
    root = ET.fromstring(deviate_joints(urdf_xml, deviations) if deviations else urdf_xml)
    joints = {j.get("name"): j for j in root.iter("joint")}
    out = {}
    for name in joint_names:
        origin = joints[name].find("origin")
        xyz = _floats(None if origin is None else origin.get("xyz"))
        rpy = _floats(None if origin is None else origin.get("rpy"))
        out[name] = tuple(float(v) for v in (*xyz, *rpy))
    return out


class ArmResponse:
    """The joints' motion (rad, rad/s) from the controller's reference, one physics step at a
    time: the reference delayed by ``latency_s`` (whole steps) and then a first-order lag with
    time constant ``lag_s`` (0: none)."""

    def __init__(self, q0: np.ndarray, dt_s: float, latency_s: float, lag_s: float) -> None:
        self.q = np.asarray(q0, dtype=float).copy()
        self.qd = np.zeros_like(self.q)
        self.dt = float(dt_s)
        steps = int(round(latency_s / self.dt))
        self._delay: deque = deque([self.q.copy()] * steps, maxlen=steps) if steps > 0 else deque()
        self._alpha = 1.0 if lag_s <= 0.0 else 1.0 - math.exp(-self.dt / lag_s)

    def reset(self, q: np.ndarray) -> None:
        """Put the arm at rest at ``q`` (the reference jumped there: a scripted reset)."""
        self.q = np.asarray(q, dtype=float).copy()
        self.qd = np.zeros_like(self.q)
        for i in range(len(self._delay)):
            self._delay[i] = self.q.copy()

    def step(self, q_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance one step toward the reference ``q_ref``; the joints' (q, qd)."""
        target = np.asarray(q_ref, dtype=float)
        if self._delay.maxlen:
            delayed = self._delay[0]
            self._delay.append(target.copy())
            target = delayed
        q_new = self.q + self._alpha * (target - self.q)
        self.qd = (q_new - self.q) / self.dt
        self.q = q_new
        return self.q.copy(), self.qd.copy()


def quantise_joints(q: np.ndarray, resolution_rad: float) -> np.ndarray:
    """``q`` (rad) rounded to multiples of ``resolution_rad`` (0: unchanged)."""
    if resolution_rad <= 0.0:
        return np.asarray(q, dtype=float).copy()
    return np.round(np.asarray(q, dtype=float) / resolution_rad) * resolution_rad
