"""The workcell's URDF: generated from config/workcell.yaml and config/ur10.yaml, one file for
pybullet, robot_state_publisher, rviz and the kinematics.

``urdf/workcell.urdf`` carries all four tools (touch tip, pointer, straw, two-finger gripper) on
tool0, and a ``tip`` frame on the touch tip. :func:`select_tool` keeps one tool and moves ``tip``
onto it; every consumer loads the file through :func:`workcell_urdf`.

Regenerate the file after editing the YAML::

    python -m hybrid_vs.description --output urdf/workcell.urdf

Print the description with one tool (what the launch files load as robot_description)::

    python -m hybrid_vs.description --tool straw
"""
from __future__ import annotations

import argparse
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Sequence

import numpy as np

from hybrid_vs.config import URDF_DIR, ConfigError, load_config
from hybrid_vs.transforms import look_at_rotation, matrix_to_rpy, rpy_to_matrix
from hybrid_vs.types import Vector

TOOLS = ("touch", "pointer", "straw", "gripper")
WORKCELL_URDF = URDF_DIR / "workcell.urdf"
KINECT_NAMES = ("kinect1", "kinect2", "kinect3", "kinect4")
FRAME_MASS_KG = 0.01  # nominal mass of frame-only links

# Body frame (x forward, z up) to optical frame (z forward, x right, y down), as REP-103.
LINK_T_OPTICAL_RPY = (-math.pi / 2, 0.0, -math.pi / 2)


def _fmt(values: Vector) -> str:
    return " ".join(f"{float(v):.15g}" for v in values)


class _Builder:
    """Small helper that appends links and joints to a <robot> element."""

    def __init__(self, name: str) -> None:
        self.robot = ET.Element("robot", name=name)
        self._materials: set[str] = set()

    def material(self, name: str, rgba: Vector) -> str:
        if name not in self._materials:
            mat = ET.SubElement(self.robot, "material", name=name)
            ET.SubElement(mat, "color", rgba=_fmt(rgba))
            self._materials.add(name)
        return name

    def link(self, name: str, shapes: Sequence[dict] = (), mass: float = FRAME_MASS_KG,
             collide: bool = True) -> ET.Element:
        """A link with visual (and collision) ``shapes``: dicts of kind, size, xyz, rpy, material."""
        link = ET.SubElement(self.robot, "link", name=name)
        for shape in shapes:
            for tag in ("visual", "collision") if collide else ("visual",):
                elem = ET.SubElement(link, tag)
                ET.SubElement(elem, "origin", xyz=_fmt(shape.get("xyz", (0, 0, 0))),
                              rpy=_fmt(shape.get("rpy", (0, 0, 0))))
                geom = ET.SubElement(elem, "geometry")
                kind = shape["kind"]
                if kind == "box":
                    ET.SubElement(geom, "box", size=_fmt(shape["size"]))
                elif kind == "cylinder":
                    ET.SubElement(geom, "cylinder", radius=f"{shape['radius']:.9g}",
                                  length=f"{shape['length']:.9g}")
                elif kind == "sphere":
                    ET.SubElement(geom, "sphere", radius=f"{shape['radius']:.9g}")
                else:
                    raise ValueError(f"unknown shape kind {kind!r}")
                if tag == "visual":
                    ET.SubElement(elem, "material", name=shape["material"])
        if mass > 0.0:  # every link has one, so that pybullet does not invent mass = 1 kg
            inertial = ET.SubElement(link, "inertial")
            ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
            ET.SubElement(inertial, "mass", value=f"{mass:.9g}")
            moment = 0.4 * mass * 0.05 ** 2
            ET.SubElement(inertial, "inertia", ixx=f"{moment:.6g}", ixy="0", ixz="0",
                          iyy=f"{moment:.6g}", iyz="0", izz=f"{moment:.6g}")
        return link

    def joint(self, name: str, kind: str, parent: str, child: str,
              xyz: Vector = (0, 0, 0), rpy: Vector = (0, 0, 0),
              axis: Vector | None = None, limit: dict | None = None) -> ET.Element:
        joint = ET.SubElement(self.robot, "joint", name=name, type=kind)
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=child)
        ET.SubElement(joint, "origin", xyz=_fmt(xyz), rpy=_fmt(rpy))
        if axis is not None:
            ET.SubElement(joint, "axis", xyz=_fmt(axis))
        if limit is not None:
            ET.SubElement(joint, "limit", **{k: f"{v:.9g}" for k, v in limit.items()})
        return joint

    def fixed(self, parent: str, child: str, xyz=(0, 0, 0), rpy=(0, 0, 0), name: str | None = None) -> None:
        self.joint(name or f"{parent}_to_{child}", "fixed", parent, child, xyz, rpy)

    def tostring(self) -> str:
        ET.indent(self.robot, space="  ")
        return ET.tostring(self.robot, encoding="unicode") + "\n"


