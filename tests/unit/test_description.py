"""The workcell URDF: generated file up to date, tools, frames, and pybullet agreeing with KDL."""
import xml.etree.ElementTree as ET

import numpy as np
import pybullet as pb
import pytest

from hybrid_vs.config import ConfigError, load_config
from hybrid_vs.description import (
    TOOLS,
    WORKCELL_URDF,
    generate_urdf,
    render_urdf,
    select_tool,
    static_links,
    workcell_urdf,
)
from hybrid_vs.kinematics import IKSolver, forward_kinematics, load_ur_model
from hybrid_vs.sim.world import SimWorld
from hybrid_vs.transforms import invert
from hybrid_vs.urdf_chain import UrdfModel, chain_fixed_transform

UR = load_ur_model()
MOUNT_ERROR = {"seed": 0, "kinect_translation": 0.0, "kinect_rotation": 0.0, "stereo_translation": 0.0,
               "stereo_rotation": 0.0}


def test_committed_urdf_is_what_the_generator_makes():
    assert WORKCELL_URDF.read_text(encoding="utf-8") == generate_urdf(), \
        "urdf/workcell.urdf is stale: python -m hybrid_vs.description --output urdf/workcell.urdf"


@pytest.mark.parametrize("tool", TOOLS)
def test_select_tool_keeps_one_tool_and_moves_tip(tool):
    root = ET.fromstring(workcell_urdf(tool))
    links = {link.get("name") for link in root.findall("link")}
    assert f"{tool}_tip" in links
    for other in set(TOOLS) - {tool}:
        assert f"{other}_tool" not in links and f"{other}_tip" not in links
    tip_joint = next(j for j in root.findall("joint") if j.get("name") == "tip_joint")
    assert tip_joint.find("parent").get("link") == f"{tool}_tip"
    tool_len = load_config("workcell")["tools"][tool]["length"]
    model = UrdfModel.from_string(workcell_urdf(tool))
    np.testing.assert_allclose(chain_fixed_transform(model, "tool0", "tip")[:3, 3], [0, 0, tool_len], atol=1e-12)


def test_unknown_tool_is_a_config_error():
    with pytest.raises(ConfigError, match="bogus"):
        select_tool(WORKCELL_URDF.read_text(), "bogus")


def test_frames_of_the_contract_exist():
    links = {link.get("name") for link in ET.fromstring(workcell_urdf("touch")).findall("link")}
    for frame in ["world", "base_link", "base", "tool0", "tip", "flange", "stereo_link", "table",
                  "shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link"] \
            + [f"kinect{i}_link" for i in range(1, 5)]:
        assert frame in links, frame


def test_urdf_base_to_tool0_is_the_dh_chain():
    model = UrdfModel.from_string(workcell_urdf("touch"))
    solver = IKSolver(model, "world", "tool0")
    world_T_base = chain_fixed_transform(model, "world", "base")
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform(UR.lower, UR.upper)
        np.testing.assert_allclose(invert(world_T_base) @ solver.fk(q), forward_kinematics(q), atol=1e-9)


def test_arm_is_mounted_upside_down_above_the_table():
    model = UrdfModel.from_string(workcell_urdf("touch"))
    world_T_base_link = chain_fixed_transform(model, "world", "base_link")
    assert world_T_base_link[2, 3] > 1.2  # above the workspace ceiling
    assert world_T_base_link[2, 2] == pytest.approx(-1.0)  # base z axis points down


@pytest.mark.parametrize("tool", ["touch", "gripper"])
def test_pybullet_and_kdl_agree_on_tool0_and_tip(tool):
    world = SimWorld(tool, UR.joint_names, [], MOUNT_ERROR, seed=0, physics_dt=0.004, floor_z=-0.75, person=None)
    try:
        solver = IKSolver(UrdfModel.from_string(workcell_urdf(tool)), "world", "tool0")
        tip_solver = IKSolver(UrdfModel.from_string(workcell_urdf(tool)), "world", "tip")
        rng = np.random.default_rng(2)
        for _ in range(40):
            q = rng.uniform(UR.lower, UR.upper)
            world.set_arm(q)
            np.testing.assert_allclose(world.link_pose("tool0"), solver.fk(q), atol=1e-5)
            np.testing.assert_allclose(world.link_pose("tip"), tip_solver.fk(q), atol=1e-5)
    finally:
        world.close()


def test_static_links_are_those_that_never_move():
    fixed = static_links(workcell_urdf("touch"))
    assert {"world", "table", "gantry", "base_link", "kinect1_link"} <= fixed
    assert not {"shoulder_link", "tool0", "tip", "stereo_link"} & fixed


def _cylinders(xml, link_name):
    link = next(lk for lk in ET.fromstring(xml).findall("link") if lk.get("name") == link_name)
    return [(float(v.find("geometry/cylinder").get("length")), v.find("origin").get("xyz"))
            for v in link.findall("visual") if v.find("geometry/cylinder") is not None]


def test_render_urdf_cuts_long_cylinders_without_changing_their_extent():
    urdf = workcell_urdf("touch")
    before = _cylinders(urdf, "upper_arm_link")
    after = _cylinders(render_urdf(urdf), "upper_arm_link")
    assert len(after) > len(before)
    assert sum(length for length, _ in after) == pytest.approx(sum(length for length, _ in before))


def test_render_layers_split_the_geometry():
    urdf = workcell_urdf("touch")
    static = ET.fromstring(render_urdf(urdf, "static"))
    dynamic = ET.fromstring(render_urdf(urdf, "dynamic"))

    def has_geometry(root, name):
        link = next(lk for lk in root.findall("link") if lk.get("name") == name)
        return bool(link.findall("visual") or link.findall("collision"))

    assert has_geometry(static, "table") and not has_geometry(dynamic, "table")
    assert has_geometry(dynamic, "upper_arm_link") and not has_geometry(static, "upper_arm_link")
    with pytest.raises(ValueError):
        render_urdf(urdf, "bogus")


def test_kinects_see_the_waypoint_box():
    """Every ball waypoint projects inside every Kinect's image (design poses)."""
    from hybrid_vs.calibration.io import nominal_calibration
    sim = load_config("sim")["kinect"]
    waypoints = np.asarray(load_config("scenarios")["scenarios"]["ball"]["demonstrator"]["waypoints"])
    cal = nominal_calibration()
    for i in range(1, 5):
        optical_T_world = invert(cal.frame(f"kinect{i}_ir_optical_frame").parent_T_child)
        pts = waypoints @ optical_T_world[:3, :3].T + optical_T_world[:3, 3]
        u = sim["fx"] * pts[:, 0] / pts[:, 2] + sim["width"] / 2
        v = sim["fy"] * pts[:, 1] / pts[:, 2] + sim["height"] / 2
        assert np.all(pts[:, 2] > 0.5)
        assert np.all((u > 10) & (u < sim["width"] - 10) & (v > 10) & (v < sim["height"] - 10)), f"kinect{i}"


def test_pybullet_loads_every_tool_variant(tmp_path):
    for tool in TOOLS:
        client = pb.connect(pb.DIRECT)
        try:
            path = tmp_path / f"{tool}.urdf"
            path.write_text(render_urdf(workcell_urdf(tool)), encoding="utf-8")
            body = pb.loadURDF(str(path), useFixedBase=True, physicsClientId=client)
            assert pb.getNumJoints(body, physicsClientId=client) > 20
        finally:
            pb.disconnect(client)
