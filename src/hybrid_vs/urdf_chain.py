"""Minimal URDF parsing (xml.etree) and conversion of a link-to-link path into a PyKDL chain.

Only what the kinematics needs is read: links, and for each joint its type, parent, child,
origin (xyz in m, rpy in rad), axis and limits. Conventions follow the URDF specification:

* ``origin`` is the pose of the joint frame in the parent link frame, with the rotation
  ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (fixed-axis roll-pitch-yaw);
* ``axis`` is expressed in the joint frame; the child link frame is the joint frame moved by
  ``q`` about (revolute, continuous) or along (prismatic) that axis.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np
import PyKDL

from hybrid_vs.transforms import transform_from_xyz_rpy
from hybrid_vs.types import Vector

__all__ = [
    "UrdfJoint",
    "UrdfModel",
    "frame_to_matrix",
    "matrix_to_frame",
    "kdl_chain",
    "chain_fixed_transform",
]

REVOLUTE_TYPES = frozenset({"revolute", "continuous"})
PRISMATIC_TYPES = frozenset({"prismatic"})
FIXED_TYPES = frozenset({"fixed"})
SUPPORTED_TYPES = REVOLUTE_TYPES | PRISMATIC_TYPES | FIXED_TYPES
DEFAULT_AXIS = (1.0, 0.0, 0.0)  # URDF default when <axis> is absent


def frame_to_matrix(frame: PyKDL.Frame) -> np.ndarray:
    """4x4 homogeneous matrix of a PyKDL.Frame (translation in m)."""
    T = np.eye(4)
    for i in range(3):
        for j in range(3):
            T[i, j] = frame.M[i, j]
        T[i, 3] = frame.p[i]
    return T


def matrix_to_frame(T: np.ndarray) -> PyKDL.Frame:
    """PyKDL.Frame of a 4x4 homogeneous matrix (translation in m); the rotation is used as is."""
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"expected a 4x4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    rotation = PyKDL.Rotation(R[0, 0], R[0, 1], R[0, 2],
                              R[1, 0], R[1, 1], R[1, 2],
                              R[2, 0], R[2, 1], R[2, 2])
    return PyKDL.Frame(rotation, PyKDL.Vector(T[0, 3], T[1, 3], T[2, 3]))


def _floats(text: Optional[str], default: Vector, what: str) -> Tuple[float, ...]:
    if text is None:
        return tuple(float(v) for v in default)
    try:
        values = tuple(float(v) for v in text.split())
    except ValueError as exc:
        raise ValueError(f"{what}: cannot parse {text!r} as numbers") from exc
    if len(values) != len(default):
        raise ValueError(f"{what}: expected {len(default)} numbers, got {text!r}")
    return values


def _optional_float(element: Optional[ET.Element], attribute: str, what: str) -> Optional[float]:
    if element is None or element.get(attribute) is None:
        return None
    try:
        return float(element.get(attribute))
    except ValueError as exc:
        raise ValueError(f"{what}: bad {attribute}={element.get(attribute)!r}") from exc


@dataclass(frozen=True, eq=False)
class UrdfJoint:
    """One URDF joint.

    ``origin`` is the 4x4 parent-link -> joint-frame transform (m); ``axis`` the unit joint axis
    in the joint frame; ``lower``/``upper`` (rad or m) and ``velocity`` (rad/s or m/s) are None
    when the URDF gives none.
    """

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: Optional[float] = None
    upper: Optional[float] = None
    velocity: Optional[float] = None

    @property
    def is_fixed(self) -> bool:
        """True for a fixed joint."""
        return self.type in FIXED_TYPES


@dataclass(frozen=True, eq=False)
class UrdfModel:
    """Links and joints of a URDF robot (kinematics only)."""

    name: str
    links: Tuple[str, ...]
    joints: Tuple[UrdfJoint, ...]

    def __post_init__(self) -> None:
        by_child: Dict[str, UrdfJoint] = {}
        for joint in self.joints:
            if joint.child in by_child:
                raise ValueError(f"link {joint.child!r} is the child of two joints "
                                 f"({by_child[joint.child].name!r}, {joint.name!r})")
            by_child[joint.child] = joint
        object.__setattr__(self, "_by_child", by_child)

    @classmethod
    def from_string(cls, xml: str) -> "UrdfModel":
        """Parse a URDF XML document."""
        try:
            root = ET.fromstring(xml)
        except ET.ParseError as exc:
            raise ValueError(f"URDF is not well-formed XML: {exc}") from exc
        if root.tag != "robot":
            raise ValueError(f"URDF root element is <{root.tag}>, expected <robot>")
        links = tuple(link.get("name") for link in root.findall("link"))
        if any(name is None for name in links):
            raise ValueError("URDF has a <link> without a name")
        joints = tuple(cls._parse_joint(element) for element in root.findall("joint"))
        known = set(links)
        for joint in joints:
            for link in (joint.parent, joint.child):
                if link not in known:
                    raise ValueError(f"joint {joint.name!r} names unknown link {link!r}")
        return cls(name=root.get("name", ""), links=links, joints=joints)

    @classmethod
    def from_file(cls, path: "str | Path") -> "UrdfModel":
        """Parse a URDF file."""
        return cls.from_string(Path(path).read_text(encoding="utf-8"))

    @staticmethod
    def _parse_joint(element: ET.Element) -> UrdfJoint:
        name = element.get("name")
        jtype = element.get("type")
        if name is None or jtype is None:
            raise ValueError("URDF <joint> needs a name and a type")
        if jtype not in SUPPORTED_TYPES:
            raise ValueError(f"joint {name!r}: unsupported type {jtype!r}")
        parent = element.find("parent")
        child = element.find("child")
        if parent is None or child is None or parent.get("link") is None or child.get("link") is None:
            raise ValueError(f"joint {name!r}: needs <parent link=...> and <child link=...>")
        origin = element.find("origin")
        xyz = _floats(None if origin is None else origin.get("xyz"), (0.0, 0.0, 0.0), f"joint {name!r} origin xyz")
        rpy = _floats(None if origin is None else origin.get("rpy"), (0.0, 0.0, 0.0), f"joint {name!r} origin rpy")
        axis_element = element.find("axis")
        axis = np.array(_floats(None if axis_element is None else axis_element.get("xyz"),
                                DEFAULT_AXIS, f"joint {name!r} axis"))
        norm = float(np.linalg.norm(axis))
        if jtype not in FIXED_TYPES:
            if norm == 0.0:
                raise ValueError(f"joint {name!r}: zero axis")
            axis = axis / norm
        limit = element.find("limit")
        what = f"joint {name!r} limit"
        return UrdfJoint(
            name=name, type=jtype, parent=parent.get("link"), child=child.get("link"),
            origin=transform_from_xyz_rpy(xyz, rpy), axis=axis,
            lower=_optional_float(limit, "lower", what),
            upper=_optional_float(limit, "upper", what),
            velocity=_optional_float(limit, "velocity", what),
        )

    def joint(self, name: str) -> UrdfJoint:
        """The joint called ``name``; ValueError if there is none."""
        for joint in self.joints:
            if joint.name == name:
                return joint
        raise ValueError(f"URDF has no joint {name!r}")


    def chain_joints(self, root_link: str, tip_link: str) -> List[UrdfJoint]:
        """Joints from ``root_link`` down to ``tip_link``, in order (empty when they are equal).

        ``root_link`` must be an ancestor of ``tip_link``; ValueError naming both links otherwise.
        """
        for link in (root_link, tip_link):
            if link not in self.links:
                raise ValueError(f"no chain from {root_link!r} to {tip_link!r}: URDF has no link {link!r}")
        path: List[UrdfJoint] = []
        link = tip_link
        while link != root_link:
            joint = self._by_child.get(link)  # type: ignore[attr-defined]
            if joint is None:
                raise ValueError(f"no chain from {root_link!r} to {tip_link!r}: "
                                 f"{root_link!r} is not an ancestor of {tip_link!r}")
            path.append(joint)
            link = joint.parent
        path.reverse()
        return path


def _vector(values: np.ndarray) -> PyKDL.Vector:
    return PyKDL.Vector(float(values[0]), float(values[1]), float(values[2]))


def _segment(joint: UrdfJoint) -> PyKDL.Segment:
    """One KDL segment for one URDF joint (same construction as ROS kdl_parser).

    The KDL joint sits at the joint-frame origin with its axis expressed in the parent link frame;
    the segment's tip frame at q = 0 is the joint origin, so pose(q) = origin @ Rot(axis, q).
    """
    origin = matrix_to_frame(joint.origin)
    if joint.type in FIXED_TYPES:
        kdl_joint = PyKDL.Joint(joint.name, PyKDL.Joint.Fixed)
    else:
        axis_in_parent = origin.M * _vector(joint.axis)
        jtype = PyKDL.Joint.RotAxis if joint.type in REVOLUTE_TYPES else PyKDL.Joint.TransAxis
        kdl_joint = PyKDL.Joint(joint.name, origin.p, axis_in_parent, jtype)
    return PyKDL.Segment(joint.child, kdl_joint, origin)


def kdl_chain(model: UrdfModel, root_link: str, tip_link: str) -> PyKDL.Chain:
    """PyKDL.Chain from ``root_link`` to ``tip_link``: one segment per URDF joint, named after its child link."""
    chain = PyKDL.Chain()
    for joint in model.chain_joints(root_link, tip_link):
        chain.addSegment(_segment(joint))
    return chain


def chain_fixed_transform(model: UrdfModel, root_link: str, tip_link: str) -> np.ndarray:
    """4x4 transform root_link -> tip_link (m) of a path made only of fixed joints; ValueError otherwise."""
    T = np.eye(4)
    for joint in model.chain_joints(root_link, tip_link):
        if not joint.is_fixed:
            raise ValueError(f"chain {root_link!r} -> {tip_link!r} has the movable joint {joint.name!r}")
        T = T @ joint.origin
    return T