def _cyl(radius: float, length: float, xyz, axis: str, material: str) -> dict:
    rpy = {"x": (0.0, math.pi / 2, 0.0), "y": (math.pi / 2, 0.0, 0.0), "z": (0.0, 0.0, 0.0)}[axis]
    return {"kind": "cylinder", "radius": radius, "length": length, "xyz": xyz, "rpy": rpy,
            "material": material}


def _box(size, xyz, material: str, rpy=(0.0, 0.0, 0.0)) -> dict:
    return {"kind": "box", "size": size, "xyz": xyz, "rpy": rpy, "material": material}


def _add_table_and_gantry(b: _Builder, cell: dict) -> None:
    table = cell["table"]
    sx, sy, thick = table["size"]
    height = table["height"]
    b.material("table", table["color"])
    leg = 0.05
    legs = [_box((leg, leg, height - thick), (sx_ * (sx / 2 - leg), sy_ * (sy / 2 - leg),
                 -thick - (height - thick) / 2), "table")
            for sx_ in (-1, 1) for sy_ in (-1, 1)]
    b.link("table", [_box((sx, sy, thick), (0, 0, -thick / 2), "table"), *legs])
    b.fixed("world", "table")

    mount = cell["arm_mount"]
    mx, my, mz = mount["xyz"]
    b.material("gantry", mount["gantry_color"])
    beam = 0.12
    posts = [_box((beam, beam, mz + height + beam), (mx, py, (mz + beam - height) / 2), "gantry")
             for py in (-sy / 2 - beam, sy / 2 + beam)]
    b.link("gantry", [_box((beam * 2, sy + 3 * beam, beam), (mx, my, mz + beam / 2), "gantry"), *posts])
    b.fixed("world", "gantry")


