"""The arm's factory kinematic calibration, in ur_calibration's format (../shared/DRIVERS.md):

    roslaunch ur_calibration calibration_correction.launch robot_ip:=... target_filename:=F

writes ``kinematics:`` with each link's joint origin ``{x, y, z, roll, pitch, yaw}`` (m, rad)
for shoulder, upper_arm, forearm, wrist_1, wrist_2 and wrist_3, and a ``hash``. Applied to the
workcell URDF, those six joint origins replace the nominal ones; the planner then solves on the
calibrated chain (``IKSolver(..., calibrated=True)``).
"""
from __future__ import annotations

import hashlib
import json
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Mapping

import yaml

from hybrid_vs.config import ConfigError, as_float, load_yaml, reject_unknown, require_keys

# ur_description's link names in the file -> the joint whose origin each gives
LINK_JOINTS = {"shoulder": "shoulder_pan_joint", "upper_arm": "shoulder_lift_joint", "forearm": "elbow_joint",
               "wrist_1": "wrist_1_joint", "wrist_2": "wrist_2_joint", "wrist_3": "wrist_3_joint"}
ORIGIN_KEYS = ("x", "y", "z", "roll", "pitch", "yaw")


def kinematics_label(factory: bool) -> str:
    """A result's record of the arm's model it ran on: 'factory' (its factory calibration) or
    'nominal'."""
    return "factory" if factory else "nominal"


def load_factory_kinematics(path: Path | str) -> dict[str, tuple[float, ...]]:
    """{joint name: (x, y, z, roll, pitch, yaw)} from a ur_calibration file; ConfigError naming
    what is wrong."""
    data = load_yaml(path)
    where = str(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping with 'kinematics'")
    require_keys(data, ("kinematics",), where)
    kin = data["kinematics"]
    if not isinstance(kin, Mapping):
        raise ConfigError(f"{where}.kinematics: expected a mapping of links")
    reject_unknown(kin, (*LINK_JOINTS, "hash"), f"{where}.kinematics")
    origins = {}
    for link, joint in LINK_JOINTS.items():
        require_keys(kin, (link,), f"{where}.kinematics")
        entry = kin[link]
        name = f"{where}.kinematics.{link}"
        if not isinstance(entry, Mapping):
            raise ConfigError(f"{name}: expected {{x, y, z, roll, pitch, yaw}}")
        require_keys(entry, ORIGIN_KEYS, name)
        reject_unknown(entry, ORIGIN_KEYS, name)
        origins[joint] = tuple(as_float(entry[k], f"{name}.{k}", -10.0, 10.0) for k in ORIGIN_KEYS)
    return origins


def apply_factory_kinematics(urdf_xml: str, origins: Mapping[str, tuple[float, ...]]) -> str:
    """``urdf_xml`` with the arm's six joint origins set to ``origins`` (load_factory_kinematics);
    ValueError for a joint the URDF lacks."""
    root = ET.fromstring(urdf_xml)
    joints = {j.get("name"): j for j in root.iter("joint")}
    for name, (x, y, z, roll, pitch, yaw) in origins.items():
        if name not in joints:
            raise ValueError(f"the URDF has no joint {name!r}")
        origin = joints[name].find("origin")
        if origin is None:
            origin = ET.SubElement(joints[name], "origin")
        origin.set("xyz", f"{x!r} {y!r} {z!r}")
        origin.set("rpy", f"{roll!r} {pitch!r} {yaw!r}")
    return "<?xml version=\"1.0\"?>\n" + ET.tostring(root, encoding="unicode") + "\n"


def save_factory_kinematics(path: Path | str, origins: Mapping[str, tuple[float, ...]]) -> None:
    """Write ``origins`` ({joint name: (x, y, z, roll, pitch, yaw)}, m and rad, the six arm
    joints) in ur_calibration's format, with a ``hash`` of the values; ValueError for a joint
    missing."""
    kinematics: dict = {}
    for link, joint in LINK_JOINTS.items():
        if joint not in origins:
            raise ValueError(f"no origin for {joint}")
        kinematics[link] = {k: float(v) for k, v in zip(ORIGIN_KEYS, origins[joint])}
    digest = hashlib.sha256(json.dumps(kinematics, sort_keys=True).encode("utf-8")).hexdigest()[:16]
    kinematics["hash"] = f"calib_{digest}"
    Path(path).write_text(yaml.safe_dump({"kinematics": kinematics}, sort_keys=False), encoding="utf-8")
