"""Extrinsic calibration: the math (sphere fit, Procrustes, AprilGrid, hand-eye) and the whole
procedure in the simulator at reduced size, checked against the simulator's true sensor poses."""
import json
import math

import cv2
import numpy as np
import pybullet as pb
import pytest
from scipy.spatial.transform import Rotation

from hybrid_vs.calibration import procedure as cr
from hybrid_vs.calibration.io import expected_frames, load_calibration, nominal_calibration, save_calibration
from hybrid_vs.calibration.solve import AprilGrid, fit_sphere, fit_sphere_on_ray, hand_eye, procrustes, similarity_scale
from hybrid_vs.kinematics import IKSolver, pose_error
from hybrid_vs.perception.segmentation import load_profiles
from hybrid_vs.sim import calibration_cell as simcell
from hybrid_vs.sim import camera_models as cm
from hybrid_vs.sim.calibration_props import add_aprilgrid, make_marker
from hybrid_vs.sim.simulation import Simulation
from hybrid_vs.transforms import invert, make_transform, rot_z, transform_points


def random_transform(rng, angle=math.pi, scale=1.0):
    return make_transform(Rotation.from_rotvec(rng.normal(size=3) * angle / math.sqrt(3)).as_matrix(),
                          rng.normal(size=3) * scale)