def _add_arm(b: _Builder, cell: dict, ur: dict) -> None:
    """The UR10, DH-style as ur_description: the chain base -> tool0 is the DH product."""
    d = ur["dh"]["d"]
    a = ur["dh"]["a"]
    lim = ur["limits"]
    geo = ur["geometry"]
    names = ur["joint_names"]
    b.material("ur_blue", (0.45, 0.6, 0.75, 1.0))
    b.material("ur_grey", (0.7, 0.7, 0.7, 1.0))
    mass = geo["mass"]

    mount = cell["arm_mount"]
    b.link("base_link")
    b.fixed("world", "base_link", mount["xyz"], mount["rpy"], name="world_to_base_link")
    b.link("base_link_inertia", [_cyl(geo["base"]["radius"], geo["base"]["length"],
                                      (0, 0, geo["base"]["length"] / 2), "z", "ur_grey")], mass=4.0)
    b.fixed("base_link", "base_link_inertia", rpy=(0, 0, math.pi), name="base_link-base_link_inertia")
    b.link("base")
    b.fixed("base_link", "base", rpy=(0, 0, math.pi), name="base_link-base_fixed_joint")

    def revolute(i: int, parent: str, child: str, xyz, rpy) -> None:
        b.joint(names[i], "revolute", parent, child, xyz, rpy, axis=(0, 0, 1),
                limit={"lower": lim["position_lower"][i], "upper": lim["position_upper"][i],
                       "velocity": lim["velocity"][i], "effort": lim["effort"][i]})

    sh, ua, el, fa, wr = geo["shoulder"], geo["upper_arm"], geo["elbow"], geo["forearm"], geo["wrist"]
    b.link("shoulder_link", [
        _cyl(sh["radius"], sh["length"], (0, 0, -sh["length"] / 4), "z", "ur_blue"),
        _cyl(sh["radius"], ua["offset"] + sh["radius"], (0, -(ua["offset"] + sh["radius"]) / 2 + sh["radius"] / 2, 0),
             "y", "ur_blue")], mass=mass[0])
    revolute(0, "base_link_inertia", "shoulder_link", (0, 0, d[0]), (0, 0, 0))

    b.link("upper_arm_link", [
        _cyl(ua["radius"], abs(a[1]), (a[1] / 2, 0, ua["offset"]), "x", "ur_grey"),
        _cyl(el["radius"], el["length"], (a[1], 0, ua["offset"] - el["length"] / 2 + el["radius"] / 2), "z",
             "ur_blue")], mass=mass[1])
    revolute(1, "shoulder_link", "upper_arm_link", (0, 0, 0), (math.pi / 2, 0, 0))

    b.link("forearm_link", [
        _cyl(fa["radius"], abs(a[2]), (a[2] / 2, 0, fa["offset"]), "x", "ur_grey"),
        _cyl(wr["radius"], d[3] - fa["offset"] + wr["radius"], (a[2], 0, (fa["offset"] + d[3]) / 2), "z",
             "ur_blue")], mass=mass[2])
    revolute(2, "upper_arm_link", "forearm_link", (a[1], 0, 0), (0, 0, 0))

    b.link("wrist_1_link", [_cyl(wr["radius"], wr["length"], (0, 0, 0), "z", "ur_blue"),
                            _cyl(wr["radius"] * 0.9, d[4], (0, -d[4] / 2, 0), "y", "ur_blue")], mass=mass[3])
    revolute(3, "forearm_link", "wrist_1_link", (a[2], 0, d[3]), (0, 0, 0))

    b.link("wrist_2_link", [_cyl(wr["radius"], wr["length"], (0, 0, 0), "z", "ur_blue"),
                            _cyl(wr["radius"] * 0.9, d[5], (0, d[5] / 2, 0), "y", "ur_blue")], mass=mass[4])
    revolute(4, "wrist_1_link", "wrist_2_link", (0, -d[4], 0), (math.pi / 2, 0, 0))

    b.link("wrist_3_link", [_cyl(wr["radius"] * 0.9, 0.05, (0, 0, -0.025), "z", "ur_grey")], mass=mass[5])
    revolute(5, "wrist_2_link", "wrist_3_link", (0, d[5], 0), (math.pi / 2, math.pi, math.pi))

    b.link("flange")
    b.fixed("wrist_3_link", "flange", rpy=(0, -math.pi / 2, -math.pi / 2), name="wrist_3-flange")
    b.link("tool0")
    b.fixed("flange", "tool0", rpy=(math.pi / 2, 0, math.pi / 2), name="flange-tool0")


def _add_stereo(b: _Builder, cell: dict) -> None:
    """The EinH stereo sensor on the wrist bracket, looking along the tool axis."""
    st = cell["stereo"]
    mount = np.asarray(st["mount_xyz"], dtype=float)
    axis = np.array([0.0, 0.0, st["aim_at_z"]]) - mount
    # Body frame: x along the optical axis, z away from the tool axis (the bracket's "up").
    tool0_R_link = look_at_rotation(axis, up=mount * np.array([1.0, 1.0, 0.0]))
    b.material("stereo", st["color"])
    b.link("stereo_link", [_box(st["body_size"], (-st["body_size"][0] / 2, 0, 0), "stereo")], mass=0.1)
    b.fixed("tool0", "stereo_link", mount, matrix_to_rpy(tool0_R_link), name="stereo_mount_joint")
    b.link("stereo_nominal_optical_frame")
    b.fixed("stereo_link", "stereo_nominal_optical_frame", rpy=LINK_T_OPTICAL_RPY,
            name="stereo_nominal_optical_joint")


