"""The OpenGL renderer against pybullet's TinyRenderer: the same meshes, depths, masks and colours."""
from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest

from hybrid_vs.sim import camera_models as cm
from hybrid_vs.sim import scene_mesh
from hybrid_vs.sim.gl_render import GLRenderer
from hybrid_vs.sim.rendering import WorldDrawer
from hybrid_vs.sim.simulation import Simulation

KINECT_MIN_RANGE_M = 0.5  # the Kinect model reads nothing nearer (KinectNoiseParams.min_range_m)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max(1, (a | b).sum()))


def test_directions_are_the_icosphere_of_btshapehull():
    d = scene_mesh._DIRECTIONS
    assert d.shape == (42, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    assert any(np.allclose(v, [0, 0, -1]) for v in d) and any(np.allclose(v, [0, 0, 1]) for v in d)
    # one of Bullet's lower-ring vertices
    assert np.abs(d - [0.723608, -0.525725, -0.447219]).max(axis=1).min() < 1e-5


def test_primitive_meshes():
    v, t, n = scene_mesh.primitive_mesh(pb.GEOM_SPHERE, [0.04])
    assert v.shape == (42, 3) and t.shape == (80, 3)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 0.04, atol=1e-12)
    v, t, n = scene_mesh.primitive_mesh(pb.GEOM_BOX, [0.2, 0.4, 0.6])
    assert t.shape == (12, 3)
    np.testing.assert_allclose(np.abs(v).max(axis=0), [0.1, 0.2, 0.3])
    np.testing.assert_allclose(np.abs(n).sum(axis=1), 1.0)          # flat: one axis per face
    v, t, n = scene_mesh.primitive_mesh(pb.GEOM_CYLINDER, [0.5, 0.05])
    assert np.abs(v[:, 2]).max() == pytest.approx(0.25 + scene_mesh.CONVEX_MARGIN_M, abs=1e-9)
    assert np.hypot(v[:, 0], v[:, 1]).max() <= 0.05 + scene_mesh.CONVEX_MARGIN_M + 1e-9
    with pytest.raises(scene_mesh.UnsupportedScene):
        scene_mesh.primitive_mesh(pb.GEOM_MESH, [1, 1, 1])


def test_box_depth_is_exact_at_pixel_centres():
    """A box face 1.5 m ahead, tilted 30 deg about y: z at every pixel centre is the plane's."""
    client = pb.connect(pb.DIRECT)
    try:
        tilt = np.radians(30.0)
        quat = pb.getQuaternionFromEuler([0.0, tilt, 0.0])
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[3.0, 3.0, 0.01], rgbaColor=[0.2, 0.4, 0.6, 1],
                                   physicsClientId=client)
        pb.createMultiBody(baseVisualShapeIndex=vis, basePosition=[0, 0, 1.5], baseOrientation=quat,
                           physicsClientId=client)
        intr = cm.PinholeIntrinsics(64, 48, 50.0, 50.0, 31.5, 23.5)
        drawer = WorldDrawer("gl")
        bgr, z, seg = drawer.draw(client, intr, np.eye(4), 0.1, 5.0)
        # the face nearest the camera: normal n, n . p = n . c - 0.01
        n = np.array([np.sin(tilt), 0.0, np.cos(tilt)])
        d = n @ [0, 0, 1.5] - 0.01
        rx, ry = intr.ray_grid()
        expected = d / (n[0] * rx + n[2])
        np.testing.assert_allclose(z, expected, atol=2e-5)
        assert (seg == 0).all() and bgr.shape == (48, 64, 3)
        drawer.close()
    finally:
        pb.disconnect(client)


@pytest.fixture(scope="module")
def ball_scene():
    sim = Simulation("ball", tcp_speed_limit=0.25, render_workers=0)
    for _ in range(500):
        sim.step()
    yield sim
    sim.close()


@pytest.mark.parametrize("camera", ["kinect1", "kinect2", "kinect3", "kinect4", "stereo"])
def test_gl_frame_matches_tinyrenderer(ball_scene, camera):
    """Depth within 1 mm on >= 99 % of the pixels and the targets' masks at >= 98 % IoU.

    TinyRenderer does not clip triangles at the near plane, so a gantry pole a few cm in front of
    a Kinect comes out as a wrong wedge; the Kinect reads nothing nearer than 0.5 m, so those
    pixels are left out for the Kinects."""
    sim = ball_scene
    world = sim.world
    spec = {c.name: c for c in sim.cameras}[camera]
    pose = world.stereo_pose() if camera == "stereo" else world.kinect_pose(camera)
    b0, z0, s0 = cm.render(world.client, spec.intrinsics, pose, spec.near_m, spec.far_m, True)
    gl = GLRenderer(scene_mesh.scene_shapes(world.client))
    frames = scene_mesh.link_frames(world.client, gl.shapes)
    b1, z1, s1 = gl.render(frames, spec.intrinsics, pose, spec.near_m, spec.far_m)
    gl.release()
    considered = (np.ones(z0.shape, bool) if camera == "stereo"
                  else (z0 >= KINECT_MIN_RANGE_M) & (z1 >= KINECT_MIN_RANGE_M))
    assert considered.mean() > 0.7
    assert (np.abs(z0 - z1)[considered] < 0.001).mean() >= 0.99
    for body in [p.body_id for p in world.props.values()] + [world.person.body_id]:
        a, b = s0 == body, s1 == body
        if a.sum() >= 20:
            assert iou(a, b) >= 0.98, body
            same = a & b
            assert np.abs(b0[same].astype(int) - b1[same].astype(int)).mean() < 2.0
    assert (s0 == s1)[considered].mean() >= 0.99


def test_drawer_falls_back_to_tinyrenderer_for_meshes(tmp_path):
    client = pb.connect(pb.DIRECT)
    try:
        obj = tmp_path / "tri.obj"
        obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", encoding="utf-8")
        vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(obj), physicsClientId=client)
        pb.createMultiBody(baseVisualShapeIndex=vis, basePosition=[0, 0, 2], physicsClientId=client)
        with pytest.raises(scene_mesh.UnsupportedScene):
            scene_mesh.scene_shapes(client)
        drawer = WorldDrawer("gl")
        intr = cm.PinholeIntrinsics(32, 24, 20.0, 20.0, 15.5, 11.5)
        bgr, z, seg = drawer.draw(client, intr, np.eye(4), 0.1, 5.0)
        assert z.shape == (24, 32) and drawer._gl[client][1] is None
    finally:
        pb.disconnect(client)
    with pytest.raises(ValueError):
        WorldDrawer("raytracer")