def cap(rng, centre, radius, n, half_angle_deg=60.0):
    """Points on the cap of a sphere that a camera at the origin sees."""
    d = rng.normal(size=(20 * n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    view = -centre / np.linalg.norm(centre)
    d = d[d @ view > math.cos(math.radians(half_angle_deg))][:n]
    return centre + radius * d


# --- sphere fit -------------------------------------------------------------------------------

def test_sphere_fit_recovers_the_centre_of_a_one_sided_cap():
    rng = np.random.default_rng(1)
    centre, radius = np.array([0.3, -0.2, 1.9]), 0.05
    pts = cap(rng, centre, radius, 200)
    assert np.linalg.norm(pts.mean(axis=0) - centre) > 0.02  # the cap's centroid is far off
    free = fit_sphere(pts)
    np.testing.assert_allclose(free.centre, centre, atol=1e-9)
    assert free.radius_m == pytest.approx(radius, abs=1e-9) and free.rms_m < 1e-9 and free.n == len(pts)
    known = fit_sphere(pts, radius, viewpoint=np.zeros(3))
    np.testing.assert_allclose(known.centre, centre, atol=1e-9)
    ray = fit_sphere_on_ray(pts, radius, centre / np.linalg.norm(centre))
    np.testing.assert_allclose(ray.centre, centre, atol=1e-9)
    # Three points and the radius: the viewpoint picks the far-side solution.
    three = fit_sphere(pts[[0, 60, 120]], radius, viewpoint=np.zeros(3))
    np.testing.assert_allclose(three.centre, centre, atol=1e-9)


def test_sphere_fit_on_a_noisy_cap_is_within_the_expected_error():
    rng = np.random.default_rng(2)
    centre, radius, sigma = np.array([0.1, -0.05, 1.8]), 0.05, 0.001
    errors_known, errors_free = [], []
    for _ in range(10):
        pts = cap(rng, centre, radius, 400) + rng.normal(0.0, sigma, (400, 3))
        fit = fit_sphere(pts, radius, viewpoint=np.zeros(3))
        assert fit.rms_m == pytest.approx(sigma * math.sqrt(3) * 0.58, rel=0.3)  # normal part of 3-D noise
        errors_known.append(np.linalg.norm(fit.centre - centre))
        errors_free.append(np.linalg.norm(fit_sphere(pts).centre - centre))
    # ~sigma / sqrt(N) times the cap's geometry factor (Monte Carlo: 0.16 mm and 0.37 mm mean)
    assert max(errors_known) < 0.6e-3 and np.mean(errors_known) < 0.3e-3
    assert max(errors_free) < 1.5e-3


def test_sphere_fit_rejects_too_few_or_degenerate_points():
    rng = np.random.default_rng(3)
    pts = cap(rng, np.array([0.0, 0.0, 1.0]), 0.05, 50)
    with pytest.raises(ValueError):
        fit_sphere(pts[:3])
    with pytest.raises(ValueError):
        fit_sphere(pts[:2], 0.05)
    flat = np.column_stack([rng.normal(size=(20, 2)), np.zeros(20)])
    with pytest.raises(ValueError):
        fit_sphere(flat)
    line = np.outer(np.linspace(0, 1, 10), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError):
        fit_sphere(line, 0.05)
    with pytest.raises(ValueError):
        fit_sphere(np.ones((10, 3)))
    with pytest.raises(ValueError):
        fit_sphere(pts, -1.0)
    with pytest.raises(ValueError):
        fit_sphere(np.full((5, 3), np.nan))


# --- Procrustes -------------------------------------------------------------------------------

def test_procrustes_recovers_a_known_transform():
    rng = np.random.default_rng(4)
    truth = random_transform(rng)
    src = rng.normal(size=(12, 3))
    fit = procrustes(src, transform_points(truth, src))
    np.testing.assert_allclose(fit.dst_T_src, truth, atol=1e-9)
    assert fit.rms_m < 1e-9 and fit.residuals_m.shape == (12,)
    # Coplanar points: without the determinant correction the SVD may give a reflection.
    flat = np.column_stack([rng.normal(size=(8, 2)), np.zeros(8)])
    fit = procrustes(flat, transform_points(truth, flat))
    np.testing.assert_allclose(fit.dst_T_src, truth, atol=1e-9)


def test_procrustes_never_returns_a_reflection_and_its_residuals_are_right():
    rng = np.random.default_rng(5)
    src = rng.normal(size=(10, 3))
    mirrored = src * np.array([1.0, 1.0, -1.0])  # best orthogonal map: the mirror (det -1)
    fit = procrustes(src, mirrored)
    assert np.linalg.det(fit.dst_T_src[:3, :3]) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(fit.dst_T_src[:3, :3].T @ fit.dst_T_src[:3, :3], np.eye(3), atol=1e-12)
    expected = np.linalg.norm(transform_points(fit.dst_T_src, src) - mirrored, axis=1)
    np.testing.assert_allclose(fit.residuals_m, expected, atol=1e-12)
    assert fit.rms_m == pytest.approx(math.sqrt(np.mean(expected ** 2)))
    # One displaced pair among exact ones
    truth = random_transform(rng)
    dst = transform_points(truth, src)
    dst[3] += [0.0, 0.0, 0.01]
    fit = procrustes(src, dst)
    np.testing.assert_allclose(fit.residuals_m, np.linalg.norm(transform_points(fit.dst_T_src, src) - dst, axis=1))
    assert np.argmax(fit.residuals_m) == 3
    assert similarity_scale(src, 1.02 * transform_points(truth, src)) == pytest.approx(1.02, abs=1e-9)
    with pytest.raises(ValueError):
        procrustes(src[:2], dst[:2])
    with pytest.raises(ValueError):
        procrustes(np.outer(np.arange(5.0), [1.0, 0.0, 0.0]), src[:5])


# --- hand-eye ---------------------------------------------------------------------------------

def hand_eye_data(rng, n, tool0_T_optical, marker, axes=None):
    """Arm poses that each see ``marker`` (world) from ~0.35 m, rotated about random axes (or
    about ``axes`` only) by ~20 deg, with the marker at different places in the image."""
    poses, points = [], []
    for _ in range(n):
        if axes is None:
            tilt = Rotation.from_rotvec(rng.normal(0.0, 0.35, 3)).as_matrix()
        else:
            tilt = Rotation.from_rotvec(np.asarray(axes) * rng.normal(0.0, 0.4)).as_matrix()
        world_R_optical = tilt @ Rotation.from_euler("y", 90, degrees=True).as_matrix()
        p = np.array([rng.uniform(-0.06, 0.06), rng.uniform(-0.03, 0.03), rng.uniform(0.33, 0.39)])
        world_T_optical = make_transform(world_R_optical, marker - world_R_optical @ p)
        poses.append(world_T_optical @ invert(tool0_T_optical))
        points.append(p)
    return np.array(poses), np.array(points)


MOUNT = make_transform(Rotation.from_rotvec([0.1, -0.2, 1.4]).as_matrix(), [-0.075, 0.01, -0.02])
MARKER = np.array([0.0, 0.05, 0.6])
SEED_POSE = MOUNT @ make_transform(Rotation.from_rotvec([0.03, -0.02, 0.025]).as_matrix(), [0.01, -0.01, 0.005])


def test_hand_eye_recovers_the_mount_and_the_marker_without_noise():
    poses, points = hand_eye_data(np.random.default_rng(6), 8, MOUNT, MARKER)
    fit = hand_eye(poses, points, SEED_POSE)
    np.testing.assert_allclose(fit.tool0_T_optical, MOUNT, atol=1e-9)
    np.testing.assert_allclose(fit.marker_world, MARKER, atol=1e-9)
    assert fit.rms_m < 1e-9 and fit.residuals_m.shape == (8,)


def test_hand_eye_with_noise_is_within_the_expected_error():
    rng = np.random.default_rng(7)
    poses, points = hand_eye_data(rng, 12, MOUNT, MARKER)
    sigma = 0.001
    fit = hand_eye(poses, points + rng.normal(0.0, sigma, points.shape), SEED_POSE)
    dp, dr = pose_error(fit.tool0_T_optical, MOUNT)
    std_t = math.sqrt(np.trace(fit.covariance[3:6, 3:6]))
    std_r = math.sqrt(np.trace(fit.covariance[:3, :3]))
    assert dp < 4.0 * std_t and dr < 4.0 * std_r      # consistent with its own covariance
    assert dp < 0.015 and dr < math.radians(2.5)      # ~sigma / (marker spread in the image)
    assert np.linalg.norm(fit.marker_world - MARKER) < 0.005
    assert fit.rms_m == pytest.approx(sigma * math.sqrt(3), rel=0.5)


def test_hand_eye_with_a_depth_scale_recovers_it():
    poses, points = hand_eye_data(np.random.default_rng(9), 10, MOUNT, MARKER)
    measured = points * 1.03  # a sensor whose depth reads 3 % long (a wrong baseline)
    fit = hand_eye(poses, measured, SEED_POSE, estimate_scale=True)
    assert fit.scale == pytest.approx(1.0 / 1.03, abs=1e-9) and fit.covariance.shape == (10, 10)
    np.testing.assert_allclose(fit.tool0_T_optical, MOUNT, atol=1e-9)
    rigid = hand_eye(poses, measured, SEED_POSE)  # absorbs it: off by ~3 % of the distance
    assert rigid.scale == 1.0 and 0.003 < pose_error(rigid.tool0_T_optical, MOUNT)[0] < 0.02


def test_hand_eye_needs_rotations_about_different_axes():
    poses, points = hand_eye_data(np.random.default_rng(8), 8, MOUNT, MARKER, axes=[0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="do not determine"):
        hand_eye(poses, points, SEED_POSE)
    with pytest.raises(ValueError):
        hand_eye(poses[:2], points[:2], SEED_POSE)


def test_marker_mesh_is_a_sphere_to_a_tenth_of_a_millimetre():
    client = pb.connect(pb.DIRECT)
    try:
        prop = make_marker(client, 0.05)
        centre = np.array([0.02, -0.01, 0.35])
        pb.resetBasePositionAndOrientation(prop.body_id, centre.tolist(), [0, 0, 0, 1], physicsClientId=client)
        intr = cm.PinholeIntrinsics.from_fov(360, 240, math.radians(45.0))
        _, z, seg = cm.render(client, intr, np.eye(4), 0.05, 5.0, True)
    finally:
        pb.disconnect(client)
    v, u = np.nonzero(seg == prop.body_id)
    dist = np.linalg.norm(intr.backproject(u, v, z[v, u]) - centre, axis=1)
    assert len(dist) > 1000 and abs(dist.mean() - 0.05) < 1e-4 and np.abs(dist - 0.05).max() < 3e-4


# --- AprilGrid --------------------------------------------------------------------------------

def test_aprilgrid_layout():
    grid = AprilGrid()
    obj = grid.object_points
    assert obj.shape == (grid.rows * grid.cols, 4, 3)
    np.testing.assert_allclose(obj.reshape(-1, 3).mean(axis=0), 0.0, atol=1e-12)  # centred
    first = obj[0]  # tag first_id: top-left of the printed image = (-x, +y)
    assert first[0, 0] < 0 and first[0, 1] > 0
    np.testing.assert_allclose(first[1] - first[0], [grid.tag_size_m, 0, 0], atol=1e-12)
    np.testing.assert_allclose(first[3] - first[0], [0, -grid.tag_size_m, 0], atol=1e-12)
    img = grid.image()
    ppm = grid.default_px_per_m()
    assert img.shape == (round(grid.size_m[1] * ppm), round(grid.size_m[0] * ppm)) and img.dtype == np.uint8
    corners, ids, _ = grid.detector().detectMarkers(cv2.copyMakeBorder(img, 20, 20, 20, 20, cv2.BORDER_CONSTANT,
                                                                       value=255))
    assert sorted(ids.reshape(-1).tolist()) == grid.ids.tolist()


@pytest.mark.parametrize("xy,yaw", [((0.0, 0.0), 0.0), ((0.12, -0.08), 0.4)])
def test_aprilgrid_rendered_on_the_table_is_detected_at_its_pose(xy, yaw):
    """The board in a bare pybullet scene, seen from kinect1's design pose (512x424, f 365)."""
    grid = AprilGrid()
    client = pb.connect(pb.DIRECT)
    try:
        add_aprilgrid(client, grid, table_top_z=0.0, xy=xy, yaw_rad=yaw)
        world_T_cam = nominal_calibration().frame("kinect1_ir_optical_frame").parent_T_child
        intr = cm.PinholeIntrinsics(512, 424, 365.0, 365.0, 255.5, 211.5)
        bgr, _, _ = cm.render(client, intr, world_T_cam, 0.3, 6.0, False)
    finally:
        pb.disconnect(client)
    bgr = cm.add_color_noise(bgr, 3.0, np.random.default_rng(0))
    det = grid.detect_full(bgr, intr.K)
    assert det is not None and det.n_tags == grid.rows * grid.cols
    world_T_board = make_transform(rot_z(yaw), (xy[0], xy[1], grid.thickness_m))
    dp, dr = pose_error(det.camera_T_board, invert(world_T_cam) @ world_T_board)
    assert dp < 0.003 and dr < 0.003 and det.reprojection_rms_px < 0.3
    assert grid.detect_full(np.full_like(bgr, 200), intr.K) is None


# --- the procedure in the simulator ------------------------------------------------------------

SMALL = cr.CalibrationParams(motion="jump", kinect=cr.KinectCalibrationParams(n_locations=8),
                             stereo=cr.StereoCalibrationParams(n_poses=5))


@pytest.fixture(scope="module")
def calibrated():
    sim = Simulation("idle", tcp_speed_limit=0.25, render_workers=0)
    try:
        yield sim, simcell.calibrate_sim(sim, SMALL)
    finally:
        sim.close()


def test_kinects_are_found_within_5cm_and_2deg(calibrated):
    # The paper's registration is ~3 cm off on average, up to 5 cm in the far corners; ours is
    # off mostly along each camera's axis, from its simulated depth scale error (0.5-1.5 %).
    sim, result = calibrated
    assert list(result.kinects) == ["kinect1", "kinect2", "kinect3", "kinect4"]
    for name, k in result.kinects.items():
        dp, dr = pose_error(k.world_T_optical, sim.world.kinect_pose(name))
        assert dp < 0.05 and dr < math.radians(2.0), (name, dp, dr)
        assert 0.0 < k.residual_m < 0.03 and k.n_locations >= SMALL.kinect.min_common_locations
    dp, dr = pose_error(result.world_T_reference, sim.world.kinect_pose("kinect1"))
    assert dp < 0.005 and dr < 0.005  # the AprilGrid
    for name in ("kinect2", "kinect3", "kinect4"):  # the truth-free check agrees with the truth
        check, truth = result.kinects[name].board_check[0], pose_error(result.kinects[name].world_T_optical,
                                                                       sim.world.kinect_pose(name))[0]
        assert check == pytest.approx(truth, abs=0.005)


def test_stereo_is_found_within_1cm_and_2deg(calibrated):
    sim, result = calibrated
    tool0 = IKSolver(sim.urdf, "world", "tool0").fk(sim.world.arm_positions())
    dp, dr = pose_error(tool0 @ result.stereo.fit.tool0_T_optical, sim.world.stereo_pose())
    assert dp < 0.01 and dr < math.radians(2.0), (dp, dr)
    assert result.stereo.n_poses == SMALL.stereo.n_poses and result.stereo.fit.rms_m < 0.005
    assert result.stereo.fit is result.stereo.scaled_fit  # the default writes the scaled mount
    assert result.calibration().depth_scale("stereo") == pytest.approx(result.stereo.scaled_fit.scale)
    # With a depth scale (the simulator's hidden baseline error) the mount is found to ~1 mm.
    dp, dr = pose_error(tool0 @ result.stereo.scaled_fit.tool0_T_optical, sim.world.stereo_pose())
    assert dp < 0.003 and dr < math.radians(0.5), (dp, dr)
    np.testing.assert_allclose(result.stereo.fit.marker_world, SMALL.stereo.marker_world, atol=0.005)


def test_result_is_saved_as_a_calibration_file(calibrated, tmp_path):
    _, result = calibrated
    path = tmp_path / "calibration.yaml"
    save_calibration(result.calibration(), path)
    loaded = load_calibration(path)
    assert loaded.source == "calibrated" and {f.child for f in loaded.frames} == set(expected_frames())
    for frame in result.calibration().frames:
        got = loaded.frame(frame.child)
        assert got.parent == frame.parent and got.residual_m == pytest.approx(frame.residual_m)
        np.testing.assert_allclose(got.parent_T_child, frame.parent_T_child, atol=1e-12)
    report = json.loads(json.dumps(result.report()))
    assert set(report["kinects"]) == {"kinect1", "kinect2", "kinect3", "kinect4"}
    assert "kinect2" in cr.residual_table(result)


def test_the_arm_moves_by_trajectory_within_the_limits(calibrated):
    sim, _ = calibrated
    cell = simcell.SimCell(sim)
    goal = sim.controller.q + np.array([0.05, -0.04, 0.03, 0.0, 0.05, -0.05])
    started = sim.time
    cr.move_arm(cell, goal, cr.CalibrationParams())
    assert not sim.controller.busy and sim.time > started + 0.2
    np.testing.assert_allclose(sim.controller.q, goal, atol=1e-6)   # the joint states
    np.testing.assert_allclose(sim.world.arm_positions(), goal, atol=1e-3)  # pybullet: sags a step under gravity
    assert not sim.refusals.get("trajectory")


def test_marker_measurement_in_one_kinect_frame(calibrated):
    """A whole marker in view: on the colour ray, range within the Kinect's depth scale error."""
    sim, _ = calibrated
    assert sim.world.props["marker"].name == "marker"
    location = np.array([0.2, 0.1, 0.5])
    sim.world.place("marker", location)
    cell = simcell.SimCell(sim)
    frame = cell.frames_after(["kinect1"], sim.time, 1, 1.0)["kinect1"][0]
    fit, why = cr.marker_in_kinect(frame, cell.intrinsics["kinect1"], load_profiles()["marker"], 0.05,
                                   cr.MarkerFitParams())
    sim.world.park("marker")
    assert fit is not None, why
    truth = transform_points(invert(sim.world.kinect_pose("kinect1")), location[None])[0]
    err = fit.centre - truth
    along = float(err @ truth / np.linalg.norm(truth))
    assert np.linalg.norm(err - along * truth / np.linalg.norm(truth)) < 0.003  # lateral: the colour ray
    assert abs(along) < 0.012 * np.linalg.norm(truth) + 0.005                    # depth scale error <= 1 %


def test_cli_rejects_bad_arguments(capsys):
    with pytest.raises(SystemExit):
        simcell.main(["--poses", "0"])
    assert "--poses" in capsys.readouterr().err