def _add_tools(b: _Builder, cell: dict) -> None:
    tools = cell["tools"]
    for name in ("touch", "pointer", "straw"):
        tool = tools[name]
        b.material(f"{name}_tool", tool["color"])
        b.link(f"{name}_tool", [
            _cyl(0.03, 0.02, (0, 0, 0.01), "z", f"{name}_tool"),
            _cyl(tool["radius"], tool["length"] - 0.02, (0, 0, 0.02 + (tool["length"] - 0.02) / 2), "z",
                 f"{name}_tool")], mass=0.05)
        b.fixed("tool0", f"{name}_tool", name=f"{name}_mount")
        b.link(f"{name}_tip")
        b.fixed(f"{name}_tool", f"{name}_tip", (0, 0, tool["length"]), name=f"{name}_tip_joint")

    grip = tools["gripper"]
    b.material("gripper_tool", grip["color"])
    bx, by, bz = grip["body_size"]
    b.link("gripper_tool", [_box((bx, by, bz), (0, 0, bz / 2), "gripper_tool")], mass=0.9)
    b.fixed("tool0", "gripper_tool", name="gripper_mount")
    fx, fy, fz = grip["finger_size"]
    for side, sign in (("left", 1.0), ("right", -1.0)):
        b.link(f"gripper_{side}_finger", [_box((fx, fy, fz), (0, 0, fz / 2), "gripper_tool")], mass=0.05)
        # q = 0: open (fingers at the stroke's ends); q = finger_travel: closed.
        b.joint(f"gripper_{side}_finger_joint", "prismatic", "gripper_tool", f"gripper_{side}_finger",
                xyz=(0, sign * (grip["finger_travel"] + fy / 2), bz), axis=(0, -sign, 0),
                limit={"lower": 0.0, "upper": grip["finger_travel"], "velocity": 0.15, "effort": 100.0})
    b.link("gripper_tip")
    b.fixed("gripper_tool", "gripper_tip", (0, 0, grip["length"]), name="gripper_tip_joint")


def _add_kinects(b: _Builder, cell: dict) -> None:
    body = cell["kinect_body"]
    table = cell["table"]
    b.material("kinect", body["color"])
    b.material("pole", (0.4, 0.4, 0.42, 1.0))
    for name in KINECT_NAMES:
        spec = cell["kinects"][name]
        pos = np.asarray(spec["position"], dtype=float)
        world_R_link = look_at_rotation(np.asarray(spec["look_at"], dtype=float) - pos, up=np.array([0, 0, 1.0]))
        b.link(f"{name}_link", [_box(body["size"], (-body["size"][0] / 2, 0, 0), "kinect")], mass=1.4)
        b.fixed("world", f"{name}_link", pos, matrix_to_rpy(world_R_link), name=f"{name}_mount_joint")
        b.link(f"{name}_nominal_optical_frame")
        b.fixed(f"{name}_link", f"{name}_nominal_optical_frame", rpy=LINK_T_OPTICAL_RPY,
                name=f"{name}_nominal_optical_joint")
        pole_len = pos[2] + table["height"] - body["size"][2]
        b.link(f"{name}_pole", [_cyl(0.025, pole_len, (0, 0, 0), "z", "pole")])
        b.fixed("world", f"{name}_pole", (pos[0], pos[1], pos[2] - body["size"][2] - pole_len / 2),
                name=f"{name}_pole_joint")


def generate_urdf(cell: dict | None = None, ur: dict | None = None) -> str:
    """The workcell URDF (all tools, ``tip`` on the touch tip) from the two config dicts."""
    cell = load_config("workcell") if cell is None else cell
    ur = load_config("ur10") if ur is None else ur
    b = _Builder("hybrid_vs_workcell")
    b.link("world", mass=0.0)  # KDL wants a root link without inertia
    _add_table_and_gantry(b, cell)
    _add_arm(b, cell, ur)
    _add_stereo(b, cell)
    _add_tools(b, cell)
    b.link("tip")
    b.fixed(f"{cell['default_tool']}_tip", "tip", name="tip_joint")
    _add_kinects(b, cell)
    header = ("<?xml version=\"1.0\"?>\n"
              "<!-- Generated by hybrid_vs.description from config/workcell.yaml and config/ur10.yaml:\n"
              "     edit those, then regenerate (see the README). -->\n")
    return header + b.tostring()


def select_tool(urdf_xml: str, tool: str) -> str:
    """The URDF with only ``tool`` mounted on tool0 and the ``tip`` frame on its tip."""
    if tool not in TOOLS:
        raise ConfigError(f"tool: {tool!r} is not one of {', '.join(TOOLS)}")
    root = ET.fromstring(urdf_xml)
    drop_links = set()
    for other in TOOLS:
        if other == tool:
            continue
        drop_links |= {f"{other}_tool", f"{other}_tip"}
        if other == "gripper":
            drop_links |= {"gripper_left_finger", "gripper_right_finger"}
    for link in list(root.findall("link")):
        if link.get("name") in drop_links:
            root.remove(link)
    for joint in list(root.findall("joint")):
        child = joint.find("child").get("link")
        if child in drop_links:
            root.remove(joint)
        elif joint.get("name") == "tip_joint":
            joint.find("parent").set("link", f"{tool}_tip")
    ET.indent(root, space="  ")
    return "<?xml version=\"1.0\"?>\n" + ET.tostring(root, encoding="unicode") + "\n"


def static_links(urdf_xml: str, root: str = "world") -> set[str]:
    """Links fixed to ``root`` through fixed joints only (they never move)."""
    tree = ET.fromstring(urdf_xml)
    children: dict[str, list[tuple[str, str]]] = {}
    for joint in tree.findall("joint"):
        children.setdefault(joint.find("parent").get("link"), []).append(
            (joint.find("child").get("link"), joint.get("type")))
    out, todo = {root}, [root]
    while todo:
        for child, kind in children.get(todo.pop(), []):
            if kind == "fixed" and child not in out:
                out.add(child)
                todo.append(child)
    return out


def _split_cylinder(visual: ET.Element, max_segments: int) -> list[ET.Element]:
    """Copies of a cylinder <visual> cut into shorter cylinders along its axis (same shape)."""
    cyl = visual.find("geometry/cylinder")
    radius, length = float(cyl.get("radius")), float(cyl.get("length"))
    n = int(min(max_segments, max(1, math.ceil(length / (4.0 * radius)))))
    if n == 1:
        return [visual]
    origin = visual.find("origin")
    xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
    rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()]
    axis = rpy_to_matrix(rpy)[:, 2]
    out = []
    for k in range(n):
        seg = ET.fromstring(ET.tostring(visual))
        centre = xyz + axis * length * ((k + 0.5) / n - 0.5)
        seg.find("origin").set("xyz", _fmt(centre))
        seg.find("geometry/cylinder").set("length", f"{length / n:.15g}")
        out.append(seg)
    return out


def render_urdf(urdf_xml: str, layer: str = "all", max_segments: int = 8) -> str:
    """The URDF as the simulator's renderers load it.

    - Long cylinders are cut into short ones: TinyRenderer rasterises each triangle's bounding
      box, so a long, slanted cylinder (thin side triangles) costs several times its area.
    - ``layer`` keeps the geometry of ``all`` links, only the ``static`` ones (never move), or
      only the ``dynamic`` ones (the arm and what it carries); the dropped links lose their
      visuals and collisions (pybullet draws the collision shape of a link that has no visual).
      Renderers of fixed cameras draw the static layer once and composite the dynamic one.
    """
    if layer not in ("all", "static", "dynamic"):
        raise ValueError(f"layer must be 'all', 'static' or 'dynamic', got {layer!r}")
    fixed = static_links(urdf_xml)
    root = ET.fromstring(urdf_xml)
    for link in root.findall("link"):
        if layer != "all" and (link.get("name") in fixed) != (layer == "static"):
            for geometry in link.findall("visual") + link.findall("collision"):
                link.remove(geometry)
            continue
        for visual in link.findall("visual"):
            if visual.find("geometry/cylinder") is not None:
                index = list(link).index(visual)
                link.remove(visual)
                for k, seg in enumerate(_split_cylinder(visual, max_segments)):
                    link.insert(index + k, seg)
    return "<?xml version=\"1.0\"?>\n" + ET.tostring(root, encoding="unicode") + "\n"


def workcell_urdf(tool: str = "touch", path: Path | str = WORKCELL_URDF) -> str:
    """The workcell URDF with one tool mounted (reads urdf/workcell.urdf)."""
    return select_tool(Path(path).read_text(encoding="utf-8"), tool)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hybrid_vs.description", description=__doc__.split("\n")[0])
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--output", help="write the generated workcell URDF (all tools) to this file")
    group.add_argument("--tool", choices=TOOLS, help="print urdf/workcell.urdf with only this tool mounted")
    args = parser.parse_args(argv)
    if args.output:
        Path(args.output).write_text(generate_urdf(), encoding="utf-8")
    else:
        sys.stdout.write(workcell_urdf(args.tool))
    return 0


if __name__ == "__main__":
    sys.exit(main())
